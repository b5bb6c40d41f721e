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
use crate::motor::DcMotor;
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
/// Each wheel's inertia seen at its rim, kg: `(J_wheel + G^2 J_rotor) / r^2` with a
/// 150 g cm^2 wheel and the 135 g cm^2 rotor: `(1.5e-5 + (50/15)^2 1.35e-5) / 0.025^2`.
pub const WHEEL_MASS: f64 = (1.5e-5 + (50.0 / 15.0) * (50.0 / 15.0) * 135e-7) / (0.025 * 0.025);

/// The Maxon EC 45 flat 50 W at 24 V with a 50:15 gear and a 25 mm wheel.
pub fn ec45_flat<T: Real>() -> DcMotor<T> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let gear = 50.0 / 15.0;
    DcMotor {
        resistance: c(0.942),
        torque_constant: c(0.036),
        // 265 rpm/V is 27.75 rad/s per V: k_e = 1 / 27.75 V s/rad.
        back_emf_constant: c(60.0 / (265.0 * core::f64::consts::TAU)),
        gear_ratio: c(gear),
        efficiency: c(0.9),
        supply_voltage: c(24.0),
        current_limit: c(8.0),
        wheel_radius: c(0.025),
        ticks_per_wheel_revolution: c(4096.0 * gear),
        inverted: false,
    }
}

/// The robot model, the wheels' inertia included ([`Robot::with_wheel_mass`]).
pub fn small_size_robot<T: Real>() -> Result<Robot<T, 4>, Error> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let layout = Layout::symmetric4(c(PHI_DEG.to_radians()), c(ROBOT_RADIUS))?;
    Robot::with_alpha(layout, c(MASS), c(ALPHA))?.with_wheel_mass(c(WHEEL_MASS))
}

/// A tuned controller for [`small_size_robot`]: decoupled loops with 40 ms (translation)
/// and 25 ms (rotation) time constants, 4 m/s^2 and 60 rad/s^2, 4 m/s at the rim,
/// traction limits `mu m g / 4` per wheel, least-energy allocation, 100 ms command timeout.
pub fn small_size_controller<T: Real>(robot: &Robot<T, 4>) -> Result<ControllerConfig<T, 4>, Error> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    let traction: SVector<T, 4> =
        traction_limits(robot.layout(), c(MASS), c(COM_HEIGHT), c(MU), &Acceleration::zero())?;
    let limits = MotionLimits::new(c(4.0), c(60.0), None, c(4.0), Priority::Uniform)?;
    Ok(ControllerConfig {
        mode: ControlMode::Decoupled,
        translation: PidConfig::pi_with_time_constant(c(0.04), c(8.0))?,
        rotation: PidConfig::pi_with_time_constant(c(0.025), c(120.0))?,
        wheel: PidConfig::new(c(30.0), c(300.0), T::zero(), T::zero(), c(20.0))?,
        translation_every: 1,
        rotation_every: 1,
        limits,
        traction_limits: traction,
        load_transfer: None,
        allocation: AllocationMode::LeastEnergy,
        motors: [ec45_flat(); 4],
        slip: SlipConfig::default(),
        command_timeout: c(0.1),
        gyro_weight: T::zero(),
        plausibility: Plausibility::for_limits(&limits),
    })
}
