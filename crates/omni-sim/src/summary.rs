//! The numbers of a run: tracking, final pose, slip events and their detection, energy,
//! currents, forces against the traction limits, and whether the robot stayed omnidirectional.

use serde::Serialize;

use crate::log::Log;
use crate::plant::Plant;
use crate::scenario::{CommandSpec, Scenario};

/// Slip events closer than this are one event, s.
const MERGE_GAP: f64 = 0.02;
/// A flag raised within this time after an event ends still detects it, s.
const DETECTION_WINDOW: f64 = 0.1;
/// A slip flag is a false alarm when no wheel slipped faster than this (m/s) within
/// `QUIET_WINDOW` before or after it: nothing slipped at all.
const QUIET_SLIP: f64 = 0.02;
/// See `QUIET_SLIP`, s.
const QUIET_WINDOW: f64 = 0.05;
/// A tick is in cruise when the limited reference's acceleration is below this, in m/s^2
/// and rad/s^2, on it and on the tick before: what changes the forces there is the
/// feedback, not the reference.
const CRUISE_ACCELERATION: f64 = 0.05;

/// The summary of a run (also written as JSON).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Number of wheels.
    pub wheels: usize,
    /// What the tracking error measures: the cross-track distance from the waypoint legs
    /// (m), or the speed error to the controller's limited reference (m/s).
    pub tracking_metric: String,
    /// RMS tracking error.
    pub tracking_rms: f64,
    /// Largest tracking error.
    pub tracking_max: f64,
    /// For twist-profile runs, the RMS speed error to the raw command (m/s): what the
    /// limits (acceleration, wheel speed) and the loops together leave; `None` for waypoint runs.
    pub command_error_rms: Option<f64>,
    /// Distance of the final position from the target (last waypoint, or the pose the
    /// command integrates to), m.
    pub final_position_error_m: f64,
    /// Heading error at the end, degrees.
    pub final_heading_error_deg: f64,
    /// Slip events in the ground truth (a wheel slipping faster than 5 cm/s).
    pub slip_events: usize,
    /// Of those, detected by the controller's slip monitor.
    pub slip_detected: usize,
    /// Mean detection latency, ms (NaN when none was detected).
    pub detection_latency_mean_ms: f64,
    /// Largest detection latency, ms.
    pub detection_latency_max_ms: f64,
    /// Slip flags raised while no wheel slipped faster than 2 cm/s within 50 ms.
    pub false_alarms: usize,
    /// Electrical energy drawn from the supply, J.
    pub energy_j: f64,
    /// Largest motor current, A.
    pub peak_current_a: f64,
    /// Largest commanded wheel force over the true traction limit (above 1: the wheel slips).
    pub peak_force_over_limit: f64,
    /// Mean change of a commanded wheel force from one tick to the next in cruise, N: over
    /// the ticks whose reference does not accelerate (below 0.05 m/s^2 and rad/s^2, that tick
    /// and the one before), with no slip (neither in the truth nor flagged) and no change of
    /// the healthy mask, over the wheels that are healthy and work. What remains is the
    /// feedback's reaction to the measured speeds, the encoder quantisation above all.
    /// `None` when the log is not kept every tick or no tick is in cruise.
    pub force_chatter_n: Option<f64>,
    /// The largest such change, N.
    pub force_chatter_max_n: Option<f64>,
    /// Whether the robot was still omnidirectional at the end.
    pub omnidirectional: bool,
    /// The robot tipped over: it pitched onto an edge of its support polygon and its centre
    /// of mass passed over that edge. The planar model ends there, and so does the run.
    pub tipped: bool,
    /// When it tipped over, s.
    pub tipped_at_s: Option<f64>,
    /// The first wheel of the edge it tipped over.
    pub tipped_wheel: Option<usize>,
    /// The first time the robot pitched onto an edge of its support polygon (its zero-moment
    /// point left the polygon and the wheels of the other side left the floor), s. The run
    /// goes on: the robot stands on that edge until it lands again or tips over.
    pub pitch_at_s: Option<f64>,
    /// The first wheel that left the floor then.
    pub pitch_wheel: Option<usize>,
    /// The largest pitch angle, deg (0: every wheel stayed on the floor).
    pub max_pitch_deg: f64,
    /// The first time a wheel's load reached zero (it lifted), s; lifted-wheel faults excluded.
    pub wheel_lift_at_s: Option<f64>,
    /// That wheel.
    pub wheel_lift_wheel: Option<usize>,
    /// Time from the first motor failure to the firmware dropping that motor from its
    /// allocation (by its own monitor, or when the simulator announced it), ms; `None` when
    /// no motor failed or it was never found.
    pub motor_failure_detected_after_ms: Option<f64>,
    /// The mechanical energy balance's error at the end, J: kinetic energy gained minus
    /// (shaft work - gearbox friction - sliding - roller bearings).
    pub energy_balance_error_j: f64,
    /// Newton iterations per plant step, the largest.
    pub solver_iterations_max: usize,
    /// The wiring self-test's verdict as text (`Consistent (runner-up ..., misfit ...)`,
    /// `InvertedMotor(2) (...)`, ...), when it ran; the same as data in the keys below.
    pub wiring: Option<String>,
    /// How sure it is: the runner-up's misfit over the verdict's (above 3 is clear).
    pub wiring_margin: Option<f64>,
    /// The verdict's fault (`Consistent`, `InvertedMotor`, `SwappedWheels`, ...).
    pub wiring_fault: Option<String>,
    /// The wheels it names (0-based; empty for `Consistent`).
    pub wiring_wheels: Option<Vec<usize>>,
    /// The runner-up's fault.
    pub wiring_runner_up: Option<String>,
    /// The wheels the runner-up names.
    pub wiring_runner_up_wheels: Option<Vec<usize>>,
    /// The verdict's unexplained share of the measurements (0 is a perfect fit).
    pub wiring_misfit: Option<f64>,
    /// Per waypoint (waypoint runs only; empty otherwise), in order: how its leg went.
    pub waypoints: Vec<WaypointOutcome>,
    /// Simulated seconds per wall-clock second (set by the caller that timed the run).
    pub sim_seconds_per_wall_second: Option<f64>,
}

/// How one waypoint's leg went, on the true pose. The leg starts when the previous waypoint
/// was reached (the first at 0 s) and ends when this one is: an intermediate waypoint when
/// the robot first comes within the tolerance of it; the last when it is within the
/// tolerance and [`GOAL_HEADING_DEG`] of its heading and stays there to the end of the run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WaypointOutcome {
    /// Time from the leg's start to reaching the waypoint, s; `None` when it was never
    /// reached (or, for the last, not held to the end).
    pub time_to_goal_s: Option<f64>,
    /// How far the robot went past the waypoint along the leg's direction (from the previous
    /// waypoint, the first from the start), m; 0 when it never passed it. For an
    /// intermediate waypoint only up to reaching it (the next leg starts there).
    pub overshoot_m: f64,
    /// The largest slip speed of any wheel during the leg, m/s.
    pub peak_slip_mps: f64,
    /// Ground-truth slip events that began during the leg.
    pub slip_events: usize,
}

/// The heading tolerance of the last waypoint's `time_to_goal_s`, degrees.
pub const GOAL_HEADING_DEG: f64 = 1.0;

fn rms(x: &[f64]) -> f64 {
    let v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() { f64::NAN } else { (v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64).sqrt() }
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().copied().filter(|v| v.is_finite()).fold(0.0, |m, v| m.max(v.abs()))
}

/// Computes the summary from the log and the final plant.
pub fn summarize<const N: usize>(s: &Scenario, log: &Log, plant: &Plant<N>) -> Summary {
    let command = &s.command;
    let col = |name: &str| log.column(name).unwrap_or(&[]);
    let t = col("t");
    let waypoints = command.segments.is_empty() && !command.waypoints.is_empty();
    // The body-frame speed error of the true twist to a logged twist (x and y columns).
    let speed_error = |x: &str, y: &str| -> Vec<f64> {
        let (vx, vy, rx, ry) = (col("vx"), col("vy"), col(x), col(y));
        (0..t.len()).map(|k| (vx[k] - rx[k]).hypot(vy[k] - ry[k])).collect()
    };
    let (metric, errors, command_error_rms): (&str, Vec<f64>, Option<f64>) = if waypoints {
        ("cross-track distance (m)", col("cross_track").to_vec(), None)
    } else {
        (
            "speed error to the limited reference (m/s)",
            speed_error("ref_vx", "ref_vy"),
            Some(rms(&speed_error("cmd_vx", "cmd_vy"))),
        )
    };
    let (target, target_heading) = match command.waypoints.last() {
        Some(w) if waypoints => (nalgebra::Vector2::new(w.x, w.y), w.heading_deg.to_radians()),
        _ => {
            let last = |n: &str| col(n).last().copied().unwrap_or(0.0);
            (nalgebra::Vector2::new(last("ideal_x"), last("ideal_y")), last("ideal_heading"))
        }
    };
    let final_position_error_m = (plant.position - target).norm();
    let final_heading_error_deg = omni_core::odometry::wrap_angle(plant.heading - target_heading).to_degrees().abs();

    // Ground-truth slip events and their detection.
    let truth = col("slip_truth");
    let flag = col("slip_flag");
    let mut events: Vec<(f64, f64)> = Vec::new();
    for (k, &on) in truth.iter().enumerate() {
        if on > 0.5 {
            match events.last_mut() {
                Some(e) if t[k] - e.1 <= MERGE_GAP => e.1 = t[k],
                _ => events.push((t[k], t[k])),
            }
        }
    }
    let mut latencies = Vec::new();
    for (start, end) in &events {
        if let Some(k) = (0..t.len()).find(|&k| t[k] >= *start && t[k] <= end + DETECTION_WINDOW && flag[k] > 0.5) {
            latencies.push((t[k] - start) * 1e3);
        }
    }
    let per_wheel = |prefix: &str| -> Vec<&[f64]> { (0..N).map(|k| col(&format!("{prefix}_{k}"))).collect() };
    let slips = per_wheel("slip");
    let quiet = |k: usize| {
        (0..t.len())
            .filter(|&j| (t[j] - t[k]).abs() <= QUIET_WINDOW)
            .all(|j| slips.iter().all(|s| s.get(j).is_none_or(|v| v.abs() < QUIET_SLIP)))
    };
    let false_alarms = (1..flag.len()).filter(|&k| flag[k] > 0.5 && flag[k - 1] < 0.5 && quiet(k)).count();
    let currents = per_wheel("current");
    let peak_current_a = currents.iter().map(|c| max_abs(c)).fold(0.0, f64::max);
    let (forces, limits) = (per_wheel("force_cmd"), per_wheel("traction_limit"));
    // Wheels off the floor (a tenth of the static limit or less) do not count.
    let static_limit = s.floor.mu * s.robot.mass * omni_core::traction::GRAVITY / N as f64;
    let mut peak_force_over_limit: f64 = 0.0;
    for (f, l) in forces.iter().zip(&limits) {
        for (fi, li) in f.iter().zip(l.iter()) {
            if *li > 0.1 * static_limit {
                peak_force_over_limit = peak_force_over_limit.max(fi.abs() / li);
            }
        }
    }
    let (force_chatter_n, force_chatter_max_n) = match force_chatter::<N>(log, s.sim.log_every) {
        Some((m, x)) => (Some(m), Some(x)),
        None => (None, None),
    };
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    // Motor failure: the first row a motor is out, the first row after it the firmware drops it.
    let (ok, healthy) = (per_wheel("motor_ok"), per_wheel("healthy"));
    let failed_at = (0..N).filter_map(|k| ok[k].iter().position(|v| *v < 0.5).map(|r| (r, k))).min();
    let motor_failure_detected_after_ms =
        failed_at.and_then(|(r, k)| healthy[k].iter().skip(r).position(|v| *v < 0.5).map(|d| (t[r + d] - t[r]) * 1e3));
    let e = &plant.energy;
    let kinetic_0 = 0.0; // every run starts at rest
    let mechanical = e.shaft_work - e.motor_friction - e.contact - e.rollers;
    let energy_balance_error_j = (plant.kinetic_energy() - kinetic_0 - mechanical).abs();
    let iterations = col("solver_iterations").iter().fold(0.0f64, |m, v| m.max(*v)) as usize;
    Summary {
        scenario: s.name.clone(),
        duration_s: plant.time,
        wheels: N,
        tracking_metric: metric.into(),
        tracking_rms: rms(&errors),
        tracking_max: max_abs(&errors),
        command_error_rms,
        final_position_error_m,
        final_heading_error_deg,
        slip_events: events.len(),
        slip_detected: latencies.len(),
        detection_latency_mean_ms: mean(&latencies),
        detection_latency_max_ms: latencies.iter().copied().fold(f64::NAN, f64::max),
        false_alarms,
        energy_j: plant.energy.battery,
        peak_current_a,
        peak_force_over_limit,
        force_chatter_n,
        force_chatter_max_n,
        omnidirectional: col("omnidirectional").last().is_some_and(|v| *v > 0.5),
        tipped: plant.tipped.is_some(),
        tipped_at_s: plant.tipped.map(|e| e.time),
        tipped_wheel: plant.tipped.map(|e| e.wheel),
        pitch_at_s: plant.first_pitch.map(|e| e.time),
        pitch_wheel: plant.first_pitch.map(|e| e.wheel),
        max_pitch_deg: plant.max_pitch.to_degrees(),
        wheel_lift_at_s: plant.first_lift.map(|e| e.time),
        wheel_lift_wheel: plant.first_lift.map(|e| e.wheel),
        motor_failure_detected_after_ms,
        energy_balance_error_j,
        solver_iterations_max: iterations,
        wiring: None,
        wiring_margin: None,
        wiring_fault: None,
        wiring_wheels: None,
        wiring_runner_up: None,
        wiring_runner_up_wheels: None,
        wiring_misfit: None,
        waypoints: if waypoints { waypoint_outcomes(command, log, &events, &slips) } else { Vec::new() },
        sim_seconds_per_wall_second: None,
    }
}

/// Each waypoint's [`WaypointOutcome`] from the log (true pose `x`, `y`, `heading`).
fn waypoint_outcomes(
    command: &CommandSpec,
    log: &Log,
    events: &[(f64, f64)],
    slips: &[&[f64]],
) -> Vec<WaypointOutcome> {
    let col = |name: &str| log.column(name).unwrap_or(&[]);
    let (t, x, y, h) = (col("t"), col("x"), col("y"), col("heading"));
    let count = command.waypoints.len();
    let mut out = Vec::with_capacity(count);
    let (mut from, mut start_row, mut start_time) = ((0.0, 0.0), 0usize, 0.0);
    for (k, w) in command.waypoints.iter().enumerate() {
        let last = k + 1 == count;
        let off = |r: usize| (x[r] - w.x).hypot(y[r] - w.y);
        let turn = |r: usize| omni_core::odometry::wrap_angle(h[r] - w.heading_deg.to_radians()).abs().to_degrees();
        let rows = start_row..t.len();
        let reached = if last {
            // Within both tolerances from some row on, to the end.
            let outside = rows.clone().rev().find(|&r| off(r) > command.tolerance || turn(r) > GOAL_HEADING_DEG);
            match outside {
                None if start_row < t.len() => Some(start_row),
                Some(r) if r + 1 < t.len() => Some(r + 1),
                _ => None,
            }
        } else {
            rows.clone().find(|&r| off(r) <= command.tolerance)
        };
        let end_row = if last { t.len() } else { reached.map_or(t.len(), |r| r + 1) };
        let leg = (w.x - from.0, w.y - from.1);
        let length = leg.0.hypot(leg.1);
        let overshoot = if length > 0.0 {
            (start_row..end_row).map(|r| ((x[r] - w.x) * leg.0 + (y[r] - w.y) * leg.1) / length).fold(0.0, f64::max)
        } else {
            0.0
        };
        let peak = slips
            .iter()
            .map(|s| s.get(start_row..end_row).unwrap_or(&[]).iter().fold(0.0f64, |m, v| m.max(v.abs())))
            .fold(0.0, f64::max);
        // Legs are half-open in time: [reaching the previous waypoint, reaching this one).
        let end_time = match reached {
            Some(r) if !last => t[r],
            _ => f64::INFINITY,
        };
        let slip_events = events.iter().filter(|(a, _)| *a >= start_time && *a < end_time).count();
        out.push(WaypointOutcome {
            time_to_goal_s: reached.map(|r| t[r] - start_time),
            overshoot_m: overshoot,
            peak_slip_mps: peak,
            slip_events,
        });
        match reached {
            Some(r) => (start_row, start_time) = (r, t[r]),
            None => (start_row, start_time) = (t.len(), f64::INFINITY),
        }
        from = (w.x, w.y);
    }
    out
}

/// The mean and largest tick-to-tick change of the commanded forces in cruise (see
/// [`Summary::force_chatter_n`]), N; `None` unless every tick is logged and some is in cruise.
fn force_chatter<const N: usize>(log: &Log, log_every: u32) -> Option<(f64, f64)> {
    if log_every != 1 {
        return None;
    }
    let col = |name: &str| log.column(name).unwrap_or(&[]);
    let t = col("t");
    let reference = [col("ref_vx"), col("ref_vy"), col("ref_omega")];
    let (truth, flag) = (col("slip_truth"), col("slip_flag"));
    let wheel = |prefix: &str| -> Vec<&[f64]> { (0..N).map(|k| col(&format!("{prefix}_{k}"))).collect() };
    let (forces, ok, healthy) = (wheel("force_cmd"), wheel("motor_ok"), wheel("healthy"));
    let steady = |j: usize| {
        let dt = t[j] - t[j - 1];
        dt > 0.0 && reference.iter().all(|r| (r[j] - r[j - 1]).abs() < CRUISE_ACCELERATION * dt)
    };
    let (mut sum, mut count, mut max) = (0.0, 0usize, 0.0f64);
    for j in 2..t.len() {
        let quiet = [j, j - 1].iter().all(|&i| truth[i] < 0.5 && flag[i] < 0.5);
        let same_mask = healthy.iter().all(|h| (h[j] - h[j - 1]).abs() < 0.5);
        if !(steady(j) && steady(j - 1) && quiet && same_mask) {
            continue;
        }
        for k in 0..N {
            if healthy[k][j] > 0.5 && ok[k][j] > 0.5 {
                let d = (forces[k][j] - forces[k][j - 1]).abs();
                if d.is_finite() {
                    sum += d;
                    count += 1;
                    max = max.max(d);
                }
            }
        }
    }
    (count > 0).then(|| (sum / count as f64, max))
}

impl Summary {
    /// Records the wiring self-test's report, as text (`wiring`) and as data.
    pub fn set_wiring(&mut self, r: &omni_core::wiring::WiringReport<f64>) {
        let (fault, wheels) = crate::wiring::fault_parts(r.verdict);
        let (runner_up, runner_up_wheels) = crate::wiring::fault_parts(r.runner_up);
        self.wiring = Some(crate::wiring::describe(r));
        self.wiring_margin = Some(r.margin);
        self.wiring_fault = Some(fault.to_string());
        self.wiring_wheels = Some(wheels);
        self.wiring_runner_up = Some(runner_up.to_string());
        self.wiring_runner_up_wheels = Some(runner_up_wheels);
        self.wiring_misfit = Some(r.misfit);
    }

    /// The summary as a table for a terminal.
    pub fn table(&self) -> String {
        let mut rows: Vec<(String, String)> = vec![
            ("scenario".into(), self.scenario.clone()),
            ("simulated time".into(), format!("{:.2} s, {} wheels", self.duration_s, self.wheels)),
            (format!("tracking error RMS, {}", self.tracking_metric), format!("{:.4}", self.tracking_rms)),
            (format!("tracking error max, {}", self.tracking_metric), format!("{:.4}", self.tracking_max)),
        ];
        if let Some(e) = self.command_error_rms {
            rows.push(("speed error RMS to the raw command".into(), format!("{e:.4} m/s")));
        }
        rows.extend([
            (
                "final pose error".into(),
                format!("{:.4} m, {:.2} deg", self.final_position_error_m, self.final_heading_error_deg),
            ),
            ("slip events (ground truth)".into(), self.slip_events.to_string()),
            (
                "slip events detected".into(),
                if self.wheels <= 3 {
                    "cannot be: three wheels leave no redundancy (I - D D+ = 0)".into()
                } else {
                    format!(
                        "{} (latency mean {:.1} ms, max {:.1} ms)",
                        self.slip_detected, self.detection_latency_mean_ms, self.detection_latency_max_ms
                    )
                },
            ),
            ("false alarms".into(), self.false_alarms.to_string()),
            ("energy drawn".into(), format!("{:.2} J", self.energy_j)),
            ("peak current".into(), format!("{:.2} A", self.peak_current_a)),
            ("peak force / traction limit".into(), format!("{:.2}", self.peak_force_over_limit)),
            (
                "force chatter in cruise".into(),
                match (self.force_chatter_n, self.force_chatter_max_n) {
                    (Some(m), Some(x)) => format!("{m:.3} N per tick (max {x:.3} N)"),
                    _ => "-".into(),
                },
            ),
            ("drive".into(), if self.omnidirectional { "omnidirectional".into() } else { "degraded".into() }),
            (
                "pitched onto an edge".into(),
                match (self.pitch_at_s, self.pitch_wheel) {
                    (Some(t), Some(k)) => {
                        format!("at {t:.3} s (wheel {k} left the floor), largest pitch {:.1} deg", self.max_pitch_deg)
                    }
                    _ => "never".into(),
                },
            ),
            (
                "tipped over".into(),
                match (self.tipped_at_s, self.tipped_wheel) {
                    (Some(t), Some(k)) => format!("yes, at {t:.3} s over wheel {k}'s edge; the run stops there"),
                    _ => "no".into(),
                },
            ),
            (
                "wheel lifted".into(),
                match (self.wheel_lift_at_s, self.wheel_lift_wheel) {
                    (Some(t), Some(k)) => format!("wheel {k} at {t:.3} s"),
                    _ => "never".into(),
                },
            ),
            (
                "motor failure found".into(),
                self.motor_failure_detected_after_ms.map_or("-".into(), |ms| format!("after {ms:.0} ms")),
            ),
            ("energy balance".into(), format!("error {:.1e} J", self.energy_balance_error_j)),
        ]);
        if let (Some(w), Some(m)) = (&self.wiring, self.wiring_margin) {
            rows.push(("wiring self-test".into(), format!("{w} (margin {m:.1})")));
        }
        if let Some(speed) = self.sim_seconds_per_wall_second {
            rows.push(("speed".into(), format!("{speed:.0} simulated seconds per wall-clock second")));
        }
        for (k, w) in self.waypoints.iter().enumerate() {
            let time = w.time_to_goal_s.map_or_else(|| "never reached".to_string(), |t| format!("{t:.3} s"));
            rows.push((
                format!("waypoint {k}"),
                format!(
                    "{time}, overshoot {:.3} m, peak slip {:.3} m/s, {} slip events",
                    w.overshoot_m, w.peak_slip_mps, w.slip_events
                ),
            ));
        }
        let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
        rows.iter().map(|(k, v)| format!("{k:<width$}  {v}\n")).collect()
    }
}
