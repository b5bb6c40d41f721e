"""Packaging facts: one version (Cargo's) everywhere, the oldest numpy declared where CI tests
it, PEP 639 license metadata, and the wheel recipe's flags for every platform."""

from __future__ import annotations

import importlib.metadata
import importlib.resources
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import omnidrive as od

CRATE = Path(__file__).resolve().parents[1]


def test_one_version_from_cargo() -> None:
    cargo = tomllib.loads((CRATE / "Cargo.toml").read_text())["package"]["version"]
    assert od.__version__ == cargo == importlib.metadata.version("omnidrive")
    pyproject = tomllib.loads((CRATE / "pyproject.toml").read_text())["project"]
    assert "version" not in pyproject and pyproject["dynamic"] == ["version"]


def test_oldest_numpy_is_declared_and_tested() -> None:
    pyproject = tomllib.loads((CRATE / "pyproject.toml").read_text())["project"]
    floor = [d for d in pyproject["dependencies"] if d.startswith("numpy")][0]
    pinned = [l for l in (CRATE / "requirements-oldest.txt").read_text().splitlines() if l.startswith("numpy==")][0]
    assert floor.replace(">=", "==") == pinned


def test_pep_639_metadata() -> None:
    meta = importlib.metadata.metadata("omnidrive")
    assert meta["License-Expression"] == "MIT OR Apache-2.0"
    assert sorted(meta.get_all("License-File") or []) == ["LICENSE-APACHE", "LICENSE-MIT"]
    assert meta["Summary"] and meta["Description-Content-Type"].startswith("text/markdown")
    assert "numpy>=" in " ".join(meta.get_all("Requires-Dist") or [])
    assert len(meta.get_all("Classifier") or []) >= 10 and len(meta.get_all("Project-URL") or []) >= 3
    assert (CRATE / "README.md").read_text().startswith("# omnidrive")


def test_wheel_recipe_flags_exist() -> None:
    """docs/PYTHON.md's recipe: `maturin build --release --zig --compatibility manylinux2014`
    on Linux (what CI builds and checks), plain `maturin build --release` on macOS (with
    `--target universal2-apple-darwin`) and Windows, or `maturin generate-ci github`."""
    maturin = Path(sys.executable).with_name("maturin")
    if not maturin.exists():
        pytest.skip("maturin is not installed")
    build = subprocess.run([str(maturin), "build", "--help"], capture_output=True, text=True, timeout=60).stdout
    for flag in ("--compatibility", "--zig", "--target", "--release"):
        assert flag in build
    ci = subprocess.run([str(maturin), "generate-ci", "github", "--manifest-path", str(CRATE / "Cargo.toml"),
                         "--platform", "linux", "macos", "windows"], capture_output=True, text=True, timeout=60)
    assert ci.returncode == 0, ci.stderr
    for runner in ("ubuntu", "macos", "windows"):
        assert re.search(rf"runs-on: .*{runner}", ci.stdout) or runner in ci.stdout


def test_the_shipped_scenarios_are_package_data_of_the_wheel() -> None:
    """scenarios/*.toml ship in the wheel (omnidrive/scenarios/): omnidrive.scenarios() lists
    them and load_scenario (and simulate) take a name; a path still works. Under CI the
    package is the wheel scripts/test-all built and installed, whose file list must hold them."""
    root = CRATE.parents[1] / "scenarios"
    names = sorted(p.stem for p in root.glob("*.toml"))
    assert len(names) >= 13 and "demo" in names and "calibration_drive" in names
    assert od.scenarios() == names
    for name in names:
        assert od.load_scenario(name) == od.load_scenario(root / f"{name}.toml"), name
    with pytest.raises(od.ScenarioNotFoundError, match="no shipped scenario named 'dmeo'") as info:
        od.load_scenario("dmeo")
    assert isinstance(info.value, FileNotFoundError)
    files = {str(f).replace("\\", "/") for f in importlib.metadata.files("omnidrive") or []}
    if "omnidrive/__init__.py" not in files:  # an editable install (maturin develop): no wheel to read
        if os_environ_ci():
            pytest.fail("under CI the tests run against the installed wheel (scripts/test-all)")
        pytest.skip("an editable install: the wheel's file list is checked against the installed wheel")
    assert {f"omnidrive/scenarios/{n}.toml" for n in names} <= files
    shipped = Path(str(importlib.resources.files("omnidrive"))) / "scenarios"
    assert root.resolve() not in shipped.resolve().parents and shipped.resolve() != root.resolve()


def os_environ_ci() -> bool:
    import os

    return bool(os.environ.get("CI"))
