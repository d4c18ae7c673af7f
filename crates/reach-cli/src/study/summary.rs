//! A finished study's tables and figures: `summary.md` and the SVGs (`timing.md` is
//! `merge::finalize_if_complete`'s, with `--timing`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use assrsim::SensorKind;

use crate::output::plot;

use super::*;

pub(super) fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("never".into(), |x| format!("{x:.2}"))
}

pub(super) type SeriesFn<'a> = dyn Fn(&str) -> Result<Option<Series>, StudyError> + 'a;

pub(super) fn summarize_sensors(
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
pub(super) fn failure_marker(se: &Series) -> Option<plot::Marker> {
    let h0 = *se.truth.first()?;
    let k = se.truth.iter().position(|&h| h != h0)?;
    Some(plot::Marker {
        t: se.t[k],
        kind: plot::MarkerKind::HealthChange,
        label: format!("failure at {:.2} s", se.t[k]),
    })
}

pub(super) fn dedup<T: PartialEq>(it: impl Iterator<Item = T>) -> Vec<T> {
    let mut v: Vec<T> = Vec::new();
    for x in it {
        if !v.contains(&x) {
            v.push(x);
        }
    }
    v
}

pub(super) fn summarize_placement(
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
pub(super) const BOUND_RESOLVED: f64 = 0.1;

/// The check of the filter against the Cramér–Rao bound: runs whose failed actuator is not
/// resolvable should not rate excellent, and a filter whose final sd lies below the bound
/// claims more than the sensors carry (over-confidence).
pub(super) fn bound_check(rows: &[RunRow], md: &mut String) {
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

pub(super) fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

pub(super) fn summarize_gaits(
    dir: &Path,
    rows: &[RunRow],
    md: &mut String,
) -> Result<(), StudyError> {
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

pub(super) fn summarize_consistency(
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
