//! Typed failures of the filter. Every fallible operation returns one of these instead of
//! panicking or writing a non-finite value into the state.

use std::fmt;

/// The step of the filter at which a failure was detected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Construction or [`crate::Ukf::set_covariance`]: factorising the supplied covariance.
    Init,
    /// Factorising the posterior covariance `P` to draw the sigma points that go through `f`.
    Predict,
    /// The process model `f` returned a non-finite value.
    Process,
    /// The predicted covariance `P^-` (after adding `Q`) is non-finite.
    PredictCovariance,
    /// Factorising the predicted covariance `P^-` to redraw the sigma points that go through `h`.
    Redraw,
    /// The measurement model `h` returned a non-finite value in a present row.
    Measurement,
    /// Factorising the innovation covariance `S`.
    Innovation,
    /// The posterior mean or covariance is non-finite, or (square-root form) the posterior
    /// factor could not be formed.
    Update,
    /// A caller-supplied input (state, covariance, `Q`, `R`, `z`, `t`, `dt`) is non-finite.
    Input,
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Stage::Init => "initial covariance",
            Stage::Predict => "predict (factorising P)",
            Stage::Process => "process model output",
            Stage::PredictCovariance => "predicted covariance",
            Stage::Redraw => "update (factorising P^- to redraw sigma points)",
            Stage::Measurement => "measurement model output",
            Stage::Innovation => "innovation covariance S",
            Stage::Update => "posterior",
            Stage::Input => "input",
        };
        f.write_str(s)
    }
}

/// Errors returned by the filter and the consistency monitor.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// A Cholesky factorisation met a non-positive pivot at `index` (after the optional jitter
    /// retry). The filter state is left as it was before the failing call.
    #[error("matrix is not positive definite at {stage} (pivot {index})")]
    NotPositiveDefinite {
        /// Where the factorisation failed.
        stage: Stage,
        /// The pivot (row/column) at which it failed.
        index: usize,
    },
    /// A vector or matrix has the wrong dimension.
    #[error("dimension mismatch for {what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// The expected dimension.
        expected: usize,
        /// The supplied dimension.
        got: usize,
    },
    /// A parameter is outside its valid range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter name.
        name: &'static str,
        /// The supplied value.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// A non-finite value (NaN or infinity) appeared at `stage`; the state is unchanged.
    #[error("non-finite value at {stage}")]
    NonFinite {
        /// Where it appeared.
        stage: Stage,
    },
}
