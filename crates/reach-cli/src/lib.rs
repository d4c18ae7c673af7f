//! The `reach` command's building blocks: scenario TOML resolved into the typed configuration
//! of [`reach::Estimator`], the file formats (trial logs, calibration, stiffness, CSV, MCAP,
//! SVG), and the front ends that drive the one estimator.
//!
//! # Modules
//! | module | owns |
//! | --- | --- |
//! | [`scenario`] | scenario TOML → [`reach::EstimatorConfig`] and [`reach::SimulationConfig`] |
//! | [`sections`] | the `[alarm]`, `[divergence]`, `[health_change]` and `[health_noise]` sections as written |
//! | [`run`] | `reach simulate`: a scenario handed to [`reach::simulate`] |
//! | [`log_input`] | what replay and stream share: lab options, scenario for a log, row → measurement |
//! | [`replay`] | `reach replay`: a log read whole, one `push` per row |
//! | [`stream`] | `reach stream`: a log read row by row, one `push` per row, latency |
//! | [`trial`] | the trial-log CSV format |
//! | [`row_times`] | a whole log's times held to the estimator's longest gap: a lone outlier is a bad row, a jump an error |
//! | [`samples`] | any log as the estimator's samples; which reader a file needs |
//! | [`mcap_in`] | MCAP input: REACH recordings and ROS 2 bags (CDR) |
//! | [`geodetic`] | GNSS fixes (latitude, longitude) in the fish's world frame (`[log] gps_origin`) |
//! | [`gps_frame`] | the warning for a log whose GPS fixes start away from the fish's origin (replay, stream) |
//! | [`calibrate`] | bend-sensor calibration (markers CSV, quadratic fit, TOML) |
//! | [`lab`] | the laboratory fish: embedded scenario, synthetic trials, stiffness fit and TOML |
//! | [`study`] | the paper's studies, sharded and resumable |
//! | [`tune`] | the noise search of `reach tune` |
//! | [`observability`] | `reach observability`: placements ranked by the Cramér–Rao bound on health |
//! | [`report`] | the run outputs (CSV, `summary.json`, MCAP, SVG) |
//! | [`output`] | atomic files, the MCAP recorder, the SVG plots |
//! | [`progress`] | the progress bars of the long commands (stderr, terminals only) |
//! | [`terminal`] | text for stderr: control characters of user text escaped |
//!
//! Data flows one way: this crate uses `reach` (and through it `assrsim` and `reach-filter`).

#![forbid(unsafe_code)]

/// `eprintln!` through [`terminal::eprint_line`]: a failed write dropped (std's panics on a
/// pipe whose reader has gone, exit 101) and control characters from user text escaped.
macro_rules! eprintln {
    ($($arg:tt)*) => {
        $crate::terminal::eprint_line(format_args!($($arg)*))
    };
}

pub mod calibrate;
pub mod geodetic;
pub mod gps_frame;
pub mod lab;
pub mod log_input;
pub mod mcap_in;
pub mod observability;
pub mod output;
pub mod progress;
pub mod replay;
pub mod report;
pub mod row_times;
pub mod run;
pub mod samples;
pub mod scenario;
pub mod sections;
pub mod stream;
pub mod study;
pub mod terminal;
pub mod trial;
pub mod tune;

/// This build: the package version and the git commit it was built from (`build.rs`), for
/// example `0.1.0 (3e908b7c2a41)`; `unknown` in place of the commit outside a git checkout.
/// `reach --version` prints it, and a study records it in `study.json` (`reach_build`) so that
/// shards and resumed runs of two builds are not mixed.
pub const BUILD: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("REACH_BUILD"), ")");
