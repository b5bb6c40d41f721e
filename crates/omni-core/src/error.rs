//! The one error type of omni-core.

use core::fmt;

/// Why a layout, a robot model or a parameter was rejected.
///
/// Every constructor of omni-core validates its input and returns this error instead of
/// panicking or producing NaN later. It implements [`core::error::Error`], so it works with
/// `?` in `std` programs and with error reporting in firmware alike.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Error {
    /// A number given to a constructor is NaN or infinite. `what` names the argument.
    NonFinite {
        /// The argument that was not finite.
        what: &'static str,
        /// The wheel, for per-wheel settings (in the order the wheels were given).
        wheel: Option<usize>,
    },
    /// A parameter that must be strictly positive (a mass, a radius, an inertia,
    /// `alpha`, a limit) is zero or negative. `what` names it.
    NonPositive {
        /// The argument that was not strictly positive.
        what: &'static str,
        /// The wheel, for per-wheel settings (in the order the wheels were given).
        wheel: Option<usize>,
    },
    /// A setting lies outside its allowed range `[min, max]` (NaN lies outside every range).
    /// `what` names the field (`"translation.kp"`); `wheel` is the wheel of a per-wheel
    /// setting (a motor, a traction limit), in the order the wheels were given.
    OutOfRange {
        /// The field.
        what: &'static str,
        /// The wheel, for per-wheel settings.
        wheel: Option<usize>,
        /// Smallest allowed value (inclusive).
        min: f64,
        /// Largest allowed value (inclusive; infinity for none).
        max: f64,
    },
    /// A setting that may be zero (off) is neither zero nor within `[min, max]`: a gain of
    /// 1e-50 is a typo whose products vanish in the scalar's precision, not a small gain.
    ZeroOrOutOfRange {
        /// The field.
        what: &'static str,
        /// The wheel, for per-wheel settings.
        wheel: Option<usize>,
        /// Smallest allowed non-zero value (inclusive).
        min: f64,
        /// Largest allowed value (inclusive).
        max: f64,
    },
    /// The roller angle of a wheel is too close to +-90 degrees: its rollers would then
    /// be parallel to the motor axis and the wheel could not drive at all.
    RollerAngle {
        /// Index of the offending wheel, in the order the wheels were given.
        wheel: usize,
    },
    /// The wheels cannot produce every planar motion: the velocity coupling matrix `D`
    /// does not have rank 3, or is so badly conditioned that its pseudoinverse would be
    /// dominated by rounding (see [`crate::layout::min_reciprocal_condition`]).
    /// For radial omni wheels this means fewer than three different axis directions.
    RankDeficient,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Error::NonFinite { wheel: Some(k), .. }
        | Error::NonPositive { wheel: Some(k), .. }
        | Error::OutOfRange { wheel: Some(k), .. }
        | Error::ZeroOrOutOfRange { wheel: Some(k), .. } = self
        {
            write!(f, "wheel {k}: ")?;
        }
        match self {
            Error::NonFinite { what, .. } => write!(f, "{what} must be finite (got NaN or infinity)"),
            Error::NonPositive { what, .. } => write!(f, "{what} must be strictly positive"),
            Error::OutOfRange { what, min, max, .. } => {
                if max.is_infinite() {
                    write!(f, "{what} must be a number of at least {min}")
                } else {
                    write!(f, "{what} must be a number from {min} to {max}")
                }
            }
            Error::ZeroOrOutOfRange { what, min, max, .. } => {
                write!(f, "{what} must be 0 or a number from {min} to {max}")
            }
            Error::RollerAngle { wheel } => write!(
                f,
                "wheel {wheel}: roller angle must lie strictly between -90 and +90 degrees \
                 (at most 80 degrees in magnitude)"
            ),
            Error::RankDeficient => f.write_str(
                "the wheel layout cannot produce every planar motion: the velocity coupling \
                 matrix is rank deficient or too badly conditioned (for radial omni wheels, \
                 use at least three different axis directions)",
            ),
        }
    }
}

impl core::error::Error for Error {}

/// Returns `Ok(x)` when `x` is finite, else [`Error::NonFinite`] naming `what`.
pub(crate) fn finite<T: crate::real::Real>(x: T, what: &'static str) -> Result<T, Error> {
    if x.is_finite() { Ok(x) } else { Err(Error::NonFinite { what, wheel: None }) }
}

/// Returns `Ok(x)` when `min <= x <= max` (so never for NaN), else [`Error::OutOfRange`].
pub(crate) fn in_range<T: crate::real::Real>(x: T, what: &'static str, min: f64, max: f64) -> Result<T, Error> {
    let (lo, hi) = (nalgebra::convert::<f64, T>(min), nalgebra::convert::<f64, T>(max));
    if x.is_finite() && x >= lo && x <= hi { Ok(x) } else { Err(Error::OutOfRange { what, wheel: None, min, max }) }
}

/// Returns `Ok(x)` when `x` is zero or `min <= x <= max` (so never for NaN), else
/// [`Error::ZeroOrOutOfRange`].
pub(crate) fn zero_or_in_range<T: crate::real::Real>(x: T, what: &'static str, min: f64, max: f64) -> Result<T, Error> {
    if x == T::zero() {
        return Ok(x);
    }
    in_range(x, what, min, max).map_err(|_| Error::ZeroOrOutOfRange { what, wheel: None, min, max })
}

/// Returns `Ok(x)` when `x` is finite and strictly positive.
pub(crate) fn positive<T: crate::real::Real>(x: T, what: &'static str) -> Result<T, Error> {
    if finite(x, what)? > T::zero() { Ok(x) } else { Err(Error::NonPositive { what, wheel: None }) }
}

impl Error {
    /// The same error, attributed to wheel `wheel` (for per-wheel settings).
    pub(crate) fn at_wheel(self, wheel: usize) -> Self {
        match self {
            Error::NonFinite { what, .. } => Error::NonFinite { what, wheel: Some(wheel) },
            Error::NonPositive { what, .. } => Error::NonPositive { what, wheel: Some(wheel) },
            Error::OutOfRange { what, min, max, .. } => Error::OutOfRange { what, wheel: Some(wheel), min, max },
            Error::ZeroOrOutOfRange { what, min, max, .. } => {
                Error::ZeroOrOutOfRange { what, wheel: Some(wheel), min, max }
            }
            other => other,
        }
    }
}
