//! Issue 21's comparison through the real plant: on the default, kiwi, mecanum and six-wheel
//! robots (the shipped scenarios' robots, without their faults, patches and commands), moves
//! of 1 m and 3 m in 8 directions, with and without a quarter turn, one waypoint with a 1 cm
//! tolerance, driven by
//! (a) the proportional follower (`speed = 1`),
//! (b) one acceleration and one speed for every direction, the weakest direction's, tracked
//!     by the same follower as (d) (`follower = "single_limit"`: a WPILib `TrapezoidProfile`
//!     along the line and one for the heading; for rest-to-rest moves TIGERs' isotropic
//!     bang-bang, x and y synchronised by one angle with one acceleration and speed, is the
//!     same trapezoid along the line, so (c) is (b) here),
//! (d) omni-core's planner (`follower = "planned"`),
//! (e) the bound: the planner's time with no margins (for moves without a turn the least
//!     time the model allows, which `crates/omni-py/tests/test_plan.py` checks against a
//!     direct minimum-time LP; with the turn the planner's own, no oracle).
//! Measured on the true pose: the time until it is within 1 cm and 1 degree of the goal and
//! stays there, the overshoot past the goal along the line (m), the peak slip speed of any
//! wheel (m/s) and the ground-truth slip events. docs/MOTION.md holds the table this prints.

#![allow(clippy::float_cmp)] // turns are exactly 0 or 90 degrees, set here

mod common;

use omni_core::planner::State;
use omni_sim::scenario::{FollowerKind, WaypointSpec};
use omni_sim::{Scenario, run, with_wheel_count};

/// What one run gave.
#[derive(Clone, Copy, Debug)]
struct Outcome {
    /// s; infinite when the robot never settled before the run's end less 0.5 s.
    settle: f64,
    overshoot: f64,
    peak_slip: f64,
    slip_events: usize,
    /// Healthy motors the motor monitor dropped (false alarms: no motor fails here).
    dropped: usize,
}

/// The four robots: scenario file name (None: the demo's default robot) and label.
const ROBOTS: [(Option<&str>, &str); 4] = [
    (None, "default"),
    (Some("kiwi_faults.toml"), "kiwi"),
    (Some("mecanum.toml"), "mecanum"),
    (Some("six_wheels.toml"), "six wheels"),
];

fn robot(file: Option<&str>) -> Scenario {
    let mut s = match file {
        None => Scenario::demo(),
        Some(name) => common::shipped_scenarios().into_iter().find(|(n, _)| n == name).unwrap().1,
    };
    s.faults.clear();
    s.floor.patches.clear();
    s.command.segments.clear();
    s.command.self_test = false;
    s.command.speed = 1.0;
    s.command.tolerance = 0.01;
    s
}

fn drive(base: &Scenario, follower: FollowerKind, goal: (f64, f64, f64), duration: f64) -> Outcome {
    let mut s = base.clone();
    s.sim.duration = duration;
    s.command.follower = follower;
    s.command.waypoints = vec![WaypointSpec { x: goal.0, y: goal.1, heading_deg: goal.2 }];
    let r = run(&s, &mut |_| {}).unwrap();
    let col = |n: &str| r.log.column(n).unwrap();
    let (t, x, y, h) = (col("t"), col("x"), col("y"), col("heading"));
    let d = goal.0.hypot(goal.1);
    let u = (goal.0 / d, goal.1 / d);
    let mut settle = 0.0;
    let mut overshoot: f64 = 0.0;
    for k in 0..t.len() {
        let off = (x[k] - goal.0).hypot(y[k] - goal.1);
        let turn = omni_core::odometry::wrap_angle(h[k] - goal.2.to_radians()).abs().to_degrees();
        if off > 0.01 || turn > 1.0 {
            settle = t[k];
        }
        overshoot = overshoot.max((x[k] - goal.0) * u.0 + (y[k] - goal.1) * u.1);
    }
    let n = r.summary.wheels;
    let peak_slip =
        (0..n).map(|k| col(&format!("slip_{k}")).iter().fold(0.0f64, |m, v| m.max(v.abs()))).fold(0.0, f64::max);
    let settle = if settle > duration - 0.5 { f64::INFINITY } else { settle };
    let dropped = (0..n).filter(|k| col(&format!("healthy_{k}")).iter().any(|h| *h < 0.5)).count();
    Outcome { settle, overshoot, peak_slip, slip_events: r.summary.slip_events, dropped }
}

/// The bound (e) for a move: the planner's time with no margins.
fn bound(s: &Scenario, goal: (f64, f64, f64)) -> f64 {
    let n = omni_sim::model::wheel_count(&s.robot.layout);
    let t: Result<f64, omni_sim::SimError> = with_wheel_count!(n, N => {
        let model = omni_sim::model::build::<N>(s).unwrap();
        let planner = omni_sim::world::planner_with_margins(s, &model, 0.0, 0.0).unwrap();
        let start = State::at_rest(omni_core::Pose::default());
        let end = State::at_rest(omni_core::Pose { x: goal.0, y: goal.1, heading: goal.2.to_radians() });
        Ok(planner.plan(&start, &end).unwrap().duration())
    });
    t.unwrap()
}

/// One row: the move and what each follower and the bound gave.
struct Row {
    robot: &'static str,
    deg: u32,
    d: f64,
    turn: f64,
    proportional: Outcome,
    single: Outcome,
    planned: Outcome,
    bound: f64,
}

fn rows_of(file: Option<&str>, label: &'static str) -> Vec<Row> {
    let base = robot(file);
    let mut rows = Vec::new();
    for deg in (0..360).step_by(45) {
        for d in [1.0, 3.0] {
            for turn in [0.0, 90.0] {
                let (s, c) = f64::to_radians(deg as f64).sin_cos();
                let goal = (d * c, d * s, turn);
                let duration = 3.0 + 1.5 * d;
                rows.push(Row {
                    robot: label,
                    deg,
                    d,
                    turn,
                    proportional: drive(&base, FollowerKind::Proportional, goal, duration),
                    single: drive(&base, FollowerKind::SingleLimit, goal, duration),
                    planned: drive(&base, FollowerKind::Planned, goal, duration),
                    bound: bound(&base, goal),
                });
            }
        }
    }
    rows
}

fn cell(o: &Outcome) -> String {
    let t = if o.settle.is_finite() { format!("{:.3}", o.settle) } else { "never".into() };
    let dropped = if o.dropped > 0 { format!(", {} motors dropped", o.dropped) } else { String::new() };
    format!("{t} s, {:.3} m, {:.2} m/s, {}{dropped}", o.overshoot, o.peak_slip, o.slip_events)
}

#[test]
fn the_planner_against_one_limit_for_every_direction() {
    let rows: Vec<Row> = std::thread::scope(|scope| {
        let handles: Vec<_> = ROBOTS.iter().map(|(file, label)| scope.spawn(move || rows_of(*file, label))).collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    println!("| robot | move | (a) proportional | (b) single limit | (d) planned | (e) bound |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for r in &rows {
        println!(
            "| {} | {} m at {} deg{} | {} | {} | {} | {:.3} s |",
            r.robot,
            r.d,
            r.deg,
            if r.turn != 0.0 { ", quarter turn" } else { "" },
            cell(&r.proportional),
            cell(&r.single),
            cell(&r.planned),
            r.bound
        );
    }
    // Per robot and kind of move: (d) against (e) and (b), mean and worst over the moves
    // both settled; slip events; moves that never settled and healthy motors dropped.
    println!(
        "\n| robot | moves | (d) / (e), mean / worst | (d) / (b), mean / worst | slip events (a) / (b) / (d) | never settled (a) / (b) / (d) | motors dropped (a) / (b) / (d) |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for (_, label) in ROBOTS {
        for turn in [0.0, 90.0] {
            let set: Vec<&Row> = rows.iter().filter(|r| r.robot == label && r.turn == turn).collect();
            let ratio = |f: &dyn Fn(&Row) -> (f64, f64)| {
                let v: Vec<f64> = set
                    .iter()
                    .map(|r| f(r))
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .map(|(a, b)| a / b)
                    .collect();
                (v.iter().sum::<f64>() / v.len().max(1) as f64, v.iter().copied().fold(0.0, f64::max))
            };
            let (de, de_max) = ratio(&|r| (r.planned.settle, r.bound));
            let (db, db_max) = ratio(&|r| (r.planned.settle, r.single.settle));
            let sum = |f: &dyn Fn(&Outcome) -> usize| {
                let total = |g: &dyn Fn(&Row) -> &Outcome| set.iter().map(|r| f(g(r))).sum::<usize>();
                format!("{} / {} / {}", total(&|r| &r.proportional), total(&|r| &r.single), total(&|r| &r.planned))
            };
            println!(
                "| {label} | {} {} | {de:.3} / {de_max:.3} | {db:.3} / {db_max:.3} | {} | {} | {} |",
                set.len(),
                if turn != 0.0 { "with a quarter turn" } else { "without a turn" },
                sum(&|o| o.slip_events),
                sum(&|o| usize::from(!o.settle.is_finite())),
                sum(&|o| o.dropped),
            );
        }
    }
    // Asserted (the measured outcome, so that a fix or a regression shows):
    let default: Vec<&Row> = rows.iter().filter(|r| r.robot == "default").collect();
    for r in default.iter().filter(|r| r.turn == 0.0) {
        // Without a turn the default robot settles within 10 % of the bound...
        assert!(
            r.planned.settle < 1.1 * r.bound,
            "default {} m at {} deg: {} s, bound {} s",
            r.d,
            r.deg,
            r.planned.settle,
            r.bound
        );
        // ... and along its strongest directions (forward, backward) at least 19 % sooner than
        // with one limit for every direction (measured 19.5 to 22.2 %).
        if r.deg % 180 == 0 {
            assert!(
                r.planned.settle < 0.81 * r.single.settle,
                "default {} m at {} deg: {} s against {} s",
                r.d,
                r.deg,
                r.planned.settle,
                r.single.settle
            );
        }
    }
    // Without a turn the planned follower is never slower than the single-limit one, but for
    // the six-wheel robot's 3 m forward and backward (it overshoots by 16 to 18 cm).
    let slower: Vec<String> = rows
        .iter()
        .filter(|r| r.turn == 0.0 && r.planned.settle > r.single.settle + 0.02)
        .map(|r| format!("{} {} m at {} deg", r.robot, r.d, r.deg))
        .collect();
    assert_eq!(slower, ["six wheels 3 m at 0 deg", "six wheels 3 m at 180 deg"]);
    // Every planned move settles but two, where the motor monitor dropped healthy motors
    // (issue 22's false alarms); the single-limit follower fails to settle more often.
    let unsettled = |f: &dyn Fn(&Row) -> &Outcome| rows.iter().filter(|r| !f(r).settle.is_finite()).count();
    for r in rows.iter().filter(|r| !r.planned.settle.is_finite()) {
        assert!(r.planned.dropped > 0, "{} {} m at {} deg, turn {}: never settled", r.robot, r.d, r.deg, r.turn);
    }
    assert_eq!(unsettled(&|r| &r.planned), 2);
    assert!(unsettled(&|r| &r.single) > unsettled(&|r| &r.planned));
}
