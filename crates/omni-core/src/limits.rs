//! Limits on the commanded motion that keep its direction.
//!
//! Every limit here scales the whole change (or the whole twist) by one factor, never
//! each axis on its own: clipping `vx`, `vy` and `omega` separately turns a diagonal into a
//! bent path, a known complaint against per-axis rate limiters.

use nalgebra::{SVector, Vector3};

use crate::error::{Error, positive};
use crate::layout::Layout;
use crate::motion::{Acceleration, Twist};
use crate::real::{self, Real};

/// What gives way first when a twist needs more wheel speed than the wheels have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Priority {
    /// Scale the whole twist (translation and rotation together): the path's curvature is kept.
    #[default]
    Uniform,
    /// Keep the rotation if it fits on its own and scale the translation.
    Rotation,
    /// Keep the translation if it fits on its own and scale the rotation.
    Translation,
}

/// Motion limits of the commanded (reference) twist.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::MotionLimitsUnchecked<T>",
        bound(serialize = "T: Real + serde::Serialize", deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct MotionLimits<T> {
    /// Largest translational acceleration (norm of `(ax, ay)`), m/s^2.
    pub max_acceleration: T,
    /// Largest angular acceleration, rad/s^2.
    pub max_angular_acceleration: T,
    /// Largest translational jerk, m/s^3; `None` for no jerk limit. The angular jerk limit is
    /// scaled from it by `max_angular_acceleration / max_acceleration`. A non-finite value
    /// cannot be serialised (JSON would write `null`, which reads back as no limit).
    #[cfg_attr(feature = "serde", serde(serialize_with = "crate::serde_impls::serialize_finite_option"))]
    pub max_jerk: Option<T>,
    /// Largest rim speed of any wheel, m/s.
    pub max_wheel_speed: T,
    /// What gives way when the wheel-speed limit binds.
    pub priority: Priority,
}

impl<T: Real> MotionLimits<T> {
    /// Validated limits (all strictly positive).
    ///
    /// # Errors
    ///
    /// As [`Self::validate`].
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::{MotionLimits, Priority};
    ///
    /// // 4 m/s^2, 60 rad/s^2, no jerk limit, 4 m/s at the rim.
    /// let limits = MotionLimits::new(4.0_f32, 60.0, None, 4.0, Priority::Uniform)?;
    /// assert_eq!(limits.max_wheel_speed, 4.0);
    /// assert!(MotionLimits::new(4.0_f32, 60.0, None, -4.0, Priority::Uniform).is_err());
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn new(
        max_acceleration: T,
        max_angular_acceleration: T,
        max_jerk: Option<T>,
        max_wheel_speed: T,
        priority: Priority,
    ) -> Result<Self, Error> {
        let l = Self { max_acceleration, max_angular_acceleration, max_jerk, max_wheel_speed, priority };
        l.validate()?;
        Ok(l)
    }

    /// Checks that every limit is finite and strictly positive (a negative wheel-speed limit
    /// would drive backwards, a NaN would turn the limit off).
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] or [`Error::NonFinite`] naming the first limit that is not a
    /// strictly positive number.
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.max_acceleration, "limits.max_acceleration")?;
        positive(self.max_angular_acceleration, "limits.max_angular_acceleration")?;
        if let Some(j) = self.max_jerk {
            positive(j, "limits.max_jerk")?;
        }
        positive(self.max_wheel_speed, "limits.max_wheel_speed")?;
        Ok(())
    }
}

/// The largest factor `k` in `[0, 1]` that makes `k * (translation, rotation)` respect the
/// bounds on the translation norm and on `|rotation|`.
fn uniform_factor<T: Real>(change: &Vector3<T>, max_translation: T, max_rotation: T) -> T {
    let t = real::norm(&change.xy());
    let r = change.z.abs();
    let mut k = T::one();
    if t > max_translation {
        k = real::min(k, max_translation / t);
    }
    if r > max_rotation {
        k = real::min(k, max_rotation / r);
    }
    k
}

/// Scales `twist` so that no wheel of `layout` exceeds `max_wheel_speed` m/s, by the rule of
/// `priority`. Returns the limited twist and the factor applied to the part that gave way
/// (1 when nothing was limited).
#[must_use]
pub fn desaturate<T: Real, const N: usize>(
    layout: &Layout<T, N>,
    twist: &Twist<T>,
    max_wheel_speed: T,
    priority: Priority,
) -> (Twist<T>, T) {
    let d = layout.velocity_coupling();
    let v = twist.to_vector();
    let translation: SVector<T, N> = d.fixed_columns::<2>(0) * v.xy();
    let rotation: SVector<T, N> = d.column(2) * v.z;
    let fit = |kept: &SVector<T, N>, scaled: &SVector<T, N>| -> T {
        // Largest k in [0, 1] with |kept_i + k scaled_i| <= max for every wheel, where the
        // kept part fits on its own (|kept_i| <= max).
        let mut k = T::one();
        for (b, a) in kept.iter().zip(scaled.iter()) {
            if *a > T::zero() {
                k = real::min(k, (max_wheel_speed - *b) / *a);
            } else if *a < T::zero() {
                k = real::min(k, (max_wheel_speed + *b) / -*a);
            }
        }
        real::max(k, T::zero())
    };
    let scale_all = |v: Vector3<T>| {
        let peak = (translation + rotation).amax();
        if peak > max_wheel_speed { (v * (max_wheel_speed / peak), max_wheel_speed / peak) } else { (v, T::one()) }
    };
    let (out, k) = match priority {
        Priority::Uniform => scale_all(v),
        Priority::Rotation if rotation.amax() <= max_wheel_speed => {
            let k = fit(&rotation, &translation);
            (Vector3::new(v.x * k, v.y * k, v.z), k)
        }
        Priority::Translation if translation.amax() <= max_wheel_speed => {
            let k = fit(&translation, &rotation);
            (Vector3::new(v.x, v.y, v.z * k), k)
        }
        // The kept part alone is too fast: fall back to uniform scaling.
        _ => scale_all(v),
    };
    (Twist::from_vector(&out), k)
}

/// Acceleration- and jerk-limited tracking of a target twist (the reference generator).
///
/// Each tick the reference moves towards the target by one change vector, scaled as a
/// whole so that translation and rotation stay in proportion; with a jerk limit the
/// acceleration itself changes at most `max_jerk dt` per tick and is bounded by
/// `sqrt(2 max_jerk |error|)` so that it can come to rest without overshoot.
#[derive(Clone, Debug, PartialEq)]
pub struct TwistLimiter<T: Real> {
    limits: MotionLimits<T>,
    reference: Vector3<T>,
    acceleration: Vector3<T>,
}

impl<T: Real> TwistLimiter<T> {
    /// A limiter at rest.
    pub fn new(limits: MotionLimits<T>) -> Self {
        Self { limits, reference: Vector3::zeros(), acceleration: Vector3::zeros() }
    }

    /// The limits.
    pub fn limits(&self) -> &MotionLimits<T> {
        &self.limits
    }

    /// Restarts from `twist` with zero acceleration (e.g. from the measured twist after a fault).
    pub fn reset_to(&mut self, twist: &Twist<T>) {
        self.reference = twist.to_vector();
        self.acceleration = Vector3::zeros();
    }

    /// The current reference twist.
    pub fn reference(&self) -> Twist<T> {
        Twist::from_vector(&self.reference)
    }

    /// Moves the reference towards `target` for `dt > 0` s; returns the new reference and its
    /// acceleration (the feedforward for the velocity loops).
    pub fn update(&mut self, target: &Twist<T>, dt: T) -> (Twist<T>, Acceleration<T>) {
        let l = &self.limits;
        let error = target.to_vector() - self.reference;
        let mut wanted = error / dt;
        let (mut a_max, mut alpha_max) = (l.max_acceleration, l.max_angular_acceleration);
        if let Some(jerk) = l.max_jerk {
            let two: T = nalgebra::convert(2.0);
            let jerk_rot = jerk * l.max_angular_acceleration / l.max_acceleration;
            a_max = real::min(a_max, real::sqrt(two * jerk * real::norm(&error.xy())));
            alpha_max = real::min(alpha_max, real::sqrt(two * jerk_rot * error.z.abs()));
            wanted *= uniform_factor(&wanted, a_max, alpha_max);
            let change = wanted - self.acceleration;
            let k = uniform_factor(&change, jerk * dt, jerk_rot * dt);
            wanted = self.acceleration + change * k;
            // Never step past the target (the only step that may break the jerk limit).
            if (wanted * dt).norm_squared() > error.norm_squared() {
                wanted = error / dt;
                wanted *= uniform_factor(&wanted, l.max_acceleration, l.max_angular_acceleration);
            }
        } else {
            wanted *= uniform_factor(&wanted, a_max, alpha_max);
        }
        self.acceleration = wanted;
        self.reference += wanted * dt;
        (Twist::from_vector(&self.reference), Acceleration::from_vector(&self.acceleration))
    }
}
