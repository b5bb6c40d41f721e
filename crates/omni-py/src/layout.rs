//! `omnidrive.Layout`: omni-core's validated layouts, any wheel count.

use std::hash::{Hash, Hasher};

use omni_core::{Layout, Wheel};
use omni_sim::scenario::{LayoutSpec, WheelSpec};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::angles::{Kind, Turn, angle, angle_values};
use crate::arrays::{batch, points, real, scalars_out, vector};
use crate::dispatch::{DynLayout, layout_from_wheels, layout_radial, layout_regular};
use crate::errors::{Error, Result, guard};

/// How a layout was made: what pickling, `repr` and scenarios need to make it again,
/// bit for bit (the presets keep their closed-form pseudoinverses).
#[derive(Clone, Debug, PartialEq)]
pub enum Recipe {
    /// `Layout(axis_angles, distances, roller_angles)`.
    Radial { axis: Vec<f64>, distances: Vec<f64>, rollers: Vec<f64> },
    /// `Layout.from_wheels(positions, drive_angles, roller_angles)`.
    Wheels { positions: Vec<[f64; 2]>, drive: Vec<f64>, rollers: Vec<f64> },
    /// `Layout.symmetric4(phi, robot_radius)`.
    Symmetric4 { phi: f64, radius: f64 },
    /// `Layout.asymmetric4(phi, theta, robot_radius)`.
    Asymmetric4 { phi: f64, theta: f64, radius: f64 },
    /// `Layout.regular(n, robot_radius, offset)`.
    Regular { n: usize, radius: f64, offset: f64 },
    /// `Layout.mecanum(half_length, half_width)`.
    Mecanum { half_length: f64, half_width: f64 },
}

impl Recipe {
    /// The constructor's name.
    pub fn kind(&self) -> &'static str {
        match self {
            Recipe::Radial { .. } => "radial",
            Recipe::Wheels { .. } => "from_wheels",
            Recipe::Symmetric4 { .. } => "symmetric4",
            Recipe::Asymmetric4 { .. } => "asymmetric4",
            Recipe::Regular { .. } => "regular",
            Recipe::Mecanum { .. } => "mecanum",
        }
    }

    /// Builds the layout.
    pub fn build(&self) -> Result<Box<dyn DynLayout>> {
        Ok(match self {
            Recipe::Radial { axis, distances, rollers } => layout_radial(axis, distances, rollers)?,
            Recipe::Wheels { positions, drive, rollers } => {
                if drive.len() != positions.len() || rollers.len() != positions.len() {
                    return Err(Error::Shape("positions, drive_angles and roller_angles differ in length".into()));
                }
                let wheels: Vec<Wheel<f64>> = (0..positions.len())
                    .map(|k| Wheel::new(positions[k][0], positions[k][1], drive[k], rollers[k]))
                    .collect();
                layout_from_wheels(&wheels)?
            }
            Recipe::Symmetric4 { phi, radius } => Box::new(Layout::<f64, 4>::symmetric4(*phi, *radius)?),
            Recipe::Asymmetric4 { phi, theta, radius } => {
                Box::new(Layout::<f64, 4>::asymmetric4(*phi, *theta, *radius)?)
            }
            Recipe::Regular { n, radius, offset } => layout_regular(*n, *radius, *offset)?,
            Recipe::Mecanum { half_length, half_width } => {
                Box::new(Layout::<f64, 4>::mecanum(*half_length, *half_width)?)
            }
        })
    }

    /// The arguments of [`restore_layout`].
    fn args<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        match self {
            Recipe::Radial { axis, distances, rollers } => {
                (axis.clone(), distances.clone(), rollers.clone()).into_pyobject(py)
            }
            Recipe::Wheels { positions, drive, rollers } => {
                let p: Vec<(f64, f64)> = positions.iter().map(|p| (p[0], p[1])).collect();
                (p, drive.clone(), rollers.clone()).into_pyobject(py)
            }
            Recipe::Symmetric4 { phi, radius } => (*phi, *radius).into_pyobject(py),
            Recipe::Asymmetric4 { phi, theta, radius } => (*phi, *theta, *radius).into_pyobject(py),
            Recipe::Regular { n, radius, offset } => (*n, *radius, *offset).into_pyobject(py),
            Recipe::Mecanum { half_length, half_width } => (*half_length, *half_width).into_pyobject(py),
        }
    }

    /// The parameters in words, for `repr`.
    fn describe(&self) -> String {
        let list = |v: &[f64]| v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ");
        match self {
            Recipe::Radial { axis, .. } => format!("axis angles [{}] rad", list(axis)),
            Recipe::Wheels { .. } => "wheels".to_string(),
            Recipe::Symmetric4 { phi, .. } => format!("phi={phi:.4} rad"),
            Recipe::Asymmetric4 { phi, theta, .. } => format!("phi={phi:.4} rad, theta={theta:.4} rad"),
            Recipe::Regular { offset, .. } => format!("offset={offset:.4} rad"),
            Recipe::Mecanum { half_length, half_width } => format!(
                "half_length={} m, half_width={} m",
                crate::arrays::short(*half_length),
                crate::arrays::short(*half_width)
            ),
        }
    }
}

/// A real-number argument of a layout constructor.
fn number(obj: &Bound<'_, PyAny>, name: &str) -> Result<f64> {
    real(obj, name).map_err(Error::Layout)
}

/// A layout's angle argument `name`, in radians (`rad`) or degrees (`deg`, `{name}_deg`),
/// within a full turn: None when neither is given.
fn layout_angle(
    py: Python<'_>,
    rad: Option<&Bound<'_, PyAny>>,
    deg: Option<&Bound<'_, PyAny>>,
    name: &str,
    kind: Kind,
) -> Result<Option<f64>> {
    angle(py, rad, deg, name, kind, Turn::Within, Error::Layout)
}

/// A layout's angles (a number for every wheel, or `n` of them), as [`layout_angle`]; None
/// when neither is given.
fn layout_angles(
    py: Python<'_>,
    rad: Option<&Bound<'_, PyAny>>,
    deg: Option<&Bound<'_, PyAny>>,
    n: usize,
    name: &str,
    kind: Kind,
) -> Result<Option<Vec<f64>>> {
    let Some((v, single)) = angle_values(py, rad, deg, name, kind, Turn::Within, Error::Layout)? else {
        return Ok(None);
    };
    let v = match (single, v.len()) {
        (true, 1) => vec![v[0]; n],
        (false, len) if len == n => v,
        (_, len) => return Err(Error::Shape(format!("{name}: expected a number or shape ({n},), got shape ({len},)"))),
    };
    Ok(Some(v))
}

/// A required number not given.
fn missing_number(name: &str) -> Error {
    Error::Layout(format!("{name}: missing"))
}

/// A required argument given neither in radians nor in degrees.
fn missing(name: &str) -> Error {
    Error::Layout(format!("{name}: missing (give {name} in radians or {name}_deg in degrees)"))
}

/// Directions in rad (or `direction_deg`), a number or an array: the methods' first argument.
fn directions(
    py: Python<'_>,
    direction: Option<&Bound<'_, PyAny>>,
    direction_deg: Option<&Bound<'_, PyAny>>,
) -> Result<(Vec<f64>, bool)> {
    angle_values(py, direction, direction_deg, "direction", Kind::Periodic, Turn::Any, Error::Shape)?
        .ok_or_else(|| missing("direction"))
}

/// A validated layout of Swedish wheels (omni or mecanum); see the package documentation.
#[pyclass(name = "Layout", module = "omnidrive", frozen)]
pub struct PyLayout {
    pub inner: Box<dyn DynLayout>,
    pub recipe: Recipe,
}

impl PyLayout {
    /// A layout from its recipe.
    pub fn from_recipe(recipe: Recipe) -> Result<Self> {
        Ok(Self { inner: recipe.build()?, recipe })
    }

    /// The scenario's layout section for this layout (degrees, as scenarios have them).
    pub fn scenario_spec(&self) -> LayoutSpec {
        let deg = f64::to_degrees;
        match &self.recipe {
            Recipe::Symmetric4 { phi, radius } => LayoutSpec::Symmetric4 { phi_deg: deg(*phi), radius: *radius },
            Recipe::Asymmetric4 { phi, theta, radius } => {
                LayoutSpec::Asymmetric4 { phi_deg: deg(*phi), theta_deg: deg(*theta), radius: *radius }
            }
            Recipe::Regular { n, radius, offset } => {
                LayoutSpec::Regular { wheels: *n, radius: *radius, offset_deg: deg(*offset) }
            }
            Recipe::Mecanum { half_length, half_width } => {
                LayoutSpec::Mecanum { half_length: *half_length, half_width: *half_width }
            }
            Recipe::Radial { .. } | Recipe::Wheels { .. } => LayoutSpec::Wheels {
                wheel: self
                    .inner
                    .wheels()
                    .iter()
                    .map(|w| WheelSpec {
                        x: w.position.x,
                        y: w.position.y,
                        drive_deg: deg(w.drive_angle),
                        roller_deg: deg(w.roller_angle),
                    })
                    .collect(),
            },
        }
    }
}

/// Rebuilds a pickled layout.
#[pyfunction]
pub fn _restore_layout(kind: &str, args: &Bound<'_, PyTuple>) -> PyResult<PyLayout> {
    Ok(guard(|| {
        let recipe = match kind {
            "radial" => {
                let (axis, distances, rollers): (Vec<f64>, Vec<f64>, Vec<f64>) = args.extract()?;
                Recipe::Radial { axis, distances, rollers }
            }
            "from_wheels" => {
                let (p, drive, rollers): (Vec<(f64, f64)>, Vec<f64>, Vec<f64>) = args.extract()?;
                Recipe::Wheels { positions: p.into_iter().map(|(x, y)| [x, y]).collect(), drive, rollers }
            }
            "symmetric4" => {
                let (phi, radius): (f64, f64) = args.extract()?;
                Recipe::Symmetric4 { phi, radius }
            }
            "asymmetric4" => {
                let (phi, theta, radius): (f64, f64, f64) = args.extract()?;
                Recipe::Asymmetric4 { phi, theta, radius }
            }
            "regular" => {
                let (n, radius, offset): (usize, f64, f64) = args.extract()?;
                Recipe::Regular { n, radius, offset }
            }
            "mecanum" => {
                let (half_length, half_width): (f64, f64) = args.extract()?;
                Recipe::Mecanum { half_length, half_width }
            }
            other => return Err(Error::Layout(format!("unknown layout kind {other:?}"))),
        };
        PyLayout::from_recipe(recipe)
    })?)
}

fn hash_f64(x: f64, h: &mut impl Hasher) {
    (x + 0.0).to_bits().hash(h); // -0.0 and 0.0 compare equal, so they hash alike
}

#[pymethods]
impl PyLayout {
    /// The paper's radial wheels: motor axes at `axis_angles` (rad from the x axis; or
    /// `axis_angles_deg`), contact points `distances` m from the centre along them, rollers
    /// at `roller_angles` (rad; or `roller_angles_deg`).
    #[new]
    #[pyo3(
        signature = (axis_angles = None, distances = None, roller_angles = None, *, axis_angles_deg = None, roller_angles_deg = None),
        text_signature = "(axis_angles=None, distances=1.0, roller_angles=0.0, *, axis_angles_deg=None, roller_angles_deg=None)"
    )]
    fn new(
        py: Python<'_>,
        axis_angles: Option<&Bound<'_, PyAny>>,
        distances: Option<&Bound<'_, PyAny>>,
        roller_angles: Option<&Bound<'_, PyAny>>,
        axis_angles_deg: Option<&Bound<'_, PyAny>>,
        roller_angles_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(guard(|| {
            let (axis, single) = angle_values(
                py,
                axis_angles,
                axis_angles_deg,
                "axis_angles",
                Kind::Periodic,
                Turn::Within,
                Error::Layout,
            )?
            .ok_or_else(|| missing("axis_angles"))?;
            if single {
                return Err(Error::Shape("axis_angles: expected shape (n,), got a number".into()));
            }
            let n = axis.len();
            let distances = match distances {
                Some(d) => vector(d, n, "distances")?,
                None => vec![1.0; n],
            };
            let rollers = layout_angles(py, roller_angles, roller_angles_deg, n, "roller_angles", Kind::Bounded)?
                .unwrap_or_else(|| vec![0.0; n]);
            Self::from_recipe(Recipe::Radial { axis, distances, rollers })
        })?)
    }

    /// Wheels at `positions` ((n, 2), m) driving along `drive_angles` (rad; or
    /// `drive_angles_deg`), rollers at `roller_angles` (rad, 0 omni, +-pi/4 mecanum; or
    /// `roller_angles_deg`).
    #[staticmethod]
    #[pyo3(
        signature = (positions, drive_angles = None, roller_angles = None, *, drive_angles_deg = None, roller_angles_deg = None),
        text_signature = "(positions, drive_angles=None, roller_angles=0.0, *, drive_angles_deg=None, roller_angles_deg=None)"
    )]
    fn from_wheels(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        drive_angles: Option<&Bound<'_, PyAny>>,
        roller_angles: Option<&Bound<'_, PyAny>>,
        drive_angles_deg: Option<&Bound<'_, PyAny>>,
        roller_angles_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(guard(|| {
            let positions = points(positions, "positions")?;
            let n = positions.len();
            let drive = layout_angles(py, drive_angles, drive_angles_deg, n, "drive_angles", Kind::Periodic)?
                .ok_or_else(|| missing("drive_angles"))?;
            let rollers = layout_angles(py, roller_angles, roller_angles_deg, n, "roller_angles", Kind::Bounded)?
                .unwrap_or_else(|| vec![0.0; n]);
            Self::from_recipe(Recipe::Wheels { positions, drive, rollers })
        })?)
    }

    /// The paper's symmetric four-wheel robot: motor axes at `phi` rad (or `phi_deg`),
    /// wheels `robot_radius` m from the centre; wheel 0 front-right, 1 front-left, 2
    /// rear-left, 3 rear-right (the paper's wheels 1 to 4).
    #[staticmethod]
    #[pyo3(signature = (phi = None, robot_radius = None, *, phi_deg = None), text_signature = "(phi=None, robot_radius=1.0, *, phi_deg=None)")]
    fn symmetric4(
        py: Python<'_>,
        phi: Option<&Bound<'_, PyAny>>,
        robot_radius: Option<&Bound<'_, PyAny>>,
        phi_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(guard(|| {
            let phi = layout_angle(py, phi, phi_deg, "phi", Kind::Bounded)?.ok_or_else(|| missing("phi"))?;
            let radius = robot_radius.map_or(Ok(1.0), |r| number(r, "robot_radius"))?;
            Self::from_recipe(Recipe::Symmetric4 { phi, radius })
        })?)
    }

    /// The paper's asymmetric robot: front motor axes at `phi`, rear at `theta` (rad; or
    /// `phi_deg`, `theta_deg`).
    #[staticmethod]
    #[pyo3(
        signature = (phi = None, theta = None, robot_radius = None, *, phi_deg = None, theta_deg = None),
        text_signature = "(phi=None, theta=None, robot_radius=1.0, *, phi_deg=None, theta_deg=None)"
    )]
    fn asymmetric4(
        py: Python<'_>,
        phi: Option<&Bound<'_, PyAny>>,
        theta: Option<&Bound<'_, PyAny>>,
        robot_radius: Option<&Bound<'_, PyAny>>,
        phi_deg: Option<&Bound<'_, PyAny>>,
        theta_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(guard(|| {
            let phi = layout_angle(py, phi, phi_deg, "phi", Kind::Bounded)?.ok_or_else(|| missing("phi"))?;
            let theta = layout_angle(py, theta, theta_deg, "theta", Kind::Bounded)?.ok_or_else(|| missing("theta"))?;
            let radius = robot_radius.map_or(Ok(1.0), |r| number(r, "robot_radius"))?;
            Self::from_recipe(Recipe::Asymmetric4 { phi, theta, radius })
        })?)
    }

    /// `n` radial omni wheels `robot_radius` m from the centre, wheel `k` at the angle
    /// `offset + 2 pi k / n` rad (or `offset_deg`; `n = 3`: the kiwi robot).
    #[staticmethod]
    #[pyo3(
        signature = (n, robot_radius = None, offset = None, *, offset_deg = None),
        text_signature = "(n, robot_radius=1.0, offset=0.0, *, offset_deg=None)"
    )]
    fn regular(
        py: Python<'_>,
        n: &Bound<'_, PyAny>,
        robot_radius: Option<&Bound<'_, PyAny>>,
        offset: Option<&Bound<'_, PyAny>>,
        offset_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(guard(|| {
            let count: usize = if n.is_instance_of::<pyo3::types::PyBool>() {
                return Err(Error::Layout(format!("n: expected an integer, got {n}")));
            } else {
                n.extract::<usize>().map_err(|_| Error::Layout(format!("n: expected a wheel count, got {n}")))?
            };
            let radius = robot_radius.map_or(Ok(1.0), |r| number(r, "robot_radius"))?;
            let offset = layout_angle(py, offset, offset_deg, "offset", Kind::Periodic)?.unwrap_or(0.0);
            Self::from_recipe(Recipe::Regular { n: count, radius, offset })
        })?)
    }

    /// Mecanum wheels FL, FR, RL, RR at `(+-half_length, +-half_width)` m, X rollers: wheel
    /// speeds equal WPILib's `MecanumDriveKinematics.toWheelSpeeds`.
    #[staticmethod]
    fn mecanum(half_length: &Bound<'_, PyAny>, half_width: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(guard(|| {
            let half_length = number(half_length, "half_length")?;
            let half_width = number(half_width, "half_width")?;
            Self::from_recipe(Recipe::Mecanum { half_length, half_width })
        })?)
    }

    /// The layout of a ROS 2 `mecanum_drive_controller` or `omni_wheel_drive_controller`
    /// parameter file (YAML path) or dict; see `omnidrive.ros2`.
    #[staticmethod]
    #[pyo3(signature = (source, controller = None))]
    fn from_ros2_params<'py>(
        py: Python<'py>,
        source: &Bound<'py, PyAny>,
        controller: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let read = py.import("omnidrive.ros2")?.getattr("read_params")?;
        read.call1((source, controller))?.getattr("layout")
    }

    /// The layout of a WPILib `MecanumDriveKinematics` (robotpy-wpimath): its wheels in
    /// WPILib's order FL, FR, RL, RR at its positions; see `omnidrive.wpilib`.
    #[staticmethod]
    fn from_wpilib<'py>(py: Python<'py>, kinematics: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        py.import("omnidrive.wpilib")?.getattr("layout_from_kinematics")?.call1((kinematics,))
    }

    /// Number of wheels.
    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }

    /// The constructor that made it: "symmetric4", "asymmetric4", "regular", "mecanum",
    /// "radial" (`Layout(...)`) or "from_wheels".
    #[getter]
    fn kind(&self) -> &'static str {
        self.recipe.kind()
    }

    /// R in m: the preset's radius, else the mean wheel distance from the centre.
    #[getter]
    fn robot_radius(&self) -> f64 {
        self.inner.radius()
    }

    /// Contact points (n, 2), m, in the body frame.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        let w = self.inner.wheels();
        let a =
            numpy::ndarray::Array2::from_shape_fn(
                (w.len(), 2),
                |(k, c)| if c == 0 { w[k].position.x } else { w[k].position.y },
            );
        numpy::IntoPyArray::into_pyarray(a, py)
    }

    /// Drive-direction angles (n,), rad from the body x axis.
    #[getter]
    fn drive_angles<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        numpy::PyArray1::from_vec(py, self.inner.wheels().iter().map(|w| w.drive_angle).collect())
    }

    /// Roller angles (n,), rad (0 omni, +-pi/4 mecanum).
    #[getter]
    fn roller_angles<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        numpy::PyArray1::from_vec(py, self.inner.wheels().iter().map(|w| w.roller_angle).collect())
    }

    /// The velocity coupling matrix D (n, 3): wheel speeds = D twist.
    #[getter(D)]
    fn d<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        self.inner.d(py)
    }

    /// Its pseudoinverse D+ (3, n): twist = D+ wheel speeds.
    #[getter(D_pinv)]
    fn d_pinv<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        self.inner.d_pinv(py)
    }

    /// The projector I - D D+ (n, n): slip residual = P wheel speeds.
    #[getter(P)]
    fn p<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        self.inner.projector(py)
    }

    /// An orthonormal basis (n, n - 3) of the wheel speeds (or forces) no rigid motion makes.
    #[getter]
    fn kernel<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        self.inner.kernel(py)
    }

    /// Wheel speeds (m/s) for a twist (3,) or twists (k, 3).
    fn to_wheel_speeds<'py>(&self, py: Python<'py>, twist: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| self.inner.to_wheel_speeds(py, &batch(twist, 3, "twist")?))?)
    }

    /// The least-squares twist for wheel speeds (n,) or (k, n).
    fn to_twist<'py>(&self, py: Python<'py>, wheel_speeds: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| self.inner.to_twist(py, &batch(wheel_speeds, self.inner.n(), "wheel_speeds")?))?)
    }

    /// `(I - D D+) m`: zero for consistent wheel speeds.
    fn slip_residual<'py>(&self, py: Python<'py>, wheel_speeds: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| self.inner.slip_residual(py, &batch(wheel_speeds, self.inner.n(), "wheel_speeds")?))?)
    }

    /// The nearest consistent wheel speeds `D D+ m`.
    fn make_consistent<'py>(&self, py: Python<'py>, wheel_speeds: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| self.inner.make_consistent(py, &batch(wheel_speeds, self.inner.n(), "wheel_speeds")?))?)
    }

    /// The share (0..1) of the motion the rollers provide along heading(s) in rad (or
    /// `direction_deg`; Fig. 9).
    #[pyo3(signature = (direction = None, *, direction_deg = None))]
    fn roller_share<'py>(
        &self,
        py: Python<'py>,
        direction: Option<&Bound<'py, PyAny>>,
        direction_deg: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| {
            let (h, single) = directions(py, direction, direction_deg)?;
            let out = h.iter().map(|x| self.inner.roller_share(*x)).collect::<Result<Vec<f64>>>()?;
            scalars_out(py, out, single)
        })?)
    }

    /// Effective motors along heading(s) in rad (or `direction_deg`; Fig. 4); `healthy`
    /// masks failed motors.
    #[pyo3(signature = (direction = None, healthy = None, *, direction_deg = None))]
    fn effective_motors<'py>(
        &self,
        py: Python<'py>,
        direction: Option<&Bound<'py, PyAny>>,
        healthy: Option<&Bound<'py, PyAny>>,
        direction_deg: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| {
            let (h, single) = directions(py, direction, direction_deg)?;
            let n = self.inner.n();
            let mask = match healthy.filter(|h| !h.is_none()) {
                Some(h) => crate::arrays::mask(h, n, "healthy", Error::Shape)?,
                None => vec![true; n],
            };
            let out = h.iter().map(|x| self.inner.effective_motors(*x, &mask)).collect::<Result<Vec<f64>>>()?;
            scalars_out(py, out, single)
        })?)
    }

    /// The top speed (m/s) of a pure translation along heading(s) in rad (or
    /// `direction_deg`) when no rim may exceed `max_wheel_speed` m/s.
    #[pyo3(signature = (direction = None, max_wheel_speed = None, *, direction_deg = None))]
    fn top_speed<'py>(
        &self,
        py: Python<'py>,
        direction: Option<&Bound<'py, PyAny>>,
        max_wheel_speed: Option<&Bound<'py, PyAny>>,
        direction_deg: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| {
            let (h, single) = directions(py, direction, direction_deg)?;
            let limit = number(max_wheel_speed.ok_or_else(|| missing_number("max_wheel_speed"))?, "max_wheel_speed")?;
            let out = h.iter().map(|x| self.inner.top_speed(*x, limit)).collect::<Result<Vec<f64>>>()?;
            scalars_out(py, out, single)
        })?)
    }

    /// The twist(s) scaled so that no rim exceeds `max_wheel_speed` m/s, keeping the
    /// direction (`priority`: "uniform" scales everything, "rotation" keeps the rotation,
    /// "translation" the translation), and the factor applied: `(twist, factor)`, or
    /// `((k, 3), (k,))` for a batch.
    #[pyo3(signature = (twist, max_wheel_speed, priority = "uniform"))]
    fn desaturate<'py>(
        &self,
        py: Python<'py>,
        twist: &Bound<'py, PyAny>,
        max_wheel_speed: &Bound<'py, PyAny>,
        priority: &str,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        Ok(guard(|| {
            let limit = number(max_wheel_speed, "max_wheel_speed")?;
            if !(limit.is_finite() && limit > 0.0) {
                return Err(Error::Core(omni_core::Error::NonPositive { what: "max_wheel_speed", wheel: None }));
            }
            let rows = batch(twist, 3, "twist")?;
            let (twists, factors) = self.inner.desaturate(py, &rows, limit, crate::dispatch::priority(priority)?)?;
            Ok((twists, scalars_out(py, factors, rows.single)?))
        })?)
    }

    /// The scenario's `robot.layout` section for this layout (JSON; angles in degrees).
    fn _scenario_layout(&self) -> PyResult<String> {
        Ok(guard(|| serde_json::to_string(&self.scenario_spec()).map_err(|e| Error::Internal(e.to_string())))?)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyLayout>().is_ok_and(|o| self.inner.equals(o.get().inner.as_ref()))
    }

    fn __hash__(&self) -> u64 {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for w in self.inner.wheels() {
            for x in [w.position.x, w.position.y, w.drive_angle, w.roller_angle] {
                hash_f64(x, &mut h);
            }
        }
        hash_f64(self.inner.radius(), &mut h);
        h.finish()
    }

    fn __repr__(&self) -> String {
        format!(
            "<omnidrive.Layout {}: {} wheels, R={} m, {}>",
            self.recipe.kind(),
            self.inner.n(),
            crate::arrays::short(self.inner.radius()),
            self.recipe.describe()
        )
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> crate::errors::Reduce<'py, (String, Bound<'py, PyTuple>)> {
        let restore = py.import("omnidrive._core")?.getattr("_restore_layout")?;
        Ok((restore, (self.recipe.kind().to_string(), self.recipe.args(py)?)))
    }

    fn __copy__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __deepcopy__<'py>(slf: PyRef<'py, Self>, _memo: &Bound<'py, PyAny>) -> PyRef<'py, Self> {
        slf
    }
}
