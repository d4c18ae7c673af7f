//! `reach observability`: every placement of IMU or bend sensors ranked by the Cramér–Rao
//! bound on actuator health ([`reach::observability`]), from one set of simulations per
//! sensor type.

use std::fmt::Write as _;
use std::path::Path;

use assrsim::{Sensor, SensorKind};
use reach::observability::{HealthBound, ObservabilityConfig, ObservabilityError, Sensitivities};

use crate::output::OutputError;
use crate::output::atomic::write_atomic;
use crate::scenario::Scenario;
use crate::study::{base_noise, combinations, placement_label};

/// What to analyse.
#[derive(Debug, Clone)]
pub struct ObservabilityOptions {
    /// Sensor types to place (IMU and bend by default).
    pub kinds: Vec<SensorKind>,
    /// Placements as 1-based actuator lists; empty = every placement of 1..=n sensors.
    pub placements: Vec<Vec<usize>>,
    /// Window end (default: the scenario's duration). Units: s.
    pub duration: Option<f64>,
    /// Start-up transient left out of the information. Units: s.
    pub skip_s: f64,
    /// Finite-difference step of the health. Units: 1.
    pub delta: f64,
    /// Operating health, one per actuator, constant over the run (None: full health). The
    /// information is linearised there: what the sensors still see of a fish whose actuator
    /// has failed is the information at the failed health. Units: 1.
    pub health: Option<Vec<f64>>,
}

impl Default for ObservabilityOptions {
    fn default() -> Self {
        ObservabilityOptions {
            kinds: vec![SensorKind::Imu, SensorKind::Bend],
            placements: Vec::new(),
            duration: None,
            skip_s: 1.0,
            delta: 0.05,
            health: None,
        }
    }
}

/// One placement's bound.
#[derive(Debug, Clone)]
pub struct PlacementBound {
    /// Sensor type.
    pub kind: SensorKind,
    /// Actuators carrying a sensor (1-based).
    pub actuators: Vec<usize>,
    /// The bound.
    pub bound: HealthBound,
}

impl PlacementBound {
    /// `S245` (on a fish of `n_actuators`, see [`placement_label`]).
    pub fn label(&self, n_actuators: usize) -> String {
        placement_label(&self.actuators, n_actuators)
    }
}

fn kind_name(k: SensorKind) -> &'static str {
    match k {
        SensorKind::Gps => "gps",
        SensorKind::Imu => "imu",
        SensorKind::Bend => "bend",
    }
}

/// Candidate sensors of one type on every actuator, with the scenario's true noise for that
/// type: the covariance `reach study placement` gives its placed sensors (the type's default
/// when the scenario has no sensor of that type).
fn candidates(sc: &Scenario, kind: SensorKind) -> Vec<Sensor> {
    let (covariance, _) = base_noise(sc, kind);
    (1..=sc.n_actuators())
        .map(|a| Sensor {
            kind,
            actuator: Some(a),
            covariance: covariance.clone(),
            rate_hz: None,
        })
        .collect()
}

/// The sensitivities of every candidate `kind` sensor over `[skip_s, duration]`, linearised
/// at the constant `health` (full health when None).
fn sensitivities(
    sc: &Scenario,
    kind: SensorKind,
    window: (f64, f64),
    delta: f64,
    health: Option<&[f64]>,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Result<Sensitivities, ObservabilityError> {
    let (skip_s, duration) = window;
    let cfg = ObservabilityConfig {
        design: sc.truth_design.clone(),
        model_options: sc.truth_options,
        substeps: sc.truth_substeps,
        gait: sc.gait.clone(),
        sensors: candidates(sc, kind),
        dt: sc.dt,
        duration,
        skip_s,
        health: health.map_or_else(|| vec![1.0; sc.n_actuators()], <[f64]>::to_vec),
        delta,
    };
    Sensitivities::of_fish_with_progress(&cfg, progress)
}

/// The bound of the failed actuator for each of `placements` (1-based actuator lists) of `kind`
/// sensors, when actuator `failed` (1-based) fails to 0 at `fail_time`: what `reach study
/// placement` records beside each run. The window runs from the failure to the scenario's end
/// and the information is that of a fish swimming at the failed health: what the sensors see of
/// the failed actuator after it failed, in steady swimming. The failure's own transient is left
/// out on purpose: with the step's time known it carries far more (`docs/design/experiment.md`),
/// and the filter's health random walk forgets it by the run's end, where its sd is compared.
/// Default finite-difference step.
pub fn placement_bounds(
    sc: &Scenario,
    kind: SensorKind,
    placements: &[Vec<usize>],
    failed: usize,
    fail_time: f64,
) -> Result<Vec<f64>, ObservabilityError> {
    let delta = ObservabilityOptions::default().delta;
    let mut health = vec![1.0; sc.n_actuators()];
    health[failed - 1] = 0.0;
    let sens = sensitivities(
        sc,
        kind,
        (fail_time, sc.duration),
        delta,
        Some(&health),
        None,
    )?;
    Ok(placements
        .iter()
        .map(|p| {
            let subset: Vec<usize> = p.iter().map(|a| a - 1).collect();
            reach::observability::bound(&sens.fisher(&subset)).sd[failed - 1]
        })
        .collect())
}

/// `S14,S245` -> [[1, 4], [2, 4, 5]]; `all` -> [] (every placement), as `--placements` and the
/// Python `reach.observability` take them; each placement then as [`check_placements`]. The
/// error is the problem alone (the caller names its flag or argument).
pub fn parse_placements(s: &str, n_actuators: usize) -> Result<Vec<Vec<usize>>, String> {
    if s.trim() == "all" {
        return Ok(Vec::new());
    }
    let placements: Vec<Vec<usize>> = s
        .split(',')
        .map(|p| {
            let p = p.trim();
            let digits = p.strip_prefix('S').unwrap_or(p);
            // `S1.2.13`, as a fish of 10 or more actuators labels them (`study::placement_label`).
            // On such a fish a label without dots is one actuator (the table's `S12` is A12
            // alone): read digit by digit, `S12` ran A1 and A2, the placement labelled `S1.2`.
            let dotted = digits.contains('.');
            let large = n_actuators >= 10;
            let numbers: Vec<&str> = if dotted || large {
                digits.split('.').collect()
            } else {
                digits.matches(|_| true).collect()
            };
            if numbers.is_empty()
                || numbers
                    .iter()
                    .any(|d| d.is_empty() || !d.chars().all(|c| c.is_ascii_digit()))
            {
                return Err(format!(
                    "{p:?} is not a placement like S245 (actuator digits) or S1.2.13"
                ));
            }
            let Ok(acts) = numbers
                .iter()
                .map(|d| d.parse::<usize>())
                .collect::<Result<Vec<usize>, _>>()
            else {
                return Err(format!("{p:?} names an actuator beyond any fish"));
            };
            // Named as typed (`S1.6`), before `check_placements` would name it by its label.
            if let Some(a) = acts.iter().find(|&&a| a == 0 || a > n_actuators) {
                let hint = if large && !dotted && digits.len() > 1 {
                    " (on a fish of 10 or more actuators the numbers are separated, as the \
                     table labels them: S1.2.13; run together they are one actuator)"
                } else {
                    ""
                };
                return Err(format!(
                    "{p:?} names A{a}, not one of this fish's actuators A1..A{n_actuators}{hint}"
                ));
            }
            Ok(acts)
        })
        .collect::<Result<_, _>>()?;
    check_placements(&placements, n_actuators)?;
    Ok(placements)
}

/// Refuse a placement that names an actuator the fish of `n_actuators` lacks or one actuator
/// twice (one sensor per actuator, as a scenario's `actuators` list is checked: S11 would count
/// one sensor's information twice), and a placement given twice. An empty list is every
/// placement.
pub fn check_placements(placements: &[Vec<usize>], n_actuators: usize) -> Result<(), String> {
    let label = |p: &[usize]| {
        let digits: Vec<String> = p.iter().map(usize::to_string).collect();
        format!(
            "\"S{}\"",
            digits.join(if n_actuators >= 10 { "." } else { "" })
        )
    };
    for p in placements {
        if p.is_empty() {
            return Err("an empty placement (list at least one actuator)".into());
        }
        if let Some(a) = p.iter().find(|&&a| a == 0 || a > n_actuators) {
            return Err(format!(
                "{} names A{a}, not one of this fish's actuators A1..A{n_actuators}",
                label(p)
            ));
        }
        if let Some(a) = p
            .iter()
            .enumerate()
            .find_map(|(i, a)| p[..i].contains(a).then_some(a))
        {
            return Err(format!(
                "{} lists A{a} twice (one sensor per actuator)",
                label(p)
            ));
        }
    }
    let sorted: Vec<Vec<usize>> = placements
        .iter()
        .map(|p| {
            let mut q = p.clone();
            q.sort_unstable();
            q
        })
        .collect();
    for (j, q) in sorted.iter().enumerate() {
        if sorted[..j].contains(q) {
            return Err(format!(
                "{} is given twice",
                placement_label(q, n_actuators)
            ));
        }
    }
    Ok(())
}

/// `1,0,1,1,1`: one operating health per actuator, as `--health` takes it (its range is checked
/// by [`analyse`], which names the actuator).
pub fn parse_health(s: &str, n_actuators: usize) -> Result<Vec<f64>, String> {
    let values: Vec<f64> = s
        .split(',')
        .enumerate()
        .map(|(i, v)| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| format!("value {} ({:?}) is not a number", i + 1, v.trim()))
        })
        .collect::<Result<_, _>>()?;
    check_health_count(&values, n_actuators)?;
    Ok(values)
}

/// One health per actuator of the fish.
pub fn check_health_count(values: &[f64], n_actuators: usize) -> Result<(), String> {
    if values.len() != n_actuators {
        return Err(format!(
            "{} values for a fish of {n_actuators} actuators",
            values.len()
        ));
    }
    Ok(())
}

/// The number of fish simulations [`analyse`] runs for a fish of `n` actuators, the length of
/// its progress: `2 n` per sensor type (central differences in each actuator's health); the
/// placements are then ranked from those without another simulation. Units: simulations.
pub fn simulations(opts: &ObservabilityOptions, n: usize) -> u64 {
    (opts.kinds.len() * 2 * n) as u64
}

/// The most actuators `--placements all` takes: 4095 placements per sensor type, ranked in
/// about 40 s on two cores for a 48-element fish over 10 s (the ranking costs samples x
/// placements, the simulations only 2 n runs).
pub const MAX_ALL_ACTUATORS: usize = 12;

/// Bounds of every requested placement, best (smallest worst-actuator bound) first within
/// each sensor type. `progress` is called after each simulation ([`simulations`] in all; the
/// sensor types run in parallel, so it may be called from several threads).
pub fn analyse(
    sc: &Scenario,
    opts: &ObservabilityOptions,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Result<Vec<PlacementBound>, ObservabilityError> {
    let n = sc.n_actuators();
    let placements: Vec<Vec<usize>> = if opts.placements.is_empty() {
        // Every placement is 2^n - 1 of them: a fish of 20 actuators ran for many minutes
        // without output and one of 40 ran out of memory enumerating them.
        if n > MAX_ALL_ACTUATORS {
            return Err(ObservabilityError::Config {
                field: "placements",
                message: format!(
                    "`all` on a fish of {n} actuators is 2^{n} - 1 placements per sensor type; \
                     it is taken up to {MAX_ALL_ACTUATORS} actuators ({} placements): list the \
                     placements to rank instead (S1.2.13,S4.5)",
                    (1u64 << MAX_ALL_ACTUATORS) - 1
                ),
            });
        }
        (1..=n).flat_map(|k| combinations(n, k)).collect()
    } else {
        opts.placements.clone()
    };
    for p in &placements {
        if p.is_empty() || p.iter().any(|&a| a == 0 || a > n) {
            return Err(ObservabilityError::Config {
                field: "placements",
                message: format!("{p:?} names an actuator outside 1..={n}"),
            });
        }
    }
    let per_kind = |kind: SensorKind| -> Result<Vec<PlacementBound>, ObservabilityError> {
        let sens = sensitivities(
            sc,
            kind,
            (opts.skip_s, opts.duration.unwrap_or(sc.duration)),
            opts.delta,
            opts.health.as_deref(),
            progress,
        )?;
        let mut rows: Vec<PlacementBound> = placements
            .iter()
            .map(|p| {
                let subset: Vec<usize> = p.iter().map(|a| a - 1).collect();
                PlacementBound {
                    kind,
                    actuators: p.clone(),
                    bound: reach::observability::bound(&sens.fisher(&subset)),
                }
            })
            .collect();
        rows.sort_by(|a, b| a.bound.worst().total_cmp(&b.bound.worst()));
        Ok(rows)
    };
    let results: Vec<Result<Vec<PlacementBound>, ObservabilityError>> = {
        use rayon::prelude::*;
        opts.kinds.par_iter().map(|&k| per_kind(k)).collect()
    };
    let mut out = Vec::new();
    for r in results {
        out.extend(r?);
    }
    Ok(out)
}

fn fmt_sd(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "inf".into()
    }
}

/// The ranking as a Markdown table: type, placement, the worst bound, each actuator's bound,
/// the most confused pair and the condition number of the information.
pub fn table(rows: &[PlacementBound], n_act: usize) -> String {
    let mut s = String::from("| type | placement | worst sd bound |");
    for a in 1..=n_act {
        write!(s, " A{a} |").expect("writing to a String");
    }
    s.push_str(" most confused | cond(F) |\n|---|---|---|");
    for _ in 0..n_act {
        s.push_str("---|");
    }
    s.push_str("---|---|\n");
    for r in rows {
        write!(
            s,
            "| {} | {} | {} |",
            kind_name(r.kind),
            r.label(n_act),
            fmt_sd(r.bound.worst())
        )
        .expect("writing to a String");
        for &sd in &r.bound.sd {
            write!(s, " {} |", fmt_sd(sd)).expect("writing to a String");
        }
        let conf = match r.bound.strongest_confusion() {
            Some((a, b, c)) if c.is_finite() => format!("A{}–A{} {c:+.2}", a + 1, b + 1),
            Some(_) => "unobservable".into(),
            None => "-".into(),
        };
        let cond = if r.bound.condition.is_finite() {
            format!("{:.2e}", r.bound.condition)
        } else {
            "inf".into()
        };
        writeln!(s, " {conf} | {cond} |").expect("writing to a String");
    }
    s
}

/// The files [`write()`] writes into its directory (checked before the analysis: a directory or
/// FIFO standing under one of these names is refused).
pub const FILES: [&str; 2] = ["observability.csv", "observability.svg"];

/// `observability.csv` (one row per placement; `inf` for an unbounded actuator) and
/// `observability.svg` (log10 of the worst bound per placement and type) under `dir`.
pub fn write(dir: &Path, rows: &[PlacementBound], n_act: usize) -> Result<(), OutputError> {
    // Both files or neither: a table beside an earlier run's figure would disagree with it.
    let set = crate::output::FileSet::begin();
    write_files(dir, rows, n_act)?;
    set.commit()
}

fn write_files(dir: &Path, rows: &[PlacementBound], n_act: usize) -> Result<(), OutputError> {
    let mut csv = String::from("type,placement,worst_sd");
    for a in 1..=n_act {
        write!(csv, ",sd_a{a}").expect("writing to a String");
    }
    csv.push_str(",confused_a,confused_b,correlation,condition\n");
    for r in rows {
        write!(
            csv,
            "{},{},{}",
            kind_name(r.kind),
            r.label(n_act),
            fmt_sd(r.bound.worst())
        )
        .expect("writing to a String");
        for &sd in &r.bound.sd {
            write!(csv, ",{}", fmt_sd(sd)).expect("writing to a String");
        }
        match r.bound.strongest_confusion() {
            Some((a, b, c)) => write!(csv, ",{},{},{c:.4}", a + 1, b + 1),
            None => write!(csv, ",,,"),
        }
        .expect("writing to a String");
        writeln!(csv, ",{:.4e}", r.bound.condition).expect("writing to a String");
    }
    write_atomic(dir.join(FILES[0]), csv.as_bytes())?;
    // The figure keeps one category order (by placement label) for every type.
    let mut labels: Vec<(usize, String)> = rows
        .iter()
        .map(|r| (r.actuators.len(), r.label(n_act)))
        .collect();
    labels.sort();
    labels.dedup();
    let categories: Vec<String> = labels.into_iter().map(|(_, l)| l).collect();
    let mut kinds: Vec<SensorKind> = rows.iter().map(|r| r.kind).collect();
    kinds.dedup();
    let series: Vec<(String, Vec<Option<f64>>)> = kinds
        .iter()
        .map(|&k| {
            let values = categories
                .iter()
                .map(|c| {
                    rows.iter()
                        .find(|r| r.kind == k && &r.label(n_act) == c)
                        .map(|r| r.bound.worst().log10())
                        .filter(|v| v.is_finite())
                })
                .collect();
            (kind_name(k).to_string(), values)
        })
        .collect();
    crate::output::plot::bars_svg(
        &dir.join(FILES[1]),
        "Cramér–Rao bound on health per placement (lower is better)",
        &categories,
        &series,
        "log10 worst-actuator health sd bound",
    )
}
