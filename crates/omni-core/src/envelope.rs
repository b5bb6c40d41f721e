//! The motion envelope: what accelerations and twists the robot can have, from its model.
//!
//! **Accelerations.** Each wheel's rim force lies in a box `lo_i <= f_i <= hi_i`: the
//! traction limit `mu N_i cos(gamma_i)` and the current limit through the gear on both sides,
//! and where the supply meets the back-EMF, `|R_f f_i + k_s s_i| <= V` at the wheel's speed
//! `s_i`, which shrinks the box on the side of the motion as the wheel speeds up. Through the
//! force coupling `C` the box maps to a zonotope of accelerations `(ax, ay, omega_dot)` (in
//! the terms of `C`: [`crate::Robot::acceleration_for`]): `Z = {C f : lo <= f <= hi}`, with
//! the columns of `C` as generators. A 3-D zonotope's facets are the planes of generator
//! pairs, so its support function `h(n) = n . C m + sum_i r_i |n . c_i|` (box centre `m`,
//! half-widths `r`) over the `N (N - 1)` facet normals `n` describes it exactly, and the
//! largest step from a point along a direction is a minimum over those facets: closed form,
//! no iteration, no allocation.
//!
//! **Twists.** The wheel-speed limit `|s_i| <= s_max` bounds the twists through `D`:
//! `{v : |D v|_i <= s_max}`, an intersection of slabs (a polytope whose facets are the rows
//! of `D`), whose largest step is a minimum over the wheels.
//!
//! Both are kept a `margin` inside the model (default [`DEFAULT_MARGIN`], [`DEFAULT_SPEED_MARGIN`]):
//! the share of the envelope left to the feedback that corrects the tracking errors.
//!
//! All accelerations and twists here are in the body frame, the rotation component scaled
//! by the layout's radius internally so that the three components are commensurate.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::dynamics::Robot;
use crate::error::{Error, in_range, positive};
use crate::motion::{Acceleration, Twist};
use crate::motor::{DcMotor, VoltageModel};
use crate::real::{self, Real};

/// The share of the acceleration envelope kept for feedback by default (10 %).
pub const DEFAULT_MARGIN: f64 = 0.1;
/// The share of the wheel-speed limit kept for feedback by default (5 %).
pub const DEFAULT_SPEED_MARGIN: f64 = 0.05;

/// The motion envelope of one robot: see the module documentation.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionEnvelope<T: Real, const N: usize> {
    /// `S C`, `S = diag(1, 1, R)`: column `k` is the acceleration (m/s^2, the rotation as
    /// `R omega_dot`) one newton at wheel `k` gives.
    generators: SMatrix<T, 3, N>,
    /// `normals[i][j]` (i < j): the unit normal of the plane of generators i and j; zero for
    /// the other pairs and for parallel generators.
    normals: [[Vector3<T>; N]; N],
    /// `dots[i][j][k] = normals[i][j] . g_k`.
    dots: [[SVector<T, N>; N]; N],
    /// `D S^-1`: rim speeds (m/s) of a twist whose rotation is given as `R omega`.
    coupling: SMatrix<T, N, 3>,
    /// The layout's radius `R`, m.
    radius: T,
    /// Each wheel's force limit from traction and current, N (before the margin).
    limits: SVector<T, N>,
    /// Each drive's voltage equation.
    voltage: [VoltageModel<T>; N],
    /// The wheel-speed limit, m/s (before the margin).
    max_wheel_speed: T,
    /// The force box's scale, `1 - margin`.
    scale: T,
    /// The wheel-speed limit's scale, `1 - speed_margin`.
    speed_scale: T,
    /// `S (M_eff^-1 M - I) S^-1`: the acceleration the wheels' inertia adds while the body
    /// frame turns under a twist, per unit of `omega x v` (see [`Self::turning_offset`]).
    turning: Matrix3<T>,
}

impl<T: Real, const N: usize> MotionEnvelope<T, N> {
    /// The envelope of `robot` driven by `motors` within `traction_limits` (N per wheel,
    /// `mu N_i cos(gamma_i)`), with wheel speeds up to `max_wheel_speed` m/s, keeping
    /// `margin` of the acceleration envelope and `speed_margin` of the wheel-speed limit for
    /// feedback.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] or [`Error::NonFinite`] for a traction limit or wheel-speed
    /// limit that is not a strictly positive number, [`Error::OutOfRange`] for a margin
    /// outside `[0, 0.9]`, and a motor's own error ([`DcMotor::validate`]).
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::envelope::MotionEnvelope;
    /// use omni_core::nalgebra::Vector4;
    /// use omni_core::presets::{ec45_flat, small_size_robot};
    /// use omni_core::{Acceleration, Twist};
    ///
    /// let robot = small_size_robot::<f64>()?;
    /// let limits = Vector4::from_element(4.905); // mu m g / 4
    /// let envelope = MotionEnvelope::new(&robot, &[ec45_flat(); 4], &limits, 4.0, 0.0, 0.0)?;
    /// // Forward at rest: the most the four wheels' 4.9 N give the robot and its wheels.
    /// let forward = Acceleration::new(1.0, 0.0, 0.0);
    /// let a = envelope.max_step(&Twist::zero(), &Acceleration::zero(), &forward);
    /// assert!((a - 5.161).abs() < 1e-3);
    /// // Sideways the paper's robot is weaker (4 sin 30 against 4 cos 30 effective motors).
    /// let sideways = envelope.max_step(&Twist::zero(), &Acceleration::zero(), &Acceleration::new(0.0, 1.0, 0.0));
    /// assert!(sideways < 0.7 * a);
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn new(
        robot: &Robot<T, N>,
        motors: &[DcMotor<T>; N],
        traction_limits: &SVector<T, N>,
        max_wheel_speed: T,
        margin: T,
        speed_margin: T,
    ) -> Result<Self, Error> {
        for (k, (l, m)) in traction_limits.iter().zip(motors).enumerate() {
            positive(*l, "traction_limits").map_err(|e| e.at_wheel(k))?;
            m.validate().map_err(|e| e.at_wheel(k))?;
        }
        positive(max_wheel_speed, "max_wheel_speed")?;
        in_range(margin, "margin", 0.0, 0.9)?;
        in_range(speed_margin, "speed_margin", 0.0, 0.9)?;
        let radius = robot.layout().radius();
        let s = Matrix3::from_diagonal(&Vector3::new(T::one(), T::one(), radius));
        let s_inv = Matrix3::from_diagonal(&Vector3::new(T::one(), T::one(), radius.recip()));
        let generators = s * robot.force_coupling();
        let mut normals = [[Vector3::zeros(); N]; N];
        let mut dots = [[SVector::zeros(); N]; N];
        let tol: T = T::default_epsilon() * nalgebra::convert(64.0);
        for (i, (row, drow)) in normals.iter_mut().zip(dots.iter_mut()).enumerate() {
            for (j, (n, d)) in row.iter_mut().zip(drow.iter_mut()).enumerate().skip(i + 1) {
                let (gi, gj) = (real::column(&generators, i), real::column(&generators, j));
                let cross = gi.cross(&gj);
                let len = real::sqrt(cross.norm_squared());
                if len > tol * real::sqrt(gi.norm_squared() * gj.norm_squared()) {
                    *n = cross / len;
                    *d = generators.tr_mul(n);
                }
            }
        }
        let turning = s * (robot.turning_coupling() - Matrix3::identity()) * s_inv;
        Ok(Self {
            generators,
            normals,
            dots,
            coupling: robot.layout().velocity_coupling() * s_inv,
            radius,
            limits: SVector::from_fn(|k, _| {
                let (l, m) = (traction_limits.get(k), motors.get(k));
                match (l, m) {
                    (Some(l), Some(m)) => real::min(*l, m.force_limit()),
                    _ => T::zero(),
                }
            }),
            voltage: motors.map(|m| m.voltage_model()),
            max_wheel_speed,
            scale: T::one() - margin,
            speed_scale: T::one() - speed_margin,
            turning,
        })
    }

    /// The layout's radius `R`, m (the envelope scales rotations by it internally).
    pub fn radius(&self) -> T {
        self.radius
    }

    /// Each wheel's force limit from traction and current, N, before the margin.
    pub fn force_limits(&self) -> &SVector<T, N> {
        &self.limits
    }

    /// The wheel-speed limit the envelope keeps to, m/s (the margin applied).
    pub fn wheel_speed_limit(&self) -> T {
        self.max_wheel_speed * self.speed_scale
    }

    /// Each wheel's force range `(lo, hi)`, N, while the robot moves with `twist`: the
    /// traction and current limits, and the supply less the back-EMF at the wheel's speed;
    /// scaled by `1 - margin`. A wheel beyond its motor's free speed has `lo > hi` on that
    /// side clamped to an empty range at the bound (`lo = hi`).
    pub fn force_box(&self, twist: &Twist<T>) -> (SVector<T, N>, SVector<T, N>) {
        let speeds = self.coupling * self.scaled_twist(twist);
        let mut lo = SVector::<T, N>::zeros();
        let mut hi = SVector::<T, N>::zeros();
        for ((((l, h), s), limit), v) in
            lo.iter_mut().zip(hi.iter_mut()).zip(speeds.iter()).zip(self.limits.iter()).zip(self.voltage.iter())
        {
            let emf = v.speed_gain * *s;
            let top = real::min(*limit, (v.supply - emf) / v.force_gain);
            let bottom = real::max(-*limit, (-v.supply - emf) / v.force_gain);
            *h = top * self.scale;
            *l = real::min(bottom, top) * self.scale;
        }
        (lo, hi)
    }

    /// The support function of the acceleration envelope at `twist`: the largest `n . a`
    /// over the accelerations `a` it holds, for a direction `n` in the terms of `C`
    /// (`(ax, ay, omega_dot)`, the rotation's component per rad/s^2 as given).
    pub fn support(&self, twist: &Twist<T>, direction: &Acceleration<T>) -> T {
        let (lo, hi) = self.force_box(twist);
        // In the scaled terms n . a = (S^-1 n) . (S a).
        let n = Vector3::new(direction.ax, direction.ay, direction.omega_dot / self.radius);
        let d = self.generators.tr_mul(&n);
        d.iter()
            .zip(lo.iter().zip(hi.iter()))
            .fold(T::zero(), |acc, (d, (l, h))| acc + if *d >= T::zero() { *d * *h } else { *d * *l })
    }

    /// The largest `t >= 0` for which `origin + t direction` lies in the acceleration
    /// envelope at `twist` (accelerations in the terms of `C`: `(ax, ay, omega_dot)`, m/s^2
    /// and rad/s^2): "how fast can I accelerate along `direction` while `origin` is already
    /// needed" (for a turn, the rotation's acceleration and [`Self::turning_offset`]). Zero
    /// when `origin` itself lies outside; infinite when the direction is zero.
    pub fn max_step(&self, twist: &Twist<T>, origin: &Acceleration<T>, direction: &Acceleration<T>) -> T {
        let (lo, hi) = self.force_box(twist);
        let (m, r) = ((lo + hi) * nalgebra::convert::<f64, T>(0.5), (hi - lo) * nalgebra::convert::<f64, T>(0.5));
        let o = self.scaled_acceleration(origin);
        let u = self.scaled_acceleration(direction);
        let mut best = T::max_value().unwrap_or_else(T::one);
        for (row, drow) in self.normals.iter().zip(self.dots.iter()) {
            for (n, d) in row.iter().zip(drow.iter()) {
                if d.iter().all(|x| *x == T::zero()) {
                    continue;
                }
                // The facet n and the opposite one -n.
                let centre = d.dot(&m);
                let spread = d.abs().dot(&r);
                let (nu, no) = (n.dot(&u), n.dot(&o));
                for (sign, h) in [(T::one(), centre + spread), (-T::one(), -centre + spread)] {
                    let (along, at) = (sign * nu, sign * no);
                    if at > h {
                        return T::zero();
                    }
                    if along > T::zero() {
                        best = real::min(best, (h - at) / along);
                    }
                }
            }
        }
        real::max(best, T::zero())
    }

    /// The largest `t >= 0` for which `origin + t direction` keeps every wheel within the
    /// wheel-speed limit (less the speed margin). Zero when `origin` itself does not.
    pub fn max_speed_step(&self, origin: &Twist<T>, direction: &Twist<T>) -> T {
        let limit = self.wheel_speed_limit();
        let s0 = self.coupling * self.scaled_twist(origin);
        let ds = self.coupling * self.scaled_twist(direction);
        let mut best = T::max_value().unwrap_or_else(T::one);
        for (a, b) in s0.iter().zip(ds.iter()) {
            if a.abs() > limit {
                return T::zero();
            }
            if *b > T::zero() {
                best = real::min(best, (limit - *a) / *b);
            } else if *b < T::zero() {
                best = real::min(best, (limit + *a) / -*b);
            }
        }
        best
    }

    /// The acceleration (in the terms of `C`) that the wheels' inertia needs while the robot
    /// turns at `omega` with the body-frame velocity `v` and keeps its world-frame velocity:
    /// the body frame turns, so the wheels' speeds change, `(M_eff^-1 M - I) (omega x v)`.
    /// Zero for a robot without wheel inertia.
    pub fn turning_offset(&self, twist: &Twist<T>) -> Acceleration<T> {
        let turn = Vector3::new(-twist.omega * twist.vy, twist.omega * twist.vx, T::zero());
        let a = self.turning * turn;
        Acceleration::new(a.x, a.y, a.z / self.radius)
    }

    /// `(ax, ay, R omega_dot)`.
    fn scaled_acceleration(&self, a: &Acceleration<T>) -> Vector3<T> {
        Vector3::new(a.ax, a.ay, a.omega_dot * self.radius)
    }

    /// `(vx, vy, R omega)`.
    fn scaled_twist(&self, v: &Twist<T>) -> Vector3<T> {
        Vector3::new(v.vx, v.vy, v.omega * self.radius)
    }

    /// The facets as (scaled normal, dots with the generators), for the planner's own
    /// precomputation: every non-zero pair normal, each standing for itself and its opposite.
    pub(crate) fn facets(&self) -> impl Iterator<Item = (&Vector3<T>, &SVector<T, N>)> {
        self.normals.iter().flatten().zip(self.dots.iter().flatten()).filter(|(_, d)| d.iter().any(|x| *x != T::zero()))
    }

    /// The rim-speed coupling `D S^-1` (rotation given as `R omega`).
    pub(crate) fn scaled_coupling(&self) -> &SMatrix<T, N, 3> {
        &self.coupling
    }

    /// The force-box scale `1 - margin`.
    pub(crate) fn scale(&self) -> T {
        self.scale
    }

    /// The turning matrix in scaled terms.
    pub(crate) fn scaled_turning(&self) -> &Matrix3<T> {
        &self.turning
    }

    /// Each drive's voltage equation.
    pub(crate) fn voltage_models(&self) -> &[VoltageModel<T>; N] {
        &self.voltage
    }
}
