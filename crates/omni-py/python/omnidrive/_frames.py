"""Runs as DataFrames (pandas or polars, both optional): the log of one run, and a batch's
summaries as one table."""

from __future__ import annotations

import importlib
import json
from typing import TYPE_CHECKING, Any, Iterable, Literal, Mapping

from .errors import MissingDependencyError, ShapeError

if TYPE_CHECKING:
    from ._sim import SimResult

#: Which DataFrame library: ``"pandas"`` (omnidrive's ``dataframe`` extra) or ``"polars"``.
Kind = Literal["pandas", "polars"]

_EXTRA = {"pandas": "dataframe", "polars": "polars"}


def _library(kind: object, caller: str) -> Any:
    """The module of ``kind`` (imported now), or a typed error naming the package and extra."""
    if kind not in _EXTRA:
        raise ShapeError(f"kind: expected 'pandas' or 'polars', got {kind!r}")
    other = "polars" if kind == "pandas" else "pandas"
    try:
        return importlib.import_module(str(kind))
    except ImportError as e:
        raise MissingDependencyError(
            f"{caller} with kind={kind!r} needs {kind}: pip install {kind} (omnidrive's "
            f"{_EXTRA[str(kind)]} extra: pip install 'omnidrive[{_EXTRA[str(kind)]}]'), "
            f"or give kind={other!r} if {other} is installed"
        ) from e


def frame(columns: Mapping[str, Any], kind: object, caller: str) -> Any:
    """A DataFrame of ``columns`` (name to numpy array or list of Python values), in order.
    Polars is told to find each column's common type (``strict=False``): a summary key may be
    an integer in one row and None in another."""
    module = _library(kind, caller)
    if kind == "pandas":
        return module.DataFrame(dict(columns))
    return module.DataFrame(dict(columns), strict=False)


def _lookup(scenario: Mapping[str, Any], key: str) -> Any:
    """The value at a dotted key of a scenario (list items by index), as an override sets it."""
    node: Any = scenario
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def _cell(value: Any) -> Any:
    """A table cell: a number, string, bool or None as it is, a table or list as its JSON."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return json.dumps(value)


def summaries_to_dataframe(results: Iterable[SimResult], kind: Kind = "pandas") -> Any:
    """The summaries of many runs as one table, one row per run in order (a
    :func:`~omnidrive.simulate_batch` result: one row per variant). First one column per
    overridden key (dotted, e.g. ``floor.mu``: every key any result's
    :attr:`~omnidrive.SimResult.overrides` sets, its value read from each run's scenario, so
    a variant that kept the base's value shows that), then one per summary key (units in
    :func:`omnidrive.tables.summary_keys`; a key a run lacks is None/null). Tables and lists
    (an override of a whole table, ``wiring_wheels``) become their JSON text.

    ``kind``: ``"pandas"`` (a ``pandas.DataFrame``) or ``"polars"`` (a ``polars.DataFrame``).
    Without that package: :class:`~omnidrive.errors.MissingDependencyError` (an
    ``ImportError``)."""
    from ._sim import SimResult

    runs = list(results)
    for k, r in enumerate(runs):
        if not isinstance(r, SimResult):
            raise ShapeError(f"results: expected SimResults (simulate_batch's list), item {k} is {type(r).__name__}")
    keys = list(dict.fromkeys(key for r in runs for key in r.overrides))
    fields = list(dict.fromkeys(key for r in runs for key in r.summary))
    columns: dict[str, list[Any]] = {}
    for key in keys:
        try:
            columns[key] = [_cell(_lookup(r.scenario, key)) for r in runs]
        except (KeyError, IndexError, ValueError, TypeError) as e:
            raise ShapeError(f"results: a run's scenario has no key {key!r} that another run overrides ({e!r})") from e
    for key in fields:
        columns[key] = [_cell(r.summary.get(key)) for r in runs]
    return frame(columns, kind, "summaries_to_dataframe")
