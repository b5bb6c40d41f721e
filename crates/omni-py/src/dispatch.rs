//! omni-core's const-generic types behind trait objects, so that one Python class serves
//! every wheel count.
//!
//! The wheel counts and the dispatch come from one macro, omni-sim's `with_wheel_count!`
//! (the one the simulator runs with): the traits below are implemented for every `N`, and
//! only that macro turns a runtime wheel count into a constant. [`wheel_counts`] reads the
//! supported range back from it, for messages.

use std::any::Any;

use nalgebra::{SVector, Vector2};
use numpy::PyArray2;
use omni_core::odometry::Pose;
use omni_core::{
    Acceleration, Command, Controller, Frame, Layout, Measurements, Priority, Robot, Twist, Wheel, limits::desaturate,
};
use omni_sim::{SimError, with_wheel_count};
use pyo3::prelude::*;

use crate::arrays::{Batch, map_rows, matrix};
use crate::errors::{Error, Result};

/// The supported wheel counts, `(smallest, largest)`, as omni-sim's dispatch macro has them.
pub fn wheel_counts() -> (usize, usize) {
    let ok = |n: usize| -> bool { with_wheel_count!(n, N => Ok::<usize, SimError>(N)).is_ok() };
    let lo = (0..64).find(|n| ok(*n)).unwrap_or(0);
    let hi = (lo..64).take_while(|n| ok(*n)).last().unwrap_or(lo);
    (lo, hi)
}

/// The error for an unsupported wheel count.
pub fn unsupported(n: usize) -> Error {
    let (lo, hi) = wheel_counts();
    Error::Layout(format!("{n} wheels: omnidrive supports {lo} to {hi}"))
}

/// Runs `$body` with the constant `N` for the runtime count `$n`, or fails with a message
/// that names the supported range.
macro_rules! for_wheels {
    ($n:expr, $N:ident => $body:expr) => {{
        let n: usize = $n;
        let r: std::result::Result<_, omni_sim::SimError> = omni_sim::with_wheel_count!(n, $N => Ok($body));
        r.unwrap_or_else(|_| Err($crate::dispatch::unsupported(n)))
    }};
}
pub(crate) use for_wheels;

/// An array of exactly `N` values, from a slice of that length.
pub fn array<T: Copy, const N: usize>(v: &[T], name: &str) -> Result<[T; N]> {
    v.try_into().map_err(|_| Error::Shape(format!("{name}: expected {N} values, got {}", v.len())))
}

/// What the layout classes need of `Layout<f64, N>`, for any `N`.
pub trait DynLayout: Send + Sync {
    /// Wheel count.
    fn n(&self) -> usize;
    /// Robot radius, m.
    fn radius(&self) -> f64;
    /// The wheels, in order.
    fn wheels(&self) -> Vec<Wheel<f64>>;
    /// `D`, `D+`, `P` and the kernel basis (columns) as numpy arrays.
    fn d<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>>;
    /// `D+`.
    fn d_pinv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>>;
    /// `I - D D+`.
    fn projector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>>;
    /// The kernel basis of `D^T`, `(n, n - 3)`.
    fn kernel<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>>;
    /// Twists to wheel speeds.
    fn to_wheel_speeds<'py>(&self, py: Python<'py>, twists: &Batch<'py>) -> Result<Bound<'py, PyAny>>;
    /// Wheel speeds to twists.
    fn to_twist<'py>(&self, py: Python<'py>, speeds: &Batch<'py>) -> Result<Bound<'py, PyAny>>;
    /// Slip residuals.
    fn slip_residual<'py>(&self, py: Python<'py>, speeds: &Batch<'py>) -> Result<Bound<'py, PyAny>>;
    /// Nearest consistent wheel speeds.
    fn make_consistent<'py>(&self, py: Python<'py>, speeds: &Batch<'py>) -> Result<Bound<'py, PyAny>>;
    /// Fig. 9's roller share along a heading.
    fn roller_share(&self, heading: f64) -> Result<f64>;
    /// Fig. 4's effective motors along a heading with a healthy mask.
    fn effective_motors(&self, heading: f64, healthy: &[bool]) -> Result<f64>;
    /// The top speed along a heading for a rim-speed limit.
    fn top_speed(&self, heading: f64, max_wheel_speed: f64) -> Result<f64>;
    /// Twists scaled into a rim-speed limit, with the factors.
    fn desaturate<'py>(
        &self,
        py: Python<'py>,
        twists: &Batch<'py>,
        max_wheel_speed: f64,
        priority: Priority,
    ) -> Result<(Bound<'py, PyAny>, Vec<f64>)>;
    /// A robot on this layout.
    fn robot(&self, mass: f64, alpha: Option<f64>, inertia: Option<f64>, wheel_mass: f64) -> Result<Box<dyn DynRobot>>;
    /// Value equality with another layout.
    fn equals(&self, other: &dyn DynLayout) -> bool;
    /// For [`Self::equals`].
    fn as_any(&self) -> &dyn Any;
}

/// Every row of `speeds` through an `N -> M` map.
fn speeds_rows<'py, const N: usize, const M: usize>(
    py: Python<'py>,
    speeds: &Batch<'py>,
    result: &str,
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, M> + Sync,
) -> Result<Bound<'py, PyAny>> {
    map_rows::<N, M>(py, speeds, "wheel_speeds", result, f)
}

impl<const N: usize> DynLayout for Layout<f64, N> {
    fn n(&self) -> usize {
        N
    }
    fn radius(&self) -> f64 {
        Layout::radius(self)
    }
    fn wheels(&self) -> Vec<Wheel<f64>> {
        Layout::wheels(self).to_vec()
    }
    fn d<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, self.velocity_coupling())
    }
    fn d_pinv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, self.velocity_coupling_pinv())
    }
    fn projector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &Layout::projector(self))
    }
    fn kernel<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let dim = self.kernel_dim();
        let cols: Vec<SVector<f64, N>> = (0..dim).filter_map(|k| self.kernel_vector(k)).collect();
        let a = numpy::ndarray::Array2::from_shape_fn((N, cols.len()), |(r, c)| cols[c][r]);
        numpy::IntoPyArray::into_pyarray(a, py)
    }
    fn to_wheel_speeds<'py>(&self, py: Python<'py>, twists: &Batch<'py>) -> Result<Bound<'py, PyAny>> {
        map_rows::<3, N>(py, twists, "twist", "wheel speeds", |v| self.wheel_speeds(&Twist::from_vector(v)))
    }
    fn to_twist<'py>(&self, py: Python<'py>, speeds: &Batch<'py>) -> Result<Bound<'py, PyAny>> {
        speeds_rows::<N, 3>(py, speeds, "twists", |m| self.twist(m).to_vector())
    }
    fn slip_residual<'py>(&self, py: Python<'py>, speeds: &Batch<'py>) -> Result<Bound<'py, PyAny>> {
        speeds_rows::<N, N>(py, speeds, "residuals", |m| Layout::slip_residual(self, m))
    }
    fn make_consistent<'py>(&self, py: Python<'py>, speeds: &Batch<'py>) -> Result<Bound<'py, PyAny>> {
        speeds_rows::<N, N>(py, speeds, "wheel speeds", |m| Layout::make_consistent(self, m))
    }
    fn roller_share(&self, heading: f64) -> Result<f64> {
        Ok(Layout::roller_share(self, heading)?)
    }
    fn effective_motors(&self, heading: f64, healthy: &[bool]) -> Result<f64> {
        let mask: [bool; N] = array(healthy, "healthy")?;
        Ok(self.effective_motors_with(heading, &mask)?)
    }
    fn top_speed(&self, heading: f64, max_wheel_speed: f64) -> Result<f64> {
        Ok(Layout::top_speed(self, heading, max_wheel_speed)?)
    }
    fn desaturate<'py>(
        &self,
        py: Python<'py>,
        twists: &Batch<'py>,
        max_wheel_speed: f64,
        priority: Priority,
    ) -> Result<(Bound<'py, PyAny>, Vec<f64>)> {
        // The factor goes in a fourth column, split off afterwards.
        let with_factor = map_rows::<3, 4>(py, twists, "twist", "twists", |v| {
            let (t, k) = desaturate(self, &Twist::from_vector(v), max_wheel_speed, priority);
            nalgebra::Vector4::new(t.vx, t.vy, t.omega, k)
        })?;
        split_factor(py, with_factor)
    }
    fn robot(&self, mass: f64, alpha: Option<f64>, inertia: Option<f64>, wheel_mass: f64) -> Result<Box<dyn DynRobot>> {
        let robot = match (alpha, inertia) {
            (Some(a), None) => Robot::with_alpha(self.clone(), mass, a)?,
            (None, Some(i)) => Robot::with_inertia(self.clone(), mass, i)?,
            _ => return Err(Error::Layout("give exactly one of alpha and inertia".into())),
        };
        let robot = if wheel_mass == 0.0 { robot } else { robot.with_wheel_mass(wheel_mass)? };
        Ok(Box::new(robot))
    }
    fn equals(&self, other: &dyn DynLayout) -> bool {
        other.as_any().downcast_ref::<Self>().is_some_and(|o| o == self)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// Splits `(.., 4)` rows of (vx, vy, omega, factor) into twists and factors.
fn split_factor<'py>(py: Python<'py>, rows: Bound<'py, PyAny>) -> Result<(Bound<'py, PyAny>, Vec<f64>)> {
    use numpy::prelude::*;
    if let Ok(one) = rows.cast::<numpy::PyArray1<f64>>() {
        let v = one.to_vec().map_err(|e| Error::Internal(e.to_string()))?;
        let twist = numpy::PyArray1::from_slice(py, &v[..3]).into_any();
        return Ok((twist, vec![v[3]]));
    }
    let many = rows.cast::<numpy::PyArray2<f64>>().map_err(|e| Error::Internal(e.to_string()))?;
    let view = many.try_readonly().map_err(|e| Error::Internal(e.to_string()))?;
    let a = view.as_array();
    let twists = numpy::ndarray::Array2::from_shape_fn((a.nrows(), 3), |(r, c)| a[(r, c)]);
    let factors = a.column(3).to_vec();
    Ok((numpy::IntoPyArray::into_pyarray(twists, py).into_any(), factors))
}

/// What the robot class needs of `Robot<f64, N>`.
pub trait DynRobot: Send + Sync {
    /// The layout.
    fn layout(&self) -> Box<dyn DynLayout>;
    /// Mass, kg.
    fn mass(&self) -> f64;
    /// Inertia, kg m^2.
    fn inertia(&self) -> f64;
    /// `I / (m R^2)`.
    fn alpha(&self) -> f64;
    /// Wheel inertia at the rim, kg.
    fn wheel_mass(&self) -> f64;
    /// `C`.
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>>;
    /// `C+`.
    fn c_pinv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>>;
    /// Forces to accelerations.
    fn accelerations<'py>(&self, py: Python<'py>, forces: &Batch<'py>) -> Result<Bound<'py, PyAny>>;
    /// Accelerations to least-norm forces.
    fn forces<'py>(&self, py: Python<'py>, accelerations: &Batch<'py>) -> Result<Bound<'py, PyAny>>;
    /// Forces to wheel-speed increments over `dt`.
    fn wheel_speed_increments<'py>(&self, py: Python<'py>, forces: &Batch<'py>, dt: f64) -> Result<Bound<'py, PyAny>>;
    /// Value equality.
    fn equals(&self, other: &dyn DynRobot) -> bool;
    /// For [`Self::equals`].
    fn as_any(&self) -> &dyn Any;
}

impl<const N: usize> DynRobot for Robot<f64, N> {
    fn layout(&self) -> Box<dyn DynLayout> {
        Box::new(Robot::layout(self).clone())
    }
    fn mass(&self) -> f64 {
        Robot::mass(self)
    }
    fn inertia(&self) -> f64 {
        Robot::inertia(self)
    }
    fn alpha(&self) -> f64 {
        Robot::alpha(self)
    }
    fn wheel_mass(&self) -> f64 {
        Robot::wheel_mass(self)
    }
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, self.force_coupling())
    }
    fn c_pinv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, self.force_coupling_pinv())
    }
    fn accelerations<'py>(&self, py: Python<'py>, forces: &Batch<'py>) -> Result<Bound<'py, PyAny>> {
        map_rows::<N, 3>(py, forces, "forces", "accelerations", |f| Robot::accelerations(self, f).to_vector())
    }
    fn forces<'py>(&self, py: Python<'py>, accelerations: &Batch<'py>) -> Result<Bound<'py, PyAny>> {
        map_rows::<3, N>(py, accelerations, "accelerations", "forces", |a| {
            Robot::forces(self, &Acceleration::from_vector(a))
        })
    }
    fn wheel_speed_increments<'py>(&self, py: Python<'py>, forces: &Batch<'py>, dt: f64) -> Result<Bound<'py, PyAny>> {
        map_rows::<N, N>(py, forces, "forces", "wheel-speed increments", |f| Robot::wheel_speed_increments(self, f, dt))
    }
    fn equals(&self, other: &dyn DynRobot) -> bool {
        other.as_any().downcast_ref::<Self>().is_some_and(|o| o == self)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// One control step's result, for any `N`.
pub struct StepOut {
    pub forces: Vec<f64>,
    pub voltages: Vec<f64>,
    pub duty: Vec<f64>,
    pub brake: bool,
    pub faults: u8,
    pub slipping: bool,
    pub slip_level: f64,
    pub slip_magnitude: f64,
    pub slip_wheel: Option<usize>,
    pub omnidirectional: bool,
    pub estimate: Twist<f64>,
    pub reference: Twist<f64>,
    pub pose: Pose<f64>,
    pub acceleration_scale: f64,
    pub wheel_speed_scale: f64,
}

/// A command as the binding receives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandIn {
    pub twist: [f64; 3],
    pub field: bool,
    pub center: [f64; 2],
}

/// What the controller class needs of `Controller<f64, N>`.
pub trait DynController: Send {
    /// Wheel count.
    fn n(&self) -> usize;
    /// One step.
    fn step(
        &mut self,
        command: Option<CommandIn>,
        wheel_speeds: &[f64],
        gyro_rate: Option<f64>,
        dt: f64,
    ) -> Result<StepOut>;
    /// Declares the healthy motors.
    fn set_healthy(&mut self, healthy: &[bool]) -> Result<bool>;
    /// The healthy mask.
    fn healthy(&self) -> Vec<bool>;
    /// Moves the odometry (a non-finite pose refused, naming it).
    fn reset_pose(&mut self, pose: [f64; 3]) -> Result<()>;
    /// The odometry pose.
    fn pose(&self) -> [f64; 3];
    /// The whole state, for equality (derived `Debug`: every field, floats exactly).
    fn state(&self) -> String;
    /// A copy.
    fn clone_box(&self) -> Box<dyn DynController>;
    /// Control mode and allocation, as the scenario names them.
    fn describe(&self) -> (String, String);
}

impl<const N: usize> DynController for Controller<f64, N> {
    fn n(&self) -> usize {
        N
    }
    fn step(
        &mut self,
        command: Option<CommandIn>,
        wheel_speeds: &[f64],
        gyro_rate: Option<f64>,
        dt: f64,
    ) -> Result<StepOut> {
        let speeds: [f64; N] = array(wheel_speeds, "wheel_speeds")?;
        let command = command.map(|c| Command {
            twist: Twist::new(c.twist[0], c.twist[1], c.twist[2]),
            frame: if c.field { Frame::Field } else { Frame::Body },
            center_of_rotation: Vector2::new(c.center[0], c.center[1]),
        });
        let m = Measurements { wheel_speeds: SVector::from(speeds), gyro_rate };
        let out = Controller::step(self, command, &m, dt);
        let st = out.status;
        Ok(StepOut {
            forces: out.forces.as_slice().to_vec(),
            voltages: out.voltages.as_slice().to_vec(),
            duty: out.duty.as_slice().to_vec(),
            brake: out.brake,
            faults: st.faults.bits(),
            slipping: st.slip.slipping,
            slip_level: st.slip.level,
            slip_magnitude: st.slip.magnitude,
            slip_wheel: st.slip.wheel,
            omnidirectional: st.omnidirectional,
            estimate: st.estimate,
            reference: st.reference,
            pose: st.pose,
            acceleration_scale: st.acceleration_scale,
            wheel_speed_scale: st.wheel_speed_scale,
        })
    }
    fn set_healthy(&mut self, healthy: &[bool]) -> Result<bool> {
        let mask: [bool; N] = array(healthy, "healthy")?;
        Ok(Controller::set_healthy(self, mask))
    }
    fn healthy(&self) -> Vec<bool> {
        Controller::healthy(self).to_vec()
    }
    fn reset_pose(&mut self, pose: [f64; 3]) -> Result<()> {
        Ok(Controller::reset_pose(self, Pose { x: pose[0], y: pose[1], heading: pose[2] })?)
    }
    fn pose(&self) -> [f64; 3] {
        let p = Controller::pose(self);
        [p.x, p.y, p.heading]
    }
    fn state(&self) -> String {
        format!("{self:?}")
    }
    fn clone_box(&self) -> Box<dyn DynController> {
        Box::new(self.clone())
    }
    fn describe(&self) -> (String, String) {
        let c = self.config();
        let name = |v: serde_json::Result<String>| v.unwrap_or_default().trim_matches('"').to_string();
        (name(serde_json::to_string(&c.mode)), name(serde_json::to_string(&c.allocation)))
    }
}

/// A layout from wheels of any supported count.
pub fn layout_from_wheels(wheels: &[Wheel<f64>]) -> Result<Box<dyn DynLayout>> {
    for_wheels!(wheels.len(), N => {
        array::<Wheel<f64>, N>(wheels, "wheels")
            .and_then(|w| Layout::<f64, N>::from_wheels(w).map_err(Error::from))
            .map(|l| Box::new(l) as Box<dyn DynLayout>)
    })
}

/// The paper's radial wheels.
pub fn layout_radial(axis: &[f64], distances: &[f64], rollers: &[f64]) -> Result<Box<dyn DynLayout>> {
    for_wheels!(axis.len(), N => {
        (|| -> Result<Box<dyn DynLayout>> {
            let l = Layout::<f64, N>::radial(
                array(axis, "axis_angles")?,
                array(distances, "distances")?,
                array(rollers, "roller_angles")?,
            )?;
            Ok(Box::new(l))
        })()
    })
}

/// `n` regular radial wheels.
pub fn layout_regular(n: usize, radius: f64, offset: f64) -> Result<Box<dyn DynLayout>> {
    for_wheels!(n, N => Layout::<f64, N>::regular(radius, offset).map(|l| Box::new(l) as Box<dyn DynLayout>).map_err(Error::from))
}

impl Default for CommandIn {
    fn default() -> Self {
        Self { twist: [0.0; 3], field: false, center: [0.0; 2] }
    }
}

/// `Priority` from its name.
pub fn priority(name: &str) -> Result<Priority> {
    match name {
        "uniform" => Ok(Priority::Uniform),
        "rotation" => Ok(Priority::Rotation),
        "translation" => Ok(Priority::Translation),
        other => Err(Error::Shape(format!("priority: expected 'uniform', 'rotation' or 'translation', got {other:?}"))),
    }
}
