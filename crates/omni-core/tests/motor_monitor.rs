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

/// Motor 0 alone pushes and gives nothing: its hypothesis is the model-wide one exactly
/// (`-c_0 f_0 = -C f`), so the two cannot be told apart by the joint fit; but a model wrong
/// by 100 % is beyond `max_model_error`, so it is motor 0. (Before this rule the monitor
/// waited for ever: a motor lost while it alone corrected the robot's path went unnoticed.)
#[test]
fn a_dead_motor_that_does_all_the_pushing_is_found() {
    let forces = SVector::<f64, 4>::new(3.0, 0.0, 0.0, 0.0);
    let found = first_failure(forces, without(forces, 0), 200);
    let (tick, k) = found.expect("motor 0 was not found");
    assert_eq!(k, 0);
    assert!(tick < 60, "found only after {tick} ticks");
}

/// The same motor alone pushing, the robot accelerating at 80 % of the model (a model wrong
/// by 20 % as a whole, within `max_model_error`): no motor is declared failed.
#[test]
fn a_model_error_while_one_motor_pushes_is_not_a_failure() {
    let forces = SVector::<f64, 4>::new(3.0, 0.0, 0.0, 0.0);
    assert_eq!(first_failure(forces, forces * 0.8, 500), None);
    // All four pushing, the robot 20 % slower than the model: not a failure either.
    let spread = SVector::<f64, 4>::new(2.0, -1.5, -2.0, 1.5);
    assert_eq!(first_failure(spread, spread * 0.8, 500), None);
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
