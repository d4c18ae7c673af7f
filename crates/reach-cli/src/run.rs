//! One REACH run: the truth simulation with seeded sensor noise, the filter on its
//! measurements, and the recorded series the outputs and metrics are made from.

use std::time::{Duration, Instant};

use assrsim::{Model, SensorNoise, State, Stepper};
use reach_filter::{
    Consistency, Covariance, FilterError, JitterPolicy, MeasurementModel, ProcessModel,
    SigmaScheme, Ukf, UkfOptions,
};

use crate::alarm::{AlarmEvent, AlarmMonitor, AlarmSummary};
use crate::estimator::{ReachModel, ReachWorkspace};
use crate::metrics::{self, RunMetrics};
use crate::recovery::{DivergenceSettings, RecoveryCause, RecoveryEvent};
use crate::scenario::{Scenario, SigmaKind};

/// A failure during a run (the scenario itself was valid).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The design could not be built into a model.
    #[error("building the {which} model: {source}")]
    Model {
        /// `truth` or `filter`.
        which: &'static str,
        /// Underlying error.
        source: assrsim::DesignError,
    },
    /// The filter failed even after its recovery policy.
    #[error("filter failed at t = {t} s: {source}")]
    Filter {
        /// Simulation time of the failure. Units: s.
        t: f64,
        /// Underlying error.
        source: FilterError,
    },
}

/// Truth quantities at one sample.
#[derive(Debug, Clone)]
pub struct TruthSample {
    /// Head position. Units: m.
    pub head: [f64; 2],
    /// Swimming direction (0 = +x at t = 0). Units: rad.
    pub heading: f64,
    /// Centre of mass. Units: m.
    pub com: [f64; 2],
    /// Centre-of-mass velocity. Units: m/s.
    pub com_vel: [f64; 2],
    /// Bend angle per actuator. Units: rad.
    pub bends: Vec<f64>,
    /// Applied (health-scaled) torque per actuator. Units: N·m.
    pub torques: Vec<f64>,
    /// True health per actuator. Units: 1.
    pub health: Vec<f64>,
    /// Node positions, head to tail. Units: m.
    pub nodes: Vec<[f64; 2]>,
}

/// Filter output at one sample.
#[derive(Debug, Clone)]
pub struct EstimateSample {
    /// Estimated health per actuator. Units: 1.
    pub health: Vec<f64>,
    /// Its standard deviation. Units: 1.
    pub sd: Vec<f64>,
    /// NIS of this update (`None`: no measurement this step).
    pub nis: Option<f64>,
    /// Rows present in this update.
    pub dof: usize,
    /// Windowed NIS mean.
    pub window_mean: Option<f64>,
    /// Lower bound of the windowed NIS.
    pub lower: Option<f64>,
    /// Upper bound of the windowed NIS.
    pub upper: Option<f64>,
    /// `consistent`, `biased`, `conservative`, or empty when there was no update.
    pub verdict: String,
    /// Set when the filter recovered from divergence at this sample ([`crate::recovery`]).
    pub recovery: Option<RecoveryCause>,
}

/// Everything a run recorded, one entry per sample (k = 0 is the initial state).
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// Sample times. Units: s.
    pub t: Vec<f64>,
    /// Truth per sample.
    pub truth: Vec<TruthSample>,
    /// Names of the measured components (`bend_2`, `imu_3_ax`, `gps_x`, ...).
    pub measurement_names: Vec<String>,
    /// Measured values per sample (`None`: no sample).
    pub measurements: Vec<Vec<Option<f64>>>,
    /// Filter output per sample (empty for a truth-only run).
    pub estimate: Vec<EstimateSample>,
    /// Metrics (filter runs only).
    pub metrics: Option<RunMetrics>,
    /// Wall-clock time spent in the filter.
    pub filter_time: Duration,
    /// Wall-clock time of the whole run.
    pub wall_time: Duration,
    /// Filter-model state dimension.
    pub state_dim: usize,
    /// Filter-model sub-steps per step.
    pub filter_substeps: usize,
    /// Truth-model sub-steps per step.
    pub truth_substeps: usize,
    /// Number of jitter-and-retry recoveries the filter used.
    pub jitter_retries: u64,
    /// The filter's per-stage counters and timers (filter runs only).
    pub filter_stats: Option<reach_filter::FilterStats>,
    /// Health-alarm events, in time order (`alarms.csv`, MCAP `/reach/alarms`).
    pub alarms: Vec<AlarmEvent>,
    /// Per-actuator alarm outcome (time to alarm etc.; filter runs only).
    pub alarm_summary: Vec<AlarmSummary>,
    /// Divergence recoveries, in time order.
    pub recoveries: Vec<RecoveryEvent>,
    /// Steps skipped because the recovery's retries failed too.
    pub skipped_steps: u64,
}

/// Run options beyond the scenario.
#[derive(Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// Simulate the truth and the sensors only (no filter).
    pub truth_only: bool,
    /// Called after every step with the number of steps done, for progress reporting.
    pub progress: Option<&'a (dyn Fn(u64) + Sync)>,
}

/// Derive an independent stream seed from the scenario seed and a label (FNV-1a then
/// SplitMix64), so adding a new random consumer never shifts the draws of another.
pub fn derive_seed(seed: u64, label: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in seed.to_le_bytes().iter().chain(label.as_bytes()) {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    let mut z = h.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Whether a sensor with `rate_hz` samples at step k (time k*dt): at every step whose interval
/// contains a multiple of its period, so rates that do not divide the step rate still average
/// out right.
pub fn sampled(rate_hz: Option<f64>, k: usize, dt: f64) -> bool {
    match rate_hz {
        None => true,
        Some(r) => {
            let eps = 1e-9;
            k == 0
                || ((k as f64 * dt * r + eps).floor() > ((k as f64 - 1.0) * dt * r + eps).floor())
        }
    }
}

fn truth_sample(
    model: &Model,
    sc: &Scenario,
    state: &State,
    health: &[f64],
    t: f64,
) -> TruthSample {
    let n = model.n_actuators();
    let mut bends = vec![0.0; n];
    model.bends(state, &mut bends);
    let torques = (0..n).map(|i| health[i] * sc.gait.torque(i, t)).collect();
    let head = model.head_position(state);
    let com = model.center_of_mass(state);
    let com_vel = model.com_velocity(state);
    let mut flat = vec![0.0; 3 * model.n_nodes()];
    model.node_positions(state, &mut flat);
    let nodes = flat.chunks_exact(3).map(|c| [c[0], c[1]]).collect();
    TruthSample {
        head,
        heading: model.heading(state),
        com,
        com_vel,
        bends,
        torques,
        health: health.to_vec(),
        nodes,
    }
}

/// REACH itself: the augmented-state model, its filter, the noise models, the consistency
/// monitor, the health alarms and the divergence recovery, advanced one measurement at a time.
///
/// This is the per-sample loop every front end shares (`reach simulate`, `reach stream`, the
/// batch reader of trial logs): [`Reach::step`] never returns a NaN and recovers from a
/// diverging filter as described in [`crate::recovery`].
pub struct Reach {
    /// The process and measurement model.
    pub model: ReachModel,
    /// The sigma-point filter.
    pub ukf: Ukf<ReachModel, ReachModel>,
    /// Process noise per step.
    pub q: Covariance,
    /// Measurement noise (all rows; a step uses the present ones).
    pub r: Covariance,
    /// Windowed NIS monitor (reset by a recovery).
    pub consistency: Consistency,
    /// Health alarms.
    pub alarms: AlarmMonitor,
    divergence: DivergenceSettings,
    window: usize,
    nis_alpha: f64,
    p0: Vec<f64>,
    x0: Vec<f64>,
    present: Vec<bool>,
    nis_run: usize,
    prior_steps: u64,
    prior_consistent: u64,
    recoveries: Vec<RecoveryEvent>,
    skipped: u64,
    last_recovery: Option<RecoveryCause>,
    coast_ws: ReachWorkspace,
    coast_x: Vec<f64>,
    coast_y: Vec<f64>,
}

/// Which variances [`body_health_variances`] gives: the initial covariance or the process
/// noise per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// P0.
    Initial,
    /// Q per filter step.
    Process,
}

/// Diagonal variances of the REACH state `[q; qdot; h]` (length `n`, `n_dof` DOF, health from
/// `off`): positions, angles (every third DOF, the bodies' rotations), their rates and health
/// each get their own standard deviation from the filter settings. Units: squares of m, rad,
/// m/s, rad/s and 1.
pub fn body_health_variances(
    f: &crate::scenario::FilterSettings,
    nd: usize,
    off: usize,
    n: usize,
    stage: Stage,
) -> Vec<f64> {
    let (pos, ang, rate, arate, health) = match stage {
        Stage::Initial => (
            f.p0_position_sd,
            f.p0_angle_sd,
            f.p0_rate_sd,
            f.p0_angular_rate_sd,
            f.p0_health_sd,
        ),
        Stage::Process => (
            f.q_position_sd,
            f.q_angle_sd,
            f.q_rate_sd,
            f.q_angular_rate_sd,
            f.q_health_sd,
        ),
    };
    (0..n)
        .map(|i| {
            let sd = if i < nd {
                if i % 3 == 2 { ang } else { pos }
            } else if i < off {
                if (i - nd) % 3 == 2 { arate } else { rate }
            } else {
                health
            };
            sd * sd
        })
        .collect()
}

impl Reach {
    /// Set REACH up for a scenario: filter model, P0, Q, R, sigma scheme, health bounds,
    /// alarms and divergence criterion.
    pub fn new(sc: &Scenario) -> Result<Reach, RunError> {
        let fmodel =
            Model::with_options(&sc.filter_design, sc.filter_options).map_err(|source| {
                RunError::Model {
                    which: "filter",
                    source,
                }
            })?;
        let rm = ReachModel::new(
            fmodel,
            sc.gait.clone(),
            sc.sensors.clone(),
            sc.dt,
            sc.filter_substeps,
            sc.filter.health_bounds,
        );
        let n = rm.state_dim();
        let off = rm.health_offset();
        let nd = rm.n_dof();
        let x0 = rm.initial_state(sc.filter.initial_health);
        let f = &sc.filter;
        let p0 = body_health_variances(f, nd, off, n, Stage::Initial);
        let q = Covariance::Diagonal(body_health_variances(f, nd, off, n, Stage::Process));
        let r = Covariance::Diagonal(sc.filter_covariance.iter().flatten().copied().collect());
        let scheme = match f.sigma {
            SigmaKind::Paper => SigmaScheme::Paper {
                n_sigma: f.n_sigma.unwrap_or((n as f64).sqrt()),
            },
            SigmaKind::Julier => SigmaScheme::Julier { kappa: f.kappa },
            SigmaKind::Merwe => SigmaScheme::Merwe {
                alpha: f.alpha,
                beta: f.beta,
                kappa: f.kappa,
            },
        };
        let bounds = (off..n)
            .map(|i| (i, f.health_bounds[0], f.health_bounds[1]))
            .collect();
        let options = UkfOptions {
            scheme,
            parallel: f.parallel,
            jitter: Some(JitterPolicy::default()),
            bounds,
            ..UkfOptions::default()
        };
        let ukf = Ukf::new(&rm, &rm, &x0, Covariance::Diagonal(p0.clone()), options)
            .map_err(|source| RunError::Filter { t: 0.0, source })?;
        let consistency = Consistency::new(sc.window, sc.alpha)
            .map_err(|source| RunError::Filter { t: 0.0, source })?;
        let m = rm.measurement_dim();
        let coast_ws = ProcessModel::workspace(&rm);
        Ok(Reach {
            alarms: AlarmMonitor::new(sc.alarm, rm.n_actuators()),
            model: rm,
            ukf,
            q,
            r,
            consistency,
            divergence: sc.divergence,
            window: sc.window,
            nis_alpha: sc.alpha,
            p0,
            present: vec![false; m],
            nis_run: 0,
            prior_steps: 0,
            prior_consistent: 0,
            recoveries: Vec::new(),
            skipped: 0,
            last_recovery: None,
            coast_ws,
            coast_x: x0.clone(),
            coast_y: x0.clone(),
            x0,
        })
    }

    /// The current health estimate (no NIS fields).
    pub fn estimate(&self) -> EstimateSample {
        let off = self.model.health_offset();
        let n_act = self.model.n_actuators();
        let x = self.ukf.state();
        EstimateSample {
            health: x[off..].to_vec(),
            sd: (off..off + n_act)
                .map(|i| self.ukf.variance(i).max(0.0).sqrt())
                .collect(),
            nis: None,
            dof: 0,
            window_mean: None,
            lower: None,
            upper: None,
            verdict: String::new(),
            recovery: None,
        }
    }

    /// One attempt at the step: predict (unless `predicted` says it is done), then update.
    fn attempt(
        &mut self,
        predicted: &mut bool,
        t_prev: f64,
        dt: f64,
        z: &[f64],
    ) -> Result<Option<(f64, usize)>, FilterError> {
        let t = t_prev + dt;
        if !*predicted {
            self.ukf.predict(&self.model, t_prev, dt, &self.q)?;
            *predicted = true;
        }
        if self.present.iter().any(|&p| p) {
            let inn = self.ukf.update(&self.model, t, z, &self.present, &self.r)?;
            return Ok(Some((inn.nis, inn.dof)));
        }
        Ok(None)
    }

    /// Predict from `t_prev` over `dt`, then update with the present rows of `z` (none present:
    /// prediction only; a non-finite value in a present row is treated as missing).
    ///
    /// A failing step is recovered ([`crate::recovery`]) and retried; the windowed-NIS
    /// divergence criterion is checked after the update; the alarms are evaluated on the
    /// result ([`Reach::alarm_events`]). The returned estimate is always finite.
    pub fn step(
        &mut self,
        t_prev: f64,
        dt: f64,
        z: &[f64],
        present: &[bool],
    ) -> Result<EstimateSample, RunError> {
        let t = t_prev + dt;
        if z.len() != self.present.len() || present.len() != self.present.len() {
            return Err(RunError::Filter {
                t,
                source: FilterError::DimensionMismatch {
                    what: "z",
                    expected: self.present.len(),
                    got: z.len().min(present.len()),
                },
            });
        }
        for ((p, &given), &v) in self.present.iter_mut().zip(present).zip(z) {
            *p = given && v.is_finite();
        }
        self.last_recovery = None;
        let mut predicted = false;
        let mut innovation = None;
        let mut cause = None;
        let mut skipped = false;
        for attempt in 0..3 {
            match self.attempt(&mut predicted, t_prev, dt, z) {
                Ok(inn) => {
                    innovation = inn;
                    break;
                }
                Err(e) => {
                    cause.get_or_insert(RecoveryCause::of(&e));
                    if attempt == 2 {
                        self.skipped += 1;
                        skipped = true;
                    } else {
                        // First retry: re-inflate; second: also reset the FEM mean.
                        self.reinflate(attempt == 1, t)?;
                    }
                }
            }
        }
        if let Some(cause) = cause {
            self.note_recovery(t, cause, skipped);
        }
        let mut e = self.estimate();
        if let Some((nis, dof)) = innovation {
            let w = self.consistency.push(nis, dof);
            e.nis = Some(nis).filter(|v| v.is_finite());
            e.dof = dof;
            e.window_mean = Some(w.mean).filter(|v| v.is_finite());
            e.lower = Some(w.lower).filter(|v| v.is_finite());
            e.upper = Some(w.upper).filter(|v| v.is_finite());
            e.verdict = w.verdict.to_string();
            if self.divergence.enabled && w.count >= self.window.min(self.divergence.nis_updates) {
                if w.mean > self.divergence.nis_factor * w.upper {
                    self.nis_run += 1;
                } else {
                    self.nis_run = 0;
                }
                if self.nis_run >= self.divergence.nis_updates {
                    self.reinflate(false, t)?;
                    self.note_recovery(t, RecoveryCause::Nis, false);
                }
            }
        }
        e.recovery = self.last_recovery;
        self.alarms.update(t, &e.health, &e.sd);
        Ok(e)
    }

    fn note_recovery(&mut self, t: f64, cause: RecoveryCause, skipped: bool) {
        self.last_recovery = Some(cause);
        self.recoveries.push(RecoveryEvent { t, cause, skipped });
    }

    /// The recovery of [`crate::recovery`]: non-health covariance back to P0, health block
    /// kept, cross terms zeroed, consistency window reset; with `reset_mean` the FEM part of
    /// the mean goes back to the initial state too.
    fn reinflate(&mut self, reset_mean: bool, t: f64) -> Result<(), RunError> {
        let n = self.model.state_dim();
        let off = self.model.health_offset();
        let p = self.ukf.covariance();
        let p0 = &self.p0;
        let health_ok = |i: usize| {
            let v = p[(i, i)];
            v.is_finite() && v > 0.0
        };
        let full = faer::Mat::from_fn(n, n, |i, j| {
            // Kept: the health block, where both variances are usable. Else P0's diagonal.
            let keep = i >= off && j >= off && health_ok(i) && health_ok(j);
            if keep {
                let v = p[(i, j)];
                if v.is_finite() { v } else { 0.0 }
            } else if i == j {
                p0[i]
            } else {
                0.0
            }
        });
        let fallback = Covariance::Diagonal(
            (0..n)
                .map(|i| {
                    if i >= off && health_ok(i) {
                        p[(i, i)]
                    } else {
                        p0[i]
                    }
                })
                .collect(),
        );
        if self.ukf.set_covariance(Covariance::Full(full)).is_err()
            && self.ukf.set_covariance(fallback).is_err()
        {
            self.ukf
                .set_covariance(Covariance::Diagonal(self.p0.clone()))
                .map_err(|source| RunError::Filter { t, source })?;
        }
        if reset_mean {
            self.coast_x.copy_from_slice(self.ukf.state());
            self.coast_x[..off].copy_from_slice(&self.x0[..off]);
            self.ukf
                .set_state(&self.coast_x)
                .map_err(|source| RunError::Filter { t, source })?;
        }
        let steps = self.consistency.steps();
        self.prior_consistent +=
            (self.consistency.fraction_consistent() * steps as f64).round() as u64;
        self.prior_steps += steps;
        self.consistency = Consistency::new(self.window, self.nis_alpha)
            .map_err(|source| RunError::Filter { t, source })?;
        self.nis_run = 0;
        Ok(())
    }

    /// Advance over `steps` steps of `dt` from `t_prev` with the mean only (one model
    /// evaluation per step instead of one per sigma point), adding `steps * Q` to the
    /// covariance: how `reach stream --drop-late` catches up over samples it skips. The health
    /// mean is unchanged (a random walk), its variance grows by `steps * q_health`.
    pub fn coast(&mut self, t_prev: f64, dt: f64, steps: usize) -> Result<(), RunError> {
        if steps == 0 {
            return Ok(());
        }
        let t_end = t_prev + steps as f64 * dt;
        self.coast_x.copy_from_slice(self.ukf.state());
        for k in 0..steps {
            let t = t_prev + k as f64 * dt;
            self.model
                .f(&mut self.coast_ws, &self.coast_x, t, dt, &mut self.coast_y);
            std::mem::swap(&mut self.coast_x, &mut self.coast_y);
        }
        if self.coast_x.iter().any(|v| !v.is_finite()) {
            // Keep the old mean; the covariance grows as below, so the next update can pull it.
            self.coast_x.copy_from_slice(self.ukf.state());
            self.note_recovery(t_end, RecoveryCause::NonFinite, false);
        }
        let n = self.model.state_dim();
        let mut p = self.ukf.covariance().to_owned();
        for i in 0..n {
            p[(i, i)] += steps as f64 * self.q.get(i, i);
        }
        self.ukf
            .set_covariance(Covariance::Full(p))
            .map_err(|source| RunError::Filter { t: t_end, source })?;
        self.ukf
            .set_state(&self.coast_x)
            .map_err(|source| RunError::Filter { t: t_end, source })
    }

    /// The alarm events of the last step (raised / cleared), possibly none.
    pub fn alarm_events(&self) -> &[AlarmEvent] {
        self.alarms.events()
    }

    /// Every recovery so far, in order.
    pub fn recoveries(&self) -> &[RecoveryEvent] {
        &self.recoveries
    }

    /// Steps skipped because every retry failed.
    pub fn skipped_steps(&self) -> u64 {
        self.skipped
    }

    /// Share of updates whose windowed NIS was consistent, over the whole run (across
    /// consistency-window resets).
    pub fn consistency_fraction(&self) -> f64 {
        let steps = self.consistency.steps();
        let consistent = (self.consistency.fraction_consistent() * steps as f64).round() as u64;
        let total = self.prior_steps + steps;
        if total == 0 {
            0.0
        } else {
            (self.prior_consistent + consistent) as f64 / total as f64
        }
    }
}

/// The first time each actuator's true health changes: its earliest health event whose value
/// differs from 1 (the starting health), or any later event.
pub fn change_times(sc: &Scenario) -> Vec<Option<f64>> {
    (1..=sc.n_actuators())
        .map(|a| {
            sc.health
                .events
                .iter()
                .filter(|e| e.actuator == a && (e.value != 1.0 || e.ramp_s > 0.0))
                .map(|e| e.time)
                .min_by(f64::total_cmp)
        })
        .collect()
}

/// Run a scenario.
pub fn run(sc: &Scenario, opts: &RunOptions<'_>) -> Result<RunRecord, RunError> {
    let wall = Instant::now();
    let n_act = sc.n_actuators();
    let dt = sc.dt;
    let n_steps = sc.n_steps();

    let truth_model =
        Model::with_options(&sc.truth_design, sc.truth_options).map_err(|source| {
            RunError::Model {
                which: "truth",
                source,
            }
        })?;
    let mut truth_stepper = match sc.truth_substeps {
        Some(n) => Stepper::with_substeps(&truth_model, dt, n),
        None => Stepper::new(&truth_model, dt),
    };
    let mut state = truth_model.initial_state();
    let mut noise = SensorNoise::new(derive_seed(sc.seed, "sensor-noise"));

    let measurement_names: Vec<String> = sc
        .sensors
        .iter()
        .flat_map(|s| s.component_names())
        .collect();
    let m = measurement_names.len();

    let mut filter = if opts.truth_only {
        None
    } else {
        Some(Reach::new(sc)?)
    };

    let mut rec = RunRecord {
        t: Vec::with_capacity(n_steps + 1),
        truth: Vec::with_capacity(n_steps + 1),
        measurement_names,
        measurements: Vec::with_capacity(n_steps + 1),
        estimate: Vec::new(),
        metrics: None,
        filter_time: Duration::ZERO,
        wall_time: Duration::ZERO,
        state_dim: 0,
        filter_substeps: 0,
        truth_substeps: truth_stepper.substeps(),
        jitter_retries: 0,
        filter_stats: None,
        alarms: Vec::new(),
        alarm_summary: Vec::new(),
        recoveries: Vec::new(),
        skipped_steps: 0,
    };
    let mut health = vec![1.0; n_act];
    let mut z = vec![0.0; m];
    let mut present = vec![false; m];

    sc.health.at(0.0, &mut health);
    rec.t.push(0.0);
    rec.truth
        .push(truth_sample(&truth_model, sc, &state, &health, 0.0));
    rec.measurements.push(vec![None; m]);
    if let Some(f) = &filter {
        rec.estimate.push(f.estimate());
        rec.state_dim = f.model.state_dim();
        rec.filter_substeps = f.model.substeps();
    }

    for k in 1..=n_steps {
        let t_prev = (k - 1) as f64 * dt;
        let t = k as f64 * dt;
        sc.health.at(t_prev, &mut health);
        truth_stepper.step(&truth_model, &sc.gait, &health, &mut state, t_prev);
        sc.health.at(t, &mut health);

        // Sensors: noise-free outputs, then seeded noise, only where a sample is due.
        let accel = truth_stepper.accelerations(&truth_model, &sc.gait, &health, &state, t);
        let mut off = 0;
        for s in &sc.sensors {
            let d = s.dim();
            let out = &mut z[off..off + d];
            s.output(&truth_model, &state, accel, out);
            noise.corrupt(s, out);
            let due = sampled(s.rate_hz, k, dt);
            present[off..off + d].fill(due);
            off += d;
        }
        rec.t.push(t);
        rec.truth
            .push(truth_sample(&truth_model, sc, &state, &health, t));
        rec.measurements.push(
            z.iter()
                .zip(&present)
                .map(|(&v, &p)| p.then_some(v))
                .collect(),
        );

        if let Some(f) = &mut filter {
            let t0 = Instant::now();
            let e = f.step(t_prev, dt, &z, &present)?;
            rec.filter_time += t0.elapsed();
            rec.estimate.push(e);
            rec.alarms.extend_from_slice(f.alarm_events());
        }
        if let Some(p) = opts.progress {
            p(k as u64);
        }
    }

    if let Some(f) = &filter {
        rec.jitter_retries = f.ukf.stats().jitter_retries;
        rec.filter_stats = Some(*f.ukf.stats());
        let truth_h: Vec<Vec<f64>> = rec.truth.iter().map(|s| s.health.clone()).collect();
        let est_h: Vec<Vec<f64>> = rec.estimate.iter().map(|s| s.health.clone()).collect();
        let rtf = sc.duration / rec.filter_time.as_secs_f64().max(1e-12);
        rec.metrics = Some(metrics::compute(
            &rec.t,
            &est_h,
            &truth_h,
            &change_times(sc),
            f.consistency_fraction(),
            rtf,
        ));
        rec.alarm_summary = f.alarms.summary(&change_times(sc));
        rec.recoveries = f.recoveries().to_vec();
        rec.skipped_steps = f.skipped_steps();
    }
    rec.wall_time = wall.elapsed();
    Ok(rec)
}
