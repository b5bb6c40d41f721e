"""ROS 2 bags: omnidrive.ros2.read_bag and SimResult.to_rosbag.

The oracles are independent of omnidrive's bag code: a bag written here with rosbags' own
message classes and writer (sqlite3 storage, the wheel joints in ROS's order FL, FR, RR, RL
turned from message to message, one joint reporting its wheel reversed, another
publisher's joint states in between) must read back into the arrays that went in, and
estimate and calibrate on what was read must equal PoseEstimator.run and calibrate on those
arrays. A simulated run's bag (to_rosbag, MCAP) must pass rosbags' reader, message by message,
and read back into the estimate and calibration of the run's own arrays."""

from __future__ import annotations

import math
import pickle
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import omnidrive as od
from omnidrive import ros2
from omnidrive.rosbag import TOPICS

pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from rosbags.typesys.stores.ros2_humble import (  # noqa: E402
    builtin_interfaces__msg__Time as Time,
    geometry_msgs__msg__Point as Point,
    geometry_msgs__msg__Pose as Pose,
    geometry_msgs__msg__PoseStamped as PoseStamped,
    geometry_msgs__msg__PoseWithCovariance as PoseWithCovariance,
    geometry_msgs__msg__PoseWithCovarianceStamped as PoseWithCovarianceStamped,
    geometry_msgs__msg__Quaternion as Quaternion,
    geometry_msgs__msg__Twist as Twist,
    geometry_msgs__msg__TwistWithCovariance as TwistWithCovariance,
    geometry_msgs__msg__Vector3 as Vector3,
    nav_msgs__msg__Odometry as Odometry,
    sensor_msgs__msg__Imu as Imu,
    sensor_msgs__msg__JointState as JointState,
    std_msgs__msg__Header as Header,
)

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
#: ros2_controllers' mecanum_drive_controller, its joints named (omnidrive's order FL, FR, RL, RR).
PARAMS = {
    "mecanum_drive_controller": {
        "ros__parameters": {
            "front_left_wheel_command_joint_name": "fl_joint",
            "front_right_wheel_command_joint_name": "fr_joint",
            "rear_right_wheel_command_joint_name": "rr_joint",
            "rear_left_wheel_command_joint_name": "rl_joint",
            "kinematics": {"wheels_radius": 0.03, "sum_of_robot_center_projection_on_X_Y_axis": 0.2},
        }
    }
}
ROS_ORDER = ["fl_joint", "fr_joint", "rr_joint", "rl_joint"]
#: Each joint's wheel in omnidrive's mecanum order FL, FR, RL, RR (written out, not read from
#: read_params, so that the reader's mapping is checked against an independent one).
JOINT_WHEEL = {"fl_joint": 0, "fr_joint": 1, "rl_joint": 2, "rr_joint": 3}
#: rr_joint (the layout's wheel 3) reports its wheel reversed.
SIGNS = [1.0, 1.0, 1.0, -1.0]
POSITION_STD, HEADING_STD = 0.002, math.radians(0.5)
#: The pose frames reach the recorder 0.3 ms before the next wheel sample is read.
RECEIVED_EARLY = 0.0003


def short_drive(seconds_per_leg: float = 0.6) -> list[dict[str, float]]:
    """Eight directions with turns, a few seconds in all (the calibration drive, shortened)."""
    return [
        {"duration": seconds_per_leg, "vx": 0.6 * math.cos(a), "vy": 0.6 * math.sin(a), "omega": 1.5 * (-1) ** k}
        for k, a in enumerate(np.arange(8) * math.pi / 4)
    ]


def drive_scenario(base: od.Scenario | None = None) -> od.Scenario:
    segs = short_drive()
    overrides = {"command.segment": segs, "sim.duration": sum(g["duration"] for g in segs), "sim.log_every": 1}
    return od.apply_overrides(base or od.default_scenario(demo=False), overrides)


def ns(seconds: float) -> int:
    return int(round(seconds * 1e9))


def header(stamp_ns: int, frame: str = "base_link") -> Header:
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame)


def quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def imu(stamp_ns: int, rate: float) -> Imu:
    none = np.array([-1.0] + [0.0] * 8)
    return Imu(header=header(stamp_ns), orientation=quaternion(0.0), orientation_covariance=none,
               angular_velocity=Vector3(x=0.0, y=0.0, z=rate), angular_velocity_covariance=np.zeros(9),
               linear_acceleration=Vector3(x=0.0, y=0.0, z=0.0), linear_acceleration_covariance=none)


def pose_fix(stamp_ns: int, x: float, y: float, yaw: float, variances: tuple[float, float, float]) -> Any:
    cov = np.zeros(36)
    cov[0], cov[7], cov[35] = variances
    pose = Pose(position=Point(x=x, y=y, z=0.0), orientation=quaternion(yaw))
    return PoseWithCovarianceStamped(header=header(stamp_ns, "map"), pose=PoseWithCovariance(pose=pose, covariance=cov))


def joint_state(stamp_ns: int, names: list[str], velocity: list[float]) -> JointState:
    return JointState(header=header(stamp_ns), name=names, position=np.zeros(len(names)),
                      velocity=np.asarray(velocity, dtype=float), effort=np.zeros(0))


def write(path: Path, messages: list[tuple[str, int, Any]], storage: StoragePlugin = StoragePlugin.SQLITE3) -> Path:
    """A bag of (topic, receive time in ns, message) by rosbags' own writer."""
    with Writer(path, version=9, storage_plugin=storage) as w:
        conns: dict[str, Any] = {}
        for topic, when, msg in sorted(messages, key=lambda m: m[1]):
            kind = msg.__msgtype__
            if topic not in conns:
                conns[topic] = w.add_connection(topic, kind, typestore=TYPESTORE)
            w.write(conns[topic], when, TYPESTORE.serialize_cdr(msg, kind))
    return path


def robot_arrays(result: od.SimResult) -> dict[str, Any]:
    """A run's arrays as a robot logs them (examples/python/robot_log.py's format), at the
    nanoseconds of a bag's stamps: ``t`` the end of each tick, ``t - tick`` the stamp of its
    sample, a fix captured ``age`` before the stamp of the sample it came with. (omni-sim's
    calibration moves by up to 0.5 % when its times move by 1e-13 s, its pose frames being
    captured on tick boundaries, so the arrays a bag can hold are the oracle.)"""
    log = result.log
    tick_ns = ns(1.0 / result.scenario["controller"]["rate_hz"])
    t_ns = np.rint(np.asarray(log["t"]) * 1e9).astype(np.int64)
    rows = np.flatnonzero(np.isfinite(log["pose_meas_x"]))
    age_ns = np.rint(log["pose_meas_age"][rows] * 1e9).astype(np.int64)
    fixes = np.stack([t_ns[rows] / 1e9, log["pose_meas_x"][rows], log["pose_meas_y"][rows],
                      log["pose_meas_heading"][rows], age_ns / 1e9], axis=1)
    return {
        "t": t_ns / 1e9,
        "stamps_ns": t_ns - tick_ns,
        "wheel_speeds": result.wheel("measured"),
        "gyro": np.asarray(log["gyro"]),
        "fixes": fixes,
        "captured_ns": t_ns[rows] - tick_ns - age_ns,
    }


@pytest.fixture(scope="module")
def mecanum_run() -> tuple[ros2.Ros2Drive, od.SimResult]:
    drive = ros2.read_params(PARAMS)
    s = od.scenario_for(drive.layout, overrides={"robot.wheel_radius": drive.wheel_radius})
    s = od.apply_overrides(s, {"sensors.pose.noise_m": POSITION_STD, "sensors.pose.noise_deg": 0.5})
    return drive, od.simulate(drive_scenario(s))


def robot_bag(path: Path, a: dict[str, Any], radius: float,
              variances: np.ndarray | None = None, imu_topic: bool = True) -> Path:
    """A run's arrays (robot_arrays) as a robot's bag, written with rosbags' own classes:
    joint states in ROS's order turned from message to message with an arm joint, another
    publisher's now and then, the IMU, and the fixes on /camera/pose with ``variances`` (m, 3)
    (default: the sensor's noise for all)."""
    fixes = a["fixes"]
    if variances is None:
        variances = np.tile([POSITION_STD**2, POSITION_STD**2, HEADING_STD**2], (len(fixes), 1))
    msgs: list[tuple[str, int, Any]] = []
    for k, (read, speeds, rate) in enumerate(zip(a["stamps_ns"].tolist(), a["wheel_speeds"], a["gyro"])):
        # The encoders and the gyro were read when the tick started.
        joint_velocity = {name: SIGNS[i] * speeds[i] / radius for name, i in JOINT_WHEEL.items()}
        names = ROS_ORDER[k % 4:] + ROS_ORDER[: k % 4] + ["arm_joint"]  # the order changes
        msgs.append(("/joint_states", read, joint_state(read, names, [joint_velocity.get(n, 0.7) for n in names])))
        if k % 100 == 50:  # another publisher on the same topic, with none of the wheels
            msgs.append(("/joint_states", read + 1, joint_state(read + 1, ["gripper"], [0.1])))
        if imu_topic:
            msgs.append(("/imu", read, imu(read, rate)))
    rows = np.searchsorted(a["t"], fixes[:, 0])
    for (_, x, y, heading, _), captured, row, var in zip(fixes, a["captured_ns"].tolist(), rows, variances):
        received = int(a["stamps_ns"][row]) - ns(RECEIVED_EARLY)  # just before the sample it came with
        msgs.append(("/camera/pose", received, pose_fix(captured, x, y, heading, tuple(var))))
    return write(path, msgs)


@pytest.fixture(scope="module")
def hand_written_bag(tmp_path_factory: pytest.TempPathFactory, mecanum_run: Any) -> tuple[Path, dict[str, Any]]:
    """The mecanum run's arrays as a robot's bag, written with rosbags' own classes."""
    drive, result = mecanum_run
    a = robot_arrays(result)
    return robot_bag(tmp_path_factory.mktemp("bags") / "robot", a, drive.wheel_radius), a


def test_a_robots_bag_reads_back_into_the_arrays_that_went_in(hand_written_bag: Any, mecanum_run: Any) -> None:
    path, a = hand_written_bag
    drive, _ = mecanum_run
    log = ros2.read_bag(path, params=PARAMS, signs=SIGNS, pose="/camera/pose")
    assert log.layout == drive.layout
    assert log.topics == {"joint_states": "/joint_states", "imu": "/imu", "pose": "/camera/pose"}
    # Rows in the timing of omni-sim's log: the end of each tick, to the bag's nanoseconds.
    np.testing.assert_array_equal(log.t, a["t"])
    np.testing.assert_array_equal(log.stamps, a["stamps_ns"] / 1e9)
    np.testing.assert_allclose(log.wheel_speeds, a["wheel_speeds"], rtol=1e-15, atol=1e-15)
    assert log.gyro is not None
    np.testing.assert_array_equal(log.gyro, a["gyro"])
    assert len(log.fixes) > 100
    np.testing.assert_array_equal(log.fixes[:, [0, 1, 2, 4]], a["fixes"][:, [0, 1, 2, 4]])
    np.testing.assert_allclose(log.fixes[:, 3], a["fixes"][:, 3], rtol=0, atol=1e-15)  # through a quaternion
    np.testing.assert_allclose(log.fix_std, np.tile([POSITION_STD, POSITION_STD, HEADING_STD], (len(log.fixes), 1)),
                               rtol=1e-15)
    np.testing.assert_allclose(log.fix_rows[:, 5:], np.tile([POSITION_STD, HEADING_STD], (len(log.fixes), 1)),
                               rtol=1e-15)
    np.testing.assert_array_equal(log.fix_rows[:, :5], log.fixes)
    # A value: equal to a second reading, and through pickle.
    assert log == ros2.read_bag(path, params=ros2.read_params(PARAMS), signs=SIGNS, pose="/camera/pose")
    assert pickle.loads(pickle.dumps(log)) == log
    # Without the sign the reversed joint would read backwards.
    flipped = ros2.read_bag(path, params=PARAMS, pose="/camera/pose")
    np.testing.assert_allclose(flipped.wheel_speeds[:, 3], -a["wheel_speeds"][:, 3], rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("kind", ["pandas", "polars"])
def test_a_robot_log_as_a_dataframe_holds_its_samples(hand_written_bag: Any, tmp_path: Path, kind: str) -> None:
    """One row per joint state: t, stamp, each wheel's speed and the gyro, exactly the arrays
    that went into the bag, float64 and a copy; without an IMU no gyro column."""
    pytest.importorskip(kind)
    path, a = hand_written_bag
    log = ros2.read_bag(path, params=PARAMS, signs=SIGNS, pose="/camera/pose")
    df = log.to_dataframe(kind)  # type: ignore[arg-type]
    assert type(df).__module__.split(".")[0] == kind
    assert list(df.columns) == ["t", "stamp", "wheel_speed_0", "wheel_speed_1", "wheel_speed_2", "wheel_speed_3", "gyro"]
    assert len(df) == len(a["t"]) == 4800

    def column(name: str) -> np.ndarray:
        return np.asarray(df[name].to_numpy())

    for name, want in [("t", a["t"]), ("stamp", a["stamps_ns"] / 1e9), ("gyro", a["gyro"])]:
        got = column(name)
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, want, strict=True, err_msg=name)
    for i in range(4):
        np.testing.assert_allclose(column(f"wheel_speed_{i}"), a["wheel_speeds"][:, i], rtol=1e-15, atol=1e-15)
        np.testing.assert_array_equal(column(f"wheel_speed_{i}"), log.wheel_speeds[:, i], strict=True)
    # A copy: changing the log's arrays afterwards leaves it as it was.
    first = float(log.t[0])
    log.t[0] = 99.0
    assert column("t")[0] == first
    # Without an IMU, no gyro column.
    small = read_small(small_bag(tmp_path)).to_dataframe(kind)  # type: ignore[arg-type]
    assert list(small.columns) == ["t", "stamp", "wheel_speed_0", "wheel_speed_1", "wheel_speed_2"]
    np.testing.assert_array_equal(np.asarray(small["stamp"].to_numpy()), [0.001, 0.002, 0.003], strict=True)
    np.testing.assert_array_equal(np.asarray(small["t"].to_numpy()), [0.002, 0.003, 0.004], strict=True)
    np.testing.assert_array_equal(np.asarray(small["wheel_speed_1"].to_numpy()), [0.05] * 3, strict=True)


def test_a_robots_bag_gives_the_estimate_and_calibration_of_its_arrays(hand_written_bag: Any, mecanum_run: Any) -> None:
    path, a = hand_written_bag
    drive, _ = mecanum_run
    log = ros2.read_bag(path, params=PARAMS, signs=SIGNS, pose="/camera/pose")
    ours = od.estimate(log)
    x, y, h, cov = od.PoseEstimator(drive.layout).run(
        a["t"], a["wheel_speeds"], a["gyro"], a["fixes"], position_std=POSITION_STD, heading_std=HEADING_STD
    )
    np.testing.assert_allclose(ours.x, x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.y, y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.heading, h, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.covariance, cov, rtol=1e-9, atol=1e-15)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", od.CalibrationWarning)
        fit = od.calibrate(log, window=0.5)
        want = od.calibrate(drive.layout, 0.5, t=a["t"], wheel_speeds=a["wheel_speeds"], fixes=a["fixes"])
    assert want.used >= 4 and (fit.windows, fit.used) == (want.windows, want.used)
    np.testing.assert_allclose(fit.radius_scales, want.radius_scales, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.angle_offsets, want.angle_offsets, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.radius_std, want.radius_std, rtol=1e-9, atol=1e-15)


def test_each_fix_is_weighed_by_its_own_covariance(tmp_path: Path, mecanum_run: Any) -> None:
    """Fixes whose covariances vary (one from a bad frame, 1 m and 0.5 rad): the estimate is
    PoseEstimator.run with each fix's own standard deviations, (m, 7) rows, and on a robot
    whose wheels read 3 % fast it stays far closer to the truth than one taking the largest
    standard deviation for every fix (which would trust none of them)."""
    drive, result = mecanum_run
    a = robot_arrays(result)
    a["wheel_speeds"] = a["wheel_speeds"] * 1.03  # a miscalibrated robot: the fixes matter
    m = len(a["fixes"])
    rng = np.random.default_rng(7)
    std = np.column_stack([rng.uniform(1, 3, m) * POSITION_STD, rng.uniform(1, 3, m) * POSITION_STD,
                           rng.uniform(1, 3, m) * HEADING_STD])
    std[5] = [1.0, 0.8, 0.5]
    path = robot_bag(tmp_path / "varying", a, drive.wheel_radius, variances=std**2, imu_topic=False)
    log = ros2.read_bag(path, params=PARAMS, signs=SIGNS, pose="/camera/pose", imu=None)
    np.testing.assert_allclose(log.fix_std, std, rtol=1e-15)
    ours = od.estimate(log)
    rows = np.column_stack([a["fixes"], np.maximum(std[:, 0], std[:, 1]), std[:, 2]])
    x, y, h, cov = od.PoseEstimator(drive.layout).run(a["t"], a["wheel_speeds"], None, rows)
    np.testing.assert_allclose(ours.x, x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.y, y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.heading, h, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.covariance, cov, rtol=1e-9, atol=1e-15)
    mx, my, _, _ = od.PoseEstimator(drive.layout).run(a["t"], a["wheel_speeds"], None, a["fixes"],
                                                      position_std=1.0, heading_std=0.5)
    tx, ty = np.asarray(result.log["x"]), np.asarray(result.log["y"])
    per_fix, largest = np.max(np.hypot(x - tx, y - ty)), np.max(np.hypot(mx - tx, my - ty))
    assert per_fix < 0.006 and largest > 0.02 and largest > 5 * per_fix, (per_fix, largest)  # 3.7 mm, 29 mm


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, od.SimResult]:
    result = od.simulate(drive_scenario())
    path = tmp_path_factory.mktemp("bags") / "run"
    result.to_rosbag(path)
    return path, result


def read_sim_bag(path: Path, result: od.SimResult, **kwargs: Any) -> od.RobotLog:
    return ros2.read_bag(path, layout=od.scenario_layout(result.scenario), joints=[f"wheel_{i}" for i in range(result.n)],
                         wheel_radius=result.scenario["robot"]["wheel_radius"], **kwargs)


def test_a_simulated_runs_bag_passes_rosbags_reader(sim_bag: Any) -> None:
    path, result = sim_bag
    assert sorted(p.suffix for p in path.iterdir()) == [".mcap", ".yaml"]
    metadata = (path / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in metadata and "\n  version: 9\n" in metadata
    k = len(result.log["t"])
    fixes = int(np.isfinite(result.log["pose_meas_x"]).sum())
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        counts: dict[str, int] = {}
        last: dict[str, Any] = {}
        for c, _, raw in reader.messages():
            last[c.topic] = reader.deserialize(raw, c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + 1
    assert counts == {**{t: k for t in TOPICS if t not in ("/pose", "/diagnostics")}, "/pose": fixes,
                      "/diagnostics": counts["/diagnostics"]}
    assert 10 <= counts["/diagnostics"] < k
    # The last messages hold the last row's values.
    log = result.log
    assert last["/truth/pose"].pose.position.x == log["x"][-1]
    assert last["/estimate/odometry"].pose.pose.position.y == log["est_y"][-1]
    assert last["/cmd_vel"].twist.angular.z == log["cmd_omega"][-1]
    assert last["/tf"].transforms[0].child_frame_id == "base_link" and last["/tf"].transforms[0].header.frame_id == "world"
    r = result.scenario["robot"]["wheel_radius"]
    np.testing.assert_allclose(last["/truth/joint_states"].velocity * r, result.wheel("rim")[-1], rtol=1e-15)
    assert [s.name for s in last["/diagnostics"].status] == ["omni/slip", "omni/faults", "omni/motors"]
    # nav_msgs/Odometry as the pose: the estimate, each row's delivered with the next sample.
    with pytest.warns(od.BagWarning, match=r"^/estimate/odometry: 1 of \d+ fixes left out.*1 received after the last joint state"):
        est = read_sim_bag(path, result, pose="/estimate/odometry").fixes  # the last row's: no next sample
    assert len(est) == k - 1
    np.testing.assert_array_equal(est[:, 1], log["est_x"][:-1])
    np.testing.assert_allclose(est[:, 0], log["t"][1:], rtol=0, atol=1e-12)


def test_a_simulated_runs_bag_gives_the_runs_estimate_and_calibration(sim_bag: Any) -> None:
    path, result = sim_bag
    log = read_sim_bag(path, result, pose="/pose", odometry="/odometry/wheel")
    a = robot_arrays(result)
    np.testing.assert_array_equal(log.t, a["t"])
    np.testing.assert_allclose(log.t, result.log["t"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.wheel_speeds, a["wheel_speeds"], rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(log.fixes[:, [0, 1, 2, 4]], a["fixes"][:, [0, 1, 2, 4]])
    np.testing.assert_allclose(log.fixes[:, 3], a["fixes"][:, 3], rtol=0, atol=1e-15)
    assert log.odometry is not None
    np.testing.assert_allclose(log.odometry[:, 1], result.log["odo_x"], rtol=0, atol=1e-15)
    run, bag = od.estimate(result), od.estimate(log)
    for name in ("x", "y", "heading"):
        np.testing.assert_allclose(getattr(bag, name), getattr(run, name), rtol=0, atol=1e-9)
    assert np.max(np.abs(run.x - result.log["x"])) < 0.02  # an estimate worth comparing
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", od.CalibrationWarning)
        fit = od.calibrate(log, window=0.5)
        layout = od.scenario_layout(result.scenario)
        want = od.calibrate(layout, 0.5, t=a["t"], wheel_speeds=a["wheel_speeds"], fixes=a["fixes"])
    assert not np.any(result.log["slip_flag"] > 0.5)  # the run's own calibration has no slip flags either
    assert want.used >= 4 and (fit.windows, fit.used) == (want.windows, want.used)
    np.testing.assert_allclose(fit.radius_scales, want.radius_scales, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.angle_offsets, want.angle_offsets, rtol=0, atol=1e-12)


def test_a_self_tests_bag_gives_the_firmwares_wiring_verdict(tmp_path: Path) -> None:
    s = od.default_scenario(demo=False)
    s = od.apply_overrides(s, {"sim.duration": 0.6 * 4 + 0.05, "command.self_test": True,
                               "robot.wiring.inverted_motors": [2]})
    result = od.simulate(s)
    result.to_rosbag(tmp_path / "selftest")
    log = read_sim_bag(tmp_path / "selftest", result, pose="/pose")
    verdict, own = od.analyse_wiring(log, scenario=s), od.analyse_wiring(result)
    assert (verdict.fault, verdict.wheels, verdict.runner_up, verdict.runner_up_wheels) == (
        own.fault, own.wheels, own.runner_up, own.runner_up_wheels)
    assert verdict.misfit == pytest.approx(own.misfit, rel=1e-9) and verdict.margin == pytest.approx(own.margin, rel=1e-9)
    assert (verdict.fault, verdict.wheels) == ("InvertedMotor", (2,))


def test_the_imu_is_interpolated_to_the_joint_states_stamps(tmp_path: Path) -> None:
    """An IMU at its own rate: its yaw rate at the joint states' stamps is numpy's linear
    interpolation, NaN before its first and after its last sample."""
    joint_ns = [ns(0.001 * k) for k in range(1, 40)]
    imu_ns = [ns(0.0025 * k + 0.0004) for k in range(1, 14)]
    rates = np.sin(np.arange(1, 14))
    msgs = [("/joint_states", s, joint_state(s, ["a", "b", "c"], [1.0, 2.0, 3.0])) for s in joint_ns]
    msgs += [("/imu", s, imu(s, z)) for s, z in zip(imu_ns, rates)]
    path = write(tmp_path / "imu", msgs, StoragePlugin.MCAP)
    log = ros2.read_bag(path, layout=od.Layout.regular(3, 0.1), joints=["a", "b", "c"], wheel_radius=0.05)
    assert log.gyro is not None
    at = np.asarray(joint_ns, dtype=float)
    inside = (at >= imu_ns[0]) & (at <= imu_ns[-1])
    np.testing.assert_allclose(log.gyro[inside], np.interp(at[inside], imu_ns, rates), rtol=1e-12)
    assert np.isnan(log.gyro[~inside]).all() and (~inside).sum() > 4
    np.testing.assert_allclose(log.wheel_speeds, np.tile([0.05, 0.1, 0.15], (39, 1)), rtol=1e-15)
    # One IMU sample: the gyro only at its own stamp.
    one = write(tmp_path / "one_imu", msgs[:39] + [("/imu", joint_ns[5], imu(joint_ns[5], 0.25))])
    gyro = ros2.read_bag(one, layout=od.Layout.regular(3, 0.1), joints=["a", "b", "c"], wheel_radius=0.05).gyro
    assert gyro is not None and gyro[5] == 0.25 and np.isnan(np.delete(gyro, 5)).all()


def small_bag(tmp_path: Path, joints: list[list[str]] | None = None, stamps: list[int] | None = None,
              extra: list[tuple[str, int, Any]] | None = None, name: str = "small") -> Path:
    stamps = stamps or [ns(0.001 * k) for k in range(1, 4)]
    joints = joints or [["a", "b", "c"]] * len(stamps)
    # Received in order, one every millisecond, whatever their header stamps.
    msgs = [("/joint_states", ns(0.001 * (k + 1)), joint_state(s, j, [1.0] * len(j)))
            for k, (s, j) in enumerate(zip(stamps, joints))]
    return write(tmp_path / name, msgs + (extra or []))


def read_small(path: Path, **kwargs: Any) -> od.RobotLog:
    kwargs.setdefault("imu", None)
    return ros2.read_bag(path, layout=od.Layout.regular(3, 0.1), joints=["a", "b", "c"], wheel_radius=0.05, **kwargs)


def pose_with(stamp: int, x: float, y: float, q: Quaternion,
              variances: tuple[float, float, float] = (1e-4, 1e-4, 1e-3)) -> Any:
    """A pose fix with a given orientation quaternion (not necessarily of norm 1)."""
    cov = np.zeros(36)
    cov[0], cov[7], cov[35] = variances
    pose = Pose(position=Point(x=x, y=y, z=0.0), orientation=q)
    return PoseWithCovarianceStamped(header=header(stamp, "map"), pose=PoseWithCovariance(pose=pose, covariance=cov))


def fix_at(stamp: int, variances: tuple[float, float, float] = (1e-4, 1e-4, 1e-3)) -> Any:
    return pose_fix(stamp, 0.0, 0.0, 0.0, variances)


@pytest.mark.parametrize(
    ("case", "match"),
    [
        ("no_such_topic", r"imu: the bag has no topic '/imu'"),
        ("no_joint_states", r"joint_states: the bag has no topic '/joint_states'"),
        ("wrong_type", r"pose: topic '/joint_states' is sensor_msgs/msg/JointState"),
        ("pose_without_covariance", r"pose: topic '/p' is geometry_msgs/msg/PoseStamped.*covariances"),
        ("missing_joint", r"/joint_states: joint 'c' missing from message 1"),
        ("no_wheel_joints", r"/joint_states: 0 messages with the wheel joints \['a', 'b', 'c'\]"),
        ("unsorted", r"/joint_states: header stamps not increasing at message 2"),
        ("duplicated", r"/joint_states: header stamps duplicated at message 1"),
        ("duplicated_fixes", r"/p: header stamps duplicated at message 1"),
        ("zero_covariance", r"/p: message 0's covariance has variances \(x, y, yaw\) \[0.0, 0.0, 0.0\]"),
        ("no_velocity", r"/joint_states: message 0 has 0 velocities for 3 joints"),
        ("joint_twice", r"/joint_states: joint 'a' listed twice in message 1 \(entries 0 and 3\)"),
        ("infinite_velocity", r"/joint_states: joint 'b' has velocity -inf in message 2 \(NaN marks a dropped"),
        # Message numbers count every message on the topic, another publisher's too.
        ("zero_quaternion", r"/p: message 0's orientation \(x, y, z, w\) = \(0.0, 0.0, 0.0, 0.0\) has norm 0;"),
        ("scaled_quaternion", r"/p: message 1's orientation .* has norm 1.41421; a rotation's is 1 \(within 0.001\)"),
        ("nan_quaternion", r"/p: message 0's orientation .* has norm nan"),
        ("nan_position", r"/p: message 1's position \(x, y\) = \(0.0, nan\) is not finite"),
        ("infinite_imu", r"/imu: message 2's angular_velocity.z is inf \(NaN marks a missing rate\)"),
        ("odometry_zero_quaternion", r"/o: message 0's orientation .* has norm 0;"),
        ("unsorted_after_others", r"/joint_states: header stamps not increasing at message 4 "),
        ("missing_after_others", r"/joint_states: joint 'c' missing from message 3 "),
    ],
)
def test_bad_bags_are_bag_errors_naming_the_topic_or_joint(tmp_path: Path, case: str, match: str) -> None:
    s3 = [ns(0.001 * k) for k in range(1, 4)]
    kwargs: dict[str, Any] = {}
    if case == "no_such_topic":
        path, kwargs = small_bag(tmp_path), {"imu": "/imu"}
    elif case == "no_joint_states":
        path = write(tmp_path / "imu_only", [("/imu", s, imu(s, 0.0)) for s in s3])
    elif case == "wrong_type":
        path, kwargs = small_bag(tmp_path), {"pose": "/joint_states"}
    elif case == "pose_without_covariance":
        stamped = PoseStamped(header=header(s3[0]), pose=Pose(position=Point(x=0.0, y=0.0, z=0.0),
                                                               orientation=quaternion(0.0)))
        path, kwargs = small_bag(tmp_path, extra=[("/p", s3[0], stamped)]), {"pose": "/p"}
    elif case == "missing_joint":
        path = small_bag(tmp_path, joints=[["a", "b", "c"], ["a", "b"], ["a", "b", "c"]])
    elif case == "no_wheel_joints":
        path = small_bag(tmp_path, joints=[["x"]] * 3)
    elif case == "unsorted":
        path = small_bag(tmp_path, stamps=[s3[0], s3[2], s3[1]])
    elif case == "duplicated":
        path = small_bag(tmp_path, stamps=[s3[0], s3[0], s3[1]])
    elif case == "duplicated_fixes":
        path, kwargs = small_bag(tmp_path, extra=[("/p", s3[0], fix_at(s3[0])), ("/p", s3[1], fix_at(s3[0]))]), {"pose": "/p"}
    elif case == "zero_covariance":
        path, kwargs = small_bag(tmp_path, extra=[("/p", s3[0], fix_at(s3[0], (0.0, 0.0, 0.0)))]), {"pose": "/p"}
    elif case == "joint_twice":
        path = small_bag(tmp_path, joints=[["a", "b", "c"], ["a", "b", "c", "a"], ["a", "b", "c"]])
    elif case == "infinite_velocity":
        path = write(tmp_path / "inf", [("/joint_states", s, joint_state(s, ["a", "b", "c"], [1.0, -math.inf if k == 2 else 1.0, 1.0]))
                                        for k, s in enumerate(s3)])
    elif case in ("zero_quaternion", "scaled_quaternion", "nan_quaternion", "nan_position"):
        q = {"zero_quaternion": (0.0, 0.0), "scaled_quaternion": (math.sqrt(2) * math.sin(0.3), math.sqrt(2) * math.cos(0.3)),
             "nan_quaternion": (math.nan, 1.0), "nan_position": (0.0, 1.0)}[case]
        bad = pose_with(s3[1], 0.0, math.nan if case == "nan_position" else 0.0, Quaternion(x=0.0, y=0.0, z=q[0], w=q[1]))
        first = [] if case in ("zero_quaternion", "nan_quaternion") else [("/p", s3[0], fix_at(s3[0]))]
        path, kwargs = small_bag(tmp_path, extra=first + [("/p", s3[1], bad)]), {"pose": "/p"}
    elif case == "infinite_imu":
        path = small_bag(tmp_path, extra=[("/imu", s, imu(s, math.inf if k == 2 else 0.0)) for k, s in enumerate(s3)])
        kwargs = {"imu": "/imu"}
    elif case == "odometry_zero_quaternion":
        odom = Odometry(header=header(s3[0], "odom"), child_frame_id="base_link",
                        pose=PoseWithCovariance(pose=Pose(position=Point(x=0.0, y=0.0, z=0.0),
                                                          orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)),
                                                covariance=np.zeros(36)),
                        twist=TwistWithCovariance(twist=Twist(linear=Vector3(x=0.0, y=0.0, z=0.0),
                                                              angular=Vector3(x=0.0, y=0.0, z=0.0)),
                                                  covariance=np.zeros(36)))
        path, kwargs = small_bag(tmp_path, extra=[("/o", s3[0], odom)]), {"odometry": "/o"}
    elif case in ("unsorted_after_others", "missing_after_others"):
        others = [("/joint_states", ns(0.0001 * k), joint_state(ns(0.0001 * k), ["gripper"], [0.0])) for k in (1, 2)]
        if case == "unsorted_after_others":
            path = small_bag(tmp_path, stamps=[s3[0], s3[2], s3[1]], extra=others)
        else:
            path = small_bag(tmp_path, joints=[["a", "b", "c"], ["a", "b"], ["a", "b", "c"]], extra=others)
    else:
        msgs = [("/joint_states", s, JointState(header=header(s), name=["a", "b", "c"], position=np.zeros(3),
                                                velocity=np.zeros(0), effort=np.zeros(0))) for s in s3]
        path = write(tmp_path / "positions_only", msgs)
    with pytest.raises(od.BagError, match=match) as info:
        read_small(path, **kwargs)
    assert isinstance(info.value, ValueError) and isinstance(info.value, od.OmniError)


def test_bad_arguments_and_paths(tmp_path: Path) -> None:
    with pytest.raises(od.BagNotFoundError) as info:
        read_small(tmp_path / "nosuch")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, od.BagError)
    (tmp_path / "empty").mkdir()
    with pytest.raises(od.BagError, match="not a readable ROS 2 bag"):
        read_small(tmp_path / "empty")
    path = small_bag(tmp_path)
    with pytest.raises(od.LayoutError, match="signs: expected 3 values of"):
        read_small(path, signs=[1, -1])
    with pytest.raises(od.LayoutError, match="signs: expected 3 values of"):
        read_small(path, signs=[1, 0.5, 1])
    with pytest.raises(od.LayoutError, match="give params, or layout"):
        ros2.read_bag(path, params=PARAMS, layout=od.Layout.regular(3, 0.1))
    with pytest.raises(od.LayoutError, match="without params, give layout, joints and wheel_radius"):
        ros2.read_bag(path, joints=["a", "b", "c"])
    with pytest.raises(od.LayoutError, match="joints: expected 3 joint names"):
        ros2.read_bag(path, layout=od.Layout.regular(3, 0.1), joints=["a", "b"], wheel_radius=0.05)
    for bad in (0.0, "0.05", True, math.inf):
        with pytest.raises(od.LayoutError, match="wheel_radius: must be a positive"):
            ros2.read_bag(path, layout=od.Layout.regular(3, 0.1), joints=["a", "b", "c"], wheel_radius=bad)
    log = read_small(path)
    assert log.fix_rows.shape == (0, 7)
    with pytest.raises(od.ShapeError, match="t: calibrate takes them from the RobotLog"):
        od.calibrate(log, t=[0.0, 1.0])
    # A fix delivered after the last wheel sample is never used; an early one waits for a sample.
    late = small_bag(tmp_path, name="late",
                     extra=[("/p", ns(0.0015), fix_at(ns(0.001))), ("/p", ns(0.005), fix_at(ns(0.004)))])
    with pytest.warns(od.BagWarning, match=r"^/p: 1 of 2 fixes left out.*1 received after the last joint state"):
        fixes = read_small(late, pose="/p").fixes
    np.testing.assert_allclose(fixes, [[0.003, 0.0, 0.0, 0.0, 0.001]], rtol=0, atol=1e-12)


def test_nan_marks_a_dropped_sample_and_a_quaternion_needs_norm_one(tmp_path: Path) -> None:
    """A NaN joint velocity stays a NaN wheel speed (a dropped sample, which estimate leaves
    out, as it does a NaN gyro rate); a quaternion whose norm is 1 within 1e-3 gives its yaw
    exactly, whatever its norm (atan2 of a form homogeneous in q), near pi too."""
    stamps = [ns(0.001 * k) for k in range(1, 6)]
    msgs = [("/joint_states", s, joint_state(s, ["a", "b", "c"], [math.nan if k == 2 else 1.0, 2.0, 3.0]))
            for k, s in enumerate(stamps)]
    msgs += [("/imu", s, imu(s, math.nan if k == 3 else 0.5)) for k, s in enumerate(stamps)]
    yaws, scales = [2.5, -3.1, math.pi - 1e-9, 0.4], [1 + 9e-4, 1 - 9e-4, 1.0, 1 + 5e-4]
    for k, (yaw, scale) in enumerate(zip(yaws, scales)):
        q = Quaternion(x=0.0, y=0.0, z=scale * math.sin(yaw / 2), w=scale * math.cos(yaw / 2))
        msgs.append(("/p", stamps[k], pose_with(stamps[k], 0.0, 0.0, q)))
    log = read_small(write(tmp_path / "nan", msgs), imu="/imu", pose="/p")
    assert np.isnan(log.wheel_speeds[2, 0]) and np.isnan(log.wheel_speeds[:, 0]).sum() == 1
    np.testing.assert_allclose(log.wheel_speeds[[0, 1, 3, 4]], [[0.05, 0.1, 0.15]] * 4, rtol=1e-15)
    assert log.gyro is not None and np.isnan(log.gyro[3]) and np.isnan(log.gyro).sum() == 1
    np.testing.assert_allclose(log.fixes[:, 3], yaws, rtol=0, atol=4e-16)
    est = od.estimate(log)
    assert np.isfinite(est.x).all() and np.isfinite(est.heading).all()


#: A recorder's wall clock (receive times) far from the robot's clock (header stamps from boot).
WALL = 1_734_000_000_000_000_000


def test_fixes_are_delivered_by_receive_time_on_the_recorders_clock(tmp_path: Path) -> None:
    """Header stamps from the robot's boot, receive times on the recorder's wall clock: a fix
    captured with sample k and received 30 ms later (the joint states 2 ms after their
    stamps) comes with sample k + 3, the first received after it, 30 ms old; all 40 are read.
    (Comparing a receive time with header stamps read none of them, silently.)"""
    stamps = [ns(0.01 * k) for k in range(1, 200)]
    msgs = [("/joint_states", WALL + s + ns(0.002), joint_state(s, ["a", "b", "c"], [1.0, 2.0, 3.0])) for s in stamps]
    msgs += [("/p", WALL + s + ns(0.03), pose_fix(s, 0.1 * k, 0.0, 0.0, (1e-4, 1e-4, 1e-3)))
             for k, s in enumerate(stamps[::5])]
    path = write(tmp_path / "clocks", msgs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = read_small(path, pose="/p")
    assert len(log.fixes) == 40
    k = np.arange(40) * 5
    # Delivered with sample k + 3, so on row k + 3, whose time is sample k + 4's stamp (the last
    # row one period after its own).
    np.testing.assert_array_equal(log.fixes[:, 0], np.asarray(stamps + [ns(2.0)])[k + 4] / 1e9)
    np.testing.assert_allclose(log.fixes[:, 4], 0.03, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(log.fixes[:, 1], 0.1 * np.arange(40))
    # The pose's header stamps on the wall clock, the joint states' from boot: every fix was
    # captured after the last wheel sample was read, none is delivered, and the reader says so.
    wall = msgs[:199] + [("/p", WALL + s + ns(0.03), pose_fix(WALL + s, 0.0, 0.0, 0.0, (1e-4, 1e-4, 1e-3)))
                         for s in stamps[::5]]
    with pytest.warns(od.BagWarning, match=r"^/p: 40 of 40 fixes left out.*40 captured after the last wheel sample"):
        assert len(read_small(write(tmp_path / "wall", wall), pose="/p").fixes) == 0


def test_an_estimates_rows_are_the_poses_when_the_samples_were_read(tmp_path: Path) -> None:
    """Which instant an estimate's row stands for, measured (docs/PYTHON.md "ROS 2 bags"): a
    robot driving straight at 1 m/s, joint states at 50 Hz with the exact wheel speed, motion
    capture at 30 Hz exact to 1 mm, captured at its header stamps and received 20 ms later.
    The estimate's row k, labelled ``t[k]`` (the next sample's stamp), is the pose when
    sample k was read (``stamps[k]``: 1.5 mm ahead of it on average, 7.0 mm at worst), 18.5 mm
    on average (13.0 to 24.2 mm; a joint-state period is 20 mm) behind the pose at ``t[k]``."""
    v, rate = 1.0, 50
    stamps = np.arange(1, 4 * rate + 1) * (1_000_000_000 // rate)
    msgs = [("/joint_states", int(s), joint_state(int(s), ["a", "b", "c", "d"], [v / 0.05] * 4)) for s in stamps]
    captured = np.arange(1, 4 * 30) * (1_000_000_000 // 30) + 1_234_567
    msgs += [("/p", int(c) + ns(0.02), pose_fix(int(c), v * c / 1e9, 0.0, 0.0, (1e-6, 1e-6, 1e-6))) for c in captured]
    log = ros2.read_bag(write(tmp_path / "lag", msgs), layout=od.Layout.mecanum(0.2, 0.2), joints=list("abcd"),
                        wheel_radius=0.05, imu=None, pose="/p")
    assert len(log.fixes) == len(captured)
    np.testing.assert_array_equal(log.t[:-1], log.stamps[1:])
    est = od.estimate(log)
    settled = slice(len(est.x) // 4, None)  # after the first fixes have moved the start to the world frame
    behind_t = np.mean(est.x[settled] - v * log.t[settled])
    ahead_of_stamp = np.mean(est.x[settled] - v * log.stamps[settled])
    assert behind_t == pytest.approx(-0.01846, abs=5e-5)
    assert ahead_of_stamp == pytest.approx(0.00154, abs=5e-5)
    # Worst cases (the 30 Hz fixes beat with the 50 Hz samples): 7.0 mm from the pose at the
    # stamp, 13.0 to 24.2 mm behind the pose at t.
    assert np.max(np.abs(est.x[settled] - v * log.stamps[settled])) == pytest.approx(0.00696, abs=5e-5)
    behind = v * log.t[settled] - est.x[settled]
    assert (np.min(behind), np.max(behind)) == pytest.approx((0.01304, 0.02421), abs=5e-5)


def test_to_rosbag_refuses_an_existing_path(tmp_path: Path) -> None:
    result = od.simulate(od.apply_overrides(od.default_scenario(demo=False), {"sim.duration": 0.05}))
    (tmp_path / "taken").mkdir()
    with pytest.raises(od.OutputError) as info:
        result.to_rosbag(tmp_path / "taken")
    assert isinstance(info.value, OSError)
    result.to_rosbag(tmp_path / "fresh")
    log = read_sim_bag(tmp_path / "fresh", result)
    assert len(log.t) == len(result.log["t"])
    # A run without a gyro has no /imu: the default imu="/imu" is a BagError, imu=None reads it.
    s = od.apply_overrides(od.default_scenario(demo=False), {"sim.duration": 0.05, "sensors.gyro.enabled": False})
    no_gyro = od.simulate(s)
    no_gyro.to_rosbag(tmp_path / "no_gyro")
    with pytest.raises(od.BagError, match=r"imu: the bag has no topic '/imu'"):
        read_sim_bag(tmp_path / "no_gyro", no_gyro)
    assert read_sim_bag(tmp_path / "no_gyro", no_gyro, imu=None).gyro is None
