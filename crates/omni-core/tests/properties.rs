//! Property tests of every algebraic identity of omni-core, over random valid layouts of
//! N = 3..8 wheels (omni and mecanum-like rollers mixed), in f32 and f64.
//!
//! The SVD pseudoinverse appears here only, as the oracle.

use nalgebra::{SMatrix, SVector};
use omni_core::Real;
use omni_core::{Acceleration, Layout, Robot, Twist, Wheel, pinv};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Largest absolute entry of a matrix difference, relative to the larger entry (or 1).
fn close<T: Real, const R: usize, const C: usize>(
    what: &str,
    a: &SMatrix<T, R, C>,
    b: &SMatrix<T, R, C>,
    tol: f64,
) -> Result<(), TestCaseError> {
    let scale = a.amax().max(b.amax()).max(T::one());
    let err = (a - b).amax() / scale;
    let tol: T = nalgebra::convert(tol);
    if err <= tol {
        Ok(())
    } else {
        Err(TestCaseError::fail(format!("{what}: relative error {err} > {tol}\n{a}\n{b}")))
    }
}

/// Random wheel: contact point 5..50 cm from the centre at any angle, any drive angle,
/// and half the time omni rollers, else a roller angle within +-50 degrees.
fn arb_wheel() -> impl Strategy<Value = (f64, f64, f64, f64)> {
    (0.05f64..0.5, 0.0f64..std::f64::consts::TAU, 0.0f64..std::f64::consts::TAU, prop_oneof![Just(0.0), -0.87f64..0.87])
}

/// Random layout whose reciprocal condition number is at least 0.05 (every real robot's
/// is far higher), converted to the scalar `T`.
fn arb_layout<T: Real, const N: usize>() -> impl Strategy<Value = Layout<T, N>> {
    prop::collection::vec(arb_wheel(), N).prop_filter_map("ill-conditioned layout", |ws| {
        let mut wheels = [Wheel::new(T::zero(), T::zero(), T::zero(), T::zero()); N];
        for (w, (r, a, drive, gamma)) in wheels.iter_mut().zip(ws) {
            let c = |x: f64| nalgebra::convert::<f64, T>(x);
            *w = Wheel::new(c(r * a.cos()), c(r * a.sin()), c(drive), c(gamma));
        }
        let layout = Layout::from_wheels(wheels).ok()?;
        let rc = pinv::reciprocal_condition(layout.velocity_coupling(), layout.radius());
        (rc > nalgebra::convert(0.05)).then_some(layout)
    })
}

/// The SVD pseudoinverse, the oracle: a one-sided (Hestenes) Jacobi SVD.
///
/// nalgebra's own `svd`/`pseudo_inverse` (0.35.0) is not used: on the symmetric robot's
/// `D` (phi = 0.353, R = 0.0554) it returns singular values 0.6968 and 0.1117 instead of
/// `2 sin phi = 0.6914` and `2R = 0.1108`, a reconstruction error of 0.043 (the known
/// nalgebra issue #1172). Jacobi rotations of column pairs are the textbook accurate SVD.
fn svd_pinv<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>) -> Result<SMatrix<T, C, R>, TestCaseError> {
    // Work on the tall orientation; pinv(A^T) = pinv(A)^T.
    if R < C {
        return svd_pinv(&m.transpose()).map(|p| p.transpose());
    }
    let mut a = nalgebra::DMatrix::from_column_slice(R, C, m.as_slice());
    let mut v = nalgebra::DMatrix::<T>::identity(C, C);
    let eps = T::default_epsilon();
    for _sweep in 0..60 {
        let mut rotated = false;
        for i in 0..C {
            for j in (i + 1)..C {
                let alpha = a.column(i).norm_squared();
                let beta = a.column(j).norm_squared();
                let gamma = a.column(i).dot(&a.column(j));
                if gamma.abs() <= eps * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (gamma + gamma);
                let t = zeta.signum() / (zeta.abs() + (T::one() + zeta * zeta).sqrt());
                let c = (T::one() + t * t).sqrt().recip();
                let s = c * t;
                for mat in [&mut a, &mut v] {
                    for r in 0..mat.nrows() {
                        let (x, y) = (mat[(r, i)], mat[(r, j)]);
                        mat[(r, i)] = c * x - s * y;
                        mat[(r, j)] = s * x + c * y;
                    }
                }
            }
        }
        if !rotated {
            break;
        }
    }
    // A V = U S: the column norms are the singular values.
    let mut p = nalgebra::DMatrix::<T>::zeros(C, R);
    let smax = (0..C).map(|k| a.column(k).norm()).fold(T::zero(), |x, y| x.max(y));
    for k in 0..C {
        let sigma = a.column(k).norm();
        if sigma <= smax * eps * nalgebra::convert((R * C) as f64) {
            return Err(TestCaseError::fail("oracle: rank deficient"));
        }
        // pinv = V S^-1 U^T = sum_k v_k (a_k / sigma^2)^T
        p += v.column(k) * (a.column(k) / (sigma * sigma)).transpose();
    }
    Ok(SMatrix::<T, C, R>::from_column_slice(p.as_slice()))
}

fn arb_vec<T: Real, const K: usize>() -> impl Strategy<Value = SVector<T, K>> {
    prop::collection::vec(-3.0f64..3.0, K)
        .prop_map(|v| SVector::<T, K>::from_iterator(v.into_iter().map(nalgebra::convert::<f64, T>)))
}

fn check_pinv<T: Real, const N: usize>(l: &Layout<T, N>, tol: f64) -> Result<(), TestCaseError> {
    let d = *l.velocity_coupling();
    let p = *l.velocity_coupling_pinv();
    close("D+ D = I", &(p * d), &SMatrix::<T, 3, 3>::identity(), tol)?;
    close("D D+ D = D", &(d * p * d), &d, tol)?;
    close("D+ D D+ = D+", &(p * d * p), &p, tol)?;
    let dp = d * p;
    close("D D+ symmetric", &dp, &dp.transpose(), tol)?;
    let pd = p * d;
    close("D+ D symmetric", &pd, &pd.transpose(), tol)?;
    let general = pinv::general(&d).ok_or_else(|| TestCaseError::fail("general pinv failed"))?;
    close("stored D+ = (D^T D)^-1 D^T", &p, &general, tol)?;
    let oracle = svd_pinv(&d)?;
    close("D+ = SVD oracle", &p, &oracle, tol)?;
    Ok(())
}

fn check_projector<T: Real, const N: usize>(
    l: &Layout<T, N>,
    v: SVector<T, 3>,
    m: SVector<T, N>,
    tol: f64,
) -> Result<(), TestCaseError> {
    let proj = l.projector();
    let d = *l.velocity_coupling();
    close("P symmetric", &proj, &proj.transpose(), tol)?;
    close("P idempotent", &(proj * proj), &proj, tol)?;
    close("P D = 0", &(proj * d), &SMatrix::<T, N, 3>::zeros(), tol)?;
    close("slip_residual = P m", &l.slip_residual(&m), &(proj * m), tol)?;
    let consistent = l.wheel_speeds(&Twist::from_vector(&v));
    close("slip_residual(D v) = 0", &l.slip_residual(&consistent), &SVector::<T, N>::zeros(), tol)?;
    close("twist(D v) = v", &l.twist(&consistent).to_vector(), &v, tol)?;
    prop_assert!(l.is_consistent(&consistent, nalgebra::convert(tol * 10.0)));
    let fixed = l.make_consistent(&m);
    close("make_consistent idempotent", &l.make_consistent(&fixed), &fixed, tol)?;
    close("make_consistent is consistent", &l.slip_residual(&fixed), &SVector::<T, N>::zeros(), tol)?;
    // Nearest consistent vector: no rigid motion's wheel speeds are closer to m.
    let other = (m - consistent).norm();
    let best = (m - fixed).norm();
    prop_assert!(best <= other * (T::one() + nalgebra::convert(tol)) + nalgebra::convert(tol));
    // Kernel basis: N - 3 orthonormal vectors spanning the range of P, annihilated by D^T.
    prop_assert_eq!(l.kernel_dim(), N - 3);
    prop_assert!(l.kernel_vector(N - 3).is_none());
    let mut basis = SMatrix::<T, N, N>::zeros();
    for k in 0..N - 3 {
        let g = l.kernel_vector(k).ok_or_else(|| TestCaseError::fail("missing kernel vector"))?;
        close("D^T g = 0", &(d.transpose() * g), &SVector::<T, 3>::zeros(), tol)?;
        basis.set_column(k, &g);
    }
    close("kernel basis orthonormal and spans range(P)", &(basis * basis.transpose()), &proj, tol)?;
    Ok(())
}

fn check_dynamics<T: Real, const N: usize>(
    l: &Layout<T, N>,
    a: SVector<T, 3>,
    g: SVector<T, N>,
    tol: f64,
) -> Result<(), TestCaseError> {
    let robot = Robot::with_alpha(l.clone(), nalgebra::convert(2.5), nalgebra::convert(0.5))
        .and_then(|r| r.with_wheel_mass(nalgebra::convert(if g[0] > T::zero() { 0.3 } else { 0.0 })))
        .map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let c = *robot.force_coupling();
    let cp = *robot.force_coupling_pinv();
    close("C C+ = I", &(c * cp), &SMatrix::<T, 3, 3>::identity(), tol)?;
    close("C C+ C = C", &(c * cp * c), &c, tol)?;
    close("C+ C C+ = C+", &(cp * c * cp), &cp, tol)?;
    let ccp = c * cp;
    close("C C+ symmetric", &ccp, &ccp.transpose(), tol)?;
    let cpc = cp * c;
    close("C+ C symmetric", &cpc, &cpc.transpose(), tol)?;
    let oracle = svd_pinv(&c)?;
    close("C+ = SVD oracle", &cp, &oracle, tol)?;
    let acc = Acceleration::from_vector(&a);
    let f = robot.forces(&acc);
    close("accelerations(forces(a)) = a", &robot.accelerations(&f).to_vector(), &a, tol)?;
    // Orthogonal to the kernel of C ...
    let k = robot.layout().projector() * g;
    close("C k = 0", &(c * k), &SVector::<T, 3>::zeros(), tol)?;
    let scale = (f.norm() * g.norm()).max(T::one());
    prop_assert!(f.dot(&k).abs() <= nalgebra::convert::<f64, T>(tol) * scale);
    // ... so of least norm among all solutions f + k.
    prop_assert!((f + k).norm() >= f.norm() * (T::one() - nalgebra::convert(tol)));
    // The turning term: the turning coupling times omega x v = (-omega vy, omega vx, 0), by
    // the full 3 x 3 product (turning_acceleration uses two columns).
    let twist = omni_core::Twist::from_vector(&a);
    let cross = SVector::<T, 3>::new(-twist.omega * twist.vy, twist.omega * twist.vx, T::zero());
    let turning = robot.turning_coupling() * cross;
    close("turning_acceleration = M_eff^-1 M (omega x v)", &robot.turning_acceleration(&twist), &turning, tol)?;
    close(
        "acceleration_for = dv/dt + turning",
        &robot.acceleration_for(&acc, &twist).to_vector(),
        &(a + turning),
        tol,
    )?;
    // Speed increments: dt D C f.
    let dt: T = nalgebra::convert(0.01);
    let expected = l.velocity_coupling() * (c * f) * dt;
    close("wheel_speed_increments", &robot.wheel_speed_increments(&f, dt), &expected, tol)?;
    Ok(())
}

macro_rules! layout_properties {
    ($($name:ident: $t:ty, $n:literal, $tol:expr;)*) => {$(
        mod $name {
            use super::*;
            proptest! {
                #![proptest_config(ProptestConfig::with_cases(128))]
                #[test]
                fn pseudoinverse_is_moore_penrose(l in arb_layout::<$t, $n>()) {
                    check_pinv(&l, $tol)?;
                }
                #[test]
                fn projector_and_consistency(l in arb_layout::<$t, $n>(), v in arb_vec::<$t, 3>(), m in arb_vec::<$t, $n>()) {
                    check_projector(&l, v, m, $tol)?;
                }
                #[test]
                fn least_norm_forces(l in arb_layout::<$t, $n>(), a in arb_vec::<$t, 3>(), g in arb_vec::<$t, $n>()) {
                    check_dynamics(&l, a, g, $tol)?;
                }
            }
        }
    )*};
}

layout_properties! {
    f64_n3: f64, 3, 1e-9;
    f64_n4: f64, 4, 1e-9;
    f64_n5: f64, 5, 1e-9;
    f64_n6: f64, 6, 1e-9;
    f64_n7: f64, 7, 1e-9;
    f64_n8: f64, 8, 1e-9;
    f32_n3: f32, 3, 2e-3;
    f32_n4: f32, 4, 2e-3;
    f32_n5: f32, 5, 2e-3;
    f32_n6: f32, 6, 2e-3;
    f32_n7: f32, 7, 2e-3;
    f32_n8: f32, 8, 2e-3;
}

/// The paper's closed forms equal the general path and the SVD oracle for every angle.
fn check_closed_forms<T: Real>(phi: f64, theta: f64, r: f64, tol: f64) -> Result<(), TestCaseError> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let fail = |e: omni_core::Error| TestCaseError::fail(format!("{e}"));
    let sym = Layout::<T, 4>::symmetric4(c(phi), c(r)).map_err(fail)?;
    check_pinv(&sym, tol)?;
    let asym = Layout::<T, 4>::asymmetric4(c(phi), c(theta), c(r)).map_err(fail)?;
    check_pinv(&asym, tol)?;
    // With theta = phi the asymmetric closed form is the symmetric one.
    close(
        "asymmetric(phi, phi) = symmetric(phi)",
        &pinv::asymmetric4(c(phi), c(phi), c(r)),
        &pinv::symmetric4(c(phi), c(r)),
        tol,
    )?;
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn closed_forms_f64(phi in 0.1f64..1.47, theta in 0.1f64..1.47, r in 0.03f64..0.5) {
        check_closed_forms::<f64>(phi, theta, r, 1e-9)?;
    }
    #[test]
    fn closed_forms_f32(phi in 0.1f64..1.47, theta in 0.1f64..1.47, r in 0.03f64..0.5) {
        check_closed_forms::<f32>(phi, theta, r, 1e-3)?;
    }
}

/// The paper's "effective motors" by brute force: the linear program
/// `max F  s.t.  D^T f = F (u, 0), |f_i| <= 1, f_k = 0 for failed wheels` solved by
/// enumerating its basic solutions (all but two healthy forces at +-1, then a 3x3 solve).
fn effective_motors_oracle<const N: usize>(l: &Layout<f64, N>, heading: f64, healthy: &[bool; N]) -> f64 {
    let d = l.velocity_coupling();
    let g = |k: usize| d.row(k).transpose();
    let w = nalgebra::Vector3::new(heading.cos(), heading.sin(), 0.0);
    let live: Vec<usize> = (0..N).filter(|&k| healthy[k]).collect();
    let mut best = 0.0f64;
    for (a, &i) in live.iter().enumerate() {
        for &j in &live[a + 1..] {
            let others: Vec<usize> = live.iter().copied().filter(|&k| k != i && k != j).collect();
            let m = nalgebra::Matrix3::from_columns(&[g(i), g(j), -w]);
            let Some(inv) = m.try_inverse() else { continue };
            for signs in 0..(1u32 << others.len()) {
                let mut rhs = nalgebra::Vector3::zeros();
                for (b, &k) in others.iter().enumerate() {
                    let s = if signs >> b & 1 == 1 { 1.0 } else { -1.0 };
                    rhs -= g(k) * s;
                }
                let x = inv * rhs;
                if x[0].abs() <= 1.0 + 1e-9 && x[1].abs() <= 1.0 + 1e-9 {
                    best = best.max(x[2]);
                }
            }
        }
    }
    best
}

macro_rules! effective_motor_properties {
    ($($name:ident: $n:literal;)*) => {$(
        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]
            #[test]
            fn $name(l in arb_layout::<f64, $n>(), heading in 0.0f64..std::f64::consts::TAU, failed in 0usize..$n) {
                let all = [true; $n];
                let got = l.effective_motors(heading).map_err(|e| TestCaseError::fail(format!("{e}")))?;
                let want = effective_motors_oracle(&l, heading, &all);
                prop_assert!((got - want).abs() <= 1e-7 * want.max(1.0), "all motors: {} vs LP {}", got, want);
                let mut healthy = all;
                healthy[failed] = false;
                let got = l.effective_motors_with(heading, &healthy).map_err(|e| TestCaseError::fail(format!("{e}")))?;
                let want = effective_motors_oracle(&l, heading, &healthy);
                prop_assert!((got - want).abs() <= 1e-7 * want.max(1.0), "motor {} failed: {} vs LP {}", failed, got, want);
                // The velocity envelope: the top speed drives the busiest wheel exactly at the limit.
                let top = l.top_speed(heading, 3.0).map_err(|e| TestCaseError::fail(format!("{e}")))?;
                let s = l.wheel_speeds(&Twist::new(top * heading.cos(), top * heading.sin(), 0.0));
                prop_assert!((s.amax() - 3.0).abs() < 1e-9);
            }
        }
    )*};
}

effective_motor_properties! {
    effective_motors_n4: 4;
    effective_motors_n5: 5;
    effective_motors_n6: 6;
}

/// Any f32 including NaN, the infinities, both zeros and subnormals (from its bits).
fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        any::<u32>().prop_map(f32::from_bits),
        prop::sample::select(vec![f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -0.0, 1.0, -1.0]),
    ]
}

/// Equal as `core` defines max and min: the same bits, except that a zero may come back with
/// either sign when both operands are zeros (IEEE 754 maxNum leaves that open).
fn same_extremum(ours: f64, core: f64) -> bool {
    ours.to_bits() == core.to_bits() || (ours == 0.0 && core == 0.0) || (ours.is_nan() && core.is_nan())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4096))]
    /// `real::max` and `real::min` (a compare and a select, used per tick) are core's
    /// `f32::max`/`f64::max` and `min` for every input, NaN included: a NaN operand is ignored.
    #[test]
    fn real_max_and_min_are_cores(a in any_f32(), b in any_f32(), wide in any::<(u64, u64)>()) {
        let ok32 = |ours: f32, core: f32| same_extremum(f64::from(ours), f64::from(core));
        prop_assert!(ok32(omni_core::real::max(a, b), a.max(b)), "max({a}, {b})");
        prop_assert!(ok32(omni_core::real::min(a, b), a.min(b)), "min({a}, {b})");
        let (x, y) = (f64::from_bits(wide.0), f64::from_bits(wide.1));
        for (x, y) in [(x, y), (x, f64::NAN), (f64::NAN, y), (f64::from(a), f64::from(b))] {
            prop_assert!(same_extremum(omni_core::real::max(x, y), x.max(y)), "max({x}, {y})");
            prop_assert!(same_extremum(omni_core::real::min(x, y), x.min(y)), "min({x}, {y})");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2048))]
    /// `real::all_finite` (a sum of `x - x`, no early exit) agrees with `is_finite` on every
    /// value, for any mix of finite numbers (the largest included), infinities and NaNs.
    #[test]
    fn all_finite_is_every_is_finite(values in prop::collection::vec(any_f32(), 0..9)) {
        let want = values.iter().all(|x| x.is_finite());
        prop_assert_eq!(omni_core::real::all_finite(values.iter()), want);
        let wide: Vec<f64> = values.iter().map(|x| f64::from(*x) * 1e300).collect();
        prop_assert_eq!(omni_core::real::all_finite(wide.iter()), wide.iter().all(|x| x.is_finite()));
    }
}

/// The load-transfer model's traction limits are those of `traction_limits` (which solves
/// for the loads from scratch), also when wheels lift; and while every wheel carries load,
/// the loads balance the weight and the pitch and roll moments of the acceleration. In `T`
/// (the layout `l` rounded to it), against the `f64` solve and the closed-form balances:
/// relative tolerance `tol` (1e-9 for `f64`; for `f32`, whose rounding the loads' solve
/// amplifies by the conditioning of the balances, see `F32_LOADS`). In `f32` the limits
/// are compared only while the `f64` loads keep every wheel clear of lifting: near a wheel's
/// lift-off the two may lift different wheels for a tick, and once wheels lift, f32 refuses
/// the balances of nearly collinear wheels (Hadamard ratio below 4.9e-4) that f64 still
/// solves, and may then load other wheels (by up to half the weight on this strategy's
/// layouts, none of them a preset's).
fn check_load_transfer<T: Real, const N: usize>(
    l: &Layout<f64, N>,
    ax: f64,
    ay: f64,
    tol: f64,
) -> Result<(), TestCaseError> {
    use omni_core::traction::{GRAVITY, LoadTransferModel, drive_shares, traction_limits};
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let (mass, h, mu) = (2.5, 0.06, 0.8);
    let wheels = l.wheels().map(|w| Wheel::new(c(w.position.x), c(w.position.y), c(w.drive_angle), c(w.roller_angle)));
    let Ok(lt) = Layout::from_wheels(wheels) else {
        return Ok(());
    };
    // The same layout as exactly as `T` holds it, in f64 for the oracles.
    let wide = lt.wheels().map(|w| {
        let f = |x: T| nalgebra::try_convert::<T, f64>(x).unwrap_or(f64::NAN);
        Wheel::new(f(w.position.x), f(w.position.y), f(w.drive_angle), f(w.roller_angle))
    });
    let Ok(l) = Layout::from_wheels(wide) else {
        return Ok(()); // at the edge of the layouts accepted, rounding moved it past
    };
    let (ax, ay) =
        (nalgebra::try_convert::<T, f64>(c(ax)).unwrap_or(ax), nalgebra::try_convert::<T, f64>(c(ay)).unwrap_or(ay));
    // Wheels nearly on one line (kinematically fine) cannot balance a moment: refused.
    let Ok(model) = LoadTransferModel::new(&lt, c(mass), c(h), c(mu)) else {
        return Ok(());
    };
    let got = model.limits(&lt, &Acceleration::new(c(ax), c(ay), T::zero()));
    let got: SVector<f64, N> = got.map(|x| nalgebra::try_convert::<T, f64>(x).unwrap_or(f64::NAN));
    let a = Acceleration::new(ax, ay, 0.0);
    let want = traction_limits(&l, mass, h, mu, &a).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let shares = drive_shares(&l) * mu;
    let weight = mass * GRAVITY;
    let clear = want.component_div(&shares).iter().all(|n| *n > 0.01 * weight);
    if tol <= 1e-9 || clear {
        close("load-transfer limits", &got, &want, tol)?;
    }
    prop_assert!(got.iter().all(|x| *x >= 0.0));
    let loads = got.component_div(&shares);
    // Independent of both: the wheels carry the weight, no more and no less, also once some
    // have lifted (unless none is left).
    prop_assert!(
        (loads.sum() - weight).abs() <= tol * weight || loads.iter().all(|n| *n == 0.0),
        "the loads {} carry {} N of a weight of {} N",
        loads,
        loads.sum(),
        weight
    );
    // While every wheel carries load, they also balance the pitch and roll moments of the
    // acceleration. (Once wheels lift, a moment the robot could balance can be missed, as
    // `normal_loads` says: not checked.)
    if loads.iter().all(|n| *n > tol * weight) {
        let x: f64 = l.wheels().iter().zip(loads.iter()).map(|(w, n)| n * w.position.x).sum();
        let y: f64 = l.wheels().iter().zip(loads.iter()).map(|(w, n)| n * w.position.y).sum();
        let arm = l.wheels().iter().map(|w| w.position.norm()).fold(0.0, f64::max);
        prop_assert!(
            (x + mass * h * ax).abs() <= tol * weight * arm && (y + mass * h * ay).abs() <= tol * weight * arm,
            "moments {} and {} N m, want {} and {}",
            x,
            y,
            -mass * h * ax,
            -mass * h * ay
        );
    }
    Ok(())
}

macro_rules! load_transfer_properties {
    ($($name:ident: $n:literal;)*) => {$(
        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]
            #[test]
            fn $name(l in arb_layout::<f64, $n>(), ax in -80.0f64..80.0, ay in -80.0f64..80.0, gentle in 0.02f64..0.3) {
                for k in [1.0, gentle] {
                    // Smaller accelerations too, where wheels lift without the robot tipping.
                    check_load_transfer::<f64, $n>(&l, ax * k, ay * k, 1e-9)?;
                    check_load_transfer::<f32, $n>(&l, ax * k, ay * k, F32_LOADS)?;
                }
            }
        }
    )*};
}

/// The relative tolerance of the `f32` loads: 2^-23 amplified by the conditioning the
/// load-transfer model accepts.
const F32_LOADS: f64 = 1e-3;

load_transfer_properties! {
    load_transfer_n3: 3;
    load_transfer_n4: 4;
    load_transfer_n6: 6;
}

/// The error of `f32`'s sine and cosine at `x` against libm's `f64` ones (whose error, below
/// 1.2e-16, does not matter here): (absolute, relative of the sine).
fn sin_cos_f32_error(x: f32) -> (f64, f64) {
    let (s, c) = x.real_sin_cos();
    let (ws, wc) = (libm::sin(f64::from(x)), libm::cos(f64::from(x)));
    let absolute = (f64::from(s) - ws).abs().max((f64::from(c) - wc).abs());
    let relative = if ws == 0.0 { 0.0 } else { ((f64::from(s) - ws) / ws).abs() };
    (absolute, relative)
}

/// 2^-23, one unit in the last place of 1 in f32.
const ULP_OF_ONE: f64 = f32::EPSILON as f64;

/// The single-precision sine and cosine (`Real::real_sin_cos` for `f32`, no double-precision
/// arithmetic) on an even grid of 10^6 points in each of [-8192, 8192], [-4, 4] and
/// [-pi/4, pi/4]: within one unit in the last place of 1 of the exact values, and the sine
/// within two units of its own magnitude for |x| <= pi/4 (libm's `sinf`, for comparison,
/// reaches 3.0e-8 on the first grid; this one 9.2e-8, printed with `--nocapture`).
#[test]
fn f32_sin_cos_against_f64() {
    let n = 1_000_000u32;
    let (mut absolute, mut relative) = (0.0f64, 0.0f64);
    for range in [8192.0f32, 4.0, core::f32::consts::FRAC_PI_4] {
        for i in 0..=n {
            #[allow(clippy::cast_precision_loss)]
            let x = -range + 2.0 * range * (i as f32 / n as f32);
            let (a, r) = sin_cos_f32_error(x);
            absolute = absolute.max(a);
            if x.abs() <= core::f32::consts::FRAC_PI_4 {
                relative = relative.max(r);
            }
        }
    }
    println!(
        "f32 sin/cos: worst absolute error {absolute:e}, worst relative error of sin on [-pi/4, pi/4] {relative:e}"
    );
    assert!(absolute <= ULP_OF_ONE, "absolute error {absolute:e}");
    assert!(relative <= 2.0 * ULP_OF_ONE, "relative error {relative:e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4096))]
    /// The same bounds at random points: `x` uniform in the range, `bits` any f32 from its
    /// bits (so every binade: the tiny and subnormal ones too). Beyond |x| = 8192 libm's own
    /// values, NaN for NaN and the infinities, and the tangent is the quotient.
    #[test]
    fn f32_sin_cos_anywhere(x in -8192.0f32..8192.0, bits in any_f32()) {
        for x in [x, bits] {
            let (s, c) = x.real_sin_cos();
            if x.is_finite() && x.abs() <= 8192.0 {
                let (a, r) = sin_cos_f32_error(x);
                prop_assert!(a <= ULP_OF_ONE, "absolute error {:e} at {}", a, x);
                prop_assert!(x.abs() > core::f32::consts::FRAC_PI_4 || r <= 2.0 * ULP_OF_ONE, "relative error {:e} at {}", r, x);
            } else if x.is_finite() {
                prop_assert!(s.to_bits() == libm::sinf(x).to_bits() && c.to_bits() == libm::cosf(x).to_bits());
            } else {
                prop_assert!(s.is_nan() && c.is_nan());
            }
            let t = x.real_tan();
            prop_assert!(t.to_bits() == (s / c).to_bits() || (t.is_nan() && (s / c).is_nan()));
        }
    }
}

/// The sine keeps the sign of zero and is the identity below 2^-12, as IEEE 754 and libm
/// have it; the cosine of zero is one.
#[test]
fn f32_sin_of_zero_and_tiny() {
    for x in [0.0f32, -0.0, f32::from_bits(1), -f32::from_bits(1), f32::MIN_POSITIVE, 1e-5, -2.4e-4] {
        let (s, c) = x.real_sin_cos();
        assert_eq!(s.to_bits(), x.to_bits(), "sin({x:e})");
        assert_eq!(c.to_bits(), 1.0f32.to_bits(), "cos({x:e})");
        assert_eq!(s.to_bits(), libm::sinf(x).to_bits(), "libm sin({x:e})");
    }
}
