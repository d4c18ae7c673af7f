//! The estimator's per-sample contract, checked on an arbitrary byte string decoded into a
//! sample sequence. Shared by the fuzz target (`fuzz/fuzz_targets/estimator.rs`) and the seeded
//! regression test (`tests/estimator_props.rs`), so both check the same properties:
//!
//! - `push` never panics;
//! - after `Ok` the estimate answers the sample's time and every number in it (health, sd, NIS,
//!   window, bounds, the filter mean) is finite, health within the configured bounds;
//! - time: a non-finite stamp, a stamp not after the estimator's time (after the delay
//!   correction) or a gap beyond `max_gap_s` is refused with that `SampleProblem`, and a refused
//!   sample leaves the estimator exactly as it was (counters, estimate, mean bit for bit);
//! - recoveries: `counters.recoveries` equals the recovery log's length, `skipped_steps` the
//!   logged recoveries that skipped their step, and a push's estimate carries a recovery cause
//!   exactly when that push added to the log;
//! - a filter error beyond recovery (`EstimatorError::Filter`) is a failure too: the estimator
//!   promises it recovers from every failed step.

use reach::{EstimatorConfig, EstimatorError, GapPolicy, Sample, SampleProblem};

/// What one decoded sequence did.
#[derive(Debug, Default, Clone, Copy)]
pub struct CaseStats {
    /// Samples pushed.
    pub pushed: u64,
    /// Pushes accepted.
    pub accepted: u64,
    /// Pushes refused for their time.
    pub refused: u64,
    /// Recoveries over the sequence.
    pub recoveries: u64,
    /// Skipped filter steps over the sequence.
    pub skipped_steps: u64,
}

/// Byte source: exhausted input reads as zeros and ends the sequence.
struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl Bytes<'_> {
    fn done(&self) -> bool {
        self.pos >= self.data.len()
    }
    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    fn f64(&mut self) -> f64 {
        let mut b = [0u8; 8];
        for v in &mut b {
            *v = self.u8();
        }
        f64::from_le_bytes(b)
    }
}

const SPECIAL: [f64; 10] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    0.0,
    f64::MIN_POSITIVE,
    1e6,
    -3.5,
    f64::MAX,
];

/// The configurations a case can run on (the first byte picks one): cheap ones, with a short
/// `max_gap_s` so that one push costs at most a few dozen filter steps.
pub fn configs() -> Vec<EstimatorConfig> {
    use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};
    let mut def = Scenario::from_toml(DEFAULT_SCENARIO, "default")
        .unwrap()
        .estimator_config();
    def.filter.parallel = false;
    def.max_gap_s = 0.25;
    // The default fish with the body-covariance reset and the NIS divergence criterion armed
    // early, so that NIS recoveries happen within a short sequence.
    let mut reset = def.clone();
    reset.filter.reset_body_covariance = true;
    reset.divergence.nis_updates = 3;
    reset.divergence.nis_factor = 1.0;
    reset.consistency.window = 3;
    reset.delay_s = 0.05;
    reset.steps_per_sample = 2;
    // The lab robot: modal reset, low-rank sigma points, health restart after the ramp.
    let mut lab = Scenario::from_toml(reach_cli::lab::UCSD3_SCENARIO, "ucsd-3")
        .unwrap()
        .estimator_config();
    lab.filter.parallel = false;
    lab.delay_s = 0.1;
    lab.max_gap_s = 1.0;
    lab.gait.ramp_s = lab.gait.ramp_s.min(0.5);
    // The paired simplex set, which keeps the reversed factor and downdates it, on the default
    // with resets and recoveries, and with the lab robot's low-rank points.
    let mut paired = reset.clone();
    paired.filter.sigma = reach::SigmaKind::PairedSimplex;
    let mut lab_paired = lab.clone();
    lab_paired.filter.sigma = reach::SigmaKind::PairedSimplex;
    vec![def, reset, lab, paired, lab_paired]
}

/// Decode `data` into a sample sequence on one of `configs` and check the contract on every
/// push. Panics (with the sample's index) on a violation.
pub fn check_case(configs: &[EstimatorConfig], data: &[u8]) -> CaseStats {
    let mut b = Bytes { data, pos: 0 };
    let cfg = &configs[b.u8() as usize % configs.len()];
    let mut est = reach::Estimator::from_config(cfg).expect("a valid configuration builds");
    let m = est.model().measurement_dim();
    let dt = cfg.dt;
    let (lo, hi) = (cfg.filter.health_bounds[0], cfg.filter.health_bounds[1]);
    let mut z = vec![0.0; m];
    let mut present = vec![false; m];
    let mut stats = CaseStats::default();
    // The time the generator advances from (the last accepted stamp, so that refusals do not
    // run away with it) and the estimator's model time as the contract predicts it.
    let mut t = 0.0f64;
    let mut model_t: Option<f64> = None;
    let mut last_stamp = f64::NAN;
    let mut k = 0usize;
    while !b.done() && k < 400 {
        k += 1;
        let op = b.u8();
        let arg = (op >> 3) as f64;
        let t_new = match op & 7 {
            0..=3 => t + dt * (1.0 + (op >> 3 & 3) as f64),
            4 => t + dt * arg / 32.0,
            5 => t - dt * (arg + 1.0),
            6 => match op >> 3 & 7 {
                0 => f64::NAN,
                1 => f64::INFINITY,
                2 => f64::NEG_INFINITY,
                3 => t,
                4 => t + 2.0 * cfg.max_gap_s,
                5 => -1e9,
                6 => b.f64(),
                _ => t + cfg.max_gap_s,
            },
            _ => t + b.u16() as f64 * 1e-4,
        };
        let flags = b.u8();
        let gap = if flags & 1 == 1 {
            GapPolicy::Coast
        } else {
            GapPolicy::Predict
        };
        if flags & 2 == 2 {
            // A model blowing up over the next few filter steps.
            let from = model_t.unwrap_or(0.0);
            let len = cfg.filter_dt() * f64::from(flags >> 2 & 7);
            est.inject_fault(Some((from, from + len)));
        } else if flags & 4 == 4 {
            est.inject_fault(None);
        }
        for (v, p) in z.iter_mut().zip(present.iter_mut()) {
            let c = b.u8();
            (*v, *p) = match c >> 6 {
                0 => (*v, false),
                1 => ((f64::from(c & 63) - 32.0) / 32.0 * 0.2, true),
                2 => (SPECIAL[(c & 63) as usize % SPECIAL.len()], true),
                _ => (b.f64(), true),
            };
        }
        stats.pushed += 1;
        let expected = expected_time_verdict(cfg, model_t, last_stamp, t_new);
        let counters = *est.counters();
        let estimate = est.estimate().clone();
        let mean: Vec<u64> = est.filter().state().iter().map(|v| v.to_bits()).collect();
        let n_log = est.recoveries().len();
        let sample = Sample {
            t: t_new,
            z: &z,
            present: &present,
            gap,
        };
        match est.push(&sample) {
            Ok(e) => {
                assert!(
                    expected.is_none(),
                    "sample {k}: t = {t_new} accepted, expected {expected:?}"
                );
                stats.accepted += 1;
                assert_eq!(e.t.to_bits(), t_new.to_bits(), "sample {k}: estimate time");
                for (i, (&h, &sd)) in e.health.iter().zip(&e.sd).enumerate() {
                    assert!(
                        h.is_finite() && sd.is_finite(),
                        "sample {k}: A{i}: {h} ± {sd}"
                    );
                    assert!(
                        (lo..=hi).contains(&h),
                        "sample {k}: A{i}: {h} outside bounds"
                    );
                    assert!(sd >= 0.0, "sample {k}: A{i}: sd {sd}");
                }
                for v in [e.nis, e.window_mean, e.lower, e.upper]
                    .into_iter()
                    .flatten()
                {
                    assert!(v.is_finite(), "sample {k}: NIS field {v}");
                }
                let recovered = e.recovery.is_some();
                assert!(
                    est.filter().state().iter().all(|v| v.is_finite()),
                    "sample {k}: non-finite filter mean"
                );
                let c = est.counters();
                assert_eq!(c.samples, counters.samples + 1, "sample {k}");
                let log = est.recoveries();
                assert_eq!(
                    recovered,
                    log.len() > n_log,
                    "sample {k}: recovery flag vs log"
                );
                // Whether the first sample anchors at 0 or at itself, the estimator ends on it.
                model_t = Some(t_new - cfg.delay_s);
                last_stamp = t_new;
                t = t_new;
                assert_eq!(est.model_time(), model_t, "sample {k}: model time");
            }
            Err(EstimatorError::Sample { t: et, reason }) => {
                assert_eq!(
                    Some(&reason),
                    expected.as_ref(),
                    "sample {k}: t = {t_new} refused for {reason}"
                );
                assert_eq!(et.to_bits(), t_new.to_bits());
                stats.refused += 1;
                assert_eq!(*est.counters(), counters, "sample {k}: refused but counted");
                // Compared with the time apart: it is NaN before the first sample.
                let mut now = est.estimate().clone();
                assert_eq!(now.t.to_bits(), estimate.t.to_bits(), "sample {k}");
                now.t = estimate.t;
                let mut was = estimate.clone();
                (now.t, was.t) = (0.0, 0.0);
                assert_eq!(now, was, "sample {k}: refused but changed");
                assert!(
                    est.filter()
                        .state()
                        .iter()
                        .map(|v| v.to_bits())
                        .eq(mean.iter().copied()),
                    "sample {k}: refused but the mean moved"
                );
                assert_eq!(est.recoveries().len(), n_log);
            }
            Err(e) => panic!("sample {k}: t = {t_new}: error beyond recovery: {e}"),
        }
        let c = est.counters();
        let log = est.recoveries();
        assert_eq!(
            c.recoveries as usize,
            log.len(),
            "sample {k}: recovery count"
        );
        assert_eq!(
            c.skipped_steps as usize,
            log.iter().filter(|r| r.skipped).count(),
            "sample {k}: skipped steps"
        );
    }
    stats.recoveries = est.counters().recoveries;
    stats.skipped_steps = est.counters().skipped_steps;
    stats
}

/// The time rule of `Estimator::push`: `None` when a stamp `t` is acceptable after model time
/// `model_t` (`None`: no sample yet), else the refusal expected.
fn expected_time_verdict(
    cfg: &EstimatorConfig,
    model_t: Option<f64>,
    last_stamp: f64,
    t: f64,
) -> Option<SampleProblem> {
    if !t.is_finite() {
        return Some(SampleProblem::NonFiniteTime);
    }
    let from = model_t?;
    let tm = t - cfg.delay_s;
    if tm <= from {
        return Some(SampleProblem::NotIncreasing {
            previous: last_stamp,
        });
    }
    if tm - from > cfg.max_gap_s {
        return Some(SampleProblem::Gap {
            gap: tm - from,
            max: cfg.max_gap_s,
        });
    }
    None
}
