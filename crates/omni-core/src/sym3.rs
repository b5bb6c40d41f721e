//! Symmetric 3x3 matrices in closed form: eigenvalues, eigenvectors and the pseudoinverse,
//! with no iteration (so no loop that might not end and no `unwrap` on convergence).
//!
//! Every Gram matrix of omni-core (`D^T D`, `C_h C_h^T`) is 3x3, symmetric and positive
//! semi-definite, and the characteristic cubic of a symmetric 3x3 matrix has three real
//! roots given by the trigonometric formula (O. K. Smith, "Eigenvalues of a symmetric 3x3
//! matrix", Comm. ACM 4(4), 1961). Its absolute error is a few `eps` times the largest
//! eigenvalue, which is what the conditioning test needs: it only asks whether the smallest
//! eigenvalue is above `min_reciprocal_condition^2` (1e-6 in f64, 5e-4 in f32) of the largest.

use nalgebra::{Matrix3, Vector3};

use crate::real::{self, Real};

/// The trigonometric solution of the characteristic cubic, largest first. Accurate to a few
/// `eps` times the largest eigenvalue for an eigenvalue far from the other two; within a
/// close pair its error grows to about `sqrt(eps)` times the spread (the cubic's roots are
/// ill-conditioned there, the matrix's eigenvalues are not), which [`eigen`] repairs.
fn cubic_roots<T: Real>(a: &Matrix3<T>) -> Option<[T; 3]> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let p1 = a.m12 * a.m12 + a.m13 * a.m13 + a.m23 * a.m23;
    let q = (a.m11 + a.m22 + a.m33) / c(3.0);
    let (d1, d2, d3) = (a.m11 - q, a.m22 - q, a.m33 - q);
    let p2 = d1 * d1 + d2 * d2 + d3 * d3 + c(2.0) * p1;
    // p2 is zero for a multiple of the identity, NaN for bad input: no cubic to solve.
    if p2.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
        return None;
    }
    let p = real::sqrt(p2 / c(6.0));
    // r = det((a - q I) / p) / 2, in [-1, 1] up to rounding.
    let det =
        d1 * (d2 * d3 - a.m23 * a.m23) - a.m12 * (a.m12 * d3 - a.m23 * a.m13) + a.m13 * (a.m12 * a.m23 - d2 * a.m13);
    let r = (det / (c(2.0) * p * p * p)).max(-T::one()).min(T::one());
    let phi = real::acos(r) / c(3.0);
    let (_, c1) = real::sin_cos(phi);
    let (_, c3) = real::sin_cos(phi + T::two_pi() / c(3.0));
    let largest = q + c(2.0) * p * c1;
    let smallest = q + c(2.0) * p * c3;
    let middle = c(3.0) * q - largest - smallest;
    Some([largest, middle.max(smallest).min(largest), smallest])
}

/// A unit eigenvector for the eigenvalue `lambda` of multiplicity one: the longest cross
/// product of two rows of `a - lambda I` (they span the plane orthogonal to it).
fn simple_eigenvector<T: Real>(a: &Matrix3<T>, lambda: T) -> Option<Vector3<T>> {
    let b = a - Matrix3::from_diagonal_element(lambda);
    let (r0, r1, r2) =
        (Vector3::new(b.m11, b.m12, b.m13), Vector3::new(b.m12, b.m22, b.m23), Vector3::new(b.m13, b.m23, b.m33));
    let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let (best, len2) = candidates
        .iter()
        .map(|v| (*v, v.norm_squared()))
        .fold((Vector3::zeros(), T::zero()), |acc, c| if c.1 > acc.1 { c } else { acc });
    (len2 > T::zero() && len2.is_finite()).then(|| best / real::sqrt(len2))
}

/// The eigen-decomposition of the symmetric matrix `a` (only its upper triangle is read):
/// eigenvalues largest first, and orthonormal eigenvectors in the same order. All three
/// eigenvalues are accurate to a few `eps` times the largest.
///
/// The cubic's roots locate the eigenvalue farthest from the other two; its eigenvector
/// comes from cross products (accurate, because it is well separated); the other two are
/// the eigenpairs of the 2x2 matrix that `a` leaves on the orthogonal plane, solved by the
/// stable 2x2 formula.
pub fn eigen<T: Real>(a: &Matrix3<T>) -> ([T; 3], [Vector3<T>; 3]) {
    let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
    let Some([l1, l2, l3]) = cubic_roots(a) else {
        // A multiple of the identity (or NaN, which then propagates).
        let q = (a.m11 + a.m22 + a.m33) / nalgebra::convert::<f64, T>(3.0);
        return ([q, q, q], axes);
    };
    let top_apart = l1 - l2 >= l2 - l3;
    let Some(v) = simple_eigenvector(a, if top_apart { l1 } else { l3 }) else {
        return ([l1, l2, l3], axes);
    };
    // An orthonormal basis (u1, u2) of the plane orthogonal to v.
    let (vx, vy, vz) = (v.x.abs(), v.y.abs(), v.z.abs());
    let axis = if vx <= vy && vx <= vz {
        Vector3::x()
    } else if vy <= vz {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let w = v.cross(&axis);
    let u1 = w / real::sqrt(w.norm_squared());
    let u2 = v.cross(&u1);
    let (au1, au2) = (a * u1, a * u2);
    let (p, b, q) = (u1.dot(&au1), u1.dot(&au2), u2.dot(&au2));
    // Stable 2x2: mean m, half-difference d, radius r; the larger root's vector avoids cancellation.
    let two: T = nalgebra::convert(2.0);
    let (m, d) = ((p + q) / two, (p - q) / two);
    let r = real::sqrt(d * d + b * b);
    let (x, y) = if d >= T::zero() { (d + r, b) } else { (b, r - d) };
    let len2 = x * x + y * y;
    let (x, y) = if len2 > T::zero() { (x / real::sqrt(len2), y / real::sqrt(len2)) } else { (T::one(), T::zero()) };
    let big = u1 * x + u2 * y;
    let small = u2 * x - u1 * y;
    let lv = v.dot(&(a * v));
    if top_apart { ([lv, m + r, m - r], [v, big, small]) } else { ([m + r, m - r, lv], [big, small, v]) }
}

/// The eigenvalues of the symmetric matrix `a`, largest first (see [`eigen`]).
pub fn eigenvalues<T: Real>(a: &Matrix3<T>) -> [T; 3] {
    eigen(a).0
}

/// The pseudoinverse of a symmetric positive semi-definite `g`, treating eigenvalues below
/// `floor` times the largest as zero: `sum over the kept eigenpairs of v v^T / lambda`.
pub fn psd_pseudoinverse<T: Real>(g: &Matrix3<T>, floor: T) -> Matrix3<T> {
    let (values, vectors) = eigen(g);
    let cut = values[0] * floor;
    let mut out = Matrix3::zeros();
    for (lambda, v) in values.iter().zip(vectors.iter()) {
        if *lambda > cut && *lambda > T::zero() {
            out += v * v.transpose() / *lambda;
        }
    }
    out
}
