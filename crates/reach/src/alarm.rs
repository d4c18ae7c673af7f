//! Actuator health alarms (beyond the paper): a decision rule on the filter's posterior.
//!
//! With the posterior of actuator i's health approximated as Gaussian, `H_i ~ N(Ĥ_i, sd_i²)`,
//! the probability that the actuator is below the failure threshold `h_thr` is
//!
//! ```text
//! p_i = P(H_i < h_thr) = Φ((h_thr - Ĥ_i) / sd_i)
//! ```
//!
//! **Raise**: an alarm is raised for actuator i at the first sample where `p_i > 1 - alpha`
//! (the estimator is at least 1 - alpha sure the actuator is degraded).
//! **Clear** (hysteresis): a raised alarm is cleared at the first sample where
//! `p_i < clear_probability` (default 0.5, i.e. the posterior median is back above the
//! threshold). Between the two levels the alarm keeps its state, so an estimate hovering near
//! `1 - alpha` does not chatter. With `sd_i = 0` the probability is 1 below the threshold and 0
//! at or above it.
//!
//! Scenario section (`reach-cli` resolves it into [`AlarmSettings`]; every key optional):
//!
//! ```toml
//! [alarm]
//! enabled = true
//! threshold = 0.5          # health below which an actuator counts as degraded
//! alpha = 0.05             # raise when P(H < threshold) > 1 - alpha
//! clear_probability = 0.5  # clear when P(H < threshold) < this
//! ```

use serde::Serialize;

/// Resolved alarm settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AlarmSettings {
    /// Whether alarms are evaluated.
    pub enabled: bool,
    /// Failure threshold on health. Units: 1.
    pub threshold: f64,
    /// False-alarm level: raise when the failure probability exceeds `1 - alpha`.
    pub alpha: f64,
    /// Clear when the failure probability drops below this.
    pub clear_probability: f64,
}

impl Default for AlarmSettings {
    fn default() -> Self {
        AlarmSettings {
            enabled: true,
            threshold: 0.5,
            alpha: 0.05,
            clear_probability: 0.5,
        }
    }
}

/// Raised or cleared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AlarmKind {
    /// The actuator is now declared degraded.
    Raised,
    /// The declaration was withdrawn.
    Cleared,
}

impl AlarmKind {
    /// `raised` or `cleared` (the MCAP and CSV spelling).
    pub fn as_str(self) -> &'static str {
        match self {
            AlarmKind::Raised => "raised",
            AlarmKind::Cleared => "cleared",
        }
    }
}

/// One alarm event.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AlarmEvent {
    /// Sample time. Units: s.
    pub t: f64,
    /// Actuator number (A1 = 1).
    pub actuator: usize,
    /// Raised or cleared.
    pub kind: AlarmKind,
    /// `P(H < threshold)` at the event, in [0, 1].
    pub probability: f64,
}

/// The standard normal CDF Φ(x) (via `statrs`' `erfc`, so the far tails keep their precision).
pub fn normal_cdf(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    0.5 * statrs::function::erf::erfc(-x / std::f64::consts::SQRT_2)
}

/// `P(H < threshold)` for `H ~ N(mean, sd²)`; a zero (or non-finite) sd gives a step. A
/// non-finite mean gives 0 (no evidence of failure).
pub fn failure_probability(mean: f64, sd: f64, threshold: f64) -> f64 {
    if !mean.is_finite() {
        return 0.0;
    }
    if !(sd.is_finite() && sd > 0.0) {
        return if mean < threshold { 1.0 } else { 0.0 };
    }
    normal_cdf((threshold - mean) / sd).clamp(0.0, 1.0)
}

/// Per-actuator alarm state machine; allocation-free per sample after construction.
#[derive(Debug, Clone)]
pub struct AlarmMonitor {
    settings: AlarmSettings,
    active: Vec<bool>,
    probability: Vec<f64>,
    first_raised: Vec<Option<f64>>,
    raised_count: Vec<u64>,
    cleared_count: Vec<u64>,
    events: Vec<AlarmEvent>,
}

impl AlarmMonitor {
    /// A monitor for `n_act` actuators, none alarmed.
    pub fn new(settings: AlarmSettings, n_act: usize) -> AlarmMonitor {
        AlarmMonitor {
            settings,
            active: vec![false; n_act],
            probability: vec![0.0; n_act],
            first_raised: vec![None; n_act],
            raised_count: vec![0; n_act],
            cleared_count: vec![0; n_act],
            events: Vec::with_capacity(n_act),
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &AlarmSettings {
        &self.settings
    }

    /// Evaluate one sample's posterior and return the events it caused (possibly none). The
    /// slice is valid until the next call.
    pub fn update(&mut self, t: f64, health: &[f64], sd: &[f64]) -> &[AlarmEvent] {
        self.events.clear();
        if !self.settings.enabled {
            return &self.events;
        }
        let s = self.settings;
        for i in 0..self.active.len() {
            let p = failure_probability(health[i], sd[i], s.threshold);
            self.probability[i] = p;
            let kind = if !self.active[i] && p > 1.0 - s.alpha {
                self.active[i] = true;
                self.raised_count[i] += 1;
                self.first_raised[i].get_or_insert(t);
                Some(AlarmKind::Raised)
            } else if self.active[i] && p < s.clear_probability {
                self.active[i] = false;
                self.cleared_count[i] += 1;
                Some(AlarmKind::Cleared)
            } else {
                None
            };
            if let Some(kind) = kind {
                self.events.push(AlarmEvent {
                    t,
                    actuator: i + 1,
                    kind,
                    probability: p,
                });
            }
        }
        &self.events
    }

    /// The events of the last [`AlarmMonitor::update`].
    pub fn events(&self) -> &[AlarmEvent] {
        &self.events
    }

    /// Whether each actuator (index 0 = A1) is alarmed now.
    pub fn active(&self) -> &[bool] {
        &self.active
    }

    /// The failure probability of each actuator at the last sample.
    pub fn probabilities(&self) -> &[f64] {
        &self.probability
    }

    /// Per-actuator summary; `change_times` (one per actuator, `None`: health never changed or
    /// unknown) turns the first raise into a time-to-alarm.
    pub fn summary(&self, change_times: &[Option<f64>]) -> Vec<AlarmSummary> {
        (0..self.active.len())
            .map(|i| {
                let change = change_times.get(i).copied().flatten();
                AlarmSummary {
                    actuator: i + 1,
                    first_raised_s: self.first_raised[i],
                    time_to_alarm_s: match (self.first_raised[i], change) {
                        (Some(r), Some(c)) if r >= c => Some(r - c),
                        _ => None,
                    },
                    raised: self.raised_count[i],
                    cleared: self.cleared_count[i],
                    active_at_end: self.active[i],
                }
            })
            .collect()
    }
}

/// Alarm outcome of one actuator over a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AlarmSummary {
    /// Actuator number (A1 = 1).
    pub actuator: usize,
    /// Time of the first raise. Units: s.
    pub first_raised_s: Option<f64>,
    /// First raise at or after the actuator's health change, minus the change time. Units: s.
    pub time_to_alarm_s: Option<f64>,
    /// Number of raises.
    pub raised: u64,
    /// Number of clears.
    pub cleared: u64,
    /// Whether the alarm is raised at the end of the run.
    pub active_at_end: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_known_values() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-15);
        let p = normal_cdf(1.959963984540054);
        assert!((p - 0.975).abs() < 1e-9, "{p}");
        let p = normal_cdf(-1.6448536269514722);
        assert!((p - 0.05).abs() < 1e-9, "{p}");
        assert!(normal_cdf(-40.0) >= 0.0 && normal_cdf(-40.0) < 1e-300);
        assert_eq!(normal_cdf(40.0), 1.0);
    }

    #[test]
    fn raise_and_clear_with_hysteresis() {
        let mut m = AlarmMonitor::new(AlarmSettings::default(), 2);
        // Healthy: no event.
        assert!(m.update(0.0, &[1.0, 1.0], &[0.1, 0.1]).is_empty());
        // A1 at 0.3 +- 0.1: P(H < 0.5) = Φ(2) = 0.977 > 0.95: raised.
        let e = m.update(0.1, &[0.3, 1.0], &[0.1, 0.1]).to_vec();
        assert_eq!(e.len(), 1);
        assert_eq!((e[0].actuator, e[0].kind), (1, AlarmKind::Raised));
        assert!((e[0].probability - normal_cdf(2.0)).abs() < 1e-12);
        // Between the levels (P = Φ(0.5) = 0.69): stays raised, no event.
        assert!(m.update(0.2, &[0.45, 1.0], &[0.1, 0.1]).is_empty());
        assert!(m.active()[0]);
        // Median back above the threshold: cleared.
        let e = m.update(0.3, &[0.6, 1.0], &[0.1, 0.1]).to_vec();
        assert_eq!((e[0].actuator, e[0].kind), (1, AlarmKind::Cleared));
        let s = m.summary(&[Some(0.05), None]);
        assert_eq!(s[0].first_raised_s, Some(0.1));
        assert!((s[0].time_to_alarm_s.unwrap() - 0.05).abs() < 1e-12);
        assert_eq!(
            (s[0].raised, s[0].cleared, s[0].active_at_end),
            (1, 1, false)
        );
        assert_eq!(s[1].first_raised_s, None);
    }

    #[test]
    fn zero_sd_and_non_finite_inputs() {
        assert_eq!(failure_probability(0.2, 0.0, 0.5), 1.0);
        assert_eq!(failure_probability(0.5, 0.0, 0.5), 0.0);
        assert_eq!(failure_probability(f64::NAN, 0.1, 0.5), 0.0);
        assert_eq!(failure_probability(0.2, f64::NAN, 0.5), 1.0);
    }
}
