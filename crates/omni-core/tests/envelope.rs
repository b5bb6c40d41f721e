//! The motion envelope's closed forms against a simplex solver (microlp): at rest, where the
//! force box is the traction limits less the margin, the largest step from an origin along a
//! direction and the support function are linear programs over the wheel forces,
//! `max t  s.t.  C f = o + t u,  |f_k| <= l_k` and `max n . C f`. Three layouts (the paper's
//! four-wheel robot, a three-wheel kiwi drive, mecanum), random directions and origins.
#![allow(clippy::needless_range_loop)]

use microlp::{ComparisonOp, OptimizationDirection, Problem};
use nalgebra::{SMatrix, SVector, Vector3};
use omni_core::envelope::MotionEnvelope;
use omni_core::presets::{ec45_flat, small_size_robot};
use omni_core::{Acceleration, Layout, Robot, Twist};
use rand::{RngExt, SeedableRng};

/// `max t` with `C f = o + t u`, `|f_k| <= l` (None when infeasible), and `max n . C f`.
fn lp<const N: usize>(c: &SMatrix<f64, 3, N>, l: f64, o: &Vector3<f64>, u: &Vector3<f64>) -> (Option<f64>, f64) {
    let mut p = Problem::new(OptimizationDirection::Maximize);
    let t = p.add_var(1.0, (0.0, f64::INFINITY));
    let f: Vec<_> = (0..N).map(|_| p.add_var(0.0, (-l, l))).collect();
    for r in 0..3 {
        let mut row: Vec<_> = (0..N).map(|k| (f[k], c[(r, k)])).collect();
        row.push((t, -u[r]));
        p.add_constraint(&row, ComparisonOp::Eq, o[r]);
    }
    let step = p.solve().ok().map(|s| s.objective());
    let mut q = Problem::new(OptimizationDirection::Maximize);
    let n = c.tr_mul(u);
    for k in 0..N {
        q.add_var(n[k], (-l, l));
    }
    (step, q.solve().unwrap().objective())
}

fn check<const N: usize>(robot: &Robot<f64, N>, seed: u64) -> f64 {
    let traction = SVector::<f64, N>::from_element(4.905);
    let margin = 0.1;
    let envelope = MotionEnvelope::new(robot, &[ec45_flat(); N], &traction, 4.0, margin, 0.05).unwrap();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let c = robot.force_coupling();
    let mut worst: f64 = 0.0;
    for case in 0..300 {
        let mut r = || rng.random_range(-1.0..1.0);
        let u = Acceleration::new(r(), r(), 10.0 * r());
        // Origins inside (a quarter of a random wheel-force vector) and, for a third, none.
        let o = if case % 3 == 0 {
            Acceleration::zero()
        } else {
            let f = SVector::<f64, N>::from_fn(|_, _| 0.25 * 4.905 * (1.0 - margin) * rng.random_range(-1.0..1.0));
            Acceleration::from_vector(&(c * f))
        };
        let (step, support) = lp(c, 4.905 * (1.0 - margin), &o.to_vector(), &u.to_vector());
        let ours = envelope.max_step(&Twist::zero(), &o, &u);
        let oracle = step.expect("the origin is inside");
        let error = (ours - oracle).abs() / oracle.max(1.0);
        let support_error = (envelope.support(&Twist::zero(), &u) - support).abs() / support.abs().max(1.0);
        worst = worst.max(error).max(support_error);
        assert!(error < 1e-6, "case {case}: max_step {ours}, LP {oracle}");
        assert!(support_error < 1e-6, "case {case}: support {}, LP {support}", envelope.support(&Twist::zero(), &u));
    }
    worst
}

#[test]
fn the_largest_step_and_the_support_are_the_lps() {
    let paper = small_size_robot::<f64>().unwrap();
    let kiwi = Robot::with_alpha(Layout::<f64, 3>::regular(0.08, 0.0).unwrap(), 2.0, 0.5).unwrap();
    let mecanum = Robot::with_alpha(Layout::<f64, 4>::mecanum(0.1, 0.12).unwrap(), 3.0, 0.5).unwrap();
    let worst = [check(&paper, 1), check(&kiwi, 2), check(&mecanum, 3)];
    println!("worst relative difference from the LP: {worst:?}");
}
