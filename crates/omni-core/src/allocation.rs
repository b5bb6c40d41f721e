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
//!   iteration, no allocation. With three healthy motors `C_h` has no kernel: the forces
//!   are least energy's, and no search runs.
//!
//! Only when even the best forces exceed a limit are they scaled down uniformly, so that
//! the most loaded wheel sits at its limit and the acceleration keeps its direction.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::dynamics::Robot;
use crate::motion::Acceleration;
use crate::real::{self, Real};
use crate::{pinv, sym3};

/// How forces are chosen among all that give the wanted acceleration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum AllocationMode {
    /// Least-norm forces `C+ a` (least copper loss).
    #[default]
    LeastEnergy,
    /// Least largest `|f_i| / limit_i`: the most acceleration before a wheel slips.
    LeastPeak,
}

/// The result of one allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
    /// `D` with its rotation column divided by the radius (all three columns in m/s), the
    /// matrix whose healthy rows decide, by the layout's own rule, whether the robot is
    /// still omnidirectional, and whose Gram matrix the allocation inverts.
    d_scaled: SMatrix<T, N, 3>,
    /// The mass matrix `M_eff` of `C = M_eff^-1 D^T` with its rotation row divided by the
    /// radius, `S^-1 M_eff` for `S = diag(1, 1, R)`: times an acceleration it gives the
    /// generalised force with the torque as a force at the radius (N).
    mass_scaled: Matrix3<T>,
    /// Least-norm (or, when degraded, least-squares) right inverse of `c`.
    allocation: SMatrix<T, N, 3>,
    /// Scale of the rotation row that makes the three rows commensurate (m).
    radius: T,
    healthy: [bool; N],
    omnidirectional: bool,
    /// Omnidirectional with more than three healthy motors: `C_h` has a kernel, so least
    /// peak has forces to choose from (with three the one solution is least energy's).
    choice: bool,
    /// The zonotope's facet normals for least peak, for the current mask.
    facets: Facets<T, N>,
}

/// The facet normals of the zonotope `{C_h f}`, which do not depend on the limits: scaling
/// a generator `c_k` by its limit `l_k` scales the cross products, not their directions.
/// Computed when the mask changes, so least peak needs no square root per tick.
#[derive(Clone, Debug, PartialEq)]
struct Facets<T: Real, const N: usize> {
    /// `pair[i][j]` (i < j, both healthy, not parallel): the unit normal of the plane of
    /// columns i and j; zero for the other pairs.
    pair: [[Vector3<T>; N]; N],
    /// `abs_dots[i][j][k] = |pair[i][j] . c_k|`: zero for the other pairs, so that their
    /// support `sum_k l_k |n . c_k|` is zero and they are passed over.
    abs_dots: [[SVector<T, N>; N]; N],
    /// `|c_k|` (zero for failed motors).
    length: SVector<T, N>,
}

/// Two directions are taken as parallel, and a column as lying in a plane, within this many
/// units of the scalar's precision (relative): the rounding of a cross product and a dot
/// product of exact data stays well inside it, in f32 as in f64.
const PLANE_TOLERANCE: f64 = 64.0;

fn plane_tolerance<T: Real>() -> T {
    T::default_epsilon() * nalgebra::convert(PLANE_TOLERANCE)
}

impl<T: Real, const N: usize> Facets<T, N> {
    fn new(c: &SMatrix<T, 3, N>, healthy: &[bool; N]) -> Self {
        let mut f =
            Self { pair: [[Vector3::zeros(); N]; N], abs_dots: [[SVector::zeros(); N]; N], length: SVector::zeros() };
        f.rebuild(c, healthy);
        f
    }

    /// Recomputes the facets in place (when the mask changes): writing into the arrays
    /// instead of building a new value and moving it saves copying them twice, about 900
    /// bytes for N = 4, in the tick that declares a motor failed. Only the pairs `i < j` are
    /// written; the others stay zero from [`Self::new`].
    fn rebuild(&mut self, c: &SMatrix<T, 3, N>, healthy: &[bool; N]) {
        let tol = plane_tolerance::<T>();
        self.length = SVector::<T, N>::from_fn(|k, _| real::sqrt(real::column(c, k).norm_squared()));
        let length = &self.length;
        for (i, (row, drow)) in self.pair.iter_mut().zip(self.abs_dots.iter_mut()).enumerate() {
            for (j, (slot, dslot)) in row.iter_mut().zip(drow.iter_mut()).enumerate().skip(i + 1) {
                *slot = Vector3::zeros();
                *dslot = SVector::zeros();
                let (Some(&li), Some(&lj), Some(&hi), Some(&hj)) =
                    (length.get(i), length.get(j), healthy.get(i), healthy.get(j))
                else {
                    continue;
                };
                let n = real::column(c, i).cross(&real::column(c, j));
                let len = real::sqrt(n.norm_squared());
                if hi && hj && len > tol * li * lj {
                    let n = n / len;
                    *dslot = c.tr_mul(&n).abs();
                    *slot = n;
                }
            }
        }
    }
}

impl<T: Real, const N: usize> Allocator<T, N> {
    /// All motors healthy.
    ///
    /// # Examples
    ///
    /// See [`Self::allocate`].
    pub fn new(robot: &Robot<T, N>) -> Self {
        let radius = robot.layout().radius();
        let s_inv = Matrix3::from_diagonal(&Vector3::new(T::one(), T::one(), radius.recip()));
        let mut d_scaled = *robot.layout().velocity_coupling();
        d_scaled.column_mut(2).unscale_mut(radius);
        // M_eff = D^T C+ (C+ = (D+)^T M_eff), in the scaled units.
        let mass = robot.layout().velocity_coupling().transpose() * robot.force_coupling_pinv();
        let mut a = Self {
            c: *robot.force_coupling(),
            c_full: *robot.force_coupling(),
            d_scaled,
            mass_scaled: s_inv * mass,
            allocation: *robot.force_coupling_pinv(),
            radius,
            healthy: [true; N],
            omnidirectional: true,
            choice: N > 3,
            facets: Facets::new(robot.force_coupling(), &[true; N]),
        };
        a.set_healthy([true; N]);
        a
    }

    /// Which motors give torque. A failed motor's force is always exactly zero. The robot stays
    /// omnidirectional while the healthy rows of `D` pass the layout constructors' own test
    /// ([`pinv::spans_every_motion`]), so a layout that was accepted is omnidirectional with
    /// every motor healthy, whatever its mass and inertia; otherwise it is degraded and
    /// [`Self::allocate`] gives the least-squares best.
    pub fn set_healthy(&mut self, healthy: [bool; N]) {
        self.healthy = healthy;
        self.c = self.c_full;
        for (mut col, ok) in self.c.column_iter_mut().zip(healthy) {
            if !ok {
                col.fill(T::zero());
            }
        }
        let mut dh = self.d_scaled;
        for (mut row, ok) in dh.row_iter_mut().zip(healthy) {
            if !ok {
                row.fill(T::zero());
            }
        }
        // Rotation scaled by R: accelerations in m/s^2, the metric of both solutions.
        let s = Matrix3::from_diagonal(&Vector3::new(T::one(), T::one(), self.radius));
        self.omnidirectional = pinv::spans_every_motion(&dh, T::one());
        self.choice = self.omnidirectional && healthy.iter().filter(|h| **h).count() > 3;
        let inverse = if self.omnidirectional { (dh.transpose() * dh).try_inverse() } else { None };
        self.allocation = match inverse {
            // The least-norm solution of C_h f = a, i.e. of D_h^T f = M_eff a: with
            // D_h = dh S, f = D_h (D_h^T D_h)^-1 M_eff a = dh (dh^T dh)^-1 S^-1 M_eff a. Only
            // the Gram matrix of dh is inverted, the matrix the layout's conditioning rule is
            // about, so the mass matrix cannot spoil it.
            Some(g_inv) => dh * g_inv * self.mass_scaled,
            None => {
                // Degraded: the least-squares best in accelerations (m/s^2, rotation times R).
                let cs = s * self.c;
                let gram: Matrix3<T> = cs * cs.transpose();
                let floor = pinv::min_reciprocal_condition::<T>() * pinv::min_reciprocal_condition::<T>();
                cs.transpose() * sym3::psd_pseudoinverse(&gram, floor) * s
            }
        };
        self.facets.rebuild(&self.c, &healthy);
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
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::nalgebra::Vector4;
    /// use omni_core::{Acceleration, AllocationMode, Allocator, Layout, Robot};
    ///
    /// let robot = Robot::with_alpha(Layout::<f32, 4>::symmetric4(30f32.to_radians(), 0.08)?, 2.5, 0.5)?;
    /// let mut allocator = Allocator::new(&robot);
    /// let limits = Vector4::from_element(2.0); // N per wheel before it slips
    /// let wanted = Acceleration::new(6.0, 0.0, 0.0); // more than the floor allows
    /// let a = allocator.allocate(&wanted, &limits, AllocationMode::LeastEnergy);
    /// assert!(a.scale < 1.0); // scaled down, uniformly, to the limits: the direction is kept
    /// assert!(a.forces.iter().all(|f| f.abs() <= 2.0 + 1e-5));
    /// assert!((a.achieved.ax - 6.0 * a.scale).abs() < 1e-4 && a.achieved.ay.abs() < 1e-4);
    ///
    /// // Motor 1 fails: the other three still drive in every direction, with f_1 = 0.
    /// allocator.set_healthy([false, true, true, true]);
    /// let a = allocator.allocate(&Acceleration::new(1.0, 0.0, 0.0), &limits, AllocationMode::LeastEnergy);
    /// assert!(allocator.is_omnidirectional() && a.forces[0] == 0.0);
    /// assert!((a.achieved.ax - 1.0).abs() < 1e-4);
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    #[must_use]
    pub fn allocate(&self, wanted: &Acceleration<T>, limits: &SVector<T, N>, mode: AllocationMode) -> Allocation<T, N> {
        let a = wanted.to_vector();
        let least_energy = self.allocation * a;
        let mut forces = least_energy;
        let mut peak = peak_ratio(&forces, limits);
        // With three healthy motors (omnidirectional) `C_h f = a` has one solution, the
        // least-energy one: nothing to choose.
        if mode == AllocationMode::LeastPeak
            && self.choice
            && let Some(f) = self.min_peak(limits, &a)
        {
            // Polish away rounding so that C f = a holds to the last bit we can.
            let f = f + self.allocation * (a - self.c * f);
            // Never worse than least energy, even by rounding.
            let p = peak_ratio(&f, limits);
            if p < peak {
                (forces, peak) = (f, p);
            }
        }
        let scale = if peak > T::one() { peak.recip() } else { T::one() };
        let forces = forces * scale;
        Allocation { forces, achieved: Acceleration::from_vector(&(self.c * forces)), scale, peak }
    }
}

/// `max_i |f_i| / limit_i`.
#[must_use]
pub fn peak_ratio<T: Real, const N: usize>(forces: &SVector<T, N>, limits: &SVector<T, N>) -> T {
    forces.iter().zip(limits.iter()).fold(T::zero(), |m, (f, l)| real::max(m, f.abs() / *l))
}

impl<T: Real, const N: usize> Allocator<T, N> {
    /// The forces of least peak `max |f_i| / limit_i` with `C_h f = a`; `None` when no
    /// facet exists (the healthy columns do not span three dimensions).
    ///
    /// In the scaled generators `g_k = l_k c_k` the least peak is the gauge `t` of `a` in the
    /// zonotope `Z = {sum u_k g_k : |u_k| <= 1}`: `t = max_n |n . a| / sum_k l_k |n . c_k|`
    /// over its facet normals `n`, the normals of the planes of column pairs. On the optimal
    /// facet every generator off its plane sits at `u_k = t sign(n . g_k)`; the generators in
    /// the plane solve the same problem one dimension lower (in-plane normals `n x c_k`),
    /// and what is left lies on a line, where all take one magnitude. Exact for any N.
    fn min_peak(&self, limits: &SVector<T, N>, a: &Vector3<T>) -> Option<SVector<T, N>> {
        let f = &self.facets;
        let tol = plane_tolerance::<T>();
        // Level 3: the optimal facet.
        let mut best: Option<(T, usize, usize)> = None;
        for (i, (row, drow)) in f.pair.iter().zip(f.abs_dots.iter()).enumerate() {
            for (j, (n, abs_dots)) in row.iter().zip(drow.iter()).enumerate().skip(i + 1) {
                let support = abs_dots.dot(limits);
                if support > T::zero() {
                    let value = n.dot(a).abs() / support;
                    if best.is_none_or(|(b, _, _)| value > b) {
                        best = Some((value, i, j));
                    }
                }
            }
        }
        let (t, i, j) = best?;
        let n = *f.pair.get(i)?.get(j)?;
        // Generators off the facet's plane sit at their bound `t`, on the side of `a`; the
        // others (in the plane, healthy) are free, weighted by their limits.
        let side = if n.dot(a) >= T::zero() { T::one() } else { -T::one() };
        let dots = self.c.tr_mul(&n);
        let mut u = SVector::<T, N>::zeros();
        let mut free = SVector::<T, N>::zeros();
        for (k, ((uk, wk), ((d, len), l))) in
            u.iter_mut().zip(free.iter_mut()).zip(dots.iter().zip(f.length.iter()).zip(limits.iter())).enumerate()
        {
            if k != i && k != j && d.abs() > tol * *len {
                *uk = if *d * side > T::zero() { t } else { -t };
            } else if *len > T::zero() {
                *wk = *l;
            }
        }
        let mut residual = a - self.c * u.component_mul(limits);
        // Level 2: in the facet's plane, the in-plane normal n x c_k of the optimal edge.
        residual -= n * n.dot(&residual);
        let mut best: Option<(T, usize, Vector3<T>)> = None;
        for (k, _) in free.iter().enumerate().filter(|(_, w)| **w > T::zero()) {
            let m = n.cross(&real::column(&self.c, k));
            let support = self.support(&m, &free);
            if support > T::zero() {
                let value = m.dot(&residual).abs() / support;
                if best.is_none_or(|(b, _, _)| value > b) {
                    best = Some((value, k, m));
                }
            }
        }
        if let Some((t2, edge, m)) = best {
            let side = if m.dot(&residual) >= T::zero() { T::one() } else { -T::one() };
            // |m . c_k| > tol |m| |c_k|, squared: no square root.
            let threshold = tol * tol * m.norm_squared();
            let along = self.c.tr_mul(&m);
            let mut assigned = SVector::<T, N>::zeros();
            for (k, ((uk, wk), ((x, along), len))) in u
                .iter_mut()
                .zip(free.iter_mut())
                .zip(assigned.iter_mut().zip(along.iter()).zip(f.length.iter()))
                .enumerate()
            {
                if *wk > T::zero() && k != edge && *along * *along > threshold * *len * *len {
                    *uk = if *along * side > T::zero() { t2 } else { -t2 };
                    *x = *uk * *wk;
                    *wk = T::zero();
                }
            }
            residual -= self.c * assigned;
            // Level 1: the rest is parallel to the edge's column: one magnitude for all.
            let e = real::column(&self.c, edge);
            let support = self.support(&e, &free);
            if support > T::zero() {
                let alpha = e.dot(&residual) / support;
                let toward = self.c.tr_mul(&e);
                for ((uk, wk), d) in u.iter_mut().zip(free.iter()).zip(toward.iter()) {
                    if *wk > T::zero() {
                        *uk = if *d >= T::zero() { alpha } else { -alpha };
                    }
                }
            }
        }
        Some(u.component_mul(limits))
    }

    /// `sum_k w_k |v . c_k|`: the support of the generators weighted by `w` (the limits of
    /// the free ones, zero for the others) in the direction `v`.
    fn support(&self, v: &Vector3<T>, weights: &SVector<T, N>) -> T {
        self.c.tr_mul(v).abs().dot(weights)
    }
}
