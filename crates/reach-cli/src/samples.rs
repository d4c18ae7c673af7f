//! A log as the estimator sees it, whatever file it came from: one time and one value per
//! measurement row of the scenario (`bend_2`, `imu_3_ax`, ...; NaN = no sample) per sample.
//!
//! `reach replay` reads every input into a [`SampleLog`] and feeds that: a trial log through
//! its [`Feed`] (calibration applied), a CSV whose columns are the scenario's measurement names
//! (`reach simulate`'s `measurements.csv` of any sensors), or an MCAP file ([`crate::mcap_in`]).

use std::path::Path;

use crate::calibrate::Calibration;
use crate::log_input::{Feed, scenario_for_columns};
use crate::scenario::Scenario;
use crate::trial::{BadRow, TrialLog};

/// Samples of a log on the scenario's measurement rows.
#[derive(Debug, Clone)]
pub struct SampleLog {
    /// Where it came from, for messages.
    pub file: String,
    /// The scenario's measurement names, one per entry of each `z` row.
    pub names: Vec<String>,
    /// Sample times, strictly increasing. Units: s.
    pub t: Vec<f64>,
    /// Values per sample (NaN = no sample of that row).
    pub z: Vec<Vec<f64>>,
    /// Known health per sample, when the log carries it (metrics only). Units: 1.
    pub health: Option<Vec<Vec<f64>>>,
    /// Rows dropped by `--skip-bad-rows` (trial logs only).
    pub skipped: Vec<BadRow>,
}

impl SampleLog {
    /// A trial log through its [`Feed`] (raw columns through the calibration).
    pub fn from_trial(
        sc: &Scenario,
        log: &TrialLog,
        calibration: Option<&Calibration>,
    ) -> Result<SampleLog, String> {
        let feed =
            Feed::new(sc, &log.header, calibration).map_err(|m| format!("{}: {m}", log.file))?;
        let mut present = vec![false; feed.dim()];
        let z = log
            .rows
            .iter()
            .map(|r| {
                let mut z = vec![0.0; feed.dim()];
                feed.fill(r, &mut z, &mut present);
                for (v, p) in z.iter_mut().zip(&present) {
                    if !p {
                        *v = f64::NAN;
                    }
                }
                z
            })
            .collect();
        Ok(SampleLog {
            file: log.file.clone(),
            names: measurement_names(sc),
            t: log.rows.iter().map(|r| r.t).collect(),
            z,
            health: log.header.has_health().then(|| {
                log.rows
                    .iter()
                    .map(|r| r.health.clone().unwrap_or_default())
                    .collect()
            }),
            skipped: log.skipped.clone(),
        })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether the log has no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The median sample period. Units: s.
    pub fn period(&self) -> f64 {
        let mut d: Vec<f64> = self.t.windows(2).map(|w| w[1] - w[0]).collect();
        d.sort_by(f64::total_cmp);
        d.get(d.len() / 2).copied().unwrap_or(f64::NAN)
    }

    /// Whether every measurement row is a bend angle (what `reach stream`'s trial-log rows carry).
    pub fn bend_only(&self) -> bool {
        self.names.iter().all(|n| n.starts_with("bend_"))
    }

    /// The log as trial-log CSV (`t,bend_1..bend_n`, empty = no sample) for a scenario whose
    /// sensors are all bend sensors; `None` otherwise.
    pub fn to_trial_csv(&self, sc: &Scenario) -> Option<String> {
        if !self.bend_only() {
            return None;
        }
        let n = sc.n_actuators();
        let mut col = Vec::with_capacity(self.names.len());
        for s in &sc.sensors {
            col.push(s.actuator? - 1);
        }
        let mut out = String::from("t");
        for k in 1..=n {
            out.push_str(&format!(",bend_{k}"));
        }
        out.push('\n');
        for (t, z) in self.t.iter().zip(&self.z) {
            let mut row = vec![String::new(); n];
            for (&c, v) in col.iter().zip(z) {
                if v.is_finite() {
                    row[c] = format!("{v}");
                }
            }
            out.push_str(&format!("{t},{}\n", row.join(",")));
        }
        Some(out)
    }
}

/// The scenario's measurement names in measurement-vector order.
pub fn measurement_names(sc: &Scenario) -> Vec<String> {
    sc.sensors
        .iter()
        .flat_map(|s| s.component_names())
        .collect()
}

/// Whether a CSV header names measurement columns a trial log does not have (`imu_*`, `gps_*`):
/// such a file is read by [`parse_measurement_csv`].
pub fn is_measurement_header(header: &str) -> bool {
    header
        .split(',')
        .map(str::trim)
        .any(|c| c.starts_with("imu_") || c.starts_with("gps_"))
}

/// A CSV with header `t` and the scenario's measurement names in any order (`reach simulate`'s
/// `measurements.csv`): every name of the scenario must be a column and no other column may
/// appear; an empty cell is no sample; times strictly increase.
pub fn parse_measurement_csv(text: &str, file: &str, sc: &Scenario) -> Result<SampleLog, String> {
    let names = measurement_names(sc);
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().ok_or(format!("{file}: the file is empty"))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols.first() != Some(&"t") {
        return Err(format!(
            "{file}: line 1 (header): the first column must be `t`"
        ));
    }
    let mut index = Vec::with_capacity(names.len());
    for n in &names {
        let j = cols.iter().position(|c| c == n).ok_or(format!(
            "{file}: line 1 (header): the scenario ({}) measures `{n}` but the file has no such column",
            sc.source
        ))?;
        index.push(j);
    }
    if let Some(c) = cols[1..].iter().find(|c| !names.iter().any(|n| n == *c)) {
        return Err(format!(
            "{file}: line 1 (header): column `{c}` is not a measurement of the scenario ({}): {names:?}",
            sc.source
        ));
    }
    let mut t = Vec::new();
    let mut z = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let line_no = i + 1;
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(format!(
                "{file}: line {line_no}: expected {} columns, got {}",
                cols.len(),
                f.len()
            ));
        }
        let num = |j: usize| -> Result<f64, String> {
            match f[j].parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!(
                    "{file}: line {line_no}: column {}: not a finite number: {:?}",
                    cols[j], f[j]
                )),
            }
        };
        let ti = num(0)?;
        if let Some(&prev) = t.last() {
            if ti <= prev {
                return Err(format!(
                    "{file}: line {line_no}: column t: time {ti} does not increase (previous row: {prev})"
                ));
            }
        }
        let row = index
            .iter()
            .map(|&j| {
                if f[j].is_empty() {
                    Ok(f64::NAN)
                } else {
                    num(j)
                }
            })
            .collect::<Result<Vec<f64>, String>>()?;
        t.push(ti);
        z.push(row);
    }
    if t.len() < 2 {
        return Err(format!(
            "{file}: needs at least two data rows, found {}",
            t.len()
        ));
    }
    Ok(SampleLog {
        file: file.into(),
        names,
        t,
        z,
        health: None,
        skipped: Vec::new(),
    })
}

/// How [`open_log`] reads a log.
#[derive(Debug, Clone, Copy, Default)]
pub struct OpenOptions<'a> {
    /// The scenario (`--config`); without it the recording's own or the embedded one for the
    /// log's bend-sensor count.
    pub config: Option<&'a Scenario>,
    /// Raw bend outputs to angles (`--calibration`).
    pub calibration: Option<&'a Calibration>,
    /// Where the calibration came from, for messages.
    pub calibration_path: Option<&'a Path>,
    /// Drop bad rows of a trial log instead of refusing the log (`--skip-bad-rows`).
    pub skip_bad_rows: bool,
    /// Refuse unknown columns of a trial log instead of naming them (`--strict`).
    pub strict: bool,
}

/// A log opened for replay, with what the front end should say about it.
#[derive(Debug, Clone)]
pub struct OpenedLog {
    /// The scenario the log is replayed on.
    pub scenario: Scenario,
    /// Its samples.
    pub log: SampleLog,
    /// Which embedded or recorded scenario was chosen, when `config` was not given (stderr,
    /// unless quiet).
    pub scenario_note: Option<String>,
    /// Unknown columns ignored and gaps of many periods (stderr, always).
    pub warnings: Vec<String>,
}

/// At most this many gaps are listed one by one; the rest are counted in one line.
const LISTED_GAPS: usize = 10;

/// Open a log for `reach replay` and `reach.replay`: MCAP (by its magic bytes), a CSV of
/// measurement columns, or a trial log, read once. A trial log also gets the trial checks:
/// unknown columns (named, or refused with `strict`) and, for raw columns, the calibration's
/// sensor count. Every error is bad input (exit 2) and names the file.
pub fn open_log(path: &Path, opts: &OpenOptions) -> Result<OpenedLog, String> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| format!("{file}: cannot read: {e}"))?;
    let mut warnings = Vec::new();
    let (scenario, log, scenario_note) = if crate::mcap_in::is_mcap(&bytes) {
        let raw = crate::mcap_in::McapLog::parse(&bytes, &file).map_err(|e| e.to_string())?;
        let (sc, note) = match opts.config {
            Some(sc) => (sc.clone(), None),
            None => raw.default_scenario().map_err(|e| e.to_string())?,
        };
        let log = raw
            .samples(&sc, opts.calibration)
            .map_err(|e| e.to_string())?;
        (sc, log, note)
    } else {
        let text = String::from_utf8(bytes).map_err(|_| {
            format!("{file}: neither MCAP (no MCAP magic) nor a CSV text file (not valid UTF-8)")
        })?;
        let first = text
            .trim_start_matches('\u{feff}')
            .lines()
            .next()
            .unwrap_or("");
        if is_measurement_header(first) {
            let sc = opts.config.cloned().ok_or(format!(
                "{file}: the log has imu/gps columns: give the scenario that recorded it (--config)"
            ))?;
            let log = parse_measurement_csv(&text, &file, &sc)?;
            (sc, log, None)
        } else {
            let trial = crate::trial::parse_trial(&text, &file, opts.skip_bad_rows)
                .map_err(|e| e.to_string())?;
            if opts.strict {
                trial.header.check_strict(&trial.file)?;
            } else if let Some(note) = trial.header.unknown_note(&trial.file) {
                warnings.push(note);
            }
            check_calibration_count(&trial, opts.calibration, opts.calibration_path)?;
            let (sc, note) = match opts.config {
                Some(sc) => (sc.clone(), None),
                None => {
                    let (sc, note) = scenario_for_columns(trial.header.n);
                    (sc, Some(note))
                }
            };
            let log = SampleLog::from_trial(&sc, &trial, opts.calibration)?;
            (sc, log, note)
        }
    };
    let gaps: Vec<String> = log
        .t
        .windows(2)
        .filter_map(|w| crate::log_input::gap_warning(&log.file, None, w[0], w[1], scenario.dt))
        .collect();
    let more = gaps.len().saturating_sub(LISTED_GAPS);
    warnings.extend(gaps.into_iter().take(LISTED_GAPS));
    if more > 0 {
        warnings.push(format!("{}: {more} more gaps not listed", log.file));
    }
    Ok(OpenedLog {
        scenario,
        log,
        scenario_note,
        warnings,
    })
}

/// A raw log needs a calibration with one curve per sensor column (naming both files).
pub fn check_calibration_count(
    log: &TrialLog,
    calibration: Option<&Calibration>,
    calibration_path: Option<&Path>,
) -> Result<(), String> {
    if let (crate::trial::SignalKind::Raw, Some(c), Some(p)) =
        (log.header.signal, calibration, calibration_path)
    {
        if c.sensor.len() != log.header.n {
            return Err(format!(
                "{}: {} sensors, but the log {} has {} raw columns",
                p.display(),
                c.sensor.len(),
                log.file,
                log.header.n
            ));
        }
    }
    Ok(())
}

/// `reach stream`'s input: the reader as is for a trial log, or, when it starts with the MCAP
/// magic, the whole MCAP file read and turned into trial-log rows (`t,bend_1..bend_n`, bend
/// values already calibrated, so no calibration is applied again). A stream carries bend
/// sensors only: an MCAP log whose scenario measures anything else is refused (replay it).
/// Returns the reader and the scenario (the recording's own when none is given).
#[allow(clippy::type_complexity)]
pub fn stream_input<R: std::io::BufRead + Send + 'static>(
    mut input: R,
    config: Option<Scenario>,
    calibration: Option<&Calibration>,
) -> Result<(Box<dyn std::io::BufRead + Send>, Option<Scenario>), String> {
    let head = input
        .fill_buf()
        .map_err(|e| format!("<stdin>: cannot read: {e}"))?;
    if !crate::mcap_in::is_mcap(head) {
        return Ok((Box::new(input), config));
    }
    let mut bytes = Vec::new();
    input
        .read_to_end(&mut bytes)
        .map_err(|e| format!("<stdin>: cannot read: {e}"))?;
    let raw = crate::mcap_in::McapLog::parse(&bytes, "<stdin>").map_err(|e| e.to_string())?;
    let sc = match config {
        Some(sc) => sc,
        None => {
            let (sc, note) = raw.default_scenario().map_err(|e| e.to_string())?;
            if let Some(n) = note {
                eprintln!("{n}");
            }
            sc
        }
    };
    let log = raw.samples(&sc, calibration).map_err(|e| e.to_string())?;
    let csv = log.to_trial_csv(&sc).ok_or(format!(
        "<stdin>: the scenario ({}) measures {:?}; reach stream takes bend sensors only (use reach replay for IMU logs)",
        sc.source, log.names
    ))?;
    Ok((Box::new(std::io::Cursor::new(csv.into_bytes())), Some(sc)))
}
