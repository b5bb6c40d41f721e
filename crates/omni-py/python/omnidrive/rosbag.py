"""ROS 2 bags (rosbag2) of an omnidirectional robot, on the ``rosbags`` library (no ROS
installation needed; ``pip install rosbags``: omnidrive's ``ros2`` extra).

:func:`read_bag` reads a robot's bag into a :class:`~omnidrive.RobotLog` (also
``omnidrive.ros2.read_bag``); :func:`write_bag` writes a simulated run as a bag
(``SimResult.to_rosbag``).

Frames and signs: ROS's (REP 103: x forward, y left, z up, counter-clockwise positive) are
omnidrive's, so poses, twists and yaw rates pass unchanged. A wheel's rim speed is
``sign * wheel_radius * joint_velocity`` (m/s, positive when the wheel pushes the robot along
its drive direction, docs/CONVENTIONS.md), with the joint order, radius and signs of the
drive controller's parameters (:func:`omnidrive.ros2.read_params`).

Time: a header stamp is when a sample was taken (a joint state's: when the encoders were
read; a camera pose's: when the frame was captured), the bag's own receive time only says
when a message arrived. omni-sim's log, and so :class:`~omnidrive.RobotLog`, puts row k at
the end of the tick whose start read sample k, the next sample's stamp.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
import numpy.typing as npt

from ._core import Layout
from ._estimation import RobotLog
from .errors import BagError, BagNotFoundError, BagWarning, LayoutError, OutputError

if TYPE_CHECKING:  # pragma: no cover
    from ._sim import FloatArray, SimResult

__all__ = ["read_bag", "write_bag"]

JOINT_STATE = "sensor_msgs/msg/JointState"
IMU = "sensor_msgs/msg/Imu"
POSE_COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
POSE = "geometry_msgs/msg/PoseStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/TwistStamped"
TF = "tf2_msgs/msg/TFMessage"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"

#: The topics :func:`write_bag` writes, with their types.
TOPICS = {
    "/joint_states": JOINT_STATE,  # the encoders' wheel speeds, rad/s, stamped when read
    "/truth/joint_states": JOINT_STATE,  # the true wheel speeds at the end of each tick
    "/imu": IMU,  # the gyro's yaw rate, stamped when read
    "/pose": POSE_COV,  # the pose sensor's frames, stamped when captured, received when delivered
    "/truth/pose": POSE,  # the true pose
    "/estimate/odometry": ODOMETRY,  # the firmware's pose estimate and twist estimate
    "/odometry/wheel": ODOMETRY,  # plain wheel odometry
    "/cmd_vel": TWIST,  # the command in the body frame
    "/tf": TF,  # world -> base_link, the true pose
    "/diagnostics": DIAGNOSTICS,  # slip monitor, faults, motor health
}
WORLD, BASE = "world", "base_link"
#: Diagnostics are written on every change of a discrete status and at least this often, s.
DIAGNOSTICS_PERIOD = 0.1


def _rosbags() -> Any:
    try:
        import rosbags.highlevel
        import rosbags.rosbag2
        import rosbags.typesys
    except ImportError as e:  # pragma: no cover - exercised without the extra
        raise BagError("ROS 2 bags need rosbags: pip install rosbags (omnidrive's ros2 extra)") from e
    return rosbags


def _ns(seconds: npt.ArrayLike) -> npt.NDArray[np.int64]:
    return np.rint(np.asarray(seconds, dtype=float) * 1e9).astype(np.int64)


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


#: How far from 1 an orientation quaternion's norm may be (a float32 quaternion normalised
#: by its publisher is within 1e-6).
QUATERNION_TOLERANCE = 1e-3


def _yaw(q: Any, topic: str, k: int) -> float:
    """The yaw of an orientation quaternion (the ZYX Euler angles' first), or a
    :class:`BagError` naming the topic and message when its norm is not 1 within
    :data:`QUATERNION_TOLERANCE` (zero, NaN: no rotation)."""
    w, x, y, z = float(q.w), float(q.x), float(q.y), float(q.z)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(norm) and abs(norm - 1.0) <= QUATERNION_TOLERANCE):
        raise BagError(
            f"{topic}: message {k}'s orientation (x, y, z, w) = ({x}, {y}, {z}, {w}) has norm {norm:.6g};"
            f" a rotation's is 1 (within {QUATERNION_TOLERANCE})"
        )
    # Homogeneous in q: exact for a quaternion whose norm is not quite 1.
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def _position(pose: Any, topic: str, k: int) -> tuple[float, float]:
    """A pose's x and y, or a :class:`BagError` naming the topic and message when either is
    not finite."""
    x, y = float(pose.position.x), float(pose.position.y)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise BagError(f"{topic}: message {k}'s position (x, y) = ({x}, {y}) is not finite")
    return x, y


def _increasing(topic: str, stamps: Sequence[int], what: str = "header stamps", index: Sequence[int] | None = None) -> None:
    """A :class:`BagError` unless ``stamps`` increase strictly; ``index[j]`` is stamp j's
    message number on the topic (default j)."""
    d = np.diff(np.asarray(stamps, dtype=np.int64))
    bad = np.flatnonzero(d <= 0)
    if len(bad):
        j = int(bad[0]) + 1
        kind = "duplicated" if d[j - 1] == 0 else "not increasing"
        k = j if index is None else index[j]
        raise BagError(
            f"{topic}: {what} {kind} at message {k} ({stamps[j - 1]} ns, then {stamps[j]} ns);"
            " every sample needs its own, later stamp"
        )


def _drive(
    params: Any, layout: Layout | None, joints: Sequence[str] | None, wheel_radius: float | None
) -> tuple[Layout, tuple[str, ...], float, tuple[float, ...]]:
    """The layout, joint names (layout order), wheel radius and signs of the parameters or of
    the explicit keywords."""
    if params is not None:
        if layout is not None or joints is not None or wheel_radius is not None:
            raise LayoutError("read_bag: give params, or layout, joints and wheel_radius, not both")
        from .ros2 import Ros2Drive, read_params

        drive: Ros2Drive = params if isinstance(params, Ros2Drive) else read_params(params)
        return drive.layout, drive.joint_names, drive.wheel_radius, drive.signs
    if layout is None or joints is None or wheel_radius is None:
        raise LayoutError("read_bag: without params, give layout, joints and wheel_radius")
    if not isinstance(layout, Layout):
        raise LayoutError(f"layout: expected an omnidrive.Layout, got {type(layout).__name__}")
    names = (joints,) if isinstance(joints, str) else tuple(joints)
    if len(names) != layout.n or not all(isinstance(j, str) for j in names):
        raise LayoutError(f"joints: expected {layout.n} joint names (the layout's wheels, in order), got {joints!r}")
    r = float(wheel_radius) if isinstance(wheel_radius, (int, float, np.number)) else math.nan
    if isinstance(wheel_radius, bool) or not (math.isfinite(r) and r > 0):
        raise LayoutError(f"wheel_radius: must be a positive number of metres, got {wheel_radius!r}")
    return layout, names, r, (1.0,) * layout.n


def read_bag(
    path: str | os.PathLike[str],
    *,
    params: Any = None,
    layout: Layout | None = None,
    joints: Sequence[str] | None = None,
    wheel_radius: float | None = None,
    signs: Sequence[float] | None = None,
    joint_states: str = "/joint_states",
    imu: str | None = "/imu",
    pose: str | None = None,
    odometry: str | None = None,
) -> RobotLog:
    """A robot's ROS 2 bag (a rosbag2 folder, MCAP or sqlite3) as a :class:`~omnidrive.RobotLog`
    that :func:`~omnidrive.estimate`, :func:`~omnidrive.calibrate` and
    :func:`~omnidrive.analyse_wiring` take.

    The drive comes from ``params`` (a :class:`~omnidrive.ros2.Ros2Drive`, or what
    :func:`~omnidrive.ros2.read_params` reads: the joint names in the layout's order, the
    wheel radius, the signs), or from ``layout``, ``joints`` (the layout's wheels' joint names,
    in its order) and ``wheel_radius`` (m). ``signs`` (+1 or -1 per wheel, the layout's order;
    default the parameters', else +1) flip joints that report a wheel reversed: wheel i's rim
    speed is ``signs[i] * wheel_radius * velocity`` of its joint, in m/s.

    - ``joint_states`` (``sensor_msgs/JointState``): the wheel joints' ``velocity`` (rad/s),
      found by name in every message (the order may change from message to message; a message
      with none of the wheel joints, another publisher's, is left out). A sample's time is its
      header stamp. A NaN velocity is a dropped sample (kept as NaN, which :func:`~omnidrive.estimate`
      and :func:`~omnidrive.calibrate` leave out); an infinite one is a :class:`BagError`.
    - ``imu`` (``sensor_msgs/Imu``; None: no gyro): ``angular_velocity.z`` (rad/s; the IMU's
      z axis is taken to be base_link's), linearly interpolated to the joint states' stamps
      (NaN outside the IMU's span). A NaN rate is a missing one (NaN where it is used, which
      :func:`~omnidrive.estimate` leaves out); an infinite one is a :class:`BagError`. The
      default ``imu="/imu"`` is a :class:`BagError` for a bag without that topic (a robot
      without a gyro, or a run simulated without one): give ``imu=None``.
    - ``pose`` (``geometry_msgs/PoseWithCovarianceStamped`` or ``nav_msgs/Odometry``; None: no
      fixes): x, y and the yaw of the orientation in the world frame, captured at the header
      stamp and delivered with the first wheel sample that the bag received at or after it
      (receive times, the recorder's clock) and that was read at or after the capture (header
      stamps, the robot's clock): each clock is compared only with itself, so header stamps
      from the robot's boot or a simulation's time work with a recorder on the wall clock.
      Its age is the sample's stamp less the capture. The standard deviations come from the
      covariance's (row-major 6x6) diagonal entries 0 (x), 7 (y) and 35 (yaw). Fixes that no
      wheel sample delivers (received after the last joint state, or captured after the last
      wheel sample was read) are left out with a :class:`~omnidrive.BagWarning` giving the
      count. The yaw is ``atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2)``, unchanged by the norm;
      a quaternion whose norm is not 1 within 1e-3 (zero, NaN, a scaled one) and a position
      that is not finite are each a :class:`BagError` naming the topic and message (for
      ``odometry`` too).
    - ``odometry`` (``nav_msgs/Odometry``; None: none): the robot's own odometry, kept in
      :attr:`RobotLog.odometry` as (stamp, x, y, yaw) rows for comparison.

    Raises :class:`~omnidrive.BagNotFoundError` for a path that does not exist and
    :class:`~omnidrive.BagError` (a ``ValueError``) naming the topic or joint for a topic the
    bag does not have or of another type, a wheel joint missing from a joint state, listed
    twice in one or without a velocity, duplicated or decreasing header stamps, fewer than two
    joint states, a pose whose covariance has no positive variances; a message is numbered by
    its place among all the topic's messages (from 0, another publisher's counted too);
    :class:`~omnidrive.LayoutError` for bad drive arguments."""
    lay, names, radius, default_signs = _drive(params, layout, joints, wheel_radius)
    sgn = np.asarray(default_signs if signs is None else signs, dtype=float)
    if sgn.shape != (lay.n,) or not np.all(np.abs(sgn) == 1.0):
        raise LayoutError(f"signs: expected {lay.n} values of +1 or -1 (the layout's wheels), got {signs!r}")
    folder = Path(os.fspath(path))
    if not folder.exists():
        raise BagNotFoundError(2, "ROS 2 bag not found", os.fspath(path))
    rb = _rosbags()
    wanted = {"joint_states": joint_states, "imu": imu, "pose": pose, "odometry": odometry}
    types = {"joint_states": (JOINT_STATE,), "imu": (IMU,), "pose": (POSE_COV, ODOMETRY), "odometry": (ODOMETRY,)}
    try:
        with rb.highlevel.AnyReader([folder]) as reader:
            present = {c.topic: c.msgtype for c in reader.connections}
            topics = {role: topic for role, topic in wanted.items() if topic is not None}
            for role, topic in topics.items():
                if topic not in present:
                    raise BagError(f"{role}: the bag has no topic {topic!r} (its topics: {sorted(present)})")
                if present[topic] not in types[role]:
                    extra = " (fixes need covariances)" if present[topic] == POSE else ""
                    raise BagError(
                        f"{role}: topic {topic!r} is {present[topic]}, expected {' or '.join(types[role])}{extra}"
                    )

            def messages(topic: str) -> list[tuple[int, Any]]:
                conns = [c for c in reader.connections if c.topic == topic]
                return [(ts, reader.deserialize(raw, c.msgtype)) for c, ts, raw in reader.messages(connections=conns)]

            read = {role: messages(topic) for role, topic in topics.items()}
    except (rb.highlevel.AnyReaderError, rb.rosbag2.ReaderError, FileNotFoundError) as e:
        raise BagError(f"{os.fspath(path)}: not a readable ROS 2 bag ({e})") from e

    stamps, arrived, speeds = _wheel_speeds(joint_states, read["joint_states"], names)
    wheel = speeds * (sgn * radius)
    t_ns = np.append(stamps[1:], 2 * stamps[-1] - stamps[-2])
    gyro = _gyro(imu, read["imu"], stamps) if imu is not None else None
    no_fixes = (np.zeros((0, 5)), np.zeros((0, 3)))
    fixes, std = _fixes(pose, read["pose"], stamps, arrived, t_ns) if pose is not None else no_fixes
    odo = _odometry(odometry, read["odometry"]) if odometry is not None else None
    return RobotLog(t_ns / 1e9, stamps / 1e9, wheel, gyro, fixes, std, odo, lay, topics)


def _wheel_speeds(
    topic: str, msgs: list[tuple[int, Any]], names: tuple[str, ...]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], FloatArray]:
    """The joint states' header stamps and receive times (ns) and the wheel joints'
    velocities (rad/s, layout order)."""
    stamps: list[int] = []
    arrived: list[int] = []
    numbers: list[int] = []  # each kept sample's message number on the topic
    rows: list[list[float]] = []
    wanted = set(names)
    for k, (received, msg) in enumerate(msgs):
        index: dict[str, int] = {}
        for j, n in enumerate(str(n) for n in msg.name):
            if n in index and n in wanted:
                raise BagError(f"{topic}: joint {n!r} listed twice in message {k} (entries {index[n]} and {j})")
            index[n] = j
        have = [n in index for n in names]
        if not any(have):
            continue
        if not all(have):
            missing = names[have.index(False)]
            raise BagError(f"{topic}: joint {missing!r} missing from message {k} (it has {sorted(index)})")
        if len(msg.velocity) != len(msg.name):
            raise BagError(
                f"{topic}: message {k} has {len(msg.velocity)} velocities for {len(msg.name)} joints"
                f" (joint {names[0]!r} needs a velocity)"
            )
        row = [float(msg.velocity[index[n]]) for n in names]
        for n, v in zip(names, row):
            if math.isinf(v):  # NaN is kept: a dropped sample, as estimate and calibrate take it
                raise BagError(f"{topic}: joint {n!r} has velocity {v} in message {k} (NaN marks a dropped sample)")
        stamps.append(_stamp_ns(msg.header))
        arrived.append(received)
        numbers.append(k)
        rows.append(row)
    if len(rows) < 2:
        raise BagError(f"{topic}: {len(rows)} messages with the wheel joints {list(names)} (at least 2 needed)")
    _increasing(topic, stamps, index=numbers)
    return np.asarray(stamps, dtype=np.int64), np.asarray(arrived, dtype=np.int64), np.asarray(rows, dtype=float)


def _gyro(topic: str, msgs: list[tuple[int, Any]], at: npt.NDArray[np.int64]) -> FloatArray:
    """The IMU's yaw rate at the stamps ``at`` (ns): its own samples where the stamps match,
    linear interpolation between them, NaN outside their span (and where an interpolation
    takes a NaN sample)."""
    if not msgs:
        raise BagError(f"{topic}: no messages")
    stamps = [_stamp_ns(m.header) for _, m in msgs]
    _increasing(topic, stamps)
    s = np.asarray(stamps, dtype=np.int64)
    z = np.array([float(m.angular_velocity.z) for _, m in msgs])
    inf = np.flatnonzero(np.isinf(z))
    if len(inf):  # NaN is kept: no rate, as estimate takes it
        k = int(inf[0])
        raise BagError(f"{topic}: message {k}'s angular_velocity.z is {z[k]} (NaN marks a missing rate)")
    out = np.full(len(at), np.nan)
    exact = np.isin(at, s)
    out[exact] = z[np.searchsorted(s, at[exact])]
    inside = ~exact & (at > s[0]) & (at < s[-1])
    j = np.searchsorted(s, at[inside])  # s[j - 1] < at < s[j]
    w = (at[inside] - s[j - 1]) / (s[j] - s[j - 1])
    out[inside] = (1 - w) * z[j - 1] + w * z[j]
    return out


def _fixes(
    topic: str,
    msgs: list[tuple[int, Any]],
    stamps: npt.NDArray[np.int64],
    arrived: npt.NDArray[np.int64],
    t_ns: npt.NDArray[np.int64],
) -> tuple[FloatArray, FloatArray]:
    """The pose fixes as (t_arrival, x, y, heading, age) rows and their (x, y, heading)
    standard deviations. A fix is delivered with the first wheel sample that was both
    received at or after it (receive times, the recorder's clock) and read at or after its
    capture (header stamps, the robot's clock): each clock is compared only with itself."""
    captured = [_stamp_ns(m.header) for _, m in msgs]
    _increasing(topic, captured)
    rows, std = [], []
    late = early = 0
    for k, ((received, msg), c) in enumerate(zip(msgs, captured)):
        cov = np.asarray(msg.pose.covariance, dtype=float)
        var = cov[[0, 7, 35]]
        if not np.all(np.isfinite(var) & (var > 0)):
            raise BagError(
                f"{topic}: message {k}'s covariance has variances (x, y, yaw) {var.tolist()}; fixes need positive ones"
            )
        p = msg.pose.pose
        x, y = _position(p, topic, k)
        yaw = _yaw(p.orientation, topic, k)
        j = max(int(np.searchsorted(arrived, received)), int(np.searchsorted(stamps, c)))
        if j == len(stamps):  # no wheel sample delivers it
            late += int(received > arrived[-1])
            early += int(received <= arrived[-1])
            continue
        rows.append([t_ns[j] / 1e9, x, y, yaw, (stamps[j] - c) / 1e9])
        std.append(np.sqrt(var))
    if late or early:
        why = []
        if late:
            why.append(f"{late} received after the last joint state")
        if early:
            why.append(f"{early} captured after the last wheel sample was read (header stamps)")
        warnings.warn(
            f"{topic}: {late + early} of {len(msgs)} fixes left out, no wheel sample delivers them: "
            + "; ".join(why)
            + ". A fix or two at the end of a recording is usual; many mean the pose and joint"
            " states' header stamps are on different clocks",
            BagWarning,
            stacklevel=3,
        )
    return np.asarray(rows, dtype=float).reshape(-1, 5), np.asarray(std, dtype=float).reshape(-1, 3)


def _odometry(topic: str, msgs: list[tuple[int, Any]]) -> FloatArray:
    rows = [
        [_stamp_ns(m.header) / 1e9, *_position(m.pose.pose, topic, k), _yaw(m.pose.pose.orientation, topic, k)]
        for k, (_, m) in enumerate(msgs)
    ]
    return np.asarray(rows, dtype=float).reshape(-1, 4)


def write_bag(result: SimResult, path: str | os.PathLike[str]) -> None:
    """Writes a simulated run as a rosbag2 folder (MCAP storage, CDR messages, the ROS 2
    metadata.yaml) with the topics of :data:`TOPICS`; see ``SimResult.to_rosbag``."""
    rb = _rosbags()
    ts = rb.typesys.get_typestore(rb.typesys.Stores.ROS2_HUMBLE)
    T = ts.types
    log = result.log
    s = result.scenario
    n = result.n
    t = np.asarray(log["t"], dtype=float)
    if len(t) < 2:
        raise OutputError(f"{os.fspath(path)}: a run of {len(t)} rows has no ticks to write")
    radius = float(s["robot"]["wheel_radius"])
    tick = 1.0 / float(s["controller"]["rate_hz"])
    end_ns, read_ns = _ns(t), _ns(t - tick)
    names = [f"wheel_{i}" for i in range(n)]
    pose_cfg = s.get("sensors", {}).get("pose", {})
    position_std = max(float(pose_cfg.get("noise_m", 0.0)), 1e-4)
    heading_std = max(math.radians(float(pose_cfg.get("noise_deg", 0.0))), 1e-4)
    gyro_cfg = s.get("sensors", {}).get("gyro", {})
    gyro_var = math.radians(float(gyro_cfg.get("noise_deg_s", 0.0))) ** 2

    def time(ns: int) -> Any:
        sec, nsec = divmod(int(ns), 1_000_000_000)
        return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)

    def header(ns: int, frame: str = BASE) -> Any:
        return T["std_msgs/msg/Header"](stamp=time(ns), frame_id=frame)

    def quat(yaw: float) -> Any:
        return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    def pose3(x: float, y: float, yaw: float) -> Any:
        return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=quat(yaw))

    def vec(x: float, y: float, z: float) -> Any:
        return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def cov6(sx: float, sy: float, sh: float) -> npt.NDArray[np.float64]:
        c = np.zeros(36)
        c[0], c[7], c[35] = sx * sx, sy * sy, sh * sh
        return c

    def odom(ns: int, x: float, y: float, h: float, c: Any, v: tuple[float, float, float]) -> Any:
        return T[ODOMETRY](
            header=header(ns, WORLD),
            child_frame_id=BASE,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose3(x, y, h), covariance=c),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(v[0], v[1], 0.0), angular=vec(0.0, 0.0, v[2])),
                covariance=np.zeros(36),
            ),
        )

    def joints(ns: int, rim: npt.NDArray[np.float64]) -> Any:
        return T[JOINT_STATE](header=header(ns), name=names, position=np.zeros(0), velocity=rim / radius,
                              effort=np.zeros(0))

    col = {k: np.asarray(v, dtype=float) for k, v in log.items()}
    measured, rim = result.wheel("measured"), result.wheel("rim")
    out: list[tuple[int, str, Any]] = []
    no_imu_field = np.array([-1.0] + [0.0] * 8)
    has_gyro = bool(np.isfinite(col["gyro"]).any())
    last_status: tuple[float, ...] | None = None
    last_diag = -math.inf
    for k in range(len(t)):
        e, r = int(end_ns[k]), int(read_ns[k])
        out.append((r, "/joint_states", joints(r, measured[k])))
        out.append((e, "/truth/joint_states", joints(e, rim[k])))
        if has_gyro:
            imu = T[IMU](header=header(r), orientation=quat(0.0), orientation_covariance=no_imu_field,
                         angular_velocity=vec(0.0, 0.0, col["gyro"][k]),
                         angular_velocity_covariance=np.array([0.0] * 8 + [gyro_var]),
                         linear_acceleration=vec(0.0, 0.0, 0.0), linear_acceleration_covariance=no_imu_field)
            out.append((r, "/imu", imu))
        if math.isfinite(col["pose_meas_x"][k]):
            c = _ns(t[k] - tick - col["pose_meas_age"][k]).item()
            fix = T[POSE_COV](header=header(c, WORLD), pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=pose3(col["pose_meas_x"][k], col["pose_meas_y"][k], col["pose_meas_heading"][k]),
                covariance=cov6(position_std, position_std, heading_std)))
            out.append((r, "/pose", fix))
        truth = (col["x"][k], col["y"][k], col["heading"][k])
        out.append((e, "/truth/pose", T[POSE](header=header(e, WORLD), pose=pose3(*truth))))
        est_std = [col[f"est_std_{a}"][k] for a in ("x", "y", "heading")]
        est_cov = cov6(*est_std) if all(math.isfinite(v) for v in est_std) else np.zeros(36)
        est = (col["est_x"][k], col["est_y"][k], col["est_heading"][k])
        est_v = (col["est_vx"][k], col["est_vy"][k], col["est_omega"][k])
        out.append((e, "/estimate/odometry", odom(e, *est, est_cov, est_v)))
        odo = (col["odo_x"][k], col["odo_y"][k], col["odo_heading"][k])
        out.append((e, "/odometry/wheel", odom(e, *odo, np.zeros(36), (math.nan,) * 3)))
        cmd = T["geometry_msgs/msg/Twist"](linear=vec(col["cmd_vx"][k], col["cmd_vy"][k], 0.0),
                                          angular=vec(0.0, 0.0, col["cmd_omega"][k]))
        out.append((e, "/cmd_vel", T[TWIST](header=header(e), twist=cmd)))
        tf = T["geometry_msgs/msg/TransformStamped"](header=header(e, WORLD), child_frame_id=BASE,
                                                     transform=T["geometry_msgs/msg/Transform"](
                                                         translation=vec(truth[0], truth[1], 0.0),
                                                         rotation=quat(truth[2])))
        out.append((e, "/tf", T[TF](transforms=[tf])))
        status = _status(col, k, n)
        if status != last_status or t[k] - last_diag >= DIAGNOSTICS_PERIOD - 1e-9:
            out.append((e, "/diagnostics", _diagnostics(T, header(e), col, k, n)))
            last_status, last_diag = status, t[k]
    _write(rb, ts, path, out)


def _status(col: dict[str, FloatArray], k: int, n: int) -> tuple[float, ...]:
    """The discrete state the diagnostics report: slip flag and wheel, faults, motor health."""
    keys = ["slip_flag", "slip_wheel", "faults", "motor_suspect"]
    keys += [f"motor_ok_{i}" for i in range(n)] + [f"healthy_{i}" for i in range(n)]
    return tuple(float(col[c][k]) if c in col else math.nan for c in keys)


def _diagnostics(T: Any, head: Any, col: dict[str, FloatArray], k: int, n: int) -> Any:
    """Three statuses: the slip monitor, the step's faults, the motors' health (OK 0, WARN 1,
    ERROR 2)."""

    def kv(key: str) -> Any:
        v = col[key][k] if key in col else math.nan
        return T["diagnostic_msgs/msg/KeyValue"](key=key, value=repr(float(v)))

    def status(name: str, level: int, message: str, keys: list[str]) -> Any:
        return T["diagnostic_msgs/msg/DiagnosticStatus"](level=level, name=name, message=message,
                                                         hardware_id="omni-sim", values=[kv(c) for c in keys])

    slipping = col["slip_flag"][k] > 0.5
    faults = int(col["faults"][k]) if "faults" in col and math.isfinite(col["faults"][k]) else 0
    failed = [i for i in range(n) if col[f"motor_ok_{i}"][k] < 0.5]
    dropped = [i for i in range(n) if col[f"healthy_{i}"][k] < 0.5]
    motors = ("failed " + str(failed) if failed else "ok") + (f", not driven {dropped}" if dropped else "")
    per_wheel = [f"motor_ok_{i}" for i in range(n)] + [f"healthy_{i}" for i in range(n)]
    return T[DIAGNOSTICS](header=head, status=[
        status("omni/slip", 1 if slipping else 0, "slipping" if slipping else "ok",
               ["slip_flag", "slip_level", "slip_threshold", "slip_wheel"]),
        status("omni/faults", 1 if faults else 0, f"fault flags {faults:#x}" if faults else "none", ["faults"]),
        status("omni/motors", 2 if failed else 1 if dropped else 0, motors,
               per_wheel + ["motor_suspect", "motor_deficit", "motor_residual"]),
    ])


def _write(rb: Any, ts: Any, path: str | os.PathLike[str], out: list[tuple[int, str, Any]]) -> None:
    folder = Path(os.fspath(path))
    if folder.exists():
        raise OutputError(17, "a file or folder is in the way of the bag (a rosbag2 bag is a new folder)", str(folder))
    out.sort(key=lambda m: m[0])  # stable: within one time, the order above
    try:
        with rb.rosbag2.Writer(folder, version=9, storage_plugin=rb.rosbag2.StoragePlugin.MCAP) as writer:
            used = {topic for _, topic, _ in out}
            conns = {
                topic: writer.add_connection(topic, kind, typestore=ts) for topic, kind in TOPICS.items() if topic in used
            }
            for ns, topic, msg in out:
                writer.write(conns[topic], ns, ts.serialize_cdr(msg, TOPICS[topic]))
    except (OSError, rb.rosbag2.WriterError) as e:
        raise OutputError(getattr(e, "errno", None) or 5, f"cannot write the bag ({e})", str(folder)) from e
