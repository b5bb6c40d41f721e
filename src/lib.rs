//! `omni`: the umbrella crate. Everything lives in [`omni_core`] (re-exported here), so
//! that the workspace-level `tests/` and `benches/` and the examples have one import.
#![forbid(unsafe_code)]
pub use omni_core::*;
