//! The binding's one error type and its one mapping to Python's exceptions.
//!
//! The exception classes are defined once, in `python/omnidrive/errors.py`, and imported
//! here with pyo3's `import_exception!`. Every entry point returns [`Error`]; the single
//! `From<Error> for PyErr` below decides the class. [`guard`] turns a panic anywhere inside
//! (ours, a dependency's, a rayon worker's) into an `InternalError`, so that no
//! `PanicException` can reach Python.

use std::panic::{AssertUnwindSafe, catch_unwind};

use omni_sim::SimError;
use pyo3::PyErr;
use pyo3::import_exception;

import_exception!(omnidrive.errors, OmniError);
import_exception!(omnidrive.errors, ShapeError);
import_exception!(omnidrive.errors, LayoutError);
import_exception!(omnidrive.errors, ScenarioError);
import_exception!(omnidrive.errors, ControllerError);
import_exception!(omnidrive.errors, NumericOverflowError);
import_exception!(omnidrive.errors, ScenarioNotFoundError);
import_exception!(omnidrive.errors, OutputError);
import_exception!(omnidrive.errors, InternalError);
import_exception!(omnidrive.errors, PlanningError);

/// Why a call failed.
#[derive(Debug)]
pub enum Error {
    /// A wrong shape, dtype, type or a non-finite value of an array argument.
    Shape(String),
    /// A bad layout or robot parameter.
    Layout(String),
    /// omni-core rejected a layout or robot parameter.
    Core(omni_core::Error),
    /// A bad scenario, or one that could not run.
    Scenario(String),
    /// omni-sim's error, with a label naming the scenario or variant when there are many.
    Sim { label: Option<String>, source: SimError },
    /// A bad controller argument.
    Controller(String),
    /// A plan that cannot be made (the envelope leaves no way, a bad margin or goal).
    Plan(String),
    /// A finite input whose result overflows.
    Overflow(String),
    /// A file that could not be written.
    Output { path: String, source: std::io::Error },
    /// Something inside omnidrive failed (a bug).
    Internal(String),
    /// An exception raised by Python code the binding called.
    Python(PyErr),
}

/// What `__reduce__` returns: the function that rebuilds the object, and its arguments.
pub type Reduce<'py, A> = pyo3::PyResult<(pyo3::Bound<'py, pyo3::PyAny>, A)>;

/// The binding's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl From<omni_core::Error> for Error {
    fn from(e: omni_core::Error) -> Self {
        Error::Core(e)
    }
}

impl From<SimError> for Error {
    fn from(source: SimError) -> Self {
        Error::Sim { label: None, source }
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Error::Python(e)
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Shape(m) => ShapeError::new_err(m),
            Error::Layout(m) => LayoutError::new_err(m),
            Error::Core(e) => LayoutError::new_err(e.to_string()),
            Error::Scenario(m) => ScenarioError::new_err(m),
            Error::Sim { label, source } => {
                let prefix = label.map(|l| format!("{l}: ")).unwrap_or_default();
                match &source {
                    SimError::Io { path, source: io } if io.kind() == std::io::ErrorKind::NotFound => {
                        ScenarioNotFoundError::new_err((
                            2, // ENOENT
                            format!("{prefix}scenario file not found"),
                            path.display().to_string(),
                        ))
                    }
                    _ => ScenarioError::new_err(format!("{prefix}{source}")),
                }
            }
            Error::Controller(m) => ControllerError::new_err(m),
            Error::Plan(m) => PlanningError::new_err(m),
            Error::Overflow(m) => NumericOverflowError::new_err(m),
            Error::Output { path, source } => {
                OutputError::new_err((source.raw_os_error().unwrap_or(0), source.to_string(), path))
            }
            Error::Internal(m) => InternalError::new_err(m),
            Error::Python(e) => e,
        }
    }
}

impl Error {
    /// The same error with a label (`"variant 3 {...}"`) in front of its message.
    pub fn labelled(self, label: &str) -> Self {
        match self {
            Error::Sim { label: None, source } => Error::Sim { label: Some(label.to_string()), source },
            Error::Scenario(m) => Error::Scenario(format!("{label}: {m}")),
            Error::Core(e) => Error::Scenario(format!("{label}: {e}")),
            other => other,
        }
    }
}

/// The message of a panic payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string())
}

/// Runs `f`, turning a panic into [`Error::Internal`]. Every entry point runs inside it.
pub fn guard<T>(f: impl FnOnce() -> Result<T>) -> Result<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        Err(Error::Internal(format!(
            "internal error in omnidrive (please report it): {}",
            panic_message(payload.as_ref())
        )))
    })
}
