"""Pose estimation against the peers in omni-sim (docs/ESTIMATION.md): omni-core's
PoseEstimator against wheel odometry, the same filter without slip weighting and
robotpy-wpimath's MecanumDrivePoseEstimator fed the same samples (benches/estimation_compare.py
runs them; the tables in docs/ESTIMATION.md are its output).

What is asserted, on three noise seeds of every scenario (the scenario's own and two more):
in every scenario whose wheels slip, at most half the RMS position error of wheel-only
odometry, better than the same filter without slip weighting, and better than WPILib's
estimator with its default state standard deviations and with the single value best over all
scenarios ("tuned", chosen on the first seed); in every scenario, no worse than WPILib's
default. Where the wheels do not slip a WPILib tuned to trust its odometry can beat us
(docs/ESTIMATION.md gives the figures): that is not asserted, because it is not true."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "benches"))

pytest.importorskip("wpimath")
import estimation_compare as ec  # noqa: E402


SEEDS: tuple[int | None, ...] = (None, 2, 3)


@pytest.fixture(scope="module")
def results() -> dict[tuple[str, int | None], Any]:
    return {(stem, seed): ec.compare(stem, seed) for seed in SEEDS for stem, _, _ in ec.SCENARIOS}


def test_slip_weighting_halves_the_error_of_wheel_odometry_where_wheels_slip(results: dict[tuple[str, int | None], Any]) -> None:
    worst = 0.0
    for (stem, seed), (e, _) in results.items():
        if not dict((s, slips) for s, _, slips in ec.SCENARIOS)[stem]:
            continue
        ratio = e["omni-core"].rms_position / e["wheel odometry"].rms_position
        worst = max(worst, ratio)
        assert ratio <= 0.5, f"{stem}, seed {seed}: {ratio:.3f} of wheel odometry's RMS"
        assert e["omni-core"].rms_position < e["no slip weighting"].rms_position, (stem, seed)
    print(f"worst ratio to wheel odometry over the slip scenarios and seeds: {worst:.3f}")


def test_better_than_wpilib_where_wheels_slip_and_no_worse_than_its_default_anywhere(
    results: dict[tuple[str, int | None], Any],
) -> None:
    first = {stem: results[(stem, SEEDS[0])][1]["sweep"] for stem, _, _ in ec.SCENARIOS}
    tuned = ec.best_single_state_std(first)
    # The sweep reaches past the optimum on both sides.
    assert ec.STATE_STD_SWEEP[0] < tuned < ec.STATE_STD_SWEEP[-1], tuned
    slips = {s: slip for s, _, slip in ec.SCENARIOS}
    worst = {"default": 0.0, "tuned": 0.0}
    for (stem, seed), (e, paths) in results.items():
        ours = e["omni-core"].rms_position
        default, best_single = e["WPILib"].rms_position, paths["sweep"][tuned].rms_position
        assert ours <= default, f"{stem}, seed {seed}: {1000 * ours:.2f} mm vs WPILib default {1000 * default:.2f} mm"
        if slips[stem]:
            for name, theirs in (("default", default), ("tuned", best_single)):
                assert ours < theirs, f"{stem}, seed {seed}: {1000 * ours:.2f} mm vs WPILib {name} {1000 * theirs:.2f} mm"
                worst[name] = max(worst[name], ours / theirs)
    print(f"worst ratio to WPILib in the slip scenarios: default {worst['default']:.3f}, tuned {worst['tuned']:.3f}")


def test_the_comparison_feeds_wpilib_what_it_expects() -> None:
    """On a run without slip or mismatch WPILib's estimator is near the truth (a wrong wheel
    order, sign or time base would put it far off), and on an omni layout its virtual mecanum
    drive reproduces our wheel odometry when vision is all but ignored."""
    r = ec.run("mecanum")
    e = ec.errors(r, *ec.wpilib(r, 0.1))
    assert e.rms_position < 0.005 and e.rms_heading < 0.02, e
    r = ec.run("slip_patch")
    import numpy as np

    ox, oy, oh = (np.asarray(r.log[n]) for n in ("odo_x", "odo_y", "odo_heading"))
    # Given our odometry's heading as its gyro and vision all but ignored, WPILib's estimator
    # must follow our wheel odometry over the whole run (slip and all).
    x, y, _ = ec.wpilib(r, 1e-6, vision_std_scale=1e6, heading=oh)
    assert np.max(np.hypot(x - ox, y - oy)) < 1e-3
