//! The world a simulated robot runs in: the plant, the wiring between the firmware's channels
//! and the wheels, the sensors (encoders with their delay and counter width, the gyro, the
//! overhead pose sensor), the scheduled faults and the off-board command source. The world
//! only shows the firmware what its sensors and its radio would; the truth is for the log.

use std::collections::VecDeque;

use nalgebra::{SVector, Vector2};
use omni_core::estimation::PoseFix;
use omni_core::odometry::{Heading, Pose, field_to_body, se2_displacement};
use omni_core::{Command, DcMotor, Frame, Twist};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::command::CommandSource;
use crate::error::SimError;
use crate::model::Model;
use crate::plant::{Input, Plant, WheelFaults};
use crate::scenario::FollowerKind;
use crate::scenario::{FaultKind, FaultSpec, Scenario};
use crate::sensors::{Gyro, PoseFrame, PoseSensor};
use omni_core::envelope::{DEFAULT_MARGIN, DEFAULT_SPEED_MARGIN, MotionEnvelope};
use omni_core::planner::Planner;
use omni_core::traction::LoadTransferModel;

/// What the firmware receives in one tick: the sensors' sample, the radio's messages, and
/// what a motor driver's fault line reports.
#[derive(Clone, Copy, Debug)]
pub struct Sensed<const N: usize> {
    /// The tick's time, s.
    pub t: f64,
    /// The encoders' rim speeds (m/s, the firmware's channels, faults applied).
    pub wheel_speeds: SVector<f64, N>,
    /// The gyro's rate, rad/s (when the robot has one).
    pub gyro: Option<f64>,
    /// A pose-sensor frame delivered this tick.
    pub fix: Option<PoseFrame>,
    /// The same frame as the radio sends it to the robot: its age and its noise.
    pub pose_fix: Option<PoseFix<f64>>,
    /// The newest frame delivered so far (what the off-board software last saw).
    pub seen: Option<PoseFrame>,
    /// A command sent by radio this tick.
    pub command: Option<Command<f64>>,
    /// The motors a driver has reported failed (announced faults).
    pub reported_failed: [bool; N],
}

/// What happened in the world between two ticks, for the log.
#[derive(Clone, Copy, Debug)]
pub struct Between<const N: usize> {
    /// The body twist at the start of the interval.
    pub truth_before: Twist<f64>,
    /// Each wheel's largest slip speed in the interval, m/s.
    pub max_slip: SVector<f64, N>,
}

/// The robot's wiring: for each firmware channel, the wheel its motor drives and the wheel its
/// encoder reads, with their signs (+1 as configured, -1 inverted).
struct Harness<const N: usize> {
    motor: [(usize, f64); N],
    encoder: [(usize, f64); N],
}

impl<const N: usize> Harness<N> {
    fn new(w: &crate::scenario::WiringSpec) -> Result<Self, SimError> {
        let mut h = Self { motor: core::array::from_fn(|k| (k, 1.0)), encoder: core::array::from_fn(|k| (k, 1.0)) };
        let check = |k: usize, field: &str| {
            if k < N {
                Ok(k)
            } else {
                Err(SimError::invalid(field, format!("wheel {k} does not exist (0..{})", N - 1)))
            }
        };
        if let Some([i, j]) = w.swapped_wheels {
            let (i, j) = (check(i, "robot.wiring.swapped_wheels")?, check(j, "robot.wiring.swapped_wheels")?);
            h.motor.swap(i, j);
            h.encoder.swap(i, j);
        }
        if let Some([i, j]) = w.swapped_motors {
            let (i, j) = (check(i, "robot.wiring.swapped_motors")?, check(j, "robot.wiring.swapped_motors")?);
            h.motor.swap(i, j);
        }
        if let Some([i, j]) = w.swapped_encoders {
            let (i, j) = (check(i, "robot.wiring.swapped_encoders")?, check(j, "robot.wiring.swapped_encoders")?);
            h.encoder.swap(i, j);
        }
        for &k in &w.inverted_motors {
            h.motor[check(k, "robot.wiring.inverted_motors")?].1 *= -1.0;
        }
        for &k in &w.inverted_encoders {
            h.encoder[check(k, "robot.wiring.inverted_encoders")?].1 *= -1.0;
        }
        Ok(h)
    }

    /// The plant's duty cycles for the firmware's.
    fn to_plant(&self, duty: &SVector<f64, N>) -> SVector<f64, N> {
        let mut out = SVector::zeros();
        for (k, (wheel, sign)) in self.motor.iter().enumerate() {
            out[*wheel] = duty[k] * sign;
        }
        out
    }

    /// The firmware's encoder channels from the wheels' speeds.
    fn to_firmware(&self, speeds: &SVector<f64, N>) -> SVector<f64, N> {
        SVector::from_fn(|k, _| speeds[self.encoder[k].0] * self.encoder[k].1)
    }
}

/// The off-board planner of scenario `s`'s robot. It knows the robot: the grip each wheel
/// keeps while the load shifts. The force box holds for every acceleration up to `A`, and
/// the plans accelerate at most `g(A)`, the envelope's largest acceleration with that box;
/// `g` falls as `A` grows, so the box is taken at the crossing `g(A) = A` (bisection), no
/// larger than the controller's own limit.
///
/// # Errors
///
/// [`SimError::Core`] when omni-core rejects the load-transfer model or the envelope.
pub fn planner<const N: usize>(s: &Scenario, model: &Model<N>) -> Result<Planner<f64, N>, SimError> {
    planner_with_margins(s, model, DEFAULT_MARGIN, DEFAULT_SPEED_MARGIN)
}

/// [`planner`] keeping `margin` of the acceleration envelope and `speed_margin` of the
/// wheel-speed limit for feedback (shares, 0 to 0.9).
///
/// # Errors
///
/// As [`planner`], and [`SimError::Core`] for a margin outside `[0, 0.9]`.
pub fn planner_with_margins<const N: usize>(
    s: &Scenario,
    model: &Model<N>,
    margin: f64,
    speed_margin: f64,
) -> Result<Planner<f64, N>, SimError> {
    let c = &model.config;
    let core = |field: &'static str| move |source| SimError::Core { field: field.into(), source };
    let shifting = LoadTransferModel::new(model.robot.layout(), s.robot.mass, s.robot.com_height, s.controller.mu)
        .map_err(core("robot"))?;
    let build = |a: f64| -> Result<Planner<f64, N>, SimError> {
        let grip = shifting.least_limits(a).inf(&c.traction_limits).map(|l| l.max(1e-6));
        let envelope =
            MotionEnvelope::new(&model.robot, &c.motors, &grip, c.limits.max_wheel_speed, margin, speed_margin)
                .map_err(core("controller"))?;
        Ok(Planner::new(envelope).with_acceleration_limits(a, c.limits.max_angular_acceleration))
    };
    let strongest = |p: &Planner<f64, N>| {
        (0..72)
            .map(|k| (k as f64 * 5f64.to_radians()).sin_cos())
            .map(|(y, x)| p.capacity(&Vector2::new(x, y)))
            .fold(0.0, f64::max)
    };
    let (mut lo, mut hi) = (0.0, c.limits.max_acceleration);
    if strongest(&build(hi)?) < hi {
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if strongest(&build(mid)?) < mid { hi = mid } else { lo = mid }
        }
    }
    build(hi)
}

fn active(f: &FaultSpec, kind: FaultKind, t: f64) -> bool {
    f.kind == kind && t >= f.start && f.end.is_none_or(|e| t < e)
}

/// The world of one run.
pub struct World<'a, const N: usize> {
    /// The plant.
    pub plant: Plant<N>,
    /// The command source (the off-board software).
    pub source: CommandSource<'a, N>,
    /// The faults acting now.
    pub faults: WheelFaults<N>,
    /// The last command sent.
    pub command: Command<f64>,
    /// The pose that following the commanded twist exactly would give: position (m), heading (rad).
    pub ideal: (Vector2<f64>, f64),
    scenario: &'a Scenario,
    motor: DcMotor<f64>,
    harness: Harness<N>,
    gyro: Option<Gyro>,
    vision: PoseSensor,
    pose_std: (f64, f64),
    seen: Option<PoseFrame>,
    rng: Pcg64,
    /// Encoder readings after each plant step, kept `keep` s for a delayed sample.
    readings: VecDeque<(f64, [i64; N])>,
    keep: f64,
    last_ticks: [i64; N],
    reported_failed: [bool; N],
    max_slip: SVector<f64, N>,
    command_every: usize,
}

impl<'a, const N: usize> World<'a, N> {
    /// The world of scenario `s` with the plant of `model`, at rest at the origin.
    ///
    /// # Errors
    ///
    /// [`SimError::Invalid`] for a wiring mistake naming a wheel that does not exist.
    pub fn new(s: &'a Scenario, model: &Model<N>) -> Result<Self, SimError> {
        let plant = Plant::new(model.plant.clone());
        let dt = 1.0 / s.controller.rate_hz;
        let delay = s.controller.sensor_delay;
        let planner = match s.command.follower {
            FollowerKind::Planned | FollowerKind::SingleLimit => Some(planner(s, model)?),
            FollowerKind::Proportional => None,
        };
        Ok(Self {
            last_ticks: plant.encoder_ticks(),
            plant,
            source: CommandSource::new(&s.command, planner),
            faults: WheelFaults::default(),
            command: Command::body(Twist::zero()),
            ideal: (Vector2::zeros(), 0.0),
            scenario: s,
            motor: model.config.motors[0],
            harness: Harness::new(&s.robot.wiring)?,
            gyro: s.sensors.gyro.enabled.then(|| Gyro::new(&s.sensors.gyro)),
            vision: PoseSensor::new(&s.sensors.pose),
            pose_std: (s.sensors.pose.noise_m.max(1e-4), s.sensors.pose.noise_deg.to_radians().max(1e-4)),
            seen: None,
            rng: Pcg64::seed_from_u64(s.sim.seed),
            readings: VecDeque::new(),
            // Encoder readings are kept only as long as a delayed sample needs them.
            keep: if delay > 0.0 { delay + dt } else { 0.0 },
            reported_failed: [false; N],
            max_slip: SVector::zeros(),
            command_every: ((s.controller.rate_hz / s.controller.command_rate_hz).round() as usize).max(1),
        })
    }

    /// The sample and messages of the tick at `t` (the `tick`-th, each `dt` s).
    pub fn sense(&mut self, tick: usize, t: f64, dt: f64) -> Sensed<N> {
        let s = self.scenario;
        // Faults active now; a failed motor is reported only when its fault is announced.
        let mut wf = WheelFaults::<N>::default();
        for f in &s.faults {
            if active(f, FaultKind::MotorFailure, t) {
                wf.motor_failed[f.wheel] = true;
                if f.announce_after.is_some_and(|a| t >= f.start + a) {
                    self.reported_failed[f.wheel] = true;
                }
            }
            if active(f, FaultKind::LiftedWheel, t) {
                wf.lifted[f.wheel] = true;
            }
        }
        self.faults = wf;

        // The encoders: counts (optionally delayed) differenced over the period.
        let delay = s.controller.sensor_delay;
        let now = if delay > 0.0 {
            self.readings.iter().rev().find(|r| r.0 <= t - delay + 1e-12).map_or(self.last_ticks, |r| r.1)
        } else {
            self.plant.encoder_ticks()
        };
        let mut wheel_sample = SVector::<f64, N>::zeros();
        for k in 0..N {
            let delta = counter_delta(now[k], self.last_ticks[k], s.motor.encoder_counter_bits);
            wheel_sample[k] = self.motor.wheel_speed_from_ticks(delta, dt);
        }
        self.last_ticks = now;
        let mut sample = self.harness.to_firmware(&wheel_sample);
        for f in &s.faults {
            if active(f, FaultKind::EncoderNoise, t) {
                let n = f.ticks as i32;
                let jitter = self.rng.random_range(-n..=n);
                sample[f.wheel] += self.motor.wheel_speed_from_ticks(jitter, dt);
            }
            if active(f, FaultKind::NanSample, t) {
                sample[f.wheel] = f64::NAN;
            }
            if active(f, FaultKind::DroppedSample, t) {
                sample = SVector::repeat(f64::NAN);
            }
        }
        let p = &self.plant;
        let gyro = self.gyro.as_mut().map(|g| g.read(p.omega, dt, &mut self.rng));
        let fix = self.vision.poll(t, (p.position.x, p.position.y, p.heading), &mut self.rng);
        if fix.is_some() {
            self.seen = fix;
        }
        let pose_fix = fix.filter(|_| s.sensors.estimator.pose_fixes).map(|f| PoseFix {
            pose: Pose { x: f.x, y: f.y, heading: f.heading },
            age: t - f.captured,
            position_std: self.pose_std.0,
            heading_std: self.pose_std.1,
        });
        // The radio's command, at its own rate.
        let command = tick.is_multiple_of(self.command_every).then(|| self.source.at(t, self.seen.as_ref()));
        if let Some(c) = command {
            self.command = c;
        }
        Sensed {
            t,
            wheel_speeds: sample,
            gyro,
            fix,
            pose_fix,
            seen: self.seen,
            command,
            reported_failed: self.reported_failed,
        }
    }

    /// The plant from one tick to the next (`dt` s): the previous duty cycles for the
    /// compute latency, then `duty` (the firmware's channels) behind a zero-order hold.
    pub fn advance(&mut self, previous: &SVector<f64, N>, duty: &SVector<f64, N>, dt: f64) -> Between<N> {
        let truth_before = self.plant.body_twist();
        let latency = self.scenario.controller.compute_latency;
        self.max_slip.fill(0.0);
        self.integrate(&Input::Duty(self.harness.to_plant(previous)), latency);
        self.integrate(&Input::Duty(self.harness.to_plant(duty)), dt - latency);

        // The pose that following the commanded twist exactly would give.
        let cmd = &self.command;
        let body = match cmd.frame {
            Frame::Body => cmd.twist,
            Frame::Field => field_to_body(&cmd.twist, &Heading::from_angle(self.ideal.1)),
        };
        let (dx, dy, dth) = se2_displacement(&body, dt);
        let (sn, cs) = self.ideal.1.sin_cos();
        self.ideal.0 += Vector2::new(cs * dx - sn * dy, sn * dx + cs * dy);
        self.ideal.1 += dth;
        Between { truth_before, max_slip: self.max_slip }
    }

    /// Integrates the plant over `duration` s in equal steps of at most the scenario's step.
    fn integrate(&mut self, input: &Input<N>, duration: f64) {
        if duration <= 0.0 {
            return;
        }
        let h = self.scenario.sim.step;
        let n = ((duration / h) - 1e-9).ceil().max(1.0) as usize;
        let step = duration / n as f64;
        for _ in 0..n {
            self.plant.step(input, &self.faults, step);
            for (m, sl) in self.max_slip.iter_mut().zip(self.plant.contacts.slip.iter()) {
                *m = m.max(*sl);
            }
            if self.keep > 0.0 {
                let time = self.plant.time;
                self.readings.push_back((time, self.plant.encoder_ticks()));
                while self.readings.len() > 2 && self.readings.get(1).is_some_and(|r| r.0 <= time - self.keep) {
                    self.readings.pop_front();
                }
            }
            if self.plant.tipped.is_some() {
                return;
            }
        }
    }

    /// The commanded twist in the body frame of the true robot (for the log).
    pub fn command_in_body(&self) -> Twist<f64> {
        match self.command.frame {
            Frame::Body => self.command.twist,
            Frame::Field => field_to_body(&self.command.twist, &Heading::from_angle(self.plant.heading)),
        }
    }

    /// The distance of the true position from the waypoint leg being followed, m (NaN
    /// without waypoints).
    pub fn cross_track(&self) -> f64 {
        self.source.leg().map_or(f64::NAN, |(a, b)| {
            let ab = b - a;
            let ap = self.plant.position - a;
            if ab.norm() > 1e-9 { (ab.x * ap.y - ab.y * ap.x).abs() / ab.norm() } else { ap.norm() }
        })
    }
}

/// The ticks between two readings of an encoder counter `bits` wide, as firmware computes
/// them: the difference modulo `2^bits`, read as signed. Equal to the true count while fewer
/// than `2^(bits-1)` ticks pass between the readings; aliased beyond.
fn counter_delta(now: i64, last: i64, bits: u32) -> i32 {
    let d = now.wrapping_sub(last);
    let wrapped = if bits >= 64 {
        d
    } else {
        let m = 1i64 << bits;
        let r = d.rem_euclid(m);
        if r >= m / 2 { r - m } else { r }
    };
    wrapped.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}
