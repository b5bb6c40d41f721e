//! Waypoint sequences (issue 21 item 4) against independent references: three collinear
//! waypoints passed without stopping take the single plan of the whole line (a closed-form
//! trapezoid with no stop to lose), a swerve passed without stopping is quicker than
//! stopping, a square's corners are never worse, and the sequence is continuous.

use omni_core::Pose;
use omni_core::planner::State;
use omni_sim::Scenario;
use omni_sim::sequence::{Waypoint, plan_sequence};

fn planner() -> omni_core::planner::Planner<f64, 4> {
    let s = Scenario::demo();
    let model = omni_sim::model::build::<4>(&s).unwrap();
    omni_sim::world::planner(&s, &model).unwrap()
}

fn at(x: f64, y: f64, stop: bool) -> Waypoint {
    Waypoint { pose: Pose { x, y, heading: 0.0 }, stop }
}

/// Passing waypoints on a straight line costs nothing: 0.5, 1 and 1.5 m on the way to 2 m
/// take the 2 m plan's time (within 1 %), and stopping at them costs four times the stops.
#[test]
fn collinear_waypoints_cost_nothing_to_pass() {
    let p = planner();
    let start = State::at_rest(Pose::default());
    let whole = p.plan(&start, &State::at_rest(Pose { x: 2.0, y: 0.0, heading: 0.0 })).unwrap().duration();
    let line = [at(0.5, 0.0, false), at(1.0, 0.0, false), at(1.5, 0.0, false), at(2.0, 0.0, true)];
    let passed = plan_sequence(&p, &start, &line).unwrap();
    let stops: Vec<Waypoint> = line.iter().map(|w| Waypoint { stop: true, ..*w }).collect();
    let stopped = plan_sequence(&p, &start, &stops).unwrap();
    println!(
        "whole {whole:.4} s, passed {:.4} s (speeds {:?}), stopped {:.4} s",
        passed.duration(),
        passed.speeds,
        stopped.duration()
    );
    assert!(passed.duration() >= whole - 1e-9 && passed.duration() < 1.01 * whole);
    assert!(stopped.duration() > 1.5 * whole);
}

/// A swerve (1 m forward, then 1 m on a 0.3 m side-step, then 1 m forward) passed without
/// stopping: 30 % quicker than stopping at each bend, continuous in position and velocity
/// at the joins, ending at rest on the last waypoint. A square's corners are not worth
/// passing with these legs (a leg that ends moving across its line pays more for it than the
/// next gains: 1 m with 0.3 m/s across at the end takes 1.212 s instead of 1.154 s), so the
/// sequence stops there, no slower than stopping.
#[test]
fn a_swerve_is_passed_and_a_square_is_not() {
    let p = planner();
    let start = State::at_rest(Pose::default());
    let swerve = [at(1.0, 0.0, false), at(2.0, 0.3, false), at(3.0, 0.3, true)];
    let passed = plan_sequence(&p, &start, &swerve).unwrap();
    let stops: Vec<Waypoint> = swerve.iter().map(|w| Waypoint { stop: true, ..*w }).collect();
    let stopped = plan_sequence(&p, &start, &stops).unwrap();
    println!(
        "swerve: passed {:.4} s (speeds {:?}), stopped {:.4} s",
        passed.duration(),
        passed.speeds,
        stopped.duration()
    );
    assert!(passed.duration() < 0.7 * stopped.duration());
    assert!(passed.speeds[0] > 1.0 && passed.speeds[1] > 1.0 && passed.speeds[2] == 0.0);
    for (t0, leg) in passed.legs().iter().skip(1) {
        let (before, after) = (passed.sample(t0 - 1e-9).state, passed.sample(*t0).state);
        let jump = (before.pose.x - after.pose.x).hypot(before.pose.y - after.pose.y);
        let kick = (before.vx - after.vx).hypot(before.vy - after.vy);
        assert!(jump < 1e-6 && kick < 1e-5, "join at {t0}: {jump} m, {kick} m/s ({})", leg.duration());
    }
    let end = passed.sample(passed.duration() + 1.0).state;
    assert!((end.pose.x - 3.0).hypot(end.pose.y - 0.3) < 1e-9 && end.vx.hypot(end.vy) < 1e-9);
    let square = [at(1.0, 0.0, false), at(1.0, 1.0, false), at(0.0, 1.0, false), at(0.0, 0.0, true)];
    let corners = plan_sequence(&p, &start, &square).unwrap();
    let square_stops: Vec<Waypoint> = square.iter().map(|w| Waypoint { stop: true, ..*w }).collect();
    assert!(corners.duration() <= plan_sequence(&p, &start, &square_stops).unwrap().duration() + 1e-12);
}

/// A reversal (out and back) must stop at the turning point; an empty list is refused.
#[test]
fn a_reversal_stops_and_nothing_is_refused() {
    let p = planner();
    let start = State::at_rest(Pose::default());
    let s = plan_sequence(&p, &start, &[at(1.0, 0.0, false), at(0.0, 0.0, true)]).unwrap();
    assert_eq!(s.speeds, [0.0, 0.0]);
    assert!(plan_sequence(&p, &start, &[]).is_err());
}
