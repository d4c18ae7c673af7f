//! A run's files: its result row (`runs/<id>.csv`) and its series, written and read back.

use std::path::{Path, PathBuf};

use crate::output::OutputError;
use reach::metrics::Rating;

use super::*;

pub(super) fn runs_dir(dir: &Path) -> PathBuf {
    dir.join("runs")
}

pub(super) fn io_err(path: &Path, source: std::io::Error) -> StudyError {
    StudyError::Output(OutputError::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub(super) fn csv_opt(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite())
        .map_or(String::new(), |x| format!("{x}"))
}

pub(super) const RUNS_HEADER: &str = "study,sensor,placement,gait,failed_actuator,seed,rise_time_s,settling_time_s,rms,rating,consistency_fraction,final_health_sd,health_bound";

pub(super) fn row_line(r: &RunRow) -> String {
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
    )
}

pub(super) fn parse_row(path: &Path, text: &str) -> Result<RunRow, StudyError> {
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
    if f.len() != 13 {
        return Err(bad(format!("line 2: expected 13 fields, got {}", f.len())));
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
    })
}

/// Series kept for a study's figures: t, estimate and truth of the failed actuator, windowed NIS
/// and its bounds.
pub(super) struct Series {
    pub(super) t: Vec<f64>,
    pub(super) est: Vec<f64>,
    pub(super) truth: Vec<f64>,
    pub(super) mean: Vec<Option<f64>>,
    pub(super) lower: Vec<Option<f64>>,
    pub(super) upper: Vec<Option<f64>>,
}

pub(super) const SERIES_HEADER: &str =
    "t,health_hat,health_true,nis_window_mean,nis_lower,nis_upper";

pub(super) fn read_series(path: &Path) -> Result<Series, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    parse_series(path, &text, None)
}

/// `rows`, when known, is the number of samples the run writes (`execute`: one per step from
/// t = 0): a series cut at a line boundary reads row by row, and with its header alone the run
/// was drawn as no curve at all.
pub(super) fn parse_series(
    path: &Path,
    text: &str,
    rows: Option<usize>,
) -> Result<Series, StudyError> {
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

pub(super) const TIMING_HEADER: &str = "rtf";

/// A run's wall-clock record (`runs/<id>.timing.csv`, written with `--timing`): the filter's
/// real-time factor. Apart from the row, which is deterministic, so that the same plan and seed
/// give the same bytes; two copies of one run may differ here alone.
pub(super) fn timing_path(dir: &Path, id: &str) -> PathBuf {
    runs_dir(dir).join(format!("{id}.timing.csv"))
}

pub(super) fn timing_text(rtf: f64) -> String {
    format!("{TIMING_HEADER}\n{}\n", csv_opt(Some(rtf)))
}

/// The real-time factor a run's timing file holds.
pub(super) fn parse_timing(path: &Path, text: &str) -> Result<f64, StudyError> {
    let bad = |m: String| StudyError::Invalid {
        path: path.to_path_buf(),
        message: m,
    };
    let mut lines = without_bom(text).lines().filter(|l| !l.trim().is_empty());
    if lines.next().map(str::trim_end) != Some(TIMING_HEADER) {
        return Err(bad(format!(
            "a run's timing file starts with the header `{TIMING_HEADER}`"
        )));
    }
    let cell = lines
        .next()
        .ok_or_else(|| bad("no data row".into()))?
        .trim_end();
    if lines.next().is_some() {
        return Err(bad(
            "a run's timing file holds one data row, this one more".into()
        ));
    }
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(bad(format!(
            "line 2, column rtf: `{cell}` is not a positive finite number"
        ))),
    }
}
