//! `omnidrive._core`: the compiled core of the `omnidrive` Python package.
//!
//! A thin binding of omni-core and omni-sim: it converts Python arguments, delegates to the
//! Rust crates and converts the results back; it has no formula, check or pseudoinverse of
//! its own. Modules: [`errors`] (the one error mapping), [`dispatch`] (every wheel count
//! behind trait objects, through omni-sim's one dispatch macro), [`arrays`] (array-likes in,
//! numpy out, checked in the same pass), [`layout`], [`robot`], [`controller`],
//! [`odometry`], [`sim`] (scenarios and runs), [`tables`] (the documentation tables),
//! [`replay`] (report.html and MCAP), [`pool`] (fork-safe worker threads).
#![forbid(unsafe_code)]

use numpy::PyArrayMethods;
use pyo3::prelude::*;

mod angles;
mod arrays;
mod controller;
mod dispatch;
mod errors;
mod estimation;
mod layout;
mod odometry;
mod planner;
mod pool;
mod replay;
mod robot;
mod sim;
mod tables;

/// Panics on purpose inside the guard, so that the tests can see what Python gets (an
/// `omnidrive.errors.InternalError`, never a `PanicException`).
#[pyfunction]
fn _internal_error_for_tests() -> PyResult<()> {
    Ok(errors::guard(|| -> errors::Result<()> { panic!("a deliberate panic for the tests") })?)
}

/// The compiled core of omnidrive.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // numpy's array API and rust-numpy's borrow checker load on first use, which runs Python
    // code and fails (rust-numpy then panics) with a signal pending: a Ctrl-C during the
    // first run became an InternalError. They load here, at import, instead.
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false).try_readonly();
    m.add_class::<layout::PyLayout>()?;
    m.add_class::<robot::PyRobot>()?;
    m.add_class::<controller::PyController>()?;
    m.add_class::<controller::StepResult>()?;
    m.add_class::<odometry::PyOdometry>()?;
    m.add_class::<estimation::PyPoseEstimator>()?;
    m.add_class::<planner::PyPlanner>()?;
    m.add_class::<planner::PyTrajectory>()?;
    m.add_function(wrap_pyfunction!(planner::_restore_planner, m)?)?;
    m.add_function(wrap_pyfunction!(planner::_restore_trajectory, m)?)?;
    m.add_function(wrap_pyfunction!(planner::_restore_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::_scenario_layout_of, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::_restore_pose_estimator, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::_calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::_calibrate_log, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::_analyse_wiring, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::_analyse_wiring_log, m)?)?;
    m.add_function(wrap_pyfunction!(layout::_restore_layout, m)?)?;
    m.add_function(wrap_pyfunction!(robot::_restore_robot, m)?)?;
    m.add_function(wrap_pyfunction!(controller::_restore_controller, m)?)?;
    m.add_function(wrap_pyfunction!(controller::_restore_step_result, m)?)?;
    m.add_function(wrap_pyfunction!(odometry::_restore_odometry, m)?)?;
    m.add_function(wrap_pyfunction!(odometry::_restore_odometry_state, m)?)?;
    m.add_function(wrap_pyfunction!(odometry::integrate_odometry, m)?)?;
    m.add_function(wrap_pyfunction!(sim::load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(sim::parse_scenario_toml, m)?)?;
    m.add_function(wrap_pyfunction!(sim::normalize_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(sim::default_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(sim::fig10, m)?)?;
    m.add_function(wrap_pyfunction!(tables::log_columns, m)?)?;
    m.add_function(wrap_pyfunction!(tables::summary_keys, m)?)?;
    m.add_function(wrap_pyfunction!(tables::fault_bits, m)?)?;
    m.add_function(wrap_pyfunction!(tables::wheel_counts, m)?)?;
    m.add_function(wrap_pyfunction!(_internal_error_for_tests, m)?)?;
    replay::register(m)?;
    Ok(())
}
