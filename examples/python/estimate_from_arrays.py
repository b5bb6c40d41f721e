"""Pose estimation from a robot's own arrays: omni-core's pose estimator (the firmware's)
run over logged wheel speeds, gyro rates and pose-sensor frames.

    python examples/python/estimate_from_arrays.py [--log LOG.npz] [--duration S]

LOG.npz holds the arrays robot_log.py describes (your robot's log); without --log a simulated
run of the radius_mismatch scenario stands in for it, with its true path to compare with.
"""

from __future__ import annotations

import argparse

import numpy as np

import omnidrive as od
import robot_log

p = argparse.ArgumentParser(description="Estimate a robot's path from its logged arrays.")
p.add_argument("--log", default=None, help="the robot's log (.npz, see robot_log.py)")
p.add_argument("--duration", type=float, default=7.0, help="simulated seconds without --log")
args = p.parse_args()

log = robot_log.load(args.log) if args.log else robot_log.arrays(
    od.simulate(od.apply_overrides("radius_mismatch", {"sim.duration": args.duration}))
)
# The robot's nominal geometry: here the paper's symmetric robot, phi = 30 degrees, R = 80 mm.
layout = od.Layout.symmetric4(phi_deg=30, robot_radius=0.08)
estimator = od.PoseEstimator(layout)
x, y, heading, cov = estimator.run(
    log["t"], log["wheel_speeds"], log["gyro"], log["fixes"], position_std=0.002, heading_std_deg=0.5
)
print(f"{len(x)} samples, final pose: x {x[-1]:.4f} m, y {y[-1]:.4f} m, heading {heading[-1]:.4f} rad")
print(f"final position std: {np.sqrt(cov[-1, 0, 0]):.4f} m")
if "truth" in log:
    err = np.hypot(x - log["truth"][:, 0], y - log["truth"][:, 1])
    # Plain wheel odometry from the same arrays, for comparison.
    twists = layout.to_twist(np.nan_to_num(log["wheel_speeds"]))
    odo = od.integrate_odometry(twists, np.diff(log["t"], prepend=0.0))
    odo_err = np.hypot(odo[:, 0] - log["truth"][:, 0], odo[:, 1] - log["truth"][:, 1])
    print(f"position error: estimator rms {np.sqrt(np.mean(err**2)):.4f} m, wheel odometry rms {np.sqrt(np.mean(odo_err**2)):.4f} m")
