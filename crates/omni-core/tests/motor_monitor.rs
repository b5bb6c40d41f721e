//! The motor monitor on synthetic motion whose truth is known in closed form: the robot's
//! acceleration is `C f` with the dead motor's force left out (or every force scaled, for a
//! model that is wrong as a whole), integrated exactly at constant forces.

use omni_core::nalgebra::{SVector, Vector3};
use omni_core::{MotorMonitor, MotorMonitorConfig, presets};

const DT: f64 = 0.001;

/// Runs the monitor for up to `ticks` ticks at constant `forces`, the plant accelerating as
/// `C plant_forces`; returns the first tick a motor was declared failed, and which.
fn first_failure(forces: SVector<f64, 4>, plant_forces: SVector<f64, 4>, ticks: usize) -> Option<(usize, usize)> {
    let robot = presets::small_size_robot::<f64>().unwrap();
    let c = robot.force_coupling();
    let mut monitor = MotorMonitor::new(c, robot.layout().radius(), MotorMonitorConfig::default());
    let (expected, truth) = (c * forces, c * plant_forces);
    let mut twist = Vector3::zeros();
    for tick in 0..ticks {
        twist += truth * DT;
        let status = monitor.update(&twist, &expected, &forces, &SVector::zeros(), true, &[true; 4], DT);
        if let Some(k) = status.failed {
            return Some((tick, k));
        }
    }
    None
}

fn without(forces: SVector<f64, 4>, k: usize) -> SVector<f64, 4> {
    let mut f = forces;
    f[k] = 0.0;
    f
}

/// A robot whose motion falls short of the model as a whole is not a failed motor: every
/// force pattern (one motor pushing alone, one with a little help, two, all four, the
/// least-energy forces of an acceleration), short by 20 % (a model error within
/// `max_model_error`), by 31 to 70 % (a payload, a sagging battery: beyond it), and blocked
/// (against a wall: 100 %). A blocked robot whose motor 0 pushes alone looks exactly like a
/// dead motor 0; the monitor must wait rather than drop a healthy motor. (An independent
/// review found the first version of the "pushing alone" rule declaring motor 0 failed in
/// 27 ms in all these cases beyond 60 %.)
#[test]
fn a_model_error_or_a_blocked_robot_is_not_a_failure() {
    let patterns = [
        SVector::<f64, 4>::new(3.0, 0.0, 0.0, 0.0),
        SVector::<f64, 4>::new(3.0, 0.6, 0.0, 0.0),
        SVector::<f64, 4>::new(3.0, -0.6, 0.0, 0.0),
        SVector::<f64, 4>::new(3.0, 0.0, 0.0, 3.0),
        SVector::<f64, 4>::new(2.0, -1.5, -2.0, 1.5),
        SVector::<f64, 4>::new(-1.11, -0.374, 0.371, -0.367),
    ];
    for forces in patterns {
        for shortfall in [0.2, 0.31, 0.5, 0.61, 0.7, 1.0] {
            let found = first_failure(forces, forces * (1.0 - shortfall), 500);
            assert_eq!(found, None, "forces {forces:?}, robot {shortfall} short of the model");
        }
    }
}

/// Motor 0 does most of the pushing and dies while the others help a little (their share of
/// the motion is there, its share is not): found and named.
#[test]
fn a_dead_motor_that_does_most_of_the_pushing_is_found() {
    for forces in [SVector::<f64, 4>::new(3.0, 0.6, 0.0, 0.0), SVector::<f64, 4>::new(3.0, 0.0, -0.5, 0.4)] {
        let (tick, k) = first_failure(forces, without(forces, 0), 200).expect("motor 0 was not found");
        assert_eq!(k, 0, "{forces:?}");
        assert!(tick < 60, "{forces:?}: found only after {tick} ticks");
    }
}

/// All four pushing, each motor in turn dead: the joint fit tells it from a model error and
/// names it.
#[test]
fn a_dead_motor_among_four_pushing_is_found_and_named() {
    let spread = SVector::<f64, 4>::new(2.0, -1.5, -2.5, 1.0);
    for k in 0..4 {
        let (tick, found) = first_failure(spread, without(spread, k), 200).expect("not found");
        assert_eq!(found, k);
        assert!(tick < 60, "motor {k} found only after {tick} ticks");
    }
}

/// A motor that pushes far less than the others is not judged (`force_uncertainty`, 35 %
/// of the largest force by default): a few per cent of error in the others' forces leaves a
/// residual as large as its whole force. Here the residual is exactly that of motor 1 dead:
/// at 0.8 and 1.0 N of 3 N it is found without the rule (measured) and not with it; above
/// the share the same loss is found. This is the rule's cost: a dead motor that carried
/// less than 35 % of the largest force is found only once it has to carry more.
#[test]
fn a_motor_pushing_little_is_not_judged() {
    for (small, judged) in [(0.8, false), (1.0, false), (1.5, true), (2.0, true)] {
        let forces = SVector::<f64, 4>::new(3.0, small, -3.0, 0.2);
        let found = first_failure(forces, without(forces, 1), 300);
        if judged {
            assert_eq!(found.map(|(_, k)| k), Some(1), "motor 1 at {small} N of 3 N: {found:?}");
        } else {
            assert_eq!(found, None, "motor 1 at {small} N of 3 N was judged");
        }
    }
}

/// `force_uncertainty` is a share: outside `[0, 1]` or not a number, the configuration is
/// refused and the error names the field.
#[test]
fn force_uncertainty_is_validated() {
    for v in [-0.1, 1.5, f64::NAN, f64::INFINITY] {
        let c = MotorMonitorConfig { force_uncertainty: v, ..MotorMonitorConfig::default() };
        let err = c.validate().expect_err("accepted").to_string();
        assert!(err.contains("motor_monitor.force_uncertainty"), "{v}: {err}");
    }
    for v in [0.0, 1.0] {
        assert!(MotorMonitorConfig { force_uncertainty: v, ..MotorMonitorConfig::default() }.validate().is_ok());
    }
}
