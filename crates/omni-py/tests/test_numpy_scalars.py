"""numpy scalars (every real dtype) and 0-d arrays are accepted wherever a Python number is:
scenario overrides and grids, scenario dict values, batch settings, and every numeric
argument of the compiled classes."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import pytest

import omnidrive as od

SCALARS = [np.int32(3), np.int64(3), np.uint8(3), np.float32(3.0), np.float64(3.0), np.array(3.0), np.array(3)]


@pytest.mark.parametrize("value", SCALARS, ids=lambda v: f"{type(v).__name__}-{np.asarray(v).dtype}")
def test_overrides_take_numpy_scalars_and_0d_arrays(value: Any) -> None:
    s = od.apply_overrides(None, {"robot.mass": value})
    assert s["robot"]["mass"] == 3.0
    # The same as a plain Python number gives.
    assert s == od.apply_overrides(None, {"robot.mass": 3.0})
    if np.asarray(value).dtype.kind in "iu":  # an integer key takes integers only, as with Python's
        assert od.apply_overrides(None, {"sim.seed": value})["sim"]["seed"] == 3


def test_simulate_batch_takes_a_numpy_grid_and_chunk_size() -> None:
    base = od.apply_overrides(None, {"sim.duration": 0.05})
    runs = od.simulate_batch(base, grid={"sim.seed": np.arange(3), "robot.mass": np.array([2.5], np.float32)})
    assert [r.scenario["sim"]["seed"] for r in runs] == [0, 1, 2]
    assert all(r.scenario["robot"]["mass"] == 2.5 for r in runs)
    with ThreadPoolExecutor(2) as pool:
        chunked = od.simulate_batch(base, grid={"sim.seed": np.arange(3)}, executor=pool, chunk_size=np.int64(2))
    assert chunked == od.simulate_batch(base, grid={"sim.seed": [0, 1, 2]})


def test_scenario_dicts_take_numpy_values() -> None:
    s = od.default_scenario(demo=False)
    s["robot"]["mass"] = np.float32(2.0)
    s["sim"]["duration"] = np.array(0.05)
    s["command"]["segment"] = [{"duration": np.float64(0.05), "vx": np.float32(0.5)}]
    s["fault"] = []
    r = od.simulate(s)
    assert r.scenario["robot"]["mass"] == 2.0 and r.summary["duration_s"] == pytest.approx(0.05)


def test_compiled_arguments_take_numpy_scalars() -> None:
    r = np.float32(0.08)
    layout = od.Layout.symmetric4(np.float32(np.radians(30)), np.array(0.08))
    assert layout == od.Layout.symmetric4(float(np.float32(np.radians(30))), 0.08)
    assert od.Layout.regular(np.int64(3), r).n == 3
    assert od.Layout.regular(np.array(4), r).n == 4
    robot = od.Robot(layout, np.float32(2.5), alpha=np.array(0.5))
    assert robot.mass == 2.5
    np.testing.assert_allclose(
        robot.wheel_speed_increments([1, 0, 0, 0], np.float32(0.001)), robot.wheel_speed_increments([1, 0, 0, 0], 0.001)
    )
    c = od.Controller()
    c.step([np.float32(1.0), np.int64(0), 0], [np.float64(0.0)] * 4, np.float32(0.001), gyro_rate=np.array(0.0))
    assert c.steps == 1
    assert od.Odometry(gyro_weight=np.float32(0.5)).update([1, 0, 0], np.float32(0.5))[0] == 0.5
    est = od.PoseEstimator(layout, position_std=np.float32(0.01), slip_gain=np.float64(2.0))
    est.update(np.zeros(4, np.float32), np.float32(0.0), dt=np.float32(0.001))
    assert od.rim_speed(np.float32(10), np.array(0.05)) == pytest.approx(0.5)
    assert layout.effective_motors(np.float32(0.0)) == pytest.approx(layout.effective_motors(0.0))
    t, w = od.fig10(np.float32(0.8), np.float64(0.01), np.array(0.1))
    assert len(t) == len(w) > 10
