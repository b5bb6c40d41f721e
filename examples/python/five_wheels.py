"""A custom five-wheel robot: its layout analysed (coupling matrix, capability by direction,
which wheel slips), then simulated driving a circle.

    python examples/python/five_wheels.py [--duration S]
"""

from __future__ import annotations

import argparse

import numpy as np

import omnidrive as od

p = argparse.ArgumentParser(description="Analyse and simulate a five-wheel robot.")
p.add_argument("--duration", type=float, default=4.0, help="simulated seconds")
args = p.parse_args()

# Five omni wheels 0.12 m from the centre at uneven angles (degrees by the _deg keyword).
layout = od.Layout(axis_angles_deg=[0, 60, 140, 220, 300], distances=0.12)
print(layout)
print("D (wheel speeds = D twist):")
print(layout.D.round(4))

# Capability: how many motors' worth of force, and how fast, in each direction of travel.
for d in (0, 45, 90, 180):
    motors = layout.effective_motors(direction_deg=d)
    top = layout.top_speed(direction_deg=d, max_wheel_speed=2.0)
    print(f"direction {d:3d} deg: {motors:.3f} effective motors, top speed {top:.3f} m/s")

# With five wheels the slip residual P m has two dimensions: enough to say which wheel slips.
m = layout.to_wheel_speeds([1.0, 0.0, 0.5])
m[3] += 0.2  # wheel 3 spins 0.2 m/s faster than the motion
residual = layout.slip_residual(m)
columns = layout.P / np.linalg.norm(layout.P, axis=0)
print(f"slip residual {np.linalg.norm(residual):.4f} m/s, slipping wheel: {int(np.argmax(np.abs(columns.T @ residual)))}")

# The same robot in the simulator: 0.8 m/s forward while turning at 1 rad/s (a circle of 0.8 m).
robot = od.Robot(layout, mass=3.0, alpha=0.5)
segment = {"duration": args.duration, "vx": 0.8, "omega": 1.0}
result = od.simulate(od.scenario_for(robot, overrides={"sim.duration": args.duration, "command.segment": [segment]}))
print(result)
x, y, heading = (float(result.log[c][-1]) for c in ("x", "y", "heading"))
print(f"final pose: x {x:.3f} m, y {y:.3f} m, heading {heading:.3f} rad")
