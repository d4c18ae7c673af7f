//! How much the measurements can tell about actuator health, before any filter runs.
//!
//! For a fish, a gait and a set of candidate sensors, the simulator is run at the operating
//! health `h0` and with each actuator's health moved by `±delta`. Central differences give
//! the sensitivity `J_k = dy_k/dh` of every noise-free measurement component at every sample
//! `k`. With independent Gaussian noise of variance `r_c` per component, the Fisher
//! information about a health vector that is constant over the window is
//!
//! ```text
//! F = sum_k sum_c J_kc^T J_kc / r_c        (n_act x n_act)
//! ```
//!
//! and the Cramér–Rao bound says any unbiased estimator has `cov(h_hat) >= F^-1`. So
//! `sqrt((F^-1)_ii)` bounds actuator i's health standard deviation from below, and the
//! correlation of `F^-1` shows which actuators the sensors confuse with each other (a value
//! near ±1). The eigen-decomposition of `F` gives its condition number: a near-singular `F`
//! means some combination of healths leaves no trace in the measurements.
//!
//! Because the sensitivity of each component is stored, the information of any subset of
//! the candidate sensors is a sum over that subset: every placement is ranked from one set
//! of `2 n_act + 1` simulations.
//!
//! Modelling choices (see `docs/design/experiment.md`): health is a constant parameter over
//! the window (the filter's health random walk can only lose information, so the filter's
//! sd should stay above this bound); bend differences are wrapped; a sensor with a sample
//! rate contributes only at its sampled steps.

use assrsim::{FishDesign, Gait, Model, ModelOptions, Sensor, Stepper, wrap_angle};
use faer::{Mat, Side};

use crate::simulation::sampled;

/// What the analysis simulates.
#[derive(Debug, Clone)]
pub struct ObservabilityConfig {
    /// The fish (at the resolution of the truth model).
    pub design: FishDesign,
    /// Build options of the model.
    pub model_options: ModelOptions,
    /// Fixed integrator sub-steps per step (None: from the stability limit).
    pub substeps: Option<usize>,
    /// The gait.
    pub gait: Gait,
    /// Candidate sensors with their noise covariances, in measurement order.
    pub sensors: Vec<Sensor>,
    /// Output step. Units: s.
    pub dt: f64,
    /// End of the window. Units: s.
    pub duration: f64,
    /// Samples before this time are simulated but carry no information (the start-up
    /// transient). Units: s.
    pub skip_s: f64,
    /// Operating health (one per actuator), constant over the run: the point the
    /// sensitivities are taken at. Units: 1.
    pub health: Vec<f64>,
    /// Finite-difference step of the health. Units: 1.
    pub delta: f64,
}

/// Why an analysis could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ObservabilityError {
    /// The model does not build.
    #[error("the model does not build: {0}")]
    Model(#[from] assrsim::DesignError),
    /// A setting is outside its domain.
    #[error("{field}: {message}")]
    Config {
        /// The setting.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A simulation gave a non-finite measurement.
    #[error("the simulation with health {health:?} gave a non-finite measurement at t = {t} s")]
    NonFinite {
        /// The health of that run.
        health: Vec<f64>,
        /// When. Units: s.
        t: f64,
    },
}

/// One value per actuator, each finite in `[0, MAX_HEALTH_BOUND]`. A health of 0 (a failed
/// actuator) is allowed: the differences then probe it at `-delta`, a slight reversed torque,
/// which the gait law takes linearly.
fn check_health(field: &'static str, h: &[f64], n_act: usize) -> Result<(), ObservabilityError> {
    if h.len() != n_act {
        return Err(ObservabilityError::Config {
            field,
            message: format!("{} values for {n_act} actuators", h.len()),
        });
    }
    let max = crate::config::MAX_HEALTH_BOUND;
    match h
        .iter()
        .enumerate()
        .find(|(_, h)| !(h.is_finite() && (0.0..=max).contains(*h)))
    {
        Some((a, &v)) => Err(ObservabilityError::Config {
            field,
            message: format!(
                "A{}'s health {} is not in [0, {max}]",
                a + 1,
                crate::error::Num(v)
            ),
        }),
        None => Ok(()),
    }
}

/// Sensitivities of every measurement component to every actuator's health.
#[derive(Debug, Clone)]
pub struct Sensitivities {
    n_act: usize,
    /// Components of each candidate sensor: `groups[s] = first..end`.
    groups: Vec<std::ops::Range<usize>>,
    /// Noise variance per component. Units: component unit squared.
    variances: Vec<f64>,
    /// `rows[k][c * n_act + a] = dy_kc / dh_a` over the informative samples, 0 where the
    /// component was not sampled.
    rows: Vec<Vec<f64>>,
}

/// Smallest finite-difference step of the health. The bounds agree to four digits from 0.05
/// down to 1e-8 on the paper fish, and are wrong by a factor of 3 at 1e-12 (`--delta 1e-300`
/// gave every placement "unobservable"), so a step well above round-off is asked for.
pub const MIN_DELTA: f64 = 1e-6;

impl Sensitivities {
    /// From a user's simulation `run(h) -> y`, where `y[k][c]` is component `c` at sample `k`
    /// (`None`: not sampled). `groups` partitions the components into sensors, `wrapped[c]`
    /// marks angles whose differences wrap at ±π.
    pub fn by_central_differences<E>(
        h0: &[f64],
        delta: f64,
        groups: Vec<std::ops::Range<usize>>,
        variances: Vec<f64>,
        wrapped: &[bool],
        mut run: impl FnMut(&[f64]) -> Result<Vec<Vec<Option<f64>>>, E>,
    ) -> Result<Sensitivities, E> {
        let n_act = h0.len();
        let m = variances.len();
        let mut rows: Vec<Vec<f64>> = Vec::new();
        let mut h = h0.to_vec();
        for a in 0..n_act {
            h[a] = h0[a] + delta;
            let plus = run(&h)?;
            h[a] = h0[a] - delta;
            let minus = run(&h)?;
            h[a] = h0[a];
            if rows.is_empty() {
                rows = vec![vec![0.0; m * n_act]; plus.len()];
            }
            for (k, (yp, ym)) in plus.iter().zip(&minus).enumerate() {
                for c in 0..m {
                    if let (Some(p), Some(q)) = (yp[c], ym[c]) {
                        let d = if wrapped[c] { wrap_angle(p - q) } else { p - q };
                        rows[k][c * n_act + a] = d / (2.0 * delta);
                    }
                }
            }
        }
        Ok(Sensitivities {
            n_act,
            groups,
            variances,
            rows,
        })
    }

    /// Runs the fish `2 n_act` times (central differences about `cfg.health`).
    pub fn of_fish(cfg: &ObservabilityConfig) -> Result<Sensitivities, ObservabilityError> {
        Self::of_fish_with_progress(cfg, None)
    }

    /// [`Sensitivities::of_fish`], calling `progress` after each of the `2 n_act` runs.
    pub fn of_fish_with_progress(
        cfg: &ObservabilityConfig,
        progress: Option<&(dyn Fn() + Sync)>,
    ) -> Result<Sensitivities, ObservabilityError> {
        let model = Model::with_options(&cfg.design, cfg.model_options)?;
        let n_act = model.n_actuators();
        check_health("health", &cfg.health, n_act)?;
        if !(cfg.delta >= MIN_DELTA && cfg.delta < 1.0) {
            return Err(ObservabilityError::Config {
                field: "delta",
                message: format!(
                    "{} is not in [{MIN_DELTA:e}, 1): below {MIN_DELTA:e} the difference of two \
                     runs is round-off, and from 1 on the step is as large as full health",
                    crate::error::Num(cfg.delta),
                ),
            });
        }
        if !(cfg.skip_s.is_finite() && cfg.skip_s >= 0.0) {
            return Err(ObservabilityError::Config {
                field: "skip_s",
                message: format!(
                    "must be a finite number of seconds >= 0, got {}",
                    crate::error::Num(cfg.skip_s)
                ),
            });
        }
        if !(cfg.dt > 0.0 && cfg.duration > cfg.skip_s) {
            return Err(ObservabilityError::Config {
                field: "duration",
                message: format!(
                    "the window from skip_s = {} s to the end at {} s (step {} s) is empty: \
                     skip_s must be less than the duration",
                    crate::error::Num(cfg.skip_s),
                    crate::error::Num(cfg.duration),
                    crate::error::Num(cfg.dt)
                ),
            });
        }
        if cfg.sensors.is_empty() {
            return Err(ObservabilityError::Config {
                field: "sensors",
                message: "no candidate sensor".into(),
            });
        }
        let mut groups = Vec::new();
        let mut variances = Vec::new();
        let mut wrapped = Vec::new();
        for s in &cfg.sensors {
            let first = variances.len();
            for c in 0..s.dim() {
                variances.push(s.variance(c));
                wrapped.push(s.kind == assrsim::SensorKind::Bend);
            }
            groups.push(first..variances.len());
        }
        let m = variances.len();
        let n_steps = (cfg.duration / cfg.dt).round() as usize;
        let first_informative = (cfg.skip_s / cfg.dt).ceil().max(1.0) as usize;
        let run = |h: &[f64]| -> Result<Vec<Vec<Option<f64>>>, ObservabilityError> {
            let mut stepper = match cfg.substeps {
                Some(n) => Stepper::with_substeps(&model, cfg.dt, n),
                None => Stepper::new(&model, cfg.dt),
            };
            let mut state = model.initial_state();
            let mut y = Vec::with_capacity(n_steps + 1 - first_informative);
            let mut z = vec![0.0; m];
            for k in 1..=n_steps {
                let t_prev = (k - 1) as f64 * cfg.dt;
                let t = k as f64 * cfg.dt;
                stepper.step(&model, &cfg.gait, h, &mut state, t_prev);
                if k < first_informative {
                    continue;
                }
                let accel = stepper.accelerations(&model, &cfg.gait, h, &state, t);
                let mut row = vec![None; m];
                for (s, g) in cfg.sensors.iter().zip(&groups) {
                    let out = &mut z[g.clone()];
                    s.output(&model, &state, accel, out);
                    if sampled(s.rate_hz, k, cfg.dt) {
                        for c in g.clone() {
                            if !z[c].is_finite() {
                                return Err(ObservabilityError::NonFinite {
                                    health: h.to_vec(),
                                    t,
                                });
                            }
                            row[c] = Some(z[c]);
                        }
                    }
                }
                y.push(row);
            }
            if let Some(p) = progress {
                p();
            }
            Ok(y)
        };
        Sensitivities::by_central_differences(
            &cfg.health,
            cfg.delta,
            groups.clone(),
            variances,
            &wrapped,
            run,
        )
    }

    /// Number of actuators.
    pub fn n_actuators(&self) -> usize {
        self.n_act
    }

    /// Number of candidate sensors.
    pub fn n_sensors(&self) -> usize {
        self.groups.len()
    }

    /// Fisher information about the health carried by the candidate sensors `subset`
    /// (indices into the candidates). Units: 1 (health is dimensionless).
    pub fn fisher(&self, subset: &[usize]) -> Mat<f64> {
        let n = self.n_act;
        let mut f = Mat::<f64>::zeros(n, n);
        for row in &self.rows {
            for &s in subset {
                for c in self.groups[s].clone() {
                    let j = &row[c * n..(c + 1) * n];
                    let w = 1.0 / self.variances[c];
                    for a in 0..n {
                        for b in 0..n {
                            f[(a, b)] += w * j[a] * j[b];
                        }
                    }
                }
            }
        }
        f
    }
}

/// The Cramér–Rao bound of one placement.
#[derive(Debug, Clone, PartialEq)]
pub struct HealthBound {
    /// Lower bound on each actuator's health standard deviation, `sqrt((F^-1)_ii)`
    /// (infinite where the information is singular). Units: 1.
    pub sd: Vec<f64>,
    /// Correlation of `F^-1` (NaN where a bound is infinite). Units: 1.
    pub correlation: Vec<Vec<f64>>,
    /// Condition number of `F`, `lambda_max / lambda_min` (infinite when singular). Units: 1.
    pub condition: f64,
}

impl HealthBound {
    /// The worst actuator's bound. Units: 1.
    pub fn worst(&self) -> f64 {
        self.sd.iter().copied().fold(0.0, f64::max)
    }

    /// The strongest confusion between two actuators: `(a, b, corr)` with the largest
    /// `|corr|` off the diagonal (0-based; None with fewer than two actuators).
    pub fn strongest_confusion(&self) -> Option<(usize, usize, f64)> {
        let n = self.sd.len();
        let mut best: Option<(usize, usize, f64)> = None;
        for a in 0..n {
            for b in a + 1..n {
                let c = self.correlation[a][b];
                let better = match best {
                    None => true,
                    Some((_, _, x)) => c.abs() > x.abs() || x.is_nan(),
                };
                if better {
                    best = Some((a, b, c));
                }
            }
        }
        best
    }
}

/// Eigenvalues of `F` below this fraction of the largest count as zero: the information in
/// that direction is at the level of the finite-difference and summation round-off.
const SINGULAR_RELATIVE: f64 = 1e-12;

/// The bound from a Fisher information matrix (symmetric, positive semi-definite).
pub fn bound(f: &Mat<f64>) -> HealthBound {
    let n = f.nrows();
    let nan = || HealthBound {
        sd: vec![f64::INFINITY; n],
        correlation: vec![vec![f64::NAN; n]; n],
        condition: f64::INFINITY,
    };
    let Ok(evd) = f.self_adjoint_eigen(Side::Lower) else {
        return nan();
    };
    let s = evd.S();
    let u = evd.U();
    let lambda: Vec<f64> = (0..n).map(|i| s[i]).collect();
    let max = lambda.iter().copied().fold(0.0, f64::max);
    let min = lambda.iter().copied().fold(f64::INFINITY, f64::min);
    if max.is_nan() || max <= 0.0 {
        return nan();
    }
    let condition = if min > SINGULAR_RELATIVE * max {
        max / min
    } else {
        f64::INFINITY
    };
    // F^-1 = U diag(1/lambda) U^T; a direction without information makes every health it
    // touches unbounded.
    let mut cov = vec![vec![0.0; n]; n];
    let mut unbounded = vec![false; n];
    for (k, &l) in lambda.iter().enumerate() {
        if l > SINGULAR_RELATIVE * max {
            for a in 0..n {
                for b in 0..n {
                    cov[a][b] += u[(a, k)] * u[(b, k)] / l;
                }
            }
        } else {
            for a in 0..n {
                if u[(a, k)].abs() > 1e-6 {
                    unbounded[a] = true;
                }
            }
        }
    }
    let sd: Vec<f64> = (0..n)
        .map(|a| {
            if unbounded[a] {
                f64::INFINITY
            } else {
                cov[a][a].max(0.0).sqrt()
            }
        })
        .collect();
    let correlation = (0..n)
        .map(|a| {
            (0..n)
                .map(|b| {
                    if unbounded[a] || unbounded[b] {
                        f64::NAN
                    } else if a == b {
                        1.0
                    } else {
                        cov[a][b] / (sd[a] * sd[b])
                    }
                })
                .collect()
        })
        .collect();
    HealthBound {
        sd,
        correlation,
        condition,
    }
}
