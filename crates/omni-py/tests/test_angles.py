"""Degrees passed as radians: every angle argument also takes degrees by a ``_deg`` keyword,
and a radian argument that is a whole number from 3 to 360, not plausible in radians for that
argument, warns with omnidrive.UnitWarning (the rule per argument: docs/PYTHON.md)."""

from __future__ import annotations

import math
import warnings
from typing import Any, Callable

import numpy as np
import pytest

import omnidrive as od

R = 0.08
L4 = od.Layout.regular(4, 0.1)


def _no_warning(call: Callable[[], Any]) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return call()


# Each suspect call (the three first) and the argument its warning names.
SUSPECT = [
    (lambda: od.Layout.symmetric4(5, R), "phi"),
    (lambda: od.Odometry([0, 0, 90]), "heading"),
    (lambda: L4.effective_motors(90), "direction"),
    (lambda: od.Layout.asymmetric4(0.5, 4, R), "theta"),
    (lambda: L4.roller_share(np.arange(0, 360, 45)), "direction"),
    (lambda: L4.top_speed(180, 1.0), "direction"),
    (lambda: od.Odometry().reset([1, 2, 270]), "heading"),
    (lambda: od.integrate_odometry(np.zeros((2, 3)), 0.1, pose=[0, 0, 45]), "heading"),
    (lambda: od.Controller().reset_pose([0, 0, 30]), "heading"),
    (lambda: od.PoseEstimator(L4, pose=[0, 0, 90]), "heading"),
    (lambda: od.PoseEstimator(L4, heading_std=5), "heading_std"),
    (lambda: od.PoseEstimator(L4).fuse_pose(0, 0, 90), "heading"),
]


@pytest.mark.parametrize("call, name", SUSPECT, ids=[f"{k}-{n}" for k, (_, n) in enumerate(SUSPECT)])
def test_whole_degrees_given_as_radians_warn(call: Callable[[], Any], name: str) -> None:
    with pytest.warns(od.UnitWarning, match=rf"^{name} = \d+: a whole number of degrees\? .*{name}_deg="):
        call()


@pytest.mark.parametrize(
    "call",
    [
        lambda: od.Layout.symmetric4(math.radians(30), R),
        lambda: od.Layout.symmetric4(1, R),  # 1 rad: plausible
        lambda: od.Odometry([0, 0, 3]),  # a heading of 3 rad is plausible
        lambda: od.Odometry([0, 0, 6]),
        lambda: L4.effective_motors(np.linspace(0, 2 * np.pi, 361)),
        lambda: L4.effective_motors(np.array([0.0, 3.0, 1.5])),  # not all whole
        lambda: L4.roller_share(0),
        lambda: od.Layout.regular(3, R, offset=np.pi / 6),
        lambda: od.PoseEstimator(L4, heading_std=0.01),
    ],
)
def test_plausible_radians_do_not_warn(call: Callable[[], Any]) -> None:
    _no_warning(call)


def test_degree_keywords_equal_the_radians() -> None:
    def same(a: Any, b: Any) -> None:
        assert a == b if not isinstance(a, np.ndarray) else np.array_equal(a, b)

    phi = math.radians(30)
    same(_no_warning(lambda: od.Layout.symmetric4(phi_deg=30, robot_radius=R)), od.Layout.symmetric4(phi, R))
    same(od.Layout.asymmetric4(phi_deg=30, theta_deg=45), od.Layout.asymmetric4(phi, math.radians(45)))
    same(od.Layout.regular(3, R, offset_deg=30), od.Layout.regular(3, R, phi))
    same(
        od.Layout(axis_angles_deg=[0, 120, 240], roller_angles_deg=45),
        od.Layout(np.radians([0, 120, 240]), roller_angles=math.radians(45)),
    )
    same(
        od.Layout.from_wheels([[1, 0], [0, 1], [-1, 0]], drive_angles_deg=[90, 180, 270]),
        od.Layout.from_wheels([[1, 0], [0, 1], [-1, 0]], np.radians([90, 180, 270])),
    )
    same(L4.effective_motors(direction_deg=90), L4.effective_motors(math.pi / 2))
    same(L4.roller_share(direction_deg=[0, 90]), L4.roller_share(np.radians([0, 90])))
    same(L4.top_speed(direction_deg=45, max_wheel_speed=1.0), L4.top_speed(math.pi / 4, 1.0))
    same(od.Odometry([1, 2], heading_deg=90).pose, np.array([1, 2, math.pi / 2]))
    same(od.Odometry(heading_deg=90).pose, np.array([0, 0, math.pi / 2]))
    o = od.Odometry()
    o.reset([1, 1], heading_deg=180)
    same(o.pose, od.Odometry([1, 1, math.pi]).pose)
    same(
        od.integrate_odometry([[1, 0, 0]], 1.0, pose=[0, 0], heading_deg=90),
        od.integrate_odometry([[1, 0, 0]], 1.0, pose=[0, 0, math.pi / 2]),
    )
    c = od.Controller()
    c.reset_pose([0, 0], heading_deg=90)
    same(c.pose, np.array([0, 0, math.pi / 2]))
    a = od.PoseEstimator(L4, pose=[0, 0], heading_deg=90, heading_std_deg=2)
    b = od.PoseEstimator(L4, pose=[0, 0, math.pi / 2], heading_std=math.radians(2))
    assert a == b
    assert a.fuse_pose(0.1, 0, heading_deg=45, heading_std_deg=1) and b.fuse_pose(0.1, 0, math.pi / 4, heading_std=math.radians(1))
    assert a == b


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: od.Layout.symmetric4(0.5, phi_deg=30), "give phi .rad. or phi_deg"),
        (lambda: od.Layout.symmetric4(), "phi: missing"),
        (lambda: od.Layout.symmetric4(phi_deg=400), "phi_deg = 6.98"),
        (lambda: L4.effective_motors(), "direction: missing"),
        (lambda: od.Odometry([0, 0, 1], heading_deg=90), "pose: with heading_deg, give .x, y."),
        (lambda: od.PoseEstimator(L4).fuse_pose(0, 0), "heading: missing"),
    ],
)
def test_angle_arguments_given_twice_or_not_at_all_are_errors(call: Callable[[], Any], match: str) -> None:
    with pytest.raises(od.OmniError, match=match) as info:
        call()
    assert isinstance(info.value, ValueError)


def test_a_layout_angle_beyond_a_turn_is_still_refused_before_any_warning() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(od.LayoutError, match="math.radians"):
            od.Layout.symmetric4(45, R)
