#!/usr/bin/env python3
"""Python benchmark of omnidrive against its baselines, all measured in the same run.

    python benches/python_bench.py             # the full run (about a minute)
    python benches/python_bench.py --small     # a quick check that everything runs
    python benches/python_bench.py --json out.json

Run it with the installed package (``pip install ./crates/omni-py``, plus
``robotpy-wpimath==2026.2.2`` for WPILib's baseline). Each figure is the median over
``--repeats`` repetitions with its spread (the 10th to 90th percentile), and each ratio is
the baseline's median over omnidrive's from this run:

1. one twist to wheel speeds of a mecanum robot: ``Layout.to_wheel_speeds`` (a numpy array
   and a list in) against robotpy-wpimath's ``MecanumDriveKinematics.toWheelSpeeds`` (a
   ``ChassisSpeeds`` in) and numpy's ``D @ v``;
2. 10^6 twists: ``Layout.to_wheel_speeds(V)`` against numpy's ``V @ D.T``, and against the
   time to move the bytes: reading the 24 MB of twists (``V.sum()``) plus writing a fresh
   32 MB array of wheel speeds (``np.ones``);
3. ``simulate_batch`` of 256 variants against a Python loop of ``simulate``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import timeit
from typing import Any, Callable

import numpy as np

import omnidrive as od


def spread(samples: list[float]) -> dict[str, float]:
    s = sorted(samples)
    q = statistics.quantiles(s, n=10) if len(s) >= 3 else [s[0]] * 9
    return {"median": statistics.median(s), "p10": q[0], "p90": q[-1], "n": len(s)}


def per_call(fn: Callable[[], Any], number: int, repeats: int) -> dict[str, float]:
    """Seconds per call: `repeats` timings of `number` calls each."""
    fn()
    return spread([t / number for t in timeit.repeat(fn, number=number, repeat=repeats)])


def once(fn: Callable[[], Any], repeats: int) -> dict[str, float]:
    fn()
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        out.append(time.perf_counter() - start)
    return spread(out)


def fmt(s: dict[str, float], unit: str = "us") -> str:
    k = {"us": 1e6, "ms": 1e3, "s": 1.0}[unit]
    return f"{s['median'] * k:9.3f} {unit} [{s['p10'] * k:.3f} .. {s['p90'] * k:.3f}]"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--small", action="store_true", help="tiny sizes: only check that every part runs")
    p.add_argument("--repeats", type=int, default=None, help="repetitions per figure (default 15, --small 3)")
    p.add_argument("--json", default=None, help="also write the results as JSON to this file")
    args = p.parse_args(argv)
    repeats = args.repeats or (3 if args.small else 15)
    rows = 10_000 if args.small else 1_000_000
    variants = 4 if args.small else 256
    duration = 0.05 if args.small else 0.5
    calls = 2_000 if args.small else 200_000

    results: dict[str, Any] = {
        "machine": {"python": sys.version.split()[0], "numpy": np.__version__, "omnidrive": od.__version__,
                    "platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count()},
        "sizes": {"rows": rows, "variants": variants, "duration_s": duration, "calls": calls, "repeats": repeats},
    }
    print(f"omnidrive {od.__version__}, numpy {np.__version__}, Python {results['machine']['python']}, "
          f"{results['machine']['cpus']} CPUs, {results['machine']['platform']}")
    print(f"medians [10th .. 90th percentile] of {repeats} repetitions\n")

    l, w = 0.3, 0.25
    layout = od.Layout.mecanum(l, w)
    d = np.ascontiguousarray(layout.D)
    v = np.array([0.4, -0.3, 1.1])
    v_list = [0.4, -0.3, 1.1]

    # 1. One twist.
    one: dict[str, Any] = {
        "omnidrive Layout.to_wheel_speeds(ndarray)": per_call(lambda: layout.to_wheel_speeds(v), calls, repeats),
        "omnidrive Layout.to_wheel_speeds(list)": per_call(lambda: layout.to_wheel_speeds(v_list), calls, repeats),
        "numpy D @ v": per_call(lambda: d @ v, calls, repeats),
    }
    try:
        from wpimath.geometry import Translation2d
        from wpimath.kinematics import ChassisSpeeds, MecanumDriveKinematics

        kin = MecanumDriveKinematics(Translation2d(l, w), Translation2d(l, -w), Translation2d(-l, w), Translation2d(-l, -w))
        s = kin.toWheelSpeeds(ChassisSpeeds(*v_list))
        assert np.allclose([s.frontLeft, s.frontRight, s.rearLeft, s.rearRight], layout.to_wheel_speeds(v), atol=1e-12)
        speeds = ChassisSpeeds(*v_list)
        one["robotpy-wpimath toWheelSpeeds(ChassisSpeeds)"] = per_call(lambda: kin.toWheelSpeeds(speeds), calls, repeats)
        one["robotpy-wpimath toWheelSpeeds(ChassisSpeeds(...)) incl. construction"] = per_call(
            lambda: kin.toWheelSpeeds(ChassisSpeeds(0.4, -0.3, 1.1)), calls, repeats)
    except ImportError:
        print("(robotpy-wpimath is not installed: pip install robotpy-wpimath==2026.2.2 for its baseline)")
    ours = one["omnidrive Layout.to_wheel_speeds(ndarray)"]["median"]
    print("1. one twist to wheel speeds (Layout.mecanum), per call:")
    for name, s in one.items():
        print(f"   {name:<72} {fmt(s)}   {s['median'] / ours:5.2f}x omnidrive's")
    results["one_twist"] = one

    # 2. Many twists.
    rng = np.random.default_rng(1)
    big = rng.normal(size=(rows, 3))
    got = layout.to_wheel_speeds(big)
    np.testing.assert_allclose(got, big @ d.T, rtol=1e-12, atol=1e-12)
    many = {
        "omnidrive Layout.to_wheel_speeds(V)": once(lambda: layout.to_wheel_speeds(big), repeats),
        "numpy V @ D.T": once(lambda: big @ d.T, repeats),
        "read the twists (V.sum())": once(lambda: big.sum(), repeats),
        "write fresh wheel speeds (np.ones((k, 4)))": once(lambda: np.ones((rows, 4)), repeats),
    }
    floor = many["read the twists (V.sum())"]["median"] + many["write fresh wheel speeds (np.ones((k, 4)))"]["median"]
    ours = many["omnidrive Layout.to_wheel_speeds(V)"]["median"]
    print(f"\n2. {rows:,} twists to wheel speeds ({big.nbytes / 1e6:.0f} MB in, {got.nbytes / 1e6:.0f} MB out):")
    for name, s in many.items():
        print(f"   {name:<72} {fmt(s, 'ms')}")
    print(f"   numpy V @ D.T / omnidrive: {many['numpy V @ D.T']['median'] / ours:.2f}; omnidrive / bytes floor "
          f"(read + write, {floor * 1e3:.3f} ms): {ours / floor:.2f}")
    results["many_twists"] = many
    results["many_twists_floor_s"] = floor

    # 3. Simulation batch.
    base = od.default_scenario(demo=False)
    base["sim"]["duration"] = duration
    base["command"]["segment"] = [{"duration": duration, "vx": 1.0, "vy": 0.2, "omega": 0.5, "frame": "body"}]
    masses = [2.0 + 1.5 * k / variants for k in range(variants)]
    sims = {
        "omnidrive simulate_batch": once(lambda: od.simulate_batch(base, [{"robot.mass": m} for m in masses]),
                                         max(3, repeats // 5)),
        "Python loop of simulate": once(lambda: [od.simulate(od.apply_overrides(base, {"robot.mass": m})) for m in masses],
                                        max(3, repeats // 5)),
    }
    print(f"\n3. {variants} variants of a {duration} s scenario (1 kHz controller):")
    for name, s in sims.items():
        print(f"   {name:<72} {fmt(s, 's')}")
    print(f"   loop / batch: {sims['Python loop of simulate']['median'] / sims['omnidrive simulate_batch']['median']:.2f}")
    results["simulate_batch"] = sims

    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
