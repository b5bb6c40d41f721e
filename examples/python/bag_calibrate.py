"""Wheel calibration from a ROS 2 bag: a simulated calibration drive recorded as a rosbag2
(SimResult.to_rosbag), read back with omnidrive.ros2.read_bag as a robot's bag would be, and
each wheel's radius scale and drive-angle offset fitted against its pose fixes.

    python examples/python/bag_calibrate.py [--bag FOLDER] [--duration S]

FOLDER (default ``calibration_bag``, a new folder) receives the bag of the shipped
``calibration_drive`` (wheel radii +3, -2, +1 and -3 % off, drive angles +2, -1.5, +0.5 and
-2 degrees) simulated for S seconds (default 24: its first round, eight directions; the whole
drive is 80 s and a 220 MB bag). Needs ``rosbags`` (omnidrive's ``ros2`` extra).

A bag has no slip flags of omnidrive's own: this one's ``/diagnostics`` topic carries the
slip monitor's (status ``omni/slip``, written on every change), read here with rosbags and
given to calibrate, which leaves out the windows that saw slip. For your robot's bag, give
``read_bag`` its drive controller's parameters (``params="controllers.yaml"``) and its pose
topic, and its slip flags if it records any.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

import omnidrive as od
from omnidrive import ros2


def slip_flags(bag: Path, t: np.ndarray, tick: float) -> np.ndarray:
    """The slip monitor's flag at each row time ``t`` (s): the last ``omni/slip`` status at or
    before it (half a tick of slack for the nanosecond rounding of the stamps)."""
    stamps, flags = [], []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for c, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, c.msgtype)
            for status in msg.status:
                if status.name == "omni/slip":
                    values = {kv.key: kv.value for kv in status.values}
                    stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                    flags.append(float(values["slip_flag"]) > 0.5)
    last = np.searchsorted(np.asarray(stamps), t + tick / 2, side="right") - 1
    return np.where(last >= 0, np.asarray(flags)[np.maximum(last, 0)], False)


p = argparse.ArgumentParser(description="Calibrate a robot's wheels from a ROS 2 bag of a simulated drive.")
p.add_argument("--bag", default="calibration_bag", help="the bag folder to write (must not exist)")
p.add_argument("--duration", type=float, default=24.0, help="simulated seconds of the calibration drive")
args = p.parse_args()

scenario = od.apply_overrides("calibration_drive", {"sim.duration": args.duration})
run = od.simulate(scenario)
bag = Path(args.bag)
run.to_rosbag(bag)
print(f"wrote {bag}: {len(run.log['t'])} ticks")

layout = od.scenario_layout(run.scenario)  # the nominal geometry the firmware uses
log = ros2.read_bag(bag, layout=layout, joints=[f"wheel_{i}" for i in range(run.n)],
                    wheel_radius=run.scenario["robot"]["wheel_radius"], pose="/pose")
print(f"read {len(log.t)} joint states, {len(log.fixes)} pose fixes")
slipping = slip_flags(bag, log.t, 1.0 / run.scenario["controller"]["rate_hz"])
print(f"slip flags from /diagnostics: {int(slipping.sum())} of {len(slipping)} rows")

fit = od.calibrate(log, window=1.0, slipping=slipping)
print(fit)
