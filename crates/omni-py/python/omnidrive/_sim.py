"""Scenarios, simulation (one, or many in parallel) and omni-core's controller."""

from __future__ import annotations

import copy
import itertools
import json
import os
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from . import _core
from ._arrays import FloatArray
from .errors import ScenarioError, ShapeError

Scenario = dict[str, Any]


def default_scenario(demo: bool = True) -> Scenario:
    """The built-in demo scenario (``demo=False``: the plain default robot and settings)."""
    out: Scenario = json.loads(_core.default_scenario(demo))
    return out


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Reads a TOML scenario file (unknown keys are errors naming their line)."""
    out: Scenario = json.loads(_core.load_scenario(os.fspath(path)))
    return out


def _resolve(scenario: str | os.PathLike[str] | Mapping[str, Any] | None) -> Scenario:
    if scenario is None:
        return default_scenario()
    if isinstance(scenario, Mapping):
        return copy.deepcopy(dict(scenario))
    if isinstance(scenario, (str, os.PathLike)):
        return load_scenario(scenario)
    raise ScenarioError(f"scenario: expected a TOML path, a dict or None, got {type(scenario).__name__}")


def apply_overrides(scenario: Mapping[str, Any], overrides: Mapping[str, Any]) -> Scenario:
    """A copy of ``scenario`` with dotted keys set, e.g. ``{"robot.mass": 3.0, "fault.0.start": 2.0}``."""
    out = copy.deepcopy(dict(scenario))
    for key, value in overrides.items():
        node: Any = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
        last = parts[-1]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return out


@dataclass
class SimResult:
    """One run: every logged signal as a numpy array (one row per controller tick), the
    summary numbers, and the scenario that ran. Pickles cleanly."""

    log: dict[str, FloatArray]
    summary: dict[str, Any]
    scenario: Scenario = field(repr=False)

    def wheel(self, prefix: str) -> FloatArray:
        """The per-wheel columns ``prefix_0 .. prefix_{n-1}`` as a (k, n) array."""
        cols = [self.log[f"{prefix}_{k}"] for k in range(self.summary["wheels"])]
        return np.stack(cols, axis=1)

    def _export_args(self) -> tuple[list[str], list[FloatArray], str, str]:
        names = list(self.log)
        columns = [np.ascontiguousarray(self.log[n], dtype=np.float64).reshape(-1) for n in names]
        return names, columns, json.dumps(_json_finite(self.summary)), json.dumps(self.scenario)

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


def _json_finite(value: Any) -> Any:
    """``value`` with NaN and infinities as None (JSON has no NaN)."""
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_finite(v) for v in value]
    return value


def _run_jsons(scenarios: Sequence[str]) -> list[SimResult]:
    raw = _core.simulate_many(list(scenarios))
    return [SimResult(dict(log), json.loads(summary), json.loads(s)) for (log, summary), s in zip(raw, scenarios)]


def simulate(scenario: str | os.PathLike[str] | Mapping[str, Any] | None = None) -> SimResult:
    """Runs a scenario (TOML path or dict; None: the demo) and returns its result."""
    return _run_jsons([json.dumps(_resolve(scenario))])[0]


def _variants(grid: Mapping[str, Iterable[Any]] | None, variants: Sequence[Mapping[str, Any]] | None) -> list[dict[str, Any]]:
    if grid is not None and variants is not None:
        raise ScenarioError("give variants or grid, not both")
    if grid is not None:
        keys = list(grid)
        return [dict(zip(keys, values)) for values in itertools.product(*(list(grid[k]) for k in keys))]
    if variants is None:
        raise ScenarioError("give variants (a list of overrides) or grid (lists of values per key)")
    return [dict(v) for v in variants]


def simulate_batch(
    scenario: str | os.PathLike[str] | Mapping[str, Any] | None,
    variants: Sequence[Mapping[str, Any]] | None = None,
    *,
    grid: Mapping[str, Iterable[Any]] | None = None,
    executor: Executor | None = None,
    chunk_size: int = 8,
) -> list[SimResult]:
    """Runs many variants of a scenario: a list of overrides (``variants``) or their
    cartesian product (``grid``), in order. Locally the variants run in parallel on every
    core (Rust threads, the interpreter released); with an ``executor``
    (``concurrent.futures.Executor``: a process pool, or a Dask distributed ``Client``) it
    receives chunks of ``chunk_size`` variants. Give a process pool the "spawn" or
    "forkserver" start method: a forked child inherits the parent's Rust thread pool
    without its threads."""
    base = _resolve(scenario)
    jsons = [json.dumps(apply_overrides(base, v)) for v in _variants(grid, variants)]
    if executor is None:
        return _run_jsons(jsons)
    if chunk_size < 1:
        raise ScenarioError(f"chunk_size: expected a positive integer, got {chunk_size}")
    chunks = [jsons[i : i + chunk_size] for i in range(0, len(jsons), chunk_size)]
    futures = [executor.submit(_run_jsons, c) for c in chunks]
    return [r for f in futures for r in f.result()]


def fig10(v0: float = 0.8, interval: float | None = 0.001, duration: float = 0.6) -> tuple[FloatArray, FloatArray]:
    """The paper's Fig. 10 on the default robot: (t in s, motor speed in rad/s) when the
    voltage ``v0 + E`` is re-computed every ``interval`` s (None: never)."""
    return _core.fig10(float(v0), None if interval is None else float(interval), float(duration))


class Controller:
    """omni-core's firmware controller, configured from a scenario's robot and controller
    sections (None: the default robot)."""

    def __init__(self, scenario: str | os.PathLike[str] | Mapping[str, Any] | None = None) -> None:
        s = default_scenario(demo=False) if scenario is None else _resolve(scenario)
        self._inner = _core.Controller(json.dumps(s))

    @property
    def n(self) -> int:
        """Number of wheels."""
        return self._inner.n

    def set_healthy(self, healthy: Sequence[bool]) -> bool:
        """Declares the motors that give torque; returns whether the robot is still omnidirectional."""
        return self._inner.set_healthy([bool(h) for h in healthy])

    def step(
        self,
        command: Any,
        wheel_speeds: Any,
        dt: float,
        frame: str = "body",
        gyro_rate: float | None = None,
    ) -> dict[str, Any]:
        """One control step: ``command`` is a twist (vx, vy, omega) or None (no new command
        this tick); ``wheel_speeds`` the measured rim speeds (m/s). NaN or infinity in the
        measurements or ``dt <= 0`` are not errors: the controller outputs its safe command
        (``brake``) and a fault flag, as on the robot."""
        m = np.asarray(wheel_speeds, dtype=np.float64).reshape(-1)
        if m.shape != (self.n,):
            raise ShapeError(f"wheel_speeds: expected shape ({self.n},), got {np.shape(wheel_speeds)}")
        cmd = None
        if command is not None:
            c = np.asarray(command, dtype=np.float64).reshape(-1)
            if c.shape != (3,):
                raise ShapeError(f"command: expected (vx, vy, omega), got shape {np.shape(command)}")
            cmd = (float(c[0]), float(c[1]), float(c[2]))
        return self._inner.step(cmd, list(m), float(dt), frame, gyro_rate)
