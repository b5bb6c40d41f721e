//! The documentation tables: every log column with its unit, every summary key, every fault
//! bit, in one place. `omni-sim run --help` prints them ([`help_text`]), `omnidrive.tables`
//! renders them (docstrings, `docs/PYTHON.md`), and the tests check them against real runs
//! and omni-core's bits, so a column or key added without a line here fails a test.

use omni_core::Faults;

/// `(name, unit, meaning)`; `_k` is one column per wheel, `rim_0 ... rim_{n-1}`.
pub const LOG_COLUMNS: &[(&str, &str, &str)] = &[
    ("t", "s", "simulated time at the end of the tick"),
    ("x", "m", "true world position, x"),
    ("y", "m", "true world position, y"),
    ("heading", "rad", "true heading"),
    ("vx", "m/s", "true body twist at the end of the tick, forward"),
    ("vy", "m/s", "true body twist, leftward"),
    ("omega", "rad/s", "true body twist, counter-clockwise"),
    ("est_vx", "m/s", "the controller's estimated twist, forward"),
    ("est_vy", "m/s", "the controller's estimated twist, leftward"),
    ("est_omega", "rad/s", "the controller's estimated twist, turn rate"),
    ("est_x", "m", "the firmware's pose estimate (the pose estimator's; the controller's odometry without it), x"),
    ("est_y", "m", "the firmware's pose estimate, y"),
    ("est_heading", "rad", "the firmware's pose estimate, heading"),
    ("est_std_x", "m", "the pose estimator's standard deviation of x (NaN without it)"),
    ("est_std_y", "m", "its standard deviation of y"),
    ("est_std_heading", "rad", "its standard deviation of the heading"),
    ("odo_x", "m", "plain wheel odometry (D+ m, exact SE(2)) for comparison, x"),
    ("odo_y", "m", "plain wheel odometry, y"),
    ("odo_heading", "rad", "plain wheel odometry, heading"),
    ("pose_meas_x", "m", "a pose-sensor frame delivered this tick, x (NaN otherwise)"),
    ("pose_meas_y", "m", "the pose-sensor frame, y (NaN otherwise)"),
    ("pose_meas_heading", "rad", "the pose-sensor frame, heading (NaN otherwise)"),
    ("pose_meas_age", "s", "the pose-sensor frame's age when delivered (its latency; NaN otherwise)"),
    ("gyro", "rad/s", "the gyro's reading (NaN without a gyro)"),
    ("ref_vx", "m/s", "the controller's limited reference twist, forward"),
    ("ref_vy", "m/s", "the limited reference, leftward"),
    ("ref_omega", "rad/s", "the limited reference, turn rate"),
    ("cmd_vx", "m/s", "the command in the body frame, forward"),
    ("cmd_vy", "m/s", "the command in the body frame, leftward"),
    ("cmd_omega", "rad/s", "the command, turn rate"),
    ("ideal_x", "m", "the pose that following the command exactly would give, x"),
    ("ideal_y", "m", "that pose, y"),
    ("ideal_heading", "rad", "that pose, heading"),
    ("cross_track", "m", "distance from the current waypoint leg (NaN without waypoints)"),
    ("truth_before_vx", "m/s", "true body twist at the start of the tick (what the encoders saw), forward"),
    ("truth_before_vy", "m/s", "that twist, leftward"),
    ("truth_before_omega", "rad/s", "that twist, turn rate"),
    ("rim_k", "m/s", "wheel k's true rim speed"),
    ("measured_k", "m/s", "wheel k's rim speed as the controller measured it (encoders)"),
    ("slip_k", "m/s", "wheel k's largest slip speed during the tick"),
    ("force_cmd_k", "N", "wheel k's commanded traction force"),
    ("force_contact_k", "N", "wheel k's contact force along its rim"),
    ("force_roller_k", "N", "wheel k's contact force along its rollers' free direction"),
    ("traction_limit_k", "N", "wheel k's true traction limit mu N cos(gamma)"),
    ("firmware_limit_k", "N", "wheel k's traction limit as the firmware has it"),
    ("load_k", "N", "wheel k's normal load"),
    ("voltage_k", "V", "wheel k's motor voltage"),
    ("current_k", "A", "wheel k's motor current"),
    ("motor_ok_k", "1/0", "1 while wheel k's motor works (the truth), 0 after it failed"),
    ("healthy_k", "1/0", "1 while the firmware allocates to wheel k's motor"),
    ("slip_level", "1", "the slip monitor's level |P m| / max(rms(m), noise floor)"),
    ("slip_flag", "1/0", "the slip monitor's debounced flag"),
    ("slip_wheel", "wheel", "the wheel named as slipping (0-based), -1 for none"),
    ("slip_truth", "1/0", "ground truth: some wheel slips faster than 5 cm/s"),
    ("acceleration_scale", "1", "share of the wanted acceleration the traction limits allowed"),
    ("faults", "bits", "the step's fault flags (omnidrive.Faults)"),
    ("omnidirectional", "1/0", "the healthy motors still span every motion"),
    ("energy", "J", "energy drawn from the battery so far"),
    ("bus_voltage", "V", "battery bus voltage"),
    ("bus_current", "A", "battery current"),
    ("slip_threshold", "1", "the slip monitor's threshold"),
    ("solver_iterations", "count", "Newton iterations of the plant's last step"),
    ("pitch", "rad", "the robot's pitch about an edge of its support polygon (0: every wheel on the floor)"),
    ("motor_suspect", "wheel", "the motor monitor's suspect (0-based), -1 for none"),
    ("motor_deficit", "1", "the suspect motor's deficit ratio (NaN without a suspect)"),
    ("motor_residual", "m/s^2", "the size of the acceleration the motor model misses (NaN without a suspect)"),
];

/// `(key, unit, meaning)` of the summary (JSON `null` and Python `None` for "none").
pub const SUMMARY_KEYS: &[(&str, &str, &str)] = &[
    ("scenario", "-", "the scenario's name"),
    ("duration_s", "s", "simulated time"),
    ("wheels", "count", "number of wheels"),
    ("tracking_metric", "-", "what the tracking error measures (cross-track distance or speed error)"),
    ("tracking_rms", "m or m/s", "RMS tracking error"),
    ("tracking_max", "m or m/s", "largest tracking error"),
    ("command_error_rms", "m/s", "twist profiles: RMS speed error to the raw command (None for waypoint runs)"),
    ("final_position_error_m", "m", "distance of the final position from the target"),
    ("final_heading_error_deg", "deg", "heading error at the end"),
    ("slip_events", "count", "slip events in the ground truth (a wheel slipping faster than 5 cm/s)"),
    ("slip_detected", "count", "of those, detected by the slip monitor"),
    ("detection_latency_mean_ms", "ms", "mean detection latency (None when none was detected)"),
    ("detection_latency_max_ms", "ms", "largest detection latency"),
    ("false_alarms", "count", "slip flags raised while nothing slipped"),
    ("energy_j", "J", "electrical energy drawn from the supply"),
    ("peak_current_a", "A", "largest motor current"),
    ("peak_force_over_limit", "1", "largest commanded force over the true traction limit"),
    (
        "force_chatter_n",
        "N",
        "mean tick-to-tick change of a commanded wheel force in cruise (reference not accelerating, no slip; None: log not kept every tick)",
    ),
    ("force_chatter_max_n", "N", "the largest such change"),
    ("omnidirectional", "bool", "still omnidirectional at the end"),
    (
        "tipped",
        "bool",
        "the robot tipped over: pitched on an edge, its centre of mass passed over it (the run stops there)",
    ),
    ("tipped_at_s", "s", "when it tipped over (None: never)"),
    ("tipped_wheel", "wheel", "the first wheel of the edge it tipped over"),
    ("pitch_at_s", "s", "the first time the robot pitched onto an edge, the other wheels off the floor (None: never)"),
    ("pitch_wheel", "wheel", "the first wheel that left the floor then"),
    ("max_pitch_deg", "deg", "the largest pitch angle (0: every wheel stayed on the floor)"),
    ("wheel_lift_at_s", "s", "the first time a wheel lifted (None: never)"),
    ("wheel_lift_wheel", "wheel", "that wheel"),
    ("motor_failure_detected_after_ms", "ms", "time from a motor failure to the firmware dropping it (None: never)"),
    (
        "waypoints",
        "-",
        "per waypoint in order (waypoint runs; else empty): time_to_goal_s (s from reaching the previous one; the last within the tolerance and 1 degree and staying; None: never), overshoot_m past it along the leg, peak_slip_mps, slip_events during the leg",
    ),
    ("energy_balance_error_j", "J", "the mechanical energy balance's error at the end"),
    ("solver_iterations_max", "count", "largest Newton iterations per plant step"),
    (
        "wiring",
        "-",
        "the wiring self-test's verdict, e.g. 'SwappedWheels(0, 1) (runner-up ..., misfit ...)' (None: not run)",
    ),
    ("wiring_margin", "1", "the self-test's runner-up misfit over the verdict's (above 3 is clear; None: not run)"),
    (
        "wiring_fault",
        "-",
        "the self-test's verdict as data: 'Consistent', 'InvertedMotor', ..., 'SwappedEncoders' (None: not run)",
    ),
    ("wiring_wheels", "wheel", "the wheels the verdict names, 0-based ([] for 'Consistent'; None: not run)"),
    ("wiring_runner_up", "-", "the runner-up's fault (None: not run)"),
    ("wiring_runner_up_wheels", "wheel", "the wheels the runner-up names (None: not run)"),
    ("wiring_misfit", "1", "the verdict's unexplained share of the measurements, 0 a perfect fit (None: not run)"),
    ("sim_seconds_per_wall_second", "1", "simulated seconds per wall-clock second of this run (the machine's speed)"),
];

/// `(name, bits, meaning)` of omni-core's `Faults`.
pub const FAULT_BITS: &[(&str, Faults, &str)] = &[
    (
        "INVALID_SAMPLE",
        Faults::INVALID_SAMPLE,
        "the sample (measurements or dt) was not finite or not plausible: rejected",
    ),
    ("INVALID_COMMAND", Faults::INVALID_COMMAND, "a command with NaN, infinity or an implausible number was ignored"),
    ("COMMAND_TIMEOUT", Faults::COMMAND_TIMEOUT, "no command within the timeout: a controlled stop"),
    ("DEGRADED", Faults::DEGRADED, "the healthy motors cannot produce every motion"),
    (
        "NON_FINITE_OUTPUT",
        Faults::NON_FINITE_OUTPUT,
        "the computation produced a non-finite value: the safe command was sent",
    ),
    ("VOLTAGE_SATURATED", Faults::VOLTAGE_SATURATED, "some motor voltage hit the supply limit"),
    ("TRACTION_LIMITED", Faults::TRACTION_LIMITED, "the forces were scaled down to the traction (or current) limits"),
    (
        "MOTOR_FAILED",
        Faults::MOTOR_FAILED,
        "the motor monitor found a failed motor this tick and dropped it from the allocation",
    ),
];

/// The three tables as plain text for `omni-sim run --help`: one line per column, key and
/// bit: name, unit, meaning.
pub fn help_text() -> String {
    let mut out = String::from("Log columns (log.csv; _k is one column per wheel, 0-based):\n");
    for (name, unit, meaning) in LOG_COLUMNS {
        out.push_str(&format!("  {name:<26} {unit:<9} {meaning}\n"));
    }
    out.push_str("\nSummary keys (summary.json; null for none):\n");
    for (name, unit, meaning) in SUMMARY_KEYS {
        out.push_str(&format!("  {name:<32} {unit:<9} {meaning}\n"));
    }
    out.push_str("\nFault bits (the log's faults column):\n");
    for (name, bits, meaning) in FAULT_BITS {
        out.push_str(&format!("  {name:<18} {:>3}  {meaning}\n", bits.bits()));
    }
    out
}
