//! The crate's integration tests as one binary: each file is a module, so the test build links
//! once instead of once per file (issue 16's clean-build budget). `alloc.rs` stays a binary of
//! its own because it installs a counting global allocator for the whole process.

mod common;

mod atomic;
mod batch;
mod bearing;
mod closure;
mod consistency;
mod custom_sigma;
mod filterpy;
mod linear;
mod low_rank;
mod nonlinear;
mod robustness;
mod sqrt_form;
