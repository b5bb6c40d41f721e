//! A dt-aware PID controller on a K-dimensional signal.
//!
//! Velocity loops output accelerations: `kp` is in 1/s (the inverse closed-loop time
//! constant), `ki` in 1/s^2, `kd` dimensionless. The derivative acts on the measurement
//! (no kick when the setpoint jumps) through a first-order filter. The output is limited
//! in Euclidean norm, so a vector output keeps its direction when it saturates, and the
//! integrator stops while saturation would make it grow (conditional integration, the
//! anti-windup that never lets the integral run away). A tick whose whole increment would
//! break that integrates the part that does not (the tick that reaches the limit meets
//! it), so the output is a continuous function of the inputs and the state.

use nalgebra::SVector;

use crate::error::{Error, in_range, positive, zero_or_in_range};

/// The smallest non-zero gain or filter constant accepted (in its own unit): below it the
/// gain's products vanish in `f32` (a `ki` of 1e-50 times `dt` and an error underflows),
/// so it is a typo, not a gain. Zero stays allowed: the term is off.
pub const MIN_GAIN: f64 = 1e-9;
/// The largest gain or filter constant accepted: beyond it one tick's output overflows `f32`
/// for ordinary errors.
pub const MAX_GAIN: f64 = 1e9;
use crate::real::{self, Real};

/// Gains and limits of a [`Pid`]; validated by [`PidConfig::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::PidConfigUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct PidConfig<T> {
    /// Proportional gain.
    pub kp: T,
    /// Integral gain (per second).
    pub ki: T,
    /// Derivative gain (seconds).
    pub kd: T,
    /// Time constant of the derivative's low-pass filter, s (0: unfiltered).
    pub derivative_filter: T,
    /// Largest output norm; `T::max_value()` for none.
    pub output_limit: T,
}

/// The field names of one PID section, for error messages (`"translation.kp"`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PidFields {
    pub(crate) kp: &'static str,
    pub(crate) ki: &'static str,
    pub(crate) kd: &'static str,
    pub(crate) derivative_filter: &'static str,
    pub(crate) output_limit: &'static str,
}

/// The [`PidFields`] of a section named `$s`.
macro_rules! pid_fields {
    ($s:literal) => {
        $crate::pid::PidFields {
            kp: concat!($s, "kp"),
            ki: concat!($s, "ki"),
            kd: concat!($s, "kd"),
            derivative_filter: concat!($s, "derivative_filter"),
            output_limit: concat!($s, "output_limit"),
        }
    };
}
pub(crate) use pid_fields;

impl<T: Real> PidConfig<T> {
    /// Validated gains: finite, non-negative, `output_limit > 0`.
    ///
    /// # Errors
    ///
    /// As [`Self::validate`].
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::PidConfig;
    ///
    /// let pid = PidConfig::new(25.0_f32, 150.0, 0.0, 0.0, 8.0)?;
    /// assert_eq!(pid.output_limit, 8.0);
    /// assert!(PidConfig::new(-25.0_f32, 150.0, 0.0, 0.0, 8.0).is_err()); // positive feedback
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn new(kp: T, ki: T, kd: T, derivative_filter: T, output_limit: T) -> Result<Self, Error> {
        let c = Self { kp, ki, kd, derivative_filter, output_limit };
        c.validate()?;
        Ok(c)
    }

    /// Checks the gains: finite and non-negative, each zero or within [`MIN_GAIN`] to
    /// [`MAX_GAIN`], `output_limit` finite and positive (a negative gain is positive feedback,
    /// a NaN turns the loop off, a gain of 1e-50 underflows: all are errors).
    ///
    /// # Errors
    ///
    /// [`Error::OutOfRange`] for a gain or filter constant that is negative or not finite,
    /// [`Error::ZeroOrOutOfRange`] for one that is neither zero nor of a usable magnitude,
    /// [`Error::NonPositive`] or [`Error::NonFinite`] for an `output_limit` that is not a strictly
    /// positive number.
    pub fn validate(&self) -> Result<(), Error> {
        self.check(&pid_fields!(""))
    }

    pub(crate) fn check(&self, f: &PidFields) -> Result<(), Error> {
        for (x, what) in
            [(self.kp, f.kp), (self.ki, f.ki), (self.kd, f.kd), (self.derivative_filter, f.derivative_filter)]
        {
            in_range(x, what, 0.0, f64::INFINITY)?;
            zero_or_in_range(x, what, MIN_GAIN, MAX_GAIN)?;
        }
        positive(self.output_limit, f.output_limit)?;
        Ok(())
    }

    /// A proportional-integral loop with time constant `tau` s: `kp = 1/tau`,
    /// `ki = 1/(4 tau^2)` (critically damped with a first-order plant), no derivative.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] or [`Error::NonFinite`] for a `tau` or `output_limit` that is not a
    /// strictly positive number.
    pub fn pi_with_time_constant(tau: T, output_limit: T) -> Result<Self, Error> {
        let tau = positive(tau, "time constant")?;
        let four: T = nalgebra::convert(4.0);
        Self::new(tau.recip(), (four * tau * tau).recip(), T::zero(), T::zero(), output_limit)
    }
}

/// The state of a K-dimensional PID loop. Allocation-free; `update` is a few dozen flops.
#[derive(Clone, Debug, PartialEq)]
pub struct Pid<T: Real, const K: usize> {
    config: PidConfig<T>,
    integral: SVector<T, K>,
    derivative: SVector<T, K>,
    last_measurement: Option<SVector<T, K>>,
}

impl<T: Real, const K: usize> Pid<T, K> {
    /// A loop at rest.
    pub fn new(config: PidConfig<T>) -> Self {
        Self { config, integral: SVector::zeros(), derivative: SVector::zeros(), last_measurement: None }
    }

    /// The gains.
    pub fn config(&self) -> &PidConfig<T> {
        &self.config
    }

    /// Forgets the integral and the derivative's history (e.g. after a fault or a mode change).
    pub fn reset(&mut self) {
        self.integral = SVector::zeros();
        self.derivative = SVector::zeros();
        self.last_measurement = None;
    }

    /// One update after `dt > 0` seconds; returns the output, of norm at most
    /// `output_limit`, in the direction of the unsaturated output. Any finite input gives a
    /// finite output (an error too large to square saturates at the limit in its direction);
    /// a non-finite input gives zero and leaves the state as it was.
    pub fn update(&mut self, setpoint: &SVector<T, K>, measurement: &SVector<T, K>, dt: T) -> SVector<T, K> {
        let c = self.config;
        let all_finite = |v: &SVector<T, K>| real::all_finite(v.iter());
        if !(all_finite(setpoint) && all_finite(measurement) && dt.is_finite() && dt > T::zero()) {
            return SVector::zeros();
        }
        let error = setpoint - measurement;
        // Without a derivative gain the filter's state is never read (a PI loop, the
        // default): skip it.
        if let Some(last) = self.last_measurement.filter(|_| c.kd != T::zero()) {
            let raw = (last - measurement) / dt;
            let blend = dt / (c.derivative_filter + dt);
            self.derivative += (raw - self.derivative) * blend;
            if !all_finite(&self.derivative) {
                self.derivative = SVector::zeros();
            }
        }
        self.last_measurement = Some(*measurement);
        let without_integral = error * c.kp + self.derivative * c.kd;
        let increment = error * (c.ki * dt);
        let candidate = self.integral + increment;
        let unsaturated = without_integral + candidate;
        // Integrate while the output stays within the limit (or, less than one increment
        // beyond it, does not grow) or the integral does not grow; where the whole increment
        // would break both, integrate the part that keeps one of them. The tick that reaches
        // the limit then meets it instead of stopping one increment short, and the output
        // depends continuously on the inputs and the state (an f32 and an f64 loop that
        // round differently at the limit still agree). Squared norms: an overflow to
        // infinity counts as saturated; an increment that overflowed is never integrated
        // (with a limit beyond the square root of the largest number, its square overflows
        // too).
        let limit2 = c.output_limit * c.output_limit;
        let whole = all_finite(&candidate)
            && (unsaturated.norm_squared() <= limit2 || candidate.norm_squared() < self.integral.norm_squared());
        if whole {
            self.integral = candidate;
        } else {
            let before = without_integral + self.integral;
            let s = admissible_fraction(&before, &self.integral, &increment, limit2);
            // Only a finite increment is ever admitted: an overflowed one would turn the
            // integral into NaN (infinity times zero) for good.
            if s > T::zero() {
                self.integral += increment * s;
            }
        }
        // The integral alone never needs more than the whole output range (measured without
        // squares when they overflow: a huge integral, or a limit whose square is infinite).
        let i2 = self.integral.norm_squared();
        if i2 > limit2 || !limit2.is_finite() {
            let n = real::norm_robust(&self.integral);
            if n > c.output_limit {
                self.integral *= c.output_limit / n;
            }
        }
        let out = without_integral + self.integral;
        if !all_finite(&out) {
            // Finite inputs, but too large to combine: the error dominates every other term.
            let half = setpoint / nalgebra::convert::<f64, T>(2.0) - measurement / nalgebra::convert::<f64, T>(2.0);
            return saturate(&half, c.output_limit);
        }
        saturate(&out, c.output_limit)
    }
}

/// The largest fraction `s` in [0, 1] of the integral's increment `d` that anti-windup
/// admits, for an output `p` before the increment, an integral `i` and the squared limit
/// `limit2`: the output `p + s d` stays within the limit (from beyond it: does not grow, and
/// only as far as one increment beyond it, tapering to nothing there, so that a derivative
/// term holding the output beyond the limit cannot wind the integral up), or the integral
/// `i + s d` does not grow. Each condition holds on an interval of `s` from 0 (a line meets
/// a ball in one segment), so the admitted fractions end at the larger of the two ends, and
/// both ends are continuous in `p`, `i` and `d`. 0 for no increment, and when the squares
/// overflow.
fn admissible_fraction<T: Real, const K: usize>(
    p: &SVector<T, K>,
    i: &SVector<T, K>,
    d: &SVector<T, K>,
    limit2: T,
) -> T {
    let a = d.norm_squared();
    if !(a > T::zero() && a.is_finite()) {
        return T::zero();
    }
    let (b, c) = (p.dot(d), p.norm_squared() - limit2);
    let two: T = nalgebra::convert(2.0);
    // Where `p + s d` leaves the ball of the limit: the positive root of
    // `a s^2 + 2 b s + c = 0`, in the form without cancellation; from outside the ball, where
    // `|p + s d|` is back to `|p|`.
    let discriminant = b * b - a * c;
    let output = if c >= T::zero() {
        // |p + s d| <= |p| up to s = -2b/a; the taper: 1 at the limit, 0 one |d| beyond it.
        let (step, beyond) = (real::sqrt(a), real::sqrt(p.norm_squared()) - real::sqrt(limit2));
        real::min(-two * b / a, (step - beyond) / step)
    } else if !discriminant.is_finite() {
        T::zero()
    } else {
        let root = real::sqrt(discriminant);
        if b >= T::zero() { -c / (b + root) } else { (root - b) / a }
    };
    // Where `|i + s d|` is back to `|i|`.
    let integral = -two * i.dot(d) / a;
    let s = real::max(output, integral);
    // Beyond [0, 1] the nearer end; a NaN (from the squares' overflow) gives 0.
    if s >= T::one() {
        T::one()
    } else if s > T::zero() {
        s
    } else {
        T::zero()
    }
}

/// `v` scaled to norm `limit` when it is longer (any finite `v`).
fn saturate<T: Real, const K: usize>(v: &SVector<T, K>, limit: T) -> SVector<T, K> {
    let n = real::norm_robust(v);
    if n > limit { v * (limit / n) } else { *v }
}
