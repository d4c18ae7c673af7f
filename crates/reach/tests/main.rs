//! The crate's integration tests as one binary: each file is a module, so the test build links
//! once instead of once per file.

mod estimator;
mod noise;
mod observability;
