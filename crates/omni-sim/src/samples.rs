//! What a robot's firmware saw, tick by tick, as plain arrays: the one input of the offline
//! analyses (the wheel calibration, the wiring self-test's replay), from a simulated run's
//! log or from a real robot's.
//!
//! Timing, as omni-sim logs it: row `k` is stamped `t[k]`, the end of its tick; its wheel
//! speeds were read at the start of that tick, so they are the mean over the tick before it,
//! which ended at `t[k] - (t[k] - t[k-1])` (the first row's tick as long as the second's).
//! A pose-sensor frame is delivered on the first row `j` with `t[j] >= arrival`, and its age
//! counts back from the same instant as that row's wheel sample: it was captured at
//! `t[j] - (t[j] - t[j-1]) - age`. A real robot's log that stamps each sample at the moment
//! the encoders were read should add one tick to its times.

use nalgebra::SVector;
use omni_core::Pose;

use crate::SimError;
use crate::log::Log;

/// A pose-sensor frame as a log holds it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoggedFix {
    /// When it reached the firmware, s (on the log's clock).
    pub arrival: f64,
    /// The world pose it reports, m and rad.
    pub pose: Pose<f64>,
    /// Its age when it arrived (the sensor's latency), s.
    pub age: f64,
}

/// The firmware's samples of a run (see the module documentation for the timing).
#[derive(Clone, Debug, PartialEq)]
pub struct Samples<const N: usize> {
    /// Row times, s, finite and strictly increasing (at least two rows).
    t: Vec<f64>,
    /// Measured rim speeds per row, m/s (a non-finite value: a dropped sample).
    wheel_speeds: Vec<SVector<f64, N>>,
    /// Gyro rate per row, rad/s (NaN without a gyro).
    gyro: Vec<f64>,
    /// Whether the slip monitor flagged the row.
    slipping: Vec<bool>,
    /// The pose-sensor frames, in order of arrival.
    fixes: Vec<LoggedFix>,
}

impl<const N: usize> Samples<N> {
    /// Checks and keeps the arrays: `gyro` and `slipping` may be empty (no gyro: NaN; no slip
    /// flags: never slipping); `fixes` are sorted by arrival.
    ///
    /// # Errors
    /// [`SimError::Invalid`] naming the argument (`t`, `wheel_speeds`, `gyro`, `slipping`,
    /// `fixes`): fewer than two rows, a non-finite or non-increasing time, a length that does
    /// not match `t`, a fix with a non-finite value or a negative age.
    pub fn new(
        t: Vec<f64>,
        wheel_speeds: Vec<SVector<f64, N>>,
        gyro: Vec<f64>,
        slipping: Vec<bool>,
        mut fixes: Vec<LoggedFix>,
    ) -> Result<Self, SimError> {
        let k = t.len();
        if k < 2 {
            return Err(SimError::invalid("t", format!("expected at least 2 samples, got {k}")));
        }
        if let Some(j) = t.iter().position(|v| !v.is_finite()) {
            return Err(SimError::invalid("t", format!("contains NaN or infinity (element {j})")));
        }
        if let Some(j) = (1..k).find(|&j| t[j] <= t[j - 1]) {
            return Err(SimError::invalid("t", format!("must increase strictly (element {j})")));
        }
        for (name, len) in [("wheel_speeds", wheel_speeds.len()), ("gyro", gyro.len()), ("slipping", slipping.len())] {
            if len != k && !(len == 0 && name != "wheel_speeds") {
                return Err(SimError::invalid(name, format!("expected {k} rows (one per time), got {len}")));
            }
        }
        for (j, f) in fixes.iter().enumerate() {
            let values = [f.arrival, f.pose.x, f.pose.y, f.pose.heading, f.age];
            if !values.iter().all(|v| v.is_finite()) {
                return Err(SimError::invalid("fixes", format!("contains NaN or infinity (row {j})")));
            }
            if f.age < 0.0 {
                return Err(SimError::invalid("fixes", format!("age must be at least 0, got {} (row {j})", f.age)));
            }
        }
        fixes.sort_by(|a, b| a.arrival.total_cmp(&b.arrival));
        let gyro = if gyro.is_empty() { vec![f64::NAN; k] } else { gyro };
        let slipping = if slipping.is_empty() { vec![false; k] } else { slipping };
        Ok(Self { t, wheel_speeds, gyro, slipping, fixes })
    }

    /// The firmware's columns of a simulated run's log: `t`, `measured_0..` (the encoders'
    /// rim speeds), `gyro`, `slip_flag` and the pose sensor's frames (`pose_meas_x`,
    /// `pose_meas_y`, `pose_meas_heading`, `pose_meas_age`, finite on the rows where a frame
    /// arrived). The log must hold every tick (`sim.log_every = 1`) for the samples to cover
    /// the whole time.
    ///
    /// # Errors
    /// [`SimError::Invalid`] (`log`) when a column is missing, or [`Samples::new`]'s.
    pub fn from_log(log: &Log) -> Result<Self, SimError> {
        let col = |name: &str| log.column(name).ok_or_else(|| SimError::invalid("log", format!("no column {name}")));
        let t = col("t")?;
        let measured: Vec<&[f64]> = (0..N).map(|k| col(&format!("measured_{k}"))).collect::<Result<_, _>>()?;
        let (px, py, ph, age) =
            (col("pose_meas_x")?, col("pose_meas_y")?, col("pose_meas_heading")?, col("pose_meas_age")?);
        let fixes = (0..t.len())
            .filter(|&k| px[k].is_finite())
            .map(|k| LoggedFix { arrival: t[k], pose: Pose { x: px[k], y: py[k], heading: ph[k] }, age: age[k] })
            .collect();
        Self::new(
            t.to_vec(),
            (0..t.len()).map(|k| SVector::from_fn(|i, _| measured[i][k])).collect(),
            col("gyro")?.to_vec(),
            col("slip_flag")?.iter().map(|f| *f > 0.5).collect(),
            fixes,
        )
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Always false: there are at least two rows.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Row times, s.
    pub fn t(&self) -> &[f64] {
        &self.t
    }

    /// Any pose-sensor frames at all.
    pub fn has_fixes(&self) -> bool {
        !self.fixes.is_empty()
    }

    /// The rows in order, each with the frames delivered on it: `(tick start, tick length,
    /// wheel speeds, gyro, slipping, frames)`, the tick start being the end of the interval
    /// the wheel speeds average (see the module documentation).
    pub fn rows(&self) -> impl Iterator<Item = Row<'_, N>> + '_ {
        let mut next = 0;
        (0..self.t.len()).map(move |k| {
            let dt = if k == 0 { self.t[1] - self.t[0] } else { self.t[k] - self.t[k - 1] };
            let first = next;
            while self.fixes.get(next).is_some_and(|f| f.arrival <= self.t[k]) {
                next += 1;
            }
            Row {
                start: self.t[k] - dt,
                dt,
                wheel_speeds: &self.wheel_speeds[k],
                gyro: self.gyro[k],
                slipping: self.slipping[k],
                fixes: &self.fixes[first..next],
            }
        })
    }
}

/// One row of [`Samples::rows`].
#[derive(Clone, Copy, Debug)]
pub struct Row<'a, const N: usize> {
    /// When the row's tick started (its wheel sample was read), s.
    pub start: f64,
    /// The tick's length, s.
    pub dt: f64,
    /// The measured rim speeds, m/s: the mean over the `dt` s before `start`.
    pub wheel_speeds: &'a SVector<f64, N>,
    /// The gyro's rate, rad/s (NaN without a gyro).
    pub gyro: f64,
    /// Whether the slip monitor flagged the row.
    pub slipping: bool,
    /// The pose-sensor frames delivered on this row (captured at `start - age`).
    pub fixes: &'a [LoggedFix],
}
