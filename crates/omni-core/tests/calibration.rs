//! The wheel-geometry calibration against exact data: rim speeds generated from a layout
//! whose wheels have other radii and drive angles (the truth built with `Layout::from_wheels`,
//! not with the calibration's own row formulas), fed with the true twists, give back the
//! truth to rounding for omni and mecanum layouts; and `ReferenceWindow` recovers a rigid
//! motion's body twist and the wheels' mean speeds from late, lost pose frames.

use nalgebra::SVector;
use omni_core::calibration::{CalibrationConfig, ReferenceWindow, WheelCalibration};
use omni_core::odometry::{Pose, se2_displacement};
use omni_core::{Layout, Twist, Wheel};
use proptest::prelude::*;

/// The plant's layout: each wheel's drive direction turned by `angle[k]` rad.
fn turned<const N: usize>(layout: &Layout<f64, N>, angle: &[f64; N]) -> Layout<f64, N> {
    let mut wheels: [Wheel<f64>; N] = *layout.wheels();
    for (w, a) in wheels.iter_mut().zip(angle) {
        w.drive_angle += a;
    }
    Layout::from_wheels(wheels).unwrap()
}

/// Calibrates from exact rim speeds for `twists` after a drive in eight directions (each
/// with a turn) that moves every wheel along and across its drive direction.
fn check<const N: usize>(nominal: Layout<f64, N>, scale: [f64; N], angle: [f64; N], twists: &[Twist<f64>]) {
    let truth = turned(&nominal, &angle);
    // Exact data: a noise of 1 um/s makes the prior's pull (towards nominal) negligible.
    let config = CalibrationConfig { memory: 1e12, noise: 1e-6, ..CalibrationConfig::default() };
    let mut cal = WheelCalibration::new(&nominal, config).unwrap();
    let drive = (0..8).map(|k| {
        let (s, c) = (k as f64 * std::f64::consts::FRAC_PI_4).sin_cos();
        Twist::new(c, s, if k % 2 == 0 { 2.0 } else { -2.0 })
    });
    for v in drive.collect::<Vec<_>>().iter().chain(twists) {
        // A wheel k times as large turns 1/k as fast for the same rim path: it reports 1/k.
        let s = truth.wheel_speeds(v).component_div(&SVector::from(scale));
        cal.update(&s, v, false);
    }
    for k in 0..N {
        let w = cal.wheel(k).unwrap();
        assert!((w.radius_scale - scale[k]).abs() < 1e-6, "wheel {k}: {} vs {}", w.radius_scale, scale[k]);
        assert!((w.angle_offset - angle[k]).abs() < 1e-6, "wheel {k}: {} vs {}", w.angle_offset, angle[k]);
        assert!(w.residual_rms < 1e-9, "wheel {k}: exact data leave residual {}", w.residual_rms);
    }
    // The corrected layout is the truth.
    let corrected = cal.corrected_layout(&nominal).unwrap();
    for v in twists.iter().take(5) {
        let d = corrected.wheel_speeds(v) - truth.wheel_speeds(v);
        assert!(d.amax() < 1e-6, "{d}");
    }
}

fn twist() -> impl Strategy<Value = Twist<f64>> {
    (-2.0..2.0f64, -2.0..2.0f64, -6.0..6.0f64).prop_map(|(vx, vy, w)| Twist::new(vx, vy, w))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn exact_data_give_the_true_geometry_omni(
        scale in prop::array::uniform4(0.92..1.08f64),
        angle in prop::array::uniform4(-0.07..0.07f64),
        twists in prop::collection::vec(twist(), 40),
    ) {
        check(Layout::symmetric4(30f64.to_radians(), 0.09).unwrap(), scale, angle, &twists);
    }

    #[test]
    fn exact_data_give_the_true_geometry_mecanum(
        scale in prop::array::uniform4(0.92..1.08f64),
        angle in prop::array::uniform4(-0.07..0.07f64),
        twists in prop::collection::vec(twist(), 40),
    ) {
        check(Layout::mecanum(0.2, 0.25).unwrap(), scale, angle, &twists);
    }

    #[test]
    fn exact_data_give_the_true_geometry_kiwi(
        scale in prop::array::uniform3(0.92..1.08f64),
        angle in prop::array::uniform3(-0.07..0.07f64),
        twists in prop::collection::vec(twist(), 40),
    ) {
        check(Layout::<f64, 3>::regular(0.09, 0.0).unwrap(), scale, angle, &twists);
    }

    /// No input makes it produce a non-finite or unbounded estimate.
    #[test]
    fn any_input_leaves_a_bounded_estimate(
        samples in prop::collection::vec((prop::array::uniform4(prop::num::f64::ANY), prop::array::uniform3(prop::num::f64::ANY), any::<bool>()), 1..30),
    ) {
        let layout = Layout::symmetric4(30f64.to_radians(), 0.09).unwrap();
        let mut cal = WheelCalibration::new(&layout, CalibrationConfig::default()).unwrap();
        for (s, v, slip) in samples {
            cal.update(&SVector::from(s), &Twist::new(v[0], v[1], v[2]), slip);
        }
        for k in 0..4 {
            let w = cal.wheel(k).unwrap();
            prop_assert!(w.radius_scale.is_finite() && (0.9 - 1e-12..=1.1 + 1e-12).contains(&w.radius_scale), "{w:?}");
            prop_assert!(w.angle_offset.is_finite() && w.angle_offset.abs() <= 5f64.to_radians() + 1e-12, "{w:?}");
            prop_assert!(!w.radius_std.is_nan() && !w.angle_std.is_nan() && !w.residual_rms.is_nan(), "{w:?}");
        }
        prop_assert!(cal.corrected_layout(&layout).is_ok());
    }
}

#[test]
fn slipping_samples_are_not_used() {
    let layout = Layout::symmetric4(30f64.to_radians(), 0.09).unwrap();
    let mut cal = WheelCalibration::new(&layout, CalibrationConfig::default()).unwrap();
    let v = Twist::new(1.0, 0.5, 0.2);
    assert!(!cal.update(&(layout.wheel_speeds(&v) * 1.5), &v, true));
    assert_eq!(cal.wheel(0).unwrap().samples, 0);
    assert!((cal.wheel(0).unwrap().radius_scale - 1.0).abs() < 1e-15, "a slipping sample moved the estimate");
    assert!(cal.update(&layout.wheel_speeds(&v), &v, false));
    assert!(cal.wheel(4).is_none());
}

#[test]
fn bad_settings_are_refused() {
    let layout = Layout::symmetric4(30f64.to_radians(), 0.09).unwrap();
    for config in [
        CalibrationConfig { memory: 0.5, ..CalibrationConfig::default() },
        CalibrationConfig { min_speed: -1.0, ..CalibrationConfig::default() },
        CalibrationConfig { noise: f64::NAN, ..CalibrationConfig::default() },
    ] {
        assert!(WheelCalibration::new(&layout, config).is_err(), "{config:?}");
    }
    assert!(ReferenceWindow::<f64, 4, 8>::new(0.0).is_err());
    assert!(ReferenceWindow::<f64, 4, 1>::new(1.0).is_err());
}

/// A rigid motion at a constant body twist, wheels sampled at 1 kHz (each sample the mean
/// over its tick), frames at 60 Hz delivered 30 ms late with every seventh lost: each window
/// gives the body twist and the wheels' speeds exactly.
#[test]
fn reference_window_recovers_a_rigid_motion() {
    let layout = Layout::symmetric4(30f64.to_radians(), 0.09).unwrap();
    let v = Twist::new(0.7, -0.3, 1.2);
    let speeds = layout.wheel_speeds(&v);
    let mut window = ReferenceWindow::<f64, 4, 64>::new(0.5).unwrap();
    let pose_at = |t: f64| {
        // Constant twist: the SE(2) exponential from the start.
        let (dx, dy, dth) = se2_displacement(&v, t);
        Pose { x: 1.0 + dx, y: -2.0 + dy, heading: dth }
    };
    let (dt, period, latency) = (1e-3, 1.0 / 60.0, 0.03);
    let mut pending: Vec<(f64, f64)> = Vec::new();
    let (mut next, mut frame, mut samples) = (0.0, 0, 0);
    for tick in 1..=3000 {
        let t = tick as f64 * dt;
        window.add_wheel_sample(t, dt, &speeds, false);
        while next <= t + 1e-12 {
            if frame % 7 != 3 {
                pending.push((next + latency, next));
            }
            frame += 1;
            next = frame as f64 * period;
        }
        while let Some(&(arrives, captured)) = pending.first() {
            if arrives > t + 1e-12 {
                break;
            }
            pending.remove(0);
            if let Some(s) = window.add_frame(captured, pose_at(captured)) {
                samples += 1;
                assert!((s.wheel_speeds - speeds).amax() < 1e-9, "{} vs {speeds}", s.wheel_speeds);
                // The path between frames turned by the mean heading: exact to second order
                // in the turn between two frames (0.02 rad).
                for (got, want) in [(s.reference.vx, v.vx), (s.reference.vy, v.vy), (s.reference.omega, v.omega)] {
                    assert!((got - want).abs() < 1e-4, "{:?} vs {v:?}", s.reference);
                }
                assert!(!s.slipping);
            }
        }
    }
    assert!(samples >= 5, "{samples} windows");
}

#[test]
fn a_frame_older_than_the_history_restarts_the_window() {
    // A robot driving at 1 m/s along x, both wheels at 1 m/s.
    let mut window = ReferenceWindow::<f64, 2, 8>::new(0.01).unwrap();
    let s = SVector::<f64, 2>::new(1.0, 1.0);
    let pose = |t: f64| Pose { x: t, y: 0.0, heading: 0.0 };
    for tick in 1..=20 {
        window.add_wheel_sample(tick as f64 * 1e-3, 1e-3, &s, false);
    }
    // The history holds 8 samples (7 ms): a frame from 15 ms ago is too old, and one from
    // after the last sample cannot be matched yet; neither starts a window.
    assert!(window.add_frame(0.005, pose(0.005)).is_none());
    assert!(window.add_frame(0.0205, pose(0.0205)).is_none());
    for tick in 21..=40 {
        window.add_wheel_sample(tick as f64 * 1e-3, 1e-3, &s, false);
        if tick == 26 {
            // This frame starts the window...
            assert!(window.add_frame(0.0195, pose(0.0195)).is_none());
        }
    }
    // ...and this one closes it: 15.5 ms at 1 m/s, the wheels at 1 m/s.
    let sample = window.add_frame(0.035, pose(0.035)).expect("a window");
    assert!((sample.reference.vx - 1.0).abs() < 1e-12 && sample.reference.vy.abs() < 1e-12, "{sample:?}");
    assert!((sample.wheel_speeds - s).amax() < 1e-12, "{sample:?}");
    // A non-finite frame restarts: the next frame only starts a new window.
    assert!(window.add_frame(f64::NAN, pose(0.036)).is_none());
    assert!(window.add_frame(0.038, pose(0.038)).is_none());
    // A gap in the wheel samples restarts as well.
    window.add_wheel_sample(0.050, 1e-3, &s, false);
    assert!(window.add_frame(0.039, pose(0.039)).is_none(), "the gap's motion is unknown");
}
