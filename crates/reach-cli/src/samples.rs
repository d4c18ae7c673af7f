//! A log as the estimator sees it, whatever file it came from: one time and one value per
//! measurement row of the scenario (`bend_2`, `imu_3_ax`, ...; NaN = no sample) per sample.
//!
//! `reach replay` reads every input into a [`SampleLog`] and feeds that: a trial log through
//! its [`Feed`] (calibration applied), a CSV whose columns are the scenario's measurement names
//! (`reach simulate`'s `measurements.csv` of any sensors), or an MCAP file ([`crate::mcap_in`]).
//! `reach stream` reads the same two CSV layouts line by line ([`RowLayout`]) and an MCAP file
//! as rows of measurement columns ([`stream_input`]).

use std::borrow::Cow;
use std::path::Path;

use reach::error::Num;

use crate::calibrate::Calibration;
use crate::log_input::{Feed, scenario_for_columns};
use crate::scenario::Scenario;
use crate::trial::{
    BadRow, Cells, CurveFolds, TrialHeader, TrialLog, check_strict, header_columns,
};

/// Column names for a message: the first five, then how many more.
pub fn first_names(names: &[String]) -> String {
    match names.len() {
        0..=5 => names.join(", "),
        n => format!("{}, and {} more", names[..5].join(", "), n - 5),
    }
}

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
    /// Rows dropped by `--skip-bad-rows` (CSV logs only).
    pub skipped: Vec<BadRow>,
    /// Columns of a CSV log that were ignored (named on stderr; `--strict` refuses them).
    pub unknown: Vec<String>,
    /// Warnings about the log that are no error, for stderr (a ROS 2 bag's NavSatFix messages
    /// without a fix).
    pub notes: Vec<String>,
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
        let z = log.rows.iter().map(|r| feed.values(r)).collect();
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
            unknown: log.header.unknown.clone(),
            notes: Vec::new(),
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

    /// The log as CSV rows of measurement columns (`t` and [`Self::names`], empty = no sample;
    /// every number written to full precision, so it reads back to the same f64).
    pub fn to_measurement_csv(&self) -> String {
        use std::fmt::Write as _;
        let mut out = String::from("t");
        for n in &self.names {
            out.push(',');
            out.push_str(n);
        }
        out.push('\n');
        for (t, z) in self.t.iter().zip(&self.z) {
            let _ = write!(out, "{t}");
            for v in z {
                out.push(',');
                if v.is_finite() {
                    let _ = write!(out, "{v}");
                }
            }
            out.push('\n');
        }
        out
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
/// such a file is a table of measurement columns ([`MeasurementHeader`]) whatever the scenario.
pub fn is_measurement_header(header: &str) -> bool {
    header
        .split(',')
        .map(crate::trial::csv_cell)
        .any(|c| c.starts_with("imu_") || c.starts_with("gps_"))
}

/// Whether a CSV log with this header line is read as a table of measurement columns (else as a
/// trial log): see [`RowLayout::parse`].
pub fn is_measurement_table(
    header: &str,
    config: Option<&Scenario>,
    calibration: Option<&Calibration>,
) -> bool {
    is_measurement_header(header)
        || matches!(
            RowLayout::parse(header, config, calibration),
            Ok((RowLayout::Measurements(_), _, _))
        )
}

/// The header of a CSV whose columns are `t` and the scenario's measurement names, in any order
/// (`reach simulate`'s `measurements.csv`): every measurement of the scenario must be a column;
/// other columns are unknown (ignored, or refused with `--strict`).
#[derive(Debug, Clone)]
pub struct MeasurementHeader {
    /// Column names as written.
    pub columns: Vec<String>,
    /// Columns that are no measurement of the scenario, as written.
    pub unknown: Vec<String>,
    /// For each measurement row of the scenario, its column.
    index: Vec<usize>,
}

impl MeasurementHeader {
    /// Parse the header line for `sc` (a byte-order mark and a CRLF ending are accepted).
    pub fn parse(line: &str, sc: &Scenario) -> Result<MeasurementHeader, String> {
        let columns = header_columns(line)?;
        let names = measurement_names(sc);
        let index = names
            .iter()
            .map(|n| {
                columns.iter().position(|c| c == n).ok_or(format!(
                    "the scenario ({}) measures `{n}` but the log has no such column",
                    sc.source
                ))
            })
            .collect::<Result<Vec<usize>, String>>()?;
        let unknown: Vec<String> = columns[1..]
            .iter()
            .filter(|c| !names.contains(c))
            .cloned()
            .collect();
        // A column that names a sensor on an actuator this fish does not have (`bend_8` in a
        // log read for a four-actuator fish) is not an extra column to ignore: the log comes
        // from another robot, and estimating it with this one's model gives wrong health.
        let n = sc.n_actuators();
        let beyond: Vec<&str> = unknown
            .iter()
            .filter(|c| column_actuator(c).is_some_and(|k| k > n))
            .map(String::as_str)
            .collect();
        if !beyond.is_empty() {
            return Err(format!(
                "column(s) {} name actuators the fish of {} does not have (it has {n}): the log \
                 comes from another robot; give the scenario of the robot that wrote it (--config)",
                beyond.join(", "),
                sc.source
            ));
        }
        Ok(MeasurementHeader {
            columns,
            unknown,
            index,
        })
    }

    /// Parse one data line (`line_no` 1-based); `last_t` is the previous accepted row's time,
    /// which this one must exceed. An empty cell is no sample (NaN).
    pub fn parse_row(
        &self,
        line: &str,
        line_no: usize,
        last_t: Option<f64>,
    ) -> Result<SampleRow, BadRow> {
        let cells = Cells::split(line, &self.columns, line_no)?;
        let t = cells.time(last_t)?;
        let z = self
            .index
            .iter()
            .map(|&j| cells.optional(j))
            .collect::<Result<Vec<f64>, BadRow>>()?;
        for (&j, &v) in self.index.iter().zip(&z) {
            if let Some(why) = implausible_measurement(&self.columns[j], v) {
                return Err(BadRow {
                    line: line_no,
                    column: Some(self.columns[j].clone()),
                    reason: why,
                });
            }
        }
        Ok(SampleRow { t, z, health: None })
    }
}

/// Why the value `v` of measurement column `column` lies beyond the full range of its
/// quantity, else None: a bend angle beyond a full turn (as in a trial log), an IMU
/// acceleration beyond 1000 m/s², a yaw rate beyond 100 rad/s, a GPS position beyond 10 km of
/// the start: the ranges [`assrsim::Sensor::max_noise_sd`] bounds a sensor's noise by. Only
/// the bend angle was checked, and an `imu_2_ax` or `gps_x` of 1e300 made the filter fail on
/// every step of a run that exited 0.
pub fn implausible_measurement(column: &str, v: f64) -> Option<String> {
    use assrsim::{Sensor, SensorKind};
    if column.starts_with("bend_") {
        return crate::trial::implausible_bend(v);
    }
    let imu = Sensor::max_noise_sd(SensorKind::Imu);
    let (range, quantity, unit, hint) = if column.starts_with("gps_") {
        (
            Sensor::max_noise_sd(SensorKind::Gps)[0],
            "a GPS position",
            "m",
            "of the start (the fish starts at the origin): are the positions relative to the \
             start, in m?",
        )
    } else if column.starts_with("imu_") && column.ends_with("_wz") {
        (
            imu[2],
            "a yaw rate",
            "rad/s",
            "(an IMU's full scale is about 35 rad/s): is it in deg/s?",
        )
    } else if column.starts_with("imu_") {
        (
            imu[0],
            "an acceleration",
            "m/s²",
            "(an IMU's full scale is about 160 m/s²): is it in other units?",
        )
    } else {
        return None;
    };
    (v.abs() > range).then(|| {
        format!(
            "{quantity} of {} {unit} lies beyond ±{} {unit} {hint}",
            Num(v),
            Num(range)
        )
    })
}

/// The actuator (1-based) a per-actuator column names: `bend_k`, `raw_k`, `health_k`, `flow_k`
/// and `imu_k_ax`/`_ay`/`_wz`; None for any other column.
fn column_actuator(column: &str) -> Option<usize> {
    if let Some(rest) = column.strip_prefix("imu_") {
        let (k, comp) = rest.split_once('_')?;
        return ["ax", "ay", "wz"]
            .contains(&comp)
            .then(|| k.parse().ok())
            .flatten();
    }
    ["bend_", "raw_", "health_", "flow_"]
        .iter()
        .find_map(|p| column.strip_prefix(p))
        .and_then(|k| k.parse().ok())
}

/// One data row on the scenario's measurement rows, from either CSV layout.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRow {
    /// Sample time. Units: s.
    pub t: f64,
    /// One value per measurement row of the scenario (NaN = no sample); bend angles in rad,
    /// IMU accelerations in m/s² and rates in rad/s, GPS positions in m.
    pub z: Vec<f64>,
    /// Known health, when a trial log carries it (metrics only). Units: 1.
    pub health: Option<Vec<f64>>,
}

/// How the rows of a CSV log map to the scenario's measurement vector: a trial log through its
/// [`Feed`] (calibration applied), or a table of measurement columns read as is.
#[derive(Debug, Clone)]
pub enum RowLayout {
    /// `t,bend_i|raw_i[,health_i][,flow_i]` (`docs/design/formats.md`, "Trial log").
    Trial {
        /// The log's header.
        header: TrialHeader,
        /// Its mapping to the scenario's bend sensors.
        feed: Feed,
    },
    /// `t` and the scenario's measurement names.
    Measurements(MeasurementHeader),
}

impl RowLayout {
    /// The layout of a header line, with the scenario it is read for and, when the scenario was
    /// chosen here, the line for stderr saying which. A header with imu/gps columns is a table
    /// of measurement columns (it needs `config`); any other is a trial log, unless it does not
    /// fit the given scenario as one but does as a table (bend sensors on some actuators only,
    /// `t,bend_2,bend_4`). Without `config` a trial log gets the embedded scenario for its
    /// sensor count. The error is the trial log's (or the table's, for imu/gps headers).
    pub fn parse<'a>(
        line: &str,
        config: Option<&'a Scenario>,
        calibration: Option<&Calibration>,
    ) -> Result<(RowLayout, Cow<'a, Scenario>, Option<String>), String> {
        if is_measurement_header(line) {
            let sc = config.ok_or(
                "the log has imu/gps columns: give the scenario that recorded it (--config)",
            )?;
            let h = MeasurementHeader::parse(line, sc)?;
            return Ok((RowLayout::Measurements(h), Cow::Borrowed(sc), None));
        }
        let header = TrialHeader::parse(line);
        let Some(sc) = config else {
            let header = header?;
            let (sc, note) = scenario_for_columns(header.n);
            let feed = Feed::new(&sc, &header, calibration)?;
            return Ok((
                RowLayout::Trial { header, feed },
                Cow::Owned(sc),
                Some(note),
            ));
        };
        let trial = header.and_then(|header| {
            Feed::new(sc, &header, calibration).map(|feed| RowLayout::Trial { header, feed })
        });
        match trial {
            Ok(layout) => Ok((layout, Cow::Borrowed(sc), None)),
            Err(e) => MeasurementHeader::parse(line, sc)
                .map(|h| (RowLayout::Measurements(h), Cow::Borrowed(sc), None))
                .map_err(|_| e),
        }
    }

    /// Parse one data line (`line_no` 1-based; `last_t` as in [`TrialHeader::parse_row`]).
    pub fn parse_row(
        &self,
        line: &str,
        line_no: usize,
        last_t: Option<f64>,
    ) -> Result<SampleRow, BadRow> {
        match self {
            RowLayout::Trial { header, feed } => {
                let row = header.parse_row(line, line_no, last_t)?;
                header.check_calibrated(&row, line_no, feed.calibration())?;
                Ok(SampleRow {
                    t: row.t,
                    z: feed.values(&row),
                    health: row.health,
                })
            }
            RowLayout::Measurements(h) => h.parse_row(line, line_no, last_t),
        }
    }

    /// The turning points of the layout's calibration curves (none for a table of
    /// measurements or of angles), for [`RowLayout::check_folds`].
    pub fn curve_folds(&self) -> CurveFolds {
        match self {
            RowLayout::Trial { header, feed } => CurveFolds::new(header, feed.calibration()),
            RowLayout::Measurements(_) => CurveFolds::none(),
        }
    }

    /// Refuse a row [`RowLayout::parse_row`] accepted if one of its raw outputs lies across its
    /// calibration curve's turning point from that sensor's first output (`folds` keeps the
    /// first ones; [`CurveFolds`]). Separate from the parse, so that only the rows the stream
    /// takes set the side.
    pub fn check_folds(
        &self,
        line: &str,
        line_no: usize,
        folds: &mut CurveFolds,
    ) -> Result<(), BadRow> {
        match self {
            RowLayout::Trial { header, .. } => match header.parse_row(line, line_no, None) {
                Ok(row) => folds.check(header, &row, line_no),
                Err(_) => Ok(()),
            },
            RowLayout::Measurements(_) => Ok(()),
        }
    }

    /// The columns ignored as unknown.
    pub fn unknown(&self) -> &[String] {
        match self {
            RowLayout::Trial { header, .. } => &header.unknown,
            RowLayout::Measurements(h) => &h.unknown,
        }
    }

    /// The `--strict` refusal of unknown columns in `file`.
    pub fn check_strict(&self, file: &str) -> Result<(), String> {
        match self {
            RowLayout::Trial { header, .. } => header.check_strict(file),
            RowLayout::Measurements(h) => {
                check_strict(file, &h.unknown, "t and the scenario's measurement names")
            }
        }
    }
}

/// A CSV of measurement columns ([`MeasurementHeader`]) read whole. With `skip_bad_rows` a bad
/// row is dropped and listed, else it is an error; with `strict` unknown columns are refused.
/// Times strictly increase; at least two rows are needed.
pub fn parse_measurement_csv(
    text: &str,
    file: &str,
    sc: &Scenario,
    skip_bad_rows: bool,
    strict: bool,
) -> Result<SampleLog, String> {
    let (header_no, header, lines) = crate::trial::first_nonblank_line(text);
    let header = header.ok_or(format!("{file}: the file is empty"))?;
    let header = MeasurementHeader::parse(header, sc)
        .map_err(|m| format!("{file}: line {header_no} (header): {m}"))?;
    if strict {
        RowLayout::Measurements(header.clone()).check_strict(file)?;
    }
    let mut t: Vec<f64> = Vec::new();
    let mut z = Vec::new();
    let mut skipped = Vec::new();
    let mut times = crate::row_times::TimeGate::new(skip_bad_rows);
    let refuse = |bad: BadRow| format!("{file}: line {}: {}", bad.line, bad.describe());
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        match header.parse_row(line, i + 1, times.last_t()) {
            Ok(row) => {
                if times.admit(row.t, i + 1, &mut skipped).map_err(refuse)? {
                    t.push(row.t);
                    z.push(row.z);
                }
            }
            Err(bad) if skip_bad_rows => {
                if let Ok(row) = header.parse_row(line, i + 1, None) {
                    times.went_back(row.t, i + 1).map_err(refuse)?;
                }
                skipped.push(bad)
            }
            Err(mut bad) => {
                if let Some(hint) = header
                    .parse_row(line, i + 1, None)
                    .ok()
                    .and_then(|r| times.lone_ahead_hint(r.t))
                {
                    bad.reason.push_str(&hint);
                }
                return Err(refuse(bad));
            }
        }
    }
    times.finish(&mut skipped);
    if t.len() < 2 {
        return Err(format!(
            "{file}: needs at least two data rows, found {}",
            t.len()
        ));
    }
    Ok(SampleLog {
        file: file.into(),
        names: measurement_names(sc),
        t,
        z,
        health: None,
        skipped,
        unknown: header.unknown,
        notes: Vec::new(),
    })
}

/// Why a line that is not UTF-8 cannot be read, and what to do. A spreadsheet's "Unicode text"
/// is UTF-16, which is named as such; otherwise the first bad byte (often a Latin-1 `µ` or
/// `°` in a lab's header).
pub fn not_utf8(line: &[u8]) -> String {
    if let Some(what) = packed(line) {
        return format!("the file is {what}");
    }
    if line.starts_with(&[0xff, 0xfe]) || line.starts_with(&[0xfe, 0xff]) || line.contains(&0) {
        return "the text is UTF-16 (a spreadsheet's \"Unicode text\") or binary: save the log as \
                UTF-8 CSV"
            .into();
    }
    let at = std::str::from_utf8(line)
        .err()
        .map_or(0, |e| e.valid_up_to());
    format!(
        "byte {} of the line (0x{:02x}) is not UTF-8 text: save the file as UTF-8",
        at + 1,
        line.get(at).copied().unwrap_or(0)
    )
}

/// What a compressed file or an archive that `bytes` start with is, and how to get the text
/// out, by its magic number: a lab ships logs as `.csv.gz` or a spreadsheet (`.xlsx`, a zip
/// archive), which were told "the text is UTF-16 ... or binary" (sweep 13).
fn packed(bytes: &[u8]) -> Option<&'static str> {
    const PACKED: [(&[u8], &str); 4] = [
        (
            b"\x1f\x8b",
            "gzip-compressed (a .gz file): decompress it first (gunzip)",
        ),
        (
            b"PK\x03\x04",
            "a zip archive (an .xlsx spreadsheet is one): unzip it, or save the sheet as UTF-8 CSV",
        ),
        (
            b"\x28\xb5\x2f\xfd",
            "zstd-compressed (a .zst file): decompress it first (unzstd)",
        ),
        (
            b"\xfd7zXZ\x00",
            "xz-compressed (a .xz file): decompress it first (unxz)",
        ),
    ];
    if let Some(&(_, what)) = PACKED.iter().find(|(magic, _)| bytes.starts_with(magic)) {
        return Some(what);
    }
    // "BZh", the block size and the first block's magic: text may start with "BZh" alone.
    let bzip2 = bytes.len() >= 10
        && bytes.starts_with(b"BZh")
        && (b'1'..=b'9').contains(&bytes[3])
        && &bytes[4..10] == b"1AY&SY";
    bzip2.then_some("bzip2-compressed (a .bz2 file): decompress it first (bunzip2)")
}

/// Why an MCAP file is refused where a text file (CSV or TOML) belongs.
pub const MCAP_NOT_TEXT: &str = "the file is MCAP (a REACH run.mcap or a ROS 2 bag), not the CSV or \
     TOML text read here (only `reach replay` and `reach stream` read MCAP)";

/// A whole file as text, or the 1-based line of its first byte that is not UTF-8 with
/// [`not_utf8`] of that line: every CSV reader names the line, not only `replay`'s.
pub fn utf8_text(bytes: Vec<u8>) -> Result<String, (usize, String)> {
    String::from_utf8(bytes).map_err(|e| {
        let bytes = e.as_bytes();
        // A recording given where a text file belongs (`fit-stiffness run.mcap`, `--config
        // run.mcap`) was told its byte 1 (0x89) is not UTF-8 and to save the file as UTF-8.
        if crate::mcap_in::is_mcap(bytes) {
            return (1, MCAP_NOT_TEXT.into());
        }
        // Named by the file's first bytes, not by the line the first bad byte is on.
        if let Some(what) = packed(bytes) {
            return (1, format!("the file is {what}"));
        }
        let at = e.utf8_error().valid_up_to();
        let start = bytes[..at]
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |p| p + 1);
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |p| start + p);
        let line = 1 + bytes[..start].iter().filter(|&&b| b == b'\n').count();
        (line, not_utf8(&bytes[start..end]))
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

/// The trial log's sensor columns that feed no sensor of `sc`, said as `file: bend_1 feeds no
/// sensor of S, whose bend sensors sit on A2, A3`; None when every column is read. A trial log
/// numbers every actuator, so a scenario without a bend sensor on one of them leaves that
/// column unread: `replay` and `stream` say so (as of an unknown column), and `--strict`
/// refuses the log.
pub fn unread_sensor_columns(file: &str, header: &TrialHeader, sc: &Scenario) -> Option<String> {
    let sensed: Vec<usize> = sc
        .sensors
        .iter()
        .filter(|s| s.kind == assrsim::SensorKind::Bend)
        .filter_map(|s| s.actuator)
        .collect();
    let prefix = match header.signal {
        crate::trial::SignalKind::Raw => "raw",
        crate::trial::SignalKind::Bend => "bend",
    };
    let unread: Vec<String> = (1..=header.n)
        .filter(|a| !sensed.contains(a))
        .map(|a| format!("{prefix}_{a}"))
        .collect();
    if unread.is_empty() {
        return None;
    }
    let on = if sensed.is_empty() {
        "no actuator".to_string()
    } else {
        sensed
            .iter()
            .map(|a| format!("A{a}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    Some(format!(
        "{file}: {} feed{} no sensor of {}, whose bend sensors sit on {on}",
        unread.join(", "),
        if unread.len() == 1 { "s" } else { "" },
        sc.source
    ))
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
        warnings.extend(log.notes.iter().cloned());
        (sc, log, note)
    } else {
        let text = utf8_text(bytes).map_err(|(line, why)| {
            format!("{file}: line {line}: neither MCAP (no MCAP magic) nor CSV text: {why}")
        })?;
        let (_, first, _) = crate::trial::first_nonblank_line(&text);
        let first = first.unwrap_or("");
        if is_measurement_table(first, opts.config, opts.calibration) {
            let sc = opts.config.ok_or(format!(
                "{file}: line 1 (header): the log has imu/gps columns: give the scenario that recorded it (--config)"
            ))?;
            check_calibration_applies(
                &file,
                "its header names measurement columns, which hold angles (rad), not raw outputs",
                opts.calibration,
            )?;
            let log = parse_measurement_csv(&text, &file, sc, opts.skip_bad_rows, opts.strict)?;
            if let Some(note) = crate::trial::unknown_note(&log.file, &log.unknown) {
                warnings.push(note);
            }
            (sc.clone(), log, None)
        } else {
            let trial = crate::trial::parse_trial_calibrated(
                &text,
                &file,
                opts.skip_bad_rows,
                opts.calibration,
            )
            .map_err(|e| {
                let e = e.to_string();
                // Sensors on some actuators only (bend_1, bend_3, bend_5): a trial log
                // numbers every actuator, a measurement table needs the scenario.
                if opts.config.is_none()
                    && (e.contains("columns raw_") || e.contains("columns bend_"))
                    && e.contains("are not complete")
                {
                    format!(
                        "{e}; a log of sensors on some actuators only needs the scenario \
                             that places them (--config), and is then read as a measurement table"
                    )
                } else {
                    e
                }
            })?;
            if opts.strict {
                trial.header.check_strict(&trial.file)?;
            } else if let Some(note) = trial.header.unknown_note(&trial.file) {
                warnings.push(note);
            }
            check_calibration_count(&trial, opts.calibration, opts.calibration_path)?;
            if trial.header.signal == crate::trial::SignalKind::Bend {
                check_calibration_applies(
                    &file,
                    "its header has bend_i columns (angles, rad), not raw_i",
                    opts.calibration,
                )?;
            }
            let (sc, note) = match opts.config {
                Some(sc) => (sc.clone(), None),
                None => {
                    let (sc, note) = scenario_for_columns(trial.header.n);
                    (sc, Some(note))
                }
            };
            if let Some(what) = unread_sensor_columns(&file, &trial.header, &sc) {
                if opts.strict {
                    return Err(format!("{what} (--strict)"));
                }
                warnings.push(format!("{what}; ignored"));
            }
            let log = SampleLog::from_trial(&sc, &trial, opts.calibration)?;
            (sc, log, note)
        }
    };
    let gaps: Vec<String> = log
        .t
        .windows(2)
        .filter_map(|w| {
            crate::log_input::gap_warning(
                &log.file,
                None,
                w[0],
                w[1],
                crate::log_input::sample_interval(&scenario),
            )
        })
        .collect();
    let more = gaps.len().saturating_sub(LISTED_GAPS);
    warnings.extend(gaps.into_iter().take(LISTED_GAPS));
    if more > 0 {
        warnings.push(format!("{}: {more} more gaps not listed", log.file));
    }
    // A column without a single sample is a sensor the filter silently ran without (a dead or
    // disconnected one). Every column empty is refused by the replay itself.
    let empty: Vec<String> = (0..log.names.len())
        .filter(|&j| log.z.iter().all(|z| z[j].is_nan()))
        .map(|j| log.names[j].clone())
        .collect();
    if !empty.is_empty() && empty.len() < log.names.len() {
        warnings.push(format!(
            "{}: warning: measurement(s) {} hold no sample in any of the {} rows (every cell \
             empty): the filter runs without them (a dead or disconnected sensor?)",
            log.file,
            first_names(&empty),
            log.len()
        ));
    }
    Ok(OpenedLog {
        scenario,
        log,
        scenario_note,
        warnings,
    })
}

/// What to do about a `--calibration` given for a log without raw outputs (`bend_i` angles, a
/// table of measurement columns, a REACH recording): it used to be ignored, while summary.json
/// named it as the calibration applied.
pub const CALIBRATION_UNUSED: &str =
    "--calibration maps raw_i outputs to angles and has nothing to map here (leave it out)";

/// Refuse a calibration for a log that has no raw outputs ([`CALIBRATION_UNUSED`]); `what`
/// says what the log has instead.
pub fn check_calibration_applies(
    file: &str,
    what: &str,
    calibration: Option<&Calibration>,
) -> Result<(), String> {
    match calibration {
        Some(_) => Err(format!("{file}: {what}: {CALIBRATION_UNUSED}")),
        None => Ok(()),
    }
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

/// `reach stream`'s input: the reader as is for CSV rows, or, when it starts with the MCAP
/// magic, the whole MCAP file read and turned into CSV rows of measurement columns
/// ([`SampleLog::to_measurement_csv`]; bend values already calibrated, so no calibration is
/// applied again), for any sensors. Returns the reader, the scenario (the recording's own
/// when none is given) and whether the input was MCAP (its rows then need no calibration).
#[allow(clippy::type_complexity)]
pub fn stream_input<R: std::io::BufRead + Send + 'static>(
    mut input: R,
    config: Option<Scenario>,
    calibration: Option<&Calibration>,
) -> Result<(Box<dyn std::io::BufRead + Send>, Option<Scenario>, bool), String> {
    let head = input
        .fill_buf()
        .map_err(|e| format!("<stdin>: cannot read: {e}"))?;
    if !crate::mcap_in::is_mcap(head) {
        return Ok((Box::new(input), config, false));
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
    for n in &log.notes {
        eprintln!("{n}");
    }
    let csv = log.to_measurement_csv();
    Ok((
        Box::new(std::io::Cursor::new(csv.into_bytes())),
        Some(sc),
        true,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(sensors: &str) -> Scenario {
        Scenario::from_toml(&format!("[run]\nduration = 1.0\n{sensors}"), "s.toml").unwrap()
    }

    /// Which layout a header is read as, and the same values from either layout where both fit.
    #[test]
    fn layouts_are_told_apart_and_read_alike() {
        let five = Scenario::default_scenario();
        let bends = "t,bend_1,bend_2,bend_3,bend_4,bend_5";
        let (l, _, note) = RowLayout::parse(bends, Some(&five), None).unwrap();
        assert!(matches!(l, RowLayout::Trial { .. }) && note.is_none());
        let row = "0.1,0.5,,0.25,-1,2";
        let trial = l.parse_row(row, 2, None).unwrap();
        let table = MeasurementHeader::parse(bends, &five).unwrap();
        let m = table.parse_row(row, 2, None).unwrap();
        assert_eq!(trial.t, m.t);
        assert_eq!(format!("{:?}", trial.z), format!("{:?}", m.z));
        assert!(m.z[1].is_nan());
        // No trial-log header (bend_1 missing) but the scenario's measurements: a table.
        let two = scenario("[[sensors]]\nkind = \"bend\"\nactuators = [2, 4]\n");
        let (l, _, _) = RowLayout::parse("t,bend_4,bend_2", Some(&two), None).unwrap();
        let r = l.parse_row("0.1,4,2", 2, None).unwrap();
        assert_eq!(r.z, vec![2.0, 4.0]);
        assert!(matches!(l, RowLayout::Measurements(_)));
        // IMU columns need the scenario; a missing measurement is named; the trial-log error
        // stands when neither layout fits.
        let e = RowLayout::parse("t,imu_1_ax", None, None).unwrap_err();
        assert!(e.contains("--config"), "{e}");
        let imu = scenario("[[sensors]]\nkind = \"imu\"\nactuators = [1]\n");
        let e = RowLayout::parse("t,imu_1_ax,imu_1_ay", Some(&imu), None).unwrap_err();
        assert!(e.contains("`imu_1_wz`"), "{e}");
        let e = RowLayout::parse("t,bend_1,bend_2", Some(&five), None).unwrap_err();
        assert!(e.contains("2 sensor columns"), "{e}");
        let (l, _, _) =
            RowLayout::parse("t,imu_1_wz,temp,imu_1_ax,imu_1_ay", Some(&imu), None).unwrap();
        assert_eq!(l.unknown(), ["temp".to_string()]);
        assert!(l.check_strict("x.csv").unwrap_err().contains("temp"));
        let bad = l.parse_row("0.1,1,2,inf,3", 7, None).unwrap_err();
        assert_eq!((bad.line, bad.column.as_deref()), (7, Some("imu_1_ax")));
    }

    /// An MCAP log's rows of measurement columns read back to the same f64 values.
    #[test]
    fn measurement_csv_round_trips() {
        let imu = scenario("[[sensors]]\nkind = \"imu\"\nactuators = [1]\n");
        let log = SampleLog {
            file: "x".into(),
            names: measurement_names(&imu),
            t: vec![0.0, 0.1, 0.2],
            z: vec![
                vec![f64::NAN; 3],
                vec![0.1 + 0.2, -1e-300, std::f64::consts::PI],
                vec![1.0 / 3.0, f64::NAN, 2.0],
            ],
            health: None,
            skipped: Vec::new(),
            unknown: Vec::new(),
            notes: Vec::new(),
        };
        let back =
            parse_measurement_csv(&log.to_measurement_csv(), "x", &imu, false, true).unwrap();
        assert_eq!(back.t, log.t);
        assert_eq!(format!("{:?}", back.z), format!("{:?}", log.z));
    }
}
