//! A controller configuration stored as bytes and read back, as firmware keeps its tuning
//! in flash: omni-core's feature `serde` with postcard (no_std, no allocation). The preset
//! configuration is written into a byte buffer, read back, compared field by field with
//! the original and used to build a controller; an out-of-range copy (a negative
//! wheel-speed limit) must be refused on load, because deserialising validates.

use cortex_m_semihosting::hprintln;
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{Controller, ControllerConfig};

/// Room for one stored configuration (the four-wheel preset takes about 250 bytes).
const PAGE: usize = 1024;

/// Runs the checks; returns the number that failed.
pub fn run() -> u32 {
    match check() {
        Ok(len) => {
            hprintln!(
                "stored configuration: {} bytes of postcard, read back equal, accepted by Controller::new; \
                 an out-of-range copy refused on load",
                len
            );
            0
        }
        Err(e) => {
            hprintln!("  FAIL stored configuration: {}", e);
            1
        }
    }
}

fn check() -> Result<usize, &'static str> {
    let robot = small_size_robot::<f32>().map_err(|_| "robot")?;
    let config = small_size_controller(&robot).map_err(|_| "config")?;
    let mut page = [0xFFu8; PAGE]; // erased flash reads as 0xFF
    let len = postcard::to_slice(&config, &mut page).map_err(|_| "serialise")?.len();
    let back: ControllerConfig<f32, 4> =
        postcard::from_bytes(page.get(..len).ok_or("length")?).map_err(|_| "deserialise")?;
    if back != config {
        return Err("the configuration read back differs");
    }
    Controller::new(robot, back).map_err(|_| "Controller::new refused the stored configuration")?;
    let mut bad = config;
    bad.limits.max_wheel_speed = -bad.limits.max_wheel_speed;
    let bad_len = postcard::to_slice(&bad, &mut page).map_err(|_| "serialise")?.len();
    if postcard::from_bytes::<ControllerConfig<f32, 4>>(page.get(..bad_len).ok_or("length")?).is_ok() {
        return Err("an out-of-range configuration was accepted on load");
    }
    Ok(len)
}
