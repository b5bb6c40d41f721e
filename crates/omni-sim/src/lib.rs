//! # omni-sim
//!
//! A planar simulator of robots with omnidirectional wheels: rigid body, brushed DC motors
//! with gearboxes, one friction cone per contact solved implicitly with the velocities it
//! produces, free rollers with bearing friction, load transfer, wheel lift and tip-over, a
//! battery that sags, integer encoders, a gyro and a pose sensor, and scheduled faults. It
//! runs omni-core's controller — the firmware code itself — at its own rate behind a
//! zero-order hold; the robot's software sees only its sensors. Every run can be watched:
//! `report.html` (a self-contained replay) and an MCAP file for Foxglove.
//!
//! ```no_run
//! let scenario = omni_sim::Scenario::demo();
//! let result = omni_sim::run(&scenario, &mut |_| {}).unwrap();
//! print!("{}", result.summary.table());
//! ```
#![forbid(unsafe_code)]
#![cfg_attr(docsrs, feature(doc_cfg))]

pub mod calibrate;
pub mod command;
pub mod error;
pub mod experiments;
pub mod figures;
pub mod firmware;
pub mod log;
pub mod mcap_export;
pub mod model;
pub mod plant;
pub mod report;
pub mod run;
pub mod samples;
pub mod scenario;
pub mod sensors;
pub mod sequence;
pub mod summary;
pub mod tables;
pub mod wiring;
pub mod world;

pub use error::SimError;
pub use run::{RunResult, run};
pub use scenario::Scenario;
pub use summary::Summary;

// The README's example is compiled and run with the doc tests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
