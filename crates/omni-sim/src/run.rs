//! A scenario run: the plant, omni-core's controller (the firmware code itself) at its own
//! rate behind a zero-order hold with a compute latency, the sensors (encoders with an
//! optional delay, a gyro, the pose sensor), faults, the command source, and a log of every
//! signal. The robot's software sees only sensors; the truth is only logged.

use std::collections::VecDeque;

use nalgebra::{SVector, Vector2};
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

fn active(f: &FaultSpec, kind: FaultKind, t: f64) -> bool {
    f.kind == kind && t >= f.start && f.end.is_none_or(|e| t < e)
}

fn run_n<const N: usize>(s: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<RunResult, SimError> {
    let model = build::<N>(s)?;
    let motor = model.config.motors[0];
    let threshold = model.config.slip.threshold;
    let mut controller = Controller::new(model.robot.clone(), model.config).map_err(SimError::core("controller"))?;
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
        let mut sample = SVector::<f64, N>::zeros();
        for k in 0..N {
            let delta = (now[k] - last_ticks[k]).clamp(i32::MIN as i64, i32::MAX as i64) as i32;
            sample[k] = motor.wheel_speed_from_ticks(delta, dt);
        }
        last_ticks = now;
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

        // Command (at the radio rate) and the control step.
        let fresh = tick % command_every == 0;
        if fresh {
            cmd = source.at(t, seen.as_ref());
        }
        let out = controller.step(fresh.then_some(cmd), &Measurements { wheel_speeds: sample, gyro_rate }, dt);

        // The plant between two ticks: the previous output until the new one is computed.
        let truth_before = plant.body_twist();
        rec.max_slip.fill(0.0);
        integrate(&mut plant, &Input::Duty(duty), &wf, latency, h, &mut rec);
        duty.copy_from(&out.duty);
        integrate(&mut plant, &Input::Duty(duty), &wf, dt - latency, h, &mut rec);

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
            let pose = out.status.pose;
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
                pose_fix: fix.map_or((f64::NAN, f64::NAN, f64::NAN), |f| (f.x, f.y, f.heading)),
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
        if tick % 1000 == 0 {
            progress(tick as f64 / ticks_total as f64);
        }
        if done {
            break;
        }
    }
    progress(1.0);
    let summary = summarize(s, &log, &plant);
    Ok(RunResult { log, summary })
}
