//! Normal loads and traction limits: what each wheel can push before it slips.
//!
//! A wheel slips when its force exceeds `mu N_i` (the paper's critical torque, Section 7).
//! Accelerating shifts load between the wheels (the centre of mass sits above the floor),
//! which the paper names as the reason slipping is "a fact of life" (Section 8).

use nalgebra::{Matrix3, SVector, Vector3};

use crate::error::{Error, finite, positive};
use crate::layout::Layout;
use crate::motion::Acceleration;
use crate::real::{self, Real};

/// Standard gravity, m/s^2.
pub const GRAVITY: f64 = 9.80665;

/// The normal loads `N_i` (N) of the wheels of a robot of `mass` kg whose centre of mass
/// sits `com_height` m above the floor at the layout's origin, while it accelerates at
/// `acceleration` (body frame).
///
/// With more than three wheels the loads are statically indeterminate; this takes the
/// least-norm loads (the most even spread) that balance weight and the pitch and roll
/// moments `sum N_i x_i = -m h ax`, `sum N_i y_i = -m h ay`. A load that would turn
/// negative means the wheel lifts: it is set to zero and the others carry the rest, solved
/// again without it until no load is negative, so that (in `f64`) the weight is carried
/// exactly. All the wheels that come out negative lift at once, so with four or more wheels
/// a round can leave out a wheel the exact solution would load, and then miss a moment it
/// could have balanced (the least-norm loads with none negative would need an active-set
/// search). In `f32` the weight is carried to the rounding the balances' conditioning
/// allows (within 1e-3 over the property tests' layouts); balances of wheels nearly on one
/// line (the Gram matrix's Hadamard ratio below 4,096 epsilon, 4.9e-4) count as
/// unsolvable, so where f64 still solves them f32 can refuse a layout
/// ([`Error::RankDeficient`]) or, once wheels lift, load other wheels. Fails for wheels on
/// one line (no tipping stability).
///
/// # Errors
///
/// [`Error::NonPositive`] or [`Error::NonFinite`] for a `mass` that is not a strictly positive
/// number, [`Error::NonFinite`] for a non-finite `com_height` or `acceleration`,
/// [`Error::RankDeficient`] when all wheels stand on one line.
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
///
/// # Errors
///
/// As [`normal_loads`].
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
        return Err(Error::NonFinite { what: "acceleration", wheel: None });
    }
    let rhs = balances(mass, h, acceleration);
    let loads = if on_floor.iter().all(|x| *x) {
        solve_loads(layout, on_floor, [true; 3], &rhs).ok_or(Error::RankDeficient)?
    } else {
        loads_on(layout, on_floor, &rhs)
    };
    Ok(if loads.iter().any(|n| *n < T::zero()) { without_lifted(layout, on_floor, &loads, &rhs) } else { loads })
}

/// The right-hand side of the balances `[1; x; y] N = (m g, -m h ax, -m h ay)`: weight, pitch
/// and roll.
fn balances<T: Real>(mass: T, com_height: T, acceleration: &Acceleration<T>) -> Vector3<T> {
    let g: T = nalgebra::convert(GRAVITY);
    Vector3::new(mass * g, -mass * com_height * acceleration.ax, -mass * com_height * acceleration.ay)
}

/// The least-norm loads on the wheels in `on_floor`. The wheels carry the weight first; the
/// moments they cannot balance tip the robot (it pivots on them), so those balances are
/// dropped in turn. Zero when not even the weight can be carried.
fn loads_on<T: Real, const N: usize>(layout: &Layout<T, N>, on_floor: &[bool; N], rhs: &Vector3<T>) -> SVector<T, N> {
    let all = [true; 3];
    [all, [true, false, true], [true, true, false], [true, false, false]]
        .into_iter()
        .find_map(|rows| solve_loads(layout, on_floor, rows, rhs))
        .unwrap_or_else(SVector::zeros)
}

/// The loads once the wheels whose `loads` came out negative have lifted: solved again on
/// the others, and again while some of those come out negative (every round lifts at least
/// one wheel, so at most N rounds). The loads then carry the weight (to rounding);
/// clamping a negative load instead would make them carry
/// more, and the traction limits too generous.
fn without_lifted<T: Real, const N: usize>(
    layout: &Layout<T, N>,
    on_floor: &[bool; N],
    loads: &SVector<T, N>,
    rhs: &Vector3<T>,
) -> SVector<T, N> {
    let mut on = *on_floor;
    let mut loads = *loads;
    for _ in 0..N {
        let mut lifted = false;
        for (keep, n) in on.iter_mut().zip(loads.iter()) {
            if *keep && *n < T::zero() {
                *keep = false;
                lifted = true;
            }
        }
        if !lifted {
            break;
        }
        loads = loads_on(layout, &on, rhs);
    }
    loads.map(|n| real::max(n, T::zero()))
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
    // Solvable when the Gram matrix is far from singular for the scalar's precision: its
    // determinant against the product of its diagonal (Hadamard's ratio, in [0, 1] and blind
    // to the units of the rows) above a few thousand rounding errors, and, as before the ratio,
    // above 1e-12 of the largest entry cubed. With two wheels or one left the matrix is
    // singular, and rounding leaves a ratio of a few epsilon: in f32 the second test alone
    // took that for solvable.
    let scale = gram.amax();
    let det = gram.determinant().abs();
    let diagonal = gram.diagonal().product();
    let ratio_floor = T::default_epsilon() * nalgebra::convert(4096.0);
    if det <= scale * scale * scale * nalgebra::convert(1e-12) || det <= diagonal * ratio_floor {
        return None;
    }
    Some(b.transpose() * (gram.try_inverse()? * r))
}

/// The share `cos(gamma_i)` of the contact's friction `mu N_i` that can push along the drive
/// direction of a wheel whose rollers sit at `gamma_i`: the floor passes force only across the
/// rollers' free direction, i.e. along the roller axis `u_i = cos(gamma) d_i + sin(gamma) a_i`,
/// whose component along `d_i` is `cos(gamma)` of it. 1 for omni wheels, `1/sqrt 2` for mecanum.
#[must_use]
pub fn drive_shares<T: Real, const N: usize>(layout: &Layout<T, N>) -> SVector<T, N> {
    SVector::from_fn(|k, _| layout.wheels().get(k).map_or(T::zero(), |w| real::sin_cos(w.roller_angle).1))
}

/// Traction limits `mu N_i cos(gamma_i)` (N): the largest rim force (along each wheel's drive
/// direction) before wheel `i` slips, for the loads of [`normal_loads`] and the rollers'
/// [`drive_shares`].
///
/// # Errors
///
/// [`Error::NonPositive`] or [`Error::NonFinite`] for a `mu` that is not a strictly positive
/// number, and every error of [`normal_loads`].
pub fn traction_limits<T: Real, const N: usize>(
    layout: &Layout<T, N>,
    mass: T,
    com_height: T,
    mu: T,
    acceleration: &Acceleration<T>,
) -> Result<SVector<T, N>, Error> {
    let mu = positive(mu, "mu")?;
    Ok(normal_loads(layout, mass, com_height, acceleration)?.component_mul(&drive_shares(layout)) * mu)
}

/// [`traction_limits`] prepared for a control loop: while every wheel carries load, the loads
/// are a linear function of the acceleration, `N = N_0 + K (ax, ay)`, evaluated with one
/// small matrix-vector product; only when a wheel would lift does it solve again.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadTransferModel<T: Real, const N: usize> {
    /// `mu cos(gamma_i) N_i` at rest, N.
    at_rest: SVector<T, N>,
    /// Change of those limits per m/s^2 of `(ax, ay)`, N s^2/m.
    per_acceleration: nalgebra::SMatrix<T, N, 2>,
    mass: T,
    com_height: T,
    /// `mu cos(gamma_i)`: the traction limit per newton of load.
    share: SVector<T, N>,
}

impl<T: Real, const N: usize> LoadTransferModel<T, N> {
    /// The model for a robot of `mass` kg with its centre of mass `com_height` m high and
    /// friction coefficient `mu`.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] or [`Error::NonFinite`] for a `mass` or `mu` that is not a strictly
    /// positive number, [`Error::NonFinite`] for a non-finite `com_height`,
    /// [`Error::RankDeficient`] when all wheels stand on one line.
    pub fn new(layout: &Layout<T, N>, mass: T, com_height: T, mu: T) -> Result<Self, Error> {
        let (mass, h, mu) = (positive(mass, "mass")?, finite(com_height, "com_height")?, positive(mu, "mu")?);
        // The least-norm loads are linear in the balances (weight, pitch, roll): one column
        // of the solution per balance.
        let column = |k: usize| {
            let rhs = Vector3::from_fn(|r, _| if r == k { T::one() } else { T::zero() });
            solve_loads(layout, &[true; N], [true; 3], &rhs).ok_or(Error::RankDeficient)
        };
        let (weight, pitch, roll) = (column(0)?, column(1)?, column(2)?);
        let share = drive_shares(layout) * mu;
        let g: T = nalgebra::convert(GRAVITY);
        let at_rest = (weight * (mass * g)).component_mul(&share);
        let kx = (pitch * (-mass * h)).component_mul(&share);
        let ky = (roll * (-mass * h)).component_mul(&share);
        Ok(Self { at_rest, per_acceleration: nalgebra::SMatrix::from_columns(&[kx, ky]), mass, com_height: h, share })
    }

    /// The traction limits (N) during `acceleration` (body frame, the centre of mass's): those
    /// of [`traction_limits`] (up to rounding), and the ones at rest for a non-finite
    /// `acceleration`. When a wheel lifts, the linear loads already say which: the solves
    /// without it follow, not the first two of [`traction_limits`].
    #[must_use]
    pub fn limits(&self, layout: &Layout<T, N>, acceleration: &Acceleration<T>) -> SVector<T, N> {
        let l = self.at_rest + self.per_acceleration * nalgebra::Vector2::new(acceleration.ax, acceleration.ay);
        if l.iter().all(|x| *x >= T::zero()) {
            l
        } else if !acceleration.is_finite() {
            self.at_rest
        } else {
            // `l` is the loads times `share > 0` (the layout keeps rollers short of 90 deg):
            // the same signs.
            let rhs = balances(self.mass, self.com_height, acceleration);
            without_lifted(layout, &[true; N], &l, &rhs).component_mul(&self.share)
        }
    }

    /// Each wheel's least traction limit (N) over every acceleration of magnitude up to
    /// `max_acceleration` m/s^2, in any direction: `l_i(0) - max_acceleration |K_i|` with
    /// `K_i` the wheel's row of the change per m/s^2, at least zero. A force box that holds
    /// for a whole plan (omni-core's planner keeps to it): the wheel that unloads while the
    /// robot brakes or accelerates keeps grip.
    #[must_use]
    pub fn least_limits(&self, max_acceleration: T) -> SVector<T, N> {
        let a = real::max(max_acceleration, T::zero());
        let mut out = self.at_rest;
        for (l, k) in out.iter_mut().zip(self.per_acceleration.row_iter()) {
            *l = real::max(*l - a * real::sqrt(k.norm_squared()), T::zero());
        }
        out
    }
}
