//! The typed configuration of one estimator: filter model, gait, sensors, noise, sigma points
//! and every per-sample policy. It knows nothing of TOML: `reach-cli` resolves a scenario file
//! into it, the Python package builds it from a dict, a robot builds it in code.

use assrsim::{FishDesign, Gait, Integrator, ModelOptions, Sensor};
use reach_filter::SigmaScheme;
use serde::Serialize;

use crate::alarm::AlarmSettings;
use crate::change::ChangeSettings;
use crate::error::{ConfigError, Num};
use crate::health_noise::HealthNoiseSettings;
use crate::recovery::DivergenceSettings;

/// Sigma-point scheme.
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum SigmaKind {
    /// The paper's set with scaling `n_sigma`.
    Paper,
    /// Julier's set with `kappa`.
    Julier,
    /// Van der Merwe's scaled set with `alpha`, `beta`, `kappa`.
    Merwe,
    /// The spherical simplex set: `n + 1` points instead of `2n + 1`, no scaling key
    /// ([`reach_filter::sigma`]).
    Simplex,
    /// The paired simplex set: `±` pairs along the marginal factor of the health block and a
    /// simplex over the body given health, `n + actuators + 1` points, no scaling key. It
    /// approximates [`SigmaKind::HealthFirst`], not [`SigmaKind::Paper`]
    /// (`docs/design/estimator.md`).
    PairedSimplex,
    /// The paper set with `n_sigma = sqrt(n)` (`W_0 = 0`) drawn from the Cholesky factor that
    /// orders health first: the full `2n + 1` set that [`SigmaKind::PairedSimplex`]
    /// approximates. No scaling key.
    HealthFirst,
}

/// Filter settings: sigma points, initial covariance, process noise, health bounds and the
/// covariance policies.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FilterSettings {
    /// Sigma-point scheme.
    pub sigma: SigmaKind,
    /// Paper n_sigma; `None` = sqrt(n) for the filter's state dimension n. Units: 1.
    pub n_sigma: Option<f64>,
    /// Merwe alpha. Units: 1.
    pub alpha: f64,
    /// Merwe beta. Units: 1.
    pub beta: f64,
    /// Julier / Merwe kappa. Units: 1.
    pub kappa: f64,
    /// Initial sd of nodal positions. Units: m.
    pub p0_position_sd: f64,
    /// Initial sd of nodal rates. Units: m/s.
    pub p0_rate_sd: f64,
    /// Initial sd of health. Units: 1.
    pub p0_health_sd: f64,
    /// Initial sd of the angle DOF (and the modal reset's angle scale). Units: rad.
    pub p0_angle_sd: f64,
    /// Initial sd of the angular rates (and the modal reset's rate scale). Units: rad/s.
    pub p0_angular_rate_sd: f64,
    /// Process-noise sd of nodal positions per filter step. Units: m.
    pub q_position_sd: f64,
    /// Process-noise sd of nodal rates per filter step. Units: m/s.
    pub q_rate_sd: f64,
    /// Process-noise sd of the angle DOF per filter step. Units: rad.
    pub q_angle_sd: f64,
    /// Process-noise sd of the angular rates per filter step. Units: rad/s.
    pub q_angular_rate_sd: f64,
    /// Process-noise sd of the health random walk per filter step. Units: 1.
    pub q_health_sd: f64,
    /// Reset the body block of P after every sample (see [`crate::covariance`]): the
    /// body's absolute pose and speed are not observable from bend sensors, and without the
    /// reset their variance grows until sigma points crush elements.
    pub reset_body_covariance: bool,
    /// The body reset in modal form: the elastic modes below this frequency. Units: Hz (None:
    /// the diagonal reset to P0).
    pub reset_modes_below_hz: Option<f64>,
    /// With the modal reset: the next prediction draws its sigma points from the reset's
    /// factor only (`2r + 1` model runs instead of `2n + 1`).
    pub modal_sigma_points: bool,
    /// Restart health (mean and covariance back to the initial values) when the gait's
    /// amplitude ramp ends: during the ramp torque amplitude and health multiply each other, so
    /// what the filter learns of health then reflects the ramp model more than the actuator.
    pub restart_health_after_ramp: bool,
    /// Initial health estimate of every actuator. Units: 1.
    pub initial_health: f64,
    /// Health bounds [h_min, h_max]. Units: 1.
    pub health_bounds: [f64; 2],
    /// Run sigma points in parallel (rayon); results are bit-identical to serial.
    pub parallel: bool,
    /// Propagate the sigma points [`assrsim::LANES`] at a time in SIMD lanes
    /// ([`assrsim::BatchStepper`]) where the model allows it (explicit integrator, no rigid
    /// groups). The results are the point-by-point propagation's to the bit, so only the speed
    /// changes. Default true.
    pub batch_sigma_points: bool,
}

impl FilterSettings {
    /// The sigma-point scheme for a state of dimension `n` whose last `n_health` entries are
    /// health (the paper's `n_sigma` defaults to sqrt(n)).
    pub fn sigma_scheme(&self, n: usize, n_health: usize) -> SigmaScheme {
        match self.sigma {
            SigmaKind::Paper => SigmaScheme::Paper {
                n_sigma: self.n_sigma.unwrap_or((n as f64).sqrt()),
            },
            SigmaKind::Julier => SigmaScheme::Julier { kappa: self.kappa },
            SigmaKind::Merwe => SigmaScheme::Merwe {
                alpha: self.alpha,
                beta: self.beta,
                kappa: self.kappa,
            },
            SigmaKind::Simplex => SigmaScheme::Simplex,
            SigmaKind::PairedSimplex => SigmaScheme::PairedSimplex { pairs: n_health },
            SigmaKind::HealthFirst => SigmaScheme::PairedSimplex { pairs: n },
        }
    }
}

impl Default for FilterSettings {
    /// The values of the embedded default scenario.
    fn default() -> Self {
        FilterSettings {
            sigma: SigmaKind::Paper,
            n_sigma: None,
            alpha: 1e-3,
            beta: 2.0,
            kappa: 0.0,
            p0_position_sd: 1e-3,
            p0_rate_sd: 1e-3,
            p0_health_sd: 0.1,
            p0_angle_sd: 1e-3,
            p0_angular_rate_sd: 1e-3,
            q_position_sd: 1e-5,
            q_rate_sd: 1e-3,
            q_angle_sd: 1e-5,
            q_angular_rate_sd: 1e-3,
            q_health_sd: 0.03,
            reset_body_covariance: false,
            reset_modes_below_hz: None,
            modal_sigma_points: false,
            restart_health_after_ramp: false,
            initial_health: 1.0,
            health_bounds: [0.0, 1.5],
            parallel: true,
            batch_sigma_points: true,
        }
    }
}

/// The windowed NIS test.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct ConsistencySettings {
    /// Window length N. Units: updates.
    pub window: usize,
    /// Two-sided false-positive rate, in (0, 1). Units: 1.
    pub alpha: f64,
}

impl Default for ConsistencySettings {
    fn default() -> Self {
        ConsistencySettings {
            window: 50,
            alpha: 0.05,
        }
    }
}

/// Everything one [`crate::Estimator`] needs.
#[derive(Debug, Clone)]
pub struct EstimatorConfig {
    /// Filter-model design at its own resolution, before the stiffness scales.
    pub design: FishDesign,
    /// Build options of the filter model.
    pub model_options: ModelOptions,
    /// Fixed integrator sub-steps per filter step (None: from the stability limit).
    pub substeps: Option<usize>,
    /// The filter model's integrator: the explicit reference (default) or the implicit step
    /// over the whole filter step ([`assrsim::implicit`]).
    pub integrator: Integrator,
    /// The gait the robot swims (its torque law drives the filter model).
    pub gait: Gait,
    /// The measured sensors, in measurement order; their `covariance` is the filter's R.
    pub sensors: Vec<Sensor>,
    /// Sample period: the spacing of the time grid the filter steps on. Units: s.
    pub dt: f64,
    /// Filter steps per sample (>= 1): predict-only steps in between; Q is per filter step.
    pub steps_per_sample: usize,
    /// Measurement delay: a sample stamped t shows the body at `t - delay_s`. Units: s.
    pub delay_s: f64,
    /// Per-actuator Young's-modulus scales of the filter model (None: nominal). Units: 1.
    pub stiffness_scale: Option<Vec<f64>>,
    /// Filter settings.
    pub filter: FilterSettings,
    /// The windowed NIS test.
    pub consistency: ConsistencySettings,
    /// Health alarms.
    pub alarm: AlarmSettings,
    /// Divergence criterion and recovery.
    pub divergence: DivergenceSettings,
    /// Health change detection.
    pub change: ChangeSettings,
    /// Adaptive health noise ([`crate::health_noise`]).
    pub health_noise: HealthNoiseSettings,
    /// A gap between samples longer than this is refused by [`crate::Estimator::push`].
    /// Units: s.
    pub max_gap_s: f64,
}

/// Default for [`EstimatorConfig::max_gap_s`]. Units: s.
pub const MAX_GAP_S: f64 = 10.0;

/// Shortest step (`dt`) a run, an estimator or a `reach.Fish` may take: one nanosecond. Time in
/// REACH is resolved to the nanosecond: a recording's messages are stamped in integer
/// nanoseconds (MCAP log times, ROS 2 stamps), and the sampling of a sensor's `rate` and the
/// metrics' change time compare times to 1e-9 s, so steps shorter than that collapse onto one
/// time stamp and one sample. At a nanosecond a body moving 0.1 m/s still moves by 1e-10 m a
/// step, far above the 1e-17 m resolution of its coordinates; at `dt = 1e-300` a step moved no
/// coordinate by one bit and a `reach.Fish` stood still however long it was stepped.
/// Units: s.
pub const MIN_DT: f64 = 1e-9;

/// Check a step `dt` (s): finite, positive and at least [`MIN_DT`]. The error is the reason,
/// for the caller to name its field.
pub fn check_dt(dt: f64) -> Result<(), String> {
    if !(dt.is_finite() && dt > 0.0) {
        Err(format!("must be a positive number, got {}", Num(dt)))
    } else if dt < MIN_DT {
        Err(format!(
            "{} s is shorter than the shortest step, {MIN_DT:e} s (REACH resolves time to the \
             nanosecond: recordings stamp it in integer ns)",
            Num(dt)
        ))
    } else {
        Ok(())
    }
}

/// Largest magnitude of either health bound (`filter.health_bounds`): ten times the nominal
/// torque. Health scales an actuator's torque (1 = as designed, 0 = none); an actuator
/// delivering ten times its design torque is no degraded actuator but another one, whose torque
/// belongs in the gait's amplitudes. The bounds also admit the true health and the filter's
/// initial health, and on the paper fish a health of 100 makes the truth blow up and the filter
/// fail on most steps (measured); bounds of ±1e300 were accepted, and `initial_health = 1e300`
/// then ran a filter that failed on every step. Units: 1.
pub const MAX_HEALTH_BOUND: f64 = 10.0;

/// Check the health bounds `[lo, hi]`: finite, `lo < hi`, each within ±[`MAX_HEALTH_BOUND`].
/// The error is the reason, for the caller to name `filter.health_bounds`.
pub fn check_health_bounds(lo: f64, hi: f64) -> Result<(), String> {
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        Err(format!(
            "must be [low, high] with low < high, got [{}, {}]",
            Num(lo),
            Num(hi)
        ))
    } else if lo.abs() > MAX_HEALTH_BOUND || hi.abs() > MAX_HEALTH_BOUND {
        Err(format!(
            "[{}, {}] reaches beyond ±{MAX_HEALTH_BOUND} (health is the fraction of an \
             actuator's design torque it delivers; ten times it is another actuator)",
            Num(lo),
            Num(hi)
        ))
    } else {
        Ok(())
    }
}

/// Largest NIS window (consistency test and change detector) a configuration may ask for: a
/// million updates, 2.8 hours at 100 Hz. The window's buffer is allocated when the estimator
/// is built, so a larger one would abort the process instead of returning an error. Units:
/// updates.
pub const MAX_WINDOW: usize = 1_000_000;

/// Largest filter model (elements in all): the filter's covariance and sigma points are dense,
/// so n = 6 (elements + 1) + actuators bounds its memory by about 10 n² doubles. At 500
/// elements (n ≈ 3 000) that is about 0.7 GB; the paper's filter has 20. Units: elements.
pub const MAX_FILTER_ELEMENTS: usize = 500;

/// Most filter steps per sample (`steps_per_sample`): each is a whole predict of every sigma
/// point, so beyond this a log of seconds takes hours (`--steps-per-sample 1000000000` hung
/// `reach replay`). A thousand steps per sample already put a 12 Hz log's filter step at 83 µs,
/// below the explicit sub-step of the paper fish. Units: 1.
pub const MAX_STEPS_PER_SAMPLE: usize = 1000;

/// Most integrator sub-steps per step a model may need at its explicit stability limit (the
/// same bound as an explicit `substeps`): beyond it a run of seconds takes hours, so the
/// configuration is refused up front instead. Units: 1.
pub const MAX_SUBSTEPS: usize = 100_000;

/// Largest truth model (elements in all). Building a model forms dense `n x n` matrices of its
/// DOF to find its stability limit (1.8 GB each at 5 000 elements), and above 200 elements that
/// limit comes from a Gershgorin bound that asks for far more sub-steps than needed (1.8
/// million per 0.01 s at 500), so a finer truth is refused before it is built. Units: elements.
pub const MAX_TRUTH_ELEMENTS: usize = 1_000;

/// The error for a `substeps` that pins the explicit sub-step `dt / substeps` beyond the
/// stability limit `2 / omega_max` of `model` at rest, where it blows up for certain: the
/// limit without damping, which damping only lowers, from an omega_max never above the exact
/// one ([`assrsim::Model::omega_max_at_least`]), so no count that steps is refused. The paper
/// fish's truth (dt 0.01 s) blew up at 13 sub-steps and ran 10 s at 14, which is what the
/// limit gives; its default (safety 0.6, the damped limit) takes 26. Without this check the
/// truth failed once its state was no longer finite and a filter model ran with a recovery
/// every few steps (`[filter_model] substeps = 1`: 45 in 200 steps).
pub fn check_pinned_substeps(
    model: &assrsim::Model,
    dt: f64,
    substeps: usize,
    field: &str,
) -> Result<(), ConfigError> {
    let omega = model.omega_max_at_least();
    let limit = 2.0 / omega;
    let h = dt / substeps as f64;
    if !(omega.is_finite() && omega > 0.0) || h <= limit {
        return Ok(());
    }
    let need = (dt / limit).ceil();
    Err(ConfigError {
        field: format!("{field}.substeps"),
        message: format!(
            "{substeps} sub-steps per {} s step make the explicit sub-step {} s, beyond the \
             model's stability limit 2 / omega_max = {} s (omega_max {} rad/s at rest): the \
             integration blows up; at least {} are needed (left out, substeps follows \
             {field}.safety below the limit)",
            Num(dt),
            Num(h),
            Num(limit),
            Num(omega),
            Num(need)
        ),
    })
}

/// The explicit sub-steps `model` needs per `dt` at its stability limit, or the error to report
/// for `field` when it needs more than [`MAX_SUBSTEPS`].
pub fn check_substeps(model: &assrsim::Model, dt: f64, field: &str) -> Result<usize, ConfigError> {
    let n = (dt / model.stable_substep()).ceil();
    if n.is_finite() && n <= MAX_SUBSTEPS as f64 {
        return Ok(n.max(1.0) as usize);
    }
    // A small safety factor, not the mesh or the material, when the default one would step
    // the model: `[truth] safety = 1e-4` was told to "use fewer elements", and 5e-324 to check
    // the segments' material, naming only `truth`.
    let default = ModelOptions::default().safety;
    let at_default = (dt / model.stable_substep_at(default)).ceil();
    if model.safety() < default && at_default <= MAX_SUBSTEPS as f64 {
        return Err(ConfigError {
            field: format!("{field}.safety"),
            message: format!(
                "{} makes the explicit sub-step that fraction of the stability limit, so the \
                 model needs {} sub-steps per {} s step, more than {MAX_SUBSTEPS}; at the \
                 default {default} it needs {}: raise it (it trades sub-steps against the \
                 margin below the limit, which is exact for the straight fish)",
                Num(model.safety()),
                Num(n),
                Num(dt),
                Num(at_default.max(1.0))
            ),
        });
    }
    // Fewer elements lengthen the step only while it stays finite; a limit of zero comes from
    // the material (a modulus or mass at the edge of f64), which no mesh fixes.
    let advice = if n.is_finite() {
        "use fewer elements, or check the segments' material: a stiffer or lighter fish needs \
         a shorter step"
    } else {
        "no mesh can step it: check the segments' material (youngs_modulus, density, section)"
    };
    Err(ConfigError {
        field: field.to_string(),
        message: format!(
            "a model of {} elements needs {} sub-steps per {} s step at its explicit \
             stability limit (omega_max = {:.4e} rad/s), more than {MAX_SUBSTEPS}: {advice}",
            model.n_elements(),
            Num(n),
            Num(dt),
            model.omega_max()
        ),
    })
}

/// Smallest `fail_tol` of an implicit filter model: the last iteration's change of a velocity
/// of 0.1 m/s bottoms out near its round-off (1e-17 m/s) and contracts 25- to 70-fold per
/// iteration, so 1e-12 m/s is reachable within [`MAX_IMPLICIT_ITERATIONS`]. Units: m/s.
pub const MIN_FAIL_TOL: f64 = 1e-12;

/// Largest `fail_tol`: 1 m/s is ten times the fish's swimming speed, so a step whose last
/// iteration still changes a velocity by more has not converged by any measure. Units: m/s.
pub const MAX_FAIL_TOL: f64 = 1.0;

/// Smallest Merwe `alpha` (`filter.alpha`). The central weight is `1 - n / (alpha² (n +
/// kappa))`, about `-1 / alpha²`, and the others `1 / (2 alpha² (n + kappa))`: the mean and
/// covariance of the points are sums whose terms are `1 / alpha²` times larger than the
/// result, so they lose `log10(1 / alpha²)` of an f64's 16 digits to cancellation. At 1e-4
/// (the usual lower end of the scaled set's range) that is 8 digits, half; at 1e-8 every
/// digit, and the predicted mean is round-off, while the points' spread `alpha sqrt(n +
/// kappa)` sd falls below one f64 step of the state they are added to (`alpha = 1e-300` was
/// accepted: its square is 0). Units: 1.
pub const MIN_MERWE_ALPHA: f64 = 1e-4;

/// Smallest false-positive rate of a test (`consistency.alpha`, `health_change.alpha`,
/// `alarm.alpha`). Each test compares against `1 - alpha` (or `1 - alpha / 2`), which an f64
/// holds to about 1.1e-16: below that it is 1, the chi-square bound infinite and the alarm's
/// probability never above it, so the test never fires (`consistency.alpha = 1e-17` rated every
/// window consistent, `alarm.alpha = 1e-17` raised no alarm on a failed actuator, both with exit
/// 0). At 1e-12 the rate is still resolved to 1e-4 of itself. Units: 1.
pub const MIN_TEST_ALPHA: f64 = 1e-12;

/// Largest Merwe `beta` (`filter.beta`). Beta carries the prior's fourth moment into the
/// central covariance weight: `beta = kurtosis - 1` matches it (2 for a Gaussian, 5 for a
/// Laplace distribution). A kurtosis is at least 1, so beta is at least 0; one above 1000 is
/// no distribution a Gaussian filter carries, and its central weight then swamps every other
/// point's (`beta = 1e300` was accepted and failed every filter step with exit 0). Units: 1.
pub const MAX_MERWE_BETA: f64 = 1000.0;

/// Widest sigma-point set (`gamma`, in standard deviations along each axis of P) a
/// configuration may ask for, as a multiple of `sqrt(n)` for n states: ten. The mass of an
/// n-dimensional Gaussian lies near a radius of `sqrt(n)` sd, where the paper's set
/// (`n_sigma = sqrt(n)`) and Merwe's with `alpha = 1` put the points; at ten times that radius
/// the density is `exp(-99 n / 2)` of it (1e-881 for the paper filter's 41 states), a state
/// that never occurs, where the model's prediction means nothing (`n_sigma = 1e10` failed
/// every filter step and exited 0). Units: 1.
pub const MAX_SIGMA_SPREAD: f64 = 10.0;

/// Most simplified Newton iterations per implicit stage a configuration may ask for: the
/// iteration contracts about a hundredfold per iteration, so more than a few only repeat
/// round-off. Units: 1.
pub const MAX_IMPLICIT_ITERATIONS: usize = 20;

impl EstimatorConfig {
    /// The model time an estimator starts from when its first sample is stamped `t`: 0, the
    /// gait law's origin, when the sample's model time lies within [`EstimatorConfig::max_gap_s`]
    /// after it; else that model time itself (the gait then taken as already that far in).
    /// Units: s.
    pub fn start_time(&self, t: f64) -> f64 {
        let tm = t - self.delay_s;
        if (0.0..=self.max_gap_s).contains(&tm) {
            0.0
        } else {
            tm
        }
    }

    /// A configuration with the default filter settings for a design, gait and sensors at
    /// period `dt` (s).
    pub fn new(design: FishDesign, gait: Gait, sensors: Vec<Sensor>, dt: f64) -> EstimatorConfig {
        EstimatorConfig {
            design,
            model_options: ModelOptions::default(),
            substeps: None,
            integrator: Integrator::Explicit,
            gait,
            sensors,
            dt,
            steps_per_sample: 1,
            delay_s: 0.0,
            stiffness_scale: None,
            filter: FilterSettings::default(),
            consistency: ConsistencySettings::default(),
            alarm: AlarmSettings::default(),
            divergence: DivergenceSettings::default(),
            change: ChangeSettings::default(),
            health_noise: HealthNoiseSettings::default(),
            max_gap_s: MAX_GAP_S,
        }
    }

    /// Number of measurement rows.
    pub fn measurement_dim(&self) -> usize {
        self.sensors.iter().map(|s| s.dim()).sum()
    }

    /// Filter step. Units: s.
    pub fn filter_dt(&self) -> f64 {
        self.dt / self.steps_per_sample.max(1) as f64
    }

    /// Check every value the estimator relies on; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: &str, message: String| {
            Err(ConfigError {
                field: field.to_string(),
                message,
            })
        };
        let n_act = self.design.n_actuators();
        if let Err(reason) = check_dt(self.dt) {
            return bad("dt", reason);
        }
        if !(1..=MAX_STEPS_PER_SAMPLE).contains(&self.steps_per_sample) {
            return bad(
                "steps_per_sample",
                format!(
                    "must be 1 to {MAX_STEPS_PER_SAMPLE}, got {}",
                    self.steps_per_sample
                ),
            );
        }
        if !(self.delay_s.is_finite() && self.delay_s >= 0.0) {
            return bad(
                "delay_s",
                format!("must be a non-negative number, got {}", Num(self.delay_s)),
            );
        }
        // A lag longer than the longest gap the filter predicts through is no sensor's: it is a
        // unit slip (milliseconds given as seconds), and it would leave a log of seconds with
        // no sample inside the model's time (`--delay-s 1e6` was accepted).
        if self.delay_s > self.max_gap_s.min(MAX_GAP_S) {
            return bad(
                "delay_s",
                format!(
                    "must be at most {} s (the longest gap the filter predicts through), got {}",
                    Num(self.max_gap_s.min(MAX_GAP_S)),
                    Num(self.delay_s)
                ),
            );
        }
        if self.max_gap_s.is_nan() || self.max_gap_s <= 0.0 {
            return bad(
                "max_gap_s",
                format!("must be positive, got {}", Num(self.max_gap_s)),
            );
        }
        if self.sensors.is_empty() {
            return bad(
                "sensors",
                "no sensors: the filter would run blind (list at least one)".into(),
            );
        }
        for (i, s) in self.sensors.iter().enumerate() {
            if s.covariance.len() != s.dim() {
                return bad(
                    &format!("sensors[{i}].covariance"),
                    format!("{} values for {} components", s.covariance.len(), s.dim()),
                );
            }
            if let Some(v) = s.covariance.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return bad(
                    &format!("sensors[{i}].covariance"),
                    format!("must be positive numbers, got {}", Num(*v)),
                );
            }
            if let Some(a) = s.actuator.filter(|&a| a == 0 || a > n_act) {
                return bad(
                    &format!("sensors[{i}].actuator"),
                    format!("actuator {a} does not exist (the fish has A1..A{n_act})"),
                );
            }
        }
        if let Some(s) = &self.stiffness_scale {
            if s.len() != n_act {
                return bad(
                    "stiffness_scale",
                    format!("{} scales for a fish with {n_act} actuators", s.len()),
                );
            }
            if let Some((i, v)) = s
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && **v > 0.0))
            {
                return bad(
                    &format!("stiffness_scale[{i}]"),
                    format!("must be a positive number, got {}", Num(*v)),
                );
            }
        }
        let f = &self.filter;
        let [lo, hi] = f.health_bounds;
        if let Err(reason) = check_health_bounds(lo, hi) {
            return bad("filter.health_bounds", reason);
        }
        // Outside the bounds the estimate is clipped to, the alarm could never be raised
        // (below them) or never cleared (above): `threshold = -0.5` was accepted.
        let th = self.alarm.threshold;
        if !(lo..=hi).contains(&th) {
            return bad(
                "alarm.threshold",
                format!(
                    "{} lies outside filter.health_bounds [{}, {}], which the health estimate is clipped to",
                    Num(th),
                    Num(lo),
                    Num(hi)
                ),
            );
        }
        if !(f.initial_health >= lo && f.initial_health <= hi) {
            return bad(
                "filter.initial_health",
                format!(
                    "{} lies outside filter.health_bounds [{}, {}]",
                    Num(f.initial_health),
                    Num(lo),
                    Num(hi)
                ),
            );
        }
        for (name, v) in [
            ("filter.p0_position_sd", f.p0_position_sd),
            ("filter.p0_rate_sd", f.p0_rate_sd),
            ("filter.p0_health_sd", f.p0_health_sd),
            ("filter.p0_angle_sd", f.p0_angle_sd),
            ("filter.p0_angular_rate_sd", f.p0_angular_rate_sd),
            ("filter.q_position_sd", f.q_position_sd),
            ("filter.q_rate_sd", f.q_rate_sd),
            ("filter.q_angle_sd", f.q_angle_sd),
            ("filter.q_angular_rate_sd", f.q_angular_rate_sd),
            ("filter.q_health_sd", f.q_health_sd),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(
                    name,
                    format!("must be a non-negative number, got {}", Num(v)),
                );
            }
            // The filter works with variances: beyond 1.3e154 the square is infinite, and the
            // filter failed at init (P0) or on every step (Q) instead of refusing the value.
            if !(v * v).is_finite() {
                return bad(
                    name,
                    format!("{v:e} is too large: its square, the variance, is not a finite number"),
                );
            }
        }
        // With the adaptive walk, q_health_sd is where the law starts; outside the law's bounds
        // it was clamped without a word (`tune --blocks` wrote 0.0949 against max_sd = 0.04,
        // and the run started from 0.04).
        let hn = self.health_noise;
        if hn.adaptive {
            if let Err((field, message)) = hn.check() {
                return bad(field, message);
            }
            if !(f.q_health_sd >= hn.min_sd && f.q_health_sd <= hn.max_sd) {
                return bad(
                    "filter.q_health_sd",
                    format!(
                        "is {}, outside [health_noise] [min_sd, max_sd] = [{}, {}]: with the \
                         adaptive walk it is where the walk starts, and the walk stays within \
                         those bounds",
                        Num(f.q_health_sd),
                        Num(hn.min_sd),
                        Num(hn.max_sd)
                    ),
                );
            }
        }
        // Without either variance (0, or an sd whose square underflows to 0) the health never
        // moves from its initial value: a run printed "estimated 1.000 ± 0.000" for an actuator
        // that had failed, silently.
        if f.p0_health_sd * f.p0_health_sd == 0.0 && f.q_health_sd * f.q_health_sd == 0.0 {
            return bad(
                "filter.q_health_sd",
                format!(
                    "is {} with filter.p0_health_sd = {}: the health then has no variance, initial \
                     or added, so its estimate stays at filter.initial_health all run; give either \
                     a positive sd (above 1e-154, whose square is no 0; the defaults are 0.1 and \
                     0.03)",
                    Num(f.q_health_sd),
                    Num(f.p0_health_sd)
                ),
            );
        }
        if let Some(fc) = f.reset_modes_below_hz {
            if !(fc.is_finite() && fc > 0.0) {
                return bad(
                    "filter.reset_modes_below_hz",
                    format!("must be a positive number, got {}", Num(fc)),
                );
            }
            // The reset gives variance to the elastic modes between the rigid-body ones
            // (below RIGID_MODE_HZ) and the cutoff: a cutoff at or below RIGID_MODE_HZ keeps
            // no mode at all. A mode above half the sampling rate turns more than half a cycle
            // between two samples, so the measurements see it only aliased onto a slower one:
            // a cutoff above that Nyquist frequency asks for modes no sample resolves
            // (`1e300` was accepted, and kept every mode of the model).
            let nyquist = 0.5 / self.dt;
            let rigid = crate::covariance::RIGID_MODE_HZ;
            if fc <= rigid || fc > nyquist {
                return bad(
                    "filter.reset_modes_below_hz",
                    format!(
                        "{} Hz must lie above {} Hz (below it are only the rigid-body modes, \
                         so the reset would keep no mode) and at most the Nyquist frequency \
                         of the samples, 1 / (2 dt) = {} Hz at dt = {} s (a faster mode turns \
                         more than half a cycle between samples and is seen only aliased)",
                        Num(fc),
                        Num(rigid),
                        Num(nyquist),
                        Num(self.dt)
                    ),
                );
            }
        }
        if f.modal_sigma_points && f.reset_modes_below_hz.is_none() {
            return bad(
                "filter.modal_sigma_points",
                "needs filter.reset_modes_below_hz (the modes it draws the sigma points from)"
                    .into(),
            );
        }
        if let Integrator::Implicit(imp) = self.integrator {
            if imp.iterations == 0 || imp.iterations > MAX_IMPLICIT_ITERATIONS {
                return bad(
                    "filter_model.iterations",
                    format!(
                        "must lie in 1..={MAX_IMPLICIT_ITERATIONS}, got {}",
                        imp.iterations
                    ),
                );
            }
            if !(imp.fail_tol.is_finite() && (MIN_FAIL_TOL..=MAX_FAIL_TOL).contains(&imp.fail_tol))
            {
                return bad(
                    "filter_model.fail_tol",
                    format!(
                        "must lie in [{MIN_FAIL_TOL:e}, {MAX_FAIL_TOL:e}] m/s, got {}: below, \
                         the round-off of a velocity fails every implicit step (each falls back \
                         to the explicit stepper); above, a change larger than the fish's \
                         swimming speed would pass as converged",
                        Num(imp.fail_tol)
                    ),
                );
            }
        }
        let elements: usize = self.design.segments.iter().map(|s| s.elements).sum();
        if elements > MAX_FILTER_ELEMENTS {
            return bad(
                "filter_model",
                format!(
                    "the filter model has {elements} elements, at most {MAX_FILTER_ELEMENTS}: its \
                     state (6 per node) and 2n + 1 sigma points are dense matrices"
                ),
            );
        }
        let model =
            assrsim::Model::with_options(&self.design, self.model_options).map_err(|e| {
                ConfigError {
                    field: "filter_model".into(),
                    message: e.to_string(),
                }
            })?;
        match self.substeps {
            // Every integrator keeps the explicit stepper (the implicit one falls back to it).
            None => {
                check_substeps(&model, self.filter_dt(), "filter_model")?;
            }
            Some(n) => {
                check_pinned_substeps(&model, self.filter_dt(), n, "filter_model")?;
                // The scales stiffen the model the estimator steps, and with it its limit.
                if let Some(s) = &self.stiffness_scale {
                    let scaled = crate::stiffness::scale_stiffness(&self.design, s)?;
                    if let Ok(m) = assrsim::Model::with_options(&scaled, self.model_options) {
                        check_pinned_substeps(&m, self.filter_dt(), n, "filter_model")?;
                    }
                }
            }
        }
        // The scales move the stability limit: `scale = [1e300, 1, 1]` passed the check of the
        // nominal model above and panicked when the estimator built its stepper.
        if let (Some(s), None) = (&self.stiffness_scale, self.substeps) {
            let scaled = crate::stiffness::scale_stiffness(&self.design, s)?;
            let too_stiff = |detail: String| ConfigError {
                field: "stiffness_scale".into(),
                message: format!(
                    "scales this large make the filter model too stiff to step ({detail}); a \
                     fitted scale lies near 1"
                ),
            };
            let m = assrsim::Model::with_options(&scaled, self.model_options)
                .map_err(|e| too_stiff(e.to_string()))?;
            let n = (self.filter_dt() / m.stable_substep()).ceil();
            if !(n.is_finite() && n <= MAX_SUBSTEPS as f64) {
                return Err(too_stiff(format!(
                    "{} sub-steps per {} s step at its explicit stability limit, more than \
                     {MAX_SUBSTEPS}",
                    Num(n),
                    Num(self.filter_dt())
                )));
            }
        }
        // The sigma points' weights depend on the state dimension, so a scaling that is valid
        // on its face can still fail (n_sigma = 1e300 overflows its square, Julier's kappa = -n
        // leaves no spread); the estimator found it only when built, as a runtime error that
        // named `sigma.gamma` or `kappa` rather than the key.
        let n = 2 * model.n_dof() + n_act;
        if f.sigma == SigmaKind::Merwe && !(0.0..=MAX_MERWE_BETA).contains(&f.beta) {
            return bad(
                "filter.beta",
                format!(
                    "must lie in [0, {MAX_MERWE_BETA}], got {}: beta = kurtosis - 1 of the \
                     prior (2 for a Gaussian), and a kurtosis is at least 1; beyond \
                     {MAX_MERWE_BETA} the central weight swamps every other point's",
                    Num(f.beta)
                ),
            );
        }
        if f.sigma == SigmaKind::Merwe && f.alpha > 0.0 && f.alpha < MIN_MERWE_ALPHA {
            return bad(
                "filter.alpha",
                format!(
                    "{} is below {MIN_MERWE_ALPHA:e}: the sigma points' weights are about \
                     1 / alpha² = {} and the mean and covariance they give lose {} of an f64's \
                     16 digits to cancellation (at 1e-4, 8)",
                    Num(f.alpha),
                    Num(1.0 / (f.alpha * f.alpha)),
                    if f.alpha < 1e-8 {
                        "all".to_string()
                    } else {
                        format!("{:.0}", (1.0 / (f.alpha * f.alpha)).log10())
                    }
                ),
            );
        }
        let weights = match f.sigma_scheme(n, n_act).weights(n) {
            Ok(w) => [
                ("sigma.gamma", w.gamma),
                ("sigma.wm0", w.wm0),
                ("sigma.wc0", w.wc0),
                ("sigma.wi", w.wi),
            ]
            .into_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|(name, _)| (name, "must be finite")),
            Err(reach_filter::FilterError::InvalidParameter { name, reason, .. }) => {
                Some((name, reason))
            }
            Err(_) => None,
        };
        if let Some((name, reason)) = weights {
            let field = match (f.sigma, name) {
                (SigmaKind::Paper, _) => "filter.n_sigma",
                (SigmaKind::Julier, _) => "filter.kappa",
                (SigmaKind::Merwe, "beta") => "filter.beta",
                (SigmaKind::Merwe, _) if !(f.alpha * f.alpha).is_finite() => "filter.alpha",
                (SigmaKind::Merwe, "alpha") => "filter.alpha",
                (SigmaKind::Merwe, _) => "filter.kappa",
                (SigmaKind::Simplex | SigmaKind::PairedSimplex | SigmaKind::HealthFirst, _) => {
                    "filter.sigma"
                }
            };
            return bad(
                field,
                format!(
                    "gives no valid sigma points for the filter's {n} states ({name}: {reason})"
                ),
            );
        }
        // Too wide a set: the points sit gamma standard deviations from the mean along each
        // axis of P, and a Gaussian's mass in n dimensions lies at a radius of sqrt(n) sd,
        // where the paper's set puts them. `n_sigma = 1e10`, `alpha = 1e10` or `kappa = 1e300`
        // sampled the model at states that never occur, failed every step and exited 0.
        if let (SigmaKind::Paper | SigmaKind::Julier | SigmaKind::Merwe, Ok(w)) =
            (f.sigma, f.sigma_scheme(n, n_act).weights(n))
        {
            let widest = MAX_SIGMA_SPREAD * (n as f64).sqrt();
            if w.gamma > widest {
                let field = match f.sigma {
                    SigmaKind::Paper => "filter.n_sigma",
                    SigmaKind::Merwe if f.alpha > 1.0 => "filter.alpha",
                    _ => "filter.kappa",
                };
                return bad(
                    field,
                    format!(
                        "puts the sigma points {} standard deviations from the mean, more than \
                         {MAX_SIGMA_SPREAD} sqrt(n) = {} for the filter's {n} states (a \
                         Gaussian's mass lies at sqrt(n) sd, where the paper's set puts them; \
                         beyond, the model is sampled at states that never occur)",
                        Num(w.gamma),
                        Num(widest)
                    ),
                );
            }
        }
        for (field, w) in [
            ("health_change.window", self.change.window),
            ("consistency.window", self.consistency.window),
        ] {
            if w > MAX_WINDOW {
                return bad(
                    field,
                    format!(
                        "must be at most {MAX_WINDOW} updates (its buffer is allocated up front), got {w}"
                    ),
                );
            }
        }
        if self.change.window == 0 {
            return bad("health_change.window", "must be at least 1, got 0".into());
        }
        let c = self.change.alpha;
        if !(c > 0.0 && c < 0.5) {
            return bad(
                "health_change.alpha",
                format!("must lie strictly between 0 and 0.5, got {}", Num(c)),
            );
        }
        if let Some(message) = alpha_too_small(c) {
            return bad("health_change.alpha", message);
        }
        if let Err((field, message)) = self.health_noise.check() {
            return bad(field, message);
        }
        if self.consistency.window == 0 {
            return bad("consistency.window", "must be at least 1, got 0".into());
        }
        let a = self.consistency.alpha;
        if !(a > 0.0 && a < 1.0) {
            return bad(
                "consistency.alpha",
                format!("must lie strictly between 0 and 1, got {}", Num(a)),
            );
        }
        if let Some(message) = alpha_too_small(a) {
            return bad("consistency.alpha", message);
        }
        Ok(())
    }
}

/// Why a test's false-positive rate `alpha` (already in (0, 1)) is below [`MIN_TEST_ALPHA`], if
/// it is.
pub fn alpha_too_small(alpha: f64) -> Option<String> {
    (alpha < MIN_TEST_ALPHA).then(|| {
        format!(
            "{} is below {MIN_TEST_ALPHA:e}: the test compares against 1 - alpha, which a double \
             cannot tell from 1 below about 1e-16, so it would never fire",
            Num(alpha)
        )
    })
}
