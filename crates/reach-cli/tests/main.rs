//! reach-cli's output and command tests as one binary: each file is a module, so the test build
//! links once instead of once per file. The end-to-end tests are the `e2e` binary (tests/main.rs
//! at the workspace root).

#[path = "../../../tests/support/json_schema.rs"]
mod json_schema;

mod noise_presets;
mod observability_cli;
mod output_atomic;
mod output_mcap;
mod output_mcap_python;
mod output_mcap_scene;
mod output_plot;
