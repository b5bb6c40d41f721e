//! The one error type of omni-core.

use core::fmt;

/// Why a layout, a robot model or a parameter was rejected.
///
/// Every constructor of omni-core validates its input and returns this error instead of
/// panicking or producing NaN later. It implements [`core::error::Error`], so it works with
/// `?` in `std` programs and with error reporting in firmware alike.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// A number given to a constructor is NaN or infinite. `what` names the argument.
    NonFinite {
        /// The argument that was not finite.
        what: &'static str,
    },
    /// A parameter that must be strictly positive (a mass, a radius, an inertia,
    /// `alpha`, a limit) is zero or negative. `what` names it.
    NonPositive {
        /// The argument that was not strictly positive.
        what: &'static str,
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
        match self {
            Error::NonFinite { what } => write!(f, "{what} must be finite (got NaN or infinity)"),
            Error::NonPositive { what } => write!(f, "{what} must be strictly positive"),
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
    if x.is_finite() { Ok(x) } else { Err(Error::NonFinite { what }) }
}

/// Returns `Ok(x)` when `x` is finite and strictly positive.
pub(crate) fn positive<T: crate::real::Real>(x: T, what: &'static str) -> Result<T, Error> {
    if finite(x, what)? > T::zero() { Ok(x) } else { Err(Error::NonPositive { what }) }
}
