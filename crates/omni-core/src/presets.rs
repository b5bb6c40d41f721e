//! A complete, documented robot to start from: the small-size-league robot of the paper's
//! kind, used by the examples, the firmware program and the simulator's default scenario.
//!
//! Four omni wheels symmetric at `phi = 30` degrees, `R = 0.08 m`, wheel radius 0.025 m,
//! 2.5 kg, `alpha = 0.5`, centre of mass 0.04 m high, `mu = 0.8`; Maxon EC 45 flat 50 W
//! drives at 24 V (0.942 ohm, 36 mN m/A, 265 rpm/V, from the public datasheet), gear 50:15,
//! 4096 encoder ticks per motor turn.

use nalgebra::SVector;

use crate::allocation::AllocationMode;
use crate::controller::{ControlMode, ControllerConfig, Plausibility};
use crate::dynamics::Robot;
use crate::error::Error;
use crate::layout::Layout;
use crate::limits::{MotionLimits, Priority};
use crate::motion::Acceleration;
use crate::motor::{DcMotor, back_emf_constant};
use crate::motor_monitor::MotorMonitorConfig;
use crate::observer::VelocityObserverConfig;
use crate::pid::PidConfig;
use crate::real::Real;
use crate::slip::SlipConfig;
use crate::traction::traction_limits;

/// Robot mass, kg.
pub const MASS: f64 = 2.5;
/// `I = alpha m R^2`.
pub const ALPHA: f64 = 0.5;
/// Wheel distance from the centre, m.
pub const ROBOT_RADIUS: f64 = 0.08;
/// Motor axis angle, degrees.
pub const PHI_DEG: f64 = 30.0;
/// Height of the centre of mass, m.
pub const COM_HEIGHT: f64 = 0.04;
/// Friction coefficient wheel-floor.
pub const MU: f64 = 0.8;
/// Wheel radius, m.
pub const WHEEL_RADIUS: f64 = 0.025;
/// Inertia of one wheel about its axle, kg m^2 (150 g cm^2).
pub const WHEEL_INERTIA: f64 = 1.5e-5;
/// The motor's rotor inertia, kg m^2 (135 g cm^2, datasheet).
pub const ROTOR_INERTIA: f64 = 135e-7;
/// Gear ratio: motor turns per wheel turn.
pub const GEAR_RATIO: f64 = 50.0 / 15.0;
/// Terminal resistance, ohm (datasheet).
pub const RESISTANCE: f64 = 0.942;
/// Terminal inductance, H (datasheet; the controller ignores it, the simulator does not).
pub const INDUCTANCE: f64 = 0.363e-3;
/// Torque constant, N m / A (datasheet).
pub const TORQUE_CONSTANT: f64 = 0.036;
/// Speed constant, rpm / V (datasheet).
pub const SPEED_CONSTANT_RPM_PER_V: f64 = 265.0;
/// Gearbox efficiency.
pub const EFFICIENCY: f64 = 0.9;
/// Supply voltage, V.
pub const SUPPLY_VOLTAGE: f64 = 24.0;
/// The driver's current limit, A.
pub const CURRENT_LIMIT: f64 = 8.0;
/// Encoder ticks per motor revolution.
pub const ENCODER_TICKS_PER_MOTOR_REV: f64 = 4096.0;
/// Each wheel's inertia seen at its rim, kg ([`crate::motor::rim_mass`] of the above).
pub const WHEEL_MASS: f64 = (WHEEL_INERTIA + GEAR_RATIO * GEAR_RATIO * ROTOR_INERTIA) / (WHEEL_RADIUS * WHEEL_RADIUS);
/// Time constant of the translation loop, s.
pub const TRANSLATION_TAU: f64 = 0.04;
/// Time constant of the rotation loop, s.
pub const ROTATION_TAU: f64 = 0.025;
/// Translational acceleration limit, m/s^2.
pub const MAX_ACCELERATION: f64 = 4.0;
/// Angular acceleration limit, rad/s^2.
pub const MAX_ANGULAR_ACCELERATION: f64 = 60.0;
/// Rim speed limit, m/s.
pub const MAX_WHEEL_SPEED: f64 = 4.0;
/// A command older than this brings the robot to a stop, s.
pub const COMMAND_TIMEOUT: f64 = 0.1;

/// The Maxon EC 45 flat 50 W at 24 V with a 50:15 gear and a 25 mm wheel.
pub fn ec45_flat<T: Real>() -> DcMotor<T> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    DcMotor {
        resistance: c(RESISTANCE),
        torque_constant: c(TORQUE_CONSTANT),
        back_emf_constant: c(back_emf_constant(SPEED_CONSTANT_RPM_PER_V)),
        gear_ratio: c(GEAR_RATIO),
        efficiency: c(EFFICIENCY),
        supply_voltage: c(SUPPLY_VOLTAGE),
        current_limit: c(CURRENT_LIMIT),
        wheel_radius: c(WHEEL_RADIUS),
        ticks_per_wheel_revolution: c(ENCODER_TICKS_PER_MOTOR_REV * GEAR_RATIO),
        inverted: false,
    }
}

/// The robot model, the wheels' inertia included ([`Robot::with_wheel_mass`]).
///
/// # Errors
///
/// None for the constants of this module; the [`Error`] of [`Layout::symmetric4`],
/// [`Robot::with_alpha`] or [`Robot::with_wheel_mass`] if they were changed to invalid values.
pub fn small_size_robot<T: Real>() -> Result<Robot<T, 4>, Error> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let layout = Layout::symmetric4(c(PHI_DEG.to_radians()), c(ROBOT_RADIUS))?;
    Robot::with_alpha(layout, c(MASS), c(ALPHA))?.with_wheel_mass(c(WHEEL_MASS))
}

/// A tuned controller for [`small_size_robot`]: decoupled loops with 40 ms (translation)
/// and 25 ms (rotation) time constants, 4 m/s^2 and 60 rad/s^2, 4 m/s at the rim,
/// traction limits `mu m g / 4` per wheel, least-energy allocation, 100 ms command timeout.
///
/// # Errors
///
/// None for [`small_size_robot`]; the [`Error`] of [`traction_limits`] (wheels on one line),
/// [`MotionLimits::new`] or [`PidConfig::new`] otherwise.
///
/// # Examples
///
/// ```
/// use omni_core::presets::{small_size_controller, small_size_robot};
/// use omni_core::{ControlMode, Controller};
///
/// let robot = small_size_robot::<f32>()?;
/// let mut config = small_size_controller(&robot)?;
/// config.mode = ControlMode::PerWheel; // start from the preset, change what differs
/// let controller = Controller::new(robot, config)?;
/// assert_eq!(controller.config().mode, ControlMode::PerWheel);
/// # Ok::<(), omni_core::Error>(())
/// ```
pub fn small_size_controller<T: Real>(robot: &Robot<T, 4>) -> Result<ControllerConfig<T, 4>, Error> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let traction: SVector<T, 4> =
        traction_limits(robot.layout(), c(MASS), c(COM_HEIGHT), c(MU), &Acceleration::zero())?;
    let limits = MotionLimits::new(
        c(MAX_ACCELERATION),
        c(MAX_ANGULAR_ACCELERATION),
        None,
        c(MAX_WHEEL_SPEED),
        Priority::Uniform,
    )?;
    Ok(ControllerConfig {
        mode: ControlMode::Decoupled,
        translation: PidConfig::pi_with_time_constant(c(TRANSLATION_TAU), c(2.0 * MAX_ACCELERATION))?,
        rotation: PidConfig::pi_with_time_constant(c(ROTATION_TAU), c(2.0 * MAX_ANGULAR_ACCELERATION))?,
        wheel: PidConfig::new(c(30.0), c(300.0), T::zero(), T::zero(), c(20.0))?,
        translation_every: 1,
        rotation_every: 1,
        limits,
        traction_limits: traction,
        load_transfer: None,
        allocation: AllocationMode::LeastEnergy,
        motors: [ec45_flat(); 4],
        slip: SlipConfig::default(),
        command_timeout: c(COMMAND_TIMEOUT),
        gyro_weight: T::zero(),
        plausibility: Plausibility::for_limits(&limits),
        motor_monitor: Some(MotorMonitorConfig::default()),
        velocity_observer: Some(VelocityObserverConfig::default()),
    })
}
