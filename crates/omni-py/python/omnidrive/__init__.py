"""omnidrive: analysis, simulation and plots for robots with omnidirectional wheels.

The Python face of omni-core (coupling matrices, pseudoinverses, slip check, capability
analysis, the firmware controller) and omni-sim (the planar simulator). Frames: x forward,
y left, counter-clockwise positive; twists (vx, vy, omega) in m/s and rad/s; wheel speeds
are rim speeds in m/s; angles in radians. Every per-sample function takes one sample or a
batch (``(k, 3)`` twists, ``(k, n)`` wheel speeds) and returns the matching shape.

>>> import numpy as np, omnidrive
>>> robot = omnidrive.Layout.symmetric4(np.radians(30), robot_radius=0.08)
>>> robot.to_wheel_speeds([1.0, 0.0, 0.0]).round(3)
array([ 0.866, -0.866, -0.866,  0.866])
"""

from ._layout import Layout, Robot
from ._sim import (
    Controller,
    SimResult,
    apply_overrides,
    default_scenario,
    fig10,
    load_scenario,
    simulate,
    simulate_batch,
)
from .errors import LayoutError, OmniError, ScenarioError, ShapeError

__all__ = [
    "Controller",
    "Layout",
    "LayoutError",
    "OmniError",
    "Robot",
    "ScenarioError",
    "ShapeError",
    "SimResult",
    "apply_overrides",
    "default_scenario",
    "fig10",
    "load_scenario",
    "simulate",
    "simulate_batch",
]
__version__ = "0.1.0"
