"""omnidrive.Planner and Trajectory: the API, and the plans against an independent oracle.

The oracle is a direct minimum-time solve of the robot's model (scipy's HiGHS linear
program, not omnidrive's code): on a grid of K intervals the wheel forces are free within
the planner's force box (each interval's forces constant), the body accelerations are
``C f`` with no rotation, the velocities and positions follow exactly, every grid
velocity keeps every wheel within the planner's rim-speed limit through ``D``, and the
acceleration within the planner's cap (a circumscribed 32-gon with a side normal to the
line, so the oracle is never more constrained than the planner). For a time ``T`` the LP
gives the longest rest-to-rest move along the line (with no net motion across it): the
move is planned time-optimally when that reach at the planned time equals the distance,
and falls short of it a hair sooner.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import omnidrive
from omnidrive.errors import PlanningError, ShapeError

scipy = pytest.importorskip("scipy")
sparse = pytest.importorskip("scipy.sparse")
from scipy.optimize import linprog  # noqa: E402

#: The four layout presets: the default robot, kiwi (3 wheels), mecanum, six wheels.
PRESETS = [None, "kiwi_faults", "mecanum", "six_wheels"]


def reach(planner: omnidrive.Planner, u: np.ndarray, duration: float, intervals: int = 80) -> float:
    """The longest rest-to-rest move along the body direction ``u`` (unit; heading 0) in
    ``duration`` s that the model allows (see the module's docstring)."""
    c, d = planner.C, planner.D
    n, k = planner.n, intervals
    h = duration / k
    w = np.array([-u[1], u[0]])
    nf, nv = k * n, (k + 1) * 2
    # Variables: forces f[k, i] (row-major), then velocities v[j, c] for j = 0..K.
    eye_k = sparse.identity(k, format="csr")
    force = sparse.kron(eye_k, sparse.csr_matrix(c[:2]))  # (2K, nf): per interval C_xy f_k
    spin = sparse.kron(eye_k, sparse.csr_matrix(c[2:3]))  # (K, nf)
    step = sparse.hstack([sparse.csr_matrix((2 * k, 2)), sparse.identity(2 * k)]) - sparse.hstack(
        [sparse.identity(2 * k), sparse.csr_matrix((2 * k, 2))]
    )  # v_{k+1} - v_k, (2K, nv)
    ends = sparse.csr_matrix(
        (np.ones(4), ([0, 1, 2, 3], [0, 1, nv - 2, nv - 1])), shape=(4, nv)
    )  # v_0 = v_K = 0
    # Displacement: sum_k h v_k + h^2 / 2 C_xy f_k.
    disp_v = np.zeros((2, nv))
    disp_v[0, 0 : 2 * k : 2] = h
    disp_v[1, 1 : 2 * k : 2] = h
    disp_f = np.tile(0.5 * h * h * c[:2], (1, k))
    across = np.concatenate([w @ disp_f, w @ disp_v])
    along = np.concatenate([u @ disp_f, u @ disp_v])
    a_eq = sparse.vstack(
        [
            sparse.hstack([spin, sparse.csr_matrix((k, nv))]),
            sparse.hstack([-h * force, step]),
            sparse.hstack([sparse.csr_matrix((4, nf)), ends]),
            sparse.csr_matrix(across),
        ]
    ).tocsr()
    b_eq = np.zeros(a_eq.shape[0])
    speeds = sparse.kron(sparse.identity(k + 1), sparse.csr_matrix(d[:, :2]))  # (n (K+1), nv)
    blocks = [sparse.hstack([sparse.csr_matrix((speeds.shape[0], nf)), speeds])]
    blocks.append(-blocks[0])
    bounds_ub = [np.full(2 * speeds.shape[0], planner.wheel_speed_limit)]
    cap = planner.max_acceleration
    if cap is not None:
        angles = math.atan2(u[1], u[0]) + 2 * math.pi * np.arange(32) / 32
        normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (32, 2)
        per = sparse.kron(eye_k, sparse.csr_matrix(normals @ c[:2]))  # (32 K, nf)
        blocks.append(sparse.hstack([per, sparse.csr_matrix((per.shape[0], nv))]))
        bounds_ub.append(np.full(per.shape[0], cap))
    a_ub = sparse.vstack(blocks).tocsr()
    limits = planner.force_limits
    bounds = [(-limits[i], limits[i]) for _ in range(k) for i in range(n)] + [(None, None)] * nv
    res = linprog(-along, A_ub=a_ub, b_ub=np.concatenate(bounds_ub), A_eq=a_eq, b_eq=b_eq, bounds=bounds,
                  method="highs")
    assert res.status == 0, res.message
    return float(-res.fun)


@pytest.mark.parametrize(("scenario", "margin"), [(p, 0.1) for p in PRESETS] + [(None, 0.0)])
def test_straight_plans_take_the_oracles_least_time(scenario: str | None, margin: float) -> None:
    """24 directions at 0.2, 1, 3 and 6 m (the issue's three, and one long enough to cruise
    at the top speed) on each preset: the LP's longest move in the planned time reaches the
    distance (to 2e-3, the grid's loss at the profile's kinks: the plan is never faster than
    the model allows), and in 0.2 % less time it falls short (the plan is within 0.2 % of
    the least time; the issue asks for 5 %). Where the plan cruises, the oracle does slightly
    better by moving across the line at the top speed and back while it accelerates (six
    wheels at 45 deg over 6 m: 0.14 % farther in the planned time). With the default
    margins, and on the default robot without them (the comparison's bound, docs/MOTION.md).
    The oracle takes the planner's force box and rim-speed limit as given (``force_limits``,
    ``wheel_speed_limit``): the box's derivation from the motors and the grip is the
    envelope's, checked against microlp in ``crates/omni-core/tests/envelope.rs``."""
    planner = omnidrive.Planner(scenario, margin=margin, speed_margin=margin / 2)
    shortfall, excess = 0.0, 0.0
    for deg in range(0, 360, 15):
        u = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        for d in (0.2, 1.0, 3.0, 6.0):
            t = planner.plan((0.0, 0.0, 0.0), (d * u[0], d * u[1], 0.0))
            assert t.template == "straight"
            at, sooner = reach(planner, u, t.duration), reach(planner, u, t.duration * (1 - 2e-3))
            shortfall, excess = max(shortfall, 1.0 - at / d), max(excess, at / d - 1.0)
            assert at >= d * (1 - 2e-3), f"{deg} deg, {d} m: {t.duration} s is faster than the model allows"
            assert sooner < d, f"{deg} deg, {d} m: the model allows {d} m in {t.duration * (1 - 2e-3)} s"
    print(f"{scenario}, margin {margin}: reach at the planned time, worst shortfall {shortfall:.1e}, worst excess {excess:.1e}")


def test_the_default_robots_planned_times() -> None:
    """The numbers docs/MOTION.md quotes for the simulator's planner (the load-transfer grip
    caps the default robot at 3.00 m/s^2): 1 m forward 1.154 s, sideways and diagonally
    slower in the weaker directions, and a quarter turn on the way costs time."""
    planner = omnidrive.Planner()
    assert planner.max_acceleration == pytest.approx(3.0022, abs=1e-4)
    times = [planner.plan((0, 0, 0), g).duration for g in [(1, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, math.pi / 2)]]
    assert times[0] == pytest.approx(2 * math.sqrt(1 / planner.max_acceleration), rel=1e-9)
    assert times[1] > times[0] and times[2] > times[0] and times[3] > times[0]


def test_a_trajectory_samples_as_the_plan_says() -> None:
    """Vectorised sampling matches one-at-a-time sampling; the reference starts at the start
    and ends at the goal at rest; speeds integrate to positions; the body frame is the world
    frame turned by the heading."""
    planner = omnidrive.Planner()
    t = planner.plan((0.3, -0.2, 0.4), (1.5, 0.8, 2.0))
    times = np.linspace(-0.1, t.duration + 0.1, 401)
    many = t.sample(times)
    for k in (0, 57, 200, 400):
        one = t.sample(float(times[k]))
        for key, value in one.items():
            assert many[key][k] == value
    start, end = t.sample(0.0), t.sample(t.duration)
    assert (start["x"], start["y"], start["heading"]) == pytest.approx((0.3, -0.2, 0.4), abs=1e-12)
    assert (end["x"], end["y"]) == pytest.approx((1.5, 0.8), abs=1e-9)
    assert end["heading"] == pytest.approx(2.0, abs=1e-9)
    assert math.hypot(end["vx"], end["vy"]) < 1e-9 and abs(end["omega"]) < 1e-9
    inside = (times >= 0) & (times <= t.duration)
    tt = times[inside]
    for pos, vel in (("x", "vx"), ("y", "vy"), ("heading", "omega")):
        integral = np.concatenate([[0.0], np.cumsum(0.5 * (many[vel][inside][1:] + many[vel][inside][:-1]) * np.diff(tt))])
        assert np.max(np.abs(many[pos][inside] - many[pos][inside][0] - integral)) < 1e-4
    body = t.sample(times, frame="body")
    c, s = np.cos(many["heading"]), np.sin(many["heading"])
    assert np.allclose(body["vx"], c * many["vx"] + s * many["vy"], atol=1e-12)
    assert np.allclose(body["vy"], -s * many["vx"] + c * many["vy"], atol=1e-12)


def test_start_and_goal_twists_are_body_frame() -> None:
    """A start moving forward at heading pi/2 moves along +y in the world."""
    planner = omnidrive.Planner()
    t = planner.plan((0, 0, math.pi / 2), (0, 2, math.pi / 2), start_twist=(1.0, 0.0, 0.0), goal_twist=(0.5, 0, 0))
    s, e = t.sample(0.0), t.sample(t.duration)
    assert (s["vx"], s["vy"]) == pytest.approx((0.0, 1.0), abs=1e-12)
    assert (e["vx"], e["vy"]) == pytest.approx((0.0, 0.5), abs=1e-9)
    assert t.duration < planner.plan((0, 0, math.pi / 2), (0, 2, math.pi / 2)).duration


def test_plan_many_matches_plan_and_names_bad_rows() -> None:
    planner = omnidrive.Planner("mecanum")
    goals = np.array([[1, 0, 0], [0, 1, 0], [-1, 2, 1.0], [0, 0, 3.0]])
    many = planner.plan_many((0, 0, 0), goals)
    assert [m.duration for m in many] == [planner.plan((0, 0, 0), g).duration for g in goals]
    with pytest.raises(ShapeError, match="row 1"):
        planner.plan_many(np.zeros((2, 3)), [[1, 0, 0], [np.nan, 0, 0]])
    with pytest.raises(ShapeError, match="goals: 2 rows, where another argument has 3"):
        planner.plan_many(np.zeros((3, 3)), np.zeros((2, 3)))


def test_bad_input_is_a_typed_error() -> None:
    planner = omnidrive.Planner()
    with pytest.raises(ShapeError):
        planner.plan((0, 0), (1, 0, 0))
    with pytest.raises(ShapeError, match="NaN"):
        planner.plan((0, 0, 0), (math.inf, 0, 0))
    with pytest.raises(PlanningError, match="1e6"):
        planner.plan((0, 0, 0), (1e7, 0, 0))
    with pytest.raises(PlanningError, match="omega"):
        planner.plan((0, 0, 0), (1, 0, 0), goal_twist=(0, 0, 1.0))
    with pytest.raises(PlanningError, match="margin"):
        omnidrive.Planner(margin=0.95)
    with pytest.raises(ShapeError, match="frame"):
        planner.plan((0, 0, 0), (1, 0, 0)).sample(0.1, frame="field")
    assert issubclass(PlanningError, ValueError)


@pytest.mark.parametrize("scenario", PRESETS)
def test_the_single_limit_baseline_is_wpilibs_trapezoid_profile(scenario: str | None) -> None:
    """``Planner.single_limit`` along the line is WPILib's own ``TrapezoidProfile``
    (robotpy-wpimath, an independent implementation) with the weakest direction's
    acceleration and speed, and its heading another with the rotation's limits; the
    weakest direction's acceleration is the least ``capacity`` over 720 directions."""
    wpimath = pytest.importorskip("wpimath.trajectory")
    planner = omnidrive.Planner(scenario)
    accel, speed = planner.weakest
    assert accel <= min(planner.capacity(a) for a in np.linspace(0, 2 * np.pi, 720, endpoint=False)) + 1e-12
    for goal in [(1.0, 0.0, 0.0), (0.0, 3.0, 0.0), (-2.0, 2.0, 1.5), (6.0, -1.0, -2.5)]:
        t = planner.single_limit((0, 0, 0), goal)
        assert t.template == "single_limit"
        d = math.hypot(goal[0], goal[1])
        line = wpimath.TrapezoidProfile(wpimath.TrapezoidProfile.Constraints(speed, accel))
        times = np.linspace(0, t.duration, 50)
        got = t.sample(times)
        for k, time in enumerate(times):
            want = line.calculate(float(time), wpimath.TrapezoidProfile.State(0, 0), wpimath.TrapezoidProfile.State(d, 0))
            along = (got["x"][k] * goal[0] + got["y"][k] * goal[1]) / d
            assert along == pytest.approx(want.position, abs=1e-9)
            assert math.hypot(got["vx"][k], got["vy"][k]) == pytest.approx(abs(want.velocity), abs=1e-9)
        assert line.totalTime() <= t.duration + 1e-12
        assert t.sample(t.duration)["heading"] == pytest.approx(goal[2], abs=1e-9)
    again = pickle.loads(pickle.dumps(t))
    assert again.duration == t.duration and again.template == "single_limit"
    with pytest.raises(PlanningError, match="1e6"):
        planner.single_limit((0, 0, 0), (1e7, 0, 0))


def test_waypoint_sequences() -> None:
    """Collinear waypoints passed without stopping take the single plan of the whole line;
    a swerve passed is quicker than stopped; the sequence is continuous, ends at rest on the
    last waypoint, pickles and plots; bad input is a typed error."""
    planner = omnidrive.Planner()
    whole = planner.plan((0, 0, 0), (2, 0, 0)).duration
    line = planner.plan_waypoints((0, 0, 0), [[0.5, 0, 0], [1, 0, 0], [1.5, 0, 0], [2, 0, 0]])
    assert line.template == "sequence" and line.duration == pytest.approx(whole, rel=1e-2) and line.duration >= whole - 1e-9
    assert line.pass_speeds[:3].min() > 0 and line.pass_speeds[-1] == 0
    stopped = planner.plan_waypoints((0, 0, 0), [[0.5, 0, 0], [1, 0, 0], [1.5, 0, 0], [2, 0, 0]], stops=[True] * 4)
    assert stopped.duration > 1.5 * whole and list(stopped.pass_speeds) == [0.0] * 4
    swerve = planner.plan_waypoints((0, 0, 0), [[1, 0, 0], [2, 0.3, 0], [3, 0.3, 0]])
    alone = planner.plan_waypoints((0, 0, 0), [[1, 0, 0], [2, 0.3, 0], [3, 0.3, 0]], stops=[True, True, True])
    assert swerve.duration < 0.7 * alone.duration
    r = swerve.sample(np.linspace(0, swerve.duration, 2001))
    dx = np.hypot(np.diff(r["x"]), np.diff(r["y"]))
    assert dx.max() < 5e-3  # no jump: at most 3.8 m/s x 1.3 ms
    end = swerve.sample(swerve.duration + 1)
    assert (end["x"], end["y"]) == pytest.approx((3, 0.3), abs=1e-9) and math.hypot(end["vx"], end["vy"]) < 1e-9
    again = pickle.loads(pickle.dumps(swerve))
    assert again == swerve and again.template == "sequence"
    with pytest.raises(ShapeError, match="waypoints"):
        planner.plan_waypoints((0, 0, 0), np.zeros((0, 3)))
    with pytest.raises(ShapeError, match="stops: expected 1 bools .True: stop at that waypoint"):
        planner.plan_waypoints((0, 0, 0), [[1, 0, 0]], stops=[1, 0])
    assert planner.plan_waypoints((0, 0, 0), [[1, 0, 0], [2, 0, 0]], stops=np.array([True, False])).pass_speeds[0] == 0


def test_headings_in_degrees() -> None:
    """As every angle argument: a ``_deg`` keyword, and a whole number beyond a turn warns."""
    planner = omnidrive.Planner()
    rad = planner.plan((0, 0, 0.5), (1, 0, math.pi / 2))
    deg = planner.plan((0, 0), (1, 0), start_heading_deg=math.degrees(0.5), goal_heading_deg=90)
    assert deg.duration == pytest.approx(rad.duration, rel=1e-12)
    with pytest.warns(omnidrive.UnitWarning):
        planner.plan((0, 0, 0), (1, 0, 90))
    assert planner.capacity(direction_deg=90) == pytest.approx(planner.capacity(math.pi / 2), rel=1e-12)
    with pytest.raises(ShapeError, match="direction"):
        planner.capacity()


def test_pickles_and_the_plan_function() -> None:
    planner = omnidrive.Planner("six_wheels", margin=0.2)
    t = planner.plan((0, 0, 0), (1, 2, 1.0), start_twist=(0.5, 0.1, 0.0))
    again = pickle.loads(pickle.dumps(t))
    assert again == t and again.duration == t.duration and again.template == t.template
    assert t != planner.plan((0, 0, 0), (1, 2, 1.0)) and t != "a plan"
    assert pickle.loads(pickle.dumps(planner)) == planner and planner != omnidrive.Planner("six_wheels")
    assert pickle.loads(pickle.dumps(planner)).force_limits.tolist() == planner.force_limits.tolist()
    assert omnidrive.plan(planner, (0, 0, 0), (1, 2, 1.0), start_twist=(0.5, 0.1, 0.0)).duration == t.duration
    assert omnidrive.plan("six_wheels", (0, 0, 0), (1, 0, 0), margin=0.2).duration == planner.plan((0, 0, 0), (1, 0, 0)).duration
    assert "Trajectory(duration=" in repr(t) and "Planner(n=6" in repr(planner)


def test_plot_trajectory() -> None:
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    import omnidrive.plot

    fig = Figure()
    ax = fig.add_subplot()
    t = omnidrive.plan(None, (0, 0, 0), (1, 1, math.pi / 2))
    assert omnidrive.plot.trajectory(t, ax=ax) is fig
    assert len(ax.collections) >= 2  # the path and the heading arrows
    with pytest.raises(ShapeError):
        omnidrive.plot.trajectory("not a plan", ax=ax)  # type: ignore[arg-type]
