"""The estimation API: omnidrive.PoseEstimator (omni-core's slip-aware estimator),
omnidrive.calibrate (omni-sim's wheel calibration of a run) and omnidrive.wiring_self_test
(omni-core's WiringTest in the simulator)."""

from __future__ import annotations

import math
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import omnidrive as od
from drives import calibration_drive

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"


def _rms(a: Any, b: Any) -> float:
    return float(np.sqrt(np.mean(np.asarray(a) ** 2 + np.asarray(b) ** 2)))


def test_estimator_beats_wheel_odometry_on_the_slip_patch() -> None:
    r = od.simulate(SCENARIOS / "slip_patch.toml")
    log = r.log
    path = od.estimate(r)
    est = _rms(path.x - log["x"], path.y - log["y"])
    odo = _rms(log["odo_x"] - log["x"], log["odo_y"] - log["y"])
    assert est < 0.2 * odo, (est, odo)
    # Without the pose sensor the slip weighting and the gyro still beat plain odometry.
    blind = od.estimate(r, fixes=False)
    assert _rms(blind.x - log["x"], blind.y - log["y"]) < odo
    # The binding runs the firmware's estimator: close to what the simulator logged (its
    # residual is the slip monitor's filtered one, ours the sample's).
    assert np.max(np.abs(path.x - log["est_x"])) < 0.01
    assert path.covariance.shape == (len(log["t"]), 3, 3)
    np.testing.assert_allclose(path.covariance, np.swapaxes(path.covariance, 1, 2))
    assert np.all(np.linalg.eigvalsh(path.covariance) > 0)


def test_stationary_robot_converges_to_an_exact_fix() -> None:
    layout = od.Layout.symmetric4(math.radians(30), 0.08)
    e = od.PoseEstimator(layout, position_std=1.0, heading_std=1.0)
    zero = np.zeros(4)
    for _ in range(10):
        e.update(zero, 0.0, dt=0.001)
    fix = (0.4, -0.3, 0.5)
    for _ in range(5):
        assert e.fuse_pose(*fix, age=0.0, position_std=1e-9, heading_std=1e-9)
        for _ in range(10):
            e.update(zero, 0.0, dt=0.001)
    np.testing.assert_allclose(e.pose, fix, atol=1e-6)
    assert np.all(np.diag(e.covariance) < 1e-8)


def test_late_fix_within_the_history_is_applied_and_older_is_refused() -> None:
    layout = od.Layout.regular(3, 0.09)
    e = od.PoseEstimator(layout)
    for _ in range(od.PoseEstimator.HISTORY + 5):
        e.update(np.zeros(3), dt=0.001)
    assert e.fuse_pose(0.01, 0.0, 0.0, age=0.030, position_std=0.001, heading_std=0.01)
    assert e.pose[0] > 0.005
    assert not e.fuse_pose(0.0, 0.0, 0.0, age=0.001 * (od.PoseEstimator.HISTORY + 2))


def test_run_equals_update_and_fuse_one_by_one() -> None:
    layout = od.Layout.mecanum(0.12, 0.1)
    rng = np.random.default_rng(3)
    k = 400
    t = 0.001 * np.arange(1, k + 1)
    speeds = layout.to_wheel_speeds(np.tile([0.5, 0.2, 0.3], (k, 1))) + rng.normal(0, 0.01, (k, 4))
    speeds[150:200, 1] += 0.4  # one wheel spins
    gyro = np.full(k, 0.3)
    fixes = np.array([[0.1005, 0.05, 0.01, 0.0, 0.02], [0.3, 0.14, 0.06, 0.03, 0.02]])
    a = od.PoseEstimator(layout, slip_gain=4.0)
    x, y, h, cov = a.run(t, speeds, gyro, fixes, position_std=0.003, heading_std=0.01)
    b = od.PoseEstimator(layout, slip_gain=4.0)
    # Sample j's tick lasts t[j] - t[j-1], the first as long as the second.
    dts = [t[1] - t[0]] + [t[j] - t[j - 1] for j in range(1, k)]
    for j in range(k):
        b.update(speeds[j], gyro[j], dt=dts[j])
        for f in fixes:
            if t[j - 1] < f[0] <= t[j] if j else f[0] <= t[j]:
                b.fuse_pose(*f[1:], position_std=0.003, heading_std=0.01)
        if j in (0, 149, 201, k - 1):
            np.testing.assert_allclose([x[j], y[j], h[j]], b.pose, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(cov[j], b.covariance, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(a.pose, b.pose)


def test_dropped_samples_are_left_out_and_the_gyro_and_time_still_used() -> None:
    """NaN rim speeds mark dropped samples: the estimator predicts through them and fuses
    the gyro. The truth (numpy, closed form) turns at 1.5 rad/s, then at 0.5 rad/s during
    100 dropped ticks, then at 1.5 again: its heading is 0.15 + 0.05 + 0.15 rad."""
    layout = od.Layout.symmetric4(np.radians(30.0), 0.08)
    dt, k = 0.001, 300
    t = dt * np.arange(1, k + 1)
    omega = np.where((np.arange(k) >= 100) & (np.arange(k) < 200), 0.5, 1.5)
    twists = np.stack([np.full(k, 0.6), np.zeros(k), omega], axis=1)
    speeds = layout.to_wheel_speeds(twists)
    speeds[100:200] = np.nan
    heading_truth = np.cumsum(omega) * dt
    e = od.PoseEstimator(layout)
    x, y, h, cov = e.run(t, speeds, omega)
    assert abs(h[199] - heading_truth[199]) < 2e-3, (h[199], heading_truth[199])
    assert abs(h[-1] - heading_truth[-1]) < 2e-3, (h[-1], heading_truth[-1])
    assert cov[199, 0, 0] > cov[99, 0, 0], "the position grows less certain without wheels"
    # One sample at a time gives the same, and a NaN gyro rate is a missing one.
    f = od.PoseEstimator(layout)
    for j in range(k):
        f.update(speeds[j], omega[j] if j != 250 else np.nan, dt=dt)
    g = od.PoseEstimator(layout)
    g.run(t, speeds, np.where(np.arange(k) == 250, np.nan, omega))
    np.testing.assert_allclose(f.pose, g.pose, rtol=0, atol=1e-12)
    assert abs(f.pose[2] - heading_truth[-1]) < 2e-3


def test_estimate_runs_through_a_log_with_dropped_samples() -> None:
    """A run with the dropped-sample fault (NaN in every measured_k for 20 ms) is estimated
    through. The firmware brakes while it has no sample, so the wheels lock and the robot
    slides on at 1 m/s with its rims at 0.2 m/s for about 50 ms: a rigid motion that neither
    the wheels' residual nor the gyro can see (measured: 4.6 cm at worst, 1.3 mm at the end,
    against 1.8 cm and 1.2 mm without the fault); the camera's fixes pull it back."""
    s = od.load_scenario(SCENARIOS / "slip_patch.toml")
    s = od.apply_overrides(s, {"sim.log_every": 1})
    s.setdefault("fault", []).append({"kind": "dropped_sample", "wheel": 0, "start": 1.0, "end": 1.02})
    r = od.simulate(s)
    assert np.isnan(r.wheel("measured")).any(), "the fault should drop samples"
    path = od.estimate(r)
    err = np.hypot(path.x - r.log["x"], path.y - r.log["y"])
    assert np.isfinite(err).all() and err.max() < 0.06 and err[-1] < 0.003, (err.max(), err[-1])


@pytest.mark.parametrize(
    "call",
    [
        lambda e: e.update([np.inf, 0, 0, 0], dt=0.001),
        lambda e: e.update([0, 0, 0, 0], np.inf, dt=0.001),
        lambda e: e.update([0, 0, 0], dt=0.001),
        lambda e: e.update([0, 0, 0, 0], dt=0.0),
        lambda e: e.update([0, 0, 0, 0], dt=float("nan")),
        lambda e: e.fuse_pose(np.nan, 0, 0),
        lambda e: e.fuse_pose(0, 0, 0, age=-1.0),
        lambda e: e.fuse_pose(0, 0, 0, position_std=0.0),
        lambda e: e.run([0.001, 0.002], [[0, 0, 0, 0], [0, -np.inf, 0, 0]]),
        lambda e: e.run([0.001, 0.002], np.zeros((3, 4))),
        lambda e: e.run([0.002, 0.001], np.zeros((2, 4))),
        lambda e: e.run([0.001, 0.002], np.zeros((2, 4)), [0.0, np.inf]),
        lambda e: e.run([0.001, 0.002], np.zeros((2, 4)), None, [[0.001, 0, 0, np.nan, 0]]),
        lambda e: e.run([0.001, 0.002], np.zeros((2, 4)), None, [[0.001, 0, 0]]),
    ],
)
def test_bad_inputs_are_value_errors(call: Any) -> None:
    e = od.PoseEstimator(od.Layout.symmetric4(0.5, 0.08))
    before = e.pose.copy(), e.covariance.copy()
    with pytest.raises(ValueError) as info:
        call(e)
    assert isinstance(info.value, od.OmniError)
    np.testing.assert_array_equal(e.pose, before[0])
    np.testing.assert_array_equal(e.covariance, before[1])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"slip_gain": -1.0},
        {"wheel_speed": 0.0},
        {"slide_derate": 0.5},
        {"gyro": float("nan")},
        {"no_such_setting": 1.0},
        {"slip_gain": "3"},
        {"pose": (0.0, np.nan, 0.0)},
        {"position_std": -1.0},
    ],
)
def test_bad_configurations_are_value_errors(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ValueError) as info:
        od.PoseEstimator(od.Layout.symmetric4(0.5, 0.08), **kwargs)
    assert isinstance(info.value, od.OmniError)
    assert str(info.value)


def test_settings_default_to_the_cores_and_take_overrides() -> None:
    e = od.PoseEstimator(od.Layout.regular(5, 0.1), slip_gain=1.5)
    assert e.settings == {**od.PoseEstimator.DEFAULTS, "slip_gain": 1.5}
    assert od.PoseEstimator.DEFAULTS["fix_gate"] == pytest.approx(9.21)
    assert e.n == 5
    with pytest.raises(od.LayoutError):
        od.PoseEstimator("not a layout")  # type: ignore[arg-type]


def test_one_estimator_from_many_threads() -> None:
    layout = od.Layout.symmetric4(math.radians(30), 0.08)
    shared = od.PoseEstimator(layout)
    forward = layout.to_wheel_speeds([1.0, 0.0, 0.0])
    errors: list[BaseException] = []

    def work() -> None:
        try:
            for _ in range(500):
                shared.update(forward, 0.0, dt=0.001)
                _ = shared.pose, shared.covariance
            own = od.PoseEstimator(layout)
            own.run(0.001 * np.arange(1, 1001), np.tile(forward, (1000, 1)))
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    # 2000 ticks of 1 ms at 1 m/s, every one applied once.
    ref = od.PoseEstimator(layout)
    ref.run(0.001 * np.arange(1, 2001), np.tile(forward, (2000, 1)), np.zeros(2000))
    np.testing.assert_allclose(shared.pose, ref.pose, atol=1e-9)


def test_calibrate_recovers_the_radius_mismatch_scenarios_errors() -> None:
    s = od.load_scenario(SCENARIOS / "radius_mismatch.toml")
    want = np.asarray(s["robot"]["mismatch"]["wheel_radius"])
    assert np.any(want != 0)
    segs = calibration_drive()
    s = od.apply_overrides(
        s, {"command.waypoint": [], "command.segment": segs, "sim.duration": sum(g["duration"] for g in segs)}
    )
    fit = od.calibrate(od.simulate(s))
    np.testing.assert_allclose(fit.radius_scales, 1.0 + want, atol=0.005)
    angles = np.radians(s["robot"]["mismatch"]["drive_angle_deg"])
    np.testing.assert_allclose(fit.angle_offsets, angles, atol=np.radians(0.5))
    assert fit.used > 10 and fit.windows >= fit.used
    assert np.all(fit.radius_std < 0.01)
    assert fit.layout.n == 4
    nominal = od.Layout.symmetric4(math.radians(s["robot"]["layout"]["phi_deg"]), s["robot"]["layout"]["radius"])
    np.testing.assert_allclose(fit.layout.drive_angles - nominal.drive_angles, fit.angle_offsets, atol=1e-9)


def test_calibrate_refuses_a_run_without_pose_frames_or_windows() -> None:
    blind = od.simulate(od.apply_overrides(SCENARIOS / "slip_patch.toml", {"sensors.pose.enabled": False}))
    with pytest.raises(ValueError, match="pose-sensor frames") as info:
        od.calibrate(blind)
    assert isinstance(info.value, od.OmniError)
    short = od.simulate(od.apply_overrides(SCENARIOS / "slip_patch.toml", {"sim.duration": 0.3}))
    with pytest.raises(od.OmniError, match="windows"):
        od.calibrate(short, window=1.0)
    with pytest.raises(ValueError):
        od.calibrate(od.simulate(SCENARIOS / "slip_patch.toml"), window=-1.0)


def test_wiring_self_test_names_a_swapped_pair_and_passes_a_correct_robot() -> None:
    ok = od.wiring_self_test()
    assert ok.consistent and ok.fault == "Consistent" and ok.wheels == ()
    assert ok.margin > 3
    bad = od.wiring_self_test(**{"robot.wiring.swapped_wheels": [1, 3]})
    assert not bad.consistent
    assert (bad.fault, bad.wheels) == ("SwappedWheels", (1, 3))
    kiwi = od.wiring_self_test(
        {"robot": {"layout": {"kind": "regular", "wheels": 3, "radius": 0.09, "offset_deg": 60.0}}},
        **{"robot.wiring.inverted_motors": [2]},
    )
    assert (kiwi.fault, kiwi.wheels) == ("InvertedMotor", (2,))


def test_estimated_path_plot_draws_paths_and_ellipses() -> None:
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure
    from matplotlib.patches import Ellipse

    from omnidrive import plot

    r = od.simulate(SCENARIOS / "slip_patch.toml")
    ax = Figure().add_subplot()
    fig = plot.estimated_path(r, ax, ellipses=5)
    assert fig is ax.get_figure()
    labels = [line.get_label() for line in ax.get_lines()]
    assert {"true path", "wheel odometry", "estimated path"} <= set(labels)
    ellipses = [p for p in ax.patches if isinstance(p, Ellipse)]
    assert len(ellipses) == 5
    # A 3-sigma ellipse of a (sx, sy) diagonal covariance has axes 6 sx and 6 sy.
    cov = np.zeros((2, 3, 3))
    cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2] = 0.04, 0.01, 1.0
    ax2 = Figure().add_subplot()
    plot.estimated_path((np.zeros(2), np.zeros(2), np.zeros(2), cov), ax2, ellipses=1)
    (e,) = [p for p in ax2.patches if isinstance(p, Ellipse)]
    assert sorted([e.width, e.height]) == pytest.approx([0.6, 1.2])
    with pytest.raises(ValueError):
        plot.estimated_path((np.zeros(2), np.zeros(3), np.zeros(2), cov), Figure().add_subplot())
