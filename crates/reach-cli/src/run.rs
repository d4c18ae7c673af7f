//! `reach simulate`: a scenario's truth and estimator configurations handed to
//! [`reach::simulate`], which feeds the one [`reach::Estimator`] sample by sample.

pub use reach::simulation::{
    RunRecord, SimulationError as RunError, TruthSample, derive_seed, sampled,
};

use crate::scenario::Scenario;

/// Run options beyond the scenario.
#[derive(Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// Simulate the truth and the sensors only (no estimator).
    pub truth_only: bool,
    /// Called after every step with the number of steps done, for progress reporting.
    pub progress: Option<&'a (dyn Fn(u64) + Sync)>,
}

/// Run a scenario.
pub fn run(sc: &Scenario, opts: &RunOptions<'_>) -> Result<RunRecord, RunError> {
    let estimator = (!opts.truth_only).then(|| sc.estimator_config());
    reach::simulate(&sc.simulation_config(), estimator.as_ref(), opts.progress)
}
