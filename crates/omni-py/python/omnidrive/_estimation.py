"""Estimation on simulated runs: the pose estimator over a run's log, the wheel-geometry
calibration of a run or of a robot's logged arrays, and the wiring self-test in the
simulator with its analysis from a log."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, fields
from typing import Any, NoReturn

import numpy as np
import numpy.typing as npt

from . import _core
from ._core import Layout, PoseEstimator
from ._frames import Kind, frame
from ._sim import (
    FloatArray,
    ScenarioLike,
    SimResult,
    _resolve,
    _same,
    apply_overrides,
    default_scenario,
    scenario_for,
    simulate,
)
from .errors import CalibrationWarning, ScenarioError, ShapeError

__all__ = [
    "CalibrationFit",
    "scenario_layout",
    "EstimatedPath",
    "RobotLog",
    "WiringReport",
    "analyse_wiring",
    "calibrate",
    "estimate",
    "wiring_self_test",
]


def scenario_layout(scenario: ScenarioLike) -> Layout:
    """The :class:`Layout` a scenario's robot runs with: the firmware's nominal geometry (a
    TOML path, a shipped scenario's name, a dict or None for the demo), as a list of wheels
    (``kind == "from_wheels"``). A ``robot.mismatch`` is the plant's, not the firmware's: it is
    not in this layout, which is what :func:`calibrate` and :class:`PoseEstimator` need."""
    return _core._scenario_layout_of(json.dumps(_resolve(scenario)))


class _ValueEq:
    """``==`` field by field, arrays element by element (NaN equal to NaN, as in
    ``SimResult ==``); not hashable, since the arrays could change."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        for f in fields(self):  # type: ignore[arg-type]
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                a, b = np.asarray(a), np.asarray(b)
                nan = a.dtype.kind in "fc" and b.dtype.kind in "fc"
                if not np.array_equal(a, b, equal_nan=nan):
                    return False
            elif not _same(a, b):
                return False
        return True

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class EstimatedPath(_ValueEq):
    """The pose estimate after every sample: x, y, heading (k,) and the covariance of (x, y,
    heading) (k, 3, 3); ``t`` (k,) the samples' times. ``==`` compares the arrays by value."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    heading: FloatArray
    covariance: FloatArray


@dataclass(frozen=True, eq=False)
class RobotLog(_ValueEq):
    """A robot's log as :func:`estimate`, :func:`calibrate` and :func:`analyse_wiring` take it
    (:func:`omnidrive.ros2.read_bag` reads one from a ROS 2 bag), in omnidrive's frames and
    units (x forward, y left, counter-clockwise positive; rim speeds in m/s along each wheel's
    drive direction) and in the timing of omni-sim's log (``examples/python/robot_log.py``):

    - ``t`` (k,) s: row k's time, the end of the tick whose start read sample k (the next
      sample's stamp; the last row one tick after its stamp);
    - ``stamps`` (k,) s: when sample k was read (the joint state's header stamp);
    - ``wheel_speeds`` (k, n) m/s, the layout's wheel order (NaN: not measured);
    - ``gyro`` (k,) rad/s, the yaw rate at ``stamps`` (NaN: none), or None (no IMU);
    - ``fixes`` (m, 5) rows (t_arrival, x, y, heading, age), m and rad: each delivered on the
      row with ``t == t_arrival``, captured ``age`` s before that row's sample was read;
    - ``fix_std`` (m, 3): each fix's standard deviations of x, y (m) and heading (rad);
    - ``odometry`` (p, 4) rows (stamp, x, y, heading) of a recorded odometry topic, or None;
    - ``layout``: the robot's nominal :class:`Layout`; ``topics``: which topic gave what.

    Which instant a row stands for: ``t[k]`` is when row k's tick ends, but the estimate
    (:func:`estimate`, its rows labelled ``t``) has integrated the motion only up to when
    sample k was read, ``stamps[k]``: it lags ``t`` by up to one joint-state period. Measured
    on a robot driving straight at 1 m/s with joint states at 50 Hz and motion-capture fixes
    (``tests/test_rosbag.py``): the estimate is 18.5 mm behind the pose at ``t`` on average
    (13.0 to 24.2 mm), 1.5 mm from the pose at ``stamps`` (7.0 mm at worst). Compare an
    estimate with another signal at ``stamps``.

    ``==`` compares every field, the arrays by value."""

    t: FloatArray
    stamps: FloatArray
    wheel_speeds: FloatArray
    gyro: FloatArray | None
    fixes: FloatArray
    fix_std: FloatArray
    odometry: FloatArray | None
    layout: Layout
    topics: dict[str, str]

    def to_dataframe(self, kind: Kind = "pandas") -> Any:
        """The samples as a DataFrame: one row per joint state read, float64 columns ``t``
        and ``stamp`` (s: :attr:`t` and :attr:`stamps`), ``wheel_speed_0`` ...
        ``wheel_speed_{n-1}`` (m/s, the layout's order; NaN: dropped) and, with an IMU,
        ``gyro`` (rad/s; NaN: none), the values exactly the log's (a copy). The fixes and the
        odometry have rows of their own (:attr:`fixes`, :attr:`odometry`) and are not in it.

        ``kind``: ``"pandas"`` or ``"polars"``, as :meth:`SimResult.to_dataframe`."""
        columns = {"t": np.array(self.t, dtype=np.float64), "stamp": np.array(self.stamps, dtype=np.float64)}
        speeds = np.asarray(self.wheel_speeds, dtype=np.float64)
        for i in range(speeds.shape[1]):
            columns[f"wheel_speed_{i}"] = speeds[:, i].copy()
        if self.gyro is not None:
            columns["gyro"] = np.array(self.gyro, dtype=np.float64)
        return frame(columns, kind, "RobotLog.to_dataframe")

    @property
    def fix_rows(self) -> FloatArray:
        """The fixes with their own standard deviations, (m, 7) rows (t_arrival, x, y, heading,
        age, position_std, heading_std) as :meth:`PoseEstimator.run` takes them: the
        estimator knows one position std per fix, here the larger of the fix's x and y ones,
        so that no fix is trusted more than its covariance says. (m, 7) with m = 0 without
        fixes."""
        std = np.asarray(self.fix_std, dtype=float).reshape(-1, 3)
        position = np.maximum(std[:, 0], std[:, 1])
        return np.column_stack([np.asarray(self.fixes, dtype=float).reshape(-1, 5), position, std[:, 2]])


def _log_fixes(log: dict[str, FloatArray]) -> FloatArray | None:
    px = np.asarray(log.get("pose_meas_x", []), dtype=float)
    seen = np.isfinite(px)
    if not seen.any():
        return None
    cols = [log["t"], log["pose_meas_x"], log["pose_meas_y"], log["pose_meas_heading"], log["pose_meas_age"]]
    return np.stack([np.asarray(c, dtype=float)[seen] for c in cols], axis=1)


def estimate(
    result: SimResult | RobotLog,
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
    rate are left out by the estimator, which still uses the rest and the time.

    A :class:`RobotLog` (a robot's bag, :func:`omnidrive.ros2.read_bag`) takes the same path
    with its layout and arrays, each fix with its own standard deviations
    (:attr:`RobotLog.fix_rows`: one fix with a large covariance is trusted little, the
    others as much as theirs say)."""
    if isinstance(result, RobotLog):
        est = PoseEstimator(result.layout, **settings)
        g = result.gyro if gyro else None
        use = fixes and len(result.fixes) > 0
        out = est.run(result.t, result.wheel_speeds, g, result.fix_rows if use else None)
        return EstimatedPath(result.t, *out)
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


@dataclass(frozen=True, eq=False)
class CalibrationFit(_ValueEq):
    """The wheel-geometry calibration of a log (omni-sim's ``calibrate``): the layout with the
    drive directions corrected, each wheel's radius scale (multiply the nominal radius by
    it) and drive-angle offset (rad) with their standard deviations (the fit's uncertainty,
    from its residuals), and the reference windows formed and used (the others saw slip or
    too little motion). ``==`` compares every field, the arrays by value."""

    layout: Layout
    radius_scales: FloatArray
    angle_offsets: FloatArray
    radius_std: FloatArray
    angle_std: FloatArray
    windows: int
    used: int

    def __str__(self) -> str:
        """The fit as a person reads it: the windows used, then per wheel its radius change
        and drive-angle offset with their standard deviations, then the corrected layout."""
        lines = [f"{self.used} of {self.windows} windows used"]
        for k in range(self.layout.n):
            lines.append(
                f"wheel {k}: radius {100 * (self.radius_scales[k] - 1):+.2f} % (std {100 * self.radius_std[k]:.2f} %), "
                f"drive angle {np.degrees(self.angle_offsets[k]):+.2f} deg (std {np.degrees(self.angle_std[k]):.2f} deg)"
            )
        lines.append(f"corrected layout: {self.layout}")
        return "\n".join(lines)


def _real(value: Any, name: str) -> float:
    """A real number argument, or a :class:`ShapeError` naming it."""
    if isinstance(value, (bool, str, bytes)):
        raise ShapeError(f"{name}: expected a real number, got {type(value).__name__} {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ShapeError(f"{name}: expected a real number, got {type(value).__name__} {value!r}") from None


def _source_name(source: object) -> str:
    return "SimResult's log" if isinstance(source, SimResult) else type(source).__name__


def _no_arrays(what: str, source: object, **arrays: Any) -> None:
    given = [name for name, a in arrays.items() if a is not None]
    if given:
        raise ShapeError(
            f"{', '.join(given)}: {what} takes them from the {_source_name(source)}"
            " (pass a Layout or a scenario to give arrays)"
        )


def _missing(source: str, **arrays: Any) -> NoReturn:
    missing = [name for name, a in arrays.items() if a is None]
    raise ShapeError(f"{', '.join(missing)}: required with {source} (the arrays of the robot's log)")


def calibrate(
    source: SimResult | Layout | RobotLog,
    window: float = 1.0,
    *,
    t: npt.ArrayLike | None = None,
    wheel_speeds: npt.ArrayLike | None = None,
    fixes: npt.ArrayLike | None = None,
    slipping: npt.ArrayLike | None = None,
) -> CalibrationFit:
    """Fits each wheel's radius scale and drive-angle offset, the pose sensor's frames over
    windows of ``window`` s as the reference (omni-sim's offline calibration: omni-core's
    ``ReferenceWindow`` and ``WheelCalibration`` fed the samples in time order).

    ``source`` is a :class:`SimResult` (the nominal geometry is its scenario's; its log must
    hold every tick, ``sim.log_every = 1``, and the run needs the pose sensor), or the nominal
    :class:`Layout` of a robot whose log is given as arrays:

    - ``t`` (k,) s, finite and strictly increasing: row k's time, the end of its tick;
    - ``wheel_speeds`` (k, n) m/s, the measured rim speeds, n the layout's wheels: row k's
      were read when its tick started, so they are the mean over the tick before, which
      ended at ``t[k] - (t[k] - t[k-1])`` (the first tick as long as the second). This is how
      omni-sim logs ``measured_k``; a log stamping each sample when the encoders were read
      should add one tick to ``t``. NaN marks a dropped sample (it restarts the window);
    - ``fixes`` (m, 5) rows (t_arrival, x, y, heading, age), m and rad, as
      :meth:`PoseEstimator.run` takes them: each is delivered on the first row ``j`` with
      ``t[j] >= t_arrival`` and was captured ``age`` s before that row's wheel sample;
    - ``slipping`` (k,) bools, or numbers (above 0.5: slipping, as the log's ``slip_flag``
      column holds them), the slip monitor's flags (None: never): a window that saw a
      flag is not used.

    A SimResult's log gives exactly these arrays (``t``, ``measured_k``, its pose-sensor frames
    with ``t`` as their arrival, ``slip_flag``) and takes the same path.
    A :class:`RobotLog` (a robot's bag, :func:`omnidrive.ros2.read_bag`) gives its layout and
    these arrays too (a bag has no slip flags: give ``slipping`` with it, or none are used).

    Warns (:class:`~omnidrive.CalibrationWarning`) when the fit cannot be trusted: fewer than
    two windows per wheel were used, or a wheel's standard deviation exceeds both its
    correction and the tolerance (0.5 % of the radius, 0.5 degree of angle).

    Raises :class:`ShapeError` for a wrong shape (``wheel_speeds`` not (k, n)), NaN in ``t``
    or the fixes, a non-increasing ``t``, a missing array; :class:`ScenarioError` without
    frames, when no window could be used, for a bad ``window`` or a run not logged every
    tick (all ``ValueError``)."""
    w = _real(window, "window")
    if isinstance(source, SimResult):
        _no_arrays("calibrate", source, t=t, wheel_speeds=wheel_speeds, fixes=fixes, slipping=slipping)
        out = _core._calibrate_log(json.dumps(source.scenario), source.log, w)
    elif isinstance(source, Layout):
        if t is None or wheel_speeds is None or fixes is None:
            _missing("a Layout", t=t, wheel_speeds=wheel_speeds, fixes=fixes)
        out = _core._calibrate(source, t, wheel_speeds, fixes, slipping, w)
    elif isinstance(source, RobotLog):
        _no_arrays("calibrate", source, t=t, wheel_speeds=wheel_speeds, fixes=fixes)
        out = _core._calibrate(source.layout, source.t, source.wheel_speeds, source.fixes, slipping, w)
    else:
        raise ScenarioError(f"source: expected an omnidrive.SimResult or Layout, or a RobotLog, got {type(source).__name__}")
    layout, scales, offsets, rstd, astd, windows, used = out
    fit = CalibrationFit(
        layout, np.asarray(scales), np.asarray(offsets), np.asarray(rstd), np.asarray(astd), windows, used
    )
    _warn_if_untrustworthy(fit)
    return fit


#: A calibration is trusted with at least this many windows used per wheel (each window gives
#: three equations, each wheel has two unknowns: three times as many equations as unknowns).
MIN_WINDOWS_PER_WHEEL = 2
#: The tolerances below which a standard deviation is always acceptable: 0.5 % of the radius,
#: 0.5 degree of drive angle (what the shipped calibration drive is checked to within).
RADIUS_TOLERANCE = 0.005
ANGLE_TOLERANCE = math.radians(0.5)


def _warn_if_untrustworthy(fit: CalibrationFit) -> None:
    """A :class:`CalibrationWarning` when too few windows were used, or a wheel's standard
    deviation exceeds both its correction and the tolerance (the fit cannot tell the
    correction from zero)."""
    n = len(fit.radius_scales)
    problems = []
    if fit.used < MIN_WINDOWS_PER_WHEEL * n:
        problems.append(f"{fit.used} of {fit.windows} windows used (at least {MIN_WINDOWS_PER_WHEEL * n} needed)")
    radius = np.flatnonzero(fit.radius_std > np.maximum(np.abs(fit.radius_scales - 1.0), RADIUS_TOLERANCE))
    angle = np.flatnonzero(fit.angle_std > np.maximum(np.abs(fit.angle_offsets), ANGLE_TOLERANCE))
    for what, wheels, std in (("radius", radius, fit.radius_std), ("angle", angle, fit.angle_std)):
        if len(wheels):
            shown = ", ".join(f"{k} ({std[k]:.3g})" for k in wheels)
            problems.append(f"the {what} uncertainty of wheel(s) {shown} exceeds the correction and the tolerance")
    if problems:
        warnings.warn(
            "calibrate: the fit cannot be trusted: " + "; ".join(problems)
            + ". Drive in every direction and turn, as scenarios/calibration_drive.toml does.",
            CalibrationWarning,
            stacklevel=3,
        )


@dataclass(frozen=True)
class WiringReport:
    """The wiring self-test's verdict: ``fault`` one of "Consistent", "InvertedMotor",
    "InvertedEncoder", "InvertedMotorAndEncoder", "SwappedWheels", "SwappedMotors",
    "SwappedEncoders"; ``wheels`` the wheel (or the two) it names (0-based); the runner-up
    fault and its wheels; the verdict's misfit (its unexplained share of the measurements, 0
    is a perfect fit) and the margin (the runner-up's misfit over the verdict's: above 3 is
    clear, near 1 the two cannot be told apart); ``verdict`` the same as one line of text
    (the summary's ``wiring``)."""

    fault: str
    wheels: tuple[int, ...]
    runner_up: str
    runner_up_wheels: tuple[int, ...]
    misfit: float
    margin: float
    verdict: str

    @property
    def consistent(self) -> bool:
        """True when the wiring is as configured."""
        return self.fault == "Consistent"


def _wiring_report(
    fault: str, wheels: Any, runner_up: str, runner_up_wheels: Any, misfit: float, margin: float, verdict: str
) -> WiringReport:
    return WiringReport(
        fault=str(fault),
        wheels=tuple(int(w) for w in wheels),
        runner_up=str(runner_up),
        runner_up_wheels=tuple(int(w) for w in runner_up_wheels),
        misfit=float(misfit),
        margin=float(margin),
        verdict=str(verdict),
    )


def wiring_self_test(scenario: ScenarioLike = None, **overrides: Any) -> WiringReport:
    """Runs the firmware's wiring self-test (omni-core's ``WiringTest``) in the simulator on a
    scenario's robot, with dotted-key ``overrides`` (``**{"robot.wiring.swapped_wheels": [0,
    1]}``: the faults to plant), and returns its report (from the summary's ``wiring_*``
    keys). The run lasts the self-test only (0.6 s a wheel)."""
    s = default_scenario(demo=False) if scenario is None else _resolve(scenario)
    n = scenario_layout(s).n
    s = apply_overrides(s, {"sim.duration": 0.6 * n + 0.05, **overrides, "command.self_test": True})
    summary = simulate(s).summary
    if summary.get("wiring_fault") is None:
        raise ScenarioError("the wiring self-test did not finish (sim.duration too short?)")
    return _wiring_report(
        summary["wiring_fault"],
        summary["wiring_wheels"],
        summary["wiring_runner_up"],
        summary["wiring_runner_up_wheels"],
        summary["wiring_misfit"],
        summary["wiring_margin"],
        summary["wiring"],
    )


def analyse_wiring(
    source: SimResult | RobotLog | ScenarioLike,
    *,
    scenario: ScenarioLike = None,
    t: npt.ArrayLike | None = None,
    wheel_speeds: npt.ArrayLike | None = None,
    gyro: npt.ArrayLike | None = None,
    fixes: npt.ArrayLike | None = None,
) -> WiringReport:
    """The wiring self-test's verdict from a log: the measurements the firmware saw replayed
    through a fresh omni-core ``WiringTest`` (omni-sim's ``wiring::analyse_samples``), built
    as the firmware builds it, so a simulated self-test's analysis equals the verdict its
    firmware gave.

    ``source`` is a :class:`SimResult` of a run that started with the self-test
    (``command.self_test``, logged every tick), or the scenario (path, dict; None: the
    default robot) describing the robot whose self-test log is given as arrays. The analysis
    needs the robot's model as the firmware has it (layout, mass and inertia, the motors'
    voltage model and the traction limits that set the pushes, the controller's rate that
    times them), which a scenario holds; the arrays:

    - ``t`` (k,) s, strictly increasing, and ``wheel_speeds`` (k, n) m/s, one row per
      firmware tick from the start of the test, with the timing of :func:`calibrate` (the
      test counts time in ticks of ``1 / controller.rate_hz`` s, as the firmware does; ``t``
      only places the frames);
    - ``gyro`` (k,) rad/s or None (no gyro; NaN: not measured, and a push with one leaves
      the gyro out of its fit);
    - ``fixes`` (m, 5) rows (t_arrival, x, y, heading, age) or None (no pose sensor: swaps
      are then not reliably named); the newest frame of a row is the firmware's pose.

    A :class:`RobotLog` (a robot's bag, :func:`omnidrive.ros2.read_bag`) gives these arrays,
    and ``scenario`` (None: the default robot) the model, with the log's layout in place of
    the scenario's (:func:`scenario_for`).

    Raises :class:`ScenarioError` for a run without the self-test, one not logged every tick,
    or a log that ends before the test is done; :class:`ShapeError` for wrong shapes or
    values of the arrays (all ``ValueError``)."""
    if isinstance(source, SimResult):
        _no_arrays("analyse_wiring", source, t=t, wheel_speeds=wheel_speeds, gyro=gyro, fixes=fixes)
        out = _core._analyse_wiring_log(json.dumps(source.scenario), source.log)
    elif isinstance(source, RobotLog):
        _no_arrays("analyse_wiring", source, t=t, wheel_speeds=wheel_speeds, gyro=gyro, fixes=fixes)
        model = scenario_for(source.layout, base=default_scenario(demo=False) if scenario is None else scenario)
        fixes_or_none = source.fixes if len(source.fixes) else None
        out = _core._analyse_wiring(json.dumps(model), source.t, source.wheel_speeds, source.gyro, fixes_or_none)
    else:
        if scenario is not None:
            raise ScenarioError("scenario: only with a RobotLog (the scenario is the source otherwise)")
        if t is None or wheel_speeds is None:
            _missing("a scenario", t=t, wheel_speeds=wheel_speeds)
        s = default_scenario(demo=False) if source is None else _resolve(source)
        out = _core._analyse_wiring(json.dumps(s), t, wheel_speeds, gyro, fixes)
    return _wiring_report(*out)
