//! Force allocation: which wheel forces give a wanted acceleration, with failed motors and
//! traction limits.
//!
//! * **Least energy** (the paper's choice): `f = C_h+ a`, the least-norm forces of the
//!   healthy wheels (`C_h` is `C` with the failed motors' columns zeroed).
//! * **Least peak**: of all forces with `C_h f = a` (they differ by kernel components of
//!   `C_h`, which move nothing), the one whose largest `|f_i| / limit_i` is smallest: this
//!   buys acceleration before any wheel slips. The smallest peak is the gauge of `a` in the
//!   zonotope `{C_h f : |f_i| <= limit_i}`, found exactly over its facet normals; the
//!   forces follow by descending facet, edge, vertex (`min_peak`). Exact for any N, no
//!   iteration, no allocation.
//!
//! Only when even the best forces exceed a limit are they scaled down uniformly, so that
//! the most loaded wheel sits at its limit and the acceleration keeps its direction.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::dynamics::Robot;
use crate::motion::Acceleration;
use crate::real::Real;
use crate::{pinv, sym3};

/// How forces are chosen among all that give the wanted acceleration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum AllocationMode {
    /// Least-norm forces `C+ a` (least copper loss).
    #[default]
    LeastEnergy,
    /// Least largest `|f_i| / limit_i`: the most acceleration before a wheel slips.
    LeastPeak,
}

/// The result of one allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Allocation<T: Real, const N: usize> {
    /// Wheel forces, N; exactly zero for failed motors; within the limits.
    pub forces: SVector<T, N>,
    /// The acceleration these forces give (`C_h f`).
    pub achieved: Acceleration<T>,
    /// The factor (0..1] by which the forces were scaled down to meet the limits.
    pub scale: T,
    /// The largest `|f_i| / limit_i` before scaling (1 means exactly at a limit).
    pub peak: T,
}

/// Allocates accelerations to the healthy motors of a robot. Rebuilt (closed-form 3x3
/// inverse, no allocation) whenever the healthy-motor mask changes.
#[derive(Clone, Debug, PartialEq)]
pub struct Allocator<T: Real, const N: usize> {
    /// `C` with the failed motors' columns zeroed.
    c: SMatrix<T, 3, N>,
    /// The full `C`.
    c_full: SMatrix<T, 3, N>,
    /// Least-norm (or, when degraded, least-squares) right inverse of `c`.
    allocation: SMatrix<T, N, 3>,
    /// Scale of the rotation row that makes the three rows commensurate (m).
    radius: T,
    healthy: [bool; N],
    omnidirectional: bool,
}

impl<T: Real, const N: usize> Allocator<T, N> {
    /// All motors healthy.
    pub fn new(robot: &Robot<T, N>) -> Self {
        let mut a = Self {
            c: *robot.force_coupling(),
            c_full: *robot.force_coupling(),
            allocation: *robot.force_coupling_pinv(),
            radius: robot.layout().radius(),
            healthy: [true; N],
            omnidirectional: true,
        };
        a.set_healthy([true; N]);
        a
    }

    /// Which motors give torque. A failed motor's force is always exactly zero. The robot stays
    /// omnidirectional while the healthy columns of `C` have rank 3 (well conditioned);
    /// otherwise it is degraded and [`Self::allocate`] gives the least-squares best.
    pub fn set_healthy(&mut self, healthy: [bool; N]) {
        self.healthy = healthy;
        self.c = self.c_full;
        for (mut col, ok) in self.c.column_iter_mut().zip(healthy) {
            if !ok {
                col.fill(T::zero());
            }
        }
        // Rows scaled to m/s^2 (rotation times R): the metric of the least-squares fallback.
        let s = Vector3::new(T::one(), T::one(), self.radius);
        let cs = Matrix3::from_diagonal(&s) * self.c;
        let rcond = pinv::reciprocal_condition(&cs.transpose(), T::one());
        self.omnidirectional = rcond >= pinv::min_reciprocal_condition::<T>();
        let gram: Matrix3<T> = cs * cs.transpose();
        let inverse = if self.omnidirectional { gram.try_inverse() } else { None };
        let floor = pinv::min_reciprocal_condition::<T>() * pinv::min_reciprocal_condition::<T>();
        let gram_pinv = inverse.unwrap_or_else(|| sym3::psd_pseudoinverse(&gram, floor));
        self.allocation = cs.transpose() * gram_pinv * Matrix3::from_diagonal(&s);
    }

    /// The healthy-motor mask.
    pub fn healthy(&self) -> &[bool; N] {
        &self.healthy
    }

    /// True while the healthy motors can still produce every acceleration.
    pub fn is_omnidirectional(&self) -> bool {
        self.omnidirectional
    }

    /// The allocation matrix (N x 3) of the least-energy mode for the current mask.
    pub fn allocation_matrix(&self) -> &SMatrix<T, N, 3> {
        &self.allocation
    }

    /// Forces for `wanted` within `limits` (N, per wheel, > 0), by `mode`.
    pub fn allocate(&self, wanted: &Acceleration<T>, limits: &SVector<T, N>, mode: AllocationMode) -> Allocation<T, N> {
        let a = wanted.to_vector();
        let least_energy = self.allocation * a;
        let forces = match mode {
            AllocationMode::LeastPeak if self.omnidirectional => {
                min_peak(&self.c, &self.healthy, limits, &a).map_or(least_energy, |f| {
                    // Polish away rounding so that C f = a holds to the last bit we can.
                    f + self.allocation * (a - self.c * f)
                })
            }
            _ => least_energy,
        };
        let peak = peak_ratio(&forces, limits);
        let scale = if peak > T::one() { peak.recip() } else { T::one() };
        let forces = forces * scale;
        Allocation { forces, achieved: Acceleration::from_vector(&(self.c * forces)), scale, peak }
    }
}

/// `max_i |f_i| / limit_i`.
pub fn peak_ratio<T: Real, const N: usize>(forces: &SVector<T, N>, limits: &SVector<T, N>) -> T {
    forces.iter().zip(limits.iter()).fold(T::zero(), |m, (f, l)| m.max(f.abs() / *l))
}

/// The forces of least peak `max |f_i| / limit_i` with `C f = a`, over the wheels in
/// `live`; `None` when the live columns do not span three dimensions.
///
/// In the scaled generators `g_i = limit_i c_i` the question is the gauge `t` of `a` in the
/// zonotope `Z = {sum u_i g_i : |u_i| <= 1}`: `t = max_n (n . a) / sum |n . g_i|` over the
/// facet normals `n = g_i x g_j`. On the optimal facet every generator off its plane sits
/// at `u_i = t sign(n . g_i)`; the rest solve the same problem one dimension lower (edge
/// normals in the plane, then a line), which stays within `t`.
fn min_peak<T: Real, const N: usize>(
    c: &SMatrix<T, 3, N>,
    live: &[bool; N],
    limits: &SVector<T, N>,
    a: &Vector3<T>,
) -> Option<SVector<T, N>> {
    let mut g = [Vector3::<T>::zeros(); N];
    let mut free = [false; N];
    for k in 0..N {
        if let (Some(gk), Some(&ok), Some(&l)) = (g.get_mut(k), live.get(k), limits.get(k)) {
            *gk = c.column(k) * l;
            if let Some(fk) = free.get_mut(k) {
                *fk = ok && gk.norm() > T::zero();
            }
        }
    }
    let tol = T::default_epsilon().sqrt();
    let mut u = SVector::<T, N>::zeros();
    let mut residual = *a;
    // Level 3: facet normals. Level 2: edge normals within the facet. Level 1: the line.
    let mut plane_normal: Option<Vector3<T>> = None;
    for level in [3u8, 2, 1] {
        let normals = |i: usize, j: usize| -> Option<Vector3<T>> {
            let (gi, gj) = (g.get(i)?, g.get(j)?);
            match (level, plane_normal) {
                (3, _) if j > i => Some(gi.cross(gj)),
                (2, Some(nu)) if i == j => Some(nu.cross(gi)),
                (1, _) if i == j => Some(*gi),
                _ => None,
            }
        };
        let mut best: Option<(T, Vector3<T>)> = None;
        for i in (0..N).filter(|&i| free.get(i) == Some(&true)) {
            for j in (0..N).filter(|&j| free.get(j) == Some(&true)) {
                let Some(n) = normals(i, j) else { continue };
                let nn = n.norm();
                if nn <= tol * tol {
                    continue;
                }
                let n = n / nn;
                let support = (0..N)
                    .filter(|&k| free.get(k) == Some(&true))
                    .filter_map(|k| g.get(k))
                    .fold(T::zero(), |s, gk| s + n.dot(gk).abs());
                if support <= T::zero() {
                    continue;
                }
                let value = n.dot(&residual).abs() / support;
                if best.is_none_or(|(b, _)| value > b) {
                    best = Some((value, if n.dot(&residual) < T::zero() { -n } else { n }));
                }
            }
        }
        let Some((t, n)) = best else {
            if level == 3 {
                return None;
            }
            break;
        };
        // Generators off the optimal facet (level 3), edge (2) or on the line (1) take bounds.
        for k in 0..N {
            let (Some(gk), Some(fk), Some(uk)) = (g.get(k), free.get_mut(k), u.get_mut(k)) else { continue };
            let along = n.dot(gk);
            if *fk && (level == 1 || along.abs() > tol * gk.norm()) {
                *uk = if along >= T::zero() { t } else { -t };
                residual -= gk * *uk;
                *fk = false;
            }
        }
        if level == 3 {
            plane_normal = Some(n);
        }
        if !free.iter().any(|f| *f) {
            break;
        }
    }
    let mut forces = SVector::<T, N>::zeros();
    for ((f, uk), l) in forces.iter_mut().zip(u.iter()).zip(limits.iter()) {
        *f = *uk * *l;
    }
    Some(forces)
}
