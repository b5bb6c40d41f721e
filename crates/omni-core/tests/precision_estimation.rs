//! The firmware's precision for the pose estimator, the wheel-geometry calibration and the
//! wiring self-test: each run in `f32` against the same code in `f64` fed the same inputs
//! (generated in `f64`, rounded to `f32` once, and the `f64` side given the rounded values
//! widened back, so that only the arithmetic differs), and against closed-form truths.
//!
//! Units of the bounds: `EPS = f32::EPSILON = 1.19e-7`; `ulp(x)` is the spacing of `f32`
//! numbers at `x` (`ulp(pi) = 2.4e-7`, `ulp(8 m) = 9.5e-7 m`, `ulp(32 m) = 3.8e-6 m`). One
//! rounded operation errs by at most half an ulp of its result. Every bound below is derived
//! from these and the number of operations; the measured worst cases are quoted beside them.
//!
//! Three f32 faults these tests found, now fixed and kept as tests: the calibration's
//! recursive least squares lost its covariance for a `CalibrationConfig::noise` below about
//! 3e-4 m/s (now Joseph's form); [`ReferenceWindow`] restarted on every wheel sample once its
//! time stamps passed 16 s (its continuity check now allows the stamps' rounding); and its
//! running rim distances grew without bound (now rebased once per window).

use nalgebra::{Cholesky, Matrix3, SMatrix, SVector, Vector3};
use omni_core::calibration::{CalibrationConfig, ReferenceWindow, WheelCalibration};
use omni_core::estimation::{EstimatorConfig, PoseEstimator, PoseFix};
use omni_core::motor::VoltageModel;
use omni_core::odometry::{Pose, se2_displacement, wrap_angle};
use omni_core::presets::{ENCODER_TICKS_PER_MOTOR_REV, GEAR_RATIO, WHEEL_RADIUS, ec45_flat};
use omni_core::wiring::{PushResponse, Wiring, analyse};
use omni_core::{Layout, Robot, Twist, Wheel};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;

const EPS: f64 = f32::EPSILON as f64;
/// The spacing of `f32` numbers at `x` (for `|x| >= f32::MIN_POSITIVE`).
fn ulp(x: f64) -> f64 {
    let x = (x.abs() as f32).max(f32::MIN_POSITIVE);
    f64::from(f32::from_bits(x.to_bits() + 1) - x)
}

fn r32(x: f64) -> f32 {
    x as f32
}
fn w64(x: f32) -> f64 {
    f64::from(x)
}
fn twist32(v: &Twist<f64>) -> Twist<f32> {
    Twist::new(r32(v.vx), r32(v.vy), r32(v.omega))
}
fn twist64(v: &Twist<f32>) -> Twist<f64> {
    Twist::new(w64(v.vx), w64(v.vy), w64(v.omega))
}
fn pose32(p: &Pose<f64>) -> Pose<f32> {
    Pose { x: r32(p.x), y: r32(p.y), heading: r32(p.heading) }
}
fn pose64(p: &Pose<f32>) -> Pose<f64> {
    Pose { x: w64(p.x), y: w64(p.y), heading: w64(p.heading) }
}

// ------------------------------------------------------------------------------------------
// 1. The pose estimator.
// ------------------------------------------------------------------------------------------

/// The paper's robot in both precisions, the `f64` one built from the `f32` parameters.
fn paper_layouts() -> (Layout<f32, 4>, Layout<f64, 4>) {
    let (phi, r) = (30f32.to_radians(), 0.08f32);
    (Layout::symmetric4(phi, r).unwrap(), Layout::symmetric4(w64(phi), w64(r)).unwrap())
}

/// The truth one tick on at a constant body twist (the SE(2) exponential).
fn advance(pose: &mut Pose<f64>, twist: &Twist<f64>, dt: f64) {
    let (dx, dy, dth) = se2_displacement(twist, dt);
    let (s, c) = pose.heading.sin_cos();
    pose.x += c * dx - s * dy;
    pose.y += s * dx + c * dy;
    pose.heading += dth;
}

/// `start` composed with the closed-form displacement of `twist` held for `t` s.
fn closed_form(start: &Pose<f64>, twist: &Twist<f64>, t: f64) -> Pose<f64> {
    let mut p = *start;
    advance(&mut p, twist, t);
    p
}

/// The two estimators side by side.
struct Pair {
    a: PoseEstimator<f32, 4>,
    b: PoseEstimator<f64, 4>,
}

/// Whether the estimators' covariance matching (the fix gate) is on.
#[derive(Clone, Copy, PartialEq)]
enum Gate {
    /// The default gate (9.21).
    On,
    /// No fix ever inflates the covariance.
    Off,
}

/// The default configuration, with the fix gate on or off.
fn estimator_config<T: omni_core::Real>(gate: Gate) -> EstimatorConfig<T> {
    let c = EstimatorConfig::default();
    if gate == Gate::On { c } else { EstimatorConfig { fix_gate: nalgebra::convert(1e30), ..c } }
}

impl Pair {
    fn new(start: &Pose<f64>) -> Self {
        Self::with_gate(start, Gate::On)
    }

    fn with_gate(start: &Pose<f64>, gate: Gate) -> Self {
        let (l32, l64) = paper_layouts();
        let s = pose32(start);
        let std = 0.01f32;
        Self {
            a: PoseEstimator::new(&l32, estimator_config(gate), s, std, std).unwrap(),
            b: PoseEstimator::new(&l64, estimator_config(gate), pose64(&s), w64(std), w64(std)).unwrap(),
        }
    }

    fn update(&mut self, m: &SVector<f64, 4>, gyro: f64, dt: f32) {
        let m32 = m.map(r32);
        let g32 = r32(gyro);
        assert!(self.a.update(&m32, &SVector::zeros(), Some(g32), dt));
        assert!(self.b.update(&m32.map(w64), &SVector::zeros(), Some(w64(g32)), w64(dt)));
    }

    fn fuse(&mut self, pose: &Pose<f64>, age: f32, position_std: f32, heading_std: f32) {
        let p = pose32(pose);
        let a = self.a.fuse_pose(&PoseFix { pose: p, age, position_std, heading_std });
        let b = self.b.fuse_pose(&PoseFix {
            pose: pose64(&p),
            age: w64(age),
            position_std: w64(position_std),
            heading_std: w64(heading_std),
        });
        assert!(a && b, "fix refused: f32 {a}, f64 {b}");
    }

    /// Position (m) and heading (rad) of the f32 estimate from the f64 one and from `truth`,
    /// and of the f64 one from `truth`.
    fn errors(&self, truth: &Pose<f64>) -> [f64; 6] {
        let (a, b) = (pose64(&self.a.estimate().pose), self.b.estimate().pose);
        let d = |p: &Pose<f64>, q: &Pose<f64>| ((p.x - q.x).hypot(p.y - q.y), wrap_angle(p.heading - q.heading).abs());
        let (ab, at, bt) = (d(&a, &b), d(&a, truth), d(&b, truth));
        [ab.0, ab.1, at.0, at.1, bt.0, bt.1]
    }

    /// The f32 covariance is finite and positive definite (a Cholesky factorisation of the
    /// stored numbers, exactly widened); returns the largest relative difference of the
    /// pose variances from the f64 ones.
    fn check_covariance(&self) -> f64 {
        let (p32, p64) = (self.a.state().1, self.b.state().1);
        assert!(p32.iter().all(|v| v.is_finite()), "{p32}");
        let wide: SMatrix<f64, 7, 7> = p32.map(w64);
        assert!(Cholesky::new(wide).is_some(), "the f32 covariance is not positive definite: {p32}");
        (0..3).map(|i| (wide[(i, i)] / p64[(i, i)] - 1.0).abs()).fold(0.0, f64::max)
    }
}

/// A random smooth trajectory: each twist component a constant plus a sinusoid.
#[derive(Clone, Debug)]
struct Smooth {
    mean: [f64; 3],
    amplitude: [f64; 3],
    frequency: [f64; 3],
    phase: [f64; 3],
}

impl Smooth {
    fn at(&self, t: f64) -> Twist<f64> {
        let c = |i: usize| {
            self.mean[i] + self.amplitude[i] * (std::f64::consts::TAU * self.frequency[i] * t + self.phase[i]).sin()
        };
        Twist::new(c(0), c(1), c(2))
    }
}

fn smooth() -> impl Strategy<Value = Smooth> {
    (
        (-1.0..1.0f64, -1.0..1.0f64, -3.0..3.0f64),
        (0.0..0.8f64, 0.0..0.8f64, 0.0..2.0f64),
        prop::array::uniform3(0.05..1.0f64),
        prop::array::uniform3(0.0..std::f64::consts::TAU),
    )
        .prop_map(|(m, a, frequency, phase)| Smooth {
            mean: [m.0, m.1, m.2],
            amplitude: [a.0, a.1, a.2],
            frequency,
            phase,
        })
}

/// Largest errors over a run: `[f32-f64 position, heading, f32-truth position, heading,
/// f64-truth position, heading, pose variance relative]`.
type Worst = [f64; 7];

fn max_into(worst: &mut Worst, e: [f64; 6], cov: f64) {
    for (w, v) in worst.iter_mut().zip(e.iter().chain([cov].iter())) {
        *w = w.max(*v);
    }
}

/// `ticks` at 1 kHz along `path` from `start`: wheel speeds from a quantised encoder (the
/// preset's 1.15e-5 m of rim per count: 0.0115 m/s steps at 1 kHz), a gyro with a constant
/// bias (0.5 deg/s scale) and white noise (0.1 deg/s), pose fixes of the truth with 2 mm and
/// 0.01 rad noise every 17 ticks (60 Hz) fused `latency` ticks late.
fn noisy_run(path: &Smooth, start: &Pose<f64>, ticks: usize, latency: usize, seed: u64, gate: Gate) -> Worst {
    let (_, l64) = paper_layouts();
    let mut pair = Pair::with_gate(start, gate);
    let mut rng = Pcg64::seed_from_u64(seed);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let count = std::f64::consts::TAU * WHEEL_RADIUS / (ENCODER_TICKS_PER_MOTOR_REV * GEAR_RATIO);
    let bias = 0.5f64.to_radians() * n01.sample(&mut rng);
    let dt32 = 1e-3f32;
    let dt = w64(dt32);
    let mut truth = pose64(&pose32(start));
    let (mut rim, mut counts) = (SVector::<f64, 4>::zeros(), SVector::<f64, 4>::zeros());
    let mut frames: Vec<(usize, Pose<f64>)> = Vec::new();
    let mut worst = [0.0; 7];
    for k in 0..ticks {
        let twist = path.at((k as f64 + 0.5) * dt);
        advance(&mut truth, &twist, dt);
        rim += l64.wheel_speeds(&twist) * dt;
        let c = rim.map(|d| (d / count).floor());
        let m = (c - counts) * (count / dt);
        counts = c;
        let gyro = twist.omega + bias + 0.1f64.to_radians() * n01.sample(&mut rng);
        pair.update(&m, gyro, dt32);
        if k % 17 == 0 {
            let noise = Vector3::from_fn(|i, _| if i < 2 { 0.002 } else { 0.01 } * n01.sample(&mut rng));
            let seen =
                Pose { x: truth.x + noise.x, y: truth.y + noise.y, heading: wrap_angle(truth.heading + noise.z) };
            frames.push((k, seen));
        }
        while let Some(&(taken, seen)) = frames.first() {
            if taken + latency > k {
                break;
            }
            frames.remove(0);
            pair.fuse(&seen, (k - taken) as f32 * dt32, 0.002, 0.01);
        }
        let cov = pair.check_covariance();
        max_into(&mut worst, pair.errors(&truth), cov);
    }
    worst
}

/// f32 against f64 with noise and late fixes: position within 1e-4 m, heading within 3e-4
/// rad, pose variances within 1e-3 (relative), the f32 covariance positive definite.
///
/// Why these: per tick the f32 state takes at most two rounded additions to each position
/// (prediction and the updates), `ulp(8 m) = 9.5e-7 m` together, and two to the heading
/// (`ulp(pi) = 2.4e-7 rad`). The fixes (60 Hz, gain about a half on the position, a few
/// hundredths on the heading: 0.01 rad fix noise against the gyro's far smaller drift) make
/// the filter forget an error in about 100 ticks (position) and 1000 ticks (heading), so
/// even errors that never cancel stay below `100 * 9.5e-7 = 1e-4 m` and `1000 * 2.4e-7 =
/// 2.4e-4 rad`. The covariance follows a contracting Riccati recursion: a few `EPS` per
/// tick over the same 1000-tick memory is `4e-4`. Measured (the proptest's cases of 3 s and
/// the 60 s run below): worst 9.5e-6 m and 8.8e-6 rad (the position and heading roundings
/// largely cancel), 3.0e-4 relative in the variances.
///
/// The variance bound is a bound on rounding, so it is asserted with the fix gate off
/// (`gate`): covariance matching is a threshold on each fix's normalised innovation, and when
/// that lands within rounding of the gate (9.21) one filter inflates its covariance and the
/// other does not. Their variances then differ by the inflation, decaying over the filter's
/// memory: 1.6e-3 relative in the case proptest found (kept in
/// `precision_estimation.proptest-regressions`; 7.2e-6 with the gate off), while the pose
/// bounds held. The pose bounds are asserted with the gate on too.
fn assert_follows(worst: &Worst, what: &str, gate: Gate) {
    assert!(worst[0] <= 1e-4, "{what}: f32 position {:.3e} m from f64", worst[0]);
    assert!(worst[1] <= 3e-4, "{what}: f32 heading {:.3e} rad from f64", worst[1]);
    if gate == Gate::Off {
        assert!(worst[6] <= 1e-3, "{what}: f32 pose variance {:.3e} (relative) from f64", worst[6]);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn the_f32_estimator_follows_the_f64_one_with_noise_and_late_fixes(
        path in smooth(),
        start in (-4.5..4.5f64, -3.0..3.0f64, -3.1..3.1f64),
        latency in 20usize..46,
        seed in any::<u64>(),
    ) {
        let start = Pose { x: start.0, y: start.1, heading: start.2 };
        for gate in [Gate::On, Gate::Off] {
            let worst = noisy_run(&path, &start, 3000, latency, seed, gate);
            assert_follows(&worst, &format!("{path:?} from {start:?}"), gate);
        }
    }
}

/// The same over 60 s (60,000 ticks, the heading wrapping many times, 30 ms latency): with
/// fixes the f32 estimate does not drift from the f64 one; the bounds above hold unchanged
/// because the filter's memory, not the run's length, sets them.
#[test]
fn over_a_minute_with_fixes_the_f32_estimator_does_not_drift() {
    let path = Smooth {
        mean: [0.3, -0.2, 2.5],
        amplitude: [0.8, 0.6, 1.5],
        frequency: [0.11, 0.07, 0.23],
        phase: [0.0, 1.0, 2.0],
    };
    for gate in [Gate::On, Gate::Off] {
        let worst = noisy_run(&path, &Pose { x: 4.0, y: -2.5, heading: 3.1 }, 60_000, 30, 42, gate);
        eprintln!("60 s with fixes: f32 from f64 {:.2e} m, {:.2e} rad, variance {:.2e}", worst[0], worst[1], worst[6]);
        assert_follows(&worst, "60 s", gate);
    }
}

/// Dead reckoning against the closed-form path of a constant twist, noise-free samples (the
/// true wheel speeds and turn rate), no fixes after the start: for the first 0.3 s a tight
/// fix (1e-5 m, 1e-5 rad) of the truth every tick holds the pose while the twist estimate
/// settles; then the comparison starts, from the last fix's (f32-rounded) pose.
///
/// The f64 estimator follows the closed form within 1e-4 m and 1e-4 rad (the settled twist
/// and bias err by under 1e-6, 6e-5 over a minute; measured 1e-6 after 3 s, 3.7e-5 after
/// 60 s): the setup's own check. The f32 one adds its rounding, summed tick by tick along
/// the true path: the heading takes two rounded additions per tick (the prediction's turn
/// and the updates' correction), at most `ulp(heading)` together, `h = sum ulp(heading_k)`
/// (1.4e-2 rad for a minute near pi); each position coordinate likewise, at most
/// `sqrt(2) sum ulp(max(|x_k|, |y_k|))` in the plane, plus `2 EPS |v| dt` per tick for the
/// increment itself; and the heading error carried along the circle of radius
/// `rho = |v| / omega`, at most `2 rho h` (integrating by parts, the displacement is the
/// heading error's variation, at most `h`, times the chord, at most `2 rho`). Roundings
/// never cancelling is the worst case, and nearly what happens: at a constant twist the
/// heading's rounding repeats tick after tick. Measured: 2.5e-3 rad after a minute spinning
/// at 3 rad/s (bound 8.2e-3), 6.2e-4 rad and 2.7 cm after 180 m round a 10 m circle at up to
/// 23 m from the origin (bounds 8e-3 rad, 0.26 m), 6e-5 rad and 2.7e-5 m after 3 s (bounds
/// 3.2e-4, 2e-3). A systematic error beyond half an ulp per operation (a drift, a lost turn,
/// a wrap that slips) breaks them.
fn dead_reckoning(twist: Twist<f64>, start: Pose<f64>, seconds: f64) {
    let (_, l64) = paper_layouts();
    let mut pair = Pair::new(&start);
    let dt32 = 1e-3f32;
    let dt = w64(dt32);
    let m = l64.wheel_speeds(&twist);
    let mut truth = start;
    for _ in 0..300 {
        advance(&mut truth, &twist, dt);
        truth.heading = wrap_angle(truth.heading);
        pair.update(&m, twist.omega, dt32);
        pair.fuse(&truth, 0.0, 1e-5, 1e-5);
    }
    let origin = pose64(&pose32(&truth));
    let ticks = (seconds / dt).round() as usize;
    let speed = twist.vx.hypot(twist.vy);
    let (mut worst, mut heading_bound, mut rounding) = ([0.0; 7], 0.0, 0.0);
    for k in 1..=ticks {
        pair.update(&m, twist.omega, dt32);
        let t = closed_form(&origin, &twist, k as f64 * dt);
        heading_bound += ulp(wrap_angle(t.heading));
        rounding += std::f64::consts::SQRT_2 * ulp(t.x.abs().max(t.y.abs())) + 2.0 * EPS * speed * dt;
        let cov = pair.check_covariance();
        max_into(&mut worst, pair.errors(&t), cov);
    }
    assert!(worst[4] <= 1e-4 && worst[5] <= 1e-4, "f64 from the closed form: {:.2e} m, {:.2e} rad", worst[4], worst[5]);
    let rho = speed / twist.omega.abs();
    let position_bound = rounding + 2.0 * rho * heading_bound;
    eprintln!(
        "{twist:?} for {seconds} s: f32 from truth {:.2e} m (bound {position_bound:.2e}), {:.2e} rad \
         (bound {heading_bound:.2e}); from f64 {:.2e} m, {:.2e} rad; f64 from truth {:.1e} m, {:.1e} rad",
        worst[2], worst[3], worst[0], worst[1], worst[4], worst[5]
    );
    assert!(worst[3] <= worst[5] + heading_bound, "f32 heading {:.3e} rad from the closed form", worst[3]);
    assert!(worst[2] <= worst[4] + position_bound, "f32 position {:.3e} m from the closed form", worst[2]);
}

#[test]
fn f32_dead_reckoning_follows_the_closed_form_path() {
    // 3 s along a small circle.
    dead_reckoning(Twist::new(0.8, 0.3, 1.5), Pose { x: 4.0, y: -3.0, heading: 3.0 }, 3.0);
    // 60 s spinning at 3 rad/s while circling (29 turns, the heading wrapping each turn).
    dead_reckoning(Twist::new(1.5, 0.5, 3.0), Pose { x: 4.0, y: -3.0, heading: 3.0 }, 60.0);
    // 60 s at 3 m/s round a 10 m circle (180 m, positions up to 24 m, three turns).
    dead_reckoning(Twist::new(3.0, 0.0, 0.3), Pose { x: 4.0, y: -3.0, heading: 3.0 }, 60.0);
}

// ------------------------------------------------------------------------------------------
// 2. The wheel-geometry calibration.
// ------------------------------------------------------------------------------------------

/// The plant's layout: each wheel's drive direction turned by `angle[k]` rad.
fn turned<const N: usize>(layout: &Layout<f64, N>, angle: &[f64; N]) -> Layout<f64, N> {
    let mut wheels: [Wheel<f64>; N] = *layout.wheels();
    for (w, a) in wheels.iter_mut().zip(angle) {
        w.drive_angle += a;
    }
    Layout::from_wheels(wheels).unwrap()
}

/// The drive of tests/calibration.rs: eight directions, each with a turn, then `twists`.
fn drive(twists: &[Twist<f64>]) -> Vec<Twist<f64>> {
    let mut out: Vec<_> = (0..8)
        .map(|k| {
            let (s, c) = (k as f64 * std::f64::consts::FRAC_PI_4).sin_cos();
            Twist::new(c, s, if k % 2 == 0 { 2.0 } else { -2.0 })
        })
        .collect();
    out.extend_from_slice(twists);
    out
}

/// Exact rim speeds of the turned and scaled plant (built in f64, as tests/calibration.rs's
/// `check` builds it), rounded to f32, fed with the rounded true twists to the f32 and the
/// f64 calibration of the nominal layout, each in the firmware's default configuration
/// (noise 0.02 m/s, memory 20,000 samples).
///
/// Bounds: the 48 samples' recursive updates each round the two parameters and their
/// covariance at a few `EPS`, errors that at worst add up: `48 * 2 * EPS = 1.1e-5` in the
/// parameters `(cos(delta)/k, sin(delta)/k)`, near 1, so in the scale and the angle (rad)
/// alike; the bound is 1.1e-5 against f64. The f64 calibration itself sits off the truth by
/// the prior's pull (the nominal geometry with a standard deviation of 1 against 48 samples
/// of 0.02 m/s: `0.02^2 / 48 * 0.1 = 1e-6`); asserted within 1e-5, and the f32 one within
/// the sum of the two, 2.1e-5. Measured over 64 cases per layout: f32 from f64 at most
/// 2.9e-6 in the scale and 5e-7 rad in the angle; f64 from the truth 9e-7.
fn calibrate<const N: usize>(
    nominal32: &Layout<f32, N>,
    nominal64: &Layout<f64, N>,
    scale: [f64; N],
    angle: [f64; N],
    twists: &[Twist<f64>],
) -> Result<(), TestCaseError> {
    let truth = turned(nominal64, &angle);
    let mut a = WheelCalibration::new(nominal32, CalibrationConfig::default()).unwrap();
    let mut b = WheelCalibration::new(nominal64, CalibrationConfig::default()).unwrap();
    for v in drive(twists) {
        let s32 = truth.wheel_speeds(&v).component_div(&SVector::from(scale)).map(r32);
        let v32 = twist32(&v);
        a.update(&s32, &v32, false);
        b.update(&s32.map(w64), &twist64(&v32), false);
    }
    let bound = 48.0 * 2.0 * EPS;
    for k in 0..N {
        let (x, y) = (a.wheel(k).unwrap(), b.wheel(k).unwrap());
        let got = [(w64(x.radius_scale), y.radius_scale, scale[k]), (w64(x.angle_offset), y.angle_offset, angle[k])];
        for (what, (f32_value, f64_value, true_value)) in ["radius scale", "angle offset"].iter().zip(got) {
            prop_assert!(
                (f32_value - f64_value).abs() <= bound,
                "wheel {}: f32 {} {} vs f64 {}",
                k,
                what,
                f32_value,
                f64_value
            );
            prop_assert!(
                (f64_value - true_value).abs() <= 1e-5,
                "wheel {}: f64 {} {} vs truth {}",
                k,
                what,
                f64_value,
                true_value
            );
            prop_assert!(
                (f32_value - true_value).abs() <= bound + 1e-5,
                "wheel {}: f32 {} {} vs truth {}",
                k,
                what,
                f32_value,
                true_value
            );
        }
        prop_assert!(x.residual_rms.is_finite() && x.samples == y.samples, "{:?} vs {:?}", x, y);
    }
    Ok(())
}

fn twist() -> impl Strategy<Value = Twist<f64>> {
    (-2.0..2.0f64, -2.0..2.0f64, -6.0..6.0f64).prop_map(|(vx, vy, w)| Twist::new(vx, vy, w))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn f32_calibration_gives_the_true_geometry_omni(
        scale in prop::array::uniform4(0.92..1.08f64),
        angle in prop::array::uniform4(-0.07..0.07f64),
        twists in prop::collection::vec(twist(), 40),
    ) {
        let (phi, r) = (30f32.to_radians(), 0.09f32);
        calibrate(&Layout::symmetric4(phi, r).unwrap(), &Layout::symmetric4(w64(phi), w64(r)).unwrap(), scale, angle, &twists)?;
    }

    #[test]
    fn f32_calibration_gives_the_true_geometry_mecanum(
        scale in prop::array::uniform4(0.92..1.08f64),
        angle in prop::array::uniform4(-0.07..0.07f64),
        twists in prop::collection::vec(twist(), 40),
    ) {
        calibrate(&Layout::mecanum(0.2f32, 0.25).unwrap(), &Layout::mecanum(w64(0.2f32), w64(0.25f32)).unwrap(), scale, angle, &twists)?;
    }

    #[test]
    fn f32_calibration_gives_the_true_geometry_kiwi(
        scale in prop::array::uniform3(0.92..1.08f64),
        angle in prop::array::uniform3(-0.07..0.07f64),
        twists in prop::collection::vec(twist(), 40),
    ) {
        let r = 0.09f32;
        calibrate(&Layout::<f32, 3>::regular(r, 0.0).unwrap(), &Layout::<f64, 3>::regular(w64(r), 0.0).unwrap(), scale, angle, &twists)?;
    }
}

/// [`ReferenceWindow`] in f32 against f64 and the truth: a rigid motion at a constant body
/// twist, wheels sampled at 1 kHz, frames at 60 Hz delivered 30 ms late with every seventh
/// lost, time stamps below 8 s (see `known_f32_window_stops_after_16_s`), the samples fed to
/// both calibrations.
///
/// Bounds: the wheels' mean speed over a window is a difference of two cumulative rim
/// distances; the sum takes one rounding per tick, at most `ulp(d) / 2` for distances up to
/// `d`, so the mean over the window's span errs by at most `ulp(d) / (2 dt)` per wheel (the
/// window's ticks times a half ulp over their duration), plus the interpolation at each end
/// (two roundings of `ulp(d)` over the 0.5 s span; the time differences are exact). The
/// reference twist is a sum of 30 frame steps, each rounded at `ulp(3 m)` and `ulp(pi)`,
/// over 0.5 s. Against the truth, f64 errs by the mean-heading approximation (second order
/// in the turn between frames, 0.02 rad: 1e-4, as in tests/calibration.rs) and f32 by that
/// plus the above. Measured: 1.96e-4 m/s from f64 (bound 2.5e-4: the sum's rounding is
/// systematic at a constant speed, a bias that grows with the distance travelled, see
/// `known_f32_window_stops_after_16_s`), 8e-7 in the reference (bound 5.7e-5).
#[test]
fn f32_reference_window_recovers_a_rigid_motion() {
    let (phi, r) = (30f32.to_radians(), 0.09f32);
    let (l32, l64) = (Layout::<f32, 4>::symmetric4(phi, r).unwrap(), Layout::symmetric4(w64(phi), w64(r)).unwrap());
    let v = Twist::new(0.7, -0.3, 1.2);
    let speeds = l64.wheel_speeds(&v).map(r32);
    let mut w32 = ReferenceWindow::<f32, 4, 64>::new(0.5).unwrap();
    let mut w64_ = ReferenceWindow::<f64, 4, 64>::new(w64(0.5f32)).unwrap();
    let mut cal32 = WheelCalibration::new(&l32, CalibrationConfig::default()).unwrap();
    let pose_at = |t: f64| {
        let (dx, dy, dth) = se2_displacement(&v, t);
        Pose { x: 1.0 + dx, y: -2.0 + dy, heading: wrap_angle(dth) }
    };
    let (period, latency) = (1.0 / 60.0, 30usize);
    let mut pending: Vec<(usize, f32)> = Vec::new();
    let (mut frame, mut samples) = (0usize, 0);
    let (mut worst_speed, mut worst_twist, mut worst_truth) = (0f64, 0f64, 0f64);
    let ticks = 7_900u32;
    let (dt32, d_max) = (1e-3f32, w64(speeds.amax()) * 7.9);
    for tick in 1..=ticks {
        let t = tick as f32 * dt32;
        w32.add_wheel_sample(t, dt32, &speeds, false);
        w64_.add_wheel_sample(w64(t), w64(dt32), &speeds.map(w64), false);
        while w64(frame as f32 * r32(period)) <= w64(t) {
            if frame % 7 != 3 {
                pending.push((tick as usize + latency, frame as f32 * r32(period)));
            }
            frame += 1;
        }
        while let Some(&(arrives, captured)) = pending.first() {
            if arrives > tick as usize {
                break;
            }
            pending.remove(0);
            let seen = pose32(&pose_at(w64(captured)));
            let (a, b) = (w32.add_frame(captured, seen), w64_.add_frame(w64(captured), pose64(&seen)));
            assert_eq!(a.is_some(), b.is_some(), "frame at {captured} s closes a window in one precision only");
            let (Some(a), Some(b)) = (a, b) else { continue };
            samples += 1;
            worst_speed = worst_speed.max((a.wheel_speeds.map(w64) - b.wheel_speeds).amax());
            let (ra, rb) = (twist64(&a.reference), b.reference);
            worst_twist =
                worst_twist.max((ra.vx - rb.vx).abs()).max((ra.vy - rb.vy).abs()).max((ra.omega - rb.omega).abs());
            for (got, want) in [(ra.vx, v.vx), (ra.vy, v.vy), (ra.omega, v.omega)] {
                worst_truth = worst_truth.max((got - want).abs());
            }
            assert!(!a.slipping);
            assert!(cal32.update(&a.wheel_speeds, &a.reference, a.slipping));
        }
    }
    let speed_bound = ulp(d_max) / (2.0 * 1e-3) + 4.0 * ulp(d_max) / 0.5;
    // 30 steps of the pose, each rounded at ulp(3 m) in x and y, over a 0.5 s span.
    let twist_bound = 2.0 * 30.0 * ulp(3.0) / 0.5 + 2.0 * 30.0 * ulp(std::f64::consts::PI) / 0.5;
    eprintln!(
        "{samples} windows: f32 speeds from f64 {worst_speed:.2e} m/s (bound {speed_bound:.2e}), reference \
         {worst_twist:.2e} (bound {twist_bound:.2e}), from the truth {worst_truth:.2e}"
    );
    assert!(samples >= 12, "{samples} windows");
    assert!(worst_speed <= speed_bound, "{worst_speed}");
    assert!(worst_twist <= twist_bound, "{worst_twist}");
    assert!(worst_truth <= 1e-4 + twist_bound, "{worst_truth}");
    // The nominal layout's own speeds: the calibration stays at the nominal geometry within
    // the reference's error (1e-4 relative) and its prior's pull.
    for k in 0..4 {
        let e = cal32.wheel(k).unwrap();
        assert!((e.radius_scale - 1.0).abs() < 2e-4 && e.angle_offset.abs() < 2e-4, "wheel {k}: {e:?}");
    }
}

/// Found by this file and fixed (Joseph's form): in f32 the calibration's old covariance
/// update `P - g (P h)^T` cancelled catastrophically when the assumed noise is small against the regressors (`noise^2`
/// below a few `EPS |h|^2`: between 1e-4 and 3e-4 m/s for rim speeds near 1 m/s); the
/// updated covariance's diagonal comes out zero or negative, `update` then refuses sample
/// after sample, and the estimate stays at a one-sample solution: with tests/calibration.rs's
/// configuration for exact data (noise 1e-6 m/s) radius scales came out 3 to 9 % and angles
/// up to 4 degrees off on exact data (f64: 2e-8). The default noise (0.02 m/s) was unaffected.
#[test]
fn f32_calibration_holds_for_a_small_noise() {
    let (phi, r) = (30f32.to_radians(), 0.09f32);
    let nominal = Layout::<f32, 4>::symmetric4(phi, r).unwrap();
    let config = CalibrationConfig { memory: 1e12, noise: 1e-6, ..CalibrationConfig::default() };
    let mut rng = Pcg64::seed_from_u64(7);
    let u = rand_distr::Uniform::new(-1.0f64, 1.0).unwrap();
    let mut worst = 0f64;
    for _ in 0..16 {
        let scale: [f64; 4] = std::array::from_fn(|_| 1.0 + 0.08 * u.sample(&mut rng));
        let angle: [f64; 4] = std::array::from_fn(|_| 0.07 * u.sample(&mut rng));
        let twists: Vec<_> = (0..40)
            .map(|_| Twist::new(2.0 * u.sample(&mut rng), 2.0 * u.sample(&mut rng), 6.0 * u.sample(&mut rng)))
            .collect();
        let truth = turned(&Layout::symmetric4(w64(phi), w64(r)).unwrap(), &angle);
        let mut cal = WheelCalibration::new(&nominal, config).unwrap();
        for v in drive(&twists) {
            cal.update(&truth.wheel_speeds(&v).component_div(&SVector::from(scale)).map(r32), &twist32(&v), false);
        }
        for (k, (s, a)) in scale.iter().zip(angle).enumerate() {
            let e = cal.wheel(k).unwrap();
            worst = worst.max((w64(e.radius_scale) - s).abs()).max((w64(e.angle_offset) - a).abs());
        }
    }
    assert!(worst < 1e-4, "exact data, noise 1e-6: f32 off by {worst:.2e}");
}

/// Found by this file and fixed: with f32 time stamps past 16 s (`ulp(16 s) = 1.9e-6 s`)
/// consecutive wheel samples no longer passed `ReferenceWindow`'s continuity check `|t - dt -
/// previous| <= 1e-3 dt` (1e-6 s at 1 kHz): every sample started a new history and no window
/// ever closed (0 windows in 2 s). The check now also allows four epsilon of `|t|`.
#[test]
fn f32_window_keeps_closing_after_16_s() {
    let mut w = ReferenceWindow::<f32, 2, 64>::new(0.1).unwrap();
    let s = SVector::<f32, 2>::new(1.0, 1.0);
    let mut windows = 0;
    for tick in 1..=2000u32 {
        let t = 16.0 + tick as f32 * 1e-3;
        w.add_wheel_sample(t, 1e-3, &s, false);
        if tick % 17 == 0 {
            let c = t - 0.02;
            windows += usize::from(w.add_frame(c, Pose { x: c - 16.0, y: 0.0, heading: 0.0 }).is_some());
        }
    }
    assert!(windows > 10, "{windows} windows in 2 s (19 from t = 0)");
}

/// Found by this file and fixed: the window's running rim distances grew without bound, so
/// in f32 each tick's increment was rounded to the sum's spacing and a window's mean speed
/// erred by up to `ulp(distance) / (2 |s| dt)` relative (1.3 % for a wheel at 0.3 m/s after
/// 100 m of rim travel). Rebased once per window and whenever a distance passes a metre, a
/// wheel at 0.3 m/s and one at 3 m/s give their mean speeds within 1e-5 relative after
/// 400 s (120 m and 1.2 km of rim travel), also when the camera was silent for the first
/// 400 s (no window closed: the review found 1.7e-2 then with rebasing at windows only).
#[test]
fn f32_window_means_stay_exact_over_a_long_drive() {
    for silent in [0u32, 400_000] {
        window_means_after(silent);
    }
}

fn window_means_after(silent: u32) {
    let mut w = ReferenceWindow::<f32, 2, 64>::new(0.5).unwrap();
    let s = SVector::<f32, 2>::new(0.3, 3.0);
    let (mut worst, mut windows) = (0f64, 0);
    // Time as a tick count, so that the stamps themselves are not the limit (a firmware
    // keeps its clock in integers).
    for tick in 1..=silent + 400_000u32 {
        let t = (tick % 1000) as f32 * 1e-3 + 1.0;
        if tick % 1000 == 0 {
            w.reset();
        }
        w.add_wheel_sample(t, 1e-3, &s, false);
        if tick > silent && tick % 17 == 0 && tick % 1000 > 40 {
            let c = t - 0.02;
            if let Some(sample) = w.add_frame(c, Pose { x: c, y: 0.0, heading: 0.0 }) {
                windows += 1;
                for k in 0..2 {
                    worst = worst.max((w64(sample.wheel_speeds[k]) / w64(s[k]) - 1.0).abs());
                }
            }
        }
    }
    eprintln!(
        "camera silent for {silent} ticks, then {windows} windows over 400 s, worst relative error of a mean speed {worst:.2e}"
    );
    assert!(windows > 300, "{windows}");
    assert!(worst < 1e-5, "{worst:.2e}");
}

// ------------------------------------------------------------------------------------------
// 3. The wiring self-test.
// ------------------------------------------------------------------------------------------

/// For motor channel `k` under `fault`: the wheel it drives and the sign (from the variants'
/// documentation: channel `i` of a swapped pair drives wheel `j`).
fn drives(fault: &Wiring, k: usize) -> (usize, f64) {
    match *fault {
        Wiring::InvertedMotor(m) | Wiring::InvertedMotorAndEncoder(m) if m == k => (k, -1.0),
        Wiring::SwappedWheels(i, j) | Wiring::SwappedMotors(i, j) if k == i || k == j => (i + j - k, 1.0),
        _ => (k, 1.0),
    }
}

/// For encoder channel `k` under `fault`: the wheel it reads and the sign.
fn reads(fault: &Wiring, k: usize) -> (usize, f64) {
    match *fault {
        Wiring::InvertedEncoder(m) | Wiring::InvertedMotorAndEncoder(m) if m == k => (k, -1.0),
        Wiring::SwappedWheels(i, j) | Wiring::SwappedEncoders(i, j) if k == i || k == j => (i + j - k, 1.0),
        _ => (k, 1.0),
    }
}

fn every_fault(n: usize) -> Vec<Wiring> {
    let mut out = vec![Wiring::Consistent];
    for k in 0..n {
        out.extend([Wiring::InvertedMotor(k), Wiring::InvertedEncoder(k), Wiring::InvertedMotorAndEncoder(k)]);
        for j in k + 1..n {
            out.extend([Wiring::SwappedWheels(k, j), Wiring::SwappedMotors(k, j), Wiring::SwappedEncoders(k, j)]);
        }
    }
    out
}

/// The push responses `fault` gives, synthesised from the model `analyse` documents (not
/// from its code): pushing wheel `w` with force `f` against the braked motors' dampers
/// `B = diag(speed_gain / force_gain)`, the steady twist solves `(D^T B D) v = D^T e_w f`
/// (here by a Cholesky factorisation); the wheels turn at `D v`, encoder `e` reads its
/// wheel's speed with its sign, the gyro reads `omega`, the pose sensor sees `(vx, vy)`
/// times the push's duration.
fn synthesise<const N: usize>(
    d: &SMatrix<f64, N, 3>,
    motors: &[VoltageModel<f64>; N],
    fault: &Wiring,
    force: &[f64; N],
) -> [PushResponse<f64, N>; N] {
    let b = SMatrix::<f64, N, N>::from_diagonal(&SVector::from_fn(|k, _| motors[k].speed_gain / motors[k].force_gain));
    let dbd: Matrix3<f64> = d.transpose() * b * d;
    let chol = Cholesky::new(dbd).expect("D^T B D is positive definite");
    let duration = 0.3;
    std::array::from_fn(|k| {
        let (wheel, sign) = drives(fault, k);
        let push = SVector::<f64, N>::from_fn(|i, _| if i == wheel { sign * force[k] } else { 0.0 });
        let v = chol.solve(&(d.transpose() * push));
        let turning = d * v;
        PushResponse {
            wheel_speeds: SVector::from_fn(|e, _| {
                let (read, s) = reads(fault, e);
                s * turning[read]
            }),
            gyro: v.z,
            displacement: (v.x * duration, v.y * duration),
            duration,
        }
    })
}

fn response32<const N: usize>(r: &PushResponse<f64, N>) -> PushResponse<f32, N> {
    PushResponse {
        wheel_speeds: r.wheel_speeds.map(r32),
        gyro: r32(r.gyro),
        displacement: (r32(r.displacement.0), r32(r.displacement.1)),
        duration: r32(r.duration),
    }
}

fn response64<const N: usize>(r: &PushResponse<f32, N>) -> PushResponse<f64, N> {
    PushResponse {
        wheel_speeds: r.wheel_speeds.map(w64),
        gyro: w64(r.gyro),
        displacement: (w64(r.displacement.0), w64(r.displacement.1)),
        duration: w64(r.duration),
    }
}

/// The preset motor's voltage model with each motor's resistance scaled by `resistance[k]`
/// (so that the dampers differ), in f32, and the same numbers widened.
fn motors<const N: usize>(resistance: &[f64; N]) -> ([VoltageModel<f32>; N], [VoltageModel<f64>; N]) {
    let m = ec45_flat::<f64>().voltage_model();
    let a: [VoltageModel<f32>; N] = std::array::from_fn(|k| VoltageModel {
        force_gain: r32(m.force_gain * resistance[k]),
        speed_gain: r32(m.speed_gain),
        supply: r32(m.supply),
        inverted: false,
    });
    let b = a.map(|v| VoltageModel {
        force_gain: w64(v.force_gain),
        speed_gain: w64(v.speed_gain),
        supply: w64(v.supply),
        inverted: false,
    });
    (a, b)
}

/// Every single fault on one layout: f32 and f64 name the planted fault.
///
/// Bounds: the planted wiring explains the f32-rounded responses up to their rounding, so
/// its misfit is the share `yy - (p.y)^2 / (p.p)` leaves: a cancellation of terms of size
/// `yy` computed in f32, at most a few `EPS` per push over the total; the bound is `8 N EPS`
/// (f64: below 1e-12). The runner-up's misfit is a property of the layout (f64's worst,
/// smallest, is printed) and f32 must agree with it within the same absolute `8 N EPS`.
fn wiring_case<const N: usize>(
    name: &str,
    l32: Layout<f32, N>,
    l64: Layout<f64, N>,
    resistance: &[f64; N],
    force: &[f64; N],
) -> Result<f64, TestCaseError> {
    let robot32 = Robot::with_alpha(l32, 2.5, 0.5).unwrap();
    let robot64 = Robot::with_alpha(l64, w64(2.5f32), w64(0.5f32)).unwrap();
    let (m32, m64) = motors(resistance);
    let (g32, g64) = (robot32.layout().radius(), w64(robot32.layout().radius()));
    let bound = 8.0 * N as f64 * EPS;
    let mut smallest_runner_up = f64::INFINITY;
    for fault in every_fault(N) {
        let exact = synthesise(robot64.layout().velocity_coupling(), &m64, &fault, force);
        let r32_: [PushResponse<f32, N>; N] = exact.map(|r| response32(&r));
        let r64_: [PushResponse<f64, N>; N] = r32_.map(|r| response64(&r));
        let (a, b) = (analyse(&robot32, &m32, &r32_, g32), analyse(&robot64, &m64, &r64_, g64));
        prop_assert_eq!(b.verdict, fault, "{}: f64 names {:?} for {:?} ({:?})", name, b.verdict, fault, b);
        prop_assert_eq!(a.verdict, fault, "{}: f32 names {:?} for {:?} ({:?}, f64 {:?})", name, a.verdict, fault, a, b);
        prop_assert!(w64(a.misfit) <= bound, "{}, {:?}: f32 misfit {:e}", name, fault, a.misfit);
        let second32 = w64(a.margin) * w64(a.misfit).max(1e-12);
        let second64 = b.margin * b.misfit.max(1e-12);
        prop_assert!(
            (second32 - second64).abs() <= bound,
            "{}, {:?}: runner-up misfit {:e} vs {:e}",
            name,
            fault,
            second32,
            second64
        );
        smallest_runner_up = smallest_runner_up.min(second64);
    }
    Ok(smallest_runner_up)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    #[test]
    fn f32_wiring_analysis_names_every_single_fault(
        resistance in prop::array::uniform6(0.9..1.1f64),
        force in prop::array::uniform6(0.5..2.0f64),
    ) {
        let (res3, f3): ([f64; 3], [f64; 3]) = (std::array::from_fn(|k| resistance[k]), std::array::from_fn(|k| force[k]));
        let (res4, f4): ([f64; 4], [f64; 4]) = (std::array::from_fn(|k| resistance[k]), std::array::from_fn(|k| force[k]));
        let kiwi = |r: f32, o: f32| (Layout::<f32, 3>::regular(r, o).unwrap(), Layout::<f64, 3>::regular(w64(r), w64(o)).unwrap());
        let six = |r: f32, o: f32| (Layout::<f32, 6>::regular(r, o).unwrap(), Layout::<f64, 6>::regular(w64(r), w64(o)).unwrap());
        let (k32, k64) = kiwi(0.09, 60f32.to_radians());
        let (phi, r) = (30f32.to_radians(), 0.08f32);
        let (s32, s64) = (Layout::symmetric4(phi, r).unwrap(), Layout::symmetric4(w64(phi), w64(r)).unwrap());
        let (hl, hw) = (0.12f32, 0.1f32);
        let (m32, m64) = (Layout::mecanum(hl, hw).unwrap(), Layout::mecanum(w64(hl), w64(hw)).unwrap());
        let (x32, x64) = six(0.12, 30f32.to_radians());
        let smallest = [
            wiring_case("kiwi", k32, k64, &res3, &f3)?,
            wiring_case("symmetric", s32, s64, &res4, &f4)?,
            wiring_case("mecanum", m32, m64, &res4, &f4)?,
            wiring_case("six", x32, x64, &resistance, &force)?,
        ];
        eprintln!("smallest runner-up misfit (f64): kiwi {:.2e}, symmetric {:.2e}, mecanum {:.2e}, six {:.2e}", smallest[0], smallest[1], smallest[2], smallest[3]);
    }
}
