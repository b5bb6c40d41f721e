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
use crate::error::{Error, finite, positive};
use crate::limits::{MotionLimits, TwistLimiter, desaturate};
use crate::motion::{Acceleration, Twist};
use crate::motor::DcMotor;
use crate::odometry::{Odometry, Pose, about_point, field_to_body};
use crate::pid::{Pid, PidConfig};
use crate::real::Real;
use crate::slip::{SlipConfig, SlipMonitor, SlipStatus};
use crate::traction::traction_limits;

/// Which velocity controller runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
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
pub enum Frame {
    /// The robot's body frame.
    #[default]
    Body,
    /// The world (field) frame of the odometry: "up the field" stays up however the robot turns.
    Field,
}

/// A motion command, as it arrives by radio.
#[derive(Clone, Copy, Debug, PartialEq)]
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
pub struct Measurements<T: Real, const N: usize> {
    /// Rim speeds, m/s, our sign convention (see [`DcMotor::wheel_speed_from_ticks`]).
    pub wheel_speeds: SVector<T, N>,
    /// A gyro's rate about the vertical axis (rad/s, counter-clockwise), if the robot has one.
    pub gyro_rate: Option<T>,
}

/// Fault flags of one step (a small bit set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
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
pub struct Status<T> {
    /// Fault flags of this step.
    pub faults: Faults,
    /// The slip monitor's view of this sample.
    pub slip: SlipStatus<T>,
    /// False when the healthy motors no longer span every motion.
    pub omnidirectional: bool,
    /// The estimated body twist.
    pub estimate: Twist<T>,
    /// The limited reference twist the loops track.
    pub reference: Twist<T>,
    /// The odometry pose.
    pub pose: Pose<T>,
    /// The fraction (0..1] of the wanted acceleration the traction limits allowed.
    pub acceleration_scale: T,
    /// The fraction (0..1] of the commanded twist the wheel-speed limit allowed.
    pub wheel_speed_scale: T,
}

/// Motor commands and status of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// The controller's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig<T: Real, const N: usize> {
    /// Which velocity controller runs.
    pub mode: ControlMode,
    /// Translation loop (outputs m/s^2).
    pub translation: PidConfig<T>,
    /// Rotation loop (outputs rad/s^2).
    pub rotation: PidConfig<T>,
    /// Per-wheel speed loop of [`ControlMode::PerWheel`] (outputs N).
    pub wheel: PidConfig<T>,
    /// The translation loop runs every this many ticks (the paper's `dt`).
    pub translation_every: u16,
    /// The rotation loop runs every this many ticks (the paper's `dt'`).
    pub rotation_every: u16,
    /// Limits on the reference motion.
    pub limits: MotionLimits<T>,
    /// Per-wheel traction limits, N (`mu N_i`; see [`crate::traction::traction_limits`]).
    pub traction_limits: SVector<T, N>,
    /// When given, the traction limits follow the load transfer of the last allocated
    /// acceleration instead (`mu N_i(a)`; a lifted wheel keeps a tenth of the mean limit).
    pub load_transfer: Option<LoadTransfer<T>>,
    /// How forces are allocated.
    pub allocation: AllocationMode,
    /// The drives, in wheel order.
    pub motors: [DcMotor<T>; N],
    /// Slip monitor settings.
    pub slip: SlipConfig<T>,
    /// A command older than this (s) brings the robot to a controlled stop.
    pub command_timeout: T,
    /// Share of the odometry's rotation taken from the gyro rate, `[0, 1]`.
    pub gyro_weight: T,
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
    /// The acceleration the last step allocated (for the load-transfer estimate).
    last_acceleration: Acceleration<T>,
    /// Per-wheel force the current limit allows (N), fixed by the motors.
    motor_limits: SVector<T, N>,
    /// The least traction limit a wheel keeps (a tenth of the mean configured one).
    limit_floor: T,
}

impl<T: Real, const N: usize> Controller<T, N> {
    /// A controller at rest for `robot`, after validating `config`.
    pub fn new(robot: Robot<T, N>, config: ControllerConfig<T, N>) -> Result<Self, Error> {
        positive(config.command_timeout, "command_timeout")?;
        finite(config.gyro_weight, "gyro_weight")?;
        for l in config.traction_limits.iter() {
            positive(*l, "traction limit")?;
        }
        for m in config.motors {
            m.validate()?;
        }
        if let Some(lt) = config.load_transfer {
            positive(lt.mu, "mu")?;
            finite(lt.com_height, "com_height")?;
        }
        if config.translation_every == 0 || config.rotation_every == 0 {
            return Err(Error::NonPositive { what: "loop period in ticks" });
        }
        let layout = robot.layout();
        Ok(Self {
            allocator: Allocator::new(&robot),
            slip: SlipMonitor::new(layout, config.slip),
            limiter: TwistLimiter::new(config.limits),
            translation: Pid::new(config.translation),
            rotation: Pid::new(config.rotation),
            wheels: core::array::from_fn(|_| Pid::new(config.wheel)),
            odometry: Odometry::new(Pose { x: T::zero(), y: T::zero(), heading: T::zero() }, config.gyro_weight),
            target: None,
            command_age: T::zero(),
            tick: 0,
            translation_out: Vector2::zeros(),
            rotation_out: T::zero(),
            estimate: Twist::zero(),
            last_acceleration: Acceleration::zero(),
            motor_limits: SVector::from_fn(|k, _| config.motors.get(k).map_or(T::zero(), |m| m.force_limit())),
            limit_floor: config.traction_limits.mean() * nalgebra::convert::<f64, T>(0.1),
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
    pub fn set_healthy(&mut self, healthy: [bool; N]) -> bool {
        self.allocator.set_healthy(healthy);
        self.allocator.is_omnidirectional()
    }

    /// The healthy-motor mask in use.
    pub fn healthy(&self) -> &[bool; N] {
        self.allocator.healthy()
    }

    /// Moves the odometry to `pose`.
    pub fn reset_pose(&mut self, pose: Pose<T>) {
        self.odometry.reset(pose);
    }

    /// The odometry pose.
    pub fn pose(&self) -> Pose<T> {
        self.odometry.pose()
    }

    /// One control step after `dt` s: takes a new `command` when one arrived this tick.
    pub fn step(&mut self, command: Option<Command<T>>, measurements: &Measurements<T, N>, dt: T) -> Output<T, N> {
        let mut faults = Faults::NONE;
        if let Some(cmd) = command {
            if cmd.twist.is_finite() && cmd.center_of_rotation.iter().all(|x| x.is_finite()) {
                self.target = Some(cmd);
                self.command_age = T::zero();
            } else {
                faults |= Faults::INVALID_COMMAND;
            }
        }
        let sample_ok = dt.is_finite()
            && dt > T::zero()
            && measurements.wheel_speeds.iter().all(|s| s.is_finite())
            && measurements.gyro_rate.is_none_or(|g| g.is_finite());
        if !sample_ok {
            return self.safe_output(faults | Faults::INVALID_SAMPLE);
        }
        self.command_age += dt;
        self.tick = self.tick.wrapping_add(1);

        // Estimate.
        let layout = self.robot.layout();
        let (slip, estimate) = self.slip.update(layout, &measurements.wheel_speeds, dt);
        self.estimate = estimate;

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

        // Traction limits: the configured ones, derated while slipping, and the current limits.
        let derate = if slip.slipping { self.config.slip.traction_derate } else { T::one() };
        let base = match self.config.load_transfer {
            Some(lt) => {
                let r = &self.robot;
                traction_limits(layout, r.mass(), lt.com_height, lt.mu, &self.last_acceleration)
                    .unwrap_or(self.config.traction_limits)
            }
            None => self.config.traction_limits,
        };
        // A lifted wheel keeps a tenth of the mean configured limit, so that the allocation
        // steers around it instead of dividing by zero.
        let floor = self.limit_floor;
        let traction = base.map(|l| l.max(floor) * derate).zip_map(&self.motor_limits, |l, m| l.min(m));

        // F/m = d/dt v_body + omega x v_body: the turning term (of the estimated motion) is fed
        // forward, so translation stays decoupled from rotation.
        let (w, vx, vy) = (estimate.omega, estimate.vx, estimate.vy);
        let feedforward = Acceleration::new(feedforward.ax - w * vy, feedforward.ay + w * vx, feedforward.omega_dot);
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
                let wanted = Acceleration::new(
                    feedforward.ax + self.translation_out.x,
                    feedforward.ay + self.translation_out.y,
                    feedforward.omega_dot + self.rotation_out,
                );
                let a = self.allocator.allocate(&wanted, &traction, self.config.allocation);
                self.last_acceleration = a.achieved;
                (a.forces, a.scale)
            }
            ControlMode::PerWheel => {
                let setpoints = layout.wheel_speeds(&reference);
                let consistent = layout.wheel_speeds(&estimate);
                let ff = self.allocator.allocation_matrix() * feedforward.to_vector();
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

        // Back-EMF feedforward at the measured speed, then the hardware edge.
        let mut voltages = SVector::<T, N>::zeros();
        let mut duty = SVector::<T, N>::zeros();
        for ((((v, d), m), (f, s)), ok) in voltages
            .iter_mut()
            .zip(duty.iter_mut())
            .zip(self.config.motors.iter())
            .zip(forces.iter().zip(measurements.wheel_speeds.iter()))
            .zip(self.allocator.healthy())
        {
            if *ok {
                let (volts, saturated) = m.voltage_for(*f, *s);
                if saturated {
                    faults |= Faults::VOLTAGE_SATURATED;
                }
                *v = m.to_hardware(volts);
                *d = *v / m.supply_voltage;
            }
        }

        self.odometry.update(&estimate, dt, measurements.gyro_rate);
        let status = Status {
            faults,
            slip,
            omnidirectional: self.allocator.is_omnidirectional(),
            estimate,
            reference,
            pose: self.odometry.pose(),
            acceleration_scale,
            wheel_speed_scale,
        };
        let finite_out = forces.iter().chain(voltages.iter()).all(|x| x.is_finite());
        if !finite_out {
            return self.safe_output(faults | Faults::NON_FINITE_OUTPUT);
        }
        Output { forces, voltages, duty, brake: false, status }
    }

    /// Zero voltage everywhere (the driver brakes), loops reset to the last estimate.
    fn safe_output(&mut self, faults: Faults) -> Output<T, N> {
        if faults.contains(Faults::NON_FINITE_OUTPUT) {
            self.translation.reset();
            self.rotation.reset();
            self.wheels.iter_mut().for_each(Pid::reset);
            self.limiter.reset_to(&self.estimate);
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
        };
        Output { forces: SVector::zeros(), voltages: SVector::zeros(), duty: SVector::zeros(), brake: true, status }
    }
}
