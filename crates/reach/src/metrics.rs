//! Per-run metrics of a health estimate against the truth (`docs/design/experiment.md`, "Metrics of a run").

use serde::Serialize;

/// Tolerance that defines "found": |H^ - H| <= this. Units: 1 (health).
pub const HEALTH_TOLERANCE: f64 = 0.1;

/// Number of final steps over which the RMS error is taken (the last second at dt = 0.01 s).
pub const RMS_STEPS: usize = 100;

/// Largest fraction of a run's filter steps that may be skipped for the run to be rated on its
/// estimate at all ([`Rating::with_skipped_steps`]): past half, the estimate is mostly the
/// prior carried forward. Units: 1.
pub const MAX_SKIPPED_FRACTION: f64 = 0.5;

/// Qualitative rating of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Rating {
    /// Rise < 1 s and RMS < 0.15.
    Excellent,
    /// Rise < 1.5 s and RMS < 0.2.
    Good,
    /// Rise < 2 s and RMS < 0.25.
    Acceptable,
    /// Anything else, including a changed actuator that is never found.
    Poor,
}

impl Rating {
    /// Rate a run from the rise time of its changed actuator(s) and the RMS error.
    /// `rise_s` is `Some(None)` when a changed actuator was never found, `None` when no actuator
    /// changed (then only the RMS counts).
    pub fn from(rise_s: Option<Option<f64>>, rms: f64) -> Rating {
        let rise = match rise_s {
            None => 0.0,
            Some(None) => return Rating::Poor,
            Some(Some(r)) => r,
        };
        if !rms.is_finite() {
            Rating::Poor
        } else if rise < 1.0 && rms < 0.15 {
            Rating::Excellent
        } else if rise < 1.5 && rms < 0.2 {
            Rating::Good
        } else if rise < 2.0 && rms < 0.25 {
            Rating::Acceptable
        } else {
            Rating::Poor
        }
    }

    /// The rating of a run whose filter skipped `skipped` of its `steps` steps (each one a
    /// predict or update that failed even after recovery, so the estimate stayed where it
    /// was): [`Rating::Poor`] when more than [`MAX_SKIPPED_FRACTION`] of them, else `self`.
    /// A filter that skipped every step still shows its prior, which matches a truth that
    /// never changed: the sweep of 2026-12-23 found such a run rated excellent.
    pub fn with_skipped_steps(self, skipped: u64, steps: u64) -> Rating {
        if steps > 0 && skipped as f64 > MAX_SKIPPED_FRACTION * steps as f64 {
            Rating::Poor
        } else {
            self
        }
    }

    /// Lower-case name, as written in CSV and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Rating::Excellent => "excellent",
            Rating::Good => "good",
            Rating::Acceptable => "acceptable",
            Rating::Poor => "poor",
        }
    }
}

impl std::fmt::Display for Rating {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Metrics of one actuator.
#[derive(Debug, Clone, Serialize)]
pub struct ActuatorMetrics {
    /// 1-based actuator number.
    pub actuator: usize,
    /// True health at the end of the run. Units: 1.
    pub true_health_final: f64,
    /// Time of the first change of the true health, if any. Units: s.
    pub change_time_s: Option<f64>,
    /// First time after the change at which the estimate is within tolerance, minus the change
    /// time. `None` if it never is (or if the health never changed). Units: s.
    pub rise_time_s: Option<f64>,
    /// Time after which the estimate stays within tolerance to the end, minus the change time.
    /// Units: s.
    pub settling_time_s: Option<f64>,
    /// RMS error over the last [`RMS_STEPS`] steps. Units: 1.
    pub rms: f64,
}

/// Metrics of a run.
#[derive(Debug, Clone, Serialize)]
pub struct RunMetrics {
    /// Rating of the run.
    pub rating: Rating,
    /// Largest rise time over the changed actuators (`None`: none changed, or one never found).
    pub rise_time_s: Option<f64>,
    /// Largest settling time over the changed actuators. Units: s.
    pub settling_time_s: Option<f64>,
    /// RMS over the last [`RMS_STEPS`] steps and all actuators. Units: 1.
    pub rms: f64,
    /// Fraction of updates whose windowed NIS lies inside its bounds.
    pub consistency_fraction: f64,
    /// Real-time factor: simulated seconds filtered per wall-clock second in the filter.
    pub rtf: f64,
    /// Per-actuator detail.
    pub actuators: Vec<ActuatorMetrics>,
}

/// Compute the metrics of a run.
///
/// `t[k]` are the sample times (s), `estimate[k][i]` and `truth[k][i]` the estimated and true
/// health of actuator i at `t[k]`, `change_times[i]` the time its true health first changes
/// (`None`: never). Rise and settling times count from the change time.
pub fn compute(
    t: &[f64],
    estimate: &[Vec<f64>],
    truth: &[Vec<f64>],
    change_times: &[Option<f64>],
    consistency_fraction: f64,
    rtf: f64,
) -> RunMetrics {
    let n_k = t.len();
    let n_act = truth.first().map_or(0, |r| r.len());
    let tail = RMS_STEPS.min(n_k);
    let mut actuators = Vec::with_capacity(n_act);
    let mut any_changed = false;
    let mut rise_all: Option<f64> = Some(0.0);
    let mut settle_all: Option<f64> = Some(0.0);
    let mut sq_all = 0.0;
    for i in 0..n_act {
        let change_time = change_times.get(i).copied().flatten();
        // First sample at or after the change (a sample exactly at the change time counts).
        let change = change_time.and_then(|tc| (0..n_k).find(|&k| t[k] >= tc - 1e-9));
        let err = |k: usize| (estimate[k][i] - truth[k][i]).abs();
        let (rise, settle) = match (change, change_time) {
            (None, _) | (_, None) => (None, None),
            (Some(kc), Some(tc)) => {
                let rise = (kc..n_k)
                    .find(|&k| err(k) <= HEALTH_TOLERANCE)
                    .map(|k| t[k] - tc);
                // Settled from the sample after the last violation, if the run ends inside.
                let last_bad = (kc..n_k).rev().find(|&k| err(k) > HEALTH_TOLERANCE);
                let settle = match last_bad {
                    None => Some((t[kc] - tc).max(0.0)),
                    Some(k) if k + 1 < n_k => Some(t[k + 1] - tc),
                    Some(_) => None,
                };
                (rise, settle)
            }
        };
        if change.is_some() {
            any_changed = true;
            rise_all = match (rise_all, rise) {
                (Some(a), Some(b)) => Some(a.max(b)),
                _ => None,
            };
            settle_all = match (settle_all, settle) {
                (Some(a), Some(b)) => Some(a.max(b)),
                _ => None,
            };
        }
        let sq: f64 = (n_k - tail..n_k)
            .map(|k| (estimate[k][i] - truth[k][i]).powi(2))
            .sum();
        sq_all += sq;
        actuators.push(ActuatorMetrics {
            actuator: i + 1,
            true_health_final: truth[n_k - 1][i],
            change_time_s: change_time,
            rise_time_s: rise,
            settling_time_s: settle,
            rms: (sq / tail as f64).sqrt(),
        });
    }
    let rms = (sq_all / (tail * n_act.max(1)) as f64).sqrt();
    let (rise_time_s, settling_time_s) = if any_changed {
        (rise_all, settle_all)
    } else {
        (None, None)
    };
    let rating = Rating::from(any_changed.then_some(rise_time_s), rms);
    RunMetrics {
        rating,
        rise_time_s,
        settling_time_s,
        rms,
        consistency_fraction,
        rtf,
        actuators,
    }
}

/// When each actuator's experiment starts, for the rise and settling times: its first health
/// change, but no earlier than `start`, the end of the gait's amplitude ramp in the samples'
/// time frame (`ramp_s + delay_s`). During the ramp torque amplitude and health multiply each
/// other, so a health that differs from the start (a trial run at reduced pump flow) cannot be
/// seen before the ramp ends. Units: s.
pub fn experiment_change_times(changes: &[Option<f64>], start: f64) -> Vec<Option<f64>> {
    changes.iter().map(|c| c.map(|c| c.max(start))).collect()
}

/// The first time each actuator's known health differs from the estimator's starting health
/// or from its previous known value, observed sample by sample in constant memory (a live
/// stream has no end to look back from).
#[derive(Debug, Clone)]
pub struct ChangeTracker {
    prev: Vec<f64>,
    change: Vec<Option<f64>>,
}

impl ChangeTracker {
    /// A tracker for `n` actuators starting at health `h0`.
    pub fn new(n: usize, h0: f64) -> ChangeTracker {
        ChangeTracker {
            prev: vec![h0; n],
            change: vec![None; n],
        }
    }

    /// Observe the known health at `t` (NaN: unknown, which never counts as a change).
    pub fn observe(&mut self, t: f64, health: &[f64]) {
        for ((p, c), &h) in self.prev.iter_mut().zip(&mut self.change).zip(health) {
            if (h - *p).abs() > 1e-12 && c.is_none() {
                *c = Some(t);
            }
            if h.is_finite() {
                *p = h;
            }
        }
    }

    /// The change times so far. Units: s.
    pub fn change_times(&self) -> &[Option<f64>] {
        &self.change
    }
}

/// [`ChangeTracker`] over a whole series (`truth[k][i]` at `t[k]`).
pub fn change_times_of_series(t: &[f64], truth: &[Vec<f64>], h0: f64) -> Vec<Option<f64>> {
    let mut c = ChangeTracker::new(truth.first().map_or(0, |r| r.len()), h0);
    for (&tk, h) in t.iter().zip(truth) {
        c.observe(tk, h);
    }
    c.change
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(n: usize, f: impl Fn(f64) -> Vec<f64>) -> (Vec<f64>, Vec<Vec<f64>>) {
        let t: Vec<f64> = (0..=n).map(|k| k as f64 * 0.01).collect();
        let v = t.iter().map(|&x| f(x)).collect();
        (t, v)
    }

    #[test]
    fn first_order_lag_rise_time_is_analytic() {
        // Truth steps 1 -> 0 at t = 1 s; the estimate decays with tau = 0.2 s, so it enters the
        // 0.1 band when exp(-dt/tau) = 0.1, i.e. 0.2 ln 10 = 0.4605 s after the change.
        let (t, truth) = series(1000, |x| vec![if x >= 1.0 - 1e-9 { 0.0 } else { 1.0 }, 1.0]);
        let (_, est) = series(1000, |x| {
            let e = if x > 1.0 {
                (-(x - 1.0) / 0.2).exp()
            } else {
                1.0
            };
            vec![e, 1.0]
        });
        let m = compute(&t, &est, &truth, &[Some(1.0), None], 1.0, 10.0);
        let rise = m.rise_time_s.unwrap();
        assert!((rise - 0.2 * 10f64.ln()).abs() <= 0.01, "{rise}");
        assert_eq!(m.settling_time_s, m.rise_time_s);
        assert!(m.rms < 1e-6);
        assert_eq!(m.rating, Rating::Excellent);
        assert_eq!(m.actuators[1].rise_time_s, None);
    }

    #[test]
    fn never_found_is_poor_and_rms_is_exact() {
        let (t, truth) = series(1000, |x| vec![if x >= 1.0 - 1e-9 { 0.0 } else { 1.0 }]);
        let (_, est) = series(1000, |_| vec![0.5]);
        let m = compute(&t, &est, &truth, &[Some(1.0)], 1.0, 10.0);
        assert_eq!(m.rise_time_s, None);
        assert_eq!(m.rating, Rating::Poor);
        assert!((m.rms - 0.5).abs() < 1e-12);
    }

    #[test]
    fn experiment_starts_after_the_ramp() {
        // A trial at half flow from t = 0 with a 3 s ramp: its rise counts from 3 s; a failure
        // at 5 s keeps its own time; unknown health (NaN) never counts as a change.
        let t = [0.0, 1.0, 2.0, 5.0];
        let truth = vec![
            vec![0.5, 1.0, f64::NAN],
            vec![0.5, 1.0, f64::NAN],
            vec![0.5, 1.0, f64::NAN],
            vec![0.5, 0.0, f64::NAN],
        ];
        let c = change_times_of_series(&t, &truth, 1.0);
        assert_eq!(c, vec![Some(0.0), Some(5.0), None]);
        assert_eq!(
            experiment_change_times(&c, 3.0),
            vec![Some(3.0), Some(5.0), None]
        );
    }

    #[test]
    fn a_run_that_skipped_most_steps_is_poor() {
        assert_eq!(Rating::Excellent.with_skipped_steps(28, 28), Rating::Poor);
        assert_eq!(Rating::Excellent.with_skipped_steps(51, 100), Rating::Poor);
        assert_eq!(Rating::Good.with_skipped_steps(50, 100), Rating::Good);
        assert_eq!(
            Rating::Excellent.with_skipped_steps(0, 0),
            Rating::Excellent
        );
    }

    #[test]
    fn rating_thresholds() {
        assert_eq!(Rating::from(Some(Some(0.99)), 0.149), Rating::Excellent);
        assert_eq!(Rating::from(Some(Some(1.2)), 0.1), Rating::Good);
        assert_eq!(Rating::from(Some(Some(1.9)), 0.24), Rating::Acceptable);
        assert_eq!(Rating::from(Some(Some(0.5)), 0.3), Rating::Poor);
        assert_eq!(Rating::from(None, 0.1), Rating::Excellent);
    }
}
