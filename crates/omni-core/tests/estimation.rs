//! The pose estimator against the statistics it claims: normalised estimation error squared
//! (NEES) within its chi-square bounds over Monte-Carlo runs of random trajectories drawn
//! from the filter's own motion model (no slip), exact latency compensation, no NaN from any
//! input, and a slipping wheel that stops corrupting the pose.

use nalgebra::{SVector, Vector3};
use omni_core::estimation::{EstimatorConfig, PoseEstimator, PoseFix};
use omni_core::odometry::{Pose, se2_displacement, wrap_angle};
use omni_core::{Layout, Twist};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;

fn layout() -> Layout<f64, 4> {
    Layout::symmetric4(30f64.to_radians(), 0.08).unwrap()
}

/// `pose` moved for `dt` s at the body twist `twist`, by the exact SE(2) displacement.
fn moved(pose: &Pose<f64>, twist: &Twist<f64>, dt: f64) -> Pose<f64> {
    let (dx, dy, dth) = se2_displacement(twist, dt);
    let (s, c) = pose.heading.sin_cos();
    Pose { x: pose.x + c * dx - s * dy, y: pose.y + s * dx + c * dy, heading: pose.heading + dth }
}

/// The truth: a rigid body whose twist follows the filter's own motion model (white
/// acceleration noise), and its pose.
struct Truth {
    pose: Pose<f64>,
    twist: Twist<f64>,
}

impl Truth {
    fn advance(&mut self, dt: f64, cfg: &EstimatorConfig<f64>, rng: &mut Pcg64) {
        self.pose = moved(&self.pose, &self.twist, dt);
        let a = Normal::new(0.0, cfg.acceleration * dt).unwrap();
        let w = Normal::new(0.0, cfg.angular_acceleration * dt).unwrap();
        self.twist.vx += a.sample(rng);
        self.twist.vy += a.sample(rng);
        self.twist.omega += w.sample(rng);
    }
}

/// NEES of the pose (x, y, heading) of one run at its end.
fn nees_of_one_run(seed: u64) -> f64 {
    // The truth has no systematic wheel error, so neither has the filter's model (the
    // odometry drift is for real wheels; with it the filter is conservative here).
    let cfg = EstimatorConfig::<f64> {
        acceleration: 2.0,
        angular_acceleration: 20.0,
        odometry_drift: 0.0,
        ..EstimatorConfig::default()
    };
    let l = layout();
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut est = PoseEstimator::<f64, 4>::new(&l, cfg, Pose::default(), 0.01, 0.01).unwrap();
    // The truth starts within the estimator's initial uncertainty.
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let mut truth = Truth {
        pose: Pose {
            x: 0.01 * n01.sample(&mut rng),
            y: 0.01 * n01.sample(&mut rng),
            heading: 0.01 * n01.sample(&mut rng),
        },
        twist: Twist::new(1e-3 * n01.sample(&mut rng), 1e-3 * n01.sample(&mut rng), 1e-3 * n01.sample(&mut rng)),
    };
    let bias = cfg.gyro_bias * n01.sample(&mut rng);
    let dt = 1e-3;
    let latency = 30;
    let mut frames: Vec<(usize, Pose<f64>)> = Vec::new();
    for k in 0..1500 {
        truth.advance(dt, &cfg, &mut rng);
        let m = l.wheel_speeds(&truth.twist);
        let noisy = SVector::<f64, 4>::from_fn(|i, _| {
            let sigma = cfg.wheel_speed + cfg.wheel_speed_relative * m[i].abs();
            m[i] + sigma * n01.sample(&mut rng)
        });
        let gyro = truth.twist.omega + bias + cfg.gyro * n01.sample(&mut rng);
        assert!(est.update(&noisy, &SVector::zeros(), Some(gyro), dt));
        if k % 17 == 0 {
            let p = truth.pose;
            frames.push((
                k,
                Pose {
                    x: p.x + 0.002 * n01.sample(&mut rng),
                    y: p.y + 0.002 * n01.sample(&mut rng),
                    heading: p.heading + 0.01 * n01.sample(&mut rng),
                },
            ));
        }
        // Frames arrive 30 ticks after they were taken.
        while let Some(&(taken, pose)) = frames.first() {
            if taken + latency > k {
                break;
            }
            frames.remove(0);
            let age = (k - taken) as f64 * dt;
            assert!(est.fuse_pose(&PoseFix { pose, age, position_std: 0.002, heading_std: 0.01 }));
        }
    }
    let e = est.estimate();
    let err =
        Vector3::new(e.pose.x - truth.pose.x, e.pose.y - truth.pose.y, wrap_angle(e.pose.heading - truth.pose.heading));
    let inv = e.pose_covariance.try_inverse().unwrap();
    (err.transpose() * inv * err).x
}

/// 60 Monte-Carlo runs: the mean NEES of the 3-dof pose lies within the two-sided 95 %
/// chi-square interval for 180 degrees of freedom, [2.43, 3.62].
#[test]
fn pose_nees_within_chi_square_bounds() {
    let runs = 60;
    let mean: f64 = (0..runs).map(|s| nees_of_one_run(s + 1)).sum::<f64>() / runs as f64;
    eprintln!("mean NEES over {runs} runs: {mean:.3} (bounds 2.43 .. 3.62)");
    // chi2(0.025, 180) / 60 = 146.0 / 60, chi2(0.975, 180) / 60 = 217.1 / 60.
    assert!((146.0 / 60.0..=217.1 / 60.0).contains(&mean), "mean NEES {mean}");
}

/// With noise-free measurements a fix applied late (30 ticks) leaves the estimate exactly
/// where the same fix applied on time does.
#[test]
fn latency_compensation_is_exact_without_noise() {
    let l = layout();
    let cfg = EstimatorConfig::<f64>::default();
    let start = Pose::<f64> { x: 0.05, y: -0.03, heading: 0.1 }; // the estimator starts wrong
    let make = || PoseEstimator::<f64, 4>::new(&l, cfg, Pose::default(), 0.1, 0.2).unwrap();
    let (mut on_time, mut late) = (make(), make());
    let twist = Twist::new(0.8, 0.3, 1.5);
    let dt = 1e-3;
    let mut truth = start;
    let mut fix_pose = None;
    for k in 0..200 {
        truth = moved(&truth, &twist, dt);
        let m = l.wheel_speeds(&twist);
        on_time.update(&m, &SVector::zeros(), Some(twist.omega), dt);
        late.update(&m, &SVector::zeros(), Some(twist.omega), dt);
        if k == 100 {
            fix_pose = Some(truth);
            on_time.fuse_pose(&PoseFix { pose: truth, age: 0.0, position_std: 0.002, heading_std: 0.01 });
        }
        if k == 130 {
            let age = 30.0 * dt;
            assert!(late.fuse_pose(&PoseFix { pose: fix_pose.unwrap(), age, position_std: 0.002, heading_std: 0.01 }));
        }
    }
    let (a, b) = (on_time.estimate(), late.estimate());
    let (sa, pa) = on_time.state();
    let (sb, pb) = late.state();
    assert!((sa - sb).amax() < 1e-12, "states differ by {}", (sa - sb).amax());
    assert!((pa - pb).amax() < 1e-12 * pa.amax(), "covariances differ");
    assert!((a.pose.x - truth.x).abs() < 0.01, "the fix pulled it to the truth: {:?} vs {truth:?}", a.pose);
    let _ = b;
    // A fix older than the history is refused and changes nothing.
    let before = *late.state().0;
    assert!(!late.fuse_pose(&PoseFix { pose: truth, age: 0.2, position_std: 0.002, heading_std: 0.01 }));
    assert_eq!(before, *late.state().0);
}

/// Dropped wheel samples (NaN speeds, as a firmware marks a failed encoder read) are left
/// out, not the whole tick: time still passes, the gyro is still fused, and a late fix still
/// replays exactly across them. The truth turns at 1.5 rad/s, then at 0.5 rad/s during 100
/// dropped ticks: the heading follows the gyro's 0.5 rad/s (closed form: 0.15 + 0.05 rad),
/// where skipping the ticks would lose 0.1 s of time.
#[test]
fn a_dropped_wheel_sample_still_uses_the_gyro_and_the_time() {
    let l = layout();
    let cfg = EstimatorConfig::<f64>::default();
    let make = || PoseEstimator::<f64, 4>::new(&l, cfg, Pose::default(), 0.01, 0.01).unwrap();
    let (mut on_time, mut late) = (make(), make());
    let dt = 1e-3;
    let dropped = SVector::<f64, 4>::repeat(f64::NAN);
    let mut truth = Pose::<f64>::default();
    let mut fix_pose = None;
    let mut covariance_before = 0.0;
    for k in 0..300 {
        let twist = if (100..200).contains(&k) { Twist::new(0.6, 0.0, 0.5) } else { Twist::new(0.6, 0.0, 1.5) };
        truth = moved(&truth, &twist, dt);
        let drop = (100..200).contains(&k);
        let m = if drop { dropped } else { l.wheel_speeds(&twist) };
        let r = if drop { dropped } else { SVector::zeros() };
        let used = on_time.update(&m, &r, Some(twist.omega), dt);
        assert_eq!(used, !drop, "tick {k}: update() says whether every measurement was used");
        late.update(&m, &r, Some(twist.omega), dt);
        if k == 99 {
            covariance_before = on_time.estimate().pose_covariance[(0, 0)];
        }
        if k == 149 {
            let grown = on_time.estimate().pose_covariance[(0, 0)];
            assert!(grown > covariance_before, "less certain without wheels: {grown} vs {covariance_before}");
        }
        if k == 199 {
            let e = on_time.estimate();
            assert!((e.pose.heading - 0.2).abs() < 2e-3, "heading {} after the dropout, truth 0.2", e.pose.heading);
        }
        if k == 150 {
            fix_pose = Some(truth);
            on_time.fuse_pose(&PoseFix { pose: truth, age: 0.0, position_std: 0.002, heading_std: 0.01 });
        }
        if k == 180 {
            assert!(late.fuse_pose(&PoseFix {
                pose: fix_pose.unwrap(),
                age: 30.0 * dt,
                position_std: 0.002,
                heading_std: 0.01
            }));
        }
    }
    let ((sa, pa), (sb, pb)) = (on_time.state(), late.state());
    assert!((sa - sb).amax() < 1e-12, "a late fix across dropped ticks: states differ by {}", (sa - sb).amax());
    assert!((pa - pb).amax() < 1e-12 * pa.amax(), "covariances differ");
    let e = on_time.estimate();
    assert!((e.pose.heading - truth.heading).abs() < 2e-3, "{} vs {}", e.pose.heading, truth.heading);
    // A non-finite gyro rate leaves the wheels in use; a bad dt changes nothing.
    let before = *on_time.state().0;
    assert!(!on_time.update(&l.wheel_speeds(&Twist::new(0.6, 0.0, 1.5)), &SVector::zeros(), Some(f64::NAN), dt));
    assert_ne!(before, *on_time.state().0);
    let before = *on_time.state().0;
    assert!(!on_time.update(&l.wheel_speeds(&Twist::new(0.6, 0.0, 1.5)), &SVector::zeros(), None, 0.0));
    assert_eq!(before, *on_time.state().0);
}

/// One wheel's sample missing (its encoder read failed: NaN) for 0.1 s while the robot
/// changes its motion: the other three wheels still give the whole twist, so the estimate
/// follows the closed-form truth within 2 mm; leaving all wheels out (the gyro alone) would
/// miss the change of 0.5 m/s by centimetres.
#[test]
fn a_missing_wheel_is_left_out_and_the_others_used() {
    let l = layout();
    let cfg = EstimatorConfig::<f64>::default();
    let make = || PoseEstimator::<f64, 4>::new(&l, cfg, Pose::default(), 0.001, 0.001).unwrap();
    let (mut three, mut none) = (make(), make());
    let dt = 1e-3;
    let mut truth = Pose::<f64>::default();
    for k in 0..200 {
        let twist = if k < 100 { Twist::new(0.6, 0.0, 1.5) } else { Twist::new(0.2, 0.5, 0.5) };
        truth = moved(&truth, &twist, dt);
        let mut m = l.wheel_speeds(&twist);
        let mut all_gone = m;
        if k >= 100 {
            m[2] = f64::NAN;
            all_gone = SVector::repeat(f64::NAN);
        }
        assert_eq!(three.update(&m, &SVector::zeros(), Some(twist.omega), dt), k < 100, "tick {k}");
        none.update(&all_gone, &SVector::zeros(), Some(twist.omega), dt);
    }
    let err = |e: &PoseEstimator<f64, 4>| {
        let p = e.estimate().pose;
        (p.x - truth.x).hypot(p.y - truth.y)
    };
    let (with_three, with_none) = (err(&three), err(&none));
    eprintln!("after 0.1 s without wheel 2: {with_three:.5} m; without any wheel: {with_none:.5} m");
    assert!(with_three < 2e-3, "{with_three}");
    assert!(with_none > 10.0 * with_three.max(1e-3), "{with_none}");
}

/// One wheel slipping by 0.3 m/s on a six-wheel robot (where the residual points at the
/// slipping wheel): weighted by its slip residual, the pose error stays at a fraction of what
/// trusting every wheel alike gives.
#[test]
fn a_slipping_wheel_stops_corrupting_the_pose() {
    let l = Layout::<f64, 6>::regular(0.12, 0.3).unwrap();
    let twist = Twist::new(1.0, 0.0, 0.0);
    let dt = 1e-3;
    let run = |weighted: bool| {
        let cfg = EstimatorConfig::<f64>::default();
        let mut est = PoseEstimator::<f64, 6>::new(&l, cfg, Pose::default(), 0.001, 0.001).unwrap();
        let projector = l.projector();
        for _ in 0..1000 {
            let mut m = l.wheel_speeds(&twist);
            m[1] += 0.3;
            let residual = if weighted { projector * m } else { SVector::zeros() };
            est.update(&m, &residual, None, dt);
        }
        let e = est.estimate().pose;
        ((e.x - 1.0).powi(2) + e.y.powi(2)).sqrt()
    };
    let (weighted, plain) = (run(true), run(false));
    eprintln!(
        "pose error after 1 s with one of six wheels slipping: weighted {weighted:.4} m, unweighted {plain:.4} m"
    );
    assert!(weighted < 0.25 * plain, "{weighted} vs {plain}");
}

/// Every wheel of a four-wheel robot spinning as if it drove 1 m/s while it stands still:
/// the wheel speeds are consistent with a rigid motion, so the residual cannot see it. The
/// first pose fix after 0.3 s is 0.3 m from the estimate, improbable under its covariance:
/// covariance matching takes it fully (within 2 mm, the fix's noise), where the fixed
/// covariance leaves 3 cm.
#[test]
fn an_improbable_pose_fix_is_taken_as_far_as_the_evidence_says() {
    let l = layout();
    let run = |gate: f64| {
        let cfg = EstimatorConfig::<f64> { fix_gate: gate, ..EstimatorConfig::default() };
        let mut est = PoseEstimator::<f64, 4>::new(&l, cfg, Pose::default(), 0.002, 0.01).unwrap();
        let m = l.wheel_speeds(&Twist::new(1.0, 0.0, 0.0));
        for _ in 0..300 {
            est.update(&m, &SVector::zeros(), Some(0.0), 1e-3);
        }
        est.fuse_pose(&PoseFix { pose: Pose::default(), age: 0.0, position_std: 0.002, heading_std: 0.01 });
        est.estimate().pose.x.abs()
    };
    let (matched, fixed) = (run(9.21), run(1e30));
    eprintln!("after the fix: {matched:.4} m with covariance matching, {fixed:.4} m without");
    assert!(matched < 0.002, "{matched}");
    assert!(fixed > 10.0 * matched && fixed > 0.02, "without matching the filter keeps trusting the wheels: {fixed}");
}

proptest! {
    /// No input, however bad, puts a NaN or infinity into the estimate.
    #[test]
    fn no_nan_from_any_input(
        samples in prop::collection::vec(
            (prop::array::uniform4(prop_oneof![Just(f64::NAN), Just(f64::INFINITY), -1e300f64..1e300, -5.0f64..5.0]),
             prop_oneof![Just(None), Just(Some(f64::NAN)), (-1e30f64..1e30).prop_map(Some), (-5.0f64..5.0).prop_map(Some)],
             prop_oneof![Just(0.0), Just(-1.0), Just(f64::NAN), 1e-6f64..0.1]),
            1..60),
        // Fixes up to the largest f64 (the review found 1.7e308 then -1.7e308 overflowing the
        // innovation), and from the future (a negative age).
        fixes in prop::collection::vec(
            (prop_oneof![-1e30f64..1e30, Just(f64::MAX), Just(-f64::MAX)], -1.0f64..1.0,
             prop_oneof![Just(f64::NAN), 0.0f64..0.1, -0.1f64..0.0]),
            0..5),
    ) {
        let l = layout();
        let mut est = PoseEstimator::<f64, 4>::new(&l, EstimatorConfig::default(), Pose::default(), 0.01, 0.01).unwrap();
        for (k, (m, g, dt)) in samples.iter().enumerate() {
            est.update(&SVector::from(*m), &SVector::from(*m), *g, *dt);
            if let Some((x, h, age)) = fixes.get(k) {
                est.fuse_pose(&PoseFix { pose: Pose { x: *x, y: *x, heading: *h }, age: *age, position_std: 0.01, heading_std: 0.01 });
            }
            let (s, p) = est.state();
            prop_assert!(s.iter().chain(p.iter()).all(|v| v.is_finite()), "{s} {p}");
        }
    }
}
