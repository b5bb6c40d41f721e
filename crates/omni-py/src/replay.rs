//! `omnidrive._core.write_report` and `write_mcap`: omni-sim's replay page and MCAP export
//! of a run held in Python (`SimResult`), whose log arrives as named numpy columns.

use numpy::PyReadonlyArray1;
use omni_sim::Scenario;
use omni_sim::report::{Geometry, NamedColumns, RunData};
use pyo3::prelude::*;

use crate::errors::{Error, Result, guard};
use crate::sim::parse_json;

/// The log's columns, the scenario and the robot's geometry, checked.
fn inputs(
    names: Vec<String>,
    columns: Vec<PyReadonlyArray1<'_, f64>>,
    scenario: &str,
) -> Result<(NamedColumns, Scenario, Geometry)> {
    if names.len() != columns.len() {
        return Err(Error::Shape(format!("{} column names for {} columns", names.len(), columns.len())));
    }
    let mut cols = NamedColumns::new();
    for (name, c) in names.iter().zip(columns) {
        cols.push(name, c.as_array().to_vec()).map_err(|e| Error::Shape(format!("log: {e}")))?;
    }
    let s: Scenario = parse_json(scenario, Some("scenario"))?;
    let g = Geometry::from_scenario(&s).map_err(Error::Scenario)?;
    Ok((cols, s, g))
}

fn write_error(path: &str) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Output { path: path.to_string(), source }
}

/// The replay page of a run (the interpreter released while it is written).
fn page(
    py: Python<'_>,
    names: Vec<String>,
    columns: Vec<PyReadonlyArray1<'_, f64>>,
    summary: &str,
    scenario: &str,
) -> Result<String> {
    let (cols, s, g) = inputs(names, columns, scenario)?;
    py.detach(|| omni_sim::report::html(&RunData { columns: &cols, summary, scenario: &s, geometry: &g }))
        .map_err(Error::Shape)
}

/// The replay page of a run as text: the log as column names and float64 columns, the
/// summary and the scenario as JSON.
#[pyfunction]
fn report_html(
    py: Python<'_>,
    names: Vec<String>,
    columns: Vec<PyReadonlyArray1<'_, f64>>,
    summary: &str,
    scenario: &str,
) -> PyResult<String> {
    Ok(guard(|| page(py, names, columns, summary, scenario))?)
}

/// Writes the replay page of a run (arguments as `report_html`).
#[pyfunction]
fn write_report(
    py: Python<'_>,
    path: &str,
    names: Vec<String>,
    columns: Vec<PyReadonlyArray1<'_, f64>>,
    summary: &str,
    scenario: &str,
) -> PyResult<()> {
    Ok(guard(|| std::fs::write(path, page(py, names, columns, summary, scenario)?).map_err(write_error(path)))?)
}

/// Writes a run as an MCAP file (arguments as `write_report`).
#[pyfunction]
fn write_mcap(
    py: Python<'_>,
    path: &str,
    names: Vec<String>,
    columns: Vec<PyReadonlyArray1<'_, f64>>,
    summary: &str,
    scenario: &str,
) -> PyResult<()> {
    Ok(guard(|| {
        let (cols, s, g) = inputs(names, columns, scenario)?;
        let file = std::fs::File::create(path).map_err(write_error(path))?;
        let out = py
            .detach(|| {
                let run = RunData { columns: &cols, summary, scenario: &s, geometry: &g };
                omni_sim::mcap_export::write_mcap_to(std::io::BufWriter::new(file), &run)
            })
            .map_err(Error::Shape)?;
        out.into_inner().map(drop).map_err(|e| write_error(path)(e.into_error()))
    })?)
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(report_html, m)?)?;
    m.add_function(wrap_pyfunction!(write_report, m)?)?;
    m.add_function(wrap_pyfunction!(write_mcap, m)?)?;
    Ok(())
}
