//! Divergence detection and recovery for REACH.
//!
//! **Detection.** The filter diverges when
//! - a step fails: a non-finite value (`FilterError::NonFinite`, e.g. the model blew up on a
//!   wild sigma point) or a covariance that is not positive definite even after the jitter
//!   retry (`FilterError::NotPositiveDefinite`); the filter leaves its state as it was before
//!   the failing call, so no NaN ever reaches an output; or
//! - a step succeeds but leaves a health variance that is not finite or above
//!   [`crate::covariance::MAX_HEALTH_SD`]² (cause `runaway`: the covariance is re-inflated at
//!   once, and the step, whose measurement was used, is not retried); or
//! - the windowed NIS mean stays above `nis_factor` times its upper bound for `nis_updates`
//!   consecutive updates (a filter that no longer believes its measurements, or is overconfident
//!   by orders of magnitude). The defaults (10 x the bound for 100 updates = 1 s at 100 Hz) lie
//!   far beyond what an actuator failure causes while the health estimate converges; or
//! - the windowed NIS test calls the filter biased (mean above its upper bound, however far)
//!   for `biased_updates` consecutive updates (cause `biased`): a filter settled in a wrong
//!   mode, whose innovations are a little too large for good. On the paper fish with IMUs on
//!   A1, A2 and A5, an A2 failure left A3 at 1.45 and A5 at 1.3 for the rest of the run, with
//!   the window mean at 1.5 times its bound, never 10 times (`docs/results/placement.md`). Its
//!   response differs in one step: health is re-opened as well (below). The default, 300
//!   updates, is six window lengths past the first full window: a consistent filter's window
//!   is biased 2.5 % of the time, so six independent ones in a row are ~2e-10. 300 is also
//!   above the biased stretch of a failure the filter does follow (at most 194 updates in a
//!   row in the runs above that recovered another way; 147–209 biased updates in all for a
//!   bend filter with A3 failing). The count is taken on full windows and runs on across the
//!   re-inflations of the other causes: those keep health and restart the window, so they
//!   cannot end a wrong mode of health, and a filter whose NIS recoveries kept emptying the
//!   window was never re-opened (IMUs on A1 and A4 with the tuned preset, A2 failing: six NIS
//!   recoveries and every health ending at 0). Only a full window that is not biased ends it.
//!
//! **Recovery** (the same for every cause):
//! 1. the covariance of the non-health states (nodal positions and rates) is re-inflated to its
//!    initial value `P0`, plus the head's position covariance from before as one rigid
//!    translation of the body (held to a body length in sd: P0 alone is the certainty of
//!    t = 0, see [`crate::covariance::reinflate`]), and their cross-covariance with health is
//!    zeroed;
//! 2. the health estimate and its covariance block are kept (a health variance that is not
//!    finite and positive is reset to `p0_health_sd²`). For cause `biased` every health
//!    variance is raised to at least `p0_health_sd²` and the body block is put back to P0's
//!    diagonal, with the cross terms zeroed (the change detector's `health-and-body`
//!    response): a wrong mode holds health as well as the body, and re-opening the body alone
//!    left it there. The consistency window is kept, so the next such recovery is at least
//!    `biased_updates` later;
//! 3. the mean is kept (the filter never stores a non-finite mean);
//! 4. the consistency window is reset (the run's consistent fraction keeps its counts), except
//!    for `biased`, as said in 2;
//! 5. a failed step is retried once; if the retry fails too, the FEM part of the mean is reset to
//!    the initial (straight, at rest) state and the step is retried again; if that fails, the
//!    sample is skipped (the estimate is held, the time advances) and counted as `skipped`.
//!
//! Every recovery is counted (`summary.json` `recoveries`) and flagged on its sample
//! (`recovery` column / field with the cause).
//!
//! Scenario section (`reach-cli` resolves it into [`DivergenceSettings`]; every key optional):
//!
//! ```toml
//! [divergence]
//! enabled = true
//! nis_factor = 10.0   # windowed NIS mean above nis_factor x upper bound ...
//! nis_updates = 100   # ... for this many consecutive updates
//! biased_updates = 300   # windowed NIS test biased this many updates in a row (0: off)
//! ```

use serde::Serialize;

/// Resolved divergence settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DivergenceSettings {
    /// Whether the windowed-NIS criterion is applied.
    pub enabled: bool,
    /// Multiple of the upper bound.
    pub nis_factor: f64,
    /// Consecutive updates.
    pub nis_updates: usize,
    /// Consecutive updates with a biased windowed NIS test that re-open health and body
    /// (0: off; needs `enabled`).
    pub biased_updates: usize,
}

impl Default for DivergenceSettings {
    fn default() -> Self {
        DivergenceSettings {
            enabled: true,
            nis_factor: 10.0,
            nis_updates: 100,
            biased_updates: 300,
        }
    }
}

/// Why a recovery happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RecoveryCause {
    /// A non-finite value in the prediction or update.
    NonFinite,
    /// A covariance that is not positive definite.
    NotPositiveDefinite,
    /// The windowed NIS stayed far above its bound.
    Nis,
    /// The windowed NIS test stayed biased for `biased_updates` updates; health was re-opened
    /// with the body.
    Biased,
    /// A step succeeded but left a health variance that is not finite or above
    /// [`crate::covariance::MAX_HEALTH_SD`]²; the covariance is re-inflated at once (the step
    /// is not retried: its measurement is used).
    Runaway,
    /// Any other filter error.
    Other,
}

impl RecoveryCause {
    /// `non-finite`, `not-positive-definite`, `nis`, `biased`, `runaway` or `other`.
    pub fn as_str(self) -> &'static str {
        match self {
            RecoveryCause::NonFinite => "non-finite",
            RecoveryCause::NotPositiveDefinite => "not-positive-definite",
            RecoveryCause::Nis => "nis",
            RecoveryCause::Biased => "biased",
            RecoveryCause::Runaway => "runaway",
            RecoveryCause::Other => "other",
        }
    }

    /// The cause of a filter error.
    pub fn of(e: &reach_filter::FilterError) -> RecoveryCause {
        match e {
            reach_filter::FilterError::NonFinite { .. } => RecoveryCause::NonFinite,
            reach_filter::FilterError::NotPositiveDefinite { .. } => {
                RecoveryCause::NotPositiveDefinite
            }
            _ => RecoveryCause::Other,
        }
    }
}

/// One recovery.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RecoveryEvent {
    /// Time of the sample at which it happened. Units: s.
    pub t: f64,
    /// Why.
    pub cause: RecoveryCause,
    /// Whether the step had to be skipped after all retries failed.
    pub skipped: bool,
}
