//! Scenario files: everything one REACH run needs, read from TOML with unknown keys rejected.
//!
//! A scenario is parsed in two stages. [`ScenarioFile`] mirrors the TOML one-to-one (every
//! section optional, so a user writes only what differs from the defaults); [`Scenario::resolve`]
//! turns it into a fully specified, validated [`Scenario`] whose errors name the field.

use std::path::Path;

use assrsim::{
    FishDesign, Gait, HealthEvent, HealthSchedule, ImplicitSettings, Integrator, ModelOptions,
    Scheme, Sensor, SensorKind, Waveform,
};
use reach::alarm::AlarmSettings;
use reach::change::ChangeSettings;
pub use reach::config::{FilterSettings, SigmaKind};
use reach::error::Num;
use reach::health_noise::HealthNoiseSettings;
use reach::recovery::DivergenceSettings;
use reach::{ConsistencySettings, EstimatorConfig, SimulationConfig};

use crate::sections::{AlarmSection, ChangeSection, DivergenceSection, HealthNoiseSection};
use serde::{Deserialize, Serialize};

/// `[filter_model] integrator`, `iterations`, `fail_tol` as an [`Integrator`]; a key the chosen
/// integrator does not use is refused, not ignored. Errors are (field, message).
fn filter_integrator(sec: &ResolutionSection) -> Result<Integrator, (String, String)> {
    let name = sec.integrator.as_deref().unwrap_or("explicit");
    let scheme = match name {
        "explicit" => None,
        "bathe" => Some(Scheme::Bathe),
        "trapezoidal" => Some(Scheme::Trapezoidal),
        other => {
            return Err((
                "filter_model.integrator".into(),
                format!("unknown integrator {other:?}: expected explicit, bathe or trapezoidal"),
            ));
        }
    };
    let Some(scheme) = scheme else {
        for (key, given) in [
            ("iterations", sec.iterations.is_some()),
            ("fail_tol", sec.fail_tol.is_some()),
        ] {
            if given {
                return Err((
                    format!("filter_model.{key}"),
                    "only the implicit integrators (bathe, trapezoidal) iterate".into(),
                ));
            }
        }
        return Ok(Integrator::Explicit);
    };
    if sec.substeps.is_some() {
        return Err((
            "filter_model.substeps".into(),
            format!("the {name} integrator takes the whole filter step; substeps is explicit only"),
        ));
    }
    let d = ImplicitSettings::default();
    Ok(Integrator::Implicit(ImplicitSettings {
        scheme,
        iterations: sec.iterations.unwrap_or(d.iterations),
        fail_tol: sec.fail_tol.unwrap_or(d.fail_tol),
    }))
}

/// The embedded default scenario: the paper fish, linear gait, bend sensors on all five
/// actuators, A1 failing to 0 at t = 1 s, 10 s. Printed by `reach scenario default`.
pub const DEFAULT_SCENARIO: &str = include_str!("default_scenario.toml");

/// Why a scenario was refused. Every variant names the file (when there is one) and the field.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// Path of the file.
        file: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown key or wrong type (the message carries line and column).
    #[error("{file}: {message}")]
    Parse {
        /// Path of the file (or `<embedded default>`).
        file: String,
        /// The TOML library's message, which names the line, column and key.
        message: String,
    },
    /// A value is out of range or inconsistent with the rest of the scenario.
    #[error("{file}: field `{field}`: {message}")]
    Invalid {
        /// Path of the file.
        file: String,
        /// Dotted path of the offending field, e.g. `sensors[1].actuators`.
        field: String,
        /// What is wrong with it, including the value.
        message: String,
    },
}

/// `[run]`: duration, step and seed.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Name of the scenario, reported in `summary.json`.
    pub name: Option<String>,
    /// Length of the run. Units: s.
    pub duration: Option<f64>,
    /// Filter and output step. Units: s.
    pub dt: Option<f64>,
    /// Seed of every random draw (sensor noise); ChaCha-based.
    pub seed: Option<u64>,
}

/// `[fish]`: a preset or an inline design.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FishSection {
    /// `paper-sim-5` or `ucsd-3`.
    pub preset: Option<String>,
    /// Inline segment table, head to tail (instead of a preset).
    pub segments: Option<Vec<assrsim::Segment>>,
    /// Hydrodynamic coefficients and switches (defaults: `docs/design/model.md` section 3).
    pub hydro: Option<assrsim::HydroParams>,
    /// Name of an inline design (refused beside a preset, which carries its own).
    pub name: Option<String>,
}

/// `[truth]` and `[filter_model]`: resolution overrides for one model instance.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ResolutionSection {
    /// Number of elements in every segment (overrides the design's own counts).
    pub elements_per_segment: Option<usize>,
    /// Number of elements per segment, head to tail (one entry per segment); instead of
    /// `elements_per_segment`, for a model refined only where it needs it (e.g. a soft hinge).
    pub elements: Option<Vec<usize>>,
    /// Fixed number of integrator sub-steps per `dt` (default: from the stability limit).
    pub substeps: Option<usize>,
    /// Safety factor on the damped explicit stability limit that sets the sub-step (see
    /// [`assrsim::Model::stable_substep`]), in (0, 1]. Units: 1. Default 0.6.
    pub safety: Option<f64>,
    /// `"lumped"` (the specification's) or `"corrected"`: the free ends also carry their half
    /// element's first moment of mass, so the bending frequencies converge as `l^4` instead of
    /// `l^2` ([`assrsim::EndMass`], `docs/design/model.md` section 2.3). Left out: lumped in
    /// `[truth]`; in `[filter_model]` corrected with any IMU, else lumped
    /// ([`default_filter_end_mass`]).
    pub end_mass: Option<String>,
    /// `[filter_model]` only: the filter model's stiffness-proportional material damping beta
    /// ([`assrsim::FishDesign::structural_damping`]), in [0, [`assrsim::MAX_STRUCTURAL_DAMPING`]].
    /// Left out: the fish's, raised when the filter sees positions only
    /// ([`default_filter_damping`]). Units: s.
    pub structural_damping: Option<f64>,
    /// `[filter_model]` only: `"explicit"` (default, the reference Verlet), `"bathe"` or
    /// `"trapezoidal"` (an implicit step over the whole filter step, [`assrsim::implicit`]).
    pub integrator: Option<String>,
    /// `[filter_model]`, implicit only: simplified Newton iterations per stage. Default 3.
    pub iterations: Option<usize>,
    /// `[filter_model]`, implicit only: a step whose last iteration changes a velocity by more
    /// than this falls back to the explicit stepper. Units: m/s. Default 1e-3.
    pub fail_tol: Option<f64>,
}

/// `[gait]`: a preset with optional overrides of the gait-law parameters.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct GaitSection {
    /// `linear`, `turn-low` or `turn-high` (default `linear`).
    pub preset: Option<String>,
    /// Amplitude gain C_A. Units: 1.
    pub c_a: Option<f64>,
    /// Frequency gain C_w. Units: 1.
    pub c_w: Option<f64>,
    /// Offset gain C_O. Units: 1.
    pub c_o: Option<f64>,
    /// Base angular frequency w. Units: rad/s.
    pub omega: Option<f64>,
    /// Torque amplitude per actuator A_i. Units: N·m.
    pub amplitude: Option<Vec<f64>>,
    /// Phase per actuator phi_i. Units: rad.
    pub phase: Option<Vec<f64>>,
    /// Torque offset per actuator tauO_i. Units: N·m.
    pub tau_offset: Option<Vec<f64>>,
    /// Amplitude ramp-in duration. Units: s.
    pub ramp_s: Option<f64>,
    /// Waveform `sine` or smoothed `square`.
    pub waveform: Option<Waveform>,
    /// Reverse the order of A and phi (braking).
    pub braking: Option<bool>,
}

/// One `[[sensors]]` entry: a kind on a list of actuators.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSection {
    /// `gps`, `imu` or `bend`.
    pub kind: SensorKind,
    /// 1-based actuators carrying one sensor each (ignored for `gps`, which sits on the head).
    #[serde(default)]
    pub actuators: Vec<usize>,
    /// Diagonal covariance per component, overriding the paper's values.
    /// Units: m² (gps), m²/s⁴ and rad²/s² (imu), rad² (bend).
    pub covariance: Option<Vec<f64>>,
    /// Sample rate. Units: Hz (default: every step).
    pub rate: Option<f64>,
    /// Diagonal covariance the filter assumes (its R), when it should differ from the true
    /// noise, e.g. to cover the filter model's own error. Default: `covariance`.
    pub filter_covariance: Option<Vec<f64>>,
}

/// `[filter]`: sigma points, initial covariance, process noise and health bounds.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FilterSection {
    /// Sigma-point scheme (default `paper`).
    pub sigma: Option<SigmaKind>,
    /// Paper scaling factor n_sigma (default sqrt(n), which gives the centre point weight 0 and
    /// every weight positive).
    pub n_sigma: Option<f64>,
    /// Merwe alpha.
    pub alpha: Option<f64>,
    /// Merwe beta.
    pub beta: Option<f64>,
    /// Julier / Merwe kappa.
    pub kappa: Option<f64>,
    /// Initial standard deviation of nodal positions. Units: m (rad for angles).
    pub p0_position_sd: Option<f64>,
    /// Initial standard deviation of nodal rates. Units: m/s (rad/s for angles).
    pub p0_rate_sd: Option<f64>,
    /// Initial standard deviation of health. Units: 1.
    pub p0_health_sd: Option<f64>,
    /// Initial standard deviation of the angle DOF (node and rigid-body rotations), when it
    /// should differ from `p0_position_sd`: bend sensors measure angles directly, so the
    /// filter may be allowed to correct them more than the positions. Units: rad.
    pub p0_angle_sd: Option<f64>,
    /// Initial standard deviation of the angular rates (default `p0_rate_sd`). Units: rad/s.
    pub p0_angular_rate_sd: Option<f64>,
    /// Process-noise standard deviation of nodal positions per step. Units: m (rad).
    pub q_position_sd: Option<f64>,
    /// Process-noise standard deviation of nodal rates per step. Units: m/s (rad/s).
    pub q_rate_sd: Option<f64>,
    /// The body-covariance reset in modal form (see [`reach::covariance`]): after every sample the
    /// body block of P is set to the small diagonal P0 plus `p0_angle_sd²` (and
    /// `p0_angular_rate_sd²` for the rates) along each elastic mode below this frequency,
    /// linearised about the current estimate and scaled to a unit largest rotation. The
    /// filter may then correct the soft bends without exciting the stiff modes. Units: Hz.
    pub reset_modes_below_hz: Option<f64>,
    /// With `reset_modes_below_hz`: the reset hands the filter its covariance as a factor
    /// (the modes' columns and the health block's Cholesky factor) and the next prediction
    /// draws its sigma points from those `r` columns only (`2r + 1` model runs instead of
    /// `2n + 1`); the reset's diagonal floor is left to the process noise. Default false.
    pub modal_sigma_points: Option<bool>,
    /// Reset the body block of P after every sample (see [`reach::covariance`]): to the
    /// diagonal P0, or to the modal form with `reset_modes_below_hz`. Default: true when
    /// `reset_modes_below_hz` is given, else false. `--keep-body-covariance` turns it off.
    pub reset_body_covariance: Option<bool>,
    /// Restart the health estimate (mean and covariance to their initial values) when the
    /// gait's amplitude ramp ends. Default false. `--no-health-restart` turns it off.
    pub restart_health_after_ramp: Option<bool>,
    /// Process-noise standard deviation of the angle DOF per step (default
    /// `q_position_sd`). Units: rad.
    pub q_angle_sd: Option<f64>,
    /// Process-noise standard deviation of the angular rates per step (default `q_rate_sd`).
    /// Units: rad/s.
    pub q_angular_rate_sd: Option<f64>,
    /// Process-noise standard deviation of the health random walk per step. Units: 1.
    pub q_health_sd: Option<f64>,
    /// Initial health estimate of every actuator. Units: 1.
    pub initial_health: Option<f64>,
    /// Health bounds [h_min, h_max]. Units: 1. Read as a list and checked for two entries:
    /// serde's fixed-size array silently dropped a third (the sweep of 2026-12-23).
    pub health_bounds: Option<Vec<f64>>,
    /// Run sigma points in parallel (rayon); results are bit-identical to serial.
    pub parallel: Option<bool>,
    /// Propagate the sigma points four at a time in SIMD lanes where the filter model allows
    /// it (explicit integrator, no rigid groups); the estimates are the same to the bit.
    /// Default true.
    pub batch_sigma_points: Option<bool>,
}

/// `[consistency]`: the windowed NIS test.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ConsistencySection {
    /// Window length N. Units: updates.
    pub window: Option<usize>,
    /// Two-sided false-positive rate alpha, in (0, 1).
    pub alpha: Option<f64>,
}

/// Output file kinds.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum OutputFormat {
    /// The CSV files and `summary.json`.
    Csv,
    /// `run.mcap`.
    Mcap,
    /// `health.svg` and `nis.svg`.
    Svg,
}

/// `[output]`.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Which files to write (default `csv` and `mcap`; `svg` also with `--plot`).
    pub formats: Option<Vec<OutputFormat>>,
}

/// The scenario file exactly as written.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// `[log]`: how a ROS 2 bag's topics feed the sensors (see [`crate::mcap_in`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log: Option<crate::mcap_in::LogSection>,
    /// `[run]`.
    #[serde(default)]
    pub run: RunSection,
    /// `[fish]`.
    #[serde(default)]
    pub fish: FishSection,
    /// `[truth]`.
    #[serde(default)]
    pub truth: ResolutionSection,
    /// `[filter_model]`.
    #[serde(default)]
    pub filter_model: ResolutionSection,
    /// `[gait]`.
    #[serde(default)]
    pub gait: GaitSection,
    /// `[[health]]` events; left out: the embedded default's failure (A1 to 0 at 1 s);
    /// `health = []`: none.
    pub health: Option<Vec<HealthEvent>>,
    /// `[[sensors]]`; left out: the embedded default's, a bend sensor on every actuator.
    /// An empty list is an error (the filter would run blind).
    pub sensors: Option<Vec<SensorSection>>,
    /// `[filter]`.
    #[serde(default)]
    pub filter: FilterSection,
    /// `[consistency]`.
    #[serde(default)]
    pub consistency: ConsistencySection,
    /// `[output]`.
    #[serde(default)]
    pub output: OutputSection,
    /// `[alarm]`: health alarms (see [`reach::alarm`]).
    #[serde(default)]
    pub alarm: AlarmSection,
    /// `[divergence]`: divergence detection (see [`reach::recovery`]).
    #[serde(default)]
    pub divergence: DivergenceSection,
    /// `[health_change]`: the health change detector (see [`reach::change`]).
    #[serde(default)]
    pub health_change: ChangeSection,
    /// `[health_noise]`: the adaptive health random walk (see [`reach::health_noise`]).
    #[serde(default)]
    pub health_noise: HealthNoiseSection,
}

/// A fully resolved, validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Where it came from (a path or `<embedded default>`), for error messages.
    pub source: String,
    /// The TOML text it was read from (recorded in MCAP metadata and hashed in the summary).
    pub text: String,
    /// Run length. Units: s.
    pub duration: f64,
    /// Step. Units: s.
    pub dt: f64,
    /// Seed of all random draws.
    pub seed: u64,
    /// Truth-model design (its own resolution).
    pub truth_design: FishDesign,
    /// Filter-model design.
    pub filter_design: FishDesign,
    /// True when `[filter_model]` gave no element counts: the filter's resolution then follows
    /// the sensors ([`default_filter_elements`]), also when a study or tool swaps them
    /// ([`Scenario::set_sensors`]).
    pub filter_resolution_default: bool,
    /// True when `[filter_model]` gave no `end_mass`: the filter's end mass then follows the
    /// sensors ([`default_filter_end_mass`]), also through [`Scenario::set_sensors`].
    pub filter_end_mass_default: bool,
    /// True when `[filter_model]` gave no `structural_damping`: the filter model's damping then
    /// follows the sensors ([`default_filter_damping`]), also through [`Scenario::set_sensors`].
    pub filter_damping_default: bool,
    /// Truth sub-steps per dt (None = from the stability limit).
    pub truth_substeps: Option<usize>,
    /// Filter sub-steps per dt (None = from the stability limit).
    pub filter_substeps: Option<usize>,
    /// The filter model's integrator (`[filter_model] integrator`).
    pub filter_integrator: Integrator,
    /// Build options of the truth model (its `[truth] safety`).
    pub truth_options: ModelOptions,
    /// Build options of the filter model (its `[filter_model] safety`).
    pub filter_options: ModelOptions,
    /// The gait.
    pub gait: Gait,
    /// True health schedule.
    pub health: HealthSchedule,
    /// Sensors, one entry per physical sensor, in the order the scenario lists them; their
    /// `covariance` is the true noise of the simulated sensor.
    pub sensors: Vec<Sensor>,
    /// The filter's measurement covariance per sensor (same order and lengths as `sensors`).
    pub filter_covariance: Vec<Vec<f64>>,
    /// Filter settings.
    pub filter: FilterSettings,
    /// NIS window length.
    pub window: usize,
    /// NIS false-positive rate.
    pub alpha: f64,
    /// Output kinds.
    pub formats: Vec<OutputFormat>,
    /// Health-alarm rule.
    pub alarm: AlarmSettings,
    /// Divergence criterion.
    pub divergence: DivergenceSettings,
    /// Health change detector.
    pub change: ChangeSettings,
    /// Adaptive health noise.
    pub health_noise: HealthNoiseSettings,
}

/// Largest `elements_per_segment` a scenario may ask for (the paper uses 4).
pub const MAX_ELEMENTS_PER_SEGMENT: usize = 1000;

/// Largest number of steps (`duration / dt`) of one run: 2e6, 5.6 h at 100 Hz. A run holds
/// its records in memory until it writes them all or none, about 1.3 kB a step with the
/// default fish (measured: 19 MB at 5 000 steps, 39 MB at 20 000), so 2e6 steps take about
/// 2.6 GB. The former 1e8 would have taken 130 GB, and `simulate --duration 9e5` aborted
/// allocating. A longer run is a stream (`reach stream`), which keeps nothing per sample.
pub const MAX_STEPS: f64 = 2e6;

/// Why [`MAX_STEPS`] bounds a run, said with the refusal.
pub const MAX_STEPS_WHY: &str = "a run holds its records in memory, about 1.3 kB a step; \
                             `reach stream` takes a longer log";

/// Smallest static bend (torque times compliance) a gait must give some actuator: below, the
/// fish does not move measurably (a bend sensor's noise is about 0.01 rad). Units: rad.
pub const MIN_GAIT_BEND: f64 = 1e-9;

/// Share of a health event's change its ramp must reach by the run's end not to be warned
/// about as hardly happening ([`Scenario::late_health_warnings`]).
pub const MIN_RAMP_REACHED: f64 = 1e-3;

/// Largest static bend a gait may give an actuator: a full turn, the bend a log's angle may not
/// pass either. Units: rad.
pub const MAX_GAIT_BEND: f64 = 2.0 * std::f64::consts::PI;

/// Smallest angle the gait's wave must turn by in a step (`c_w` x `omega` x `run.dt`): over
/// the longest run, [`MAX_STEPS`] steps, a few millionths of a radian. Units: rad.
pub const MIN_GAIT_STEP_ADVANCE: f64 = 1e-12;

/// Check a `--duration` override of a run at step `dt` (s) against the bound a scenario's own
/// `run.duration` has: at least one step and at most [`MAX_STEPS`], which every command must
/// enforce before it allocates a run's records. The error is the option's message.
pub fn check_duration_override(duration: f64, dt: f64) -> Result<(), String> {
    if duration.is_finite() && duration >= dt && duration / dt <= MAX_STEPS {
        Ok(())
    } else {
        Err(format!(
            "--duration: must be a number of seconds from the step ({} s) to {MAX_STEPS:e} steps, got {} ({MAX_STEPS_WHY})",
            Num(dt),
            Num(duration)
        ))
    }
}

/// The error of a `--duration` override, `duration` (s), of the scenario `sc`: the bound
/// [`check_duration_override`] enforces, then every check the scenario's own `run.duration`
/// goes through, by resolving its text again with the override in place (`[gait] ramp_s = 10`
/// with `--duration 5` ran a gait that never reached its amplitude, while `run.duration = 5`
/// was refused). `None` when the override is valid.
pub fn duration_override_problem(sc: &Scenario, duration: f64) -> Option<String> {
    if let Err(e) = check_duration_override(duration, sc.dt) {
        return Some(e);
    }
    let mut raw: ScenarioFile = match toml::from_str(&sc.text) {
        Ok(raw) => raw,
        // The text was resolved once already, so this is no input's fault.
        Err(e) => {
            return Some(format!(
                "--duration: the scenario's text no longer parses: {e}"
            ));
        }
    };
    raw.run.duration = Some(duration);
    Scenario::resolve(raw, &sc.text, &sc.source)
        .err()
        .map(|e| format!("--duration {}: {e}", Num(duration)))
}

/// Default filter-model resolution: one element per segment (`docs/design/model.md` section 7),
/// enough for bend and GPS sensors.
pub const DEFAULT_FILTER_ELEMENTS: usize = 1;

/// Filter-model resolution an IMU needs: two elements per segment. An IMU sits at its
/// actuator's midpoint and measures acceleration there; with one element per segment the
/// midpoint is no node, and the model interpolates the acceleration linearly between the
/// segment's end nodes, which misses the bending curvature the IMU feels (the README's
/// "one element cannot predict accelerations"). Two elements put a node at the IMU site.
pub const IMU_FILTER_ELEMENTS: usize = 2;

/// The cheapest filter-model resolution the sensors need: [`IMU_FILTER_ELEMENTS`] with any
/// IMU, else [`DEFAULT_FILTER_ELEMENTS`]. Units: elements per segment.
pub fn default_filter_elements(sensors: &[Sensor]) -> usize {
    if sensors.iter().any(|s| s.kind == SensorKind::Imu) {
        IMU_FILTER_ELEMENTS
    } else {
        DEFAULT_FILTER_ELEMENTS
    }
}

/// The filter model's end mass when `[filter_model] end_mass` is left out: corrected with any
/// IMU, lumped otherwise. An IMU reads accelerations, which depend on the model's dynamics; on
/// held-out seeds the corrected ends lowered every health RMS of the five-IMU filter and raised
/// its windowed-NIS consistency on average (seeds 3-7: 7.6-10.5 points; 11-18: 0.1-11.0, mean
/// 6.4), while bend filters gained nothing (at one
/// element per segment they lost 2.9 points; `docs/results/noise.md`).
pub fn default_filter_end_mass(sensors: &[Sensor]) -> assrsim::EndMass {
    if sensors.iter().any(|s| s.kind == SensorKind::Imu) {
        assrsim::EndMass::Corrected
    } else {
        assrsim::EndMass::Lumped
    }
}

/// Damping ratio that a filter model which sees positions only (GPS, no bend sensor and no
/// IMU) gives its second flexible mode, and through the stiffness-proportional damping every
/// mode above it. Nothing measures such a model's shape, so its bending modes above the
/// swimming one are held only by material damping (the water's drag, quadratic in velocity,
/// has no linear part): at the fish's own beta = 1e-4 s the paper fish's mode near 100 rad/s
/// keeps a ratio of 0.5 %. The sigma points' health spread drives those modes every step, their
/// angular-rate variance grows without bound, and on the GPS fixture the filter diverged at
/// 9.25 s with nodal-rate sds of 800 rad/s. On seeds 301-305 the smallest damping that kept
/// every run from diverging gave the second wet mode 0.71-1.0 % on the paper fish's hardest
/// gait (turn-high) and 0.75-1.13 % on the ucsd-3 fish (`docs/results/reliability.md` section
/// 6); 3 % leaves a margin of at least 2.6, and held all 60 runs of seeds 306-315.
pub const POSITION_ONLY_DAMPING_RATIO: f64 = 0.03;

/// The flexible mode (1 = the first above the rigid-body ones) that gets
/// [`POSITION_ONLY_DAMPING_RATIO`]: the second, so that the first, the swimming mode, keeps
/// less (1.2 % on the paper fish) and its swimming stays the fish's.
pub const POSITION_ONLY_DAMPED_MODE: usize = 2;

/// The filter model's material damping when `[filter_model] structural_damping` is left out:
/// the fish's, unless no sensor measures the body's shape (no bend sensor, no IMU). Then it is
/// the larger of the fish's and the beta that gives the model's [`POSITION_ONLY_DAMPED_MODE`]-th
/// wet mode, straight and at rest, the ratio [`POSITION_ONLY_DAMPING_RATIO`], held to
/// [`assrsim::MAX_STRUCTURAL_DAMPING`]. A model that cannot be built or analysed keeps the
/// fish's (building it later reports why). Units: s.
pub fn default_filter_damping(
    fish_damping: f64,
    filter_design: &FishDesign,
    filter_options: ModelOptions,
    sensors: &[Sensor],
) -> f64 {
    if sensors
        .iter()
        .any(|s| matches!(s.kind, SensorKind::Bend | SensorKind::Imu))
    {
        return fish_damping;
    }
    let Ok(model) = assrsim::Model::with_options(filter_design, filter_options) else {
        return fish_damping;
    };
    let mut modal = assrsim::ModalAnalysis::new(&model);
    if modal.compute(&model, &model.initial_state(), true).is_err() {
        return fish_damping;
    }
    modal
        .stiffness_damping_for(POSITION_ONLY_DAMPED_MODE, POSITION_ONLY_DAMPING_RATIO)
        .map_or(fish_damping, |b| {
            b.clamp(
                fish_damping,
                assrsim::MAX_STRUCTURAL_DAMPING.max(fish_damping),
            )
        })
}

/// Where the scenario's sections and entries sit: each must be a TOML table. serde's derived
/// structs also take an array, field by field in declaration order, so `[fish] hydro = [1.0]`
/// set the water density to 1 and left every other coefficient at its default, and
/// `health = [[1, 0.5, 0.0]]` was a health event (the sweep of 2026-12-23). A struct read from
/// a sequence has no key names to check, so the file's shape is checked here first.
const TABLES: &[&str] = &[
    "log",
    "log.topics",
    "run",
    "fish",
    "fish.hydro",
    "truth",
    "filter_model",
    "gait",
    "gait.waveform",
    "filter",
    "consistency",
    "output",
    "alarm",
    "divergence",
    "health_change",
    "health_noise",
];

/// Arrays whose every entry is a table (`[[health]]`, `[[sensors]]`, `[[fish.segments]]`),
/// and the table key inside each entry.
const TABLE_ARRAYS: &[(&str, &[&str])] = &[
    ("health", &[]),
    ("sensors", &[]),
    ("fish.segments", &["section"]),
];

/// Refuses an array (or any non-table) where [`TABLES`] and [`TABLE_ARRAYS`] expect a table;
/// the error is `(field, message)`. Values of the wrong scalar type are left to serde.
fn check_tables(doc: &toml::Table) -> Result<(), (String, String)> {
    fn get<'a>(doc: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
        let (head, rest) = match path.split_once('.') {
            Some((h, r)) => (h, Some(r)),
            None => (path, None),
        };
        let v = doc.get(head)?;
        match (rest, v) {
            (None, v) => Some(v),
            (Some(r), toml::Value::Table(t)) => get(t, r),
            // the parent is not a table: reported at the parent
            (Some(_), _) => None,
        }
    }
    let not_table = |field: String, v: &toml::Value| {
        Err((
            field,
            format!(
                "must be a table ({{ key = value, ... }} or a [section]), got {} {v}",
                match v {
                    toml::Value::Array(_) => "the array",
                    _ => "the value",
                }
            ),
        ))
    };
    for path in TABLES {
        match get(doc, path) {
            None | Some(toml::Value::Table(_)) => {}
            Some(v) => return not_table(path.to_string(), v),
        }
    }
    for (path, inner) in TABLE_ARRAYS {
        let Some(toml::Value::Array(list)) = get(doc, path) else {
            continue; // absent, or not an array: serde names it
        };
        for (i, entry) in list.iter().enumerate() {
            let toml::Value::Table(t) = entry else {
                return not_table(format!("{path}[{i}]"), entry);
            };
            for key in *inner {
                match t.get(*key) {
                    None | Some(toml::Value::Table(_)) => {}
                    Some(v) => return not_table(format!("{path}[{i}].{key}"), v),
                }
            }
        }
    }
    Ok(())
}

/// The embedded default scenario as written (its arrays are the defaults of left-out arrays).
fn default_file() -> &'static ScenarioFile {
    static FILE: std::sync::OnceLock<ScenarioFile> = std::sync::OnceLock::new();
    FILE.get_or_init(|| {
        toml::from_str(DEFAULT_SCENARIO).expect("the embedded default scenario parses")
    })
}

/// Whether `text` is a TOML document without a single key (empty, blank or comments only): as
/// a scenario file it would be the embedded default throughout.
pub fn holds_no_key(text: &str) -> bool {
    toml::from_str::<toml::Table>(text).is_ok_and(|t| t.is_empty())
}

/// The largest integer a TOML file holds (the spec's integers are 64-bit signed).
pub const MAX_TOML_INTEGER: u64 = i64::MAX as u64;

/// An integer above [`MAX_TOML_INTEGER`] (a `[run] seed`, most likely: the one u64 of a
/// scenario, whose `--seed` takes all of it), named by its field with the limit. The table parse
/// refuses one with only "u64 value was too large" (or "... as i128" past 2^64) at its line and
/// column, which names neither the field nor the limit. The field is the key on the value's
/// line under the last table header before it; a value not written `key = value` on one line
/// keeps the parser's message.
fn integer_beyond_toml(text: &str, source: &str, e: &toml::de::Error) -> Option<ScenarioError> {
    let m = e.message();
    if !(m.contains("u64 value was too large") || m.contains("as i128")) {
        return None;
    }
    let at = e.span()?.start;
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let (key, value) = text[line_start..].lines().next()?.split_once('=')?;
    let key = key.trim().trim_matches('"');
    let value = value.trim();
    let digits = value
        .split(|c: char| c.is_whitespace() || c == '#')
        .next()?;
    if key.is_empty()
        || !digits
            .trim_start_matches('+')
            .chars()
            .all(|c| c.is_ascii_digit() || c == '_')
    {
        return None;
    }
    let header = text[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['));
    let field = match header {
        None => key.to_string(),
        Some(h) => {
            let name = h.trim_matches(|c| c == '[' || c == ']').trim();
            if h.starts_with("[[") {
                // The entry's index, as the scenario's other errors name it (`sensors[0].rate`).
                let n = text[..line_start].lines().filter(|l| l.trim() == h).count();
                format!("{name}[{}].{key}", n.saturating_sub(1))
            } else {
                format!("{name}.{key}")
            }
        }
    };
    let hint = if field == "run.seed" {
        format!(
            "; give a seed from 0 to {MAX_TOML_INTEGER} (`reach simulate --seed` takes one up to \
             2^64 - 1)"
        )
    } else {
        String::new()
    };
    Some(ScenarioError::Invalid {
        file: source.to_string(),
        field,
        message: format!(
            "{digits} is above 2^63 - 1 = {MAX_TOML_INTEGER}, the largest integer TOML holds \
             (line {}){hint}",
            text[..line_start].lines().count() + 1
        ),
    })
}

impl Scenario {
    /// The embedded default scenario.
    pub fn default_scenario() -> Scenario {
        Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>")
            .expect("the embedded default scenario is valid (checked by a unit test)")
    }

    /// Read and resolve a scenario file.
    pub fn from_path(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        // `read_to_string` named no line ("stream did not contain valid UTF-8"), as for a log.
        let text =
            crate::samples::utf8_text(bytes).map_err(|(line, why)| ScenarioError::Parse {
                file: file.clone(),
                message: format!("line {line}: {why}"),
            })?;
        // A file of no key (empty, blank, comments only: a copy that failed, a file cut to
        // nothing) ran as the embedded default, silently: without --config a run says on
        // stderr which embedded scenario it took, with such a file nothing did.
        if holds_no_key(&text) {
            return Err(ScenarioError::Parse {
                file,
                message: "the file holds no section or key (it is empty, or comments only), so \
                          every value would be the embedded default's without a word: leave out \
                          --config for the embedded default, or start from `reach scenario \
                          default`"
                    .into(),
            });
        }
        Scenario::from_toml(&text, &file)
    }

    /// Parse and resolve scenario TOML; `source` names it in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Scenario, ScenarioError> {
        let parse = |e: toml::de::Error| ScenarioError::Parse {
            file: source.to_string(),
            message: e.to_string().trim_end().to_string(),
        };
        let value: toml::Table = toml::from_str(text)
            .map_err(|e| integer_beyond_toml(text, source, &e).unwrap_or_else(|| parse(e)))?;
        check_tables(&value).map_err(|(field, message)| ScenarioError::Invalid {
            file: source.to_string(),
            field,
            message,
        })?;
        let raw: ScenarioFile = toml::from_str(text).map_err(parse)?;
        Scenario::resolve(raw, text, source)
    }

    /// Fill defaults in and validate. Errors name the field.
    pub fn resolve(raw: ScenarioFile, text: &str, source: &str) -> Result<Scenario, ScenarioError> {
        let invalid = |field: &str, message: String| ScenarioError::Invalid {
            file: source.to_string(),
            field: field.to_string(),
            message,
        };
        let positive = |field: &str, v: f64| -> Result<f64, ScenarioError> {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(invalid(
                    field,
                    format!("must be a positive number, got {}", Num(v)),
                ))
            }
        };
        let non_negative = |field: &str, v: f64| -> Result<f64, ScenarioError> {
            if v.is_finite() && v >= 0.0 {
                Ok(v)
            } else {
                Err(invalid(
                    field,
                    format!("must be a non-negative number, got {}", Num(v)),
                ))
            }
        };

        let duration = positive("run.duration", raw.run.duration.unwrap_or(10.0))?;
        let dt = positive("run.dt", raw.run.dt.unwrap_or(0.01))?;
        // Checked here, not only where a ROS 2 bag reads them: a bad `[log]` in a scenario
        // replayed on a CSV log was accepted, and refused only once the same scenario met a bag.
        if let Some(log) = &raw.log {
            log.sync_window_ns(dt)
                .map_err(|e| invalid("log.sync_window_s", e))?;
            if let Some(p) = log.gps_origin.and_then(|o| o.problem()) {
                return Err(invalid("log.gps_origin", p));
            }
            if let Some(p) = log.ignore_problem() {
                return Err(invalid("log.ignore", p));
            }
        }
        if dt > duration {
            return Err(invalid(
                "run.dt",
                format!(
                    "step {} s is longer than the run ({} s)",
                    Num(dt),
                    Num(duration)
                ),
            ));
        }
        if duration / dt > MAX_STEPS {
            return Err(invalid(
                "run.duration",
                format!(
                    "{} s at dt = {} s is {:e} steps, more than {MAX_STEPS:e} ({MAX_STEPS_WHY})",
                    Num(duration),
                    Num(dt),
                    duration / dt
                ),
            ));
        }
        // A step below a nanosecond passed while `duration` kept the steps under the bound
        // (`dt = duration = 1e-300` ran, writing times of 300 digits).
        reach::config::check_dt(dt).map_err(|reason| invalid("run.dt", reason))?;
        let seed = raw.run.seed.unwrap_or(1);

        // Fish design: preset or inline segments, never both.
        if raw.fish.name.is_some() && raw.fish.segments.is_none() {
            // It named nothing: a preset carries its own name, and the summary showed that one.
            return Err(invalid(
                "fish.name",
                format!(
                    "names an inline design (`[[fish.segments]]`); the fish here is the preset \
                     `{}`, which carries its own name",
                    raw.fish.preset.as_deref().unwrap_or("paper-sim-5")
                ),
            ));
        }
        let mut design = match (&raw.fish.preset, &raw.fish.segments) {
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "fish",
                    "give either `preset` or `segments`, not both".into(),
                ));
            }
            (Some(p), None) => {
                FishDesign::preset(p).map_err(|e| invalid("fish.preset", e.to_string()))?
            }
            (None, Some(segs)) => FishDesign {
                name: raw.fish.name.clone().unwrap_or_else(|| "custom".into()),
                segments: segs.clone(),
                ..FishDesign::preset("paper-sim-5").expect("built-in preset")
            },
            (None, None) => FishDesign::preset("paper-sim-5").expect("built-in preset"),
        };
        if let Some(h) = &raw.fish.hydro {
            design.hydro = h.clone();
        }
        design
            .validate()
            .map_err(|e| invalid("fish", e.to_string()))?;
        let n_act = design.n_actuators();

        let resolution = |sec: &ResolutionSection, name: &str, default: Option<usize>| {
            let mut d = design.clone();
            if let Some(list) = &sec.elements {
                if sec.elements_per_segment.is_some() {
                    return Err(invalid(
                        &format!("{name}.elements"),
                        "give either `elements` or `elements_per_segment`, not both".into(),
                    ));
                }
                if list.len() != d.segments.len() {
                    return Err(invalid(
                        &format!("{name}.elements"),
                        format!(
                            "{} entries for a fish of {} segments",
                            list.len(),
                            d.segments.len()
                        ),
                    ));
                }
                for (i, (&k, s)) in list.iter().zip(&mut d.segments).enumerate() {
                    if k == 0 || k > MAX_ELEMENTS_PER_SEGMENT {
                        return Err(invalid(
                            &format!("{name}.elements[{i}]"),
                            format!("must lie in 1..={MAX_ELEMENTS_PER_SEGMENT}, got {k}"),
                        ));
                    }
                    s.elements = k;
                }
            } else if let Some(k) = sec.elements_per_segment.or(default) {
                if k == 0 || k > MAX_ELEMENTS_PER_SEGMENT {
                    return Err(invalid(
                        &format!("{name}.elements_per_segment"),
                        format!("must lie in 1..={MAX_ELEMENTS_PER_SEGMENT}, got {k}"),
                    ));
                }
                d = d.with_elements_per_segment(k);
            }
            if let Some(n) = sec.substeps.filter(|&n| n == 0 || n > 100_000) {
                return Err(invalid(
                    &format!("{name}.substeps"),
                    format!("must lie in 1..=100000, got {n}"),
                ));
            }
            let mut opts = ModelOptions::default();
            if let Some(f) = sec.safety {
                if !(f.is_finite() && f > 0.0 && f <= 1.0) {
                    return Err(invalid(
                        &format!("{name}.safety"),
                        format!("must lie in (0, 1], got {}", Num(f)),
                    ));
                }
                opts.safety = f;
            }
            opts.end_mass = match sec.end_mass.as_deref() {
                None | Some("lumped") => assrsim::EndMass::Lumped,
                Some("corrected") => assrsim::EndMass::Corrected,
                Some(other) => {
                    return Err(invalid(
                        &format!("{name}.end_mass"),
                        format!("must be \"lumped\" or \"corrected\", got \"{other}\""),
                    ));
                }
            };
            Ok((d, opts))
        };
        let (truth_design, truth_options) = resolution(&raw.truth, "truth", None)?;
        if raw.truth.structural_damping.is_some() {
            return Err(invalid(
                "truth.structural_damping",
                "the truth keeps the fish's material damping; a different one is a filter-model \
                 option ([filter_model])"
                    .into(),
            ));
        }
        for (key, given) in [
            ("integrator", raw.truth.integrator.is_some()),
            ("iterations", raw.truth.iterations.is_some()),
            ("fail_tol", raw.truth.fail_tol.is_some()),
        ] {
            if given {
                return Err(invalid(
                    &format!("truth.{key}"),
                    "the truth keeps the explicit reference integrator; the implicit one is a \
                     filter-model option ([filter_model])"
                        .into(),
                ));
            }
        }
        let filter_integrator =
            filter_integrator(&raw.filter_model).map_err(|(f, m)| invalid(&f, m))?;
        let (filter_design, filter_options) = resolution(
            &raw.filter_model,
            "filter_model",
            Some(DEFAULT_FILTER_ELEMENTS),
        )?;

        // Gait: preset, then overrides.
        let g = &raw.gait;
        let preset = g.preset.as_deref().unwrap_or("linear");
        let mut gait =
            Gait::preset(preset, &design).map_err(|e| invalid("gait.preset", e.to_string()))?;
        if let Some(v) = g.c_a {
            gait.c_a = v;
        }
        if let Some(v) = g.c_w {
            gait.c_w = v;
        }
        if let Some(v) = g.c_o {
            gait.c_o = v;
        }
        if let Some(v) = g.omega {
            gait.omega = v;
        }
        if let Some(v) = &g.amplitude {
            gait.amplitude = v.clone();
        }
        if let Some(v) = &g.phase {
            gait.phase = v.clone();
        }
        if let Some(v) = &g.tau_offset {
            gait.tau_offset = v.clone();
        }
        if let Some(v) = g.ramp_s {
            gait.ramp_s = non_negative("gait.ramp_s", v)?;
        }
        if let Some(w) = &g.waveform {
            gait.waveform = *w;
        }
        if g.braking == Some(true) {
            gait = gait.braking();
        }
        gait.validate(n_act)
            .map_err(|e| invalid("gait", e.to_string()))?;
        // The offset enters the law as c_o × tau_offset: with c_o = 0 (the linear preset's) a
        // given tau_offset, even 1e300, ran as if left out.
        if g.tau_offset.is_some() && gait.c_o == 0.0 {
            return Err(invalid(
                "gait.tau_offset",
                format!(
                    "has no effect with gait.c_o = 0 (the torque is c_a A w + c_o tau_offset; \
                     {}): set c_o, or leave tau_offset out",
                    if g.c_o.is_some() {
                        "c_o given as 0".to_string()
                    } else {
                        format!("the `{preset}` preset's c_o")
                    }
                ),
            ));
        }
        // Found by the sweep of 2026-12-24, each of which ran: a gait that drives no torque, one
        // of zero frequency, and a ramp longer than the run (1e300 s), under which the torque
        // stayed near zero all run. The estimator then had nothing to see health by.
        let drives = gait.amplitude.iter().any(|a| gait.c_a * a != 0.0)
            || gait.tau_offset.iter().any(|o| gait.c_o * o != 0.0);
        if !drives {
            return Err(invalid(
                "gait",
                "drives no torque: c_a x amplitude and c_o x tau_offset are zero on every \
                 actuator, so the fish does not move and no measurement depends on health"
                    .into(),
            ));
        }
        // The same, and its opposite, by the static bend each torque gives (torque times the
        // actuator's compliance; a preset's amplitude bends by PRESET_BEND): `c_a = 5e-324` or
        // an amplitude of 1e-300 N*m passed the test for zero and ran a fish that never moved,
        // and `c_a = 1e300` ran until the truth blew up (exit 1, as a failure of the machine's).
        let bend = |k: usize| {
            let c = design.actuator_compliance(k).unwrap_or(f64::NAN);
            let a = gait.amplitude.get(k).map_or(0.0, |a| (gait.c_a * a).abs());
            let o = gait.tau_offset.get(k).map_or(0.0, |o| (gait.c_o * o).abs());
            (a * c, o * c)
        };
        let bends: Vec<(f64, f64)> = (0..n_act).map(bend).collect();
        let largest = bends
            .iter()
            .enumerate()
            .map(|(k, &(a, o))| (k, a.max(o)))
            .fold((0, 0.0), |m, x| if x.1 > m.1 { x } else { m });
        if largest.1 < MIN_GAIT_BEND {
            return Err(invalid(
                "gait",
                format!(
                    "drives no measurable torque: the largest static bend it gives (torque times \
                     the actuator's compliance; the preset's gives {} rad) is {} rad, on A{}, \
                     below {} rad: the fish would not move",
                    Num(assrsim::gait::PRESET_BEND),
                    Num(largest.1),
                    largest.0 + 1,
                    Num(MIN_GAIT_BEND)
                ),
            ));
        }
        if largest.1 > MAX_GAIT_BEND {
            let field = match (bends[largest.0].0 >= bends[largest.0].1, g) {
                (true, GaitSection { c_a: Some(_), .. }) if g.amplitude.is_none() => "gait.c_a",
                (true, _) => "gait.amplitude",
                (false, GaitSection { c_o: Some(_), .. }) if g.tau_offset.is_none() => "gait.c_o",
                (false, _) => "gait.tau_offset",
            };
            return Err(invalid(
                field,
                format!(
                    "bends A{} by {} rad statically (torque times the actuator's compliance; the \
                     preset's gives {} rad), more than {} rad, a full turn, as a log's bend may \
                     not be: is the torque in N*mm, or c_a or c_o too large?",
                    largest.0 + 1,
                    Num(largest.1),
                    Num(assrsim::gait::PRESET_BEND),
                    Num(MAX_GAIT_BEND)
                ),
            ));
        }
        // Zero to a run's precision: the wave turns by less than 1e-12 rad a step, so even
        // the longest run (MAX_STEPS) sees it turn by a few millionths of a radian
        // (`omega = 5e-324` passed the test for zero). By the step, not the run: a run of a
        // few steps is short, not constant.
        let advance = (gait.c_w * gait.omega).abs() * dt;
        if advance < MIN_GAIT_STEP_ADVANCE && gait.amplitude.iter().any(|a| gait.c_a * a != 0.0) {
            return Err(invalid(
                if g.omega.is_some() {
                    "gait.omega"
                } else {
                    "gait.c_w"
                },
                format!(
                    "the gait's angular frequency c_w x omega is 0 (c_w = {}, omega = {} rad/s) \
                     or so small that the wave turns by {} rad a step of run.dt (at least {} \
                     rad): the wave would be a constant torque c_a A sin(phi); for a static bend \
                     set c_a = 0 and give c_o and tau_offset",
                    Num(gait.c_w),
                    Num(gait.omega),
                    Num(advance),
                    Num(MIN_GAIT_STEP_ADVANCE)
                ),
            ));
        }
        // Only a ramp given: the default half second is a convenience a short test run
        // keeps.
        if g.ramp_s.is_some_and(|r| r >= duration) {
            return Err(invalid(
                "gait.ramp_s",
                format!(
                    "the amplitude ramp of {} s is not shorter than the run ({} s: run.duration, \
                     or --duration): the gait would never reach its amplitude",
                    Num(gait.ramp_s),
                    Num(duration)
                ),
            ));
        }
        // A gait at or above the Nyquist frequency of the step cannot be followed by samples
        // one step apart (and `omega = 1e300` ran on as noise).
        let w = (gait.c_w * gait.omega).abs();
        if w >= std::f64::consts::PI / dt {
            return Err(invalid(
                if g.omega.is_some() {
                    "gait.omega"
                } else {
                    "gait.c_w"
                },
                format!(
                    "the gait's angular frequency c_w × omega = {} rad/s is at or above the \
                     Nyquist frequency of run.dt = {} s, π / dt = {} rad/s: samples one step \
                     apart cannot follow it",
                    Num(w),
                    Num(dt),
                    Num(std::f64::consts::PI / dt)
                ),
            ));
        }

        // Filter settings (validated before health, whose bounds they carry).
        let f = &raw.filter;
        let bounds = match f.health_bounds.as_deref() {
            None => [0.0, 1.5],
            Some(&[lo, hi]) => [lo, hi],
            Some(v) => {
                return Err(invalid(
                    "filter.health_bounds",
                    format!("must be [low, high], got {} values", v.len()),
                ));
            }
        };
        reach::config::check_health_bounds(bounds[0], bounds[1])
            .map_err(|reason| invalid("filter.health_bounds", reason))?;
        // A scaling key of another scheme would be ignored: refuse it rather than let a user
        // believe `kappa = 3` changed the paper points (the sweep of 2026-12-23).
        let sigma_kind = f.sigma.unwrap_or(SigmaKind::Paper);
        let (scheme, used): (&str, &[&str]) = match sigma_kind {
            SigmaKind::Paper => ("paper", &["n_sigma"]),
            SigmaKind::Julier => ("julier", &["kappa"]),
            SigmaKind::Merwe => ("merwe", &["alpha", "beta", "kappa"]),
            SigmaKind::Simplex => ("simplex", &[]),
            SigmaKind::PairedSimplex => ("paired-simplex", &[]),
            SigmaKind::HealthFirst => ("health-first", &[]),
        };
        for (key, given) in [
            ("n_sigma", f.n_sigma.is_some()),
            ("alpha", f.alpha.is_some()),
            ("beta", f.beta.is_some()),
            ("kappa", f.kappa.is_some()),
        ] {
            if given && !used.contains(&key) {
                return Err(invalid(
                    &format!("filter.{key}"),
                    format!(
                        "has no effect with sigma = \"{scheme}\", which takes {} (remove it, or choose the scheme it belongs to)",
                        if used.is_empty() {
                            "no scaling key".to_string()
                        } else {
                            format!("only {}", used.join(", "))
                        }
                    ),
                ));
            }
        }
        let sd =
            |field: &str, v: Option<f64>, default: f64| non_negative(field, v.unwrap_or(default));
        let filter = FilterSettings {
            sigma: f.sigma.unwrap_or(SigmaKind::Paper),
            n_sigma: f
                .n_sigma
                .map(|v| positive("filter.n_sigma", v))
                .transpose()?,
            alpha: positive("filter.alpha", f.alpha.unwrap_or(1e-3))?,
            beta: non_negative("filter.beta", f.beta.unwrap_or(2.0))?,
            kappa: f.kappa.unwrap_or(0.0),
            p0_position_sd: sd("filter.p0_position_sd", f.p0_position_sd, 1e-3)?,
            p0_rate_sd: sd("filter.p0_rate_sd", f.p0_rate_sd, 1e-3)?,
            p0_health_sd: sd("filter.p0_health_sd", f.p0_health_sd, 0.1)?,
            q_position_sd: sd("filter.q_position_sd", f.q_position_sd, 1e-5)?,
            q_rate_sd: sd("filter.q_rate_sd", f.q_rate_sd, 1e-3)?,
            p0_angle_sd: 0.0,
            p0_angular_rate_sd: 0.0,
            q_angle_sd: 0.0,
            q_angular_rate_sd: 0.0,
            reset_modes_below_hz: f
                .reset_modes_below_hz
                .map(|v| positive("filter.reset_modes_below_hz", v))
                .transpose()?,
            modal_sigma_points: f.modal_sigma_points.unwrap_or(false),
            reset_body_covariance: f
                .reset_body_covariance
                .unwrap_or(f.reset_modes_below_hz.is_some()),
            restart_health_after_ramp: f.restart_health_after_ramp.unwrap_or(false),
            q_health_sd: sd("filter.q_health_sd", f.q_health_sd, 0.03)?,
            initial_health: f.initial_health.unwrap_or(1.0),
            health_bounds: bounds,
            parallel: f.parallel.unwrap_or(true),
            batch_sigma_points: f.batch_sigma_points.unwrap_or(true),
        };
        // The angle DOF default to the position / rate values.
        let mut filter = filter;
        filter.p0_angle_sd = sd("filter.p0_angle_sd", f.p0_angle_sd, filter.p0_position_sd)?;
        filter.p0_angular_rate_sd = sd(
            "filter.p0_angular_rate_sd",
            f.p0_angular_rate_sd,
            filter.p0_rate_sd,
        )?;
        filter.q_angle_sd = sd("filter.q_angle_sd", f.q_angle_sd, filter.q_position_sd)?;
        filter.q_angular_rate_sd = sd(
            "filter.q_angular_rate_sd",
            f.q_angular_rate_sd,
            filter.q_rate_sd,
        )?;
        if !f.kappa.unwrap_or(0.0).is_finite() {
            return Err(invalid("filter.kappa", "must be finite".into()));
        }
        if !(filter.initial_health >= bounds[0] && filter.initial_health <= bounds[1]) {
            return Err(invalid(
                "filter.initial_health",
                format!(
                    "{} lies outside filter.health_bounds [{}, {}]",
                    Num(filter.initial_health),
                    Num(bounds[0]),
                    Num(bounds[1])
                ),
            ));
        }

        // Health schedule: left out, the embedded default's failure; `health = []`, none.
        let events = match &raw.health {
            Some(h) => h.clone(),
            None => default_file().health.clone().unwrap_or_default(),
        };
        for (i, ev) in events.iter().enumerate() {
            if ev.actuator == 0 || ev.actuator > n_act {
                return Err(invalid(
                    &format!("health[{i}].actuator"),
                    format!(
                        "actuator {} does not exist (the fish has A1..A{n_act})",
                        ev.actuator
                    ),
                ));
            }
            non_negative(&format!("health[{i}].time"), ev.time)?;
            non_negative(&format!("health[{i}].ramp_s"), ev.ramp_s)?;
            if !(ev.value.is_finite() && ev.value >= 0.0) {
                return Err(invalid(
                    &format!("health[{i}].value"),
                    format!(
                        "must be a finite number >= 0 (0 = failed, 1 = full torque), got {}",
                        Num(ev.value)
                    ),
                ));
            }
            // The truth's health is clamped to the filter's bounds: outside them the value
            // would be replaced silently (2.0 swam at 1.5).
            if !(bounds[0]..=bounds[1]).contains(&ev.value) {
                return Err(invalid(
                    &format!("health[{i}].value"),
                    format!(
                        "{} lies outside filter.health_bounds [{}, {}], which the true health is clamped to",
                        Num(ev.value),
                        Num(bounds[0]),
                        Num(bounds[1])
                    ),
                ));
            }
        }
        // Two events of one actuator at one time contradict each other (the sweep of
        // 2026-12-23 found the last one taken silently).
        for (j, b) in events.iter().enumerate() {
            if let Some(i) = events[..j]
                .iter()
                .position(|a| a.actuator == b.actuator && a.time == b.time)
            {
                return Err(invalid(
                    &format!("health[{j}]"),
                    format!(
                        "A{} already has an event at t = {} s (health[{i}]): one value per actuator and time",
                        b.actuator,
                        Num(b.time)
                    ),
                ));
            }
        }
        let health = HealthSchedule {
            events,
            bounds: (bounds[0], bounds[1]),
        };
        health
            .validate(n_act)
            .map_err(|e| invalid("health", e.to_string()))?;

        // Sensors: one entry per physical sensor. Left out, the embedded default's: a bend
        // sensor on every actuator (the default lists all five of the paper fish).
        let sections = match &raw.sensors {
            Some(list) if list.is_empty() => {
                return Err(invalid(
                    "sensors",
                    "the list is empty: the filter would run blind (give at least one \
                     [[sensors]] entry, or leave the key out for a bend sensor on every actuator)"
                        .into(),
                ));
            }
            Some(list) => list.clone(),
            None => vec![SensorSection {
                kind: SensorKind::Bend,
                actuators: (1..=n_act).collect(),
                covariance: None,
                rate: None,
                filter_covariance: None,
            }],
        };
        let mut sensors = Vec::new();
        let mut filter_covariance = Vec::new();
        for (i, s) in sections.iter().enumerate() {
            let field = |k: &str| format!("sensors[{i}].{k}");
            if let Some(r) = s.rate {
                positive(&field("rate"), r)?;
                if r > 1.0 / dt * (1.0 + 1e-9) {
                    return Err(invalid(
                        &field("rate"),
                        format!(
                            "{} Hz is faster than the step rate {} Hz",
                            Num(r),
                            Num(1.0 / dt)
                        ),
                    ));
                }
            }
            let actuators: Vec<Option<usize>> = match s.kind {
                SensorKind::Gps => {
                    if !s.actuators.is_empty() {
                        return Err(invalid(
                            &field("actuators"),
                            "a gps sensor sits on the head; give no actuators".into(),
                        ));
                    }
                    vec![None]
                }
                _ => {
                    if s.actuators.is_empty() {
                        return Err(invalid(
                            &field("actuators"),
                            "list at least one actuator".into(),
                        ));
                    }
                    let mut seen = Vec::new();
                    for &a in &s.actuators {
                        if a == 0 || a > n_act {
                            return Err(invalid(
                                &field("actuators"),
                                format!("actuator {a} does not exist (the fish has A1..A{n_act})"),
                            ));
                        }
                        if seen.contains(&a) {
                            return Err(invalid(
                                &field("actuators"),
                                format!("actuator {a} listed twice"),
                            ));
                        }
                        seen.push(a);
                    }
                    s.actuators.iter().map(|&a| Some(a)).collect()
                }
            };
            let default_cov = Sensor::default_covariance(s.kind);
            let check_cov = |name: &str, c: &Vec<f64>| -> Result<Vec<f64>, ScenarioError> {
                if c.len() != default_cov.len() {
                    return Err(invalid(
                        &field(name),
                        format!(
                            "{} has {} components, got {} values",
                            match s.kind {
                                SensorKind::Gps => "a GPS",
                                SensorKind::Imu => "an IMU",
                                SensorKind::Bend => "a bend sensor",
                            },
                            default_cov.len(),
                            c.len()
                        ),
                    ));
                }
                let units = match s.kind {
                    SensorKind::Gps => ["m", "m", ""],
                    SensorKind::Imu => ["m/s^2", "m/s^2", "rad/s"],
                    SensorKind::Bend => ["rad", "", ""],
                };
                let min_sd = Sensor::min_noise_sd(s.kind);
                for (i, (&v, sd)) in c.iter().zip(Sensor::max_noise_sd(s.kind)).enumerate() {
                    positive(&field(name), v)?;
                    if v < min_sd[i] * min_sd[i] {
                        return Err(invalid(
                            &field(name),
                            format!(
                                "component {i}: a variance of {} (an sd of {} {}) is less than \
                                 the smallest noise such a sensor can have, an sd of {:.1e} {} \
                                 (a double's resolution over its full range; \
                                 docs/design/formats.md)",
                                Num(v),
                                Num(v.sqrt()),
                                units[i],
                                min_sd[i],
                                units[i]
                            ),
                        ));
                    }
                    // A noise larger than the quantity's full range measures nothing; a
                    // covariance of 1e300 was accepted, and its readings were 1e150.
                    if v > sd * sd {
                        return Err(invalid(
                            &field(name),
                            format!(
                                "component {i}: a variance of {} (an sd of {} {}) is more than the \
                                 largest noise such a sensor can have, an sd of {} {} \
                                 (docs/design/formats.md)",
                                Num(v),
                                Num(v.sqrt()),
                                units[i],
                                Num(sd),
                                units[i]
                            ),
                        ));
                    }
                }
                Ok(c.clone())
            };
            let covariance = match &s.covariance {
                Some(c) => check_cov("covariance", c)?,
                None => default_cov.clone(),
            };
            let r = match &s.filter_covariance {
                Some(c) => check_cov("filter_covariance", c)?,
                None => covariance.clone(),
            };
            for a in actuators {
                let covariance = covariance.clone();
                filter_covariance.push(r.clone());
                sensors.push(Sensor {
                    kind: s.kind,
                    actuator: a,
                    covariance,
                    rate_hz: s.rate,
                });
            }
        }
        for (i, s) in sensors.iter().enumerate() {
            if sensors[..i]
                .iter()
                .any(|o| o.kind == s.kind && o.actuator == s.actuator)
            {
                return Err(invalid(
                    "sensors",
                    format!(
                        "{:?} sensor on {} is listed twice",
                        s.kind,
                        s.actuator
                            .map(|a| format!("A{a}"))
                            .unwrap_or("the head".into())
                    ),
                ));
            }
        }

        // Checked with the rest of the estimator's settings by `EstimatorConfig::validate`
        // below, which names the same fields.
        let window = raw.consistency.window.unwrap_or(50);
        let alpha = raw.consistency.alpha.unwrap_or(0.05);

        let formats = raw
            .output
            .formats
            .clone()
            .unwrap_or_else(|| vec![OutputFormat::Csv, OutputFormat::Mcap]);

        let alarm = raw
            .alarm
            .resolve()
            .map_err(|(field, message)| invalid(&field, message))?;
        let divergence = raw
            .divergence
            .resolve()
            .map_err(|(field, message)| invalid(&field, message))?;
        let change = raw.health_change.resolve();
        let health_noise = raw.health_noise.resolve();

        let filter_resolution_default =
            raw.filter_model.elements.is_none() && raw.filter_model.elements_per_segment.is_none();
        let filter_design = if filter_resolution_default {
            filter_design.with_elements_per_segment(default_filter_elements(&sensors))
        } else {
            filter_design
        };
        let filter_end_mass_default = raw.filter_model.end_mass.is_none();
        let mut filter_options = filter_options;
        if filter_end_mass_default {
            filter_options.end_mass = default_filter_end_mass(&sensors);
        }
        let filter_damping_default = raw.filter_model.structural_damping.is_none();
        let mut filter_design = filter_design;
        filter_design.structural_damping = match raw.filter_model.structural_damping {
            None => default_filter_damping(
                truth_design.structural_damping,
                &filter_design,
                filter_options,
                &sensors,
            ),
            Some(b) if b.is_finite() && (0.0..=assrsim::MAX_STRUCTURAL_DAMPING).contains(&b) => b,
            Some(b) => {
                return Err(invalid(
                    "filter_model.structural_damping",
                    format!(
                        "must lie in [0, {}] s (above, the bending modes are overdamped), got {}",
                        assrsim::MAX_STRUCTURAL_DAMPING,
                        Num(b)
                    ),
                ));
            }
        };
        let scenario = Scenario {
            name: raw.run.name.clone().unwrap_or_else(|| "unnamed".into()),
            source: source.to_string(),
            text: text.to_string(),
            duration,
            dt,
            seed,
            truth_design,
            filter_design,
            filter_resolution_default,
            filter_end_mass_default,
            filter_damping_default,
            truth_substeps: raw.truth.substeps,
            filter_substeps: raw.filter_model.substeps,
            filter_integrator,
            truth_options,
            filter_options,
            gait,
            health,
            sensors,
            filter_covariance,
            filter,
            window,
            alpha,
            formats,
            alarm,
            divergence,
            change,
            health_noise,
        };
        scenario
            .estimator_config()
            .validate()
            .map_err(|e| invalid(&e.field, e.message))?;
        scenario
            .simulation_config()
            .validate()
            .map_err(|e| invalid(&e.field, e.message))?;
        // As the rest of `[log]`: a `[log.topics]` naming a measurement the scenario does not
        // have (`bend_9`), or feeding one twice or not at all, ran `simulate` and the CSV
        // replays with exit 0, and was refused only once the scenario met a ROS 2 bag.
        // Without `[log.topics]` the default topics are checked against `[log] ignore`.
        if let Some(log) = &raw.log {
            if let Some(e) = crate::mcap_in::topics_problem(&scenario, log) {
                let e = e.strip_prefix(&format!("{source}: ")).unwrap_or(&e);
                let field = if log.topics.is_empty() {
                    "log.ignore"
                } else {
                    "log.topics"
                };
                return Err(invalid(field, e.to_string()));
            }
        }
        Ok(scenario)
    }

    /// The estimator's configuration: the filter model, the gait, the sensors with the
    /// filter's R, and every policy. Front ends add the lab options (delay, stiffness scales,
    /// steps per sample) on top.
    pub fn estimator_config(&self) -> EstimatorConfig {
        let sensors = self
            .sensors
            .iter()
            .zip(&self.filter_covariance)
            .map(|(s, r)| Sensor {
                covariance: r.clone(),
                ..s.clone()
            })
            .collect();
        EstimatorConfig {
            design: self.filter_design.clone(),
            model_options: self.filter_options,
            substeps: self.filter_substeps,
            integrator: self.filter_integrator,
            filter: self.filter.clone(),
            consistency: ConsistencySettings {
                window: self.window,
                alpha: self.alpha,
            },
            alarm: self.alarm,
            divergence: self.divergence,
            change: self.change,
            health_noise: self.health_noise,
            ..EstimatorConfig::new(
                self.filter_design.clone(),
                self.gait.clone(),
                sensors,
                self.dt,
            )
        }
    }

    /// The truth side of `reach simulate`: truth model, health schedule, sensors with their
    /// true noise, seed.
    pub fn simulation_config(&self) -> SimulationConfig {
        SimulationConfig {
            design: self.truth_design.clone(),
            model_options: self.truth_options,
            substeps: self.truth_substeps,
            gait: self.gait.clone(),
            health: self.health.clone(),
            sensors: self.sensors.clone(),
            dt: self.dt,
            duration: self.duration,
            seed: self.seed,
        }
    }

    /// Replaces the sensors; the filter's measurement noise becomes theirs, and a default
    /// filter resolution and end mass follow them ([`default_filter_elements`],
    /// [`default_filter_end_mass`]).
    pub fn set_sensors(&mut self, sensors: Vec<Sensor>) {
        self.filter_covariance = sensors.iter().map(|s| s.covariance.clone()).collect();
        if self.filter_resolution_default {
            self.filter_design = self
                .filter_design
                .clone()
                .with_elements_per_segment(default_filter_elements(&sensors));
        }
        if self.filter_end_mass_default {
            self.filter_options.end_mass = default_filter_end_mass(&sensors);
        }
        self.sensors = sensors;
        self.refresh_filter_damping();
    }

    /// With `[filter_model] structural_damping` left out, the filter model's damping for its
    /// present resolution and sensors ([`default_filter_damping`]); to call after either
    /// changes (as `--filter-elements` does).
    pub fn refresh_filter_damping(&mut self) {
        if self.filter_damping_default {
            self.filter_design.structural_damping = default_filter_damping(
                self.truth_design.structural_damping,
                &self.filter_design,
                self.filter_options,
                &self.sensors,
            );
        }
    }

    /// Filter-model elements per segment, as a summary states it: `2` when uniform, else the
    /// list (`1,2,3,2,1`), followed by ` (corrected ends)` with `end_mass = "corrected"`.
    pub fn filter_resolution(&self) -> String {
        let ends = match self.filter_options.end_mass {
            assrsim::EndMass::Lumped => "",
            assrsim::EndMass::Corrected => " (corrected ends)",
        };
        format!("{}{ends}", self.filter_elements_text())
    }

    fn filter_elements_text(&self) -> String {
        let e: Vec<usize> = self
            .filter_design
            .segments
            .iter()
            .map(|s| s.elements)
            .collect();
        if e.windows(2).all(|w| w[0] == w[1]) {
            e.first().map(|k| k.to_string()).unwrap_or_default()
        } else {
            e.iter()
                .map(|k| k.to_string())
                .collect::<Vec<_>>()
                .join(",")
        }
    }

    /// The warnings for health events at or after the run's end, which never happen: given by
    /// `reach simulate` on stderr (with or without `--quiet`: they change what the run means)
    /// and by Python's `reach.simulate` through `warnings.warn`, which gave none.
    pub fn late_health_warnings(&self) -> Vec<String> {
        self.health
            .events
            .iter()
            .enumerate()
            .filter_map(|(i, ev)| {
                if ev.time >= self.duration {
                    return Some(format!(
                        "warning: {}: health[{i}] (A{} at t = {} s) is at or after the run's end \
                         ({} s): it never happens",
                        self.source,
                        ev.actuator,
                        Num(ev.time),
                        Num(self.duration)
                    ));
                }
                // The same by its ramp: `ramp_s = 1e300` started in the run but moved the health
                // by nothing before its end, without a word.
                let reached = (self.duration - ev.time) / ev.ramp_s;
                (ev.ramp_s > 0.0 && reached < MIN_RAMP_REACHED).then(|| {
                    format!(
                        "warning: {}: health[{i}] (A{} from t = {} s, ramp_s = {} s) reaches {} % \
                         of its change by the run's end ({} s): it hardly happens",
                        self.source,
                        ev.actuator,
                        Num(ev.time),
                        Num(ev.ramp_s),
                        Num(reached * 100.0),
                        Num(self.duration)
                    )
                })
            })
            .collect()
    }

    /// The stderr warning for an IMU on an actuator whose filter-model segment has fewer than
    /// [`IMU_FILTER_ELEMENTS`] elements: a resolution given explicitly (a left-out one is
    /// already [`default_filter_elements`]). Such a filter runs, but it cannot predict the
    /// acceleration the IMU reads, so its health is that of a model error, not of the robot.
    pub fn imu_resolution_warning(&self) -> Option<String> {
        let actuator_elements: Vec<usize> = self
            .filter_design
            .segments
            .iter()
            .filter(|s| s.kind == assrsim::SegmentKind::Actuator)
            .map(|s| s.elements)
            .collect();
        let coarse: Vec<String> = self
            .sensors
            .iter()
            .filter(|s| s.kind == SensorKind::Imu)
            .filter_map(|s| s.actuator)
            .filter(|&a| {
                actuator_elements
                    .get(a.wrapping_sub(1))
                    .is_some_and(|&k| k < IMU_FILTER_ELEMENTS)
            })
            .map(|a| format!("A{a}"))
            .collect();
        (!coarse.is_empty()).then(|| {
            format!(
                "{}: warning: the IMU on {} sits on a filter-model segment of fewer than {IMU_FILTER_ELEMENTS} elements, which cannot predict the acceleration it reads; leave `[filter_model] elements_per_segment` out (the cheapest resolution the sensors need) or give at least {IMU_FILTER_ELEMENTS}",
                self.source,
                coarse.join(", ")
            )
        })
    }

    /// Number of actuators.
    pub fn n_actuators(&self) -> usize {
        self.truth_design.n_actuators()
    }

    /// Number of output steps (excluding t = 0).
    pub fn n_steps(&self) -> usize {
        (self.duration / self.dt).round() as usize
    }
}

/// How the body of `log` (the robot a log was recorded on, `log_label` such as "the recorded
/// robot") differs from that of `model` (the scenario it is read with, `model_label` such as
/// "the fish of robot.toml"), or None when they are the same robot: the same number of
/// actuators and, segment by segment from the head, the same kind, length, cross-section and
/// tapers (lengths and sizes to a relative 1e-9). The element counts and the material are the
/// model's choice (`[truth]`, `[filter_model]`, `--stiffness`) and are not compared.
pub fn body_mismatch(
    log: &FishDesign,
    log_label: &str,
    model: &FishDesign,
    model_label: &str,
) -> Option<String> {
    let (na, nb) = (log.n_actuators(), model.n_actuators());
    if na != nb {
        return Some(format!(
            "{log_label} has {na} actuators, {model_label} {nb}"
        ));
    }
    if log.segments.len() != model.segments.len() {
        return Some(format!(
            "{log_label} has {} segments, {model_label} {}",
            log.segments.len(),
            model.segments.len()
        ));
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
    let section = |s: &assrsim::CrossSection| match *s {
        assrsim::CrossSection::Circle { diameter } => vec![diameter],
        assrsim::CrossSection::Ellipse { height, width } => vec![f64::NAN, height, width],
    };
    let taper = |t: Option<f64>| t.unwrap_or(1.0);
    for (i, (a, b)) in log.segments.iter().zip(&model.segments).enumerate() {
        let (sa, sb) = (section(&a.section), section(&b.section));
        let same_section = sa.len() == sb.len()
            && sa
                .iter()
                .zip(&sb)
                .all(|(x, y)| (x.is_nan() && y.is_nan()) || close(*x, *y));
        let what = if a.kind != b.kind {
            format!("kind {:?} against {:?}", a.kind, b.kind)
        } else if !close(a.length, b.length) {
            format!("length {} m against {} m", Num(a.length), Num(b.length))
        } else if !same_section {
            format!("section {:?} against {:?}", a.section, b.section)
        } else if !close(taper(a.taper), taper(b.taper))
            || !close(taper(a.lateral_taper), taper(b.lateral_taper))
        {
            format!(
                "taper {:?}/{:?} against {:?}/{:?}",
                a.taper, a.lateral_taper, b.taper, b.lateral_taper
            )
        } else {
            continue;
        };
        return Some(format!(
            "segment {} (head first) differs between {log_label} and {model_label}: {what}",
            i + 1
        ));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An IMU on a filter-model segment of fewer than two elements is warned about by
    /// actuator, whether the coarse resolution is uniform or per segment; the default
    /// resolution, a fine enough one and bend sensors on a coarse one are not.
    #[test]
    fn an_imu_on_a_coarse_filter_segment_is_warned_about() {
        let imu = "[[sensors]]\nkind = \"imu\"\nactuators = [1, 4]\n";
        let warning = |toml: &str| {
            Scenario::from_toml(toml, "x.toml")
                .unwrap()
                .imu_resolution_warning()
        };
        assert_eq!(warning(imu), None);
        let w = warning(&format!("{imu}[filter_model]\nelements_per_segment = 1\n")).unwrap();
        assert!(
            w.starts_with("x.toml: warning: the IMU on A1, A4 sits"),
            "{w}"
        );
        let w = warning(&format!(
            "{imu}[filter_model]\nelements = [2, 1, 1, 1, 2]\n"
        ))
        .unwrap();
        assert!(w.contains("the IMU on A4 sits"), "{w}");
        assert_eq!(
            warning(&format!(
                "{imu}[filter_model]\nelements = [2, 1, 1, 3, 1]\n"
            )),
            None
        );
        assert_eq!(warning("[filter_model]\nelements_per_segment = 1\n"), None);
    }

    /// A left-out filter resolution follows the sensors; an explicit one holds.
    #[test]
    fn filter_resolution_follows_the_sensors_unless_given() {
        let els = |s: &Scenario| -> Vec<usize> {
            s.filter_design
                .segments
                .iter()
                .map(|x| x.elements)
                .collect()
        };
        let bend = Scenario::from_toml("", "x.toml").unwrap();
        assert!(bend.filter_resolution_default);
        assert_eq!(els(&bend), vec![DEFAULT_FILTER_ELEMENTS; 5]);
        let imu_toml = "[[sensors]]\nkind = \"imu\"\nactuators = [1, 4]\n";
        let imu = Scenario::from_toml(imu_toml, "x.toml").unwrap();
        assert_eq!(els(&imu), vec![IMU_FILTER_ELEMENTS; 5]);
        assert_eq!(imu.filter_resolution(), "2 (corrected ends)");
        let given = Scenario::from_toml(
            &format!("{imu_toml}[filter_model]\nelements_per_segment = 1\n"),
            "x.toml",
        )
        .unwrap();
        assert_eq!(els(&given), vec![1; 5]);
        // Swapping the sensors re-derives a default resolution, and keeps a given one.
        let mut swapped = bend.clone();
        swapped.set_sensors(imu.sensors.clone());
        assert_eq!(els(&swapped), vec![IMU_FILTER_ELEMENTS; 5]);
        assert_eq!(swapped.filter_covariance.len(), 2);
        let mut kept = given.clone();
        kept.set_sensors(bend.sensors.clone());
        assert_eq!(els(&kept), vec![1; 5]);
    }

    #[test]
    fn embedded_default_resolves() {
        let s = Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>").unwrap();
        assert_eq!(s.n_actuators(), 5);
        assert_eq!(s.sensors.len(), 5);
        assert!(s.sensors.iter().all(|x| x.kind == SensorKind::Bend));
        assert_eq!(s.n_steps(), 1000);
        assert_eq!(s.health.events.len(), 1);
        assert_eq!(s.filter_options, assrsim::ModelOptions::default());
        assert_eq!(s.truth_options, assrsim::ModelOptions::default());
    }

    /// The embedded default's rule, "what is left out takes the value shown here", holds for
    /// the arrays: a one-key file gets the default sensors and failure.
    #[test]
    fn left_out_arrays_take_the_default() {
        let d = Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>").unwrap();
        let one =
            Scenario::from_toml("[filter_model]\nelements_per_segment = 4\n", "x.toml").unwrap();
        assert_eq!(one.sensors, d.sensors);
        assert_eq!(one.filter_covariance, d.filter_covariance);
        assert_eq!(one.health, d.health);
        assert_eq!(one.health.events.len(), 1);
        assert_eq!(
            one.filter_design
                .segments
                .iter()
                .map(|s| s.elements)
                .sum::<usize>(),
            20
        );
        // Every other section too: the one-key file differs from the default only there.
        assert_eq!(one.filter, d.filter);
        assert_eq!((one.duration, one.dt, one.seed), (d.duration, d.dt, d.seed));
        assert_eq!((one.window, one.alpha), (d.window, d.alpha));
        assert_eq!(one.alarm, d.alarm);
        assert_eq!(one.divergence, d.divergence);
        assert_eq!(one.gait, d.gait);
        // `health = []` means no failure; a left-out [[sensors]] on another fish is a bend
        // sensor on each of its actuators.
        let none = Scenario::from_toml("health = []\n", "x.toml").unwrap();
        assert!(none.health.events.is_empty());
        let lab = Scenario::from_toml("[fish]\npreset = \"ucsd-3\"\nhealth = []\n", "x.toml");
        assert!(lab.is_err(), "`health` after [fish] belongs to [fish]");
        let lab =
            Scenario::from_toml("health = []\n[fish]\npreset = \"ucsd-3\"\n", "x.toml").unwrap();
        let on: Vec<Option<usize>> = lab.sensors.iter().map(|s| s.actuator).collect();
        assert_eq!(on, vec![Some(1), Some(2), Some(3)]);
        assert!(lab.sensors.iter().all(|s| s.kind == SensorKind::Bend));
    }

    #[test]
    fn no_sensors_and_negative_health_are_refused() {
        let e = err("sensors = []\n");
        assert!(e.contains("x.toml") && e.contains("field `sensors`"), "{e}");
        let e = err("[[health]]\nactuator = 1\ntime = 1.0\nvalue = -3.0\n");
        assert!(e.contains("health[0].value") && e.contains("-3"), "{e}");
        let e = err("[[health]]\nactuator = 1\ntime = 1.0\nvalue = nan\n");
        assert!(e.contains("health[0].value"), "{e}");
    }

    #[test]
    fn safety_reaches_the_model_options() {
        let s = Scenario::from_toml("[filter_model]\nsafety = 0.9\n", "x.toml").unwrap();
        assert_eq!(s.filter_options.safety, 0.9);
        assert_eq!(s.truth_options.safety, ModelOptions::default().safety);
    }

    fn err(text: &str) -> String {
        Scenario::from_toml(text, "x.toml").unwrap_err().to_string()
    }

    /// `[health_noise]`: left out, the random walk is the paper's fixed one; given with only
    /// `adaptive = true`, it takes the documented memory and bounds, and they reach the
    /// estimator's configuration; bad values and unknown keys are refused by name.
    #[test]
    fn the_health_noise_section() {
        use reach::health_noise::HealthNoiseSettings;
        let d = Scenario::from_toml("", "x.toml")
            .unwrap()
            .estimator_config();
        assert_eq!(d.health_noise, HealthNoiseSettings::default());
        assert!(!d.health_noise.adaptive);
        let on = Scenario::from_toml("[health_noise]\nadaptive = true\n", "x.toml")
            .unwrap()
            .estimator_config()
            .health_noise;
        assert!(on.adaptive);
        assert_eq!((on.memory, on.min_sd, on.max_sd), (0.98, 1e-3, 0.1));
        let set = Scenario::from_toml(
            "[health_noise]\nadaptive = true\nmemory = 0.9\nmin_sd = 1e-4\nmax_sd = 0.05\n",
            "x.toml",
        )
        .unwrap()
        .estimator_config()
        .health_noise;
        assert_eq!((set.memory, set.min_sd, set.max_sd), (0.9, 1e-4, 0.05));
        for (text, field) in [
            ("memory = 1.0", "health_noise.memory"),
            ("memory = 0", "health_noise.memory"),
            ("min_sd = 0", "health_noise.min_sd"),
            ("min_sd = nan", "health_noise.min_sd"),
            ("max_sd = 1e-4", "health_noise.max_sd"),
            ("max_sd = 1e300", "health_noise.max_sd"),
        ] {
            let e = err(&format!("[health_noise]\nadaptive = true\n{text}\n"));
            assert!(e.contains("x.toml") && e.contains(field), "{text}: {e}");
        }
        let e = err("[health_noise]\nadaptve = true\n");
        assert!(e.contains("adaptve"), "{e}");
        let e = err("[health_noise]\nadaptive = true\nmemory = 0.9999999999999999\n");
        assert!(
            e.contains("health_noise.memory") && e.contains("never move"),
            "{e}"
        );
        // With the adaptive walk, q_health_sd is where it starts, so it must lie within the
        // walk's bounds; with the fixed walk those bounds say nothing about it.
        for q in ["0.5", "1e-4", "0"] {
            let e = err(&format!(
                "[filter]\nq_health_sd = {q}\n[health_noise]\nadaptive = true\n"
            ));
            assert!(
                e.contains("filter.q_health_sd") && e.contains("[0.001, 0.1]"),
                "{q}: {e}"
            );
        }
        Scenario::from_toml("[filter]\nq_health_sd = 0.5\n", "x.toml").unwrap();
    }

    /// `[filter_model] integrator`: left out it is the explicit reference, as the field's doc
    /// says; an implicit one takes the documented iteration defaults; a key the chosen
    /// integrator cannot use, or one in `[truth]`, is refused with its field named.
    #[test]
    fn the_filter_integrator_and_its_keys() {
        let d = Scenario::from_toml("", "x.toml").unwrap();
        assert_eq!(d.filter_integrator, Integrator::Explicit);
        assert_eq!(d.estimator_config().integrator, Integrator::Explicit);
        let b = Scenario::from_toml("[filter_model]\nintegrator = \"bathe\"\n", "x.toml").unwrap();
        assert_eq!(
            b.estimator_config().integrator,
            Integrator::Implicit(ImplicitSettings::default())
        );
        let t = Scenario::from_toml(
            "[filter_model]\nintegrator = \"trapezoidal\"\niterations = 5\nfail_tol = 0.01\n",
            "x.toml",
        )
        .unwrap();
        assert_eq!(
            t.filter_integrator,
            Integrator::Implicit(ImplicitSettings {
                scheme: Scheme::Trapezoidal,
                iterations: 5,
                fail_tol: 0.01,
            })
        );
        let e = err("[filter_model]\nintegrator = \"rk4\"\n");
        assert!(
            e.contains("x.toml") && e.contains("filter_model.integrator") && e.contains("rk4"),
            "{e}"
        );
        let e = err("[filter_model]\niterations = 4\n");
        assert!(e.contains("filter_model.iterations"), "{e}");
        let e = err("[filter_model]\nintegrator = \"explicit\"\nfail_tol = 1e-3\n");
        assert!(e.contains("filter_model.fail_tol"), "{e}");
        let e = err("[filter_model]\nintegrator = \"bathe\"\nsubsteps = 10\n");
        assert!(e.contains("filter_model.substeps"), "{e}");
        let e = err("[filter_model]\nintegrator = \"bathe\"\niterations = 0\n");
        assert!(e.contains("filter_model.iterations"), "{e}");
        let e = err("[truth]\nintegrator = \"bathe\"\n");
        assert!(e.contains("truth.integrator"), "{e}");
    }

    /// `end_mass`: left out it is lumped in the truth and in a bend filter and corrected in
    /// an IMU filter, also after a study swaps the sensors, as the field's doc says; an
    /// explicit value holds; `"corrected"` reaches the model that is built; anything else is
    /// refused by name.
    #[test]
    fn the_end_mass_key() {
        let d = Scenario::from_toml("", "x.toml").unwrap();
        assert_eq!(d.truth_options.end_mass, assrsim::EndMass::Lumped);
        assert_eq!(d.filter_options.end_mass, assrsim::EndMass::Lumped);
        let c =
            Scenario::from_toml("[filter_model]\nend_mass = \"corrected\"\n", "x.toml").unwrap();
        assert_eq!(c.filter_options.end_mass, assrsim::EndMass::Corrected);
        assert_eq!(c.truth_options.end_mass, assrsim::EndMass::Lumped);
        assert_eq!(d.filter_resolution(), "1");
        assert_eq!(c.filter_resolution(), "1 (corrected ends)");
        let m = assrsim::Model::with_options(&c.filter_design, c.filter_options).unwrap();
        assert!(m.end_moment(0) > 0.0 && m.end_moment(m.n_nodes() - 1) < 0.0);
        // the per-sensor default, also after the sensors are swapped; an explicit key holds
        let imu = "[[sensors]]\nkind = \"imu\"\nactuators = [1]\n";
        let i = Scenario::from_toml(imu, "x.toml").unwrap();
        assert_eq!(i.filter_options.end_mass, assrsim::EndMass::Corrected);
        assert_eq!(i.truth_options.end_mass, assrsim::EndMass::Lumped);
        let mut swapped = d.clone();
        swapped.set_sensors(i.sensors.clone());
        assert_eq!(swapped.filter_options.end_mass, assrsim::EndMass::Corrected);
        let pinned = format!("{imu}[filter_model]\nend_mass = \"lumped\"\n");
        let mut p = Scenario::from_toml(&pinned, "x.toml").unwrap();
        assert_eq!(p.filter_options.end_mass, assrsim::EndMass::Lumped);
        p.set_sensors(d.sensors.clone());
        p.set_sensors(i.sensors.clone());
        assert_eq!(p.filter_options.end_mass, assrsim::EndMass::Lumped);
        let t = Scenario::from_toml("[truth]\nend_mass = \"lumped\"\n", "x.toml").unwrap();
        assert_eq!(t.truth_options, assrsim::ModelOptions::default());
        let e = err("[truth]\nend_mass = \"consistent\"\n");
        assert!(
            e.contains("x.toml") && e.contains("truth.end_mass") && e.contains("consistent"),
            "{e}"
        );
    }

    /// The damping ratios `beta * omega_k / 2` of a scenario's filter model's first two
    /// flexible wet modes, straight and at rest.
    fn filter_mode_ratios(s: &Scenario) -> [f64; 2] {
        let m = assrsim::Model::with_options(&s.filter_design, s.filter_options).unwrap();
        let mut a = assrsim::ModalAnalysis::new(&m);
        a.compute(&m, &m.initial_state(), true).unwrap();
        let f = &a.frequencies()[assrsim::modal::RIGID_BODY_MODES..];
        let beta = m.structural_damping();
        [0, 1].map(|k| beta * 2.0 * std::f64::consts::PI * f[k] / 2.0)
    }

    /// `[filter_model] structural_damping`: left out it is the fish's with a bend sensor or an
    /// IMU; with positions only it gives the filter model's second wet mode the damping ratio
    /// 3 %, and the first less, on either preset fish and at any resolution, also after the
    /// sensors are swapped, as the field's doc says; the truth keeps the fish's; an explicit
    /// value holds and reaches the model; one outside [0, 0.1] s, or the key in `[truth]`, is
    /// refused by name.
    #[test]
    fn the_filter_damping_key() {
        let fish = assrsim::design::PRESET_STRUCTURAL_DAMPING;
        let bend = Scenario::from_toml("", "x.toml").unwrap();
        assert_eq!(bend.filter_design.structural_damping, fish);
        assert_eq!(bend.truth_design.structural_damping, fish);
        let gps = "[[sensors]]\nkind = \"gps\"\n";
        let g = Scenario::from_toml(gps, "x.toml").unwrap();
        assert!(g.filter_design.structural_damping > 5.0 * fish);
        assert_eq!(g.truth_design.structural_damping, fish);
        for extra in [
            "",
            "[filter_model]\nelements_per_segment = 2\n",
            "[fish]\npreset = \"ucsd-3\"\n",
        ] {
            let s = Scenario::from_toml(&format!("{gps}{extra}"), "x.toml").unwrap();
            let [first, second] = filter_mode_ratios(&s);
            assert!(
                (second - POSITION_ONLY_DAMPING_RATIO).abs() < 1e-12 && first < second,
                "{extra}: {first} {second}"
            );
        }
        let imu = "[[sensors]]\nkind = \"imu\"\nactuators = [1]\n";
        let i = Scenario::from_toml(&format!("{gps}{imu}"), "x.toml").unwrap();
        assert_eq!(i.filter_design.structural_damping, fish);
        let mut swapped = bend.clone();
        swapped.set_sensors(g.sensors.clone());
        assert_eq!(
            swapped.filter_design.structural_damping,
            g.filter_design.structural_damping
        );
        swapped.set_sensors(bend.sensors.clone());
        assert_eq!(swapped.filter_design.structural_damping, fish);
        // A fish so soft that 3 % on its second mode needs more than the largest damping gets
        // the largest; a design that cannot be built keeps the fish's (building it reports why).
        let mut soft = g.filter_design.clone();
        for s in &mut soft.segments {
            s.youngs_modulus *= 1e-4;
        }
        let opts = g.filter_options;
        assert_eq!(
            default_filter_damping(fish, &soft, opts, &g.sensors),
            assrsim::MAX_STRUCTURAL_DAMPING
        );
        let mut none = soft.clone();
        none.segments.clear();
        assert_eq!(default_filter_damping(fish, &none, opts, &g.sensors), fish);
        // a resolution changed afterwards (`--filter-elements`) gets its own
        let mut two = g.clone();
        two.filter_design = two.filter_design.clone().with_elements_per_segment(2);
        two.refresh_filter_damping();
        let [_, second] = filter_mode_ratios(&two);
        assert!(
            (second - POSITION_ONLY_DAMPING_RATIO).abs() < 1e-12,
            "{second}"
        );
        assert_ne!(
            two.filter_design.structural_damping,
            g.filter_design.structural_damping
        );
        let pinned = format!("{gps}[filter_model]\nstructural_damping = 2e-4\n");
        let mut p = Scenario::from_toml(&pinned, "x.toml").unwrap();
        assert_eq!(p.filter_design.structural_damping, 2e-4);
        p.set_sensors(bend.sensors.clone());
        assert_eq!(p.filter_design.structural_damping, 2e-4);
        let m = assrsim::Model::with_options(&p.filter_design, p.filter_options).unwrap();
        assert_eq!(m.structural_damping(), 2e-4);
        for ok in ["0.0", "0.1"] {
            let s = Scenario::from_toml(
                &format!("[filter_model]\nstructural_damping = {ok}\n"),
                "x.toml",
            );
            assert!(s.is_ok(), "{ok}: {:?}", s.err());
        }
        for bad in ["-1e-4", "nan", "inf", "0.1000001", "1e300"] {
            let e = err(&format!("[filter_model]\nstructural_damping = {bad}\n"));
            assert!(
                e.contains("x.toml") && e.contains("filter_model.structural_damping"),
                "{bad}: {e}"
            );
        }
        let e = err("[truth]\nstructural_damping = 1e-4\n");
        assert!(e.contains("truth.structural_damping"), "{e}");
    }

    /// `[filter] batch_sigma_points`: left out it is true, as its field's doc says; false
    /// holds; a value that is not a boolean is refused by name.
    #[test]
    fn the_batch_sigma_points_key() {
        assert!(
            Scenario::from_toml("", "x.toml")
                .unwrap()
                .filter
                .batch_sigma_points
        );
        let off = Scenario::from_toml("[filter]\nbatch_sigma_points = false\n", "x.toml").unwrap();
        assert!(!off.filter.batch_sigma_points);
        assert!(!off.estimator_config().filter.batch_sigma_points);
        let e = err("[filter]\nbatch_sigma_points = 4\n");
        assert!(
            e.contains("x.toml") && e.contains("batch_sigma_points"),
            "{e}"
        );
    }

    #[test]
    fn per_segment_elements_and_angle_variances() {
        let sc = Scenario::from_toml(
            "[filter_model]\nelements = [1, 2, 3, 2, 1]\n[filter]\np0_position_sd = 1e-4\n",
            "x.toml",
        )
        .unwrap();
        let counts: Vec<usize> = sc
            .filter_design
            .segments
            .iter()
            .map(|s| s.elements)
            .collect();
        assert_eq!(counts, vec![1, 2, 3, 2, 1]);
        // unset angle sds take the position / rate values
        assert_eq!(sc.filter.p0_angle_sd, 1e-4);
        assert_eq!(sc.filter.p0_angular_rate_sd, sc.filter.p0_rate_sd);
        assert_eq!(sc.filter.q_angle_sd, sc.filter.q_position_sd);
    }

    /// Found by the per-key sweep of scenario values (2026-12-23): each was accepted with a
    /// meaning the file did not say, or refused later under another key or as a runtime error.
    #[test]
    fn values_the_key_sweep_found_are_refused_by_name() {
        for (text, key, what) in [
            // serde's structs took arrays positionally: water density 1, every other default
            ("[fish]\nhydro = [1.0]\n", "fish.hydro", "must be a table"),
            ("health = [[1, 0.5, 0.0]]\n", "health[0]", "must be a table"),
            (
                "[fish]\nsegments = [[\"actuator\", 0.2, 4, 1e6, 1000.0, { shape = \"circle\", diameter = 0.1 }]]\n",
                "fish.segments[0]",
                "must be a table",
            ),
            (
                "[fish]\nsegments = [{ kind = \"actuator\", length = 0.2, elements = 4, youngs_modulus = 1e6, density = 1000.0, section = [\"circle\", 0.1] }]\n",
                "fish.segments[0].section",
                "must be a table",
            ),
            (
                "[gait]\nwaveform = [\"sine\"]\n",
                "gait.waveform",
                "must be a table",
            ),
            ("filter = [\"paper\"]\n", "filter", "must be a table"),
            // clamped to the bounds without a word
            (
                "[[health]]\nactuator = 1\ntime = 0.5\nvalue = 2.0\n",
                "health[0].value",
                "filter.health_bounds",
            ),
            // the variance overflows: the filter failed at init or on every step
            (
                "[filter]\np0_health_sd = 1e300\n",
                "filter.p0_health_sd",
                "variance",
            ),
            (
                "[filter]\nq_angle_sd = 1e200\n",
                "filter.q_angle_sd",
                "variance",
            ),
            // no valid sigma points for the filter's dimension (was a runtime error)
            (
                "[filter]\nn_sigma = 1e300\n",
                "filter.n_sigma",
                "sigma points",
            ),
            (
                "[filter]\nsigma = \"julier\"\nkappa = -1000.0\n",
                "filter.kappa",
                "n + kappa",
            ),
            (
                "[filter]\nsigma = \"merwe\"\nalpha = 1e300\n",
                "filter.alpha",
                "sigma points",
            ),
            // found by the fifth sweep: named `truth` and blamed the material
            (
                "[truth]\nsafety = 5e-324\n",
                "truth.safety",
                "at the default 0.6 it needs",
            ),
            // found by the fifth sweep of 2026-12-24, each of which ran
            (
                "[filter]\nreset_modes_below_hz = 1e300\n",
                "filter.reset_modes_below_hz",
                "1 / (2 dt) = 50 Hz at dt = 0.01 s",
            ),
            (
                "[filter]\nreset_modes_below_hz = 5e-324\n",
                "filter.reset_modes_below_hz",
                "so the reset would keep no mode",
            ),
            (
                "[filter]\nsigma = \"merwe\"\nalpha = 1e-300\n",
                "filter.alpha",
                "1e-300 is below 1e-4",
            ),
            (
                "[filter]\nsigma = \"merwe\"\nalpha = 1e-5\n",
                "filter.alpha",
                "lose 10 of an f64's 16 digits",
            ),
            // an alarm that could never be raised, or never cleared
            (
                "[alarm]\nthreshold = -0.5\n",
                "alarm.threshold",
                "health_bounds",
            ),
            (
                "[alarm]\nthreshold = 1e300\n",
                "alarm.threshold",
                "health_bounds",
            ),
            // found by the sweep of 2026-12-24, each of which ran
            (
                "[fish]\npreset = \"paper-sim-5\"\nname = \"my eel\"\n",
                "fish.name",
                "carries its own name",
            ),
            ("[fish]\nname = \"my eel\"\n", "fish.name", "paper-sim-5"),
            ("[gait]\nomega = 0.0\n", "gait.omega", "constant torque"),
            ("[gait]\nc_w = 0.0\n", "gait.c_w", "constant torque"),
            ("[gait]\nc_a = 0.0\n", "gait", "drives no torque"),
            (
                "[gait]\namplitude = [0.0, 0.0, 0.0, 0.0, 0.0]\n",
                "gait",
                "drives no torque",
            ),
            ("[gait]\nramp_s = 1e300\n", "gait.ramp_s", "never reach"),
            // found by the fifth sweep of 2026-12-24: ran on the sine of an arbitrary angle
            (
                "[gait]\nphase = [1e300, 0.0, 0.0, 0.0, 0.0]\n",
                "gait",
                "gait.phase[0] = 1e300: must lie within ±6.283e6 rad (a million turns)",
            ),
            (
                "[gait]\nphase = [0.0, 0.0, 0.0, 0.0, -1e20]\n",
                "gait",
                "gait.phase[4] = -1e20",
            ),
            // found by the fourth sweep of 2026-12-24, each of which ran (or blew up, exit 1)
            (
                "[gait]\nc_a = 5e-324\n",
                "gait",
                "drives no measurable torque",
            ),
            (
                "[gait]\namplitude = [0.0, 0.0, 0.0, 0.0, 1e-300]\n",
                "gait",
                "below 1e-9 rad",
            ),
            ("[gait]\nomega = 5e-324\n", "gait.omega", "constant torque"),
            (
                "[gait]\nc_w = 5e-324\n",
                "gait.c_w",
                "so small that the wave turns",
            ),
            ("[gait]\nc_a = 1e300\n", "gait.c_a", "a full turn"),
            (
                "[gait]\namplitude = [1e300, 1.0, 1.0, 1.0, 1.0]\n",
                "gait.amplitude",
                "bends A1 by",
            ),
            (
                "[gait]\npreset = \"turn-high\"\nc_o = 1e3\n",
                "gait.c_o",
                "bends A1 by 300 rad",
            ),
            (
                "[gait]\nramp_s = 10.0\n",
                "gait.ramp_s",
                "not shorter than the run",
            ),
            (
                "[divergence]\nnis_factor = 1e300\n",
                "divergence.nis_factor",
                "enabled = false",
            ),
            (
                "[filter_model]\nintegrator = \"bathe\"\nfail_tol = 1e300\n",
                "filter_model.fail_tol",
                "swimming speed",
            ),
            (
                "[filter_model]\nintegrator = \"bathe\"\nfail_tol = 1e-300\n",
                "filter_model.fail_tol",
                "round-off",
            ),
            ("[fish.hydro]\nwater_density = 1e300\n", "fish", "mercury"),
            ("[fish.hydro]\nc_d = 1e300\n", "fish", "hydro.c_d"),
            // a section overflowing its element: was refused as `gait.preset`
            (
                "[fish]\nsegments = [{ kind = \"actuator\", length = 0.2, elements = 4, youngs_modulus = 1e6, density = 1000.0, section = { shape = \"circle\", diameter = 1e300 } }]\n",
                "fish",
                "segments[0]",
            ),
        ] {
            let e = err(text);
            assert!(
                e.contains("x.toml") && e.contains(&format!("field `{key}`")) && e.contains(what),
                "{text}: {e}"
            );
        }
        // Values with a meaning stay accepted: a stronger-than-nominal actuator within the
        // bounds, noiseless process noise, an alarm at the lower bound, a phase of a million turns.
        for ok in [
            "[[health]]\nactuator = 1\ntime = 0.5\nvalue = 1.2\n",
            "[filter]\nq_position_sd = 0.0\nq_rate_sd = 0.0\n",
            "[alarm]\nthreshold = 0.0\n",
            "[fish.hydro]\nc_d = 0.5\n",
            "[fish]\nhydro = { c_d = 0.5 }\n",
            "[gait]\nwaveform = { shape = \"square\", rise_s = 0.05 }\nphase = [6e6, 0.0, 0.0, 0.0, -6e6]\n",
            // a static bend (no wave, an offset torque), and a ramp within the run
            "[gait]\npreset = \"turn-low\"\nc_a = 0.0\nomega = 0.0\n",
            "[gait]\nramp_s = 9.9\n",
            "[filter]\nreset_modes_below_hz = 50.0\n",
            "[filter]\nsigma = \"merwe\"\nalpha = 1e-4\n",
            "[fish]\nname = \"my eel\"\nsegments = [{ kind = \"actuator\", length = 0.2, elements = 4, youngs_modulus = 1e6, density = 1000.0, section = { shape = \"circle\", diameter = 0.05 } }]\n",
            "[fish.hydro]\nwater_density = 13534.0\nc_d = 2.0\n",
        ] {
            Scenario::from_toml(ok, "x.toml").expect(ok);
        }
    }

    #[test]
    fn bad_inputs_name_the_field() {
        // Found by the sweep of 2026-12-23: each was accepted and silently ignored in part.
        let e = err("[filter]\nhealth_bounds = [0.0, 1.5, 0.2]\n");
        assert!(
            e.contains("filter.health_bounds") && e.contains("3 values"),
            "{e}"
        );
        let e = err("[filter]\nhealth_bounds = [0.5]\n");
        assert!(e.contains("filter.health_bounds"), "{e}");
        for (text, key) in [
            ("sigma = \"paper\"\nkappa = 3.0", "filter.kappa"),
            ("alpha = 0.5", "filter.alpha"),
            ("sigma = \"merwe\"\nn_sigma = 3.0", "filter.n_sigma"),
            ("sigma = \"julier\"\nbeta = 2.0", "filter.beta"),
            ("sigma = \"simplex\"\nn_sigma = 3.0", "filter.n_sigma"),
            (
                "sigma = \"paired-simplex\"\nn_sigma = 3.0",
                "filter.n_sigma",
            ),
            ("sigma = \"health-first\"\nalpha = 0.5", "filter.alpha"),
        ] {
            let e = err(&format!("[filter]\n{text}\n"));
            assert!(e.contains(key) && e.contains("no effect"), "{text}: {e}");
        }
        let e = err("[filter]\nsigma = \"simplex\"\nkappa = 1.0\n");
        assert!(e.contains("takes no scaling key"), "{e}");
        for ok in [
            "sigma = \"merwe\"\nalpha = 0.3\nbeta = 2.0\nkappa = 0.0",
            "sigma = \"julier\"\nkappa = 1.0",
            "n_sigma = 6.0",
            "sigma = \"simplex\"",
            "sigma = \"paired-simplex\"",
            "sigma = \"health-first\"",
        ] {
            Scenario::from_toml(&format!("[filter]\n{ok}\n"), "x.toml").expect(ok);
        }
        // The two health-first sets resolve to the filter's scheme with the fish's actuators
        // (or every coordinate) as pairs.
        for (kind, pairs) in [("paired-simplex", 5), ("health-first", 1000)] {
            let sc = Scenario::from_toml(&format!("[filter]\nsigma = \"{kind}\"\n"), "x.toml")
                .expect(kind);
            let n = 1000;
            assert_eq!(
                sc.filter.sigma_scheme(n, 5),
                reach_filter::SigmaScheme::PairedSimplex { pairs },
                "{kind}"
            );
        }
        let e = err("[[health]]\nactuator = 1\ntime = 0.1\nvalue = 0.0\n\
             [[health]]\nactuator = 1\ntime = 0.1\nvalue = 0.5\n");
        assert!(e.contains("health[1]") && e.contains("health[0]"), "{e}");
        let e = err("[[sensors]]\nkind = \"imu\"\nactuators = [1]\ncovariance = [1e-4]\n");
        assert!(e.contains("an IMU has 3 components"), "{e}");
        let e = err("[run]\nduratoin = 3\n");
        assert!(e.contains("x.toml") && e.contains("duratoin"), "{e}");
        let e = err("[run]\nduration = -1\n");
        assert!(e.contains("run.duration") && e.contains("-1"), "{e}");
        let e = err("[[sensors]]\nkind = \"bend\"\nactuators = [6]\n");
        assert!(e.contains("sensors[0].actuators") && e.contains('6'), "{e}");
        let e = err("[consistency]\nwindow = 0\n");
        assert!(
            e.contains("x.toml") && e.contains("consistency.window"),
            "{e}"
        );
        let e = err("[consistency]\nalpha = 1.5\n");
        assert!(e.contains("consistency.alpha") && e.contains("1.5"), "{e}");
        let e = err("[[health]]\nactuator = 9\ntime = 1.0\nvalue = 0.0\n");
        assert!(e.contains("health[0].actuator"), "{e}");
        let e = err("[filter_model]\nelements_per_segment = 1000000000\n");
        assert!(e.contains("filter_model.elements_per_segment"), "{e}");
        let e = err("[filter_model]\nelements = [1, 2]\n");
        assert!(
            e.contains("filter_model.elements") && e.contains("5 segments"),
            "{e}"
        );
        let e = err("[truth]\nelements = [1, 1, 0, 1, 1]\n");
        assert!(e.contains("truth.elements[2]"), "{e}");
        let e = err("[truth]\nelements = [1, 1, 1, 1, 1]\nelements_per_segment = 2\n");
        assert!(e.contains("not both"), "{e}");
        let e = err("[filter]\nreset_modes_below_hz = -1\n");
        assert!(e.contains("filter.reset_modes_below_hz"), "{e}");
        let e = err("[run]\nduration = 1e300\ndt = 1e-300\n");
        assert!(e.contains("run.duration") && e.contains("steps"), "{e}");
        let e = err("[alarm]\nalpha = 0\n");
        assert!(e.contains("x.toml") && e.contains("alarm.alpha"), "{e}");
        let e = err("[alarm]\nthreshhold = 0.5\n");
        assert!(e.contains("threshhold"), "{e}");
        let e = err("[filter_model]\nsafety = 1.5\n");
        assert!(
            e.contains("filter_model.safety") && e.contains("1.5"),
            "{e}"
        );
        let e = err("[truth]\nsafety = 0\n");
        assert!(e.contains("truth.safety"), "{e}");
        let e = err("[divergence]\nnis_updates = 0\n");
        assert!(e.contains("divergence.nis_updates"), "{e}");
        let e = err("[filter_model]\nelements_per_segment = 1000\n");
        assert!(
            e.contains("filter_model") && e.contains("5000 elements"),
            "{e}"
        );
        let e = err("[consistency]\nwindow = 100000000000\n");
        assert!(
            e.contains("consistency.window") && e.contains("at most"),
            "{e}"
        );
        let e = err("[health_change]\nwindow = 100000000000\n");
        assert!(
            e.contains("health_change.window") && e.contains("at most"),
            "{e}"
        );
        let e = err("[health_change]\nwindow = 0\n");
        assert!(e.contains("health_change.window"), "{e}");
        let e = err("[health_change]\nalpha = nan\n");
        assert!(e.contains("health_change.alpha"), "{e}");
        let e = err("[health_change]\nalpha = 0.7\n");
        assert!(e.contains("health_change.alpha"), "{e}");
        let e = err("[health_change]\nwindw = 5\n");
        assert!(e.contains("windw"), "{e}");
        // Left out, the detector is off; given with only `enabled`, it takes the defaults.
        let off = Scenario::from_toml("[run]\nname = \"x\"\n", "t").unwrap();
        assert_eq!(off.estimator_config().change, ChangeSettings::default());
        let on = Scenario::from_toml("[health_change]\nenabled = true\n", "t").unwrap();
        let c = on.estimator_config().change;
        assert!(c.enabled);
        assert_eq!((c.window, c.alpha), (5, 1e-3));
        let both = Scenario::from_toml("[health_change]\nresponse = \"health-and-body\"\n", "t")
            .unwrap()
            .estimator_config()
            .change;
        assert_eq!(both.response, reach::change::ChangeResponse::HealthAndBody);
        let e = err("[health_change]\nresponse = \"body\"\n");
        assert!(
            e.contains("response") && e.contains("health-and-body"),
            "{e}"
        );
        let e = err("[filter]\nmodal_sigma_points = true\n");
        assert!(
            e.contains("filter.modal_sigma_points") && e.contains("reset_modes_below_hz"),
            "{e}"
        );
    }
}
