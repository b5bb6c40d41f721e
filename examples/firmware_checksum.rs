//! The firmware's checksum (`firmware/src/checksum.rs`) computed on the host, with `std`
//! and nalgebra's `std` feature as the simulator builds omni-core. `scripts/test-all`
//! compares these lines with what the Cortex-M4F and Cortex-M0 programs print under QEMU:
//! the f32 (and f64) results are bit-identical on the host and on no_std targets.
//!
//!     cargo run --example firmware_checksum

#[path = "../firmware/src/checksum.rs"]
mod checksum;

fn main() {
    println!("checksum f32 {:#010x}", checksum::checksum::<f32>());
    println!("checksum f64 {:#010x}", checksum::checksum::<f64>());
}
