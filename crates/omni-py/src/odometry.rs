//! `omnidrive.Odometry` and `integrate_odometry`: omni-core's dead reckoning.

use std::sync::Mutex;

use omni_core::Twist;
use omni_core::odometry::{Odometry, Pose};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::angles;
use crate::arrays::{batch, real, scalars};
use crate::errors::{Error, Result, guard};

/// The odometry behind the mutex. A pickle holds omni-core's odometry itself (postcard, a
/// fixed 73 bytes) and the count of updates; it used to record and replay every update, 48
/// bytes each, kept in memory for as long as the odometry lived (173 MB an hour at 1 kHz).
struct State {
    odometry: Odometry<f64>,
    gyro_weight: f64,
    /// Updates since the start or the last reset (for the repr).
    updates: u64,
}

fn weight(obj: Option<&Bound<'_, PyAny>>) -> Result<f64> {
    let w = match obj {
        Some(o) if !o.is_none() => real(o, "gyro_weight").map_err(Error::Shape)?,
        _ => 0.0,
    };
    if !(0.0..=1.0).contains(&w) {
        return Err(Error::Shape(format!("gyro_weight: must be a number from 0 to 1, got {w}")));
    }
    Ok(w)
}

fn start(pose: [f64; 3], gyro_weight: f64) -> Result<Odometry<f64>> {
    Ok(Odometry::new(Pose { x: pose[0], y: pose[1], heading: pose[2] }, gyro_weight)?)
}

/// One update, checked: finite inputs and a finite pose after it.
fn update(o: &mut Odometry<f64>, t: [f64; 3], dt: f64, gyro: Option<f64>, row: Option<usize>) -> Result<()> {
    let at = row.map_or(String::new(), |r| format!(" (row {r})"));
    if !(t.iter().all(|x| x.is_finite()) && dt.is_finite() && gyro.is_none_or(f64::is_finite)) {
        return Err(Error::Shape(format!("twist, dt or gyro_rate: contains NaN or infinity{at}")));
    }
    let mut next = o.clone();
    next.update(&Twist::new(t[0], t[1], t[2]), dt, gyro);
    let p = next.pose();
    if !(p.x.is_finite() && p.y.is_finite() && p.heading.is_finite()) {
        return Err(Error::Overflow(format!("the pose overflows float64{at}")));
    }
    *o = next;
    Ok(())
}

/// Dead reckoning: the pose in the world by exact SE(2) integration of body twists,
/// optionally blended with a gyro's rate (`gyro_weight` of each rotation from the gyro).
#[pyclass(name = "Odometry", module = "omnidrive", frozen)]
pub struct PyOdometry {
    state: Mutex<State>,
}

impl PyOdometry {
    fn lock(&self) -> Result<std::sync::MutexGuard<'_, State>> {
        self.state
            .lock()
            .map_err(|_| Error::Internal("the odometry's state was lost in an earlier internal error".into()))
    }

    fn make(pose: [f64; 3], gyro_weight: f64, events: &[f64]) -> Result<Self> {
        let mut odometry = start(pose, gyro_weight)?;
        for e in events.chunks_exact(6) {
            update(&mut odometry, [e[0], e[1], e[2]], e[3], (e[4] > 0.5).then_some(e[5]), None)?;
        }
        let updates = (events.len() / 6) as u64;
        Ok(Self { state: Mutex::new(State { odometry, gyro_weight, updates }) })
    }
}

/// Rebuilds an odometry pickled by omnidrive 0.2, which recorded its updates, by replaying them.
#[pyfunction]
pub fn _restore_odometry(pose: [f64; 3], gyro_weight: f64, events: &[u8]) -> PyResult<PyOdometry> {
    Ok(guard(|| {
        let floats = crate::arrays::floats_of_bytes(events);
        PyOdometry::make(pose, gyro_weight, &floats)
    })?)
}

/// Rebuilds a pickled odometry from omni-core's serialised state, checked by
/// `Odometry::check` (a crafted pickle is refused, naming what no odometry could hold).
#[pyfunction]
pub fn _restore_odometry_state(state: &[u8], updates: u64) -> PyResult<PyOdometry> {
    Ok(guard(|| {
        let corrupt = |e: &dyn std::fmt::Display| {
            Error::Shape(format!("cannot restore the odometry: its pickled state is corrupt ({e})"))
        };
        let odometry: Odometry<f64> = postcard::from_bytes(state).map_err(|e| corrupt(&e))?;
        odometry.check().map_err(|e| corrupt(&e))?;
        let gyro_weight = odometry.gyro_weight();
        Ok(PyOdometry { state: Mutex::new(State { odometry, gyro_weight, updates }) })
    })?)
}

#[pymethods]
impl PyOdometry {
    /// Starts at `pose` (x, y, heading in m, m, rad; or (x, y) with `heading_deg`; default
    /// the origin).
    #[new]
    #[pyo3(
        signature = (pose = None, gyro_weight = None, *, heading_deg = None),
        text_signature = "(pose=None, gyro_weight=0.0, *, heading_deg=None)"
    )]
    fn new(
        py: Python<'_>,
        pose: Option<&Bound<'_, PyAny>>,
        gyro_weight: Option<&Bound<'_, PyAny>>,
        heading_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(guard(|| {
            let start = angles::pose(py, pose, heading_deg)?.unwrap_or([0.0; 3]);
            PyOdometry::make(start, weight(gyro_weight)?, &[])
        })?)
    }

    /// The pose (x, y, heading) in m, m, rad; heading in (-pi, pi].
    #[getter]
    fn pose<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let p = self.lock()?.odometry.pose();
        Ok(numpy::PyArray1::from_slice(py, &[p.x, p.y, p.heading]))
    }

    /// Integrates the body twist (vx, vy, omega) over `dt` s, the rotation blended with
    /// `gyro_rate` (rad/s) when given; returns the new pose.
    #[pyo3(signature = (twist, dt, gyro_rate = None))]
    fn update<'py>(
        &self,
        py: Python<'py>,
        twist: &Bound<'py, PyAny>,
        dt: &Bound<'py, PyAny>,
        gyro_rate: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        guard(|| {
            let b = batch(twist, 3, "twist")?;
            if !b.single {
                return Err(Error::Shape("twist: expected one twist; integrate_odometry takes a batch".into()));
            }
            let t = b.data();
            let t = [t[0], t[1], t[2]];
            let dt = real(dt, "dt").map_err(Error::Shape)?;
            let gyro = match gyro_rate {
                Some(g) if !g.is_none() => Some(real(g, "gyro_rate").map_err(Error::Shape)?),
                _ => None,
            };
            let mut s = self.lock()?;
            update(&mut s.odometry, t, dt, gyro, None)?;
            s.updates += 1;
            Ok(())
        })?;
        self.pose(py)
    }

    /// Moves the pose to `pose` (x, y, heading; or (x, y) with `heading_deg`), e.g. from a
    /// camera fix.
    #[pyo3(signature = (pose, *, heading_deg = None))]
    fn reset(&self, py: Python<'_>, pose: &Bound<'_, PyAny>, heading_deg: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        Ok(guard(|| {
            let p = angles::pose(py, Some(pose), heading_deg)?.unwrap_or([0.0; 3]);
            let mut s = self.lock()?;
            s.odometry.reset(Pose { x: p[0], y: p[1], heading: p[2] })?;
            s.updates = 0;
            Ok(())
        })?)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> PyResult<bool> {
        let Ok(o) = other.cast::<PyOdometry>() else { return Ok(false) };
        if std::ptr::eq(self, o.get()) {
            return Ok(true);
        }
        let a = self.lock()?.odometry.clone();
        let b = o.get().lock()?.odometry.clone();
        Ok(a == b)
    }

    fn __repr__(&self) -> PyResult<String> {
        let s = self.lock()?;
        let p = s.odometry.pose();
        Ok(format!(
            "<omnidrive.Odometry: pose ({:.4} m, {:.4} m, {:.4} rad), gyro_weight={}, {} updates>",
            p.x,
            p.y,
            p.heading,
            crate::arrays::short(s.gyro_weight),
            s.updates
        ))
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> crate::errors::Reduce<'py, (Bound<'py, PyBytes>, u64)> {
        // Copied out under the lock, which is released before the import runs Python code.
        let (bytes, updates) = {
            let s = self.lock()?;
            let bytes = postcard::to_stdvec(&s.odometry)
                .map_err(|e| Error::Internal(format!("the odometry does not serialise: {e}")))?;
            (bytes, s.updates)
        };
        Ok((py.import("omnidrive._core")?.getattr("_restore_odometry_state")?, (PyBytes::new(py, &bytes), updates)))
    }

    fn __copy__(&self) -> PyResult<Self> {
        let s = self.lock()?;
        Ok(Self {
            state: Mutex::new(State { odometry: s.odometry.clone(), gyro_weight: s.gyro_weight, updates: s.updates }),
        })
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        self.__copy__()
    }
}

/// The poses (k, 3) after each of `twists` (k, 3) held for `dt` s (a number or (k,)), from
/// `pose` (x, y, heading, or (x, y) with `heading_deg`; default the origin), the rotation
/// blended with `gyro_rates` (k,) by `gyro_weight`.
#[pyfunction]
#[pyo3(signature = (twists, dt, pose = None, gyro_rates = None, gyro_weight = None, *, heading_deg = None))]
#[allow(clippy::too_many_arguments)]
pub fn integrate_odometry<'py>(
    py: Python<'py>,
    twists: &Bound<'py, PyAny>,
    dt: &Bound<'py, PyAny>,
    pose: Option<&Bound<'py, PyAny>>,
    gyro_rates: Option<&Bound<'py, PyAny>>,
    gyro_weight: Option<&Bound<'py, PyAny>>,
    heading_deg: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    Ok(guard(|| {
        let b = batch(twists, 3, "twists")?;
        let t = b.data();
        let k = b.rows;
        let (dts, one_dt) = scalars(dt, "dt")?;
        if !one_dt && dts.len() != k {
            return Err(Error::Shape(format!("dt: expected a number or shape ({k},), got ({},)", dts.len())));
        }
        let gyro = match gyro_rates {
            Some(g) if !g.is_none() => {
                let (v, single) = scalars(g, "gyro_rates")?;
                if single || v.len() != k {
                    return Err(Error::Shape(format!("gyro_rates: expected shape ({k},)")));
                }
                Some(v)
            }
            _ => None,
        };
        let mut o = start(angles::pose(py, pose, heading_deg)?.unwrap_or([0.0; 3]), weight(gyro_weight)?)?;
        let mut out = Vec::with_capacity(k * 3);
        for r in 0..k {
            let dt = if one_dt { dts[0] } else { dts[r] };
            update(&mut o, [t[3 * r], t[3 * r + 1], t[3 * r + 2]], dt, gyro.as_ref().map(|g| g[r]), Some(r))?;
            let p = o.pose();
            out.extend([p.x, p.y, p.heading]);
        }
        let a = numpy::ndarray::Array2::from_shape_vec((k, 3), out).map_err(|e| Error::Internal(e.to_string()))?;
        Ok(numpy::IntoPyArray::into_pyarray(a, py))
    })?)
}
