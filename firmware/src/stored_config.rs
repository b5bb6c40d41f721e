//! A controller configuration stored as bytes in flash and read back, as firmware keeps its
//! tuning: omni-core's feature `serde` with postcard (no_std, no allocation). `build.rs`
//! serialises the preset configuration on the host, as a configuration tool would; the
//! bytes are linked into flash (`STORED`), and this program deserialises them, checks them
//! field by field against the preset computed here on the target, and builds a controller
//! from them. A copy with a negative wheel-speed limit must be refused on load, because
//! deserialising validates; read as an `UncheckedConfig` and validated after, the refusal
//! names the field (postcard's own errors carry no message). The firmware only reads (postcard's serialiser keeps bounds
//! checks, that is, panic paths, that a reader does not need).

use cortex_m_semihosting::hprintln;
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{Controller, ControllerConfig, Error, UncheckedConfig};

/// The stored configuration, in flash.
static STORED: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/config.postcard"));
/// The same with `limits.max_wheel_speed` negated.
static STORED_OUT_OF_RANGE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/config-out-of-range.postcard"));

/// Runs the checks; returns the number that failed.
pub fn run() -> u32 {
    match check() {
        Ok(()) => {
            hprintln!(
                "stored configuration: {} bytes of postcard written on the host, read from flash equal to the \
                 preset computed here, accepted by Controller::new; an out-of-range copy refused on load, \
                 naming limits.max_wheel_speed",
                STORED.len()
            );
            0
        }
        Err(e) => {
            hprintln!("  FAIL stored configuration: {}", e);
            1
        }
    }
}

fn check() -> Result<(), &'static str> {
    let robot = small_size_robot::<f32>().map_err(|_| "robot")?;
    let preset = small_size_controller(&robot).map_err(|_| "config")?;
    let stored: ControllerConfig<f32, 4> = postcard::from_bytes(STORED).map_err(|_| "deserialise")?;
    if stored != preset {
        return Err("the configuration read back differs from the preset");
    }
    Controller::new(robot, stored).map_err(|_| "Controller::new refused the stored configuration")?;
    if postcard::from_bytes::<ControllerConfig<f32, 4>>(STORED_OUT_OF_RANGE).is_ok() {
        return Err("an out-of-range configuration was accepted on load");
    }
    let unchecked: UncheckedConfig<f32, 4> = postcard::from_bytes(STORED_OUT_OF_RANGE).map_err(|_| "unchecked")?;
    match unchecked.validate() {
        Err(Error::NonPositive { what: "limits.max_wheel_speed", wheel: None }) => {}
        _ => return Err("the out-of-range configuration's error does not name limits.max_wheel_speed"),
    }
    Ok(())
}
