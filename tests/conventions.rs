//! Frames, signs and wheel orders: the project's promise that they cannot be confused.
//! Also the typed errors of every constructor.

use approx::assert_relative_eq;
use nalgebra::{Vector3, Vector4};
use omni::{Error, Layout, Robot, Twist, Wheel};

/// Mecanum wheel speeds equal WPILib's MecanumDriveKinematics (wheels FL, FR, RL, RR at
/// (+-l, +-w)): FL = vx - vy - (l+w) w, FR = vx + vy + (l+w) w, RL = vx + vy - (l+w) w,
/// RR = vx - vy + (l+w) w.
#[test]
fn mecanum_matches_wpilib() {
    let (l, w) = (0.3, 0.25);
    let layout = Layout::<f64, 4>::mecanum(l, w).unwrap();
    for (vx, vy, om) in [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.7, -0.4, 2.1)] {
        let s = layout.wheel_speeds(&Twist::new(vx, vy, om));
        let k = l + w;
        let wpilib = Vector4::new(vx - vy - k * om, vx + vy + k * om, vx + vy - k * om, vx - vy + k * om);
        assert_relative_eq!(s, wpilib, epsilon = 1e-12);
        assert_relative_eq!(layout.twist(&s).to_vector(), Vector3::new(vx, vy, om), epsilon = 1e-12);
    }
    // Mecanum has one kernel direction too: FL + FR - RL - RR (front against rear).
    let g = layout.kernel_vector(0).unwrap();
    assert_relative_eq!(g, Vector4::new(1.0, 1.0, -1.0, -1.0) / 2.0, epsilon = 1e-12);
}

/// A counter-clockwise turn drives every wheel of a radial robot positively.
#[test]
fn rotation_is_counter_clockwise_positive() {
    let kiwi = Layout::<f64, 3>::regular(0.1, 0.0).unwrap();
    let s = kiwi.wheel_speeds(&Twist::new(0.0, 0.0, 1.0));
    assert_relative_eq!(s, Vector3::new(0.1, 0.1, 0.1), epsilon = 1e-12);
    // Wheel 0 sits at the front (x axis) and drives to the left (+y).
    let s = kiwi.wheel_speeds(&Twist::new(0.0, 1.0, 0.0));
    assert_relative_eq!(s[0], 1.0, epsilon = 1e-12);
    let left = Layout::<f64, 4>::symmetric4(0.5, 0.08).unwrap().wheel_speeds(&Twist::new(0.0, 1.0, 0.0));
    assert!(left[0] > 0.0 && left[1] > 0.0 && left[2] < 0.0 && left[3] < 0.0);
}

#[test]
fn wheel_positions_of_the_presets() {
    let l = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.08).unwrap();
    let p: Vec<(f64, f64)> = l.wheels().iter().map(|w| (w.position.x, w.position.y)).collect();
    // 1 front-right, 2 front-left, 3 rear-left, 4 rear-right.
    assert!(p[0].0 > 0.0 && p[0].1 < 0.0);
    assert!(p[1].0 > 0.0 && p[1].1 > 0.0);
    assert!(p[2].0 < 0.0 && p[2].1 > 0.0);
    assert!(p[3].0 < 0.0 && p[3].1 < 0.0);
    assert_relative_eq!(l.radius(), 0.08);
}

#[test]
fn rank_deficient_layouts_are_rejected() {
    // All motor axes parallel: phi = 0 (every wheel drives forward/backward only... sideways impossible).
    assert_eq!(Layout::<f64, 4>::symmetric4(0.0, 0.08).unwrap_err(), Error::RankDeficient);
    assert_eq!(Layout::<f64, 4>::symmetric4(core::f64::consts::FRAC_PI_2, 0.08).unwrap_err(), Error::RankDeficient);
    // Two axis directions only.
    let a = [0.0, 0.0, core::f64::consts::FRAC_PI_2, core::f64::consts::FRAC_PI_2 + 1e-12];
    let err = Layout::<f64, 4>::radial(a, [0.1; 4], [0.0; 4]).unwrap_err();
    assert_eq!(err, Error::RankDeficient);
    // Nearly parallel: rejected by the conditioning tolerance, with a message.
    let err = Layout::<f32, 4>::symmetric4(1e-4, 0.08).unwrap_err();
    assert!(err.to_string().contains("three different axis directions"));
}

#[test]
fn bad_numbers_are_rejected() {
    assert_eq!(
        Layout::<f64, 4>::symmetric4(f64::NAN, 0.08).unwrap_err(),
        Error::NonFinite { what: "phi", wheel: None }
    );
    assert_eq!(
        Layout::<f64, 4>::symmetric4(0.5, -1.0).unwrap_err(),
        Error::NonPositive { what: "robot radius", wheel: None }
    );
    assert_eq!(
        Layout::<f64, 4>::mecanum(0.0, 0.2).unwrap_err(),
        Error::NonPositive { what: "half_length", wheel: None }
    );
    let w = Wheel::new(0.1, 0.0, 1.0, 0.0);
    let bad = Wheel::new(0.0, 0.1, 0.0, 1.5); // 86 degrees
    assert_eq!(Layout::from_wheels([w, w, bad]).unwrap_err(), Error::RollerAngle { wheel: 2 });
    let inf = Wheel::new(f64::INFINITY, 0.0, 1.0, 0.0);
    assert!(matches!(Layout::from_wheels([w, w, inf]).unwrap_err(), Error::NonFinite { .. }));
    // Found by fuzzing: a 1e123 m wide mecanum robot of 1e308 kg gave infinite forces.
    let far = Wheel::new(0.0, 2e3, 0.0, 0.0);
    assert!(matches!(
        Layout::from_wheels([w, w, far]).unwrap_err(),
        Error::OutOfRange { what: "wheel position", wheel: Some(2), .. }
    ));
    assert!(matches!(Layout::<f64, 4>::mecanum(0.1, 1.9e123).unwrap_err(), Error::OutOfRange { .. }));
    assert!(matches!(
        Layout::<f64, 3>::regular(1e-5, 0.0).unwrap_err(),
        Error::OutOfRange { what: "robot radius", .. }
    ));
    let l = Layout::<f64, 3>::regular(0.1, 0.0).unwrap();
    assert!(matches!(Robot::with_alpha(l.clone(), 1e308, 0.5).unwrap_err(), Error::OutOfRange { what: "mass", .. }));
    assert!(matches!(Robot::with_inertia(l, 2.5, 1e20).unwrap_err(), Error::OutOfRange { what: "inertia", .. }));
    let l = Layout::<f64, 3>::regular(0.1, 0.0).unwrap();
    assert_eq!(Robot::with_alpha(l.clone(), 2.5, 0.0).unwrap_err(), Error::NonPositive { what: "alpha", wheel: None });
    assert_eq!(
        Robot::with_inertia(l.clone(), f64::NAN, 1.0).unwrap_err(),
        Error::NonFinite { what: "mass", wheel: None }
    );
    assert!(l.effective_motors(f64::NAN).is_err());
    assert!(l.top_speed(0.0, 0.0).is_err());
    assert!(!l.is_consistent(&Vector3::new(f64::NAN, 0.0, 0.0), 1.0));
    // Every error is a core::error::Error with a message.
    let e: &dyn core::error::Error = &Error::RankDeficient;
    assert!(!e.to_string().is_empty());
}

#[test]
fn alpha_round_trips() {
    let l = Layout::<f64, 4>::symmetric4(0.5, 0.08).unwrap();
    let r = Robot::with_alpha(l, 2.5, 0.5).unwrap();
    assert_relative_eq!(r.inertia(), 0.5 * 2.5 * 0.08 * 0.08);
    assert_relative_eq!(r.alpha(), 0.5, epsilon = 1e-12);
}

/// ROS 2's `omni_wheel_drive_controller` (ros2_controllers) commands wheel `i` at
/// `(sin(th_i) vx - cos(th_i) vy - R omega) / r` rad/s with `th_i = wheel_offset + 2 pi i / n`:
/// the same wheels as our `Layout::regular(R, wheel_offset)`, turning the other way.
/// So our rim speed is `-r` times its wheel velocity (docs/CONVENTIONS.md).
#[test]
fn ros2_omni_wheel_drive_controller_mapping() {
    let (big_r, r, offset) = (0.2, 0.05, 0.3);
    let layout = Layout::<f64, 4>::regular(big_r, offset).unwrap();
    let (vx, vy, om) = (0.4, -0.3, 1.1);
    let ours = layout.wheel_speeds(&Twist::new(vx, vy, om));
    for (i, s) in ours.iter().enumerate() {
        let th = offset + core::f64::consts::TAU * i as f64 / 4.0;
        let ros = (th.sin() * vx - th.cos() * vy - om * big_r) / r;
        assert_relative_eq!(*s, -r * ros, epsilon = 1e-12);
    }
}

/// ROS 2's `mecanum_drive_controller` uses the same formulas as WPILib, in rad/s and in the
/// order FL, FR, RR, RL: our wheels 2 and 3 (RL, RR) swap places.
#[test]
fn ros2_mecanum_drive_controller_mapping() {
    let (l, w, r) = (0.3, 0.25, 0.05);
    let layout = Layout::<f64, 4>::mecanum(l, w).unwrap();
    let (vx, vy, om) = (0.4, -0.3, 1.1);
    let ours = layout.wheel_speeds(&Twist::new(vx, vy, om));
    let k = l + w;
    let ros = [(vx - vy - k * om) / r, (vx + vy + k * om) / r, (vx - vy + k * om) / r, (vx + vy - k * om) / r];
    let ros_order = [0usize, 1, 3, 2]; // ROS index j holds our wheel ros_order[j]
    for (j, &ours_index) in ros_order.iter().enumerate() {
        assert_relative_eq!(ours[ours_index], r * ros[j], epsilon = 1e-12);
    }
}
