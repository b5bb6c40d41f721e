//! Pseudoinverses of the velocity coupling matrix `D`, free of any SVD.
//!
//! For every layout `D` (n x 3) has rank 3, so `D+ = (D^T D)^-1 D^T`: one 3x3 inverse,
//! done by nalgebra's closed-form (cofactor) 3x3 inversion. The paper's two layouts also
//! have the fully closed forms below, corrected where the paper's print is wrong
//! (see `docs/ERRATA.md`). All matrices are in our units: columns `(vx, vy, omega)`.

use nalgebra::SMatrix;

use crate::real::{self, Real};

/// `(D^T D)^-1 D^T` for any `D` of rank 3; `None` when `D^T D` is exactly singular.
///
/// Ill-conditioned layouts are rejected before this is called (see
/// [`reciprocal_condition`]), so its result is always accurate where it is used.
pub fn general<T: Real, const N: usize>(d: &SMatrix<T, N, 3>) -> Option<SMatrix<T, 3, N>> {
    let dt = d.transpose();
    (dt * d).try_inverse().map(|g_inv| g_inv * dt)
}

/// Closed-form `D+` of the symmetric four-wheel robot (the paper's Section 3, Fig. 3):
/// motor axes at `phi` from the paper's horizontal, wheel distance `radius`.
///
/// In our frame the columns of `D` are orthogonal, `cos(phi) (1,-1,-1,1)`,
/// `sin(phi) (1,1,-1,-1)` and `R (1,1,1,1)`, so each row of `D+` is a column of `D`
/// divided by its squared norm.
pub fn symmetric4<T: Real>(phi: T, radius: T) -> SMatrix<T, 3, 4> {
    let four: T = nalgebra::convert(4.0);
    let (sp, cp) = real::sin_cos(phi);
    let fx = (four * cp).recip();
    let fy = (four * sp).recip();
    let fw = (four * radius).recip();
    SMatrix::<T, 3, 4>::new(
        fx, -fx, -fx, fx, //
        fy, fy, -fy, -fy, //
        fw, fw, fw, fw,
    )
}

/// Closed-form `D+` of the asymmetric four-wheel robot (the paper's Section 6, Fig. 8):
/// front motor axes at `phi`, rear at `theta`, wheel distance `radius`.
///
/// With `i = 1/(2 sin phi + 2 sin theta)`, `j = cos phi / (2 cos^2 phi + 2 cos^2 theta)`,
/// `l = cos theta / (2 cos^2 phi + 2 cos^2 theta)`, `k = sin theta * i`, `h = sin phi * i`,
/// the paper's `D+` (paper frame, `R omega`) is
/// `[[-i,-i,i,i], [j,-j,-l,l], [k,k,h,h]]`. The paper prints `-(1-j), (1-j)` for
/// `-l, l` and `(1-k)` for `h = 1/2 - k`; both are wrong (ERRATA.md, E3).
/// Turned into our frame (`vx = vy_p`, `vy = -vx_p`, `omega = (R omega)/R`):
/// `[[j,-j,-l,l], [i,i,-i,-i], [k,k,h,h]/R]`.
pub fn asymmetric4<T: Real>(phi: T, theta: T, radius: T) -> SMatrix<T, 3, 4> {
    let two: T = nalgebra::convert(2.0);
    let ((sp, cp), (st, ct)) = (real::sin_cos(phi), real::sin_cos(theta));
    let i = (two * (sp + st)).recip();
    let cc = two * (cp * cp + ct * ct);
    let (j, l) = (cp / cc, ct / cc);
    let (k, h) = (st * i / radius, sp * i / radius);
    SMatrix::<T, 3, 4>::new(
        j, -j, -l, l, //
        i, i, -i, -i, //
        k, k, h, h,
    )
}

/// The reciprocal condition number `sigma_min / sigma_max` of `D` with its rotation
/// column divided by `radius` (so all three columns are speeds in m/s and the number
/// does not depend on the unit of length). 1 is perfect, 0 is rank deficient.
pub fn reciprocal_condition<T: Real, const N: usize>(d: &SMatrix<T, N, 3>, radius: T) -> T {
    let mut scaled = *d;
    scaled.column_mut(2).unscale_mut(radius);
    let gram = scaled.transpose() * scaled;
    let [hi, _, lo] = crate::sym3::eigenvalues(&gram);
    if hi > T::zero() && lo > T::zero() { real::sqrt(lo / hi) } else { T::zero() }
}

/// The one conditioning rule of the crate: true when the wheels with rows in `d` (a failed
/// or removed wheel's row zero) span every planar motion well enough to be driven exactly,
/// i.e. [`reciprocal_condition`] `>= ` [`min_reciprocal_condition`]. The layout
/// constructors refuse a layout for which it is false; the allocator and the slip monitor
/// ask it of the healthy (or remaining) rows. The robot's mass and inertia do not enter:
/// the allocation inverts `D_h^T D_h` and multiplies by the mass matrix afterwards, so
/// every layout accepted is driven exactly whatever its `alpha`.
pub fn spans_every_motion<T: Real, const N: usize>(d: &SMatrix<T, N, 3>, radius: T) -> bool {
    reciprocal_condition(d, radius) >= min_reciprocal_condition::<T>()
}

/// The smallest [`reciprocal_condition`] a layout may have: `max(1e-3, 64 sqrt(eps))`,
/// i.e. 1e-3 in f64 and about 0.022 in f32. Forming `D^T D` squares the condition
/// number, so this keeps the relative error of `D+` below about `1e-9` (f64) and `3e-4`
/// (f32). Real robots are far better: the paper's robot at 30 degrees has `sin 30 = 0.5`.
pub fn min_reciprocal_condition<T: Real>() -> T {
    let floor: T = nalgebra::convert(1e-3);
    let scaled = real::sqrt(T::default_epsilon()) * nalgebra::convert(64.0);
    floor.max(scaled)
}
