//! The paper's studies (`docs/design/experiment.md`, "Studies"): which sensor type, how many sensors and
//! where, which gait, how consistent — as deterministic sets of runs that can be sharded across
//! machines, resumed after an interruption, and merged.
//!
//! A study directory holds `study.json` (what was planned), `runs/<id>.csv` (one finished run
//! each, written atomically, so a resumed study skips what is done) and, once every run is
//! present, `runs.csv`, `summary.md` and the figures. These are the same bytes for the same plan
//! and seed; wall-clock figures (`runs/<id>.timing.csv`, `timing.md`) are kept only when asked.
//!
//! # Modules
//! - `plan`: the runs a study plans; `manifest`: `study.json`; `files`: a run's row and series.
//! - `dir`: a study directory checked before any run; `runs`: running and resuming a study.
//! - `merge`: shards merged and a complete study finished; `summary`: its tables and figures.

use std::path::PathBuf;

use assrsim::SensorKind;
use serde::{Deserialize, Serialize};

use crate::output::OutputError;
use crate::run;
use crate::scenario::Scenario;

mod dir;
mod files;
mod manifest;
mod merge;
mod plan;
mod runs;
mod summary;

use dir::*;
use files::*;
use manifest::*;
use merge::*;
use plan::*;
use runs::*;
use summary::*;

pub use manifest::StudyManifest;
pub use merge::merge;
pub(crate) use plan::base_noise;
pub use plan::{
    MAX_PLACEMENT_RUNS, combinations, failure_time, placement_label, plan, resolution_warnings,
};
pub use runs::run_study;

/// A study failure.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// Writing or reading a study file failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A run failed.
    #[error("run {id}: {source}")]
    Run {
        /// Run id.
        id: String,
        /// Underlying failure.
        source: run::RunError,
    },
    /// A study directory is inconsistent (missing `study.json`, different plans, bad row).
    #[error("{path}: {message}")]
    Invalid {
        /// The offending file or directory.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// A planned run's configuration is refused (checked before anything is written).
    #[error("run {id}: {source}")]
    Config {
        /// Run id.
        id: String,
        /// What is wrong.
        source: reach::ConfigError,
    },
    /// The Cramér–Rao bound of the placements could not be computed.
    #[error("the placements' health bound: {0}")]
    Bound(#[from] reach::observability::ObservabilityError),
}

/// Which study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "study")]
pub enum StudyKind {
    /// GPS, IMU and bend sensor (one on every actuator), each actuator failing in turn.
    Sensors,
    /// Every placement of 1..4 sensors of one kind, each actuator failing in turn.
    Placement {
        /// `imu` or `bend`.
        sensor: SensorKind,
    },
    /// Three gaits, bend sensors on all actuators, five seeds each.
    Gaits,
    /// Windowed NIS against its bounds for each sensor type.
    Consistency,
}

impl StudyKind {
    /// Short name used in `runs.csv` and file names.
    pub fn name(&self) -> String {
        match self {
            StudyKind::Sensors => "sensors".into(),
            StudyKind::Placement { sensor } => format!("placement-{}", sensor_name(*sensor)),
            StudyKind::Gaits => "gaits".into(),
            StudyKind::Consistency => "consistency".into(),
        }
    }

    fn keeps_series(&self) -> bool {
        !matches!(self, StudyKind::Placement { .. })
    }
}

/// `gps`, `imu` or `bend`.
pub fn sensor_name(k: SensorKind) -> &'static str {
    match k {
        SensorKind::Gps => "gps",
        SensorKind::Imu => "imu",
        SensorKind::Bend => "bend",
    }
}

/// One planned run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Position in the plan (fixes the output order and the shard).
    pub index: usize,
    /// Stable identifier, also the per-run file name.
    pub id: String,
    /// Study name.
    pub study: String,
    /// Sensor type.
    pub sensor: String,
    /// Placement like `S245` (empty for GPS).
    pub placement: String,
    /// Gait preset name.
    pub gait: String,
    /// 1-based failed actuator.
    pub failed_actuator: usize,
    /// Seed of this run (derived from the base seed and the run index).
    pub seed: u64,
    /// Cramér–Rao bound on the failed actuator's health sd from this run's sensors, over the
    /// window from the failure to the end, linearised at the failed health (placement study only).
    /// Units: 1.
    pub health_bound: Option<f64>,
    /// The scenario to run.
    pub scenario: Scenario,
}

/// One finished run, a row of `runs.csv`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunRow {
    /// Study name.
    pub study: String,
    /// Sensor type.
    pub sensor: String,
    /// Placement like `S245`.
    pub placement: String,
    /// Gait preset.
    pub gait: String,
    /// Failed actuator like `A3`.
    pub failed_actuator: String,
    /// Seed of the run.
    pub seed: u64,
    /// Rise time of the failed actuator (empty: never within 0.1). Units: s.
    pub rise_time_s: Option<f64>,
    /// Settling time of the failed actuator. Units: s.
    pub settling_time_s: Option<f64>,
    /// RMS error over the last second, all actuators. Units: 1.
    pub rms: f64,
    /// Rating.
    pub rating: String,
    /// Fraction of updates with the windowed NIS inside its bounds.
    pub consistency_fraction: f64,
    /// The filter's health sd of the failed actuator at the last sample. Units: 1.
    pub final_health_sd: f64,
    /// Cramér–Rao bound on that sd from the run's sensors (placement study only; see
    /// [`RunSpec::health_bound`]). Units: 1.
    pub health_bound: Option<f64>,
}

/// A shard `I/N`: this invocation runs the plan entries whose index is I-1 modulo N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard takes I/N (e.g. 2/8), got `{s}`"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("--shard: bad shard number `{i}`"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("--shard: bad shard count `{n}`"))?;
        if count == 0 || index == 0 || index > count {
            return Err(format!("--shard {s}: need 1 <= I <= N"));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Whether this shard runs plan entry `index`.
    pub fn runs(&self, index: usize) -> bool {
        index % self.count == self.index - 1
    }
}

/// Options of `reach study`.
#[derive(Clone, Copy)]
pub struct StudyOptions<'a> {
    /// Parallel runs.
    pub jobs: usize,
    /// Shard of the plan to run (None: all).
    pub shard: Option<Shard>,
    /// Called after each finished run with (done, total), for a progress bar.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    /// Called once per warning about the plan (before any run), for stderr: the same
    /// warnings `simulate` gives for one scenario, said once for the study.
    pub warn: Option<&'a dyn Fn(&str)>,
    /// Also keep each run's wall-clock figure (`runs/<id>.timing.csv`) and write `timing.md`:
    /// the only files that differ between two studies of the same plan and seed.
    pub timing: bool,
}

/// What a `reach study` invocation did.
#[derive(Debug, Clone)]
pub struct StudyReport {
    /// Runs in the whole plan.
    pub planned: usize,
    /// Runs this invocation executed.
    pub executed: usize,
    /// Runs skipped because their result was already present (resume).
    pub skipped: usize,
    /// Whether every run is now present and the tables and figures were written.
    pub finalized: bool,
    /// Wall-clock time of this invocation. Units: s.
    pub wall_s: f64,
}

#[cfg(test)]
mod tests;
