//! `omnidrive.PoseEstimator` (omni-core's slip-aware pose estimator), `calibrate` (omni-sim's
//! offline wheel calibration of a run's log) and the layout a scenario's robot runs with.
//!
//! The estimator sits behind a mutex, so any thread may use it. Its history is
//! [`HISTORY`] ticks long, the same as the simulated firmware's (omni-sim's
//! `ESTIMATOR_HISTORY`), so every run omni-sim accepts can be replayed: a pose fix stamped up
//! to that many ticks in the past corrects the present (0.51 s at 1 kHz); older fixes are
//! not applied.
//!
//! A NaN wheel speed marks a wheel not measured (a failed encoder read; every speed NaN: a
//! dropped sample) and a NaN gyro rate a missing one: omni-core's estimator leaves them out
//! and still uses the other wheels, the rest and the time.

use std::sync::{Mutex, MutexGuard};

use nalgebra::SVector;
use numpy::{IntoPyArray, PyArray1, PyArray3, PyArrayMethods};
use omni_core::Layout;
use omni_core::estimation::{Estimate, EstimatorConfig, EstimatorSnapshot, PoseEstimator, PoseFix};
use omni_core::odometry::Pose;
use omni_sim::log::Log;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::angles::{self, Kind, Turn};
use crate::arrays::{batch, real, scalars, scalars_or_missing};
use crate::dispatch::{array, for_wheels};
use crate::errors::{Error, Result, guard};
use crate::layout::{PyLayout, Recipe};
use crate::sim::parse_json;

/// Ticks of history for late pose fixes (`H` of omni-core's `PoseEstimator`): omni-sim's.
pub const HISTORY: usize = omni_sim::run::ESTIMATOR_HISTORY;

/// What the estimator class needs of `PoseEstimator<f64, N, HISTORY>` and its layout.
trait DynEstimator: Send {
    fn n(&self) -> usize;
    /// One tick; the inputs are checked by the caller (finite or NaN, `dt > 0`). Returns
    /// whether every measurement was used (false for a dropped sample).
    fn update(&mut self, wheel_speeds: &[f64], gyro: Option<f64>, dt: f64) -> Result<bool>;
    fn fuse(&mut self, fix: &PoseFix<f64>) -> bool;
    fn estimate(&self) -> Estimate<f64>;
    fn clone_box(&self) -> Box<dyn DynEstimator>;
    /// Whether `other` is in exactly the same state.
    fn same(&self, other: &dyn DynEstimator) -> bool;
    fn as_any(&self) -> &dyn std::any::Any;
    /// omni-core's snapshot of the estimator, in postcard (bit-exact floats, NaN included).
    fn snapshot(&self) -> Result<Vec<u8>>;
    /// Takes up a [`Self::snapshot`]'s bytes (validated by omni-core).
    fn restore(&mut self, bytes: &[u8]) -> Result<()>;
}

#[derive(Clone)]
struct Est<const N: usize> {
    inner: Box<PoseEstimator<f64, N, HISTORY>>,
    layout: Layout<f64, N>,
}

impl<const N: usize> DynEstimator for Est<N> {
    fn n(&self) -> usize {
        N
    }
    fn update(&mut self, wheel_speeds: &[f64], gyro: Option<f64>, dt: f64) -> Result<bool> {
        let m = SVector::<f64, N>::from(array::<f64, N>(wheel_speeds, "wheel_speeds")?);
        // The slip residual P m of the sample, by the layout's projector (the firmware gives
        // its slip monitor's filtered one).
        let residual = self.layout.slip_residual(&m);
        Ok(self.inner.update(&m, &residual, gyro, dt))
    }
    fn fuse(&mut self, fix: &PoseFix<f64>) -> bool {
        self.inner.fuse_pose(fix)
    }
    fn estimate(&self) -> Estimate<f64> {
        self.inner.estimate()
    }
    fn clone_box(&self) -> Box<dyn DynEstimator> {
        Box::new(self.clone())
    }
    fn same(&self, other: &dyn DynEstimator) -> bool {
        other.as_any().downcast_ref::<Self>().is_some_and(|o| o.inner == self.inner)
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
    fn snapshot(&self) -> Result<Vec<u8>> {
        postcard::to_stdvec(&self.inner.snapshot())
            .map_err(|e| Error::Internal(format!("the estimator's snapshot does not serialise: {e}")))
    }
    fn restore(&mut self, bytes: &[u8]) -> Result<()> {
        let corrupt = |e: &dyn std::fmt::Display| {
            Error::Controller(format!("cannot restore the estimator: its pickled state is corrupt ({e})"))
        };
        let snapshot: EstimatorSnapshot<f64, N, HISTORY> = postcard::from_bytes(bytes).map_err(|e| corrupt(&e))?;
        self.inner.restore(&snapshot).map_err(|e| corrupt(&e))
    }
}

/// The estimator, behind the mutex. A pickle holds its layout, configuration and omni-core's
/// snapshot of what it has learnt (state, covariance, the history for late fixes): a fixed
/// size, whatever it has seen (it used to record and replay every input, 8 (n + 4) bytes per
/// update, kept in memory for as long as the estimator lived).
struct Record {
    est: Box<dyn DynEstimator>,
}

impl Record {
    /// One tick, the inputs checked by the caller (finite or NaN, `dt > 0`). A finite input
    /// whose estimate overflows is an error; the estimator has then recovered (omni-core
    /// resets what is not finite), so the caller restores its backup.
    fn update(&mut self, m: &[f64], gyro: Option<f64>, dt: f64, row: Option<usize>) -> Result<()> {
        let complete = self.est.update(m, gyro, dt)?;
        if !complete && m.iter().all(|x| x.is_finite()) && gyro.is_none_or(f64::is_finite) {
            let at = row.map_or(String::new(), |j| format!(" (row {j})"));
            let shown: Vec<String> = m.iter().map(|x| crate::arrays::short(*x)).collect();
            return Err(Error::Overflow(format!(
                "wheel_speeds: the estimate overflows float64{at} for the finite speeds [{}] m/s \
                 (dt {} s); the sample was not applied",
                shown.join(", "),
                crate::arrays::short(dt)
            )));
        }
        Ok(())
    }

    fn fuse(&mut self, fix: &PoseFix<f64>) -> bool {
        self.est.fuse(fix)
    }

    /// A copy to go back to if a call fails half-way.
    fn backup(&self) -> Box<dyn DynEstimator> {
        self.est.clone_box()
    }

    fn restore(&mut self, est: Box<dyn DynEstimator>) {
        self.est = est;
    }
}

/// The field names of [`EstimatorConfig`], in order, with their defaults.
fn config_fields() -> Result<serde_json::Map<String, serde_json::Value>> {
    match serde_json::to_value(EstimatorConfig::<f64>::default()) {
        Ok(serde_json::Value::Object(m)) => Ok(m),
        _ => Err(Error::Internal("the estimator's configuration does not serialize to a map".into())),
    }
}

/// A configuration as a dict (field name -> number), by name.
fn settings_dict<'py>(py: Python<'py>, c: &EstimatorConfig<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match serde_json::to_value(c) {
        Ok(serde_json::Value::Object(m)) => {
            for (k, v) in m {
                d.set_item(k, v.as_f64().unwrap_or(f64::NAN))?;
            }
            Ok(d)
        }
        _ => Err(Error::Internal("the estimator's configuration does not serialize to a map".into()).into()),
    }
}

/// The default configuration with `overrides` (field name -> number), validated.
fn config(overrides: Option<&Bound<'_, PyDict>>) -> Result<EstimatorConfig<f64>> {
    let mut fields = config_fields()?;
    if let Some(o) = overrides {
        for (k, v) in o.iter() {
            let key: String = k.extract()?;
            if !fields.contains_key(&key) {
                let known: Vec<&str> = fields.keys().map(String::as_str).collect();
                return Err(Error::Controller(format!(
                    "unknown estimator setting {key:?}; the settings are {}",
                    known.join(", ")
                )));
            }
            let x = real(&v, &key).map_err(Error::Controller)?;
            let value = serde_json::Number::from_f64(x)
                .map(serde_json::Value::Number)
                .ok_or_else(|| Error::Controller(format!("estimator.{key}: must be finite, got {x}")))?;
            fields.insert(key, value);
        }
    }
    let c: EstimatorConfig<f64> = serde_json::from_value(serde_json::Value::Object(fields))
        .map_err(|e| Error::Controller(format!("estimator configuration: {e}")))?;
    c.validate().map_err(|e| Error::Controller(format!("estimator configuration: {e}")))?;
    Ok(c)
}

fn estimator_for(
    layout: &PyLayout,
    cfg: EstimatorConfig<f64>,
    pose: Pose<f64>,
    position_std: f64,
    heading_std: f64,
) -> Result<Box<dyn DynEstimator>> {
    let n = layout.inner.n();
    for_wheels!(n, N => (|| -> Result<Box<dyn DynEstimator>> {
        let l = layout
            .inner
            .as_any()
            .downcast_ref::<Layout<f64, N>>()
            .ok_or_else(|| Error::Internal(format!("a {n}-wheel layout is not a Layout<{N}>")))?
            .clone();
        let inner = PoseEstimator::<f64, N, HISTORY>::new(&l, cfg, pose, position_std, heading_std)
            .map_err(|e| Error::Controller(e.to_string()))?;
        Ok(Box::new(Est { inner: Box::new(inner), layout: l }))
    })())
}

/// A finite number argument.
fn finite(obj: &Bound<'_, PyAny>, name: &str) -> Result<f64> {
    let x = real(obj, name).map_err(Error::Shape)?;
    if !x.is_finite() {
        return Err(Error::Shape(format!("{name}: must be finite, got {x}")));
    }
    Ok(x)
}

/// A finite number that is not negative (`strict`: positive).
fn nonnegative(obj: &Bound<'_, PyAny>, name: &str, strict: bool) -> Result<f64> {
    at_least_zero(finite(obj, name)?, name, strict)
}

/// A heading's standard deviation in rad (`heading_std`) or degrees (`heading_std_deg`),
/// as [`nonnegative`]; None when neither is given.
fn heading_std_of(
    py: Python<'_>,
    rad: Option<&Bound<'_, PyAny>>,
    deg: Option<&Bound<'_, PyAny>>,
    strict: bool,
) -> Result<Option<f64>> {
    angles::angle(py, rad, deg, "heading_std", Kind::Bounded, Turn::Any, Error::Shape)?
        .map(|x| {
            if !x.is_finite() {
                return Err(Error::Shape(format!("heading_std: must be finite, got {x}")));
            }
            at_least_zero(x, "heading_std", strict)
        })
        .transpose()
}

fn at_least_zero(x: f64, name: &str, strict: bool) -> Result<f64> {
    if x < 0.0 || (strict && x == 0.0) {
        let what = if strict { "positive" } else { "at least 0" };
        return Err(Error::Shape(format!("{name}: must be {what}, got {x}")));
    }
    Ok(x)
}

/// A pose fix from its parts, checked.
fn fix_of(v: [f64; 6], at: &str) -> Result<PoseFix<f64>> {
    let [x, y, heading, age, position_std, heading_std] = v;
    for (value, name) in [
        (x, "x"),
        (y, "y"),
        (heading, "heading"),
        (age, "age"),
        (position_std, "position_std"),
        (heading_std, "heading_std"),
    ] {
        if !value.is_finite() {
            return Err(Error::Shape(format!("{name}: contains NaN or infinity{at}")));
        }
    }
    if age < 0.0 {
        return Err(Error::Shape(format!("age: must be at least 0, got {age}{at}")));
    }
    for (value, name) in [(position_std, "position_std"), (heading_std, "heading_std")] {
        if value <= 0.0 {
            return Err(Error::Shape(format!("{name}: must be positive, got {value}{at}")));
        }
    }
    Ok(PoseFix { pose: Pose { x, y, heading }, age, position_std, heading_std })
}

/// omni-core's slip-aware pose estimator (an extended Kalman filter over the pose, twist and
/// gyro bias) for a layout. Usable from any thread.
#[pyclass(name = "PoseEstimator", module = "omnidrive", frozen)]
pub struct PyPoseEstimator {
    state: Mutex<Record>,
    config: EstimatorConfig<f64>,
    n: usize,
    layout: Py<PyLayout>,
    /// The starting pose (x, y, heading) and its standard deviations (position, heading).
    start: [f64; 5],
}

/// Arguments are read (which may run Python code) before the lock is taken, and the lock
/// is released before the interpreter is taken back after a run: a thread waiting for the
/// lock holds the interpreter, so nothing that needs it may happen under the lock.
impl PyPoseEstimator {
    fn lock(&self) -> Result<MutexGuard<'_, Record>> {
        self.state
            .lock()
            .map_err(|_| Error::Internal("the estimator's state was lost in an earlier internal error".into()))
    }

    fn make(
        layout: &Bound<'_, PyLayout>,
        cfg: EstimatorConfig<f64>,
        start: [f64; 5],
        snapshot: Option<&[u8]>,
    ) -> Result<Self> {
        let [x, y, heading, ps, hs] = start;
        let mut est = estimator_for(layout.get(), cfg, Pose { x, y, heading }, ps, hs)?;
        if let Some(bytes) = snapshot {
            est.restore(bytes)?;
        }
        let n = est.n();
        Ok(Self { state: Mutex::new(Record { est }), config: cfg, n, layout: layout.clone().unbind(), start })
    }
}

/// Rebuilds a pickled estimator from its layout, settings and snapshot.
#[pyfunction]
pub fn _restore_pose_estimator(
    layout: &Bound<'_, PyLayout>,
    settings: &Bound<'_, PyDict>,
    start: [f64; 5],
    snapshot: &[u8],
) -> PyResult<PyPoseEstimator> {
    Ok(guard(|| PyPoseEstimator::make(layout, config(Some(settings))?, start, Some(snapshot)))?)
}

type RunOut<'py> =
    (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray3<f64>>);

#[pymethods]
impl PyPoseEstimator {
    /// An estimator for `layout` starting at `pose` (x, y, heading; or (x, y) with
    /// `heading_deg`), known to `position_std` m and `heading_std` rad (or `heading_std_deg`),
    /// at rest. Keywords override the settings of omni-core's `EstimatorConfig`
    /// (`PoseEstimator.DEFAULTS` lists them with their defaults).
    #[new]
    #[pyo3(signature = (layout, pose = None, position_std = None, heading_std = None, *, heading_deg = None, heading_std_deg = None, **settings))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        layout: &Bound<'_, PyAny>,
        pose: Option<&Bound<'_, PyAny>>,
        position_std: Option<&Bound<'_, PyAny>>,
        heading_std: Option<&Bound<'_, PyAny>>,
        heading_deg: Option<&Bound<'_, PyAny>>,
        heading_std_deg: Option<&Bound<'_, PyAny>>,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        Ok(guard(|| {
            let layout =
                layout.cast::<PyLayout>().map_err(|_| Error::Layout("layout: expected an omnidrive.Layout".into()))?;
            let cfg = config(settings)?;
            let [x, y, heading] = angles::pose(py, pose, heading_deg)?.unwrap_or([0.0; 3]);
            let ps = position_std.map(|p| nonnegative(p, "position_std", false)).transpose()?.unwrap_or(1e-3);
            let hs = heading_std_of(py, heading_std, heading_std_deg, false)?.unwrap_or(1e-3);
            Self::make(layout, cfg, [x, y, heading, ps, hs], None)
        })?)
    }

    /// The settings and their defaults, as omni-core's `EstimatorConfig::default()`.
    #[classattr]
    #[allow(non_snake_case)]
    fn DEFAULTS(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        settings_dict(py, &EstimatorConfig::default())
    }

    /// Ticks of history for late fixes: a fix stamped up to this many ticks ago is applied.
    #[classattr]
    #[allow(non_snake_case)]
    fn HISTORY() -> usize {
        HISTORY
    }

    /// This estimator's settings.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        settings_dict(py, &self.config)
    }

    /// Number of wheels.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// The pose (x, y, heading), m, m, rad (heading in (-pi, pi]).
    #[getter]
    fn pose<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = self.lock()?.est.estimate().pose;
        Ok(PyArray1::from_slice(py, &[p.x, p.y, p.heading]))
    }

    /// The covariance of (x, y, heading), (3, 3).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let c = self.lock()?.est.estimate().pose_covariance;
        Ok(crate::arrays::matrix(py, &c))
    }

    /// The body twist (vx, vy, omega), m/s, m/s, rad/s.
    #[getter]
    fn twist<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t = self.lock()?.est.estimate().twist;
        Ok(PyArray1::from_slice(py, &[t.vx, t.vy, t.omega]))
    }

    /// The gyro's estimated bias, rad/s.
    #[getter]
    fn gyro_bias(&self) -> PyResult<f64> {
        Ok(self.lock()?.est.estimate().gyro_bias)
    }

    /// Whether the last tick judged the robot to slide as a whole.
    #[getter]
    fn sliding(&self) -> PyResult<bool> {
        Ok(self.lock()?.est.estimate().sliding)
    }

    /// One tick of `dt` s: the measured rim speeds (n,), m/s, and the gyro rate (rad/s, None
    /// without a gyro). Returns the pose (x, y, heading).
    #[pyo3(signature = (wheel_speeds, gyro = None, *, dt))]
    fn update<'py>(
        &self,
        py: Python<'py>,
        wheel_speeds: &Bound<'py, PyAny>,
        gyro: Option<&Bound<'py, PyAny>>,
        dt: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = guard(|| {
            let n = self.n;
            let b = batch(wheel_speeds, n, "wheel_speeds")?;
            if !b.single {
                return Err(Error::Shape(format!("wheel_speeds: expected one sample ({n},), use run() for many")));
            }
            let m = b.data().to_vec();
            if m.iter().any(|x| x.is_infinite()) {
                return Err(Error::Shape("wheel_speeds: contains infinity (NaN marks a dropped sample)".into()));
            }
            let g = match gyro.filter(|g| !g.is_none()) {
                Some(g) => Some(real(g, "gyro").map_err(Error::Shape)?),
                None => None,
            };
            if g.is_some_and(f64::is_infinite) {
                return Err(Error::Shape("gyro: infinite (NaN or None marks a missing rate)".into()));
            }
            let dt = nonnegative(dt, "dt", true)?;
            let mut s = self.lock()?;
            // A copy to restore if the estimate overflows (it costs 25 times the tick, so it is
            // made only for inputs far beyond any robot's, which could overflow).
            let extreme = m.iter().chain(&g).any(|x| x.abs() > 1e100) || dt > 1e3;
            let backup = extreme.then(|| s.backup());
            if let Err(e) = s.update(&m, g, dt, None) {
                if let Some(b) = backup {
                    s.restore(b);
                }
                return Err(e);
            }
            Ok(s.est.estimate().pose)
        })?;
        Ok(PyArray1::from_slice(py, &[p.x, p.y, p.heading]))
    }

    /// Fuses a pose fix (x, y, heading; or `heading_deg`) taken `age` s ago, each position
    /// coordinate known to `position_std` m and the heading to `heading_std` rad (or
    /// `heading_std_deg`). Returns False when the fix is older than the history (then it is
    /// not applied).
    #[pyo3(signature = (x, y, heading = None, age = None, position_std = None, heading_std = None, *, heading_deg = None, heading_std_deg = None))]
    #[allow(clippy::too_many_arguments)]
    fn fuse_pose(
        &self,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        heading: Option<&Bound<'_, PyAny>>,
        age: Option<&Bound<'_, PyAny>>,
        position_std: Option<&Bound<'_, PyAny>>,
        heading_std: Option<&Bound<'_, PyAny>>,
        heading_deg: Option<&Bound<'_, PyAny>>,
        heading_std_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        Ok(guard(|| {
            let num = |o: Option<&Bound<'_, PyAny>>, name: &str, default: f64| -> Result<f64> {
                o.map(|v| real(v, name).map_err(Error::Shape)).transpose().map(|v| v.unwrap_or(default))
            };
            let heading = angles::angle(py, heading, heading_deg, "heading", Kind::Periodic, Turn::Any, Error::Shape)?
                .ok_or_else(|| Error::Shape("heading: missing (give heading in radians or heading_deg)".into()))?;
            let fix = fix_of(
                [
                    num(Some(x), "x", 0.0)?,
                    num(Some(y), "y", 0.0)?,
                    heading,
                    num(age, "age", 0.0)?,
                    num(position_std, "position_std", 1e-3)?,
                    heading_std_of(py, heading_std, heading_std_deg, false)?.unwrap_or(1e-3),
                ],
                "",
            )?;
            Ok(self.lock()?.fuse(&fix))
        })?)
    }

    /// Runs the estimator over logged samples, from its present state: `t` (k,) s, strictly
    /// increasing (sample k's tick lasts `t[k] - t[k-1]`, the first as long as the second);
    /// `wheel_speeds` (k, n) m/s; `gyro` (k,) rad/s or None; `fixes` (m, 5) rows (t, x, y,
    /// heading, age) or (m, 7) with (position_std, heading_std) appended, each fused after the
    /// first sample at or after its t. Returns x, y, heading (k,) and the pose covariances
    /// (k, 3, 3) after each sample. `heading_std_deg` may replace `heading_std`.
    #[pyo3(signature = (t, wheel_speeds, gyro = None, fixes = None, *, position_std = None, heading_std = None, heading_std_deg = None))]
    #[allow(clippy::too_many_arguments)]
    fn run<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        wheel_speeds: &Bound<'py, PyAny>,
        gyro: Option<&Bound<'py, PyAny>>,
        fixes: Option<&Bound<'py, PyAny>>,
        position_std: Option<&Bound<'py, PyAny>>,
        heading_std: Option<&Bound<'py, PyAny>>,
        heading_std_deg: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<RunOut<'py>> {
        let (x, y, h, cov, k) = guard(|| {
            let n = self.n;
            let (t, single) = scalars(t, "t")?;
            if single || t.len() < 2 {
                return Err(Error::Shape("t: expected shape (k,) with at least 2 samples".into()));
            }
            let k = t.len();
            if let Some(j) = (1..k).find(|&j| t[j] <= t[j - 1]) {
                return Err(Error::Shape(format!("t: must increase strictly (element {j})")));
            }
            let speeds = batch(wheel_speeds, n, "wheel_speeds")?;
            if speeds.single || speeds.rows != k {
                return Err(Error::Shape(format!(
                    "wheel_speeds: expected shape ({k}, {n}) for {k} samples, got {} rows",
                    speeds.rows
                )));
            }
            let speeds = speeds.data().to_vec();
            if let Some(j) = speeds.chunks_exact(n).position(|r| r.iter().any(|v| v.is_infinite())) {
                return Err(Error::Shape(format!(
                    "wheel_speeds: contains infinity (row {j}; NaN marks a dropped sample)"
                )));
            }
            let gyro = match gyro.filter(|g| !g.is_none()) {
                None => None,
                Some(g) => {
                    // NaN marks a tick without a gyro rate.
                    let (g, single) = scalars_or_missing(g, "gyro")?;
                    if single || g.len() != k {
                        return Err(Error::Shape(format!("gyro: expected shape ({k},), got {} values", g.len())));
                    }
                    Some(g)
                }
            };
            let ps = position_std.map(|p| nonnegative(p, "position_std", true)).transpose()?.unwrap_or(1e-3);
            let hs = heading_std_of(py, heading_std, heading_std_deg, true)?.unwrap_or(1e-3);
            let mut fix_list: Vec<(f64, PoseFix<f64>)> = Vec::new();
            if let Some(f) = fixes.filter(|f| !f.is_none()) {
                let width = match batch(f, 5, "fixes") {
                    Ok(_) => 5,
                    Err(_) => 7,
                };
                let b = batch(f, width, "fixes")
                    .map_err(|_| Error::Shape("fixes: expected shape (m, 5) or (m, 7)".into()))?;
                let data = b.data();
                for (j, r) in data.chunks_exact(width).enumerate() {
                    let at = format!(" (fixes row {j})");
                    if !r[0].is_finite() {
                        return Err(Error::Shape(format!("fixes: t contains NaN or infinity{at}")));
                    }
                    let (p, h) = if width == 7 { (r[5], r[6]) } else { (ps, hs) };
                    fix_list.push((r[0], fix_of([r[1], r[2], r[3], r[4], p, h], &at)?));
                }
                fix_list.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            let (mut x, mut y, mut h) = (Vec::with_capacity(k), Vec::with_capacity(k), Vec::with_capacity(k));
            let mut cov = Vec::with_capacity(9 * k);
            let mut next = 0;
            let out = py.detach(|| -> Result<()> {
                let mut s = self.lock()?;
                let backup = s.backup();
                for j in 0..k {
                    let dt = if j == 0 { t[1] - t[0] } else { t[j] - t[j - 1] };
                    let g = gyro.as_ref().map(|g| g[j]);
                    // A dropped sample (NaN) is left out by the estimator itself; an overflow
                    // leaves the estimator as it was before the run.
                    if let Err(e) = s.update(&speeds[j * n..(j + 1) * n], g, dt, Some(j)) {
                        s.restore(backup);
                        return Err(e);
                    }
                    while let Some((ft, fix)) = fix_list.get(next) {
                        if *ft > t[j] {
                            break;
                        }
                        s.fuse(fix);
                        next += 1;
                    }
                    let e = s.est.estimate();
                    x.push(e.pose.x);
                    y.push(e.pose.y);
                    h.push(e.pose.heading);
                    cov.extend(e.pose_covariance.transpose().iter());
                }
                Ok(())
            });
            out?;
            Ok((x, y, h, cov, k))
        })?;
        let cov = numpy::ndarray::Array3::from_shape_vec((k, 3, 3), cov)
            .map_err(|e| PyErr::from(Error::Internal(e.to_string())))?;
        Ok((x.into_pyarray(py), y.into_pyarray(py), h.into_pyarray(py), cov.into_pyarray(py)))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> PyResult<bool> {
        let Ok(o) = other.cast::<PyPoseEstimator>() else { return Ok(false) };
        if std::ptr::eq(self, o.get()) {
            return Ok(true);
        }
        // One lock at a time: two threads comparing a == b and b == a cannot deadlock.
        let mine = self.lock()?.est.clone_box();
        let theirs = o.get().lock()?;
        Ok(mine.same(theirs.est.as_ref()))
    }

    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> crate::errors::Reduce<'py, (Py<PyLayout>, Bound<'py, PyDict>, [f64; 5], Bound<'py, pyo3::types::PyBytes>)>
    {
        // Copied out under the lock, which is released before the import runs Python code.
        let bytes = self.lock()?.est.snapshot()?;
        Ok((
            py.import("omnidrive._core")?.getattr("_restore_pose_estimator")?,
            (
                self.layout.clone_ref(py),
                settings_dict(py, &self.config)?,
                self.start,
                pyo3::types::PyBytes::new(py, &bytes),
            ),
        ))
    }

    fn __copy__(&self, py: Python<'_>) -> PyResult<Self> {
        let s = self.lock()?;
        Ok(Self {
            state: Mutex::new(Record { est: s.est.clone_box() }),
            config: self.config,
            n: self.n,
            layout: self.layout.clone_ref(py),
            start: self.start,
        })
    }

    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        self.__copy__(py)
    }

    fn __repr__(&self) -> PyResult<String> {
        let s = self.lock()?;
        let p = s.est.estimate().pose;
        Ok(format!(
            "PoseEstimator({} wheels, pose=({}, {}, {}))",
            s.est.n(),
            crate::arrays::short(p.x),
            crate::arrays::short(p.y),
            crate::arrays::short(p.heading)
        ))
    }
}

/// The layout a scenario's robot runs with (the firmware's nominal geometry), as generic
/// wheels.
fn scenario_layout_of(s: &omni_sim::Scenario) -> Result<PyLayout> {
    let n = omni_sim::model::wheel_count(&s.robot.layout);
    for_wheels!(n, N => (|| -> Result<PyLayout> {
        let l = omni_sim::model::build_layout::<N>(&s.robot.layout)?;
        PyLayout::from_recipe(wheels_recipe(l.wheels()))
    })())
}

fn wheels_recipe(wheels: &[omni_core::Wheel<f64>]) -> Recipe {
    Recipe::Wheels {
        positions: wheels.iter().map(|w| [w.position.x, w.position.y]).collect(),
        drive: wheels.iter().map(|w| w.drive_angle).collect(),
        rollers: wheels.iter().map(|w| w.roller_angle).collect(),
    }
}

/// The layout of a scenario's (JSON) robot, as the firmware has it.
#[pyfunction]
pub fn _scenario_layout_of(json: &str) -> PyResult<PyLayout> {
    Ok(guard(|| scenario_layout_of(&parse_json(json, None)?))?)
}

use omni_sim::SimError;
use omni_sim::samples::{LoggedFix, Samples};

/// What `_calibrate` returns: the corrected layout, radius scales, angle offsets (rad),
/// their standard deviations, windows formed and used.
type Fit = (PyLayout, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, usize, usize);

/// A run's log from its columns (name to array; NaN where nothing was measured).
fn log_of(columns: &Bound<'_, PyDict>) -> Result<Log> {
    let mut cols = Vec::with_capacity(columns.len());
    for (k, v) in columns.iter() {
        let name: String = k.extract()?;
        // Columns hold NaN where nothing was measured: read as they are.
        let values: Vec<f64> = match v.cast::<PyArray1<f64>>() {
            Ok(a) => a.to_vec().map_err(|e| Error::Shape(format!("log column {name}: {e}")))?,
            Err(_) => v.extract().map_err(|e| Error::Shape(format!("log column {name}: {e}")))?,
        };
        cols.push((name, values));
    }
    Ok(Log::from_columns(cols)?)
}

/// A scenario (JSON) whose log must hold every tick for `what`.
fn every_tick(json: &str, what: &str) -> Result<omni_sim::Scenario> {
    let s = parse_json(json, None)?;
    if s.sim.log_every != 1 {
        return Err(Error::Scenario(format!(
            "{what} needs a log of every tick (sim.log_every = 1), this run logged every {}",
            s.sim.log_every
        )));
    }
    Ok(s)
}

/// The fit as `_calibrate` returns it.
fn fit_out<const N: usize>(fit: &omni_sim::calibrate::CalibrationFit<N>) -> Result<Fit> {
    Ok((
        PyLayout::from_recipe(wheels_recipe(fit.layout.wheels()))?,
        fit.radius_scales.iter().copied().collect(),
        fit.wheels.iter().map(|w| w.angle_offset).collect(),
        fit.wheels.iter().map(|w| w.radius_std).collect(),
        fit.wheels.iter().map(|w| w.angle_std).collect(),
        fit.windows,
        fit.used,
    ))
}

/// The firmware's samples from arrays: `t` (k,) s; `wheel_speeds` (k, n) m/s (NaN: a dropped
/// sample); `gyro` (k,) rad/s (NaN: not measured) or None; `slipping` (k,) bools, or numbers
/// (above 0.5: slipping, as the log's `slip_flag`), or None; `fixes` (m, 5) rows
/// (arrival, x, y, heading, age) or None. Shapes are checked here (ShapeError); values by
/// omni-sim's `Samples::new`, whose complaints about these arguments are ShapeErrors too.
fn samples_of<const N: usize>(
    t: &Bound<'_, PyAny>,
    wheel_speeds: &Bound<'_, PyAny>,
    gyro: Option<&Bound<'_, PyAny>>,
    slipping: Option<&Bound<'_, PyAny>>,
    fixes: Option<&Bound<'_, PyAny>>,
) -> Result<Samples<N>> {
    let (t, single) = scalars(t, "t")?;
    if single {
        return Err(Error::Shape("t: expected shape (k,), got a number".into()));
    }
    let k = t.len();
    let speeds = batch(wheel_speeds, N, "wheel_speeds")?;
    if speeds.single || speeds.rows != k {
        return Err(Error::Shape(format!(
            "wheel_speeds: expected shape ({k}, {N}) for {k} times and the layout's {N} wheels, got {} rows",
            speeds.rows
        )));
    }
    let speeds: Vec<SVector<f64, N>> = speeds.data().chunks_exact(N).map(SVector::from_column_slice).collect();
    let gyro = match gyro.filter(|g| !g.is_none()) {
        None => Vec::new(),
        Some(g) => {
            let (g, single) = scalars_or_missing(g, "gyro")?;
            if single || g.len() != k {
                return Err(Error::Shape(format!("gyro: expected shape ({k},), got {} values", g.len())));
            }
            g
        }
    };
    let slipping = match slipping.filter(|s| !s.is_none()) {
        None => Vec::new(),
        Some(s) => {
            // Bools, or numbers as the log's slip_flag column holds them (above 0.5: slipping).
            let s: Vec<bool> = match s.extract().or_else(|_| s.call_method0("tolist").and_then(|l| l.extract())) {
                Ok(b) => b,
                Err(_) => scalars(s, "slipping")
                    .map_err(|_| Error::Shape("slipping: expected bools or numbers, shape (k,)".into()))?
                    .0
                    .into_iter()
                    .map(|x| x > 0.5)
                    .collect(),
            };
            if s.len() != k {
                return Err(Error::Shape(format!("slipping: expected shape ({k},), got {} values", s.len())));
            }
            s
        }
    };
    let fixes = match fixes.filter(|f| !f.is_none()) {
        None => Vec::new(),
        Some(f) => {
            let b = batch(f, 5, "fixes")?;
            b.data()
                .chunks_exact(5)
                .map(|r| LoggedFix { arrival: r[0], pose: Pose { x: r[1], y: r[2], heading: r[3] }, age: r[4] })
                .collect()
        }
    };
    Samples::new(t, speeds, gyro, slipping, fixes).map_err(|e| match e {
        SimError::Invalid { field, message }
            if ["t", "wheel_speeds", "gyro", "slipping", "fixes"].contains(&field.as_str()) =>
        {
            Error::Shape(format!("{field}: {message}"))
        }
        e => e.into(),
    })
}

/// omni-sim's offline calibration of a run's log (columns as arrays) with the scenario
/// (JSON) that ran, over windows of `window` s.
#[pyfunction]
pub fn _calibrate_log(json: &str, columns: &Bound<'_, PyDict>, window: f64) -> PyResult<Fit> {
    Ok(guard(|| {
        let s = every_tick(json, "calibrate")?;
        let log = log_of(columns)?;
        let n = omni_sim::model::wheel_count(&s.robot.layout);
        for_wheels!(n, N => (|| -> Result<Fit> {
            let layout = omni_sim::model::build_layout::<N>(&s.robot.layout)?;
            fit_out(&omni_sim::calibrate::calibrate::<N>(&log, &layout, window)?)
        })())
    })?)
}

/// omni-sim's offline calibration of the firmware's samples (see `samples_of`) of a robot
/// with the nominal `layout`, over windows of `window` s: the path `_calibrate_log` ends in.
#[pyfunction]
#[pyo3(signature = (layout, t, wheel_speeds, fixes, slipping = None, window = 1.0))]
pub fn _calibrate(
    layout: &PyLayout,
    t: &Bound<'_, PyAny>,
    wheel_speeds: &Bound<'_, PyAny>,
    fixes: &Bound<'_, PyAny>,
    slipping: Option<&Bound<'_, PyAny>>,
    window: f64,
) -> PyResult<Fit> {
    Ok(guard(|| {
        let n = layout.inner.n();
        for_wheels!(n, N => (|| -> Result<Fit> {
            let l = layout
                .inner
                .as_any()
                .downcast_ref::<Layout<f64, N>>()
                .ok_or_else(|| Error::Internal(format!("a {n}-wheel layout is not a Layout<{N}>")))?;
            let samples = samples_of::<N>(t, wheel_speeds, None, slipping, Some(fixes))?;
            fit_out(&omni_sim::calibrate::calibrate_samples::<N>(&samples, l, window)?)
        })())
    })?)
}

/// What the wiring analyses return: fault, its wheels, runner-up, its wheels, misfit,
/// margin, and the verdict as the summary's text.
type WiringOut = (String, Vec<usize>, String, Vec<usize>, f64, f64, String);

fn wiring_out(r: &omni_core::wiring::WiringReport<f64>) -> WiringOut {
    let (fault, wheels) = omni_sim::wiring::fault_parts(r.verdict);
    let (runner_up, runner_up_wheels) = omni_sim::wiring::fault_parts(r.runner_up);
    (
        fault.to_string(),
        wheels,
        runner_up.to_string(),
        runner_up_wheels,
        r.misfit,
        r.margin,
        omni_sim::wiring::describe(r),
    )
}

/// omni-sim's analysis of a self-test run's log (columns as arrays) with the scenario (JSON)
/// that ran.
#[pyfunction]
pub fn _analyse_wiring_log(json: &str, columns: &Bound<'_, PyDict>) -> PyResult<WiringOut> {
    Ok(guard(|| {
        let s = parse_json(json, None)?;
        let log = log_of(columns)?;
        let n = omni_sim::model::wheel_count(&s.robot.layout);
        for_wheels!(n, N => (|| -> Result<WiringOut> {
            Ok(wiring_out(&omni_sim::wiring::analyse_log::<N>(&s, &log)?))
        })())
    })?)
}

/// omni-sim's analysis of the firmware's samples (see `samples_of`) of a self-test of the
/// scenario's (JSON) robot: the path `_analyse_wiring_log` ends in.
#[pyfunction]
#[pyo3(signature = (json, t, wheel_speeds, gyro = None, fixes = None))]
pub fn _analyse_wiring(
    json: &str,
    t: &Bound<'_, PyAny>,
    wheel_speeds: &Bound<'_, PyAny>,
    gyro: Option<&Bound<'_, PyAny>>,
    fixes: Option<&Bound<'_, PyAny>>,
) -> PyResult<WiringOut> {
    Ok(guard(|| {
        let s = parse_json(json, None)?;
        let n = omni_sim::model::wheel_count(&s.robot.layout);
        for_wheels!(n, N => (|| -> Result<WiringOut> {
            let samples = samples_of::<N>(t, wheel_speeds, gyro, None, fixes)?;
            Ok(wiring_out(&omni_sim::wiring::analyse_samples::<N>(&s, &samples)?))
        })())
    })?)
}
