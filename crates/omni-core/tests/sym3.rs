//! The closed-form symmetric 3x3 eigen-solver and pseudoinverse against matrices built
//! from known eigen-decompositions `G = V diag(l) V^T` (random rotation `V`, chosen
//! eigenvalues, some of them zero): the oracle is the construction itself, and, for the
//! eigenvalues, also nalgebra's iterative solver.
// Exact results on exact input (multiples of the identity) are the point of some checks.
#![allow(clippy::float_cmp)]

use nalgebra::{Matrix3, Rotation3, Vector3};
use omni_core::sym3::{eigen, eigenvalues, psd_pseudoinverse};
use proptest::prelude::*;

fn rotation() -> impl Strategy<Value = Matrix3<f64>> {
    (-3.2f64..3.2, -3.2f64..3.2, -3.2f64..3.2)
        .prop_map(|(a, b, c)| Rotation3::from_scaled_axis(Vector3::new(a, b, c)).into_inner())
}

/// Eigenvalues spanning `1e-7 .. 1e3` on a log scale (sorted, largest first), the smallest
/// ones optionally exactly zero (rank 1 or 2).
fn spectrum() -> impl Strategy<Value = [f64; 3]> {
    (-7.0f64..3.0, -7.0f64..3.0, -7.0f64..3.0, 0usize..3).prop_map(|(a, b, c, zeros)| {
        let mut l = [10f64.powf(a), 10f64.powf(b), 10f64.powf(c)];
        l.sort_by(|x, y| y.total_cmp(x));
        for k in 0..zeros {
            l[2 - k] = 0.0;
        }
        l
    })
}

fn build(v: &Matrix3<f64>, l: &[f64; 3]) -> Matrix3<f64> {
    v * Matrix3::from_diagonal(&Vector3::from(*l)) * v.transpose()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Eigenvalues within a few eps of the largest, against the construction and against
    /// nalgebra's iterative solver; in f32 within a few f32 eps.
    #[test]
    fn eigenvalues_are_exact(v in rotation(), l in spectrum()) {
        let g = build(&v, &l);
        let got = eigenvalues(&g);
        let mut reference: Vec<f64> = g.symmetric_eigenvalues().iter().copied().collect();
        reference.sort_by(|x, y| y.total_cmp(x));
        for k in 0..3 {
            prop_assert!((got[k] - l[k]).abs() <= 16.0 * f64::EPSILON * l[0], "{got:?} vs {l:?}");
            prop_assert!((got[k] - reference[k]).abs() <= 16.0 * f64::EPSILON * l[0]);
        }
        let g32: Matrix3<f32> = nalgebra::convert(g);
        let got32 = eigenvalues(&g32);
        for k in 0..3 {
            prop_assert!((f64::from(got32[k]) - l[k]).abs() <= 16.0 * f64::from(f32::EPSILON) * l[0], "{got32:?} vs {l:?}");
        }
    }

    /// Orthonormal eigenvectors with `g v = lambda v`; an eigenvalue apart from the others
    /// has the constructed eigenvector (up to sign).
    #[test]
    fn eigenvectors(v in rotation(), l in spectrum()) {
        let g = build(&v, &l);
        let (values, vectors) = eigen(&g);
        for k in 0..3 {
            prop_assert!((g * vectors[k] - vectors[k] * values[k]).norm() <= 64.0 * f64::EPSILON * l[0]);
            for j in 0..3 {
                let want = if j == k { 1.0 } else { 0.0 };
                prop_assert!((vectors[k].dot(&vectors[j]) - want).abs() < 1e-14);
            }
            let gap = (0..3).filter(|&j| j != k).map(|j| (l[j] - l[k]).abs()).fold(f64::INFINITY, f64::min);
            if gap > 1e-3 * l[0] {
                let truth = v.column(k);
                prop_assert!(1.0 - vectors[k].dot(&truth).abs() < 1e-10, "{} vs {truth}", vectors[k]);
            }
        }
    }

    /// The pseudoinverse drops exactly the eigenvalues below the floor and inverts the rest:
    /// equal to `V diag(1/l or 0) V^T`, and the four Moore-Penrose conditions hold.
    #[test]
    fn pseudoinverse(v in rotation(), l in spectrum()) {
        let floor = 1e-6;
        let g = build(&v, &l);
        // Keep the test off the decision boundary and off repeated dropped eigenvalues of
        // rank two's construction (which only needs the dropped one to be simple).
        let near = l.iter().any(|x| *x > 0.0 && (x / l[0] / floor).log10().abs() < 0.5);
        prop_assume!(!near && l[0] > 0.0);
        let kept: Vec<f64> = l.iter().map(|x| if *x > floor * l[0] { 1.0 / x } else { 0.0 }).collect();
        let truth = v * Matrix3::from_diagonal(&Vector3::from_vec(kept)) * v.transpose();
        let p = psd_pseudoinverse(&g, floor);
        let scale = truth.amax().max(1.0 / l[0]);
        let rank_kept = l.iter().filter(|x| **x > floor * l[0]).count();
        let smallest_kept = l[rank_kept - 1];
        // The error of an inverse grows with the condition number of what it inverts.
        let tol = 64.0 * f64::EPSILON * l[0] / smallest_kept;
        prop_assert!((p - truth).amax() <= tol * scale, "{p}\nvs\n{truth}\nl = {l:?}");
        // G P G is G without the dropped eigenvalues (G itself when none is dropped).
        let truncated = build(&v, &l.map(|x| if x > floor * l[0] { x } else { 0.0 }));
        prop_assert!((g * p * g - truncated).amax() <= tol * g.amax());
        prop_assert!((p * g * p - p).amax() <= tol * scale);
        prop_assert!(((g * p) - (g * p).transpose()).amax() <= tol);
    }
}

/// Multiples of the identity and exact zeros.
#[test]
fn degenerate_matrices() {
    assert_eq!(eigenvalues(&(Matrix3::<f64>::identity() * 2.5)), [2.5; 3]);
    assert_eq!(eigenvalues(&Matrix3::<f64>::zeros()), [0.0; 3]);
    assert_eq!(psd_pseudoinverse(&Matrix3::<f64>::zeros(), 1e-6), Matrix3::zeros());
    let p = psd_pseudoinverse(&(Matrix3::<f64>::identity() * 4.0), 1e-6);
    assert!((p - Matrix3::identity() * 0.25).amax() < 1e-15);
}
