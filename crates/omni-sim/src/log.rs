//! The log of every signal: named columns of numbers, written as CSV.

use nalgebra::Vector2;
use omni_core::Twist;

use crate::error::SimError;

/// One logged controller tick (slices hold one value per wheel).
pub struct Row<'a> {
    /// Time, s.
    pub t: f64,
    /// True world position, m.
    pub position: Vector2<f64>,
    /// True heading, rad.
    pub heading: f64,
    /// True body twist at the end of the tick.
    pub truth: Twist<f64>,
    /// True body twist at the start of the tick (what the encoders saw).
    pub truth_before: Twist<f64>,
    /// The controller's estimate.
    pub estimate: Twist<f64>,
    /// The firmware's pose estimate (its estimator, else its odometry): x, y (m), heading (rad).
    pub estimated_pose: (f64, f64, f64),
    /// Its standard deviations (NaN without the estimator).
    pub estimate_std: (f64, f64, f64),
    /// The controller's own odometry: x, y (m), heading (rad).
    pub odometry_pose: (f64, f64, f64),
    /// A pose-sensor frame delivered this tick: x, y (m), heading (rad), or NaN.
    pub pose_fix: (f64, f64, f64),
    /// Its age when delivered (s), or NaN.
    pub pose_fix_age: f64,
    /// The gyro's reading, rad/s (NaN without a gyro).
    pub gyro: f64,
    /// The controller's limited reference.
    pub reference: Twist<f64>,
    /// The command, in the body frame.
    pub command: Twist<f64>,
    /// The pose that following the command exactly would give, m.
    pub ideal_position: Vector2<f64>,
    /// Its heading, rad.
    pub ideal_heading: f64,
    /// Distance from the current waypoint leg, m (NaN without waypoints).
    pub cross_track: f64,
    /// True rim speeds, m/s.
    pub rim: &'a [f64],
    /// Rim speeds as the controller measured them, m/s.
    pub measured: &'a [f64],
    /// Largest slip speed during the tick, m/s.
    pub slip: &'a [f64],
    /// Commanded wheel forces, N.
    pub force_cmd: &'a [f64],
    /// Contact rim forces, N.
    pub force_contact: &'a [f64],
    /// Contact forces along the rollers' free direction, N.
    pub force_roller: &'a [f64],
    /// True traction limits, N.
    pub traction_limit: &'a [f64],
    /// The firmware's traction limits, N.
    pub firmware_limit: &'a [f64],
    /// Normal loads, N.
    pub load: &'a [f64],
    /// Motor voltages, V.
    pub voltage: &'a [f64],
    /// Motor currents, A.
    pub current: &'a [f64],
    /// 1 while the motor works (the truth), 0 after it failed.
    pub motor_ok: &'a [f64],
    /// 1 while the firmware believes the motor works (its allocation mask).
    pub healthy: &'a [f64],
    /// Bus voltage, V.
    pub bus_voltage: f64,
    /// Battery current, A.
    pub bus_current: f64,
    /// The slip monitor's threshold.
    pub slip_threshold: f64,
    /// Newton iterations of the plant's last step.
    pub solver_iterations: f64,
    /// The robot's pitch about an edge of its support polygon, rad (0: all wheels down).
    pub pitch: f64,
    /// The motor monitor: its suspect (-1: none), that motor's deficit ratio, and the size
    /// of the acceleration the model misses (m/s^2).
    pub motor_monitor: (f64, f64, f64),
    /// Slip level.
    pub slip_level: f64,
    /// Slip flag of the controller.
    pub slip_flag: bool,
    /// Wheel named as slipping (-1: none).
    pub slip_wheel: f64,
    /// Ground truth: some wheel slips.
    pub slip_truth: bool,
    /// Fraction of the wanted acceleration the traction limits allowed.
    pub acceleration_scale: f64,
    /// Fault bits.
    pub faults: u8,
    /// Still omnidirectional.
    pub omnidirectional: bool,
    /// Energy drawn from the battery so far, J.
    pub energy: f64,
}

/// Named columns.
#[derive(Clone, Debug, Default)]
pub struct Log {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    capacity: usize,
}

fn b(x: bool) -> f64 {
    if x { 1.0 } else { 0.0 }
}

impl Log {
    /// An empty log with room for `rows` rows of an N-wheel robot.
    pub fn with_capacity<const N: usize>(rows: usize) -> Self {
        Self { names: Vec::new(), columns: Vec::new(), capacity: rows }
    }

    /// Visits every (name, value) of a row, in column order.
    fn fields(r: &Row, mut f: impl FnMut(&dyn Fn() -> String, f64)) {
        let scalars: [(&str, f64); 37] = [
            ("t", r.t),
            ("x", r.position.x),
            ("y", r.position.y),
            ("heading", r.heading),
            ("vx", r.truth.vx),
            ("vy", r.truth.vy),
            ("omega", r.truth.omega),
            ("est_vx", r.estimate.vx),
            ("est_vy", r.estimate.vy),
            ("est_omega", r.estimate.omega),
            ("est_x", r.estimated_pose.0),
            ("est_y", r.estimated_pose.1),
            ("est_heading", r.estimated_pose.2),
            ("est_std_x", r.estimate_std.0),
            ("est_std_y", r.estimate_std.1),
            ("est_std_heading", r.estimate_std.2),
            ("odo_x", r.odometry_pose.0),
            ("odo_y", r.odometry_pose.1),
            ("odo_heading", r.odometry_pose.2),
            ("pose_meas_x", r.pose_fix.0),
            ("pose_meas_y", r.pose_fix.1),
            ("pose_meas_heading", r.pose_fix.2),
            ("pose_meas_age", r.pose_fix_age),
            ("gyro", r.gyro),
            ("ref_vx", r.reference.vx),
            ("ref_vy", r.reference.vy),
            ("ref_omega", r.reference.omega),
            ("cmd_vx", r.command.vx),
            ("cmd_vy", r.command.vy),
            ("cmd_omega", r.command.omega),
            ("ideal_x", r.ideal_position.x),
            ("ideal_y", r.ideal_position.y),
            ("ideal_heading", r.ideal_heading),
            ("cross_track", r.cross_track),
            ("truth_before_vx", r.truth_before.vx),
            ("truth_before_vy", r.truth_before.vy),
            ("truth_before_omega", r.truth_before.omega),
        ];
        for (name, v) in scalars {
            f(&|| name.to_string(), v);
        }
        let wheels: [(&str, &[f64]); 13] = [
            ("rim", r.rim),
            ("measured", r.measured),
            ("slip", r.slip),
            ("force_cmd", r.force_cmd),
            ("force_contact", r.force_contact),
            ("force_roller", r.force_roller),
            ("traction_limit", r.traction_limit),
            ("firmware_limit", r.firmware_limit),
            ("load", r.load),
            ("voltage", r.voltage),
            ("current", r.current),
            ("motor_ok", r.motor_ok),
            ("healthy", r.healthy),
        ];
        for (name, values) in wheels {
            for (k, v) in values.iter().enumerate() {
                f(&|| format!("{name}_{k}"), *v);
            }
        }
        let tail: [(&str, f64); 16] = [
            ("slip_level", r.slip_level),
            ("slip_flag", b(r.slip_flag)),
            ("slip_wheel", r.slip_wheel),
            ("slip_truth", b(r.slip_truth)),
            ("acceleration_scale", r.acceleration_scale),
            ("faults", f64::from(r.faults)),
            ("omnidirectional", b(r.omnidirectional)),
            ("energy", r.energy),
            ("bus_voltage", r.bus_voltage),
            ("bus_current", r.bus_current),
            ("slip_threshold", r.slip_threshold),
            ("solver_iterations", r.solver_iterations),
            ("pitch", r.pitch),
            ("motor_suspect", r.motor_monitor.0),
            ("motor_deficit", r.motor_monitor.1),
            ("motor_residual", r.motor_monitor.2),
        ];
        for (name, v) in tail {
            f(&|| name.to_string(), v);
        }
    }

    /// Appends a row (the first row fixes the columns).
    pub fn push(&mut self, row: Row) {
        if self.names.is_empty() {
            let (names, columns, cap) = (&mut self.names, &mut self.columns, self.capacity);
            Self::fields(&row, |name, _| {
                names.push(name());
                columns.push(Vec::with_capacity(cap));
            });
        }
        let mut k = 0;
        let columns = &mut self.columns;
        Self::fields(&row, |_, v| {
            if let Some(c) = columns.get_mut(k) {
                c.push(v);
            }
            k += 1;
        });
    }

    /// A log of named columns (a run's log read back, e.g. from Python or a CSV file).
    ///
    /// # Errors
    ///
    /// [`SimError::Invalid`] when the columns differ in length or a name repeats.
    pub fn from_columns(columns: impl IntoIterator<Item = (String, Vec<f64>)>) -> Result<Self, SimError> {
        let mut log = Self::default();
        for (name, column) in columns {
            if log.names.contains(&name) {
                return Err(SimError::invalid("log", format!("column {name} twice")));
            }
            if let Some(first) = log.columns.first()
                && first.len() != column.len()
            {
                return Err(SimError::invalid(
                    "log",
                    format!("column {name} has {} rows, {} has {}", column.len(), log.names[0], first.len()),
                ));
            }
            log.capacity = column.len();
            log.names.push(name);
            log.columns.push(column);
        }
        Ok(log)
    }

    /// Column names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).and_then(|k| self.columns.get(k)).map(Vec::as_slice)
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All columns, in order.
    pub fn columns(&self) -> impl Iterator<Item = (&str, &[f64])> {
        self.names.iter().map(String::as_str).zip(self.columns.iter().map(Vec::as_slice))
    }

    /// Writes the log as CSV.
    ///
    /// # Errors
    ///
    /// [`SimError::Io`] naming `path` when the file cannot be created or written.
    pub fn write_csv(&self, path: &std::path::Path) -> Result<(), SimError> {
        let io = |e: std::io::Error| SimError::Io { path: path.into(), source: e };
        let csv_err = |e: csv::Error| SimError::Io { path: path.into(), source: std::io::Error::other(e) };
        let mut w = csv::Writer::from_path(path).map_err(csv_err)?;
        w.write_record(&self.names).map_err(csv_err)?;
        // Each number in its shortest exact form (ryu; `1.0`, `1e-7`), written into one
        // reused record: formatting with `to_string` allocated a string per number and took
        // two thirds of `omni-sim run`'s instructions.
        let mut record = csv::ByteRecord::with_capacity(16 * self.names.len(), self.names.len());
        let mut number = ryu::Buffer::new();
        for row in 0..self.len() {
            record.clear();
            for c in &self.columns {
                let x = c.get(row).copied().unwrap_or(f64::NAN);
                let text = if x.is_finite() {
                    number.format_finite(x)
                } else if x.is_nan() {
                    "NaN"
                } else if x > 0.0 {
                    "inf"
                } else {
                    "-inf"
                };
                record.push_field(text.as_bytes());
            }
            w.write_byte_record(&record).map_err(csv_err)?;
        }
        w.flush().map_err(io)
    }
}
