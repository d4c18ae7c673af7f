//! Trial logs (`docs/design/formats.md`, "Trial log"): the laboratory's recorded sensor samples.
//!
//! A log is CSV with a header: `t` (s, strictly increasing), then either `raw_1..raw_n` (sensor
//! outputs, to be mapped through a calibration) or `bend_1..bend_n` (angles, rad), optional
//! `health_1..health_n` (known pump fraction, for metrics only) and optional `flow_1..flow_n`.
//! An empty sensor or health cell is a missing value (no sample), so `reach simulate`'s
//! `measurements.csv` of bend sensors is a trial log too.
//! Parsing is line-based so that `reach replay` (whole files) and `reach stream` (one line as it
//! arrives) share one reader and report errors the same way: by line and column.

use std::path::Path;

use reach::error::Num;

use crate::calibrate::{Calibration, SensorCalibration};
use serde::Serialize;

/// What the sensor columns hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SignalKind {
    /// Raw sensor outputs (`raw_i`), mapped to angles by a calibration.
    Raw,
    /// Bend angles (`bend_i`). Units: rad.
    Bend,
}

/// The largest bend angle a log may give: a full turn of the actuator. Units: rad. A soft
/// actuator bends a few tenths of a radian; a log written in degrees gives tens, which the
/// estimator would take as a failure of the body rather than of the log.
pub const MAX_BEND_RAD: f64 = std::f64::consts::TAU;

/// Why a bend angle `v` (rad) read from a log beyond [`MAX_BEND_RAD`] is refused, else None.
pub fn implausible_bend(v: f64) -> Option<String> {
    (v.abs() > MAX_BEND_RAD).then(|| {
        format!(
            "a bend angle of {} rad lies beyond ±2π rad (a full turn of the actuator): are the \
             angles in degrees?",
            Num(v)
        )
    })
}

/// Why the angle `v` (rad) that a calibration makes of a raw output is refused, else None.
pub fn implausible_calibrated_bend(v: f64) -> Option<String> {
    (v.abs() > MAX_BEND_RAD).then(|| {
        format!(
            "the angle {} rad, beyond ±2π rad (a full turn of the actuator): is the \
             calibration this sensor's?",
            Num(v)
        )
    })
}

/// A trial-log problem. Every variant names the file and the line (1-based, the header is
/// line 1).
#[derive(Debug, Clone, thiserror::Error)]
pub enum TrialError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// File name.
        file: String,
        /// Underlying error text.
        message: String,
    },
    /// The header is missing or wrong.
    #[error("{file}: line {line} (header): {message}")]
    Header {
        /// File name.
        file: String,
        /// Line of the header (1-based; blank lines may precede it).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A data row is malformed.
    #[error("{file}: line {}: {}", .row.line, .row.describe())]
    Row {
        /// File name.
        file: String,
        /// The bad row.
        row: BadRow,
    },
}

/// A rejected data row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BadRow {
    /// 1-based line number in the file.
    pub line: usize,
    /// Column name, where the problem is in one column.
    pub column: Option<String>,
    /// What is wrong.
    pub reason: String,
}

impl BadRow {
    /// The row without the hint that `replay --skip-bad-rows` would drop it, for a command
    /// that has no such option.
    pub fn without_skip_hint(mut self) -> BadRow {
        self.reason = self.reason.replace(crate::row_times::SKIP_HINT, "");
        self
    }

    /// `column raw_2: not a number: "abc"` or the bare reason.
    pub fn describe(&self) -> String {
        match &self.column {
            Some(c) => format!("column {c}: {}", self.reason),
            None => self.reason.clone(),
        }
    }
}

/// The column layout of a log, from its header.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialHeader {
    /// Column names as written.
    pub columns: Vec<String>,
    /// Raw outputs or angles.
    pub signal: SignalKind,
    /// Number of sensors (= actuators).
    pub n: usize,
    /// Columns REACH does not know, as written: ignored (the front ends name them on stderr,
    /// or refuse the log with `--strict`).
    pub unknown: Vec<String>,
    sensor_cols: Vec<usize>,
    health_cols: Option<Vec<usize>>,
    flow_cols: Option<Vec<usize>>,
}

/// One parsed data row.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRow {
    /// Sample time. Units: s.
    pub t: f64,
    /// Sensor values (raw outputs, or angles in rad).
    pub signal: Vec<f64>,
    /// Known health, when the log carries it. Units: 1.
    pub health: Option<Vec<f64>>,
    /// Pump flow, when the log carries it. Units: ml/min.
    pub flow: Option<Vec<f64>>,
}

fn numbered_columns(cols: &[String], prefix: &str) -> Result<Option<Vec<usize>>, String> {
    let mut found: Vec<(usize, usize)> = Vec::new();
    for (j, c) in cols.iter().enumerate() {
        if let Some(rest) = c.strip_prefix(prefix).and_then(|r| r.strip_prefix('_')) {
            let i: usize = rest
                .parse()
                .map_err(|_| format!("column `{c}`: expected {prefix}_<number>"))?;
            if i == 0 {
                return Err(format!("column `{c}`: numbering starts at 1"));
            }
            found.push((i, j));
        }
    }
    if found.is_empty() {
        return Ok(None);
    }
    found.sort();
    for (k, &(i, _)) in found.iter().enumerate() {
        if i != k + 1 {
            return Err(format!(
                "columns {prefix}_1..{prefix}_{} are not complete (found {prefix}_{i} at position {})",
                found.len(),
                k + 1
            ));
        }
    }
    Ok(Some(found.into_iter().map(|(_, j)| j).collect()))
}

/// The column names of a header line (both CSV layouts): a UTF-8 byte-order mark and a CRLF
/// ending are accepted; the first column must be `t`, and every column needs a distinct name.
pub fn header_columns(line: &str) -> Result<Vec<String>, String> {
    let line = line
        .trim_start_matches('\u{feff}')
        .trim_end_matches(['\r', '\n']);
    // The whole file is one line then, and the error was about its cells (`column `1` appears
    // twice`), not its line ends.
    if line.contains('\r') {
        return Err(CR_ONLY.into());
    }
    let columns: Vec<String> = line.split(',').map(|c| csv_cell(c).to_string()).collect();
    if columns.first().map(String::as_str) != Some("t") {
        let first = columns.first().map_or("", |c| c.as_str());
        // pandas' `to_csv` and R's `write.csv` write the row index first, unnamed, by default:
        // told "got ``", the lab had nothing to go on (sweep 13).
        if first.is_empty() && columns.get(1).map(String::as_str) == Some("t") {
            return Err(
                "the first column must be `t`, got an unnamed column before it: a row index, as \
                 pandas' `to_csv` and R's `write.csv` write by default; write the log without \
                 it (`index=False`, `row.names = FALSE`) or delete that column"
                    .into(),
            );
        }
        return Err(format!(
            "the first column must be `t`, got `{first}`{}",
            header_hint(first)
        ));
    }
    if let Some(j) = columns.iter().position(String::is_empty) {
        return Err(format!("column {} has no name", j + 1));
    }
    for (j, c) in columns.iter().enumerate() {
        if columns[..j].contains(c) {
            return Err(format!("column `{c}` appears twice"));
        }
    }
    Ok(columns)
}

/// A cell as a message quotes it: whole when short, else its start and its length. A 3 MB
/// cell of digits overflowed to inf and `replay` printed all of it as its error line.
pub(crate) fn quoted_cell(s: &str) -> String {
    const MAX: usize = 40;
    if s.len() <= MAX {
        return format!("{s:?}");
    }
    let end = (0..=MAX)
        .rev()
        .find(|&i| s.is_char_boundary(i))
        .unwrap_or(0);
    format!("{:?}... ({} bytes)", &s[..end], s.len())
}

/// The error for a header line with a CR inside: a file with classic Mac line ends.
/// One cell of a CSV line, trimmed, with RFC 4180's enclosing double quotes removed: R's
/// `write.csv` quotes every column name and pandas' `QUOTE_ALL` every cell, and `"0.1"` is the
/// same cell as `0.1` in that standard. A quote anywhere else is left in place, so the cell is
/// then refused as not a number or not a column name (no cell of these logs holds a comma or
/// a quote).
pub(crate) fn csv_cell(cell: &str) -> &str {
    let c = cell.trim();
    match c.strip_prefix('"').and_then(|c| c.strip_suffix('"')) {
        Some(inner) if !inner.contains('"') => inner.trim(),
        _ => c,
    }
}

pub(crate) const CR_ONLY: &str = "the lines end with a bare CR (classic Mac line ends, Excel's \
                                  \"CSV (Macintosh)\"): save the file with LF or CRLF line ends";

/// What a lab's other CSV dialects look like from the first column, said in the error rather
/// than guessed at: a semicolon file may carry decimal commas, so it is not read as if it were
/// comma-separated.
pub(crate) fn header_hint(first: &str) -> &'static str {
    if first.starts_with("t;") {
        " (the columns are separated by `;`: REACH reads comma-separated logs, with `.` decimals)"
    } else if first.starts_with("t\t") {
        " (the columns are separated by tabs: REACH reads comma-separated logs)"
    } else if first == "'t'" {
        " (the column names are in single quotes: CSV quotes with `\"`, or write them without quotes)"
    } else if first == "T" {
        " (column names are lower case: `t`, `bend_1`, `raw_1`, ...)"
    } else if first.starts_with('#') {
        " (comment lines are not part of the format: remove the lines before the header)"
    } else {
        ""
    }
}

impl TrialHeader {
    /// Parse the header line. A UTF-8 byte-order mark and a CRLF ending are accepted.
    pub fn parse(line: &str) -> Result<TrialHeader, String> {
        let columns = header_columns(line)?;
        // Before either is numbered: `t,bend_1,raw_2,bend_3` was refused as "columns
        // raw_1..raw_1 are not complete", and advised a scenario for sensors on some
        // actuators, when it mixes two kinds of signal.
        let first = |prefix: &str| columns.iter().find(|c| c.starts_with(prefix));
        if let (Some(r), Some(b)) = (first("raw_"), first("bend_")) {
            return Err(format!(
                "give raw_i or bend_i columns, not both (found `{r}` and `{b}`): a log holds \
                 either raw sensor outputs or angles"
            ));
        }
        // A lab robot with sensors on some actuators only (`t,raw_1,raw_3,raw_4`) was told that
        // raw_2 is missing, a sensor it does not have; bend angles of such a robot are read as a
        // measurement table, raw outputs are not (the calibration numbers every actuator).
        let raw = numbered_columns(&columns, "raw").map_err(|e| {
            if e.contains("not complete") {
                format!(
                    "{e}: raw_i columns number the sensors from raw_1, one per actuator as a \
                     calibration does, so raw outputs of sensors on some actuators only cannot \
                     be read; give their calibrated angles as bend_k columns (a measurement \
                     table, read with --config)"
                )
            } else {
                e
            }
        })?;
        let bend = numbered_columns(&columns, "bend")?;
        let (signal, sensor_cols) = match (raw, bend) {
            (Some(_), Some(_)) => return Err("give raw_i or bend_i columns, not both".into()),
            (Some(r), None) => (SignalKind::Raw, r),
            (None, Some(b)) => (SignalKind::Bend, b),
            (None, None) => {
                return Err("missing required columns raw_1..raw_n or bend_1..bend_n".into());
            }
        };
        let n = sensor_cols.len();
        // One per sensor column or none: `health_2` alone was refused as "columns
        // health_1..health_1 are not complete", with advice to give a scenario for sensors on
        // some actuators, which cannot help (the sweep of 2026-12-25).
        let per_sensor = |prefix: &str| {
            numbered_columns(&columns, prefix).map_err(|e| {
                format!(
                    "{e}: {prefix}_i columns come one per sensor column ({prefix}_1..{prefix}_{n}) \
                     or not at all"
                )
            })
        };
        let health_cols = per_sensor("health")?;
        let flow_cols = per_sensor("flow")?;
        for (name, c) in [("health", &health_cols), ("flow", &flow_cols)] {
            if let Some(c) = c {
                if c.len() != n {
                    return Err(format!(
                        "{name}_i columns: {} of them for {n} sensors",
                        c.len()
                    ));
                }
            }
        }
        let known: Vec<usize> = std::iter::once(0)
            .chain(sensor_cols.iter().copied())
            .chain(health_cols.iter().flatten().copied())
            .chain(flow_cols.iter().flatten().copied())
            .collect();
        let unknown: Vec<String> = (0..columns.len())
            .filter(|j| !known.contains(j))
            .map(|j| columns[j].clone())
            .collect();
        Ok(TrialHeader {
            columns,
            signal,
            n,
            unknown,
            sensor_cols,
            health_cols,
            flow_cols,
        })
    }

    /// Parse one data line (`line_no` 1-based). `last_t` is the time of the previous accepted
    /// row, which this one must exceed.
    pub fn parse_row(
        &self,
        line: &str,
        line_no: usize,
        last_t: Option<f64>,
    ) -> Result<TrialRow, BadRow> {
        let cells = Cells::split(line, &self.columns, line_no)?;
        let t = cells.time(last_t)?;
        let many = |cols: &[usize]| {
            cols.iter()
                .map(|&j| cells.optional(j))
                .collect::<Result<Vec<f64>, BadRow>>()
        };
        let health = match self.health_cols.as_deref() {
            Some(cols) => {
                let h = many(cols)?;
                // Known health is a fraction of full torque, as in a scenario's [[health]].
                if let Some(k) = h.iter().position(|&v| v < 0.0) {
                    return Err(cells.bad(
                        cols[k],
                        format!("health {} is negative (0 = failed, 1 = full torque)", h[k]),
                    ));
                }
                // A health of 1e300 was accepted and made the metrics' RMS overflow to null;
                // one of 50 or 100 is a percentage.
                let max = reach::config::MAX_HEALTH_BOUND;
                if let Some(k) = h.iter().position(|&v| v > max) {
                    return Err(cells.bad(
                        cols[k],
                        format!(
                            "health {} is more than {max} times full torque (0 = failed, 1 = \
                             full torque): is the column in percent?",
                            Num(h[k])
                        ),
                    ));
                }
                Some(h)
            }
            None => None,
        };
        let signal = many(&self.sensor_cols)?;
        if self.signal == SignalKind::Bend {
            for (&j, &v) in self.sensor_cols.iter().zip(&signal) {
                if let Some(why) = implausible_bend(v) {
                    return Err(cells.bad(j, why));
                }
            }
        }
        Ok(TrialRow {
            t,
            signal,
            health,
            flow: self.flow_cols.as_deref().map(many).transpose()?,
        })
    }

    /// A raw value of `row` (line `line_no`) that `calibration` maps to no finite angle, as a
    /// bad row. The estimator took such an angle for a missing sample, silently: a raw `1e200`
    /// (or any output through `c1 = 1e300`) overflows the quadratic. A calibration of another
    /// sensor count is refused elsewhere, naming both counts.
    pub fn check_calibrated(
        &self,
        row: &TrialRow,
        line_no: usize,
        calibration: Option<&Calibration>,
    ) -> Result<(), BadRow> {
        let Some(cal) = calibration.filter(|c| c.sensor.len() == self.n) else {
            return Ok(());
        };
        if self.signal != SignalKind::Raw {
            return Ok(());
        }
        for (i, (&x, s)) in row.signal.iter().zip(&cal.sensor).enumerate() {
            if let Some(reason) = calibrated_reading_problem(x, i, s) {
                return Err(BadRow {
                    line: line_no,
                    column: Some(self.columns[self.sensor_cols[i]].clone()),
                    reason,
                });
            }
        }
        Ok(())
    }

    /// The stderr note naming the ignored columns of `file`, if any.
    pub fn unknown_note(&self, file: &str) -> Option<String> {
        unknown_note(file, &self.unknown)
    }

    /// The `--strict` refusal of a log with unknown columns.
    pub fn check_strict(&self, file: &str) -> Result<(), String> {
        check_strict(file, &self.unknown, "t, raw_i or bend_i, health_i, flow_i")
    }

    /// Whether the log carries known health.
    pub fn has_health(&self) -> bool {
        self.health_cols.is_some()
    }
}

/// What is wrong with the finite raw output `x` of sensor `i` through its calibration `s`, if
/// anything: an angle beyond a full turn, or none that is finite (a raw `1e200` overflows the
/// quadratic, and the estimator took the angle for a missing sample). A log's row
/// ([`TrialHeader::check_calibrated`]) and Python's `Estimator.push` refuse such a reading
/// alike. A value that is not finite is the caller's to judge (an empty cell is no sample).
pub fn calibrated_reading_problem(x: f64, i: usize, s: &SensorCalibration) -> Option<String> {
    if !x.is_finite() {
        return None;
    }
    let angle = s.angle(x);
    if let Some(why) = implausible_calibrated_bend(angle).filter(|_| angle.is_finite()) {
        return Some(format!(
            "{} through the calibration's sensor[{i}] (theta = {} x^2 + {} x + {}) gives {why}",
            Num(x),
            Num(s.c1),
            Num(s.c2),
            Num(s.c3)
        ));
    }
    if !angle.is_finite() {
        return Some(format!(
            "{} gives no finite angle through the calibration's sensor[{i}] \
             (theta = {} x^2 + {} x + {})",
            Num(x),
            Num(s.c1),
            Num(s.c2),
            Num(s.c3)
        ));
    }
    None
}

/// The stderr note naming the ignored columns of `file`, if any (both CSV layouts).
pub fn unknown_note(file: &str, unknown: &[String]) -> Option<String> {
    (!unknown.is_empty()).then(|| {
        format!(
            "{file}: line 1 (header): ignoring unknown column(s) {} (--strict refuses them)",
            unknown.join(", ")
        )
    })
}

/// The `--strict` refusal of a log with unknown columns; `allowed` says what a log may carry.
pub fn check_strict(file: &str, unknown: &[String], allowed: &str) -> Result<(), String> {
    match unknown.is_empty() {
        true => Ok(()),
        false => Err(format!(
            "{file}: line 1 (header): unknown column(s) {} (--strict: a log may carry only {allowed})",
            unknown.join(", ")
        )),
    }
}

/// The cells of one data line, read for both CSV layouts (trial logs and tables of measurement
/// columns) with the same checks and messages: the column count, finite numbers, the time.
pub struct Cells<'a> {
    fields: Vec<&'a str>,
    columns: &'a [String],
    line: usize,
}

impl<'a> Cells<'a> {
    /// Split a data line (CRLF accepted) into one cell per header column.
    pub fn split(line: &'a str, columns: &'a [String], line_no: usize) -> Result<Self, BadRow> {
        let fields: Vec<&str> = line
            .trim_end_matches(['\r', '\n'])
            .split(',')
            .map(csv_cell)
            .collect();
        if fields.len() != columns.len() {
            return Err(BadRow {
                line: line_no,
                column: None,
                reason: format!("expected {} columns, got {}", columns.len(), fields.len()),
            });
        }
        Ok(Cells {
            fields,
            columns,
            line: line_no,
        })
    }

    fn bad(&self, j: usize, reason: String) -> BadRow {
        BadRow {
            line: self.line,
            column: Some(self.columns[j].clone()),
            reason,
        }
    }

    /// Cell `j` as a finite number.
    pub fn number(&self, j: usize) -> Result<f64, BadRow> {
        let v: f64 = self.fields[j]
            .parse()
            .map_err(|_| self.bad(j, format!("not a number: {}", quoted_cell(self.fields[j]))))?;
        if !v.is_finite() {
            return Err(self.bad(
                j,
                format!("not a finite number: {}", quoted_cell(self.fields[j])),
            ));
        }
        Ok(v)
    }

    /// Cell `j` as a finite number, or NaN when empty: an empty cell is a missing value, as
    /// `reach simulate` writes a sensor without a sample in `measurements.csv`.
    pub fn optional(&self, j: usize) -> Result<f64, BadRow> {
        if self.fields[j].is_empty() {
            Ok(f64::NAN)
        } else {
            // MATLAB's writetable marks a missing value `NaN`; say how this format marks it.
            self.number(j).map_err(|mut bad| {
                if self.fields[j].parse::<f64>().is_ok_and(f64::is_nan) {
                    bad.reason += " (a missing sample is an empty cell)";
                }
                bad
            })
        }
    }

    /// The time (column 0), which must be >= 0 and exceed `last_t`, the previous accepted
    /// row's. Units: s.
    pub fn time(&self, last_t: Option<f64>) -> Result<f64, BadRow> {
        let t = self.number(0)?;
        // The gait law, and so the estimator's clock, starts at t = 0, and MCAP log times
        // cannot go below it: a negative time is refused here rather than after the filter ran.
        if t < 0.0 {
            return Err(self.bad(
                0,
                format!(
                    "time {} is negative: times count from the gait's start, t = 0",
                    Num(t)
                ),
            ));
        }
        if t >= MAX_LOG_TIME_S {
            return Err(self.bad(0, log_time_too_large(t)));
        }
        if let Some(prev) = last_t {
            if t <= prev {
                return Err(self.bad(
                    0,
                    format!(
                        "time {} does not increase (previous row: {})",
                        Num(t),
                        Num(prev)
                    ),
                ));
            }
        }
        Ok(t)
    }
}

/// The first time (s) a log may not hold: `run.mcap`'s log times are integer nanoseconds in a
/// `u64`, which end at 2^64 ns = 1.8446744073709552e10 s (584 years), and this bound lies just
/// inside that, where no rounding of `t * 1e9` reaches the end. A time at or beyond it is refused as a bad row when read (a trial log's or measurement
/// table's `t`, a REACH recording's `t`): `replay` estimated such a log and then failed writing
/// `run.mcap` (exit 1), leaving `estimate.csv` and `measurements.csv` behind. A Unix clock in
/// seconds (1.8e9) lies well inside it. Units: s.
pub const MAX_LOG_TIME_S: f64 = 1.8e10;

/// Why a time `t` (s) at or beyond [`MAX_LOG_TIME_S`] is refused.
pub fn log_time_too_large(t: f64) -> String {
    format!(
        "time {} s is not below {} s (570 years), the bound of a recording's time stamps \
         (run.mcap's log times are integer nanoseconds, which end at 2^64 ns); is the clock in \
         seconds?",
        Num(t),
        Num(MAX_LOG_TIME_S)
    )
}

/// A whole log.
#[derive(Debug, Clone)]
pub struct TrialLog {
    /// Where it came from.
    pub file: String,
    /// Its header.
    pub header: TrialHeader,
    /// Accepted rows, in order.
    pub rows: Vec<TrialRow>,
    /// Rows dropped by `--skip-bad-rows`.
    pub skipped: Vec<BadRow>,
}

/// The first line of `text` that is not blank, as (1-based line number, line, the lines after it
/// with their 0-based indices); a leading UTF-8 byte-order mark is dropped. No such line:
/// `(1, None, ..)`.
pub fn first_nonblank_line(
    text: &str,
) -> (
    usize,
    Option<&str>,
    impl Iterator<Item = (usize, &str)> + '_,
) {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .skip_while(|(_, l)| l.trim().is_empty());
    match lines.next() {
        Some((i, l)) => (i + 1, Some(l), lines),
        None => (1, None, lines),
    }
}

/// Parse a whole log. With `skip_bad_rows` a malformed row is dropped and listed instead of
/// being an error (the filter then sees a gap).
pub fn parse_trial(text: &str, file: &str, skip_bad_rows: bool) -> Result<TrialLog, TrialError> {
    parse_trial_calibrated(text, file, skip_bad_rows, None)
}

/// [`parse_trial`], with a raw value that `calibration` maps to no finite angle a bad row
/// ([`TrialHeader::check_calibrated`]).
pub fn parse_trial_calibrated(
    text: &str,
    file: &str,
    skip_bad_rows: bool,
    calibration: Option<&Calibration>,
) -> Result<TrialLog, TrialError> {
    // Blank lines (and a byte-order mark) before the header are a harmless lab variant, as
    // after it; `reach stream` accepted them already.
    let (header_no, header_line, lines) = first_nonblank_line(text);
    let header_line = header_line.ok_or_else(|| TrialError::Header {
        file: file.into(),
        line: 1,
        message: "the file is empty".into(),
    })?;
    let header = TrialHeader::parse(header_line).map_err(|message| TrialError::Header {
        file: file.into(),
        line: header_no,
        message,
    })?;
    let mut rows: Vec<TrialRow> = Vec::new();
    let mut skipped = Vec::new();
    let mut times = crate::row_times::TimeGate::new(skip_bad_rows);
    let refuse = |row| TrialError::Row {
        file: file.into(),
        row,
    };
    let mut folds = CurveFolds::new(&header, calibration);
    for (i, line) in lines {
        let line_no = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let row = header
            .parse_row(line, line_no, times.last_t())
            .and_then(|r| {
                header
                    .check_calibrated(&r, line_no, calibration)
                    .map(|()| r)
            });
        match row {
            Ok(r) => {
                if times.admit(r.t, line_no, &mut skipped).map_err(refuse)? {
                    folds.check(&header, &r, line_no).map_err(refuse)?;
                    rows.push(r);
                }
            }
            Err(row) if skip_bad_rows => {
                if let Ok(r) = header.parse_row(line, line_no, None) {
                    times.went_back(r.t, line_no).map_err(refuse)?;
                }
                skipped.push(row)
            }
            Err(mut row) => {
                if let Some(hint) = header
                    .parse_row(line, line_no, None)
                    .ok()
                    .and_then(|r| times.lone_ahead_hint(r.t))
                {
                    row.reason.push_str(&hint);
                }
                return Err(refuse(row));
            }
        }
    }
    times.finish(&mut skipped);
    if rows.len() < 2 {
        return Err(TrialError::Header {
            file: file.into(),
            line: header_no,
            message: format!("needs at least two data rows, found {}", rows.len()),
        });
    }
    Ok(TrialLog {
        file: file.into(),
        header,
        rows,
        skipped,
    })
}

/// The turning point of each sensor's calibration curve and the side of it the log's outputs
/// lie on. A quadratic folds back at `x = -c2 / (2 c1)`: a log whose raw outputs lie on both
/// sides maps two different bends to one angle, and past the turning point a bend shows with
/// the wrong sign. A least-squares fit over markers of a monotonic sensor turns outside their
/// range; a log crossing that point was recorded beyond the range the curve was fitted over (or
/// is another sensor's), and was estimated from folded angles without a word. `replay` and
/// `fit-stiffness` refuse such a log, `reach stream` skips such a row as a bad one, and the
/// Python `Estimator.push` refuses such a push: one rule for every front end.
#[derive(Debug, Clone)]
pub struct CurveFolds {
    /// Per sensor: the turning point (raw units; none without curvature, or for angles) and the
    /// first output seen with its line (the side every output must share).
    sensors: Vec<(Option<f64>, Option<FirstOutput>)>,
    /// What a row's position counts: `line` in a file, `push` in the Python estimator.
    unit: &'static str,
}

/// A sensor's first finite raw output in a log and its line.
type FirstOutput = (f64, usize);

impl CurveFolds {
    /// The turning points of `calibration` for a log with `header` (none for angles, or
    /// without a calibration); positions are counted in lines.
    pub fn new(header: &TrialHeader, calibration: Option<&Calibration>) -> CurveFolds {
        let curves = calibration
            .filter(|c| header.signal == SignalKind::Raw && c.sensor.len() == header.n)
            .map(|c| c.sensor.as_slice())
            .unwrap_or_default();
        CurveFolds {
            sensors: curves
                .iter()
                .map(|s| {
                    let v = -s.c2 / (2.0 * s.c1);
                    (v.is_finite().then_some(v), None)
                })
                .collect(),
            unit: "line",
        }
    }

    /// No curves: every row passes (a table of measurements or of angles).
    pub fn none() -> CurveFolds {
        CurveFolds {
            sensors: Vec::new(),
            unit: "line",
        }
    }

    /// The same, with positions counted in `unit` (`push` for the Python estimator).
    pub fn counting(mut self, unit: &'static str) -> CurveFolds {
        self.unit = unit;
        self
    }

    /// Refuse `row` (at `line_no`) if one of its outputs lies across a turning point from the
    /// first output of its sensor.
    pub fn check(
        &mut self,
        header: &TrialHeader,
        row: &TrialRow,
        line_no: usize,
    ) -> Result<(), BadRow> {
        for (i, (turn, first)) in self.sensors.iter_mut().enumerate() {
            let (Some(v), Some(&x)) = (*turn, row.signal.get(i)) else {
                continue;
            };
            if !x.is_finite() || x == v {
                continue;
            }
            match *first {
                None => *first = Some((x, line_no)),
                Some((x0, line0)) if (x0 > v) != (x > v) => {
                    return Err(BadRow {
                        line: line_no,
                        column: Some(header.columns[header.sensor_cols[i]].clone()),
                        reason: format!(
                            "{} lies across the turning point of the calibration's sensor[{i}] \
                             curve, x = -c2 / (2 c1) = {}, from the sensor's first output {} ({} \
                             {line0}): the quadratic folds back there, so outputs either side \
                             map different bends to one angle; was the log recorded beyond the \
                             range the curve was fitted over, or is the calibration another \
                             sensor's?",
                            Num(x),
                            Num(v),
                            Num(x0),
                            self.unit
                        ),
                    });
                }
                Some(_) => {}
            }
        }
        Ok(())
    }
}

/// Read and parse a log file.
pub fn read_trial(path: &Path, skip_bad_rows: bool) -> Result<TrialLog, TrialError> {
    read_trial_calibrated(path, skip_bad_rows, None)
}

/// [`read_trial`] through [`parse_trial_calibrated`].
pub fn read_trial_calibrated(
    path: &Path,
    skip_bad_rows: bool,
    calibration: Option<&Calibration>,
) -> Result<TrialLog, TrialError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| TrialError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    // `read_to_string` said only "stream did not contain valid UTF-8", with no line.
    let text = crate::samples::utf8_text(bytes).map_err(|(line, message)| TrialError::Row {
        file: file.clone(),
        row: BadRow {
            line,
            column: None,
            reason: message,
        },
    })?;
    parse_trial_calibrated(&text, &file, skip_bad_rows, calibration)
}

impl TrialLog {
    /// The median sample period. Units: s.
    pub fn period(&self) -> f64 {
        let mut d: Vec<f64> = self.rows.windows(2).map(|w| w[1].t - w[0].t).collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str =
        "t,raw_1,raw_2,health_1,health_2\n0.0,1,2,1,1\n0.1,1.5,2.5,1,0.5\n0.2,1.7,2.1,1,0.5\n";

    #[test]
    fn reads_a_good_log() {
        let log = parse_trial(GOOD, "g.csv", false).unwrap();
        assert_eq!(log.header.n, 2);
        assert_eq!(log.header.signal, SignalKind::Raw);
        assert_eq!(log.rows.len(), 3);
        assert_eq!(log.rows[1].health.as_deref(), Some(&[1.0, 0.5][..]));
        assert!((log.period() - 0.1).abs() < 1e-12);
    }

    /// A header that mixes raw_i and bend_i columns says so, whatever their numbers: `t,bend_1,
    /// raw_2,bend_3` was refused as "columns raw_1..raw_1 are not complete" (the fifth sweep).
    #[test]
    fn a_header_mixing_raw_and_bend_columns_says_so() {
        for (header, r, b) in [
            ("t,bend_1,raw_2,bend_3", "raw_2", "bend_1"),
            ("t,raw_1,raw_2,bend_1,bend_2", "raw_1", "bend_1"),
            ("t,raw_1,bend_3", "raw_1", "bend_3"),
        ] {
            let e = TrialHeader::parse(header).unwrap_err();
            assert_eq!(
                e,
                format!(
                    "give raw_i or bend_i columns, not both (found `{r}` and `{b}`): a log \
                     holds either raw sensor outputs or angles"
                ),
                "{header}"
            );
        }
        assert_eq!(TrialHeader::parse("t,bend_1,bend_2").unwrap().n, 2);
    }

    /// formats.md: an empty sensor (or health) cell is a missing sample, read as NaN; "inf",
    /// "NaN" and 1e999 (which parses to infinity) are bad rows, so a row never carries an
    /// infinite value. (The fuzz target's contract once said "every value finite"; libFuzzer
    /// found the empty cell.)
    #[test]
    fn an_empty_cell_is_a_missing_sample_and_infinities_are_refused() {
        let log = parse_trial(
            "t,bend_1,bend_2,health_1,health_2\n0,0.1,,1,\n0.1,0.2,0.3,1,1\n",
            "e.csv",
            false,
        )
        .unwrap();
        assert!(log.rows[0].signal[1].is_nan());
        assert_eq!(log.rows[0].signal[0], 0.1);
        assert!(log.rows[0].health.as_ref().unwrap()[1].is_nan());
        for cell in ["inf", "-inf", "NaN", "1e999"] {
            let text = format!("t,bend_1\n0,0.1\n0.1,{cell}\n0.2,0.3\n");
            let err = parse_trial(&text, "e.csv", false).unwrap_err().to_string();
            assert!(
                err.contains("line 3") && err.contains("bend_1"),
                "{cell}: {err}"
            );
            let skipped = parse_trial(&text, "e.csv", true).unwrap();
            assert_eq!(skipped.rows.len(), 2, "{cell}");
            assert!(
                skipped
                    .rows
                    .iter()
                    .all(|r| r.signal.iter().all(|v| v.is_finite()))
            );
        }
    }

    #[test]
    fn bad_rows_name_line_and_column() {
        let cases = [
            ("t,bend_1\n0,0.1\n0.1,abc\n", "line 3", "bend_1"),
            ("t,bend_1\n0,0.1\n0.1,NaN\n", "line 3", "is an empty cell"),
            ("t,bend_1\n0,0.1\n0.0,0.2\n", "line 3", "does not increase"),
            ("t,bend_1\n-5,0.1\n0.1,0.2\n", "line 2", "negative"),
            (
                "t,bend_1,health_1\n0,0.1,1\n0.1,0.2,-1\n",
                "line 3",
                "health_1",
            ),
            (
                "t,bend_1\n0,0.1\n0.1,0.2,7\n",
                "line 3",
                "expected 2 columns",
            ),
            ("t,health_1\n0,1\n", "line 1", "missing required"),
            ("time,bend_1\n0,1\n", "line 1", "first column"),
            ("t,bend_1,bend_3\n0,1,1\n", "line 1", "not complete"),
            (
                "t,raw_1,raw_3\n0,1,1\n",
                "line 1",
                "raw outputs of sensors on some actuators only cannot be read; give their \
                 calibrated angles as bend_k columns",
            ),
            (
                "t,bend_1,bend_2,health_2\n0,1,1,1\n",
                "line 1",
                "columns health_1..health_1 are not complete (found health_2 at position 1): \
                 health_i columns come one per sensor column (health_1..health_2) or not at all",
            ),
        ];
        for (text, line, what) in cases {
            let e = parse_trial(text, "x.csv", false).unwrap_err().to_string();
            assert!(
                e.contains("x.csv") && e.contains(line) && e.contains(what),
                "{e}"
            );
        }
    }

    /// A byte-order mark, CRLF endings, blank lines and an unknown column read as the plain
    /// log; the unknown column is listed (and refused by the strict check), not read.
    #[test]
    fn harmless_variants_read_as_the_plain_log() {
        let plain = parse_trial(GOOD, "g.csv", false).unwrap();
        assert!(plain.header.unknown.is_empty() && plain.header.unknown_note("g.csv").is_none());
        let with_temp = GOOD
            .lines()
            .enumerate()
            .map(|(i, l)| {
                let (t, rest) = l.split_once(',').unwrap();
                let extra = if i == 0 {
                    "temp".to_string()
                } else {
                    format!("{}", 30 + i)
                };
                format!("{t},{extra},{rest}\r\n")
            })
            .collect::<String>();
        let text = format!("\u{feff}{with_temp}\r\n\r\n");
        let log = parse_trial(&text, "v.csv", false).unwrap();
        assert_eq!(log.rows, plain.rows);
        assert_eq!(log.header.unknown, vec!["temp".to_string()]);
        assert!(log.header.unknown_note("v.csv").unwrap().contains("temp"));
        let e = log.header.check_strict("v.csv").unwrap_err();
        assert!(
            e.contains("v.csv") && e.contains("line 1") && e.contains("temp"),
            "{e}"
        );
        let e = parse_trial("t,bend_1,\n0,1,\n0.1,1,\n", "x.csv", false).unwrap_err();
        assert!(e.to_string().contains("column 3 has no name"), "{e}");
    }

    /// Other dialects are refused with what to change, not only "the first column must be t".
    #[test]
    fn other_csv_dialects_are_named_in_the_header_error() {
        for (text, want) in [
            ("t;bend_1\n0;0,1\n0,01;0,2\n", "separated by `;`"),
            ("t\tbend_1\n0\t0.1\n0.01\t0.2\n", "separated by tabs"),
            ("'t','bend_1'\n0,0.1\n0.01,0.2\n", "single quotes"),
            ("T,BEND_1\n0,0.1\n0.01,0.2\n", "lower case"),
            ("# fish 3\nt,bend_1\n0,0.1\n0.01,0.2\n", "comment lines"),
        ] {
            let e = parse_trial(text, "x.csv", false).unwrap_err().to_string();
            assert!(
                e.contains("line 1 (header)") && e.contains(want),
                "{want}: {e}"
            );
        }
    }

    /// RFC 4180 quoting (R's `write.csv` quotes the names, pandas' `QUOTE_ALL` every cell)
    /// reads as the unquoted log; a quote inside a cell is still a bad cell.
    #[test]
    fn double_quoted_cells_read_as_the_unquoted_log() {
        let plain = parse_trial("t,bend_1\n0,0.1\n0.01,0.2\n", "x.csv", false).unwrap();
        for text in [
            "\"t\",\"bend_1\"\n0,0.1\n0.01,0.2\n",
            "\"t\",\"bend_1\"\r\n\"0\",\" 0.1\"\r\n\"0.01\",\"0.2\"\r\n",
        ] {
            assert_eq!(parse_trial(text, "x.csv", false).unwrap().rows, plain.rows);
        }
        let e = parse_trial("t,bend_1\n0,\"0.\"1\n", "x.csv", false).unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
    }

    #[test]
    fn skip_bad_rows_drops_and_lists_them() {
        let text = "t,bend_1\n0,0.1\n0.1,abc\n0.2,0.3\n0.15,0.1\n0.3,0.2\n";
        let log = parse_trial(text, "x.csv", true).unwrap();
        assert_eq!(
            log.rows.iter().map(|r| r.t).collect::<Vec<_>>(),
            vec![0.0, 0.2, 0.3]
        );
        assert_eq!(
            log.skipped.iter().map(|b| b.line).collect::<Vec<_>>(),
            vec![3, 5]
        );
    }

    /// Found by the fourth sweep of 2026-12-24: a calibration curve turning inside the log's
    /// range of outputs (here at x = 1) was read as given, folding the bends back.
    #[test]
    fn a_log_across_its_calibration_curves_turning_point_is_refused() {
        let cal = |c1: f64| Calibration {
            sensor: vec![SensorCalibration {
                actuator: 1,
                c1,
                c2: -2.0 * c1,
                c3: 0.0,
                residual_rms: 0.0,
                r2: 1.0,
            }],
        };
        let text = "t,raw_1\n0,0.5\n0.1,0.9\n0.2,1.2\n";
        for skip in [false, true] {
            let e = parse_trial_calibrated(text, "x.csv", skip, Some(&cal(0.1))).unwrap_err();
            let e = e.to_string();
            assert!(
                e.starts_with("x.csv: line 4: column raw_1: 1.2 lies across the turning point")
                    && e.contains("x = -c2 / (2 c1) = 1,")
                    && e.contains("first output 0.5 (line 2)"),
                "{e}"
            );
        }
        // On one side of it, and through a line (no turning point), the log reads.
        let one_side = "t,raw_1\n0,0.5\n0.1,0.9\n0.2,0.7\n";
        assert!(parse_trial_calibrated(one_side, "x.csv", false, Some(&cal(0.1))).is_ok());
        let mut line = cal(0.1);
        line.sensor[0].c1 = 0.0;
        assert!(parse_trial_calibrated(text, "x.csv", false, Some(&line)).is_ok());
    }

    /// Found by the fourth sweep of 2026-12-24: with `--skip-bad-rows` a log appended to itself
    /// had its second recording dropped row by row; a few rows sent twice are still dropped.
    #[test]
    fn skip_bad_rows_refuses_a_clock_that_restarts() {
        let body: String = (0..10)
            .map(|k| format!("{},0.1\n", k as f64 * 0.1))
            .collect();
        let e = parse_trial(&format!("t,bend_1\n{body}{body}"), "x.csv", true).unwrap_err();
        let e = e.to_string();
        assert!(
            e.starts_with("x.csv: line 12: column t: the time goes back from 0.9 s to 0 s")
                && e.contains("5 rows in a row not increasing")
                && e.ends_with("split the log at line 12"),
            "{e}"
        );
        let lines: Vec<&str> = body.lines().collect();
        let twice = format!(
            "t,bend_1\n{}\n{}\n{}\n",
            lines[..6].join("\n"),
            lines[2..6].join("\n"),
            lines[6..].join("\n")
        );
        let log = parse_trial(&twice, "x.csv", true).unwrap();
        assert_eq!((log.rows.len(), log.skipped.len()), (10, 4));
    }
}
