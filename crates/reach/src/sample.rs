//! What goes into the estimator per sample and what comes out.

use reach_filter::Verdict;

use crate::alarm::AlarmEvent;
use crate::recovery::RecoveryCause;

/// How the estimator crosses the samples missing before this one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GapPolicy {
    /// A full sigma-point prediction per missing filter step.
    #[default]
    Predict,
    /// The mean through one model step per missing filter step, `Q` added per step: how a live
    /// stream that dropped samples to catch up crosses them cheaply.
    Coast,
}

/// One sample: a time stamp and whatever measurements are present.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Time stamp of the measurement (before the delay correction). Units: s.
    pub t: f64,
    /// One value per measurement row (sensor order of the configuration). Units: those of
    /// each sensor (rad, m/s², rad/s, m).
    pub z: &'a [f64],
    /// Whether each row is present; a present row with a non-finite value counts as missing.
    pub present: &'a [bool],
    /// How to cross the filter steps before this sample.
    pub gap: GapPolicy,
}

impl<'a> Sample<'a> {
    /// A sample crossing any gap with full predictions.
    pub fn new(t: f64, z: &'a [f64], present: &'a [bool]) -> Sample<'a> {
        Sample {
            t,
            z,
            present,
            gap: GapPolicy::Predict,
        }
    }
}

/// The estimate after a sample. Its buffers are allocated once, with the estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Time stamp of the sample it answers. Units: s.
    pub t: f64,
    /// Estimated health per actuator. Units: 1.
    pub health: Vec<f64>,
    /// Its standard deviation. Units: 1.
    pub sd: Vec<f64>,
    /// NIS of this update (`None`: no update this sample). Units: 1.
    pub nis: Option<f64>,
    /// Measurement rows in this update.
    pub dof: usize,
    /// Windowed NIS mean. Units: 1.
    pub window_mean: Option<f64>,
    /// Lower bound of the windowed NIS. Units: 1.
    pub lower: Option<f64>,
    /// Upper bound of the windowed NIS. Units: 1.
    pub upper: Option<f64>,
    /// The window's verdict (`None`: no update this sample).
    pub verdict: Option<Verdict>,
    /// Set when the filter recovered from divergence at this sample.
    pub recovery: Option<RecoveryCause>,
    /// Whether each actuator's health alarm is raised after this sample.
    pub alarms: Vec<bool>,
    /// Alarm events this sample caused (raised / cleared), possibly none.
    pub events: Vec<AlarmEvent>,
}

impl Estimate {
    pub(crate) fn new(n_act: usize) -> Estimate {
        Estimate {
            t: 0.0,
            health: vec![0.0; n_act],
            sd: vec![0.0; n_act],
            nis: None,
            dof: 0,
            window_mean: None,
            lower: None,
            upper: None,
            verdict: None,
            recovery: None,
            alarms: vec![false; n_act],
            events: Vec::with_capacity(n_act),
        }
    }

    /// The verdict as written in CSV and JSON (`consistent`, `biased`, `conservative`, or empty
    /// without an update).
    pub fn verdict_str(&self) -> &'static str {
        match self.verdict {
            None => "",
            Some(Verdict::Consistent) => "consistent",
            Some(Verdict::Biased) => "biased",
            Some(Verdict::Conservative) => "conservative",
        }
    }
}
