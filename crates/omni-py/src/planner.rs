//! `omnidrive.Planner` and `omnidrive.Trajectory`: omni-core's near time-optimal planner
//! for a scenario's robot (built as the simulator builds it: the grip each wheel keeps
//! while the load shifts, the controller's acceleration limits), and the reference pose,
//! velocity and acceleration of a plan at any time.
//!
//! Frames: starts, goals and samples are in the world frame (m, rad); a start's or goal's
//! twist is the body-frame twist `(vx, vy, omega)` at its heading (the project's meaning of
//! "twist"), turned into the world frame here.

use nalgebra::Vector2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use omni_core::Pose;
use omni_core::planner::{PlanError, Planner, Reference, State, Template, Trajectory};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::angles::{Kind, Turn, angle, pose};
use crate::arrays::{batch, scalars, short};
use crate::dispatch::for_wheels;
use crate::errors::{Error, Reduce, Result, guard};
use crate::sim::parse_json;
use omni_sim::sequence::{Sequence, Waypoint};

/// What the binding needs of `Planner<f64, N>`, for any `N`.
trait DynPlanner: Send + Sync {
    fn plan_with(
        &self,
        start: &State<f64>,
        goal: &State<f64>,
    ) -> std::result::Result<(Trajectory<f64>, Template), PlanError>;
    fn force_limits(&self) -> Vec<f64>;
    fn wheel_speed_limit(&self) -> f64;
    fn acceleration_cap(&self) -> Option<f64>;
    fn rotation_capacity(&self) -> f64;
    fn capacity(&self, direction: f64) -> f64;
    fn single_limit(&self, start: &State<f64>, goal: &State<f64>) -> std::result::Result<Trajectory<f64>, PlanError>;
    fn weakest(&self) -> (f64, f64);
    fn plan_sequence(&self, start: &State<f64>, waypoints: &[Waypoint]) -> std::result::Result<Sequence, PlanError>;
}

impl<const N: usize> DynPlanner for Planner<f64, N> {
    fn plan_with(
        &self,
        start: &State<f64>,
        goal: &State<f64>,
    ) -> std::result::Result<(Trajectory<f64>, Template), PlanError> {
        Planner::plan_with(self, start, goal)
    }
    fn force_limits(&self) -> Vec<f64> {
        Planner::force_limits(self).iter().copied().collect()
    }
    fn wheel_speed_limit(&self) -> f64 {
        self.envelope().wheel_speed_limit()
    }
    fn acceleration_cap(&self) -> Option<f64> {
        Planner::acceleration_cap(self)
    }
    fn rotation_capacity(&self) -> f64 {
        Planner::rotation_capacity(self)
    }
    fn capacity(&self, direction: f64) -> f64 {
        let (s, c) = direction.sin_cos();
        Planner::capacity(self, &Vector2::new(c, s))
    }
    fn single_limit(&self, start: &State<f64>, goal: &State<f64>) -> std::result::Result<Trajectory<f64>, PlanError> {
        Planner::single_limit(self, start, goal)
    }
    fn weakest(&self) -> (f64, f64) {
        Planner::weakest(self)
    }
    fn plan_sequence(&self, start: &State<f64>, waypoints: &[Waypoint]) -> std::result::Result<Sequence, PlanError> {
        omni_sim::sequence::plan_sequence(self, start, waypoints)
    }
}

/// The model's matrices, row-major: `C` (3 x n, accelerations per newton at each wheel)
/// and `D` (n x 3, rim speeds per body twist).
struct Matrices {
    c: Vec<Vec<f64>>,
    d: Vec<Vec<f64>>,
}

/// A planner for a scenario's robot (None: the default robot).
#[pyclass(name = "Planner", module = "omnidrive", frozen)]
pub struct PyPlanner {
    inner: Box<dyn DynPlanner>,
    matrices: Matrices,
    scenario: String,
    margin: f64,
    speed_margin: f64,
}

fn build(json: &str, margin: f64, speed_margin: f64) -> Result<PyPlanner> {
    for (value, name) in [(margin, "margin"), (speed_margin, "speed_margin")] {
        if !(0.0..=0.9).contains(&value) {
            return Err(Error::Plan(format!("{name} = {}: expected a share from 0 to 0.9", short(value))));
        }
    }
    let s = parse_json(json, None)?;
    let n = omni_sim::model::wheel_count(&s.robot.layout);
    let (inner, matrices) = for_wheels!(n, N => (|| -> Result<(Box<dyn DynPlanner>, Matrices)> {
        let model = omni_sim::model::build::<N>(&s)?;
        let planner = omni_sim::world::planner_with_margins(&s, &model, margin, speed_margin)?;
        let c = model.robot.force_coupling();
        let d = model.robot.layout().velocity_coupling();
        let matrices = Matrices {
            c: (0..3).map(|r| (0..N).map(|k| c[(r, k)]).collect()).collect(),
            d: (0..N).map(|k| (0..3).map(|r| d[(k, r)]).collect()).collect(),
        };
        Ok((Box::new(planner) as Box<dyn DynPlanner>, matrices))
    })())?;
    Ok(PyPlanner { inner, matrices, scenario: json.to_string(), margin, speed_margin })
}

/// Rebuilds a pickled planner.
#[pyfunction]
pub fn _restore_planner(scenario: &str, margin: f64, speed_margin: f64) -> PyResult<PyPlanner> {
    Ok(guard(|| build(scenario, margin, speed_margin))?)
}

/// A scenario argument as JSON, by `omnidrive._sim`'s rules (None: the default robot).
fn scenario_json(py: Python<'_>, scenario: Option<&Bound<'_, PyAny>>) -> Result<String> {
    let f = py.import("omnidrive._sim")?.getattr("_controller_scenario_json")?;
    Ok(f.call1((scenario,))?.extract()?)
}

/// The world-frame state of a pose and an optional body-frame twist.
fn state(pose: [f64; 3], twist: Option<[f64; 3]>) -> State<f64> {
    let [x, y, heading] = pose;
    let [vx, vy, omega] = twist.unwrap_or([0.0; 3]);
    let (s, c) = heading.sin_cos();
    State { pose: Pose { x, y, heading }, vx: c * vx - s * vy, vy: s * vx + c * vy, omega }
}

/// Rows of `width` finite numbers (one row when `single`), or None for a missing argument.
fn rows(obj: Option<&Bound<'_, PyAny>>, width: usize, name: &str) -> Result<Option<(Vec<[f64; 3]>, bool)>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else { return Ok(None) };
    let b = batch(obj, width, name)?;
    let data = b.data();
    let mut out = Vec::with_capacity(b.rows);
    for (k, row) in data.chunks_exact(3).enumerate() {
        if row.iter().any(|x| !x.is_finite()) {
            let at = if b.single { String::new() } else { format!(" (row {k})") };
            return Err(Error::Shape(format!("{name}: contains NaN or infinity{at}")));
        }
        out.push([row[0], row[1], row[2]]);
    }
    Ok(Some((out, b.single)))
}

/// One row of 3 finite numbers (a twist), or None for a missing argument.
fn one_row(obj: Option<&Bound<'_, PyAny>>, name: &str) -> Result<Option<[f64; 3]>> {
    match rows(obj, 3, name)? {
        Some((r, true)) => Ok(r.first().copied()),
        Some(_) => Err(Error::Shape(format!("{name}: expected one row of 3 numbers (plan_many takes many)"))),
        None => Ok(None),
    }
}

/// A shape error of a pose argument, prefixed with the argument's name.
fn named(name: &'static str) -> impl Fn(Error) -> Error {
    move |e| match e {
        Error::Shape(m) => Error::Shape(format!("{name}: {m}")),
        e => e,
    }
}

fn template_name(t: Option<Template>) -> &'static str {
    match t {
        None => "single_limit",
        Some(t) => template_name_of(t),
    }
}

fn template_name_of(t: Template) -> &'static str {
    match t {
        Template::Straight => "straight",
        Template::Sweep => "sweep",
        Template::Early => "early",
        Template::Late => "late",
        Template::Middle => "middle",
        Template::Cruise => "cruise",
    }
}

impl PyPlanner {
    /// The single-limit plan from pose `start` to pose `goal`, both at rest.
    fn single_limit_of(slf: &Bound<'_, Self>, start: [f64; 3], goal: [f64; 3]) -> Result<PyTrajectory> {
        let inner = slf
            .get()
            .inner
            .single_limit(&state(start, None), &state(goal, None))
            .map_err(|e| Error::Plan(e.to_string()))?;
        Ok(PyTrajectory {
            inner: Plan::One(Box::new(inner)),
            waypoints: None,
            template: None,
            planner: slf.clone().unbind(),
            start: (start, [0.0; 3]),
            goal: (goal, [0.0; 3]),
        })
    }

    /// The sequence from `start` (pose, body twist) through `waypoints` (pose, stop).
    fn sequence_of(
        slf: &Bound<'_, Self>,
        start: ([f64; 3], [f64; 3]),
        waypoints: Vec<([f64; 3], bool)>,
    ) -> Result<PyTrajectory> {
        let list: Vec<Waypoint> = waypoints
            .iter()
            .map(|([x, y, heading], stop)| Waypoint { pose: Pose { x: *x, y: *y, heading: *heading }, stop: *stop })
            .collect();
        let sequence = slf
            .get()
            .inner
            .plan_sequence(&state(start.0, Some(start.1)), &list)
            .map_err(|e| Error::Plan(e.to_string()))?;
        let goal = waypoints.last().map_or([0.0; 3], |(p, _)| *p);
        Ok(PyTrajectory {
            inner: Plan::Sequence(sequence),
            waypoints: Some(waypoints),
            template: None,
            planner: slf.clone().unbind(),
            start,
            goal: (goal, [0.0; 3]),
        })
    }

    /// One plan; `row` names the batch row in errors.
    fn plan_one(
        slf: &Bound<'_, Self>,
        (start, start_twist): ([f64; 3], Option<[f64; 3]>),
        (goal, goal_twist): ([f64; 3], Option<[f64; 3]>),
        row: Option<usize>,
    ) -> Result<PyTrajectory> {
        let at = row.map(|k| format!(" (row {k})")).unwrap_or_default();
        if let Some([_, _, omega]) = goal_twist
            && omega != 0.0
        {
            return Err(Error::Plan(format!(
                "goal_twist{at}: omega = {}: every plan ends with no turn rate (give 0)",
                short(omega)
            )));
        }
        let (s, g) = (state(start, start_twist), state(goal, goal_twist));
        match slf.get().inner.plan_with(&s, &g) {
            Ok((inner, template)) => Ok(PyTrajectory {
                inner: Plan::One(Box::new(inner)),
                waypoints: None,
                template: Some(template),
                planner: slf.clone().unbind(),
                start: (start, start_twist.unwrap_or([0.0; 3])),
                goal: (goal, goal_twist.unwrap_or([0.0; 3])),
            }),
            Err(e) => Err(Error::Plan(format!("{e}{at}"))),
        }
    }
}

#[pymethods]
impl PyPlanner {
    /// The planner of `scenario`'s robot (a TOML path, a shipped scenario's name, a dict, or
    /// None for the default robot), keeping `margin` of the acceleration envelope and
    /// `speed_margin` of the wheel-speed limit for feedback.
    #[new]
    #[pyo3(signature = (scenario = None, *, margin = 0.1, speed_margin = 0.05))]
    fn new(py: Python<'_>, scenario: Option<&Bound<'_, PyAny>>, margin: f64, speed_margin: f64) -> PyResult<Self> {
        Ok(guard(|| build(&scenario_json(py, scenario)?, margin, speed_margin))?)
    }

    /// Number of wheels.
    #[getter]
    fn n(&self) -> usize {
        self.matrices.d.len()
    }

    /// The share of the acceleration envelope kept for feedback.
    #[getter]
    fn margin(&self) -> f64 {
        self.margin
    }

    /// The share of the wheel-speed limit kept for feedback.
    #[getter]
    fn speed_margin(&self) -> f64 {
        self.speed_margin
    }

    /// Each wheel's force bound every plan keeps to, N (the margin applied; the box at the
    /// wheel-speed limit, where the supply less the back-EMF may bind).
    #[getter]
    fn force_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.force_limits().into_pyarray(py)
    }

    /// The rim-speed bound every plan keeps to, m/s (the speed margin applied).
    #[getter]
    fn wheel_speed_limit(&self) -> f64 {
        self.inner.wheel_speed_limit()
    }

    /// The cap on the translational acceleration, m/s^2 (the controller's limit, or the
    /// load-transfer grip's), or None.
    #[getter]
    fn max_acceleration(&self) -> Option<f64> {
        self.inner.acceleration_cap()
    }

    /// The largest angular acceleration the plans use, rad/s^2.
    #[getter]
    fn max_angular_acceleration(&self) -> f64 {
        self.inner.rotation_capacity()
    }

    /// The force coupling `C` the planner uses (3 x n: the acceleration `(ax, ay,
    /// omega_dot)` one newton at each wheel gives, with the wheels' inertia).
    #[getter(C)]
    fn c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(PyArray2::from_vec2(py, &self.matrices.c)?)
    }

    /// The velocity coupling `D` (n x 3: rim speeds, m/s, per body twist).
    #[getter(D)]
    fn d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(PyArray2::from_vec2(py, &self.matrices.d)?)
    }

    /// The largest acceleration along a body-frame direction (rad from the body's x axis,
    /// or `direction_deg`) without turning, m/s^2: the robot's capability in that direction.
    #[pyo3(signature = (direction = None, *, direction_deg = None))]
    fn capacity(
        &self,
        py: Python<'_>,
        direction: Option<&Bound<'_, PyAny>>,
        direction_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<f64> {
        Ok(guard(|| {
            let a = angle(py, direction, direction_deg, "direction", Kind::Periodic, Turn::Any, Error::Shape)?
                .ok_or_else(|| Error::Shape("give direction (rad) or direction_deg".into()))?;
            Ok(self.inner.capacity(a))
        })?)
    }

    /// A plan from `start` `(x, y, heading)` to `goal` (world frame, m and rad; or `(x, y)`
    /// with `start_heading_deg`, `goal_heading_deg`), starting with `start_twist` and
    /// passing the goal with `goal_twist` (body-frame `(vx, vy, omega)` at their headings;
    /// None: at rest; the goal's omega must be 0).
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (start, goal, *, start_twist = None, goal_twist = None, start_heading_deg = None, goal_heading_deg = None))]
    fn plan(
        slf: &Bound<'_, Self>,
        start: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyAny>,
        start_twist: Option<&Bound<'_, PyAny>>,
        goal_twist: Option<&Bound<'_, PyAny>>,
        start_heading_deg: Option<&Bound<'_, PyAny>>,
        goal_heading_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyTrajectory> {
        Ok(guard(|| {
            let py = slf.py();
            let s = pose(py, Some(start), start_heading_deg).map_err(named("start"))?.unwrap_or([0.0; 3]);
            let g = pose(py, Some(goal), goal_heading_deg).map_err(named("goal"))?.unwrap_or([0.0; 3]);
            let (st, gt) = (one_row(start_twist, "start_twist")?, one_row(goal_twist, "goal_twist")?);
            Self::plan_one(slf, (s, st), (g, gt), None)
        })?)
    }

    /// The weakest direction's acceleration (m/s^2) and top speed (m/s): what one limit for
    /// every direction may use.
    #[getter]
    fn weakest(&self) -> (f64, f64) {
        self.inner.weakest()
    }

    /// For comparison: the plan with one acceleration and one speed for every direction (the
    /// weakest's), a WPILib `TrapezoidProfile` along the line and another for the heading,
    /// from `start` to `goal` (world poses, both at rest), template "single_limit".
    fn single_limit(
        slf: &Bound<'_, Self>,
        start: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyAny>,
    ) -> PyResult<PyTrajectory> {
        Ok(guard(|| {
            let py = slf.py();
            let s = pose(py, Some(start), None)?.unwrap_or([0.0; 3]);
            let g = pose(py, Some(goal), None)?.unwrap_or([0.0; 3]);
            Self::single_limit_of(slf, s, g)
        })?)
    }

    /// One trajectory from `start` `(x, y, heading)` through `waypoints` `(k, 3)` (world
    /// poses), stopping at those whose `stops` flag is True (None: none) and at the last, and
    /// passing the others along the bisector of their legs at the speeds that make the whole
    /// quickest (`omni_sim::sequence`); `start_twist` body-frame. Template "sequence";
    /// `pass_speeds` gives the speeds chosen.
    #[pyo3(signature = (start, waypoints, *, stops = None, start_twist = None))]
    fn plan_waypoints(
        slf: &Bound<'_, Self>,
        start: &Bound<'_, PyAny>,
        waypoints: &Bound<'_, PyAny>,
        stops: Option<&Bound<'_, PyAny>>,
        start_twist: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyTrajectory> {
        Ok(guard(|| {
            let py = slf.py();
            let s = pose(py, Some(start), None).map_err(named("start"))?.unwrap_or([0.0; 3]);
            let (poses, _) = rows(Some(waypoints), 3, "waypoints")?.unwrap_or_default();
            if poses.is_empty() {
                return Err(Error::Shape("waypoints: give at least one pose (x, y, heading)".into()));
            }
            crate::angles::warn_if_degrees(
                py,
                &poses.iter().map(|p| p[2]).collect::<Vec<_>>(),
                "heading",
                Kind::Periodic,
            )?;
            let flags = match stops.filter(|o| !o.is_none()) {
                Some(m) => crate::arrays::flags(m, poses.len(), "stops", "stop at that waypoint", Error::Shape)?,
                None => vec![false; poses.len()],
            };
            let twist = one_row(start_twist, "start_twist")?.unwrap_or([0.0; 3]);
            Self::sequence_of(slf, (s, twist), poses.into_iter().zip(flags).collect())
        })?)
    }

    /// Plans for many moves at once: `starts` and `goals` `(k, 3)` (or one row, used for
    /// every move), `start_twists` and `goal_twists` likewise; a list of trajectories. A move
    /// that cannot be planned raises, naming its row.
    #[pyo3(signature = (starts, goals, *, start_twists = None, goal_twists = None))]
    fn plan_many(
        slf: &Bound<'_, Self>,
        starts: &Bound<'_, PyAny>,
        goals: &Bound<'_, PyAny>,
        start_twists: Option<&Bound<'_, PyAny>>,
        goal_twists: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<PyTrajectory>> {
        Ok(guard(|| {
            let inputs = [
                rows(Some(starts), 3, "starts")?,
                rows(Some(goals), 3, "goals")?,
                rows(start_twists, 3, "start_twists")?,
                rows(goal_twists, 3, "goal_twists")?,
            ];
            let count = inputs.iter().flatten().filter(|(_, single)| !single).map(|(r, _)| r.len()).max().unwrap_or(1);
            let names = ["starts", "goals", "start_twists", "goal_twists"];
            for ((r, single), name) in inputs.iter().zip(names).filter_map(|(i, n)| i.as_ref().map(|i| (i, n))) {
                if !single && r.len() != count {
                    return Err(Error::Shape(format!("{name}: {} rows, where another argument has {count}", r.len())));
                }
            }
            let pick = |k: usize, i: &Option<(Vec<[f64; 3]>, bool)>| -> Option<[f64; 3]> {
                i.as_ref().and_then(|(r, single)| if *single { r.first() } else { r.get(k) }).copied()
            };
            let headings: Vec<f64> =
                (0..count).flat_map(|k| [pick(k, &inputs[0]), pick(k, &inputs[1])]).flatten().map(|p| p[2]).collect();
            crate::angles::warn_if_degrees(slf.py(), &headings, "heading", Kind::Periodic)?;
            (0..count)
                .map(|k| {
                    let start = (pick(k, &inputs[0]).unwrap_or([0.0; 3]), pick(k, &inputs[2]));
                    let goal = (pick(k, &inputs[1]).unwrap_or([0.0; 3]), pick(k, &inputs[3]));
                    Self::plan_one(slf, start, goal, Some(k))
                })
                .collect()
        })?)
    }

    fn __repr__(&self) -> String {
        format!(
            "Planner(n={}, margin={}, speed_margin={}, wheel_speed_limit={} m/s)",
            self.n(),
            short(self.margin),
            short(self.speed_margin),
            short(self.inner.wheel_speed_limit())
        )
    }

    /// Value equality: built from the same scenario with the same margins.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| {
            let o = o.get();
            let bits = |p: &Self| (p.margin.to_bits(), p.speed_margin.to_bits());
            o.scenario == self.scenario && bits(o) == bits(self)
        })
    }

    /// Immutable: a copy is the planner itself.
    fn __copy__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __deepcopy__<'py>(slf: PyRef<'py, Self>, _memo: &Bound<'py, PyAny>) -> PyRef<'py, Self> {
        slf
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> Reduce<'py, (String, f64, f64)> {
        let restore = py.import("omnidrive._core")?.getattr("_restore_planner")?;
        Ok((restore, (self.scenario.clone(), self.margin, self.speed_margin)))
    }
}

/// One plan, or a waypoint sequence's legs.
#[derive(Clone, Debug, PartialEq)]
enum Plan {
    One(Box<Trajectory<f64>>),
    Sequence(Sequence),
}

impl Plan {
    fn duration(&self) -> f64 {
        match self {
            Plan::One(t) => t.duration(),
            Plan::Sequence(s) => s.duration(),
        }
    }

    fn sample(&self, t: f64) -> Reference<f64> {
        match self {
            Plan::One(p) => p.sample(t),
            Plan::Sequence(s) => s.sample(t),
        }
    }
}

/// A planned trajectory: its duration and the reference at any time.
#[pyclass(name = "Trajectory", module = "omnidrive", frozen)]
pub struct PyTrajectory {
    inner: Plan,
    /// A sequence's waypoints (poses and stop flags), for pickling.
    waypoints: Option<Vec<([f64; 3], bool)>>,
    /// The planner's template; None for a single-limit plan.
    template: Option<Template>,
    planner: Py<PyPlanner>,
    start: ([f64; 3], [f64; 3]),
    goal: ([f64; 3], [f64; 3]),
}

/// What rebuilds a trajectory: its planner, the start and its twist, the goal and its twist,
/// and whether it is a single-limit plan.
type TrajectoryArgs = (Py<PyPlanner>, [f64; 3], [f64; 3], [f64; 3], [f64; 3], bool);

/// The reference columns, in order.
const COLUMNS: [&str; 9] = ["x", "y", "heading", "vx", "vy", "omega", "ax", "ay", "omega_dot"];

/// A reference's nine numbers in the world frame, or with the twist and its rate in the
/// body frame (`Reference::body`).
fn numbers(r: &Reference<f64>, body: bool) -> [f64; 9] {
    let p = &r.state.pose;
    if body {
        let (v, a) = r.body();
        [p.x, p.y, p.heading, v.vx, v.vy, v.omega, a.ax, a.ay, a.omega_dot]
    } else {
        [p.x, p.y, p.heading, r.state.vx, r.state.vy, r.state.omega, r.ax, r.ay, r.omega_dot]
    }
}

impl PyTrajectory {
    /// "sequence", "single_limit" or the planner's template.
    fn kind(&self) -> &'static str {
        if self.waypoints.is_some() { "sequence" } else { template_name(self.template) }
    }
}

#[pymethods]
impl PyTrajectory {
    /// The time the move takes, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    /// The heading template the planner chose ("straight", "sweep", "early", "late",
    /// "middle" or "cruise"; "single_limit" for `Planner.single_limit`'s plans).
    #[getter]
    fn template(&self) -> &'static str {
        self.kind()
    }

    /// The speed each waypoint of a sequence is passed at, m/s (0 where it stops; one 0 for
    /// a single plan's goal).
    #[getter]
    fn pass_speeds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        match &self.inner {
            Plan::Sequence(s) => PyArray1::from_slice(py, &s.speeds),
            Plan::One(_) => PyArray1::from_slice(py, &[0.0]),
        }
    }

    /// The start pose `(x, y, heading)`.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.start.0)
    }

    /// The goal pose `(x, y, heading)`.
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.goal.0)
    }

    /// The planner that made it.
    #[getter]
    fn planner(&self, py: Python<'_>) -> Py<PyPlanner> {
        self.planner.clone_ref(py)
    }

    /// The reference at time `t` s from the start (a number or a 1-D array): a dict of `t`,
    /// `x`, `y`, `heading` (m, rad; the heading unwrapped), `vx`, `vy`, `omega` and `ax`,
    /// `ay`, `omega_dot`, floats for a number and arrays for an array. `frame="world"`
    /// gives the velocity and acceleration in the world frame; `"body"` the body-frame
    /// twist and its rate (what `Controller.step` takes). Before 0 the start; after the end
    /// the goal, continued at the goal's velocity.
    #[pyo3(signature = (t, *, frame = "world"))]
    fn sample<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>, frame: &str) -> PyResult<Bound<'py, PyDict>> {
        Ok(guard(|| {
            let body = match frame {
                "world" => false,
                "body" => true,
                other => return Err(Error::Shape(format!("frame: expected \"world\" or \"body\", got {other:?}"))),
            };
            let (times, single) = scalars(t, "t")?;
            let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(times.len()); COLUMNS.len()];
            for &time in &times {
                for (column, value) in columns.iter_mut().zip(numbers(&self.inner.sample(time), body)) {
                    column.push(value);
                }
            }
            let d = PyDict::new(py);
            d.set_item("t", crate::arrays::scalars_out(py, times, single)?)?;
            for (name, column) in COLUMNS.iter().zip(columns) {
                d.set_item(*name, crate::arrays::scalars_out(py, column, single)?)?;
            }
            Ok(d)
        })?)
    }

    fn __repr__(&self) -> String {
        let [x, y, h] = self.goal.0;
        format!(
            "Trajectory(duration={} s, template={:?}, goal=({}, {}, {}))",
            short(self.inner.duration()),
            self.kind(),
            short(x),
            short(y),
            short(h)
        )
    }

    /// Value equality: the same plan (every segment of every profile) of the same kind.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| {
            let o = o.get();
            o.inner == self.inner && o.template == self.template
        })
    }

    /// Immutable: a copy is the trajectory itself.
    fn __copy__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __deepcopy__<'py>(slf: PyRef<'py, Self>, _memo: &Bound<'py, PyAny>) -> PyRef<'py, Self> {
        slf
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        if let Some(w) = &self.waypoints {
            let restore = py.import("omnidrive._core")?.getattr("_restore_sequence")?;
            let poses: Vec<[f64; 3]> = w.iter().map(|(p, _)| *p).collect();
            let stops: Vec<bool> = w.iter().map(|(_, s)| *s).collect();
            let args = (self.planner.clone_ref(py), self.start.0, self.start.1, poses, stops).into_pyobject(py)?;
            return Ok((restore, args));
        }
        let restore = py.import("omnidrive._core")?.getattr("_restore_trajectory")?;
        let single = self.template.is_none();
        let args: TrajectoryArgs =
            (self.planner.clone_ref(py), self.start.0, self.start.1, self.goal.0, self.goal.1, single);
        Ok((restore, args.into_pyobject(py)?))
    }
}

/// Rebuilds a pickled trajectory by planning it again (plans are deterministic).
#[pyfunction]
#[pyo3(signature = (planner, start, start_twist, goal, goal_twist, single_limit = false))]
pub fn _restore_trajectory(
    planner: &Bound<'_, PyPlanner>,
    start: [f64; 3],
    start_twist: [f64; 3],
    goal: [f64; 3],
    goal_twist: [f64; 3],
    single_limit: bool,
) -> PyResult<PyTrajectory> {
    Ok(guard(|| {
        if single_limit {
            return PyPlanner::single_limit_of(planner, start, goal);
        }
        PyPlanner::plan_one(planner, (start, Some(start_twist)), (goal, Some(goal_twist)), None)
    })?)
}

/// Rebuilds a pickled waypoint sequence by planning it again.
#[pyfunction]
pub fn _restore_sequence(
    planner: &Bound<'_, PyPlanner>,
    start: [f64; 3],
    start_twist: [f64; 3],
    poses: Vec<[f64; 3]>,
    stops: Vec<bool>,
) -> PyResult<PyTrajectory> {
    Ok(guard(|| PyPlanner::sequence_of(planner, (start, start_twist), poses.into_iter().zip(stops).collect()))?)
}
