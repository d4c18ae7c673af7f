//! REACH: the FEM state of an eel augmented with actuator health, estimated by a sigma-point
//! filter, and the `reach` command's building blocks.
//!
//! Data flows one way: this crate uses `assrsim` (the simulator) and `reach-filter` (the
//! filter); neither knows about the other.

#![forbid(unsafe_code)]

pub mod alarm;
pub mod calibrate;
pub mod estimator;
pub mod lab;
pub mod metrics;
pub mod output;
pub mod recovery;
pub mod replay;
pub mod report;
pub mod run;
pub mod scenario;
pub mod stream;
pub mod study;
pub mod trial;
pub mod tune;
