"""The command line: help with defaults for every option, no output directory when the run
fails, a one-line error (no traceback) when matplotlib is missing, the tables command."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def cli(*args: str, block_matplotlib: bool = False) -> subprocess.CompletedProcess[str]:
    code = "import sys\n"
    if block_matplotlib:
        code += "sys.modules['matplotlib'] = None\n"
    code += "from omnidrive.__main__ import main\nsys.exit(main(sys.argv[1:]))\n"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("command", ["figures", "simulate"])
def test_help_shows_every_option_with_its_default(command: str) -> None:
    out = cli(command, "--help")
    assert out.returncode == 0
    assert "--out DIR" in out.stdout and "(default: omnidrive-" in out.stdout, out.stdout


def test_simulate_writes_summary_report_and_plots(tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text("[sim]\nduration = 0.3\n[command]\nsegment = [{ duration = 0.3, vx = 0.5 }]\n")
    out = cli("simulate", str(scen), "--out", str(tmp_path / "s"))
    assert out.returncode == 0, out.stderr
    assert "tracking_rms" in out.stdout
    assert json.loads((tmp_path / "s" / "summary.json").read_text())["wheels"] == 4
    assert {p.name for p in (tmp_path / "s").iterdir()} >= {"summary.json", "report.html", "slip.png", "path.png"}


def test_a_failed_run_leaves_no_directory_and_no_traceback(tmp_path: Path) -> None:
    out = cli("simulate", str(tmp_path / "nosuch.toml"), "--out", str(tmp_path / "x"))
    assert out.returncode == 1 and not (tmp_path / "x").exists()
    assert out.stderr.startswith("omnidrive: ") and "Traceback" not in out.stderr
    assert "scenario file not found" in out.stderr and "nosuch.toml" in out.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nmas = 3\n")
    out = cli("simulate", str(bad), "--out", str(tmp_path / "y"))
    assert out.returncode == 1 and not (tmp_path / "y").exists() and "mas" in out.stderr
    assert "line 2" in out.stderr and "Traceback" not in out.stderr  # the TOML error shows its line


def test_without_matplotlib_one_line_and_no_traceback(tmp_path: Path) -> None:
    out = cli("figures", "--out", str(tmp_path / "f"), block_matplotlib=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip() == "omnidrive: omnidrive.plot needs matplotlib: pip install matplotlib (omnidrive's plot extra)"
    scen = tmp_path / "s.toml"
    scen.write_text("[sim]\nduration = 0.2\n")
    out = cli("simulate", str(scen), "--out", str(tmp_path / "s"), block_matplotlib=True)
    assert out.returncode == 0 and "plots skipped" in out.stderr and "Traceback" not in out.stderr
    assert (tmp_path / "s" / "report.html").exists()


def test_tables_command_prints_the_docs_tables() -> None:
    out = cli("tables")
    assert out.returncode == 0 and "| `rim_k` | m/s |" in out.stdout and "| `INVALID_SAMPLE` | 1 |" in out.stdout


def test_the_installed_entry_point() -> None:
    out = subprocess.run([sys.executable, "-m", "omnidrive", "--version"], capture_output=True, text=True, timeout=60)
    import omnidrive

    assert out.returncode == 0 and out.stdout.strip() == f"omnidrive {omnidrive.__version__}"
