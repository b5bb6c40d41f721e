//! The whole firmware control step: command handling, limits, velocity loops, force
//! allocation, traction limits, back-EMF feedforward, slip monitor and odometry.
//!
//! ```text
//! command --(field -> body, centre of rotation, timeout)--> target twist
//!   --desaturate (wheel-speed limit)--> --TwistLimiter (accel/jerk)--> reference + feedforward
//! encoders --> SlipMonitor --> estimated twist (D+ m, or without the slipping wheel)
//! Decoupled: translation PID (vx, vy) and rotation PID (omega), each on its own period
//!            --> acceleration --> Allocator (C_h+, least energy or least peak, traction)
//! PerWheel:  one speed PID per wheel on D v_ref (the classical scheme, for comparison)
//! forces --> DcMotor::voltage_for (back-EMF at the measured speed) --> polarity --> driver
//! ```
//!
//! Invalid input never reaches the motors: a sample with NaN, infinity or `dt <= 0` is
//! rejected, the output is the safe command (zero voltage: the H-bridge brakes) and a
//! fault flag is raised.

use core::ops::{BitOr, BitOrAssign};

use nalgebra::{SVector, Vector1, Vector2};

use crate::allocation::{AllocationMode, Allocator, peak_ratio};
use crate::dynamics::Robot;
use crate::error::{Error, in_range, positive};
use crate::limits::{MotionLimits, TwistLimiter, desaturate};
use crate::motion::{Acceleration, Twist};
use crate::motor::{DcMotor, VoltageModel};
use crate::motor_monitor::{MotorMonitor, MotorMonitorConfig, MotorStatus};
use crate::observer::{VelocityObserver, VelocityObserverConfig};
use crate::odometry::{Heading, Odometry, Pose, about_point, field_to_body};
use crate::pid::{Pid, PidConfig, pid_fields};
use crate::real::{self, Real};
use crate::slip::{SlipConfig, SlipMonitor, SlipStatus};
use crate::traction::LoadTransferModel;

/// Which velocity controller runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ControlMode {
    /// The paper's Section 5: a translation PID and a rotation PID on the estimated twist,
    /// their accelerations turned into wheel forces through `C+`.
    #[default]
    Decoupled,
    /// One speed PID per wheel on the setpoints `D v` (outputs in N), for comparison.
    PerWheel,
}

/// The frame a commanded twist is given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Frame {
    /// The robot's body frame.
    #[default]
    Body,
    /// The world (field) frame of the odometry: "up the field" stays up however the robot turns.
    Field,
}

/// A motion command, as it arrives by radio.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: nalgebra::Scalar + serde::Serialize",
        deserialize = "T: nalgebra::Scalar + serde::Deserialize<'de>"
    ))
)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Command<T> {
    /// The wanted twist: `(vx, vy)` of the centre of rotation and `omega`.
    pub twist: Twist<T>,
    /// The frame of `(vx, vy)`.
    pub frame: Frame,
    /// The point (body frame, m) the robot turns about; the origin for the robot's centre.
    pub center_of_rotation: Vector2<T>,
}

impl<T: Real> Command<T> {
    /// A body-frame twist about the robot's centre.
    pub fn body(twist: Twist<T>) -> Self {
        Self { twist, frame: Frame::Body, center_of_rotation: Vector2::zeros() }
    }

    /// A field-relative twist about the robot's centre.
    pub fn field(twist: Twist<T>) -> Self {
        Self { twist, frame: Frame::Field, center_of_rotation: Vector2::zeros() }
    }
}

/// What the firmware measured this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Measurements<T: Real, const N: usize> {
    /// Rim speeds, m/s, our sign convention (see [`DcMotor::wheel_speed_from_ticks`]).
    pub wheel_speeds: SVector<T, N>,
    /// A gyro's rate about the vertical axis (rad/s, counter-clockwise), if the robot has one.
    pub gyro_rate: Option<T>,
}

/// Fault flags of one step (a small bit set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(transparent))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Faults(u8);

impl Faults {
    /// No fault.
    pub const NONE: Faults = Faults(0);
    /// The sample (measurements or `dt`) was not finite or `dt <= 0`: it was rejected.
    pub const INVALID_SAMPLE: Faults = Faults(1);
    /// A command with NaN or infinity arrived and was ignored.
    pub const INVALID_COMMAND: Faults = Faults(2);
    /// No command within the timeout: the robot is brought to a controlled stop.
    pub const COMMAND_TIMEOUT: Faults = Faults(4);
    /// The healthy motors cannot produce every motion: the best possible is applied.
    pub const DEGRADED: Faults = Faults(8);
    /// The computation produced a non-finite value; the safe command was sent.
    pub const NON_FINITE_OUTPUT: Faults = Faults(16);
    /// Some motor voltage hit the supply limit.
    pub const VOLTAGE_SATURATED: Faults = Faults(32);
    /// The forces were scaled down to the traction (or current) limits.
    pub const TRACTION_LIMITED: Faults = Faults(64);
    /// The motor monitor found a failed motor this tick and dropped it from the allocation.
    pub const MOTOR_FAILED: Faults = Faults(128);

    /// True when every flag of `other` is set.
    pub const fn contains(self, other: Faults) -> bool {
        self.0 & other.0 == other.0
    }

    /// True when no flag is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The raw bits.
    pub const fn bits(self) -> u8 {
        self.0
    }
}

impl BitOr for Faults {
    type Output = Faults;
    fn bitor(self, rhs: Faults) -> Faults {
        Faults(self.0 | rhs.0)
    }
}

impl BitOrAssign for Faults {
    fn bitor_assign(&mut self, rhs: Faults) {
        self.0 |= rhs.0;
    }
}

/// Everything the controller reports besides the motor commands.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: nalgebra::Scalar + serde::Serialize",
        deserialize = "T: nalgebra::Scalar + serde::Deserialize<'de>"
    ))
)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Status<T> {
    /// Fault flags of this step.
    pub faults: Faults,
    /// The slip monitor's view of this sample.
    pub slip: SlipStatus<T>,
    /// False when the healthy motors no longer span every motion.
    pub omnidirectional: bool,
    /// The estimated body twist the loops track: the velocity observer's when it is on,
    /// else the least-squares twist of the wheel speeds.
    pub estimate: Twist<T>,
    /// The limited reference twist the loops track.
    pub reference: Twist<T>,
    /// The odometry pose.
    pub pose: Pose<T>,
    /// The fraction (0..1] of the wanted acceleration the traction limits allowed.
    pub acceleration_scale: T,
    /// The fraction (0..1] of the commanded twist the wheel-speed limit allowed.
    pub wheel_speed_scale: T,
    /// The motor monitor's view of this sample (`None` when it is off or has no history).
    pub motor: Option<MotorStatus<T>>,
}

/// Motor commands and status of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Output<T: Real, const N: usize> {
    /// Wheel traction forces, N (our sign convention).
    pub forces: SVector<T, N>,
    /// Driver voltages, V, with each motor's polarity applied.
    pub voltages: SVector<T, N>,
    /// `voltages / supply`, in `[-1, 1]` (PWM duty cycle).
    pub duty: SVector<T, N>,
    /// True for the safe command: all voltages zero, the driver should brake.
    pub brake: bool,
    /// What happened.
    pub status: Status<T>,
}

/// What a believable sample looks like. A sample outside these bounds is not a measurement
/// but a glitch (a corrupted encoder read, a timer that jumped): it is rejected like a NaN,
/// with [`Faults::INVALID_SAMPLE`] and the safe output, and no state is updated from it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::PlausibilityUnchecked<T>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct Plausibility<T> {
    /// Largest believable rim speed, m/s.
    pub max_wheel_speed: T,
    /// Largest believable time between two samples, s.
    pub max_dt: T,
    /// Largest believable gyro rate, rad/s.
    pub max_gyro_rate: T,
}

/// The default plausible rim speed, as a multiple of the wheel-speed limit: a wheel spun
/// free by slip may exceed the limit, four times the limit it cannot.
pub const PLAUSIBLE_SPEED_FACTOR: f64 = 4.0;

impl<T: Real> Plausibility<T> {
    /// The default bounds for `limits`: rim speeds up to [`PLAUSIBLE_SPEED_FACTOR`] times the
    /// wheel-speed limit, samples at most 0.1 s apart, gyro rates up to 40 rad/s (a 2000
    /// degree/s MEMS gyro's range).
    pub fn for_limits(limits: &MotionLimits<T>) -> Self {
        Self {
            max_wheel_speed: limits.max_wheel_speed * nalgebra::convert(PLAUSIBLE_SPEED_FACTOR),
            max_dt: nalgebra::convert(0.1),
            max_gyro_rate: nalgebra::convert(40.0),
        }
    }

    /// Checks that every bound is finite and strictly positive.
    ///
    /// # Errors
    ///
    /// [`Error::NonPositive`] or [`Error::NonFinite`] naming the first bound that is not a
    /// strictly positive number.
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.max_wheel_speed, "plausibility.max_wheel_speed")?;
        positive(self.max_dt, "plausibility.max_dt")?;
        positive(self.max_gyro_rate, "plausibility.max_gyro_rate")?;
        Ok(())
    }
}

/// The controller's settings. [`Controller::new`] checks every field
/// ([`ControllerConfig::validate`]); nothing out of range is ever silently used.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        try_from = "crate::serde_impls::UncheckedConfig<T, N>",
        bound(deserialize = "T: Real + serde::Deserialize<'de>")
    )
)]
pub struct ControllerConfig<T: Real, const N: usize> {
    /// Which velocity controller runs.
    pub mode: ControlMode,
    /// Translation loop (outputs m/s^2).
    pub translation: PidConfig<T>,
    /// Rotation loop (outputs rad/s^2).
    pub rotation: PidConfig<T>,
    /// Per-wheel speed loop of [`ControlMode::PerWheel`] (outputs N).
    pub wheel: PidConfig<T>,
    /// The translation loop runs every this many ticks (the paper's `dt`), at least 1.
    pub translation_every: u16,
    /// The rotation loop runs every this many ticks (the paper's `dt'`), at least 1.
    pub rotation_every: u16,
    /// Limits on the reference motion.
    pub limits: MotionLimits<T>,
    /// Per-wheel traction limits of the rim force, N (`mu N_i cos(gamma_i)`; see
    /// [`crate::traction::traction_limits`]).
    pub traction_limits: SVector<T, N>,
    /// When given, the traction limits follow the load transfer of the last allocated
    /// acceleration instead (`mu N_i(a) cos(gamma_i)`; a lifted wheel keeps a tenth of the
    /// mean limit).
    pub load_transfer: Option<LoadTransfer<T>>,
    /// How forces are allocated.
    pub allocation: AllocationMode,
    /// The drives, in wheel order.
    #[cfg_attr(feature = "serde", serde(serialize_with = "crate::serde_impls::serialize_array"))]
    pub motors: [DcMotor<T>; N],
    /// Slip monitor settings.
    pub slip: SlipConfig<T>,
    /// A command older than this (s) brings the robot to a controlled stop.
    pub command_timeout: T,
    /// Share of the odometry's rotation taken from the gyro rate, `[0, 1]`.
    pub gyro_weight: T,
    /// What a believable sample looks like.
    pub plausibility: Plausibility<T>,
    /// The motor monitor, which drops a motor it finds failed from the allocation (`None`:
    /// off; motors are then only dropped by [`Controller::set_healthy`]).
    pub motor_monitor: Option<MotorMonitorConfig<T>>,
    /// The twist observer the velocity loops track (`None`: they track the least-squares
    /// twist of the wheel speeds as measured). Encoder counts make a speed measured over one
    /// tick jump by a count per tick; the observer predicts the twist from the commanded
    /// forces through the robot model and corrects toward the measurement slowly, so the
    /// loops (and the forces they command) no longer follow the quantisation. The slip and
    /// motor monitors, the back-EMF and the odometry keep the raw measurements (see
    /// [`crate::observer`] for why).
    pub velocity_observer: Option<VelocityObserverConfig<T>>,
}

impl<T: Real, const N: usize> ControllerConfig<T, N> {
    /// Checks every setting; the error names the first field out of range (and its wheel).
    ///
    /// # Errors
    ///
    /// [`Error::OutOfRange`], [`Error::NonPositive`] or [`Error::NonFinite`] for the first
    /// field out of range, named as in the configuration (`"translation.kp"`,
    /// `"motor.resistance"` with the motor's wheel).
    pub fn validate(&self) -> Result<(), Error> {
        self.translation.check(&pid_fields!("translation."))?;
        self.rotation.check(&pid_fields!("rotation."))?;
        self.wheel.check(&pid_fields!("wheel."))?;
        for (n, what) in [(self.translation_every, "translation_every"), (self.rotation_every, "rotation_every")] {
            if n == 0 {
                return Err(Error::OutOfRange { what, wheel: None, min: 1.0, max: f64::from(u16::MAX) });
            }
        }
        self.limits.validate()?;
        for (k, l) in self.traction_limits.iter().enumerate() {
            positive(*l, "traction_limits").map_err(|e| e.at_wheel(k))?;
        }
        if let Some(lt) = self.load_transfer {
            positive(lt.mu, "load_transfer.mu")?;
            in_range(lt.com_height, "load_transfer.com_height", 0.0, f64::INFINITY)?;
        }
        for (k, m) in self.motors.iter().enumerate() {
            m.validate().map_err(|e| e.at_wheel(k))?;
        }
        self.slip.validate()?;
        positive(self.command_timeout, "command_timeout")?;
        in_range(self.gyro_weight, "gyro_weight", 0.0, 1.0)?;
        self.plausibility.validate()?;
        // A sample faster than the wheel-speed limit must stay believable: a plausibility
        // bound below the limit would brake the robot at speeds it was told to drive.
        let limit = self.limits.max_wheel_speed;
        if self.plausibility.max_wheel_speed < limit {
            return Err(Error::OutOfRange {
                what: "plausibility.max_wheel_speed",
                wheel: None,
                min: nalgebra::try_convert(limit).unwrap_or(f64::NAN),
                max: f64::INFINITY,
            });
        }
        if let Some(m) = &self.motor_monitor {
            m.validate()?;
        }
        if let Some(o) = &self.velocity_observer {
            o.validate()?;
        }
        Ok(())
    }
}

/// The data for traction limits that follow the load transfer (Section 8: acceleration
/// lifts wheels or lightens them).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LoadTransfer<T> {
    /// Friction coefficient wheel-floor.
    pub mu: T,
    /// Height of the centre of mass above the floor, m.
    pub com_height: T,
}

/// What a step applied, for the motor monitor's next tick.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Applied<T: Real, const N: usize> {
    /// The rate of the body-frame twist the motors' expected forces give.
    dv_dt: nalgebra::Vector3<T>,
    /// Each motor's expected force, N, and the part its back-EMF takes from it, N.
    forces: SVector<T, N>,
    emf: SVector<T, N>,
    /// No reason to distrust the model (no timeout).
    quiet: bool,
}

/// A command whose speeds exceed the wheel-speed limit by this factor is a corrupted packet,
/// not a request for full speed: it is rejected (a merely too fast command is desaturated).
pub const IMPLAUSIBLE_COMMAND_FACTOR: f64 = 1000.0;

/// The control loop state. `step` allocates nothing and never panics.
#[derive(Clone, Debug)]
pub struct Controller<T: Real, const N: usize> {
    robot: Robot<T, N>,
    config: ControllerConfig<T, N>,
    allocator: Allocator<T, N>,
    slip: SlipMonitor<T, N>,
    limiter: TwistLimiter<T>,
    translation: Pid<T, 2>,
    rotation: Pid<T, 1>,
    wheels: [Pid<T, 1>; N],
    odometry: Odometry<T>,
    target: Option<Command<T>>,
    command_age: T,
    tick: u32,
    translation_out: Vector2<T>,
    rotation_out: T,
    estimate: Twist<T>,
    /// The inertial acceleration the last step allocated (for the load-transfer estimate).
    last_acceleration: Acceleration<T>,
    /// Per-wheel force the current limit allows (N), fixed by the motors.
    motor_limits: SVector<T, N>,
    /// The least traction limit a wheel keeps (a tenth of the mean configured one).
    limit_floor: T,
    /// The wheel limits from the configured traction limits (no load transfer): gripping,
    /// and derated while slipping.
    fixed_limits: (SVector<T, N>, SVector<T, N>),
    /// Each drive's voltage equation.
    voltage: [VoltageModel<T>; N],
    /// The load transfer, prepared.
    load_model: Option<LoadTransferModel<T, N>>,
    /// Largest plausible commanded speed (m/s), turn rate (rad/s) and centre offset (m).
    command_bounds: (T, T, T),
    /// The motor monitor, and what the last step applied: the acceleration its voltages
    /// should give (the terms of dv/dt), each motor's force, and whether the model held.
    monitor: Option<MotorMonitor<T, N>>,
    applied: Option<Applied<T, N>>,
    /// The twist observer, and the rate of the body twist the last step's expected forces
    /// should give (its prediction; zero after a non-finite output resets the state).
    observer: Option<VelocityObserver<T>>,
    predicted: nalgebra::Vector3<T>,
}

impl<T: Real, const N: usize> Controller<T, N> {
    /// A controller at rest for `robot`, after validating `config` (every field: see
    /// [`ControllerConfig::validate`]).
    ///
    /// # Errors
    ///
    /// The first error [`ControllerConfig::validate`] finds ([`Error::OutOfRange`],
    /// [`Error::NonPositive`] or [`Error::NonFinite`], naming the field and, for per-wheel
    /// settings, the wheel); [`Error::RankDeficient`] when the configuration asks for
    /// load-transfer traction limits on a robot whose wheels stand on one line.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::Controller;
    /// use omni_core::presets::{small_size_controller, small_size_robot};
    ///
    /// let robot = small_size_robot::<f32>()?;
    /// let config = small_size_controller(&robot)?;
    /// let controller = Controller::new(robot.clone(), config)?;
    /// assert!(controller.healthy().iter().all(|h| *h));
    ///
    /// // An out-of-range setting is refused, and the error names it.
    /// let mut bad = config;
    /// bad.limits.max_wheel_speed = -4.0;
    /// let err = Controller::new(robot, bad).unwrap_err();
    /// assert_eq!(err.to_string(), "limits.max_wheel_speed must be strictly positive");
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    pub fn new(robot: Robot<T, N>, config: ControllerConfig<T, N>) -> Result<Self, Error> {
        config.validate()?;
        let layout = robot.layout();
        let load_model = match config.load_transfer {
            Some(lt) => Some(LoadTransferModel::new(layout, robot.mass(), lt.com_height, lt.mu)?),
            None => None,
        };
        let factor: T = nalgebra::convert(IMPLAUSIBLE_COMMAND_FACTOR);
        let speed = config.limits.max_wheel_speed * factor;
        let motor_limits = SVector::from_fn(|k, _| config.motors.get(k).map_or(T::zero(), |m| m.force_limit()));
        let limit_floor = config.traction_limits.mean() * nalgebra::convert::<f64, T>(0.1);
        Ok(Self {
            allocator: Allocator::new(&robot),
            slip: SlipMonitor::new(layout, config.slip),
            limiter: TwistLimiter::new(config.limits),
            translation: Pid::new(config.translation),
            rotation: Pid::new(config.rotation),
            wheels: core::array::from_fn(|_| Pid::new(config.wheel)),
            odometry: Odometry::at_origin(config.gyro_weight),
            target: None,
            command_age: T::zero(),
            tick: 0,
            translation_out: Vector2::zeros(),
            rotation_out: T::zero(),
            estimate: Twist::zero(),
            last_acceleration: Acceleration::zero(),
            motor_limits,
            limit_floor,
            fixed_limits: (
                wheel_limits(&config.traction_limits, limit_floor, T::one(), &motor_limits),
                wheel_limits(&config.traction_limits, limit_floor, config.slip.traction_derate, &motor_limits),
            ),
            voltage: config.motors.map(|m| m.voltage_model()),
            load_model,
            command_bounds: (speed, speed / layout.radius(), layout.radius() * factor),
            monitor: config.motor_monitor.map(|m| MotorMonitor::new(robot.force_coupling(), layout.radius(), m)),
            applied: None,
            observer: config.velocity_observer.map(VelocityObserver::new),
            predicted: nalgebra::Vector3::zeros(),
            robot,
            config,
        })
    }
    /// The robot model.
    pub fn robot(&self) -> &Robot<T, N> {
        &self.robot
    }

    /// The settings.
    pub fn config(&self) -> &ControllerConfig<T, N> {
        &self.config
    }

    /// Declares which motors give torque (Section 11). Rebuilds the allocation from the
    /// healthy columns by the closed-form 3x3 inverse; returns whether the robot is still
    /// omnidirectional. Encoders of failed motors keep counting for the estimate.
    #[must_use = "false means the robot can no longer drive in every direction"]
    pub fn set_healthy(&mut self, healthy: [bool; N]) -> bool {
        self.allocator.set_healthy(healthy);
        if let Some(m) = &mut self.monitor {
            m.reset();
        }
        self.applied = None;
        self.allocator.is_omnidirectional()
    }

    /// The healthy-motor mask in use.
    pub fn healthy(&self) -> &[bool; N] {
        self.allocator.healthy()
    }

    /// Moves the odometry to `pose`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] naming `pose.x`, `pose.y` or `pose.heading` when it is NaN or
    /// infinite; the odometry is then unchanged.
    pub fn reset_pose(&mut self, pose: Pose<T>) -> Result<(), Error> {
        self.odometry.reset(pose)
    }

    /// The odometry pose.
    pub fn pose(&self) -> Pose<T> {
        self.odometry.pose()
    }

    /// The slip monitor's filtered residual `P m` of the last sample, m/s per wheel (what a
    /// [`crate::PoseEstimator`] weighs the wheels by).
    pub fn slip_residual(&self) -> &SVector<T, N> {
        self.slip.residual()
    }

    /// Takes the pose from an estimator (e.g. [`crate::PoseEstimator`]) in place of the
    /// controller's own odometry, for field-relative commands: `heading` is the estimate's
    /// heading with its unit vector, so no trigonometry runs.
    ///
    /// # Errors
    /// [`Error::NonFinite`] naming `pose.x`, `pose.y` or `pose.heading` for a number that is
    /// not finite; the odometry is then unchanged.
    pub fn set_pose_estimate(&mut self, x: T, y: T, heading: &Heading<T>) -> Result<(), Error> {
        self.odometry.set(x, y, heading)
    }

    /// True for a command with finite, plausible numbers (see [`IMPLAUSIBLE_COMMAND_FACTOR`]).
    fn command_ok(&self, cmd: &Command<T>) -> bool {
        let (speed, turn, offset) = self.command_bounds;
        let t = &cmd.twist;
        let c = &cmd.center_of_rotation;
        // `x.abs() <= bound` is false for NaN, so this also rejects every non-finite number.
        t.vx.abs() <= speed
            && t.vy.abs() <= speed
            && t.omega.abs() <= turn
            && c.x.abs() <= offset
            && c.y.abs() <= offset
    }

    /// True for a sample with a plausible `dt` and plausible, finite measurements.
    fn sample_ok(&self, m: &Measurements<T, N>, dt: T) -> bool {
        let p = &self.config.plausibility;
        dt > T::zero()
            && dt <= p.max_dt
            // Every wheel, without a branch per wheel (NaN compares false).
            && m.wheel_speeds.iter().fold(true, |ok, s| ok & (s.abs() <= p.max_wheel_speed))
            && m.gyro_rate.is_none_or(|g| g.abs() <= p.max_gyro_rate)
    }

    /// One control step after `dt` s: takes a new `command` when one arrived this tick.
    ///
    /// A command with a non-finite or implausible number is ignored
    /// ([`Faults::INVALID_COMMAND`]); a sample with a non-finite or implausible measurement
    /// or `dt` is rejected ([`Faults::INVALID_SAMPLE`]): the output is the safe command and
    /// no state (odometry, filters, integrators, slip monitor) changes.
    ///
    /// # Examples
    ///
    /// ```
    /// use omni_core::nalgebra::Vector4;
    /// use omni_core::presets::{small_size_controller, small_size_robot};
    /// use omni_core::{Command, Controller, Faults, Measurements, Twist};
    ///
    /// let robot = small_size_robot::<f32>()?;
    /// let mut controller = Controller::new(robot.clone(), small_size_controller(&robot)?)?;
    /// let forward = Command::body(Twist::new(1.0, 0.0, 0.0)); // 1 m/s, by radio
    ///
    /// // Every tick (here 1 kHz): the encoders' rim speeds, and the command if one arrived.
    /// let at_rest = Measurements { wheel_speeds: Vector4::zeros(), gyro_rate: None };
    /// let out = controller.step(Some(forward), &at_rest, 0.001);
    /// assert!(!out.brake && !out.status.faults.contains(Faults::COMMAND_TIMEOUT));
    /// assert!(out.status.reference.vx > 0.0); // the reference ramps up within the limits
    /// assert!(out.duty.iter().all(|d| d.abs() <= 1.0)); // PWM duty per motor, polarity applied
    ///
    /// // A corrupted sample never reaches the motors: zero volts, the driver brakes.
    /// let glitch = Measurements { wheel_speeds: Vector4::from_element(f32::NAN), gyro_rate: None };
    /// let out = controller.step(None, &glitch, 0.001);
    /// assert!(out.brake && out.status.faults.contains(Faults::INVALID_SAMPLE));
    /// assert!(out.voltages.iter().all(|v| *v == 0.0));
    /// # Ok::<(), omni_core::Error>(())
    /// ```
    #[must_use = "the output holds the motor voltages and PWM duty cycles for this tick"]
    pub fn step(&mut self, command: Option<Command<T>>, measurements: &Measurements<T, N>, dt: T) -> Output<T, N> {
        let mut faults = Faults::NONE;
        if let Some(cmd) = command {
            if self.command_ok(&cmd) {
                self.target = Some(cmd);
                self.command_age = T::zero();
            } else {
                faults |= Faults::INVALID_COMMAND;
            }
        }
        if !self.sample_ok(measurements, dt) {
            return self.safe_output(faults | Faults::INVALID_SAMPLE);
        }
        self.command_age += dt;
        self.tick = self.tick.wrapping_add(1);

        // Estimate: `measured` is the least-squares twist of the wheel speeds as they are
        // (without a slipping wheel), for the motor monitor and the odometry; `estimate` is
        // the observer's (or the same without one), for the loops.
        let (slip, measured) = self.slip.update(self.robot.layout(), &measurements.wheel_speeds, dt);
        let estimate = match &mut self.observer {
            Some(o) => Twist::from_vector(&o.update(&measured.to_vector(), &self.predicted, dt, slip.slipping)),
            None => measured,
        };
        self.estimate = estimate;

        // The motor monitor: did the last step's voltages give the acceleration they should?
        let mut motor = None;
        if let (Some(monitor), Some(ap)) = (&mut self.monitor, self.applied) {
            let quiet = ap.quiet && !slip.slipping;
            let status = monitor.update(
                &measured.to_vector(),
                &ap.dv_dt,
                &ap.forces,
                &ap.emf,
                quiet,
                self.allocator.healthy(),
                dt,
            );
            if let Some(k) = status.failed {
                let mut mask = *self.allocator.healthy();
                if let Some(m) = mask.get_mut(k) {
                    *m = false;
                }
                self.allocator.set_healthy(mask);
                monitor.reset();
                faults |= Faults::MOTOR_FAILED;
            }
            motor = Some(status);
        }
        let layout = self.robot.layout();

        // Target twist in the body frame; a stale command means a controlled stop.
        let mut target = Twist::zero();
        match self.target {
            Some(cmd) if self.command_age <= self.config.command_timeout => {
                let t = match cmd.frame {
                    Frame::Body => cmd.twist,
                    Frame::Field => field_to_body(&cmd.twist, self.odometry.heading()),
                };
                target = about_point(&t, &cmd.center_of_rotation);
            }
            _ => faults |= Faults::COMMAND_TIMEOUT,
        }
        let limits = self.config.limits;
        let (target, wheel_speed_scale) = desaturate(layout, &target, limits.max_wheel_speed, limits.priority);
        let (reference, feedforward) = self.limiter.update(&target, dt);

        // Traction limits: the configured ones (or those of the load transfer), derated while
        // slipping, and the current limits. A lifted wheel keeps a tenth of the mean
        // configured limit, so that the allocation steers around it instead of dividing by zero.
        let derate = if slip.slipping { self.config.slip.traction_derate } else { T::one() };
        let traction = match &self.load_model {
            Some(model) => wheel_limits(
                &model.limits(layout, &self.last_acceleration),
                self.limit_floor,
                derate,
                &self.motor_limits,
            ),
            // The configured limits do not change: both cases were worked out in `new`.
            None if slip.slipping => self.fixed_limits.1,
            None => self.fixed_limits.0,
        };

        // The loops give dv/dt in the body frame; the turning term omega x v is fed forward
        // for the body's mass only (the wheels need none in steady turning).
        // `turning` is that term of `Robot::acceleration_for`, worked out once for the
        // allocation and the motor monitor.
        let turning = self.robot.turning_acceleration(&estimate);
        let (forces, acceleration_scale) = match self.config.mode {
            ControlMode::Decoupled => {
                if self.tick.is_multiple_of(u32::from(self.config.translation_every)) {
                    let period = dt * nalgebra::convert::<f64, T>(f64::from(self.config.translation_every));
                    let sp = Vector2::new(reference.vx, reference.vy);
                    let pv = Vector2::new(estimate.vx, estimate.vy);
                    self.translation_out = self.translation.update(&sp, &pv, period);
                }
                if self.tick.is_multiple_of(u32::from(self.config.rotation_every)) {
                    let period = dt * nalgebra::convert::<f64, T>(f64::from(self.config.rotation_every));
                    let out =
                        self.rotation.update(&Vector1::new(reference.omega), &Vector1::new(estimate.omega), period);
                    self.rotation_out = out.x;
                }
                let dv_dt = Acceleration::new(
                    feedforward.ax + self.translation_out.x,
                    feedforward.ay + self.translation_out.y,
                    feedforward.omega_dot + self.rotation_out,
                );
                let wanted = Acceleration::from_vector(&(dv_dt.to_vector() + turning));
                let a = self.allocator.allocate(&wanted, &traction, self.config.allocation);
                // The centre of mass's inertial acceleration: what the allocated forces give
                // the body, dv/dt scaled plus omega x v (for the load transfer next tick).
                let turn = Acceleration::new(-estimate.omega * estimate.vy, estimate.omega * estimate.vx, T::zero());
                let k = a.scale;
                self.last_acceleration =
                    Acceleration::new(dv_dt.ax * k + turn.ax, dv_dt.ay * k + turn.ay, dv_dt.omega_dot * k);
                (a.forces, a.scale)
            }
            ControlMode::PerWheel => {
                let setpoints = layout.wheel_speeds(&reference);
                let consistent = layout.wheel_speeds(&estimate);
                let ff = self.allocator.allocation_matrix() * (feedforward.to_vector() + turning);
                let mut f = SVector::<T, N>::zeros();
                for ((((fi, pid), sp), pv), (ffi, ok)) in f
                    .iter_mut()
                    .zip(self.wheels.iter_mut())
                    .zip(setpoints.iter())
                    .zip(consistent.iter())
                    .zip(ff.iter().zip(self.allocator.healthy()))
                {
                    let out = pid.update(&Vector1::new(*sp), &Vector1::new(*pv), dt).x + *ffi;
                    *fi = if *ok { out } else { T::zero() };
                }
                let peak = peak_ratio(&f, &traction);
                let scale = if peak > T::one() { peak.recip() } else { T::one() };
                (f * scale, scale)
            }
        };
        if acceleration_scale < T::one() {
            faults |= Faults::TRACTION_LIMITED;
        }
        if !self.allocator.is_omnidirectional() {
            faults |= Faults::DEGRADED;
        }

        // Back-EMF feedforward at the measured speed, then the hardware edge. For the motor
        // monitor, in the same pass: the force these voltages give at the measured speeds (the
        // motor model) and the part of it the back-EMF takes away.
        let mut voltages = SVector::<T, N>::zeros();
        let mut duty = SVector::<T, N>::zeros();
        let mut expected = SVector::<T, N>::zeros();
        let mut emf = SVector::<T, N>::zeros();
        for (((((v, d), (e, b)), m), (f, s)), ok) in voltages
            .iter_mut()
            .zip(duty.iter_mut())
            .zip(expected.iter_mut().zip(emf.iter_mut()))
            .zip(self.voltage.iter())
            .zip(forces.iter().zip(measurements.wheel_speeds.iter()))
            .zip(self.allocator.healthy())
        {
            if *ok {
                let (volts, saturated) = m.voltage_for(*f, *s);
                if saturated {
                    faults |= Faults::VOLTAGE_SATURATED;
                }
                *b = m.speed_gain * *s / m.force_gain;
                *e = volts / m.force_gain - *b;
                let volts = if m.inverted { -volts } else { volts };
                *v = volts;
                *d = volts / m.supply;
            }
        }
        let finite_out = real::all_finite(forces.iter().chain(voltages.iter()));
        if !finite_out {
            return self.safe_output(faults | Faults::NON_FINITE_OUTPUT);
        }
        if self.monitor.is_some() || self.observer.is_some() {
            // The acceleration of the body-frame twist the expected forces should cause.
            let dv_dt = self.robot.force_coupling() * expected - turning;
            self.predicted = dv_dt;
            if self.monitor.is_some() {
                let quiet = !faults.contains(Faults::COMMAND_TIMEOUT);
                self.applied = Some(Applied { dv_dt, forces: expected, emf, quiet });
            }
        }
        self.odometry.update(&measured, dt, measurements.gyro_rate);
        let status = Status {
            faults,
            slip,
            omnidirectional: self.allocator.is_omnidirectional(),
            estimate,
            reference,
            pose: self.odometry.pose(),
            acceleration_scale,
            wheel_speed_scale,
            motor,
        };
        Output { forces, voltages, duty, brake: false, status }
    }

    /// Zero voltage everywhere (the driver brakes), loops reset to the last estimate.
    fn safe_output(&mut self, faults: Faults) -> Output<T, N> {
        if faults.contains(Faults::NON_FINITE_OUTPUT) {
            self.translation.reset();
            self.rotation.reset();
            self.wheels.iter_mut().for_each(Pid::reset);
            self.slip.reset();
            if let Some(o) = &mut self.observer {
                o.reset();
            }
            self.predicted = nalgebra::Vector3::zeros();
            self.estimate = Twist::zero();
            self.limiter.reset_to(&self.estimate);
            self.last_acceleration = Acceleration::zero();
        }
        let status = Status {
            faults,
            slip: SlipStatus { slipping: false, level: T::zero(), magnitude: T::zero(), wheel: None },
            omnidirectional: self.allocator.is_omnidirectional(),
            estimate: self.estimate,
            reference: self.limiter.reference(),
            pose: self.odometry.pose(),
            acceleration_scale: T::zero(),
            wheel_speed_scale: T::zero(),
            motor: None,
        };
        // A braking step applies no voltage: the monitor must not compare it with the last.
        // The observer keeps its prediction (a rejected sample leaves no trace); its
        // correction takes up the one braked tick.
        self.applied = None;
        Output { forces: SVector::zeros(), voltages: SVector::zeros(), duty: SVector::zeros(), brake: true, status }
    }
}

/// Each wheel's force limit, N: its traction limit `base` (at least `floor`) times `derate`,
/// and at most what its motor's current limit allows.
fn wheel_limits<T: Real, const N: usize>(
    base: &SVector<T, N>,
    floor: T,
    derate: T,
    motor_limits: &SVector<T, N>,
) -> SVector<T, N> {
    base.map(|l| real::max(l, floor) * derate).zip_map(motor_limits, |l, m| real::min(l, m))
}
