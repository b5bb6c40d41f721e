//! The one error type of omni-sim.

use std::fmt;
use std::path::PathBuf;

/// Why a scenario could not be read, built or run.
#[derive(Debug)]
#[non_exhaustive]
pub enum SimError {
    /// The scenario text is not valid TOML for a scenario (the message names line and column).
    Parse {
        /// The file, when it came from one.
        path: Option<PathBuf>,
        /// What the parser said.
        message: String,
    },
    /// A file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A scenario value is out of range or inconsistent. `field` is its dotted name
    /// (`"sim.step"`, `"fault[1].wheel"`).
    Invalid {
        /// The field.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// omni-core rejected what the scenario built from `field` (a layout, a robot, the
    /// controller's configuration).
    Core {
        /// The scenario section.
        field: String,
        /// omni-core's error.
        source: omni_core::Error,
    },
    /// The run was stopped by its progress callback ([`crate::run::run_until`]) before the end.
    Cancelled {
        /// Simulated time reached, s.
        at: f64,
    },
}

impl SimError {
    /// An [`SimError::Invalid`] for `field`.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        SimError::Invalid { field: field.into(), message: message.into() }
    }

    /// A closure turning an omni-core error into [`SimError::Core`] for `field`.
    pub fn core(field: &str) -> impl Fn(omni_core::Error) -> SimError + '_ {
        move |source| SimError::Core { field: field.to_string(), source }
    }
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Parse { path: Some(p), message } => write!(f, "{}: {message}", p.display()),
            SimError::Parse { path: None, message } => f.write_str(message),
            SimError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            SimError::Invalid { field, message } => write!(f, "{field}: {message}"),
            SimError::Core { field, source } => write!(f, "{field}: {source}"),
            SimError::Cancelled { at } => write!(f, "run stopped at t = {at} s by its caller"),
        }
    }
}

impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SimError::Io { source, .. } => Some(source),
            SimError::Core { source, .. } => Some(source),
            _ => None,
        }
    }
}
