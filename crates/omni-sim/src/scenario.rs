//! Scenario files (TOML): robot, motors, floor, controller, command, faults, timing.
//!
//! Every table rejects unknown keys; a parse error names its line and column, and so does a
//! value out of range (loading validates the scenario as a run would before it starts). Every field has
//! the built-in default robot's value (the paper's kind of small-size-league robot, taken
//! from `omni_core::presets`, the one source of those numbers), so a scenario only states
//! what it changes. Wheels are numbered from 0 in the order the layout lists them, as in
//! the log's columns (`rim_0`, ...) and in omni-core (the paper's wheel 1 is wheel 0).

use omni_core::presets as p;
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// A whole scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A name for logs and summaries.
    pub name: String,
    /// The robot's geometry and mass.
    pub robot: RobotSpec,
    /// The drive motors (all wheels alike).
    pub motor: MotorSpec,
    /// The floor.
    pub floor: FloorSpec,
    /// The firmware controller's settings.
    pub controller: ControllerSpec,
    /// What the robot is told to do.
    pub command: CommandSpec,
    /// Scheduled faults.
    #[serde(rename = "fault")]
    pub faults: Vec<FaultSpec>,
    /// What the robot's software can sense besides its encoders.
    pub sensors: SensorsSpec,
    /// Duration and integration.
    pub sim: SimSpec,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "default".into(),
            robot: RobotSpec::default(),
            motor: MotorSpec::default(),
            floor: FloorSpec::default(),
            controller: ControllerSpec::default(),
            command: CommandSpec::default(),
            faults: Vec::new(),
            sensors: SensorsSpec::default(),
            sim: SimSpec::default(),
        }
    }
}

/// Wheel layouts, as omni-core's presets and constructors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LayoutSpec {
    /// `Layout::symmetric4(phi, radius)`.
    Symmetric4 {
        /// Motor axis angle, degrees (paper's convention).
        phi_deg: f64,
        /// Wheel distance from the centre, m.
        radius: f64,
    },
    /// `Layout::asymmetric4(phi, theta, radius)`.
    Asymmetric4 {
        /// Front motor axis angle, degrees.
        phi_deg: f64,
        /// Rear motor axis angle, degrees.
        theta_deg: f64,
        /// Wheel distance, m.
        radius: f64,
    },
    /// `Layout::regular(radius, offset)` with `wheels` wheels (3..=8).
    Regular {
        /// Number of wheels.
        wheels: usize,
        /// Wheel distance, m.
        radius: f64,
        /// Angle of wheel 0 from the x axis, degrees.
        offset_deg: f64,
    },
    /// `Layout::mecanum(half_length, half_width)`.
    Mecanum {
        /// Half the wheelbase, m.
        half_length: f64,
        /// Half the track, m.
        half_width: f64,
    },
    /// Any wheels (3..=8).
    Wheels {
        /// The wheels in order.
        wheel: Vec<WheelSpec>,
    },
}

/// One wheel of a [`LayoutSpec::Wheels`] layout.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelSpec {
    /// Contact point x (forward), m.
    pub x: f64,
    /// Contact point y (left), m.
    pub y: f64,
    /// Drive direction, degrees from the x axis.
    pub drive_deg: f64,
    /// Roller angle, degrees (0 omni, +-45 mecanum).
    #[serde(default)]
    pub roller_deg: f64,
}

/// Geometry and mass of the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSpec {
    /// The wheel layout.
    pub layout: LayoutSpec,
    /// Mass, kg.
    pub mass: f64,
    /// `I = alpha m R^2` (ignored when `inertia` is given).
    pub alpha: f64,
    /// Moment of inertia, kg m^2 (overrides `alpha`).
    pub inertia: Option<f64>,
    /// Height of the centre of mass, m.
    pub com_height: f64,
    /// Wheel radius, m.
    pub wheel_radius: f64,
    /// Inertia of one wheel about its axle, kg m^2.
    pub wheel_inertia: f64,
    /// How the robot as built differs from what its firmware assumes.
    pub mismatch: MismatchSpec,
    /// How the robot is wired (mistakes the wiring self-test should find).
    pub wiring: WiringSpec,
}

/// Wiring mistakes: the firmware's channel `k` is meant for wheel `k`.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WiringSpec {
    /// Two wheels whose motor and encoder channels are both swapped.
    pub swapped_wheels: Option<[usize; 2]>,
    /// Two wheels whose motor cables are swapped (encoders as they should be).
    pub swapped_motors: Option<[usize; 2]>,
    /// Two wheels whose encoder cables are swapped (motors as they should be).
    pub swapped_encoders: Option<[usize; 2]>,
    /// Wheels whose motor turns backwards for a positive voltage.
    pub inverted_motors: Vec<usize>,
    /// Wheels whose encoder counts backwards.
    pub inverted_encoders: Vec<usize>,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            layout: LayoutSpec::Symmetric4 { phi_deg: p::PHI_DEG, radius: p::ROBOT_RADIUS },
            mass: p::MASS,
            alpha: p::ALPHA,
            inertia: None,
            com_height: p::COM_HEIGHT,
            wheel_radius: p::WHEEL_RADIUS,
            wheel_inertia: p::WHEEL_INERTIA,
            mismatch: MismatchSpec::default(),
            wiring: WiringSpec::default(),
        }
    }
}

/// The plant's parameters as relative errors against the firmware's (the firmware always
/// uses the nominal values): `0.02` means 2 % more in the plant. Per-wheel lists give one
/// value per wheel (wheel 0 first); an empty list means no error.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MismatchSpec {
    /// Relative error of each wheel's radius.
    pub wheel_radius: Vec<f64>,
    /// Error of each wheel's drive direction, degrees (counter-clockwise).
    pub drive_angle_deg: Vec<f64>,
    /// Relative error of every motor's torque and back-EMF constant.
    pub motor_constant: f64,
    /// Relative error of every motor's resistance.
    pub resistance: f64,
    /// Relative error of the mass.
    pub mass: f64,
    /// Relative error of the moment of inertia.
    pub inertia: f64,
}

/// A brushed DC motor with gearbox and encoder (defaults: Maxon EC 45 flat 50 W, 24 V).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorSpec {
    /// Terminal resistance, ohm.
    pub resistance: f64,
    /// Terminal inductance, H.
    pub inductance: f64,
    /// Torque constant, N m/A.
    pub torque_constant: f64,
    /// Speed constant, rpm/V (the back-EMF constant is its inverse in SI units).
    pub speed_constant_rpm_per_v: f64,
    /// Rotor inertia, kg m^2.
    pub rotor_inertia: f64,
    /// Motor turns per wheel turn.
    pub gear_ratio: f64,
    /// Gearbox efficiency.
    pub efficiency: f64,
    /// Viscous friction at the motor shaft, N m s/rad.
    pub viscous_friction: f64,
    /// Coulomb friction at the motor shaft, N m.
    pub coulomb_friction: f64,
    /// Supply voltage, V.
    pub supply_voltage: f64,
    /// Current limit of the driver, A.
    pub current_limit: f64,
    /// Encoder ticks per motor revolution.
    pub encoder_ticks_per_motor_rev: f64,
    /// Width of the hardware counter the firmware reads its encoder from, bits (16 for most
    /// microcontroller timers, 64 for a counter that never wraps): the firmware differences
    /// the counts modulo `2^bits` and reads the result as signed, which is exact while fewer
    /// than `2^(bits-1)` ticks pass in one control period.
    pub encoder_counter_bits: u32,
    /// Internal resistance of the battery and its wiring, ohm: the bus voltage sags by it
    /// times the current drawn.
    pub battery_resistance: f64,
}

impl Default for MotorSpec {
    fn default() -> Self {
        Self {
            resistance: p::RESISTANCE,
            inductance: p::INDUCTANCE,
            torque_constant: p::TORQUE_CONSTANT,
            speed_constant_rpm_per_v: p::SPEED_CONSTANT_RPM_PER_V,
            rotor_inertia: p::ROTOR_INERTIA,
            gear_ratio: p::GEAR_RATIO,
            efficiency: p::EFFICIENCY,
            viscous_friction: 2e-6,
            coulomb_friction: 2e-3,
            supply_voltage: p::SUPPLY_VOLTAGE,
            current_limit: p::CURRENT_LIMIT,
            encoder_ticks_per_motor_rev: p::ENCODER_TICKS_PER_MOTOR_REV,
            encoder_counter_bits: 16,
            // A 6S LiPo of a few Ah: about 8 milliohm per cell, plus connectors and wiring.
            battery_resistance: 0.06,
        }
    }
}

/// A rectangle of the floor (world frame) with its own friction coefficient.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchSpec {
    /// Lower x bound, m.
    pub x_min: f64,
    /// Upper x bound, m.
    pub x_max: f64,
    /// Lower y bound, m.
    pub y_min: f64,
    /// Upper y bound, m.
    pub y_max: f64,
    /// Friction coefficient inside.
    pub mu: f64,
}

/// Wheel-floor contact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FloorSpec {
    /// Friction coefficient.
    pub mu: f64,
    /// Slip speed (m/s) over which the Coulomb force is regularised.
    pub slip_speed: f64,
    /// Viscous friction of the rollers along their free direction, N s/m.
    pub roller_viscous: f64,
    /// Coulomb friction of the rollers, as a fraction of the normal load.
    pub roller_coulomb: f64,
    /// Patches with other friction.
    #[serde(rename = "patch")]
    pub patches: Vec<PatchSpec>,
}

impl Default for FloorSpec {
    fn default() -> Self {
        Self { mu: p::MU, slip_speed: 1e-3, roller_viscous: 0.05, roller_coulomb: 0.005, patches: Vec::new() }
    }
}

/// The firmware controller (omni-core) as configured on the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// "decoupled" or "per_wheel".
    pub mode: omni_core::ControlMode,
    /// "least_energy" or "least_peak".
    pub allocation: omni_core::AllocationMode,
    /// Time constant of the translation loop, s.
    pub translation_tau: f64,
    /// Time constant of the rotation loop, s.
    pub rotation_tau: f64,
    /// Translational acceleration limit, m/s^2.
    pub max_acceleration: f64,
    /// Angular acceleration limit, rad/s^2.
    pub max_angular_acceleration: f64,
    /// Jerk limit, m/s^3.
    pub max_jerk: Option<f64>,
    /// Rim speed limit, m/s.
    pub max_wheel_speed: f64,
    /// The friction coefficient the firmware assumes for its traction limits.
    pub mu: f64,
    /// Traction limits follow the estimated load transfer.
    pub load_transfer: bool,
    /// Slip level threshold.
    pub slip_threshold: f64,
    /// Command timeout, s.
    pub command_timeout: f64,
    /// Rate of the radio commands, Hz.
    pub command_rate_hz: f64,
    /// Delay of the encoder samples, s (rounded to integration steps).
    pub sensor_delay: f64,
    /// Time from taking a sample to applying its output, s (the firmware's computation and
    /// the driver's update). The step itself takes about 12 us on a 168 MHz Cortex-M4F.
    pub compute_latency: f64,
    /// Share of the odometry's rotation taken from the gyro, 0 to 1 (needs `[sensors.gyro]`).
    pub gyro_weight: f64,
    /// The controller's motor monitor finds failed motors on its own (omni-core's
    /// `MotorMonitor`, default settings).
    pub motor_monitor: bool,
    /// Time constant of omni-core's velocity observer, s (0: off, the loops track the
    /// twist of the encoder speeds as measured, quantisation and all).
    pub observer_time_constant: f64,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            mode: omni_core::ControlMode::Decoupled,
            allocation: omni_core::AllocationMode::LeastEnergy,
            translation_tau: p::TRANSLATION_TAU,
            rotation_tau: p::ROTATION_TAU,
            max_acceleration: p::MAX_ACCELERATION,
            max_angular_acceleration: p::MAX_ANGULAR_ACCELERATION,
            max_jerk: None,
            max_wheel_speed: p::MAX_WHEEL_SPEED,
            mu: p::MU,
            load_transfer: false,
            slip_threshold: 0.12,
            command_timeout: p::COMMAND_TIMEOUT,
            command_rate_hz: 100.0,
            sensor_delay: 0.0,
            compute_latency: 0.0,
            gyro_weight: 0.0,
            motor_monitor: true,
            observer_time_constant: 0.01,
        }
    }
}

/// A piece of a twist profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// How long, s.
    pub duration: f64,
    /// Forward speed, m/s.
    #[serde(default)]
    pub vx: f64,
    /// Leftward speed, m/s.
    #[serde(default)]
    pub vy: f64,
    /// Turn rate, rad/s.
    #[serde(default)]
    pub omega: f64,
    /// "body" or "field".
    #[serde(default)]
    pub frame: omni_core::Frame,
}

/// A pose to reach.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// World x, m.
    pub x: f64,
    /// World y, m.
    pub y: f64,
    /// Heading, degrees.
    #[serde(default)]
    pub heading_deg: f64,
}

/// The command: a twist profile, or waypoints followed by a pose controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandSpec {
    /// Twist segments, in order.
    #[serde(rename = "segment")]
    pub segments: Vec<SegmentSpec>,
    /// Waypoints, in order (used when there are no segments).
    #[serde(rename = "waypoint")]
    pub waypoints: Vec<WaypointSpec>,
    /// Cruise speed towards waypoints, m/s.
    pub speed: f64,
    /// Turn rate limit towards waypoint headings, rad/s.
    pub turn_rate: f64,
    /// Distance at which a waypoint counts as reached, m.
    pub tolerance: f64,
    /// How the waypoints are followed: `proportional` (drive at `speed` towards the
    /// waypoint, slowing within 0.25 m) or `planned` (omni-core's planner: a near
    /// time-optimal trajectory inside the robot's motion envelope to each waypoint, stopping
    /// there, tracked with its twist as feedforward and pose feedback).
    pub follower: FollowerKind,
    /// The planned follower's feedforward lead, s: it sends the reference twist this far
    /// ahead, to make up for the velocity loop's lag (about its time constant).
    pub lead: f64,
    /// The planned follower's pose-feedback gain, 1/s (position and heading).
    pub pose_gain: f64,
    /// Run the firmware's wiring self-test (omni-core's `WiringTest`) first: the summary
    /// reports its verdict.
    pub self_test: bool,
}

impl Default for CommandSpec {
    fn default() -> Self {
        Self {
            segments: Vec::new(),
            waypoints: Vec::new(),
            speed: 1.0,
            turn_rate: 3.0,
            tolerance: 0.05,
            follower: FollowerKind::Proportional,
            lead: 0.04,
            pose_gain: 6.0,
            self_test: false,
        }
    }
}

/// How waypoints are followed (see [`CommandSpec::follower`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FollowerKind {
    /// Towards the waypoint at the cruise speed, slowing within 0.25 m.
    #[default]
    Proportional,
    /// Along omni-core's planned trajectory to each waypoint.
    Planned,
    /// Along the plan of one acceleration and one speed for every direction (the weakest
    /// direction's: omni-core's `Planner::single_limit`, what a WPILib user configures),
    /// tracked as `Planned` is: for comparison only.
    SingleLimit,
}

/// A fault scheduled in time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// What goes wrong.
    pub kind: FaultKind,
    /// The wheel concerned (0-based), where it applies.
    #[serde(default)]
    pub wheel: usize,
    /// Start, s.
    pub start: f64,
    /// End, s (forever when absent).
    #[serde(default)]
    pub end: Option<f64>,
    /// Encoder noise amplitude, ticks (uniform, `encoder_noise`).
    #[serde(default)]
    pub ticks: u32,
    /// For `motor_failure`: the simulator tells the firmware this long after the failure, s
    /// (as a motor driver's fault line would). Absent: it is never told, and only the
    /// controller's own motor monitor can find the failure.
    #[serde(default)]
    pub announce_after: Option<f64>,
}

/// The kinds of fault.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The motor stops giving torque (open circuit); its wheel still rolls and counts.
    MotorFailure,
    /// The wheel leaves the floor (no load, no traction).
    LiftedWheel,
    /// Random ticks added to the wheel's encoder count.
    EncoderNoise,
    /// The controller's sample is lost (it sees NaN for every wheel).
    DroppedSample,
    /// One wheel's sample is NaN.
    NanSample,
}

/// What the robot's software senses besides its encoders. Each sensor has realistic
/// defaults for a small-size-league robot; `enabled = false` removes it.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsSpec {
    /// A rate gyro about the vertical axis, read by the firmware every control tick.
    pub gyro: GyroSpec,
    /// An external pose sensor (the league's overhead vision), read by the off-board
    /// software that sends the commands (the waypoint follower).
    pub pose: PoseSpec,
    /// The firmware's pose estimator (omni-core's `PoseEstimator`), fusing the encoders, the
    /// gyro and the pose sensor's frames (sent to the robot with their age).
    pub estimator: EstimatorSpec,
}

/// The firmware's pose estimator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSpec {
    /// Whether the firmware runs it (else its pose is plain odometry).
    pub enabled: bool,
    /// Whether the pose sensor's frames reach the robot (by radio, with their age).
    pub pose_fixes: bool,
    /// Whether each wheel is weighed by the slip it explains (off: the plain projection).
    pub slip_weighting: bool,
}

impl Default for EstimatorSpec {
    fn default() -> Self {
        Self { enabled: true, pose_fixes: true, slip_weighting: true }
    }
}

/// A MEMS rate gyro. Defaults: 0.1 deg/s white noise per sample (a BMI088-class gyro at
/// 1 kHz, after its filter), a constant bias of 0.2 deg/s left after calibration, and a
/// bias random walk of 0.005 deg/s per square-root second.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GyroSpec {
    /// Whether the robot has it.
    pub enabled: bool,
    /// Standard deviation of the white noise of one sample, deg/s.
    pub noise_deg_s: f64,
    /// Constant bias, deg/s.
    pub bias_deg_s: f64,
    /// Random walk of the bias, deg/s per square-root second.
    pub bias_drift_deg_s: f64,
}

impl Default for GyroSpec {
    fn default() -> Self {
        Self { enabled: true, noise_deg_s: 0.1, bias_deg_s: 0.2, bias_drift_deg_s: 0.005 }
    }
}

/// An overhead camera system. Defaults (SSL-Vision): 60 frames per second, 2 mm and 0.5
/// degree of noise (standard deviations), 30 ms from exposure to the off-board software,
/// 2 % of frames lost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoseSpec {
    /// Whether there is one (without it the waypoint follower cannot run).
    pub enabled: bool,
    /// Frames per second.
    pub rate_hz: f64,
    /// Standard deviation of each position coordinate, m.
    pub noise_m: f64,
    /// Standard deviation of the heading, degrees.
    pub noise_deg: f64,
    /// Time from exposure to delivery, s.
    pub latency: f64,
    /// Share of frames lost, 0 to 1.
    pub dropout: f64,
}

impl Default for PoseSpec {
    fn default() -> Self {
        Self { enabled: true, rate_hz: 60.0, noise_m: 0.002, noise_deg: 0.5, latency: 0.03, dropout: 0.02 }
    }
}

/// Time and integration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSpec {
    /// Simulated time, s.
    pub duration: f64,
    /// Integration step, s.
    pub step: f64,
    /// Seed of the random numbers (encoder noise).
    pub seed: u64,
    /// Log every this many controller ticks.
    pub log_every: u32,
}

impl Default for SimSpec {
    fn default() -> Self {
        Self { duration: 5.0, step: DEFAULT_STEP, seed: 1, log_every: 1 }
    }
}

/// The default integration step, s: chosen by the validation tests' accuracy (see
/// `crates/omni-sim/tests/validation.rs`), not by stability, which holds at any step.
pub const DEFAULT_STEP: f64 = 1e-3;

impl Scenario {
    /// Parses TOML and validates the scenario ([`Self::validate`]); errors name the line and
    /// column.
    ///
    /// # Errors
    ///
    /// [`SimError::Parse`] with the line and column of the first TOML or scenario error (a
    /// value out of range that the text does not give, a default the other values make
    /// inconsistent, keeps its own error without a line).
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_sim::Scenario;
    ///
    /// let s = Scenario::from_toml("name = 'stand still'\n[sim]\nduration = 0.5\n")?;
    /// assert_eq!(s.sim.duration, 0.5);
    /// assert!(Scenario::from_toml("[sim]\nduration = 'long'").is_err());
    /// # Ok::<(), omni_sim::SimError>(())
    /// ```
    pub fn from_toml(text: &str) -> Result<Self, SimError> {
        Self::parse(text, None)
    }

    /// Reads and parses a TOML file.
    ///
    /// # Errors
    ///
    /// [`SimError::Io`] when the file cannot be read, [`SimError::Parse`] (with the file, line
    /// and column) when it is not a valid scenario.
    pub fn load(path: &std::path::Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.into(), source })?;
        Self::parse(&text, Some(path))
    }

    /// Parses `text` and validates the scenario; a value out of range is reported with the
    /// line and column where the text gives it, as a syntax error is.
    fn parse(text: &str, path: Option<&std::path::Path>) -> Result<Self, SimError> {
        let parse_error = |message: String| SimError::Parse { path: path.map(Into::into), message };
        let s: Self = toml::from_str(text).map_err(|e| parse_error(e.to_string()))?;
        s.validate().map_err(|e| {
            let field = match &e {
                SimError::Invalid { field, .. } | SimError::Core { field, .. } => field.as_str(),
                _ => return e,
            };
            match locate(text, field) {
                Some((line, column)) => parse_error(format!("line {line}, column {column}: {e}")),
                None => e,
            }
        })?;
        Ok(s)
    }

    /// Checks every value as a run would before it starts, without running: the scenario's
    /// own numbers, and the layout, robot, controller and wiring built from them.
    ///
    /// # Errors
    ///
    /// [`SimError::Invalid`] naming the first field out of range, [`SimError::Core`] when
    /// omni-core rejects what the scenario builds.
    pub fn validate(&self) -> Result<(), SimError> {
        crate::with_wheel_count!(crate::model::wheel_count(&self.robot.layout), N => {
            let model = crate::model::build::<N>(self)?;
            omni_core::Controller::new(model.robot.clone(), model.config).map_err(SimError::core("controller"))?;
            crate::world::World::new(self, &model).map(|_| ())
        })
    }

    /// The built-in demo: the default robot drives a 1 m square while turning a quarter turn
    /// per side, crosses a low-friction patch, and loses motor 0 half way.
    pub fn demo() -> Self {
        let wp = |x: f64, y: f64, h: f64| WaypointSpec { x, y, heading_deg: h };
        Self {
            name: "demo: square while turning, low-friction patch, motor 0 fails at 6 s".into(),
            floor: FloorSpec {
                patches: vec![PatchSpec { x_min: 0.4, x_max: 0.7, y_min: -0.2, y_max: 0.2, mu: 0.15 }],
                ..FloorSpec::default()
            },
            command: CommandSpec {
                waypoints: vec![wp(1.0, 0.0, 90.0), wp(1.0, 1.0, 180.0), wp(0.0, 1.0, 270.0), wp(0.0, 0.0, 360.0)],
                ..CommandSpec::default()
            },
            faults: vec![FaultSpec {
                kind: FaultKind::MotorFailure,
                wheel: 0,
                start: 6.0,
                end: None,
                ticks: 0,
                announce_after: Some(0.05),
            }],
            sim: SimSpec { duration: 12.0, ..SimSpec::default() },
            ..Self::default()
        }
    }
}

/// The line and column (1-based) of the value of the dotted `field` (`"command.segment[2].vx"`,
/// `"robot.mass"`) in the TOML `text`, or of the deepest table of it that the text has; `None`
/// when the text does not mention its first part.
fn locate(text: &str, field: &str) -> Option<(usize, usize)> {
    use toml::de::{DeTable, DeValue};
    let document = DeTable::parse(text).ok()?;
    let mut table = document.get_ref();
    let mut span = None;
    for part in field.split('.') {
        let (key, index) = match part.split_once('[') {
            Some((k, rest)) => (k, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        let Some(found) = table.iter().find(|(k, _)| k.get_ref() == key).map(|(_, v)| v) else { break };
        let found = match (index, found.get_ref()) {
            (Some(i), DeValue::Array(items)) => items.get(i).unwrap_or(found),
            _ => found,
        };
        span = Some(found.span());
        match found.get_ref() {
            DeValue::Table(t) => table = t,
            _ => break,
        }
    }
    let start = span?.start;
    let before = text.get(..start)?;
    let line = before.matches('\n').count() + 1;
    let column = before.rfind('\n').map_or(start, |nl| start - nl - 1) + 1;
    Some((line, column))
}
