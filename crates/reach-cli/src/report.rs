//! Writing a run's outputs (`docs/design/formats.md`, "Outputs of `reach simulate`"): CSV files, `summary.json`,
//! `run.mcap` and figures. Every file is written under a temporary name and renamed when
//! complete.

use std::collections::BTreeMap;
use std::path::Path;

use sha2::{Digest, Sha256};

use crate::output::OutputError;
use crate::output::mcap_out::{BodyScene, McapRecorder, SensorMark};
use crate::output::plot;
use crate::output::{AtomicFile, FileSet, write_atomic};
use crate::run::RunRecord;
use crate::scenario::{OutputFormat, Scenario};

/// Version of this program, recorded in every output.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Which files to write.
#[derive(Debug, Clone, Copy, Default)]
pub struct Outputs {
    /// CSV files and `summary.json`.
    pub csv: bool,
    /// `run.mcap`.
    pub mcap: bool,
    /// `health.svg` and `nis.svg`.
    pub svg: bool,
    /// `timing.json`: the wall-clock figures, the only ones that differ between two runs of
    /// the same scenario and seed, so they stay out of every other file.
    pub timing: bool,
}

impl Outputs {
    /// From the scenario's `[output] formats`, plus `--plot`.
    pub fn from_scenario(sc: &Scenario, plot: bool) -> Outputs {
        Outputs {
            csv: sc.formats.contains(&OutputFormat::Csv),
            mcap: sc.formats.contains(&OutputFormat::Mcap),
            svg: plot || sc.formats.contains(&OutputFormat::Svg),
            timing: false,
        }
    }
}

/// Format an optional number for CSV: empty when absent or not finite.
fn opt(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x}"),
        _ => String::new(),
    }
}

fn num(v: f64) -> String {
    opt(Some(v))
}

fn write_csv(
    path: &Path,
    header: &[String],
    rows: impl Iterator<Item = Vec<String>>,
) -> Result<(), OutputError> {
    let mut file = AtomicFile::create(path)?;
    {
        let mut w = csv::Writer::from_writer(&mut file);
        let io = |e: csv::Error| OutputError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        };
        w.write_record(header).map_err(io)?;
        for row in rows {
            w.write_record(&row).map_err(io)?;
        }
        w.flush().map_err(|e| OutputError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
    }
    file.commit()
}

/// Hex SHA-256 of the scenario text (identifies the exact scenario in `summary.json`).
pub fn scenario_hash(sc: &Scenario) -> String {
    let digest = Sha256::digest(sc.text.as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Values of one output column: numbers (NaN where the CSV cell is empty) or text.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    /// Numbers; a CSV cell is empty where the value is absent or not finite (NaN here).
    Num(Vec<f64>),
    /// Text cells (e.g. the NIS verdict).
    Text(Vec<String>),
}

/// One named output column, as in the CSV files (the Python package hands these out as numpy
/// arrays, so both front ends share the names and the values).
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// The CSV header name.
    pub name: String,
    /// The values, one per row.
    pub data: ColumnData,
}

impl Column {
    fn num(name: impl Into<String>, values: Vec<f64>) -> Column {
        Column {
            name: name.into(),
            data: ColumnData::Num(values),
        }
    }

    fn len(&self) -> usize {
        match &self.data {
            ColumnData::Num(v) => v.len(),
            ColumnData::Text(v) => v.len(),
        }
    }

    fn cell(&self, row: usize) -> String {
        match &self.data {
            ColumnData::Num(v) => num(v[row]),
            ColumnData::Text(v) => v[row].clone(),
        }
    }
}

/// Numbered per-index columns `prefix_1..prefix_n`, column `i` taken from `get(row, i)`.
fn numbered_columns<T>(
    prefix: &str,
    n: usize,
    rows: &[T],
    get: impl Fn(&T, usize) -> f64,
) -> Vec<Column> {
    (0..n)
        .map(|i| {
            Column::num(
                format!("{prefix}_{}", i + 1),
                rows.iter().map(|r| get(r, i)).collect(),
            )
        })
        .collect()
}

fn write_columns(path: &Path, columns: &[Column]) -> Result<(), OutputError> {
    let header: Vec<String> = columns.iter().map(|c| c.name.clone()).collect();
    let n = columns.first().map_or(0, Column::len);
    write_csv(
        path,
        &header,
        (0..n).map(|r| columns.iter().map(|c| c.cell(r)).collect()),
    )
}

/// The columns of `truth.csv`.
pub fn truth_columns(rec: &RunRecord, n_act: usize) -> Vec<Column> {
    let tr = &rec.truth;
    let scalar = |name: &str, f: fn(&crate::run::TruthSample) -> f64| {
        Column::num(name, tr.iter().map(f).collect())
    };
    let mut cols = vec![
        Column::num("t", rec.t.clone()),
        scalar("head_x", |s| s.head[0]),
        scalar("head_y", |s| s.head[1]),
        scalar("heading", |s| s.heading),
        scalar("com_x", |s| s.com[0]),
        scalar("com_y", |s| s.com[1]),
        scalar("com_vx", |s| s.com_vel[0]),
        scalar("com_vy", |s| s.com_vel[1]),
    ];
    let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
    cols.extend(numbered_columns("bend", n_act, tr, |s, i| at(&s.bends, i)));
    cols.extend(numbered_columns("u", n_act, tr, |s, i| at(&s.torques, i)));
    cols.extend(numbered_columns("health", n_act, tr, |s, i| {
        at(&s.health, i)
    }));
    cols
}

/// The columns of `measurements.csv` (NaN where a sample was missing).
pub fn measurement_columns(rec: &RunRecord) -> Vec<Column> {
    let mut cols = vec![Column::num("t", rec.t.clone())];
    cols.extend(rec.measurement_names.iter().enumerate().map(|(j, name)| {
        Column::num(
            name.clone(),
            rec.measurements
                .iter()
                .map(|z| z.get(j).copied().flatten().unwrap_or(f64::NAN))
                .collect(),
        )
    }));
    cols
}

/// The columns of `estimate.csv` (`nis_dof` is NaN where there was no update).
pub fn estimate_columns(rec: &RunRecord, n_act: usize) -> Vec<Column> {
    let es = &rec.estimate;
    let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
    let opt = |name: &str, f: fn(&reach::Estimate) -> Option<f64>| {
        Column::num(name, es.iter().map(|e| f(e).unwrap_or(f64::NAN)).collect())
    };
    let mut cols = vec![Column::num("t", rec.t.clone())];
    cols.extend(numbered_columns("health_hat", n_act, es, |e, i| {
        at(&e.health, i)
    }));
    cols.extend(numbered_columns("health_sd", n_act, es, |e, i| {
        at(&e.sd, i)
    }));
    cols.push(opt("nis", |e| e.nis));
    cols.push(opt("nis_dof", |e| e.nis.map(|_| e.dof as f64)));
    cols.push(opt("nis_window_mean", |e| e.window_mean));
    cols.push(opt("nis_lower", |e| e.lower));
    cols.push(opt("nis_upper", |e| e.upper));
    cols.push(Column {
        name: "verdict".into(),
        data: ColumnData::Text(es.iter().map(|e| e.verdict_str().to_string()).collect()),
    });
    cols
}

/// Write `truth.csv` and `measurements.csv`.
pub fn write_truth(dir: &Path, rec: &RunRecord, n_act: usize) -> Result<(), OutputError> {
    write_columns(&dir.join("truth.csv"), &truth_columns(rec, n_act))?;
    write_measurements(dir, rec)
}

/// Write `measurements.csv`.
pub fn write_measurements(dir: &Path, rec: &RunRecord) -> Result<(), OutputError> {
    write_columns(&dir.join("measurements.csv"), &measurement_columns(rec))
}

/// Write `estimate.csv` and `metrics.csv`.
pub fn write_estimate(dir: &Path, rec: &RunRecord, n_act: usize) -> Result<(), OutputError> {
    write_columns(&dir.join("estimate.csv"), &estimate_columns(rec, n_act))?;
    if let Some(m) = &rec.metrics {
        let header: Vec<String> = [
            "actuator",
            "true_health_final",
            "rise_time_s",
            "settling_time_s",
            "rms",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let mut rows: Vec<Vec<String>> = m
            .actuators
            .iter()
            .map(|a| {
                vec![
                    a.actuator.to_string(),
                    num(a.true_health_final),
                    opt(a.rise_time_s),
                    opt(a.settling_time_s),
                    num(a.rms),
                ]
            })
            .collect();
        rows.push(vec![
            "all".into(),
            String::new(),
            opt(m.rise_time_s),
            opt(m.settling_time_s),
            num(m.rms),
        ]);
        write_csv(&dir.join("metrics.csv"), &header, rows.into_iter())?;
    }
    Ok(())
}

/// Write `alarms.csv`: `t, actuator, kind, probability`, one row per raised/cleared event
/// (header only when there was none).
pub fn write_alarms(dir: &Path, rec: &RunRecord) -> Result<(), OutputError> {
    let header: Vec<String> = ["t", "actuator", "kind", "probability"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    write_csv(
        &dir.join("alarms.csv"),
        &header,
        rec.alarms.iter().map(|a| {
            vec![
                num(a.t),
                a.actuator.to_string(),
                a.kind.as_str().to_string(),
                num(a.probability),
            ]
        }),
    )
}

/// The alarm and recovery part of `summary.json`: `alarms` (per actuator: first raise,
/// time to alarm, counts), `alarm_events`, `recoveries` (count), `recovery_events` and
/// `skipped_steps`.
pub fn alarm_recovery_json(
    alarm_summary: &[reach::alarm::AlarmSummary],
    alarms: &[reach::alarm::AlarmEvent],
    recoveries: &[reach::recovery::RecoveryEvent],
    skipped_steps: u64,
) -> serde_json::Value {
    use serde_json::json;
    let opt = |v: Option<f64>| v.map_or(serde_json::Value::Null, jnum);
    json!({
        "alarms": alarm_summary.iter().map(|a| json!({
            "actuator": a.actuator,
            "first_raised_s": opt(a.first_raised_s),
            "time_to_alarm_s": opt(a.time_to_alarm_s),
            "raised": a.raised,
            "cleared": a.cleared,
            "active_at_end": a.active_at_end,
        })).collect::<Vec<_>>(),
        "alarm_events": alarms.iter().map(|a| json!({
            "t": jnum(a.t),
            "actuator": a.actuator,
            "kind": a.kind.as_str(),
            "probability": jnum(a.probability),
        })).collect::<Vec<_>>(),
        "recoveries": recoveries.len(),
        "recovery_events": recoveries.iter().map(|r| json!({
            "t": jnum(r.t),
            "cause": r.cause.as_str(),
            "skipped": r.skipped,
        })).collect::<Vec<_>>(),
        "skipped_steps": skipped_steps,
    })
}

/// Replace non-finite numbers by JSON null.
fn jnum(v: f64) -> serde_json::Value {
    serde_json::Number::from_f64(v)
        .map(serde_json::Value::Number)
        .unwrap_or(serde_json::Value::Null)
}

/// The stderr warning for a run in which the filter failed on some steps even after its
/// recovery and skipped them (`None` when it skipped none). Printed by every front end, with
/// or without `--quiet`: a rating over a run whose updates were skipped says little about the
/// estimator, and only `summary.json`'s `skipped_steps` would tell otherwise.
pub fn skipped_steps_warning(source: &str, counters: Option<&reach::Counters>) -> Option<String> {
    let c = counters?;
    (c.skipped_steps > 0).then(|| {
        format!(
            "{source}: warning: the filter failed on {} of {} steps even after recovery and \
             skipped them ({} measurement updates done); the estimates did not use those \
             samples (summary.json: skipped_steps, recovery_events)",
            c.skipped_steps, c.steps, c.updates
        )
    })
}

/// The stderr warning for a run in which the filter diverged and recovered
/// (`reach::recovery`: a failed step, a windowed NIS above `nis_factor` times its bound for
/// `nis_updates` updates, or a biased window for `biased_updates`; `None` when it never did). Printed by every front end beside
/// [`skipped_steps_warning`], with or without `--quiet`: after a recovery the body's covariance
/// restarts from `P0`, and a run that needs one says that the model or the noise does not fit
/// the robot, which its final estimates alone do not show.
pub fn recoveries_warning(source: &str, counters: Option<&reach::Counters>) -> Option<String> {
    let c = counters?;
    (c.recoveries > 0).then(|| {
        format!(
            "{source}: warning: the filter diverged and recovered {} time{} in {} steps (its \
             body covariance restarted from P0, and its health's too after a `biased` one; \
             summary.json: recovery_events): a filter that needs this does not fit this \
             robot's model or noise well",
            c.recoveries,
            if c.recoveries == 1 { "" } else { "s" },
            c.steps
        )
    })
}

/// The warning for measurements that got no sample in the run (`rate = 1e-300`: one sample per
/// 1e300 s), else None: the filter ran without them. Given by `reach simulate` on stderr with or
/// without `--quiet`, and by Python's `reach.simulate` through `warnings.warn`, which gave none.
pub fn unsampled_warning(sc: &Scenario, rec: &RunRecord) -> Option<String> {
    let never: Vec<String> = (0..rec.measurement_names.len())
        .filter(|&j| rec.measurements.iter().all(|z| z[j].is_none()))
        .map(|j| rec.measurement_names[j].clone())
        .collect();
    (!never.is_empty()).then(|| {
        format!(
            "warning: {}: measurement(s) {} got no sample in the {} s run: the filter ran without \
             them (is the sensor's `rate` too low for the run?)",
            sc.source,
            crate::samples::first_names(&never),
            reach::error::Num(sc.duration)
        )
    })
}

/// Every end-of-run warning about the filter: [`recoveries_warning`], then
/// [`skipped_steps_warning`].
pub fn filter_warnings(source: &str, counters: Option<&reach::Counters>) -> Vec<String> {
    [
        recoveries_warning(source, counters),
        skipped_steps_warning(source, counters),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The per-actuator lines that end a run's report: the final estimate with its posterior
/// standard deviation, so that a health the sensors cannot resolve (a GPS-only fish ends at
/// 0.75 ± 0.2 on every actuator) does not read like a measurement. `truth`: the true (or the
/// log's) final health per actuator, and what to call it.
pub fn final_health_lines(
    last: Option<&reach::Estimate>,
    truth: Option<(&str, &[f64])>,
) -> Vec<String> {
    let Some(e) = last else {
        return Vec::new();
    };
    e.health
        .iter()
        .zip(&e.sd)
        .enumerate()
        .map(|(i, (h, sd))| {
            let t = truth
                .and_then(|(what, v)| v.get(i).map(|x| format!("{what} {x:.2}, ")))
                .unwrap_or_default();
            format!("  A{}: {t}estimated {h:.3} ± {sd:.3}", i + 1)
        })
        .collect()
}

/// The `summary.json` document.
pub fn summary_json(sc: &Scenario, rec: &RunRecord, extra: serde_json::Value) -> serde_json::Value {
    use serde_json::json;
    let mut doc = json!({
        "scenario": sc.name,
        "scenario_source": sc.source,
        "scenario_sha256": scenario_hash(sc),
        "seed": sc.seed,
        "version": VERSION,
        "duration_s": jnum(sc.duration),
        "dt_s": jnum(sc.dt),
        "truth_substeps": rec.truth_substeps,
    });
    if !rec.final_health_walk_sd.is_empty() {
        // With `[health_noise] adaptive` the walk the run ended on is the policy's state, so a
        // reader sees how far it moved from `q_health_sd`; with the fixed walk it is that.
        let sd: Vec<_> = rec.final_health_walk_sd.iter().map(|&v| jnum(v)).collect();
        doc["final_health_walk_sd"] = json!(sd);
    }
    if let Some(m) = &rec.metrics {
        let o = doc.as_object_mut().expect("object");
        o.insert("rating".into(), json!(m.rating.as_str()));
        o.insert(
            "rise_time_s".into(),
            m.rise_time_s.map_or(serde_json::Value::Null, jnum),
        );
        o.insert(
            "settling_time_s".into(),
            m.settling_time_s.map_or(serde_json::Value::Null, jnum),
        );
        o.insert("rms".into(), jnum(m.rms));
        o.insert("consistency_fraction".into(), jnum(m.consistency_fraction));
        o.insert("filter_state_dim".into(), json!(rec.state_dim));
        o.insert("filter_substeps".into(), json!(rec.filter_substeps));
        o.insert(
            "filter_structural_damping_s".into(),
            jnum(rec.filter_structural_damping),
        );

        o.insert(
            "jitter_retries".into(),
            json!(rec.filter_stats.map_or(0, |st| st.jitter_retries)),
        );
        if let Some(c) = &rec.counters {
            o.insert("estimator_counters".into(), json!(c));
        }
        let acts: Vec<serde_json::Value> = m
            .actuators
            .iter()
            .map(|a| {
                json!({
                    "actuator": a.actuator,
                    "true_health_final": jnum(a.true_health_final),
                    "change_time_s": a.change_time_s.map_or(serde_json::Value::Null, jnum),
                    "rise_time_s": a.rise_time_s.map_or(serde_json::Value::Null, jnum),
                    "settling_time_s": a.settling_time_s.map_or(serde_json::Value::Null, jnum),
                    "rms": jnum(a.rms),
                    "final_estimate": rec.estimate.last().map_or(serde_json::Value::Null, |e| jnum(e.health[a.actuator - 1])),
                })
            })
            .collect();
        o.insert("actuators".into(), json!(acts));
        if let serde_json::Value::Object(ar) = alarm_recovery_json(
            &rec.alarm_summary,
            &rec.alarms,
            &rec.recoveries,
            rec.counters.map_or(0, |c| c.skipped_steps),
        ) {
            o.extend(ar);
        }
    }
    if let (Some(o), serde_json::Value::Object(e)) = (doc.as_object_mut(), extra) {
        o.extend(e);
    }
    doc
}

/// The `timing.json` document: how long the run took on this machine. `wall_time_s` always;
/// with an estimator `filter_time_s`, `rtf` (the run's duration over the filter time) and the
/// per-stage budget `filter_stages_s`.
pub fn timing_json(sc: &Scenario, rec: &RunRecord) -> serde_json::Value {
    use serde_json::json;
    let mut doc = json!({ "wall_time_s": jnum(rec.wall_time.as_secs_f64()) });
    if !rec.estimate.is_empty() {
        let o = doc.as_object_mut().expect("object");
        let filter = rec.filter_time.as_secs_f64();
        o.insert("filter_time_s".into(), jnum(filter));
        o.insert("rtf".into(), jnum(sc.duration / filter.max(1e-12)));
        if let Some(st) = &rec.filter_stats {
            // Per-stage budget: where the filter's time goes.
            o.insert(
                "filter_stages_s".into(),
                json!({
                    "predict": jnum(st.predict_time.as_secs_f64()),
                    "process_model": jnum(st.process_time.as_secs_f64()),
                    "update": jnum(st.update_time.as_secs_f64()),
                    "measurement_model": jnum(st.measurement_time.as_secs_f64()),
                    "predicts": st.predicts,
                    "updates": st.updates,
                }),
            );
        }
    }
    doc
}

/// Write `timing.json`.
pub fn write_timing(dir: &Path, doc: &serde_json::Value) -> Result<(), OutputError> {
    let mut text = serde_json::to_string_pretty(doc).expect("JSON values always serialise");
    text.push('\n');
    write_atomic(dir.join("timing.json"), text.as_bytes())
}

/// Write `summary.json`.
pub fn write_summary(dir: &Path, doc: &serde_json::Value) -> Result<(), OutputError> {
    let mut text = serde_json::to_string_pretty(doc).expect("JSON values always serialise");
    text.push('\n');
    write_atomic(dir.join("summary.json"), text.as_bytes())
}

/// Write `run.mcap`.
pub fn write_mcap(dir: &Path, sc: &Scenario, rec: &RunRecord) -> Result<(), OutputError> {
    let mut mcap = McapRecorder::create(dir.join("run.mcap"), &rec.measurement_names)?;
    // The scenario was checked when read, so its [log] parses here.
    if let Some(origin) = crate::mcap_in::log_section(sc)
        .ok()
        .and_then(|l| l.gps_origin)
    {
        let gps_variance = sc
            .sensors
            .iter()
            .zip(&sc.filter_covariance)
            .find(|(s, _)| s.kind == assrsim::SensorKind::Gps)
            .and_then(|(_, r)| Some([*r.first()?, *r.get(1)?]));
        mcap.locate(origin, gps_variance)?;
    }
    let mut meta = BTreeMap::new();
    meta.insert("scenario".to_string(), sc.text.clone());
    meta.insert("scenario_name".to_string(), sc.name.clone());
    meta.insert("version".to_string(), VERSION.to_string());
    meta.insert("seed".to_string(), sc.seed.to_string());
    mcap.metadata("reach", meta);
    let mut next_alarm = 0;
    let n = sc.n_actuators();
    let filter_layout = actuator_spans(&sc.filter_design).unwrap_or_default();
    let truth_layout = actuator_spans(&sc.truth_design);
    for (k, &t) in rec.t.iter().enumerate() {
        let s = &rec.truth[k];
        if let Some(e) = rec.estimate.get(k) {
            mcap.health(t, &e.health, &e.sd, Some(&s.health))?;
            mcap.nis(
                t,
                e.nis,
                e.dof,
                e.window_mean,
                e.lower,
                e.upper,
                e.verdict_str(),
            )?;
        }
        // Alarm times are t_prev + dt, equal to t up to rounding.
        while let Some(a) = rec.alarms.get(next_alarm) {
            if a.t > t + 1e-9 {
                break;
            }
            mcap.alarm(t, a.actuator, a.kind.as_str(), a.probability)?;
            next_alarm += 1;
        }
        mcap.measurements(t, &rec.measurement_names, &rec.measurements[k])?;
        mcap.state(
            t, s.head[0], s.head[1], s.heading, s.com[0], s.com[1], &s.bends, &s.torques, &s.health,
        )?;
        let estimate = rec.estimated_nodes.get(k).map(Vec::as_slice);
        let truth = (!s.nodes.is_empty()).then_some(s.nodes.as_slice());
        let marks = match (truth, &truth_layout, estimate) {
            (Some(nodes), Some(l), _) => sensor_marks(sc, l, nodes),
            (None, _, Some(nodes)) => sensor_marks(sc, &filter_layout, nodes),
            _ => Vec::new(),
        };
        let (health, alarm) = match rec.estimate.get(k) {
            Some(e) => (e.health.clone(), e.alarms.clone()),
            None => (vec![f64::NAN; n], vec![false; n]),
        };
        mcap.scene(
            t,
            &BodyScene {
                truth,
                estimate,
                estimate_actuators: &filter_layout,
                health: &health,
                alarm: &alarm,
                sensors: &marks,
                estimate_head_covariance: rec.estimated_head_covariance.get(k).copied(),
            },
        )?;
    }
    mcap.finish()
}

/// First and last node of each actuator of a design's model (None if it does not build).
fn actuator_spans(design: &assrsim::FishDesign) -> Option<Vec<(usize, usize)>> {
    let m = assrsim::Model::new(design).ok()?;
    Some((0..m.n_actuators()).map(|k| m.actuator_nodes(k)).collect())
}

/// Where each sensor sits on a body: IMU and bend sensor at their actuator's arc-length
/// midpoint (the IMU site of `assrsim::sensors`), GPS on the head.
fn sensor_marks(sc: &Scenario, spans: &[(usize, usize)], nodes: &[[f64; 2]]) -> Vec<SensorMark> {
    let mid = |k: usize| -> Option<[f64; 2]> {
        let &(a, b) = spans.get(k)?;
        let ne = b - a;
        let i = a + ne / 2;
        let p = *nodes.get(i)?;
        if ne % 2 == 0 {
            Some(p)
        } else {
            let q = *nodes.get(i + 1)?;
            Some([0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])])
        }
    };
    sc.sensors
        .iter()
        .filter_map(|s| {
            let k = s.actuator.unwrap_or(1);
            let (kind, label, position) = match s.kind {
                assrsim::SensorKind::Gps => ("gps", "gps".to_string(), *nodes.first()?),
                assrsim::SensorKind::Imu => ("imu", format!("imu_{k}"), mid(k - 1)?),
                assrsim::SensorKind::Bend => ("bend", format!("bend_{k}"), mid(k - 1)?),
            };
            Some(SensorMark {
                kind,
                label,
                position,
            })
        })
        .collect()
}

/// A number of seconds for a figure label: at most three decimals, trailing zeros dropped.
fn secs(t: f64) -> String {
    let s = format!("{t:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("{s} s")
}

/// The sensors of a scenario for a title, grouped by kind in scenario order:
/// `bend on A1, A2, A3`, `GPS on the head`.
fn sensors_text(sc: &Scenario) -> String {
    let mut groups: Vec<(assrsim::SensorKind, Vec<usize>)> = Vec::new();
    for s in &sc.sensors {
        let acts = s.actuator.into_iter();
        match groups.iter_mut().find(|(k, _)| *k == s.kind) {
            Some((_, list)) => list.extend(acts),
            None => groups.push((s.kind, acts.collect())),
        }
    }
    groups
        .iter()
        .map(|(kind, acts)| match kind {
            assrsim::SensorKind::Gps => "GPS on the head".to_string(),
            k => {
                let name = if *k == assrsim::SensorKind::Imu {
                    "IMU"
                } else {
                    "bend"
                };
                let list: Vec<String> = acts.iter().map(|a| format!("A{a}")).collect();
                format!("{name} on {}", list.join(", "))
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Title and event markers of a run's figures.
///
/// The failures are the scenario's health events, or for a replayed log (`trial`) its logged
/// true health at the first sample and its changes after it. The ramp marker sits at the end of
/// the gait's amplitude ramp in the samples' time frame (`ramp_s + delay_s`), where the metrics
/// start at the earliest (`docs/design/experiment.md`).
pub fn run_annotations(
    sc: &Scenario,
    rec: &RunRecord,
    trial: Option<&str>,
    delay_s: f64,
) -> plot::RunAnnotations {
    use plot::{Marker, MarkerKind};
    let mut markers = Vec::new();
    let mut failures = Vec::new();
    // A replayed log's truth is its own `health_i` columns, not the scenario's events.
    if trial.is_none() && !sc.health.events.is_empty() {
        for e in &sc.health.events {
            let what = if e.ramp_s > 0.0 {
                format!(
                    "A{} → {} from {} over {}",
                    e.actuator,
                    e.value,
                    secs(e.time),
                    secs(e.ramp_s)
                )
            } else {
                format!("A{} → {} at {}", e.actuator, e.value, secs(e.time))
            };
            markers.push(Marker {
                t: e.time + delay_s,
                kind: MarkerKind::HealthChange,
                label: what.clone(),
            });
            failures.push(what);
        }
    } else if let Some(first) = rec.truth.first() {
        let h0 = &first.health;
        if h0.iter().all(|v| v.is_finite()) {
            let list: Vec<String> = h0.iter().map(|v| format!("{v}")).collect();
            failures.push(format!("true health [{}]", list.join(", ")));
            let truth: Vec<Vec<f64>> = rec.truth.iter().map(|s| s.health.clone()).collect();
            let t0 = rec.t.first().copied().unwrap_or(0.0);
            let changes = reach::metrics::change_times_of_series(&rec.t, &truth, h0[0]);
            for (i, c) in changes.iter().enumerate() {
                // The first sample's values are in the title; only later changes are events.
                let Some(tc) = c.filter(|&tc| tc > t0) else {
                    continue;
                };
                let k = rec.t.iter().position(|&t| t >= tc).unwrap_or(0);
                let what = format!("A{} → {} at {}", i + 1, truth[k][i], secs(tc));
                markers.push(Marker {
                    t: tc,
                    kind: MarkerKind::HealthChange,
                    label: what.clone(),
                });
                failures.push(what);
            }
        } else {
            failures.push("true health not logged".to_string());
        }
    }
    if failures.is_empty() {
        failures.push("no health change".to_string());
    }
    let ramp = sc.gait.ramp_s;
    if ramp > 0.0 {
        markers.push(Marker {
            t: ramp + delay_s,
            kind: MarkerKind::RampEnd,
            label: format!("torque ramp ends, {}", secs(ramp + delay_s)),
        });
    }
    let name = match trial {
        Some(file) => format!("{} ({})", file, sc.name),
        None => sc.name.clone(),
    };
    plot::RunAnnotations {
        title: format!("{name}: {}; {}", sensors_text(sc), failures.join(", ")),
        markers,
    }
}

/// Write `health.svg` and `nis.svg`, titled by [`run_annotations`]. `trial` names a replayed
/// log; `delay_s` is its measurement delay (0 for a simulation).
pub fn write_plots(
    dir: &Path,
    sc: &Scenario,
    rec: &RunRecord,
    trial: Option<&str>,
    delay_s: f64,
) -> Result<(), OutputError> {
    if rec.estimate.is_empty() {
        return Ok(());
    }
    let n_act = sc.n_actuators();
    let series = |f: &dyn Fn(usize, usize) -> f64| -> Vec<Vec<f64>> {
        (0..n_act)
            .map(|i| (0..rec.t.len()).map(|k| f(k, i)).collect())
            .collect()
    };
    let notes = run_annotations(sc, rec, trial, delay_s);
    let est = series(&|k, i| rec.estimate[k].health[i]);
    let sd = series(&|k, i| rec.estimate[k].sd[i]);
    let mut truth = series(&|k, i| rec.truth[k].health[i]);
    // A log without health columns has no truth to draw (or to name in the legend).
    if truth.iter().flatten().all(|v| !v.is_finite()) {
        truth.clear();
    }
    plot::health_svg(&dir.join("health.svg"), &notes, &rec.t, &est, &sd, &truth)?;
    let mean: Vec<Option<f64>> = rec.estimate.iter().map(|e| e.window_mean).collect();
    let lo: Vec<Option<f64>> = rec.estimate.iter().map(|e| e.lower).collect();
    let hi: Vec<Option<f64>> = rec.estimate.iter().map(|e| e.upper).collect();
    plot::nis_svg(&dir.join("nis.svg"), &notes, &rec.t, &mean, &lo, &hi)
}

/// Write every requested output of a run into `dir` (created if needed), as one set.
/// `replayed` is the log and delay (s) of a `reach replay`: such a run has no truth to write,
/// and its figures name the log.
pub fn write_all(
    dir: &Path,
    sc: &Scenario,
    rec: &RunRecord,
    outputs: Outputs,
    extra_summary: serde_json::Value,
    replayed: Option<(&str, f64)>,
) -> Result<(), OutputError> {
    let created = !dir.exists();
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let set = FileSet::begin();
    let result = write_run_files(dir, sc, rec, outputs, extra_summary, replayed, &set)
        .and_then(|()| set.commit());
    // A directory this run made and failed to fill would be left behind empty.
    if result.is_err() && created {
        let _ = std::fs::remove_dir(dir);
    }
    result
}

fn write_run_files(
    dir: &Path,
    sc: &Scenario,
    rec: &RunRecord,
    outputs: Outputs,
    extra_summary: serde_json::Value,
    replayed: Option<(&str, f64)>,
    set: &FileSet,
) -> Result<(), OutputError> {
    let n_act = sc.n_actuators();
    let mut written = vec!["summary.json"];
    if outputs.csv {
        if replayed.is_none() {
            write_truth(dir, rec, n_act)?;
            written.push("truth.csv");
        } else {
            write_measurements(dir, rec)?;
        }
        written.push("measurements.csv");
        if !rec.estimate.is_empty() {
            write_estimate(dir, rec, n_act)?;
            write_alarms(dir, rec)?;
            written.extend(["estimate.csv", "alarms.csv"]);
            if rec.metrics.is_some() {
                written.push("metrics.csv");
            }
        }
    }
    if outputs.mcap {
        write_mcap(dir, sc, rec)?;
        written.push("run.mcap");
    }
    if outputs.svg {
        let (log, delay_s) = replayed.map_or((None, 0.0), |(f, d)| (Some(f), d));
        write_plots(dir, sc, rec, log, delay_s)?;
        written.extend(["health.svg", "nis.svg"]);
    }
    if outputs.timing {
        write_timing(dir, &timing_json(sc, rec))?;
        written.push("timing.json");
    }
    // The summary goes last: its presence means every other output is complete.
    write_summary(dir, &summary_json(sc, rec, extra_summary))?;
    remove_stale(set, dir, &written);
    Ok(())
}

/// Every file `reach simulate` or `reach replay` may write in its output directory.
pub const RUN_FILES: [&str; 10] = [
    "truth.csv",
    "measurements.csv",
    "estimate.csv",
    "metrics.csv",
    "alarms.csv",
    "summary.json",
    "timing.json",
    "run.mcap",
    "health.svg",
    "nis.svg",
];

/// Once a run has written `written` (names from [`RUN_FILES`]), remove the other run files an
/// earlier run left in `dir`. A `--truth-only` run into the directory of a full one otherwise
/// left the old `estimate.csv` beside the new `summary.json`, which vouches for what is beside
/// it. Removed with the set's commit, so a failed run changes nothing old.
pub fn remove_stale(set: &FileSet, dir: &Path, written: &[&str]) {
    for name in RUN_FILES.iter().filter(|n| !written.contains(n)) {
        set.remove(dir.join(name));
    }
}
