//! `omnidrive.Controller` (omni-core's firmware controller) and its typed step result.
//!
//! The controller's state sits behind a mutex, so any thread may use it. It pickles as its
//! scenario plus the inputs it has been given (steps, healthy masks, pose resets), which
//! unpickling replays: the controller is deterministic, so the copy's state is identical
//! bit for bit. That record costs `8 (n + 8)` bytes per step.

use std::sync::{Mutex, MutexGuard};

use omni_sim::{Scenario, SimError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBytes, PyDict};

use crate::arrays::{batch, real};
use crate::dispatch::{CommandIn, DynController, StepOut, for_wheels};
use crate::errors::{Error, Result, guard};
use crate::sim::parse_json;

static FAULTS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// `omnidrive.Faults(bits)`.
fn faults<'py>(py: Python<'py>, bits: u8) -> PyResult<Bound<'py, PyAny>> {
    let class = FAULTS.get_or_try_init(py, || py.import("omnidrive._faults")?.getattr("Faults").map(Bound::unbind))?;
    class.bind(py).call1((bits,))
}

/// Any value as a Python object.
fn any<'py, T: IntoPyObject<'py>>(py: Python<'py>, v: T) -> PyResult<Py<PyAny>>
where
    T::Error: Into<PyErr>,
{
    use pyo3::BoundObject;
    Ok(v.into_pyobject(py).map_err(Into::into)?.into_any().unbind())
}

fn vec3(py: Python<'_>, v: [f64; 3]) -> PyResult<Py<PyAny>> {
    Ok(numpy::PyArray1::from_slice(py, &v).into_any().unbind())
}

fn vecn(py: Python<'_>, v: &[f64]) -> PyResult<Py<PyAny>> {
    Ok(numpy::PyArray1::from_slice(py, v).into_any().unbind())
}

/// The step result's fields, their type (for the stubs), unit and meaning: one list from
/// which the class, its field table (`StepResult.FIELDS`, the docs) and its `repr` come.
macro_rules! step_result {
    ($( $field:ident : $ty:literal, $unit:literal, $doc:literal = |$o:ident, $py:ident| $value:expr; )*) => {
        /// What one control step commanded and saw; fields as `StepResult.FIELDS` lists them.
        #[pyclass(name = "StepResult", module = "omnidrive", frozen)]
        pub struct StepResult {
            $( #[doc = $doc] #[pyo3(get)] $field: Py<PyAny>, )*
        }

        /// `(name, type, unit, meaning)` of every field.
        pub const STEP_FIELDS: &[(&str, &str, &str, &str)] = &[$( (stringify!($field), $ty, $unit, $doc) ),*];

        impl StepResult {
            fn new(py: Python<'_>, out: &StepOut) -> PyResult<Self> {
                Ok(Self { $( $field: (|$o: &StepOut, $py: Python<'_>| -> PyResult<Py<PyAny>> { $value })(out, py)?, )* })
            }

            fn values(&self) -> Vec<(&'static str, &Py<PyAny>)> {
                vec![$( (stringify!($field), &self.$field) ),*]
            }

            fn from_values(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<Self> {
                let get = |k: &str| -> PyResult<Py<PyAny>> {
                    d.get_item(k)?.map(Bound::unbind).ok_or_else(|| PyErr::from(Error::Shape(format!("StepResult: no field {k}"))))
                };
                let _ = py;
                Ok(Self { $( $field: get(stringify!($field))?, )* })
            }
        }
    };
}

step_result! {
    forces: "FloatArray", "N", "Wheel traction forces (n,), along each drive direction." = |o, py| vecn(py, &o.forces);
    voltages: "FloatArray", "V", "Driver voltages (n,), each motor's polarity applied." = |o, py| vecn(py, &o.voltages);
    duty: "FloatArray", "1", "voltages / supply (n,): the PWM duty cycles, in [-1, 1]." = |o, py| vecn(py, &o.duty);
    brake: "bool", "-", "The safe command: every voltage zero, the driver should brake." = |o, py| any(py, o.brake);
    faults: "Faults", "-", "The step's fault flags (omnidrive.Faults)." = |o, py| Ok(faults(py, o.faults)?.unbind());
    slipping: "bool", "-", "The slip monitor's debounced flag." = |o, py| any(py, o.slipping);
    slip_level: "float", "1", "This sample's slip level |P m| / max(rms(m), noise floor)." = |o, py| any(py, o.slip_level);
    slip_magnitude: "float", "m/s", "This sample's slip residual norm |P m|." = |o, py| any(py, o.slip_magnitude);
    slip_wheel: "int", "-", "The single slipping wheel (0-based; five or more wheels), -1 for none." = |o, py| any(py, o.slip_wheel.map_or(-1, |w| w as i64));
    omnidirectional: "bool", "-", "False when the healthy motors no longer span every motion." = |o, py| any(py, o.omnidirectional);
    estimate: "FloatArray", "m/s, m/s, rad/s", "The estimated body twist (vx, vy, omega)." = |o, py| vec3(py, [o.estimate.vx, o.estimate.vy, o.estimate.omega]);
    reference: "FloatArray", "m/s, m/s, rad/s", "The limited reference twist the loops track." = |o, py| vec3(py, [o.reference.vx, o.reference.vy, o.reference.omega]);
    pose: "FloatArray", "m, m, rad", "The odometry pose (x, y, heading) in the world frame." = |o, py| vec3(py, [o.pose.x, o.pose.y, o.pose.heading]);
    acceleration_scale: "float", "1", "The share (0..1] of the wanted acceleration the traction limits allowed." = |o, py| any(py, o.acceleration_scale);
    wheel_speed_scale: "float", "1", "The share (0..1] of the commanded twist the wheel-speed limit allowed." = |o, py| any(py, o.wheel_speed_scale);
}

/// Rebuilds a pickled step result.
#[pyfunction]
pub fn _restore_step_result(py: Python<'_>, values: &Bound<'_, PyDict>) -> PyResult<StepResult> {
    StepResult::from_values(py, values)
}

fn equal(py: Python<'_>, a: &Py<PyAny>, b: &Py<PyAny>) -> PyResult<bool> {
    let np = py.import("numpy")?;
    let (a, b) = (a.bind(py), b.bind(py));
    if a.cast::<numpy::PyUntypedArray>().is_ok() || b.cast::<numpy::PyUntypedArray>().is_ok() {
        return np.call_method1("array_equal", (a, b))?.is_truthy();
    }
    a.eq(b)
}

#[pymethods]
impl StepResult {
    /// `(name, type, unit, meaning)` of every field.
    #[classattr]
    #[allow(non_snake_case)]
    fn FIELDS() -> Vec<(&'static str, &'static str, &'static str, &'static str)> {
        STEP_FIELDS.to_vec()
    }

    /// The fields as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in self.values() {
            d.set_item(k, v.bind(py))?;
        }
        Ok(d)
    }

    /// `result["forces"]` is `result.forces`.
    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        self.values()
            .into_iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v.bind(py).clone())
            .ok_or_else(|| pyo3::exceptions::PyKeyError::new_err(key.to_string()))
    }

    fn keys(&self) -> Vec<&'static str> {
        STEP_FIELDS.iter().map(|f| f.0).collect()
    }

    fn __eq__(&self, py: Python<'_>, other: &Bound<'_, PyAny>) -> PyResult<bool> {
        let Ok(o) = other.cast::<StepResult>() else { return Ok(false) };
        for ((_, a), (_, b)) in self.values().into_iter().zip(o.get().values()) {
            if !equal(py, a, b)? {
                return Ok(false);
            }
        }
        Ok(true)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let mut parts = Vec::new();
        for (k, v) in self.values() {
            parts.push(format!("{k}={}", v.bind(py).repr()?));
        }
        Ok(format!("StepResult({})", parts.join(", ")))
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> crate::errors::Reduce<'py, (Bound<'py, PyDict>,)> {
        Ok((py.import("omnidrive._core")?.getattr("_restore_step_result")?, (self.to_dict(py)?,)))
    }
}

/// The controller of a scenario's robot.
pub fn build_controller(s: &Scenario) -> Result<Box<dyn DynController>> {
    let n = omni_sim::model::wheel_count(&s.robot.layout);
    for_wheels!(n, N => (|| -> Result<Box<dyn DynController>> {
        let m = omni_sim::model::build::<N>(s)?;
        let c = omni_core::Controller::new(m.robot, m.config).map_err(SimError::core("controller"))?;
        Ok(Box::new(c))
    })())
}

/// A recorded flag (0 or 1).
fn flag(x: f64) -> bool {
    x > 0.5
}

const STEP: f64 = 1.0;
const HEALTHY: f64 = 2.0;
const POSE: f64 = 3.0;

/// A controller and what it was made from and given.
struct State {
    inner: Box<dyn DynController>,
    scenario: String,
    events: Vec<f64>,
    steps: u64,
}

impl State {
    fn step(&mut self, cmd: Option<CommandIn>, speeds: &[f64], gyro: Option<f64>, dt: f64) -> Result<StepOut> {
        let out = self.inner.step(cmd, speeds, gyro, dt)?;
        self.events.push(STEP);
        match cmd {
            Some(c) => self.events.extend([
                1.0,
                c.twist[0],
                c.twist[1],
                c.twist[2],
                f64::from(u8::from(c.field)),
                c.center[0],
                c.center[1],
            ]),
            None => self.events.push(0.0),
        }
        match gyro {
            Some(g) => self.events.extend([1.0, g]),
            None => self.events.push(0.0),
        }
        self.events.push(dt);
        self.events.extend_from_slice(speeds);
        self.steps += 1;
        Ok(out)
    }

    fn set_healthy(&mut self, mask: &[bool]) -> Result<bool> {
        let out = self.inner.set_healthy(mask)?;
        self.events.push(HEALTHY);
        self.events.extend(mask.iter().map(|h| f64::from(u8::from(*h))));
        Ok(out)
    }

    fn reset_pose(&mut self, pose: [f64; 3]) -> Result<()> {
        self.inner.reset_pose(pose)?;
        self.events.push(POSE);
        self.events.extend(pose);
        Ok(())
    }

    /// A fresh controller for `scenario` with `events` replayed.
    fn replay(scenario: &str, events: &[f64]) -> Result<Self> {
        let s = parse_json(scenario, None)?;
        let mut state =
            State { inner: build_controller(&s)?, scenario: scenario.to_string(), events: Vec::new(), steps: 0 };
        let n = state.inner.n();
        let corrupt = || Error::Controller("cannot restore the controller: its record is corrupt".into());
        let mut k = 0;
        let mut take = |len: usize| -> Result<&[f64]> {
            let s = events.get(k..k + len).ok_or_else(corrupt)?;
            k += len;
            Ok(s)
        };
        loop {
            let tag = match take(1) {
                Ok(t) => t[0],
                Err(_) => break,
            };
            if tag == STEP {
                let cmd = if flag(take(1)?[0]) {
                    let c = take(6)?;
                    Some(CommandIn { twist: [c[0], c[1], c[2]], field: flag(c[3]), center: [c[4], c[5]] })
                } else {
                    None
                };
                let gyro = if flag(take(1)?[0]) { Some(take(1)?[0]) } else { None };
                let dt = take(1)?[0];
                let speeds = take(n)?.to_vec();
                state.step(cmd, &speeds, gyro, dt)?;
            } else if tag == HEALTHY {
                let mask: Vec<bool> = take(n)?.iter().map(|x| flag(*x)).collect();
                state.set_healthy(&mask)?;
            } else if tag == POSE {
                let p = take(3)?;
                state.reset_pose([p[0], p[1], p[2]])?;
            } else {
                return Err(corrupt());
            }
        }
        Ok(state)
    }
}

/// omni-core's firmware controller, configured from a scenario's robot and controller
/// sections (None: the default robot). Usable from any thread; pickles and copies with its
/// state.
#[pyclass(name = "Controller", module = "omnidrive", frozen)]
pub struct PyController {
    state: Mutex<State>,
}

impl PyController {
    fn lock(&self) -> Result<MutexGuard<'_, State>> {
        self.state
            .lock()
            .map_err(|_| Error::Internal("the controller's state was lost in an earlier internal error".into()))
    }
}

/// Rebuilds a pickled controller by replaying its record.
#[pyfunction]
pub fn _restore_controller(scenario: &str, events: &[u8]) -> PyResult<PyController> {
    Ok(guard(|| {
        let floats = crate::arrays::floats_of_bytes(events);
        Ok(PyController { state: Mutex::new(State::replay(scenario, &floats)?) })
    })?)
}

/// A scenario argument as JSON, by `omnidrive._sim`'s rules (None: the default robot).
fn scenario_json(py: Python<'_>, scenario: Option<&Bound<'_, PyAny>>) -> Result<String> {
    let f = py.import("omnidrive._sim")?.getattr("_controller_scenario_json")?;
    Ok(f.call1((scenario,))?.extract()?)
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (scenario = None))]
    fn new(py: Python<'_>, scenario: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        Ok(guard(|| {
            let json = scenario_json(py, scenario)?;
            let s = parse_json(&json, None)?;
            let inner = build_controller(&s)?;
            Ok(Self { state: Mutex::new(State { inner, scenario: json, events: Vec::new(), steps: 0 }) })
        })?)
    }

    /// Number of wheels.
    #[getter]
    fn n(&self) -> PyResult<usize> {
        Ok(self.lock()?.inner.n())
    }

    /// Steps taken so far.
    #[getter]
    fn steps(&self) -> PyResult<u64> {
        Ok(self.lock()?.steps)
    }

    /// The motors the allocation uses (False: declared failed).
    #[getter]
    fn healthy(&self) -> PyResult<Vec<bool>> {
        Ok(self.lock()?.inner.healthy())
    }

    /// The odometry pose (x, y, heading) in m, m, rad.
    #[getter]
    fn pose<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let p = self.lock()?.inner.pose();
        Ok(numpy::PyArray1::from_slice(py, &p))
    }

    /// Declares the motors that give torque (wheel order); returns whether the robot is
    /// still omnidirectional.
    fn set_healthy(&self, healthy: &Bound<'_, PyAny>) -> PyResult<bool> {
        Ok(guard(|| {
            // Read before the lock is taken (reading may run Python code).
            let n = self.lock()?.inner.n();
            let healthy = crate::arrays::mask(healthy, n, "healthy", Error::Controller)?;
            self.lock()?.set_healthy(&healthy)
        })?)
    }

    /// Moves the odometry to `pose` (x, y, heading in m, m, rad; or (x, y) with `heading_deg`).
    #[pyo3(signature = (pose, *, heading_deg = None))]
    fn reset_pose(
        &self,
        py: Python<'_>,
        pose: &Bound<'_, PyAny>,
        heading_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        Ok(guard(|| {
            let p = crate::angles::pose(py, Some(pose), heading_deg)?.unwrap_or([0.0; 3]);
            self.lock()?.reset_pose(p)
        })?)
    }

    /// One control step after `dt` s: `command` a twist (vx, vy, omega) or None (no new
    /// command this tick) in `frame` "body" or "field", about `center_of_rotation` (body
    /// frame, m); `wheel_speeds` the measured rim speeds (m/s); `gyro_rate` rad/s. NaN or
    /// implausible measurements or `dt` are not errors: the controller outputs its safe
    /// command (`brake`) and a fault flag, as on the robot.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(
        signature = (command, wheel_speeds, dt, frame = None, gyro_rate = None, center_of_rotation = None),
        text_signature = "($self, command, wheel_speeds, dt, frame='body', gyro_rate=None, center_of_rotation=None)"
    )]
    fn step<'py>(
        &self,
        py: Python<'py>,
        command: Option<&Bound<'py, PyAny>>,
        wheel_speeds: &Bound<'py, PyAny>,
        dt: &Bound<'py, PyAny>,
        frame: Option<&Bound<'py, PyAny>>,
        gyro_rate: Option<&Bound<'py, PyAny>>,
        center_of_rotation: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<StepResult> {
        let out = guard(|| {
            let field = match frame {
                None => false,
                Some(f) => match f.extract::<String>().as_deref() {
                    Ok("body") => false,
                    Ok("field") => true,
                    _ => {
                        return Err(Error::Controller(format!(
                            "frame: expected 'body' or 'field', got {}",
                            f.repr().map_or_else(|_| "?".into(), |r| r.to_string())
                        )));
                    }
                },
            };
            let cmd = match command {
                Some(c) if !c.is_none() => {
                    let b = batch(c, 3, "command")?;
                    if !b.single {
                        return Err(Error::Shape("command: expected one twist (vx, vy, omega)".into()));
                    }
                    let t = b.data();
                    let center = match center_of_rotation {
                        Some(p) if !p.is_none() => {
                            let b = batch(p, 2, "center_of_rotation")?;
                            let d = b.data();
                            if !b.single {
                                return Err(Error::Shape("center_of_rotation: expected (x, y)".into()));
                            }
                            [d[0], d[1]]
                        }
                        _ => [0.0, 0.0],
                    };
                    Some(CommandIn { twist: [t[0], t[1], t[2]], field, center })
                }
                _ => None,
            };
            let dt = real(dt, "dt").map_err(Error::Shape)?;
            let gyro = match gyro_rate {
                Some(g) if !g.is_none() => Some(real(g, "gyro_rate").map_err(Error::Shape)?),
                _ => None,
            };
            // The conversion can run Python code (an `__array__`, a `__float__`), which may let
            // another thread take the interpreter: the lock is not held across it, or that
            // thread, waiting for the lock with the interpreter, would deadlock this one.
            let n = self.lock()?.inner.n();
            let b = batch(wheel_speeds, n, "wheel_speeds")?;
            if !b.single {
                return Err(Error::Shape(format!("wheel_speeds: expected shape ({n},)")));
            }
            let speeds = b.data().to_vec();
            self.lock()?.step(cmd, &speeds, gyro, dt)
        })?;
        StepResult::new(py, &out)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> PyResult<bool> {
        let Ok(o) = other.cast::<PyController>() else { return Ok(false) };
        if std::ptr::eq(self, o.get()) {
            return Ok(true);
        }
        let a = self.lock()?.inner.state();
        let b = o.get().lock()?.inner.state();
        Ok(a == b)
    }

    fn __repr__(&self) -> PyResult<String> {
        let s = self.lock()?;
        let (mode, allocation) = s.inner.describe();
        let p = s.inner.pose();
        let failed: Vec<String> =
            s.inner.healthy().iter().enumerate().filter(|(_, h)| !**h).map(|(k, _)| k.to_string()).collect();
        let failed = if failed.is_empty() { String::new() } else { format!(", motors {} failed", failed.join(", ")) };
        Ok(format!(
            "<omnidrive.Controller: {} wheels, {mode}, {allocation}, {} steps, pose ({:.3} m, {:.3} m, {:.3} rad){failed}>",
            s.inner.n(),
            s.steps,
            p[0],
            p[1],
            p[2]
        ))
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> crate::errors::Reduce<'py, (String, Bound<'py, PyBytes>)> {
        // Copied out under the lock, which is released before the import runs Python code.
        let (scenario, bytes): (String, Vec<u8>) = {
            let s = self.lock()?;
            (s.scenario.clone(), crate::arrays::bytes_of_floats(&s.events))
        };
        Ok((py.import("omnidrive._core")?.getattr("_restore_controller")?, (scenario, PyBytes::new(py, &bytes))))
    }

    fn __copy__(&self) -> PyResult<Self> {
        let s = self.lock()?;
        Ok(Self {
            state: Mutex::new(State {
                inner: s.inner.clone_box(),
                scenario: s.scenario.clone(),
                events: s.events.clone(),
                steps: s.steps,
            }),
        })
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        self.__copy__()
    }
}
