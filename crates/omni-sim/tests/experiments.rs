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
const SUBSETS: [f64; 4] = [0.260, 0.506, 0.154, 0.508];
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

/// The default robot's first drive, its mass and its geometry (phi = 30 degrees, R = 0.08 m:
/// the front wheels `L = R sin(phi) = 4 cm` ahead of the centre), for the closed forms below.
fn default_drive() -> (omni_sim::plant::Drive, f64, f64, f64) {
    let s = Scenario::default();
    let d = omni_sim::model::build::<4>(&s).unwrap().plant.drives[0].clone();
    let phi = 30f64.to_radians();
    (d, s.robot.mass, phi, 0.08 * phi.sin())
}

/// Section 8's search for the largest voltage step at which the wheels do not slip, as the
/// paper does it (the robot held, the voltage raised until a wheel spins), and the same
/// search while the robot drives (`V = V0 + E`, E re-measured every 0.1 ms), on the default
/// robot with a stiff friction law (`slip_speed` 0.01 mm/s).
///
/// Closed forms from the plant's parameters. Held: the wheel spins steadily at `u` = 1 cm/s
/// (`w = u / r`) where the motor's torque balances its friction and the floor's
/// `mu N u / sqrt(u^2 + eps^2)` with `N = m g / 4`:
/// `V = k_e G w + R / (G k_t eta) [r mu N u / sqrt(u^2 + eps^2) + G^2 b w + G c w / (w + 1/G)]`.
/// Driving: all four rims push the same `F` (the same current `V0 / R`, the same inertia),
/// the body accelerates at `m a = 4 F cos(phi) - c_r m g sin(phi)` (less the rollers'
/// bearing friction), which takes `m a h / (4 L)` of load from each front wheel; the front
/// wheels slip when `F` reaches their grip `mu (m g / 4 - m a h / (4 L))`, and the motor
/// must give `F` plus the rim's inertia `m_w a cos(phi)` plus its own friction. That
/// friction grows from nothing at rest to `G c / r` once the wheels turn (within tens of
/// ms), so there are two closed forms: without it (the first milliseconds, the lower bound)
/// and with all of it (steady driving). How much sliding counts as a slip decides where in
/// between the plant's answer lies: a brief slide of 0.3 mm/s near the lower bound, 1 cm/s
/// at the upper.
///
/// Measured (V): held 1.150 (closed form 1.151). Driving, centre of mass 4 / 8 / 12 cm high:
/// slides of 0.3 mm/s from 0.870 / 0.623 / 0.487, of 1 cm/s from 0.894 / 0.650 / 0.516;
/// closed forms 0.833 / 0.592 / 0.460 at the start and 0.891 / 0.650 / 0.518 steady. The
/// step the held robot allows slips the front wheels of the driving one, as the paper warns
/// ("this result depends on a perfect mass distribution").
#[test]
fn largest_no_slip_voltage_step() {
    use omni_sim::experiments::{no_slip_step_driving, no_slip_step_held};
    let (d, m, phi, l) = default_drive();
    let g = omni_core::traction::GRAVITY;
    let mut s = Scenario::default();
    s.floor.slip_speed = 1e-5;
    let (eps, mu, cr) = (s.floor.slip_speed, s.floor.mu, s.floor.roller_coulomb);
    let (gr, r) = (d.gear_ratio, d.wheel_radius);
    let volts_per_newton = d.resistance * r / (gr * d.torque_constant * d.efficiency);

    let u = 0.01;
    let held = no_slip_step_held(&s, u, 0.3).unwrap();
    let w = u / r;
    let grip = u / (u * u + eps * eps).sqrt();
    let friction = gr * gr * d.viscous_friction * w + gr * d.coulomb_friction * w / (w + 1.0 / gr);
    let held_closed = d.back_emf_constant * gr * w + volts_per_newton / r * (r * mu * m * g / 4.0 * grip + friction);
    eprintln!("held: {held:.4} V in the plant, {held_closed:.4} V closed form");
    assert!((held - held_closed).abs() <= 5e-3 * held_closed, "held: {held} V, closed form {held_closed} V");

    let mut first_slide = Vec::new();
    for h in [0.04, 0.08, 0.12] {
        s.robot.com_height = h;
        let f = mu * m * g * (1.0 + h * cr * phi.sin() / l) / (4.0 * (1.0 + mu * h * phi.cos() / l));
        let a = (4.0 * f * phi.cos() - cr * m * g * phi.sin()) / m;
        let rim_mass = d.inertia / (r * r);
        let start = (f + rim_mass * a * phi.cos()) * volts_per_newton;
        let steady = start + gr * d.coulomb_friction / r * volts_per_newton;
        let steps: Vec<f64> = [3e-4, 1e-3, 1e-2].iter().map(|t| no_slip_step_driving(&s, *t, 0.5).unwrap()).collect();
        eprintln!(
            "driving, centre of mass {h} m high: {steps:.4?} V for slides of 0.3 mm/s, 1 mm/s, 1 cm/s; closed forms {start:.4} (start), {steady:.4} (steady)"
        );
        assert!(steps.windows(2).all(|w| w[0] <= w[1]), "h {h}: a larger slide allows a larger step: {steps:?}");
        assert!(steps[0] >= start, "h {h}: {} V below the lower bound {start} V", steps[0]);
        assert!(steps[2] <= 1.005 * steady, "h {h}: {} V above the steady closed form {steady} V", steps[2]);
        assert!(
            (steps[2] - steady).abs() <= 5e-3 * steady,
            "h {h}: {} V at 1 cm/s, steady closed form {steady} V",
            steps[2]
        );
        assert!(steps[2] < held, "the driving step {} V is below the held one {held} V", steps[2]);
        first_slide.push(steps[0]);
    }
    assert!(
        first_slide.windows(2).all(|w| w[1] < w[0]),
        "a higher centre of mass allows a smaller step: {first_slide:?}"
    );
}

/// Section 8: "acceleration can lift sometimes the front or side wheels from the floor".
/// The default robot pushed forward from rest by wheel torques growing at 1 N m/s: its
/// front wheels' load `m g / 4 - m a h / (4 L)` reaches zero at `a = g L / h`. Measured
/// (m/s^2): 6.539, 4.904, 3.923, 3.270 with the centre of mass 6, 8, 10, 12 cm high, within
/// 0.1 % of the closed form; at the default 4 cm the grip runs out first (all four wheels
/// spin at `mu g cos(phi)` = 6.79 m/s^2 less the rollers' friction; reached: 6.75), below the
/// 9.81 m/s^2 a lift would need.
#[test]
fn acceleration_lifts_the_front_wheels() {
    use omni_sim::experiments::wheel_lift;
    let (_, _, phi, l) = default_drive();
    let g = omni_core::traction::GRAVITY;
    let mut table = Vec::new();
    for h in [0.06, 0.08, 0.10, 0.12] {
        let mut s = Scenario::default();
        s.robot.com_height = h;
        let (a, wheel) = wheel_lift(&s, 0.0, 1.0, 3.0).unwrap();
        let closed = g * l / h;
        table.push((h, a, closed));
        assert!(matches!(wheel, Some(0 | 1)), "h {h}: a front wheel lifts, not {wheel:?}");
        assert!((a - closed).abs() <= 1e-3 * closed, "h {h}: lifts at {a} m/s^2, closed form {closed}");
    }
    eprintln!("(centre of mass height m, acceleration at the lift m/s^2, g L / h): {table:?}");
    let s = Scenario::default();
    let (a, wheel) = wheel_lift(&s, 0.0, 1.0, 3.0).unwrap();
    let grip = s.floor.mu * g * phi.cos();
    eprintln!("default height: {wheel:?}, largest acceleration {a} m/s^2 (grip {grip}, a lift needs {})", g * l / 0.04);
    assert!(wheel.is_none() && a < g * l / s.robot.com_height, "{wheel:?} at {a} m/s^2");
    assert!(a <= grip && a >= 0.99 * grip, "the grip runs out at {a} m/s^2, mu g cos(phi) = {grip}");
}

/// Section 10 in the loop: the paper proposes to correct the wheel speeds "on top of the
/// normal PID control" by removing their inconsistent part, `m' = D D+ m`. A split-friction
/// start (the right wheels on `mu = 0.3`, the left on the carpet's 0.8, the reference
/// ramping at 2 m/s^2 to 1 m/s, 1 s) under four per-wheel speed PIs with the firmware's
/// gains: with the correction each PI sees only 3/4 of its own wheel's spin (and the other
/// wheels a quarter of it each), so the spinning wheels keep pushing. Measured (heading
/// error degrees, off the line mm, slip energy mJ, peak slip cm/s): raw speeds -0.64, -9.2,
/// 6.2, 2.0; corrected -2.62, -36.9, 22.1, 4.3; omni-core's per-wheel mode (the correction
/// plus traction limits and the slip monitor's derate) -0.73, -10.0, 6.9, 0.95; omni-core's
/// decoupled default -0.72, -9.9, 6.8, 1.0 (with the velocity observer of issue 24 item 8). The correction belongs in the motion estimate (Section 9), not in each wheel's loop.
#[test]
fn section_10_correction_in_the_loop() {
    use omni_core::ControlMode;
    use omni_sim::experiments::{SplitLoop, split_friction_start};
    let loops = [
        (SplitLoop::Raw, -0.6406, -9.173, 6.203, 1.962),
        (SplitLoop::Corrected, -2.621, -36.93, 22.12, 4.254),
        (SplitLoop::Firmware(ControlMode::PerWheel), -0.7280, -9.995, 6.860, 0.9513),
        (SplitLoop::Firmware(ControlMode::Decoupled), -0.7250, -9.888, 6.831, 1.015),
    ];
    let mut runs = Vec::new();
    for (control, heading, lateral_mm, energy_mj, slip_cm_s) in loops {
        let r = split_friction_start(control, 0.3, 2.0).unwrap();
        eprintln!("{control:?}: {r:?}");
        let close = |x: f64, want: f64| (x - want).abs() <= 0.01 * want.abs();
        assert!(close(r.heading_deg, heading), "{control:?}: heading {} deg, documented {heading}", r.heading_deg);
        assert!(close(r.lateral * 1e3, lateral_mm), "{control:?}: {} m off the line", r.lateral);
        assert!(
            close(r.slip_energy * 1e3, energy_mj),
            "{control:?}: slip {} J, documented {energy_mj} mJ",
            r.slip_energy
        );
        assert!(close(r.peak_slip * 1e2, slip_cm_s), "{control:?}: peak slip {} m/s", r.peak_slip);
        assert!(r.forward > 0.74, "{control:?}: {} m forward (0.75 without slip)", r.forward);
        runs.push(r);
    }
    let (raw, corrected) = (runs[0], runs[1]);
    assert!(corrected.heading_deg.abs() > 3.0 * raw.heading_deg.abs(), "{corrected:?} against {raw:?}");
    assert!(corrected.slip_energy > 3.0 * raw.slip_energy, "{corrected:?} against {raw:?}");
    // With mu = 0.2 on the right none of the four holds the heading (measured: 30 to 70
    // degrees turned in that second).
    for (control, ..) in loops {
        let r = split_friction_start(control, 0.2, 2.0).unwrap();
        assert!(r.heading_deg.abs() > 25.0, "{control:?} on mu 0.2: {r:?}");
    }
    // On a floor where nothing slips, the wheel speeds are consistent and the correction
    // changes nothing: the difference above is the slip's.
    let (raw, corrected) = (
        split_friction_start(SplitLoop::Raw, 0.8, 2.0).unwrap(),
        split_friction_start(SplitLoop::Corrected, 0.8, 2.0).unwrap(),
    );
    assert!((raw.heading_deg - corrected.heading_deg).abs() < 1e-3, "{raw:?} against {corrected:?}");
    assert!((raw.forward - corrected.forward).abs() < 1e-5, "{raw:?} against {corrected:?}");
}
