//! A scenario run: the plant, omni-core's controller (the firmware code itself) at its own
//! rate behind a zero-order hold with a compute latency, the sensors (encoders with an
//! optional delay, a gyro, the pose sensor), faults, the command source, and a log of every
//! signal. The robot's software sees only sensors; the truth is only logged.

use std::collections::VecDeque;
use std::ops::ControlFlow;

use nalgebra::{SVector, Vector2};
use omni_core::estimation::{EstimatorConfig, PoseEstimator, PoseFix};
use omni_core::odometry::Pose;
use omni_core::odometry::{Heading, field_to_body, se2_displacement};
use omni_core::{Command, Controller, Frame, Measurements, Twist};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::command::CommandSource;
use crate::error::SimError;
use crate::log::Log;
use crate::model::{build, wheel_count};
use crate::plant::{Input, Plant, WheelFaults};
use crate::scenario::{FaultKind, FaultSpec, Scenario};
use crate::sensors::{Gyro, PoseFrame, PoseSensor};
use crate::summary::{Summary, summarize};

/// A wheel counts as truly slipping above this slip speed, m/s (ground truth for the
/// detection statistics).
pub const SLIP_TRUTH: f64 = 0.05;

/// The outcome of a run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Every logged signal, one row per logged controller tick.
    pub log: Log,
    /// The numbers of the summary table.
    pub summary: Summary,
}

/// Runs a scenario; `progress` is called with the fraction done now and then.
///
/// # Errors
///
/// [`SimError::Invalid`] for a scenario value out of range or inconsistent (naming the
/// field), [`SimError::Core`] when omni-core rejects the robot or controller built from it.
///
/// # Examples
///
/// ```
/// let mut scenario = omni_sim::Scenario::demo();
/// scenario.sim.duration = 0.1;
/// let result = omni_sim::run(&scenario, &mut |_| {})?;
/// assert!(result.summary.energy_balance_error_j.abs() < 1e-6);
///
/// scenario.sim.step = -1.0;
/// assert!(omni_sim::run(&scenario, &mut |_| {}).is_err());
/// # Ok::<(), omni_sim::SimError>(())
/// ```
pub fn run(s: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<RunResult, SimError> {
    run_until(s, &mut |f| {
        progress(f);
        ControlFlow::Continue(())
    })
}

/// Simulated ticks between two calls of the progress callback (about 1 to 10 ms of work).
pub const PROGRESS_EVERY: usize = 100;

/// [`run`] with a callback that can stop it: called with the fraction done every
/// [`PROGRESS_EVERY`] ticks, it returns [`ControlFlow::Break`] to stop the run (a Python
/// caller that received Ctrl-C, a GUI's cancel button).
///
/// # Errors
///
/// As [`run`], and [`SimError::Cancelled`] when the callback stopped the run.
///
/// # Examples
///
/// ```
/// use std::ops::ControlFlow;
///
/// let scenario = omni_sim::Scenario::demo();
/// let stopped = omni_sim::run::run_until(&scenario, &mut |done| {
///     if done > 0.1 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
/// });
/// assert!(matches!(stopped, Err(omni_sim::SimError::Cancelled { .. })));
/// ```
pub fn run_until(s: &Scenario, progress: &mut dyn FnMut(f64) -> ControlFlow<()>) -> Result<RunResult, SimError> {
    crate::with_wheel_count!(wheel_count(&s.robot.layout), N => run_n::<N>(s, progress))
}

/// What the loop records between two ticks: the encoder counts after each plant step (for
/// a delayed encoder sample, kept for `keep` s) and the largest slip of each wheel.
struct Between<const N: usize> {
    readings: VecDeque<(f64, [i64; N])>,
    keep: f64,
    max_slip: SVector<f64, N>,
}

/// Integrates the plant over `duration` s in equal steps of at most `h`.
fn integrate<const N: usize>(
    plant: &mut Plant<N>,
    input: &Input<N>,
    faults: &WheelFaults<N>,
    duration: f64,
    h: f64,
    rec: &mut Between<N>,
) {
    if duration <= 0.0 {
        return;
    }
    let n = ((duration / h) - 1e-9).ceil().max(1.0) as usize;
    let step = duration / n as f64;
    for _ in 0..n {
        plant.step(input, faults, step);
        for (m, sl) in rec.max_slip.iter_mut().zip(plant.contacts.slip.iter()) {
            *m = m.max(*sl);
        }
        if rec.keep > 0.0 {
            rec.readings.push_back((plant.time, plant.encoder_ticks()));
            while rec.readings.len() > 2 && rec.readings.get(1).is_some_and(|r| r.0 <= plant.time - rec.keep) {
                rec.readings.pop_front();
            }
        }
        if plant.tipped.is_some() {
            return;
        }
    }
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

fn active(f: &FaultSpec, kind: FaultKind, t: f64) -> bool {
    f.kind == kind && t >= f.start && f.end.is_none_or(|e| t < e)
}

/// Ticks of history the simulated firmware's estimator keeps for late pose fixes: a fix
/// older than this is refused, so scenario validation bounds the pose sensor's latency by it
/// (`crate::model`).
pub const ESTIMATOR_HISTORY: usize = 512;

fn run_n<const N: usize>(
    s: &Scenario,
    progress: &mut dyn FnMut(f64) -> ControlFlow<()>,
) -> Result<RunResult, SimError> {
    let model = build::<N>(s)?;
    let motor = model.config.motors[0];
    let threshold = model.config.slip.threshold;
    let mut controller = Controller::new(model.robot.clone(), model.config).map_err(SimError::core("controller"))?;
    let mut estimator = if s.sensors.estimator.enabled {
        Some(
            PoseEstimator::<f64, N, ESTIMATOR_HISTORY>::new(
                model.robot.layout(),
                EstimatorConfig::default(),
                Pose::default(),
                1e-3,
                1e-3,
            )
            .map_err(SimError::core("sensors.estimator"))?,
        )
    } else {
        None
    };
    let pose_std = (s.sensors.pose.noise_m.max(1e-4), s.sensors.pose.noise_deg.to_radians().max(1e-4));
    // Plain wheel odometry (D+ m, exact SE(2)), logged beside the estimate for comparison.
    let mut odometry = omni_core::Odometry::new(Pose::default(), 0.0);
    let harness = Harness::<N>::new(&s.robot.wiring)?;
    let mut self_test = if s.command.self_test { Some(crate::wiring::SelfTest::new(&model)?) } else { None };
    let mut wiring_report = None;
    let mut plant = Plant::new(model.plant);
    let h = s.sim.step;
    let dt = 1.0 / s.controller.rate_hz;
    let latency = s.controller.compute_latency;
    let ticks_total = (s.sim.duration / dt).round() as usize;
    let command_every = ((s.controller.rate_hz / s.controller.command_rate_hz).round() as usize).max(1);
    let delay = s.controller.sensor_delay;
    let mut rng = Pcg64::seed_from_u64(s.sim.seed);
    let mut gyro = s.sensors.gyro.enabled.then(|| Gyro::new(&s.sensors.gyro));
    let mut vision = PoseSensor::new(&s.sensors.pose);
    let mut seen: Option<PoseFrame> = None;
    let mut source = CommandSource::new(&s.command);
    let mut log = Log::with_capacity::<N>(ticks_total / s.sim.log_every as usize + 1);
    // Encoder readings are kept only as long as a delayed sample needs them.
    let keep = if delay > 0.0 { delay + dt } else { 0.0 };
    let mut rec = Between { readings: VecDeque::new(), keep, max_slip: SVector::zeros() };
    let mut last_ticks = plant.encoder_ticks();
    let mut duty = SVector::<f64, N>::zeros();
    let mut healthy_known = [true; N];
    let mut ideal = (Vector2::<f64>::zeros(), 0.0f64);
    let mut cmd = Command::body(Twist::zero());
    for tick in 0..ticks_total {
        let t = tick as f64 * dt;
        // Faults active now; the firmware is told of a failed motor only when announced.
        let mut wf = WheelFaults::<N>::default();
        for f in &s.faults {
            if active(f, FaultKind::MotorFailure, t) {
                wf.motor_failed[f.wheel] = true;
                if f.announce_after.is_some_and(|a| t >= f.start + a) {
                    healthy_known[f.wheel] = false;
                }
            }
            if active(f, FaultKind::LiftedWheel, t) {
                wf.lifted[f.wheel] = true;
            }
        }
        let mut mask = *controller.healthy();
        for (m, known) in mask.iter_mut().zip(healthy_known) {
            *m = *m && known;
        }
        if controller.healthy() != &mask {
            // Whether it is still omnidirectional is logged from every step's status.
            let _omnidirectional = controller.set_healthy(mask);
        }

        // The sample: encoder counts (optionally delayed) differenced over the period.
        let now = if delay > 0.0 {
            rec.readings.iter().rev().find(|r| r.0 <= t - delay + 1e-12).map_or(last_ticks, |r| r.1)
        } else {
            plant.encoder_ticks()
        };
        let mut wheel_sample = SVector::<f64, N>::zeros();
        for k in 0..N {
            let delta = counter_delta(now[k], last_ticks[k], s.motor.encoder_counter_bits);
            wheel_sample[k] = motor.wheel_speed_from_ticks(delta, dt);
        }
        last_ticks = now;
        let mut sample = harness.to_firmware(&wheel_sample);
        for f in &s.faults {
            if active(f, FaultKind::EncoderNoise, t) {
                let n = f.ticks as i32;
                let jitter = rng.random_range(-n..=n);
                sample[f.wheel] += motor.wheel_speed_from_ticks(jitter, dt);
            }
            if active(f, FaultKind::NanSample, t) {
                sample[f.wheel] = f64::NAN;
            }
            if active(f, FaultKind::DroppedSample, t) {
                sample = SVector::repeat(f64::NAN);
            }
        }
        let gyro_rate = gyro.as_mut().map(|g| g.read(plant.omega, dt, &mut rng));
        let fix = vision.poll(t, (plant.position.x, plant.position.y, plant.heading), &mut rng);
        if fix.is_some() {
            seen = fix;
        }

        // The wiring self-test first, when asked for: it drives the motors itself.
        let testing = self_test.as_ref().is_some_and(|w| !w.is_done());
        let test_volts = match &mut self_test {
            Some(w) if testing => {
                let pose = seen.map(|f| (f.x, f.y, f.heading));
                let v = w.step(&sample, gyro_rate, pose, dt);
                if w.is_done() {
                    wiring_report = w.report();
                }
                Some(v)
            }
            _ => None,
        };
        // Command (at the radio rate) and the control step.
        let fresh = tick % command_every == 0;
        if fresh {
            cmd = source.at(t, seen.as_ref());
        }
        let measurements = Measurements { wheel_speeds: sample, gyro_rate };
        let out = if testing {
            controller.step(None, &measurements, dt)
        } else {
            controller.step(fresh.then_some(cmd), &measurements, dt)
        };
        if sample.iter().all(|v| v.is_finite()) {
            odometry.update(&controller.robot().layout().twist(&sample), dt, None);
        }
        // The firmware's estimator beside the controller (as a firmware would run it), its
        // pose taken by the controller for field-relative commands.
        if let Some(est) = &mut estimator {
            let residual =
                if s.sensors.estimator.slip_weighting { *controller.slip_residual() } else { SVector::zeros() };
            est.update(&sample, &residual, gyro_rate, dt);
            if let (Some(f), true) = (fix, s.sensors.estimator.pose_fixes) {
                let pose = Pose { x: f.x, y: f.y, heading: f.heading };
                est.fuse_pose(&PoseFix {
                    pose,
                    age: t - f.captured,
                    position_std: pose_std.0,
                    heading_std: pose_std.1,
                });
            }
            let e = est.estimate();
            controller.set_pose_estimate(e.pose.x, e.pose.y, est.heading());
        }

        // The plant between two ticks: the previous output until the new one is computed.
        let truth_before = plant.body_twist();
        rec.max_slip.fill(0.0);
        integrate(&mut plant, &Input::Duty(harness.to_plant(&duty)), &wf, latency, h, &mut rec);
        match test_volts {
            Some(v) => duty.copy_from(&(v / motor.supply_voltage)),
            None => duty.copy_from(&out.duty),
        }
        integrate(&mut plant, &Input::Duty(harness.to_plant(&duty)), &wf, dt - latency, h, &mut rec);

        // The pose that following the commanded twist exactly would give.
        let body_cmd = match cmd.frame {
            Frame::Body => cmd.twist,
            Frame::Field => field_to_body(&cmd.twist, &Heading::from_angle(ideal.1)),
        };
        let (dx, dy, dth) = se2_displacement(&body_cmd, dt);
        let (sn, cs) = ideal.1.sin_cos();
        ideal.0 += Vector2::new(cs * dx - sn * dy, sn * dx + cs * dy);
        ideal.1 += dth;

        let done = plant.tipped.is_some();
        if tick % s.sim.log_every as usize == 0 || done {
            let cmd_body = match cmd.frame {
                Frame::Body => cmd.twist,
                Frame::Field => field_to_body(&cmd.twist, &Heading::from_angle(plant.heading)),
            };
            let cross_track = source.leg().map_or(f64::NAN, |(a, b)| {
                let ab = b - a;
                let ap = plant.position - a;
                if ab.norm() > 1e-9 { (ab.x * ap.y - ab.y * ap.x).abs() / ab.norm() } else { ap.norm() }
            });
            let odometry = odometry.pose();
            let (pose, std) = match &estimator {
                Some(est) => {
                    let e = est.estimate();
                    let c = e.pose_covariance;
                    (e.pose, (c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt()))
                }
                None => (out.status.pose, (f64::NAN, f64::NAN, f64::NAN)),
            };
            let motor_ok: [f64; N] = wf.motor_failed.map(|f| if f { 0.0 } else { 1.0 });
            let healthy: [f64; N] = controller.healthy().map(|h| if h { 1.0 } else { 0.0 });
            log.push(crate::log::Row {
                t: plant.time,
                position: plant.position,
                heading: plant.heading,
                truth: plant.body_twist(),
                truth_before,
                estimate: out.status.estimate,
                estimated_pose: (pose.x, pose.y, pose.heading),
                estimate_std: std,
                odometry_pose: (odometry.x, odometry.y, odometry.heading),
                pose_fix: fix.map_or((f64::NAN, f64::NAN, f64::NAN), |f| (f.x, f.y, f.heading)),
                pose_fix_age: fix.map_or(f64::NAN, |f| t - f.captured),
                gyro: gyro_rate.unwrap_or(f64::NAN),
                reference: out.status.reference,
                command: cmd_body,
                ideal_position: ideal.0,
                ideal_heading: ideal.1,
                cross_track,
                rim: plant.rim_speeds().as_slice(),
                measured: sample.as_slice(),
                slip: rec.max_slip.as_slice(),
                force_cmd: out.forces.as_slice(),
                force_contact: plant.contacts.forces.as_slice(),
                force_roller: plant.contacts.roller_forces.as_slice(),
                traction_limit: plant.contacts.limits.as_slice(),
                firmware_limit: controller.config().traction_limits.as_slice(),
                load: plant.contacts.loads.as_slice(),
                voltage: out.voltages.as_slice(),
                current: plant.mean_current.as_slice(),
                motor_ok: &motor_ok,
                healthy: &healthy,
                bus_voltage: plant.bus_voltage,
                bus_current: plant.bus_current,
                slip_threshold: threshold,
                solver_iterations: plant.iterations as f64,
                motor_monitor: out.status.motor.map_or((-1.0, f64::NAN, f64::NAN), |m| {
                    let (k, d) = m.suspect.map_or((-1.0, f64::NAN), |(k, d)| (k as f64, d));
                    (k, d, m.residual.norm())
                }),
                slip_level: out.status.slip.level,
                slip_flag: out.status.slip.slipping,
                slip_wheel: out.status.slip.wheel.map_or(-1.0, |w| w as f64),
                slip_truth: rec.max_slip.amax() > SLIP_TRUTH,
                acceleration_scale: out.status.acceleration_scale,
                faults: out.status.faults.bits(),
                omnidirectional: out.status.omnidirectional,
                energy: plant.energy.battery,
            });
        }
        if tick % PROGRESS_EVERY == 0 && progress(tick as f64 / ticks_total as f64).is_break() {
            return Err(SimError::Cancelled { at: plant.time });
        }
        if done {
            break;
        }
    }
    // The run is complete: a request to stop now changes nothing.
    let _ = progress(1.0);
    let mut summary = summarize(s, &log, &plant);
    if let Some(r) = wiring_report {
        summary.set_wiring(&r);
    }
    Ok(RunResult { log, summary })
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
