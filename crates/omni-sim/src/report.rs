//! `report.html`: one self-contained page that replays a run (top-down view of the robot
//! with its paths, floor patches, velocity, wheel forces against their traction limits,
//! slip events and faults) beside time-series linked to the replay, the summary table and
//! the scenario.
//!
//! The page needs nothing but itself: its script and style are inline, its data is
//! embedded as JSON, and a Content-Security-Policy forbids every network request, so it
//! opens offline from disk (`file://`) and can be mailed or attached to an issue. It is
//! bounded in size by decimating what the eye cannot see: the replay keeps
//! [`FRAME_RATE_HZ`] frames per second of simulated time, every time series keeps at most
//! [`MAX_BINS`] bins, each with the minimum and maximum of its rows (spikes survive).
//!
//! The writers read the log by column name and skip whatever is missing, so they keep
//! working while the simulator's column set grows. The robot's geometry comes in as an
//! explicit [`Geometry`] (build it with [`Geometry::from_scenario`]).

use std::borrow::Cow;

use omni_core::controller::Faults;
use serde_json::{Value, json};

use crate::log::Log;
use crate::scenario::Scenario;

/// Replay frames per second of simulated time: smooth at any playback speed up to real
/// time on a 60 Hz screen, and small (12 s of demo: 1,201 frames).
pub const FRAME_RATE_HZ: f64 = 100.0;
/// Largest number of bins of a time series; each keeps the minimum and the maximum of its
/// rows, so a chart about as wide as this (in pixels) looks as with every row.
pub const MAX_BINS: usize = 1500;
/// Slip events (and fault spans) closer than this are one, s.
pub const MERGE_GAP_S: f64 = 0.02;
/// At most this many marked events (slip, detection, fault) of each kind; more are
/// counted, not drawn.
pub const MAX_EVENTS: usize = 400;
/// Significant digits kept of every plotted value (a chart resolves about 1 in 500).
const DIGITS: usize = 4;

/// The page's script, style and markup, kept in files of their own next to this one.
const SCRIPT: &str = include_str!("report/replay.js");
const STYLE: &str = include_str!("report/report.css");
const BODY: &str = include_str!("report/body.html");

/// The fault bits of omni-core's controller (the log's `faults` column) with their names.
pub const FAULT_BITS: [(u8, &str); 7] = [
    (Faults::INVALID_SAMPLE.bits(), "invalid sample"),
    (Faults::INVALID_COMMAND.bits(), "invalid command"),
    (Faults::COMMAND_TIMEOUT.bits(), "command timeout"),
    (Faults::DEGRADED.bits(), "degraded"),
    (Faults::NON_FINITE_OUTPUT.bits(), "non-finite output"),
    (Faults::VOLTAGE_SATURATED.bits(), "voltage saturated"),
    (Faults::TRACTION_LIMITED.bits(), "traction limited"),
];

/// Named columns of numbers, one value per logged controller tick: the simulator's
/// [`Log`], or columns handed over from elsewhere ([`NamedColumns`], e.g. from Python).
pub trait Columns {
    /// The column called `name`, if the log has one.
    fn column(&self, name: &str) -> Option<&[f64]>;
    /// Every column name, in order.
    fn names(&self) -> Vec<&str>;
}

impl Columns for Log {
    fn column(&self, name: &str) -> Option<&[f64]> {
        Log::column(self, name)
    }
    fn names(&self) -> Vec<&str> {
        self.columns().map(|(n, _)| n).collect()
    }
}

/// Columns held by name (a log that did not come from [`Log`]).
#[derive(Clone, Debug, Default)]
pub struct NamedColumns {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl NamedColumns {
    /// No columns.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (or replaces) a column. Every column must be as long as the first one.
    ///
    /// # Errors
    ///
    /// A message naming the column when `values` is not as long as the columns already there.
    pub fn push(&mut self, name: &str, values: Vec<f64>) -> Result<(), String> {
        if let Some(first) = self.columns.first()
            && first.len() != values.len()
        {
            return Err(format!("column {name}: {} values, the others have {}", values.len(), first.len()));
        }
        match self.names.iter().position(|n| n == name) {
            Some(k) => self.columns[k] = values,
            None => {
                self.names.push(name.to_string());
                self.columns.push(values);
            }
        }
        Ok(())
    }
}

impl Columns for NamedColumns {
    fn column(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).and_then(|k| self.columns.get(k)).map(Vec::as_slice)
    }
    fn names(&self) -> Vec<&str> {
        self.names.iter().map(String::as_str).collect()
    }
}

/// One wheel as drawn: contact point in the body frame (m), drive direction and roller
/// angle (rad), as in [`omni_core::Wheel`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelGeometry {
    /// Contact point, forward, m.
    pub x: f64,
    /// Contact point, left, m.
    pub y: f64,
    /// Drive direction from the body x axis, counter-clockwise, rad.
    pub drive: f64,
    /// Angle between the roller axes and the drive direction, rad (0 omni, +-pi/4 mecanum).
    pub roller: f64,
}

/// What the report and the MCAP export draw of the robot: its wheels in the log's order
/// (wheel k is the log's `*_k` columns) and their radius.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    /// The wheels, in order.
    pub wheels: Vec<WheelGeometry>,
    /// Wheel radius, m.
    pub wheel_radius: f64,
}

/// `Layout<f64, N>` of the scenario's layout spec as drawable wheels.
fn wheels_of<const N: usize>(scenario: &Scenario) -> Result<Vec<WheelGeometry>, String> {
    let layout = crate::model::build_layout::<N>(&scenario.robot.layout).map_err(|e| e.to_string())?;
    Ok(layout
        .wheels()
        .iter()
        .map(|w| WheelGeometry { x: w.position.x, y: w.position.y, drive: w.drive_angle, roller: w.roller_angle })
        .collect())
}

impl Geometry {
    /// The geometry of the scenario's robot (3 to 8 wheels), from the same layout the
    /// simulator builds.
    ///
    /// # Errors
    ///
    /// A message when the scenario's layout cannot be built or has fewer than 3 or more than 8
    /// wheels, or the geometry is invalid ([`Self::validate`]).
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, String> {
        let wheels = match crate::model::wheel_count(&scenario.robot.layout) {
            3 => wheels_of::<3>(scenario)?,
            4 => wheels_of::<4>(scenario)?,
            5 => wheels_of::<5>(scenario)?,
            6 => wheels_of::<6>(scenario)?,
            7 => wheels_of::<7>(scenario)?,
            8 => wheels_of::<8>(scenario)?,
            n => return Err(format!("robot.layout: {n} wheels; the report draws 3 to 8")),
        };
        let g = Self { wheels, wheel_radius: scenario.robot.wheel_radius };
        g.validate()?;
        Ok(g)
    }

    /// Checks that there is a wheel, that every number is finite and the wheel radius positive.
    ///
    /// # Errors
    ///
    /// A message saying what is wrong: no wheels, a wheel radius that is not a positive
    /// number, or a non-finite number of a wheel.
    pub fn validate(&self) -> Result<(), String> {
        if self.wheels.is_empty() {
            return Err("geometry: no wheels".into());
        }
        if !(self.wheel_radius.is_finite() && self.wheel_radius > 0.0) {
            return Err(format!("geometry: wheel radius {} must be finite and positive", self.wheel_radius));
        }
        for (k, w) in self.wheels.iter().enumerate() {
            if ![w.x, w.y, w.drive, w.roller].iter().all(|v| v.is_finite()) {
                return Err(format!("geometry: wheel {k} has a non-finite number"));
            }
        }
        Ok(())
    }

    /// The largest distance of a contact point from the centre, m (at least the wheel radius).
    pub fn robot_radius(&self) -> f64 {
        self.wheels.iter().map(|w| w.x.hypot(w.y)).fold(self.wheel_radius, f64::max)
    }

    /// The four corners of wheel `w`'s footprint in the body frame (m): `2 r` long along the
    /// drive direction, `0.8 r` wide.
    pub fn footprint(&self, w: &WheelGeometry) -> [(f64, f64); 4] {
        let (s, c) = w.drive.sin_cos();
        let (l, h) = (self.wheel_radius, 0.4 * self.wheel_radius);
        [(l, h), (-l, h), (-l, -h), (l, -h)].map(|(a, b)| (w.x + a * c - b * s, w.y + a * s + b * c))
    }

    /// The robot's outline in the body frame: a circle through the contact points when the
    /// wheels are the paper's kind (every one at about the same distance from the centre,
    /// driving along the circle), otherwise the convex hull of the wheels' footprints
    /// (mecanum and other layouts).
    pub fn outline(&self) -> Outline {
        let d: Vec<f64> = self.wheels.iter().map(|w| w.x.hypot(w.y)).collect();
        let (lo, hi) = d.iter().fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
        // |cos| of the angle between the drive direction and the radius: 0 when tangential.
        let tangential = self.wheels.iter().zip(&d).all(|(w, r)| {
            let (s, c) = w.drive.sin_cos();
            *r > 0.0 && (c * w.x + s * w.y).abs() / r < 0.05
        });
        if tangential && hi > 0.0 && hi - lo <= 0.03 * hi {
            return Outline::Circle { radius: hi };
        }
        let mut points: Vec<(f64, f64)> = self.wheels.iter().flat_map(|w| self.footprint(w)).collect();
        Outline::Polygon { points: convex_hull(&mut points) }
    }
}

/// The outline of the robot's body, m, in the body frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Outline {
    /// A circle about the centre.
    Circle {
        /// Radius, m.
        radius: f64,
    },
    /// A convex polygon, counter-clockwise.
    Polygon {
        /// Corners (x forward, y left), m.
        points: Vec<(f64, f64)>,
    },
}

/// Andrew's monotone chain: the convex hull, counter-clockwise.
fn convex_hull(p: &mut [(f64, f64)]) -> Vec<(f64, f64)> {
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(p.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let points: Box<dyn Iterator<Item = &(f64, f64)>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in points {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Everything a writer needs of a run.
#[derive(Clone, Copy)]
pub struct RunData<'a> {
    /// The log (read by column name; missing columns are skipped).
    pub columns: &'a dyn Columns,
    /// The summary: the text of a JSON object, shown as a table key by key in its order.
    pub summary: &'a str,
    /// The scenario that ran (floor patches, faults, thresholds, and its text).
    pub scenario: &'a Scenario,
    /// The robot as drawn.
    pub geometry: &'a Geometry,
}

impl<'a> RunData<'a> {
    /// The time column, s (required, at least one row).
    ///
    /// # Errors
    ///
    /// A message when the log has no column `t`, no rows, or a non-finite time.
    pub fn time(&self) -> Result<&'a [f64], String> {
        let t = self.columns.column("t").ok_or("the log has no column t")?;
        if t.is_empty() {
            return Err("the log is empty".into());
        }
        if !t.iter().all(|v| v.is_finite()) {
            return Err("the log's column t has a non-finite time".into());
        }
        Ok(t)
    }

    /// A column, when present and as long as the time column.
    pub fn col(&self, name: &str) -> Option<&'a [f64]> {
        let n = self.columns.column("t")?.len();
        self.columns.column(name).filter(|c| c.len() == n)
    }

    /// Wheel `k`'s column `prefix_k`.
    pub fn wheel(&self, prefix: &str, k: usize) -> Option<&'a [f64]> {
        self.col(&format!("{prefix}_{k}"))
    }

    /// Number of wheels drawn.
    pub fn wheels(&self) -> usize {
        self.geometry.wheels.len()
    }
}

/// The row whose time is nearest `time` (`t` ascending, not empty).
pub fn nearest_row(t: &[f64], time: f64) -> usize {
    let k = t.partition_point(|v| *v < time);
    if k == 0 {
        0
    } else if k >= t.len() {
        t.len() - 1
    } else if (t[k] - time).abs() < (time - t[k - 1]).abs() {
        k
    } else {
        k - 1
    }
}

/// Runs of rows where `on` holds, as (first, last) row, runs closer than `gap` s merged.
fn spans(t: &[f64], on: impl Fn(usize) -> bool, gap: f64) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for k in 0..t.len() {
        if on(k) {
            match out.last_mut() {
                Some(s) if t[k] - t[s.1] <= gap => s.1 = k,
                _ => out.push((k, k)),
            }
        }
    }
    out
}

/// `v` rounded to [`DIGITS`] significant digits (None: not finite, JSON null).
fn sig(v: f64) -> Option<f64> {
    if !v.is_finite() {
        return None;
    }
    format!("{v:.*e}", DIGITS - 1).parse().ok()
}

/// `v` rounded to a multiple of `step` (None: not finite).
fn dec(v: f64, step: f64) -> Option<f64> {
    v.is_finite().then(|| {
        let r = (v / step).round() * step;
        // Print the shortest decimal of the rounded value (0.003, not 0.0030000000000000005).
        format!("{r:.*}", (-step.log10()).ceil().max(0.0) as usize).parse().unwrap_or(r)
    })
}

/// Time is kept to the microsecond, positions to a hundredth of a millimetre, angles to
/// 1e-5 rad: far below what a test or the eye resolves, and short in JSON.
const TIME_STEP: f64 = 1e-6;
const POSE_STEP: f64 = 1e-5;

/// The rows the replay keeps: about [`FRAME_RATE_HZ`] per second, the first and the last.
fn frame_rows(t: &[f64]) -> Vec<usize> {
    let n = t.len();
    let dt = if n > 1 { (t[n - 1] - t[0]) / (n - 1) as f64 } else { 1.0 };
    let stride = if dt > 0.0 { ((1.0 / (FRAME_RATE_HZ * dt)).round() as usize).max(1) } else { 1 };
    let mut rows: Vec<usize> = (0..n).step_by(stride).collect();
    if rows.last() != Some(&(n - 1)) {
        rows.push(n - 1);
    }
    rows
}

/// Time-series bins: `size` consecutive rows each.
struct Bins {
    size: usize,
    count: usize,
}

impl Bins {
    fn new(n: usize) -> Self {
        let size = n.div_ceil(MAX_BINS).max(1);
        Self { size, count: n.div_ceil(size) }
    }

    fn range(&self, k: usize, n: usize) -> std::ops::Range<usize> {
        k * self.size..((k + 1) * self.size).min(n)
    }

    /// The minimum and maximum of the finite values of each bin.
    fn envelope(&self, values: &[f64]) -> (Vec<Option<f64>>, Vec<Option<f64>>) {
        (0..self.count)
            .map(|k| {
                let (lo, hi) = values[self.range(k, values.len())]
                    .iter()
                    .filter(|v| v.is_finite())
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
                if lo.is_finite() { (sig(lo), sig(hi)) } else { (None, None) }
            })
            .unzip()
    }

    /// A series entry: `v` when every bin is one row, otherwise `lo` and `hi`.
    fn series(&self, values: &[f64], mut meta: Value) -> Value {
        if self.size == 1 {
            meta["v"] = json!(values.iter().map(|v| sig(*v)).collect::<Vec<_>>());
        } else {
            let (lo, hi) = self.envelope(values);
            meta["lo"] = json!(lo);
            meta["hi"] = json!(hi);
        }
        meta
    }
}

/// One curve of a panel.
struct Curve<'a> {
    label: String,
    values: Cow<'a, [f64]>,
    wheel: Option<usize>,
    /// "solid", "thin", "dash" or "dot".
    style: &'static str,
    /// Also drawn negated (a limit that bounds a signed quantity).
    mirror: bool,
    /// Off until its legend entry is clicked.
    hidden: bool,
}

fn curve<'a>(label: impl Into<String>, values: impl Into<Cow<'a, [f64]>>, wheel: Option<usize>) -> Curve<'a> {
    Curve { label: label.into(), values: values.into(), wheel, style: "solid", mirror: false, hidden: false }
}

impl Curve<'_> {
    fn style(mut self, s: &'static str) -> Self {
        self.style = s;
        self
    }
    fn mirror(mut self) -> Self {
        self.mirror = true;
        self
    }
    fn hidden(mut self) -> Self {
        self.hidden = true;
        self
    }
}

/// A shaded band of a panel: label, colour, spans of time (s).
type Band = (String, &'static str, Vec<(f64, f64)>);

/// A panel of time series; empty panels are left out.
struct Panel<'a> {
    id: &'static str,
    title: &'static str,
    unit: &'static str,
    curves: Vec<Curve<'a>>,
    /// (label, value, mirrored).
    lines: Vec<(String, f64, bool)>,
    bands: Vec<Band>,
}

impl<'a> Panel<'a> {
    fn new(id: &'static str, title: &'static str, unit: &'static str) -> Self {
        Self { id, title, unit, curves: Vec::new(), lines: Vec::new(), bands: Vec::new() }
    }

    fn to_json(&self, bins: &Bins) -> Value {
        let series: Vec<Value> = self
            .curves
            .iter()
            .map(|c| {
                bins.series(
                    &c.values,
                    json!({"label": c.label, "wheel": c.wheel, "style": c.style, "mirror": c.mirror, "hidden": c.hidden}),
                )
            })
            .collect();
        let lines: Vec<Value> =
            self.lines.iter().map(|(l, v, m)| json!({"label": l, "value": sig(*v), "mirror": m})).collect();
        let bands: Vec<Value> = self
            .bands
            .iter()
            .map(|(l, c, s)| {
                json!({"label": l, "color": c, "spans": s.iter().map(|(a, b)| [dec(*a, TIME_STEP), dec(*b, TIME_STEP)]).collect::<Vec<_>>()})
            })
            .collect();
        json!({"id": self.id, "title": self.title, "unit": self.unit, "series": series, "lines": lines, "bands": bands})
    }
}

/// Distance between two planar points given by columns, row by row.
fn distance(ax: &[f64], ay: &[f64], bx: &[f64], by: &[f64]) -> Vec<f64> {
    (0..ax.len()).map(|k| (ax[k] - bx[k]).hypot(ay[k] - by[k])).collect()
}

/// The time-series panels of the page.
fn panels<'a>(run: &RunData<'a>, t: &'a [f64]) -> Vec<Panel<'a>> {
    let n = run.wheels();
    let spans_of = |name: &str| -> Vec<(f64, f64)> {
        run.col(name).map_or_else(Vec::new, |c| {
            spans(t, |k| c[k] > 0.5, 0.0).into_iter().take(MAX_EVENTS * 4).map(|(a, b)| (t[a], t[b])).collect()
        })
    };

    let mut speeds = Panel::new("speeds", "wheel speeds, measured and true", "m/s");
    for k in 0..n {
        if let Some(c) = run.wheel("rim", k) {
            speeds.curves.push(curve(format!("wheel {k} true"), c, Some(k)));
        }
        if let Some(c) = run.wheel("measured", k) {
            speeds.curves.push(curve(format!("wheel {k} measured"), c, Some(k)).style("dot"));
        }
    }

    let mut slip = Panel::new("slip", "slip residual level, threshold and detections", "level");
    if let Some(c) = run.col("slip_level") {
        slip.curves.push(curve("slip level |P m| / rms(m)", c, None));
    }
    match run.col("slip_threshold") {
        Some(c) => slip.curves.push(curve("threshold", c, None).style("dash")),
        None => slip.lines.push(("threshold".into(), run.scenario.controller.slip_threshold, false)),
    }
    slip.bands.push(("slip detected (controller's flag)".into(), "#d62728", spans_of("slip_flag")));
    slip.bands.push(("slipping (ground truth)".into(), "#ff7f0e", spans_of("slip_truth")));

    let mut slip_speed = Panel::new("slip_speed", "slip speed of each wheel (ground truth)", "m/s");
    for k in 0..n {
        if let Some(c) = run.wheel("slip", k) {
            slip_speed.curves.push(curve(format!("wheel {k}"), c, Some(k)));
        }
    }
    slip_speed.lines.push(("slipping above".into(), crate::run::SLIP_TRUTH, false));

    let mut forces = Panel::new("forces", "wheel forces against their traction limits", "N");
    for k in 0..n {
        if let Some(c) = run.wheel("force_cmd", k) {
            forces.curves.push(curve(format!("wheel {k} commanded"), c, Some(k)));
        }
        if let Some(c) = run.wheel("force_contact", k) {
            forces.curves.push(curve(format!("wheel {k} at the contact"), c, Some(k)).style("thin"));
        }
        if let Some(c) = run.wheel("traction_limit", k) {
            forces.curves.push(curve(format!("wheel {k} traction limit"), c, Some(k)).style("dash").mirror());
        }
        if let Some(c) = run.wheel("firmware_limit", k) {
            forces.curves.push(curve(format!("wheel {k} firmware's limit"), c, Some(k)).style("dot").mirror().hidden());
        }
    }

    let mut voltages = Panel::new("voltages", "motor voltages", "V");
    for k in 0..n {
        if let Some(c) = run.wheel("voltage", k) {
            voltages.curves.push(curve(format!("motor {k}"), c, Some(k)));
        }
    }
    voltages.lines.push(("supply".into(), run.scenario.motor.supply_voltage, true));

    let mut currents = Panel::new("currents", "motor currents", "A");
    for k in 0..n {
        if let Some(c) = run.wheel("current", k) {
            currents.curves.push(curve(format!("motor {k}"), c, Some(k)));
        }
    }
    currents.lines.push(("current limit".into(), run.scenario.motor.current_limit, true));

    let mut tracking = Panel::new("tracking", "tracking error", "m");
    if let Some(c) = run.col("cross_track").filter(|c| c.iter().any(|v| v.is_finite())) {
        tracking.curves.push(curve("cross-track distance from the waypoint leg", c, None));
    }
    if let (Some(x), Some(y)) = (run.col("x"), run.col("y")) {
        if let (Some(ix), Some(iy)) = (run.col("ideal_x"), run.col("ideal_y")) {
            tracking.curves.push(curve("distance from the commanded pose", distance(x, y, ix, iy), None));
        }
        if let (Some(ex), Some(ey)) = (run.col("est_x"), run.col("est_y")) {
            tracking.curves.push(curve("error of the estimated position", distance(x, y, ex, ey), None));
        }
    }

    let mut speed_error = Panel::new("speed_error", "speed error to the controller's reference", "m/s");
    let reference = match (run.col("ref_vx"), run.col("ref_vy")) {
        (Some(a), Some(b)) => Some((a, b, "reference")),
        _ => run.col("cmd_vx").zip(run.col("cmd_vy")).map(|(a, b)| (a, b, "command")),
    };
    if let (Some(vx), Some(vy), Some((rx, ry, what))) = (run.col("vx"), run.col("vy"), reference) {
        speed_error.curves.push(curve(format!("|v - {what}|"), distance(vx, vy, rx, ry), None));
    }

    [speeds, slip, slip_speed, forces, voltages, currents, tracking, speed_error]
        .into_iter()
        .filter(|p| !p.curves.is_empty())
        .collect()
}

/// The replay's frames: pose, twist, command, and per wheel the force, its traction limit,
/// the largest share of the limit and the largest slip speed since the previous frame.
fn frames(run: &RunData, t: &[f64]) -> Value {
    let rows = frame_rows(t);
    let mut out = serde_json::Map::new();
    out.insert("t".into(), json!(rows.iter().map(|&k| dec(t[k], TIME_STEP)).collect::<Vec<_>>()));
    let pose = |v: f64| dec(v, POSE_STEP);
    for (name, round) in [
        ("x", pose as fn(f64) -> Option<f64>),
        ("y", pose),
        ("heading", pose),
        ("ideal_x", pose),
        ("ideal_y", pose),
        ("ideal_heading", pose),
        ("est_x", pose),
        ("est_y", pose),
        ("est_heading", pose),
        ("vx", sig),
        ("vy", sig),
        ("omega", sig),
        ("cmd_vx", sig),
        ("cmd_vy", sig),
        ("cmd_omega", sig),
        ("slip_level", sig),
        ("slip_flag", sig),
        ("slip_wheel", sig),
        ("faults", sig),
        ("omnidirectional", sig),
    ] {
        if let Some(c) = run.col(name) {
            out.insert(name.into(), json!(rows.iter().map(|&k| round(c[k])).collect::<Vec<_>>()));
        }
    }
    // Per wheel; `since(j)` is the rows from the previous frame (exclusive) to frame j.
    let since = |j: usize| (if j == 0 { 0 } else { rows[j - 1] + 1 })..=rows[j];
    let n = run.wheels();
    let force_name =
        if (0..n).all(|k| run.wheel("force_contact", k).is_some()) { "force_contact" } else { "force_cmd" };
    let mut force = Vec::new();
    let mut limit = Vec::new();
    let mut share = Vec::new();
    let mut slip = Vec::new();
    for k in 0..n {
        let f = run.wheel(force_name, k);
        let l = run.wheel("traction_limit", k);
        force.push(f.map(|f| rows.iter().map(|&r| sig(f[r])).collect::<Vec<_>>()));
        limit.push(l.map(|l| rows.iter().map(|&r| sig(l[r])).collect::<Vec<_>>()));
        share.push(f.zip(l).map(|(f, l)| {
            (0..rows.len())
                .map(|j| {
                    let s = since(j)
                        .map(|r| if l[r] > 0.0 { f[r].abs() / l[r] } else { f64::NAN })
                        .filter(|v| v.is_finite())
                        .fold(f64::NAN, f64::max);
                    sig(s)
                })
                .collect::<Vec<_>>()
        }));
        slip.push(run.wheel("slip", k).map(|s| {
            (0..rows.len())
                .map(|j| sig(since(j).map(|r| s[r].abs()).filter(|v| v.is_finite()).fold(f64::NAN, f64::max)))
                .collect::<Vec<_>>()
        }));
    }
    out.insert("force_column".into(), json!(force_name));
    out.insert("force".into(), json!(force));
    out.insert("limit".into(), json!(limit));
    out.insert("share".into(), json!(share));
    out.insert("slip".into(), json!(slip));
    Value::Object(out)
}

/// Slip events, detections, fault spans and the scenario's scheduled faults, each with
/// where the robot was when it began.
fn events(run: &RunData, t: &[f64]) -> Value {
    let (x, y) = (run.col("x"), run.col("y"));
    let at = |k: usize| -> Value {
        match (x, y) {
            (Some(x), Some(y)) => json!([dec(x[k], POSE_STEP), dec(y[k], POSE_STEP)]),
            _ => Value::Null,
        }
    };
    let time = |k: usize| dec(t[k], TIME_STEP);
    let n = run.wheels();
    let slips: Vec<Option<&[f64]>> = (0..n).map(|k| run.wheel("slip", k)).collect();
    let truth = run.col("slip_truth");
    let slipping = |r: usize| match truth {
        Some(c) => c[r] > 0.5,
        None => slips.iter().flatten().any(|s| s[r].abs() > crate::run::SLIP_TRUTH),
    };
    let mut out = Vec::new();
    let mut dropped = serde_json::Map::new();
    let mut push_capped = |kind: &str, events: Vec<Value>| {
        if events.len() > MAX_EVENTS {
            dropped.insert(kind.to_string(), json!(events.len() - MAX_EVENTS));
        }
        out.extend(events.into_iter().take(MAX_EVENTS));
    };
    let slip_events: Vec<Value> = spans(t, slipping, MERGE_GAP_S)
        .into_iter()
        .map(|(a, b)| {
            let peak = |s: &[f64]| s[a..=b].iter().filter(|v| v.is_finite()).fold(0.0f64, |m, v| m.max(v.abs()));
            let wheels: Vec<usize> =
                (0..n).filter(|&k| slips[k].is_some_and(|s| peak(s) > crate::run::SLIP_TRUTH)).collect();
            let top = slips.iter().flatten().map(|s| peak(s)).fold(0.0, f64::max);
            json!({"kind": "slip", "t0": time(a), "t1": time(b), "wheels": wheels, "peak": sig(top), "at": at(a)})
        })
        .collect();
    push_capped("slip", slip_events);
    if let Some(flag) = run.col("slip_flag") {
        let wheel = run.col("slip_wheel");
        let detections: Vec<Value> = (0..t.len())
            .filter(|&k| flag[k] > 0.5 && (k == 0 || flag[k - 1] <= 0.5))
            .map(|k| {
                let w = wheel.map(|c| c[k]).filter(|w| w.is_finite() && *w >= 0.0).map(|w| w as usize);
                json!({"kind": "detection", "t0": time(k), "wheel": w, "at": at(k)})
            })
            .collect();
        push_capped("detection", detections);
    }
    if let Some(faults) = run.col("faults") {
        for (bit, name) in FAULT_BITS {
            let set = |k: usize| faults[k].is_finite() && (faults[k] as u64) & u64::from(bit) != 0;
            let fault_spans: Vec<Value> = spans(t, set, MERGE_GAP_S)
                .into_iter()
                .map(|(a, b)| json!({"kind": "fault", "bit": bit, "name": name, "t0": time(a), "t1": time(b), "at": at(a)}))
                .collect();
            push_capped(&format!("fault {name}"), fault_spans);
        }
    }
    let (first, last) = (t[0], t[t.len() - 1]);
    for f in &run.scenario.faults {
        let kind = serde_json::to_value(f.kind).unwrap_or(Value::Null);
        let wheel = match f.kind {
            crate::scenario::FaultKind::DroppedSample => None,
            _ => Some(f.wheel),
        };
        let inside = f.start <= last;
        out.push(json!({
            "kind": "scheduled",
            "fault": kind,
            "wheel": wheel,
            "t0": dec(f.start, TIME_STEP),
            "t1": f.end.and_then(|e| dec(e, TIME_STEP)),
            "announce_after": f.announce_after.and_then(|a| dec(a, TIME_STEP)),
            "at": if inside { at(nearest_row(t, f.start.max(first))) } else { Value::Null },
        }));
    }
    json!({"list": out, "not_drawn": dropped})
}

/// Checks that `summary` is the text of a JSON object.
///
/// # Errors
///
/// A message when `summary` is not JSON or not a JSON object.
pub fn check_summary(summary: &str) -> Result<(), String> {
    match serde_json::from_str::<Value>(summary) {
        Ok(Value::Object(_)) => Ok(()),
        Ok(_) => Err("summary: expected a JSON object".into()),
        Err(e) => Err(format!("summary: {e}")),
    }
}

/// The data the page embeds: the text of a JSON object (see the module's documentation).
///
/// # Errors
///
/// A message when the geometry is invalid, the summary is not a JSON object, or the log
/// has no finite time column.
pub fn report_data(run: &RunData) -> Result<String, String> {
    run.geometry.validate()?;
    check_summary(run.summary)?;
    let t = run.time()?;
    let g = run.geometry;
    let s = run.scenario;
    let bins = Bins::new(t.len());
    let bin_t: Vec<Option<f64>> = (0..bins.count)
        .map(|k| {
            let r = bins.range(k, t.len());
            dec(0.5 * (t[r.start] + t[r.end - 1]), TIME_STEP)
        })
        .collect();
    let outline = match g.outline() {
        Outline::Circle { radius } => json!({"kind": "circle", "radius": radius}),
        Outline::Polygon { points } => json!({"kind": "polygon", "points": points}),
    };
    let vision = match (run.col("pose_meas_x"), run.col("pose_meas_y")) {
        (Some(px), Some(py)) => {
            let fixes: Vec<usize> = (0..t.len()).filter(|&k| px[k].is_finite() && py[k].is_finite()).collect();
            let stride = fixes.len().div_ceil(3000).max(1);
            json!(
                fixes
                    .iter()
                    .step_by(stride)
                    .map(|&k| [dec(t[k], TIME_STEP), dec(px[k], POSE_STEP), dec(py[k], POSE_STEP)])
                    .collect::<Vec<_>>()
            )
        }
        _ => Value::Null,
    };
    let waypoints: Vec<Value> = if s.command.segments.is_empty() {
        s.command.waypoints.iter().map(|w| json!({"x": w.x, "y": w.y, "heading": w.heading_deg.to_radians()})).collect()
    } else {
        Vec::new()
    };
    let (scenario_text, scenario_format) = match toml::to_string(s) {
        Ok(text) => (text, "TOML"),
        Err(_) => (serde_json::to_string_pretty(s).map_err(|e| e.to_string())?, "JSON"),
    };
    let panel_list: Vec<Value> = panels(run, t).iter().map(|p| p.to_json(&bins)).collect();
    let data = json!({
        "format": "omni-replay 1",
        "name": s.name,
        "scenario_text": scenario_text,
        "scenario_format": scenario_format,
        "rows": t.len(),
        "t_start": dec(t[0], TIME_STEP),
        "t_end": dec(t[t.len() - 1], TIME_STEP),
        "geometry": {
            "wheels": g.wheels.iter().map(|w| json!({"x": w.x, "y": w.y, "drive": w.drive, "roller": w.roller})).collect::<Vec<_>>(),
            "wheel_radius": g.wheel_radius,
            "radius": g.robot_radius(),
            "outline": outline,
        },
        "floor": {
            "mu": s.floor.mu,
            "patches": s.floor.patches.iter().map(|p| json!({"x_min": p.x_min, "x_max": p.x_max, "y_min": p.y_min, "y_max": p.y_max, "mu": p.mu})).collect::<Vec<_>>(),
        },
        "waypoints": waypoints,
        "slip_truth_speed": crate::run::SLIP_TRUTH,
        "fault_bits": FAULT_BITS.iter().map(|(b, n)| json!({"bit": b, "name": n})).collect::<Vec<_>>(),
        "frames": frames(run, t),
        "vision": vision,
        "events": events(run, t),
        "bins": {"rows_per_bin": bins.size, "t": bin_t},
        "panels": panel_list,
    });
    // The summary goes in as written, so that its keys keep their order (a JSON object
    // parsed here would sort them).
    let text = serde_json::to_string(&data).map_err(|e| e.to_string())?;
    Ok(format!("{{\"summary\":{},{}", run.summary.trim(), text.get(1..).unwrap_or("}")))
}

/// JSON text safe inside `<script>`: `<`, `>` and `&` escaped (they only occur in strings,
/// where `\u003c` means the same), so no string can close the element.
fn script_safe(json: &str) -> String {
    json.replace('<', "\\u003c").replace('>', "\\u003e").replace('&', "\\u0026")
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The page forbids itself every request: no script, style, font, image or connection
/// from anywhere but itself (inline), and `data:` images only (its favicon).
const CSP: &str = "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data:; \
                   base-uri 'none'; form-action 'none'";

/// The whole page.
///
/// # Errors
///
/// As [`report_data`].
pub fn html(run: &RunData) -> Result<String, String> {
    let data = script_safe(&report_data(run)?);
    let title = html_escape(&format!("omni-sim replay: {}", run.scenario.name));
    let mut out = String::with_capacity(data.len() + SCRIPT.len() + STYLE.len() + BODY.len() + 1024);
    out.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    out.push_str(&format!("<meta http-equiv=\"Content-Security-Policy\" content=\"{CSP}\">\n"));
    out.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    out.push_str("<link rel=\"icon\" href=\"data:,\">\n");
    out.push_str(&format!("<title>{title}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n"));
    out.push_str(BODY);
    out.push_str("<script id=\"omni-data\" type=\"application/json\">");
    out.push_str(&data);
    out.push_str("</script>\n<script>\n");
    out.push_str(SCRIPT);
    out.push_str("</script>\n</body>\n</html>\n");
    Ok(out)
}

/// Writes the page to `path`.
///
/// # Errors
///
/// A message naming `path` when the file cannot be written, and every error of [`html`].
pub fn write_html(path: &std::path::Path, run: &RunData) -> Result<(), String> {
    std::fs::write(path, html(run)?).map_err(|e| format!("{}: {e}", path.display()))
}

/// The report of a simulator run: [`write_html`] with the run's log and summary and the
/// geometry of the scenario's robot.
///
/// # Errors
///
/// A message when the scenario's robot cannot be drawn ([`Geometry::from_scenario`]), and
/// every error of [`write_html`].
pub fn write_run_html(path: &std::path::Path, scenario: &Scenario, result: &crate::RunResult) -> Result<(), String> {
    let geometry = Geometry::from_scenario(scenario)?;
    let summary = serde_json::to_string(&result.summary).map_err(|e| e.to_string())?;
    write_html(path, &RunData { columns: &result.log, summary: &summary, scenario, geometry: &geometry })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The shipped scenarios, each cut to `max_duration` s.
    pub(crate) fn shipped(max_duration: f64) -> Vec<(String, Scenario)> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut out: Vec<(String, Scenario)> = std::fs::read_dir(&dir)
            .expect("scenarios directory")
            .map(|e| e.expect("entry").path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| {
                let mut s = Scenario::load(&p).expect("scenario parses");
                s.sim.duration = s.sim.duration.min(max_duration);
                (p.display().to_string(), s)
            })
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        assert!(out.len() >= 7, "expected the shipped scenarios, found {}", out.len());
        out
    }

    /// The JSON embedded in a page.
    pub(crate) fn embedded(html: &str) -> Value {
        let start = html.find("<script id=\"omni-data\" type=\"application/json\">").expect("data element")
            + "<script id=\"omni-data\" type=\"application/json\">".len();
        let end = start + html[start..].find("</script>").expect("end of the data element");
        serde_json::from_str(&html[start..end]).expect("the embedded data is JSON")
    }

    fn html_of(s: &Scenario) -> (String, crate::RunResult) {
        let r = crate::run(s, &mut |_| {}).expect("runs");
        let g = Geometry::from_scenario(s).expect("geometry");
        let summary = serde_json::to_string(&r.summary).expect("summary");
        let page = html(&RunData { columns: &r.log, summary: &summary, scenario: s, geometry: &g }).expect("page");
        (page, r)
    }

    #[test]
    fn every_shipped_scenario_writes_a_report() {
        for (path, s) in shipped(0.3) {
            let (page, r) = html_of(&s);
            let data = embedded(&page);
            let n = crate::model::wheel_count(&s.robot.layout);
            assert_eq!(data["geometry"]["wheels"].as_array().map(Vec::len), Some(n), "{path}");
            assert_eq!(data["rows"].as_u64(), Some(r.log.len() as u64), "{path}");
            let frames = data["frames"]["t"].as_array().expect("frames").len();
            // 100 frames per simulated second, plus the first.
            let expected =
                (r.log.column("t").map_or(0.0, |t| t[t.len() - 1] - t[0]) * FRAME_RATE_HZ).round() as usize + 1;
            assert!(frames.abs_diff(expected) <= 1, "{path}: {frames} frames, expected {expected}");
            for key in ["x", "y", "heading", "ideal_x", "ideal_y", "force", "limit", "share", "slip"] {
                assert!(data["frames"].get(key).is_some(), "{path}: frames.{key}");
            }
            let panels: Vec<&str> =
                data["panels"].as_array().expect("panels").iter().filter_map(|p| p["id"].as_str()).collect();
            for id in ["speeds", "slip", "forces", "voltages", "currents", "tracking"] {
                assert!(panels.contains(&id), "{path}: panel {id} in {panels:?}");
            }
            // The summary keeps its keys in the order the summary lists them.
            assert!(page.contains("type=\"application/json\">{\"summary\":{\"scenario\":"), "{path}");
            assert_eq!(data["summary"]["wheels"].as_u64(), Some(n as u64), "{path}");
            assert!(!page.contains("http://") && !page.contains("https://"), "{path}: a URL in the page");
            assert_eq!(page.matches("</script>").count(), 2, "{path}");
        }
    }

    #[test]
    fn the_page_names_no_network_resource() {
        for (what, text) in [("script", SCRIPT), ("style", STYLE), ("markup", BODY)] {
            for needle in [
                "http:",
                "https:",
                "//cdn",
                "fetch(",
                "XMLHttpRequest",
                "WebSocket",
                "EventSource",
                "import(",
                "src=",
                "url(",
                "@import",
                "<link",
                "</script",
                "</style",
                "sendBeacon",
            ] {
                assert!(!text.contains(needle), "the {what} contains {needle:?}");
            }
        }
        assert!(CSP.contains("default-src 'none'"));
    }

    #[test]
    fn the_demo_report_stays_under_5_mb() {
        // The demo's columns (from a short run) over the demo's rows (12 s at the log rate),
        // filled with values of every magnitude: a worst case for the number of digits.
        let demo = Scenario::demo();
        let short = Scenario { sim: crate::scenario::SimSpec { duration: 0.01, ..demo.sim.clone() }, ..demo.clone() };
        let r = crate::run(&short, &mut |_| {}).expect("runs");
        let rows = (demo.sim.duration * demo.controller.rate_hz / f64::from(demo.sim.log_every)).round() as usize;
        assert_eq!(rows, 12_000);
        let mut cols = NamedColumns::new();
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut noise = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for (name, _) in r.log.columns() {
            let values: Vec<f64> = match name {
                "t" => (1..=rows).map(|k| k as f64 * 1e-3).collect(),
                "faults" => (0..rows).map(|_| ((noise() + 0.5) * 128.0).floor()).collect(),
                _ => (0..rows).map(|k| noise() * 10f64.powi((k % 7) as i32 - 3)).collect(),
            };
            cols.push(name, values).expect("same length");
        }
        let g = Geometry::from_scenario(&demo).expect("geometry");
        let summary = serde_json::to_string(&r.summary).expect("summary");
        let page = html(&RunData { columns: &cols, summary: &summary, scenario: &demo, geometry: &g }).expect("page");
        assert!(page.len() < 5_000_000, "{} bytes", page.len());
        let data = embedded(&page);
        assert_eq!(data["bins"]["t"].as_array().map(Vec::len), Some(MAX_BINS));
        assert_eq!(data["frames"]["t"].as_array().map(Vec::len), Some(1201));
    }

    #[test]
    fn a_one_row_spike_survives_decimation() {
        let n = 12_000;
        let mut v = vec![0.0; n];
        v[7_777] = 3.5;
        v[100] = -2.0;
        let bins = Bins::new(n);
        assert_eq!(bins.size, 8);
        let (lo, hi) = bins.envelope(&v);
        assert_eq!(hi[7_777 / 8], Some(3.5));
        assert_eq!(lo[100 / 8], Some(-2.0));
        assert_eq!(hi.iter().flatten().copied().reduce(f64::max), Some(3.5));
    }

    #[test]
    fn missing_columns_are_skipped_and_new_ones_drawn() {
        let s = Scenario::demo();
        let g = Geometry::from_scenario(&s).expect("geometry");
        let n = 500;
        let t: Vec<f64> = (1..=n).map(|k| k as f64 * 1e-3).collect();
        let mut cols = NamedColumns::new();
        cols.push("t", t.clone()).expect("t");
        for name in ["x", "y", "heading"] {
            cols.push(name, t.iter().map(|v| v * 0.5).collect()).expect("pose");
        }
        let page = html(&RunData { columns: &cols, summary: "{}", scenario: &s, geometry: &g }).expect("page");
        let data = embedded(&page);
        assert!(data["frames"].get("ideal_x").is_none());
        assert!(data["vision"].is_null());
        // No panel has a curve of this log, so there is none.
        assert_eq!(data["panels"].as_array().map(Vec::len), Some(0));

        // The columns the simulator is about to log: the estimated pose and vision fixes.
        for name in ["est_x", "est_y", "est_heading"] {
            cols.push(name, t.iter().map(|v| v * 0.49).collect()).expect("estimate");
        }
        cols.push("pose_meas_x", t.iter().enumerate().map(|(k, v)| if k % 17 == 0 { *v } else { f64::NAN }).collect())
            .expect("vision");
        cols.push("pose_meas_y", t.iter().enumerate().map(|(k, v)| if k % 17 == 0 { *v } else { f64::NAN }).collect())
            .expect("vision");
        cols.push("slip_threshold", vec![0.1; n]).expect("threshold");
        let data =
            embedded(&html(&RunData { columns: &cols, summary: "{}", scenario: &s, geometry: &g }).expect("page"));
        assert!(data["frames"].get("est_x").is_some());
        assert_eq!(data["vision"].as_array().map(Vec::len), Some(n.div_ceil(17)));
        let tracking =
            data["panels"].as_array().and_then(|p| p.iter().find(|p| p["id"] == "tracking")).expect("tracking");
        assert_eq!(tracking["series"][0]["label"], "error of the estimated position");
        let slip = data["panels"].as_array().and_then(|p| p.iter().find(|p| p["id"] == "slip")).expect("slip");
        assert_eq!(slip["series"][0]["label"], "threshold");
    }

    #[test]
    fn nothing_in_the_scenario_can_close_the_script() {
        let mut s = Scenario::demo();
        s.name = "</script><script>alert(1)</script> & <!--".into();
        s.sim.duration = 0.05;
        let (page, _) = html_of(&s);
        assert_eq!(page.matches("</script>").count(), 2);
        assert_eq!(embedded(&page)["name"], s.name.as_str());
        assert!(page.contains("<title>omni-sim replay: &lt;/script&gt;"));
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let s = Scenario::demo();
        let g = Geometry::from_scenario(&s).expect("geometry");
        let empty = NamedColumns::new();
        let run = |cols: &NamedColumns, summary: &str, g: &Geometry| {
            html(&RunData { columns: cols, summary, scenario: &s, geometry: g })
        };
        assert!(run(&empty, "{}", &g).unwrap_err().contains("no column t"));
        let mut cols = NamedColumns::new();
        cols.push("t", Vec::new()).expect("t");
        assert!(run(&cols, "{}", &g).unwrap_err().contains("empty"));
        let mut cols = NamedColumns::new();
        cols.push("t", vec![0.0, 1.0]).expect("t");
        assert!(cols.push("x", vec![0.0]).is_err());
        assert!(run(&cols, "[1]", &g).unwrap_err().contains("summary"));
        assert!(run(&cols, "{", &g).unwrap_err().contains("summary"));
        let mut bad = g.clone();
        bad.wheel_radius = -1.0;
        assert!(run(&cols, "{}", &bad).is_err());
        bad = g.clone();
        bad.wheels[1].drive = f64::NAN;
        assert!(run(&cols, "{}", &bad).is_err());
        let mut nan_t = NamedColumns::new();
        nan_t.push("t", vec![0.0, f64::NAN]).expect("t");
        assert!(run(&nan_t, "{}", &g).is_err());
        // A column of another length is skipped, not read out of bounds.
        assert!(run(&cols, "{}", &g).is_ok());
    }

    #[test]
    fn geometry_follows_the_layout() {
        let s = Scenario::demo();
        let g = Geometry::from_scenario(&s).expect("geometry");
        assert_eq!(g.wheels.len(), 4);
        // Wheel 0 is the paper's wheel 1, front right: at -60 degrees for phi = 30 degrees.
        let w0 = g.wheels[0];
        assert!((w0.y.atan2(w0.x) - (-60f64).to_radians()).abs() < 1e-9, "{w0:?}");
        assert!(matches!(g.outline(), Outline::Circle { radius } if (radius - 0.08).abs() < 1e-12));

        let mut m = Scenario::default();
        m.robot.layout = crate::scenario::LayoutSpec::Mecanum { half_length: 0.12, half_width: 0.1 };
        let g = Geometry::from_scenario(&m).expect("mecanum");
        let Outline::Polygon { points } = g.outline() else { panic!("mecanum: a polygon") };
        // Every footprint corner is inside the counter-clockwise hull.
        for w in &g.wheels {
            for (x, y) in g.footprint(w) {
                for k in 0..points.len() {
                    let (a, b) = (points[k], points[(k + 1) % points.len()]);
                    let cross = (b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0);
                    assert!(cross >= -1e-12, "({x}, {y}) outside the hull {points:?}");
                }
            }
        }
        assert!(points.len() >= 4);
    }

    #[test]
    fn fault_names_cover_every_bit() {
        let all = FAULT_BITS.iter().fold(0u8, |m, (b, _)| {
            assert_eq!(m & b, 0, "bit {b} twice");
            m | b
        });
        assert_eq!(all, 127);
    }

    #[test]
    fn nearest_row_picks_the_closest_time() {
        let t = [0.001, 0.002, 0.003];
        assert_eq!(nearest_row(&t, -1.0), 0);
        assert_eq!(nearest_row(&t, 0.00149), 0);
        assert_eq!(nearest_row(&t, 0.00151), 1);
        assert_eq!(nearest_row(&t, 0.003), 2);
        assert_eq!(nearest_row(&t, 9.0), 2);
    }
}
