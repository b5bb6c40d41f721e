//! Least-peak allocation against an independent oracle: the linear program
//! `min t  s.t.  C_h f = a,  |f_k| <= t l_k` solved by a simplex solver (microlp) in f64,
//! for random and structured layouts (mecanum, the paper's symmetric and asymmetric robots,
//! regular n-gons) with unequal limits and failed motors, in f32 and f64.
//!
//! Claims checked: the least peak is within 0.1 % of the optimum in every case, never worse
//! than least energy, and gives the wanted acceleration.
#![allow(clippy::needless_range_loop, clippy::float_cmp)]

use microlp::{ComparisonOp, OptimizationDirection, Problem};
use nalgebra::{SMatrix, SVector, Vector3};
use omni_core::{Acceleration, AllocationMode, Allocator, Layout, Real, Robot, Wheel};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// The optimum of the linear program, or None when it is infeasible.
fn lp_optimum<const N: usize>(
    c: &SMatrix<f64, 3, N>,
    healthy: &[bool; N],
    l: &SVector<f64, N>,
    a: &Vector3<f64>,
) -> Option<f64> {
    let mut p = Problem::new(OptimizationDirection::Minimize);
    let t = p.add_var(1.0, (0.0, f64::INFINITY));
    let f: Vec<_> = (0..N)
        .map(|k| p.add_var(0.0, if healthy[k] { (f64::NEG_INFINITY, f64::INFINITY) } else { (0.0, 0.0) }))
        .collect();
    for k in 0..N {
        p.add_constraint([(f[k], 1.0), (t, -l[k])], ComparisonOp::Le, 0.0);
        p.add_constraint([(f[k], -1.0), (t, -l[k])], ComparisonOp::Le, 0.0);
    }
    for r in 0..3 {
        let row: Vec<_> = (0..N).map(|k| (f[k], c[(r, k)])).collect();
        p.add_constraint(&row, ComparisonOp::Eq, a[r]);
    }
    p.solve().ok().map(|s| s.objective())
}

/// The robot's parameters, so that the same robot can be built in f32 and f64.
#[derive(Clone, Debug)]
enum Shape {
    Wheels(Vec<(f64, f64, f64, f64)>),
    Mecanum(f64, f64),
    Symmetric(f64),
    Asymmetric(f64, f64),
    Regular(f64),
}

fn robot<T: Real, const N: usize>(shape: &Shape) -> Option<Robot<T, N>> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let layout: Layout<T, N> = match shape {
        Shape::Wheels(ws) => {
            let mut wheels = [Wheel::new(T::zero(), T::zero(), T::zero(), T::zero()); N];
            for (w, (r, a, d, g)) in wheels.iter_mut().zip(ws) {
                *w = Wheel::new(c(r * a.cos()), c(r * a.sin()), c(*d), c(*g));
            }
            Layout::from_wheels(wheels).ok()?
        }
        Shape::Mecanum(l, w) => {
            let m = Layout::<T, 4>::mecanum(c(*l), c(*w)).ok()?;
            Layout::from_wheels(m.wheels().to_vec().try_into().ok()?).ok()?
        }
        Shape::Symmetric(phi) => {
            let m = Layout::<T, 4>::symmetric4(c(*phi), c(0.08)).ok()?;
            Layout::from_wheels(m.wheels().to_vec().try_into().ok()?).ok()?
        }
        Shape::Asymmetric(phi, theta) => {
            let m = Layout::<T, 4>::asymmetric4(c(*phi), c(*theta), c(0.08)).ok()?;
            Layout::from_wheels(m.wheels().to_vec().try_into().ok()?).ok()?
        }
        Shape::Regular(offset) => Layout::regular(c(0.1), c(*offset)).ok()?,
    };
    Robot::with_alpha(layout, c(2.5), c(0.5)).ok()?.with_wheel_mass(c(0.26)).ok()
}

fn shape<const N: usize>() -> impl Strategy<Value = Shape> {
    let wheels = prop::collection::vec(
        (
            0.05f64..0.4,
            0.0f64..std::f64::consts::TAU,
            0.0f64..std::f64::consts::TAU,
            prop_oneof![Just(0.0), -0.8f64..0.8],
        ),
        N,
    )
    .prop_map(Shape::Wheels);
    if N == 4 {
        prop_oneof![
            2 => wheels,
            1 => (0.05f64..0.4, 0.05f64..0.4).prop_map(|(l, w)| Shape::Mecanum(l, w)),
            1 => (0.1f64..1.4).prop_map(Shape::Symmetric),
            1 => (0.1f64..1.4, 0.1f64..1.4).prop_map(|(p, t)| Shape::Asymmetric(p, t)),
        ]
        .boxed()
    } else {
        prop_oneof![2 => wheels, 1 => (0.0f64..1.0).prop_map(Shape::Regular)].boxed()
    }
}

/// Limits: all equal (the structured, degenerate case) or unequal.
fn limits<const N: usize>() -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![(0.5f64..5.0).prop_map(|l| vec![l; N]), prop::collection::vec(0.5f64..5.0, N)]
}

/// Worst relative excess over the optimum seen, and whether least energy was ever better.
fn check<T: Real, const N: usize>(
    shape: &Shape,
    l: &[f64],
    a: [f64; 3],
    failed: Option<usize>,
) -> Result<Option<f64>, TestCaseError> {
    let (Some(r64), Some(r)) = (robot::<f64, N>(shape), robot::<T, N>(shape)) else { return Ok(None) };
    let mut healthy = [true; N];
    if let Some(k) = failed {
        healthy[k % N] = false;
    }
    let mut alloc = Allocator::new(&r);
    alloc.set_healthy(healthy);
    if !alloc.is_omnidirectional() {
        return Ok(None);
    }
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let back = |x: T| nalgebra::try_convert::<T, f64>(x).unwrap_or(f64::NAN);
    let lt = SVector::<T, N>::from_iterator(l.iter().map(|x| c(*x)));
    let lf = SVector::<f64, N>::from_iterator(l.iter().copied());
    let wanted = Acceleration::new(c(a[0]), c(a[1]), c(a[2]));
    let peak = alloc.allocate(&wanted, &lt, AllocationMode::LeastPeak);
    let energy = alloc.allocate(&wanted, &lt, AllocationMode::LeastEnergy);
    let mut c64 = *r64.force_coupling();
    for k in 0..N {
        if !healthy[k] {
            c64.column_mut(k).fill(0.0);
        }
    }
    let av = Vector3::from(a);
    let Some(opt) = lp_optimum(&c64, &healthy, &lf, &av) else { return Err(TestCaseError::fail("LP infeasible")) };
    let forces = peak.forces.map(back) / back(peak.scale);
    let got = (0..N).map(|k| forces[k].abs() / l[k]).fold(0.0, f64::max);
    let eps = back(T::default_epsilon());
    // The forces give the wanted acceleration (before scaling), to the scalar's precision
    // times the square of the condition number (the allocation inverts the Gram matrix).
    let rc = omni_core::pinv::reciprocal_condition(&c64.transpose(), 1.0);
    let achieved = c64 * forces;
    prop_assert!(
        (achieved - av).norm() <= 1e2 * eps / (rc * rc) * av.norm().max(1.0),
        "C f = {achieved} vs {av}, rcond {rc}"
    );
    for k in 0..N {
        if !healthy[k] {
            prop_assert!(forces[k] == 0.0);
        }
    }
    let excess = if opt > 1e-9 { got / opt - 1.0 } else { got };
    prop_assert!(excess <= 1e-3, "least peak {got} vs optimum {opt} ({:.3} % above)", 100.0 * excess);
    prop_assert!(
        back(peak.peak) <= back(energy.peak),
        "worse than least energy: {} vs {}",
        back(peak.peak),
        back(energy.peak)
    );
    Ok(Some(excess))
}

macro_rules! least_peak_tests {
    ($($name:ident: $t:ty, $n:literal;)*) => {$(
        proptest! {
            #![proptest_config(ProptestConfig::with_cases(400))]
            #[test]
            fn $name(
                s in shape::<$n>(),
                l in limits::<$n>(),
                a in (-8.0f64..8.0, -8.0f64..8.0, -80.0f64..80.0),
                failed in prop::option::weighted(0.3, 0usize..$n),
            ) {
                check::<$t, $n>(&s, &l, [a.0, a.1, a.2], failed)?;
            }
        }
    )*};
}

least_peak_tests! {
    least_peak_f64_n3: f64, 3;
    least_peak_f64_n4: f64, 4;
    least_peak_f64_n5: f64, 5;
    least_peak_f64_n6: f64, 6;
    least_peak_f64_n8: f64, 8;
    least_peak_f32_n3: f32, 3;
    least_peak_f32_n4: f32, 4;
    least_peak_f32_n5: f32, 5;
    least_peak_f32_n6: f32, 6;
    least_peak_f32_n7: f32, 7;
    least_peak_f32_n8: f32, 8;
}

/// The figure of the reliability report: 20,000 random four-wheel cases in f32 (the
/// firmware's precision), worst excess over the optimum.
#[test]
fn least_peak_f32_worst_of_20000() {
    let mut runner =
        proptest::test_runner::TestRunner::new(ProptestConfig { cases: 20_000, ..ProptestConfig::default() });
    let worst = std::cell::Cell::new(0.0f64);
    let strategy = (shape::<4>(), limits::<4>(), (-8.0f64..8.0, -8.0f64..8.0, -80.0f64..80.0));
    runner
        .run(&strategy, |(s, l, a)| {
            if let Some(e) = check::<f32, 4>(&s, &l, [a.0, a.1, a.2], None)? {
                worst.set(worst.get().max(e));
            }
            Ok(())
        })
        .unwrap();
    eprintln!("least peak, f32, N = 4, 20,000 cases: worst {:.2e} above the LP optimum", worst.get());
    assert!(worst.get() <= 1e-3);
}
