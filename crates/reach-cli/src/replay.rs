//! `reach replay`: REACH on a recorded trial log (experiment notes, "Trial logs").
//!
//! The filter runs at the log's own rate: the REACH model is built with `dt` = the log's median
//! sample period and the simulator sub-steps internally. Raw sensor columns go through the
//! calibration; a measurement delay correction relabels the sample stamped t as the body at
//! `t - delay_s`; rows dropped by `--skip-bad-rows` (and any other gap longer than 1.5 periods)
//! become predict-only steps (missing measurements).
//!
//! Outputs are those of `reach simulate` except `truth.csv` (a log has no truth): the record's
//! "truth" samples hold the log's `health_i` columns (NaN when absent), the measured angles as
//! bends, the commanded full-health torques, and the filter's posterior-mean body for the MCAP
//! body view.

use std::time::{Duration, Instant};

use assrsim::{Sensor, SensorKind};
use reach_filter::ProcessModel;

use crate::calibrate::Calibration;
use crate::lab::scale_stiffness;
use crate::metrics;
use crate::run::{EstimateSample, Reach, RunError, RunRecord, TruthSample};
use crate::scenario::Scenario;
use crate::trial::{SignalKind, TrialLog};

/// Why a replay could not start (bad input; names the file or option).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Inputs do not fit together.
    #[error("{0}")]
    Input(String),
    /// The filter failed.
    #[error(transparent)]
    Run(#[from] RunError),
}

/// Replay options.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// Sensor calibration (required for `raw_i` logs).
    pub calibration: Option<Calibration>,
    /// Per-actuator stiffness scales applied to the filter model.
    pub stiffness: Option<Vec<f64>>,
    /// Measurement delay to correct. Units: s.
    pub delay_s: f64,
    /// Keep the body-state covariance from growing: after every update the `[q; qdot]` block
    /// is reset to the scenario's P0 (and its cross-covariance with health to zero), the
    /// health block is kept. The body's absolute pose and swimming speed are not observable
    /// from bend sensors; without the reset their variance grows until sigma points crush
    /// elements (see docs/results/replay.md).
    pub reset_body_covariance: bool,
    /// Filter steps per log sample (>= 1; `reach replay` uses 1): the filter predicts `m - 1`
    /// times without a measurement between samples and updates on the m-th. The simulation
    /// work is about the same (the sub-step count per prediction shrinks with the step), but
    /// every prediction redraws its sigma points, and the modal reset's low-rank factor
    /// ([`crate::scenario::FilterSettings::modal_sigma_points`]) serves only the first
    /// prediction after an update, so `m = 1` is the cheap setting there. The scenario's
    /// process noise is per filter step.
    pub steps_per_sample: usize,
    /// Restart the health estimate (mean and covariance back to the scenario's initial values)
    /// when the pump ramp-up ends (see [`CovarianceReset::restart_health`]). `reach replay`
    /// sets it unless `--no-health-restart` is given; `Default` leaves it off, so a library
    /// caller gets the plain filter (as `reach stream` runs it).
    pub restart_health_after_ramp: bool,
}

/// Frequency below which a mode counts as a rigid-body mode (not given the modal variance).
/// Units: Hz.
const RIGID_MODE_HZ: f64 = 0.02;

fn filter_error(source: reach_filter::FilterError) -> RunError {
    RunError::Filter {
        t: f64::NAN,
        source,
    }
}

/// Workspace of replay's covariance resets (the per-sample body reset and the health restart):
/// the modal analysis of the filter model and the factor buffers, so that the modal reset with
/// [`crate::scenario::FilterSettings::modal_sigma_points`] allocates nothing per sample. (The
/// full-matrix forms still build an `n x n` matrix per call.)
pub struct CovarianceReset {
    modal: assrsim::ModalAnalysis,
    state: assrsim::State,
    /// `n x (2 n_dof + n_health)`: the factor handed to the filter (its first r columns).
    factor: faer::Mat<f64>,
    /// Health block and its Cholesky factor.
    health: faer::Mat<f64>,
    mem: faer::dyn_stack::MemBuffer,
}

/// Which health block a reset installs.
#[derive(Clone, Copy)]
enum HealthBlock {
    /// The filter's current one.
    Current,
    /// `v I` (the restart's P0).
    Diagonal(f64),
}

impl CovarianceReset {
    /// Buffers for `reach`'s filter model (allocates).
    pub fn new(reach: &Reach) -> CovarianceReset {
        let model = reach.model.model();
        let n = reach.model.state_dim();
        let nh = n - reach.model.health_offset();
        let nd = reach.model.n_dof();
        CovarianceReset {
            modal: assrsim::ModalAnalysis::new(model),
            state: model.initial_state(),
            factor: faer::Mat::zeros(n, 2 * nd + nh),
            health: faer::Mat::zeros(nh, nh),
            mem: faer::dyn_stack::MemBuffer::new(
                faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
                    nh.max(1),
                    faer::Par::Seq,
                    Default::default(),
                ),
            ),
        }
    }

    /// Reset the body block of the filter covariance to P0 (see
    /// [`ReplayOptions::reset_body_covariance`]): the diagonal P0, or the modal form when the
    /// scenario sets `reset_modes_below_hz`.
    pub fn reset(&mut self, reach: &mut Reach, sc: &Scenario) -> Result<(), RunError> {
        match sc.filter.reset_modes_below_hz {
            None => shrink_body_covariance(reach, sc, 1.0),
            Some(fc) => self.modal(reach, sc, fc, HealthBlock::Current),
        }
    }

    /// Put the health estimate back to the scenario's initial health and its covariance to
    /// P0's health block (no cross-covariance with the body): used when the pump ramp-up ends,
    /// since during the ramp the torque amplitude and the health multiply each other and what
    /// the filter learned of health then reflects the ramp model more than the actuator.
    pub fn restart_health(&mut self, reach: &mut Reach, sc: &Scenario) -> Result<(), RunError> {
        let n = reach.model.state_dim();
        let off = reach.model.health_offset();
        let mut x = reach.ukf.state().to_vec();
        x[off..]
            .iter_mut()
            .for_each(|h| *h = sc.filter.initial_health);
        let v = sc.filter.p0_health_sd * sc.filter.p0_health_sd;
        reach.ukf.set_state(&x).map_err(filter_error)?;
        if let (true, Some(fc)) = (sc.filter.modal_sigma_points, sc.filter.reset_modes_below_hz) {
            // The covariance is (or is about to be) a modal factor whose P is singular:
            // rebuild the factor with the fresh health block instead of refactorising P.
            return self.modal(reach, sc, fc, HealthBlock::Diagonal(v));
        }
        let mut m = reach.ukf.covariance().to_owned();
        for i in 0..n {
            for j in off..n {
                let e = if i == j { v } else { 0.0 };
                m[(i, j)] = e;
                m[(j, i)] = e;
            }
        }
        reach
            .ukf
            .set_covariance(reach_filter::Covariance::Full(m))
            .map_err(filter_error)
    }

    /// The modal reset of [`crate::scenario::FilterSettings::reset_modes_below_hz`]: the soft
    /// modes are those of the filter model linearised about the current estimate, each scaled
    /// to a unit largest rotation (if the modal analysis fails, e.g. on a non-finite estimate,
    /// no mode gets variance and only the health block and the floor remain).
    fn modal(
        &mut self,
        reach: &mut Reach,
        sc: &Scenario,
        fc: f64,
        health: HealthBlock,
    ) -> Result<(), RunError> {
        let n = reach.model.state_dim();
        let off = reach.model.health_offset();
        let nd = reach.model.n_dof();
        let nh = n - off;
        let f = &sc.filter;
        let model = reach.model.model();
        self.state.read_from(&reach.ukf.state()[..off]);
        let ok = self.modal.compute(model, &self.state, true).is_ok();
        // Soft modes, as columns 2k (angles) and 2k + 1 (rates) of the factor.
        self.factor.fill(0.0);
        let mut k = 0;
        if ok {
            let (freq, shapes) = (self.modal.frequencies(), self.modal.shapes());
            for (j, &fj) in freq.iter().enumerate() {
                if !(fj > RIGID_MODE_HZ && fj < fc) {
                    continue;
                }
                let amax = (0..nd)
                    .filter(|i| i % 3 == 2)
                    .map(|i| shapes[(i, j)].abs())
                    .fold(0.0, f64::max);
                if !(amax > 0.0 && amax.is_finite()) {
                    continue;
                }
                for a in 0..nd {
                    let v = shapes[(a, j)] / amax;
                    self.factor[(a, 2 * k)] = f.p0_angle_sd * v;
                    self.factor[(nd + a, 2 * k + 1)] = f.p0_angular_rate_sd * v;
                }
                k += 1;
            }
        }
        match health {
            HealthBlock::Current => self
                .health
                .copy_from(reach.ukf.covariance().submatrix(off, off, nh, nh)),
            HealthBlock::Diagonal(v) => {
                self.health.fill(0.0);
                for i in 0..nh {
                    self.health[(i, i)] = v;
                }
            }
        }
        if f.modal_sigma_points {
            // Factor form: the modes' columns, then the health block's Cholesky factor (no
            // cross-covariance, as in the full form).
            faer::linalg::cholesky::llt::factor::cholesky_in_place(
                self.health.as_mut(),
                Default::default(),
                faer::Par::Seq,
                faer::dyn_stack::MemStack::new(&mut self.mem),
                Default::default(),
            )
            .map_err(|e| {
                let faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } = e;
                filter_error(reach_filter::FilterError::NotPositiveDefinite {
                    stage: reach_filter::Stage::Init,
                    index: off + index,
                })
            })?;
            for c in 0..nh {
                for r in c..nh {
                    self.factor[(off + r, 2 * k + c)] = self.health[(r, c)];
                }
            }
            return reach
                .ukf
                .set_covariance_factor(self.factor.as_ref().subcols(0, 2 * k + nh))
                .map_err(filter_error);
        }
        // Full form: the small diagonal floor plus the modes (allocates an n x n matrix).
        let mut m = faer::Mat::<f64>::zeros(n, n);
        for i in 0..off {
            let sd = if i < nd {
                f.p0_position_sd
            } else {
                f.p0_rate_sd
            };
            m[(i, i)] = (sd * sd).max(1e-18);
        }
        for c in 0..k {
            for b in 0..nd {
                for a in 0..nd {
                    m[(a, b)] += self.factor[(a, 2 * c)] * self.factor[(b, 2 * c)];
                    m[(nd + a, nd + b)] +=
                        self.factor[(nd + a, 2 * c + 1)] * self.factor[(nd + b, 2 * c + 1)];
                }
            }
        }
        m.as_mut()
            .submatrix_mut(off, off, nh, nh)
            .copy_from(&self.health);
        reach
            .ukf
            .set_covariance(reach_filter::Covariance::Full(m))
            .map_err(filter_error)
    }
}

/// Install `m` as the filter covariance after copying the health block of `p` into it: the
/// resets replace the body block (and zero its cross-covariance with health) but keep what the
/// filter knows of health.
fn install_body_block(
    reach: &mut Reach,
    mut m: faer::Mat<f64>,
    p: faer::MatRef<'_, f64>,
) -> Result<(), RunError> {
    let n = reach.model.state_dim();
    let off = reach.model.health_offset();
    {
        for i in off..n {
            for j in off..n {
                m[(i, j)] = p[(i, j)];
            }
        }
    }
    reach
        .ukf
        .set_covariance(reach_filter::Covariance::Full(m))
        .map_err(|source| RunError::Filter {
            t: f64::NAN,
            source,
        })
}

/// Set the body block of the filter covariance to `factor` times P0 (diagonal), its
/// cross-covariance with health to zero, and keep the health block.
pub fn shrink_body_covariance(
    reach: &mut Reach,
    sc: &Scenario,
    factor: f64,
) -> Result<(), RunError> {
    let p = reach.ukf.covariance().to_owned();
    shrink_body_covariance_from(reach, sc, factor, p.as_ref())
}

/// [`shrink_body_covariance`] with the health block taken from `p` (the recovery's snapshot).
fn shrink_body_covariance_from(
    reach: &mut Reach,
    sc: &Scenario,
    factor: f64,
    p: faer::MatRef<'_, f64>,
) -> Result<(), RunError> {
    let n = reach.model.state_dim();
    let off = reach.model.health_offset();
    let nd = reach.model.n_dof();
    let var = crate::run::body_health_variances(&sc.filter, nd, off, n, crate::run::Stage::Initial);
    let mut m = faer::Mat::<f64>::zeros(n, n);
    for (i, v) in var.iter().enumerate().take(off) {
        m[(i, i)] = (factor * v).max(1e-18);
    }
    install_body_block(reach, m, p)
}

/// A replay's record and the scenario as it was run (dt = the log period, duration = the log
/// length, bend sensors on every actuator).
pub struct Replay {
    /// The run record (see the module notes for what "truth" holds).
    pub record: RunRecord,
    /// The scenario used.
    pub scenario: Scenario,
    /// Sample period of the log. Units: s.
    pub period: f64,
    /// Predict-only steps inserted for gaps (missing samples).
    pub gap_steps: usize,
    /// Filter steps that had to be retried after a non-finite sigma point.
    pub recoveries: usize,
}

/// Measured angles of every row (rad): raw through the calibration, or the bend columns.
pub fn angles(log: &TrialLog, cal: Option<&Calibration>) -> Result<Vec<Vec<f64>>, ReplayError> {
    match log.header.signal {
        SignalKind::Bend => Ok(log.rows.iter().map(|r| r.signal.clone()).collect()),
        SignalKind::Raw => {
            let cal = cal.ok_or_else(|| {
                ReplayError::Input(format!(
                    "{}: the log has raw_i columns: give --calibration FILE (from `reach calibrate`)",
                    log.file
                ))
            })?;
            if cal.sensor.len() != log.header.n {
                return Err(ReplayError::Input(format!(
                    "{}: {} raw columns but the calibration has {} sensors",
                    log.file,
                    log.header.n,
                    cal.sensor.len()
                )));
            }
            Ok(log
                .rows
                .iter()
                .map(|r| {
                    r.signal
                        .iter()
                        .zip(&cal.sensor)
                        .map(|(&x, c)| c.angle(x))
                        .collect()
                })
                .collect())
        }
    }
}

/// Prepare the scenario for a log: dt = period, duration = log length, one bend sensor per
/// actuator (keeping the scenario's bend covariances), stiffness scales on the filter model.
pub fn scenario_for_log(
    base: &Scenario,
    log: &TrialLog,
    opts: &ReplayOptions,
) -> Result<(Scenario, f64), ReplayError> {
    let n = log.header.n;
    if n != base.n_actuators() {
        return Err(ReplayError::Input(format!(
            "{}: {n} sensor columns but the fish of {} has {} actuators",
            log.file,
            base.source,
            base.n_actuators()
        )));
    }
    let period = log.period();
    let mut sc = base.clone();
    sc.dt = period / opts.steps_per_sample.max(1) as f64;
    let t0 = log.rows[0].t;
    let t1 = log.rows.last().map_or(t0, |r| r.t);
    sc.duration = t1 - t0;
    let bend_cov = |a: usize| -> (Vec<f64>, Vec<f64>) {
        base.sensors
            .iter()
            .zip(&base.filter_covariance)
            .find(|(s, _)| s.kind == SensorKind::Bend && s.actuator == Some(a))
            .map(|(s, r)| (s.covariance.clone(), r.clone()))
            .unwrap_or_else(|| {
                (
                    Sensor::default_covariance(SensorKind::Bend),
                    Sensor::default_covariance(SensorKind::Bend),
                )
            })
    };
    sc.sensors.clear();
    sc.filter_covariance.clear();
    for a in 1..=n {
        let (c, r) = bend_cov(a);
        sc.sensors.push(Sensor {
            kind: SensorKind::Bend,
            actuator: Some(a),
            covariance: c,
            rate_hz: None,
        });
        sc.filter_covariance.push(r);
    }
    if let Some(s) = &opts.stiffness {
        sc.filter_design = scale_stiffness(&sc.filter_design, s)
            .map_err(|m| ReplayError::Input(format!("--stiffness: {m}")))?;
        sc.truth_design = scale_stiffness(&sc.truth_design, s)
            .map_err(|m| ReplayError::Input(format!("--stiffness: {m}")))?;
    }
    Ok((sc, period))
}

/// Run REACH over a log.
pub fn replay(
    base: &Scenario,
    log: &TrialLog,
    opts: &ReplayOptions,
) -> Result<Replay, ReplayError> {
    let wall = Instant::now();
    let (sc, period) = scenario_for_log(base, log, opts)?;
    let dt = sc.dt;
    let m = opts.steps_per_sample.max(1);
    let z_all = angles(log, opts.calibration.as_ref())?;
    let n = log.header.n;
    let mut reach = Reach::new(&sc)?;
    // Start from the reset form too: the scenario's diagonal P0 would give every body's angle
    // and rate its own variance, and the first prediction would ring the stiff modes.
    let mut resets = CovarianceReset::new(&reach);
    if opts.reset_body_covariance {
        resets.reset(&mut reach, &sc)?;
    }
    let model = reach.model.model().clone();
    let nodes_of = |reach: &Reach| -> Vec<[f64; 2]> {
        let off = reach.model.health_offset();
        let mut st = model.initial_state();
        st.read_from(&reach.ukf.state()[..off]);
        let mut flat = vec![0.0; 3 * model.n_nodes()];
        model.node_positions(&st, &mut flat);
        flat.chunks_exact(3).map(|c| [c[0], c[1]]).collect()
    };
    let sample = |reach: &Reach, k: usize, t_model: f64| -> TruthSample {
        let nodes = nodes_of(reach);
        TruthSample {
            head: nodes[0],
            heading: f64::NAN,
            com: [f64::NAN, f64::NAN],
            com_vel: [f64::NAN, f64::NAN],
            bends: z_all[k].clone(),
            torques: (0..n).map(|i| sc.gait.torque(i, t_model)).collect(),
            health: log.rows[k]
                .health
                .clone()
                .unwrap_or_else(|| vec![f64::NAN; n]),
            nodes,
        }
    };
    let mut rec = RunRecord {
        t: Vec::with_capacity(log.rows.len()),
        truth: Vec::with_capacity(log.rows.len()),
        measurement_names: (1..=n).map(|i| format!("bend_{i}")).collect(),
        measurements: Vec::with_capacity(log.rows.len()),
        estimate: Vec::with_capacity(log.rows.len()),
        metrics: None,
        filter_time: Duration::ZERO,
        wall_time: Duration::ZERO,
        state_dim: reach.model.state_dim(),
        filter_substeps: reach.model.substeps(),
        truth_substeps: 0,
        jitter_retries: 0,
        filter_stats: None,
        alarms: Vec::new(),
        alarm_summary: Vec::new(),
        recoveries: Vec::new(),
        skipped_steps: 0,
    };
    // Model time = log time - delay (the sample stamped t shows the body at t - delay).
    let tm = |k: usize| log.rows[k].t - opts.delay_s;
    rec.t.push(log.rows[0].t);
    rec.truth.push(sample(&reach, 0, tm(0)));
    rec.measurements.push(vec![None; n]);
    rec.estimate.push(reach.estimate());
    let present = vec![true; n];
    let none = vec![false; n];
    let mut gap_steps = 0;
    let mut recoveries = 0;
    let mut t_model = tm(0);
    let mut restart_pending = opts.restart_health_after_ramp && sc.gait.ramp_s > 0.0;
    // Retry snapshot of the mean and covariance, allocated once: refilled before every step,
    // read only when a step fails.
    let mut snap_x = reach.ukf.state().to_vec();
    let mut snap_p = reach.ukf.covariance().to_owned();
    for k in 1..log.rows.len() {
        if restart_pending && t_model >= sc.gait.ramp_s {
            restart_pending = false;
            resets.restart_health(&mut reach, &sc)?;
        }
        let steps = ((tm(k) - t_model) / dt).round().max(1.0) as usize;
        let t0 = Instant::now();
        let mut e: Option<EstimateSample> = None;
        for j in 0..steps {
            let last = j + 1 == steps;
            let (zs, pr) = if last {
                (&z_all[k][..], &present[..])
            } else {
                if (steps - 1 - j) % m == 0 {
                    gap_steps += 1;
                }
                (&z_all[k][..], &none[..])
            };
            snap_x.copy_from_slice(reach.ukf.state());
            snap_p.copy_from(reach.ukf.covariance());
            e = Some(match reach.step(t_model, dt, zs, pr) {
                Ok(e) => e,
                Err(first) => {
                    // Recovery: a sigma point left the model's domain (non-finite dynamics).
                    // Restore the pre-step mean, set the body block of P to a hundredth of
                    // P0 (the pre-step health block kept) and retry once; a second failure
                    // is fatal. (The snapshot itself may be the singular P of a modal factor.)
                    recoveries += 1;
                    reach
                        .ukf
                        .set_state(&snap_x)
                        .map_err(|source| RunError::Filter { t: t_model, source })?;
                    shrink_body_covariance_from(&mut reach, &sc, 0.01, snap_p.as_ref())?;
                    reach.step(t_model, dt, zs, pr).map_err(|_| first)?
                }
            });
            t_model += dt;
            if last && opts.reset_body_covariance {
                resets.reset(&mut reach, &sc)?;
            }
        }
        rec.filter_time += t0.elapsed();
        // Re-anchor on the log's clock (absorbs timestamp jitter).
        t_model = tm(k);
        rec.t.push(log.rows[k].t);
        rec.truth.push(sample(&reach, k, t_model));
        rec.measurements
            .push(z_all[k].iter().map(|&v| Some(v)).collect());
        rec.estimate.push(e.expect("at least one step"));
    }
    rec.jitter_retries = reach.ukf.stats().jitter_retries;
    rec.filter_stats = Some(*reach.ukf.stats());
    let rtf = sc.duration / rec.filter_time.as_secs_f64().max(1e-12);
    if log.header.has_health() {
        let truth_h: Vec<Vec<f64>> = rec.truth.iter().map(|s| s.health.clone()).collect();
        let est_h: Vec<Vec<f64>> = rec.estimate.iter().map(|s| s.health.clone()).collect();
        let h0 = sc.filter.initial_health;
        // An actuator "changes" at the first row whose known health differs from the filter's
        // starting value (row 0 for a trial run at reduced pump flow), or when it changes later.
        let change: Vec<Option<f64>> = (0..n)
            .map(|i| {
                let mut prev = h0;
                for (k, h) in truth_h.iter().enumerate() {
                    if (h[i] - prev).abs() > 1e-12 {
                        return Some(rec.t[k]);
                    }
                    prev = h[i];
                }
                None
            })
            .collect();
        rec.metrics = Some(metrics::compute(
            &rec.t,
            &est_h,
            &truth_h,
            &change,
            reach.consistency.fraction_consistent(),
            rtf,
        ));
    }
    rec.wall_time = wall.elapsed();
    Ok(Replay {
        record: rec,
        scenario: sc,
        period,
        gap_steps,
        recoveries,
    })
}
