"""Runs as DataFrames, pandas and polars: every log value is in SimResult.to_dataframe()
exactly as in the log; summaries_to_dataframe gives one row per variant with the overridden
keys' values read from each run's scenario and the summary's values as they are; without
the package, a MissingDependencyError naming it and omnidrive's extra."""

from __future__ import annotations

import json
import math
import pickle
import sys
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import pytest

import omnidrive as od

KINDS = ["pandas", "polars"]


@pytest.fixture(scope="module")
def run() -> od.SimResult:
    return od.simulate(od.apply_overrides("demo", {"sim.duration": 0.3}))


@pytest.fixture(scope="module")
def batch() -> list[od.SimResult]:
    base = od.apply_overrides("demo", {"sim.duration": 0.3})
    return od.simulate_batch(base, grid={"floor.mu": [0.3, 1.0], "robot.mass": [2.0, 3.0]})


def column(df: Any, name: str) -> np.ndarray[Any, Any]:
    return np.asarray(df[name].to_numpy())


@pytest.mark.parametrize("kind", KINDS)
def test_the_log_as_a_dataframe_holds_every_value(run: od.SimResult, kind: str) -> None:
    pytest.importorskip(kind)
    df = run.to_dataframe(kind)  # type: ignore[arg-type]
    assert type(df).__module__.split(".")[0] == kind
    assert list(df.columns) == list(run.log) and len(df) == len(run.log["t"]) == 300
    for name, values in run.log.items():
        got = column(df, name)
        assert got.dtype == np.float64, name
        np.testing.assert_array_equal(got, values, strict=True, err_msg=name)  # NaN where the log has NaN
    assert np.isnan(run.log["pose_meas_x"]).any()  # frames between camera samples: NaN, kept as NaN
    if kind == "polars":
        assert df["pose_meas_x"].null_count() == 0  # NaN, not a missing value
    # A copy: changing the log afterwards leaves the DataFrame as it was.
    log = {k: v.copy() for k, v in run.log.items()}
    mine = od.SimResult(log, run.summary, run.scenario).to_dataframe(kind)  # type: ignore[arg-type]
    log["x"][:] = 99.0
    np.testing.assert_array_equal(column(mine, "x"), run.log["x"])


def test_pandas_is_the_default(run: od.SimResult) -> None:
    pd = pytest.importorskip("pandas")
    assert isinstance(run.to_dataframe(), pd.DataFrame)
    assert isinstance(od.summaries_to_dataframe([run]), pd.DataFrame)


def expected_rows(results: list[od.SimResult], keys: list[str]) -> list[dict[str, Any]]:
    """The table by hand: the keys from each scenario (nested dicts), then the summary."""
    rows = []
    for r in results:
        row: dict[str, Any] = {}
        for key in keys:
            node: Any = r.scenario
            for part in key.split("."):
                node = node[int(part)] if isinstance(node, list) else node[part]
            row[key] = node
        # Lists and tables (the per-waypoint outcomes) become their JSON text, as documented.
        row.update({k: json.dumps(v) if isinstance(v, (list, dict)) else v for k, v in r.summary.items()})
        rows.append(row)
    return rows


def missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def same(a: Any, b: Any) -> bool:
    """Cell equality, exact: pandas shows a None as NaN in a column of numbers."""
    if missing(a) or missing(b):
        return missing(a) and missing(b)
    return bool(a == b) and isinstance(a, (bool, np.bool_)) == isinstance(b, bool)


@pytest.mark.parametrize("kind", KINDS)
def test_batch_summaries_are_one_row_per_variant(batch: list[od.SimResult], kind: str) -> None:
    pytest.importorskip(kind)
    df = od.summaries_to_dataframe(batch, kind=kind)  # type: ignore[arg-type]
    keys = ["floor.mu", "robot.mass"]
    assert list(df.columns) == keys + list(batch[0].summary)
    assert [r.overrides for r in batch] == [
        {"floor.mu": 0.3, "robot.mass": 2.0}, {"floor.mu": 0.3, "robot.mass": 3.0},
        {"floor.mu": 1.0, "robot.mass": 2.0}, {"floor.mu": 1.0, "robot.mass": 3.0},
    ]
    rows = df.to_dicts() if kind == "polars" else df.to_dict("records")
    want = expected_rows(batch, keys)
    assert len(rows) == 4
    for k, (got, expect) in enumerate(zip(rows, want)):
        for key in expect:
            assert same(got[key], expect[key]), (k, key, got[key], expect[key])
    # The numbers are the summaries' own, bit for bit (not rounded on the way).
    np.testing.assert_array_equal(column(df, "tracking_rms"), [r.summary["tracking_rms"] for r in batch], strict=True)
    np.testing.assert_array_equal(column(df, "floor.mu"), [0.3, 0.3, 1.0, 1.0])


@pytest.mark.parametrize("kind", KINDS)
def test_a_key_one_variant_leaves_shows_the_scenarios_value(kind: str) -> None:
    pytest.importorskip(kind)
    base = od.apply_overrides("demo", {"sim.duration": 0.2})
    results = od.simulate_batch(base, [{"floor.mu": 0.5}, {"robot.mass": 3.5, "robot.wiring.swapped_wheels": [0, 1]}])
    df = od.summaries_to_dataframe(results, kind=kind)  # type: ignore[arg-type]
    assert list(df.columns)[:3] == ["floor.mu", "robot.mass", "robot.wiring.swapped_wheels"]
    rows = df.to_dicts() if kind == "polars" else df.to_dict("records")
    assert rows[0]["floor.mu"] == 0.5 and rows[0]["robot.mass"] == base["robot"]["mass"]
    assert rows[1]["floor.mu"] == base["floor"]["mu"] and rows[1]["robot.mass"] == 3.5
    # A list is its JSON text (a column of one type in both libraries); the default is None.
    assert base["robot"]["wiring"]["swapped_wheels"] is None
    assert [r["robot.wiring.swapped_wheels"] for r in rows] == [None, "[0, 1]"]


def test_overrides_survive_an_executor_and_pickling(batch: list[od.SimResult]) -> None:
    base = od.apply_overrides("demo", {"sim.duration": 0.3})
    with ThreadPoolExecutor(2) as pool:
        chunked = od.simulate_batch(base, grid={"floor.mu": [0.3, 1.0], "robot.mass": [2.0, 3.0]}, executor=pool, chunk_size=3)
    assert [r.overrides for r in chunked] == [r.overrides for r in batch]
    assert chunked == batch  # overrides are not compared, the scenarios they made are
    assert pickle.loads(pickle.dumps(batch[1])).overrides == {"floor.mu": 0.3, "robot.mass": 3.0}
    assert od.simulate(base).overrides == {}


def test_bad_arguments(run: od.SimResult) -> None:
    with pytest.raises(od.ShapeError, match="kind: expected 'pandas' or 'polars', got 'numpy'"):
        run.to_dataframe("numpy")  # type: ignore[arg-type]
    with pytest.raises(od.ShapeError, match="kind: expected 'pandas' or 'polars'"):
        od.summaries_to_dataframe([run], kind="csv")  # type: ignore[arg-type]
    with pytest.raises(od.ShapeError, match="results: expected SimResults .*item 1 is dict"):
        od.summaries_to_dataframe([run, run.summary])  # type: ignore[list-item]
    with pytest.raises(od.ShapeError, match="log: every column must be one-dimensional and equally long"):
        od.SimResult({"t": np.zeros(3), "x": np.zeros(2)}, run.summary, run.scenario).to_dataframe()


@pytest.mark.parametrize(("kind", "extra"), [("pandas", "dataframe"), ("polars", "polars")])
def test_without_the_package_the_error_names_it(run: od.SimResult, kind: str, extra: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, kind, None)  # an import of it now raises ImportError
    for call in (lambda: run.to_dataframe(kind), lambda: od.summaries_to_dataframe([run], kind=kind)):  # type: ignore[arg-type]
        with pytest.raises(od.MissingDependencyError) as e:
            call()
        assert isinstance(e.value, ImportError) and isinstance(e.value, od.OmniError)
        message = str(e.value)
        assert f"needs {kind}: pip install {kind}" in message and f"omnidrive[{extra}]" in message, message
