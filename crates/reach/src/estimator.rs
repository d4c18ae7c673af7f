//! The estimator: REACH advanced one sample at a time by [`Estimator::push`], the one
//! per-sample entry point every front end drives (`reach simulate`, `replay`, `stream`, the
//! studies, `tune`, Python).
//!
//! **Time.** A sample stamped `t` shows the body at model time `t - delay_s`. The estimator
//! starts at rest at model time 0 when the first sample lies within `(0, max_gap_s]` after it
//! (the gait law runs from t = 0, so a log that starts one sample in is predicted from there),
//! else at the first sample's model time; a sample at the start time gets the initial estimate
//! (no update). Each later sample is reached from the estimator's time by
//! `round(gap / filter_dt)` filter steps (at least one): predict-only steps over missing
//! samples, then one step with the update. The estimator then re-anchors on the sample's
//! time, which absorbs time-stamp jitter.
//!
//! **Per sample, in order:** the health restart once the gait's amplitude ramp has ended
//! ([`crate::FilterSettings::restart_health_after_ramp`]); the filter steps, each with the
//! divergence recovery of [`crate::recovery`]; the windowed NIS test and its divergence
//! criterion; the health change detector ([`crate::change`]); the body-covariance reset
//! ([`crate::covariance`]); the health alarms.
//!
//! **Allocation.** After [`Estimator::from_config`] a sample allocates nothing unless a
//! recovery or a health change detection happens (tested with a counting allocator); the
//! full-matrix covariance resets build an `n x n` matrix, the modal reset with low-rank sigma
//! points does not.

use assrsim::Model;
use reach_filter::{
    Consistency, Covariance, FilterError, FilterStats, JitterPolicy, ProcessModel, Ukf, UkfOptions,
};

use crate::alarm::{AlarmMonitor, AlarmSummary};
use crate::change::{ChangeDetector, ChangeResponse};
use crate::config::EstimatorConfig;
use crate::covariance::{self, CovarianceReset, Stage, body_health_variances};
use crate::error::{EstimatorError, EstimatorStage, SampleProblem};
use crate::health_noise::HealthNoise;
use crate::model::{ReachModel, ReachWorkspace};
use crate::recovery::{RecoveryCause, RecoveryEvent};
use crate::sample::{Estimate, GapPolicy, Sample};
use crate::stiffness::scale_stiffness;

/// Failed attempts at one filter step before the sample's step is skipped.
const ATTEMPTS: usize = 3;

/// Counters per stage, over the estimator's life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Samples pushed and accepted.
    pub samples: u64,
    /// Filter updates (samples with at least one present row).
    pub updates: u64,
    /// Filter steps (predictions), the update steps included.
    pub steps: u64,
    /// Samples missing between two pushed samples (crossed by predict-only or coast steps),
    /// in the robot's sample periods ([`crate::simulation::sample_steps`] steps each).
    pub gap_samples: u64,
    /// Filter steps crossed with the mean only ([`GapPolicy::Coast`]).
    pub coast_steps: u64,
    /// Divergence recoveries.
    pub recoveries: u64,
    /// Filter steps skipped because every retry failed.
    pub skipped_steps: u64,
    /// Body-covariance resets.
    pub covariance_resets: u64,
    /// Health restarts after the ramp.
    pub health_restarts: u64,
    /// Health changes detected ([`crate::change`]), each answered by re-opening the health
    /// covariance.
    pub health_changes: u64,
    /// Sigma-point propagations of the implicit integrator that fell back to the explicit
    /// stepper (its iteration missed `fail_tol`); zero with the explicit integrator.
    pub implicit_fallbacks: u64,
}

/// REACH: the augmented-state model, its filter, the noise models, the consistency monitor,
/// the health alarms, the covariance policies and the divergence recovery.
pub struct Estimator {
    config: EstimatorConfig,
    model: ReachModel,
    ukf: Ukf<ReachModel, ReachModel>,
    q: Covariance,
    r: Covariance,
    consistency: Consistency,
    change: Option<ChangeDetector>,
    health_noise: Option<HealthNoise>,
    alarms: AlarmMonitor,
    resets: CovarianceReset,
    p0: Vec<f64>,
    x0: Vec<f64>,
    present: Vec<bool>,
    no_rows: Vec<bool>,
    nis_run: usize,
    biased_run: usize,
    /// Filter steps per sample period of the robot's fastest sensor
    /// ([`crate::simulation::sample_steps`]), fixed by the configuration.
    sample_steps: f64,
    prior_steps: u64,
    prior_consistent: u64,
    recoveries: Vec<RecoveryEvent>,
    last_recovery: Option<RecoveryCause>,
    coast_ws: ReachWorkspace,
    coast_x: Vec<f64>,
    coast_y: Vec<f64>,
    t_model: Option<f64>,
    t_last: f64,
    restart_pending: bool,
    estimate: Estimate,
    counters: Counters,
}

fn filter_error(t: f64, stage: EstimatorStage) -> impl Fn(FilterError) -> EstimatorError {
    move |source| EstimatorError::Filter { t, stage, source }
}

impl Estimator {
    /// Build the estimator: validate the configuration, scale the filter model's stiffness,
    /// set up P0, Q, R, the sigma scheme, the health bounds, the monitors and all workspaces.
    pub fn from_config(config: &EstimatorConfig) -> Result<Estimator, EstimatorError> {
        config.validate()?;
        let design = match &config.stiffness_scale {
            Some(s) => scale_stiffness(&config.design, s)?,
            None => config.design.clone(),
        };
        let fmodel =
            Model::with_options(&design, config.model_options).map_err(EstimatorError::Model)?;
        let f = &config.filter;
        let mut rm = ReachModel::new(
            fmodel,
            config.gait.clone(),
            config.sensors.clone(),
            config.filter_dt(),
            config.substeps,
            f.health_bounds,
        );
        rm.set_integrator(config.integrator);
        rm.set_batching(config.filter.batch_sigma_points);
        let n = rm.state_dim();
        let off = rm.health_offset();
        let nd = rm.n_dof();
        let x0 = rm.initial_state(f.initial_health);
        let p0 = body_health_variances(f, nd, off, n, Stage::Initial);
        let q = Covariance::Diagonal(body_health_variances(f, nd, off, n, Stage::Process));
        let r = Covariance::Diagonal(
            config
                .sensors
                .iter()
                .flat_map(|s| s.covariance.iter().copied())
                .collect(),
        );
        let scheme = f.sigma_scheme(n, n - off);
        let options = UkfOptions {
            scheme,
            parallel: f.parallel,
            jitter: Some(JitterPolicy::default()),
            bounds: (off..n)
                .map(|i| (i, f.health_bounds[0], f.health_bounds[1]))
                .collect(),
            ..UkfOptions::default()
        };
        let init = filter_error(0.0, EstimatorStage::Init);
        let ukf =
            Ukf::new(&rm, &rm, &x0, Covariance::Diagonal(p0.clone()), options).map_err(&init)?;
        let consistency =
            Consistency::new(config.consistency.window, config.consistency.alpha).map_err(&init)?;
        let change = if config.change.enabled {
            Some(ChangeDetector::new(config.change.window, config.change.alpha).map_err(&init)?)
        } else {
            None
        };
        let m = rm.measurement_dim();
        let n_act = rm.n_actuators();
        let health_noise = config
            .health_noise
            .adaptive
            .then(|| HealthNoise::new(config.health_noise, f.q_health_sd, n_act));
        let mut q = q;
        if let Some(h) = &health_noise {
            h.restart(&mut q, off);
        }
        let mut est = Estimator {
            change,
            health_noise,
            alarms: AlarmMonitor::new(config.alarm, n_act),
            resets: CovarianceReset::new(&rm),
            coast_ws: ProcessModel::workspace(&rm),
            coast_x: x0.clone(),
            coast_y: x0.clone(),
            model: rm,
            ukf,
            q,
            r,
            consistency,
            p0,
            x0,
            present: vec![false; m],
            no_rows: vec![false; m],
            nis_run: 0,
            biased_run: 0,
            sample_steps: crate::simulation::sample_steps(&config.sensors, config.dt),
            prior_steps: 0,
            prior_consistent: 0,
            recoveries: Vec::new(),
            last_recovery: None,
            t_model: None,
            t_last: f64::NAN,
            restart_pending: f.restart_health_after_ramp && config.gait.ramp_s > 0.0,
            estimate: Estimate::new(n_act),
            counters: Counters::default(),
            config: config.clone(),
        };
        // Start from the reset form too: the diagonal P0 gives every body's angle and rate its
        // own variance, and the first prediction would ring the stiff modes.
        if est.config.filter.reset_body_covariance {
            est.resets
                .reset(&mut est.ukf, &est.model, &est.config.filter)
                .map_err(&init)?;
        }
        est.fill_estimate(f64::NAN, None);
        Ok(est)
    }

    /// Advance by one sample and return the estimate after it.
    ///
    /// A refused sample (wrong sizes, time not increasing, a gap beyond `max_gap_s`) returns
    /// [`EstimatorError::Sample`] and leaves the estimator unchanged. A failing filter step is
    /// recovered and retried ([`crate::recovery`]); the estimate is always finite.
    ///
    /// With `parallel` on and the caller outside the rayon pool (a front end's main thread),
    /// the whole sample runs on a pool thread: each step's propagation and measurement then
    /// start on a thread already in the pool, instead of the caller handing every parallel
    /// region to sleeping workers and waiting for both (two hand-overs per step). Same bits
    /// as serial either way; inside the pool (a study's parallel runs) it runs in place.
    pub fn push(&mut self, s: &Sample<'_>) -> Result<&Estimate, EstimatorError> {
        if self.config.filter.parallel && rayon::current_thread_index().is_none() {
            rayon::scope(|_| self.advance(s))?;
        } else {
            self.advance(s)?;
        }
        Ok(&self.estimate)
    }

    /// [`Self::push`] on the calling thread.
    fn advance(&mut self, s: &Sample<'_>) -> Result<(), EstimatorError> {
        let m = self.present.len();
        let refuse = |reason| Err(EstimatorError::Sample { t: s.t, reason });
        for (what, got) in [("z", s.z.len()), ("present", s.present.len())] {
            if got != m {
                return refuse(SampleProblem::Dimension {
                    what,
                    expected: m,
                    got,
                });
            }
        }
        if !s.t.is_finite() {
            return refuse(SampleProblem::NonFiniteTime);
        }
        let tm = s.t - self.config.delay_s;
        let max_gap = self.config.max_gap_s;
        let from = match self.t_model {
            Some(from) => {
                if tm <= from {
                    return refuse(SampleProblem::NotIncreasing {
                        previous: self.t_last,
                    });
                }
                if tm - from > max_gap {
                    return refuse(SampleProblem::Gap {
                        gap: tm - from,
                        max: max_gap,
                    });
                }
                from
            }
            None => {
                let origin = self.config.start_time(s.t);
                self.t_model = Some(origin);
                origin
            }
        };
        self.t_last = s.t;
        self.counters.samples += 1;
        if tm <= from {
            // The start sample: the initial estimate, no update.
            self.estimate.events.clear();
            self.estimate.t = s.t;
            return Ok(());
        }
        if self.restart_pending && from >= self.config.gait.ramp_s {
            self.restart_pending = false;
            self.counters.health_restarts += 1;
            self.resets
                .restart_health(&mut self.ukf, &self.model, &self.config.filter)
                .map_err(filter_error(from, EstimatorStage::HealthRestart))?;
        }
        for ((p, &given), &v) in self.present.iter_mut().zip(s.present).zip(s.z) {
            *p = given && v.is_finite();
        }
        self.last_recovery = None;
        let dt = self.config.filter_dt();
        let steps = (((tm - from) / dt).round() as usize).max(1);
        let per_sample = self.config.steps_per_sample.max(1);
        // Counted in the robot's own sample periods: a log whose sensors all read every
        // second step misses no sample between two rows, and was counted one gap sample a row.
        let periods = ((steps + per_sample / 2) / per_sample) as f64;
        self.counters.gap_samples +=
            ((periods / self.sample_steps).round() as u64).saturating_sub(1);
        if s.gap == GapPolicy::Coast && steps > 1 {
            self.coast(from, dt, steps - 1)?;
        } else {
            for j in 0..steps - 1 {
                let no = std::mem::take(&mut self.no_rows);
                let r = self.step(from + j as f64 * dt, dt, s.z, &no, false);
                self.no_rows = no;
                r?;
            }
        }
        let t_prev = from + (steps - 1) as f64 * dt;
        let innovation = self.step(t_prev, dt, s.z, &[], true)?;
        if self.config.filter.reset_body_covariance {
            self.counters.covariance_resets += 1;
            self.resets
                .reset(&mut self.ukf, &self.model, &self.config.filter)
                .map_err(filter_error(tm, EstimatorStage::Reset))?;
        }
        self.t_model = Some(tm);
        self.fill_estimate(s.t, innovation);
        Ok(())
    }

    /// One filter step from `t_prev` over `dt` with its recovery; with `update` the rows of
    /// `self.present` are used, else `present` (the predict-only mask). Returns the innovation's
    /// NIS and rows when an update happened.
    fn step(
        &mut self,
        t_prev: f64,
        dt: f64,
        z: &[f64],
        present: &[bool],
        update: bool,
    ) -> Result<Option<(f64, usize)>, EstimatorError> {
        let t = t_prev + dt;
        let mut predicted = false;
        let mut innovation = None;
        let mut cause = None;
        let mut skipped = false;
        self.counters.steps += 1;
        let off = self.model.health_offset();
        if let Some(h) = self.health_noise.as_mut() {
            h.record(&self.ukf.state()[off..]);
        }
        for attempt in 0..ATTEMPTS {
            let mask = if update { &self.present[..] } else { present };
            if !predicted {
                self.model.prepare(self.ukf.state(), t_prev);
            }
            match attempt_step(
                &mut self.ukf,
                &self.model,
                &self.q,
                &self.r,
                &mut predicted,
                t_prev,
                dt,
                z,
                mask,
            ) {
                Ok(inn) => {
                    innovation = inn;
                    break;
                }
                Err(e) => {
                    cause.get_or_insert(RecoveryCause::of(&e));
                    if attempt + 1 == ATTEMPTS {
                        self.counters.skipped_steps += 1;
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
        } else if let (Some(h), Some(_)) = (&self.health_noise, innovation) {
            h.adapt(&mut self.q, off, &self.ukf.state()[off..]);
        }
        // A step can succeed and still leave a covariance that means nothing: on the GPS
        // fixture one update took every health sd from 0.13 to 4.6e87 (and the next step then
        // failed). Such a P is re-inflated at once, so no output carries it.
        if !skipped && self.health_ran_away() {
            self.reinflate(false, t)?;
            self.note_recovery(t, RecoveryCause::Runaway, false);
        }
        self.counters.implicit_fallbacks = self.model.implicit_fallbacks();
        if let Some((nis, dof)) = innovation {
            self.counters.updates += 1;
            let w = self.consistency.push(nis, dof);
            let d = self.config.divergence;
            if d.enabled && w.count >= self.config.consistency.window.min(d.nis_updates) {
                if w.mean > d.nis_factor * w.upper {
                    self.nis_run += 1;
                } else {
                    self.nis_run = 0;
                }
                if self.nis_run >= d.nis_updates {
                    self.reinflate(false, t)?;
                    self.note_recovery(t, RecoveryCause::Nis, false);
                }
            }
            // Counted on full windows only (`w` is from before any recovery above). A
            // re-inflation of the body keeps the health block, so it cannot move a filter out
            // of a wrong mode of health; the count therefore runs on across it, and only a
            // full window that is not biased ends it.
            if d.enabled && d.biased_updates > 0 && w.count >= self.config.consistency.window {
                if w.mean > w.upper {
                    self.biased_run += 1;
                } else {
                    self.biased_run = 0;
                }
                if self.biased_run >= d.biased_updates {
                    self.biased_run = 0;
                    self.reopen_health(true, t, EstimatorStage::Recovery)?;
                    self.note_recovery(t, RecoveryCause::Biased, false);
                }
            }
            if self.change.as_mut().is_some_and(|c| c.push(nis, dof)) {
                self.counters.health_changes += 1;
                let body = self.config.change.response == ChangeResponse::HealthAndBody;
                self.reopen_health(body, t, EstimatorStage::HealthChange)?;
            }
        }
        Ok(innovation)
    }

    /// Health variances raised to at least P0's, and with `body` the body block put back to
    /// P0's diagonal ([`covariance::reopen_health`]); a failure is tagged with `stage`.
    fn reopen_health(
        &mut self,
        body: bool,
        t: f64,
        stage: EstimatorStage,
    ) -> Result<(), EstimatorError> {
        covariance::reopen_health(&mut self.ukf, self.model.health_offset(), &self.p0, body)
            .map_err(filter_error(t, stage))
    }

    fn note_recovery(&mut self, t_model: f64, cause: RecoveryCause, skipped: bool) {
        self.last_recovery = Some(cause);
        self.counters.recoveries += 1;
        self.recoveries.push(RecoveryEvent {
            t: t_model + self.config.delay_s,
            cause,
            skipped,
        });
    }

    /// Whether a health variance is not finite or beyond [`covariance::MAX_HEALTH_SD`]².
    fn health_ran_away(&self) -> bool {
        let p = self.ukf.covariance();
        let cap = covariance::MAX_HEALTH_SD * covariance::MAX_HEALTH_SD;
        (self.model.health_offset()..p.nrows()).any(|i| {
            let v = p[(i, i)];
            !(v.is_finite() && v <= cap)
        })
    }

    /// The recovery of [`crate::recovery`]: non-health covariance back to P0, health block
    /// kept, cross terms zeroed, consistency window reset; with `reset_mean` the FEM part of
    /// the mean goes back to the initial state too.
    fn reinflate(&mut self, reset_mean: bool, t: f64) -> Result<(), EstimatorError> {
        let err = filter_error(t, EstimatorStage::Recovery);
        let off = self.model.health_offset();
        let length = self.model.model().design().length();
        covariance::reinflate(&mut self.ukf, off, &self.p0, length).map_err(&err)?;
        if reset_mean {
            self.coast_x.copy_from_slice(self.ukf.state());
            self.coast_x[..off].copy_from_slice(&self.x0[..off]);
            self.ukf.set_state(&self.coast_x).map_err(&err)?;
        }
        let steps = self.consistency.steps();
        self.prior_consistent +=
            (self.consistency.fraction_consistent() * steps as f64).round() as u64;
        self.prior_steps += steps;
        self.consistency = Consistency::new(
            self.config.consistency.window,
            self.config.consistency.alpha,
        )
        .map_err(&err)?;
        // `biased_run` runs on: this keeps health, so it does not end a wrong mode of health.
        self.nis_run = 0;
        if let Some(c) = self.change.as_mut() {
            c.clear();
        }
        if let Some(h) = &self.health_noise {
            h.restart(&mut self.q, off);
        }
        Ok(())
    }

    /// Advance over `steps` filter steps from `t_prev` with the mean only (one model
    /// evaluation per step instead of one per sigma point), adding `steps * Q` to the
    /// covariance. The health mean is unchanged (a random walk).
    fn coast(&mut self, t_prev: f64, dt: f64, steps: usize) -> Result<(), EstimatorError> {
        let t_end = t_prev + steps as f64 * dt;
        let err = filter_error(t_end, EstimatorStage::Coast);
        self.counters.coast_steps += steps as u64;
        self.coast_x.copy_from_slice(self.ukf.state());
        for k in 0..steps {
            let t = t_prev + k as f64 * dt;
            self.model.prepare(&self.coast_x, t);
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
        self.ukf.set_covariance(Covariance::Full(p)).map_err(&err)?;
        self.ukf.set_state(&self.coast_x).map_err(&err)
    }

    fn fill_estimate(&mut self, t: f64, innovation: Option<(f64, usize)>) {
        let off = self.model.health_offset();
        let e = &mut self.estimate;
        e.t = t;
        e.health.copy_from_slice(&self.ukf.state()[off..]);
        for (i, sd) in e.sd.iter_mut().enumerate() {
            *sd = self.ukf.variance(off + i).max(0.0).sqrt();
        }
        e.nis = None;
        e.dof = 0;
        e.window_mean = None;
        e.lower = None;
        e.upper = None;
        e.verdict = None;
        if let (Some((nis, dof)), Some(w)) = (innovation, self.consistency.last()) {
            let finite = |v: f64| Some(v).filter(|v| v.is_finite());
            e.nis = finite(nis);
            e.dof = dof;
            e.window_mean = finite(w.mean);
            e.lower = finite(w.lower);
            e.upper = finite(w.upper);
            e.verdict = Some(w.verdict);
        }
        e.recovery = self.last_recovery;
        e.events.clear();
        if t.is_finite() {
            e.events
                .extend_from_slice(self.alarms.update(t, &e.health, &e.sd));
        }
        e.alarms.copy_from_slice(self.alarms.active());
    }

    /// The estimate after the last sample (the initial one before any).
    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// The augmented-state model (filter model, sensors, dimensions).
    pub fn model(&self) -> &ReachModel {
        &self.model
    }

    /// The process noise `Q` the next step will use: the configured one, with the health block
    /// adapted when `[health_noise] adaptive` is on ([`crate::health_noise`]).
    pub fn process_noise(&self) -> &Covariance {
        &self.q
    }

    /// The health random walk's sd per filter step that the next step will use, per actuator:
    /// `q_health_sd`, or its adapted value with `[health_noise] adaptive`. Units: 1 (health).
    pub fn health_walk_sd(&self) -> Vec<f64> {
        let off = self.model.health_offset();
        (off..self.model.state_dim())
            .map(|i| self.q.get(i, i).sqrt())
            .collect()
    }

    /// The sigma-point filter (mean, covariance, statistics).
    pub fn filter(&self) -> &Ukf<ReachModel, ReachModel> {
        &self.ukf
    }

    /// The filter's per-stage counters and timers.
    pub fn filter_stats(&self) -> &FilterStats {
        self.ukf.stats()
    }

    /// The estimator's own counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The model time the estimator has reached (None before the first sample). Units: s.
    pub fn model_time(&self) -> Option<f64> {
        self.t_model
    }

    /// Whether a sample stamped `t` would be accepted by [`Estimator::push`] as to its time.
    pub fn check_time(&self, t: f64) -> Result<(), SampleProblem> {
        if !t.is_finite() {
            return Err(SampleProblem::NonFiniteTime);
        }
        let Some(from) = self.t_model else {
            return Ok(());
        };
        let tm = t - self.config.delay_s;
        if tm <= from {
            return Err(SampleProblem::NotIncreasing {
                previous: self.t_last,
            });
        }
        if tm - from > self.config.max_gap_s {
            return Err(SampleProblem::Gap {
                gap: tm - from,
                max: self.config.max_gap_s,
            });
        }
        Ok(())
    }

    /// Every recovery so far, in order.
    pub fn recoveries(&self) -> &[RecoveryEvent] {
        &self.recoveries
    }

    /// Share of updates whose windowed NIS was consistent, over the whole run (across the
    /// consistency-window resets of recoveries).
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

    /// Per-actuator alarm outcome; `change_times` turns first raises into times to alarm.
    pub fn alarm_summary(&self, change_times: &[Option<f64>]) -> Vec<AlarmSummary> {
        self.alarms.summary(change_times)
    }

    /// Node positions of the posterior-mean body, head to tail. Units: m.
    pub fn node_positions(&self) -> Vec<[f64; 2]> {
        let model = self.model.model();
        let mut st = model.initial_state();
        st.read_from(&self.ukf.state()[..self.model.health_offset()]);
        let mut flat = vec![0.0; 3 * model.n_nodes()];
        model.node_positions(&st, &mut flat);
        flat.chunks_exact(3).map(|c| [c[0], c[1]]).collect()
    }

    /// Posterior covariance of the head's position (the first node), `[xx, xy, yy]` in the
    /// world frame, from the filter's `P`. The head node is its body's reference point, or a
    /// point `w` off it on a rigid head, where the position is `q + R(theta) w`; `P` is then
    /// mapped through that map linearised at the mean, `J = [[1, 0, -w_y], [0, 1, w_x]]` on
    /// the body's `(x, y, theta)`. Why: a map that draws the estimated head (Foxglove's, on
    /// `/reach/fix/estimate`) should draw how sure the filter is of it. Units: m^2.
    pub fn head_covariance(&self) -> [f64; 3] {
        let model = self.model.model();
        let mut st = model.initial_state();
        st.read_from(&self.ukf.state()[..self.model.health_offset()]);
        let b = model.node_body(0);
        let d = 3 * b;
        let k = model.node_kinematics(&st, 0);
        let (wx, wy) = (k.x - st.q[d], k.y - st.q[d + 1]);
        let p = self.ukf.covariance();
        let j = [[1.0, 0.0, -wy], [0.0, 1.0, wx]];
        let c = |r: usize, s: usize| {
            let mut acc = 0.0;
            for (a, ja) in j[r].iter().enumerate() {
                for (bb, jb) in j[s].iter().enumerate() {
                    acc += ja * p[(d + a, d + bb)] * jb;
                }
            }
            acc
        };
        [c(0, 0), c(0, 1), c(1, 1)]
    }

    /// Fault injection (robustness tests): while a filter step starts at a model time in
    /// `[from, to)` the process model returns NaN, as a model blowing up would.
    pub fn inject_fault(&mut self, window: Option<(f64, f64)>) {
        self.model.inject_fault(window);
    }
}

/// One attempt at a filter step: predict (unless already done), then update when any row is
/// present.
fn attempt_step(
    ukf: &mut Ukf<ReachModel, ReachModel>,
    model: &ReachModel,
    q: &Covariance,
    r: &Covariance,
    predicted: &mut bool,
    t_prev: f64,
    dt: f64,
    z: &[f64],
    present: &[bool],
) -> Result<Option<(f64, usize)>, FilterError> {
    if !*predicted {
        ukf.predict(model, t_prev, dt, q)?;
        *predicted = true;
    }
    if present.iter().any(|&p| p) {
        let inn = ukf.update(model, t_prev + dt, z, present, r)?;
        return Ok(Some((inn.nis, inn.dof)));
    }
    Ok(None)
}

impl std::fmt::Debug for Estimator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Estimator")
            .field("state_dim", &self.model.state_dim())
            .field("measurement_dim", &self.model.measurement_dim())
            .field("t_model", &self.t_model)
            .field("counters", &self.counters)
            .finish()
    }
}
