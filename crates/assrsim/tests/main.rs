//! The crate's integration tests as one binary: each file is a module, so the test build links
//! once instead of once per file. `alloc.rs` stays a binary of its own because it installs a
//! counting global allocator for the whole process.

mod common;

mod api;
mod batch;
mod dynamics;
mod end_mass;
mod implicit;
mod labfish;
mod spec_reference;
mod structure;
mod trajectory;
