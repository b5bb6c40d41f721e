//! Odometry: the pose in the world by exact SE(2) integration of the body twist, an
//! optional gyro heading, and the frame changes users expect (field-relative commands, a
//! centre of rotation other than the robot's centre).

use nalgebra::{RealField, Vector2};

use crate::motion::Twist;

/// A planar pose in the world frame: position (m) and heading (rad, counter-clockwise from
/// the world x axis, wrapped to `(-pi, pi]`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pose<T> {
    /// World x, m.
    pub x: T,
    /// World y, m.
    pub y: T,
    /// Heading, rad.
    pub heading: T,
}

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_angle<T: RealField + Copy>(a: T) -> T {
    let two_pi = T::two_pi();
    let mut w = a - two_pi * ((a + T::pi()) / two_pi).floor();
    if w <= -T::pi() {
        w += two_pi;
    }
    w
}

/// The body-frame displacement `(dx, dy, dheading)` after moving with a constant body twist
/// for `dt` s: the exponential map of SE(2). Exact for any turn rate; the series form near
/// `omega dt = 0` avoids dividing by zero.
pub fn se2_displacement<T: RealField + Copy>(twist: &Twist<T>, dt: T) -> (T, T, T) {
    let th = twist.omega * dt;
    let (vx, vy) = (twist.vx * dt, twist.vy * dt);
    let small: T = nalgebra::convert(1e-4);
    let (a, b) = if th.abs() < small {
        // sin(th)/th and (1 - cos th)/th to third order.
        let th2 = th * th;
        let six: T = nalgebra::convert(6.0);
        let two: T = nalgebra::convert(2.0);
        let twenty_four: T = nalgebra::convert(24.0);
        (T::one() - th2 / six, th / two - th * th2 / twenty_four)
    } else {
        (th.sin() / th, (T::one() - th.cos()) / th)
    };
    (a * vx - b * vy, b * vx + a * vy, th)
}

/// A twist given in the world frame (field-relative, as a driver sees the field) turned
/// into the body frame of a robot with heading `heading`.
pub fn field_to_body<T: RealField + Copy>(world: &Twist<T>, heading: T) -> Twist<T> {
    let (s, c) = heading.sin_cos();
    Twist::new(c * world.vx + s * world.vy, -s * world.vx + c * world.vy, world.omega)
}

/// The body twist that turns at `twist.omega` about `center` (body frame, m) while that point
/// moves at `(twist.vx, twist.vy)`: the robot's centre then moves at `v - omega x center`.
pub fn about_point<T: RealField + Copy>(twist: &Twist<T>, center: &Vector2<T>) -> Twist<T> {
    Twist::new(twist.vx + twist.omega * center.y, twist.vy - twist.omega * center.x, twist.omega)
}

/// Dead reckoning from the estimated body twist, optionally blended with a gyro heading.
#[derive(Clone, Debug, PartialEq)]
pub struct Odometry<T: RealField + Copy> {
    pose: Pose<T>,
    gyro_weight: T,
}

impl<T: RealField + Copy> Odometry<T> {
    /// Starts at `pose`. `gyro_weight` in `[0, 1]` is how much of the gap to a gyro heading
    /// is closed at each update (1 trusts the gyro completely, 0 ignores it).
    pub fn new(pose: Pose<T>, gyro_weight: T) -> Self {
        Self { pose, gyro_weight: gyro_weight.max(T::zero()).min(T::one()) }
    }

    /// The current pose.
    pub fn pose(&self) -> Pose<T> {
        self.pose
    }

    /// Moves the pose to `pose` (e.g. from a camera fix).
    pub fn reset(&mut self, pose: Pose<T>) {
        self.pose = pose;
    }

    /// Integrates the body twist over `dt` s (exactly, for a twist held constant over the
    /// interval) and blends in `gyro_heading` (rad, world frame) when given.
    pub fn update(&mut self, twist: &Twist<T>, dt: T, gyro_heading: Option<T>) {
        let (dx, dy, dth) = se2_displacement(twist, dt);
        let (s, c) = self.pose.heading.sin_cos();
        self.pose.x += c * dx - s * dy;
        self.pose.y += s * dx + c * dy;
        let mut heading = self.pose.heading + dth;
        if let Some(g) = gyro_heading {
            heading += wrap_angle(g - heading) * self.gyro_weight;
        }
        self.pose.heading = wrap_angle(heading);
    }
}
