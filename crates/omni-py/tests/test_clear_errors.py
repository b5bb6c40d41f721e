"""Errors that were not omnidrive errors, or outputs that were not finite (the 0.2 review):
each is now an OmniError (a ValueError too for a bad value) whose message names the argument,
with numbers printed short."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

import omnidrive as od


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: od.rim_speed(1e308, 10), "angular_speed"),
        (lambda: od.wheel_angular_speed(1e308, 1e-3), "rim_speed"),
        (lambda: od.rim_speed([1.0, 1e308], 10), "angular_speed"),
    ],
)
def test_unit_conversions_that_overflow_raise(call, name) -> None:  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning either
        with pytest.raises(od.NumericOverflowError, match=name) as info:
            call()
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("mask", [[1, 1, 1, 1], ["yes"] * 4, 3, None])
def test_a_healthy_mask_that_is_not_bools_names_the_argument(mask) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(od.ControllerError, match="healthy") as info:
        od.Controller().set_healthy(mask)
    assert isinstance(info.value, ValueError)
    with pytest.raises(od.OmniError, match="healthy"):
        od.Layout.regular(4, 0.1).effective_motors(0.0, healthy=mask if mask is not None else 5)


def test_a_healthy_mask_takes_bools_and_numpy_bools() -> None:
    c = od.Controller()
    assert c.set_healthy(np.array([True, True, True, False]))
    assert c.healthy == [True, True, True, False]
    assert c.set_healthy((True, True, True, True)) and c.healthy == [True] * 4
    assert od.Layout.regular(4, 0.1).effective_motors(0.0, healthy=np.ones(4, bool)) > 0


@pytest.mark.parametrize("name", ["path", "wheel_speeds", "slip", "forces", "run"])
def test_run_plots_of_something_else_than_a_simresult_name_the_argument(name: str) -> None:
    pytest.importorskip("matplotlib")
    from omnidrive import plot

    with pytest.raises(od.ShapeError, match=r"result: expected an omnidrive.SimResult, got int"):
        getattr(plot, name)(3)


@pytest.mark.parametrize("dt", [0, -1, 0.0, math.inf, math.nan])
def test_wheel_speed_increments_needs_a_positive_dt(dt: float) -> None:
    robot = od.Robot(od.Layout.regular(4, 0.1), 2.0, alpha=0.5)
    with pytest.raises(od.ShapeError, match=r"dt: must be (positive|finite)"):
        robot.wheel_speed_increments([1, 0, 0, 0], dt)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float32("nan")])
def test_a_non_finite_override_names_its_key(value: float) -> None:
    with pytest.raises(od.ScenarioError, match=r"robot\.mass: must be a finite number, got -?(nan|inf)"):
        od.apply_overrides(None, {"robot.mass": value})
    s = od.default_scenario(demo=False)
    s["command"]["segment"] = [{"duration": 1.0}, {"duration": 1.0, "vx": value}]
    with pytest.raises(od.ScenarioError, match=r"command\.segment\.1\.vx: must be a finite number"):
        od.simulate(s)


def test_huge_numbers_are_printed_short_in_messages() -> None:
    with pytest.raises(od.ScenarioError) as info:
        od.simulate(od.apply_overrides(None, {"sim.duration": 1e308}))
    assert "sim.duration" in str(info.value)
    assert not re.search(r"\d{20}", str(info.value)), str(info.value)
    with pytest.raises(od.LayoutError) as layout:
        od.Layout.symmetric4(1e308)
    assert "phi" in str(layout.value) and not re.search(r"\d{20}", str(layout.value)), str(layout.value)


@pytest.mark.parametrize("pose", [[math.nan, 0.0, 0.0], [0.0, math.inf, 0.0], [0.0, 0.0, math.nan], [0.0, 0.0, -math.inf]])
def test_a_pose_that_is_not_finite_is_refused_and_changes_nothing(pose) -> None:  # type: ignore[no-untyped-def]
    # Refused at the argument (ShapeError), and by omni-core's setters beneath since 0.3.
    c = od.Controller()
    c.reset_pose([0.5, -0.25, 1.0])
    with pytest.raises(ValueError, match="pose"):
        c.reset_pose(pose)
    assert list(c.pose) == pytest.approx([0.5, -0.25, 1.0])
    o = od.Odometry()
    o.reset([0.5, -0.25, 1.0])
    with pytest.raises(ValueError, match="pose"):
        o.reset(pose)
    assert list(o.pose) == pytest.approx([0.5, -0.25, 1.0])
