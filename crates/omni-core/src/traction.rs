//! Normal loads and traction limits: what each wheel can push before it slips.
//!
//! A wheel slips when its force exceeds `mu N_i` (the paper's critical torque, Section 7).
//! Accelerating shifts load between the wheels (the centre of mass sits above the floor),
//! which the paper names as the reason slipping is "a fact of life" (Section 8).

use nalgebra::{Matrix3, SVector, Vector3};

use crate::error::{Error, finite, positive};
use crate::layout::Layout;
use crate::motion::Acceleration;
use crate::real::Real;

/// Standard gravity, m/s^2.
pub const GRAVITY: f64 = 9.80665;

/// The normal loads `N_i` (N) of the wheels of a robot of `mass` kg whose centre of mass
/// sits `com_height` m above the floor at the layout's origin, while it accelerates at
/// `acceleration` (body frame).
///
/// With more than three wheels the loads are statically indeterminate; this takes the
/// least-norm loads (the most even spread) that balance weight and the pitch and roll
/// moments `sum N_i x_i = -m h ax`, `sum N_i y_i = -m h ay`. A load that would turn
/// negative means the wheel lifts: it is set to zero and the others carry the rest
/// (re-solved once without it). Fails for wheels on one line (no tipping stability).
pub fn normal_loads<T: Real, const N: usize>(
    layout: &Layout<T, N>,
    mass: T,
    com_height: T,
    acceleration: &Acceleration<T>,
) -> Result<SVector<T, N>, Error> {
    normal_loads_with(layout, mass, com_height, acceleration, &[true; N])
}

/// [`normal_loads`] with some wheels off the floor from the start (`on_floor[i] == false`:
/// a wheel lifted by a bump or a fault carries nothing).
pub fn normal_loads_with<T: Real, const N: usize>(
    layout: &Layout<T, N>,
    mass: T,
    com_height: T,
    acceleration: &Acceleration<T>,
    on_floor: &[bool; N],
) -> Result<SVector<T, N>, Error> {
    let mass = positive(mass, "mass")?;
    let h = finite(com_height, "com_height")?;
    if !acceleration.is_finite() {
        return Err(Error::NonFinite { what: "acceleration" });
    }
    let g: T = nalgebra::convert(GRAVITY);
    let rhs = Vector3::new(mass * g, -mass * h * acceleration.ax, -mass * h * acceleration.ay);
    let mut on_floor = *on_floor;
    // The wheels carry the weight first; the moments they cannot balance tip the robot
    // (it pivots on them), so those balances are dropped in turn.
    let all = [true; 3];
    let balances = [all, [true, false, true], [true, true, false], [true, false, false]];
    let solve = |on: &[bool; N]| balances.into_iter().find_map(|rows| solve_loads(layout, on, rows, &rhs));
    if on_floor.iter().all(|x| *x) && solve_loads(layout, &on_floor, all, &rhs).is_none() {
        return Err(Error::RankDeficient);
    }
    let mut loads = solve(&on_floor).unwrap_or_else(SVector::zeros);
    if loads.iter().any(|n| *n < T::zero()) {
        for (keep, n) in on_floor.iter_mut().zip(loads.iter()) {
            *keep = *keep && *n >= T::zero();
        }
        loads = solve(&on_floor).unwrap_or_else(SVector::zeros);
        loads.iter_mut().for_each(|n| *n = n.max(T::zero()));
    }
    Ok(loads)
}

/// Least-norm loads on the wheels in `on_floor` meeting the selected `rows` of
/// `[1; x; y] N = rhs` (weight, pitch, roll); `None` when they cannot all be met.
fn solve_loads<T: Real, const N: usize>(
    layout: &Layout<T, N>,
    on_floor: &[bool; N],
    rows: [bool; 3],
    rhs: &Vector3<T>,
) -> Option<SVector<T, N>> {
    let mut b = nalgebra::SMatrix::<T, 3, N>::zeros();
    for ((mut col, w), &on) in b.column_iter_mut().zip(layout.wheels()).zip(on_floor) {
        if on {
            col.copy_from(&Vector3::new(T::one(), w.position.x, w.position.y));
        }
    }
    let mut gram: Matrix3<T> = b * b.transpose();
    let mut r = *rhs;
    for (k, used) in rows.iter().enumerate() {
        if !used {
            // Drop the row: identity on its multiplier, which then solves to zero.
            b.row_mut(k).fill(T::zero());
            gram.row_mut(k).fill(T::zero());
            gram.column_mut(k).fill(T::zero());
            if let (Some(g), Some(rk)) = (gram.get_mut((k, k)), r.get_mut(k)) {
                *g = T::one();
                *rk = T::zero();
            }
        }
    }
    let scale = gram.amax();
    let lambda =
        gram.try_inverse().filter(|_| gram.determinant().abs() > scale * scale * scale * nalgebra::convert(1e-12))? * r;
    Some(b.transpose() * lambda)
}

/// Traction limits `mu N_i` (N) for the loads of [`normal_loads`].
pub fn traction_limits<T: Real, const N: usize>(
    layout: &Layout<T, N>,
    mass: T,
    com_height: T,
    mu: T,
    acceleration: &Acceleration<T>,
) -> Result<SVector<T, N>, Error> {
    let mu = positive(mu, "mu")?;
    Ok(normal_loads(layout, mass, com_height, acceleration)? * mu)
}
