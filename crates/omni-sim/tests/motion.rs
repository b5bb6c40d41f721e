//! Going to a pose through the real plant (issue 21): the planned follower against the
//! proportional one on the default robot (the demo without its faults and patch), one
//! waypoint with a 1 cm tolerance. Measured: the time until the true pose is within 1 cm and
//! 1 degree of the goal and stays there (to the end of a 4 s run), and the ground-truth slip
//! events.

use omni_sim::scenario::{FollowerKind, WaypointSpec};
use omni_sim::{Scenario, run};

/// The settling time (s) and the slip events of a run to `(x, y, heading_deg)`.
fn go(follower: FollowerKind, x: f64, y: f64, heading_deg: f64) -> (f64, usize) {
    let mut s = Scenario::demo();
    s.faults.clear();
    s.floor.patches.clear();
    s.sim.duration = 4.0;
    s.command.follower = follower;
    s.command.tolerance = 0.01;
    s.command.waypoints = vec![WaypointSpec { x, y, heading_deg }];
    let r = run(&s, &mut |_| {}).unwrap();
    let settled = settling_time(&r, x, y, heading_deg);
    assert!(settled < 3.5, "{follower:?} to ({x}, {y}, {heading_deg}) never settled");
    // The summary's time to goal is this, one log row later (the first row inside).
    let [w] = r.summary.waypoints.as_slice() else { panic!("{:?}", r.summary.waypoints) };
    let step = s.sim.log_every as f64 / s.controller.rate_hz;
    assert!(w.time_to_goal_s.is_some_and(|t| (t - settled - step).abs() < 1e-9), "{w:?} against {settled}");
    assert_eq!(w.slip_events, r.summary.slip_events);
    (settled, r.summary.slip_events)
}

/// The last time (s) the true pose of run `r` was more than 1 cm or 1 degree from
/// `(x, y, heading_deg)`.
fn settling_time(r: &omni_sim::RunResult, x: f64, y: f64, heading_deg: f64) -> f64 {
    let col = |n: &str| r.log.column(n).unwrap();
    let (t, px, py, h) = (col("t"), col("x"), col("y"), col("heading"));
    let mut settled = 0.0;
    for k in 0..t.len() {
        let off = (px[k] - x).hypot(py[k] - y);
        let turn = omni_core::odometry::wrap_angle(h[k] - heading_deg.to_radians()).abs().to_degrees();
        if off > 0.01 || turn > 1.0 {
            settled = t[k];
        }
    }
    settled
}

/// The planned follower settles sooner than the proportional one on the three goals of the
/// issue's table (measured: 1.222 / 1.393 / 1.800 s against 1.547 / 1.547 / 2.003 s), and
/// goes 1 m forward in 1.25 s with at most 2 slip events (the plan itself takes 1.154 s at
/// the 3.0 m/s^2 the load-transfer grip leaves; without the velocity observer, before issue
/// 24 item 8, it had none: the loops now follow the model's prediction, which does not
/// know of the grip's edge). Not yet with a turn: 1 m forward turning a quarter turn settles
/// in 1.698 s against the proportional follower's 1.557 s (docs/MOTION.md).
#[test]
fn the_planned_follower_gets_there_sooner() {
    let goals = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 1.0, 0.0), (1.0, 0.0, 90.0)];
    for (x, y, h) in goals {
        let (planned, planned_slips) = go(FollowerKind::Planned, x, y, h);
        let (proportional, proportional_slips) = go(FollowerKind::Proportional, x, y, h);
        println!(
            "({x}, {y}, {h} deg): planned {planned:.3} s, {planned_slips} slip events; proportional {proportional:.3} s, {proportional_slips}"
        );
        if h == 0.0 {
            assert!(planned < proportional, "({x}, {y}, {h}): planned {planned} s, proportional {proportional} s");
        } else {
            assert!(planned < 1.8, "({x}, {y}, {h}): planned {planned} s");
        }
    }
    let (forward, slips) = go(FollowerKind::Planned, 1.0, 0.0, 0.0);
    assert!(forward < 1.25 && slips <= 2, "1 m forward: {forward} s, {slips} slip events");
}

/// The demo's square (its patch, a quarter turn per side) without its motor failure, with
/// a 1 cm tolerance: the planned follower is back at its start within 1 cm and 1 degree at
/// 6.221 s with 11 slip events (the patch, which the planner does not know of; 6 without
/// the velocity observer), the proportional follower at 8.531 s with 11 (11 without). Not shipped as a scenario: the speed-residual
/// motor monitor drops a healthy motor in both runs (motor 1 at 5.901 s with the planned
/// follower, turning at up to 6 rad/s on the last side; 5.899 s without the velocity observer; motor 2 at 2.190 s with the
/// proportional one, whose 1 cm tolerance makes it hunt around the first corner): issue 22's
/// false alarms, asserted here so that their fix shows.
#[test]
fn the_planned_square_is_done_sooner() {
    let mut planned = Scenario::demo();
    planned.faults.clear();
    planned.sim.duration = 9.0;
    planned.command.follower = FollowerKind::Planned;
    planned.command.tolerance = 0.01;
    let mut proportional = planned.clone();
    proportional.command.follower = FollowerKind::Proportional;
    let (a, b) = (run(&planned, &mut |_| {}).unwrap(), run(&proportional, &mut |_| {}).unwrap());
    // Per waypoint: every corner reached, the legs' slip events adding up to the run's, the
    // last leg's time to goal the settling time (less the legs before it).
    for r in [&a, &b] {
        let w = &r.summary.waypoints;
        assert_eq!(w.len(), planned.command.waypoints.len());
        assert!(w.iter().all(|w| w.time_to_goal_s.is_some() && w.overshoot_m >= 0.0), "{w:?}");
        assert_eq!(w.iter().map(|w| w.slip_events).sum::<usize>(), r.summary.slip_events);
        println!("{}", r.summary.table());
    }
    let (ta, tb) = (settling_time(&a, 0.0, 0.0, 360.0), settling_time(&b, 0.0, 0.0, 360.0));
    println!(
        "planned {ta:.3} s, {} slip events; proportional {tb:.3} s, {}",
        a.summary.slip_events, b.summary.slip_events
    );
    assert!((ta - 6.221).abs() < 0.01 && (tb - 8.531).abs() < 0.01, "planned {ta} s, proportional {tb} s");
    assert_eq!((a.summary.slip_events, b.summary.slip_events), (11, 11));
    let dropped_at = |r: &omni_sim::RunResult, k: usize| {
        let (t, healthy) = (r.log.column("t").unwrap(), r.log.column(&format!("healthy_{k}")).unwrap());
        healthy.iter().position(|h| *h < 0.5).map(|i| t[i])
    };
    let planned_drops: Vec<_> = (0..4).map(|k| dropped_at(&a, k)).collect();
    assert!(planned_drops[1].is_some_and(|t| (t - 5.901).abs() < 0.002), "{planned_drops:?}");
    assert!(planned_drops.iter().enumerate().all(|(k, d)| k == 1 || d.is_none()), "{planned_drops:?}");
    let proportional_drops: Vec<_> = (0..4).map(|k| dropped_at(&b, k)).collect();
    println!("drops: planned {planned_drops:?}, proportional {proportional_drops:?}");
    assert!(proportional_drops[2].is_some_and(|t| (t - 2.190).abs() < 0.002), "{proportional_drops:?}");
    assert!(proportional_drops.iter().enumerate().all(|(k, d)| k == 2 || d.is_none()), "{proportional_drops:?}");
}

/// The simulator's planner for the default robot: the load-transfer grip's fixed point
/// leaves 3.0 m/s^2 forward (the front wheels unload while the robot accelerates), so 1 m
/// forward plans 1.154 s, not the 1.00 s of the controller's 4 m/s^2.
#[test]
fn the_simulators_planner_keeps_the_grip_under_load_transfer() {
    use omni_core::planner::State;
    let s = Scenario::demo();
    let model = omni_sim::model::build::<4>(&s).unwrap();
    let planner = omni_sim::world::planner(&s, &model).unwrap();
    let forward = planner.capacity(&nalgebra::Vector2::new(1.0, 0.0));
    let goal = State::at_rest(omni_core::Pose { x: 1.0, y: 0.0, heading: 0.0 });
    let t = planner.plan(&State::at_rest(omni_core::Pose::default()), &goal).unwrap().duration();
    println!("forward capacity {forward:.4} m/s^2, 1 m in {t:.4} s");
    assert!((forward - 3.0).abs() < 0.01 && (t - 1.154).abs() < 0.002, "{forward} m/s^2, {t} s");
}
