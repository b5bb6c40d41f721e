"""WPILib's types (robotpy-wpimath, optional: ``pip install 'omnidrive[wpilib]'``) to and
from omnidrive's.

WPILib and omnidrive share the frame, the units and the mecanum wheel order, so every
conversion here copies numbers and changes no sign:

==================  ===========================================  ==========================================
thing               WPILib                                       omnidrive
==================  ===========================================  ==========================================
body frame          x forward, y left, counter-clockwise +       the same (REP-103)
twist               ``ChassisSpeeds(vx, vy, omega)`` m/s, rad/s  ``(vx, vy, omega)`` m/s, rad/s
pose                ``Pose2d(x, y, Rotation2d(theta))`` m, rad   ``(x, y, heading)`` m, rad, in the field
wheel speeds        ``MecanumDriveWheelSpeeds`` m/s,             rim speeds m/s, ``Layout.mecanum`` order
                    frontLeft, frontRight, rearLeft, rearRight   FL, FR, RL, RR (wheels 0 to 3)
wheel positions     ``MecanumDriveKinematics(fl, fr, rl, rr)``   ``Layout.positions`` rows 0 to 3
field-relative      ``ChassisSpeeds.fromFieldRelativeSpeeds``    ``Controller.step(frame="field")``, turned
                    with the robot's heading                     by the pose's heading the same way
==================  ===========================================  ==========================================

A ``Rotation2d`` made from an angle keeps that angle (``Rotation2d(7.0).radians() == 7.0``),
so a pose goes to ``Pose2d`` and back bit for bit, however many turns its heading holds; one
that WPILib computed (``rotateBy``, a sum, ``transformBy``) lies within [-pi, pi] (-pi for
a sine of -0.0), omnidrive's odometry headings within (-pi, pi].

Each conversion takes one object or a list of them (one twist or a ``(k, 3)`` batch the
other way) and returns the matching shape. ``tests/test_wpilib_types.py`` checks them with
WPILib as the oracle: ``toWheelSpeeds`` and ``toChassisSpeeds`` of random twists against
the layout of :func:`layout_from_kinematics`, for rectangular and other wheel positions;
``Pose2d.exp`` against :class:`~omnidrive.Odometry`; ``fromFieldRelativeSpeeds`` against the
controller's field frame.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Sequence, TypeVar, overload

import numpy as np
import numpy.typing as npt

from ._core import Layout
from .errors import LayoutError, MissingDependencyError, ShapeError

if TYPE_CHECKING:
    from wpimath.geometry import Pose2d
    from wpimath.kinematics import ChassisSpeeds, MecanumDriveKinematics, MecanumDriveWheelSpeeds

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
_T = TypeVar("_T")

#: The mecanum rollers of WPILib's model (and of ``Layout.mecanum``): wheels FL, FR, RL, RR
#: drive forward, rollers at +45, -45, -45, +45 degrees (the X arrangement seen from above).
ROLLER_ANGLES = (math.pi / 4, -math.pi / 4, -math.pi / 4, math.pi / 4)


def _wpimath() -> Any:
    """The ``wpimath`` package with its geometry and kinematics, or a typed error."""
    try:
        import wpimath.geometry
        import wpimath.kinematics
    except ImportError as e:
        raise MissingDependencyError(
            "omnidrive.wpilib needs robotpy-wpimath: pip install robotpy-wpimath "
            "(omnidrive's wpilib extra: pip install 'omnidrive[wpilib]')"
        ) from e
    return wpimath


def _objects(value: Any, cls: type[_T], name: str) -> tuple[list[_T], bool]:
    """``value`` (one ``cls`` or a list or tuple of them) as a list, and whether it was a list."""
    if isinstance(value, cls):
        return [value], False
    if isinstance(value, (list, tuple)) and all(isinstance(v, cls) for v in value):
        return list(value), True
    raise ShapeError(f"{name}: expected a wpimath {cls.__name__} or a list of them, got {type(value).__name__}")


def _rows(value: npt.ArrayLike, width: int, name: str) -> tuple[FloatArray, bool]:
    """``value`` as finite rows of ``width`` numbers, and whether it was a batch."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ShapeError(f"{name}: expected {width} numbers or a (k, {width}) array ({e})") from e
    if a.shape == (width,):
        a, batch = a[None, :], False
    elif a.ndim == 2 and a.shape[1] == width:
        batch = True
    else:
        raise ShapeError(f"{name}: expected {width} numbers or a (k, {width}) array, got shape {a.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
    if bad.size:
        where = f" (row {bad[0]})" if batch else ""
        raise ShapeError(f"{name}: must be finite, got {a[bad[0]].tolist()}{where}")
    return a, batch


def _array(rows: list[list[float]], width: int, batch: bool) -> FloatArray:
    out = np.array(rows, dtype=np.float64).reshape(-1, width)
    return out if batch else out[0]


def layout_from_kinematics(kinematics: MecanumDriveKinematics) -> Layout:
    """The :class:`~omnidrive.Layout` of a WPILib ``MecanumDriveKinematics``: its wheels in
    WPILib's order (FL, FR, RL, RR, omnidrive's wheels 0 to 3) at its ``Translation2d``
    positions (m, from the robot's centre), each driving forward with WPILib's rollers
    (:data:`ROLLER_ANGLES`), so ``to_wheel_speeds`` equals its ``toWheelSpeeds`` and
    ``to_twist`` its ``toChassisSpeeds`` (least squares) for any positions.

    Wheels at ``(l, w), (l, -w), (-l, w), (-l, -w)`` with ``l, w > 0`` give
    ``Layout.mecanum(l, w)`` itself (its closed-form pseudoinverse; a scenario keeps it as
    a ``mecanum`` preset); other positions give ``Layout.from_wheels``. Positions whose
    wheel speeds cannot tell a rotation from a translation (FL and RR on one line
    ``x + y = c``, FR and RL on one line ``x - y = c'``; all four wheels on one point, say)
    are a :class:`~omnidrive.errors.LayoutError`: WPILib accepts them, and its
    ``toChassisSpeeds`` then returns one of many twists."""
    wpimath = _wpimath()
    if not isinstance(kinematics, wpimath.kinematics.MecanumDriveKinematics):
        raise LayoutError(f"kinematics: expected a wpimath MecanumDriveKinematics, got {type(kinematics).__name__}")
    wheels = (kinematics.getFrontLeft(), kinematics.getFrontRight(), kinematics.getRearLeft(), kinematics.getRearRight())
    positions = [(t.x, t.y) for t in wheels]
    (fl, fr, rl, rr) = positions
    l, w = fl
    if l > 0 and w > 0 and fr == (l, -w) and rl == (-l, w) and rr == (-l, -w):
        return Layout.mecanum(l, w)
    try:
        return Layout.from_wheels(positions, drive_angles=[0.0] * 4, roller_angles=list(ROLLER_ANGLES))
    except LayoutError as e:
        raise LayoutError(f"kinematics: wheels FL, FR, RL, RR at {positions} m: {e}") from e


def twist_from_chassis_speeds(speeds: ChassisSpeeds | Sequence[ChassisSpeeds]) -> FloatArray:
    """A WPILib ``ChassisSpeeds`` (robot-relative) as the twist ``(vx, vy, omega)`` in m/s,
    m/s, rad/s; a list of them as a ``(k, 3)`` array."""
    items, batch = _objects(speeds, _wpimath().kinematics.ChassisSpeeds, "speeds")
    return _array([[s.vx, s.vy, s.omega] for s in items], 3, batch)


@overload
def chassis_speeds_from_twist(twist: tuple[float, float, float] | list[float]) -> ChassisSpeeds: ...
@overload
def chassis_speeds_from_twist(twist: npt.ArrayLike) -> ChassisSpeeds | list[ChassisSpeeds]: ...
def chassis_speeds_from_twist(twist: npt.ArrayLike) -> ChassisSpeeds | list[ChassisSpeeds]:
    """A twist ``(vx, vy, omega)`` (m/s, m/s, rad/s, the body frame) as a WPILib
    ``ChassisSpeeds``; a ``(k, 3)`` batch as a list of them."""
    cls = _wpimath().kinematics.ChassisSpeeds
    rows, batch = _rows(twist, 3, "twist")
    out = [cls(*map(float, r)) for r in rows]
    return out if batch else out[0]


def pose_from_pose2d(pose: Pose2d | Sequence[Pose2d]) -> FloatArray:
    """A WPILib ``Pose2d`` as the pose ``(x, y, heading)`` in m, m, rad (the heading is
    ``Rotation2d.radians()``, as WPILib holds it); a list of them as a ``(k, 3)`` array."""
    items, batch = _objects(pose, _wpimath().geometry.Pose2d, "pose")
    return _array([[p.x, p.y, p.rotation().radians()] for p in items], 3, batch)


@overload
def pose2d_from_pose(pose: tuple[float, float, float] | list[float]) -> Pose2d: ...
@overload
def pose2d_from_pose(pose: npt.ArrayLike) -> Pose2d | list[Pose2d]: ...
def pose2d_from_pose(pose: npt.ArrayLike) -> Pose2d | list[Pose2d]:
    """A pose ``(x, y, heading)`` (m, m, rad, in the field frame) as a WPILib ``Pose2d``; a
    ``(k, 3)`` batch as a list of them."""
    geometry = _wpimath().geometry
    rows, batch = _rows(pose, 3, "pose")
    out = [geometry.Pose2d(float(x), float(y), geometry.Rotation2d(float(h))) for x, y, h in rows]
    return out if batch else out[0]


def wheel_speeds_from_mecanum_wheel_speeds(speeds: MecanumDriveWheelSpeeds | Sequence[MecanumDriveWheelSpeeds]) -> FloatArray:
    """A WPILib ``MecanumDriveWheelSpeeds`` as rim speeds (m/s) in the order of
    :func:`layout_from_kinematics` and ``Layout.mecanum``: FL, FR, RL, RR, no sign changed;
    a list of them as a ``(k, 4)`` array."""
    items, batch = _objects(speeds, _wpimath().kinematics.MecanumDriveWheelSpeeds, "speeds")
    return _array([[s.frontLeft, s.frontRight, s.rearLeft, s.rearRight] for s in items], 4, batch)


@overload
def mecanum_wheel_speeds_from_wheel_speeds(wheel_speeds: tuple[float, float, float, float] | list[float]) -> MecanumDriveWheelSpeeds: ...
@overload
def mecanum_wheel_speeds_from_wheel_speeds(wheel_speeds: npt.ArrayLike) -> MecanumDriveWheelSpeeds | list[MecanumDriveWheelSpeeds]: ...
def mecanum_wheel_speeds_from_wheel_speeds(wheel_speeds: npt.ArrayLike) -> MecanumDriveWheelSpeeds | list[MecanumDriveWheelSpeeds]:
    """Rim speeds (m/s) of a four-wheel mecanum layout in its order FL, FR, RL, RR as a
    WPILib ``MecanumDriveWheelSpeeds``; a ``(k, 4)`` batch as a list of them."""
    cls = _wpimath().kinematics.MecanumDriveWheelSpeeds
    rows, batch = _rows(wheel_speeds, 4, "wheel_speeds")
    out = [cls(*map(float, r)) for r in rows]
    return out if batch else out[0]


__all__ = [
    "ROLLER_ANGLES",
    "chassis_speeds_from_twist",
    "layout_from_kinematics",
    "mecanum_wheel_speeds_from_wheel_speeds",
    "pose2d_from_pose",
    "pose_from_pose2d",
    "twist_from_chassis_speeds",
    "wheel_speeds_from_mecanum_wheel_speeds",
]
