//! f32 odometry against f64 odometry fed the very same inputs (issue 23 item 3): ten minutes
//! at 1 kHz of straight drives, slow turns and a square, and random drives by proptest. The
//! f64 run is the reference: with its 29 more bits, its own rounding is far below the
//! bounds asserted here. Also the heading's angle against its unit vector, `wrap_angle` on
//! every finite input, and the pose setters' refusal of non-finite numbers.
//!
//! Before 0.3 (position and heading summed plainly, the unit vector only ever turned by each
//! tick's rotation), the same runs gave, in f32 (issue 23's measurements): 0.35 m lost over
//! 60 m at 0.1 m/s; a heading of 0.6043 rad for 0.6000 at 0.001 rad/s; the unit vector up to
//! 1.8e-2 rad away from the angle. Measured now: at most 1.2e-7 of the path and 9.9e-8 of
//! the turn, the unit vector within 2.7e-6 rad of the angle on every tick.

#![allow(clippy::float_cmp)] // exact results (a heading kept at 0, pi wrapped) are the claims

use omni_core::odometry::{Heading, wrap_angle};
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{Command, Controller, Error, Faults, Measurements, Odometry, Pose, Twist};
use proptest::prelude::*;

/// 1 kHz.
const DT: f32 = 0.001;
/// Ten minutes of ticks.
const TICKS: usize = 600_000;

/// The worst errors of a side-by-side run.
#[derive(Debug, Default, Clone, Copy)]
struct Worst {
    /// Position error over the path driven so far.
    position: f64,
    /// Heading error over the angle turned so far.
    heading: f64,
    /// Heading error, rad.
    heading_rad: f64,
    /// The unit vector against the angle, rad, checked on every tick.
    pair: f64,
}

/// Runs f32 and f64 odometry side by side over `twist(k)` for `ticks` ticks and returns the
/// worst errors seen (positions and headings compared every 100 ticks, the f32 heading's
/// unit vector against its own angle on every tick).
fn side_by_side(ticks: usize, twist: impl Fn(usize) -> Twist<f32>) -> Worst {
    let (mut a, mut b) = (Odometry::<f32>::at_origin(0.0), Odometry::<f64>::at_origin(0.0));
    let (mut path, mut turned) = (0.0f64, 0.0f64);
    let mut worst = Worst::default();
    for k in 0..ticks {
        let t = twist(k);
        a.update(&t, DT, None);
        let t64 = Twist::new(f64::from(t.vx), f64::from(t.vy), f64::from(t.omega));
        b.update(&t64, f64::from(DT), None);
        path += t64.vx.hypot(t64.vy) * f64::from(DT);
        turned += (t64.omega * f64::from(DT)).abs();
        let h = a.heading();
        let pair = wrap_angle(f64::from(h.sin()).atan2(f64::from(h.cos())) - f64::from(h.angle())).abs();
        worst.pair = worst.pair.max(pair);
        if k % 100 == 99 || k + 1 == ticks {
            let (p, q) = (a.pose(), b.pose());
            let position = (f64::from(p.x) - q.x).hypot(f64::from(p.y) - q.y);
            let heading = wrap_angle(f64::from(p.heading) - q.heading).abs();
            worst.heading_rad = worst.heading_rad.max(heading);
            if path > 0.0 {
                worst.position = worst.position.max(position / path);
            }
            if turned > 0.0 {
                worst.heading = worst.heading.max(heading / turned);
            } else {
                assert_eq!(p.heading, 0.0, "a straight drive keeps its heading exactly");
            }
        }
    }
    worst
}

/// How far the heading's unit vector may be from its angle, rad: it is turned without
/// trigonometry between resynchronisations every `RESYNC_TURNS` (64) turns, each turn
/// rounding by a few units of 1 in f32 at most. Measured on every tick: 2.75e-6 at worst
/// (the review's sweep of turn rates from 2.5e-4 to 3,000 rad/s and eight start angles).
const PAIR_BOUND: f64 = 4e-6;

/// The issue asks 1e-4 relative, position and heading, over ten minutes at 1 kHz; measured at
/// most 1.2e-7 and 9.9e-8 (printed with `--nocapture`), so 2e-7 is asserted; the heading
/// within 2e-5 rad absolute (the f32 product omega dt rounds by up to 6e-8 of each tick's
/// turn, the same every tick: the squares' 1,885 rad give 9.8e-6; a wrap that lost 2 pi's
/// tail would add 1.7e-7 rad at each of their 300 wraps), and the unit vector within
/// `PAIR_BOUND` of its angle.
fn assert_within(name: &str, worst: Worst) {
    println!("{name}: {worst:?}");
    assert!(worst.position < 2e-7, "{name}: position error {:.3e} of the path driven", worst.position);
    assert!(worst.heading < 2e-7, "{name}: heading error {:.3e} of the angle turned", worst.heading);
    assert!(worst.heading_rad < 2e-5, "{name}: heading error {:.3e} rad", worst.heading_rad);
    assert!(worst.pair < PAIR_BOUND, "{name}: unit vector {:.3e} rad from the angle", worst.pair);
}

#[test]
fn f32_odometry_drives_straight_for_ten_minutes_as_f64_does() {
    for v in [0.1f32, 1.0] {
        assert_within(&format!("straight at {v} m/s"), side_by_side(TICKS, |_| Twist::new(v, 0.0, 0.0)));
    }
    // Diagonally, where both coordinates grow.
    assert_within("diagonal at 1 m/s", side_by_side(TICKS, |_| Twist::new(0.6, 0.8, 0.0)));
}

#[test]
fn f32_odometry_turns_slowly_for_ten_minutes_as_f64_does() {
    for omega in [0.001f32, 0.01] {
        assert_within(
            &format!("0.5 m/s turning at {omega} rad/s"),
            side_by_side(TICKS, |_| Twist::new(0.5, 0.0, omega)),
        );
        assert_within(
            &format!("turning in place at {omega} rad/s"),
            side_by_side(TICKS, |_| Twist::new(0.0, 0.0, omega)),
        );
    }
}

#[test]
fn f32_odometry_drives_squares_for_ten_minutes_as_f64_does() {
    // 1 m at 1 m/s, then a quarter turn in place at pi/2 rad/s (1 s each): 300 squares.
    let square = |k: usize| {
        if (k / 1000).is_multiple_of(2) {
            Twist::new(1.0, 0.0, 0.0)
        } else {
            Twist::new(0.0, 0.0, core::f32::consts::FRAC_PI_2)
        }
    };
    assert_within("squares", side_by_side(TICKS, square));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Random drives: ten legs of random twists up to 3 m/s and 10 rad/s, 2,000 ticks each.
    #[test]
    fn f32_odometry_follows_f64_on_random_drives(legs in prop::collection::vec(prop::array::uniform3(-1.0f32..1.0), 10)) {
        let worst = side_by_side(20_000, |k| {
            let l = legs[k / 2000];
            Twist::new(3.0 * l[0], 3.0 * l[1], 10.0 * l[2])
        });
        prop_assert!(worst.position < 1e-6 && worst.heading < 1e-6 && worst.pair < PAIR_BOUND, "{:?}", worst);
    }

    /// Every finite f32 wraps into (-pi, pi], and (below 1e4 rad, where an f32 still holds
    /// the angle to 1e-3 rad) onto the same angle as f64's wrap of the same number.
    #[test]
    fn wrap_angle_lands_in_range_for_every_finite_input(bits in any::<u32>()) {
        let a = f32::from_bits(bits);
        prop_assume!(a.is_finite());
        let w = wrap_angle(a);
        prop_assert!(w > -core::f32::consts::PI && w <= core::f32::consts::PI, "{a} -> {w}");
        if a.abs() < 1e4 {
            let exact = wrap_angle(f64::from(a));
            // Within a few units of a (the rounded 2 pi of f32 taken up to 1,600 times).
            prop_assert!(wrap_angle(f64::from(w) - exact).abs() < 2e-3, "{a} -> {w}, f64 {exact}");
        }
    }
}

#[test]
fn wrap_angle_of_huge_and_special_inputs() {
    for a in [1e30f32, -1e30, f32::MAX, f32::MIN, 3.0e9, -7.5e7, f32::MIN_POSITIVE, -0.0] {
        let w = wrap_angle(a);
        assert!(w > -core::f32::consts::PI && w <= core::f32::consts::PI, "{a} -> {w}");
    }
    for a in [1e300f64, -1e300, f64::MAX] {
        let w = wrap_angle(a);
        assert!(w > -core::f64::consts::PI && w <= core::f64::consts::PI, "{a} -> {w}");
    }
    assert_eq!(wrap_angle(core::f32::consts::PI), core::f32::consts::PI);
    assert_eq!(wrap_angle(-core::f32::consts::PI), core::f32::consts::PI);
    assert!(wrap_angle(f32::NAN).is_nan() && wrap_angle(f32::INFINITY).is_nan());
}

/// A heading turned a million times by random small angles in f32: its angle is the f64 sum
/// of the same turns within 1e-6 rad (the uncompensated sum of 0.2 was 7.0e-6 from it, the
/// turned pair 5.6e-5 from its own angle), and its unit vector within `PAIR_BOUND` of it.
#[test]
fn heading_sums_a_million_turns_in_f32() {
    let mut h = Heading::<f32>::from_angle(0.4);
    let mut sum = 0.4f64;
    let mut x: u64 = 12345;
    let mut worst_pair = 0.0f64;
    for k in 0..1_000_000 {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let d = ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.45) * 0.04; // -0.018..0.022 rad
        h.turn(d as f32);
        sum += f64::from(d as f32);
        if k % 997 == 0 {
            worst_pair =
                worst_pair.max(wrap_angle(f64::from(h.sin()).atan2(f64::from(h.cos())) - f64::from(h.angle())).abs());
        }
    }
    let error = wrap_angle(f64::from(h.angle()) - sum).abs();
    assert!(error < 1e-6, "angle {error:.3e} rad from the sum of its turns");
    assert!(worst_pair < PAIR_BOUND, "unit vector {worst_pair:.3e} rad from the angle");
}

#[test]
fn pose_setters_refuse_non_finite_numbers() {
    let mut o = Odometry::<f32>::at_origin(0.0);
    o.update(&Twist::new(1.0, 0.0, 0.5), 0.1, None);
    let before = o.pose();
    for (pose, what) in [
        (Pose { x: f32::NAN, y: 0.0, heading: 0.0 }, "pose.x"),
        (Pose { x: 0.0, y: f32::INFINITY, heading: 0.0 }, "pose.y"),
        (Pose { x: 0.0, y: 0.0, heading: f32::NAN }, "pose.heading"),
        (Pose { x: 0.0, y: 0.0, heading: f32::NEG_INFINITY }, "pose.heading"),
    ] {
        assert_eq!(o.reset(pose), Err(Error::NonFinite { what, wheel: None }));
        assert_eq!(
            o.set(pose.x, pose.y, &Heading::from_angle(pose.heading)),
            Err(Error::NonFinite { what, wheel: None })
        );
        assert_eq!(Odometry::new(pose, 0.0).err(), Some(Error::NonFinite { what, wheel: None }));
        assert_eq!(o.pose(), before, "a refused pose leaves the odometry where it was");
    }
    assert!(o.reset(Pose { x: 1.0, y: 2.0, heading: 7.0 }).is_ok());
    assert_eq!(o.pose(), Pose { x: 1.0, y: 2.0, heading: wrap_angle(7.0) });
}

/// The controller refuses a non-finite pose with the typed error and keeps driving: a
/// field-relative command afterwards is still followed (before 0.3 a NaN heading was taken,
/// and every field-frame command after it braked with `NON_FINITE_OUTPUT`).
#[test]
fn the_controller_refuses_a_non_finite_pose_and_keeps_driving() {
    let robot = small_size_robot::<f32>().unwrap();
    let config = small_size_controller(&robot).unwrap();
    let layout = robot.layout().clone();
    let mut c = Controller::new(robot, config).unwrap();
    assert!(c.reset_pose(Pose { x: 0.0, y: 0.0, heading: core::f32::consts::FRAC_PI_2 }).is_ok());
    let refused = c.reset_pose(Pose { x: 0.0, y: 0.0, heading: f32::NAN });
    assert_eq!(refused, Err(Error::NonFinite { what: "pose.heading", wheel: None }));
    assert_eq!(c.pose().heading, core::f32::consts::FRAC_PI_2);
    // Heading +90 degrees: "up the field" (+x world) is the robot's -y.
    let command = Command::field(Twist::new(0.5, 0.0, 0.0));
    let still = Measurements { wheel_speeds: layout.wheel_speeds(&Twist::new(0.0, 0.0, 0.0)), gyro_rate: None };
    let out = c.step(Some(command), &still, 0.001);
    assert!(out.voltages.iter().all(|v| v.is_finite()) && !out.brake, "{:?}", out.voltages);
    for bad in [Faults::NON_FINITE_OUTPUT, Faults::INVALID_SAMPLE, Faults::INVALID_COMMAND] {
        assert!(!out.status.faults.contains(bad), "{:?}", out.status.faults);
    }
    let r = out.status.reference;
    assert!(r.vy < 0.0 && r.vx.abs() < 1e-3 * r.vy.abs(), "{r:?}");
}

/// A turn of more than a turn at once (|omega dt| > 3 pi: 94 rad/s at the controller's
/// largest `dt`, or `Heading::turn` called so) takes the unit vector from the new angle at
/// once (before, it stayed up to 2.3 rad off it until the next resynchronisation).
#[test]
fn a_huge_single_turn_keeps_the_unit_vector_on_the_angle() {
    for delta in [100.0f32, -100.0, 1e4, 1e6, 3e9, f32::MAX] {
        let mut h = Heading::<f32>::from_angle(0.3);
        h.turn(delta);
        let pair = wrap_angle(f64::from(h.sin()).atan2(f64::from(h.cos())) - f64::from(h.angle())).abs();
        assert!(pair < 3e-7, "turn({delta}): unit vector {pair:.3e} rad from the angle");
        // And the next turns go on from there as usual.
        for _ in 0..10 {
            h.turn(0.01);
        }
        let pair = wrap_angle(f64::from(h.sin()).atan2(f64::from(h.cos())) - f64::from(h.angle())).abs();
        assert!(pair < PAIR_BOUND, "after turn({delta}): {pair:.3e}");
    }
}

/// The pose estimator's position is a compensated sum too: ten minutes straight at 0.1 and
/// 1 m/s without fixes, f32 against f64 fed the same wheel speeds and gyro, within 1e-4 of
/// the path (measured 5.5e-6 and 5.2e-5; the plain sum gave 5.8e-3 and 8.6e-4, 59.654 m for
/// 60.000). Its heading is not yet within the 1e-4: the f32 Kalman arithmetic of the
/// gyro's bias moves it by about 1e-4 rad against f64's in these runs (left, CHANGELOG).
#[test]
fn the_f32_pose_estimator_drives_straight_for_ten_minutes_as_f64_does() {
    use omni_core::nalgebra::SVector;
    use omni_core::{EstimatorConfig, Layout, PoseEstimator};
    let l32 = Layout::<f32, 4>::symmetric4(30f32.to_radians(), 0.09).unwrap();
    let l64 = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.09).unwrap();
    for v in [0.1f32, 1.0] {
        let start = Pose::default();
        let mut a = PoseEstimator::<f32, 4, 8>::new(&l32, EstimatorConfig::default(), start, 0.01, 0.01).unwrap();
        let mut b =
            PoseEstimator::<f64, 4, 8>::new(&l64, EstimatorConfig::default(), Pose::default(), 0.01, 0.01).unwrap();
        let speeds = l32.wheel_speeds(&Twist::new(v, 0.0, 0.0));
        for _ in 0..TICKS {
            a.update(&speeds, &SVector::zeros(), Some(0.0), DT);
            b.update(&speeds.map(f64::from), &SVector::zeros(), Some(0.0), f64::from(DT));
        }
        let (p, q) = (a.estimate().pose, b.estimate().pose);
        let error = (f64::from(p.x) - q.x).hypot(f64::from(p.y) - q.y) / (f64::from(v) * 600.0);
        println!("estimator at {v} m/s: f32 ({}, {}), f64 ({}, {}), {error:.2e} of the path", p.x, p.y, q.x, q.y);
        assert!(error < 1e-4, "{v} m/s: {error:.3e} of the path");
    }
}
