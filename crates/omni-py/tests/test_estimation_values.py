"""Value semantics of the estimation results and the estimator: EstimatedPath and
CalibrationFit compare by value (arrays element by element, never an 'ambiguous truth value'
error), and a PoseEstimator pickles, copies and deep-copies with its whole state, compares by
that state, and goes on exactly as the original. A finite input whose estimate overflows is a
NumericOverflowError naming the argument (and the row), and leaves the estimator unchanged."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

import omnidrive as od

LAYOUT = od.Layout.symmetric4(math.radians(30), 0.08)
FORWARD = LAYOUT.to_wheel_speeds([1.0, 0.0, 0.5])


def _path(shift: float = 0.0) -> od.EstimatedPath:
    t = np.arange(4.0)
    return od.EstimatedPath(t, t + shift, t * 2, np.full(4, np.nan), np.zeros((4, 3, 3)))


def test_estimated_path_equality_compares_arrays_by_value() -> None:
    assert _path() == _path()  # NaN equal to NaN, as in SimResult ==
    assert _path() != _path(1e-9)
    assert _path() != "a path"
    with pytest.raises(TypeError):
        hash(_path())


def _fit(scale: float = 1.0) -> od.CalibrationFit:
    ones = np.ones(4)
    return od.CalibrationFit(LAYOUT, ones * scale, ones * 0.0, ones * 1e-3, ones * 1e-3, 10, 8)


def test_calibration_fit_equality_compares_arrays_by_value() -> None:
    assert _fit() == _fit()
    assert _fit() != _fit(1.001)
    assert _fit() != od.CalibrationFit(LAYOUT, np.ones(4), np.zeros(4), np.ones(4) * 1e-3, np.ones(4) * 1e-3, 10, 7)
    assert _fit() != od.CalibrationFit(od.Layout.regular(4, 0.08), *list(vars(_fit()).values())[1:])


def _used() -> od.PoseEstimator:
    est = od.PoseEstimator(LAYOUT, pose=[0.1, -0.2, 0.3], position_std=0.01, slip_gain=3.0)
    for k in range(50):
        est.update(FORWARD, 0.5 if k % 3 else None, dt=0.001)
    assert est.fuse_pose(0.2, -0.1, 0.31, age=0.01, position_std=0.002)
    est.run(0.001 * np.arange(1, 101), np.tile(FORWARD, (100, 1)), np.full(100, 0.5))
    est.update([np.nan] * 4, dt=0.001)  # a dropped sample replays too
    return est


@pytest.mark.parametrize("clone", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy, copy.copy],
                         ids=["pickle", "deepcopy", "copy"])
def test_pose_estimator_pickles_and_copies_with_its_state(clone) -> None:  # type: ignore[no-untyped-def]
    est = _used()
    twin = clone(est)
    assert twin is not est and twin == est
    assert twin.settings == est.settings and twin.n == est.n
    np.testing.assert_array_equal(twin.pose, est.pose)
    np.testing.assert_array_equal(twin.covariance, est.covariance)
    # Both go on exactly alike, and independently.
    for e in (est, twin):
        e.update(FORWARD, 0.4, dt=0.002)
    np.testing.assert_array_equal(twin.pose, est.pose)
    twin.update(FORWARD, dt=0.001)
    assert twin != est
    assert od.PoseEstimator(LAYOUT) != est and od.PoseEstimator(LAYOUT) == od.PoseEstimator(LAYOUT)


def test_a_pickled_estimator_has_a_fixed_size_whatever_it_has_seen() -> None:
    # The pickle holds the estimator's state and its history for late fixes (512 ticks), not
    # a record of every input: once the history is full, 20x the ticks pickle to the same size
    # (273 kB; the record of inputs was 38 kB after 600 ticks and 768 kB after 12,000).
    sizes = []
    for ticks in (600, 12000):
        est = od.PoseEstimator(LAYOUT)
        est.run(0.001 * np.arange(1, ticks + 1), np.tile(FORWARD, (ticks, 1)), np.full(ticks, 0.5))
        twin = pickle.loads(pickle.dumps(est))
        assert twin == est
        sizes.append(len(pickle.dumps(est)))
    # Equal but for the varint of the history's newest index (88 and 224 here).
    assert abs(sizes[0] - sizes[1]) <= 2, sizes
    assert sizes[1] < 300_000, sizes
    # A corrupt state is refused with omnidrive's error, not a crash.
    restore, args = est.__reduce__()
    layout, settings, start, state = args
    with pytest.raises(od.OmniError, match="corrupt"):
        restore(layout, settings, start, state[:-7])
    with pytest.raises(od.OmniError, match="corrupt"):
        restore(layout, settings, start, b"")


def test_an_overflowing_sample_is_an_error_and_changes_nothing() -> None:
    est = _used()
    before = copy.deepcopy(est)
    with pytest.raises(od.NumericOverflowError, match="wheel_speeds") as info:
        est.update([1e308] * 4, dt=0.001)
    assert isinstance(info.value, ValueError)
    assert est == before and not np.all(est.pose == 0)
    rows = np.tile(FORWARD, (10, 1))
    rows[6] = 1e308
    with pytest.raises(od.NumericOverflowError, match=r"row 6"):
        est.run(0.001 * np.arange(1, 11), rows)
    assert est == before
    # And the estimator still works.
    est.update(FORWARD, dt=0.001)
    before.update(FORWARD, dt=0.001)
    assert est == before
