//! The policy sections of a scenario file, `[alarm]`, `[divergence]`, `[health_change]` and
//! `[health_noise]`, as written, and their resolution into the estimator's typed settings.

use reach::alarm::AlarmSettings;
use reach::change::{ChangeResponse, ChangeSettings};
use reach::error::Num;
use reach::health_noise::HealthNoiseSettings;
use reach::recovery::DivergenceSettings;
use serde::{Deserialize, Serialize};

/// `[alarm]` as written in a scenario file.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct AlarmSection {
    /// Whether alarms are evaluated at all (default true).
    pub enabled: Option<bool>,
    /// Health threshold below which an actuator counts as degraded (default 0.5). Units: 1.
    pub threshold: Option<f64>,
    /// Raise when `P(H < threshold) > 1 - alpha` (default 0.05), in (0, 1).
    pub alpha: Option<f64>,
    /// Clear when `P(H < threshold) < clear_probability` (default 0.5), in [0, 1 - alpha].
    pub clear_probability: Option<f64>,
}

impl AlarmSection {
    /// Fill in defaults and validate; the error is `(field, message)`.
    pub fn resolve(&self) -> Result<AlarmSettings, (String, String)> {
        let d = AlarmSettings::default();
        let s = AlarmSettings {
            enabled: self.enabled.unwrap_or(d.enabled),
            threshold: self.threshold.unwrap_or(d.threshold),
            alpha: self.alpha.unwrap_or(d.alpha),
            clear_probability: self.clear_probability.unwrap_or(d.clear_probability),
        };
        if !s.threshold.is_finite() {
            return Err((
                "alarm.threshold".into(),
                format!("must be a finite number, got {}", Num(s.threshold)),
            ));
        }
        if !(s.alpha > 0.0 && s.alpha < 1.0) {
            return Err((
                "alarm.alpha".into(),
                format!("must lie strictly between 0 and 1, got {}", Num(s.alpha)),
            ));
        }
        if let Some(message) = reach::config::alpha_too_small(s.alpha) {
            return Err(("alarm.alpha".into(), message));
        }
        if !(s.clear_probability >= 0.0 && s.clear_probability <= 1.0 - s.alpha) {
            return Err((
                "alarm.clear_probability".into(),
                format!(
                    "must lie in [0, 1 - alarm.alpha] = [0, {}], got {}",
                    Num(1.0 - s.alpha),
                    Num(s.clear_probability)
                ),
            ));
        }
        Ok(s)
    }
}

/// `[divergence]` as written in a scenario file.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DivergenceSection {
    /// Whether the windowed-NIS criterion is applied (default true; failed steps are always
    /// recovered).
    pub enabled: Option<bool>,
    /// Multiple of the windowed NIS upper bound that counts as far outside (default 10).
    pub nis_factor: Option<f64>,
    /// Consecutive updates beyond it that trigger a recovery (default 100).
    pub nis_updates: Option<usize>,
    /// Consecutive updates with a biased windowed NIS test that re-open health and body
    /// (default 300; 0: off).
    pub biased_updates: Option<usize>,
}

/// The largest `[divergence] nis_factor`: a windowed NIS mean this many times its upper bound
/// is residuals about a thousand standard deviations out.
pub const MAX_NIS_FACTOR: f64 = 1e6;

/// The largest `[divergence] nis_updates` and `biased_updates`: the longest NIS window
/// ([`reach::config::MAX_WINDOW`]). Units: updates.
pub const MAX_DIVERGENCE_UPDATES: usize = reach::config::MAX_WINDOW;

impl DivergenceSection {
    /// Fill in defaults and validate; the error is `(field, message)`.
    pub fn resolve(&self) -> Result<DivergenceSettings, (String, String)> {
        let d = DivergenceSettings::default();
        let s = DivergenceSettings {
            enabled: self.enabled.unwrap_or(d.enabled),
            nis_factor: self.nis_factor.unwrap_or(d.nis_factor),
            nis_updates: self.nis_updates.unwrap_or(d.nis_updates),
            biased_updates: self.biased_updates.unwrap_or(d.biased_updates),
        };
        // Above MAX_NIS_FACTOR the criterion could never fire (1e300 was accepted): a NIS mean
        // 1e6 times its bound is residuals a thousand standard deviations out, so any larger
        // factor only disguises `enabled = false`.
        if !(s.nis_factor.is_finite() && (1.0..=MAX_NIS_FACTOR).contains(&s.nis_factor)) {
            return Err((
                "divergence.nis_factor".into(),
                format!(
                    "must lie in [1, {MAX_NIS_FACTOR:e}], got {} (to turn the NIS criterion off, \
                     set divergence.enabled = false)",
                    Num(s.nis_factor)
                ),
            ));
        }
        if s.nis_updates == 0 {
            return Err((
                "divergence.nis_updates".into(),
                "must be at least 1, got 0".into(),
            ));
        }
        // Both counts are consecutive updates: 2^63 - 1 was accepted, a criterion that never
        // fires, so `enabled = false` (or `biased_updates = 0`) in disguise. The bound is the
        // longest NIS window (`reach::config::MAX_WINDOW`, a million updates, 2.8 h at 100 Hz):
        // the test these counts act on cannot look further back, and a filter left diverged
        // or biased for hours is not being watched. A stream may be longer, but its recoveries
        // are meant within minutes, as the defaults' 100 and 300 are.
        for (field, n, off) in [
            (
                "divergence.nis_updates",
                s.nis_updates,
                "divergence.enabled = false",
            ),
            (
                "divergence.biased_updates",
                s.biased_updates,
                "divergence.biased_updates = 0",
            ),
        ] {
            if n > MAX_DIVERGENCE_UPDATES {
                return Err((
                    field.into(),
                    format!(
                        "must be at most {MAX_DIVERGENCE_UPDATES} consecutive updates (the longest \
                         NIS window; 2.8 h at 100 Hz), got {n}: a count no run reaches never \
                         fires (to turn the criterion off, set {off})"
                    ),
                ));
            }
        }
        Ok(s)
    }
}

/// `[health_change]` as written in a scenario file.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ChangeSection {
    /// Whether the short-window change detector runs (default false).
    pub enabled: Option<bool>,
    /// Window length M (default 5). Units: updates.
    pub window: Option<usize>,
    /// False-detection probability of one full window (default 1e-3), in (0, 0.5).
    pub alpha: Option<f64>,
    /// What a detection re-opens: `"health"` (default) or `"health-and-body"`.
    pub response: Option<ChangeResponse>,
}

impl ChangeSection {
    /// Fill in defaults. The values are checked with the rest of the estimator's configuration
    /// ([`reach::EstimatorConfig::validate`], which names `health_change.window` or `.alpha`).
    pub fn resolve(&self) -> ChangeSettings {
        let d = ChangeSettings::default();
        ChangeSettings {
            enabled: self.enabled.unwrap_or(d.enabled),
            window: self.window.unwrap_or(d.window),
            alpha: self.alpha.unwrap_or(d.alpha),
            response: self.response.unwrap_or(d.response),
        }
    }
}

/// `[health_noise]` as written in a scenario file.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct HealthNoiseSection {
    /// Whether the health random walk adapts (default false).
    pub adaptive: Option<bool>,
    /// The law's memory (default 0.98), in (0, 1).
    pub memory: Option<f64>,
    /// Lower bound of the adapted sd per step (default 1e-3).
    pub min_sd: Option<f64>,
    /// Upper bound of the adapted sd per step (default 0.1).
    pub max_sd: Option<f64>,
}

impl HealthNoiseSection {
    /// Fill in defaults. The values are checked with the rest of the estimator's configuration
    /// ([`reach::EstimatorConfig::validate`], which names `health_noise.memory`, `.min_sd` or
    /// `.max_sd`).
    pub fn resolve(&self) -> HealthNoiseSettings {
        let d = HealthNoiseSettings::default();
        HealthNoiseSettings {
            adaptive: self.adaptive.unwrap_or(d.adaptive),
            memory: self.memory.unwrap_or(d.memory),
            min_sd: self.min_sd.unwrap_or(d.min_sd),
            max_sd: self.max_sd.unwrap_or(d.max_sd),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_validation_names_the_field() {
        let bad = AlarmSection {
            alpha: Some(1.0),
            ..Default::default()
        };
        assert_eq!(bad.resolve().unwrap_err().0, "alarm.alpha");
        let bad = AlarmSection {
            clear_probability: Some(0.99),
            ..Default::default()
        };
        assert_eq!(bad.resolve().unwrap_err().0, "alarm.clear_probability");
        let bad = AlarmSection {
            threshold: Some(f64::INFINITY),
            ..Default::default()
        };
        assert_eq!(bad.resolve().unwrap_err().0, "alarm.threshold");
        assert_eq!(
            AlarmSection::default().resolve().unwrap(),
            AlarmSettings::default()
        );
    }

    #[test]
    fn validation_names_the_field() {
        let bad = DivergenceSection {
            nis_factor: Some(0.5),
            ..Default::default()
        };
        assert_eq!(bad.resolve().unwrap_err().0, "divergence.nis_factor");
        for f in [1e300, 1.0001e6] {
            let bad = DivergenceSection {
                nis_factor: Some(f),
                ..Default::default()
            };
            let (field, why) = bad.resolve().unwrap_err();
            assert_eq!(field, "divergence.nis_factor");
            assert!(why.contains("enabled = false"), "{why}");
        }
        for f in [1.0, MAX_NIS_FACTOR] {
            let ok = DivergenceSection {
                nis_factor: Some(f),
                ..Default::default()
            };
            assert_eq!(ok.resolve().unwrap().nis_factor, f);
        }
        let bad = DivergenceSection {
            nis_updates: Some(0),
            ..Default::default()
        };
        assert_eq!(bad.resolve().unwrap_err().0, "divergence.nis_updates");
        assert_eq!(
            DivergenceSection::default().resolve().unwrap(),
            DivergenceSettings::default()
        );
    }

    #[test]
    fn left_out_change_keys_take_the_default() {
        assert_eq!(
            ChangeSection::default().resolve(),
            ChangeSettings::default()
        );
        let on = ChangeSection {
            enabled: Some(true),
            ..Default::default()
        }
        .resolve();
        assert!(on.enabled);
        assert_eq!((on.window, on.alpha), (5, 1e-3));
        assert_eq!(on.response, ChangeResponse::Health);
    }
}
