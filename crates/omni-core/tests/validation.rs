//! Every configuration field is validated with an error that names it; implausible samples
//! and commands are rejected without touching the controller's state; the PID saturates at
//! its limit for any finite input.
#![allow(clippy::float_cmp)] // rejected samples must leave the outputs exactly as they were

use nalgebra::{SVector, Vector1, Vector2};
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{
    Command, Controller, ControllerConfig, Error, Faults, Measurements, Pid, PidConfig, Twist, controller::LoadTransfer,
};
use proptest::prelude::*;

type Config = ControllerConfig<f64, 4>;

fn config() -> Config {
    small_size_controller(&small_size_robot().unwrap()).unwrap()
}

/// `Controller::new` rejects the configuration with an error naming `field` (and `wheel`).
fn rejects(what: &str, field: &str, wheel: Option<usize>, edit: impl Fn(&mut Config)) {
    let mut c = config();
    edit(&mut c);
    let err = match Controller::new(small_size_robot().unwrap(), c) {
        Ok(_) => panic!("{what}: accepted"),
        Err(e) => e,
    };
    let text = err.to_string();
    assert!(text.contains(field), "{what}: error {text:?} does not name {field}");
    if let Some(k) = wheel {
        assert!(text.starts_with(&format!("wheel {k}: ")), "{what}: {text:?} does not name wheel {k}");
    }
}

#[test]
fn every_field_is_validated() {
    let bad = [-4.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    macro_rules! scalar {
        ($name:literal, $($path:tt)+) => {
            for v in bad {
                rejects(&format!("{} = {v}", $name), $name, None, |c| c.$($path)+ = v);
            }
        };
    }
    for (section, pick) in [
        ("translation", (|c: &mut Config| &mut c.translation) as fn(&mut Config) -> &mut PidConfig<f64>),
        ("rotation", |c: &mut Config| &mut c.rotation),
        ("wheel", |c: &mut Config| &mut c.wheel),
    ] {
        for (field, set) in [
            ("kp", (|p: &mut PidConfig<f64>, v| p.kp = v) as fn(&mut PidConfig<f64>, f64)),
            ("ki", |p, v| p.ki = v),
            ("kd", |p, v| p.kd = v),
            ("derivative_filter", |p, v| p.derivative_filter = v),
            ("output_limit", |p, v| p.output_limit = v),
        ] {
            for v in bad {
                let name = format!("{section}.{field}");
                rejects(&format!("{name} = {v}"), &name, None, |c| set(pick(c), v));
            }
        }
        rejects("output_limit = 0", &format!("{section}.output_limit"), None, |c| pick(c).output_limit = 0.0);
    }
    scalar!("limits.max_acceleration", limits.max_acceleration);
    scalar!("limits.max_angular_acceleration", limits.max_angular_acceleration);
    scalar!("limits.max_wheel_speed", limits.max_wheel_speed);
    rejects("max_wheel_speed = 0", "limits.max_wheel_speed", None, |c| c.limits.max_wheel_speed = 0.0);
    for v in bad {
        rejects("max_jerk", "limits.max_jerk", None, |c| c.limits.max_jerk = Some(v));
    }
    for k in 0..4 {
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            rejects("traction limit", "traction_limits", Some(k), |c| c.traction_limits[k] = v);
        }
    }
    for v in bad {
        rejects("mu", "load_transfer.mu", None, |c| c.load_transfer = Some(LoadTransfer { mu: v, com_height: 0.04 }));
        rejects("com_height", "load_transfer.com_height", None, |c| {
            c.load_transfer = Some(LoadTransfer { mu: 0.8, com_height: v })
        });
    }
    for k in 0..4 {
        type Set = fn(&mut omni_core::DcMotor<f64>, f64);
        let fields: [(&str, Set); 9] = [
            ("motor.resistance", |m, v| m.resistance = v),
            ("motor.torque_constant", |m, v| m.torque_constant = v),
            ("motor.back_emf_constant", |m, v| m.back_emf_constant = v),
            ("motor.gear_ratio", |m, v| m.gear_ratio = v),
            ("motor.efficiency", |m, v| m.efficiency = v),
            ("motor.supply_voltage", |m, v| m.supply_voltage = v),
            ("motor.current_limit", |m, v| m.current_limit = v),
            ("motor.wheel_radius", |m, v| m.wheel_radius = v),
            ("motor.ticks_per_wheel_revolution", |m, v| m.ticks_per_wheel_revolution = v),
        ];
        for (name, set) in fields {
            for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
                rejects(name, name, Some(k), |c| set(&mut c.motors[k], v));
            }
        }
        rejects("efficiency 1.1", "motor.efficiency", Some(k), |c| c.motors[k].efficiency = 1.1);
    }
    scalar!("slip.noise_floor", slip.noise_floor);
    scalar!("slip.threshold", slip.threshold);
    scalar!("slip.traction_derate", slip.traction_derate);
    rejects("derate 1.5", "slip.traction_derate", None, |c| c.slip.traction_derate = 1.5);
    scalar!("slip.residual_filter", slip.residual_filter);
    rejects("debounce_on 0", "slip.debounce_on", None, |c| c.slip.debounce_on = 0);
    rejects("debounce_off 0", "slip.debounce_off", None, |c| c.slip.debounce_off = 0);
    scalar!("command_timeout", command_timeout);
    rejects("command_timeout 0", "command_timeout", None, |c| c.command_timeout = 0.0);
    scalar!("gyro_weight", gyro_weight);
    rejects("gyro_weight 1.5", "gyro_weight", None, |c| c.gyro_weight = 1.5);
    rejects("translation_every 0", "translation_every", None, |c| c.translation_every = 0);
    rejects("rotation_every 0", "rotation_every", None, |c| c.rotation_every = 0);
    scalar!("plausibility.max_wheel_speed", plausibility.max_wheel_speed);
    scalar!("plausibility.max_dt", plausibility.max_dt);
    scalar!("plausibility.max_gyro_rate", plausibility.max_gyro_rate);
    // Magnitudes and relations (the second review): values finite and positive but absurd.
    for k in 0..4 {
        rejects("wheel_radius 1e-30", "motor.wheel_radius", Some(k), |c| c.motors[k].wheel_radius = 1e-30);
        rejects("resistance 1e9", "motor.resistance", Some(k), |c| c.motors[k].resistance = 1e9);
        rejects("gear_ratio 1e-6", "motor.gear_ratio", Some(k), |c| c.motors[k].gear_ratio = 1e-6);
    }
    for field in ["translation.ki", "rotation.kp", "wheel.kd"] {
        for v in [1e-50, 1e12] {
            rejects(&format!("{field} = {v}"), field, None, |c| match field {
                "translation.ki" => c.translation.ki = v,
                "rotation.kp" => c.rotation.kp = v,
                _ => c.wheel.kd = v,
            });
        }
    }
    // A plausibility bound below the wheel-speed limit would brake a robot driving at the limit.
    rejects("plausible speed below the limit", "plausibility.max_wheel_speed", None, |c| {
        c.plausibility.max_wheel_speed = 0.5 * c.limits.max_wheel_speed
    });
    // The configuration that is valid is accepted, and the error type says what it is.
    assert!(Controller::new(small_size_robot::<f64>().unwrap(), config()).is_ok());
    let mut c = config();
    c.gyro_weight = 2.0;
    assert!(matches!(
        Controller::new(small_size_robot::<f64>().unwrap(), c).unwrap_err(),
        Error::OutOfRange { what: "gyro_weight", min: 0.0, max: 1.0, wheel: None }
    ));
    let mut c = config();
    c.translation.ki = 1e-50;
    assert_eq!(
        Controller::new(small_size_robot::<f64>().unwrap(), c).unwrap_err().to_string(),
        "translation.ki must be 0 or a number from 0.000000001 to 1000000000"
    );
    // Zero gains stay allowed: the term is off.
    let mut c = config();
    (c.translation.kd, c.rotation.ki) = (0.0, 0.0);
    assert!(Controller::new(small_size_robot::<f64>().unwrap(), c).is_ok());
}

fn measurements(m: [f32; 4]) -> Measurements<f32, 4> {
    Measurements { wheel_speeds: SVector::from(m), gyro_rate: None }
}

/// A finite but absurd sample (1e20 m/s in f32) is rejected like a NaN: the output is the
/// safe command, the pose does not move, and afterwards the controller behaves exactly as
/// one that never saw it.
#[test]
fn absurd_sample_is_rejected_and_leaves_no_trace() {
    let robot = small_size_robot::<f32>().unwrap();
    let cfg = small_size_controller(&robot).unwrap();
    let mut a = Controller::new(robot.clone(), cfg).unwrap();
    let mut b = Controller::new(robot.clone(), cfg).unwrap();
    let cmd = Some(Command::body(Twist::new(1.0, 0.0, 0.5)));
    let good = |k: usize| measurements([0.3 + 0.001 * k as f32, -0.3, -0.3, 0.3]);
    for k in 0..50 {
        let (oa, ob) = (a.step(cmd, &good(k), 0.001), b.step(cmd, &good(k), 0.001));
        assert_eq!(oa, ob);
    }
    let pose = a.pose();
    for bad in [1e20f32, -1e20, 17.0, f32::NAN, f32::INFINITY] {
        let out = a.step(None, &measurements([0.3, bad, -0.3, 0.3]), 0.001);
        assert!(out.brake && out.status.faults.contains(Faults::INVALID_SAMPLE), "{bad}");
        assert!(out.voltages.iter().all(|v| *v == 0.0));
        assert_eq!(a.pose(), pose);
    }
    for dt in [0.0f32, -0.001, 0.5, f32::NAN, f32::INFINITY] {
        let out = a.step(None, &good(50), dt);
        assert!(out.brake && out.status.faults.contains(Faults::INVALID_SAMPLE), "dt {dt}");
    }
    for g in [f32::NAN, 1e9] {
        let out = a.step(None, &Measurements { gyro_rate: Some(g), ..good(50) }, 0.001);
        assert!(out.status.faults.contains(Faults::INVALID_SAMPLE), "gyro {g}");
    }
    // Bad commands are ignored (the last good one stays), the sample is used.
    for bad in [
        Command::body(Twist::new(f32::NAN, 0.0, 0.0)),
        Command::body(Twist::new(1e30, 0.0, 0.0)),
        Command::body(Twist::new(0.0, 0.0, 1e9)),
        Command { center_of_rotation: Vector2::new(1e30, 0.0), ..Command::body(Twist::new(1.0, 0.0, 0.5)) },
    ] {
        let (oa, ob) = (a.step(Some(bad), &good(50), 0.001), b.step(None, &good(50), 0.001));
        assert!(oa.status.faults.contains(Faults::INVALID_COMMAND));
        assert_eq!(oa.voltages, ob.voltages);
        assert_eq!(oa.status.pose, ob.status.pose);
    }
    for k in 51..600 {
        let (oa, ob) = (a.step(None, &good(k), 0.001), b.step(None, &good(k), 0.001));
        assert_eq!(oa.forces, ob.forces, "tick {k}");
        assert_eq!(oa.voltages, ob.voltages);
        assert_eq!(oa.status.slip, ob.status.slip);
        assert_eq!(oa.status.pose, ob.status.pose);
    }
}

/// The example: a negative wheel-speed limit used to drive backwards; now it is an error.
#[test]
fn negative_limit_is_an_error_not_a_reversal() {
    let mut c = config();
    c.limits.max_wheel_speed = -4.0;
    assert!(Controller::new(small_size_robot().unwrap(), c).is_err());
    let mut c = config();
    c.limits.max_acceleration = -4.0;
    assert!(Controller::new(small_size_robot().unwrap(), c).is_err());
    let mut c = config();
    c.translation.kp = -25.0;
    assert!(Controller::new(small_size_robot().unwrap(), c).is_err());
}

proptest! {
    /// Any finite input gives a finite output of norm at most the limit, in f32 and f64;
    /// an error far beyond the limit saturates at the limit (not 0, as an overflowing norm
    /// once made it).
    #[test]
    fn pid_saturates_for_any_finite_input(
        e in prop_oneof![-1e3f64..1e3, -1e20f64..1e20, -3e38f64..3e38],
        m in prop_oneof![-1e3f64..1e3, -3e38f64..3e38],
        dt in 1e-5f64..0.1,
    ) {
        let cfg = PidConfig::pi_with_time_constant(0.04f32, 8.0).unwrap();
        let mut pid = Pid::<f32, 2>::new(cfg);
        for _ in 0..3 {
            let out = pid.update(&Vector2::new(e as f32, 0.0), &Vector2::new(m as f32, m as f32), dt as f32);
            prop_assert!(out.iter().all(|x| x.is_finite()));
            prop_assert!(out.norm() <= 8.0 * (1.0 + 1e-6), "{}", out.norm());
        }
        let cfg = PidConfig::pi_with_time_constant(0.04f64, 8.0).unwrap();
        let mut pid = Pid::<f64, 1>::new(cfg);
        let out = pid.update(&Vector1::new(e), &Vector1::new(0.0), dt);
        prop_assert!(out.x.is_finite() && out.x.abs() <= 8.0 * (1.0 + 1e-12));
        if e.abs() > 1e3 {
            prop_assert!((out.x.abs() - 8.0).abs() < 1e-9, "saturated at {} for {e}", out.x);
        }
    }
}

#[test]
fn pid_with_an_error_of_1e20_gives_its_limit() {
    let mut pid = Pid::<f32, 2>::new(PidConfig::pi_with_time_constant(0.04, 8.0).unwrap());
    let out = pid.update(&Vector2::new(1e20, 0.0), &Vector2::zeros(), 0.001);
    assert!((out.x - 8.0).abs() < 1e-5 && out.y == 0.0, "{out}");
}

/// A sample whose integral increment overflows (an error of 6e38 in f32; a `dt` of 1e300 in
/// f64) saturates the output and integrates nothing: the next, ordinary updates give what
/// a fresh loop gives (an overflowed increment times a zero fraction once made the
/// integral NaN for good).
#[test]
fn pid_forgets_an_overflowing_sample() {
    let cfg = PidConfig::pi_with_time_constant(0.04f32, 8.0).unwrap();
    let (mut pid, mut fresh) = (Pid::<f32, 1>::new(cfg), Pid::<f32, 1>::new(cfg));
    let out = pid.update(&Vector1::new(3e38), &Vector1::new(-3e38), 0.001);
    assert!((out.x - 8.0).abs() < 1e-5, "{out}");
    for e in [0.1f32, -0.3, 0.05] {
        let (a, b) = (
            pid.update(&Vector1::new(e), &Vector1::zeros(), 0.001),
            fresh.update(&Vector1::new(e), &Vector1::zeros(), 0.001),
        );
        assert_eq!(a, b, "error {e}");
    }
    // Without a limit (`f32::MAX`, whose square overflows): the same.
    let cfg = PidConfig::pi_with_time_constant(0.04f32, f32::MAX).unwrap();
    let (mut pid, mut fresh) = (Pid::<f32, 1>::new(cfg), Pid::<f32, 1>::new(cfg));
    let out = pid.update(&Vector1::new(3e38), &Vector1::zeros(), 1.0);
    assert!(out.x.is_finite(), "{out}");
    for e in [0.1f32, -0.3, 0.05] {
        let (a, b) = (
            pid.update(&Vector1::new(e), &Vector1::zeros(), 0.001),
            fresh.update(&Vector1::new(e), &Vector1::zeros(), 0.001),
        );
        assert_eq!(a, b, "error {e}, no limit");
    }
    // A limit of 1e200 (its square overflows) and a finite increment beyond it: the integral
    // stays within the limit.
    let cfg = PidConfig::pi_with_time_constant(0.04f64, 1e200).unwrap();
    let mut pid = Pid::<f64, 2>::new(cfg);
    let _ = pid.update(&Vector2::new(1.0, -2.0), &Vector2::zeros(), 1e300);
    let out = pid.update(&Vector2::zeros(), &Vector2::zeros(), 0.001);
    assert!(out.x.hypot(out.y) <= 1e200 * (1.0 + 1e-12), "{out}"); // (norm() would square)
    let cfg = PidConfig::pi_with_time_constant(0.04f64, 8.0).unwrap();
    let (mut pid, mut fresh) = (Pid::<f64, 2>::new(cfg), Pid::<f64, 2>::new(cfg));
    let out = pid.update(&Vector2::new(1.0, -2.0), &Vector2::zeros(), 1e300);
    assert!((out.norm() - 8.0).abs() < 1e-9, "{out}");
    for e in [0.1, -0.3, 0.05] {
        let v = Vector2::new(e, 2.0 * e);
        assert_eq!(pid.update(&v, &Vector2::zeros(), 0.001), fresh.update(&v, &Vector2::zeros(), 0.001), "error {e}");
    }
}

/// Rollers at `gamma` pass only `cos(gamma)` of the contact's friction along the drive
/// direction: mecanum wheels' traction limits are `mu N / sqrt 2`, omni wheels' `mu N`.
#[test]
fn traction_limits_follow_the_roller_angle() {
    use omni_core::Layout;
    use omni_core::traction::{normal_loads, traction_limits};
    let a = omni_core::Acceleration::new(1.5, -0.5, 0.0);
    let mecanum = Layout::<f64, 4>::mecanum(0.12, 0.1).unwrap();
    let omni = Layout::<f64, 4>::symmetric4(0.5, 0.1).unwrap();
    for (layout, share) in [(mecanum, std::f64::consts::FRAC_1_SQRT_2), (omni, 1.0)] {
        let loads = normal_loads(&layout, 4.0, 0.05, &a).unwrap();
        let limits = traction_limits(&layout, 4.0, 0.05, 0.7, &a).unwrap();
        for k in 0..4 {
            assert!((limits[k] - 0.7 * loads[k] * share).abs() < 1e-12, "{k}: {} vs {}", limits[k], loads[k]);
        }
    }
}

/// Steady turning needs the centripetal force of the body only: with wheel inertia the
/// forces fed forward give `D^T f = M (omega x v)`, not `(M + j D^T D)(omega x v)`, which
/// for the preset robot at vx = 1 m/s, omega = 2 rad/s is 10.6 % more.
#[test]
fn turning_feedforward_excludes_the_wheels() {
    let robot = small_size_robot::<f64>().unwrap();
    let twist = Twist::new(1.0, 0.0, 2.0);
    let a = robot.acceleration_for(&omni_core::Acceleration::zero(), &twist);
    let f = robot.forces(&a);
    let generalised = robot.layout().velocity_coupling().transpose() * f;
    let m = robot.mass();
    let want = nalgebra::Vector3::new(-2.0 * 0.0 * m, 2.0 * 1.0 * m, 0.0);
    assert!((generalised - want).norm() < 1e-12, "{generalised} vs {want}");
    // The old feed-forward (C+ applied to omega x v) asked for more.
    let old =
        robot.layout().velocity_coupling().transpose() * robot.forces(&omni_core::Acceleration::new(0.0, 2.0, 0.0));
    let excess = old.y / want.y - 1.0;
    assert!((excess - 0.106).abs() < 0.001, "{excess}");
}
