"""Scenarios, simulation (one, or many in parallel) and the bridge from analysis to simulation."""

from __future__ import annotations

import copy
import html
import importlib.resources
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Protocol, Sequence, Union

import numpy as np

from . import _core
from ._core import Layout, Robot
from ._frames import Kind, frame
from .errors import ScenarioError, ScenarioNotFoundError, ShapeError
from .tables import log_columns, summary_keys

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
#: A scenario as a dict: the TOML file's tables as nested dicts (see ``scenarios/*.toml``).
Scenario = dict[str, Any]
#: What every function taking a scenario accepts: a TOML path, a dict, or None (the demo).
ScenarioLike = Union[str, "os.PathLike[str]", Mapping[str, Any], None]

#: Summary keys that measure the machine, not the run: left out of ``SimResult ==``.
TIMING_KEYS = ("sim_seconds_per_wall_second",)


class _Future(Protocol):
    def result(self, timeout: float | None = None) -> Any: ...


class Submitter(Protocol):
    """Anything with ``submit(fn, *args)`` returning a future: a
    ``concurrent.futures.Executor`` or a Dask distributed ``Client``."""

    def submit(self, fn: Any, /, *args: Any) -> _Future: ...


def default_scenario(demo: bool = True) -> Scenario:
    """The built-in demo scenario (``demo=False``: the plain default robot standing still),
    with every key."""
    out: Scenario = json.loads(_core.default_scenario(demo))
    return out


def _shipped() -> Any:
    """The folder of the scenarios shipped in the package (``scenarios/*.toml``)."""
    return importlib.resources.files("omnidrive") / "scenarios"


def scenarios() -> list[str]:
    """The names of the scenarios shipped with omnidrive (the repository's ``scenarios/*.toml``,
    package data of the wheel), for :func:`load_scenario` and :func:`simulate`: ``"demo"``,
    ``"calibration_drive"``, ..."""
    folder = _shipped()
    if not folder.is_dir():
        return []
    return sorted(f.name[: -len(".toml")] for f in folder.iterdir() if f.name.endswith(".toml"))


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Reads a TOML scenario file, or a shipped scenario by its name (``"demo"``: one of
    :func:`scenarios`; a name is a string without a folder or a suffix), with every key
    (unknown keys are errors naming their line; a missing file or an unknown name is a
    :class:`~omnidrive.errors.ScenarioNotFoundError`, also a ``FileNotFoundError``)."""
    text = os.fspath(path)
    if isinstance(path, str) and os.sep not in text and "/" not in text and not os.path.splitext(text)[1]:
        names = scenarios()
        if text not in names:
            raise ScenarioNotFoundError(
                2, f"no shipped scenario named {text!r} (shipped: {', '.join(names) or 'none'})", text
            )
        with importlib.resources.as_file(_shipped() / f"{text}.toml") as file:
            text = os.fspath(file)
            out: Scenario = json.loads(_core.load_scenario(text))
        return out
    out = json.loads(_core.load_scenario(text))
    return out


def _json_value(value: Any) -> Any:
    """A numpy scalar or array as the Python number or list JSON can hold (``json.dumps``'s
    ``default``: numpy scalars and 0-d arrays are accepted wherever a number is)."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"Object of type {type(value).__name__} is not JSON serializable")


def _non_finite(node: Any, path: str = "") -> tuple[str, Any] | None:
    """The dotted key and value of the first NaN or infinity in a scenario tree (JSON has
    neither, and no key takes one), or None."""
    items = node.items() if isinstance(node, Mapping) else enumerate(node) if isinstance(node, (list, tuple)) else ()
    for key, value in items:
        where = f"{path}.{key}" if path else str(key)
        if isinstance(value, (float, np.floating)) and not math.isfinite(value):
            return where, value
        if isinstance(value, np.ndarray) and value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            return where, value
        found = _non_finite(value, where)
        if found is not None:
            return found
    return None


def _normalize(scenario: Mapping[str, Any]) -> Scenario:
    """Every key of a scenario dict, its defaults filled in (checked against the schema)."""
    bad = _non_finite(scenario)
    if bad is not None:
        raise ScenarioError(f"{bad[0]}: must be a finite number, got {bad[1]}")
    try:
        text = json.dumps(dict(scenario), allow_nan=True, default=_json_value)
    except (TypeError, ValueError) as e:
        raise ScenarioError(f"scenario: not representable as a scenario ({e})") from e
    out: Scenario = json.loads(_core.normalize_scenario(text))
    return out


def _resolve(scenario: ScenarioLike) -> Scenario:
    if scenario is None:
        return default_scenario()
    if isinstance(scenario, Mapping):
        return _normalize(scenario)
    if isinstance(scenario, (str, os.PathLike)):
        return load_scenario(scenario)
    raise ScenarioError(f"scenario: expected a TOML path, a dict or None, got {type(scenario).__name__}")


def _controller_scenario_json(scenario: ScenarioLike) -> str:
    """The scenario of ``Controller(scenario)`` as JSON (None: the default robot)."""
    return json.dumps(default_scenario(demo=False) if scenario is None else _resolve(scenario))


def apply_overrides(scenario: ScenarioLike, overrides: Mapping[str, Any]) -> Scenario:
    """A copy of ``scenario`` (with every key) with dotted keys set, e.g.
    ``{"robot.mass": 3.0, "fault.0.start": 2.0}``; list items by their index. A key that
    the scenario does not have is a :class:`~omnidrive.errors.ScenarioError` naming it."""
    return _normalize(_set_keys(_resolve(scenario), overrides))


def _set_keys(out: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """``out`` (a scenario with every key, changed in place) with the dotted keys set."""
    for key, value in overrides.items():
        if not isinstance(key, str) or not key:
            raise ScenarioError(f"override {key!r}: expected a dotted key such as 'robot.mass'")
        node: Any = out
        parts = key.split(".")
        for depth, part in enumerate(parts):
            where = ".".join(parts[:depth]) or "the scenario"
            last = depth == len(parts) - 1
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise ScenarioError(
                        f"override {key!r}: {where} has {len(node)} entries (0 to {len(node) - 1}), no entry {part!r}"
                    )
                if last:
                    node[int(part)] = copy.deepcopy(value)
                else:
                    node = node[int(part)]
            elif isinstance(node, dict):
                if part not in node:
                    known = ", ".join(sorted(node))
                    raise ScenarioError(f"override {key!r}: {where} has no key {part!r} (its keys: {known})")
                if last:
                    node[part] = copy.deepcopy(value)
                else:
                    node = node[part]
            else:
                raise ScenarioError(f"override {key!r}: {where} is a value ({node!r}), not a table")
    return out


def _finite_or_none(value: Any) -> Any:
    """``value`` with NaN and infinities as None (JSON has no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    return value


def _same(a: Any, b: Any) -> bool:
    """Equality of summary values, NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


@dataclass(eq=False)
class SimResult:
    """One run: every logged signal as a numpy array (one row per logged controller tick;
    columns in :func:`omnidrive.tables.log_columns`, wheel ``k``'s ending in ``_k``), the
    summary (keys in :func:`omnidrive.tables.summary_keys`; keys a newer simulator adds are
    kept as they come), the scenario that ran, with every key, and the dotted keys
    :func:`simulate_batch` set on its base scenario for this variant (``overrides``; empty for
    :func:`simulate`).

    Results pickle and deep-copy; ``==`` compares every log column (NaN equal to NaN), the
    summary (except ``sim_seconds_per_wall_second``, which measures the machine) and the
    scenario (which holds the overrides' effect; ``overrides`` itself is not compared).
    """

    log: dict[str, FloatArray]
    summary: dict[str, Any]
    scenario: Scenario = field(repr=False)
    overrides: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        """Number of wheels."""
        return int(self.summary.get("wheels") or sum(1 for k in self.log if k.startswith("rim_")))

    def wheel(self, prefix: str) -> FloatArray:
        """The per-wheel columns ``prefix_0 .. prefix_{n-1}`` as a (k, n) array."""
        try:
            cols = [self.log[f"{prefix}_{k}"] for k in range(self.n)]
        except KeyError as e:
            raise ShapeError(f"prefix: the log has no per-wheel columns {prefix}_0 ... ({e})") from e
        return np.stack(cols, axis=1)

    def to_dataframe(self, kind: Kind = "pandas") -> Any:
        """The log as a DataFrame: one row per logged controller tick, one float64 column per
        log column, named as in :attr:`log` and in its order (``t`` in s, ``x`` in m, ...:
        units in :func:`omnidrive.tables.log_columns`), its values exactly the log's (a copy:
        changing one leaves the other as it was).

        ``kind``: ``"pandas"`` (a ``pandas.DataFrame``) or ``"polars"`` (a
        ``polars.DataFrame``). Without that package:
        :class:`~omnidrive.errors.MissingDependencyError` (an ``ImportError``)."""
        columns = {name: np.array(values, dtype=np.float64) for name, values in self.log.items()}
        lengths = {name: c.shape for name, c in columns.items()}
        if len(set(lengths.values())) > 1 or any(len(shape) != 1 for shape in lengths.values()):
            raise ShapeError(f"log: every column must be one-dimensional and equally long, got shapes {lengths}")
        return frame(columns, kind, "SimResult.to_dataframe")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SimResult):
            return NotImplemented
        if self.log.keys() != other.log.keys():
            return False
        for k, v in self.log.items():
            if not np.array_equal(np.asarray(v), np.asarray(other.log[k]), equal_nan=True):
                return False
        mine = {k: v for k, v in self.summary.items() if k not in TIMING_KEYS}
        theirs = {k: v for k, v in other.summary.items() if k not in TIMING_KEYS}
        if mine.keys() != theirs.keys() or not all(_same(v, theirs[k]) for k, v in mine.items()):
            return False
        return bool(self.scenario == other.scenario)

    __hash__ = None  # type: ignore[assignment]

    def _headline(self) -> str:
        s = self.summary
        rows = len(next(iter(self.log.values()))) if self.log else 0

        def num(key: str) -> str:
            v = s.get(key)
            return f"{v:.4g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else "-"

        metric = s.get("tracking_metric", "")
        unit = "m" if str(metric).startswith("cross") else "m/s"
        parts = [
            f"{num('duration_s')} s",
            f"{s.get('wheels', '?')} wheels",
            f"tracking rms {num('tracking_rms')} {unit}",
            f"slip {s.get('slip_detected', '?')}/{s.get('slip_events', '?')} detected",
        ]
        if s.get("tipped"):
            parts.append(f"tipped over at {num('tipped_at_s')} s")
        elif s.get("pitch_at_s") is not None:
            parts.append(f"pitched {num('max_pitch_deg')} deg at {num('pitch_at_s')} s")
        parts.append(f"{rows} rows")
        return ", ".join(parts)

    def __repr__(self) -> str:
        return f"<SimResult {self.summary.get('scenario', '?')!r}: {self._headline()}>"

    def _repr_html_(self) -> str:
        units = {k: u for k, u, _ in summary_keys()}
        meaning = {k: d for k, _, d in summary_keys()}
        rows = "".join(
            f"<tr><td><code>{html.escape(str(k))}</code></td><td>{html.escape(str(v))}</td>"
            f"<td>{html.escape(units.get(k, ''))}</td><td>{html.escape(meaning.get(k, ''))}</td></tr>"
            for k, v in self.summary.items()
        )
        title = html.escape(str(self.summary.get("scenario", "")))
        return (
            f"<div><strong>SimResult</strong> {title}<br>{html.escape(self._headline())}"
            "<table><thead><tr><th>key</th><th>value</th><th>unit</th><th>meaning</th></tr></thead>"
            f"<tbody>{rows}</tbody></table></div>"
        )

    def _export_args(self) -> tuple[list[str], list[FloatArray], str, str]:
        names = list(self.log)
        columns = [np.ascontiguousarray(self.log[n], dtype=np.float64).reshape(-1) for n in names]
        return names, columns, json.dumps(_finite_or_none(self.summary)), json.dumps(self.scenario)

    def replay(self, height: int = 720) -> Replay:
        """The run's replay page (as :meth:`to_html` writes it) for a notebook: a cell ending in
        ``result.replay()`` shows it inline, in an iframe ``height`` pixels high."""
        return Replay(_core.report_html(*self._export_args()), height)

    def show(self, height: int = 720) -> None:
        """Shows the replay page inline in a notebook (IPython's ``display`` of
        :meth:`replay`), wherever it is called in a cell."""
        try:
            from IPython.display import display
        except ImportError as e:
            raise ImportError("SimResult.show needs IPython (a notebook); to_html(path) writes the page") from e
        display(self.replay(height))  # type: ignore[no-untyped-call]

    def to_html(self, path: str | os.PathLike[str]) -> None:
        """Writes the run's replay page (``report.html``): one self-contained file that opens
        offline in a browser, with the robot moving, its paths, forces, slip events and
        faults, linked time series, the summary and the scenario."""
        _core.write_report(os.fspath(path), *self._export_args())

    def to_mcap(self, path: str | os.PathLike[str]) -> None:
        """Writes the run as an MCAP file for Foxglove (the robot on ``/tf`` and
        ``/scene/robot``, poses, one JSON topic per signal group; times are the simulated
        time in nanoseconds)."""
        _core.write_mcap(os.fspath(path), *self._export_args())

    def to_rosbag(self, path: str | os.PathLike[str]) -> None:
        """Writes the run as a ROS 2 bag: a new rosbag2 folder ``path`` (MCAP storage, CDR
        messages under standard types, its ``metadata.yaml`` in version 9, the format of ROS 2
        Jazzy's rosbag2; checked with ``rosbags``' reader only, not with ``ros2 bag``, no ROS
        being installed where it is tested) that :func:`omnidrive.ros2.read_bag` reads back
        (joints ``wheel_0`` ..., the layout :func:`omnidrive.scenario_layout`, the scenario's
        ``robot.wheel_radius``).
        Times are the simulated time in nanoseconds. Topics:

        - ``/joint_states`` (``sensor_msgs/JointState``): the encoders' wheel speeds (rad/s),
          stamped when read, at the start of each tick; ``/truth/joint_states``: the true ones
          at its end;
        - ``/imu`` (``sensor_msgs/Imu``, with a gyro): its yaw rate, stamped when read;
        - ``/pose`` (``geometry_msgs/PoseWithCovarianceStamped``, with the pose sensor): each
          frame stamped when captured and received when the firmware got it, its covariance
          the sensor's noise; ``/truth/pose`` (``geometry_msgs/PoseStamped``) the true pose;
        - ``/estimate/odometry`` (``nav_msgs/Odometry``): the firmware's pose and twist
          estimate with the estimator's variances; ``/odometry/wheel``: plain wheel odometry
          (pose only, twist NaN);
        - ``/cmd_vel`` (``geometry_msgs/TwistStamped``): the command in the body frame;
        - ``/tf`` (``tf2_msgs/TFMessage``): world -> base_link, the true pose;
        - ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``): the slip monitor, the fault
          flags and the motors' health, on every change and every 0.1 s.

        A sample's stamp is its row's time less one controller tick, so ``read_bag``'s timing
        holds for a log of every tick (``sim.log_every = 1``, as ``estimate`` and
        ``calibrate`` need). Needs ``rosbags`` (omnidrive's ``ros2`` extra). An existing
        ``path`` is an :class:`~omnidrive.OutputError` (a bag is a new folder)."""
        from .rosbag import write_bag

        write_bag(self, path)


@dataclass(frozen=True)
class Replay:
    """A run's replay page (:meth:`SimResult.replay`), shown inline by a notebook: the page in an
    iframe's ``srcdoc``, sandboxed to its own scripts. It needs nothing from the network (the
    page's Content-Security-Policy forbids every request), so it works offline and in a saved
    notebook."""

    page: str = field(repr=False)
    height: int = 720

    def _repr_html_(self) -> str:
        return (
            f'<iframe srcdoc="{html.escape(self.page, quote=True)}" sandbox="allow-scripts" '
            f'style="width: 100%; height: {int(self.height)}px; border: 0" title="omnidrive replay"></iframe>'
        )

    def __repr__(self) -> str:
        return f"<omnidrive.Replay: a replay page of {len(self.page):,} characters; display it in a notebook>"


def _table_doc() -> str:
    cols = "\n".join(f"    {n:<22} {u:<9} {d}" for n, u, d in log_columns())
    keys = "\n".join(f"    {k:<34} {u:<9} {d}" for k, u, d in summary_keys())
    return f"\n\n    Log columns (``_k``: one per wheel, 0 to n-1):\n\n{cols}\n\n    Summary keys:\n\n{keys}\n"


SimResult.__doc__ = (SimResult.__doc__ or "") + _table_doc()


def _run_jsons(scenarios: Sequence[str], labels: Sequence[str] | None = None) -> list[SimResult]:
    raw = _core.simulate_many(list(scenarios), None if labels is None else list(labels))
    return [SimResult(dict(log), json.loads(summary), json.loads(s)) for (log, summary), s in zip(raw, scenarios)]


def simulate(scenario: ScenarioLike = None) -> SimResult:
    """Runs a scenario (TOML path, a shipped scenario's name, or dict; None: the demo) and
    returns its result."""
    return _run_jsons([json.dumps(_resolve(scenario))])[0]


def _variants(
    grid: Mapping[str, Iterable[Any]] | None, variants: Sequence[Mapping[str, Any]] | None
) -> list[dict[str, Any]]:
    if grid is not None and variants is not None:
        raise ScenarioError("give variants or grid, not both")
    if grid is not None:
        keys = list(grid)
        return [dict(zip(keys, values)) for values in itertools.product(*(list(grid[k]) for k in keys))]
    if variants is None:
        raise ScenarioError("give variants (a list of overrides) or grid (lists of values per key)")
    if isinstance(variants, Mapping):
        raise ScenarioError("variants: expected a list of override dicts, got one dict (wrap it in a list)")
    return [dict(v) for v in variants]


def simulate_batch(
    scenario: ScenarioLike,
    variants: Sequence[Mapping[str, Any]] | None = None,
    *,
    grid: Mapping[str, Iterable[Any]] | None = None,
    executor: Submitter | None = None,
    chunk_size: int = 8,
) -> list[SimResult]:
    """Runs many variants of a scenario: a list of overrides (``variants``) or their
    cartesian product (``grid``), in order. Locally the variants run in parallel on every
    core (Rust threads, the interpreter released); with an ``executor`` (a
    ``concurrent.futures.Executor`` of any start method, "fork" included, or a Dask
    distributed ``Client``) it receives chunks of ``chunk_size`` variants. A failing
    variant's error names its index and overrides. Each result keeps its variant's overrides
    (:attr:`SimResult.overrides`); :func:`summaries_to_dataframe` makes the results one table."""
    if isinstance(chunk_size, (bool, np.bool_)) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise ScenarioError(f"chunk_size: expected a positive integer, got {chunk_size!r}")
    chunk_size = int(chunk_size)
    base = _resolve(scenario)
    jsons, labels = [], []
    overrides = _variants(grid, variants)
    for k, v in enumerate(overrides):
        label = f"variant {k} {v!r}"
        try:
            jsons.append(json.dumps(_normalize(_set_keys(copy.deepcopy(base), v))))
        except ScenarioError as e:
            raise ScenarioError(f"{label}: {e}") from e
        labels.append(label)
    if executor is None:
        results = _run_jsons(jsons, labels)
    else:
        starts = range(0, len(jsons), chunk_size)
        futures = [executor.submit(_run_jsons, jsons[i : i + chunk_size], labels[i : i + chunk_size]) for i in starts]
        results = [r for f in futures for r in f.result()]
    for r, v in zip(results, overrides):
        r.overrides = copy.deepcopy(v)
    return results


def fig10(v0: float = 0.8, interval: float | None = 0.001, duration: float = 0.6) -> tuple[FloatArray, FloatArray]:
    """The paper's Fig. 10 on the default robot: (t in s, motor speed in rad/s) when the
    voltage ``v0 + E`` is re-computed every ``interval`` s (None: never)."""
    return _core.fig10(float(v0), None if interval is None else float(interval), float(duration))


def scenario_for(
    robot: Layout | Robot,
    *,
    base: ScenarioLike = None,
    overrides: Mapping[str, Any] | None = None,
) -> Scenario:
    """A scenario that simulates an analysis robot: its layout (and, for a
    :class:`~omnidrive.Robot`, its mass and inertia) in ``base`` (default: the plain default
    robot's motors, floor and controller, standing still), then ``overrides`` (dotted keys,
    as :func:`apply_overrides`). Angles become the scenario's degrees. A robot's
    ``wheel_mass`` is not carried over: the simulator computes the wheels' inertia from
    ``robot.wheel_inertia`` and the motor."""
    if isinstance(robot, Robot):
        layout = robot.layout
    elif isinstance(robot, Layout):
        layout = robot
    else:
        raise ScenarioError(f"robot: expected an omnidrive.Layout or Robot, got {type(robot).__name__}")
    out = default_scenario(demo=False) if base is None else _resolve(base)
    out["robot"]["layout"] = json.loads(layout._scenario_layout())
    if isinstance(robot, Robot):
        out["robot"]["mass"] = robot.mass
        out["robot"]["inertia"] = robot.inertia
        out["robot"]["alpha"] = robot.alpha
    out["name"] = f"{layout.kind} robot from omnidrive analysis"
    return apply_overrides(out, overrides or {})
