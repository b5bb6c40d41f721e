"""Reading a ROS 2 drive controller's parameters (ros2_controllers) into a :class:`Layout`.

Two controllers are understood, with their parameters as ros2_controllers documents them:

``mecanum_drive_controller``
    ``kinematics.wheels_radius`` (m), ``kinematics.sum_of_robot_center_projection_on_X_Y_axis``
    (``lx + ly``, m) and ``kinematics.base_frame_offset`` (``x``, ``y`` in m, ``theta`` in rad:
    where ``base_link``, the frame of the commanded twist, sits relative to the wheels'
    centre). It commands, in rad/s and in the order FL, FR, RR, RL,
    ``(vx - vy - k w)/r, (vx + vy + k w)/r, (vx - vy + k w)/r, (vx + vy - k w)/r`` with
    ``(vx, vy, w)`` the twist turned into the centre frame. The layout keeps omnidrive's
    mecanum order **FL, FR, RL, RR** (``ros_order`` says which ROS wheel each is), its wheels
    drive forward as ROS's do, and its wheel speeds are ``r`` times ROS's commands. Only
    ``lx + ly`` enters the kinematics; the layout puts the wheels at ``lx = ly = k / 2``.

``omni_wheel_drive_controller``
    ``wheel_names`` (anti-clockwise from the wheel at ``wheel_offset`` rad from the x axis),
    ``robot_radius`` and ``wheel_radius`` (m). It commands wheel ``i``, at the angle
    ``th_i = wheel_offset + 2 pi i / n``, at ``(sin(th_i) vx - cos(th_i) vy - R w) / r`` rad/s:
    its positive wheel direction is clockwise around the robot. The layout's wheels are
    those, in that order, driving clockwise, so again its wheel speeds are ``r`` times ROS's
    commands (``Layout.regular(n, R, wheel_offset)`` is the same robot with every wheel's
    direction reversed).

A parameter file is the YAML a launch file loads: ``<controller>: {ros__parameters: {...}}``
(any nesting of namespaces and ``/**`` wildcards); a dict may be that or the parameters
themselves. Reading YAML needs PyYAML (``pip install pyyaml``: omnidrive's ``ros2`` extra).

:func:`read_bag` (from :mod:`omnidrive.rosbag`) reads a robot's ROS 2 bag into a
:class:`~omnidrive.RobotLog`, the wheel joints mapped by these parameters.
"""

from __future__ import annotations

import errno
import math
import os
from dataclasses import dataclass
from typing import Any, Mapping

from ._core import Layout
from .errors import LayoutError, ParamsNotFoundError

__all__ = ["Ros2Drive", "read_bag", "read_params"]

MECANUM = "mecanum_drive_controller"
OMNI = "omni_wheel_drive_controller"


@dataclass(frozen=True)
class Ros2Drive:
    """What a ROS 2 drive controller's parameters say."""

    #: ``"mecanum_drive_controller"`` or ``"omni_wheel_drive_controller"``.
    controller: str
    #: The layout, wheel speeds in m/s = ``wheel_radius`` times ROS's rad/s commands.
    layout: Layout
    #: Wheel radius, m (rad/s to m/s: multiply by it).
    wheel_radius: float
    #: The joint name of each of the layout's wheels, in the layout's order.
    joint_names: tuple[str, ...]
    #: ``ros_order[j]`` is the layout's wheel that ROS's j-th command drives.
    ros_order: tuple[int, ...]
    #: Per wheel (the layout's order), the sign that turns a joint's rad/s into the layout's
    #: positive rim direction: ``s_i = signs[i] * wheel_radius * joint_velocity_i``. Both
    #: controllers' positive joint velocity is the layout's positive direction (+1 for every
    #: wheel); neither has a per-wheel inversion parameter (a motor wired backwards is the
    #: hardware interface's business), so a robot whose joint states report a wheel reversed
    #: gives :func:`read_bag` its own ``signs``.
    signs: tuple[float, ...]


def _load(source: str | os.PathLike[str] | Mapping[str, Any]) -> Mapping[str, Any]:
    if isinstance(source, Mapping):
        return source
    if not isinstance(source, (str, os.PathLike)):
        raise LayoutError(f"source: expected a YAML path or a dict, got {type(source).__name__}")
    path = os.fspath(source)
    if not os.path.exists(path):
        raise ParamsNotFoundError(errno.ENOENT, "ROS 2 parameter file not found", path)
    try:
        import yaml
    except ImportError as e:  # pragma: no cover - exercised without the extra
        raise LayoutError("reading a ROS 2 parameter file needs PyYAML: pip install pyyaml (omnidrive's ros2 extra)") from e
    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except yaml.YAMLError as e:
        raise LayoutError(f"{path}: not valid YAML ({e})") from e
    if not isinstance(data, Mapping):
        raise LayoutError(f"{path}: expected a mapping of controllers, got {type(data).__name__}")
    return data


def _parameter_sets(data: Mapping[str, Any], path: str = "") -> list[tuple[str, Mapping[str, Any]]]:
    """Every ``ros__parameters`` block, with the key path that leads to it."""
    found: list[tuple[str, Mapping[str, Any]]] = []
    for key, value in data.items():
        if key == "ros__parameters" and isinstance(value, Mapping):
            found.append((path, value))
        elif isinstance(value, Mapping):
            found += _parameter_sets(value, f"{path}/{key}" if path else str(key))
    return found


def _kind(params: Mapping[str, Any]) -> str | None:
    kin = params.get("kinematics")
    if isinstance(kin, Mapping) and "wheels_radius" in kin:
        return MECANUM
    if "wheel_names" in params and "robot_radius" in params:
        return OMNI
    return None


def _number(params: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float:
    value = params.get(key, default)
    if value is None:
        raise LayoutError(f"{where}: missing parameter {key!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise LayoutError(f"{where}.{key}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise LayoutError(f"{where}.{key}: must be finite, got {value!r}")
    return float(value)


def _mecanum(params: Mapping[str, Any], where: str) -> Ros2Drive:
    kin = params["kinematics"]
    r = _number(kin, "wheels_radius", f"{where}.kinematics")
    if r <= 0:
        raise LayoutError(f"{where}.kinematics.wheels_radius: must be positive, got {r}")
    if "sum_of_robot_center_projection_on_X_Y_axis" not in kin:
        raise LayoutError(f"{where}.kinematics: missing parameter 'sum_of_robot_center_projection_on_X_Y_axis' (lx + ly)")
    k = _number(kin, "sum_of_robot_center_projection_on_X_Y_axis", f"{where}.kinematics")
    if k <= 0:
        raise LayoutError(f"{where}.kinematics.sum_of_robot_center_projection_on_X_Y_axis: must be positive, got {k}")
    offset = kin.get("base_frame_offset", {}) or {}
    if not isinstance(offset, Mapping):
        raise LayoutError(f"{where}.kinematics.base_frame_offset: expected {{x, y, theta}}, got {offset!r}")
    ox = _number(offset, "x", f"{where}.kinematics.base_frame_offset", 0.0)
    oy = _number(offset, "y", f"{where}.kinematics.base_frame_offset", 0.0)
    th = _number(offset, "theta", f"{where}.kinematics.base_frame_offset", 0.0)
    half = k / 2.0
    # omnidrive's order FL, FR, RL, RR; ROS commands FL, FR, RR, RL.
    corners = [("front_left", half, half, 1), ("front_right", half, -half, -1), ("rear_left", -half, half, -1),
               ("rear_right", -half, -half, 1)]
    names = tuple(str(params.get(f"{c}_wheel_command_joint_name", c)) for c, _, _, _ in corners)
    if ox == 0.0 and oy == 0.0 and th == 0.0:
        layout = Layout.mecanum(half, half)
    else:
        # The ROS centre frame is base_link's turned by -theta (velocities are turned by
        # +theta into it), and base_link sits at +offset in it: a wheel at p_c in the centre
        # frame is at R(-theta) (p_c - offset) in base_link, driving along R(-theta) x.
        c, s = math.cos(-th), math.sin(-th)
        positions = [(c * (px - ox) - s * (py - oy), s * (px - ox) + c * (py - oy)) for _, px, py, _ in corners]
        rollers = [sign * math.pi / 4 for _, _, _, sign in corners]
        layout = Layout.from_wheels(positions, [-th] * 4, rollers)
    return Ros2Drive(MECANUM, layout, r, names, (0, 1, 3, 2), (1.0,) * 4)


def _omni(params: Mapping[str, Any], where: str) -> Ros2Drive:
    names = params["wheel_names"]
    if not isinstance(names, (list, tuple)) or not names or not all(isinstance(n, str) for n in names):
        raise LayoutError(f"{where}.wheel_names: expected a list of joint names, got {names!r}")
    big_r = _number(params, "robot_radius", where)
    r = _number(params, "wheel_radius", where)
    offset = _number(params, "wheel_offset", where, 0.0)
    if r <= 0:
        raise LayoutError(f"{where}.wheel_radius: must be positive, got {r}")
    n = len(names)
    th = [offset + 2.0 * math.pi * i / n for i in range(n)]
    positions = [(big_r * math.cos(t), big_r * math.sin(t)) for t in th]
    layout = Layout.from_wheels(positions, [t - math.pi / 2 for t in th], 0.0)
    return Ros2Drive(OMNI, layout, r, tuple(names), tuple(range(n)), (1.0,) * n)


def read_params(source: str | os.PathLike[str] | Mapping[str, Any], controller: str | None = None) -> Ros2Drive:
    """The drive of a ROS 2 parameter file (YAML path) or dict; ``controller`` picks a
    controller by name (the YAML key) when the file configures several."""
    data = _load(source)
    sets = _parameter_sets(data) or [("", data)]
    candidates = [(p, s, _kind(s)) for p, s in sets]
    drives = [(p, s, k) for p, s, k in candidates if k is not None]
    if controller is not None:
        drives = [(p, s, k) for p, s, k in drives if p.split("/")[-1] == controller or p == controller]
    if not drives:
        wanted = f" named {controller!r}" if controller else ""
        raise LayoutError(f"no {MECANUM} or {OMNI} parameters{wanted} found (looked at: {[p or '.' for p, _ in sets]})")
    if len(drives) > 1:
        raise LayoutError(f"several drive controllers ({[p for p, _, _ in drives]}): pick one with controller=")
    where, params, kind = drives[0]
    where = where or "parameters"
    return _mecanum(params, where) if kind == MECANUM else _omni(params, where)


from .rosbag import read_bag  # noqa: E402 - rosbag imports this module's Ros2Drive lazily
