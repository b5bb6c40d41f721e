"""ROS 2 parameter files into a Layout, with the conventions mapped: the reference for each
controller is its command formula as ros2_controllers' source and parameter docs state it
(written out below), in rad/s and in ROS's wheel order."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import omnidrive as od
from omnidrive import ros2

pytest.importorskip("yaml")

MECANUM_YAML = """\
controller_manager:
  ros__parameters:
    update_rate: 100
    mecanum_drive_controller:
      type: mecanum_drive_controller/MecanumDriveController

mecanum_drive_controller:
  ros__parameters:
    reference_timeout: 0.9
    front_left_wheel_command_joint_name: "fl_joint"
    front_right_wheel_command_joint_name: "fr_joint"
    rear_right_wheel_command_joint_name: "rr_joint"
    rear_left_wheel_command_joint_name: "rl_joint"
    kinematics:
      base_frame_offset: { x: %(x)s, y: %(y)s, theta: %(theta)s }
      wheels_radius: 0.05
      sum_of_robot_center_projection_on_X_Y_axis: 0.55
    base_frame_id: "base_link"
"""

OMNI_YAML = """\
/**:
  omni_wheel_drive_controller:
    ros__parameters:
      wheel_names: ["wheel_0", "wheel_1", "wheel_2"]
      wheel_offset: 0.3
      robot_radius: 0.12
      wheel_radius: 0.03
"""


def ros_mecanum(vx: float, vy: float, w: float, r: float, k: float, ox: float, oy: float, th: float) -> list[float]:
    """mecanum_drive_controller: the twist turned into the centre frame (Rz(theta), then the
    offset), then FL, FR, RR, RL in rad/s."""
    cx = math.cos(th) * vx - math.sin(th) * vy + oy * w
    cy = math.sin(th) * vx + math.cos(th) * vy - ox * w
    return [(cx - cy - k * w) / r, (cx + cy + k * w) / r, (cx - cy + k * w) / r, (cx + cy - k * w) / r]


def ros_omni(vx: float, vy: float, w: float, n: int, offset: float, big_r: float, r: float) -> list[float]:
    """omni_wheel_drive_controller: wheel i at th_i = offset + 2 pi i / n, in rad/s."""
    th = [2 * math.pi * i / n + offset for i in range(n)]
    return [(math.sin(t) * vx - math.cos(t) * vy - w * big_r) / r for t in th]


TWISTS = [(0.4, -0.3, 1.1), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (-0.7, 0.2, -2.3)]


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.1, -0.05, 0.0), (0.05, 0.02, 0.4)])
def test_mecanum_yaml_matches_the_controllers_commands(tmp_path: Path, offset: tuple[float, float, float]) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(MECANUM_YAML % dict(zip(("x", "y", "theta"), offset)))
    drive = ros2.read_params(path)
    assert drive.controller == "mecanum_drive_controller" and drive.wheel_radius == 0.05
    assert drive.joint_names == ("fl_joint", "fr_joint", "rl_joint", "rr_joint")  # our order FL, FR, RL, RR
    assert drive.ros_order == (0, 1, 3, 2)
    layout = od.Layout.from_ros2_params(path)
    assert layout == drive.layout
    for twist in TWISTS:
        ours = layout.to_wheel_speeds(twist)
        ros = ros_mecanum(*twist, 0.05, 0.55, *offset)
        for j, wheel in enumerate(drive.ros_order):
            assert ours[wheel] == pytest.approx(0.05 * ros[j], abs=1e-12)
    if offset == (0.0, 0.0, 0.0):
        # Without an offset it is omnidrive's (and WPILib's) mecanum preset with l + w = k.
        assert layout == od.Layout.mecanum(0.275, 0.275)


def test_the_documented_worked_example() -> None:
    """docs/CONVENTIONS.md: r = 0.05, twist (0.4, -0.3, 1.1): ROS commands (1.9, 14.1, 26.1, -10.1)
    rad/s in FL, FR, RR, RL order; ours (0.095, 0.705, -0.505, 1.305) m/s in FL, FR, RL, RR."""
    params = {"kinematics": {"wheels_radius": 0.05, "sum_of_robot_center_projection_on_X_Y_axis": 0.55}}
    layout = od.Layout.from_ros2_params(params)
    np.testing.assert_allclose(layout.to_wheel_speeds([0.4, -0.3, 1.1]), [0.095, 0.705, -0.505, 1.305], atol=1e-12)
    np.testing.assert_allclose(ros_mecanum(0.4, -0.3, 1.1, 0.05, 0.55, 0, 0, 0), [1.9, 14.1, 26.1, -10.1], atol=1e-12)


def test_omni_yaml_matches_the_controllers_commands(tmp_path: Path) -> None:
    path = tmp_path / "omni.yaml"
    path.write_text(OMNI_YAML)
    drive = ros2.read_params(path)
    assert drive.controller == "omni_wheel_drive_controller" and drive.layout.n == 3
    assert drive.joint_names == ("wheel_0", "wheel_1", "wheel_2") and drive.ros_order == (0, 1, 2)
    for twist in TWISTS:
        ours = drive.layout.to_wheel_speeds(twist)
        np.testing.assert_allclose(ours, 0.03 * np.array(ros_omni(*twist, 3, 0.3, 0.12, 0.03)), atol=1e-12)
    # The same robot as Layout.regular, every wheel's positive direction reversed.
    regular = od.Layout.regular(3, 0.12, 0.3)
    np.testing.assert_allclose(drive.layout.D, -regular.D, atol=1e-15)
    np.testing.assert_allclose(drive.layout.positions, regular.positions, atol=1e-15)


def test_bad_parameter_files(tmp_path: Path) -> None:
    with pytest.raises(od.ParamsNotFoundError) as info:
        od.Layout.from_ros2_params(tmp_path / "nosuch.yaml")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, od.OmniError)
    both = tmp_path / "both.yaml"
    both.write_text(MECANUM_YAML % {"x": 0, "y": 0, "theta": 0} + OMNI_YAML)
    with pytest.raises(od.LayoutError, match="pick one with controller="):
        od.Layout.from_ros2_params(both)
    assert od.Layout.from_ros2_params(both, controller="omni_wheel_drive_controller").n == 3
    with pytest.raises(od.LayoutError, match="sum_of_robot_center_projection_on_X_Y_axis"):
        od.Layout.from_ros2_params({"kinematics": {"wheels_radius": 0.05}})
    with pytest.raises(od.LayoutError, match="wheels_radius: must be positive"):
        od.Layout.from_ros2_params({"kinematics": {"wheels_radius": -1, "sum_of_robot_center_projection_on_X_Y_axis": 1}})
    with pytest.raises(od.LayoutError, match="no mecanum_drive_controller or omni_wheel_drive_controller"):
        od.Layout.from_ros2_params({"diff_drive": {"ros__parameters": {"wheel_separation": 0.3}}})
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(od.LayoutError, match="not valid YAML"):
        od.Layout.from_ros2_params(bad)
