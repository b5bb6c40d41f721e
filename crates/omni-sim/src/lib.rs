//! # omni-sim
//!
//! A planar simulator of robots with omnidirectional wheels: rigid body, brushed DC motors
//! with gearboxes, regularised Coulomb traction with load transfer and wheel lift, roller
//! friction, integer encoders, and scheduled faults. It runs omni-core's controller — the
//! firmware code itself — at its own rate behind a zero-order hold.
//!
//! ```no_run
//! let scenario = omni_sim::Scenario::demo();
//! let result = omni_sim::run(&scenario, &mut |_| {}).unwrap();
//! print!("{}", result.summary.table());
//! ```
#![forbid(unsafe_code)]

pub mod experiments;
pub mod figures;
pub mod log;
pub mod mcap_export;
pub mod plant;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod summary;

pub use scenario::Scenario;
pub use sim::{RunResult, run};
pub use summary::Summary;
