//! REACH's end-to-end tests as one binary (`cargo test -p reach-cli --test e2e`): each file is a
//! module, so the test build links once instead of once per file (issue 16's clean-build
//! budget). `estimator_alloc.rs` stays a binary of its own because it installs a counting global
//! allocator for the whole process. Modules run in parallel threads of one process, so each
//! writes under its own prefix in `CARGO_TARGET_TMPDIR`.

#[path = "support/cli.rs"]
mod cli;
#[path = "support/json_schema.rs"]
mod json_schema;

mod closed_pipes;
mod estimator_props;
mod input_forms;
mod inputs;
mod lab;
mod mcap_input;
mod progress;
mod reference_metrics;
mod refusals;
mod robots;
mod simulate;
mod stream;
mod stream_long;
mod stream_robust;
mod stream_sensors;
mod study;
mod study_kill;
mod tune;
