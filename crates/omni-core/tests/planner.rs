//! The motion planner against independent oracles: a simplex solver (microlp) for the
//! largest acceleration the wheels' force limits allow, closed-form bang-bang times for moves
//! without a turn, and, for every plan, an LP feasibility check of the wheel forces each
//! instant needs and the wheel speeds through the layout's `D` (not the envelope's facets).
#![allow(clippy::needless_range_loop, clippy::float_cmp)]

use microlp::{ComparisonOp, OptimizationDirection, Problem};
use nalgebra::{SVector, Vector4};
use omni_core::envelope::MotionEnvelope;
use omni_core::planner::{Planner, State, Template};
use omni_core::presets::{ec45_flat, small_size_robot};
use omni_core::{Acceleration, Pose, Robot, Twist};

/// The default robot's traction limit per wheel at rest, N (`mu m g / 4`, as the preset
/// controller uses).
const TRACTION: f64 = 4.905;
const MAX_WHEEL_SPEED: f64 = 4.0;

fn planner(margin: f64, speed_margin: f64) -> (Robot<f64, 4>, Planner<f64, 4>) {
    let robot = small_size_robot::<f64>().unwrap();
    let limits = Vector4::from_element(TRACTION);
    let envelope =
        MotionEnvelope::new(&robot, &[ec45_flat(); 4], &limits, MAX_WHEEL_SPEED, margin, speed_margin).unwrap();
    (robot, Planner::new(envelope))
}

/// The largest force the LP needs (`min t` with `|f_k| <= t`, `C f = a`): the wheels' peak
/// force for the acceleration `a` in the terms of `C`.
fn least_peak(robot: &Robot<f64, 4>, a: &Acceleration<f64>) -> f64 {
    let c = robot.force_coupling();
    let mut p = Problem::new(OptimizationDirection::Minimize);
    let t = p.add_var(1.0, (0.0, f64::INFINITY));
    let f: Vec<_> = (0..4).map(|_| p.add_var(0.0, (f64::NEG_INFINITY, f64::INFINITY))).collect();
    for k in 0..4 {
        p.add_constraint([(f[k], 1.0), (t, -1.0)], ComparisonOp::Le, 0.0);
        p.add_constraint([(f[k], -1.0), (t, -1.0)], ComparisonOp::Le, 0.0);
    }
    let v = a.to_vector();
    for r in 0..3 {
        let row: Vec<_> = (0..4).map(|k| (f[k], c[(r, k)])).collect();
        p.add_constraint(&row, ComparisonOp::Eq, v[r]);
    }
    p.solve().unwrap().objective()
}

/// The time of the bang-bang (trapezoid) from rest to rest over `d` with acceleration `a`
/// and top speed `v`.
fn trapezoid(d: f64, a: f64, v: f64) -> f64 {
    if d * a <= v * v { 2.0 * (d / a).sqrt() } else { d / v + v / a }
}

/// The wheel speeds of a body twist, from the layout's velocity coupling.
fn wheel_speeds(robot: &Robot<f64, 4>, t: &Twist<f64>) -> SVector<f64, 4> {
    robot.layout().velocity_coupling() * t.to_vector()
}

/// Every straight move (no turn) from rest to rest takes exactly the bang-bang time with the
/// LP's largest acceleration along the line and the top speed the wheel-speed limit allows:
/// the planner's facets and its time search agree with the simplex solver to 1e-6.
#[test]
fn straight_moves_take_the_lp_oracles_bang_bang_time() {
    let (robot, planner) = planner(0.0, 0.0);
    let mut worst: f64 = 0.0;
    for heading_deg in [0.0f64, 20.0, 135.0] {
        for deg in (0..360).step_by(15) {
            for d in [0.05, 0.2, 1.0, 3.0, 6.0] {
                let (s, c) = (deg as f64).to_radians().sin_cos();
                let psi = heading_deg.to_radians();
                let start = State::at_rest(Pose { x: 0.3, y: -0.2, heading: psi });
                let goal = State::at_rest(Pose { x: 0.3 + d * c, y: -0.2 + d * s, heading: psi });
                let (trajectory, template) = planner.plan_with(&start, &goal).unwrap();
                assert_eq!(template, Template::Straight);
                // The line in the body frame.
                let (sp, cp) = psi.sin_cos();
                let e = Acceleration::new(cp * c + sp * s, -sp * c + cp * s, 0.0);
                let cap = TRACTION / least_peak(&robot, &robot.acceleration_for(&e, &Twist::zero()));
                let peak = wheel_speeds(&robot, &Twist::new(e.ax, e.ay, 0.0)).abs().max();
                let oracle = trapezoid(d, cap, MAX_WHEEL_SPEED / peak);
                let error = (trajectory.duration() / oracle - 1.0).abs();
                worst = worst.max(error);
                assert!(
                    error < 1e-6,
                    "{deg} deg, {d} m at heading {heading_deg}: {} s, oracle {oracle} s",
                    trajectory.duration()
                );
            }
        }
    }
    println!("worst relative difference from the LP oracle: {worst:.1e}");
}

/// Straight moves whose start and goal move along the line (towards the goal and away from
/// it, stopping or passing through) are planned in closed form; the general search (which
/// an across speed of 1e-7 m/s sends them to) takes the same time to 1e-5, and both land on
/// the goal at its speed.
#[test]
fn moving_straight_moves_match_the_general_search() {
    let (_, planner) = planner(0.1, 0.05);
    let mut worst: f64 = 0.0;
    for deg in (0..360).step_by(30) {
        let (s, c) = (deg as f64).to_radians().sin_cos();
        for d in [0.05, 1.0, 3.0] {
            for v0 in [-1.5, -0.3, 0.0, 0.4, 1.2] {
                for v1 in [0.0, 0.5] {
                    let start = State { vx: v0 * c, vy: v0 * s, ..State::at_rest(Pose::default()) };
                    let goal =
                        State { vx: v1 * c, vy: v1 * s, ..State::at_rest(Pose { x: d * c, y: d * s, heading: 0.0 }) };
                    let nudged = State { vx: start.vx - 1e-7 * s, vy: start.vy + 1e-7 * c, ..start };
                    let (Ok((closed, template)), Ok((general, _))) =
                        (planner.plan_with(&start, &goal), planner.plan_with(&nudged, &goal))
                    else {
                        panic!("{deg} deg, {d} m, {v0} -> {v1} m/s: no plan");
                    };
                    assert_eq!(template, Template::Straight);
                    let error = (closed.duration() / general.duration() - 1.0).abs();
                    worst = worst.max(error);
                    assert!(
                        error < 1e-5,
                        "{deg} deg {d} m {v0}->{v1}: {} vs {}",
                        closed.duration(),
                        general.duration()
                    );
                    let end = closed.sample(closed.duration()).state;
                    let miss = ((end.pose.x - goal.pose.x).powi(2) + (end.pose.y - goal.pose.y).powi(2)).sqrt();
                    let speed = ((end.vx - goal.vx).powi(2) + (end.vy - goal.vy).powi(2)).sqrt();
                    assert!(miss < 1e-9 && speed < 1e-9, "{deg} deg {d} m {v0}->{v1}: lands {miss} m, {speed} m/s off");
                }
            }
        }
    }
    println!("worst relative difference from the general search: {worst:.1e}");
}

/// The default robot's times (the numbers docs/MOTION.md reports), with the 0.1 margin and
/// without: 1 m forward, sideways and diagonally, and 1 m forward turning a quarter turn; and
/// what one acceleration for every direction would cost: the weakest direction (the LP over
/// 72 directions, 5 degrees apart) gives 2.925 m/s^2 (the diagonal 2.974), against 5.161 forward.
#[test]
fn the_default_robots_times() {
    let (robot, _) = planner(0.0, 0.0);
    let capacity = |deg: f64| {
        let (s, c) = deg.to_radians().sin_cos();
        TRACTION / least_peak(&robot, &robot.acceleration_for(&Acceleration::new(c, s, 0.0), &Twist::zero()))
    };
    let weakest = (0..72).map(|k| capacity(k as f64 * 5.0)).fold(f64::INFINITY, f64::min);
    assert!((weakest - 2.925).abs() < 1e-3 && (capacity(45.0) - 2.974).abs() < 1e-3, "weakest {weakest}");
    assert!((capacity(0.0) - 5.161).abs() < 1e-3);
    assert!((2.0 * (1.0 / weakest).sqrt() - 1.169).abs() < 1e-3);
    let cases = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 1.0, 0.0), (1.0, 0.0, 90.0)];
    let expected = [[0.8803, 1.0616, 1.3791, 1.1365], [0.9279, 1.1190, 1.4537, 1.1980]];
    for (margin, want) in [0.0, 0.1].iter().zip(expected) {
        let (_, planner) = planner(*margin, *margin * 0.5);
        for ((x, y, h), want) in cases.iter().zip(want) {
            let start = State::at_rest(Pose::default());
            let goal = State::at_rest(Pose { x: *x, y: *y, heading: f64::to_radians(*h) });
            let t = planner.plan(&start, &goal).unwrap().duration();
            println!("margin {margin}: ({x}, {y}, {h} deg) {t:.4} s");
            assert!((t - want).abs() < 5e-4, "margin {margin}: ({x}, {y}, {h}): {t} s, expected {want} s");
        }
    }
}

/// 150 random moves, with turns, moving and turning starts (up to 2.5 m/s each way and
/// 8 rad/s) and tiny re-plans at the goal: the trajectory starts at the start, ends at
/// the goal at rest, is continuous, and at every instant the wheel forces it needs (the LP's
/// least peak for the body-frame acceleration with the wheels' inertia) stay within the
/// force limits less the margin, and the wheel speeds within the speed limit less its margin.
#[test]
fn every_plan_lands_on_its_goal_inside_the_model() {
    use rand::{RngExt, SeedableRng};
    let (margin, speed_margin) = (0.1, 0.05);
    let (robot, planner) = planner(margin, speed_margin);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(21);
    let (mut worst_force, mut worst_speed, mut worst_landing): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut templates = std::collections::BTreeMap::new();
    let mut infeasible = 0;
    for case in 0..150 {
        let mut r = |a: f64, b: f64| rng.random_range(a..b);
        // A third start moving (up to 2.5 m/s each way, turning up to 8 rad/s), a tenth
        // with a turn of at most 1e-4 rad over at most 1 mm (a re-plan at the goal).
        let moving = case % 3 == 0;
        let start = State {
            pose: Pose { x: r(-1.0, 1.0), y: r(-1.0, 1.0), heading: r(-3.0, 3.0) },
            vx: if moving { r(-2.5, 2.5) } else { 0.0 },
            vy: if moving { r(-2.5, 2.5) } else { 0.0 },
            omega: if moving { r(-8.0, 8.0) } else { 0.0 },
        };
        let goal = if case % 10 == 1 {
            let p = start.pose;
            State::at_rest(Pose { x: p.x + r(-1e-3, 1e-3), y: p.y, heading: p.heading + r(-1e-4, 1e-4) })
        } else {
            State::at_rest(Pose {
                x: r(-3.0, 3.0),
                y: r(-3.0, 3.0),
                heading: if case % 2 == 0 { r(-3.1, 3.1) } else { start.pose.heading },
            })
        };
        let Ok((trajectory, template)) = planner.plan_with(&start, &goal) else {
            // Not yet planned: starts that turn fast while moving fast, whose wheels'
            // inertia alone takes most of the envelope (the speed cap for the turning share
            // falls below the start speed).
            let spin = start.omega.abs() * start.vx.hypot(start.vy);
            assert!(spin > 11.0, "case {case}: no plan from {start:?} to {goal:?}");
            infeasible += 1;
            continue;
        };
        *templates.entry(format!("{template:?}")).or_insert(0) += 1;
        let t_end = trajectory.duration();
        let first = trajectory.sample(0.0).state;
        let last = trajectory.sample(t_end).state;
        let landing = [
            first.pose.x - start.pose.x,
            first.pose.y - start.pose.y,
            first.pose.heading - start.pose.heading,
            first.vx - start.vx,
            first.vy - start.vy,
            first.omega - start.omega,
            last.pose.x - goal.pose.x,
            last.pose.y - goal.pose.y,
            omni_core::odometry::wrap_angle(last.pose.heading - goal.pose.heading),
            last.vx,
            last.vy,
            last.omega,
        ]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
        worst_landing = worst_landing.max(landing);
        assert!(landing < 1e-6, "case {case}: lands {landing} away ({start:?} -> {goal:?})");
        let steps = 250;
        let mut previous = first;
        for k in 1..=steps {
            let t = t_end * k as f64 / steps as f64;
            let reference = trajectory.sample(t);
            let s = reference.state;
            // Continuity: the position moves by the mean velocity times the step, up to the
            // change of acceleration within it (|a| < 20 m/s^2 here), and the velocity by at
            // most 20 m/s^2 times the step.
            let dt = t_end / steps as f64;
            let jump = ((s.pose.x - previous.pose.x) - 0.5 * (s.vx + previous.vx) * dt).abs()
                + ((s.pose.y - previous.pose.y) - 0.5 * (s.vy + previous.vy) * dt).abs();
            let kick = (s.vx - previous.vx).abs() + (s.vy - previous.vy).abs() + (s.omega - previous.omega).abs() * 0.1;
            assert!(jump < 20.0 * dt * dt && kick < 20.0 * dt, "case {case}: jump {jump} m, {kick} m/s at {t}");
            previous = s;
            let (twist, rate) = reference.body();
            let needed = robot.acceleration_for(&rate, &twist);
            let force = least_peak(&robot, &needed) / (TRACTION * (1.0 - margin));
            let speed = wheel_speeds(&robot, &twist).abs().max() / (MAX_WHEEL_SPEED * (1.0 - speed_margin));
            worst_force = worst_force.max(force);
            worst_speed = worst_speed.max(speed);
            assert!(
                force <= 1.0 + 1e-6,
                "case {case} ({template:?}) at {t:.3}/{t_end:.3} s: force {force} of the limit"
            );
            assert!(
                speed <= 1.0 + 1e-6,
                "case {case} ({template:?}) at {t:.3}/{t_end:.3} s: wheel speed {speed} of the limit"
            );
        }
    }
    assert_eq!(infeasible, 11, "moving, turning starts without a plan");
    println!(
        "templates {templates:?}; {infeasible} of 150 without a plan; worst force {worst_force:.4}, wheel speed {worst_speed:.4} of the limits; landing {worst_landing:.1e}"
    );
}

/// Edge cases: no move at all, a heading step of 9e-5 rad in place, a goal 1e-7 m away
/// behind the robot, a turn rate of 9e-4 rad/s at the goal, fast spins (5 to 40 rad/s) to
/// stop, and numbers beyond 1e6 refused; every plan stays inside the model and lands.
#[test]
fn edge_cases_are_planned_or_refused() {
    use omni_core::planner::PlanError;
    let (robot, planner) = planner(0.1, 0.05);
    let at = |x: f64, heading: f64| State::at_rest(Pose { x, y: 0.0, heading });
    let spinning = |omega: f64| State { omega, ..at(0.0, 0.0) };
    let mut cases = vec![(at(0.0, 0.0), at(0.0, 0.0)), (at(0.0, 0.0), at(0.0, 9e-5)), (at(0.0, 0.0), at(-1e-7, 0.0))];
    cases.push((spinning(9e-4), at(0.0, 0.0)));
    for omega in [5.0, 10.0, 20.0, 40.0] {
        cases.push((spinning(omega), at(0.0, 0.0)));
        cases.push((spinning(omega), at(1.0, 0.0)));
    }
    for (k, (start, goal)) in cases.iter().enumerate() {
        let trajectory = planner.plan(start, goal).unwrap_or_else(|e| panic!("case {k}: {e}"));
        let end = trajectory.sample(trajectory.duration()).state;
        let off = (end.pose.x - goal.pose.x).abs() + (end.pose.y - goal.pose.y).abs();
        let turn = omni_core::odometry::wrap_angle(end.pose.heading - goal.pose.heading).abs();
        assert!(off < 1e-9 && turn < 1e-9 && end.omega.abs() < 1e-9, "case {k}: ends {off} m, {turn} rad off");
        for i in 0..=400 {
            let reference = trajectory.sample(trajectory.duration() * f64::from(i) / 400.0);
            let (twist, rate) = reference.body();
            let force = least_peak(&robot, &robot.acceleration_for(&rate, &twist)) / (TRACTION * 0.9);
            assert!(force <= 1.0 + 1e-6, "case {k}: force {force} of the limit");
        }
    }
    let far = State { vx: 1e300, ..at(0.0, 0.0) };
    assert_eq!(planner.plan(&far, &at(1.0, 0.0)), Err(PlanError::OutOfRange));
    assert_eq!(planner.plan(&at(0.0, f64::NAN), &at(1.0, 0.0)), Err(PlanError::NonFinite));
}

/// The single-limit baseline: its acceleration and speed are the weakest direction's (the
/// least over 3,600 directions of the LP-checked capacity and of `s_max / max |D e|`, which
/// it may only undercut by the sampling), its translation is the trapezoid with those limits
/// (closed form here), its heading a trapezoid of its own; it refuses moving starts.
#[test]
fn the_single_limit_baseline_uses_the_weakest_direction() {
    let (robot, planner) = planner(0.1, 0.05);
    let (accel, speed) = planner.weakest();
    let (mut least_accel, mut least_speed) = (f64::INFINITY, f64::INFINITY);
    for k in 0..3600 {
        let (s, c) = (k as f64 * std::f64::consts::TAU / 3600.0).sin_cos();
        let e = nalgebra::Vector2::new(c, s);
        least_accel = least_accel.min(planner.capacity(&e));
        let peak = wheel_speeds(&robot, &Twist::new(c, s, 0.0)).abs().max();
        least_speed = least_speed.min(MAX_WHEEL_SPEED * 0.95 / peak);
    }
    assert!(accel <= least_accel + 1e-12 && accel > least_accel * (1.0 - 1e-5), "{accel} vs {least_accel}");
    assert!(speed <= least_speed + 1e-12 && speed > least_speed * (1.0 - 1e-5), "{speed} vs {least_speed}");
    for (x, y, turn) in [(1.0, 0.0, 0.0), (0.0, 3.0, 0.0), (-2.0, 2.0, 1.5), (0.0, 0.0, -2.0), (6.0, 1.0, 3.0)] {
        let start = State::at_rest(Pose { x: 0.5, y: 0.5, heading: 0.2 });
        let goal = State::at_rest(Pose { x: 0.5 + x, y: 0.5 + y, heading: 0.2 + turn });
        let t = planner.single_limit(&start, &goal).unwrap();
        let d: f64 = f64::hypot(x, y);
        let rotation = (2.0 * (turn.abs() / planner.rotation_capacity()).sqrt()).min(f64::INFINITY);
        let oracle = trapezoid(d, accel, speed);
        assert!(
            (t.translation().duration() - oracle).abs() < 1e-12,
            "{x}, {y}: {} vs {oracle}",
            t.translation().duration()
        );
        assert!(t.duration() >= oracle - 1e-12 && t.heading().duration() <= rotation + 1e-12);
        let end = t.sample(t.duration());
        assert!((end.state.pose.x - goal.pose.x).abs() < 1e-9 && (end.state.pose.y - goal.pose.y).abs() < 1e-9);
        assert!((end.state.pose.heading - goal.pose.heading).abs() < 1e-9);
        // Never faster than the planner along the line.
        assert!(
            t.translation().duration()
                >= planner.plan(&start, &State::at_rest(Pose { heading: 0.2, ..goal.pose })).unwrap().duration() - 1e-9
        );
    }
    let moving = State { vx: 0.1, ..State::at_rest(Pose::default()) };
    assert_eq!(
        planner.single_limit(&moving, &State::at_rest(Pose::default())),
        Err(omni_core::planner::PlanError::Moving)
    );
}

/// 4,000 random moves along the line (start -4 to 4 m/s, goal -1 to 3 m/s, 0 to 10 m, 24
/// directions): where the closed form plans, it is never slower than the general search
/// (an across speed of 1e-7 m/s sends the move there) and its trajectory keeps to the model
/// checked independently: the acceleration along the line within the LP's capacity, every
/// wheel within the speed limit through `D` (unless the start was already beyond it, then
/// no faster than the start), landing on the goal at its speed.
#[test]
fn random_straight_moves_keep_to_the_model() {
    let (robot, planner) = planner(0.1, 0.05);
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let mut uniform = |lo: f64, hi: f64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        lo + (hi - lo) * (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut closed_count, mut worst_gain) = (0, 0.0f64);
    for k in 0..4000 {
        let deg = (k % 24) as f64 * 15.0;
        let (s, c) = deg.to_radians().sin_cos();
        let (v0, v1, d) = (uniform(-4.0, 4.0), uniform(-1.0, 3.0), uniform(0.0, 10.0));
        let start = State { vx: v0 * c, vy: v0 * s, ..State::at_rest(Pose::default()) };
        let goal = State { vx: v1 * c, vy: v1 * s, ..State::at_rest(Pose { x: d * c, y: d * s, heading: 0.0 }) };
        let nudged = State { vx: start.vx - 1e-7 * s, vy: start.vy + 1e-7 * c, ..start };
        let (Ok(closed), general) = (planner.plan(&start, &goal), planner.plan(&nudged, &goal)) else { continue };
        if let Ok(g) = general {
            assert!(
                closed.duration() <= g.duration() * (1.0 + 1e-5) + 1e-9,
                "#{k}: {} vs {}",
                closed.duration(),
                g.duration()
            );
            worst_gain = worst_gain.max(1.0 - closed.duration() / g.duration());
        }
        closed_count += 1;
        let e = Acceleration::new(c, s, 0.0);
        let cap = TRACTION * 0.9 / least_peak(&robot, &robot.acceleration_for(&e, &Twist::zero()));
        let start_speed = wheel_speeds(&robot, &Twist::new(v0 * c, v0 * s, 0.0)).abs().max();
        let limit = (MAX_WHEEL_SPEED * 0.95).max(start_speed);
        let n = 400;
        for j in 0..=n {
            let r = closed.sample(closed.duration() * j as f64 / n as f64);
            let along = r.ax * c + r.ay * s;
            assert!(along.abs() <= cap * (1.0 + 1e-6) + 1e-9, "#{k} at {j}: {along} m/s^2 against {cap}");
            let speeds = wheel_speeds(&robot, &Twist::new(r.state.vx, r.state.vy, 0.0)).abs().max();
            assert!(
                speeds <= limit * (1.0 + 1e-9) + 1e-9,
                "#{k} ({v0} -> {v1} m/s over {d} m) at {j}: {speeds} m/s against {limit}"
            );
        }
        let end = closed.sample(closed.duration()).state;
        assert!((end.pose.x - goal.pose.x).hypot(end.pose.y - goal.pose.y) < 1e-6, "#{k}: lands off");
        assert!((end.vx - goal.vx).hypot(end.vy - goal.vy) < 1e-6, "#{k}: arrives at the wrong speed");
    }
    println!(
        "{closed_count} of 4000 planned; the closed form up to {:.2} % sooner than the search",
        100.0 * worst_gain
    );
    assert!(closed_count > 3000);
}
