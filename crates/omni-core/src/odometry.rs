//! Odometry: the pose in the world by exact SE(2) integration of the body twist, an
//! optional gyro rate, and the frame changes users expect (field-relative commands, a
//! centre of rotation other than the robot's centre).
//!
//! No trigonometric function runs per tick: the heading is kept both as its angle and as
//! its unit `(cos, sin)` pair ([`Heading`]), turned each tick by the rotation of that tick,
//! whose sine and cosine come from short series (exact to the last bit for the turn of one
//! control period); the pair is renormalised by one Newton step, which needs no square
//! root. The SE(2) coefficients `sin(th)/th` and `(1 - cos th)/th` come from the same
//! series, which also avoids the cancellation of `1 - cos th` in `f32`.

use nalgebra::Vector2;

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

/// Wraps an angle to `(-pi, pi]`.
#[must_use]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let (pi, two_pi) = (T::pi(), T::two_pi());
    // One turn either way is the common case (an angle plus a small change): no division.
    let mut w = if a > pi {
        a - two_pi
    } else if a <= -pi {
        a + two_pi
    } else {
        return a;
    };
    if w > pi || w <= -pi {
        w = a - two_pi * ((a + pi) / two_pi).floor();
        if w <= -pi {
            w += two_pi;
        }
    }
    w
}

/// Above this turn per update (rad) the coefficients come from libm instead of the series.
const SERIES_LIMIT: f64 = 0.05;

/// `(sin(th)/th, (1 - cos th)/th)`: the coefficients of the SE(2) exponential. Within
/// `|th| < 0.05` rad (50 rad/s at 1 kHz) by their Taylor series to the ninth power, whose
/// truncation error (below `1e-21` relative) is far under `f64` rounding; beyond, from libm.
/// Both are accurate in `f32` too: the series has no cancellation.
#[must_use]
pub fn se2_coefficients<T: Real>(th: T) -> (T, T) {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    if th.abs() < c(SERIES_LIMIT) {
        let t2 = th * th;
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

/// A heading as its angle (rad, wrapped to `(-pi, pi]`) and its unit vector
/// `(cos, sin)`, turned without trigonometry (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Heading<T> {
    angle: T,
    cos: T,
    sin: T,
}

impl<T: Real> Heading<T> {
    /// The heading `angle` rad (one sine and cosine: not for the hot path).
    pub fn from_angle(angle: T) -> Self {
        let angle = wrap_angle(angle);
        let (sin, cos) = real::sin_cos(angle);
        Self { angle, cos, sin }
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

    /// Turns by `delta` rad, given its coefficients `(a, b) = se2_coefficients(delta)`, so
    /// that `sin delta = a delta` and `cos delta = 1 - b delta`.
    pub(crate) fn turn_with(&mut self, delta: T, (a, b): (T, T)) {
        let (s, c) = (a * delta, T::one() - b * delta);
        let (cos, sin) = (self.cos * c - self.sin * s, self.sin * c + self.cos * s);
        // One Newton step towards unit length: 1/sqrt(k) ~ (3 - k)/2 for k near 1.
        let k = cos * cos + sin * sin;
        let f = (nalgebra::convert::<f64, T>(3.0) - k) / nalgebra::convert::<f64, T>(2.0);
        self.cos = cos * f;
        self.sin = sin * f;
        self.angle = wrap_angle(self.angle + delta);
    }

    /// Turns by `delta` rad.
    pub fn turn(&mut self, delta: T) {
        self.turn_with(delta, se2_coefficients(delta));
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
#[derive(Clone, Debug, PartialEq)]
pub struct Odometry<T: Real> {
    position: Vector2<T>,
    heading: Heading<T>,
    gyro_weight: T,
}

impl<T: Real> Odometry<T> {
    /// Starts at `pose`. `gyro_weight` in `[0, 1]` is the share of each update's rotation
    /// taken from the gyro's rate instead of the wheels' (1 trusts the gyro completely, 0
    /// ignores it); values outside are clamped, NaN is taken as 0.
    pub fn new(pose: Pose<T>, gyro_weight: T) -> Self {
        let w =
            if gyro_weight.is_finite() { real::min(real::max(gyro_weight, T::zero()), T::one()) } else { T::zero() };
        Self { position: Vector2::new(pose.x, pose.y), heading: Heading::from_angle(pose.heading), gyro_weight: w }
    }

    /// The current pose.
    pub fn pose(&self) -> Pose<T> {
        Pose { x: self.position.x, y: self.position.y, heading: self.heading.angle() }
    }

    /// The current heading, with its unit vector.
    pub fn heading(&self) -> &Heading<T> {
        &self.heading
    }

    /// Moves the pose to `(x, y)` m with `heading` (no trigonometry).
    pub fn set(&mut self, x: T, y: T, heading: &Heading<T>) {
        self.position = Vector2::new(x, y);
        self.heading = *heading;
    }

    /// Moves the pose to `pose` (e.g. from a camera fix).
    pub fn reset(&mut self, pose: Pose<T>) {
        self.position = Vector2::new(pose.x, pose.y);
        self.heading = Heading::from_angle(pose.heading);
    }

    /// Integrates the body twist over `dt` s (exactly, for a twist held constant over the
    /// interval), the rotation blended with `gyro_rate` (rad/s, counter-clockwise) when given.
    pub fn update(&mut self, twist: &Twist<T>, dt: T, gyro_rate: Option<T>) {
        let omega = match gyro_rate {
            Some(g) => twist.omega + (g - twist.omega) * self.gyro_weight,
            None => twist.omega,
        };
        let th = omega * dt;
        let coefficients = se2_coefficients(th);
        let (a, b) = coefficients;
        let (vx, vy) = (twist.vx * dt, twist.vy * dt);
        let body = Vector2::new(a * vx - b * vy, b * vx + a * vy);
        self.position += self.heading.to_world(&body);
        self.heading.turn_with(th, coefficients);
    }
}
