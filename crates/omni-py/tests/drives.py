"""Shared test inputs: the driving sequences the Rust tests use too."""

from __future__ import annotations

import math


def calibration_drive() -> list[dict[str, float]]:
    """Eight directions at 0.8 m/s with slow turns, three rounds, then turning on the spot
    (the drive of crates/omni-sim/tests/calibration.rs, 80 s)."""
    segs = []
    for k in range(24):
        rnd = k // 8
        a = k * math.pi / 4 + rnd * 0.4
        turn = 1.0 if k % 2 == rnd % 2 else -1.0
        segs.append({"duration": 2.5, "vx": 0.8 * math.cos(a), "vy": 0.8 * math.sin(a), "omega": turn})
        segs.append({"duration": 0.5, "vx": 0.0, "vy": 0.0, "omega": 0.0})
    segs += [{"duration": 4.0, "vx": 0.0, "vy": 0.0, "omega": 3.0}, {"duration": 4.0, "vx": 0.0, "vy": 0.0, "omega": -3.0}]
    return segs
