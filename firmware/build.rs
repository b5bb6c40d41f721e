//! Puts memory.x where cortex-m-rt's link.x finds it, and writes the stored configuration
//! that src/stored_config.rs reads from flash: the preset controller configuration as
//! postcard bytes, serialised here on the host as a configuration tool would write it to the
//! robot, and a copy with an out-of-range value that the firmware must refuse to load.
use std::{env, fs, path::PathBuf};

use omni_core::presets::{small_size_controller, small_size_robot};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");

    let robot = small_size_robot::<f32>().expect("the preset robot is valid");
    let config = small_size_controller(&robot).expect("the preset configuration is valid");
    let bytes = postcard::to_allocvec(&config).expect("the configuration serialises");
    fs::write(out.join("config.postcard"), bytes).expect("OUT_DIR is writable");
    let mut bad = config;
    bad.limits.max_wheel_speed = -bad.limits.max_wheel_speed;
    let bytes = postcard::to_allocvec(&bad).expect("the configuration serialises");
    fs::write(out.join("config-out-of-range.postcard"), bytes).expect("OUT_DIR is writable");
    println!("cargo:rerun-if-changed=build.rs");
}
