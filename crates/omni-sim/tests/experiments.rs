//! The paper's experiments on the simulator (docs/EXPERIMENTS.md gives the numbers).

use omni_sim::experiments::{critical_torque, deviation_from_line, failed_motor_acceleration, fig10, odometry_errors};
use omni_sim::{Scenario, run};

fn scenario(name: &str) -> Scenario {
    Scenario::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name)).unwrap()
}

/// Fig. 10: re-computing V = V0 + E more often turns the exponential approach of a constant
/// voltage into the straight line of constant torque.
#[test]
fn fig10_constant_torque() {
    let never = fig10(0.8, None, 0.6).unwrap();
    let coarse = fig10(0.8, Some(0.1), 0.6).unwrap();
    let fine = fig10(0.8, Some(0.001), 0.6).unwrap();
    let end = |c: &[(f64, f64)]| c.last().unwrap().1;
    assert!(deviation_from_line(&never) > 0.5, "constant voltage saturates");
    assert!(deviation_from_line(&fine) < 0.02, "1 ms adjustment is a straight line");
    assert!(deviation_from_line(&coarse) > deviation_from_line(&fine));
    assert!(end(&never) < end(&coarse) && end(&coarse) < end(&fine));
}

/// Section 7: below the critical force no wheel slips, above it they do.
#[test]
fn critical_torque_threshold() {
    let (below, _) = critical_torque(75.0, 0.8);
    let (above, _) = critical_torque(75.0, 1.1);
    assert!(below < 0.02, "below the limit: creep only, {below} m/s");
    assert!(above > 0.3, "above the limit the wheels spin: {above} m/s");
}

/// Section 9's odometry over the slippery patch (docs/EXPERIMENTS.md): the final position
/// error of each three-wheel subset (wheel 0, 1, 2, 3 left out) and of the projection.
const SUBSETS: [f64; 4] = [0.263, 0.505, 0.156, 0.508];
const PROJECTED: f64 = 0.352;

/// Section 9: slip on a patch is detected; a clean run raises no false alarm; the odometry
/// of every three-wheel subset and of the projection as documented.
#[test]
fn slip_detection_and_odometry() {
    let patch = run(&scenario("slip_patch.toml"), &mut |_| {}).unwrap().summary;
    assert!(patch.slip_events >= 1 && patch.slip_detected >= 1);
    assert_eq!(patch.false_alarms, 0);
    let six = run(&scenario("six_wheels.toml"), &mut |_| {}).unwrap();
    assert_eq!(six.summary.slip_detected, six.summary.slip_events);
    assert!(six.log.column("slip_wheel").unwrap().contains(&1.0), "wheel 1 (at 90 degrees) named");
    let mut clean = Scenario::demo();
    clean.floor.patches.clear();
    clean.faults.clear();
    let clean = run(&clean, &mut |_| {}).unwrap().summary;
    assert_eq!(clean.false_alarms, 0);
    let (subsets, projected) = odometry_errors::<4>(&scenario("slip_patch.toml")).unwrap();
    eprintln!("odometry over the patch: three-wheel subsets {subsets:?} m, projection {projected} m");
    // docs/EXPERIMENTS.md's table.
    for (got, want) in subsets.iter().zip(SUBSETS) {
        assert!((got - want).abs() <= 0.002, "three-wheel subsets {subsets:?}, documented {SUBSETS:?}");
    }
    assert!((projected - PROJECTED).abs() <= 0.002, "projection {projected} m, documented {PROJECTED} m");
}

/// Section 11: without motor 1 the robot still follows the path, at about half the
/// acceleration.
#[test]
fn driving_without_motor_1() {
    let (all, without) = failed_motor_acceleration().unwrap();
    let ratio = without / all;
    assert!((0.45..0.65).contains(&ratio), "acceleration ratio {ratio}");
    let r = run(&scenario("motor_failure.toml"), &mut |_| {}).unwrap().summary;
    assert!(r.omnidirectional && r.tracking_max < 0.06 && r.final_position_error_m < 0.01, "{r:?}");
}
