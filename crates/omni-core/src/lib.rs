//! # omni-core
//!
//! Kinematics, dynamics, slip detection and correction for robots with omnidirectional
//! (omni or mecanum) wheels, after R. Rojas and A. Gloye, "Omnidirectional control"
//! (the FU-Fighters RoboCup robots).
//!
//! `no_std`, no allocation, no `unsafe`, no panics; generic over the scalar (`f32`, `f64`)
//! and over the wheel count `N >= 3` (checked at compile time).
//!
//! ## Conventions
//!
//! | thing | convention |
//! | --- | --- |
//! | body frame | x forward, y left, z up (REP-103, WPILib); counter-clockwise is positive |
//! | twist | [`Twist`] `(vx, vy, omega)`: m/s, m/s, rad/s |
//! | wheel speed | rim speed `s_i` in m/s, positive when the wheel pushes the robot along its drive direction `d_i` |
//! | wheel force | traction force `f_i` in N along `d_i` |
//! | wheel order | as given; presets document theirs |
//! | angles | radians |
//!
//! The paper's frame is ours turned by +90 degrees (its y is forward): paper
//! `(vx_p, vy_p, R omega)` = our `(-vy, vx, R omega)`, a paper motor-axis angle `theta_p`
//! is our `theta_p - pi/2`.
//!
//! ```
//! use omni_core::{Layout, Twist};
//! let robot = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.08).unwrap();
//! let m = robot.wheel_speeds(&Twist::new(1.0, 0.0, 0.0)); // forward at 1 m/s
//! let c = 30f64.to_radians().cos();
//! assert!((m - nalgebra::Vector4::new(c, -c, -c, c)).norm() < 1e-12);
//! assert!(robot.slip_residual(&m).norm() < 1e-12);
//! ```
//!
//! ## Features
//!
//! | feature | what it does |
//! | --- | --- |
//! | `serde` | `Serialize` and `Deserialize` for every configuration ([`ControllerConfig`] and its parts), command, measurement, output and status type; deserialising a configuration validates it, so a stored configuration that is out of range fails to load |
//! | `defmt` | `defmt::Format` for [`Error`], [`Faults`], [`controller::Status`], [`Output`] and what they contain, for logging from firmware |
//! | `std` | nothing today: results and API are the same with and without it (the math comes from `libm` in every build, see [`real`]); kept for std-only conveniences to come |
//!
//! Without default features the crate needs neither `std` nor `alloc`; it is built in CI
//! for `thumbv6m-none-eabi` (Cortex-M0, no FPU), `thumbv7em-none-eabihf` (Cortex-M4F) and
//! `riscv32imc-unknown-none-elf`, with no features and with `serde` and `defmt`.
#![no_std]
#![cfg_attr(docsrs, feature(doc_cfg))]
// No unsafe code, except the one FPU instruction of `real::sqrt` on hard-float ARM targets.
#![cfg_attr(not(all(target_arch = "arm", target_abi = "eabihf")), forbid(unsafe_code))]
#![cfg_attr(all(target_arch = "arm", target_abi = "eabihf"), deny(unsafe_code))]
#![deny(missing_docs)]
// Firmware must not panic: no unwrap, no expect, no panic!, no indexing that could fail.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, clippy::unreachable)
)]

#[cfg(feature = "std")]
extern crate std;
pub mod allocation;
pub mod calibration;
mod capability;
pub mod controller;
pub mod dynamics;
pub mod envelope;
pub mod error;
pub mod estimation;
pub mod firmware;
pub mod layout;
pub mod limits;
pub mod motion;
pub mod motor;
pub mod motor_monitor;
pub mod observer;
pub mod odometry;
pub mod pid;
pub mod pinv;
pub mod planner;
pub mod presets;
pub mod profile;
pub mod real;
#[cfg(feature = "serde")]
mod serde_impls;
pub mod slip;
pub mod sym3;
pub mod traction;
pub mod wheel;
pub mod wiring;

pub use allocation::{AllocationMode, Allocator};
pub use controller::{
    Command, ControlMode, Controller, ControllerConfig, Faults, Frame, Measurements, Output, Plausibility,
};
pub use dynamics::Robot;
pub use error::Error;
pub use estimation::{EstimatorConfig, EstimatorSnapshot, PoseEstimator, PoseFix};
pub use firmware::Firmware;
pub use layout::Layout;
pub use limits::{MotionLimits, Priority, TwistLimiter};
pub use motion::{Acceleration, Twist};
pub use motor::DcMotor;
pub use motor_monitor::{MotorMonitor, MotorMonitorConfig};
pub use nalgebra;
pub use observer::{VelocityObserver, VelocityObserverConfig};
pub use odometry::{Odometry, Pose};
pub use pid::{Pid, PidConfig};
pub use real::Real;
#[cfg(feature = "serde")]
pub use serde_impls::UncheckedConfig;
pub use slip::{SlipConfig, SlipMonitor};
pub use wheel::Wheel;

// The README's example is compiled and run with the doc tests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
