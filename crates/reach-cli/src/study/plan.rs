//! The plan of a study: its runs (sensor sets, placements, gaits, failures), labelled and bounded.

use assrsim::{Gait, HealthEvent, Sensor, SensorKind};

use crate::run::derive_seed;
use crate::scenario::Scenario;

use super::*;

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
pub(super) fn place_sensors(
    sc: &mut Scenario,
    base: &Scenario,
    kind: SensorKind,
    actuators: &[usize],
) {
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
pub(super) fn binomial(n: usize, k: usize) -> u128 {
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
pub(super) fn plan_runs(
    kind: StudyKind,
    base: &Scenario,
    bounds: bool,
) -> Result<Vec<RunSpec>, StudyError> {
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
