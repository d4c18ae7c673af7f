//! Errors of the estimator, each tagged with what failed, and [`Num`] (assrsim's), how they print numbers.

use reach_filter::FilterError;

pub use assrsim::Num;

/// A configuration value the estimator cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {message}")]
pub struct ConfigError {
    /// Dotted path of the field, e.g. `filter.health_bounds` or `stiffness_scale[1]`.
    pub field: String,
    /// What is wrong with it, including the value.
    pub message: String,
}

/// Why the estimator could not be built or advanced.
#[derive(Debug, thiserror::Error)]
pub enum EstimatorError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The filter-model design could not be built into a model.
    #[error("building the filter model: {0}")]
    Model(#[source] assrsim::DesignError),
    /// A sample the estimator refuses (the estimator is unchanged).
    #[error("sample at t = {} s: {reason}", Num(*t))]
    Sample {
        /// Time stamp of the sample. Units: s.
        t: f64,
        /// What is wrong with it.
        reason: SampleProblem,
    },
    /// The filter failed beyond its recovery policy.
    #[error("filter failed at t = {} s ({stage}): {source}", Num(*t))]
    Filter {
        /// Model time of the failure. Units: s.
        t: f64,
        /// The estimator stage that failed.
        stage: EstimatorStage,
        /// Underlying error.
        source: FilterError,
    },
}

/// What is wrong with a sample.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleProblem {
    /// `z` or `present` does not have one entry per measurement row.
    #[error("{what} has {got} entries, the sensors have {expected} rows")]
    Dimension {
        /// `z` or `present`.
        what: &'static str,
        /// Measurement rows.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// The time stamp is not finite.
    #[error("the time stamp is not finite")]
    NonFiniteTime,
    /// The time does not exceed the estimator's time.
    #[error("time does not exceed the previous sample's ({} s)", Num(*previous))]
    NotIncreasing {
        /// The previous sample's time stamp. Units: s.
        previous: f64,
    },
    /// The time jumps further than the configured maximum gap.
    #[error("time is {} s after the previous sample (more than {} s)", Num(*gap), Num(*max))]
    Gap {
        /// The gap. Units: s.
        gap: f64,
        /// The limit. Units: s.
        max: f64,
    },
}

/// The per-sample stage of the estimator, for errors and counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimatorStage {
    /// Building the filter.
    Init,
    /// The filter step (predict and update, with its retries).
    Step,
    /// The recovery re-inflation.
    Recovery,
    /// The body-covariance reset.
    Reset,
    /// The health restart after the ramp.
    HealthRestart,
    /// The response to a detected health change.
    HealthChange,
    /// Crossing dropped samples with the mean only.
    Coast,
}

impl std::fmt::Display for EstimatorStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EstimatorStage::Init => "init",
            EstimatorStage::Step => "step",
            EstimatorStage::Recovery => "recovery",
            EstimatorStage::Reset => "covariance reset",
            EstimatorStage::HealthRestart => "health restart",
            EstimatorStage::HealthChange => "health change",
            EstimatorStage::Coast => "coast",
        })
    }
}
