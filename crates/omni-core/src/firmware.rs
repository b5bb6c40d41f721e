//! Everything a robot's firmware runs each tick, as one value: the control step and the pose
//! estimator beside it, fed by the same sample.
//!
//! ```text
//! radio (command, late pose fixes) --+
//! encoders, gyro --------------------+--> Controller::step --> volts / duty --> drivers
//!                                    |         | slip residual
//!                                    +--> PoseEstimator --> pose for field-relative commands
//! ```
//!
//! The simulator runs exactly this (`omni-sim`'s loop passes messages between a `Firmware`
//! and the world it drives), and the Cortex-M4F program times it, so what is simulated is
//! what is budgeted.

use nalgebra::SVector;

use crate::controller::{Command, Controller, Measurements, Output};
use crate::estimation::{PoseEstimator, PoseFix};
use crate::real::Real;

/// What arrives in one tick: the radio's command (when one arrived), the sensors' sample,
/// and a pose fix from an external sensor with its age (when one arrived).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inputs<T: Real, const N: usize> {
    /// A new command, if one arrived this tick.
    pub command: Option<Command<T>>,
    /// The encoders' rim speeds and the gyro.
    pub measurements: Measurements<T, N>,
    /// A pose fix (camera, motion capture), if one arrived this tick.
    pub fix: Option<PoseFix<T>>,
}

/// The firmware of one robot: a [`Controller`] and, optionally, a [`PoseEstimator`] whose
/// pose the controller takes for field-relative commands (else it uses its own odometry).
#[derive(Clone, Debug)]
pub struct Firmware<T: Real, const N: usize, const H: usize> {
    controller: Controller<T, N>,
    estimator: Option<PoseEstimator<T, N, H>>,
    slip_weighting: bool,
}

impl<T: Real, const N: usize, const H: usize> Firmware<T, N, H> {
    /// The firmware of `controller` and `estimator`. With `slip_weighting` the estimator
    /// weighs each wheel by the slip the controller's residual gives it; without, it trusts
    /// every wheel alike (the plain projection).
    pub fn new(controller: Controller<T, N>, estimator: Option<PoseEstimator<T, N, H>>, slip_weighting: bool) -> Self {
        Self { controller, estimator, slip_weighting }
    }

    /// One tick of `dt` s: the control step on this tick's sample and command, then the
    /// estimator on the same sample (and the fix), whose pose the next field-relative command
    /// is turned by. Allocates nothing and never panics (as its parts).
    #[must_use = "the output holds the motor voltages and PWM duty cycles for this tick"]
    pub fn tick(&mut self, inputs: &Inputs<T, N>, dt: T) -> Output<T, N> {
        let out = self.controller.step(inputs.command, &inputs.measurements, dt);
        if let Some(estimator) = &mut self.estimator {
            let residual = if self.slip_weighting { *self.controller.slip_residual() } else { SVector::zeros() };
            let m = &inputs.measurements;
            estimator.update(&m.wheel_speeds, &residual, m.gyro_rate, dt);
            if let Some(fix) = &inputs.fix {
                estimator.fuse_pose(fix);
            }
            let (x, _) = estimator.state();
            // A non-finite estimate (refused) leaves the controller on its own odometry.
            self.controller.set_pose_estimate(x[0], x[1], estimator.heading()).ok();
        }
        out
    }

    /// The controller.
    pub fn controller(&self) -> &Controller<T, N> {
        &self.controller
    }

    /// The controller, to change what the application may change between ticks (the
    /// healthy-motor mask, the pose).
    pub fn controller_mut(&mut self) -> &mut Controller<T, N> {
        &mut self.controller
    }

    /// The estimator, when the firmware runs one.
    pub fn estimator(&self) -> Option<&PoseEstimator<T, N, H>> {
        self.estimator.as_ref()
    }
}
