"""omnidrive: analysis, simulation and plots for robots with omnidirectional wheels.

The Python face of omni-core (coupling matrices, pseudoinverses, slip check, capability
analysis, odometry, the firmware controller) and omni-sim (the planar simulator). Frames:
x forward, y left, counter-clockwise positive; twists (vx, vy, omega) in m/s and rad/s;
wheel speeds are rim speeds in m/s; angles in radians; wheels numbered from 0. Every
per-sample function takes one sample or a batch (``(k, 3)`` twists, ``(k, n)`` wheel
speeds) of any real array-like and returns the matching shape. Every error is an
:class:`OmniError` (bad values also ``ValueError``).

>>> import numpy as np, omnidrive
>>> robot = omnidrive.Layout.symmetric4(np.radians(30), robot_radius=0.08)
>>> robot.to_wheel_speeds([1.0, 0.0, 0.0]).round(3)
array([ 0.866, -0.866, -0.866,  0.866])
"""

from ._core import Controller, Layout, Odometry, Planner, PoseEstimator, Robot, StepResult, Trajectory, integrate_odometry
from ._estimation import (
    CalibrationFit,
    EstimatedPath,
    RobotLog,
    WiringReport,
    analyse_wiring,
    calibrate,
    estimate,
    scenario_layout,
    wiring_self_test,
)
from ._core import __version__ as __version__
from ._faults import Faults
from ._frames import summaries_to_dataframe
from ._motion import plan
from ._sim import (
    Replay,
    Scenario,
    SimResult,
    apply_overrides,
    default_scenario,
    fig10,
    load_scenario,
    scenario_for,
    scenarios,
    simulate,
    simulate_batch,
)
from ._units import rim_speed, wheel_angular_speed
from .errors import (
    BagError,
    BagNotFoundError,
    BagWarning,
    CalibrationWarning,
    ControllerError,
    InternalError,
    LayoutError,
    MissingDependencyError,
    NumericOverflowError,
    OmniError,
    OutputError,
    ParamsNotFoundError,
    PlanningError,
    ScenarioError,
    ScenarioNotFoundError,
    ShapeError,
    UnitWarning,
)

__all__ = [
    "BagError",
    "BagNotFoundError",
    "BagWarning",
    "CalibrationFit",
    "CalibrationWarning",
    "Controller",
    "ControllerError",
    "EstimatedPath",
    "Faults",
    "InternalError",
    "Layout",
    "LayoutError",
    "MissingDependencyError",
    "NumericOverflowError",
    "Odometry",
    "OmniError",
    "OutputError",
    "ParamsNotFoundError",
    "Planner",
    "PlanningError",
    "PoseEstimator",
    "Replay",
    "Robot",
    "RobotLog",
    "Scenario",
    "ScenarioError",
    "ScenarioNotFoundError",
    "ShapeError",
    "SimResult",
    "StepResult",
    "Trajectory",
    "UnitWarning",
    "WiringReport",
    "analyse_wiring",
    "apply_overrides",
    "calibrate",
    "default_scenario",
    "estimate",
    "fig10",
    "integrate_odometry",
    "load_scenario",
    "plan",
    "rim_speed",
    "scenario_for",
    "scenario_layout",
    "scenarios",
    "simulate",
    "simulate_batch",
    "summaries_to_dataframe",
    "wheel_angular_speed",
    "wiring_self_test",
]
