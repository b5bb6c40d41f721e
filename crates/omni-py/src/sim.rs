//! Scenarios and simulation: omni-sim's scenario files and runs, many in parallel.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use numpy::IntoPyArray;
use omni_sim::{RunResult, Scenario, SimError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::errors::{Error, Result, guard};
use crate::pool::pool;

/// A scenario from JSON; an error names the key path (`robot.mas`), not a JSON column.
pub fn parse_json(json: &str, label: Option<&str>) -> Result<Scenario> {
    let mut de = serde_json::Deserializer::from_str(json);
    serde_path_to_error::deserialize::<_, Scenario>(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        let inner = inner.rfind(" at line ").map_or(inner.as_str(), |i| &inner[..i]).to_string();
        let at = if path == "." { String::new() } else { format!("{path}: ") };
        let prefix = label.map(|l| format!("{l}: ")).unwrap_or_default();
        Error::Scenario(format!("{prefix}{at}{inner}"))
    })
}

fn to_json(s: &Scenario) -> Result<String> {
    serde_json::to_string(s).map_err(|e| Error::Internal(e.to_string()))
}

/// Reads a TOML scenario file and returns it as JSON (every key, defaults filled in).
#[pyfunction]
pub fn load_scenario(path: std::path::PathBuf) -> PyResult<String> {
    Ok(guard(|| to_json(&Scenario::load(&path)?))?)
}

/// Parses TOML text and returns the scenario as JSON.
#[pyfunction]
pub fn parse_scenario_toml(text: &str) -> PyResult<String> {
    Ok(guard(|| to_json(&Scenario::from_toml(text)?))?)
}

/// The scenario of a JSON text with every key (defaults filled in), checked against the schema.
#[pyfunction]
pub fn normalize_scenario(json: &str) -> PyResult<String> {
    Ok(guard(|| to_json(&parse_json(json, None)?))?)
}

/// The built-in demo scenario (or the plain default with `demo=False`) as JSON.
#[pyfunction]
#[pyo3(signature = (demo = true))]
pub fn default_scenario(demo: bool) -> PyResult<String> {
    Ok(guard(|| to_json(&if demo { Scenario::demo() } else { Scenario::default() }))?)
}

/// One run, timed: the summary's `sim_seconds_per_wall_second` is this run's. It stops
/// (`SimError::Cancelled`) at the first progress call after `cancel` is set.
fn run_one(s: &Scenario, cancel: &AtomicBool) -> std::result::Result<RunResult, SimError> {
    let start = Instant::now();
    let mut r = omni_sim::run::run_until(s, &mut |_| {
        if cancel.load(Ordering::Relaxed) { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    })?;
    let wall = start.elapsed().as_secs_f64();
    if wall > 0.0 {
        r.summary.sim_seconds_per_wall_second = Some(r.summary.duration_s / wall);
    }
    Ok(r)
}

/// How often the calling thread looks for a signal (Ctrl-C) while the runs go on.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// `work` on another thread with the interpreter released, while this thread runs Python's
/// signal handlers every [`SIGNAL_POLL`] (only the main thread can). When a handler raises
/// (Ctrl-C: `KeyboardInterrupt`), `cancel` is set, which `work` must check often (the runs
/// check it every 100 ticks), and that exception is returned once `work` has stopped.
fn interruptible<T: Send>(py: Python<'_>, cancel: &AtomicBool, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    let mut raised: Option<PyErr> = None;
    let out = py.detach(|| {
        std::thread::scope(|scope| {
            let (done, finished) = std::sync::mpsc::channel::<()>();
            let worker = scope.spawn(move || {
                let out = work();
                let _ = done.send(());
                out
            });
            while let Err(RecvTimeoutError::Timeout) = finished.recv_timeout(SIGNAL_POLL) {
                if raised.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    raised = Some(e);
                    cancel.store(true, Ordering::Relaxed);
                }
            }
            worker.join()
        })
    });
    match (raised, out) {
        (Some(e), _) => Err(e),
        (None, Ok(out)) => Ok(out),
        (None, Err(panic)) => std::panic::resume_unwind(panic),
    }
}

/// A run's log columns as numpy arrays and its summary as JSON.
type PyRun<'py> = (Bound<'py, PyDict>, String);

fn to_py<'py>(py: Python<'py>, r: RunResult) -> Result<PyRun<'py>> {
    let d = PyDict::new(py);
    for (name, column) in r.log.columns() {
        d.set_item(name, column.to_vec().into_pyarray(py))?;
    }
    Ok((d, serde_json::to_string(&r.summary).map_err(|e| Error::Internal(e.to_string()))?))
}

/// Runs scenarios (JSON) in parallel on the worker threads with the interpreter released,
/// stopping within about 20 ms when a signal handler raises (Ctrl-C: `KeyboardInterrupt`);
/// returns, per scenario, (log columns as numpy arrays, summary JSON). An error names the
/// scenario's label (`labels[k]`, e.g. "variant 3 {'floor.mu': -1}") and the key.
#[pyfunction]
#[pyo3(signature = (scenarios, labels = None))]
pub fn simulate_many<'py>(
    py: Python<'py>,
    scenarios: Vec<String>,
    labels: Option<Vec<String>>,
) -> PyResult<Vec<PyRun<'py>>> {
    Ok(guard(|| {
        let label = |k: usize| labels.as_ref().and_then(|l| l.get(k)).cloned();
        let parsed: Vec<Scenario> =
            scenarios.iter().enumerate().map(|(k, j)| parse_json(j, label(k).as_deref())).collect::<Result<_>>()?;
        let workers = pool()?;
        let cancel = AtomicBool::new(false);
        let results: Vec<std::result::Result<RunResult, SimError>> = interruptible(py, &cancel, || {
            workers.install(|| parsed.par_iter().map(|s| run_one(s, &cancel)).collect())
        })?;
        results
            .into_iter()
            .enumerate()
            .map(|(k, r)| {
                let r = r.map_err(|e| match label(k) {
                    Some(l) => Error::from(e).labelled(&l),
                    None => Error::from(e),
                })?;
                to_py(py, r)
            })
            .collect()
    })?)
}

/// A sampled curve: (t, value) as two numpy arrays.
type Curve<'py> = (Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<f64>>);

/// Fig. 10 on the default robot: (t, motor speed) with V0 + E re-computed every `interval` s.
#[pyfunction]
#[pyo3(signature = (v0, interval, duration))]
pub fn fig10(py: Python<'_>, v0: f64, interval: Option<f64>, duration: f64) -> PyResult<Curve<'_>> {
    Ok(guard(|| {
        let c = omni_sim::experiments::fig10(v0, interval, duration)?;
        let (t, w): (Vec<f64>, Vec<f64>) = c.into_iter().unzip();
        Ok((t.into_pyarray(py), w.into_pyarray(py)))
    })?)
}
