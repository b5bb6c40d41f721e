"""One table documents every output: each log column (with its unit), each summary key, each
fault bit and each StepResult field. Checked against real runs, omni-core's bits, the type
stubs and docs/PYTHON.md, so that an addition on the Rust side without its line fails here."""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

import numpy as np
import pytest

import omnidrive as od
from omnidrive import tables

ROOT = Path(__file__).resolve().parents[3]
STUB = ROOT / "crates" / "omni-py" / "python" / "omnidrive" / "_core.pyi"


@functools.cache
def runs() -> list[od.SimResult]:
    out = []
    for path in ("demo.toml", "six_wheels.toml", "kiwi_faults.toml"):
        s = od.load_scenario(ROOT / "scenarios" / path)
        s["sim"]["duration"] = min(s["sim"]["duration"], 0.5)
        out.append(od.simulate(s))
    return out


def test_every_log_column_is_documented_and_every_documented_column_is_logged() -> None:
    for run in runs():
        n = run.n
        for name in run.log:
            assert tables.column_documented(name), f"log column {name} has no line in omnidrive.tables"
        expected = {name.replace("_k", f"_{k}") for name, _, _ in tables.log_columns() if name.endswith("_k")
                    for k in range(n)} | {name for name, _, _ in tables.log_columns() if not name.endswith("_k")}
        assert expected == set(run.log), expected ^ set(run.log)
    for name, unit, meaning in tables.log_columns():
        assert unit and meaning, name


def test_every_summary_key_is_documented() -> None:
    documented = {k for k, _, _ in tables.summary_keys()}
    for run in runs():
        assert set(run.summary) == documented, set(run.summary) ^ documented


def test_faults_intflag_equals_omni_cores_bits() -> None:
    rust = {name: value for name, value, _ in tables.fault_bits()}
    assert {m.name: m.value for m in od.Faults} == rust
    assert sorted(rust.values()) == [1 << k for k in range(len(rust))]
    # Every fault bit a controller or a run reports is a known one.
    known = functools.reduce(lambda a, b: a | b, od.Faults)
    for run in runs():
        assert np.all((run.log["faults"].astype(int) & ~int(known)) == 0)
    c = od.Controller()
    seen = od.Faults(0)
    for k in range(300):
        m = [np.nan] * 4 if k == 5 else [0.0] * 4
        seen |= c.step((50.0, 0.0, 0.0) if k < 150 else (np.inf, 0, 0), m, 0.001).faults
    assert od.Faults.INVALID_SAMPLE in seen and od.Faults.INVALID_COMMAND in seen
    assert int(seen) & ~int(known) == 0


def test_step_result_fields_match_the_stubs_and_the_result() -> None:
    tree = ast.parse(STUB.read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "StepResult")
    props = [f.name for f in cls.body if isinstance(f, ast.FunctionDef) and any(
        isinstance(d, ast.Name) and d.id == "property" for d in f.decorator_list)]
    assert props == [f[0] for f in od.StepResult.FIELDS]
    out = od.Controller().step((1, 0, 0), [0.0] * 4, 0.001)
    types = {"FloatArray": np.ndarray, "bool": bool, "float": float, "int": int, "Faults": od.Faults}
    for name, ty, unit, meaning in od.StepResult.FIELDS:
        assert isinstance(getattr(out, name), types[ty]), name
        assert out[name] is getattr(out, name) and unit and meaning


def test_no_wheel_is_minus_one_in_the_log_and_in_step() -> None:
    assert od.Controller().step(None, [0.0] * 4, 0.001).slip_wheel == -1
    assert set(np.unique(runs()[0].log["slip_wheel"])) <= {-1.0, 0.0, 1.0, 2.0, 3.0}


def test_docs_hold_the_generated_tables() -> None:
    doc = (ROOT / "docs" / "PYTHON.md").read_text()
    assert tables.markdown() in doc, "docs/PYTHON.md is stale: paste `python -m omnidrive tables` into it"


@pytest.mark.parametrize("name", ["rim_0", "rim_7", "force_cmd_3", "t", "slip_wheel"])
def test_column_documented(name: str) -> None:
    assert tables.column_documented(name)
    assert not tables.column_documented("nosuch_0") and not re.match(r"^rim_k$", "rim_x")


def test_sim_result_docstring_holds_the_tables() -> None:
    doc = od.SimResult.__doc__ or ""
    for name, _, _ in tables.log_columns() + tables.summary_keys():
        assert f"    {name} " in doc, name
