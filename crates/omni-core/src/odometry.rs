//! Odometry: the pose in the world by exact SE(2) integration of the body twist, an
//! optional gyro rate, and the frame changes users expect (field-relative commands, a
//! centre of rotation other than the robot's centre).
//!
//! In `f32` a pose summed from a thousand small steps a second drifts: a step of 0.1 mm
//! added to a position of 60 m keeps only a few of its bits, and the lost bits have the same
//! sign tick after tick (0.35 m lost over 60 m driven, before 0.3). So the position and the
//! heading angle are compensated sums (Kahan): each keeps, beside its value, the part of the
//! sum below the value's last bit, and adds it back into the next step. The heading's unit
//! vector `(cos, sin)` ([`Heading`]) is turned by each tick's rotation without trigonometry
//! and taken afresh from the angle every [`RESYNC_TURNS`] turns (one sine and cosine in the
//! working precision, [`crate::real::sin_cos`]), so the rotation used for field-relative
//! commands stays within 2.8e-6 rad of the angle a user reads in `f32` (about 23 units of 1;
//! not the last bit: a sine and cosine every tick cost the Cortex-M4F's budget 50
//! instructions, docs/PERFORMANCE.md). Before 0.3 the pair was only ever turned, and in `f32`
//! drifted from the angle by up to 1.8e-2 rad.
//! The SE(2) coefficients `sin(th)/th` and `(1 - cos th)/th` of a step come from short
//! series, which avoids the cancellation of `1 - cos th` in `f32`.

use nalgebra::Vector2;

use crate::error::Error;
use crate::motion::Twist;
use crate::real::{self, Real};

/// A planar pose in the world frame: position (m) and heading (rad, counter-clockwise from
/// the world x axis, wrapped to `(-pi, pi]`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pose<T> {
    /// World x, m.
    pub x: T,
    /// World y, m.
    pub y: T,
    /// Heading, rad.
    pub heading: T,
}

/// Wraps an angle to `(-pi, pi]`; every finite angle lands there (NaN and the infinities
/// give NaN).
#[must_use]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let (pi, two_pi) = (T::pi(), T::two_pi());
    // One turn either way is the common case (an angle plus a small change): no division.
    let w = if a > pi {
        a - two_pi
    } else if a <= -pi {
        a + two_pi
    } else {
        return a;
    };
    if w > pi || w <= -pi { wrap_far(a) } else { w }
}

/// More than a turn away: the exact remainder of `a / 2 pi` (libm's `fmod`), which a
/// multiple of `2 pi` taken by division and rounding is not for large `a` (1e30 gave
/// 7.6e22 before 0.3).
#[cold]
fn wrap_far<T: Real>(a: T) -> T {
    let (pi, two_pi) = (T::pi(), T::two_pi());
    let r = a.real_fmod(two_pi);
    if r > pi {
        r - two_pi
    } else if r <= -pi {
        r + two_pi
    } else {
        r
    }
}

/// `2 pi - T::two_pi()`: what the rounded `2 pi` of `T` lacks, so that a heading that wraps
/// by a turn keeps its compensated sum exact.
fn two_pi_tail<T: Real>() -> T {
    // 2 pi - f64's 2 pi.
    const F64_TAIL: f64 = 2.449_293_598_294_706_4e-16;
    let rounded: f64 = nalgebra::try_convert(T::two_pi()).unwrap_or(core::f64::consts::TAU);
    nalgebra::convert((core::f64::consts::TAU - rounded) + F64_TAIL)
}

/// Above this turn per update (rad) the coefficients come from libm instead of the series.
const SERIES_LIMIT: f64 = 0.05;

/// `(sin(th)/th, (1 - cos th)/th)`: the coefficients of the SE(2) exponential. Within
/// `|th| < 0.05` rad (50 rad/s at 1 kHz) by their Taylor series, to the ninth power in `f64`
/// (truncation error below `1e-21` relative, far under its rounding) and to the fifth in
/// `f32` (at most `3.1e-12`); beyond, from libm.
/// Both are accurate in `f32` too: the series has no cancellation.
#[must_use]
pub fn se2_coefficients<T: Real>(th: T) -> (T, T) {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    if th.abs() < c(SERIES_LIMIT) {
        let t2 = th * th;
        // In single precision (1 + 1e-10 rounds to 1; a constant once compiled) the terms
        // from t^6 on are at most 3.1e-12 relative, under half a unit: the series to t^4 and t^5.
        if T::one() + c(1e-10) == T::one() {
            let a = T::one() - t2 / c(6.0) * (T::one() - t2 / c(20.0));
            let b = th / c(2.0) * (T::one() - t2 / c(12.0) * (T::one() - t2 / c(30.0)));
            return (a, b);
        }
        // sin(t)/t = 1 - t^2/3! + t^4/5! - t^6/7! + t^8/9!
        let a =
            T::one() - t2 / c(6.0) * (T::one() - t2 / c(20.0) * (T::one() - t2 / c(42.0) * (T::one() - t2 / c(72.0))));
        // (1 - cos t)/t = t/2! - t^3/4! + t^5/6! - t^7/8! + t^9/10!
        let b = th / c(2.0)
            * (T::one()
                - t2 / c(12.0) * (T::one() - t2 / c(30.0) * (T::one() - t2 / c(56.0) * (T::one() - t2 / c(90.0)))));
        (a, b)
    } else {
        // 1 - cos t = 2 sin^2(t/2): no cancellation.
        let (s, _) = real::sin_cos(th);
        let (sh, _) = real::sin_cos(th / c(2.0));
        (s / th, c(2.0) * sh * sh / th)
    }
}

/// The body-frame displacement `(dx, dy, dheading)` after moving with a constant body twist
/// for `dt` s: the exponential map of SE(2). Exact for any turn rate.
#[must_use]
pub fn se2_displacement<T: Real>(twist: &Twist<T>, dt: T) -> (T, T, T) {
    let th = twist.omega * dt;
    let (vx, vy) = (twist.vx * dt, twist.vy * dt);
    let (a, b) = se2_coefficients(th);
    (a * vx - b * vy, b * vx + a * vy, th)
}

/// A heading as its angle (rad, wrapped to `(-pi, pi]`, a compensated sum of the turns) and
/// its unit vector `(cos, sin)` (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Heading<T> {
    angle: T,
    /// The sum of the turns below the last bit of `angle`, rad.
    residual: T,
    cos: T,
    sin: T,
    /// Turns since the heading was made, counting to [`RESYNC_TURNS`].
    turns: u8,
}

/// Every this many turns the unit vector of a [`Heading`] is taken from its angle afresh (one
/// sine and cosine, about 60 instructions on a Cortex-M4F, 1 a tick on average).
pub const RESYNC_TURNS: u8 = 64;

impl<T: Real> Heading<T> {
    /// The heading `angle` rad.
    pub fn from_angle(angle: T) -> Self {
        let angle = wrap_angle(angle);
        let (sin, cos) = real::sin_cos(angle);
        Self { angle, residual: T::zero(), cos, sin, turns: 0 }
    }

    /// The angle, rad, in `(-pi, pi]`.
    pub fn angle(&self) -> T {
        self.angle
    }

    /// `cos(angle)`.
    pub fn cos(&self) -> T {
        self.cos
    }

    /// `sin(angle)`.
    pub fn sin(&self) -> T {
        self.sin
    }

    /// What the summed turns hold below the last bit of the angle, rad (half a unit of the
    /// angle at most, after a turn).
    pub fn residual(&self) -> T {
        self.residual
    }

    /// True when the angle, its residual and its unit vector are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.angle.is_finite() && self.residual.is_finite() && self.cos.is_finite() && self.sin.is_finite()
    }

    /// Turns by `delta` rad.
    pub fn turn(&mut self, delta: T) {
        self.turn_with(delta, se2_coefficients(delta));
    }

    /// Turns by `delta` rad, given its coefficients `(a, b) = se2_coefficients(delta)`, so
    /// that `sin delta = a delta` and `cos delta = 1 - b delta`. The angle is a compensated
    /// sum (Kahan: `residual` carries the bits the rounded sum dropped into the next turn);
    /// the unit vector is turned by the same rotation without trigonometry, and every
    /// [`RESYNC_TURNS`] turns taken afresh as the sine and cosine of the angle, so that its
    /// rounding errors (one unit of 1 a turn, with the same sign turn after turn when the
    /// rotation is small) cannot carry it away from the angle.
    pub(crate) fn turn_with(&mut self, delta: T, (a, b): (T, T)) {
        let step = delta + self.residual;
        let sum = self.angle + step;
        self.residual = step - (sum - self.angle);
        self.angle = sum;
        if !(sum > -T::pi() && sum <= T::pi()) && self.wrap() {
            return;
        }
        self.turns = self.turns.wrapping_add(1);
        if self.turns.is_multiple_of(RESYNC_TURNS) {
            let (sin, cos) = real::sin_cos(self.angle);
            (self.cos, self.sin) = (cos, sin);
            return;
        }
        let (s, c) = (a * delta, T::one() - b * delta);
        let (cos, sin) = (self.cos * c - self.sin * s, self.sin * c + self.cos * s);
        // One Newton step towards unit length: 1/sqrt(k) ~ (3 - k)/2 for k near 1.
        let k = cos * cos + sin * sin;
        let f = (nalgebra::convert::<f64, T>(3.0) - k) * nalgebra::convert::<f64, T>(0.5);
        self.cos = cos * f;
        self.sin = sin * f;
    }

    /// Brings the angle back into `(-pi, pi]` after a turn took it out (or NaN in). True when
    /// it took the unit vector from the new angle too (a turn of more than a turn at once).
    #[cold]
    fn wrap(&mut self) -> bool {
        let (pi, two_pi) = (T::pi(), T::two_pi());
        let a = self.angle;
        // Within a turn of the range, `a -+ 2 pi` is exact (Sterbenz) and the rest of 2 pi
        // goes into the residual.
        if a > pi && a < pi + two_pi {
            self.angle = a - two_pi;
            self.residual -= two_pi_tail();
        } else if a <= -pi && a > -pi - two_pi {
            self.angle = a + two_pi;
            self.residual += two_pi_tail();
        } else {
            // A turn of more than a turn at once (or NaN): the residual is below the rounding
            // of such an angle, and the unit vector is taken from the new angle at once.
            self.angle = wrap_angle(a + self.residual);
            self.residual = T::zero();
            let (sin, cos) = real::sin_cos(self.angle);
            (self.cos, self.sin) = (cos, sin);
            self.turns = 0;
            return true;
        }
        let sum = self.angle + self.residual;
        self.residual -= sum - self.angle;
        self.angle = wrap_angle(sum);
        false
    }

    /// A world-frame vector in the body frame of this heading.
    pub fn to_body(&self, world: &Vector2<T>) -> Vector2<T> {
        Vector2::new(self.cos * world.x + self.sin * world.y, -self.sin * world.x + self.cos * world.y)
    }

    /// A body-frame vector in the world frame.
    pub fn to_world(&self, body: &Vector2<T>) -> Vector2<T> {
        Vector2::new(self.cos * body.x - self.sin * body.y, self.sin * body.x + self.cos * body.y)
    }
}

/// A twist given in the world frame (field-relative, as a driver sees the field) turned
/// into the body frame of a robot with heading `heading`.
#[must_use]
pub fn field_to_body<T: Real>(world: &Twist<T>, heading: &Heading<T>) -> Twist<T> {
    let v = heading.to_body(&Vector2::new(world.vx, world.vy));
    Twist::new(v.x, v.y, world.omega)
}

/// The body twist that turns at `twist.omega` about `center` (body frame, m) while that point
/// moves at `(twist.vx, twist.vy)`: the robot's centre then moves at `v - omega x center`.
#[must_use]
pub fn about_point<T: Real>(twist: &Twist<T>, center: &Vector2<T>) -> Twist<T> {
    Twist::new(twist.vx + twist.omega * center.y, twist.vy - twist.omega * center.x, twist.omega)
}

/// Dead reckoning from the estimated body twist, optionally blended with a gyro's rate.
///
/// With the `serde` feature it serialises whole (a fixed size); check one read back from
/// storage with [`Odometry::check`].
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(serialize = "T: serde::Serialize", deserialize = "T: serde::Deserialize<'de>"))
)]
pub struct Odometry<T: Real> {
    /// World position, m, a compensated sum of the steps (see the module documentation).
    position: Vector2<T>,
    /// The sum of the steps below the last bit of `position`, m.
    residual: Vector2<T>,
    heading: Heading<T>,
    gyro_weight: T,
}

/// `Ok` for a pose of finite numbers, else the typed error naming the first that is not.
fn check_pose<T: Real>(x: T, y: T, heading_is_finite: bool) -> Result<(), Error> {
    for (ok, what) in [(x.is_finite(), "pose.x"), (y.is_finite(), "pose.y"), (heading_is_finite, "pose.heading")] {
        if !ok {
            return Err(Error::NonFinite { what, wheel: None });
        }
    }
    Ok(())
}

impl<T: Real> Odometry<T> {
    /// Starts at `pose`. `gyro_weight` in `[0, 1]` is the share of each update's rotation
    /// taken from the gyro's rate instead of the wheels' (1 trusts the gyro completely, 0
    /// ignores it); values outside are clamped, NaN is taken as 0.
    ///
    /// # Errors
    /// [`Error::NonFinite`] naming `pose.x`, `pose.y` or `pose.heading` when it is NaN or
    /// infinite.
    pub fn new(pose: Pose<T>, gyro_weight: T) -> Result<Self, Error> {
        check_pose(pose.x, pose.y, pose.heading.is_finite())?;
        let w =
            if gyro_weight.is_finite() { real::min(real::max(gyro_weight, T::zero()), T::one()) } else { T::zero() };
        Ok(Self {
            position: Vector2::new(pose.x, pose.y),
            residual: Vector2::zeros(),
            heading: Heading::from_angle(pose.heading),
            gyro_weight: w,
        })
    }

    /// Starts at the origin, heading 0 (infallible: the one pose that needs no check).
    pub fn at_origin(gyro_weight: T) -> Self {
        let origin = Pose { x: T::zero(), y: T::zero(), heading: T::zero() };
        Self::new(origin, gyro_weight).unwrap_or(Self {
            position: Vector2::zeros(),
            residual: Vector2::zeros(),
            heading: Heading::from_angle(T::zero()),
            gyro_weight: T::zero(),
        })
    }

    /// The current pose.
    pub fn pose(&self) -> Pose<T> {
        Pose { x: self.position.x, y: self.position.y, heading: self.heading.angle() }
    }

    /// Checks an odometry read back from storage (a pickle, a file) for what no odometry
    /// could hold: a position that is not finite, compensated sums that hold more than a
    /// unit below their values' last bits, a heading whose unit vector is not of unit length
    /// or tells another angle (by more than 1e-3 rad), a gyro weight outside `[0, 1]`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] (`pose.x`, `pose.y`, `pose.heading`) or [`Error::OutOfRange`]
    /// (`odometry.residual`, `odometry.heading`, `odometry.gyro_weight`) for the first found.
    pub fn check(&self) -> Result<(), Error> {
        let h = &self.heading;
        check_pose(self.position.x, self.position.y, h.is_finite())?;
        let out = |what, min, max| Error::OutOfRange { what, wheel: None, min, max };
        let unit = |x: T| x.abs() * nalgebra::convert::<f64, T>(1e-6);
        let residual_ok = self.residual.x.abs() <= unit(self.position.x) + nalgebra::convert::<f64, T>(1e-6)
            && self.residual.y.abs() <= unit(self.position.y) + nalgebra::convert::<f64, T>(1e-6)
            && h.residual().abs() <= nalgebra::convert::<f64, T>(1e-6);
        if !residual_ok {
            return Err(out("odometry.residual", -1e-6, 1e-6));
        }
        let length = h.cos() * h.cos() + h.sin() * h.sin();
        let tolerance: T = nalgebra::convert(1e-3);
        let angle_ok = wrap_angle(real::atan2(h.sin(), h.cos()) - h.angle()).abs() <= tolerance;
        if (length - T::one()).abs() > tolerance || !angle_ok || h.angle() > T::pi() || h.angle() <= -T::pi() {
            return Err(out("odometry.heading", -core::f64::consts::PI, core::f64::consts::PI));
        }
        if !(self.gyro_weight >= T::zero() && self.gyro_weight <= T::one()) {
            return Err(out("odometry.gyro_weight", 0.0, 1.0));
        }
        Ok(())
    }

    /// The share of each rotation taken from the gyro, `[0, 1]`.
    pub fn gyro_weight(&self) -> T {
        self.gyro_weight
    }

    /// The current heading, with its unit vector.
    pub fn heading(&self) -> &Heading<T> {
        &self.heading
    }

    /// Moves the pose to `(x, y)` m with `heading` (no trigonometry).
    ///
    /// # Errors
    /// [`Error::NonFinite`] naming `pose.x`, `pose.y` or `pose.heading` for a number that is
    /// not finite (the heading's angle or unit vector); the pose is then unchanged.
    pub fn set(&mut self, x: T, y: T, heading: &Heading<T>) -> Result<(), Error> {
        check_pose(x, y, heading.is_finite())?;
        self.position = Vector2::new(x, y);
        self.residual = Vector2::zeros();
        self.heading = *heading;
        Ok(())
    }

    /// Moves the pose to `pose` (e.g. from a camera fix).
    ///
    /// # Errors
    /// [`Error::NonFinite`] naming `pose.x`, `pose.y` or `pose.heading` for a number that is
    /// not finite; the pose is then unchanged.
    pub fn reset(&mut self, pose: Pose<T>) -> Result<(), Error> {
        self.set(pose.x, pose.y, &Heading::from_angle(pose.heading))
    }

    /// Integrates the body twist over `dt` s (exactly, for a twist held constant over the
    /// interval), the rotation blended with `gyro_rate` (rad/s, counter-clockwise) when given.
    /// The position is a compensated sum (see the module documentation).
    pub fn update(&mut self, twist: &Twist<T>, dt: T, gyro_rate: Option<T>) {
        let omega = match gyro_rate {
            Some(g) => twist.omega + (g - twist.omega) * self.gyro_weight,
            None => twist.omega,
        };
        let th = omega * dt;
        let (a, b) = se2_coefficients(th);
        let (vx, vy) = (twist.vx * dt, twist.vy * dt);
        let body = Vector2::new(a * vx - b * vy, b * vx + a * vy);
        // Kahan: the step and what the last sum dropped, added; what this sum drops, kept.
        let step = self.heading.to_world(&body) + self.residual;
        let sum = self.position + step;
        self.residual = step - (sum - self.position);
        self.position = sum;
        self.heading.turn_with(th, (a, b));
    }
}
