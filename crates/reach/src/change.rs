//! Health change detection (beyond the paper): a short-window NIS test that re-opens the
//! health covariance when the innovations say the robot has just changed.
//!
//! **Why.** The health random walk `q_health_sd` does two jobs that pull apart. To follow a
//! step failure within a second it must be large (the paper's 0.03 per step); on a robot
//! whose health is constant that same variance makes every innovation covariance too wide, and
//! the windowed NIS test calls the filter conservative. With `q_health_sd` small enough for the
//! test to pass on a constant robot, a failure is followed only as fast as the small random
//! walk allows, and the model mismatch meanwhile drives the NIS far above its bound
//! (`docs/results/noise.md`, "The IMU filter with its own model as the truth"). The detector
//! lets a small random walk handle constant health and answers a change when it happens.

//!
//! **Test.** Over the last `M = window` updates with NIS `eps_k` on `nz_k` rows,
//!
//! ```text
//! S = sum_k eps_k,   d = sum_k nz_k,   change  <=>  S >= chi2inv(1 - alpha; d)
//! ```
//!
//! one-sided: only innovations that are too large signal a change. For a consistent filter
//! `S ~ chi2(d)`, so a full window raises a false detection with probability `alpha`. The test
//! needs a full window (`M` updates since the start or since the last detection), so one change
//! answers once; overlapping windows exceed together, so a consistent filter fires on fewer
//! than a fraction `alpha` of its updates (at the defaults M = 5 and alpha = 1e-3, fewer than
//! one in 1 000 updates, 10 s at 100 Hz).
//!
//! **Response** ([`crate::covariance::reopen_health`]), one of two ([`ChangeResponse`]):
//! - `health` (default): every health variance is raised to at least `p0_health_sd²`; the rest
//!   of P, the body block and its cross-covariance with health included, is kept. Adding to
//!   the diagonal keeps P positive definite.
//! - `health-and-body`: the same for health, and the body block goes back to the diagonal P0
//!   with the cross-covariances zeroed (the body estimate has followed the wrong torques since
//!   the change).
//!
//! The means are kept. The windowed NIS test of [`crate::ConsistencySettings`] is not touched:
//! the run's consistent fraction counts the transient as it is. Each detection is counted
//! ([`crate::Counters::health_changes`]).
//!
//! **Which.** Measured on the IMU preset (`docs/results/noise.md`, "Health change detection"):
//! `health-and-body` makes five IMUs 11-30 points more consistent on held-out seeds, but on
//! sparse placements it harms (38 of 150 runs excellent against 104), because resetting the
//! body block throws away the body-health correlation through which sparse sensors see health.
//! `health` leaves the consistency where it was and rescues the placements whose plain filter
//! diverges after a failure (S14 on an A2 failure); it is the default.
//!
//! Scenario section (`reach-cli` resolves it into [`ChangeSettings`]; every key optional):
//!
//! ```toml
//! [health_change]
//! enabled = false     # default off: the paper's filter has no detector
//! window = 5          # M, updates
//! alpha = 1e-3        # false-detection probability per full window
//! response = "health" # or "health-and-body"
//! ```

use serde::Serialize;

use reach_filter::FilterError;

/// What a detection re-opens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChangeResponse {
    /// Health variances raised to at least P0; the rest of P kept.
    Health,
    /// Health as above, and the body block back to P0 with the cross terms zeroed.
    HealthAndBody,
}

/// Resolved change-detection settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChangeSettings {
    /// Whether the detector runs.
    pub enabled: bool,
    /// Window length M. Units: updates.
    pub window: usize,
    /// False-detection probability of one full window of a consistent filter, in (0, 0.5).
    pub alpha: f64,
    /// What a detection re-opens.
    pub response: ChangeResponse,
}

impl Default for ChangeSettings {
    fn default() -> Self {
        ChangeSettings {
            enabled: false,
            window: 5,
            alpha: 1e-3,
            response: ChangeResponse::Health,
        }
    }
}

/// The detector's state: the last `window` NIS values and their rows, in a ring.
#[derive(Debug, Clone)]
pub struct ChangeDetector {
    alpha: f64,
    nis: Vec<f64>,
    dof: Vec<usize>,
    head: usize,
    len: usize,
    /// The last threshold computed and its degrees of freedom (the window's rows rarely
    /// change, so one entry spares the quantile's root search on almost every update).
    threshold: Option<(usize, f64)>,
}

impl ChangeDetector {
    /// A detector over `window` (>= 1) updates at false-detection probability `alpha`.
    pub fn new(window: usize, alpha: f64) -> Result<ChangeDetector, FilterError> {
        if window == 0 {
            return Err(FilterError::InvalidParameter {
                name: "window",
                value: 0.0,
                reason: "must hold at least one update",
            });
        }
        if !(alpha > 0.0 && alpha < 0.5) {
            return Err(FilterError::InvalidParameter {
                name: "alpha",
                value: alpha,
                reason: "must lie in (0, 0.5)",
            });
        }
        Ok(ChangeDetector {
            alpha,
            nis: vec![0.0; window],
            dof: vec![0; window],
            head: 0,
            len: 0,
            threshold: None,
        })
    }

    /// Add one update; true when the full window signals a change (the window is then emptied,
    /// so the next detection needs `window` fresh updates). Updates with no rows are ignored.
    pub fn push(&mut self, nis: f64, dof: usize) -> bool {
        if dof == 0 {
            return false;
        }
        let m = self.nis.len();
        self.nis[self.head] = nis;
        self.dof[self.head] = dof;
        self.head = (self.head + 1) % m;
        self.len = (self.len + 1).min(m);
        if self.len < m {
            return false;
        }
        // Oldest first, so the sum does not depend on where the ring starts.
        let (mut s, mut d) = (0.0, 0);
        for k in 0..m {
            let i = (self.head + k) % m;
            s += self.nis[i];
            d += self.dof[i];
        }
        let limit = match self.threshold {
            Some((dd, v)) if dd == d => v,
            _ => {
                let v = reach_filter::chi2_quantiles(d, 2.0 * self.alpha)
                    .map(|q| q.1)
                    .unwrap_or(f64::INFINITY);
                self.threshold = Some((d, v));
                v
            }
        };
        // A non-finite NIS is the divergence recovery's business, not a change.
        let change = s.is_finite() && s >= limit;
        if change {
            self.len = 0;
        }
        change
    }

    /// Forget the window (after a recovery: its NIS values describe the filter before it).
    pub fn clear(&mut self) {
        self.len = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{ChiSquared, Distribution};

    #[test]
    fn a_full_window_of_a_consistent_filter_fires_with_probability_alpha() {
        // 15 rows (five IMUs), M = 5, alpha = 0.01, on independent windows (the ring emptied
        // before each): 40 000 windows give about 400 detections, binomial sd 20, so +-20 %
        // is four sds and still catches a quantile at the wrong tail or on the wrong dof
        // (chi2inv(0.99; 75) = 106.4 against 100.8 at 0.98 and 98.5 on 70 dof).
        let mut d = ChangeDetector::new(5, 0.01).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let chi2 = ChiSquared::new(15.0).unwrap();
        let windows = 40_000;
        let mut hits = 0u32;
        for _ in 0..windows {
            d.clear();
            for k in 0..5 {
                let fired = d.push(chi2.sample(&mut rng), 15);
                assert!(!fired || k == 4, "fired on a window that is not full");
                hits += fired as u32;
            }
        }
        let rate = hits as f64 / windows as f64;
        assert!((rate - 0.01).abs() < 0.002, "rate {rate}");
    }

    #[test]
    fn a_consistent_filter_fires_on_at_most_alpha_of_its_updates() {
        // Sliding windows overlap, so one exceedance fires once and the next needs a fresh
        // window: the rate per update lies below alpha (measured about half of it).
        let mut d = ChangeDetector::new(5, 1e-3).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let chi2 = ChiSquared::new(15.0).unwrap();
        let updates = 400_000;
        let hits = (0..updates)
            .filter(|_| d.push(chi2.sample(&mut rng), 15))
            .count();
        let rate = hits as f64 / updates as f64;
        println!("false detections per update at alpha 1e-3: {rate}");
        assert!(rate > 0.0 && rate <= 1e-3, "rate {rate}");
    }

    #[test]
    fn a_jump_is_detected_once_and_empty_updates_are_ignored() {
        let mut d = ChangeDetector::new(5, 1e-3).unwrap();
        for _ in 0..20 {
            assert!(!d.push(15.0, 15));
        }
        // Ten times the expected NIS: the first full window holding one such update (sum
        // 60 + 150 = 210 against chi2inv(0.999; 75) = 116) fires at once ...
        assert!(d.push(150.0, 15));
        // ... and the next needs five fresh updates, empty ones not counted.
        for _ in 0..4 {
            assert!(!d.push(150.0, 15));
            assert!(!d.push(0.0, 0));
        }
        assert!(d.push(150.0, 15));
        assert!(!d.push(f64::NAN, 15));
    }

    #[test]
    fn bad_settings_are_refused() {
        assert!(ChangeDetector::new(0, 1e-3).is_err());
        assert!(ChangeDetector::new(5, 0.0).is_err());
        assert!(ChangeDetector::new(5, 0.5).is_err());
        assert!(ChangeDetector::new(5, f64::NAN).is_err());
    }
}
