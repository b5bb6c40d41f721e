"""Estimation on simulated runs: the pose estimator over a run's log, the wheel-geometry
calibration of a run, and the wiring self-test in the simulator."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from ._core import Layout, PoseEstimator
from ._sim import FloatArray, ScenarioLike, SimResult, _resolve, apply_overrides, default_scenario, simulate
from .errors import ScenarioError

__all__ = ["CalibrationFit", "EstimatedPath", "WiringReport", "calibrate", "estimate", "wiring_self_test"]


def scenario_layout(scenario: ScenarioLike) -> Layout:
    """The layout a scenario's robot runs with (the firmware's nominal geometry)."""
    return _core._scenario_layout_of(json.dumps(_resolve(scenario)))


@dataclass(frozen=True)
class EstimatedPath:
    """The pose estimate after every sample: x, y, heading (k,) and the covariance of (x, y,
    heading) (k, 3, 3); ``t`` (k,) the samples' times."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    heading: FloatArray
    covariance: FloatArray


def _log_fixes(log: dict[str, FloatArray]) -> FloatArray | None:
    px = np.asarray(log.get("pose_meas_x", []), dtype=float)
    seen = np.isfinite(px)
    if not seen.any():
        return None
    cols = [log["t"], log["pose_meas_x"], log["pose_meas_y"], log["pose_meas_heading"], log["pose_meas_age"]]
    return np.stack([np.asarray(c, dtype=float)[seen] for c in cols], axis=1)


def estimate(
    result: SimResult,
    *,
    gyro: bool = True,
    fixes: bool = True,
    **settings: float,
) -> EstimatedPath:
    """Runs a fresh :class:`PoseEstimator` over a simulated run's log as the robot's firmware
    would: the rim speeds it measured (``measured_k``), its gyro (when the run had one and
    ``gyro``) and the pose sensor's frames with their age (when ``fixes``, with the sensor's
    noise as their standard deviations). ``settings`` override the estimator's
    (:attr:`PoseEstimator.DEFAULTS`). The log must hold every tick (``sim.log_every = 1``);
    dropped samples (NaN rim speeds, the ``dropped_sample`` fault) and ticks without a gyro
    rate are left out by the estimator, which still uses the rest and the time."""
    log = result.log
    layout = scenario_layout(result.scenario)
    est = PoseEstimator(layout, **settings)
    t = np.asarray(log["t"], dtype=float)
    speeds = result.wheel("measured")
    g = np.asarray(log.get("gyro", np.full(len(t), np.nan)), dtype=float)
    gyro_rates = g if gyro and np.isfinite(g).any() else None
    f = _log_fixes(log) if fixes else None
    pose = result.scenario.get("sensors", {}).get("pose", {})
    position_std = max(float(pose.get("noise_m", 0.0)), 1e-4)
    heading_std = max(np.radians(float(pose.get("noise_deg", 0.0))), 1e-4)
    x, y, h, cov = est.run(t, speeds, gyro_rates, f, position_std=position_std, heading_std=heading_std)
    return EstimatedPath(t, x, y, h, cov)


@dataclass(frozen=True)
class CalibrationFit:
    """The wheel-geometry calibration of a run (omni-sim's ``calibrate``): the layout with the
    drive directions corrected, each wheel's radius scale (multiply the nominal radius by
    it) and drive-angle offset (rad) with their standard deviations, and the reference
    windows formed and used (the others saw slip or too little motion)."""

    layout: Layout
    radius_scales: FloatArray
    angle_offsets: FloatArray
    radius_std: FloatArray
    angle_std: FloatArray
    windows: int
    used: int


def calibrate(result: SimResult, window: float = 1.0) -> CalibrationFit:
    """Fits each wheel's radius scale and drive-angle offset to a run's log, the pose
    sensor's frames over windows of ``window`` s as the reference; the nominal geometry is
    the scenario's. Needs the pose sensor (``sensors.pose``) and a log of every tick; raises
    :class:`ScenarioError` (a ``ValueError``) without frames or when no window could be used."""
    if not isinstance(result, SimResult):
        raise ScenarioError(f"result: expected an omnidrive.SimResult, got {type(result).__name__}")
    layout, scales, offsets, rstd, astd, windows, used = _core._calibrate(
        json.dumps(result.scenario), result.log, float(window)
    )
    return CalibrationFit(
        layout, np.asarray(scales), np.asarray(offsets), np.asarray(rstd), np.asarray(astd), windows, used
    )


_VERDICT = re.compile(r"^(\w+)(?:\(([\d, ]*)\))? \(runner-up (\w+(?:\([\d, ]*\))?), misfit ([^)]+)\)$")


@dataclass(frozen=True)
class WiringReport:
    """The wiring self-test's verdict: ``fault`` one of "Consistent", "InvertedMotor",
    "InvertedEncoder", "InvertedMotorAndEncoder", "SwappedWheels", "SwappedMotors",
    "SwappedEncoders";
    ``wheels`` the wheel (or the two) it names (0-based); the runner-up verdict, the
    verdict's misfit (0 is a perfect fit) and the margin (runner-up's misfit over the
    verdict's: above 3 is clear)."""

    fault: str
    wheels: tuple[int, ...]
    runner_up: str
    misfit: float
    margin: float
    verdict: str

    @property
    def consistent(self) -> bool:
        """True when the wiring is as configured."""
        return self.fault == "Consistent"


def wiring_self_test(scenario: ScenarioLike = None, **overrides: Any) -> WiringReport:
    """Runs the firmware's wiring self-test (omni-core's ``WiringTest``) in the simulator on a
    scenario's robot, with dotted-key ``overrides`` (``**{"robot.wiring.swapped_wheels": [0,
    1]}``: the faults to plant), and returns its report. The run lasts the self-test only
    (0.6 s a wheel)."""
    s = default_scenario(demo=False) if scenario is None else _resolve(scenario)
    n = scenario_layout(s).n
    s = apply_overrides(s, {"sim.duration": 0.6 * n + 0.05, **overrides, "command.self_test": True})
    summary = simulate(s).summary
    text = summary.get("wiring")
    if not isinstance(text, str):
        raise ScenarioError("the wiring self-test did not finish (sim.duration too short?)")
    m = _VERDICT.match(text)
    if m is None:
        raise ScenarioError(f"the wiring self-test's verdict is not understood: {text!r}")
    wheels = tuple(int(w) for w in m.group(2).split(",")) if m.group(2) else ()
    return WiringReport(
        fault=m.group(1),
        wheels=wheels,
        runner_up=m.group(3),
        misfit=float(m.group(4)),
        margin=float(summary.get("wiring_margin", float("nan"))),
        verdict=text,
    )
