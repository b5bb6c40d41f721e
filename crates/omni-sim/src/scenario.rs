//! Scenario files (TOML): robot, motors, floor, controller, command, faults, timing.
//!
//! Every table rejects unknown keys, and a parse error names its line. Every field has
//! the built-in default robot's value (the paper's kind of small-size-league robot, see
//! `omni_core::presets`), so a scenario only states what it changes.

use serde::{Deserialize, Serialize};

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
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            layout: LayoutSpec::Symmetric4 { phi_deg: 30.0, radius: 0.08 },
            mass: 2.5,
            alpha: 0.5,
            inertia: None,
            com_height: 0.04,
            wheel_radius: 0.025,
            wheel_inertia: 1.5e-5,
        }
    }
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
}

impl Default for MotorSpec {
    fn default() -> Self {
        Self {
            resistance: 0.942,
            inductance: 0.363e-3,
            torque_constant: 0.036,
            speed_constant_rpm_per_v: 265.0,
            rotor_inertia: 135e-7,
            gear_ratio: 50.0 / 15.0,
            efficiency: 0.9,
            viscous_friction: 2e-6,
            coulomb_friction: 2e-3,
            supply_voltage: 24.0,
            current_limit: 8.0,
            encoder_ticks_per_motor_rev: 4096.0,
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
        Self { mu: 0.8, slip_speed: 0.01, roller_viscous: 0.05, roller_coulomb: 0.005, patches: Vec::new() }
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
    /// Whether the firmware learns of a failed motor (after the fault's `detect_after`).
    pub detect_motor_failure: bool,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            mode: omni_core::ControlMode::Decoupled,
            allocation: omni_core::AllocationMode::LeastEnergy,
            translation_tau: 0.04,
            rotation_tau: 0.025,
            max_acceleration: 4.0,
            max_angular_acceleration: 60.0,
            max_jerk: None,
            max_wheel_speed: 4.0,
            mu: 0.8,
            load_transfer: false,
            slip_threshold: 0.12,
            command_timeout: 0.1,
            command_rate_hz: 100.0,
            sensor_delay: 0.0,
            detect_motor_failure: true,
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
}

impl Default for CommandSpec {
    fn default() -> Self {
        Self { segments: Vec::new(), waypoints: Vec::new(), speed: 1.0, turn_rate: 3.0, tolerance: 0.05 }
    }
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
    /// The firmware learns of a motor failure this long after it happens, s.
    #[serde(default = "default_detect_after")]
    pub detect_after: f64,
}

fn default_detect_after() -> f64 {
    0.05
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
        Self { duration: 5.0, step: 5e-5, seed: 1, log_every: 1 }
    }
}

impl Scenario {
    /// Parses TOML; errors name the line and column.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    /// Reads and parses a TOML file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The built-in demo: the default robot drives a 1 m square while turning a quarter turn
    /// per side, crosses a low-friction patch, and loses motor 1 half way.
    pub fn demo() -> Self {
        let wp = |x: f64, y: f64, h: f64| WaypointSpec { x, y, heading_deg: h };
        Self {
            name: "demo: square while turning, low-friction patch, motor 1 fails at 6 s".into(),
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
                detect_after: 0.05,
            }],
            sim: SimSpec { duration: 12.0, ..SimSpec::default() },
            ..Self::default()
        }
    }
}
