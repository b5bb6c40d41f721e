//! Property tests of force allocation, limits and the other control building blocks.
// Failed motors must get exactly zero: exact float comparisons are the point here.
#![allow(clippy::float_cmp, clippy::needless_range_loop)]

use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use omni_core::allocation::peak_ratio;
use omni_core::limits::desaturate;
use omni_core::odometry::{Heading, about_point, field_to_body, se2_displacement, wrap_angle};
use omni_core::{
    Acceleration, AllocationMode, Allocator, DcMotor, Layout, MotionLimits, Odometry, Pid, PidConfig, Priority, Robot,
    Twist, TwistLimiter, Wheel, pinv,
};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

fn arb_robot<const N: usize>() -> impl Strategy<Value = Robot<f64, N>> {
    prop::collection::vec(
        (
            0.05f64..0.4,
            0.0f64..std::f64::consts::TAU,
            0.0f64..std::f64::consts::TAU,
            prop_oneof![Just(0.0), -0.8f64..0.8],
        ),
        N,
    )
    .prop_filter_map("ill-conditioned", |ws| {
        let mut wheels = [Wheel::new(0.0, 0.0, 0.0, 0.0); N];
        for (w, (r, a, d, g)) in wheels.iter_mut().zip(ws) {
            *w = Wheel::new(r * a.cos(), r * a.sin(), d, g);
        }
        let l = Layout::from_wheels(wheels).ok()?;
        (pinv::reciprocal_condition(l.velocity_coupling(), l.radius()) > 0.1).then_some(())?;
        Robot::with_alpha(l, 2.5, 0.5).ok()
    })
}

fn arb_acc() -> impl Strategy<Value = Acceleration<f64>> {
    (-6.0f64..6.0, -6.0f64..6.0, -60.0f64..60.0).prop_map(|(x, y, z)| Acceleration::new(x, y, z))
}

fn arb_limits<const N: usize>() -> impl Strategy<Value = SVector<f64, N>> {
    prop::collection::vec(0.5f64..5.0, N).prop_map(SVector::from_iterator)
}

/// The least peak by brute force: enumerate the basic solutions of the linear program
/// `min t  s.t.  C f = a, |f_i| <= t l_i` (all but two wheels at +-t l_i).
fn min_peak_oracle<const N: usize>(
    c: &SMatrix<f64, 3, N>,
    live: &[bool; N],
    l: &SVector<f64, N>,
    a: &Vector3<f64>,
) -> f64 {
    let idx: Vec<usize> = (0..N).filter(|&k| live[k]).collect();
    let g = |k: usize| c.column(k) * l[k];
    let mut best = f64::INFINITY;
    for (p, &i) in idx.iter().enumerate() {
        for &j in &idx[p + 1..] {
            let rest: Vec<usize> = idx.iter().copied().filter(|&k| k != i && k != j).collect();
            for signs in 0..(1u32 << rest.len()) {
                let mut sum = Vector3::zeros();
                for (b, &k) in rest.iter().enumerate() {
                    sum += g(k) * if signs >> b & 1 == 1 { 1.0 } else { -1.0 };
                }
                let m = nalgebra::Matrix3::from_columns(&[sum, g(i), g(j)]);
                if let Some(inv) = m.try_inverse() {
                    let x = inv * a;
                    let t = x[0];
                    if t >= -1e-12 && x[1].abs() <= t + 1e-9 && x[2].abs() <= t + 1e-9 {
                        best = best.min(t);
                    }
                }
            }
        }
    }
    best
}

fn check_allocation<const N: usize>(
    robot: &Robot<f64, N>,
    a: Acceleration<f64>,
    l: SVector<f64, N>,
    failed: Option<usize>,
) -> Result<(), TestCaseError> {
    let mut alloc = Allocator::new(robot);
    let mut live = [true; N];
    if let Some(k) = failed {
        live[k] = false;
        alloc.set_healthy(live);
    }
    let c = *alloc.allocation_matrix();
    let mut c_h = *robot.force_coupling();
    for k in 0..N {
        if !live[k] {
            c_h.column_mut(k).fill(0.0);
        }
    }
    let av = a.to_vector();
    let big = SVector::<f64, N>::repeat(1e9);
    for mode in [AllocationMode::LeastEnergy, AllocationMode::LeastPeak] {
        // Feasible: exact acceleration; failed motors exactly zero.
        if alloc.is_omnidirectional() {
            let r = alloc.allocate(&a, &big, mode);
            prop_assert!(
                (r.achieved.to_vector() - av).norm() <= 1e-8 * av.norm().max(1.0),
                "{:?}: {} vs {}",
                mode,
                r.achieved.to_vector(),
                av
            );
            prop_assert!((c_h * r.forces - av).norm() <= 1e-8 * av.norm().max(1.0));
            prop_assert_eq!(r.scale, 1.0);
        }
        let r = alloc.allocate(&a, &l, mode);
        for k in 0..N {
            if !live[k] {
                prop_assert_eq!(r.forces[k], 0.0);
            }
            // Limits are never exceeded.
            prop_assert!(r.forces[k].abs() <= l[k] * (1.0 + 1e-12));
        }
        // Scaling keeps the direction: achieved = scale * wanted.
        if alloc.is_omnidirectional() {
            prop_assert!((r.achieved.to_vector() - av * r.scale).norm() <= 1e-8 * av.norm().max(1.0));
        }
    }
    if alloc.is_omnidirectional() {
        // Least energy is the least-norm solution: no kernel component.
        let f = c * av;
        let g = robot.layout().projector() * SVector::<f64, N>::from_fn(|i, _| (i as f64 + 1.0).sin());
        let mut g_h = g;
        if failed.is_none() {
            prop_assert!(f.dot(&g_h).abs() <= 1e-9 * f.norm().max(1.0) * g_h.norm().max(1.0));
        } else {
            g_h = SVector::zeros();
        }
        prop_assert!((f + g_h).norm() >= f.norm() * (1.0 - 1e-12));
        // Least peak is optimal (against the brute-force LP) and never worse than least energy.
        let roomy = l * 1e6; // same weights as l, never binding
        let lp = alloc.allocate(&a, &roomy, AllocationMode::LeastPeak);
        let le = alloc.allocate(&a, &roomy, AllocationMode::LeastEnergy);
        let peak = peak_ratio(&lp.forces, &l);
        let oracle = min_peak_oracle(&c_h, &live, &l, &av);
        prop_assert!((peak - oracle).abs() <= 1e-7 * oracle.max(1e-3), "least peak {} vs LP {}", peak, oracle);
        prop_assert!(peak <= peak_ratio(&le.forces, &l) * (1.0 + 1e-9));
        // At the limit, least peak delivers 1/oracle of the wanted acceleration (all of it if <= 1).
        let at_limit = alloc.allocate(&a, &l, AllocationMode::LeastPeak);
        prop_assert!((at_limit.scale - (1.0 / oracle).min(1.0)).abs() <= 1e-7);
    }
    Ok(())
}

macro_rules! allocation_properties {
    ($($name:ident: $n:literal;)*) => {$(
        proptest! {
            #![proptest_config(ProptestConfig::with_cases(96))]
            #[test]
            fn $name(robot in arb_robot::<$n>(), a in arb_acc(), l in arb_limits::<$n>(), failed in prop::option::of(0usize..$n)) {
                check_allocation(&robot, a, l, failed)?;
            }
        }
    )*};
}

allocation_properties! {
    allocation_n4: 4;
    allocation_n5: 5;
    allocation_n6: 6;
    allocation_n8: 8;
}

/// The paper's Section 11: with any one of the four motors failed the symmetric robot stays
/// omnidirectional; without motor 1, forward, sideways and rotation use p, q, r.
#[test]
fn any_one_of_four_motors_failed() {
    for deg in [20.0f64, 30.0, 45.0, 60.0] {
        let phi = deg.to_radians();
        let robot = Robot::with_alpha(Layout::symmetric4(phi, 0.08).unwrap(), 2.5, 0.5).unwrap();
        for k in 0..4 {
            let mut mask = [true; 4];
            mask[k] = false;
            let mut alloc = Allocator::new(&robot);
            alloc.set_healthy(mask);
            assert!(alloc.is_omnidirectional(), "phi {deg}, motor {k} failed");
        }
        let mut alloc = Allocator::new(&robot);
        alloc.set_healthy([false, true, true, true]);
        let big = SVector::<f64, 4>::repeat(1e9);
        let f = |a: Acceleration<f64>| alloc.allocate(&a, &big, AllocationMode::LeastEnergy).forces;
        let parallel = |x: SVector<f64, 4>, y: [f64; 4]| {
            let y = SVector::<f64, 4>::from(y);
            (x.normalize() - y.normalize()).norm() < 1e-9 || (x.normalize() + y.normalize()).norm() < 1e-9
        };
        // Paper frame forward = our +x; paper "sideways to the right" = our -y.
        assert!(parallel(f(Acceleration::new(1.0, 0.0, 0.0)), [0.0, 0.0, -1.0, 1.0]));
        assert!(parallel(f(Acceleration::new(0.0, -1.0, 0.0)), [0.0, -1.0, 1.0, 0.0]));
        assert!(parallel(f(Acceleration::new(0.0, 0.0, 1.0)), [0.0, 1.0, 0.0, 1.0]));
    }
    // Two failed motors: degraded (not omnidirectional), the best least-squares effort.
    let robot = Robot::with_alpha(Layout::symmetric4(0.5, 0.08).unwrap(), 2.5, 0.5).unwrap();
    let mut alloc = Allocator::new(&robot);
    alloc.set_healthy([false, true, false, true]);
    assert!(!alloc.is_omnidirectional());
    let r = alloc.allocate(&Acceleration::new(1.0, 0.0, 0.0), &SVector::repeat(1e9), AllocationMode::LeastEnergy);
    assert_eq!((r.forces[0], r.forces[2]), (0.0, 0.0));
    assert!(r.forces.iter().all(|f: &f64| f.is_finite()));
}

/// For the symmetric robot, least peak uses the kernel (1,-1,1,-1) to even out the wheels.
#[test]
fn least_peak_buys_acceleration() {
    let robot = Robot::with_alpha(Layout::symmetric4(60f64.to_radians(), 0.08).unwrap(), 2.5, 0.5).unwrap();
    let alloc = Allocator::new(&robot);
    let l = SVector::<f64, 4>::repeat(2.0);
    // Forward and turning at once loads the wheels unevenly under least energy.
    let a = Acceleration::new(3.0, 0.0, 40.0);
    let le = alloc.allocate(&a, &l, AllocationMode::LeastEnergy);
    let lp = alloc.allocate(&a, &l, AllocationMode::LeastPeak);
    assert!(lp.scale >= le.scale);
    let (le_peak, lp_peak) = (le.peak, lp.peak);
    assert!(lp_peak <= le_peak + 1e-12, "{lp_peak} > {le_peak}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]
    /// Wheel-speed desaturation: never above the limit; uniform keeps the twist's direction;
    /// rotation priority keeps omega whenever it fits alone.
    #[test]
    fn desaturation(vx in -5.0f64..5.0, vy in -5.0f64..5.0, om in -40.0f64..40.0, limit in 0.5f64..4.0) {
        let layout = Layout::<f64, 4>::symmetric4(0.5, 0.08).unwrap();
        let t = Twist::new(vx, vy, om);
        for p in [Priority::Uniform, Priority::Rotation, Priority::Translation] {
            let (out, k) = desaturate(&layout, &t, limit, p);
            prop_assert!(layout.wheel_speeds(&out).amax() <= limit * (1.0 + 1e-12));
            prop_assert!((0.0..=1.0).contains(&k));
            if p == Priority::Uniform {
                prop_assert!((out.to_vector() - t.to_vector() * k).norm() < 1e-12);
            }
        }
        let rot_only = layout.wheel_speeds(&Twist::new(0.0, 0.0, om)).amax();
        if rot_only <= limit {
            let (out, _) = desaturate(&layout, &t, limit, Priority::Rotation);
            prop_assert!((out.omega - om).abs() < 1e-12);
        }
    }

    /// The limiter keeps the direction of the change, and its accelerations and jerks.
    #[test]
    fn limiter_keeps_direction(vx in -3.0f64..3.0, vy in -3.0f64..3.0, om in -20.0f64..20.0, jerk in prop::option::of(20.0f64..200.0)) {
        let limits = MotionLimits::new(3.0, 30.0, jerk, 10.0, Priority::Uniform).unwrap();
        let mut lim = TwistLimiter::new(limits);
        let target = Twist::new(vx, vy, om);
        let dt = 0.002;
        let dir = target.to_vector().normalize();
        let mut last_a = Vector3::zeros();
        for _ in 0..5000 {
            let (r, a) = lim.update(&target, dt);
            let rv = r.to_vector();
            // From rest the reference stays on the segment from zero to the target.
            prop_assert!((rv - dir * rv.dot(&dir)).norm() <= 1e-9 * target.to_vector().norm().max(1.0));
            let av = a.to_vector();
            prop_assert!(av.xy().norm() <= 3.0 * (1.0 + 1e-9) && av.z.abs() <= 30.0 * (1.0 + 1e-9));
            if let Some(j) = jerk {
                let dj = (av - last_a) / dt;
                // Allowed to end abruptly on arrival.
                if (rv - target.to_vector()).norm() > 1e-9 {
                    prop_assert!(dj.xy().norm() <= j * (1.0 + 1e-6) + 1e-6, "jerk {} > {}", dj.xy().norm(), j);
                }
            }
            last_a = av;
        }
        prop_assert!((lim.reference().to_vector() - target.to_vector()).norm() < 1e-9);
    }

    /// The PID never exceeds its output limit, and its integral does not wind up.
    #[test]
    fn pid_limits_and_anti_windup(sp in -10.0f64..10.0, limit in 0.1f64..5.0) {
        let cfg = PidConfig::new(2.0, 5.0, 0.1, 0.01, limit).unwrap();
        let mut pid = Pid::<f64, 1>::new(cfg);
        let m = nalgebra::Vector1::new(0.0);
        for _ in 0..10_000 {
            let out = pid.update(&nalgebra::Vector1::new(sp), &m, 0.001);
            prop_assert!(out.x.abs() <= limit * (1.0 + 1e-12));
        }
        // After long saturation, reversing the error reverses the output at once.
        let out = pid.update(&nalgebra::Vector1::new(-sp), &m, 0.001);
        if sp.abs() * 2.0 > limit {
            prop_assert!(out.x * sp <= 0.0, "wound up: {} for error {}", out.x, -sp);
        }
    }
}

/// The errors `s u` (scalars `s > 0` along the unit `u`) at which one update of a PI loop
/// whose integral is `i` changes between integrating all of its increment and integrating
/// part of it, in closed form: where the unsaturated output `s (kp + ki dt) u + i` crosses
/// the limit (both roots of the quadratic: leaving the ball, and entering it from beyond),
/// and where the integral `i + s ki dt u` comes back to the norm of `i`.
fn boundaries<const K: usize>(cfg: &PidConfig<f64>, i: &SVector<f64, K>, u: &SVector<f64, K>, dt: f64) -> [f64; 3] {
    let k = cfg.kp + cfg.ki * dt;
    let (b, c) = (u.dot(i), i.norm_squared() - cfg.output_limit * cfg.output_limit);
    let root = (b * b - c).sqrt();
    [(-b + root) / k, (-b - root) / k, -2.0 * b / (cfg.ki * dt)]
}

/// A PI loop wound to integral `i` (known in closed form: `warm` updates at error `e0`
/// within the limit integrate `warm ki dt e0`), then, at each of its `boundaries` `s u`, one
/// update at `s (1 - eps) u` and one at `s (1 + eps) u` from that same state: the outputs
/// differ by at most the gains times the change of error. Where the output leaves the limit
/// it meets the limit, and stays there on the next update at the same error. Conditional
/// integration that skips the whole increment at the limit jumps by `ki dt |e|` there.
fn pid_is_continuous_at_the_limit<const K: usize>(
    cfg: PidConfig<f64>,
    e0: SVector<f64, K>,
    u: SVector<f64, K>,
    warm: usize,
) -> Result<(), TestCaseError> {
    let dt = 0.001;
    let mut pid = Pid::<f64, K>::new(cfg);
    let zero = SVector::<f64, K>::zeros();
    for _ in 0..warm {
        let out = pid.update(&e0, &zero, dt);
        prop_assume!(out.norm() < cfg.output_limit * (1.0 - 1e-6));
    }
    let i = e0 * (cfg.ki * dt * warm as f64);
    let u = u.normalize();
    let k = cfg.kp + cfg.ki * dt;
    for (which, s) in boundaries(&cfg, &i, &u, dt).into_iter().enumerate() {
        if !(s > 1e-3 && s < 1e6) {
            continue; // no such boundary on this ray, or too near zero error
        }
        for eps in [1e-9, 1e-6] {
            let (mut below, mut above) = (pid.clone(), pid.clone());
            let a = below.update(&(u * (s * (1.0 - eps))), &zero, dt);
            let b = above.update(&(u * (s * (1.0 + eps))), &zero, dt);
            let bound = 2.0 * k * s * eps + 1e-9 * cfg.output_limit;
            prop_assert!(
                (a - b).norm() <= bound,
                "boundary {} at {}, eps {}: |{} - {}| > {}",
                which,
                s,
                eps,
                a,
                b,
                bound
            );
            if which == 0 {
                let off = (b.norm() - cfg.output_limit).abs();
                prop_assert!(
                    off <= 2.0 * k * s * eps + 1e-9 * cfg.output_limit,
                    "eps {}: {} at limit {}",
                    eps,
                    b,
                    cfg.output_limit
                );
                // The next update at the same error: still at the limit (the integral kept what
                // it took to get there).
                let next = above.update(&(u * (s * (1.0 + eps))), &zero, dt);
                prop_assert!(
                    (next.norm() - cfg.output_limit).abs() <= 1e-9 * cfg.output_limit,
                    "fell back to {}",
                    next
                );
            }
        }
    }
    Ok(())
}

proptest! {
    #[test]
    fn pid_is_continuous_where_it_saturates(
        kp in 0.5f64..50.0,
        ki in 1.0f64..2000.0,
        limit in 0.1f64..30.0,
        towards in prop::array::uniform2(-1.0f64..1.0),
        wound in 0.0f64..0.95,
        u in prop::array::uniform2(-1.0f64..1.0),
        warm in 0usize..200,
    ) {
        let cfg = PidConfig::new(kp, ki, 0.0, 0.0, limit).unwrap();
        prop_assume!(Vector2::from(u).norm() > 1e-3 && Vector2::from(towards).norm() > 1e-3);
        // The warm-up's last output is (kp + ki dt warm) e0: a fraction `wound` of the limit.
        let e0 = Vector2::from(towards).normalize() * (wound * limit / (kp + ki * 0.001 * warm as f64));
        pid_is_continuous_at_the_limit(cfg, e0, Vector2::from(u), warm)?;
        let sign = if u[0] >= 0.0 { 1.0 } else { -1.0 };
        pid_is_continuous_at_the_limit(cfg, nalgebra::Vector1::new(e0.x), nalgebra::Vector1::new(sign), warm)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    /// With a derivative gain too (kd > 0, the output can start beyond the limit with the
    /// increment pointing back): after a measurement ramp of random length and rate at error
    /// `e0`, one more update from that state, at the ramp's next measurement, for each of
    /// 20,001 errors across three times the limit's range. Neighbouring outputs differ by at
    /// most twice the gains times the step of the error (the integral's fraction moves the
    /// output at most as fast as the error does, once more where it tapers beyond the
    /// limit); a jump of the integral, at any boundary, is far larger.
    #[test]
    fn pid_with_a_derivative_is_continuous(
        kp in 0.5f64..30.0,
        ki in 1.0f64..2000.0,
        kd in 0.01f64..1.0,
        limit in 0.5f64..20.0,
        rate in -40.0f64..40.0,
        e0 in -2.0f64..2.0,
        ramp in 0usize..1500,
    ) {
        let dt = 0.001;
        let cfg = PidConfig::new(kp, ki, kd, 0.0, limit).unwrap();
        let mut pid = Pid::<f64, 1>::new(cfg);
        let mut m = 0.0;
        for _ in 0..=ramp {
            m += rate * dt;
            let _ = pid.update(&nalgebra::Vector1::new(m + e0), &nalgebra::Vector1::new(m), dt);
        }
        m += rate * dt;
        let span = 3.0 * limit / kp;
        let n = 20_000;
        let step = 2.0 * span / f64::from(n);
        let bound = 2.0 * (kp + ki * dt) * step + 1e-9 * limit;
        let mut last: Option<f64> = None;
        for k in 0..=n {
            let e = -span + step * f64::from(k);
            let out = pid.clone().update(&nalgebra::Vector1::new(m + e), &nalgebra::Vector1::new(m), dt).x;
            if let Some(prev) = last {
                prop_assert!((out - prev).abs() <= bound, "at error {}: {} after {} (bound {})", e, out, prev, bound);
            }
            last = Some(out);
        }
    }
}

/// A derivative term that holds the output beyond its limit does not wind the integral up:
/// the measurement ramps at 40/s for 5 s with the error held at +0.1 (kd 0.5 times -40 puts
/// the output at -8, the limit), then stops. The output is at once what the small error
/// asks (kp e plus what 5 s at the limit may integrate, less than 0.5), and it follows the
/// error's reversal at once. Integrating while the output came back towards the limit from
/// beyond it, without bound, wound the integral up to the whole limit: 8 after the ramp,
/// 3,900 ticks to follow the reversal.
#[test]
fn pid_derivative_beyond_the_limit_does_not_wind_up() {
    let cfg = PidConfig::new(2.0, 20.0, 0.5, 0.0, 8.0).unwrap();
    let mut pid = Pid::<f64, 1>::new(cfg);
    let dt = 0.001;
    let mut m = 0.0;
    for _ in 0..5000 {
        m += 40.0 * dt;
        let out = pid.update(&nalgebra::Vector1::new(m + 0.1), &nalgebra::Vector1::new(m), dt);
        assert!(out.x <= -8.0 + 1e-9 || out.x.abs() <= 8.0, "{}", out.x);
    }
    let _ = pid.update(&nalgebra::Vector1::new(m + 0.1), &nalgebra::Vector1::new(m), dt); // the derivative settles
    let after = pid.update(&nalgebra::Vector1::new(m + 0.1), &nalgebra::Vector1::new(m), dt);
    assert!(after.x.abs() < 0.5, "wound up: {} after the ramp", after.x);
    let reversed = pid.update(&nalgebra::Vector1::new(m - 0.1), &nalgebra::Vector1::new(m), dt);
    assert!(reversed.x < 0.0, "{} for an error of -0.1", reversed.x);
}

/// Derivative on the measurement: a setpoint step gives no derivative kick.
#[test]
fn pid_no_derivative_kick() {
    let cfg = PidConfig::new(0.0, 0.0, 1.0, 0.0, 1e6).unwrap();
    let mut pid = Pid::<f64, 1>::new(cfg);
    let m = nalgebra::Vector1::new(1.0);
    pid.update(&nalgebra::Vector1::new(0.0), &m, 0.01);
    let out = pid.update(&nalgebra::Vector1::new(100.0), &m, 0.01);
    assert_eq!(out.x, 0.0);
    let out = pid.update(&nalgebra::Vector1::new(100.0), &nalgebra::Vector1::new(1.1), 0.01);
    assert!((out.x + 10.0).abs() < 1e-9, "kd * -(dm/dt) = -10, got {}", out.x);
    assert!(PidConfig::new(-1.0, 0.0, 0.0, 0.0, 1.0).is_err());
    assert!(PidConfig::new(1.0, f64::NAN, 0.0, 0.0, 1.0).is_err());
}

/// The motor feedforward: the voltage found gives back the force at that speed.
#[test]
fn motor_feedforward_inverts_the_motor() {
    let m = DcMotor {
        resistance: 0.942,
        torque_constant: 0.036,
        back_emf_constant: 0.036,
        gear_ratio: 50.0 / 15.0,
        efficiency: 0.9,
        supply_voltage: 24.0,
        current_limit: 10.0,
        wheel_radius: 0.025,
        ticks_per_wheel_revolution: 4096.0 * 50.0 / 15.0,
        inverted: true,
    }
    .validate()
    .unwrap();
    for (f, s) in [(1.0f64, 0.0f64), (-3.0, 1.5), (5.0, -2.0)] {
        let (v, sat) = m.voltage_for(f, s);
        assert!(!sat);
        let current = (v - m.back_emf(s)) / m.resistance;
        let force = current * m.gear_ratio * m.torque_constant * m.efficiency / m.wheel_radius;
        assert!((force - f).abs() < 1e-9);
    }
    let (v, sat) = m.voltage_for(1000.0, 0.0);
    assert!(sat && v == 24.0);
    assert_eq!(m.to_hardware(3.0), -3.0);
    // One wheel revolution in 1 s is 2 pi r m/s, sign flipped by the polarity.
    let ticks = m.ticks_per_wheel_revolution as i32;
    assert!((m.wheel_speed_from_ticks(ticks, 1.0) + std::f64::consts::TAU * 0.025).abs() < 1e-3);
    assert!(DcMotor { efficiency: 1.5, ..m }.validate().is_err());
}

proptest! {
    /// Exact SE(2) integration: n small steps of a constant twist equal one big step.
    #[test]
    fn odometry_is_exact(vx in -2.0f64..2.0, vy in -2.0f64..2.0, om in -10.0f64..10.0, steps in 1usize..50) {
        let t = Twist::new(vx, vy, om);
        let mut a = Odometry::at_origin(0.0);
        let mut b = Odometry::at_origin(0.0);
        a.update(&t, 0.5, None);
        for _ in 0..steps {
            b.update(&t, 0.5 / steps as f64, None);
        }
        let (pa, pb) = (a.pose(), b.pose());
        prop_assert!((pa.x - pb.x).abs() < 1e-9 && (pa.y - pb.y).abs() < 1e-9);
        prop_assert!(wrap_angle(pa.heading - pb.heading).abs() < 1e-9);
    }
}

#[test]
fn odometry_circle_and_frames() {
    // A full circle of radius v/omega comes back to the start, through (0, 2 v/omega) half way.
    let t = Twist::new(1.0, 0.0, 2.0);
    let (dx, dy, dth) = se2_displacement(&t, std::f64::consts::PI / 2.0);
    assert!(dx.abs() < 1e-12 && (dy - 1.0).abs() < 1e-12 && (dth - std::f64::consts::PI).abs() < 1e-12);
    // Field-relative: heading +90 deg, "up the field" (+x world) is the robot's -y.
    let b = field_to_body(&Twist::new(1.0, 0.0, 0.0), &Heading::from_angle(std::f64::consts::FRAC_PI_2));
    assert!((b.vx).abs() < 1e-12 && (b.vy + 1.0).abs() < 1e-12);
    // Turning about a point 0.1 m ahead: the centre moves sideways.
    let c = about_point(&Twist::new(0.0f64, 0.0, 1.0), &Vector2::new(0.1, 0.0));
    assert!((c.vy + 0.1).abs() < 1e-12 && c.vx.abs() < 1e-12);
    // With gyro weight 1 the rotation comes from the gyro's rate, not the wheels'.
    let mut o = Odometry::<f64>::at_origin(1.0);
    o.update(&Twist::new(0.0, 0.0, 1.0), 0.1, Some(0.3));
    assert!((o.pose().heading - 0.03).abs() < 1e-15);
    let mut o = Odometry::<f64>::at_origin(0.25);
    o.update(&Twist::new(0.0, 0.0, 1.0), 0.1, Some(0.2));
    assert!((o.pose().heading - 0.1 * (0.75 + 0.25 * 0.2)).abs() < 1e-15);
    assert!((wrap_angle(3.5) - (3.5 - std::f64::consts::TAU)).abs() < 1e-12);
}

/// The SE(2) coefficients against their closed forms, evaluated in f64 with libm (`sin`, and
/// `2 sin^2(t/2)` for `1 - cos t`): within a few ulps on both sides of the series' limit,
/// and the f32 ones within a few f32 ulps of the f64 values (no cancellation in f32).
#[test]
fn se2_coefficients_are_exact() {
    use omni_core::odometry::se2_coefficients;
    let exact = |t: f64| {
        if t == 0.0 {
            (1.0, 0.0)
        } else {
            let h = (t / 2.0).sin();
            (t.sin() / t, 2.0 * h * h / t)
        }
    };
    let mut worst = (0.0f64, 0.0f64);
    for k in -4000..=4000 {
        let t = k as f64 * 2.5e-5 * (1.0 + (k as f64).abs() * 1e-3); // dense near 0, to +-0.3 rad
        let (a, b) = se2_coefficients(t);
        let (ea, eb) = exact(t);
        worst.0 = worst.0.max((a - ea).abs() / ea.abs());
        if eb != 0.0 {
            worst.0 = worst.0.max((b - eb).abs() / eb.abs());
        }
        let (a32, b32) = se2_coefficients(t as f32);
        let (ea32, eb32) = exact(f64::from(t as f32));
        worst.1 = worst.1.max((f64::from(a32) - ea32).abs() / ea32.abs());
        if eb32 != 0.0 {
            worst.1 = worst.1.max((f64::from(b32) - eb32).abs() / eb32.abs());
        }
    }
    assert!(worst.0 < 4.0 * f64::EPSILON, "f64 relative error {}", worst.0);
    assert!(worst.1 < 4.0 * f64::from(f32::EPSILON), "f32 relative error {}", worst.1);
}

/// The heading's unit vector, turned a million times by random small angles without
/// trigonometry, stays the cosine and sine of its angle (f32 and f64) and of unit length.
#[test]
fn heading_pair_stays_exact() {
    // Bounds: unit length, pair against the accumulated angle, pair against the exact sum.
    fn run<T: omni_core::Real>(bounds: (f64, f64, f64)) {
        let mut h = Heading::<T>::from_angle(nalgebra::convert(0.4));
        let mut sum = 0.4f64;
        let mut x: u64 = 12345;
        for _ in 0..1_000_000 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let d = ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.45) * 0.04; // -0.018..0.022 rad
            let d: T = nalgebra::convert(d);
            h.turn(d);
            sum += nalgebra::try_convert::<T, f64>(d).unwrap();
        }
        let f = |v: T| nalgebra::try_convert::<T, f64>(v).unwrap();
        let (c, s) = (f(h.cos()), f(h.sin()));
        let errors = (
            (c * c + s * s - 1.0).abs(),
            wrap_angle(s.atan2(c) - f(h.angle())).abs(),
            wrap_angle(s.atan2(c) - wrap_angle(sum)).abs(),
        );
        assert!(errors.0 < bounds.0 && errors.1 < bounds.1 && errors.2 < bounds.2, "{errors:?} vs {bounds:?}");
    }
    // Before 0.3 (the angle summed plainly, the pair only ever turned): f64 (1.1e-16,
    // 1.8e-13, 1.1e-11); f32 (6.2e-8, 5.6e-5, 7.0e-6). Now the angle is a compensated sum and
    // the pair is taken from it every 64 turns (tests/odometry_precision.rs has the bounds).
    run::<f64>((1e-15, 1e-12, 1e-10)); // the third: the plain f64 sum it is checked against
    run::<f32>((2e-7, 4e-6, 4e-6));
}

/// A layout is refused, or it is driven exactly: one conditioning rule for the constructors
/// and the allocator. The review's reproduction (three wheels, `alpha = 1.22`, in f32: `D`'s
/// reciprocal condition 0.0248 passes the f32 floor of 0.0221) passed `Layout`, `Robot` and
/// `Controller::new`, but the allocator judged the conditioning of `M^-1 D^T` (0.0206)
/// instead, called it degraded with every motor healthy and gave (0.947, -0.026, -1.178)
/// for (1, 0, 0) m/s^2.
fn reviewed_layout_is_driven_exactly<T: omni_core::Real>(tolerance: f64) {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let wheels = [
        Wheel::new(c(-0.010438), c(-0.298004), c(4.745011), T::zero()),
        Wheel::new(c(-0.063837), c(0.077587), c(5.774506), T::zero()),
        Wheel::new(c(0.025995), c(-0.167811), c(4.970580), T::zero()),
    ];
    let robot = Robot::with_alpha(Layout::<T, 3>::from_wheels(wheels).unwrap(), c(3.660121), c(1.222065)).unwrap();
    let allocator = Allocator::new(&robot);
    assert!(allocator.is_omnidirectional());
    let wanted = Acceleration::new(T::one(), T::zero(), T::zero());
    let a = allocator.allocate(&wanted, &SVector::from_element(c(1e6)), AllocationMode::LeastEnergy);
    assert!((a.achieved.to_vector() - wanted.to_vector()).norm() < c(tolerance), "{:?}", a.achieved);
    // Through the controller: a step never reports DEGRADED with every motor healthy.
    let base =
        omni_core::presets::small_size_controller(&omni_core::presets::small_size_robot::<T>().unwrap()).unwrap();
    let config = omni_core::ControllerConfig::<T, 3> {
        traction_limits: SVector::from_element(c(5.0)),
        motors: [base.motors[0]; 3],
        mode: base.mode,
        translation: base.translation,
        rotation: base.rotation,
        wheel: base.wheel,
        translation_every: 1,
        rotation_every: 1,
        limits: base.limits,
        load_transfer: None,
        allocation: AllocationMode::LeastEnergy,
        slip: base.slip,
        command_timeout: base.command_timeout,
        gyro_weight: T::zero(),
        plausibility: base.plausibility,
        motor_monitor: base.motor_monitor,
        velocity_observer: base.velocity_observer,
    };
    let mut controller = omni_core::Controller::new(robot, config).unwrap();
    let m = omni_core::Measurements { wheel_speeds: SVector::<T, 3>::zeros(), gyro_rate: None };
    let out = controller.step(Some(omni_core::Command::body(Twist::new(T::one(), T::zero(), T::zero()))), &m, c(1e-3));
    assert!(out.status.omnidirectional && !out.status.faults.contains(omni_core::Faults::DEGRADED));
}

#[test]
fn the_reviewed_layout_is_driven_exactly() {
    reviewed_layout_is_driven_exactly::<f32>(1e-4);
    reviewed_layout_is_driven_exactly::<f64>(1e-12);
}

/// Every random three- and four-wheel layout that `Layout` and `Robot` accept (any mass and
/// `alpha` they accept, no filter of our own) is omnidirectional to the allocator with every
/// motor healthy, and its least-energy forces give the wanted acceleration to the scalar's
/// precision; in f64 and in f32. 20,000 layouts each (the review found 11 of 3,600 wrong).
fn accepted_layouts_are_driven_exactly<T: omni_core::Real, const N: usize>() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(N as u64 * 1000 + core::mem::size_of::<T>() as u64);
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let (mut accepted, mut worst) = (0, T::zero());
    for _ in 0..20_000 {
        let wheels: [Wheel<T>; N] = core::array::from_fn(|_| {
            let (x, y): (f64, f64) = (rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3));
            Wheel::new(c(x), c(y), c(rng.random_range(0.0..std::f64::consts::TAU)), T::zero())
        });
        let (mass, alpha): (f64, f64) = (rng.random_range(0.5..20.0), rng.random_range(0.05..3.0));
        let Ok(layout) = Layout::<T, N>::from_wheels(wheels) else { continue };
        let Ok(robot) = Robot::with_alpha(layout, c(mass), c(alpha)) else { continue };
        accepted += 1;
        let allocator = Allocator::new(&robot);
        assert!(allocator.is_omnidirectional(), "accepted but degraded: {wheels:?} mass {mass} alpha {alpha}");
        let r = robot.layout().radius();
        for wanted in [Acceleration::new(c(1.0), T::zero(), T::zero()), Acceleration::new(c(-0.3), c(0.7), c(2.0) / r)]
        {
            let a = allocator.allocate(&wanted, &SVector::from_element(c(1e9)), AllocationMode::LeastEnergy);
            // Errors in m/s^2, rotation times R.
            let e = a.achieved.to_vector() - wanted.to_vector();
            let err = (e.x * e.x + e.y * e.y + e.z * e.z * r * r).sqrt();
            let scale =
                (wanted.ax * wanted.ax + wanted.ay * wanted.ay + wanted.omega_dot * wanted.omega_dot * r * r).sqrt();
            worst = worst.max(err / scale);
        }
    }
    eprintln!("N = {N}, {} bytes: {accepted} of 20,000 accepted, worst relative error {worst:?}", size_of::<T>());
    assert!(accepted > 5_000, "{accepted}");
    // The accuracy the conditioning rule admits: the Gram matrix squares the condition number.
    let rcond = pinv::min_reciprocal_condition::<T>();
    assert!(worst < c(64.0) * T::default_epsilon() / (rcond * rcond), "worst relative error {worst:?}");
}

#[test]
fn every_accepted_layout_is_driven_exactly() {
    accepted_layouts_are_driven_exactly::<f64, 3>();
    accepted_layouts_are_driven_exactly::<f64, 4>();
    accepted_layouts_are_driven_exactly::<f32, 3>();
    accepted_layouts_are_driven_exactly::<f32, 4>();
}
