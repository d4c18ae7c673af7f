//! `reach replay`: a recorded trial log read whole and fed to the one [`reach::Estimator`], row
//! by row, exactly as `reach stream` feeds it (so both give the same estimates).
//!
//! The estimator steps on the scenario's time grid (`run.dt`); a log whose clock, judged on its
//! first intervals as `reach stream` judges it ([`check_clock`](crate::log_input::check_clock)),
//! differs from it by more than [`PERIOD_TOLERANCE`](crate::log_input::PERIOD_TOLERANCE) is refused. Raw sensor columns go through
//! the calibration ([`Feed`]); the delay correction, stiffness scales, covariance resets and
//! health restart are the estimator's ([`LabOptions`]).
//!
//! Outputs are those of `reach simulate` except `truth.csv` (a log has no truth): the record's
//! "truth" samples hold the log's `health_i` columns (NaN when absent), the measured angles as
//! bends, the commanded full-health torques, and the filter's posterior-mean body for the MCAP
//! body view.

use std::time::Instant;

use reach::error::Num;
use reach::metrics;
use reach::{Estimator, EstimatorError, RunRecord, Sample, TruthSample};

use crate::log_input::{Feed, LabOptions};
use crate::samples::SampleLog;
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

/// Run REACH over a trial log (its rows through the [`Feed`]).
pub fn replay(base: &Scenario, log: &TrialLog, opts: &LabOptions) -> Result<Replay, ReplayError> {
    let samples =
        SampleLog::from_trial(base, log, opts.calibration.as_ref()).map_err(ReplayError::Input)?;
    replay_samples(base, &samples, opts)
}

/// Run REACH over a log's samples (any input format, see [`crate::samples`]).
pub fn replay_samples(
    base: &Scenario,
    log: &SampleLog,
    opts: &LabOptions,
) -> Result<Replay, ReplayError> {
    replay_samples_with_progress(base, log, opts, None)
}

/// [`replay_samples`], calling `progress` after each sample with the samples done
/// (`log.len()` in all); it runs on the estimator's hot path, so it must not allocate (see
/// [`crate::progress`]).
pub fn replay_samples_with_progress(
    base: &Scenario,
    log: &SampleLog,
    opts: &LabOptions,
    progress: Option<&dyn Fn(u64)>,
) -> Result<Replay, ReplayError> {
    let wall = Instant::now();
    let input = |m: String| ReplayError::Input(format!("{}: {m}", log.file));
    let period = log.period();
    let intervals: Vec<f64> = log
        .t
        .windows(2)
        .take(crate::log_input::CLOCK_INTERVALS)
        .map(|w| w[1] - w[0])
        .collect();
    crate::log_input::check_clock(&intervals, base).map_err(input)?;
    // A replay keeps a record per row as a simulated run does, so it has the run's bound: a
    // log of 1e7 rows would ask for 13 GB before writing anything.
    let steps = log.len().saturating_sub(1);
    if steps as f64 > crate::scenario::MAX_STEPS {
        return Err(input(format!(
            "{} rows, {steps:e} steps, more than {:e} ({})",
            log.len(),
            crate::scenario::MAX_STEPS,
            crate::scenario::MAX_STEPS_WHY
        )));
    }
    let m = log.names.len();
    if m != crate::samples::measurement_names(base).len() {
        return Err(input(format!(
            "{m} measurement rows but the scenario ({}) has {}",
            base.source,
            crate::samples::measurement_names(base).len()
        )));
    }
    // A log without a single sample (every sensor cell empty) was replayed as a run that went
    // well: the filter only predicted, and its health drifted by Q alone (the sweep of
    // 2026-12-24).
    if log.z.iter().all(|z| z.iter().all(|v| v.is_nan())) {
        return Err(input(format!(
            "no row holds a sample: all {m} measurement(s) ({}) are empty in all {} rows, so \
             the filter would only predict",
            crate::samples::first_names(&log.names),
            log.len()
        )));
    }
    // The metrics compare the estimate with the known health on every sample: an empty
    // `health_i` cell was read as NaN, and the run was rated "poor" with an RMS of null.
    if let Some(h) = &log.health {
        let empty = |i: usize| h.iter().filter(|row| row[i].is_nan()).count();
        if let Some((i, k)) = (0..h.first().map_or(0, Vec::len))
            .find_map(|i| h.iter().position(|row| row[i].is_nan()).map(|k| (i, k)))
        {
            return Err(input(format!(
                "column health_{}: empty at t = {} s ({} of {} rows): the metrics compare the \
                 estimate with the known health on every row; fill it in, or leave the \
                 health_i columns out",
                i + 1,
                Num(log.t[k]),
                empty(i),
                log.len()
            )));
        }
    }
    let cfg = opts.estimator_config(base);
    let mut est = Estimator::from_config(&cfg).map_err(|e| match e {
        EstimatorError::Config(c) => ReplayError::Input(opts.config_error(&c, &log.file)),
        e => ReplayError::Estimator(e),
    })?;
    let mut sc = base.clone();
    let t0 = log.t[0];
    sc.duration = log.t.last().map_or(0.0, |t| *t) - t0;
    let n = sc.n_actuators();
    // The record's per-actuator "bends": the measured bend where a bend sensor sits.
    let mut bend_row = vec![None; n];
    let mut off = 0;
    for s in &sc.sensors {
        if let (assrsim::SensorKind::Bend, Some(a)) = (s.kind, s.actuator) {
            bend_row[a - 1] = Some(off);
        }
        off += s.dim();
    }
    let mut rec = RunRecord {
        t: Vec::with_capacity(log.len()),
        truth: Vec::with_capacity(log.len()),
        measurement_names: log.names.clone(),
        measurements: Vec::with_capacity(log.len()),
        estimate: Vec::with_capacity(log.len()),
        state_dim: est.model().state_dim(),
        filter_substeps: est.model().substeps(),
        filter_structural_damping: est.model().model().structural_damping(),
        ..RunRecord::default()
    };
    let mut present = vec![false; m];
    for (k, (&t, z)) in log.t.iter().zip(&log.z).enumerate() {
        for (p, v) in present.iter_mut().zip(z) {
            *p = v.is_finite();
        }
        let start = Instant::now();
        let e = est
            .push(&Sample::new(t, z, &present))
            .map_err(|e| match e {
                EstimatorError::Sample { t, reason } => {
                    input(format!("row at t = {} s: {reason}", reach::error::Num(t)))
                }
                e => ReplayError::Estimator(e),
            })?;
        rec.filter_time += start.elapsed();
        rec.push_estimate(e);
        let nodes = est.node_positions();
        let head = nodes[0];
        rec.estimated_nodes.push(nodes);
        rec.estimated_head_covariance.push(est.head_covariance());
        let t_model = t - cfg.delay_s;
        rec.t.push(t);
        rec.truth.push(TruthSample {
            head,
            heading: f64::NAN,
            com: [f64::NAN, f64::NAN],
            com_vel: [f64::NAN, f64::NAN],
            bends: bend_row
                .iter()
                .map(|r| r.map_or(f64::NAN, |r| z[r]))
                .collect(),
            torques: (0..n).map(|i| sc.gait.torque(i, t_model)).collect(),
            health: log
                .health
                .as_ref()
                .map(|h| h[k].clone())
                .unwrap_or_else(|| vec![f64::NAN; n]),
            // No true body: the scene draws the estimate alone.
            nodes: Vec::new(),
        });
        rec.measurements.push(
            z.iter()
                .zip(&present)
                .map(|(&v, &p)| p.then_some(v))
                .collect(),
        );
        if let Some(p) = progress {
            p(k as u64 + 1);
        }
    }
    let change = log.health.is_some().then(|| {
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
