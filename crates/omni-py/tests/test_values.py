"""Objects that behave like values: pickling and deep-copy round trips give equal objects,
Layout and Robot compare and hash by value, the Controller and the Odometry keep their
state through a round trip, SimResult compares every array and the summary, and every repr
is short and informative."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

import omnidrive as od

PHI = np.radians(30.0)


def layouts() -> list[od.Layout]:
    return [
        od.Layout.symmetric4(PHI, 0.08),
        od.Layout.asymmetric4(np.radians(30), np.radians(50), 0.08),
        od.Layout.regular(3, 0.1, 0.2),
        od.Layout.mecanum(0.3, 0.25),
        od.Layout([0.1, 2.0, 4.0, 5.5, 1.2], [0.1, 0.12, 0.09, 0.11, 0.1], [0.0, 0.3, -0.2, 0.0, 0.1]),
        od.Layout.from_wheels([[0.1, 0.0], [0.0, 0.1], [-0.1, 0.0], [0.0, -0.1], [0.05, 0.05], [-0.05, 0.05]],
                              np.linspace(0, 5, 6), 0.1),
    ]


@pytest.mark.parametrize("layout", layouts(), ids=lambda l: l.kind)
def test_layout_round_trips_are_equal_bit_for_bit(layout: od.Layout) -> None:
    for copy_of in (pickle.loads(pickle.dumps(layout)), copy.deepcopy(layout), copy.copy(layout)):
        assert copy_of == layout and hash(copy_of) == hash(layout)
        assert copy_of.kind == layout.kind
        np.testing.assert_array_equal(copy_of.D_pinv, layout.D_pinv)  # the closed forms survive
        np.testing.assert_array_equal(copy_of.kernel, layout.kernel)


def test_layouts_compare_by_value() -> None:
    a, b = od.Layout.symmetric4(PHI, 0.08), od.Layout.symmetric4(PHI, 0.08)
    assert a is not b and a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert a != od.Layout.symmetric4(PHI, 0.09)
    assert a != od.Layout.symmetric4(PHI + 1e-12, 0.08)
    assert a != "symmetric4" and a != od.Layout.regular(4, 0.08)
    layouts_ = layouts()
    for i, x in enumerate(layouts_):
        for j, y in enumerate(layouts_):
            assert (x == y) == (i == j)


@pytest.mark.parametrize(
    ("layout", "words"),
    [
        (od.Layout.symmetric4(PHI, 0.08), ["symmetric4", "4 wheels", "R=0.08 m", "phi=0.5236"]),
        (od.Layout.regular(3, 0.1), ["regular", "3 wheels", "R=0.1 m"]),
        (od.Layout.mecanum(0.3, 0.25), ["mecanum", "4 wheels", "half_length=0.3 m"]),
    ],
)
def test_layout_repr_says_kind_wheel_count_and_radius(layout: od.Layout, words: list[str]) -> None:
    r = repr(layout)
    assert all(w in r for w in words), r
    assert len(r) < 120


def test_robot_round_trips_and_value_equality() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    robots = [od.Robot(layout, 2.5, alpha=0.5), od.Robot(layout, 2.5, inertia=0.01),
              od.Robot(layout, 2.5, alpha=0.5, wheel_mass=0.3)]
    for r in robots:
        for copy_of in (pickle.loads(pickle.dumps(r)), copy.deepcopy(r)):
            assert copy_of == r and hash(copy_of) == hash(r)
            np.testing.assert_array_equal(copy_of.C, r.C)
            assert copy_of.layout == r.layout
    assert robots[0] == od.Robot(od.Layout.symmetric4(PHI, 0.08), 2.5, alpha=0.5)
    assert robots[0] != robots[1] and robots[0] != robots[2]
    text = repr(robots[2])
    assert "m=2.5 kg" in text and "alpha=0.5" in text and "wheel_mass=0.3 kg" in text and "symmetric4" in text
    assert od.Robot(layout, 2.5, alpha=0.5).inertia == pytest.approx(0.5 * 2.5 * 0.08**2)


def _drive(c: od.Controller, steps: int, seed: int = 0) -> list[od.StepResult]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(steps):
        cmd = (1.0, 0.2, 0.5) if k % 10 == 0 else None
        m = rng.normal(0.0, 0.3, c.n)
        out.append(c.step(cmd, m, 0.001, gyro_rate=0.1 if k % 2 else None, frame="field" if k % 3 else "body"))
    return out


def test_controller_keeps_its_state_through_pickle_and_deepcopy() -> None:
    c = od.Controller()
    _drive(c, 200)
    assert c.set_healthy([True, False, True, True])  # three motors still drive every way
    assert c.set_healthy([True, True, True, True])
    c.reset_pose([0.1, -0.2, 0.3])
    _drive(c, 50, seed=1)
    for copy_of in (pickle.loads(pickle.dumps(c)), copy.deepcopy(c), copy.copy(c)):
        assert copy_of == c and copy_of.steps == c.steps == 250
        # The same next inputs give the same outputs, bit for bit.
        assert _drive(copy_of, 30, seed=2) == _drive(copy.deepcopy(c), 30, seed=2)
    fresh = od.Controller()
    assert fresh != c and fresh == od.Controller()
    # A copy is independent of its original.
    d = copy.deepcopy(c)
    _drive(d, 1)
    assert d != c


def test_controller_and_step_result_reprs_and_step_result_values() -> None:
    c = od.Controller()
    out = c.step((1.0, 0.0, 0.0), [0.0] * 4, 0.001)
    text = repr(c)
    assert "4 wheels" in text and "decoupled" in text and "least_energy" in text and "1 steps" in text
    assert repr(out).startswith("StepResult(forces=array(")
    assert pickle.loads(pickle.dumps(out)) == out
    assert out.to_dict().keys() == {f[0] for f in od.StepResult.FIELDS}
    assert out != c.step((1.0, 0.0, 0.0), [0.0] * 4, 0.001)


def test_odometry_round_trips() -> None:
    o = od.Odometry((0.5, 0.0, 0.1), gyro_weight=0.5)
    for k in range(100):
        o.update((1.0, 0.1, 2.0), 0.001, gyro_rate=1.9 if k % 2 else None)
    for copy_of in (pickle.loads(pickle.dumps(o)), copy.deepcopy(o)):
        assert copy_of == o
        np.testing.assert_array_equal(copy_of.pose, o.pose)
    assert "gyro_weight=0.5" in repr(o) and "100 updates" in repr(o)
    assert o != od.Odometry()


def test_a_pickled_odometry_has_a_fixed_size_and_goes_on_the_same() -> None:
    # The pickle holds the odometry's state (omni-core's, postcard), not a record of every
    # update (48 bytes each, kept in memory for the odometry's life until 0.3).
    sizes = []
    for ticks in (10, 100_000):
        o = od.Odometry((0.5, 0.0, 0.1), gyro_weight=0.5)
        for k in range(ticks):
            o.update((1.0, 0.1, 2.0), 0.001, gyro_rate=1.9 if k % 2 else None)
        twin = pickle.loads(pickle.dumps(o))
        assert twin == o and f"{ticks} updates" in repr(twin)
        # Both go on bit for bit: the compensated sums' residuals came along.
        for _ in range(1000):
            np.testing.assert_array_equal(twin.update((0.3, -0.2, 0.7), 0.001), o.update((0.3, -0.2, 0.7), 0.001))
        sizes.append(len(pickle.dumps(o)))
    # Equal but for the pickled int of the update count (141 and 143 bytes here).
    assert abs(sizes[0] - sizes[1]) <= 4 and sizes[1] < 250, sizes
    # A crafted state is refused with omnidrive's error, not taken.
    restore, (state, updates) = o.__reduce__()
    assert len(state) == 73  # nine float64 and the heading's resynchronisation count
    with pytest.raises(od.OmniError, match="corrupt"):
        restore(state[:-3], updates)
    import struct

    for index, value, what in [(0, math.nan, "pose.x"), (2, 1.0, "odometry.residual"), (6, 0.5, "odometry.heading"), (8, 2.0, "odometry.gyro_weight")]:
        floats = list(struct.unpack("<9d", state[:64] + state[65:]))
        floats[index] = value
        packed = struct.pack("<8d", *floats[:8])
        crafted = packed[:64] + state[64:65] + struct.pack("<d", floats[8])
        with pytest.raises(od.OmniError, match=what):
            restore(crafted, updates)
    # A pickle of omnidrive 0.2 (a record of updates) still loads, by replaying it.
    old = od._core._restore_odometry([0.5, 0.0, 0.1], 0.5, struct.pack("<6d", 1.0, 0.1, 2.0, 0.001, 0.0, 0.0))
    fresh = od.Odometry((0.5, 0.0, 0.1), gyro_weight=0.5)
    fresh.update((1.0, 0.1, 2.0), 0.001)
    assert old == fresh


def _short_scenario() -> dict:  # type: ignore[type-arg]
    s = od.default_scenario(demo=False)
    s["sim"]["duration"] = 0.2
    s["command"]["segment"] = [{"duration": 0.2, "vx": 1.0, "vy": 0.0, "omega": 0.0, "frame": "body"}]
    return s


def test_sim_result_equality_pickle_and_repr() -> None:
    a, b = od.simulate(_short_scenario()), od.simulate(_short_scenario())
    assert a == b  # deterministic; the wall-clock speed is not part of the value
    assert a.summary["sim_seconds_per_wall_second"] > 0
    assert pickle.loads(pickle.dumps(a)) == a and copy.deepcopy(a) == a
    changed = copy.deepcopy(a)
    changed.log["vx"][5] += 1e-12
    assert changed != a
    other = copy.deepcopy(a)
    other.summary["slip_events"] += 1
    assert other != a
    text = repr(a)
    assert len(text) < 200 and "0.2 s" in text and "4 wheels" in text and "tracking rms" in text, text
    page = a._repr_html_()
    assert page.count("<tr>") == len(a.summary) + 1 and "sim_seconds_per_wall_second" in page
    with pytest.raises(TypeError):
        hash(a)
