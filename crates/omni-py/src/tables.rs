//! The documentation tables (omni-sim's `tables`: log columns, summary keys, fault bits) for
//! `omnidrive.tables`.

use omni_sim::tables::{FAULT_BITS, LOG_COLUMNS, SUMMARY_KEYS};
use pyo3::prelude::*;

/// The log columns: `(name, unit, meaning)`.
#[pyfunction]
pub fn log_columns() -> Vec<(&'static str, &'static str, &'static str)> {
    LOG_COLUMNS.to_vec()
}

/// The summary keys: `(key, unit, meaning)`.
#[pyfunction]
pub fn summary_keys() -> Vec<(&'static str, &'static str, &'static str)> {
    SUMMARY_KEYS.to_vec()
}

/// omni-core's fault bits: `(name, value, meaning)`.
#[pyfunction]
pub fn fault_bits() -> Vec<(&'static str, u8, &'static str)> {
    FAULT_BITS.iter().map(|(n, f, d)| (*n, f.bits(), *d)).collect()
}

/// The supported wheel counts `(smallest, largest)`.
#[pyfunction]
pub fn wheel_counts() -> (usize, usize) {
    crate::dispatch::wheel_counts()
}
