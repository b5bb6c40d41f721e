//! `omnidrive._core`: thin pyo3/numpy wrappers of omni-core and omni-sim. The public,
//! validated API is the Python package around it (`python/omnidrive`); this module takes
//! contiguous float64 arrays that the Python side has already checked, and processes
//! batches in Rust (large ones with the interpreter released).
#![forbid(unsafe_code)]

use nalgebra::{DMatrix, SVector, Vector2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use omni_core::{Acceleration, Command, Controller, Layout, Measurements, Robot, Twist, Wheel};
use omni_sim::Scenario;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};
use rayon::prelude::*;

mod replay;

/// Batches at least this long are processed with the interpreter released.
const DETACH_ROWS: usize = 4096;

/// An error of the package's hierarchy (`omnidrive.errors`), falling back to ValueError.
fn error(py: Python<'_>, class: &str, msg: String) -> PyErr {
    let ty = py
        .import("omnidrive.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
    match ty {
        Ok(t) => PyErr::from_type(t, msg),
        Err(_) => PyValueError::new_err(msg),
    }
}

fn layout_error(py: Python<'_>, e: omni_core::Error) -> PyErr {
    error(py, "LayoutError", e.to_string())
}

macro_rules! any_n {
    ($name:ident, $inner:ident) => {
        // One value per Python object: the size difference costs nothing worth a Box.
        #[allow(clippy::large_enum_variant)]
        #[derive(Clone)]
        enum $name {
            N3($inner<f64, 3>),
            N4($inner<f64, 4>),
            N5($inner<f64, 5>),
            N6($inner<f64, 6>),
            N7($inner<f64, 7>),
            N8($inner<f64, 8>),
        }
    };
}
any_n!(AnyLayout, Layout);
any_n!(AnyRobot, Robot);

/// Runs `$body` with `$v` bound to the inner value and `N` to its wheel count.
macro_rules! dispatch {
    ($e:expr, $enum:ident, $v:ident => $body:expr) => {
        match $e {
            $enum::N3($v) => $body,
            $enum::N4($v) => $body,
            $enum::N5($v) => $body,
            $enum::N6($v) => $body,
            $enum::N7($v) => $body,
            $enum::N8($v) => $body,
        }
    };
}

/// Builds an `AnyLayout` from wheels of any count 3..=8.
fn any_layout(py: Python<'_>, wheels: Vec<Wheel<f64>>) -> PyResult<AnyLayout> {
    fn make<const N: usize>(py: Python<'_>, w: Vec<Wheel<f64>>) -> PyResult<Layout<f64, N>> {
        let arr: [Wheel<f64>; N] = w.try_into().map_err(|_| error(py, "ShapeError", "wheel count".into()))?;
        Layout::from_wheels(arr).map_err(|e| layout_error(py, e))
    }
    Ok(match wheels.len() {
        3 => AnyLayout::N3(make(py, wheels)?),
        4 => AnyLayout::N4(make(py, wheels)?),
        5 => AnyLayout::N5(make(py, wheels)?),
        6 => AnyLayout::N6(make(py, wheels)?),
        7 => AnyLayout::N7(make(py, wheels)?),
        8 => AnyLayout::N8(make(py, wheels)?),
        n => return Err(error(py, "LayoutError", format!("{n} wheels: omnidrive supports 3 to 8"))),
    })
}

/// A dense copy of a static matrix, as a numpy array.
fn to_numpy<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Bound<'py, PyArray2<f64>> {
    let rows: Vec<Vec<f64>> = (0..R).map(|r| (0..C).map(|c| m[(r, c)]).collect()).collect();
    numpy::ndarray::Array2::from_shape_fn((R, C), |(r, c)| rows[r][c]).into_pyarray(py)
}

/// Applies `f` to every row of a `(k, IN)` array, giving `(k, OUT)`.
fn map_rows<'py, const IN: usize, const OUT: usize>(
    py: Python<'py>,
    input: PyReadonlyArray2<'py, f64>,
    f: impl Fn(&SVector<f64, IN>) -> SVector<f64, OUT> + Send + Sync,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = input.as_array();
    if a.ncols() != IN {
        return Err(error(py, "ShapeError", format!("expected {IN} columns, got {}", a.ncols())));
    }
    let k = a.nrows();
    let flat: Vec<f64> = a.iter().copied().collect();
    let work = move || {
        let mut out = vec![0.0; k * OUT];
        out.par_chunks_mut(OUT).zip(flat.par_chunks(IN)).for_each(|(o, i)| {
            let r = f(&SVector::<f64, IN>::from_column_slice(i));
            o.copy_from_slice(r.as_slice());
        });
        out
    };
    let out = if k >= DETACH_ROWS { py.detach(work) } else { work() };
    numpy::ndarray::Array2::from_shape_vec((k, OUT), out)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| error(py, "ShapeError", e.to_string()))
}

/// A validated wheel layout (see `omnidrive.Layout`).
#[pyclass(name = "Layout", module = "omnidrive._core", frozen)]
struct PyLayout {
    inner: AnyLayout,
    radius: f64,
}

#[pymethods]
impl PyLayout {
    /// Wheels from contact points (m), drive angles and roller angles (rad).
    #[staticmethod]
    fn from_wheels(py: Python<'_>, x: Vec<f64>, y: Vec<f64>, drive: Vec<f64>, roller: Vec<f64>) -> PyResult<Self> {
        let wheels: Vec<Wheel<f64>> = (0..x.len()).map(|k| Wheel::new(x[k], y[k], drive[k], roller[k])).collect();
        let inner = any_layout(py, wheels)?;
        let radius = dispatch!(&inner, AnyLayout, l => l.radius());
        Ok(Self { inner, radius })
    }

    /// The paper's radial wheels; `radius` overrides the robot radius when given.
    #[staticmethod]
    #[pyo3(signature = (axis, distance, roller, radius=None))]
    fn radial(
        py: Python<'_>,
        axis: Vec<f64>,
        distance: Vec<f64>,
        roller: Vec<f64>,
        radius: Option<f64>,
    ) -> PyResult<Self> {
        for d in &distance {
            if !(d.is_finite() && *d > 0.0) {
                return Err(layout_error(py, omni_core::Error::NonPositive { what: "wheel distance", wheel: None }));
            }
        }
        let wheels: Vec<Wheel<f64>> = (0..axis.len()).map(|k| Wheel::radial(axis[k], distance[k], roller[k])).collect();
        let inner = any_layout(py, wheels)?;
        let radius = radius.unwrap_or_else(|| dispatch!(&inner, AnyLayout, l => l.radius()));
        Ok(Self { inner, radius })
    }

    /// `Layout::symmetric4` (closed-form pseudoinverse).
    #[staticmethod]
    fn symmetric4(py: Python<'_>, phi: f64, radius: f64) -> PyResult<Self> {
        Ok(Self { inner: AnyLayout::N4(Layout::symmetric4(phi, radius).map_err(|e| layout_error(py, e))?), radius })
    }

    /// `Layout::asymmetric4` (closed-form pseudoinverse).
    #[staticmethod]
    fn asymmetric4(py: Python<'_>, phi: f64, theta: f64, radius: f64) -> PyResult<Self> {
        let l = Layout::asymmetric4(phi, theta, radius).map_err(|e| layout_error(py, e))?;
        Ok(Self { inner: AnyLayout::N4(l), radius })
    }

    /// `Layout::mecanum`, order FL, FR, RL, RR.
    #[staticmethod]
    fn mecanum(py: Python<'_>, half_length: f64, half_width: f64) -> PyResult<Self> {
        let l = Layout::mecanum(half_length, half_width).map_err(|e| layout_error(py, e))?;
        let radius = l.radius();
        Ok(Self { inner: AnyLayout::N4(l), radius })
    }

    /// Number of wheels.
    #[getter]
    fn n(&self) -> usize {
        dispatch!(&self.inner, AnyLayout, l => l.n())
    }

    /// Robot radius R, m.
    #[getter]
    fn radius(&self) -> f64 {
        self.radius
    }

    /// Wheels as (x, y, drive_angle, roller_angle).
    fn wheels(&self) -> Vec<(f64, f64, f64, f64)> {
        dispatch!(&self.inner, AnyLayout, l => l.wheels().iter().map(|w| (w.position.x, w.position.y, w.drive_angle, w.roller_angle)).collect())
    }

    /// D (n x 3).
    fn d<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        dispatch!(&self.inner, AnyLayout, l => to_numpy(py, l.velocity_coupling()))
    }

    /// D+ (3 x n).
    fn d_pinv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        dispatch!(&self.inner, AnyLayout, l => to_numpy(py, l.velocity_coupling_pinv()))
    }

    /// I - D D+ (n x n).
    fn projector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        dispatch!(&self.inner, AnyLayout, l => to_numpy(py, &l.projector()))
    }

    /// (k, 3) twists to (k, n) wheel speeds.
    fn to_wheel_speeds<'py>(
        &self,
        py: Python<'py>,
        twists: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        dispatch!(&self.inner, AnyLayout, l => map_rows(py, twists, |v| l.wheel_speeds(&Twist::from_vector(v))))
    }

    /// (k, n) wheel speeds to (k, 3) twists.
    fn to_twist<'py>(
        &self,
        py: Python<'py>,
        speeds: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        dispatch!(&self.inner, AnyLayout, l => map_rows(py, speeds, |m| l.twist(m).to_vector()))
    }

    /// (k, n) slip residuals.
    fn slip_residual<'py>(
        &self,
        py: Python<'py>,
        speeds: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        dispatch!(&self.inner, AnyLayout, l => map_rows(py, speeds, |m| l.slip_residual(m)))
    }

    /// (k, n) nearest consistent wheel speeds.
    fn make_consistent<'py>(
        &self,
        py: Python<'py>,
        speeds: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        dispatch!(&self.inner, AnyLayout, l => map_rows(py, speeds, |m| l.make_consistent(m)))
    }

    /// Roller share for each heading (rad).
    fn roller_share<'py>(
        &self,
        py: Python<'py>,
        headings: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let h: Vec<f64> = headings.as_array().iter().copied().collect();
        let out: Result<Vec<f64>, _> =
            dispatch!(&self.inner, AnyLayout, l => h.iter().map(|x| l.roller_share(*x)).collect());
        Ok(out.map_err(|e| layout_error(py, e))?.into_pyarray(py))
    }

    /// Effective motors for each heading (rad), optionally with failed motors.
    #[pyo3(signature = (headings, healthy=None))]
    fn effective_motors<'py>(
        &self,
        py: Python<'py>,
        headings: PyReadonlyArray1<'py, f64>,
        healthy: Option<Vec<bool>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let h: Vec<f64> = headings.as_array().iter().copied().collect();
        let out: Result<Vec<f64>, PyErr> = dispatch!(&self.inner, AnyLayout, l => {
            let mut mask = [true; 8];
            if let Some(m) = &healthy {
                if m.len() != l.n() {
                    return Err(error(py, "ShapeError", format!("healthy: expected {} flags, got {}", l.n(), m.len())));
                }
                mask[..m.len()].copy_from_slice(m);
            }
            let mut arr = [true; _];
            let len = arr.len();
            arr.copy_from_slice(&mask[..len]);
            h.iter().map(|x| l.effective_motors_with(*x, &arr).map_err(|e| layout_error(py, e))).collect()
        });
        Ok(out?.into_pyarray(py))
    }
}

/// A robot: layout, mass and inertia (see `omnidrive.Robot`).
#[pyclass(name = "Robot", module = "omnidrive._core", frozen)]
struct PyRobot {
    inner: AnyRobot,
}

#[pymethods]
impl PyRobot {
    /// From a layout, mass (kg) and either `alpha` or `inertia` (kg m^2).
    #[new]
    #[pyo3(signature = (layout, mass, alpha=None, inertia=None))]
    fn new(py: Python<'_>, layout: &PyLayout, mass: f64, alpha: Option<f64>, inertia: Option<f64>) -> PyResult<Self> {
        let r = layout.radius;
        let i = match (alpha, inertia) {
            (_, Some(i)) => i,
            (Some(a), None) => {
                if !(a.is_finite() && a > 0.0) {
                    return Err(layout_error(py, omni_core::Error::NonPositive { what: "alpha", wheel: None }));
                }
                a * mass * r * r
            }
            (None, None) => return Err(error(py, "OmniError", "give alpha or inertia".into())),
        };
        macro_rules! mk {
            ($($v:ident),*) => {
                match &layout.inner {
                    $(AnyLayout::$v(l) => AnyRobot::$v(Robot::with_inertia(l.clone(), mass, i).map_err(|e| layout_error(py, e))?),)*
                }
            };
        }
        Ok(Self { inner: mk!(N3, N4, N5, N6, N7, N8) })
    }

    /// C (3 x n).
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        dispatch!(&self.inner, AnyRobot, r => to_numpy(py, r.force_coupling()))
    }

    /// C+ (n x 3).
    fn c_pinv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        dispatch!(&self.inner, AnyRobot, r => to_numpy(py, r.force_coupling_pinv()))
    }

    /// Moment of inertia, kg m^2.
    #[getter]
    fn inertia(&self) -> f64 {
        dispatch!(&self.inner, AnyRobot, r => r.inertia())
    }

    /// (k, n) forces to (k, 3) accelerations.
    fn accelerations<'py>(
        &self,
        py: Python<'py>,
        forces: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        dispatch!(&self.inner, AnyRobot, r => map_rows(py, forces, |f| r.accelerations(f).to_vector()))
    }

    /// (k, 3) accelerations to (k, n) least-norm forces.
    fn forces<'py>(
        &self,
        py: Python<'py>,
        accelerations: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        dispatch!(&self.inner, AnyRobot, r => map_rows(py, accelerations, |a| r.forces(&Acceleration::from_vector(a))))
    }
}

fn scenario_from_json(py: Python<'_>, json: &str) -> PyResult<Scenario> {
    serde_json::from_str(json).map_err(|e| error(py, "ScenarioError", format!("scenario: {e}")))
}

/// Reads a TOML scenario file and returns it as JSON.
#[pyfunction]
fn load_scenario(py: Python<'_>, path: &str) -> PyResult<String> {
    let s = Scenario::load(std::path::Path::new(path)).map_err(|e| error(py, "ScenarioError", e.to_string()))?;
    serde_json::to_string(&s).map_err(|e| error(py, "ScenarioError", e.to_string()))
}

/// Parses TOML text and returns the scenario as JSON.
#[pyfunction]
fn parse_scenario_toml(py: Python<'_>, text: &str) -> PyResult<String> {
    let s = Scenario::from_toml(text).map_err(|e| error(py, "ScenarioError", e.to_string()))?;
    serde_json::to_string(&s).map_err(|e| error(py, "ScenarioError", e.to_string()))
}

/// The built-in demo scenario (or the plain default with `demo=False`) as JSON.
#[pyfunction]
#[pyo3(signature = (demo=true))]
fn default_scenario(demo: bool) -> String {
    let s = if demo { Scenario::demo() } else { Scenario::default() };
    serde_json::to_string(&s).unwrap_or_default()
}

type RawResult = (Vec<String>, Vec<Vec<f64>>, String);

fn run_one(s: &Scenario) -> Result<RawResult, String> {
    let r = omni_sim::run(s, &mut |_| {}).map_err(|e| e.to_string())?;
    let names = r.log.names().to_vec();
    let cols = r.log.columns().map(|(_, c)| c.to_vec()).collect();
    Ok((names, cols, serde_json::to_string(&r.summary).map_err(|e| e.to_string())?))
}

fn to_py_result<'py>(py: Python<'py>, raw: RawResult) -> PyResult<(Bound<'py, PyDict>, String)> {
    let d = PyDict::new(py);
    for (n, c) in raw.0.into_iter().zip(raw.1) {
        d.set_item(n, c.into_pyarray(py))?;
    }
    Ok((d, raw.2))
}

/// Runs scenarios (JSON) in parallel with the interpreter released; returns, per scenario,
/// (log columns as numpy arrays, summary JSON).
#[pyfunction]
fn simulate_many<'py>(py: Python<'py>, scenarios: Vec<String>) -> PyResult<Vec<(Bound<'py, PyDict>, String)>> {
    let parsed: Vec<Scenario> = scenarios.iter().map(|j| scenario_from_json(py, j)).collect::<PyResult<_>>()?;
    let raw: Vec<Result<RawResult, String>> = py.detach(|| parsed.par_iter().map(run_one).collect());
    raw.into_iter().map(|r| r.map_err(|e| error(py, "ScenarioError", e)).and_then(|r| to_py_result(py, r))).collect()
}

/// A sampled curve: (t, value) as two numpy arrays.
type Curve<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Fig. 10 on the default robot: (t, motor speed) with V0 + E re-computed every `interval` s.
#[pyfunction]
#[pyo3(signature = (v0, interval, duration))]
fn fig10<'py>(py: Python<'py>, v0: f64, interval: Option<f64>, duration: f64) -> PyResult<Curve<'py>> {
    let c =
        omni_sim::experiments::fig10(v0, interval, duration).map_err(|e| error(py, "ScenarioError", e.to_string()))?;
    let (t, w): (Vec<f64>, Vec<f64>) = c.into_iter().unzip();
    Ok((t.into_pyarray(py), w.into_pyarray(py)))
}

macro_rules! any_controller {
    ($($v:ident = $n:literal),*) => {
        #[allow(clippy::large_enum_variant)]
        enum AnyController { $($v(Controller<f64, $n>),)* }
        fn build_controller(py: Python<'_>, s: &Scenario) -> PyResult<AnyController> {
            let err = |e: String| error(py, "ScenarioError", e);
            Ok(match omni_sim::model::wheel_count(&s.robot.layout) {
                $($n => {
                    let m = omni_sim::model::build::<$n>(s).map_err(|e| err(e.to_string()))?;
                    let (robot, cfg) = (m.robot, m.config);
                    AnyController::$v(Controller::new(robot, cfg).map_err(|e| err(e.to_string()))?)
                })*
                n => return Err(err(format!("{n} wheels: omnidrive supports 3 to 8"))),
            })
        }
    };
}
any_controller!(N3 = 3, N4 = 4, N5 = 5, N6 = 6, N7 = 7, N8 = 8);

/// omni-core's firmware controller, configured from a scenario's robot and controller.
#[pyclass(name = "Controller", module = "omnidrive._core", unsendable)]
struct PyController {
    inner: AnyController,
}

#[pymethods]
impl PyController {
    /// From a scenario (JSON).
    #[new]
    fn new(py: Python<'_>, scenario: &str) -> PyResult<Self> {
        let s = scenario_from_json(py, scenario)?;
        Ok(Self { inner: build_controller(py, &s)? })
    }

    /// Number of wheels.
    #[getter]
    fn n(&self) -> usize {
        dispatch!(&self.inner, AnyController, c => c.robot().layout().n())
    }

    /// Declares the healthy motors; returns whether the robot is still omnidirectional.
    fn set_healthy(&mut self, py: Python<'_>, healthy: Vec<bool>) -> PyResult<bool> {
        dispatch!(&mut self.inner, AnyController, c => {
            let mask = healthy.clone().try_into().map_err(|_| error(py, "ShapeError", format!("healthy: expected {} flags, got {}", c.robot().layout().n(), healthy.len())))?;
            Ok(c.set_healthy(mask))
        })
    }

    /// One control step. `command` is (vx, vy, omega) or None; `frame` "body" or "field".
    #[pyo3(signature = (command, wheel_speeds, dt, frame="body", gyro_rate=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        command: Option<(f64, f64, f64)>,
        wheel_speeds: Vec<f64>,
        dt: f64,
        frame: &str,
        gyro_rate: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let frame = match frame {
            "body" => omni_core::Frame::Body,
            "field" => omni_core::Frame::Field,
            other => return Err(error(py, "OmniError", format!("frame: expected 'body' or 'field', got {other:?}"))),
        };
        let cmd = command.map(|(vx, vy, w)| Command {
            twist: Twist::new(vx, vy, w),
            frame,
            center_of_rotation: Vector2::zeros(),
        });
        let d = PyDict::new(py);
        dispatch!(&mut self.inner, AnyController, c => {
            let n = c.robot().layout().n();
            if wheel_speeds.len() != n {
                return Err(error(py, "ShapeError", format!("wheel_speeds: expected {n} values, got {}", wheel_speeds.len())));
            }
            let m = Measurements { wheel_speeds: SVector::from_column_slice(&wheel_speeds), gyro_rate };
            let out = c.step(cmd, &m, dt);
            let st = out.status;
            d.set_item("forces", out.forces.as_slice().to_vec().into_pyarray(py))?;
            d.set_item("voltages", out.voltages.as_slice().to_vec().into_pyarray(py))?;
            d.set_item("duty", out.duty.as_slice().to_vec().into_pyarray(py))?;
            d.set_item("brake", out.brake)?;
            d.set_item("faults", st.faults.bits())?;
            d.set_item("estimate", (st.estimate.vx, st.estimate.vy, st.estimate.omega))?;
            d.set_item("reference", (st.reference.vx, st.reference.vy, st.reference.omega))?;
            d.set_item("pose", (st.pose.x, st.pose.y, st.pose.heading))?;
            d.set_item("slipping", st.slip.slipping)?;
            d.set_item("slip_level", st.slip.level)?;
            d.set_item("slip_wheel", st.slip.wheel)?;
            d.set_item("omnidirectional", st.omnidirectional)?;
            d.set_item("acceleration_scale", st.acceleration_scale)?;
        });
        Ok(d)
    }
}

/// A dense SVD-free pseudoinverse of any matrix, for tests that compare with numpy.
#[pyfunction]
fn _general_pinv<'py>(py: Python<'py>, d: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = d.as_array();
    let m = DMatrix::from_fn(a.nrows(), a.ncols(), |r, c| a[(r, c)]);
    let g = (m.transpose() * &m).try_inverse().ok_or_else(|| error(py, "LayoutError", "rank deficient".into()))?;
    let p = g * m.transpose();
    Ok(numpy::ndarray::Array2::from_shape_fn((p.nrows(), p.ncols()), |(r, c)| p[(r, c)]).into_pyarray(py))
}

/// The compiled core of omnidrive.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLayout>()?;
    m.add_class::<PyRobot>()?;
    m.add_class::<PyController>()?;
    m.add_function(wrap_pyfunction!(load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(parse_scenario_toml, m)?)?;
    m.add_function(wrap_pyfunction!(default_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(fig10, m)?)?;
    m.add_function(wrap_pyfunction!(_general_pinv, m)?)?;
    replay::register(m)?;
    Ok(())
}
