"""The examples of examples/python/ run as a user runs them (each script in a fresh process,
short configurations; the notebook in a Jupyter kernel through nbclient), and their printed
results are checked against independent references: closed forms, the scenarios' planted
errors, a direct run, the MCAP reader."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import omnidrive as od

EXAMPLES = Path(__file__).resolve().parents[3] / "examples" / "python"


def run(script: str, *args: str, cwd: Path) -> str:
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )
    assert out.returncode == 0, out.stderr
    assert "Warning" not in out.stderr, out.stderr
    return out.stdout


def numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", line)]


def test_every_example_is_tested() -> None:
    scripts = {p.name for p in EXAMPLES.glob("*.py")}
    assert scripts == {
        "robot_log.py", "five_wheels.py", "sweep.py", "estimate_from_arrays.py", "calibrate_from_arrays.py",
        "wiring.py", "export.py", "sweep_dataframe.py", "bag_calibrate.py", "plan_moves.py",
    }
    assert {p.name for p in EXAMPLES.glob("*.ipynb")} == {"tour.ipynb"}


def test_plan_moves(tmp_path: Path) -> None:
    """Each 1 m move from rest to rest peaks below the top speed, so it is the triangle of
    its direction's acceleration: 2 sqrt(d / a) (a closed form), and never slower than one
    acceleration for every direction (the weakest); the picture is written."""
    out = run("plan_moves.py", "--scenario", "mecanum", "--plot", "plan.png", cwd=tmp_path)
    lines = out.splitlines()
    weakest = numbers([l for l in lines if l.startswith("weakest")][0])[0]
    moves = [numbers(l) for l in lines if l.startswith("direction")]
    assert len(moves) == 8
    for _deg, duration, accel, *_ in moves:
        assert duration == pytest.approx(2 * math.sqrt(1.0 / accel), rel=1e-5)
        assert accel >= weakest - 1e-9
    single = numbers([l for l in lines if l.startswith("one acceleration")][0])[-1]
    assert single == pytest.approx(2 * math.sqrt(1.0 / weakest), rel=1e-3)
    assert max(m[1] for m in moves) <= single + 1e-3
    assert (tmp_path / "plan.png").stat().st_size > 1000


def test_five_wheels(tmp_path: Path) -> None:
    out = run("five_wheels.py", "--duration", "4", cwd=tmp_path)
    lines = out.splitlines()
    assert "5 wheels" in lines[0] and "5 wheels" in out.split("<SimResult")[1]
    # Top speed by direction, by hand: radial wheels at axis angle a drive along (-sin a, cos a);
    # the fastest rim sets the limit, 2 m/s / max |d . u|.
    axes = np.radians([0, 60, 140, 220, 300])
    drive = np.stack([-np.sin(axes), np.cos(axes)], axis=1)
    for d in (0, 45, 90, 180):
        (line,) = [l for l in lines if l.startswith(f"direction {d:3d} deg")]
        u = np.array([math.cos(math.radians(d)), math.sin(math.radians(d))])
        assert numbers(line)[-1] == pytest.approx(2.0 / np.max(np.abs(drive @ u)), abs=6e-4), line
    assert "slipping wheel: 3" in out
    # A circle of radius v / omega = 0.8 m after 4 s (the ramp at the start lags it a little).
    x, y, heading = numbers([l for l in lines if l.startswith("final pose")][0])
    assert math.hypot(x - 0.8 * math.sin(4.0), y - 0.8 * (1 - math.cos(4.0))) < 0.1
    assert heading == pytest.approx(4.0, abs=0.2)


def test_sweep_into_a_table(tmp_path: Path) -> None:
    out = run("sweep.py", "--duration", "1", "--csv", "sweep.csv", cwd=tmp_path)
    rows = [l for l in out.splitlines() if l.startswith("| ") and "---" not in l][1:]
    assert len(rows) == 6 and (tmp_path / "sweep.csv").read_text().count("\n") == 7
    mu, mass, rms, slips, energy = numbers(rows[4])  # mu = 1.0, mass = 2.0
    direct = od.simulate(od.apply_overrides("demo", {"sim.duration": 1.0, "floor.mu": 1.0, "robot.mass": 2.0})).summary
    assert (mu, mass, slips) == (1.0, 2.0, direct["slip_events"])
    assert rms == pytest.approx(direct["tracking_rms"], rel=1e-3) and energy == pytest.approx(direct["energy_j"], rel=1e-3)


def test_sweep_into_a_dataframe_and_a_plot(tmp_path: Path) -> None:
    pytest.importorskip("pandas")
    pytest.importorskip("matplotlib")
    out = run("sweep_dataframe.py", "--duration", "1", "--out", "sweep.png", cwd=tmp_path)
    lines = out.splitlines()
    assert lines[0] == "floor.mu,robot.mass,tracking_rms,slip_events,energy_j"
    rows = [numbers(l) for l in lines[1:]]
    assert [r[:2] for r in rows] == [[mu, m] for mu in (0.3, 0.45, 0.6, 0.8, 1.0) for m in (2.0, 3.0)]
    # The table's digits are a direct run's summary, exactly (a variant runs as one run does).
    direct = od.simulate(od.apply_overrides("demo", {"sim.duration": 1.0, "floor.mu": 0.6, "robot.mass": 3.0})).summary
    assert rows[5][2:] == [direct["tracking_rms"], direct["slip_events"], direct["energy_j"]]
    png = (tmp_path / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_pose_estimation_from_arrays(tmp_path: Path) -> None:
    out = run("estimate_from_arrays.py", "--duration", "7", cwd=tmp_path)
    (line,) = [l for l in out.splitlines() if l.startswith("position error")]
    estimator, odometry = numbers(line)
    # Measured: 0.0021 m against 0.065 m of plain wheel odometry (radii 3 % off).
    assert estimator < 0.005 and odometry > 10 * estimator
    # A log saved as a robot would give it is read the same.
    run("robot_log.py", "radius_mismatch", "log.npz", "--duration", "7", cwd=tmp_path)
    assert run("estimate_from_arrays.py", "--log", "log.npz", cwd=tmp_path) == out


def test_calibration_from_arrays(tmp_path: Path) -> None:
    out = run("calibrate_from_arrays.py", cwd=tmp_path)
    planted = od.load_scenario("calibration_drive")["robot"]["mismatch"]
    for k in range(4):
        (line,) = [l for l in out.splitlines() if l.startswith(f"wheel {k}:")]
        radius, _, angle, _ = numbers(line.split(":", 1)[1])
        assert radius == pytest.approx(100 * planted["wheel_radius"][k], abs=0.1), line
        assert angle == pytest.approx(planted["drive_angle_deg"][k], abs=0.15), line
    run("robot_log.py", "calibration_drive", "drive.npz", cwd=tmp_path)
    assert run("calibrate_from_arrays.py", "--log", "drive.npz", cwd=tmp_path) == out


def test_calibrate_from_a_rosbag(tmp_path: Path) -> None:
    """The bag of 15 s of the calibration drive: its slip flags from /diagnostics are the
    run's own, its fit is calibrate on what read_bag reads with them, and it finds the
    planted errors (within 0.5 % and 0.3 degree on this short drive; measured 0.46 % and 0.23)."""
    pytest.importorskip("rosbags")
    from omnidrive import ros2

    out = run("bag_calibrate.py", "--duration", "15", "--bag", "bag", cwd=tmp_path)
    lines = out.splitlines()
    run_ = od.simulate(od.apply_overrides("calibration_drive", {"sim.duration": 15.0}))
    k = len(run_.log["t"])
    assert lines[0] == f"wrote bag: {k} ticks"
    fixes = int(np.isfinite(run_.log["pose_meas_x"]).sum())
    assert lines[1] == f"read {k} joint states, {fixes} pose fixes"
    slipping = run_.log["slip_flag"] > 0.5
    assert 0 < slipping.sum() < k
    assert lines[2] == f"slip flags from /diagnostics: {int(slipping.sum())} of {k} rows"
    layout = od.scenario_layout(run_.scenario)
    log = ros2.read_bag(tmp_path / "bag", layout=layout, joints=[f"wheel_{i}" for i in range(4)],
                        wheel_radius=run_.scenario["robot"]["wheel_radius"], pose="/pose")
    want = od.calibrate(log, window=1.0, slipping=slipping)
    assert lines[3] == f"{want.used} of {want.windows} windows used" and want.used < want.windows
    planted = od.load_scenario("calibration_drive")["robot"]["mismatch"]
    for i in range(4):
        (line,) = [l for l in lines if l.startswith(f"wheel {i}:")]
        radius, radius_std, angle, angle_std = numbers(line.split(":", 1)[1])
        assert radius == pytest.approx(100 * (want.radius_scales[i] - 1), abs=0.005 + 1e-9), line
        assert angle == pytest.approx(np.degrees(want.angle_offsets[i]), abs=0.005 + 1e-9), line
        assert radius_std == pytest.approx(100 * want.radius_std[i], abs=0.005 + 1e-9), line
        assert radius == pytest.approx(100 * planted["wheel_radius"][i], abs=0.5), line
        assert angle == pytest.approx(planted["drive_angle_deg"][i], abs=0.3), line
    assert (tmp_path / "bag" / "metadata.yaml").exists()


def test_wiring_self_test(tmp_path: Path) -> None:
    out = run("wiring.py", "--swap", "0", "2", cwd=tmp_path)
    assert out.splitlines()[0].startswith("correct robot: Consistent")
    assert "planted swap: SwappedWheels (0, 2)" in out and "from the arrays: SwappedWheels (0, 2) same verdict" in out


def test_export_to_html_and_mcap(tmp_path: Path) -> None:
    run("export.py", "--out", "out", "--duration", "1", cwd=tmp_path)
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert "default-src 'none'" in page
    from mcap.reader import make_reader

    with open(tmp_path / "out" / "run.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None and summary.statistics.message_count > 100
    assert "/tf" in {c.topic for c in summary.channels.values()}


def test_the_notebook_runs() -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("matplotlib")
    nb = nbformat.read(EXAMPLES / "tour.ipynb", as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook without outputs"
    (params,) = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    params.source = "DURATION = 1.0"
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(EXAMPLES)}}).execute()
    code = [c for c in nb.cells if c.cell_type == "code"]
    outputs = {c.source.splitlines()[-1]: c.outputs for c in code}
    assert sum("image/png" in o.get("data", {}) for o in outputs["plot.run(r)"]) == 1
    assert any("<iframe srcdoc=" in o.get("data", {}).get("text/html", "") for o in outputs["r.show()"])
    assert "1 s, 4 wheels" in outputs["r"][0]["data"]["text/plain"]


def test_scenario_layout_is_public_and_nominal() -> None:
    """omnidrive.scenario_layout (a newcomer had to reach for the private
    omnidrive._estimation.scenario_layout): the geometry the firmware has, not the plant's."""
    assert "scenario_layout" in od.__all__
    got = od.scenario_layout("radius_mismatch")  # its wheels are 1 to 3 % and 2 degrees off
    want = od.Layout.symmetric4(phi_deg=30, robot_radius=0.08)
    np.testing.assert_allclose(got.drive_angles, want.drive_angles, atol=1e-12)
    np.testing.assert_allclose(got.positions, want.positions, atol=1e-12)
    assert od.scenario_layout(None).n == 4 and od.scenario_layout("six_wheels").n == 6
