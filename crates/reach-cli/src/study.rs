//! The paper's studies (`docs/design/experiment.md`, "Studies"): which sensor type, how many sensors and
//! where, which gait, how consistent — as deterministic sets of runs that can be sharded across
//! machines, resumed after an interruption, and merged.
//!
//! A study directory holds `study.json` (what was planned), `runs/<id>.csv` (one finished run
//! each, written atomically, so a resumed study skips what is done) and, once every run is
//! present, `runs.csv`, `summary.md`, `timing.md` and the figures.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use assrsim::{Gait, HealthEvent, Sensor, SensorKind};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::output::{OutputError, plot, write_atomic};
use crate::run::{self, RunOptions, derive_seed};
use crate::scenario::Scenario;
use reach::metrics::Rating;

/// A study failure.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// Writing or reading a study file failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A run failed.
    #[error("run {id}: {source}")]
    Run {
        /// Run id.
        id: String,
        /// Underlying failure.
        source: run::RunError,
    },
    /// A study directory is inconsistent (missing `study.json`, different plans, bad row).
    #[error("{path}: {message}")]
    Invalid {
        /// The offending file or directory.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// A planned run's configuration is refused (checked before anything is written).
    #[error("run {id}: {source}")]
    Config {
        /// Run id.
        id: String,
        /// What is wrong.
        source: reach::ConfigError,
    },
    /// The Cramér–Rao bound of the placements could not be computed.
    #[error("the placements' health bound: {0}")]
    Bound(#[from] reach::observability::ObservabilityError),
}

/// Which study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "study")]
pub enum StudyKind {
    /// GPS, IMU and bend sensor (one on every actuator), each actuator failing in turn.
    Sensors,
    /// Every placement of 1..4 sensors of one kind, each actuator failing in turn.
    Placement {
        /// `imu` or `bend`.
        sensor: SensorKind,
    },
    /// Three gaits, bend sensors on all actuators, five seeds each.
    Gaits,
    /// Windowed NIS against its bounds for each sensor type.
    Consistency,
}

impl StudyKind {
    /// Short name used in `runs.csv` and file names.
    pub fn name(&self) -> String {
        match self {
            StudyKind::Sensors => "sensors".into(),
            StudyKind::Placement { sensor } => format!("placement-{}", sensor_name(*sensor)),
            StudyKind::Gaits => "gaits".into(),
            StudyKind::Consistency => "consistency".into(),
        }
    }

    fn keeps_series(&self) -> bool {
        !matches!(self, StudyKind::Placement { .. })
    }
}

/// `gps`, `imu` or `bend`.
pub fn sensor_name(k: SensorKind) -> &'static str {
    match k {
        SensorKind::Gps => "gps",
        SensorKind::Imu => "imu",
        SensorKind::Bend => "bend",
    }
}

/// One planned run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Position in the plan (fixes the output order and the shard).
    pub index: usize,
    /// Stable identifier, also the per-run file name.
    pub id: String,
    /// Study name.
    pub study: String,
    /// Sensor type.
    pub sensor: String,
    /// Placement like `S245` (empty for GPS).
    pub placement: String,
    /// Gait preset name.
    pub gait: String,
    /// 1-based failed actuator.
    pub failed_actuator: usize,
    /// Seed of this run (derived from the base seed and the run index).
    pub seed: u64,
    /// Cramér–Rao bound on the failed actuator's health sd from this run's sensors, over the
    /// window from the failure to the end, linearised at the failed health (placement study only).
    /// Units: 1.
    pub health_bound: Option<f64>,
    /// The scenario to run.
    pub scenario: Scenario,
}

/// One finished run, a row of `runs.csv`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunRow {
    /// Study name.
    pub study: String,
    /// Sensor type.
    pub sensor: String,
    /// Placement like `S245`.
    pub placement: String,
    /// Gait preset.
    pub gait: String,
    /// Failed actuator like `A3`.
    pub failed_actuator: String,
    /// Seed of the run.
    pub seed: u64,
    /// Rise time of the failed actuator (empty: never within 0.1). Units: s.
    pub rise_time_s: Option<f64>,
    /// Settling time of the failed actuator. Units: s.
    pub settling_time_s: Option<f64>,
    /// RMS error over the last second, all actuators. Units: 1.
    pub rms: f64,
    /// Rating.
    pub rating: String,
    /// Fraction of updates with the windowed NIS inside its bounds.
    pub consistency_fraction: f64,
    /// The filter's health sd of the failed actuator at the last sample. Units: 1.
    pub final_health_sd: f64,
    /// Cramér–Rao bound on that sd from the run's sensors (placement study only; see
    /// [`RunSpec::health_bound`]). Units: 1.
    pub health_bound: Option<f64>,
    /// Real-time factor of the filter (wall-clock dependent; everything else is deterministic).
    pub rtf: f64,
}

/// Placement label: `S245` for sensors on A2, A4, A5; on a fish of 10 or more actuators the
/// numbers are separated (`S1.2.13`), since run together A1, A2, A13 and A12, A13 would both
/// be `S1213`, and the tables and figures, which group runs by label, would merge them.
pub fn placement_label(actuators: &[usize], n_actuators: usize) -> String {
    let sep = if n_actuators >= 10 { "." } else { "" };
    let numbers: Vec<String> = actuators.iter().map(|a| a.to_string()).collect();
    format!("S{}", numbers.join(sep))
}

/// Every subset of 1..=n of size k, in lexicographic order.
pub fn combinations(n: usize, k: usize) -> Vec<Vec<usize>> {
    fn rec(start: usize, n: usize, k: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for a in start..=n {
            cur.push(a);
            rec(a + 1, n, k, cur, out);
            cur.pop();
        }
    }
    let mut out = Vec::new();
    rec(1, n, k, &mut Vec::new(), &mut out);
    out
}

/// The noise of a `kind` sensor in the base scenario: its truth covariance and its filter R,
/// from the base's first sensor of that kind (a tuned preset such as
/// `fixtures/scenarios/tuned/imu-linear.toml` sets R per sensor type), or the kind's default for
/// both when the base has none.
pub(crate) fn base_noise(base: &Scenario, kind: SensorKind) -> (Vec<f64>, Vec<f64>) {
    base.sensors
        .iter()
        .zip(&base.filter_covariance)
        .find(|(s, _)| s.kind == kind)
        .map(|(s, r)| (s.covariance.clone(), r.clone()))
        .unwrap_or_else(|| {
            let c = Sensor::default_covariance(kind);
            (c.clone(), c)
        })
}

/// `kind` sensors on `actuators`, with the base scenario's noise for that kind.
fn place_sensors(sc: &mut Scenario, base: &Scenario, kind: SensorKind, actuators: &[usize]) {
    let (covariance, r) = base_noise(base, kind);
    let make = |a: Option<usize>| Sensor {
        kind,
        actuator: a,
        covariance: covariance.clone(),
        rate_hz: None,
    };
    let sensors: Vec<Sensor> = match kind {
        SensorKind::Gps => vec![make(None)],
        _ => actuators.iter().map(|&a| make(Some(a))).collect(),
    };
    let n = sensors.len();
    sc.set_sensors(sensors);
    sc.filter_covariance = vec![r; n];
}

/// The study-level form of [`Scenario::imu_resolution_warning`]: one line if any planned run
/// puts an IMU on a filter-model segment too coarse to predict its acceleration (a resolution
/// given by `--filter-elements` or `[filter_model]`; a left-out one follows the sensor type).
/// Said once, not per run: a placement study would repeat it 150 times.
pub fn resolution_warnings(kind: StudyKind, specs: &[RunSpec]) -> Vec<String> {
    let coarse = specs
        .iter()
        .filter(|s| s.scenario.imu_resolution_warning().is_some())
        .count();
    if coarse == 0 {
        return Vec::new();
    }
    vec![format!(
        "warning: study {}: {coarse} of its {} runs put an IMU on a filter-model segment of fewer than {} elements, which cannot predict the acceleration it reads; leave out --filter-elements and `[filter_model] elements_per_segment` (each sensor type then gets the cheapest resolution it needs) or give at least {}",
        kind.name(),
        specs.len(),
        crate::scenario::IMU_FILTER_ELEMENTS,
        crate::scenario::IMU_FILTER_ELEMENTS,
    )]
}

/// The most runs a placement study plans: 14 196 are a fish of 13 actuators. Each planned run
/// holds its scenario and is checked before the first run starts (7 s for the 9 516 runs of
/// a 12-actuator fish, without output; a 16-actuator fish's 40 256 had not started in 25 s).
pub const MAX_PLACEMENT_RUNS: usize = 15_000;

/// `n` choose `k`, exact (every intermediate product is a binomial times at most `n`).
fn binomial(n: usize, k: usize) -> u128 {
    (0..k as u128).fold(1, |c, i| c * (n as u128 - i) / (i + 1))
}

/// When every run's actuator fails: the base scenario's first health event, else at 1 s.
pub fn failure_time(base: &Scenario) -> f64 {
    base.health.events.first().map_or(1.0, |e| e.time)
}

/// Build the plan of a study from a base scenario (fish, duration, filter settings, seed and
/// failure time are taken from it; a study's own variables replace its sensors, gait and health).
/// The placed sensors keep the base's noise for their type (truth covariance and filter R of its
/// first sensor of that type; the type's default when it has none), so a study on a tuned
/// preset runs with the preset's Q and R.
pub fn plan(kind: StudyKind, base: &Scenario) -> Result<Vec<RunSpec>, StudyError> {
    plan_runs(kind, base, true)
}

/// [`plan`], with the placement study's health bounds only when `bounds` (they take filter-free
/// simulations; a merge checking its run files by their plan needs the runs alone).
fn plan_runs(kind: StudyKind, base: &Scenario, bounds: bool) -> Result<Vec<RunSpec>, StudyError> {
    let n = base.n_actuators();
    let fail_time = failure_time(base);
    let all: Vec<usize> = (1..=n).collect();
    // (sensor kind, actuators, gait, failed actuator, seed slot)
    let mut cases: Vec<(SensorKind, Vec<usize>, String, usize, usize)> = Vec::new();
    match kind {
        StudyKind::Sensors => {
            for s in [SensorKind::Gps, SensorKind::Imu, SensorKind::Bend] {
                for f in 1..=n {
                    cases.push((s, all.clone(), "linear".into(), f, 0));
                }
            }
        }
        StudyKind::Placement { sensor } => {
            if sensor == SensorKind::Gps {
                return Err(StudyError::Usage(
                    "the placement study takes --sensor imu or --sensor bend (a GPS has no placement)".into(),
                ));
            }
            // Counted before any is built: a fish of 40 actuators has 4 million such runs,
            // which the plan spent hours and gigabytes on without a word.
            let runs: u128 = (1..=n.min(4)).map(|k| binomial(n, k) * n as u128).sum();
            if runs > MAX_PLACEMENT_RUNS as u128 {
                return Err(StudyError::Usage(format!(
                    "the placement study of the scenario's fish, of {n} actuators, is {runs} \
                     runs (every placement of 1 to 4 sensors, each actuator failing in turn), \
                     beyond the {MAX_PLACEMENT_RUNS} a study plans (13 actuators at most); \
                     `reach observability --placements S1.2,...` bounds chosen placements \
                     without a filter run"
                )));
            }
            // Up to four sensors, and on a fish of four actuators or fewer up to one on each:
            // a 1-actuator fish still has its one placement (an empty plan wrote empty tables).
            for k in 1..=n.min(4) {
                for p in combinations(n, k) {
                    for f in 1..=n {
                        cases.push((sensor, p.clone(), "linear".into(), f, 0));
                    }
                }
            }
        }
        StudyKind::Gaits => {
            for g in ["linear", "turn-low", "turn-high"] {
                for slot in 0..5 {
                    cases.push((SensorKind::Bend, all.clone(), g.into(), 1, slot));
                }
            }
        }
        StudyKind::Consistency => {
            for s in [SensorKind::Gps, SensorKind::Imu, SensorKind::Bend] {
                cases.push((s, all.clone(), "linear".into(), 1, 0));
            }
        }
    }
    let study = kind.name();
    // One set of 2 n simulations per failed actuator, each linearised at its failed health.
    let bounds: Vec<(usize, Vec<usize>, f64)> = match kind {
        StudyKind::Placement { sensor } if bounds => {
            let placements = dedup(cases.iter().map(|c| c.1.clone()));
            let mut out = Vec::new();
            for failed in dedup(cases.iter().map(|c| c.3)) {
                let b = crate::observability::placement_bounds(
                    base,
                    sensor,
                    &placements,
                    failed,
                    fail_time,
                )?;
                out.extend(
                    placements
                        .iter()
                        .cloned()
                        .zip(b)
                        .map(|(p, b)| (failed, p, b)),
                );
            }
            out
        }
        _ => Vec::new(),
    };
    let bound_of = |acts: &[usize], failed: usize| -> Option<f64> {
        bounds
            .iter()
            .find(|(f, p, _)| *f == failed && p.as_slice() == acts)
            .map(|(_, _, b)| *b)
    };
    cases
        .into_iter()
        .enumerate()
        .map(|(index, (sensor, acts, gait_name, failed, slot))| {
            let mut sc = base.clone();
            place_sensors(&mut sc, base, sensor, &acts);
            sc.gait = Gait::preset(&gait_name, &sc.truth_design)
                .map_err(|e| StudyError::Usage(format!("gait {gait_name}: {e}")))?;
            sc.health.events = vec![HealthEvent {
                actuator: failed,
                time: fail_time,
                value: 0.0,
                ramp_s: 0.0,
            }];
            // Runs already run in parallel with each other: keep each filter single-threaded.
            sc.filter.parallel = false;
            // Seeds depend on the case, not on its position, except for the gait study's
            // repeated runs, which differ by slot.
            let seed = derive_seed(base.seed, &format!("{study}/{index}/{slot}"));
            sc.seed = seed;
            let placement = if sensor == SensorKind::Gps {
                String::new()
            } else {
                placement_label(&acts, n)
            };
            let sname = sensor_name(sensor).to_string();
            let id = match kind {
                StudyKind::Gaits => format!("{index:04}-{gait_name}-seed{slot}"),
                _ => format!("{index:04}-{sname}-{placement}-A{failed}"),
            }
            .replace("--", "-");
            sc.name = format!("{study}/{id}");
            Ok(RunSpec {
                index,
                id,
                study: study.clone(),
                sensor: sname,
                placement,
                gait: gait_name,
                failed_actuator: failed,
                seed,
                health_bound: bound_of(&acts, failed),
                scenario: sc,
            })
        })
        .collect()
}

/// A shard `I/N`: this invocation runs the plan entries whose index is I-1 modulo N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard takes I/N (e.g. 2/8), got `{s}`"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("--shard: bad shard number `{i}`"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("--shard: bad shard count `{n}`"))?;
        if count == 0 || index == 0 || index > count {
            return Err(format!("--shard {s}: need 1 <= I <= N"));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Whether this shard runs plan entry `index`.
    pub fn runs(&self, index: usize) -> bool {
        index % self.count == self.index - 1
    }
}

/// The planned study, recorded as `study.json` so `merge` can check and finish it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StudyManifest {
    /// Which study.
    pub kind: StudyKind,
    /// Base scenario TOML.
    pub scenario: String,
    /// Where the base scenario came from.
    pub scenario_source: String,
    /// Run length actually used (after command-line overrides). Units: s.
    pub duration: f64,
    /// Filter-model element count per segment of the base scenario.
    pub filter_elements: Vec<usize>,
    /// Filter-model resolution each sensor type's runs used (elements per segment, as
    /// [`Scenario::filter_resolution`] states it): a default resolution follows the sensor
    /// type ([`crate::scenario::default_filter_elements`]).
    #[serde(default)]
    pub filter_resolution: std::collections::BTreeMap<String, String>,
    /// Run ids in plan order.
    pub runs: Vec<String>,
    /// The build that planned the study ([`crate::BUILD`]); empty in a `study.json` written
    /// before builds were recorded. Shards and resumed runs must come from the same build.
    #[serde(default)]
    pub reach_build: String,
}

impl StudyManifest {
    /// Whether `other` plans the same study: every field but `scenario_source`, which only
    /// says where the scenario was read from. Compared whole, the same file given as `x.toml`
    /// and `./x.toml`, or a copy at another path on another machine, was refused as "a
    /// different study" on resume and in `study merge`.
    pub fn same_study(&self, other: &StudyManifest) -> bool {
        // Destructured, so that a field added to the manifest is compared here too.
        let StudyManifest {
            kind,
            scenario,
            scenario_source: _,
            duration,
            filter_elements,
            filter_resolution,
            runs,
            reach_build,
        } = self;
        *kind == other.kind
            && same_scenario(scenario, &other.scenario)
            && *duration == other.duration
            && *filter_elements == other.filter_elements
            && *filter_resolution == other.filter_resolution
            && *runs == other.runs
            && *reach_build == other.reach_build
    }

    /// The build that planned it, for a message.
    pub fn build_name(&self) -> String {
        if self.reach_build.is_empty() {
            "a build of reach that did not record itself".to_string()
        } else {
            format!("reach {}", self.reach_build)
        }
    }
}

/// Whether two scenario texts are the same TOML document: the same file saved with CRLF line
/// ends, a trailing blank line or another comment plans the same runs, and compared as text it
/// was "a different study" on resume and in `study merge`.
fn same_scenario(a: &str, b: &str) -> bool {
    a == b
        || matches!(
            (toml::from_str::<toml::Table>(a), toml::from_str::<toml::Table>(b)),
            (Ok(x), Ok(y)) if x == y
        )
}

fn runs_dir(dir: &Path) -> PathBuf {
    dir.join("runs")
}

fn io_err(path: &Path, source: std::io::Error) -> StudyError {
    StudyError::Output(OutputError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn csv_opt(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite())
        .map_or(String::new(), |x| format!("{x}"))
}

const RUNS_HEADER: &str = "study,sensor,placement,gait,failed_actuator,seed,rise_time_s,settling_time_s,rms,rating,consistency_fraction,final_health_sd,health_bound,rtf";

fn row_line(r: &RunRow) -> String {
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        r.study,
        r.sensor,
        r.placement,
        r.gait,
        r.failed_actuator,
        r.seed,
        csv_opt(r.rise_time_s),
        csv_opt(r.settling_time_s),
        csv_opt(Some(r.rms)),
        r.rating,
        csv_opt(Some(r.consistency_fraction)),
        csv_opt(Some(r.final_health_sd)),
        r.health_bound.map_or(String::new(), |b| format!("{b}")),
        csv_opt(Some(r.rtf)),
    )
}

fn parse_row(path: &Path, text: &str) -> Result<RunRow, StudyError> {
    let bad = |m: String| StudyError::Invalid {
        path: path.to_path_buf(),
        message: m,
    };
    let mut lines = without_bom(text).lines();
    if lines.next() != Some(RUNS_HEADER) {
        return Err(bad("header differs from the runs.csv header".into()));
    }
    let line = lines.next().ok_or_else(|| bad("no data row".into()))?;
    let f: Vec<&str> = line.split(',').collect();
    if f.len() != 14 {
        return Err(bad(format!("line 2: expected 14 fields, got {}", f.len())));
    }
    // A run never writes a non-finite number (an empty cell instead, see `csv_opt`), except an
    // infinite health bound (a placement that cannot see the actuator): `NaN` or `inf` elsewhere
    // was an edit, and went into the tables and figures as such.
    let num_of = |i: usize, name: &str, infinite: bool| -> Result<f64, StudyError> {
        match f[i].parse::<f64>() {
            Ok(v) if v.is_finite() || (infinite && v == f64::INFINITY) => Ok(v),
            Ok(_) => Err(bad(format!(
                "line 2, column {name}: `{}` is not a finite number (a run writes none)",
                f[i]
            ))),
            Err(_) => Err(bad(format!(
                "line 2, column {name}: not a number: `{}`",
                f[i]
            ))),
        }
    };
    let num = |i: usize, name: &str| num_of(i, name, false);
    let opt = |i: usize, name: &str| -> Result<Option<f64>, StudyError> {
        if f[i].is_empty() {
            Ok(None)
        } else {
            num_of(i, name, name == "health_bound").map(Some)
        }
    };
    // One run, one row: a second one (two run files joined) went unread.
    if let Some((k, _)) = lines.enumerate().find(|(_, l)| !l.trim().is_empty()) {
        return Err(bad(format!(
            "line {}: a run file holds one data row, this one more",
            k + 3
        )));
    }
    let ratings = [
        Rating::Excellent,
        Rating::Good,
        Rating::Acceptable,
        Rating::Poor,
    ]
    .map(Rating::as_str);
    if !ratings.contains(&f[9]) {
        return Err(bad(format!(
            "line 2, column rating: `{}` is none of {}",
            f[9],
            ratings.join(", ")
        )));
    }
    Ok(RunRow {
        study: f[0].into(),
        sensor: f[1].into(),
        placement: f[2].into(),
        gait: f[3].into(),
        failed_actuator: f[4].into(),
        seed: f[5]
            .parse()
            .map_err(|_| bad(format!("line 2, column seed: `{}`", f[5])))?,
        rise_time_s: opt(6, "rise_time_s")?,
        settling_time_s: opt(7, "settling_time_s")?,
        rms: num(8, "rms")?,
        rating: f[9].into(),
        consistency_fraction: num(10, "consistency_fraction")?,
        final_health_sd: num(11, "final_health_sd")?,
        health_bound: opt(12, "health_bound")?,
        rtf: num(13, "rtf")?,
    })
}

/// Series kept for a study's figures: t, estimate and truth of the failed actuator, windowed NIS
/// and its bounds.
struct Series {
    t: Vec<f64>,
    est: Vec<f64>,
    truth: Vec<f64>,
    mean: Vec<Option<f64>>,
    lower: Vec<Option<f64>>,
    upper: Vec<Option<f64>>,
}

const SERIES_HEADER: &str = "t,health_hat,health_true,nis_window_mean,nis_lower,nis_upper";

fn read_series(path: &Path) -> Result<Series, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    parse_series(path, &text, None)
}

/// `rows`, when known, is the number of samples the run writes (`execute`: one per step from
/// t = 0): a series cut at a line boundary reads row by row, and with its header alone the run
/// was drawn as no curve at all.
fn parse_series(path: &Path, text: &str, rows: Option<usize>) -> Result<Series, StudyError> {
    let text = without_bom(text);
    if text.lines().next() != Some(SERIES_HEADER) {
        return Err(StudyError::Invalid {
            path: path.to_path_buf(),
            message: format!("header differs from the series header `{SERIES_HEADER}`"),
        });
    }
    let mut s = Series {
        t: vec![],
        est: vec![],
        truth: vec![],
        mean: vec![],
        lower: vec![],
        upper: vec![],
    };
    for (ln, line) in text.lines().enumerate().skip(1) {
        // Blank lines (an editor's final newline) are skipped, as in a run file.
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let bad = || StudyError::Invalid {
            path: path.to_path_buf(),
            message: format!("line {}: malformed series row", ln + 1),
        };
        if f.len() != 6 {
            return Err(bad());
        }
        // A run writes finite numbers only (`execute`): `NaN` went into the figures as a gap.
        let p = |x: &str| {
            x.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(bad)
        };
        let o = |x: &str| {
            if x.is_empty() {
                Ok(None)
            } else {
                p(x).map(Some)
            }
        };
        s.t.push(p(f[0])?);
        s.est.push(p(f[1])?);
        s.truth.push(p(f[2])?);
        s.mean.push(o(f[3])?);
        s.lower.push(o(f[4])?);
        s.upper.push(o(f[5])?);
    }
    if let Some(rows) = rows
        && s.t.len() != rows
    {
        return Err(StudyError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "holds {} samples, the run writes {rows} (one per step from t = 0): cut short \
                 or joined",
                s.t.len()
            ),
        });
    }
    Ok(s)
}

/// Run one planned run and write its files.
fn execute(spec: &RunSpec, dir: &Path, keep_series: bool) -> Result<(), StudyError> {
    let rec =
        run::run(&spec.scenario, &RunOptions::default()).map_err(|source| StudyError::Run {
            id: spec.id.clone(),
            source,
        })?;
    let m = rec.metrics.as_ref().expect("a filter run has metrics");
    let a = &m.actuators[spec.failed_actuator - 1];
    let c = rec.counters.as_ref().expect("a filter run has counters");
    let rating =
        Rating::from(Some(a.rise_time_s), m.rms).with_skipped_steps(c.skipped_steps, c.steps);
    let row = RunRow {
        study: spec.study.clone(),
        sensor: spec.sensor.clone(),
        placement: spec.placement.clone(),
        gait: spec.gait.clone(),
        failed_actuator: format!("A{}", spec.failed_actuator),
        seed: spec.seed,
        rise_time_s: a.rise_time_s,
        settling_time_s: a.settling_time_s,
        rms: m.rms,
        rating: rating.as_str().into(),
        consistency_fraction: m.consistency_fraction,
        final_health_sd: rec
            .estimate
            .last()
            .map_or(f64::NAN, |e| e.sd[spec.failed_actuator - 1]),
        health_bound: spec.health_bound,
        rtf: m.rtf,
    };
    if keep_series {
        let i = spec.failed_actuator - 1;
        let mut text = String::from(SERIES_HEADER);
        text.push('\n');
        for (k, &t) in rec.t.iter().enumerate() {
            let e = &rec.estimate[k];
            writeln!(
                text,
                "{},{},{},{},{},{}",
                t,
                e.health[i],
                rec.truth[k].health[i],
                csv_opt(e.window_mean),
                csv_opt(e.lower),
                csv_opt(e.upper)
            )
            .expect("writing to a String");
        }
        write_atomic(
            runs_dir(dir).join(format!("{}.series.csv", spec.id)),
            text.as_bytes(),
        )?;
    }
    // The row file goes last: its presence marks the run as done.
    let text = format!("{RUNS_HEADER}\n{}\n", row_line(&row));
    write_atomic(
        runs_dir(dir).join(format!("{}.csv", spec.id)),
        text.as_bytes(),
    )?;
    Ok(())
}

/// Options of `reach study`.
#[derive(Clone, Copy)]
pub struct StudyOptions<'a> {
    /// Parallel runs.
    pub jobs: usize,
    /// Shard of the plan to run (None: all).
    pub shard: Option<Shard>,
    /// Called after each finished run with (done, total), for a progress bar.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    /// Called once per warning about the plan (before any run), for stderr: the same
    /// warnings `simulate` gives for one scenario, said once for the study.
    pub warn: Option<&'a dyn Fn(&str)>,
}

/// What a `reach study` invocation did.
#[derive(Debug, Clone)]
pub struct StudyReport {
    /// Runs in the whole plan.
    pub planned: usize,
    /// Runs this invocation executed.
    pub executed: usize,
    /// Runs skipped because their result was already present (resume).
    pub skipped: usize,
    /// Whether every run is now present and the tables and figures were written.
    pub finalized: bool,
    /// Wall-clock time of this invocation. Units: s.
    pub wall_s: f64,
}

fn write_manifest(dir: &Path, manifest: &StudyManifest) -> Result<(), StudyError> {
    let path = dir.join("study.json");
    if path.exists() {
        let old = read_manifest(dir)?;
        if old.reach_build != manifest.reach_build {
            return Err(other_build(dir, &old, manifest));
        }
        if !old.same_study(manifest) {
            return Err(different_study(dir));
        }
        return Ok(());
    }
    let text = serde_json::to_string_pretty(manifest).expect("serialisable");
    write_atomic(&path, format!("{text}\n").as_bytes())?;
    Ok(())
}

fn different_study(dir: &Path) -> StudyError {
    StudyError::Invalid {
        path: dir.join("study.json"),
        message:
            "this directory holds a different study (kind, scenario or plan); use another --out"
                .into(),
    }
}

/// A study directory whose `study.json` another build planned (`old`), resumed by this one.
fn other_build(dir: &Path, old: &StudyManifest, this: &StudyManifest) -> StudyError {
    StudyError::Invalid {
        path: dir.join("study.json"),
        message: format!(
            "planned by {}, and this is {}: the runs of one study must come from one build \
             (finish it with that build, or start a new study in another --out)",
            old.build_name(),
            this.build_name()
        ),
    }
}

fn read_manifest(dir: &Path) -> Result<StudyManifest, StudyError> {
    // A file given as the directory fails to open `FILE/study.json` as "not a directory", an
    // I/O error of the machine's rather than the input's.
    if dir.exists() && !dir.is_dir() {
        return Err(no_study(dir));
    }
    let path = dir.join("study.json");
    // A FIFO there would block the read forever.
    if let Ok(m) = std::fs::metadata(&path)
        && !m.is_file()
    {
        return Err(not_a_regular_file(path, &m, "so it is no study manifest"));
    }
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(no_study(dir)),
        Err(e) => return Err(io_err(&path, e)),
    };
    serde_json::from_str(without_bom(&text)).map_err(|e| StudyError::Invalid {
        path,
        message: format!("not a study manifest: {e}"),
    })
}

/// `text` without a leading UTF-8 byte-order mark: an editor on Windows adds one on saving, as
/// it may CRLF line ends, which the study's files are read with too (the scenario, a trial log
/// and every other text input take both).
fn without_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Why `dir` is no study directory, pointing at the study directories inside it: `OUT` given
/// where `OUT/<study>` was meant is the likely slip.
fn no_study(dir: &Path) -> StudyError {
    let message = if !dir.exists() {
        "no such directory (give a study directory, one holding study.json)".to_string()
    } else if !dir.is_dir() {
        "not a directory (give a study directory, one holding study.json)".to_string()
    } else {
        let mut inside: Vec<String> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.join("study.json").is_file())
            .map(|p| p.display().to_string())
            .collect();
        inside.sort();
        if inside.is_empty() {
            "holds no study.json, so it is no study directory".to_string()
        } else {
            format!(
                "holds no study.json, so it is no study directory; the study directories in it: {} (give one of them)",
                inside.join(", ")
            )
        }
    };
    StudyError::Invalid {
        path: dir.to_path_buf(),
        message,
    }
}

/// Every file a study of `kind` with the runs `ids` reads back or writes into its directory:
/// the manifest, the tables, the figures and each run's files under `runs/` (with its id).
fn study_files(kind: StudyKind, ids: &[String]) -> Vec<(PathBuf, Option<&str>)> {
    let mut names: Vec<String> = ["study.json", "runs.csv", "summary.md", "timing.md"]
        .map(String::from)
        .to_vec();
    match kind {
        StudyKind::Sensors => {
            names.extend(["rms.svg".into(), "rise_time.svg".into()]);
            names.extend(["gps", "imu", "bend"].map(|s| format!("health_{s}.svg")));
        }
        StudyKind::Placement { sensor } => {
            names.push(format!("placement_{}.svg", sensor_name(sensor)));
        }
        StudyKind::Gaits => names.extend(["gaits_rms.svg".into(), "gaits_rise_time.svg".into()]),
        StudyKind::Consistency => {
            names.extend(["gps", "imu", "bend"].map(|s| format!("nis_{s}.svg")));
        }
    }
    let mut files: Vec<(PathBuf, Option<&str>)> =
        names.iter().map(|n| (PathBuf::from(n), None)).collect();
    for id in ids {
        for ext in ["csv", "series.csv"] {
            files.push((Path::new("runs").join(format!("{id}.{ext}")), Some(id)));
        }
    }
    files
}

/// Refuse, before anything is read or written, a study directory where one of the study's
/// files ([`study_files`]) is taken by something other than a regular file: a directory there
/// failed only once every run had run (writing the tables), a FIFO as `study.json` or a run
/// file hung the study reading it, and one as `summary.md` was silently replaced. A symbolic
/// link to a regular file is read and written through, as elsewhere.
fn check_study_files(dir: &Path, kind: StudyKind, ids: &[String]) -> Result<(), StudyError> {
    if !dir.is_dir() {
        return Ok(());
    }
    for (name, id) in study_files(kind, ids) {
        let path = dir.join(&name);
        if let Ok(m) = std::fs::metadata(&path)
            && !m.is_file()
        {
            let why = match id {
                Some(id) => format!("not a run file: remove it to run {id} again"),
                None => "where the study reads or writes its file of that name; remove it or \
                         use another --out"
                    .into(),
            };
            return Err(not_a_regular_file(path, &m, &why));
        }
    }
    Ok(())
}

/// `path` (metadata `m`) is no regular file; `why` says what that stops.
fn not_a_regular_file(path: PathBuf, m: &std::fs::Metadata, why: &str) -> StudyError {
    StudyError::Invalid {
        path,
        message: format!(
            "exists and is not a regular file ({}), {why}",
            if m.is_dir() {
                "a directory"
            } else {
                "a FIFO, device or socket"
            }
        ),
    }
}

/// A temporary of [`crate::output::atomic`] (`.NAME.tmp-PID-N`), never a result.
fn is_temporary(name: &std::ffi::OsStr) -> bool {
    let name = name.to_string_lossy();
    name.starts_with('.') && name.contains(".tmp-")
}

/// Check `dir` as the target of a study or merge before anything is written into it: the
/// manifest it already holds, if any. A directory with files but no `study.json` is refused,
/// so a study never mixes into (or leaves a `study.json` in) someone else's files; an empty
/// `runs/` and temporaries are what a study killed before its manifest leaves, and are allowed.
fn check_target(dir: &Path) -> Result<Option<StudyManifest>, StudyError> {
    match std::fs::metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_err(dir, e)),
        Ok(m) if !m.is_dir() => {
            return Err(StudyError::Invalid {
                path: dir.to_path_buf(),
                message: "exists and is not a directory".into(),
            });
        }
        Ok(_) => {}
    }
    let runs = runs_dir(dir);
    if runs.exists() && !runs.is_dir() {
        return Err(StudyError::Invalid {
            path: runs,
            message: "exists and is not a directory (a study keeps its runs there)".into(),
        });
    }
    if dir.join("study.json").exists() {
        return read_manifest(dir).map(Some);
    }
    let listing = |d: &Path| -> Result<Vec<PathBuf>, StudyError> {
        Ok(std::fs::read_dir(d)
            .map_err(|e| io_err(d, e))?
            .filter_map(|e| e.ok())
            .filter(|e| !is_temporary(&e.file_name()))
            .map(|e| e.path())
            .collect())
    };
    let mut foreign = listing(dir)?;
    if runs.is_dir() {
        foreign.retain(|p| p != &runs);
        foreign.extend(listing(&runs)?);
    }
    foreign.sort();
    if let Some(first) = foreign.first() {
        return Err(StudyError::Invalid {
            path: dir.to_path_buf(),
            message: format!(
                "holds files ({}{}) but no study.json, so it is no study directory; use another --out",
                first.display(),
                if foreign.len() > 1 { ", ..." } else { "" }
            ),
        });
    }
    Ok(None)
}

/// Remove the temporaries (`.NAME.tmp-PID-N`, see [`crate::output::atomic`]) that a killed
/// process left in `dir`. Only those of processes no longer running go (checked in `/proc`, so
/// nothing is removed where there is none): another shard may be writing into the same
/// directory. Best effort: a temporary that cannot be removed is harmless, never read.
fn remove_stale_temporaries(dir: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix('.')
            .and_then(|n| n.rsplit_once(".tmp-"))
            .and_then(|(_, tail)| tail.split_once('-'))
            .and_then(|(pid, n)| n.parse::<u64>().ok().and(pid.parse::<u32>().ok()))
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Check the result files of `spec` that `dir` already holds, as a resumed study would skip
/// them: a run file that does not read (truncated, edited, copied in part) or that holds another
/// run would otherwise count as done, and be refused only at the end, once every missing run had
/// been run, or never in a shard. Nothing to check when the run is not done yet.
fn check_done(dir: &Path, spec: &RunSpec, keep_series: bool) -> Result<(), StudyError> {
    let row_path = runs_dir(dir).join(format!("{}.csv", spec.id));
    if !row_path.exists() {
        return Ok(());
    }
    let redo = |path: &Path, what: String| StudyError::Invalid {
        path: path.to_path_buf(),
        message: format!(
            "{what}; a damaged result of an earlier run, not resumed: remove it to run {} again",
            spec.id
        ),
    };
    let read = |path: &Path| -> Result<String, StudyError> {
        if path.is_dir() {
            return Err(redo(path, "is a directory, not a run file".into()));
        }
        let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
        String::from_utf8(bytes).map_err(|_| redo(path, "not UTF-8 text".into()))
    };
    let unwrap_invalid = |e: StudyError| match e {
        StudyError::Invalid { path, message } => redo(&path, message),
        e => e,
    };
    let row = parse_row(&row_path, &read(&row_path)?).map_err(unwrap_invalid)?;
    if let Some(why) = other_run(&row, spec) {
        return Err(redo(&row_path, why));
    }
    if keep_series {
        // The series goes first and the row last (`execute`): a row without its series lost it.
        let series = runs_dir(dir).join(format!("{}.series.csv", spec.id));
        if !series.exists() {
            return Err(redo(
                &row_path,
                format!("its series {} is missing", series.display()),
            ));
        }
        parse_series(&series, &read(&series)?, Some(spec.scenario.n_steps() + 1))
            .map_err(unwrap_invalid)?;
    }
    Ok(())
}

/// Why `row` is not the result of `spec`, if it is not: it holds another run (a file copied or
/// renamed from another study, another shard's run or another seed).
fn other_run(row: &RunRow, spec: &RunSpec) -> Option<String> {
    let expected = (
        spec.study.as_str(),
        spec.sensor.as_str(),
        spec.placement.as_str(),
        spec.gait.as_str(),
        format!("A{}", spec.failed_actuator),
        spec.seed,
    );
    let found = (
        row.study.as_str(),
        row.sensor.as_str(),
        row.placement.as_str(),
        row.gait.as_str(),
        row.failed_actuator.clone(),
        row.seed,
    );
    (found != expected).then(|| {
        format!(
            "holds the result of another run ({} {} {} {} {} seed {}, where this plan has {} {} {} {} {} seed {})",
            found.0,
            found.1,
            found.2,
            found.3,
            found.4,
            found.5,
            expected.0,
            expected.1,
            expected.2,
            expected.3,
            expected.4,
            expected.5
        )
    })
}

/// Run (a shard of) a study into `dir`, skipping runs already done; when the whole plan is
/// present, write the tables and figures.
pub fn run_study(
    kind: StudyKind,
    base: &Scenario,
    dir: &Path,
    opts: StudyOptions<'_>,
) -> Result<StudyReport, StudyError> {
    let start = Instant::now();
    let specs = plan(kind, base)?;
    if let Some(warn) = opts.warn {
        for w in resolution_warnings(kind, &specs) {
            warn(&w);
        }
    }
    // A run refused only once the study has started would leave its manifest behind.
    for spec in &specs {
        let refused = |source| StudyError::Config {
            id: spec.id.clone(),
            source,
        };
        spec.scenario
            .estimator_config()
            .validate()
            .map_err(refused)?;
        spec.scenario
            .simulation_config()
            .validate()
            .map_err(refused)?;
    }
    let manifest = StudyManifest {
        kind,
        scenario: base.text.clone(),
        scenario_source: base.source.clone(),
        duration: base.duration,
        filter_elements: base
            .filter_design
            .segments
            .iter()
            .map(|s| s.elements)
            .collect(),
        filter_resolution: specs
            .iter()
            .map(|s| (s.sensor.clone(), s.scenario.filter_resolution()))
            .collect(),
        runs: specs.iter().map(|s| s.id.clone()).collect(),
        reach_build: crate::BUILD.to_string(),
    };
    check_study_files(dir, kind, &manifest.runs)?;
    if let Some(old) = check_target(dir)? {
        if old.reach_build != manifest.reach_build {
            return Err(other_build(dir, &old, &manifest));
        }
        if !old.same_study(&manifest) {
            return Err(different_study(dir));
        }
    }
    let mine: Vec<&RunSpec> = specs
        .iter()
        .filter(|s| opts.shard.is_none_or(|sh| sh.runs(s.index)))
        .collect();
    // A Slurm array larger than the study gives shards past its run count: each is a valid
    // empty shard (its study.json, no run files) that `study merge` takes, so the array's
    // extra tasks succeed; it says so rather than finishing silently.
    if let (Some(sh), Some(warn)) = (opts.shard, opts.warn) {
        if mine.is_empty() {
            warn(&format!(
                "warning: shard {}/{} holds none of the study's {} runs (shard I/N runs plan \
                 entries I, I+N, ...; N above {} leaves shards empty): it writes study.json \
                 alone, which `reach study merge` accepts",
                sh.index,
                sh.count,
                specs.len(),
                specs.len()
            ));
        }
    }
    let keep = kind.keeps_series();
    for spec in &mine {
        check_done(dir, spec, keep)?;
    }
    std::fs::create_dir_all(runs_dir(dir)).map_err(|e| io_err(&runs_dir(dir), e))?;
    write_manifest(dir, &manifest)?;
    remove_stale_temporaries(dir);
    remove_stale_temporaries(&runs_dir(dir));
    let todo: Vec<&RunSpec> = mine
        .iter()
        .copied()
        .filter(|s| !runs_dir(dir).join(format!("{}.csv", s.id)).exists())
        .collect();
    let skipped = mine.len() - todo.len();
    // More threads than runs would only idle, and a count far beyond the machine's (a typo)
    // would try to spawn that many threads.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.min(todo.len()).max(1))
        .build()
        .map_err(|e| StudyError::Usage(format!("--jobs: {e}")))?;
    let done = std::sync::atomic::AtomicU64::new(0);
    let total = todo.len() as u64;
    pool.install(|| {
        todo.par_iter().try_for_each(|spec| {
            execute(spec, dir, keep)?;
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if let Some(p) = opts.progress {
                p(d, total);
            }
            Ok::<(), StudyError>(())
        })
    })?;
    let finalized = finalize_if_complete(dir, &manifest, start.elapsed().as_secs_f64())?;
    Ok(StudyReport {
        planned: specs.len(),
        executed: todo.len(),
        skipped,
        finalized,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// A run file's bytes without its wall-clock column (`rtf`, the last one), which differs between
/// two runs of the same plan and seed on different machines: such copies are the same result.
fn without_timing(bytes: &[u8]) -> Vec<u8> {
    let text = String::from_utf8_lossy(bytes);
    let timed = text
        .lines()
        .next()
        .is_some_and(|h| h.trim_end().ends_with(",rtf"));
    if !timed {
        return bytes.to_vec();
    }
    text.lines()
        .flat_map(|l| {
            let l = l.trim_end();
            let kept = l.rsplit_once(',').map_or(l, |(head, _)| head);
            [kept.as_bytes(), b"\n"]
        })
        .flatten()
        .copied()
        .collect()
}

/// Join shard directories into `out` and write the tables and figures. Every shard (its plan
/// and every run file) and `out` itself are checked before anything is written, so a refused
/// merge leaves `out` as it was; a new `out` is built under a temporary sibling name and
/// renamed into place once complete.
pub fn merge(out: &Path, shards: &[PathBuf]) -> Result<StudyReport, StudyError> {
    let start = Instant::now();
    let first = shards.first().ok_or_else(|| {
        StudyError::Usage("study merge needs at least one shard directory".into())
    })?;
    let manifest = read_manifest(first)?;
    for d in shards {
        let m = read_manifest(d)?;
        if m.reach_build != manifest.reach_build {
            return Err(StudyError::Invalid {
                path: d.join("study.json"),
                message: format!(
                    "planned by {}, but {} by {}: the shards of one study must come from one build",
                    m.build_name(),
                    first.join("study.json").display(),
                    manifest.build_name()
                ),
            });
        }
        if !m.same_study(&manifest) {
            return Err(StudyError::Invalid {
                path: d.join("study.json"),
                message: format!("planned a different study than {}", first.display()),
            });
        }
    }
    let specs = manifest_plan(first, &manifest)?;
    check_study_files(out, manifest.kind, &manifest.runs)?;
    let existing = check_target(out)?;
    if let Some(m) = &existing
        && m.reach_build != manifest.reach_build
    {
        return Err(StudyError::Invalid {
            path: out.join("study.json"),
            message: format!(
                "holds a study planned by {}, the shards by {}: one study's runs must come \
                 from one build; merge into another --out",
                m.build_name(),
                manifest.build_name()
            ),
        });
    }
    if existing.as_ref().is_some_and(|m| !m.same_study(&manifest)) {
        return Err(different_study(out));
    }
    // Run files by name, with the file each came from. What `out` already holds counts as a
    // source too, so a differing copy is refused rather than silently replaced.
    let mut files: BTreeMap<std::ffi::OsString, (PathBuf, Vec<u8>)> = BTreeMap::new();
    let sources = existing.is_some().then_some(out).into_iter();
    for d in sources.chain(shards.iter().map(PathBuf::as_path)) {
        let rd = runs_dir(d);
        if !rd.is_dir() {
            continue;
        }
        let mut entries: Vec<_> = std::fs::read_dir(&rd)
            .map_err(|e| io_err(&rd, e))?
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "csv"))
            .filter(|p| !p.file_name().is_some_and(is_temporary))
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                return Err(StudyError::Invalid {
                    path: p,
                    message: "is a directory, not a run file".into(),
                });
            }
            // A FIFO would block the read forever.
            if let Ok(m) = std::fs::metadata(&p)
                && !m.is_file()
            {
                return Err(not_a_regular_file(p, &m, "not a run file"));
            }
            let bytes = std::fs::read(&p).map_err(|e| io_err(&p, e))?;
            let text = std::str::from_utf8(&bytes).map_err(|_| StudyError::Invalid {
                path: p.clone(),
                message: "not UTF-8 text".into(),
            })?;
            let file_name = p.file_name().map(|n| n.to_string_lossy().into_owned());
            let file_name = file_name.unwrap_or_default();
            let (id, series) = match file_name.strip_suffix(".series.csv") {
                Some(id) => (id, true),
                None => (file_name.trim_end_matches(".csv"), false),
            };
            // A file of no planned run was copied into the result, unread by its tables.
            let spec = specs.get(id).ok_or_else(|| StudyError::Invalid {
                path: p.clone(),
                message: format!(
                    "is no run of this study (its plan in study.json has no run `{id}`): a file \
                     of another study? remove it"
                ),
            })?;
            if series {
                // The plan's scenarios keep the base's duration; the runs used the manifest's.
                let rows = (manifest.duration / spec.scenario.dt).round() as usize + 1;
                parse_series(&p, text, Some(rows))?;
            } else if let Some(why) = other_run(&parse_row(&p, text)?, spec) {
                // The tables group the runs by what their row says, not by file name.
                return Err(StudyError::Invalid {
                    path: p.clone(),
                    message: format!("{why}: a file of another run or study? remove it"),
                });
            }
            let name = p.file_name().expect("a listed file has a name").to_owned();
            match files.get(&name) {
                Some((q, b)) if without_timing(b) != without_timing(&bytes) => {
                    return Err(StudyError::Invalid {
                        path: p.clone(),
                        message: format!(
                            "differs from {}: two shards hold this run with different results; keep one",
                            q.display()
                        ),
                    });
                }
                Some(_) => {}
                None => {
                    files.insert(name, (p, bytes));
                }
            }
        }
    }
    let build = |dir: &Path| -> Result<bool, StudyError> {
        let rd = runs_dir(dir);
        std::fs::create_dir_all(&rd).map_err(|e| io_err(&rd, e))?;
        for (name, (_, bytes)) in &files {
            let target = rd.join(name);
            if std::fs::read(&target).ok().as_deref() != Some(bytes.as_slice()) {
                write_atomic(&target, bytes)?;
            }
        }
        write_manifest(dir, &manifest)?;
        finalize_if_complete(dir, &manifest, start.elapsed().as_secs_f64())
    };
    let finalized = if out.exists() {
        build(out)?
    } else {
        let staging = staging_dir(out)?;
        let built = build(&staging).and_then(|f| {
            std::fs::rename(&staging, out)
                .map(|()| f)
                .map_err(|e| io_err(out, e))
        });
        if built.is_err() {
            let _ = std::fs::remove_dir_all(&staging);
        }
        built?
    };
    let present = manifest
        .runs
        .iter()
        .filter(|id| runs_dir(out).join(format!("{id}.csv")).exists())
        .count();
    Ok(StudyReport {
        planned: manifest.runs.len(),
        executed: 0,
        skipped: present,
        finalized,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// The runs `manifest` (the `study.json` of `dir`) plans, by id, planned again from its scenario:
/// the runs a merge may take. A run list edited in `study.json` (a run left out, a run of another
/// plan) is refused, since the tables would then be made of what the list says.
fn manifest_plan(
    dir: &Path,
    manifest: &StudyManifest,
) -> Result<BTreeMap<String, RunSpec>, StudyError> {
    let invalid = |message: String| StudyError::Invalid {
        path: dir.join("study.json"),
        message,
    };
    let base = Scenario::from_toml(&manifest.scenario, &manifest.scenario_source)
        .map_err(|e| invalid(format!("its scenario does not read: {e}")))?;
    let specs = plan_runs(manifest.kind, &base, false)
        .map_err(|e| invalid(format!("its scenario plans no study: {e}")))?;
    let ids: Vec<&String> = specs.iter().map(|s| &s.id).collect();
    if ids.len() != manifest.runs.len() || ids.iter().zip(&manifest.runs).any(|(a, b)| *a != b) {
        let first = ids
            .iter()
            .zip(&manifest.runs)
            .position(|(a, b)| *a != b)
            .unwrap_or(ids.len().min(manifest.runs.len()));
        return Err(invalid(format!(
            "its run list ({} runs) is not the plan of its scenario ({} runs; they differ at \
             entry {}): was study.json edited?",
            manifest.runs.len(),
            ids.len(),
            first + 1
        )));
    }
    Ok(specs.into_iter().map(|s| (s.id.clone(), s)).collect())
}

/// A new, empty temporary sibling of `out` (`.NAME.tmp-PID-merge`, so the final rename stays on
/// one file system), its parents created.
fn staging_dir(out: &Path) -> Result<PathBuf, StudyError> {
    let name = out.file_name().ok_or_else(|| StudyError::Invalid {
        path: out.to_path_buf(),
        message: "--out needs a directory name".into(),
    })?;
    let mut temp = std::ffi::OsString::from(".");
    temp.push(name);
    temp.push(format!(".tmp-{}-merge", std::process::id()));
    let staging = out.with_file_name(temp);
    if let Some(parent) = staging.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
    }
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir(&staging).map_err(|e| io_err(&staging, e))?;
    Ok(staging)
}

fn finalize_if_complete(
    dir: &Path,
    manifest: &StudyManifest,
    wall_s: f64,
) -> Result<bool, StudyError> {
    let mut rows = Vec::with_capacity(manifest.runs.len());
    for id in &manifest.runs {
        let p = runs_dir(dir).join(format!("{id}.csv"));
        if !p.exists() {
            return Ok(false);
        }
        let text = std::fs::read_to_string(&p).map_err(|e| io_err(&p, e))?;
        rows.push(parse_row(&p, &text)?);
    }
    let mut text = String::from(RUNS_HEADER);
    text.push('\n');
    for r in &rows {
        text.push_str(&row_line(r));
        text.push('\n');
    }
    write_atomic(dir.join("runs.csv"), text.as_bytes())?;
    let series = |id: &str| -> Result<Option<Series>, StudyError> {
        let p = runs_dir(dir).join(format!("{id}.series.csv"));
        if p.exists() {
            read_series(&p).map(Some)
        } else {
            Ok(None)
        }
    };
    let mut md = String::new();
    match manifest.kind {
        StudyKind::Sensors => summarize_sensors(dir, &rows, manifest, &series, &mut md)?,
        StudyKind::Placement { sensor } => summarize_placement(dir, sensor, &rows, &mut md)?,
        StudyKind::Gaits => summarize_gaits(dir, &rows, &mut md)?,
        StudyKind::Consistency => summarize_consistency(dir, &rows, manifest, &series, &mut md)?,
    }
    if !manifest.filter_resolution.is_empty() {
        let list: Vec<String> = manifest
            .filter_resolution
            .iter()
            .map(|(sensor, res)| format!("{sensor} {res}"))
            .collect();
        writeln!(
            md,
            "\nFilter model resolution (elements per segment): {}.",
            list.join(", ")
        )
        .ok();
    }
    write_atomic(dir.join("summary.md"), md.as_bytes())?;
    // Timing is wall-clock dependent, so it lives apart from the deterministic tables.
    let rtfs: Vec<f64> = rows.iter().map(|r| r.rtf).collect();
    let mean_rtf = rtfs.iter().sum::<f64>() / rtfs.len().max(1) as f64;
    let min_rtf = rtfs.iter().copied().fold(f64::INFINITY, f64::min);
    let timing = format!(
        "# {} timing\n\n| runs | last invocation wall time (s) | mean filter RTF | min filter RTF | cores |\n|---|---|---|---|---|\n| {} | {:.1} | {:.1} | {:.1} | {} |\n",
        manifest.kind.name(),
        rows.len(),
        wall_s,
        mean_rtf,
        min_rtf,
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    write_atomic(dir.join("timing.md"), timing.as_bytes())?;
    Ok(true)
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("never".into(), |x| format!("{x:.2}"))
}

type SeriesFn<'a> = dyn Fn(&str) -> Result<Option<Series>, StudyError> + 'a;

fn summarize_sensors(
    dir: &Path,
    rows: &[RunRow],
    manifest: &StudyManifest,
    series: &SeriesFn<'_>,
    md: &mut String,
) -> Result<(), StudyError> {
    writeln!(md, "# Sensor-type study\n\nOne sensor of each type on every actuator (GPS: one on the head); each actuator in turn fails to 0. Rise time: first time within 0.1 of the true health after the failure.\n").ok();
    writeln!(md, "| sensor | failed | rise time (s) | settling (s) | RMS | rating | found within 3 s |\n|---|---|---|---|---|---|---|").ok();
    for r in rows {
        writeln!(
            md,
            "| {} | {} | {} | {} | {:.3} | {} | {} |",
            r.sensor,
            r.failed_actuator,
            fmt_opt(r.rise_time_s),
            fmt_opt(r.settling_time_s),
            r.rms,
            r.rating,
            if r.rise_time_s.is_some_and(|x| x < 3.0) {
                "yes"
            } else {
                "no"
            }
        )
        .ok();
    }
    let sensors: Vec<String> = dedup(rows.iter().map(|r| r.sensor.clone()));
    let failures: Vec<String> = dedup(rows.iter().map(|r| r.failed_actuator.clone()));
    let pick = |f: &dyn Fn(&RunRow) -> Option<f64>| -> Vec<(String, Vec<Option<f64>>)> {
        sensors
            .iter()
            .map(|s| {
                (
                    s.clone(),
                    failures
                        .iter()
                        .map(|a| {
                            rows.iter()
                                .find(|r| &r.sensor == s && &r.failed_actuator == a)
                                .and_then(f)
                        })
                        .collect(),
                )
            })
            .collect()
    };
    plot::bars_svg(
        &dir.join("rms.svg"),
        "RMS error by sensor type and failed actuator",
        &failures,
        &pick(&|r| Some(r.rms)),
        "RMS (last 1 s)",
    )?;
    plot::bars_svg(
        &dir.join("rise_time.svg"),
        "Rise time by sensor type and failed actuator (missing bar: never found)",
        &failures,
        &pick(&|r| r.rise_time_s),
        "rise time (s)",
    )?;
    for s in &sensors {
        let mut lines = Vec::new();
        let mut markers = Vec::new();
        for (id, r) in manifest.runs.iter().zip(rows) {
            if &r.sensor != s {
                continue;
            }
            if let Some(se) = series(id)? {
                lines.push(plot::Line {
                    name: format!(
                        "run with {a} failing: estimate of {a}",
                        a = r.failed_actuator
                    ),
                    x: se.t.clone(),
                    y: se.est.clone(),
                    dashed: false,
                    colour: None,
                });
                if markers.is_empty() {
                    markers.extend(failure_marker(&se));
                }
                if lines.len() == 1 {
                    lines.push(plot::Line {
                        name: "true health of the failing actuator".into(),
                        x: se.t.clone(),
                        y: se.truth.clone(),
                        dashed: true,
                        colour: Some((0, 0, 0)),
                    });
                }
            }
        }
        plot::lines_svg(
            &dir.join(format!("health_{s}.svg")),
            &format!(
                "Sensor study ({s} on every actuator): each run's estimate of the actuator that fails in it"
            ),
            "time (s)",
            "health",
            &lines,
            &markers,
        )?;
    }
    Ok(())
}

/// The failure of a study run as a figure marker: the first sample whose true health differs
/// from the first one.
fn failure_marker(se: &Series) -> Option<plot::Marker> {
    let h0 = *se.truth.first()?;
    let k = se.truth.iter().position(|&h| h != h0)?;
    Some(plot::Marker {
        t: se.t[k],
        kind: plot::MarkerKind::HealthChange,
        label: format!("failure at {:.2} s", se.t[k]),
    })
}

fn dedup<T: PartialEq>(it: impl Iterator<Item = T>) -> Vec<T> {
    let mut v: Vec<T> = Vec::new();
    for x in it {
        if !v.contains(&x) {
            v.push(x);
        }
    }
    v
}

fn summarize_placement(
    dir: &Path,
    sensor: SensorKind,
    rows: &[RunRow],
    md: &mut String,
) -> Result<(), StudyError> {
    let sname = sensor_name(sensor);
    let placements = dedup(rows.iter().map(|r| r.placement.clone()));
    let failures = dedup(rows.iter().map(|r| r.failed_actuator.clone()));
    writeln!(md, "# Placement study: {sname}\n\nEvery placement of 1 to 4 {sname} sensors; each actuator in turn fails to 0. Cells: rating of that run.\n").ok();
    let cells: Vec<Vec<Option<String>>> = failures
        .iter()
        .map(|a| {
            placements
                .iter()
                .map(|p| {
                    rows.iter()
                        .find(|r| &r.placement == p && &r.failed_actuator == a)
                        .map(|r| r.rating.clone())
                })
                .collect()
        })
        .collect();
    write!(md, "| failed |").ok();
    for p in &placements {
        write!(md, " {p} |").ok();
    }
    writeln!(md).ok();
    writeln!(md, "|---|{}", "---|".repeat(placements.len())).ok();
    for (a, row) in failures.iter().zip(&cells) {
        write!(md, "| {a} |").ok();
        for c in row {
            write!(md, " {} |", c.as_deref().unwrap_or("")).ok();
        }
        writeln!(md).ok();
    }
    writeln!(md, "\n| sensors | placements | placements rating excellent on every failure | runs rated excellent |\n|---|---|---|---|").ok();
    let mut by_count: BTreeMap<usize, (usize, usize, usize, usize)> = BTreeMap::new();
    for (j, p) in placements.iter().enumerate() {
        let k = p.len() - 1;
        let e = by_count.entry(k).or_default();
        e.0 += 1;
        let ex = cells
            .iter()
            .filter(|row| row[j].as_deref() == Some("excellent"))
            .count();
        if ex == failures.len() {
            e.1 += 1;
        }
        e.2 += ex;
        e.3 += failures.len();
    }
    for (k, (np, all_ex, ex, runs)) in &by_count {
        writeln!(md, "| {k} | {np} | {all_ex} | {ex} of {runs} |").ok();
    }
    bound_check(rows, md);
    let cell_refs: Vec<Vec<Option<&str>>> = cells
        .iter()
        .map(|r| r.iter().map(|c| c.as_deref()).collect())
        .collect();
    // Placements down the page, failing actuators across: 30 rows by 5 columns reads at page
    // width, where 30 columns did not.
    let by_placement: Vec<Vec<Option<&str>>> = (0..placements.len())
        .map(|j| cell_refs.iter().map(|row| row[j]).collect())
        .collect();
    plot::rating_grid_svg(
        &dir.join(format!("placement_{sname}.svg")),
        &format!("Placement study ({sname}): rating of each run"),
        "failing actuator",
        &format!("{sname} sensors on (S245 = on A2, A4, A5)"),
        &placements,
        &failures,
        &by_placement,
    )?;
    Ok(())
}

/// A failed actuator whose bound exceeds this cannot be resolved to the accuracy an excellent
/// rating needs (its RMS limit), so no such run should rate excellent. Units: 1.
const BOUND_RESOLVED: f64 = 0.1;

/// The check of the filter against the Cramér–Rao bound: runs whose failed actuator is not
/// resolvable should not rate excellent, and a filter whose final sd lies below the bound
/// claims more than the sensors carry (over-confidence).
fn bound_check(rows: &[RunRow], md: &mut String) {
    let with: Vec<&RunRow> = rows.iter().filter(|r| r.health_bound.is_some()).collect();
    if with.is_empty() {
        return;
    }
    let bound = |r: &RunRow| r.health_bound.unwrap_or(f64::NAN);
    let unresolved: Vec<&&RunRow> = with.iter().filter(|r| bound(r) > BOUND_RESOLVED).collect();
    let unresolved_excellent: Vec<&&RunRow> = unresolved
        .iter()
        .filter(|r| r.rating == "excellent")
        .copied()
        .collect();
    let below: Vec<&&RunRow> = with
        .iter()
        .filter(|r| r.final_health_sd < bound(r))
        .collect();
    writeln!(
        md,
        "
## The filter against the Cramér–Rao bound

Bound: the lower bound on the failed actuator's health sd that this placement's sensors allow over the window from the failure to the end, linearised at the failed health (`reach observability --health`).
"
    )
    .ok();
    writeln!(
        md,
        "- Runs whose failed actuator's bound exceeds {BOUND_RESOLVED}: {} of {}; rated excellent among them: {} (should be 0).",
        unresolved.len(),
        with.len(),
        unresolved_excellent.len()
    )
    .ok();
    writeln!(
        md,
        "- Runs whose final filter sd of the failed actuator lies below its bound (over-confident): {} of {}.",
        below.len(),
        with.len()
    )
    .ok();
    let listed: Vec<&&RunRow> = unresolved_excellent.iter().chain(&below).copied().collect();
    if !listed.is_empty() {
        writeln!(
            md,
            "
| placement | failed | rating | final sd | bound |
|---|---|---|---|---|"
        )
        .ok();
        for r in listed {
            writeln!(
                md,
                "| {} | {} | {} | {:.4} | {:.4} |",
                r.placement,
                r.failed_actuator,
                r.rating,
                r.final_health_sd,
                bound(r)
            )
            .ok();
        }
    }
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

fn summarize_gaits(dir: &Path, rows: &[RunRow], md: &mut String) -> Result<(), StudyError> {
    let gaits = dedup(rows.iter().map(|r| r.gait.clone()));
    writeln!(md, "# Gait study\n\nBend sensors on every actuator, A1 fails to 0, five seeds per gait. Mean ± sample standard deviation over the seeds; rise time over the runs that found the failure.\n").ok();
    writeln!(
        md,
        "| gait | runs | RMS | rise time (s) | found | ratings |\n|---|---|---|---|---|---|"
    )
    .ok();
    let mut rms_series = Vec::new();
    let mut rise_series = Vec::new();
    for g in &gaits {
        let rs: Vec<&RunRow> = rows.iter().filter(|r| &r.gait == g).collect();
        let rms: Vec<f64> = rs.iter().map(|r| r.rms).collect();
        let rise: Vec<f64> = rs.iter().filter_map(|r| r.rise_time_s).collect();
        let (mr, sr) = mean_sd(&rms);
        let (mt, st) = mean_sd(&rise);
        let ratings = dedup(rs.iter().map(|r| r.rating.clone())).join(", ");
        writeln!(
            md,
            "| {g} | {} | {mr:.3} ± {sr:.3} | {} | {} of {} | {ratings} |",
            rs.len(),
            if rise.is_empty() {
                "never".to_string()
            } else {
                format!("{mt:.2} ± {st:.2}")
            },
            rise.len(),
            rs.len()
        )
        .ok();
        rms_series.push((
            g.clone(),
            rs.iter().map(|r| Some(r.rms)).collect::<Vec<_>>(),
        ));
        rise_series.push((
            g.clone(),
            rs.iter().map(|r| r.rise_time_s).collect::<Vec<_>>(),
        ));
    }
    let seeds: Vec<String> = (1..=rms_series.first().map_or(0, |s| s.1.len()))
        .map(|i| format!("seed {i}"))
        .collect();
    plot::bars_svg(
        &dir.join("gaits_rms.svg"),
        "RMS error per gait and seed",
        &seeds,
        &rms_series,
        "RMS (last 1 s)",
    )?;
    plot::bars_svg(
        &dir.join("gaits_rise_time.svg"),
        "Rise time per gait and seed",
        &seeds,
        &rise_series,
        "rise time (s)",
    )?;
    Ok(())
}

fn summarize_consistency(
    dir: &Path,
    rows: &[RunRow],
    manifest: &StudyManifest,
    series: &SeriesFn<'_>,
    md: &mut String,
) -> Result<(), StudyError> {
    writeln!(md, "# Consistency study\n\nWindowed NIS against its two-sided chi-square bounds, one run per sensor type (A1 fails to 0). Consistent fraction: share of updates whose windowed NIS lies inside the bounds.\n").ok();
    writeln!(
        md,
        "| sensor | consistent fraction | RMS | rise time (s) |\n|---|---|---|---|"
    )
    .ok();
    for (id, r) in manifest.runs.iter().zip(rows) {
        writeln!(
            md,
            "| {} | {:.3} | {:.3} | {} |",
            r.sensor,
            r.consistency_fraction,
            r.rms,
            fmt_opt(r.rise_time_s)
        )
        .ok();
        if let Some(s) = series(id)? {
            let notes = plot::RunAnnotations {
                title: format!(
                    "Consistency study: {} on every actuator; {} fails",
                    r.sensor, r.failed_actuator
                ),
                markers: failure_marker(&s).into_iter().collect(),
            };
            plot::nis_svg(
                &dir.join(format!("nis_{}.svg", r.sensor)),
                &notes,
                &s.t,
                &s.mean,
                &s.lower,
                &s.upper,
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::DEFAULT_SCENARIO;

    fn elements(spec: &RunSpec) -> Vec<usize> {
        spec.scenario
            .filter_design
            .segments
            .iter()
            .map(|s| s.elements)
            .collect()
    }

    /// Run together, the numbers of A1, A2, A13 and of A12, A13 were both `S1213`: the tables
    /// and figures, which group runs by label, merged two placements into one row.
    #[test]
    fn placement_labels_stay_distinct_on_a_fish_of_ten_or_more_actuators() {
        assert_eq!(placement_label(&[2, 4, 5], 5), "S245");
        assert_eq!(placement_label(&[1, 2, 13], 13), "S1.2.13");
        for n in [9, 10, 13, 25] {
            let mut labels: Vec<String> = (1..=4)
                .flat_map(|k| combinations(n, k))
                .map(|p| placement_label(&p, n))
                .collect();
            let all = labels.len();
            labels.sort();
            labels.dedup();
            assert_eq!(labels.len(), all, "{n} actuators");
        }
    }

    /// Without an explicit `[filter_model]`, IMU runs get the two elements per segment an IMU
    /// needs and bend runs keep one; an explicit resolution holds for every sensor type.
    #[test]
    fn the_plan_gives_each_sensor_type_its_resolution() {
        let base = Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>").unwrap();
        let imu = plan(
            StudyKind::Placement {
                sensor: SensorKind::Imu,
            },
            &base,
        )
        .unwrap();
        assert!(!imu.is_empty());
        assert!(imu.iter().all(|s| elements(s).iter().all(|&k| k >= 2)));
        let bend = plan(
            StudyKind::Placement {
                sensor: SensorKind::Bend,
            },
            &base,
        )
        .unwrap();
        assert!(bend.iter().all(|s| elements(s).iter().all(|&k| k == 1)));
        for s in plan(StudyKind::Sensors, &base).unwrap() {
            let want = if s.sensor == "imu" { 2 } else { 1 };
            assert!(elements(&s).iter().all(|&k| k == want), "{}", s.id);
        }
        let explicit =
            Scenario::from_toml("[filter_model]\nelements_per_segment = 3\n", "x.toml").unwrap();
        assert!(!explicit.filter_resolution_default);
        for s in plan(
            StudyKind::Placement {
                sensor: SensorKind::Imu,
            },
            &explicit,
        )
        .unwrap()
        {
            assert!(elements(&s).iter().all(|&k| k == 3), "{}", s.id);
        }
    }

    /// The tuned IMU preset's R (and its Q, which lives in `[filter]`) reach every IMU run of a
    /// study on it; sensor types the preset has no sensor of keep their defaults.
    #[test]
    fn placed_sensors_keep_the_base_scenarios_noise_for_their_type() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/scenarios/tuned/imu-linear.toml"
        );
        let base = Scenario::from_path(std::path::Path::new(path)).unwrap();
        let tuned_r = base.filter_covariance[0].clone();
        assert_ne!(tuned_r, Sensor::default_covariance(SensorKind::Imu));
        let imu = plan(
            StudyKind::Placement {
                sensor: SensorKind::Imu,
            },
            &base,
        )
        .unwrap();
        for s in &imu {
            assert_eq!(s.scenario.filter_covariance.len(), s.scenario.sensors.len());
            assert!(
                s.scenario.filter_covariance.iter().all(|r| *r == tuned_r),
                "{}",
                s.id
            );
            assert_eq!(s.scenario.filter.q_rate_sd, base.filter.q_rate_sd);
        }
        for s in plan(StudyKind::Sensors, &base).unwrap() {
            for (sensor, r) in s.scenario.sensors.iter().zip(&s.scenario.filter_covariance) {
                let want = if sensor.kind == SensorKind::Imu {
                    tuned_r.clone()
                } else {
                    Sensor::default_covariance(sensor.kind)
                };
                assert_eq!(*r, want, "{}", s.id);
            }
        }
    }
}
