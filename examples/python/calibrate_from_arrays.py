"""Wheel calibration from a robot's own arrays: each wheel's radius scale and drive-angle
offset fitted against the pose sensor's frames (omni-sim's offline calibration).

    python examples/python/calibrate_from_arrays.py [--log LOG.npz]

LOG.npz holds the arrays robot_log.py describes, of a drive in every direction with turns
(as scenarios/calibration_drive.toml drives); without --log that shipped drive, simulated on
a robot with wheels +3, -2, +1 and -3 % off in radius, stands in for your robot's log.
"""

from __future__ import annotations

import argparse

import omnidrive as od
import robot_log

p = argparse.ArgumentParser(description="Calibrate a robot's wheels from its logged arrays.")
p.add_argument("--log", default=None, help="the robot's log (.npz, see robot_log.py)")
args = p.parse_args()

log = robot_log.load(args.log) if args.log else robot_log.arrays(od.simulate("calibration_drive"))
layout = od.scenario_layout("calibration_drive")  # the nominal geometry the firmware uses
fit = od.calibrate(layout, t=log["t"], wheel_speeds=log["wheel_speeds"], fixes=log["fixes"], slipping=log["slipping"])
print(fit)
