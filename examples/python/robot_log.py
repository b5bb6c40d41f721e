"""A robot's log as plain arrays, in one .npz file: what the other examples read, and the
format to save your own robot's log in.

    python examples/python/robot_log.py SCENARIO OUT.npz [--duration S]

writes the log of a simulated run of SCENARIO (a TOML path or a shipped scenario's name) as
the robot's firmware saw it, standing in for a real robot's. The arrays (k ticks, n wheels):

- ``t`` (k,) s: each tick's time, at its end;
- ``wheel_speeds`` (k, n) m/s: the measured rim speeds (encoder counts times the wheel's
  circumference per count, over the tick), read when the tick started; NaN: not measured;
- ``gyro`` (k,) rad/s: the gyro's rate (NaN: none);
- ``fixes`` (m, 5): the pose sensor's frames (t_arrival, x, y, heading, age), m and rad;
- ``slipping`` (k,) bools: the slip monitor's flags;
- ``truth`` (k, 3) (x, y, heading): only a simulation has it, for checking the results.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

import omnidrive as od


def arrays(result: od.SimResult) -> dict[str, Any]:
    """The log of a run as the robot's arrays (the format above)."""
    log = result.log
    seen = np.isfinite(log["pose_meas_x"])
    frames = ("t", "pose_meas_x", "pose_meas_y", "pose_meas_heading", "pose_meas_age")
    return {
        "t": log["t"],
        "wheel_speeds": result.wheel("measured"),
        "gyro": log["gyro"],
        "fixes": np.stack([log[c][seen] for c in frames], axis=1),
        "slipping": log["slip_flag"] > 0.5,
        "truth": np.stack([log["x"], log["y"], log["heading"]], axis=1),
    }


def save(result: od.SimResult, path: str) -> None:
    np.savez_compressed(path, **arrays(result))


def load(path: str) -> dict[str, np.ndarray]:
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


def main() -> None:
    p = argparse.ArgumentParser(description="Write a simulated robot's log as arrays (.npz).")
    p.add_argument("scenario", help="a TOML path or a shipped scenario's name (omnidrive.scenarios())")
    p.add_argument("out", help="the .npz file to write")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    args = p.parse_args()
    overrides = {} if args.duration is None else {"sim.duration": args.duration}
    result = od.simulate(od.apply_overrides(args.scenario, overrides))
    save(result, args.out)
    print(f"wrote {args.out}: {len(result.log['t'])} ticks of {result.n} wheels")


if __name__ == "__main__":
    main()
