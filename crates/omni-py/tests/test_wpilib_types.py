"""omnidrive.wpilib against robotpy-wpimath (WPILib) as the oracle: a layout from a
MecanumDriveKinematics gives its toWheelSpeeds and toChassisSpeeds for random twists and wheel
speeds, rectangular and other wheel positions; twists, poses and wheel speeds go to WPILib's
types and back bit for bit; a body twist moves a pose as WPILib's Pose2d.exp does, and a field-frame
command turns into the body frame as fromFieldRelativeSpeeds does. Without
robotpy-wpimath every function is a MissingDependencyError naming the package."""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
import pytest

import omnidrive as od
from omnidrive import wpilib

# Wheel positions FL, FR, RL, RR (m): rectangles, then a trapezoid, a centre off the middle,
# wheels of different sizes of robot, and wheels mirrored (the "front" ones behind).
GEOMETRIES = [
    ((0.3, 0.25), (0.3, -0.25), (-0.3, 0.25), (-0.3, -0.25)),
    ((0.2, 0.4), (0.2, -0.4), (-0.2, 0.4), (-0.2, -0.4)),
    ((0.25, 0.2), (0.25, -0.2), (-0.3, 0.3), (-0.3, -0.3)),
    ((0.4, 0.3), (0.4, -0.2), (-0.2, 0.3), (-0.2, -0.2)),
    ((0.31, 0.22), (0.27, -0.26), (-0.33, 0.2), (-0.29, -0.24)),
    ((-0.3, 0.25), (-0.3, -0.25), (0.3, 0.25), (0.3, -0.25)),
]


def kinematics(wheels: tuple[tuple[float, float], ...]) -> Any:
    pytest.importorskip("wpimath")
    from wpimath.geometry import Translation2d
    from wpimath.kinematics import MecanumDriveKinematics

    return MecanumDriveKinematics(*(Translation2d(x, y) for x, y in wheels))


@pytest.mark.parametrize("wheels", GEOMETRIES)
def test_a_layout_from_kinematics_drives_as_wpilib(wheels: tuple[tuple[float, float], ...]) -> None:
    kin = kinematics(wheels)
    from wpimath.kinematics import ChassisSpeeds, MecanumDriveWheelSpeeds

    layout = wpilib.layout_from_kinematics(kin)
    # The spelling, on the compiled class, is the same function.
    assert od.Layout.from_wpilib(kin) == layout
    np.testing.assert_array_equal(layout.positions, wheels)
    rng = np.random.default_rng(25)
    twists = rng.normal(size=(50, 3)) * [2.0, 2.0, 6.0]
    ours = layout.to_wheel_speeds(twists)
    for t, o in zip(twists, ours):
        s = kin.toWheelSpeeds(ChassisSpeeds(*t))
        np.testing.assert_allclose(o, [s.frontLeft, s.frontRight, s.rearLeft, s.rearRight], rtol=0, atol=1e-13)
    # Measured wheel speeds, consistent or not (slipping): the least-squares twist of both.
    speeds = np.concatenate([ours[:10], rng.normal(size=(40, 4))])
    for m, back in zip(speeds, layout.to_twist(speeds)):
        c = kin.toChassisSpeeds(MecanumDriveWheelSpeeds(*m))
        np.testing.assert_allclose(back, [c.vx, c.vy, c.omega], rtol=0, atol=1e-12)


def test_rectangular_wheels_give_the_mecanum_preset() -> None:
    layout = wpilib.layout_from_kinematics(kinematics(GEOMETRIES[0]))
    assert layout == od.Layout.mecanum(0.3, 0.25) and layout.kind == "mecanum"
    other = wpilib.layout_from_kinematics(kinematics(GEOMETRIES[2]))
    assert other.kind != "mecanum"
    np.testing.assert_array_equal(other.drive_angles, np.zeros(4))
    np.testing.assert_allclose(other.roller_angles, np.radians([45, -45, -45, 45]), rtol=0, atol=1e-15)


def test_the_signs_of_each_wheel_are_wpilibs() -> None:
    """Named cases, so a sign error shows which wheel: forward drives every wheel forward,
    strafing left turns FL and RR backwards, turning left (counter-clockwise) FL and RL."""
    kin = kinematics(GEOMETRIES[0])
    from wpimath.kinematics import ChassisSpeeds

    layout = wpilib.layout_from_kinematics(kin)
    for twist, signs in [((1, 0, 0), (1, 1, 1, 1)), ((0, 1, 0), (-1, 1, 1, -1)), ((0, 0, 1), (-1, 1, -1, 1))]:
        theirs = wpilib.wheel_speeds_from_mecanum_wheel_speeds(kin.toWheelSpeeds(ChassisSpeeds(*twist)))
        np.testing.assert_array_equal(np.sign(theirs), signs)
        np.testing.assert_allclose(layout.to_wheel_speeds(twist), theirs, rtol=0, atol=1e-15)


def test_positions_no_layout_can_hold_are_a_layout_error() -> None:
    # FL and RR on the line x + y = 1, FR and RL on x - y = 1: a rotation looks like a
    # translation (WPILib accepts it; its toChassisSpeeds is then one of many twists).
    for wheels in [((1.0, 0.0), (0.5, -0.5), (1.0, 0.0), (0.0, 1.0)), ((0.0, 0.0),) * 4]:
        with pytest.raises(od.LayoutError, match=r"kinematics: wheels FL, FR, RL, RR at"):
            wpilib.layout_from_kinematics(kinematics(wheels))
    with pytest.raises(od.LayoutError, match="expected a wpimath MecanumDriveKinematics, got Layout"):
        wpilib.layout_from_kinematics(od.Layout.mecanum(0.3, 0.25))  # type: ignore[arg-type]


def test_twists_go_to_chassis_speeds_and_back_bit_for_bit() -> None:
    pytest.importorskip("wpimath")
    from wpimath.kinematics import ChassisSpeeds

    twists = np.random.default_rng(3).normal(size=(20, 3)) * [1.0, 1.0e-300, 1.0e300]
    speeds = wpilib.chassis_speeds_from_twist(twists)
    assert isinstance(speeds, list) and len(speeds) == 20
    for t, s in zip(twists, speeds):
        assert (s.vx, s.vy, s.omega) == tuple(t)
    np.testing.assert_array_equal(wpilib.twist_from_chassis_speeds(speeds), twists)
    one = wpilib.chassis_speeds_from_twist([0.4, -0.3, 1.1])
    assert isinstance(one, ChassisSpeeds) and (one.vx, one.vy, one.omega) == (0.4, -0.3, 1.1)
    np.testing.assert_array_equal(wpilib.twist_from_chassis_speeds(ChassisSpeeds(0.4, -0.3, 1.1)), [0.4, -0.3, 1.1])
    assert wpilib.twist_from_chassis_speeds([]).shape == (0, 3) and wpilib.chassis_speeds_from_twist(np.empty((0, 3))) == []


def test_wheel_speeds_keep_wpilibs_order() -> None:
    pytest.importorskip("wpimath")
    from wpimath.kinematics import MecanumDriveWheelSpeeds

    s = wpilib.mecanum_wheel_speeds_from_wheel_speeds(np.array([1.0, 2.0, 3.0, 4.0]))
    assert isinstance(s, MecanumDriveWheelSpeeds)
    assert (s.frontLeft, s.frontRight, s.rearLeft, s.rearRight) == (1.0, 2.0, 3.0, 4.0)
    m = np.random.default_rng(4).normal(size=(5, 4))
    both = wpilib.mecanum_wheel_speeds_from_wheel_speeds(m)
    assert isinstance(both, list) and len(both) == 5
    np.testing.assert_array_equal(wpilib.wheel_speeds_from_mecanum_wheel_speeds(both), m)
    np.testing.assert_array_equal(wpilib.wheel_speeds_from_mecanum_wheel_speeds(MecanumDriveWheelSpeeds(1, 2, 3, 4)), [1, 2, 3, 4])


def test_poses_go_to_pose2d_and_back_bit_for_bit() -> None:
    pytest.importorskip("wpimath")
    from wpimath.geometry import Pose2d, Rotation2d

    poses = np.random.default_rng(5).normal(size=(30, 3)) * [10.0, 10.0, 20.0]  # headings of several turns
    objects = wpilib.pose2d_from_pose(poses)
    assert isinstance(objects, list)
    for p, o in zip(poses, objects):
        assert (o.x, o.y, o.rotation().radians()) == tuple(p)
    np.testing.assert_array_equal(wpilib.pose_from_pose2d(objects), poses)
    one = wpilib.pose2d_from_pose((1.0, 2.0, 0.5))
    assert isinstance(one, Pose2d) and one == Pose2d(1.0, 2.0, Rotation2d(0.5))
    np.testing.assert_array_equal(wpilib.pose_from_pose2d(Pose2d(1.0, 2.0, Rotation2d(0.5))), [1.0, 2.0, 0.5])


def test_an_angle_wpilib_computed_lies_in_minus_pi_to_pi_both_included() -> None:
    """docs/PYTHON.md: a Rotation2d that WPILib computed lies within [-pi, pi] (its angle is
    atan2 of its sine and cosine: -pi for a sine of -0.0), omnidrive's odometry headings
    within (-pi, pi]."""
    pytest.importorskip("wpimath")
    from wpimath.geometry import Rotation2d

    assert Rotation2d(-math.pi).rotateBy(Rotation2d(0.0)).radians() == -math.pi
    assert Rotation2d(math.pi).rotateBy(Rotation2d(0.0)).radians() == math.pi
    sums = [Rotation2d(a).rotateBy(Rotation2d(b)).radians() for a, b in np.random.default_rng(3).uniform(-20, 20, (200, 2))]
    assert all(-math.pi <= s <= math.pi for s in sums)


def test_a_body_twist_moves_a_pose_as_wpilibs_exp() -> None:
    """The frames agree: our Odometry moves a field pose by a body-frame twist over dt as
    WPILib's Pose2d.exp(Twist2d(vx dt, vy dt, omega dt)) does (both the exact arc)."""
    pytest.importorskip("wpimath")
    from wpimath.geometry import Twist2d

    rng = np.random.default_rng(6)
    for _ in range(50):
        pose = rng.normal(size=3) * [2.0, 2.0, 1.0]
        twist = rng.normal(size=3) * [1.0, 1.0, 3.0]
        dt = float(rng.uniform(0.001, 0.5))
        ours = od.Odometry(pose).update(twist, dt)
        theirs = wpilib.pose2d_from_pose(pose).exp(Twist2d(*(twist * dt)))  # type: ignore[union-attr]
        want = wpilib.pose_from_pose2d(theirs)
        np.testing.assert_allclose(ours[:2], want[:2], rtol=0, atol=1e-12)
        assert math.remainder(ours[2] - want[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_bad_arguments_are_shape_errors() -> None:
    pytest.importorskip("wpimath")
    with pytest.raises(od.ShapeError, match=r"twist: expected 3 numbers or a \(k, 3\) array, got shape \(4,\)"):
        wpilib.chassis_speeds_from_twist([1.0, 2.0, 3.0, 4.0])
    with pytest.raises(od.ShapeError, match=r"pose: must be finite, got \[0.0, nan, 0.0\] \(row 1\)"):
        wpilib.pose2d_from_pose([[0.0, 0.0, 0.0], [0.0, math.nan, 0.0]])
    with pytest.raises(od.ShapeError, match="wheel_speeds: expected 4 numbers"):
        wpilib.mecanum_wheel_speeds_from_wheel_speeds("fast")
    with pytest.raises(od.ShapeError, match="speeds: expected a wpimath ChassisSpeeds or a list of them, got tuple"):
        wpilib.twist_from_chassis_speeds((1.0, 2.0, 3.0))  # type: ignore[arg-type]
    with pytest.raises(od.ShapeError, match="pose: expected a wpimath Pose2d or a list of them, got ndarray"):
        wpilib.pose_from_pose2d(np.zeros(3))  # type: ignore[arg-type]


def test_without_robotpy_wpimath_every_function_names_the_package(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("wpimath", "wpimath.geometry", "wpimath.kinematics"):
        monkeypatch.setitem(sys.modules, name, None)  # an import of it now raises ImportError
    calls = [
        lambda: wpilib.layout_from_kinematics(None),  # type: ignore[arg-type]
        lambda: wpilib.twist_from_chassis_speeds([]),
        lambda: wpilib.chassis_speeds_from_twist([0.0, 0.0, 0.0]),
        lambda: wpilib.pose_from_pose2d([]),
        lambda: wpilib.pose2d_from_pose([0.0, 0.0, 0.0]),
        lambda: wpilib.wheel_speeds_from_mecanum_wheel_speeds([]),
        lambda: wpilib.mecanum_wheel_speeds_from_wheel_speeds([0.0] * 4),
    ]
    for call in calls:
        with pytest.raises(od.MissingDependencyError) as e:
            call()
        assert isinstance(e.value, ImportError) and isinstance(e.value, od.OmniError)
        assert "pip install robotpy-wpimath" in str(e.value) and "omnidrive[wpilib]" in str(e.value)


def test_the_controllers_field_frame_is_wpilibs_field_relative_speeds() -> None:
    """A field-frame command to Controller.step turns into the body frame as WPILib's
    ChassisSpeeds.fromFieldRelativeSpeeds does with the robot's heading: the first tick's
    reference is that twist scaled down by the acceleration limit (uniformly: the direction
    is kept), so the two are parallel with the same sign."""
    pytest.importorskip("wpimath")
    from wpimath.geometry import Rotation2d
    from wpimath.kinematics import ChassisSpeeds

    rng = np.random.default_rng(8)
    for _ in range(30):
        heading = float(rng.uniform(-math.pi, math.pi))
        command = rng.normal(size=3) * [0.5, 0.5, 1.0]
        controller = od.Controller()
        controller.reset_pose([0.0, 0.0, heading])
        reference = controller.step(command, [0.0] * 4, 0.001, frame="field").reference
        body = ChassisSpeeds.fromFieldRelativeSpeeds(wpilib.chassis_speeds_from_twist(command), Rotation2d(heading))
        want = wpilib.twist_from_chassis_speeds(body)
        scale = float(np.dot(reference, want) / np.dot(want, want))
        assert 0 < scale <= 1
        np.testing.assert_allclose(reference, scale * want, rtol=0, atol=1e-12)
