//! The wiring self-test as the simulated firmware runs it ([`SelfTest`], used by the run
//! loop), and its analysis from a log ([`analyse_log`], [`analyse_samples`]): the logged
//! measurements (what the firmware saw: the encoders' rim speeds, the gyro, the pose
//! sensor's frames) replayed through a fresh omni-core [`WiringTest`] built the same way, so
//! that the analysis of a self-test run's log gives the verdict the firmware gave, bit for
//! bit, and the same analysis serves a real robot's log.

use nalgebra::SVector;
use omni_core::Robot;
use omni_core::motor::VoltageModel;
use omni_core::wiring::{Wiring, WiringReport, WiringTest, WiringTestConfig};

use crate::SimError;
use crate::log::Log;
use crate::model::{Model, build};
use crate::samples::Samples;
use crate::scenario::Scenario;

/// The firmware's self-test of a model: omni-core's [`WiringTest`] with its settings for the
/// model's robot ([`WiringTestConfig::for_robot`]), and what its report needs.
#[derive(Clone, Debug)]
pub struct SelfTest<const N: usize> {
    test: WiringTest<f64, N>,
    robot: Robot<f64, N>,
    motors: [VoltageModel<f64>; N],
}

impl<const N: usize> SelfTest<N> {
    /// The test the firmware of `model` runs: pushes whose stall force is half the smallest
    /// traction limit the firmware has.
    ///
    /// # Errors
    /// [`SimError::Core`] (`command.self_test`) if the settings do not validate.
    pub fn new(model: &Model<N>) -> Result<Self, SimError> {
        let motors = model.config.motors.map(|m| m.voltage_model());
        let cfg = WiringTestConfig::for_robot(&model.robot, &motors, &model.config.traction_limits);
        let test = WiringTest::new(cfg).map_err(SimError::core("command.self_test"))?;
        Ok(Self { test, robot: model.robot.clone(), motors })
    }

    /// One firmware tick of `dt` s ([`WiringTest::step`]): the voltages to apply, V.
    pub fn step(
        &mut self,
        wheel_speeds: &SVector<f64, N>,
        gyro: Option<f64>,
        pose: Option<(f64, f64, f64)>,
        dt: f64,
    ) -> SVector<f64, N> {
        self.test.step(wheel_speeds, gyro, pose, dt)
    }

    /// True once every push is done.
    pub fn is_done(&self) -> bool {
        self.test.is_done()
    }

    /// The test's duration, s.
    pub fn duration(&self) -> f64 {
        self.test.duration()
    }

    /// The verdict once done (`None` before, or when a push measured nothing).
    pub fn report(&self) -> Option<WiringReport<f64>> {
        self.test.report(&self.robot, &self.motors)
    }
}

/// A wiring's name and the wheels it names (0-based): `("SwappedWheels", [0, 1])`.
pub fn fault_parts(w: Wiring) -> (&'static str, Vec<usize>) {
    match w {
        Wiring::Consistent => ("Consistent", vec![]),
        Wiring::InvertedMotor(k) => ("InvertedMotor", vec![k]),
        Wiring::InvertedEncoder(k) => ("InvertedEncoder", vec![k]),
        Wiring::InvertedMotorAndEncoder(k) => ("InvertedMotorAndEncoder", vec![k]),
        Wiring::SwappedWheels(i, j) => ("SwappedWheels", vec![i, j]),
        Wiring::SwappedMotors(i, j) => ("SwappedMotors", vec![i, j]),
        Wiring::SwappedEncoders(i, j) => ("SwappedEncoders", vec![i, j]),
    }
}

/// The report as one line of text, e.g. `SwappedWheels(0, 1) (runner-up Consistent, misfit
/// 0.012)` (the summary's `wiring`).
pub fn describe(r: &WiringReport<f64>) -> String {
    format!("{:?} (runner-up {:?}, misfit {:.3})", r.verdict, r.runner_up, r.misfit)
}

/// The self-test's verdict from the firmware's samples of a run of scenario `s`'s robot that
/// started with the self-test: the rows replayed, one firmware tick (`1 / controller.rate_hz`
/// s, the period the firmware counts the test's time in) each, the newest pose-sensor frame
/// of each row given as the firmware's pose, until the test is done.
///
/// # Errors
/// The scenario's error if its robot cannot be built; [`SimError::Invalid`] (`log`) when
/// the samples end before the test is done or a push measured nothing.
pub fn analyse_samples<const N: usize>(s: &Scenario, samples: &Samples<N>) -> Result<WiringReport<f64>, SimError> {
    let model = build::<N>(s)?;
    let mut test = SelfTest::new(&model)?;
    let dt = 1.0 / s.controller.rate_hz;
    for row in samples.rows() {
        let pose = row.fixes.last().map(|f| (f.pose.x, f.pose.y, f.pose.heading));
        test.step(row.wheel_speeds, Some(row.gyro).filter(|g| g.is_finite()), pose, dt);
        if test.is_done() {
            return test.report().ok_or_else(|| SimError::invalid("log", "a push of the self-test measured nothing"));
        }
    }
    Err(SimError::invalid(
        "log",
        format!(
            "the log ends before the wiring self-test is done ({} rows; the test lasts {:.2} s, {:.0} ticks)",
            samples.len(),
            test.duration(),
            (test.duration() / dt).ceil()
        ),
    ))
}

/// The self-test's verdict from the log of a run of `s` with `command.self_test`: what the
/// firmware saw ([`Samples::from_log`]) replayed by [`analyse_samples`]. Equal to the
/// verdict the run's firmware gave (its summary's `wiring`).
///
/// # Errors
/// [`SimError::Invalid`] (`command.self_test`) for a run without the self-test,
/// (`sim.log_every`) for a log that does not hold every tick, or [`analyse_samples`]'s.
pub fn analyse_log<const N: usize>(s: &Scenario, log: &Log) -> Result<WiringReport<f64>, SimError> {
    if !s.command.self_test {
        return Err(SimError::invalid(
            "command.self_test",
            "this run did not start with the wiring self-test (command.self_test = false)",
        ));
    }
    if s.sim.log_every != 1 {
        return Err(SimError::invalid(
            "sim.log_every",
            format!("the self-test's analysis needs a log of every tick, this run logged every {}", s.sim.log_every),
        ));
    }
    analyse_samples(s, &Samples::<N>::from_log(log)?)
}
