//! What a downstream firmware crate does with omni-core's `serde` and `defmt` features and
//! its own serde and nalgebra; it only has to build (for `thumbv6m-none-eabi` in CI).
#![no_std]

use nalgebra::Vector4;
use omni_core::{Command, Controller, ControllerConfig, Error, Faults, Measurements, Output, Twist};
use serde::{Deserialize, Serialize};

/// The user's own stored settings, with omni-core's configuration inside (serde derive of
/// the user's serde version must accept omni-core's impls).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Which robot this is.
    pub robot_id: u8,
    /// The controller's configuration (validated when it is deserialised).
    pub controller: ControllerConfig<f32, 4>,
}

/// The user's telemetry frame: omni-core's output in their own serde and defmt types.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, defmt::Format)]
pub struct Telemetry {
    /// Milliseconds since boot.
    pub time_ms: u32,
    /// The step's output.
    pub output: Output<f32, 4>,
    /// The command it answered.
    pub command: Option<Command<f32>>,
}

/// Errors and faults go to the defmt log as they are.
pub fn log_error(e: &Error, faults: Faults) {
    defmt::error!("omni-core: {} (faults {})", e, faults);
}

/// One control tick with the user's own nalgebra vectors: the types must be nalgebra's
/// that omni-core uses, so our nalgebra range must admit the user's.
pub fn tick(controller: &mut Controller<f32, 4>, speeds: Vector4<f32>, time_ms: u32) -> Telemetry {
    let command = Some(Command::body(Twist::new(1.0, 0.0, 0.0)));
    let output = controller.step(command, &Measurements { wheel_speeds: speeds, gyro_rate: None }, 0.001);
    defmt::trace!("status {}", output.status);
    Telemetry { time_ms, output, command }
}
