//! The scenario file as TOML spells it: one optional section type per table, unknown keys
//! refused, plus the checks that need the document itself (which tables exist, integers TOML
//! cannot hold). [`super::Scenario::resolve`] turns it into a [`super::Scenario`].

use assrsim::{HealthEvent, SensorKind, Waveform};
pub use reach::config::SigmaKind;

use crate::sections::{AlarmSection, ChangeSection, DivergenceSection, HealthNoiseSection};
use serde::{Deserialize, Serialize};

use super::{DEFAULT_SCENARIO, ScenarioError};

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
    /// ([`default_filter_end_mass`](super::default_filter_end_mass)).
    pub end_mass: Option<String>,
    /// `[filter_model]` only: the filter model's stiffness-proportional material damping beta
    /// ([`assrsim::FishDesign::structural_damping`]), in [0, [`assrsim::MAX_STRUCTURAL_DAMPING`]].
    /// Left out: the fish's, raised when the filter sees positions only
    /// ([`default_filter_damping`](super::default_filter_damping)). Units: s.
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
pub(super) fn check_tables(doc: &toml::Table) -> Result<(), (String, String)> {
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
pub(super) fn default_file() -> &'static ScenarioFile {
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
pub(super) fn integer_beyond_toml(
    text: &str,
    source: &str,
    e: &toml::de::Error,
) -> Option<ScenarioError> {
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
