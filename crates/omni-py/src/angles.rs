//! Angle arguments: radians, or degrees by a `_deg` keyword, and `omnidrive.UnitWarning`
//! for a radian argument that looks like degrees.
//!
//! The rule (docs/PYTHON.md lists it per argument): a value is suspect when it is a whole
//! number from 3 to 360 in size that is not a plausible radian value of its argument:
//! - [`Kind::Bounded`] arguments (`phi`, `theta`, roller angles, a heading's standard
//!   deviation) are plausible below pi/2 (pi for a standard deviation), so every whole number
//!   from 3 to 360 is suspect;
//! - [`Kind::Periodic`] arguments (axis and drive angles, `offset`, directions, headings) take
//!   any angle, so only whole numbers beyond a full turn (7 to 360) are suspect; a layout's
//!   angles beyond a full turn are refused outright (`LayoutError`).
//!
//! An array is suspect when every element is a whole number and one is suspect (an array of
//! radians that happens to hold 3.0 is not).

use std::f64::consts::TAU;

use pyo3::prelude::*;

use crate::arrays::{batch, scalars, short};
use crate::errors::{Error, Result};

/// What radian values an angle argument plausibly takes.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// Small angles (below pi/2, or pi): every whole number from 3 to 360 is suspect.
    Bounded,
    /// Any angle: whole numbers beyond a full turn, up to 360, are suspect.
    Periodic,
}

/// Whether radians beyond a full turn are refused (a layout's angles: almost surely degrees).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Turn {
    /// Refused beyond [-2 pi, 2 pi] with a `LayoutError` naming `math.radians`.
    Within,
    /// Any angle.
    Any,
}

fn within_turn(x: f64, name: &str) -> Result<()> {
    if x.is_finite() && x.abs() > TAU {
        return Err(Error::Layout(format!(
            "{name} = {}: outside [-2 pi, 2 pi]; layout angles are in radians. Was it meant in degrees? \
             math.radians({}) = {}, or give {name}_deg",
            short(x),
            short(x),
            short(x.to_radians())
        )));
    }
    Ok(())
}

/// A bad value of an argument as the caller's error class.
fn as_error(e: Error, error: fn(String) -> Error) -> Error {
    match e {
        Error::Shape(m) => error(m),
        e => e,
    }
}

/// An optional argument, None as not given.
fn given<'a, 'py>(o: Option<&'a Bound<'py, PyAny>>) -> Option<&'a Bound<'py, PyAny>> {
    o.filter(|o| !o.is_none())
}

fn suspect(x: f64, kind: Kind) -> bool {
    let a = x.abs();
    x.fract() == 0.0
        && (3.0..=360.0).contains(&a)
        && match kind {
            Kind::Bounded => true,
            Kind::Periodic => a > TAU,
        }
}

/// Warns (`omnidrive.UnitWarning`) when radian `values` of `name` look like degrees. With
/// warnings turned into errors, the warning is the error.
pub fn warn_if_degrees(py: Python<'_>, values: &[f64], name: &str, kind: Kind) -> Result<()> {
    let whole = values.iter().all(|x| x.fract() == 0.0);
    let Some(x) = values.iter().copied().find(|x| suspect(*x, kind)).filter(|_| whole) else { return Ok(()) };
    let class = py.import("omnidrive.errors")?.getattr("UnitWarning")?;
    let message = format!(
        "{name} = {}: a whole number of degrees? {name} is in radians ({} rad = {} deg); give \
         {name}_deg= for degrees, or numpy.radians",
        short(x),
        short(x),
        short(x.to_degrees())
    );
    let message = std::ffi::CString::new(message).map_err(|e| Error::Internal(e.to_string()))?;
    PyErr::warn(py, &class, &message, 1)?;
    Ok(())
}

/// An angle argument given in radians (`rad`: refused beyond a full turn when `turn` says so,
/// else checked by [`warn_if_degrees`]) or in degrees (`deg`, the keyword `{name}_deg`), a
/// number or a 1-D array: the radians and whether it was one number; None when neither is
/// given. Both given is `error`.
pub fn angle_values(
    py: Python<'_>,
    rad: Option<&Bound<'_, PyAny>>,
    deg: Option<&Bound<'_, PyAny>>,
    name: &str,
    kind: Kind,
    turn: Turn,
    error: fn(String) -> Error,
) -> Result<Option<(Vec<f64>, bool)>> {
    let (v, single) = match (given(rad), given(deg)) {
        (Some(_), Some(_)) => return Err(error(format!("give {name} (rad) or {name}_deg (degrees), not both"))),
        (Some(r), None) => {
            let (v, single) = scalars(r, name).map_err(|e| as_error(e, error))?;
            if turn == Turn::Within {
                v.iter().try_for_each(|x| within_turn(*x, name))?;
            }
            warn_if_degrees(py, &v, name, kind)?;
            (v, single)
        }
        (None, Some(d)) => {
            let (v, single) = scalars(d, &format!("{name}_deg")).map_err(|e| as_error(e, error))?;
            let v: Vec<f64> = v.into_iter().map(f64::to_radians).collect();
            if turn == Turn::Within {
                v.iter().try_for_each(|x| within_turn(*x, &format!("{name}_deg")))?;
            }
            (v, single)
        }
        (None, None) => return Ok(None),
    };
    Ok(Some((v, single)))
}

/// One angle (see [`angle_values`]); None when neither is given.
pub fn angle(
    py: Python<'_>,
    rad: Option<&Bound<'_, PyAny>>,
    deg: Option<&Bound<'_, PyAny>>,
    name: &str,
    kind: Kind,
    turn: Turn,
    error: fn(String) -> Error,
) -> Result<Option<f64>> {
    match angle_values(py, rad, deg, name, kind, turn, error)? {
        Some((v, true)) => Ok(v.first().copied()),
        Some(_) => Err(error(format!("{name}: expected a real number, got an array"))),
        None => Ok(None),
    }
}

/// A pose `(x, y, heading)` in m, m, rad, or `(x, y)` with `heading_deg` (a pose of None with
/// `heading_deg` is at the origin); None when neither is given. Finite, or a `ShapeError`.
pub fn pose(
    py: Python<'_>,
    obj: Option<&Bound<'_, PyAny>>,
    heading_deg: Option<&Bound<'_, PyAny>>,
) -> Result<Option<[f64; 3]>> {
    let (x, y, heading) = match (given(obj), given(heading_deg)) {
        (None, None) => return Ok(None),
        (Some(p), None) => {
            let b = batch(p, 3, "pose")?;
            if !b.single {
                return Err(Error::Shape("pose: expected one pose (x, y, heading)".into()));
            }
            let d = b.data();
            warn_if_degrees(py, &d[2..3], "heading", Kind::Periodic)?;
            (d[0], d[1], d[2])
        }
        (p, Some(h)) => {
            let (x, y) = match p {
                None => (0.0, 0.0),
                Some(p) => {
                    let b = batch(p, 2, "pose")
                        .map_err(|_| Error::Shape("pose: with heading_deg, give (x, y) (m)".into()))?;
                    if !b.single {
                        return Err(Error::Shape("pose: with heading_deg, give one position (x, y)".into()));
                    }
                    let d = b.data();
                    (d[0], d[1])
                }
            };
            let h = angle(py, None, Some(h), "heading", Kind::Periodic, Turn::Any, Error::Shape)?.unwrap_or(0.0);
            (x, y, h)
        }
    };
    if !(x.is_finite() && y.is_finite() && heading.is_finite()) {
        return Err(Error::Shape("pose: contains NaN or infinity".into()));
    }
    Ok(Some([x, y, heading]))
}
