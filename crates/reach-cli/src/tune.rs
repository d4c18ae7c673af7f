//! `reach tune`: scale the process noise (and optionally the measurement noise) until the
//! windowed NIS test passes, by measurement rather than by hand.
//!
//! The mean NIS per measured row, `eps/nz`, is 1 for a consistent filter, and it falls as Q (or
//! R) grows because S grows with both. So a bisection in log-scale on the factor that brings the
//! run's mean `eps/nz` to 1 finds the consistent noise level; the factor actually returned is
//! the tried one with the highest consistent fraction (ties: closest to mean 1).

use serde::Serialize;

use crate::run::{self, RunError, RunOptions};
use crate::scenario::Scenario;

/// Quality of one tried noise level.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TunePoint {
    /// Factor on the Q variances. Units: 1.
    pub q_scale: f64,
    /// Factor on the R variances. Units: 1.
    pub r_scale: f64,
    /// Mean NIS per measured row over the run (1 when consistent).
    pub mean_nis_per_row: f64,
    /// Share of updates whose windowed NIS lies inside its bounds.
    pub consistency_fraction: f64,
    /// RMS health error over the last second.
    pub rms: f64,
    /// Rise time of the changed actuator(s). Units: s.
    pub rise_time_s: Option<f64>,
}

/// What `tune` found.
#[derive(Debug, Clone, Serialize)]
pub struct TuneReport {
    /// The scenario as given.
    pub before: TunePoint,
    /// The chosen scaling.
    pub after: TunePoint,
    /// Every point tried, in order.
    pub tried: Vec<TunePoint>,
    /// The target consistent fraction, 1 - alpha.
    pub target_fraction: f64,
}

/// Apply variance scale factors to a scenario's noise settings.
pub fn scaled(sc: &Scenario, q_scale: f64, r_scale: f64) -> Scenario {
    let mut s = sc.clone();
    let k = q_scale.sqrt();
    s.filter.q_position_sd *= k;
    s.filter.q_rate_sd *= k;
    s.filter.q_health_sd *= k;
    for r in &mut s.filter_covariance {
        for c in r {
            *c *= r_scale;
        }
    }
    s
}

fn evaluate(sc: &Scenario, q_scale: f64, r_scale: f64) -> Result<TunePoint, RunError> {
    let rec = run::run(&scaled(sc, q_scale, r_scale), &RunOptions::default())?;
    let (sum, rows) = rec
        .estimate
        .iter()
        .filter_map(|e| e.nis.map(|n| (n, e.dof)))
        .fold((0.0, 0usize), |(s, r), (n, d)| (s + n, r + d));
    let m = rec.metrics.expect("a filter run has metrics");
    Ok(TunePoint {
        q_scale,
        r_scale,
        mean_nis_per_row: if rows > 0 {
            sum / rows as f64
        } else {
            f64::NAN
        },
        consistency_fraction: m.consistency_fraction,
        rms: m.rms,
        rise_time_s: m.rise_time_s,
    })
}

fn better(a: &TunePoint, b: &TunePoint) -> bool {
    let da = (a.mean_nis_per_row.ln()).abs();
    let db = (b.mean_nis_per_row.ln()).abs();
    a.consistency_fraction > b.consistency_fraction + 1e-12
        || ((a.consistency_fraction - b.consistency_fraction).abs() <= 1e-12 && da < db)
}

/// Tune the scenario's Q (and R when `tune_r`): `iterations` bisection steps per factor over
/// variance scales in [1e-4, 1e4].
pub fn tune(sc: &Scenario, tune_r: bool, iterations: usize) -> Result<TuneReport, RunError> {
    let before = evaluate(sc, 1.0, 1.0)?;
    let mut tried = vec![before];
    let mut best = before;
    let bisect =
        |tried: &mut Vec<TunePoint>, best: &mut TunePoint, on_q: bool| -> Result<(), RunError> {
            let (mut lo, mut hi) = (-4.0f64, 4.0f64);
            for _ in 0..iterations {
                let mid = 0.5 * (lo + hi);
                let s = 10f64.powf(mid);
                let p = if on_q {
                    evaluate(sc, s, best.r_scale)?
                } else {
                    evaluate(sc, best.q_scale, s)?
                };
                tried.push(p);
                if better(&p, best) {
                    *best = p;
                }
                // Too large a mean NIS means the filter is overconfident: more noise.
                if !p.mean_nis_per_row.is_finite() || p.mean_nis_per_row > 1.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            Ok(())
        };
    bisect(&mut tried, &mut best, true)?;
    if tune_r {
        bisect(&mut tried, &mut best, false)?;
    }
    Ok(TuneReport {
        before,
        after: best,
        tried,
        target_fraction: 1.0 - sc.alpha,
    })
}
