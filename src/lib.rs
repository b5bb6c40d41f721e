#![doc = include_str!("../README.md")]
//!
//! `omni` is the umbrella crate: everything lives in [`omni_core`] (re-exported here), so
//! that the workspace-level `tests/`, `benches/` and examples have one import, and the
//! README's example above is compiled and run as a doc test.
#![forbid(unsafe_code)]
pub use omni_core::*;
