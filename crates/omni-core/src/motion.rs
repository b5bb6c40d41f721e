//! Body-frame motion quantities with named fields, so that axes cannot be swapped.
//!
//! The body frame is x forward, y left, z up (ROS REP-103, WPILib); counter-clockwise
//! rotation is positive. Wheel-space quantities (wheel speeds `s_i` in m/s, forces `f_i`
//! in N) are plain `SVector<T, N>` in the order the wheels were listed.

use nalgebra::Vector3;

use crate::real::Real;

/// A planar velocity in the body frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Twist<T> {
    /// Forward speed, m/s.
    pub vx: T,
    /// Leftward speed, m/s.
    pub vy: T,
    /// Counter-clockwise angular speed, rad/s.
    pub omega: T,
}

/// A planar acceleration expressed in the body frame: the inertial acceleration of the
/// centre of mass (`F / m`) and the angular acceleration. For a turning robot the rate of
/// change of the body-frame velocity components is this minus `omega x v`, i.e.
/// `d/dt (vx, vy) = (ax + omega vy, ay - omega vx)`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Acceleration<T> {
    /// Forward acceleration, m/s^2.
    pub ax: T,
    /// Leftward acceleration, m/s^2.
    pub ay: T,
    /// Counter-clockwise angular acceleration, rad/s^2.
    pub omega_dot: T,
}

macro_rules! planar_vector {
    ($ty:ident, $a:ident, $b:ident, $c:ident) => {
        impl<T: Real> $ty<T> {
            /// Builds it from its three components (units as the fields say).
            pub const fn new($a: T, $b: T, $c: T) -> Self {
                Self { $a, $b, $c }
            }
            /// All components zero.
            pub fn zero() -> Self {
                Self::new(T::zero(), T::zero(), T::zero())
            }
            /// The components as a column vector, in field order.
            pub fn to_vector(&self) -> Vector3<T> {
                Vector3::new(self.$a, self.$b, self.$c)
            }
            /// The inverse of [`Self::to_vector`].
            pub fn from_vector(v: &Vector3<T>) -> Self {
                Self { $a: v.x, $b: v.y, $c: v.z }
            }
            /// True when every component is finite.
            pub fn is_finite(&self) -> bool {
                self.$a.is_finite() && self.$b.is_finite() && self.$c.is_finite()
            }
        }
    };
}
planar_vector!(Twist, vx, vy, omega);
planar_vector!(Acceleration, ax, ay, omega_dot);
