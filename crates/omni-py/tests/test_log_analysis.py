"""The analyses of a robot's log from plain arrays: omnidrive.calibrate (the wheel-geometry
calibration) and omnidrive.analyse_wiring (the wiring self-test's verdict), each from a
SimResult or from arrays, through one code path in omni-sim."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import omnidrive as od
from drives import calibration_drive

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"
DT = 0.001


def _firmware_arrays(r: od.SimResult) -> dict[str, Any]:
    """What the firmware saw, taken from the log as a user would: t, the measured rim speeds,
    the gyro, the slip flags and the pose-sensor frames (t_arrival = the row's t)."""
    log = r.log
    seen = np.isfinite(log["pose_meas_x"])
    fixes = np.stack(
        [log[c][seen] for c in ("t", "pose_meas_x", "pose_meas_y", "pose_meas_heading", "pose_meas_age")], axis=1
    )
    gyro = np.asarray(log["gyro"])
    return {
        "t": np.asarray(log["t"]),
        "wheel_speeds": r.wheel("measured"),
        "fixes": fixes,
        "slipping": np.asarray(log["slip_flag"]) > 0.5,
        "gyro": gyro if np.isfinite(gyro).all() else None,
    }


@pytest.fixture(scope="module")
def mismatch_run() -> od.SimResult:
    segs = calibration_drive()
    s = od.apply_overrides(
        SCENARIOS / "radius_mismatch.toml",
        {"command.waypoint": [], "command.segment": segs, "sim.duration": sum(g["duration"] for g in segs)},
    )
    return od.simulate(s)


def _fields(fit: od.CalibrationFit) -> list[Any]:
    return [fit.radius_scales, fit.angle_offsets, fit.radius_std, fit.angle_std, fit.windows, fit.used]


def test_calibrate_from_arrays_gives_exactly_the_fit_of_the_simresult(mismatch_run: od.SimResult) -> None:
    s = mismatch_run.scenario
    layout = od.Layout.symmetric4(math.radians(s["robot"]["layout"]["phi_deg"]), s["robot"]["layout"]["radius"])
    a = _firmware_arrays(mismatch_run)
    from_result = od.calibrate(mismatch_run)
    from_arrays = od.calibrate(
        layout, t=a["t"], wheel_speeds=a["wheel_speeds"], fixes=a["fixes"], slipping=a["slipping"]
    )
    for x, y in zip(_fields(from_result), _fields(from_arrays)):
        np.testing.assert_array_equal(x, y)
    assert from_result.layout == from_arrays.layout
    # The log's slip_flag column as it is (floats 0/1) is read as the same flags.
    from_floats = od.calibrate(
        layout, t=a["t"], wheel_speeds=a["wheel_speeds"], fixes=a["fixes"], slipping=mismatch_run.log["slip_flag"]
    )
    for x, y in zip(_fields(from_result), _fields(from_floats)):
        np.testing.assert_array_equal(x, y)
    # Not a vacuous equality: the fit found the scenario's planted radius errors.
    want = 1.0 + np.asarray(s["robot"]["mismatch"]["wheel_radius"])
    np.testing.assert_allclose(from_arrays.radius_scales, want, atol=0.005)
    # The slip flags are read: a log flagged slipping throughout gives no window.
    with pytest.raises(od.ScenarioError, match="windows could be used"):
        od.calibrate(
            layout, t=a["t"], wheel_speeds=a["wheel_speeds"], fixes=a["fixes"], slipping=np.ones(len(a["t"]), bool)
        )


def _se2_path(twists: np.ndarray, dt: float) -> np.ndarray:
    """Poses (k + 1, 3) at the tick boundaries of body twists held constant over each tick,
    integrated exactly in SE(2) (numpy; the calibrator's reference is built independently)."""
    vx, vy, w = twists.T
    x = w * dt
    small = np.abs(x) < 1e-9
    safe = np.where(small, 1.0, x)
    a = np.where(small, dt, dt * np.sin(safe) / safe)  # sin(x)/x
    b = np.where(small, dt * x / 2, dt * (1 - np.cos(safe)) / safe)  # (1 - cos x)/x
    heading = np.concatenate([[0.0], np.cumsum(x)])
    h0 = heading[:-1]
    bx, by = a * vx - b * vy, b * vx + a * vy  # body-frame displacement over the tick
    dx = np.cos(h0) * bx - np.sin(h0) * by
    dy = np.sin(h0) * bx + np.cos(h0) * by
    return np.stack([np.concatenate([[0.0], np.cumsum(dx)]), np.concatenate([[0.0], np.cumsum(dy)]), heading], axis=1)


def _numpy_log(
    layout: od.Layout, twists: np.ndarray, scales: np.ndarray, seed: int = 7
) -> dict[str, np.ndarray]:
    """A robot's log computed in numpy from body twists held over 1 ms ticks: the measured rim
    speeds of wheels whose radius is ``scales`` times nominal, and the frames of a pose sensor
    at 1000/17 Hz, 30 ms late, with 0.5 mm and 0.1 degree of noise."""
    k = len(twists)
    poses = _se2_path(twists, DT)  # poses[i]: at time i * DT
    t = DT * np.arange(1, k + 1)  # row j ends its tick at t[j]
    # Row j's sample was read at the start of its tick (j * DT): the mean over tick j - 1,
    # whose twist was constant; a wheel of radius s r turns at u / (s r), read as u / s.
    previous = np.vstack([np.zeros(3), twists[:-1]])
    speeds = layout.to_wheel_speeds(previous) / scales
    # The frame delivered on row j was captured at j * DT - age.
    rng = np.random.default_rng(seed)
    age = 0.030
    rows = np.arange(40, k, 17)
    captured = rows - round(age / DT)
    noise = rng.normal(0.0, [0.0005, 0.0005, math.radians(0.1)], size=(len(rows), 3))
    fixes = np.column_stack([t[rows], poses[captured] + noise, np.full(len(rows), age)])
    return {"t": t, "wheel_speeds": speeds, "fixes": fixes}


def test_calibrate_recovers_radius_scales_planted_in_a_numpy_log() -> None:
    layout = od.Layout.symmetric4(math.radians(30), 0.08)
    planted = np.array([1.02, 0.99, 1.01, 0.985])
    # The body twist tick by tick: the calibration drive's segments, held exactly.
    twists = np.concatenate(
        [np.tile([g["vx"], g["vy"], g["omega"]], (round(g["duration"] / DT), 1)) for g in calibration_drive()]
    )
    fit = od.calibrate(layout, **_numpy_log(layout, twists, planted))
    err = np.abs(fit.radius_scales - planted)
    # The targets are 0.3 % and 0.3 degrees; measured 0.0086 % and 0.006 degrees.
    assert np.all(err < 0.0005), err
    assert np.all(np.abs(fit.angle_offsets) < math.radians(0.05)), np.degrees(fit.angle_offsets)
    assert np.all(err < 4 * fit.radius_std), (err, fit.radius_std)
    assert fit.used > 50
    # The corrected layout keeps the positions and turns the drive directions by the offsets.
    np.testing.assert_allclose(fit.layout.drive_angles - layout.drive_angles, fit.angle_offsets, atol=1e-12)
    # Not the nominal geometry whatever the data: with true radii it finds scales of 1.
    clean = od.calibrate(layout, **_numpy_log(layout, twists, np.ones(4)))
    assert np.all(np.abs(clean.radius_scales - 1.0) < 0.003), clean.radius_scales


def _small_log() -> tuple[od.Layout, dict[str, Any]]:
    """Three seconds of driving and turning, true geometry: a log the calibration accepts."""
    layout = od.Layout.symmetric4(math.radians(30), 0.08)
    return layout, _numpy_log(layout, np.tile([0.5, 0.2, 0.5], (3000, 1)), np.ones(4))


def test_the_small_log_is_accepted() -> None:
    layout, args = _small_log()
    # Accepted, and said to be too short to trust (2 windows for 4 wheels).
    with pytest.warns(od.CalibrationWarning, match="2 of 2 windows used"):
        fit = od.calibrate(layout, **args)
    assert fit.used >= 1
    np.testing.assert_allclose(fit.radius_scales, 1.0, atol=0.01)


@pytest.mark.parametrize(
    ("change", "error", "match"),
    [
        ({"wheel_speeds": np.zeros((3000, 3))}, od.ShapeError, "wheel_speeds"),
        ({"wheel_speeds": np.zeros((2999, 4))}, od.ShapeError, "wheel_speeds"),
        ({"t": np.concatenate([DT * np.arange(1, 1501), DT * np.arange(1, 1501)])}, od.ShapeError, "increase"),
        ({"t": np.where(np.arange(3000) == 5, np.nan, DT * np.arange(1, 3001))}, od.ShapeError, "t: contains NaN"),
        ({"t": 1.0}, od.ShapeError, "t: expected shape"),
        ({"fixes": np.zeros((0, 5))}, od.ScenarioError, "no pose-sensor frames"),
        ({"fixes": np.zeros((10, 4))}, od.ShapeError, "fixes"),
        ({"fixes": np.full((10, 5), np.nan)}, od.ShapeError, "fixes: contains NaN"),
        ({"fixes": None}, od.ShapeError, "fixes: required"),
        ({"slipping": np.zeros(10, dtype=bool)}, od.ShapeError, "slipping"),
        ({"slipping": np.ones(3000, dtype=bool)}, od.ScenarioError, "windows could be used"),
        ({"window": -1.0}, od.ScenarioError, "window"),
        ({"window": "long"}, od.ShapeError, "window"),
    ],
)
def test_calibrate_refuses_bad_arrays(change: dict[str, Any], error: type[Exception], match: str) -> None:
    layout, args = _small_log()
    args.update(change)
    # The unchanged log is accepted (test_the_small_log_is_accepted): the change is refused.
    with pytest.raises(error, match=match) as info:
        od.calibrate(layout, **args)
    assert isinstance(info.value, ValueError) and isinstance(info.value, od.OmniError)


def test_calibrate_refuses_a_short_log_and_wrong_sources(mismatch_run: od.SimResult) -> None:
    layout, args = _small_log()
    short = {k: v[:500] for k, v in args.items() if k != "fixes"}
    with pytest.raises(od.ScenarioError, match="windows could be used"):
        od.calibrate(layout, fixes=args["fixes"][:30], **short)
    with pytest.raises(od.ScenarioError, match="SimResult or Layout"):
        od.calibrate({"robot": {}}, **args)  # type: ignore[arg-type]
    with pytest.raises(od.ShapeError, match="from the SimResult's log"):
        od.calibrate(mismatch_run, t=args["t"])
    sparse = od.simulate(od.apply_overrides(SCENARIOS / "slip_patch.toml", {"sim.log_every": 2}))
    with pytest.raises(od.ScenarioError, match="log_every"):
        od.calibrate(sparse)


def _self_test_run(layout: dict[str, Any] | None, **faults: Any) -> od.SimResult:
    s = od.default_scenario(demo=False)
    if layout is not None:
        s = od.apply_overrides(s, {"robot.layout": layout})
    n = 3 if layout is KIWI else 4
    overrides = {f"robot.wiring.{k}": v for k, v in faults.items()}
    return od.simulate(
        od.apply_overrides(s, {"command.self_test": True, "sim.duration": 0.6 * n + 0.05, **overrides})
    )


KIWI = {"kind": "regular", "wheels": 3, "radius": 0.09, "offset_deg": 60.0}
CASES = [
    (None, {}, "Consistent", ()),
    (None, {"swapped_wheels": [1, 3]}, "SwappedWheels", (1, 3)),
    (None, {"swapped_motors": [0, 2]}, "SwappedMotors", (0, 2)),
    (None, {"swapped_encoders": [2, 3]}, "SwappedEncoders", (2, 3)),
    (None, {"inverted_motors": [1]}, "InvertedMotor", (1,)),
    (None, {"inverted_encoders": [3]}, "InvertedEncoder", (3,)),
    (KIWI, {}, "Consistent", ()),
    (KIWI, {"swapped_wheels": [0, 2]}, "SwappedWheels", (0, 2)),
    (KIWI, {"swapped_motors": [1, 2]}, "SwappedMotors", (1, 2)),
    (KIWI, {"swapped_encoders": [0, 1]}, "SwappedEncoders", (0, 1)),
    (KIWI, {"inverted_motors": [2]}, "InvertedMotor", (2,)),
    (KIWI, {"inverted_encoders": [0]}, "InvertedEncoder", (0,)),
]


@pytest.mark.parametrize(("layout", "faults", "fault", "wheels"), CASES)
def test_the_log_analysis_gives_the_in_loop_verdict(
    layout: dict[str, Any] | None, faults: dict[str, Any], fault: str, wheels: tuple[int, ...]
) -> None:
    r = _self_test_run(layout, **faults)
    summary = r.summary
    report = od.analyse_wiring(r)
    # The planted fault is named (the oracle is what we planted, not the analysis).
    assert (report.fault, report.wheels) == (fault, wheels), report
    # Exactly the firmware's verdict in the loop, as the summary carries it.
    assert report.fault == summary["wiring_fault"] and list(report.wheels) == summary["wiring_wheels"]
    assert report.runner_up == summary["wiring_runner_up"]
    assert list(report.runner_up_wheels) == summary["wiring_runner_up_wheels"]
    assert report.misfit == summary["wiring_misfit"] and report.margin == summary["wiring_margin"]
    assert report.verdict == summary["wiring"]
    assert report.margin > 1.5
    # From the arrays a robot's log would hold, with the scenario for the robot: the same.
    a = _firmware_arrays(r)
    from_arrays = od.analyse_wiring(
        r.scenario, t=a["t"], wheel_speeds=a["wheel_speeds"], gyro=a["gyro"], fixes=a["fixes"]
    )
    assert from_arrays == report


def test_wiring_self_test_reports_the_summarys_data() -> None:
    r = od.wiring_self_test(**{"robot.wiring.swapped_encoders": [0, 3]})
    assert (r.fault, r.wheels, r.consistent) == ("SwappedEncoders", (0, 3), False)
    again = _self_test_run(None, swapped_encoders=[0, 3])
    assert r == od.analyse_wiring(again)
    assert r.verdict.startswith("SwappedEncoders(0, 3) (runner-up ")


def test_the_wiring_analysis_refuses_a_log_that_is_not_a_self_test() -> None:
    demo = od.simulate()
    with pytest.raises(od.ScenarioError, match="self_test") as info:
        od.analyse_wiring(demo)
    assert isinstance(info.value, ValueError)
    assert od.simulate().summary["wiring_fault"] is None
    short = od.simulate(
        od.apply_overrides(od.default_scenario(demo=False), {"command.self_test": True, "sim.duration": 1.0})
    )
    with pytest.raises(od.ScenarioError, match="ends before the wiring self-test is done"):
        od.analyse_wiring(short)
    a = _firmware_arrays(short)
    with pytest.raises(od.ScenarioError, match="ends before"):
        od.analyse_wiring(short.scenario, t=a["t"], wheel_speeds=a["wheel_speeds"])
    with pytest.raises(od.ShapeError, match="wheel_speeds"):
        od.analyse_wiring(short.scenario, t=a["t"], wheel_speeds=a["wheel_speeds"][:, :3])
    with pytest.raises(od.ShapeError, match="gyro"):
        od.analyse_wiring(short.scenario, t=a["t"], wheel_speeds=a["wheel_speeds"], gyro=np.zeros(3))
    with pytest.raises(od.ShapeError, match="t: must increase"):
        od.analyse_wiring(short.scenario, t=a["t"][::-1], wheel_speeds=a["wheel_speeds"])
    with pytest.raises(od.ShapeError, match="wheel_speeds: required"):
        od.analyse_wiring(short.scenario, t=a["t"])
    with pytest.raises(od.ShapeError, match="from the SimResult's log"):
        od.analyse_wiring(short, t=a["t"])
