"""The whole core reachable from Python: wheel geometry, top speed, desaturation, odometry,
rad/s conversion, the bridge from an analysis robot to a scenario, the degree trap and
non-numbers, each against an independent reference (numpy, closed forms, the simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import omnidrive as od

PHI = np.radians(30.0)


def test_wheel_geometry_is_public_and_rebuilds_the_layout() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    p, d, g = layout.positions, layout.drive_angles, layout.roller_angles
    assert p.shape == (4, 2) and d.shape == (4,) and g.shape == (4,)
    # DESIGN.md: motor axes at phi - pi/2, pi/2 - phi, pi/2 + phi, -pi/2 - phi; wheel 0 front-right.
    axes = np.array([PHI - np.pi / 2, np.pi / 2 - PHI, np.pi / 2 + PHI, -np.pi / 2 - PHI])
    np.testing.assert_allclose(p, 0.08 * np.c_[np.cos(axes), np.sin(axes)], atol=1e-15)
    assert p[0, 0] > 0 and p[0, 1] < 0  # front-right
    np.testing.assert_allclose(layout.D, od.Layout.from_wheels(p, d, g).D, atol=1e-15)
    # D from the rolling constraint, computed here from the public geometry.
    e = np.c_[np.cos(d), np.sin(d)] + np.tan(g)[:, None] * np.c_[np.sin(d), -np.cos(d)]
    np.testing.assert_allclose(layout.D, np.c_[e, p[:, 0] * e[:, 1] - p[:, 1] * e[:, 0]], atol=1e-15)
    mec = od.Layout.mecanum(0.3, 0.25)
    np.testing.assert_allclose(mec.roller_angles, np.pi / 4 * np.array([1, -1, -1, 1]))
    k = od.Layout.regular(6, 0.1).kernel
    assert k.shape == (6, 3)
    np.testing.assert_allclose(k.T @ k, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(od.Layout.regular(6, 0.1).D.T @ k, 0.0, atol=1e-12)


def test_top_speed_against_the_definition() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    h = np.linspace(0, 2 * np.pi, 37)
    top = layout.top_speed(h, 4.0)
    unit = np.c_[np.cos(h), np.sin(h), np.zeros_like(h)] @ layout.D.T
    np.testing.assert_allclose(top, 4.0 / np.abs(unit).max(axis=1), rtol=1e-12)
    assert layout.top_speed(0.0, 4.0) == pytest.approx(4.0 / np.cos(PHI))
    with pytest.raises(od.LayoutError, match="max_wheel_speed"):
        layout.top_speed(0.0, -1.0)


def test_desaturate_keeps_the_direction_and_the_limit() -> None:
    layout = od.Layout.mecanum(0.3, 0.25)
    twist = np.array([3.0, -2.0, 4.0])
    out, k = layout.desaturate(twist, 2.0)
    assert isinstance(k, float) and 0 < k < 1
    np.testing.assert_allclose(out, k * twist)
    assert np.abs(layout.to_wheel_speeds(out)).max() == pytest.approx(2.0)
    batch, ks = layout.desaturate(np.array([twist, twist / 100]), 2.0)
    assert batch.shape == (2, 3) and ks.shape == (2,) and ks[1] == 1.0
    rot, kr = layout.desaturate([0.5, 0.0, 3.0], 2.0, priority="rotation")
    assert rot[2] == 3.0 and np.abs(layout.to_wheel_speeds(rot)).max() <= 2.0 + 1e-12
    with pytest.raises(od.ShapeError, match="priority"):
        layout.desaturate(twist, 2.0, priority="sideways")  # type: ignore[arg-type]


def _se2(pose: np.ndarray, twist: np.ndarray, dt: float) -> np.ndarray:
    """Exact SE(2) integration of a constant body twist (independent reference)."""
    x, y, th = pose
    vx, vy, w = twist
    if abs(w) < 1e-12:
        dx, dy = vx * dt, vy * dt
    else:
        dx = (math.sin(w * dt) * vx - (1 - math.cos(w * dt)) * vy) / w
        dy = ((1 - math.cos(w * dt)) * vx + math.sin(w * dt) * vy) / w
    return np.array([x + math.cos(th) * dx - math.sin(th) * dy, y + math.sin(th) * dx + math.cos(th) * dy,
                     math.atan2(math.sin(th + w * dt), math.cos(th + w * dt))])


def test_odometry_and_integrate_odometry_against_exact_se2() -> None:
    rng = np.random.default_rng(5)
    twists = rng.normal(0, 1, (500, 3))
    poses = od.integrate_odometry(twists, 0.002, pose=(0.3, -0.1, 0.2))
    ref = np.array([0.3, -0.1, 0.2])
    o = od.Odometry((0.3, -0.1, 0.2))
    for k, t in enumerate(twists):
        ref = _se2(ref, t, 0.002)
        np.testing.assert_allclose(poses[k], ref, atol=1e-9)
        np.testing.assert_array_equal(o.update(t, 0.002), poses[k])
    # A gyro with weight 1 replaces the wheels' rotation.
    turned = od.integrate_odometry(np.tile([0.0, 0.0, 1.0], (100, 1)), 0.01, gyro_rates=np.full(100, 2.0), gyro_weight=1.0)
    assert turned[-1, 2] == pytest.approx(2.0)
    o.reset([0, 0, 0])
    np.testing.assert_array_equal(o.pose, [0, 0, 0])
    with pytest.raises(od.ShapeError, match=r"row 3"):
        od.integrate_odometry(np.r_[np.zeros((3, 3)), [[np.nan, 0, 0]]], 0.01)
    with pytest.raises(od.ShapeError, match="gyro_weight"):
        od.Odometry(gyro_weight=2.0)


def test_rim_speed_conversion() -> None:
    assert od.rim_speed(40.0, 0.025) == pytest.approx(1.0)
    np.testing.assert_allclose(od.wheel_angular_speed(np.array([1.0, -0.5]), 0.025), [40.0, -20.0])
    layout = od.Layout.mecanum(0.3, 0.25)
    w = od.wheel_angular_speed(layout.to_wheel_speeds([1, 0, 0]), 0.05)
    np.testing.assert_allclose(od.rim_speed(w, 0.05), layout.to_wheel_speeds([1, 0, 0]))
    for bad in (0.0, -0.1, float("nan"), "0.05"):
        with pytest.raises(od.LayoutError, match="wheel_radius"):
            od.rim_speed(1.0, bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "make",
    [
        lambda: od.Layout.symmetric4(30, 0.08),
        lambda: od.Layout.asymmetric4(0.5, 50, 0.08),
        lambda: od.Layout.regular(3, 0.1, 90),
        lambda: od.Layout([0, 120, 240], 0.1),
        lambda: od.Layout.from_wheels([[0.1, 0], [0, 0.1], [-0.1, 0]], [90, 180, 270]),
    ],
)
def test_degree_trap(make) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(od.LayoutError, match=r"radians.*math\.radians") as info:
        make()
    assert isinstance(info.value, ValueError)


def test_angles_within_a_turn_are_radians_and_strings_are_rejected() -> None:
    od.Layout.symmetric4(-2 * np.pi + 0.5, 0.08)  # inside [-2 pi, 2 pi]: accepted
    for bad in ("0.5", b"0.5", True, [0.5]):
        with pytest.raises(od.LayoutError, match="phi: expected a real number"):
            od.Layout.symmetric4(bad, 0.08)  # type: ignore[arg-type]
    # None is phi not given (phi_deg may give it instead).
    with pytest.raises(od.LayoutError, match="phi: missing"):
        od.Layout.symmetric4(None, 0.08)
    with pytest.raises(od.LayoutError, match="robot_radius: expected a real number"):
        od.Layout.symmetric4(0.5, "0.08")  # type: ignore[arg-type]
    with pytest.raises(od.LayoutError, match="mass: expected a real number"):
        od.Robot(od.Layout.symmetric4(0.5), "2.5", alpha=0.5)  # type: ignore[arg-type]
    assert od.Layout.symmetric4(np.float32(0.5), np.int64(1)) == od.Layout.symmetric4(float(np.float32(0.5)), 1.0)


def test_regular_is_the_cores_and_layout_radius_is_the_presets() -> None:
    kiwi = od.Layout.regular(3, 0.1, 0.3)
    th = 0.3 + 2 * np.pi * np.arange(3) / 3
    np.testing.assert_allclose(kiwi.positions, 0.1 * np.c_[np.cos(th), np.sin(th)], atol=1e-15)
    assert kiwi.robot_radius == 0.1
    lo, hi = od._core.wheel_counts()
    assert (lo, hi) == (3, 8)
    with pytest.raises(od.LayoutError, match="9 wheels: omnidrive supports 3 to 8"):
        od.Layout.regular(9)


def test_scenario_for_simulates_the_analysis_robot() -> None:
    layout = od.Layout.asymmetric4(np.radians(35), np.radians(55), 0.09)
    robot = od.Robot(layout, 3.1, alpha=0.6)
    s = od.scenario_for(robot, overrides={"sim.duration": 0.3,
                                          "command.segment": [{"duration": 0.3, "vx": 0.5, "omega": 1.0}]})
    assert s["robot"]["layout"]["kind"] == "asymmetric4"
    assert s["robot"]["mass"] == 3.1 and s["robot"]["inertia"] == robot.inertia
    # The controller the simulator builds from it has the analysis robot's D.
    c = od.Controller(s)
    out = c.step((0.5, 0.0, 1.0), layout.to_wheel_speeds([0.5, 0.0, 1.0]), 0.001)
    np.testing.assert_allclose(out.estimate, [0.5, 0.0, 1.0], atol=1e-9)
    run = od.simulate(s)
    assert run.summary["wheels"] == 4 and run.log["t"][-1] == pytest.approx(0.3)
    # Any layout, through its wheels (degrees in the scenario).
    five = od.Layout([0.1, 1.3, 2.5, 3.8, 5.0], 0.1)
    s5 = od.scenario_for(five)
    assert s5["robot"]["layout"]["kind"] == "wheels" and len(s5["robot"]["layout"]["wheel"]) == 5
    c5 = od.Controller(s5)
    m = five.to_wheel_speeds([0.3, -0.2, 0.7])
    np.testing.assert_allclose(c5.step(None, m, 0.001).estimate, [0.3, -0.2, 0.7], atol=1e-9)
    with pytest.raises(od.ScenarioError, match="robot: expected an omnidrive.Layout or Robot"):
        od.scenario_for("robot")  # type: ignore[arg-type]


def test_batches_of_every_width_and_empty_batches() -> None:
    for n in range(3, 9):
        layout = od.Layout.regular(n, 0.1)
        assert layout.to_wheel_speeds(np.zeros((0, 3))).shape == (0, n)
        assert layout.to_twist(np.zeros((0, n))).shape == (0, 3)
    robot = od.Robot(od.Layout.regular(5, 0.1), 2.0, alpha=0.5)
    f = np.random.default_rng(1).normal(size=(7, 5))
    np.testing.assert_allclose(robot.wheel_speed_increments(f, 0.01),
                               0.01 * f @ (robot.layout.D @ robot.C).T, atol=1e-12)
