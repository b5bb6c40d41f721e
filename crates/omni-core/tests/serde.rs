//! Feature `serde`: every configuration, command, measurement, output and status type
//! survives a round trip through a self-describing format (JSON) and a compact binary one
//! (postcard, what firmware stores in flash), bit for bit, in f32 and f64; and a stored
//! configuration that is out of range fails to load, with the field (and wheel) named.

use core::fmt::Debug;

use nalgebra::{SVector, Vector2};
use omni_core::calibration::CalibrationConfig;
use omni_core::controller::LoadTransfer;
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::wiring::WiringTestConfig;
use omni_core::{
    Acceleration, AllocationMode, Allocator, Command, ControlMode, Controller, ControllerConfig, DcMotor, Faults,
    Frame, Measurements, MotionLimits, MotorMonitorConfig, Output, PidConfig, Plausibility, Pose, Priority, Real,
    SlipConfig, Twist, Wheel,
};
use omni_core::{EstimatorConfig, PoseFix};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// JSON and postcard both give back exactly `value`.
fn round_trip<V: Serialize + DeserializeOwned + PartialEq + Debug>(value: &V) {
    let json = serde_json::to_string(value).unwrap();
    let back: V = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}: {json}"));
    assert_eq!(&back, value, "JSON: {json}");
    let bytes = postcard::to_allocvec(value).unwrap();
    let back: V = postcard::from_bytes(&bytes).unwrap();
    assert_eq!(&back, value, "postcard ({} bytes)", bytes.len());
}

/// The preset configuration, with every optional part present and no field at a default
/// that would hide a swapped pair.
fn config<T: Real>() -> ControllerConfig<T, 4> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let robot = small_size_robot::<T>().unwrap();
    let mut config = small_size_controller(&robot).unwrap();
    config.mode = ControlMode::PerWheel;
    config.allocation = AllocationMode::LeastPeak;
    config.limits.max_jerk = Some(c(250.0));
    config.limits.priority = Priority::Rotation;
    config.load_transfer = Some(LoadTransfer { mu: c(0.8), com_height: c(0.04) });
    config.motors[2].inverted = true;
    config.rotation_every = 2;
    config.gyro_weight = c(0.25);
    config
}

/// A few steps of the preset controller with a slipping wheel and a field command, so that
/// the status has a slip level, a pose and a motor monitor report.
fn outputs<T: Real>() -> Vec<Output<T, 4>> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let robot = small_size_robot::<T>().unwrap();
    let config = small_size_controller(&robot).unwrap();
    let mut controller = Controller::new(robot.clone(), config).unwrap();
    let mut out = Vec::new();
    for k in 0..40 {
        let twist = Twist::new(c(0.5), c(0.2), c(1.0));
        let mut speeds = robot.layout().wheel_speeds(&Twist::new(c(0.01 * k as f64), c(0.0), c(0.0)));
        speeds[0] += c(0.05);
        let m = Measurements { wheel_speeds: speeds, gyro_rate: Some(c(0.1)) };
        let cmd = (k % 10 == 0).then(|| Command::field(twist));
        out.push(controller.step(cmd, &m, c(0.001)));
    }
    // And a rejected sample: the safe output.
    let m = Measurements { wheel_speeds: SVector::from_element(c(1e6)), gyro_rate: None };
    out.push(controller.step(None, &m, c(0.001)));
    out
}

fn round_trips<T: Real + Serialize + DeserializeOwned>() {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let config = config::<T>();
    round_trip(&config);
    round_trip(&config.translation);
    round_trip(&config.limits);
    round_trip(&config.slip);
    round_trip(&config.motors);
    round_trip(&config.motors[2]);
    round_trip(&config.plausibility);
    round_trip(&config.motor_monitor);
    round_trip(&config.load_transfer);
    round_trip(&Command::body(Twist::new(c(1.0), c(-0.5), c(2.0))));
    round_trip(&Command {
        twist: Twist::new(c(0.25), c(0.0), c(-1.0)),
        frame: Frame::Field,
        center_of_rotation: Vector2::new(c(0.1), c(-0.05)),
    });
    round_trip(&Measurements::<T, 4> { wheel_speeds: SVector::from_fn(|k, _| c(k as f64 - 1.5)), gyro_rate: None });
    round_trip(&Measurements::<T, 4> { wheel_speeds: SVector::zeros(), gyro_rate: Some(c(-3.0)) });
    let outs = outputs::<T>();
    assert!(outs.iter().any(|o| o.status.motor.is_some()), "no motor monitor status to test");
    assert!(outs.iter().any(|o| o.status.slip.level > T::zero()), "no slip level to test");
    assert!(outs.last().unwrap().brake, "the last sample should be rejected");
    for o in &outs {
        round_trip(o);
        round_trip(&o.status);
    }
    round_trip(&Faults::INVALID_SAMPLE);
    round_trip(&(Faults::DEGRADED | Faults::MOTOR_FAILED));
    round_trip(&Pose { x: c(1.0), y: c(-2.0), heading: c(0.5) });
    let robot = small_size_robot::<T>().unwrap();
    let a = Allocator::new(&robot).allocate(
        &Acceleration::new(c(1.0), c(0.5), c(3.0)),
        &SVector::from_element(c(2.0)),
        AllocationMode::LeastEnergy,
    );
    round_trip(&a);
    round_trip(&Wheel::radial(c(0.3), c(0.08), c(0.0)));
    round_trip(&EstimatorConfig::<T>::default());
    round_trip(&PoseFix {
        pose: Pose { x: c(0.5), y: c(0.25), heading: c(-1.0) },
        age: c(0.03),
        position_std: c(0.002),
        heading_std: c(0.01),
    });
    round_trip(&CalibrationConfig::<T>::default());
    round_trip(&WiringTestConfig { voltage: c(3.0), push: c(0.3), rest: c(0.3), gyro_weight: c(0.08) });
}

#[test]
fn every_type_round_trips_in_f32() {
    round_trips::<f32>();
}

#[test]
fn every_type_round_trips_in_f64() {
    round_trips::<f64>();
}

#[test]
fn a_deserialised_controller_config_builds_the_same_controller() {
    let config = config::<f32>();
    let bytes = postcard::to_allocvec(&config).unwrap();
    let back: ControllerConfig<f32, 4> = postcard::from_bytes(&bytes).unwrap();
    let robot = small_size_robot::<f32>().unwrap();
    let mut a = Controller::new(robot.clone(), config).unwrap();
    let mut b = Controller::new(robot.clone(), back).unwrap();
    let m = Measurements { wheel_speeds: robot.layout().wheel_speeds(&Twist::new(0.2, 0.0, 0.0)), gyro_rate: None };
    let cmd = Some(Command::body(Twist::new(1.0, 0.0, 0.0)));
    assert_eq!(a.step(cmd, &m, 0.001), b.step(cmd, &m, 0.001));
}

/// The JSON of the preset configuration with one field replaced.
fn json_with(path: &[&str], value: serde_json::Value) -> String {
    let mut v = serde_json::to_value(config::<f64>()).unwrap();
    let mut at = &mut v;
    for key in path {
        at = match key.parse::<usize>() {
            Ok(i) => &mut at[i],
            Err(_) => &mut at[*key],
        };
    }
    *at = value;
    v.to_string()
}

#[test]
fn an_out_of_range_configuration_fails_to_load_and_names_the_field() {
    let cases: &[(&[&str], serde_json::Value, &str)] = &[
        (&["limits", "max_wheel_speed"], (-4.0).into(), "limits.max_wheel_speed must be strictly positive"),
        (&["translation", "kp"], (-1.0).into(), "translation.kp"),
        (&["rotation", "output_limit"], 0.0.into(), "rotation.output_limit"),
        (&["motors", "2", "resistance"], (-0.9).into(), "wheel 2: motor.resistance must be strictly positive"),
        (&["motors", "1", "efficiency"], 1.5.into(), "wheel 1: motor.efficiency"),
        (&["traction_limits", "3"], (-1.0).into(), "wheel 3: traction_limits"),
        (&["slip", "traction_derate"], 0.0.into(), "slip.traction_derate"),
        (&["plausibility", "max_dt"], (-0.1).into(), "plausibility.max_dt"),
        (&["motor_monitor", "min_share"], 2.0.into(), "motor_monitor.min_share"),
        (&["load_transfer", "mu"], (-0.5).into(), "load_transfer.mu"),
        (&["gyro_weight"], 1.5.into(), "gyro_weight"),
        (&["command_timeout"], 0.0.into(), "command_timeout"),
        (&["translation_every"], 0.into(), "translation_every"),
    ];
    // Three motors for four wheels.
    let mut v = serde_json::to_value(config::<f64>()).unwrap();
    v["motors"].as_array_mut().unwrap().pop();
    let err = serde_json::from_value::<ControllerConfig<f64, 4>>(v).unwrap_err().to_string();
    assert!(err.contains("invalid length 3, expected an array of 4 elements"), "{err}");
    for (path, value, want) in cases {
        let json = json_with(path, value.clone());
        let err = serde_json::from_str::<ControllerConfig<f64, 4>>(&json).unwrap_err().to_string();
        assert!(err.contains(want), "{path:?} = {value}: {err:?} does not say {want:?}");
    }
    // The untouched configuration loads.
    let json = serde_json::to_string(&config::<f64>()).unwrap();
    assert_eq!(serde_json::from_str::<ControllerConfig<f64, 4>>(&json).unwrap(), config::<f64>());
}

#[test]
fn an_out_of_range_part_fails_to_load_on_its_own() {
    let c = config::<f32>();
    let bad_pid = PidConfig { kp: -1.0, ..c.translation };
    let bad_limits = MotionLimits { max_wheel_speed: -4.0, ..c.limits };
    let bad_slip = SlipConfig { debounce_on: 0, ..c.slip };
    let bad_motor = DcMotor { efficiency: 0.0, ..c.motors[0] };
    let bad_plausibility = Plausibility { max_gyro_rate: 0.0, ..c.plausibility };
    let bad_monitor = MotorMonitorConfig { window: -1.0, ..MotorMonitorConfig::default() };
    fn rejected<V: Serialize + DeserializeOwned + Debug>(v: &V, want: &str) {
        let bytes = postcard::to_allocvec(v).unwrap();
        let err = postcard::from_bytes::<V>(&bytes).unwrap_err();
        // postcard's errors carry no message; JSON's do.
        let _ = err;
        let json = serde_json::to_string(v).unwrap();
        let err = serde_json::from_str::<V>(&json).unwrap_err().to_string();
        assert!(err.contains(want), "{v:?}: {err:?} does not say {want:?}");
    }
    rejected(&bad_pid, "kp");
    rejected(&bad_limits, "limits.max_wheel_speed");
    rejected(&bad_slip, "slip.debounce_on");
    rejected(&bad_motor, "motor.efficiency");
    rejected(&bad_plausibility, "plausibility.max_gyro_rate");
    rejected(&bad_monitor, "motor_monitor.window");
    rejected(&EstimatorConfig { fix_gate: -1.0, ..EstimatorConfig::<f32>::default() }, "estimator.fix_gate");
    rejected(&CalibrationConfig { memory: 0.5, ..CalibrationConfig::default() }, "calibration.memory");
    rejected(&WiringTestConfig { voltage: 3.0, push: 0.0, rest: 0.3, gyro_weight: 0.08 }, "wiring.push");
    // A whole configuration with one bad motor, in postcard as firmware would store it.
    let mut bad = c;
    bad.motors[3].current_limit = -8.0;
    let bytes = postcard::to_allocvec(&bad).unwrap();
    assert!(postcard::from_bytes::<ControllerConfig<f32, 4>>(&bytes).is_err());
}

#[test]
fn the_json_names_the_fields_as_the_rust_types_do() {
    let json = serde_json::to_value(config::<f64>()).unwrap();
    assert_eq!(json["mode"], "per_wheel");
    assert_eq!(json["allocation"], "least_peak");
    assert_eq!(json["limits"]["priority"], "rotation");
    assert_eq!(json["motors"].as_array().unwrap().len(), 4);
    assert_eq!(json["motors"][2]["inverted"], true);
    assert_eq!(json["traction_limits"].as_array().unwrap().len(), 4);
    let faults = serde_json::to_value(Faults::INVALID_SAMPLE | Faults::COMMAND_TIMEOUT).unwrap();
    assert_eq!(faults, 5);
}

/// postcard's errors carry no message ("Serde Deserialization Error"), so a stored
/// configuration is read as an `UncheckedConfig` and validated after: the error names the
/// field and the wheel, as the direct constructors do.
#[test]
fn a_stored_configuration_names_its_bad_field_through_unchecked_config() {
    let mut bad = config::<f32>();
    bad.motors[3].current_limit = -8.0;
    let bytes = postcard::to_allocvec(&bad).unwrap();
    let direct = postcard::from_bytes::<ControllerConfig<f32, 4>>(&bytes).unwrap_err().to_string();
    assert!(!direct.contains("current_limit"), "{direct}");
    let stored: omni_core::UncheckedConfig<f32, 4> = postcard::from_bytes(&bytes).unwrap();
    assert_eq!(stored.validate().unwrap_err().to_string(), "wheel 3: motor.current_limit must be strictly positive");
    // A good one validates to exactly what was stored.
    let good = config::<f32>();
    let stored: omni_core::UncheckedConfig<f32, 4> =
        postcard::from_bytes(&postcard::to_allocvec(&good).unwrap()).unwrap();
    assert_eq!(stored.validate().unwrap(), good);
}

/// A jerk limit of NaN would be written as JSON `null`, which reads back as "no jerk limit":
/// it is refused on write instead.
#[test]
fn a_non_finite_jerk_limit_is_not_serialised() {
    for v in [f64::NAN, f64::INFINITY] {
        let mut c = config::<f64>();
        c.limits.max_jerk = Some(v);
        let err = serde_json::to_string(&c).unwrap_err().to_string();
        assert!(err.contains("non-finite"), "{err}");
        assert!(serde_json::to_string(&c.limits).is_err());
    }
    let mut c = config::<f64>();
    c.limits.max_jerk = None;
    let back: ControllerConfig<f64, 4> = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
    assert_eq!(back.limits.max_jerk, None);
}

/// A pose estimator's snapshot (state, covariance, heading, the history for late fixes)
/// survives postcard bit for bit: restored into a fresh estimator of the same layout it is
/// the same estimator, and both go on alike, a late fix included (which replays the stored
/// history). A snapshot with a NaN in its state is refused and changes nothing.
#[test]
fn a_pose_estimator_snapshot_restores_the_same_estimator() {
    use omni_core::estimation::{EstimatorSnapshot, PoseEstimator};
    let robot = small_size_robot::<f64>().unwrap();
    let layout = robot.layout();
    let cfg = EstimatorConfig::<f64>::default();
    let fresh =
        || PoseEstimator::<f64, 4, 64>::new(layout, cfg, Pose { x: 0.1, y: -0.2, heading: 0.3 }, 0.01, 0.02).unwrap();
    let mut est = fresh();
    let speeds = SVector::<f64, 4>::new(0.3, -0.25, -0.3, 0.28);
    let residual = layout.slip_residual(&speeds);
    for k in 0..100 {
        let m = if k == 40 { SVector::from([0.3, f64::NAN, -0.3, 0.28]) } else { speeds };
        est.update(&m, &residual, (k % 3 != 0).then_some(0.4), 0.001);
        if k == 70 {
            assert!(est.fuse_pose(&PoseFix {
                pose: Pose { x: 0.12, y: -0.19, heading: 0.31 },
                age: 0.02,
                position_std: 0.002,
                heading_std: 0.01
            }));
        }
    }
    let bytes = postcard::to_allocvec(&est.snapshot()).unwrap();
    let snapshot: EstimatorSnapshot<f64, 4, 64> = postcard::from_bytes(&bytes).unwrap();
    // Bit for bit (`==` is false for the NaN that the dropped wheel left in the history).
    let bits = |e: &PoseEstimator<f64, 4, 64>| postcard::to_allocvec(&e.snapshot()).unwrap();
    let mut twin = fresh();
    assert_ne!(bits(&twin), bits(&est));
    twin.restore(&snapshot).unwrap();
    assert_eq!(bits(&twin), bits(&est));
    let late =
        PoseFix { pose: Pose { x: 0.13, y: -0.18, heading: 0.32 }, age: 0.03, position_std: 0.002, heading_std: 0.01 };
    for e in [&mut est, &mut twin] {
        e.update(&speeds, &residual, Some(0.4), 0.001);
        assert!(e.fuse_pose(&late));
    }
    assert_eq!(bits(&twin), bits(&est));
    assert_eq!(twin.estimate(), est.estimate());
    // The first state coordinate (x) made NaN in the bytes: refused, nothing changed.
    let x = est.snapshot();
    let bytes = postcard::to_allocvec(&x).unwrap();
    let pattern = est.estimate().pose.x.to_le_bytes();
    let at = bytes.windows(8).position(|w| w == pattern).expect("x is in the bytes");
    let mut bad = bytes.clone();
    bad[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let bad: EstimatorSnapshot<f64, 4, 64> = postcard::from_bytes(&bad).unwrap();
    let before = bits(&twin);
    let err = twin.restore(&bad).unwrap_err();
    assert!(format!("{err}").contains("snapshot.state"), "{err}");
    assert_eq!(bits(&twin), before);
}

/// A snapshot that could not come from an estimator is refused, naming the part, and the
/// estimator is unchanged: a negative variance, a correlation beyond 1, an asymmetric
/// covariance, a variance or a coordinate beyond 1e9, a heading angle that its unit vector
/// contradicts (each made by editing the snapshot's JSON).
#[test]
fn a_pose_estimator_refuses_a_snapshot_no_estimator_could_hold() {
    use omni_core::estimation::{EstimatorSnapshot, PoseEstimator};
    let robot = small_size_robot::<f64>().unwrap();
    let layout = robot.layout();
    let cfg = EstimatorConfig::<f64>::default();
    let mut est =
        PoseEstimator::<f64, 4, 8>::new(layout, cfg, Pose { x: 0.1, y: -0.2, heading: 0.3 }, 0.01, 0.02).unwrap();
    let speeds = SVector::<f64, 4>::new(0.3, -0.25, -0.3, 0.28);
    for _ in 0..20 {
        est.update(&speeds, &layout.slip_residual(&speeds), Some(0.4), 0.001);
    }
    let good = serde_json::to_value(est.snapshot()).unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        f(&mut v);
        serde_json::from_value::<EstimatorSnapshot<f64, 4, 8>>(v).unwrap()
    };
    // The covariance is stored column by column, 7 x 7.
    let set_p = |v: &mut serde_json::Value, i: usize, j: usize, x: f64| {
        let p = v["p"].as_array_mut().unwrap();
        let flat = if p.len() == 49 { &mut p[j * 7 + i] } else { &mut p[j].as_array_mut().unwrap()[i] };
        *flat = serde_json::json!(x);
    };
    let p00 = est.estimate().pose_covariance[(0, 0)];
    let cases: Vec<(&str, EstimatorSnapshot<f64, 4, 8>, &str)> = vec![
        ("negative variance", edit(&|v| set_p(v, 0, 0, -1.0)), "snapshot.covariance"),
        ("huge variance", edit(&|v| set_p(v, 1, 1, 1e300)), "snapshot.covariance"),
        (
            "correlation beyond 1",
            edit(&|v| {
                set_p(v, 0, 1, 0.5);
                set_p(v, 1, 0, 0.5)
            }),
            "snapshot.covariance",
        ),
        ("asymmetric", edit(&|v| set_p(v, 0, 1, 0.5 * p00)), "snapshot.covariance"),
        ("huge state", edit(&|v| v["x"].as_array_mut().unwrap()[0] = serde_json::json!(1e12)), "snapshot.state"),
        ("angle against its vector", edit(&|v| v["heading"]["angle"] = serde_json::json!(1.3)), "snapshot.heading"),
    ];
    let before = postcard::to_allocvec(&est.snapshot()).unwrap();
    for (name, snapshot, part) in cases {
        let err = est.restore(&snapshot).unwrap_err();
        assert!(format!("{err}").contains(part), "{name}: {err}");
        assert_eq!(postcard::to_allocvec(&est.snapshot()).unwrap(), before, "{name} changed the estimator");
    }
    // The unedited one is taken.
    est.restore(&serde_json::from_value(good).unwrap()).unwrap();
    assert_eq!(postcard::to_allocvec(&est.snapshot()).unwrap(), before);
}
