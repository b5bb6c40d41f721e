//! Self-calibration of the wheel geometry in the loop of the real plant, for every layout
//! preset (three, four, mecanum and six wheels): with per-wheel
//! radius errors of up to 3 % and drive-angle errors of up to 2 degrees in the plant, the
//! stated calibration drive and the pose sensor (SSL-Vision's noise, latency and lost
//! frames) as the reference, `omni_sim::calibrate::calibrate` (omni-core's `ReferenceWindow`
//! and `WheelCalibration`) finds the radius scales within 0.3 % and the angles within 0.3
//! degrees, and wheel odometry on a different path errs at most a third as much afterwards.

use nalgebra::SVector;
use omni_core::{Layout, Odometry};
use omni_sim::calibrate::calibrate;
use omni_sim::scenario::{LayoutSpec, MismatchSpec, SegmentSpec};
use omni_sim::{RunResult, Scenario, run};

/// The plant's errors of wheel `k`: wheel radius over nominal less one, and drive-angle
/// offset (degrees).
const RADIUS: [f64; 6] = [0.03, -0.02, 0.01, -0.03, 0.02, -0.01];
const ANGLE: [f64; 6] = [2.0, -1.5, 0.5, -2.0, 1.0, -0.5];

fn plant<const N: usize>(layout: &LayoutSpec, seed: u64) -> Scenario {
    let mut s = Scenario::default();
    s.robot.layout = layout.clone();
    s.sim.seed = seed;
    s.robot.mismatch = MismatchSpec {
        wheel_radius: RADIUS[..N].to_vec(),
        drive_angle_deg: ANGLE[..N].to_vec(),
        ..MismatchSpec::default()
    };
    s
}

const DRIVE: f64 = 2.5;
fn segment(duration: f64, vx: f64, vy: f64, omega: f64) -> SegmentSpec {
    SegmentSpec { duration, vx, vy, omega, frame: omni_core::Frame::Body }
}

/// The speeds of a calibration drive: translation m/s, and the slow turn during it, rad/s.
#[derive(Clone, Copy)]
struct Drive {
    speed: f64,
    turn: f64,
}

/// The omni robots' drive: 0.8 m/s turning at 1 rad/s.
const OMNI: Drive = Drive { speed: 0.8, turn: 1.0 };
/// The mecanum robot's: 0.5 m/s without turning. Mecanum rollers pass part of the force
/// across them, so turning while translating (and faster driving) bends the fit: at 0.8 m/s
/// and 1 rad/s the radius errors reach 3.7 % on one seed, at 0.5 m/s and 0.3 rad/s 0.21 %.
const MECANUM: Drive = Drive { speed: 0.5, turn: 0.0 };

/// The calibration drive (80 s): three rounds of 2.5 s at `drive.speed` in eight directions
/// 45 degrees apart (each round turned by 0.4 rad), each with a slow turn of `drive.turn`
/// alternating in sense, with 0.5 s stops between; then 4 s turning on the spot at 3 rad/s
/// each way. A wheel's angle needs motion across its drive direction, its radius motion
/// along it. The stops brake hard enough to slip; the windows over them are left out.
fn calibration_drive<const N: usize>(layout: &LayoutSpec, drive: Drive, seed: u64) -> Scenario {
    let mut s = plant::<N>(layout, seed);
    let mut segs = Vec::new();
    for k in 0..24 {
        let round = k / 8;
        let a = k as f64 * std::f64::consts::FRAC_PI_4 + round as f64 * 0.4;
        let turn = if k % 2 == round % 2 { 1.0 } else { -1.0 };
        segs.push(segment(DRIVE, drive.speed * a.cos(), drive.speed * a.sin(), drive.turn * turn));
        segs.push(segment(0.5, 0.0, 0.0, 0.0));
    }
    segs.push(segment(4.0, 0.0, 0.0, 3.0));
    segs.push(segment(4.0, 0.0, 0.0, -3.0));
    s.sim.duration = segs.iter().map(|x| x.duration).sum();
    s.command.segments = segs;
    s
}

fn measured<const N: usize>(r: &RunResult, k: usize) -> SVector<f64, N> {
    SVector::from_fn(|i, _| r.log.column(&format!("measured_{i}")).unwrap()[k])
}

/// Wheel odometry of a run (encoder speeds scaled by `scales`, twist by `layout`) against
/// the truth: RMS position error, m.
fn odometry_error<const N: usize>(r: &RunResult, layout: &Layout<f64, N>, scales: &SVector<f64, N>) -> f64 {
    let mut odo = Odometry::at_origin(0.0);
    let (x, y) = (r.log.column("x").unwrap(), r.log.column("y").unwrap());
    let mut sum = 0.0;
    for k in 0..x.len() {
        // Row k's sample is the tick before its own: the odometry lags the truth by a tick.
        let m = measured::<N>(r, k).component_mul(scales);
        odo.update(&layout.twist(&m), 1e-3, None);
        let p = odo.pose();
        let j = k.saturating_sub(1);
        sum += (p.x - x[j]).powi(2) + (p.y - y[j]).powi(2);
    }
    (sum / x.len() as f64).sqrt()
}

/// The calibration of one drive: the worst errors (radius scale, angle in degrees) and the
/// odometry's RMS error on the check path before, after and with the true geometry.
fn calibrate_once<const N: usize>(spec: &LayoutSpec, drive: Drive, seed: u64) -> ((f64, f64), (f64, f64, f64)) {
    let s = calibration_drive::<N>(spec, drive, seed);
    let r = run(&s, &mut |_| {}).unwrap();
    // The firmware's motor monitor keeps every motor through the drive (hard starts and
    // stops while turning, a model 3 % and 2 degrees off): no false alarm. (Before the
    // monitor's `force_uncertainty`, it dropped 2 of 3 kiwi motors and 5 of 6 six-wheel ones.)
    let t = r.log.column("t").unwrap();
    for k in 0..N {
        let dropped = r.log.column(&format!("healthy_{k}")).unwrap().iter().position(|h| *h < 0.5).map(|i| t[i]);
        assert!(dropped.is_none(), "seed {seed}: the motor monitor dropped healthy motor {k} at {dropped:?} s");
    }
    let layout = omni_sim::model::build_layout::<N>(&s.robot.layout).unwrap();
    let fit = calibrate(&r.log, &layout, 1.0).unwrap();
    eprintln!("seed {seed}: {} of {} windows used", fit.used, fit.windows);
    let mut worst = (0.0f64, 0.0f64);
    for (k, w) in fit.wheels.iter().enumerate() {
        let (e_scale, e_angle) = (w.radius_scale - (1.0 + RADIUS[k]), w.angle_offset.to_degrees() - ANGLE[k]);
        eprintln!(
            "  wheel {k}: radius scale {:.4} (true {:.4}, std {:.4}), angle {:.3} deg (true {:.1}, std {:.3}), residual {:.4} m/s",
            w.radius_scale,
            1.0 + RADIUS[k],
            w.radius_std,
            w.angle_offset.to_degrees(),
            ANGLE[k],
            w.angle_std.to_degrees(),
            w.residual_rms
        );
        // The standard deviations are honest: every error within four of them.
        assert!(e_scale.abs() <= 4.0 * w.radius_std, "wheel {k}: radius error {e_scale} vs std {}", w.radius_std);
        let angle_std = w.angle_std.to_degrees();
        assert!(e_angle.abs() <= 4.0 * angle_std, "wheel {k}: angle error {e_angle} vs std {angle_std}");
        worst = (worst.0.max(e_scale.abs()), worst.1.max(e_angle.abs()));
    }

    // Odometry on a different path: two 6 s arcs (0.6 m/s turning at 0.4 rad/s, then 0.58 m/s
    // sideways and forwards turning back at 0.3 rad/s).
    let mut check = plant::<N>(spec, seed);
    check.command.segments = vec![segment(6.0, 0.6, 0.0, 0.4), segment(6.0, 0.3, 0.5, -0.3)];
    check.sim.duration = 12.0;
    let rc = run(&check, &mut |_| {}).unwrap();
    let before = odometry_error(&rc, &layout, &SVector::repeat(1.0));
    let after = odometry_error(&rc, &fit.layout, &fit.radius_scales);
    // What the true geometry would give (the rest is slip and encoder quantisation).
    let mut truth = *layout.wheels();
    for (k, w) in truth.iter_mut().enumerate() {
        w.drive_angle += ANGLE[k].to_radians();
    }
    let ideal = odometry_error(&rc, &Layout::from_wheels(truth).unwrap(), &SVector::from_fn(|k, _| 1.0 + RADIUS[k]));
    (worst, (before, after, ideal))
}

/// Four seeds of one layout: the worst radius error, angle error (degrees), and odometry
/// error after over before, each asserted within the bounds (0.3 %, 0.3 degrees, a
/// third) and within 5 % of what was measured (`measured`, the figures of docs/ESTIMATION.md):
/// the paper's robot 0.184 %, 0.099 deg, 0.102 (0.088 deg before the velocity observer); three wheels 0.234 %, 0.053 deg, 0.047;
/// mecanum 0.197 %, 0.196 deg, 0.094; six wheels 0.091 %, 0.189 deg, 0.062.
fn calibrate_layout<const N: usize>(name: &str, spec: &LayoutSpec, drive: Drive, measured: (f64, f64, f64)) {
    let mut worst = (0.0f64, 0.0f64);
    let mut worst_ratio = 0.0f64;
    for seed in 1..=4 {
        let ((radius, angle), (before, after, ideal)) = calibrate_once::<N>(spec, drive, seed);
        eprintln!(
            "  worst radius error {:.3} %, angle {angle:.3} deg; odometry on the arcs {before:.4} m before, {after:.4} m after ({ideal:.4} m with the true geometry)",
            100.0 * radius
        );
        worst = (worst.0.max(radius), worst.1.max(angle));
        worst_ratio = worst_ratio.max(after / before);
    }
    eprintln!(
        "{name}, over 4 seeds: radius within {:.3} %, angle within {:.3} deg, odometry error after at most {:.3} of before",
        100.0 * worst.0,
        worst.1,
        worst_ratio
    );
    assert!(worst.0 <= 0.003, "{name}: radius scales off by up to {:.2} %", 100.0 * worst.0);
    assert!(worst.1 <= 0.3, "{name}: angles off by up to {:.2} degrees", worst.1);
    assert!(worst_ratio <= 1.0 / 3.0, "{name}: odometry error after calibration {worst_ratio} of before");
    let got = (100.0 * worst.0, worst.1, worst_ratio);
    assert!(
        got.0 <= 1.05 * measured.0 && got.1 <= 1.05 * measured.1 && got.2 <= 1.05 * measured.2,
        "{name}: {got:?} against the documented {measured:?}"
    );
}

#[test]
fn wheel_geometry_is_calibrated_from_driving_on_the_paper_robot() {
    calibrate_layout::<4>(
        "symmetric",
        &LayoutSpec::Symmetric4 { phi_deg: 30.0, radius: 0.08 },
        OMNI,
        (0.184, 0.099, 0.102),
    );
}

#[test]
fn wheel_geometry_is_calibrated_from_driving_on_three_wheels() {
    calibrate_layout::<3>(
        "kiwi",
        &LayoutSpec::Regular { wheels: 3, radius: 0.09, offset_deg: 60.0 },
        OMNI,
        (0.234, 0.053, 0.047),
    );
}

#[test]
fn wheel_geometry_is_calibrated_from_driving_on_mecanum_wheels() {
    calibrate_layout::<4>(
        "mecanum",
        &LayoutSpec::Mecanum { half_length: 0.12, half_width: 0.1 },
        MECANUM,
        (0.197, 0.196, 0.094),
    );
}

#[test]
fn wheel_geometry_is_calibrated_from_driving_on_six_wheels() {
    calibrate_layout::<6>(
        "six",
        &LayoutSpec::Regular { wheels: 6, radius: 0.12, offset_deg: 30.0 },
        OMNI,
        (0.091, 0.189, 0.062),
    );
}

#[test]
fn a_log_without_pose_frames_is_refused() {
    let spec = Scenario::default().robot.layout;
    let mut s = plant::<4>(&spec, 1);
    s.sensors.pose.enabled = false;
    s.sim.duration = 0.5;
    let r = run(&s, &mut |_| {}).unwrap();
    let layout = omni_sim::model::build_layout::<4>(&s.robot.layout).unwrap();
    let e = calibrate(&r.log, &layout, 1.0).unwrap_err();
    assert!(e.to_string().contains("no pose-sensor frames"), "{e}");
    let r = run(&plant::<4>(&spec, 1), &mut |_| {}).unwrap();
    assert!(calibrate(&r.log, &layout, 0.0).is_err(), "a window of 0 s");
    assert!(calibrate(&r.log, &layout, f64::NAN).is_err(), "a window of NaN s");
}
