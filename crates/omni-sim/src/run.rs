//! A scenario run: the loop that passes messages between the simulated robot's firmware
//! ([`crate::firmware`]: omni-core's controller and estimator, the code itself, at its own
//! rate behind a zero-order hold with a compute latency) and the world it runs in
//! ([`crate::world`]: the plant, the sensors, faults and the command source), and the log of
//! every signal. The robot's software sees only sensors; the truth is only logged.

use std::ops::ControlFlow;

use nalgebra::SVector;

use crate::error::SimError;
use crate::firmware::{SimFirmware, TickOutput};
use crate::log::Log;
use crate::model::{build, wheel_count};
use crate::scenario::Scenario;
use crate::summary::{Summary, summarize};
use crate::world::{Between, Sensed, World};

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

/// Ticks of history the simulated firmware's estimator keeps (see
/// [`crate::firmware::ESTIMATOR_HISTORY`]).
pub const ESTIMATOR_HISTORY: usize = crate::firmware::ESTIMATOR_HISTORY;

/// The loop: each tick the world senses, the firmware acts on what it sensed, the world
/// advances under the firmware's output, and the log records both sides.
fn run_n<const N: usize>(
    s: &Scenario,
    progress: &mut dyn FnMut(f64) -> ControlFlow<()>,
) -> Result<RunResult, SimError> {
    let model = build::<N>(s)?;
    let mut firmware = SimFirmware::<N>::new(s, &model)?;
    let mut world = World::<N>::new(s, &model)?;
    let dt = 1.0 / s.controller.rate_hz;
    let ticks_total = (s.sim.duration / dt).round() as usize;
    let mut log = Log::with_capacity::<N>(ticks_total / s.sim.log_every as usize + 1);
    let mut recorder = Recorder::new(&model);
    let mut duty = SVector::<f64, N>::zeros();
    for tick in 0..ticks_total {
        let sensed = world.sense(tick, tick as f64 * dt, dt);
        let output = firmware.tick(&sensed, dt);
        let between = world.advance(&duty, &output.duty, dt);
        duty = output.duty;
        recorder.observe(&firmware, &sensed, dt);
        let done = world.plant.tipped.is_some();
        if tick % s.sim.log_every as usize == 0 || done {
            recorder.record(&mut log, &world, &firmware, &sensed, &output, &between);
        }
        if tick % PROGRESS_EVERY == 0 && progress(tick as f64 / ticks_total as f64).is_break() {
            return Err(SimError::Cancelled { at: world.plant.time });
        }
        if done {
            break;
        }
    }
    // The run is complete: a request to stop now changes nothing.
    let _ = progress(1.0);
    let mut summary = summarize(s, &log, &world.plant);
    if let Some(r) = &firmware.wiring_report {
        summary.set_wiring(r);
    }
    Ok(RunResult { log, summary })
}

/// What the log needs beyond the two sides' own state: plain wheel odometry (`D+ m`, exact
/// SE(2)) logged beside the estimate for comparison, and the firmware's slip threshold.
struct Recorder {
    odometry: omni_core::Odometry<f64>,
    threshold: f64,
}

impl Recorder {
    fn new<const N: usize>(model: &crate::model::Model<N>) -> Self {
        Self { odometry: omni_core::Odometry::at_origin(0.0), threshold: model.config.slip.threshold }
    }

    /// Integrates the plain odometry over a finite sample.
    fn observe<const N: usize>(&mut self, firmware: &SimFirmware<N>, sensed: &Sensed<N>, dt: f64) {
        let sample = &sensed.wheel_speeds;
        if sample.iter().all(|v| v.is_finite()) {
            self.odometry.update(&firmware.controller().robot().layout().twist(sample), dt, None);
        }
    }

    /// Appends this tick's row to `log`.
    fn record<const N: usize>(
        &self,
        log: &mut Log,
        world: &World<'_, N>,
        firmware: &SimFirmware<N>,
        sensed: &Sensed<N>,
        output: &TickOutput<N>,
        between: &Between<N>,
    ) {
        let (plant, out, controller) = (&world.plant, &output.out, firmware.controller());
        let odometry = self.odometry.pose();
        let (pose, std) = match firmware.core.estimator() {
            Some(est) => {
                let e = est.estimate();
                let c = e.pose_covariance;
                (e.pose, (c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt()))
            }
            None => (out.status.pose, (f64::NAN, f64::NAN, f64::NAN)),
        };
        let fix = sensed.fix;
        let motor_ok: [f64; N] = world.faults.motor_failed.map(|f| if f { 0.0 } else { 1.0 });
        let healthy: [f64; N] = controller.healthy().map(|h| if h { 1.0 } else { 0.0 });
        log.push(crate::log::Row {
            t: plant.time,
            position: plant.position,
            heading: plant.heading,
            truth: plant.body_twist(),
            truth_before: between.truth_before,
            estimate: out.status.estimate,
            estimated_pose: (pose.x, pose.y, pose.heading),
            estimate_std: std,
            odometry_pose: (odometry.x, odometry.y, odometry.heading),
            pose_fix: fix.map_or((f64::NAN, f64::NAN, f64::NAN), |f| (f.x, f.y, f.heading)),
            pose_fix_age: fix.map_or(f64::NAN, |f| sensed.t - f.captured),
            gyro: sensed.gyro.unwrap_or(f64::NAN),
            reference: out.status.reference,
            command: world.command_in_body(),
            ideal_position: world.ideal.0,
            ideal_heading: world.ideal.1,
            cross_track: world.cross_track(),
            rim: plant.rim_speeds().as_slice(),
            measured: sensed.wheel_speeds.as_slice(),
            slip: between.max_slip.as_slice(),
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
            slip_threshold: self.threshold,
            solver_iterations: plant.iterations as f64,
            pitch: plant.pitch.map_or(0.0, |p| p.angle),
            motor_monitor: out.status.motor.map_or((-1.0, f64::NAN, f64::NAN), |m| {
                let (k, d) = m.suspect.map_or((-1.0, f64::NAN), |(k, d)| (k as f64, d));
                (k, d, m.residual.norm())
            }),
            slip_level: out.status.slip.level,
            slip_flag: out.status.slip.slipping,
            slip_wheel: out.status.slip.wheel.map_or(-1.0, |w| w as f64),
            slip_truth: between.max_slip.amax() > SLIP_TRUTH,
            acceleration_scale: out.status.acceleration_scale,
            faults: out.status.faults.bits(),
            omnidirectional: out.status.omnidirectional,
            energy: plant.energy.battery,
        });
    }
}
