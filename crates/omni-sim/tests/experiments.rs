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

/// The steady forward speed of the symmetric robot at motor-axis angle `phi` (rad), driven
/// as `omni_sim::experiments::top_speed` drives it (each motor at `min(volts, V0 + E)`, `V0`
/// the no-slip step at 70 % of the grip), from
/// the plant's parameters by a closed-form force balance (not the plant's solver): each
/// wheel rolls at `s = v cos(phi)` and its rollers spin at `rho = v sin(phi)`; at constant
/// speed the drive force along the wheel balances the roller bearing's force across it,
/// `F_d cos(phi) = F_r sin(phi)`, with
/// `F_d = [G k_t eta min(V - k_e G w, V0) / R - G^2 b w - G c w / (|w| + 1/G)] / r` at
/// `w = s / r` (the motor's steady current, capped by the no-slip step `V0`; its viscous and
/// regularised Coulomb friction) and `F_r = c_r N rho / (|rho| + 1e-3) + b_r rho` (the
/// bearing's). Solved for `v` by bisection (the balance falls monotonically with `v`). The
/// contact's creep (the experiment's `slip_speed` of 0.1 mm/s times about the used share of
/// the friction) is left out: below 0.05 % of these speeds.
fn top_speed_closed_form(phi: f64, volts: f64) -> f64 {
    let s = Scenario::default();
    let model = omni_sim::model::build::<4>(&s).unwrap();
    let d = &model.plant.drives[0];
    let (g, r) = (d.gear_ratio, d.wheel_radius);
    let load = s.robot.mass * omni_core::traction::GRAVITY / 4.0;
    let v0 = omni_sim::experiments::no_slip_voltage(&s, 0.7).unwrap();
    let (br, cr) = (s.floor.roller_viscous, s.floor.roller_coulomb * load);
    let balance = |v: f64| {
        let w = v * phi.cos() / r;
        let current = (volts - d.back_emf_constant * g * w).min(v0) / d.resistance;
        let torque = g * d.torque_constant * d.efficiency * current
            - g * g * d.viscous_friction * w
            - g * d.coulomb_friction * w / (w.abs() + 1.0 / g);
        let rho = v * phi.sin();
        let bearing = cr * rho / (rho.abs() + 1e-3) + br * rho;
        torque / r * phi.cos() - bearing * phi.sin()
    };
    let (mut lo, mut hi) = (0.0, 100.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if balance(mid) > 0.0 { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// Section 7's limit example: the top speed as the motor axes turn towards 90 degrees, every
/// motor at up to 6 V started as Section 8 says (a voltage step `V0` at 70 % of the grip,
/// then `V0 + E`), measured in the plant after 120 s against the closed-form force balance.
/// Measured (m/s): 1.424, 1.740, 2.448, 4.605, 6.585, 4.926, 0.535 at phi = 30, 45, 60, 75,
/// 80, 85, 89 degrees (docs/EXPERIMENTS.md), within 0.05 % of the closed form. As the paper says the speed grows like `1 / cos(phi)` at first
/// (every rim rolls at `v cos(phi)`, 1.23 to 1.14 m/s here); but its "infinitely fast" limit
/// is cut by the rollers' bearing friction, which the wheels must overcome with `tan(phi)`
/// times its force: beyond about 80 degrees the grip runs out and the top speed falls.
#[test]
fn top_speed_as_the_axes_turn_towards_90_degrees() {
    let volts = 6.0;
    let step = omni_sim::experiments::no_slip_voltage(&Scenario::default(), 0.7).unwrap();
    let mut table = Vec::new();
    for phi_deg in [30.0, 45.0, 60.0, 75.0, 80.0, 85.0, 89.0] {
        let phi = f64::to_radians(phi_deg);
        let (v, rims) = omni_sim::experiments::top_speed(phi_deg, volts, step, 120.0).unwrap();
        let predicted = top_speed_closed_form(phi, volts);
        table.push((phi_deg, v, predicted, rims[0].abs()));
        // Kinematics: every rim rolls at v cos(phi) (the paper's relation), within the
        // contact's creep (at most twice the experiment's `slip_speed`, 0.1 mm/s).
        for rim in rims.iter() {
            assert!((rim.abs() - v * phi.cos()).abs() <= 2e-4, "phi {phi_deg}: rim {rim} vs {}", v * phi.cos());
        }
        assert!(
            (v - predicted).abs() <= 1e-3 * predicted,
            "phi {phi_deg}: {v} m/s in the plant, {predicted} m/s closed form"
        );
    }
    eprintln!("(phi deg, top speed in the plant, closed form, rim speed): {table:?}");
    let speeds: Vec<f64> = table.iter().map(|r| r.1).collect();
    assert!(speeds.windows(2).take(4).all(|w| w[1] > w[0]), "faster as phi grows up to 80 degrees: {speeds:?}");
    assert!(speeds[5] < speeds[4] && speeds[6] < speeds[5], "slower again towards 90 degrees: {speeds:?}");
    // Started at full voltage instead, the wheels at 85 degrees push against each other
    // beyond the grip and slip for good (rims at 1.01 m/s where rolling needs 0.56): the
    // robot does not "move wildly" (the paper) but reaches 6.38 m/s in 20 s, faster than the
    // no-slip drive that keeps 30 % of the grip in reserve, with its odometry useless and the
    // slip's power lost in the floor.
    let (v, rims) = omni_sim::experiments::top_speed(85.0, volts, volts, 20.0).unwrap();
    eprintln!("at 85 degrees started at {volts} V: {v} m/s, rims {rims:?} (the no-slip step is {step:.3} V)");
    assert!((v - 6.38).abs() < 0.05, "{v} m/s");
    assert!(rims.iter().all(|r| r.abs() > 1.5 * v * 85f64.to_radians().cos()), "the wheels slip: {rims:?}");
}
