//! One Swedish wheel: where it touches the floor, where it drives, how its rollers sit.

use nalgebra::{RowVector3, Vector2};

use crate::real::{self, Real};

/// The largest roller angle magnitude accepted, in degrees. At 90 degrees the rollers
/// would be parallel to the motor axis and the wheel could not push along any direction;
/// long before that `tan(gamma)` amplifies every error. Mecanum wheels use 45.
pub const MAX_ROLLER_ANGLE_DEG: f64 = 80.0;

/// A wheel of the robot, in the body frame (x forward, y left).
///
/// * `position`: the contact point `p_i` relative to the robot's centre, m.
/// * `drive_angle`: the angle of the drive direction `d_i` from the x axis, rad: the
///   direction in which the contact point moves when the wheel turns positively with
///   its rollers locked. Wheel speeds and forces are positive along `d_i`.
/// * `roller_angle`: the angle `gamma_i` between the roller axes and `d_i`, rad: 0 for
///   omni wheels (the paper's), +-pi/4 for mecanum wheels. Positive `gamma` turns the
///   roller axis from `d_i` towards the motor axis `a_i` (which is `d_i` turned by -90 degrees).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: nalgebra::Scalar + serde::Serialize",
        deserialize = "T: nalgebra::Scalar + serde::Deserialize<'de>"
    ))
)]
pub struct Wheel<T> {
    /// Contact point relative to the centre of the robot, m.
    pub position: Vector2<T>,
    /// Drive direction angle from the body x axis, rad.
    pub drive_angle: T,
    /// Roller angle relative to the drive direction, rad.
    pub roller_angle: T,
}

impl<T: Real> Wheel<T> {
    /// A wheel at `(x, y)` m driving along `drive_angle` rad, with rollers at `roller_angle` rad.
    pub fn new(x: T, y: T, drive_angle: T, roller_angle: T) -> Self {
        Self { position: Vector2::new(x, y), drive_angle, roller_angle }
    }

    /// The paper's wheel: the motor axis points radially out at `axis_angle` rad, the
    /// contact point lies `distance` m from the centre along it, and the wheel drives
    /// along `axis_angle + pi/2` (counter-clockwise around the robot).
    pub fn radial(axis_angle: T, distance: T, roller_angle: T) -> Self {
        let (s, c) = real::sin_cos(axis_angle);
        Self::new(distance * c, distance * s, axis_angle + T::frac_pi_2(), roller_angle)
    }

    /// Unit drive direction `d_i`.
    pub fn drive_direction(&self) -> Vector2<T> {
        let (s, c) = real::sin_cos(self.drive_angle);
        Vector2::new(c, s)
    }

    /// Unit motor axis `a_i`: `d_i` turned by -90 degrees.
    pub fn motor_axis(&self) -> Vector2<T> {
        let d = self.drive_direction();
        Vector2::new(d.y, -d.x)
    }

    /// `e_i = d_i + tan(gamma_i) a_i`: the wheel speed is `s_i = e_i . v_contact`
    /// (the rolling constraint), because the rollers pass any motion perpendicular to
    /// their axes freely.
    pub fn effective_direction(&self) -> Vector2<T> {
        self.drive_direction() + self.motor_axis() * real::tan(self.roller_angle)
    }

    /// The wheel's row of the velocity coupling matrix `D`: `[e_x, e_y, e . (-y, x)]`,
    /// so that `s_i = row . (vx, vy, omega)`.
    pub fn coupling_row(&self) -> RowVector3<T> {
        let e = self.effective_direction();
        let p = self.position;
        RowVector3::new(e.x, e.y, p.x * e.y - p.y * e.x)
    }
}
