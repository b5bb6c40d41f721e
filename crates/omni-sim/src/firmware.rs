//! The simulated robot's firmware: omni-core's [`Firmware`] (the controller and the pose
//! estimator, the code the Cortex-M4F program times), the wiring self-test when the scenario
//! asks for it, and what a motor driver's fault line tells it. It sees only what the world's
//! sensors and radio deliver ([`Sensed`]).

use nalgebra::SVector;
use omni_core::estimation::{EstimatorConfig, PoseEstimator};
use omni_core::firmware::{Firmware, Inputs};
use omni_core::odometry::Pose;
use omni_core::wiring::WiringReport;
use omni_core::{Controller, Measurements, Output};

use crate::error::SimError;
use crate::model::Model;
use crate::scenario::Scenario;
use crate::wiring::SelfTest;
use crate::world::Sensed;

/// Ticks of history the simulated firmware's estimator keeps for late pose fixes: a fix
/// older than this is refused, so scenario validation bounds the pose sensor's latency by it
/// (`crate::model`).
pub const ESTIMATOR_HISTORY: usize = 512;

/// The firmware of a simulated robot.
#[derive(Clone, Debug)]
pub struct SimFirmware<const N: usize> {
    /// omni-core's firmware.
    pub core: Firmware<f64, N, ESTIMATOR_HISTORY>,
    self_test: Option<SelfTest<N>>,
    /// The self-test's verdict, once it is done.
    pub wiring_report: Option<WiringReport<f64>>,
    supply: f64,
}

/// What the firmware puts out in one tick.
#[derive(Clone, Copy, Debug)]
pub struct TickOutput<const N: usize> {
    /// The control step's output (during the self-test: the step run without a command).
    pub out: Output<f64, N>,
    /// The duty cycles sent to the drivers (the firmware's channels).
    pub duty: SVector<f64, N>,
}

impl<const N: usize> SimFirmware<N> {
    /// The firmware of scenario `s` for the robot of `model`.
    ///
    /// # Errors
    ///
    /// [`SimError::Core`] when omni-core rejects the controller, the estimator or the
    /// self-test built from the scenario.
    pub fn new(s: &Scenario, model: &Model<N>) -> Result<Self, SimError> {
        let controller = Controller::new(model.robot.clone(), model.config).map_err(SimError::core("controller"))?;
        let estimator = if s.sensors.estimator.enabled {
            let e = PoseEstimator::new(model.robot.layout(), EstimatorConfig::default(), Pose::default(), 1e-3, 1e-3)
                .map_err(SimError::core("sensors.estimator"))?;
            Some(e)
        } else {
            None
        };
        Ok(Self {
            core: Firmware::new(controller, estimator, s.sensors.estimator.slip_weighting),
            self_test: if s.command.self_test { Some(SelfTest::new(model)?) } else { None },
            wiring_report: None,
            supply: s.motor.supply_voltage,
        })
    }

    /// The controller.
    pub fn controller(&self) -> &Controller<f64, N> {
        self.core.controller()
    }

    /// One tick of `dt` s on what the world delivered.
    pub fn tick(&mut self, sensed: &Sensed<N>, dt: f64) -> TickOutput<N> {
        // A motor a driver reported failed is dropped from the allocation.
        let controller = self.core.controller_mut();
        let mut mask = *controller.healthy();
        for (m, failed) in mask.iter_mut().zip(sensed.reported_failed) {
            *m = *m && !failed;
        }
        if controller.healthy() != &mask {
            // Whether it is still omnidirectional is logged from every step's status.
            let _omnidirectional = controller.set_healthy(mask);
        }
        // The wiring self-test first, when asked for: it drives the motors itself.
        let test_volts = match &mut self.self_test {
            Some(w) if !w.is_done() => {
                let pose = sensed.seen.map(|f| (f.x, f.y, f.heading));
                let v = w.step(&sensed.wheel_speeds, sensed.gyro, pose, dt);
                if w.is_done() {
                    self.wiring_report = w.report();
                }
                Some(v)
            }
            _ => None,
        };
        let inputs = Inputs {
            command: if test_volts.is_some() { None } else { sensed.command },
            measurements: Measurements { wheel_speeds: sensed.wheel_speeds, gyro_rate: sensed.gyro },
            fix: sensed.pose_fix,
        };
        let out = self.core.tick(&inputs, dt);
        let duty = test_volts.map_or(out.duty, |v| v / self.supply);
        TickOutput { out, duty }
    }
}
