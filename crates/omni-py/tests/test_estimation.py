"""Pose estimation against the peers in omni-sim (docs/ESTIMATION.md): omni-core's
PoseEstimator against wheel odometry, the same filter without slip weighting and
robotpy-wpimath's MecanumDrivePoseEstimator fed the same samples (benches/estimation_compare.py
runs them; the tables in docs/ESTIMATION.md are its output).

Targets (issue 13): in every scenario whose wheels slip, at most half the RMS position error
of wheel-only odometry; in every scenario no worse than WPILib's estimator (with its default
state standard deviations, and with the single state standard deviation that is best over all
scenarios), and better in the slip scenarios."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "benches"))

pytest.importorskip("wpimath")
import estimation_compare as ec  # noqa: E402


@pytest.fixture(scope="module")
def results() -> dict[str, Any]:
    return {stem: ec.compare(stem) for stem, _, _ in ec.SCENARIOS}


def test_slip_weighting_halves_the_error_of_wheel_odometry_where_wheels_slip(results: dict[str, Any]) -> None:
    for stem, _, slips in ec.SCENARIOS:
        e, _ = results[stem]
        ratio = e["omni-core"].rms_position / e["wheel odometry"].rms_position
        assert ratio <= 0.5 or not slips, f"{stem}: {ratio:.3f} of wheel odometry's RMS"
        # Weighting by slip never hurts where the wheels slip.
        if slips:
            assert e["omni-core"].rms_position < e["no slip weighting"].rms_position, stem


def test_no_worse_than_wpilib_anywhere_and_better_where_wheels_slip(results: dict[str, Any]) -> None:
    best_single = ec.best_single_state_std({stem: r[1]["sweep"] for stem, r in results.items()})
    for stem, _, slips in ec.SCENARIOS:
        e, paths = results[stem]
        ours = e["omni-core"].rms_position
        for name, theirs in (("default", e["WPILib"].rms_position), ("tuned", paths["sweep"][best_single].rms_position)):
            assert ours <= theirs, f"{stem}: {1000 * ours:.2f} mm vs WPILib {name} {1000 * theirs:.2f} mm"
            if slips:
                assert ours < 0.8 * theirs, f"{stem}: {1000 * ours:.2f} mm not clearly better than WPILib {name} {1000 * theirs:.2f} mm"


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
