//! A simulated experiment: the truth model swims with its health schedule, seeded sensor
//! noise corrupts its outputs, and the [`Estimator`] is fed the samples as a robot would feed
//! it (one [`Estimator::push`] per sample, starting with an empty sample at t = 0).

use std::time::{Duration, Instant};

use assrsim::{
    FishDesign, Gait, HealthSchedule, Model, ModelOptions, Sensor, SensorNoise, State, Stepper,
};

use crate::alarm::{AlarmEvent, AlarmSummary};
use crate::config::{EstimatorConfig, MAX_TRUTH_ELEMENTS, check_pinned_substeps, check_substeps};
use crate::error::ConfigError;
use crate::error::EstimatorError;
use crate::estimator::{Counters, Estimator};
use crate::metrics::{self, RunMetrics};
use crate::recovery::RecoveryEvent;
use crate::sample::{Estimate, Sample};

/// The truth side of an experiment.
#[derive(Debug, Clone)]
pub struct SimulationConfig {
    /// Truth-model design at its own resolution.
    pub design: FishDesign,
    /// Build options of the truth model.
    pub model_options: ModelOptions,
    /// Fixed integrator sub-steps per step (None: from the stability limit).
    pub substeps: Option<usize>,
    /// The gait.
    pub gait: Gait,
    /// True health schedule.
    pub health: HealthSchedule,
    /// The sensors with their true noise covariances, in measurement order.
    pub sensors: Vec<Sensor>,
    /// Output step. Units: s.
    pub dt: f64,
    /// Run length. Units: s.
    pub duration: f64,
    /// Seed of every random draw (sensor noise, via [`derive_seed`]).
    pub seed: u64,
}

impl SimulationConfig {
    /// Refuse a truth that cannot be run in reasonable time: more than
    /// [`MAX_TRUTH_ELEMENTS`] elements, a design that does not build, or a stability limit
    /// that needs more than [`crate::config::MAX_SUBSTEPS`] sub-steps per step (unless `substeps` fixes them).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let elements: usize = self.design.segments.iter().map(|s| s.elements).sum();
        if elements > MAX_TRUTH_ELEMENTS {
            return Err(ConfigError {
                field: "truth".into(),
                message: format!(
                    "the truth model has {elements} elements, at most {MAX_TRUTH_ELEMENTS}"
                ),
            });
        }
        let model =
            Model::with_options(&self.design, self.model_options).map_err(|e| ConfigError {
                field: "truth".into(),
                message: e.to_string(),
            })?;
        match self.substeps {
            None => {
                check_substeps(&model, self.dt, "truth")?;
            }
            Some(n) => check_pinned_substeps(&model, self.dt, n, "truth")?,
        }
        Ok(())
    }

    /// Number of output steps (excluding t = 0).
    pub fn n_steps(&self) -> usize {
        (self.duration / self.dt).round() as usize
    }
}

/// Why a simulation failed (its configuration was valid).
#[derive(Debug, thiserror::Error)]
pub enum SimulationError {
    /// The truth design could not be built into a model.
    #[error("building the truth model: {0}")]
    Truth(#[source] assrsim::DesignError),
    /// The truth's integrator could not be set up for the step (see
    /// [`SimulationConfig::validate`], which refuses such a configuration up front).
    #[error("setting up the truth's integrator: {0}")]
    TruthStep(#[source] assrsim::StepError),
    /// The truth's state stopped being finite (the body blew up): a gait or fish far outside
    /// what the model can integrate, or a fixed `[truth] substeps` at the stability limit at
    /// rest (one beyond it is refused up front), which a moving fish may pass. Before this
    /// check such a run went on and wrote an all-NaN truth. The time prints short: the step's
    /// end as summed was `0.41000000000000003`.
    #[error(
        "the truth simulation blew up at t = {} s (its state is no longer finite): check the gait's amplitudes, the fish's properties and [truth] substeps",
        crate::error::Num(*t_s)
    )]
    TruthDiverged {
        /// End of the step whose state was not finite. Units: s.
        t_s: f64,
    },
    /// The estimator could not be built or failed beyond its recovery.
    #[error(transparent)]
    Estimator(#[from] EstimatorError),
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

/// Everything a run recorded, one entry per sample (k = 0 is the initial state).
#[derive(Debug, Clone, Default)]
pub struct RunRecord {
    /// Sample times. Units: s.
    pub t: Vec<f64>,
    /// Truth per sample.
    pub truth: Vec<TruthSample>,
    /// Names of the measured components (`bend_2`, `imu_3_ax`, `gps_x`, ...).
    pub measurement_names: Vec<String>,
    /// Measured values per sample (`None`: no sample).
    pub measurements: Vec<Vec<Option<f64>>>,
    /// Estimator output per sample (empty for a truth-only run).
    pub estimate: Vec<Estimate>,
    /// Node positions of the estimator's posterior-mean body per sample, head to tail (empty
    /// for a truth-only run; the MCAP scene draws it beside the true body). Units: m.
    pub estimated_nodes: Vec<Vec<[f64; 2]>>,
    /// The posterior covariance of the estimated head's position per sample, `[xx, xy, yy]`
    /// ([`crate::Estimator::head_covariance`]; empty for a truth-only run). Units: m^2.
    pub estimated_head_covariance: Vec<[f64; 3]>,
    /// Metrics (runs with a known truth only).
    pub metrics: Option<RunMetrics>,
    /// Wall-clock time spent in the estimator.
    pub filter_time: Duration,
    /// Wall-clock time of the whole run.
    pub wall_time: Duration,
    /// Filter-model state dimension.
    pub state_dim: usize,
    /// Filter-model sub-steps per step.
    pub filter_substeps: usize,
    /// The filter model's material damping beta (the fish's, or `[filter_model]
    /// structural_damping`, or the positions-only default). Units: s.
    pub filter_structural_damping: f64,
    /// Truth-model sub-steps per step.
    pub truth_substeps: usize,
    /// The health random walk's final sd per step, per actuator
    /// ([`crate::Estimator::health_walk_sd`]; empty for a truth-only run). Units: 1.
    pub final_health_walk_sd: Vec<f64>,
    /// The filter's per-stage counters and timers.
    pub filter_stats: Option<reach_filter::FilterStats>,
    /// The estimator's counters.
    pub counters: Option<Counters>,
    /// Health-alarm events, in time order.
    pub alarms: Vec<AlarmEvent>,
    /// Per-actuator alarm outcome.
    pub alarm_summary: Vec<AlarmSummary>,
    /// Divergence recoveries, in time order.
    pub recoveries: Vec<RecoveryEvent>,
}

impl RunRecord {
    /// Append one estimate and collect its alarm events.
    pub fn push_estimate(&mut self, e: &Estimate) {
        self.alarms.extend_from_slice(&e.events);
        self.estimate.push(e.clone());
    }

    /// Close the record of an estimator run: statistics, counters, recoveries, the alarm
    /// summary and, when the truth is known, the metrics with `change_times` (which
    /// [`metrics::experiment_change_times`] moves to after the ramp).
    pub fn finish(&mut self, est: &Estimator, change_times: Option<&[Option<f64>]>, duration: f64) {
        self.filter_stats = Some(*est.filter_stats());
        self.counters = Some(*est.counters());
        self.final_health_walk_sd = est.health_walk_sd();
        self.recoveries = est.recoveries().to_vec();
        let cfg = est.config();
        let start = cfg.gait.ramp_s + cfg.delay_s;
        let change = change_times.map(|c| metrics::experiment_change_times(c, start));
        self.alarm_summary = est.alarm_summary(change.as_deref().unwrap_or(&[]));
        if let Some(change) = change {
            let truth_h: Vec<Vec<f64>> = self.truth.iter().map(|s| s.health.clone()).collect();
            let est_h: Vec<Vec<f64>> = self.estimate.iter().map(|s| s.health.clone()).collect();
            let rtf = duration / self.filter_time.as_secs_f64().max(1e-12);
            let mut m = metrics::compute(
                &self.t,
                &est_h,
                &truth_h,
                &change,
                est.consistency_fraction(),
                rtf,
            );
            let c = est.counters();
            m.rating = m.rating.with_skipped_steps(c.skipped_steps, c.steps);
            self.metrics = Some(m);
        }
    }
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

/// The most filter steps of `dt` between two samples of the fastest of `sensors`, each read at
/// the steps [`sampled`] gives: 1 when one of them reads every step (no `rate_hz`, or a rate
/// at or above 1 / dt). A robot whose sensors all read slower than the step logs a sample only
/// when one of them reads, so its log's period is this many steps, not `dt`. As an `f64`,
/// since a rate of 1e-300 Hz is a valid (useless) scenario and its count overflows any integer.
pub fn sample_steps(sensors: &[Sensor], dt: f64) -> f64 {
    let fastest = sensors
        .iter()
        .map(|s| s.rate_hz.unwrap_or(f64::INFINITY))
        .fold(0.0f64, f64::max);
    // The eps of `sampled`: a rate that divides the step rate reads every 1 / (r dt) steps.
    (1.0 / (fastest * dt) - 1e-9).ceil().max(1.0)
}

fn truth_sample(model: &Model, gait: &Gait, state: &State, health: &[f64], t: f64) -> TruthSample {
    let n = model.n_actuators();
    let mut bends = vec![0.0; n];
    model.bends(state, &mut bends);
    let torques = (0..n).map(|i| health[i] * gait.torque(i, t)).collect();
    let mut flat = vec![0.0; 3 * model.n_nodes()];
    model.node_positions(state, &mut flat);
    TruthSample {
        head: model.head_position(state),
        heading: model.heading(state),
        com: model.center_of_mass(state),
        com_vel: model.com_velocity(state),
        bends,
        torques,
        health: health.to_vec(),
        nodes: flat.chunks_exact(3).map(|c| [c[0], c[1]]).collect(),
    }
}

/// Run an experiment: the truth with its sensors and, unless `estimator` is `None` (the
/// simulator alone), the estimator on every sample. `progress` is called after every step
/// with the number of steps done.
pub fn simulate(
    sim: &SimulationConfig,
    estimator: Option<&EstimatorConfig>,
    progress: Option<&(dyn Fn(u64) + Sync)>,
) -> Result<RunRecord, SimulationError> {
    let wall = Instant::now();
    let dt = sim.dt;
    let n_steps = sim.n_steps();
    let truth_model =
        Model::with_options(&sim.design, sim.model_options).map_err(SimulationError::Truth)?;
    let mut stepper = match sim.substeps {
        Some(n) => Stepper::with_substeps(&truth_model, dt, n),
        None => Stepper::try_new(&truth_model, dt).map_err(SimulationError::TruthStep)?,
    };
    let mut state = truth_model.initial_state();
    let mut noise = SensorNoise::new(derive_seed(sim.seed, "sensor-noise"));
    let measurement_names: Vec<String> = sim
        .sensors
        .iter()
        .flat_map(|s| s.component_names())
        .collect();
    let m = measurement_names.len();
    let mut est = estimator.map(Estimator::from_config).transpose()?;
    let mut rec = RunRecord {
        t: Vec::with_capacity(n_steps + 1),
        truth: Vec::with_capacity(n_steps + 1),
        measurement_names,
        measurements: Vec::with_capacity(n_steps + 1),
        truth_substeps: stepper.substeps(),
        ..RunRecord::default()
    };
    let mut health = vec![1.0; sim.design.n_actuators()];
    let mut z = vec![0.0; m];
    let mut present = vec![false; m];

    sim.health.at(0.0, &mut health);
    rec.t.push(0.0);
    rec.truth
        .push(truth_sample(&truth_model, &sim.gait, &state, &health, 0.0));
    rec.measurements.push(vec![None; m]);
    if let Some(e) = &mut est {
        rec.state_dim = e.model().state_dim();
        rec.filter_substeps = e.model().substeps();
        rec.filter_structural_damping = e.model().model().structural_damping();
        // The empty first sample fixes the estimator's origin at t = 0.
        let out = e.push(&Sample::new(0.0, &z, &present))?;
        rec.push_estimate(out);
        rec.estimated_nodes.push(e.node_positions());
        rec.estimated_head_covariance.push(e.head_covariance());
    }
    for k in 1..=n_steps {
        let t_prev = (k - 1) as f64 * dt;
        let t = k as f64 * dt;
        sim.health.at(t_prev, &mut health);
        stepper.step(&truth_model, &sim.gait, &health, &mut state, t_prev);
        if !state.q.iter().chain(&state.v).all(|x| x.is_finite()) {
            return Err(SimulationError::TruthDiverged { t_s: t });
        }
        sim.health.at(t, &mut health);
        // Sensors: noise-free outputs, then seeded noise, only where a sample is due.
        let accel = stepper.accelerations(&truth_model, &sim.gait, &health, &state, t);
        let mut off = 0;
        for s in &sim.sensors {
            let d = s.dim();
            let out = &mut z[off..off + d];
            s.output(&truth_model, &state, accel, out);
            noise.corrupt(s, out);
            present[off..off + d].fill(sampled(s.rate_hz, k, dt));
            off += d;
        }
        rec.t.push(t);
        rec.truth
            .push(truth_sample(&truth_model, &sim.gait, &state, &health, t));
        rec.measurements.push(
            z.iter()
                .zip(&present)
                .map(|(&v, &p)| p.then_some(v))
                .collect(),
        );
        if let Some(e) = &mut est {
            let t0 = Instant::now();
            let out = e.push(&Sample::new(t, &z, &present))?;
            rec.filter_time += t0.elapsed();
            rec.push_estimate(out);
            rec.estimated_nodes.push(e.node_positions());
            rec.estimated_head_covariance.push(e.head_covariance());
        }
        if let Some(p) = progress {
            p(k as u64);
        }
    }
    if let Some(e) = &est {
        // The change times from the truth's samples, as `replay` and `stream` take them from a
        // log's health columns, so that a run and the replay of its log score alike: a ramp
        // that starts between two samples changes at the first sample after it.
        let truth_h: Vec<Vec<f64>> = rec.truth.iter().map(|s| s.health.clone()).collect();
        let change = metrics::change_times_of_series(&rec.t, &truth_h, 1.0);
        rec.finish(e, Some(&change), sim.duration);
    }
    rec.wall_time = wall.elapsed();
    Ok(rec)
}
