//! Scenario files: everything one REACH run needs, read from TOML with unknown keys rejected.
//!
//! A scenario is parsed in two stages. [`ScenarioFile`] mirrors the TOML one-to-one (every
//! section optional, so a user writes only what differs from the defaults); [`Scenario::resolve`]
//! turns it into a fully specified, validated [`Scenario`] whose errors name the field.
//!
//! # Modules
//! - `file`: the TOML mirror ([`ScenarioFile`] and its sections) and the document checks.
//! - `resolve`: [`Scenario::resolve`], field by field, and the configurations it gives.
//! - `limits`: the bounds on a scenario's values.
//! - `defaults`: the filter-model settings derived from the sensors.

use assrsim::{FishDesign, Gait, HealthSchedule, Integrator, ModelOptions, Sensor};
use reach::alarm::AlarmSettings;
use reach::change::ChangeSettings;
pub use reach::config::{FilterSettings, SigmaKind};
use reach::health_noise::HealthNoiseSettings;
use reach::recovery::DivergenceSettings;

mod defaults;
mod file;
mod limits;
mod resolve;

pub use defaults::*;
pub use file::*;
pub use limits::*;
pub use resolve::body_mismatch;

/// The embedded default scenario: the paper fish, linear gait, bend sensors on all five
/// actuators, A1 failing to 0 at t = 1 s, 10 s. Printed by `reach scenario default`.
pub const DEFAULT_SCENARIO: &str = include_str!("../default_scenario.toml");

/// Why a scenario was refused. Every variant names the file (when there is one) and the field.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// Path of the file.
        file: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown key or wrong type (the message carries line and column).
    #[error("{file}: {message}")]
    Parse {
        /// Path of the file (or `<embedded default>`).
        file: String,
        /// The TOML library's message, which names the line, column and key.
        message: String,
    },
    /// A value is out of range or inconsistent with the rest of the scenario.
    #[error("{file}: field `{field}`: {message}")]
    Invalid {
        /// Path of the file.
        file: String,
        /// Dotted path of the offending field, e.g. `sensors[1].actuators`.
        field: String,
        /// What is wrong with it, including the value.
        message: String,
    },
}

/// A fully resolved, validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Where it came from (a path or `<embedded default>`), for error messages.
    pub source: String,
    /// The TOML text it was read from (recorded in MCAP metadata and hashed in the summary).
    pub text: String,
    /// Run length. Units: s.
    pub duration: f64,
    /// Step. Units: s.
    pub dt: f64,
    /// Seed of all random draws.
    pub seed: u64,
    /// Truth-model design (its own resolution).
    pub truth_design: FishDesign,
    /// Filter-model design.
    pub filter_design: FishDesign,
    /// True when `[filter_model]` gave no element counts: the filter's resolution then follows
    /// the sensors ([`default_filter_elements`]), also when a study or tool swaps them
    /// ([`Scenario::set_sensors`]).
    pub filter_resolution_default: bool,
    /// True when `[filter_model]` gave no `end_mass`: the filter's end mass then follows the
    /// sensors ([`default_filter_end_mass`]), also through [`Scenario::set_sensors`].
    pub filter_end_mass_default: bool,
    /// True when `[filter_model]` gave no `structural_damping`: the filter model's damping then
    /// follows the sensors ([`default_filter_damping`]), also through [`Scenario::set_sensors`].
    pub filter_damping_default: bool,
    /// Truth sub-steps per dt (None = from the stability limit).
    pub truth_substeps: Option<usize>,
    /// Filter sub-steps per dt (None = from the stability limit).
    pub filter_substeps: Option<usize>,
    /// The filter model's integrator (`[filter_model] integrator`).
    pub filter_integrator: Integrator,
    /// Build options of the truth model (its `[truth] safety`).
    pub truth_options: ModelOptions,
    /// Build options of the filter model (its `[filter_model] safety`).
    pub filter_options: ModelOptions,
    /// The gait.
    pub gait: Gait,
    /// True health schedule.
    pub health: HealthSchedule,
    /// Sensors, one entry per physical sensor, in the order the scenario lists them; their
    /// `covariance` is the true noise of the simulated sensor.
    pub sensors: Vec<Sensor>,
    /// The filter's measurement covariance per sensor (same order and lengths as `sensors`).
    pub filter_covariance: Vec<Vec<f64>>,
    /// Filter settings.
    pub filter: FilterSettings,
    /// NIS window length.
    pub window: usize,
    /// NIS false-positive rate.
    pub alpha: f64,
    /// Output kinds.
    pub formats: Vec<OutputFormat>,
    /// Health-alarm rule.
    pub alarm: AlarmSettings,
    /// Divergence criterion.
    pub divergence: DivergenceSettings,
    /// Health change detector.
    pub change: ChangeSettings,
    /// Adaptive health noise.
    pub health_noise: HealthNoiseSettings,
}

#[cfg(test)]
mod tests;
