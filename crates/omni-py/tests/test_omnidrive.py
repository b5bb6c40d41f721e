"""Tests of the omnidrive package: every public function, numbers against numpy and the
Rust side, batches against loops, bad input of every kind, the figures and the CLI."""

from __future__ import annotations

import json
import multiprocessing
import pickle
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import omnidrive as od

ROOT = Path(__file__).resolve().parents[3]
PHI = np.radians(30.0)


def layouts() -> list[od.Layout]:
    rng = np.random.default_rng(1)
    out = [
        od.Layout.symmetric4(PHI, 0.08),
        od.Layout.asymmetric4(np.radians(30), np.radians(50), 0.08),
        od.Layout.regular(3, 0.1),
        od.Layout.regular(6, 0.12, 0.3),
        od.Layout.mecanum(0.3, 0.25),
        od.Layout([0.1, 2.0, 4.0, 5.5, 1.2], [0.1, 0.12, 0.09, 0.11, 0.1], [0.0, 0.3, -0.2, 0.0, 0.1]),
    ]
    for n in (3, 5, 8):
        pos = rng.uniform(-0.2, 0.2, (n, 2))
        out.append(od.Layout.from_wheels(pos, rng.uniform(0, 2 * np.pi, n), rng.uniform(-0.5, 0.5, n)))
    return out


@pytest.mark.parametrize("layout", layouts(), ids=lambda l: f"n{l.n}")
def test_pinv_against_numpy(layout: od.Layout) -> None:
    d = layout.D
    assert d.shape == (layout.n, 3)
    np.testing.assert_allclose(layout.D_pinv, np.linalg.pinv(d), atol=1e-10)
    np.testing.assert_allclose(layout.P, np.eye(layout.n) - d @ np.linalg.pinv(d), atol=1e-10)
    # The four Moore-Penrose conditions, on our D+ (numpy's SVD pinv above is the oracle).
    p = layout.D_pinv
    np.testing.assert_allclose(d @ p @ d, d, atol=1e-12)
    np.testing.assert_allclose(p @ d @ p, p, atol=1e-12)
    np.testing.assert_allclose((d @ p).T, d @ p, atol=1e-12)
    np.testing.assert_allclose((p @ d).T, p @ d, atol=1e-12)


@pytest.mark.parametrize("layout", layouts(), ids=lambda l: f"n{l.n}")
def test_kinematics_single_and_batch(layout: od.Layout) -> None:
    rng = np.random.default_rng(2)
    twists = rng.normal(size=(50, 3))
    speeds = layout.to_wheel_speeds(twists)
    assert speeds.shape == (50, layout.n)
    np.testing.assert_allclose(speeds, twists @ layout.D.T, atol=1e-12)
    # A batch equals a loop over single samples.
    for k in range(5):
        np.testing.assert_array_equal(layout.to_wheel_speeds(twists[k]), speeds[k])
    np.testing.assert_allclose(layout.to_twist(speeds), twists, atol=1e-9)
    np.testing.assert_allclose(layout.slip_residual(speeds), 0.0, atol=1e-9)
    m = rng.normal(size=(20, layout.n))
    fixed = layout.make_consistent(m)
    np.testing.assert_allclose(layout.slip_residual(fixed), 0.0, atol=1e-9)
    np.testing.assert_allclose(layout.slip_residual(m), m @ layout.P.T, atol=1e-12)
    np.testing.assert_allclose(layout.make_consistent(m[3]), fixed[3], atol=1e-15)
    assert layout.to_twist(m[0]).shape == (3,)


def test_array_likes() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    ref = layout.to_wheel_speeds(np.array([1.0, 0.5, 2.0]))
    for x in ([1, 0.5, 2], (1, 0.5, 2), np.array([1, 0.5, 2], dtype=np.float32), np.array([[1.0, 9, 0.5, 9, 2.0]])[0, ::2]):
        np.testing.assert_allclose(layout.to_wheel_speeds(x), ref, rtol=1e-6)
    big = np.arange(15, dtype=np.int64).reshape(5, 3)
    np.testing.assert_allclose(layout.to_wheel_speeds(big), big @ layout.D.T)
    # Fortran order and a transposed view.
    f = np.asfortranarray(np.arange(12.0).reshape(4, 3))
    np.testing.assert_allclose(layout.to_wheel_speeds(f), f @ layout.D.T)
    np.testing.assert_allclose(layout.to_wheel_speeds(f.T.T), f @ layout.D.T)


def test_large_batch_releases_the_interpreter() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    t = np.random.default_rng(3).normal(size=(20_000, 3))
    np.testing.assert_allclose(layout.to_wheel_speeds(t), t @ layout.D.T, atol=1e-12)


def test_paper_numbers() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    assert layout.effective_motors(0.0) == pytest.approx(4 * np.cos(PHI))
    assert layout.effective_motors(np.pi / 2) == pytest.approx(4 * np.sin(PHI))
    assert layout.effective_motors(0.0, healthy=[False, True, True, True]) == pytest.approx(2 * np.cos(PHI))
    h = np.linspace(0, 2 * np.pi, 9)
    assert layout.effective_motors(h).shape == (9,)
    assert layout.roller_share(np.pi / 2) == pytest.approx(0.5)
    assert layout.roller_share(0.0) < 0.15
    np.testing.assert_allclose(od.Layout.symmetric4(np.radians(45), 0.08).roller_share(h), 1 - np.sqrt(0.5))
    assert od.Layout.symmetric4(np.radians(9), 0.08).roller_share(np.pi / 2) > 0.8
    # The consistency check v1 - v2 + v3 - v4 = 0.
    m = np.array([0.3, -1.2, 0.7, 2.0])
    np.testing.assert_allclose(layout.slip_residual(m), (m[0] - m[1] + m[2] - m[3]) / 4 * np.array([1, -1, 1, -1]))
    # Mecanum = WPILib.
    mec = od.Layout.mecanum(0.3, 0.25)
    vx, vy, w = 0.4, -0.3, 1.1
    np.testing.assert_allclose(mec.to_wheel_speeds([vx, vy, w]), [vx - vy - 0.55 * w, vx + vy + 0.55 * w, vx + vy - 0.55 * w, vx - vy + 0.55 * w])


def test_robot() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    robot = od.Robot(layout, 2.5, alpha=0.5)
    assert robot.inertia == pytest.approx(0.5 * 2.5 * 0.08**2)
    assert robot.C.shape == (3, 4) and robot.C_pinv.shape == (4, 3)
    np.testing.assert_allclose(robot.C_pinv, np.linalg.pinv(robot.C), atol=1e-10)
    a = np.random.default_rng(4).normal(size=(30, 3))
    f = robot.forces(a)
    np.testing.assert_allclose(robot.accelerations(f), a, atol=1e-10)
    np.testing.assert_allclose(f @ np.array([1, -1, 1, -1]), 0.0, atol=1e-10)  # no kernel part
    np.testing.assert_allclose(robot.forces(a[0]), f[0])
    same = od.Robot(layout, 2.5, inertia=robot.inertia)
    np.testing.assert_allclose(same.C, robot.C)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda l: l.to_wheel_speeds([1.0, 2.0]), r"twist: expected shape \(3,\)"),
        (lambda l: l.to_wheel_speeds([[1.0, 2.0, np.nan]]), "twist: contains NaN"),
        (lambda l: l.to_twist(["a", "b", "c", "d"]), "wheel_speeds: expected real numbers"),
        (lambda l: l.to_twist([True, False, True, True]), "wheel_speeds: expected real numbers"),
        (lambda l: l.to_twist([[1, 2], [3]]), "wheel_speeds: not an array"),
        (lambda l: l.to_twist(np.zeros((2, 2, 4))), r"wheel_speeds: expected shape"),
        (lambda l: l.slip_residual([1.0, np.inf, 0, 0]), "wheel_speeds: contains NaN or infinity"),
        (lambda l: l.roller_share([[0.0]]), "direction"),
        (lambda l: l.effective_motors(float("nan")), "direction: contains NaN"),
        (lambda l: l.effective_motors(0.0, healthy=[True]), "healthy: expected 4"),
        (lambda l: od.Robot(l, 2.5).forces([1, 0, 0]), "exactly one of alpha and inertia"),
        (lambda l: od.Robot(l, 2.5, alpha=0.5, inertia=0.01), "exactly one of alpha and inertia"),
        (lambda l: od.Robot(l, -1.0, alpha=0.5), "mass must be strictly positive"),
        (lambda l: od.Robot(l, 2.5, alpha=0.0), "alpha must be strictly positive"),
        (lambda l: od.Robot("layout", 2.5, alpha=0.5), "layout: expected an omnidrive.Layout"),  # type: ignore[arg-type]
    ],
)
def test_bad_inputs(call, match) -> None:  # type: ignore[no-untyped-def]
    layout = od.Layout.symmetric4(PHI, 0.08)
    with pytest.raises(ValueError, match=match) as info:
        call(layout)
    assert isinstance(info.value, od.OmniError)


def test_bad_layouts() -> None:
    for make in (
        lambda: od.Layout.symmetric4(0.0, 0.08),
        lambda: od.Layout.symmetric4(np.nan, 0.08),
        lambda: od.Layout.mecanum(0.0, 0.2),
        lambda: od.Layout([0.0, 0.0, 0.0]),
        lambda: od.Layout([0.0, 1.0]),
        lambda: od.Layout(np.zeros(9)),
        lambda: od.Layout([0.0, 2.0, 4.0], distances=[0.1, -0.1, 0.1]),
        lambda: od.Layout.regular(2),
        lambda: od.Layout.from_wheels([[0, 0], [1, 1]], [0.0, 1.0]),
        lambda: od.Layout([0.0, 2.0, 4.0], roller_angles=1.5),
    ):
        with pytest.raises(od.LayoutError):
            make()
    with pytest.raises(od.ShapeError, match="distances"):
        od.Layout([0.0, 2.0, 4.0], distances=[0.1, 0.1])


def test_simulate_and_summary(tmp_path: Path) -> None:
    s = od.default_scenario()
    s["sim"]["duration"] = 1.0
    r = od.simulate(s)
    assert r.summary["wheels"] == 4 and r.summary["duration_s"] == pytest.approx(1.0)
    assert r.log["t"].shape == r.log["vx"].shape and len(r.log["t"]) == 1000
    assert r.wheel("rim").shape == (1000, 4)
    assert pickle.loads(pickle.dumps(r)).summary == r.summary
    # From a TOML path, equal to the same scenario as a dict.
    path = ROOT / "scenarios" / "slip_patch.toml"
    a = od.simulate(path)
    b = od.simulate(od.load_scenario(path))
    np.testing.assert_array_equal(a.log["x"], b.log["x"])
    assert a.summary["slip_detected"] >= 1


def test_scenario_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nmass = 2.0\nmas = 3.0\n")
    with pytest.raises(od.ScenarioError, match="line 3"):
        od.load_scenario(bad)
    with pytest.raises(od.ScenarioError, match="unknown field"):
        od.simulate({"robot": {"mas": 3.0}})
    with pytest.raises(od.ScenarioError, match="sim.step"):
        od.simulate(od.apply_overrides(od.default_scenario(), {"sim.step": -1.0}))
    with pytest.raises(od.ScenarioError):
        od.simulate(42)  # type: ignore[arg-type]
    with pytest.raises(od.ScenarioError):
        od.simulate_batch(None)


def _short(duration: float = 0.3) -> dict:  # type: ignore[type-arg]
    s = od.default_scenario(demo=False)
    s["sim"]["duration"] = duration
    s["command"]["segment"] = [{"duration": duration, "vx": 1.0, "vy": 0.0, "omega": 0.0, "frame": "body"}]
    return s


def test_batch_equals_loop_and_grid() -> None:
    base = _short()
    variants = [{"robot.mass": m} for m in (2.0, 2.5, 3.0)]
    batch = od.simulate_batch(base, variants)
    for v, r in zip(variants, batch):
        single = od.simulate(od.apply_overrides(base, v))
        np.testing.assert_array_equal(single.log["vx"], r.log["vx"])
        assert r.scenario["robot"]["mass"] == v["robot.mass"]
    grid = od.simulate_batch(base, grid={"robot.mass": [2.0, 3.0], "floor.mu": [0.5, 0.8]})
    assert [(g.scenario["robot"]["mass"], g.scenario["floor"]["mu"]) for g in grid] == [(2.0, 0.5), (2.0, 0.8), (3.0, 0.5), (3.0, 0.8)]


def test_batch_on_a_process_pool() -> None:
    base = _short(0.2)
    variants = [{"controller.translation_tau": t} for t in (0.02, 0.04, 0.08)]
    # "spawn": a forked child would inherit the parent's Rust thread pool without its threads.
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        remote = od.simulate_batch(base, variants, executor=pool, chunk_size=2)
    local = od.simulate_batch(base, variants)
    for a, b in zip(remote, local):
        np.testing.assert_array_equal(a.log["vx"], b.log["vx"])


def test_controller() -> None:
    c = od.Controller()
    assert c.n == 4
    out = c.step((1.0, 0.0, 0.0), [0.0] * 4, 0.001)
    assert out["forces"].shape == (4,) and not out["brake"]
    bad = c.step(None, [np.nan, 0, 0, 0], 0.001)
    assert bad.brake and od.Faults.INVALID_SAMPLE in bad.faults and np.all(bad.voltages == 0)
    assert bad["brake"] and bad["faults"] & 1  # mapping access, as before
    assert c.set_healthy([False, True, True, True])
    out = c.step((1.0, 0.0, 0.0), [0.0] * 4, 0.001)
    assert out["forces"][0] == 0.0
    with pytest.raises(od.ShapeError):
        c.step(None, [0.0] * 3, 0.001)
    with pytest.raises(od.ControllerError):
        c.set_healthy([True])
    with pytest.raises(ValueError, match="frame: expected 'body' or 'field', got 'world'") as info:
        c.step((1, 0, 0), [0.0] * 4, 0.001, frame="world")
    assert isinstance(info.value, od.ControllerError)


def test_figures(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from omnidrive import plot

    for path in plot.save_paper_figures(tmp_path):
        assert Path(path).stat().st_size > 10_000
    t, w = od.fig10(0.8, 0.001, 0.6)
    assert t.shape == w.shape and w[-1] > 200
    files = plot.save_run(od.simulate(_short()), tmp_path / "run")
    assert len(files) == 4 and all(Path(f).stat().st_size > 10_000 for f in files)


def test_cli(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    out = subprocess.run([sys.executable, "-m", "omnidrive", "figures", "--out", str(tmp_path / "f")], capture_output=True, text=True, check=True)
    assert "fig9.png" in out.stdout
    scen = tmp_path / "s.toml"
    scen.write_text('[sim]\nduration = 0.3\n[command]\nsegment = [{ duration = 0.3, vx = 0.5 }]\n')
    out = subprocess.run([sys.executable, "-m", "omnidrive", "simulate", str(scen), "--out", str(tmp_path / "s")], capture_output=True, text=True, check=True)
    assert "tracking_rms" in out.stdout
    assert json.loads((tmp_path / "s" / "summary.json").read_text())["wheels"] == 4
    bad = subprocess.run([sys.executable, "-m", "omnidrive", "simulate", str(tmp_path / "missing.toml")], capture_output=True, text=True)
    assert bad.returncode == 1 and "omnidrive:" in bad.stderr


def test_readme_example() -> None:
    """The README's Python example, verbatim (it plots: needs the plot extra)."""
    pytest.importorskip("matplotlib")
    text = (ROOT / "README.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "README.md", "exec"), {})
