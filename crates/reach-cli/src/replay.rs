//! `reach replay`: a recorded trial log read whole and fed to the one [`reach::Estimator`], row
//! by row, exactly as `reach stream` feeds it (so both give the same estimates).
//!
//! The estimator steps on the scenario's time grid (`run.dt`); a log whose median period
//! differs from it by more than [`PERIOD_TOLERANCE`](crate::log_input::PERIOD_TOLERANCE) is refused. Raw sensor columns go through
//! the calibration ([`Feed`]); the delay correction, stiffness scales, covariance resets and
//! health restart are the estimator's ([`LabOptions`]).
//!
//! Outputs are those of `reach simulate` except `truth.csv` (a log has no truth): the record's
//! "truth" samples hold the log's `health_i` columns (NaN when absent), the measured angles as
//! bends, the commanded full-health torques, and the filter's posterior-mean body for the MCAP
//! body view.

use std::time::Instant;

use reach::metrics;
use reach::{Estimator, EstimatorError, RunRecord, Sample, TruthSample};

use crate::log_input::{Feed, LabOptions};
use crate::scenario::Scenario;
use crate::trial::TrialLog;

/// Why a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Inputs do not fit together (bad input: names the file or option).
    #[error("{0}")]
    Input(String),
    /// The estimator failed.
    #[error(transparent)]
    Estimator(#[from] EstimatorError),
}

/// A replay's record and what it ran with.
pub struct Replay {
    /// The run record (see the module notes for what "truth" holds).
    pub record: RunRecord,
    /// The scenario used (duration = the log's length).
    pub scenario: Scenario,
    /// Median sample period of the log. Units: s.
    pub period: f64,
}

/// Measured angles of every row (rad): raw through the calibration, or the bend columns, for
/// the scenario's sensors.
pub fn angles(
    sc: &Scenario,
    log: &TrialLog,
    opts: &LabOptions,
) -> Result<Vec<Vec<f64>>, ReplayError> {
    let feed = Feed::new(sc, &log.header, opts.calibration.as_ref())
        .map_err(|m| ReplayError::Input(format!("{}: {m}", log.file)))?;
    let mut present = vec![false; feed.dim()];
    Ok(log
        .rows
        .iter()
        .map(|r| {
            let mut z = vec![0.0; feed.dim()];
            feed.fill(r, &mut z, &mut present);
            z
        })
        .collect())
}

/// Run REACH over a log.
pub fn replay(base: &Scenario, log: &TrialLog, opts: &LabOptions) -> Result<Replay, ReplayError> {
    let wall = Instant::now();
    let input = |m: String| ReplayError::Input(format!("{}: {m}", log.file));
    let period = log.period();
    crate::log_input::check_period(period, base).map_err(input)?;
    let feed = Feed::new(base, &log.header, opts.calibration.as_ref()).map_err(input)?;
    let cfg = opts.estimator_config(base);
    let mut est = Estimator::from_config(&cfg).map_err(|e| match e {
        EstimatorError::Config(c) => input(format!("{c}")),
        e => ReplayError::Estimator(e),
    })?;
    let mut sc = base.clone();
    let t0 = log.rows[0].t;
    sc.duration = log.rows.last().map_or(0.0, |r| r.t) - t0;
    let n = log.header.n;
    let m = feed.dim();
    let mut rec = RunRecord {
        t: Vec::with_capacity(log.rows.len()),
        truth: Vec::with_capacity(log.rows.len()),
        measurement_names: sc
            .sensors
            .iter()
            .flat_map(|s| s.component_names())
            .collect(),
        measurements: Vec::with_capacity(log.rows.len()),
        estimate: Vec::with_capacity(log.rows.len()),
        state_dim: est.model().state_dim(),
        filter_substeps: est.model().substeps(),
        ..RunRecord::default()
    };
    let mut z = vec![0.0; m];
    let mut present = vec![false; m];
    for row in &log.rows {
        feed.fill(row, &mut z, &mut present);
        let start = Instant::now();
        let e = est
            .push(&Sample::new(row.t, &z, &present))
            .map_err(|e| match e {
                EstimatorError::Sample { t, reason } => {
                    input(format!("row at t = {t} s: {reason}"))
                }
                e => ReplayError::Estimator(e),
            })?;
        rec.filter_time += start.elapsed();
        rec.push_estimate(e);
        let nodes = est.node_positions();
        let t_model = row.t - cfg.delay_s;
        rec.t.push(row.t);
        rec.truth.push(TruthSample {
            head: nodes[0],
            heading: f64::NAN,
            com: [f64::NAN, f64::NAN],
            com_vel: [f64::NAN, f64::NAN],
            bends: z.clone(),
            torques: (0..n).map(|i| sc.gait.torque(i, t_model)).collect(),
            health: row.health.clone().unwrap_or_else(|| vec![f64::NAN; n]),
            nodes,
        });
        rec.measurements.push(
            z.iter()
                .zip(&present)
                .map(|(&v, &p)| p.then_some(v))
                .collect(),
        );
    }
    let change = log.header.has_health().then(|| {
        let truth_h: Vec<Vec<f64>> = rec.truth.iter().map(|s| s.health.clone()).collect();
        metrics::change_times_of_series(&rec.t, &truth_h, cfg.filter.initial_health)
    });
    rec.finish(&est, change.as_deref(), sc.duration);
    rec.wall_time = wall.elapsed();
    Ok(Replay {
        record: rec,
        scenario: sc,
        period,
    })
}
