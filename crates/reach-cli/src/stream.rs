//! Live REACH (`reach stream`): trial-log rows in as they arrive, one estimate row out per
//! sample, flushed at once.
//!
//! **Input.** CSV rows on a reader, line by line: the header first, then data rows, in either
//! layout of [`RowLayout`] (shared with `reach replay`): a trial log (`docs/design/formats.md`,
//! "Trial log"; `bend_i` columns are angles in rad, `raw_i` columns go through a calibration
//! ([`crate::calibrate`]), the log's sensor `i` feeds the scenario's bend sensor on actuator `i`),
//! or a table whose columns are `t` and the scenario's measurement names (`reach simulate`'s
//! `measurements.csv`: `bend_2`, `imu_3_ax`, `gps_x`, ...; an empty cell is no sample), for any
//! sensors. An MCAP file is turned into the second layout before it gets here
//! ([`crate::samples::stream_input`]). Without a scenario a trial log gets the one for its
//! column count ([`crate::log_input::scenario_for_columns`]), said on the diagnostics stream; a
//! table needs the scenario.
//! A bad row (unparsable, non-finite, time not increasing, wrong column count, longer than
//! [`MAX_LINE_BYTES`], or a time jump beyond the estimator's `max_gap_s`) is reported on
//! stderr, counted and skipped: the stream never stops on one; the estimator sees the gap as
//! missing measurements. An over-long line is consumed without being kept, so no input line can
//! grow the stream's memory.
//! The clock of the first [`CLOCK_INTERVALS`] intervals between accepted rows must lie
//! within [`PERIOD_TOLERANCE`](crate::log_input::PERIOD_TOLERANCE) (1 %) of the scenario's
//! `run.dt`, by the check `reach replay` makes of the same intervals ([`check_clock`]);
//! otherwise the stream stops with [`StreamError::Period`] (a stream with fewer rows is checked
//! at its end). A gap of
//! [`GAP_WARNING_PERIODS`](crate::log_input::GAP_WARNING_PERIODS) periods or more is warned
//! about on the diagnostics stream; the estimator counts its missing samples (`gap_samples`).
//! Columns other than the known ones are named there and ignored, or refused with `strict`.
//!
//! **Estimator.** Every accepted row is one [`Estimator::push`], the same call `reach replay`
//! makes per row with the same [`LabOptions`], so both give the same estimates (the time
//! handling, delay correction and every policy are the estimator's).
//!
//! **Real time.** Each sample's compute latency (from taking it off the input queue to its
//! output row being flushed) is measured against its sample period (its time gap to the previous
//! row; `dt` for the first); a sample over budget is a deadline miss. Latencies go into a
//! fixed-size log histogram (about 1 % resolution), so memory stays constant however long the
//! stream runs.
//!
//! **`--drop-late`.** Lines are read by a separate thread into a bounded queue, stamped on
//! arrival. When a sample is taken off the queue more than one period after it arrived and newer
//! samples are already waiting, the stream skips to the newest waiting sample: the skipped
//! samples get no output row and are counted as `dropped`, and the filter crosses the gap with
//! [`GapPolicy::Coast`] (the mean through one model step per skipped sample, `Q` added per step)
//! instead of full sigma-point predictions, so it catches up instead of falling further behind.
//! The skip stops short of a sample more than `max_gap_s` after the last estimated one (the
//! estimator would refuse that jump): the sample before it is estimated and the skipping goes on
//! from there, so a burst of any length is crossed with no row refused. The rule: every
//! estimated sample either started within one period of its arrival or was the newest read (or
//! the last one within `max_gap_s`); `wait_max_s` in the report is the largest such wait.
//! Without `--drop-late` every sample is processed (and gets its row). A stalled input blocks
//! the reader thread in its read and the filter in its queue receive: no polling, and since each
//! sample's budget is its own period, not the wall time since the last row, the rows after a
//! stall are not deadline misses.

use std::io::{BufRead, Write};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde::Serialize;

use reach::alarm::AlarmKind;
use reach::error::Num;
use reach::{Estimate, Estimator, EstimatorError, GapPolicy, Sample, SampleProblem};

use crate::log_input::{CLOCK_INTERVALS, LabOptions, check_clock, gap_warning, late_start_warning};
use crate::samples::{RowLayout, SampleRow};
use crate::scenario::Scenario;
use crate::trial::{BadRow, CurveFolds, SignalKind, unknown_note};

/// Rows in a row refused as going back in time, each later than the one before, that make a
/// restarted clock ([`StreamError::Restarted`]) rather than a few rows sent twice.
pub const RESTART_ROWS: usize = 5;

/// Bounded input queue between the reader thread and the filter (lines).
const QUEUE_LINES: usize = 1024;

/// Bad rows listed individually in `summary.json` (all are counted).
const LISTED_BAD_ROWS: usize = 100;

/// Why a stream cannot start (bad input, exit status 2).
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// The header is missing or does not fit the scenario or calibration.
    #[error("{source_name}: line {line} (header): {message}")]
    Header {
        /// Input name (`<stdin>` or a file).
        source_name: String,
        /// 1-based line of the header.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The scenario or the lab options cannot be used (bad input).
    #[error("{0}")]
    Scenario(String),
    /// The log's sample period is not the scenario's (bad input; see
    /// [`crate::log_input::PERIOD_TOLERANCE`]).
    #[error("{0}")]
    Period(String),
    /// The log resumed beyond the estimator's longest gap and stayed there (two rows in a row
    /// refused for it): one outlying time stamp is a bad row, this is the log's own jump, and
    /// every later row would be refused too (bad input, exit status 2).
    #[error("{0}")]
    Gap(String),
    /// The log's time went back and ran on from there ([`RESTART_ROWS`] rows in a row refused
    /// as not increasing, each later than the one before): its clock restarted (a second
    /// recording appended, a sender rebooted), and every row would be refused until the new
    /// clock passed the old one, then taken as if nothing had happened (bad input, exit 2).
    #[error("{0}")]
    Restarted(String),
    /// Reading the input or writing the output failed.
    #[error("{0}")]
    Io(String),
    /// The estimator failed beyond its recovery (runtime failure).
    #[error(transparent)]
    Estimator(#[from] EstimatorError),
}

/// Stream options.
#[derive(Debug, Clone, Copy, Default)]
pub struct StreamOptions {
    /// JSON lines instead of CSV.
    pub json: bool,
    /// Skip to the newest sample when more than one period behind.
    pub drop_late: bool,
    /// Do not report bad rows on stderr one by one (they are still counted).
    pub quiet_rows: bool,
    /// Refuse a log with unknown columns (default: named on stderr and ignored).
    pub strict: bool,
}

/// A fixed-size latency histogram: 100 log-spaced bins per decade from 1 ns to 1000 s, plus the
/// exact maximum and sum. Percentiles are the upper edge of their bin (<= 2.3 % high).
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    bins: Vec<u64>,
    count: u64,
    max_ns: u64,
    sum_ns: u128,
}

const BINS_PER_DECADE: f64 = 100.0;
const N_BINS: usize = 1200;

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            bins: vec![0; N_BINS],
            count: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }
}

impl LatencyHistogram {
    /// Record one latency.
    pub fn record(&mut self, d: Duration) {
        let ns = d.as_nanos().min(u128::from(u64::MAX)) as u64;
        let i = if ns <= 1 {
            0
        } else {
            (((ns as f64).log10() * BINS_PER_DECADE).ceil() as usize).min(N_BINS - 1)
        };
        self.bins[i] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += u128::from(ns);
    }

    /// Number of recorded latencies.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `q`-quantile (0..=1) in seconds (0 when empty).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut acc = 0;
        for (i, &c) in self.bins.iter().enumerate() {
            acc += c;
            if acc >= target {
                let edge = 10f64.powf(i as f64 / BINS_PER_DECADE) * 1e-9;
                return edge.min(self.max_ns as f64 * 1e-9);
            }
        }
        self.max_ns as f64 * 1e-9
    }

    /// The largest latency in seconds.
    pub fn max(&self) -> f64 {
        self.max_ns as f64 * 1e-9
    }

    /// The mean latency in seconds.
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_ns as f64 / self.count as f64 * 1e-9
        }
    }
}

/// What a stream did, reported at end of input.
#[derive(Debug, Clone, Serialize)]
pub struct StreamReport {
    /// Data lines read (excluding the header and blank lines).
    pub lines: u64,
    /// Estimate rows written.
    pub estimates: u64,
    /// Bad rows (counted and skipped).
    pub bad_rows: u64,
    /// The first bad rows, by line.
    pub bad_row_list: Vec<BadRow>,
    /// Valid samples skipped by `--drop-late`.
    pub dropped: u64,
    /// Samples whose compute latency exceeded their period.
    pub deadline_misses: u64,
    /// Latency percentiles. Units: s.
    pub latency_p50_s: f64,
    /// Units: s.
    pub latency_p90_s: f64,
    /// Units: s.
    pub latency_p99_s: f64,
    /// Units: s.
    pub latency_max_s: f64,
    /// Units: s.
    pub latency_mean_s: f64,
    /// Largest delay from a line's arrival to its row being flushed (includes queueing). Units: s.
    pub lag_max_s: f64,
    /// Largest wait of an estimated sample from its arrival to the start of its estimate
    /// (queueing, and with `--drop-late` the skipping; with it, at most one period unless the
    /// sample was the newest read). Units: s.
    pub wait_max_s: f64,
    /// The scenario's filter step. Units: s.
    pub dt_s: f64,
    /// Time of the last sample. Units: s.
    pub last_t: Option<f64>,
    /// Wall-clock duration of the stream. Units: s.
    pub wall_s: f64,
    /// Peak resident memory of the process at the end (Linux `VmHWM`). Units: KiB.
    pub peak_rss_kib: Option<u64>,
    /// Health alarms and divergence recoveries (same keys as `reach simulate`'s summary).
    pub alarms_and_recoveries: serde_json::Value,
    /// Share of updates whose windowed NIS was consistent, over the whole stream.
    pub consistency_fraction: f64,
    /// The estimator's counters (updates, gap samples, recoveries, skipped steps, resets).
    pub counters: Option<reach::Counters>,
    /// Health estimate after the last sample. Units: 1.
    pub final_estimate: Vec<f64>,
    /// The health random walk's sd per step after the last sample, per actuator (adapted with
    /// `[health_noise] adaptive`). Units: 1.
    pub final_health_walk_sd: Vec<f64>,
    /// The scenario the stream ran with (given or chosen for the log).
    #[serde(skip)]
    pub scenario: Option<Scenario>,
}

fn observe(changes: &mut reach::metrics::ChangeTracker, row: &SampleRow) {
    if let Some(h) = &row.health {
        changes.observe(row.t, h);
    }
}

/// Peak resident set size of this process (`VmHWM` of `/proc/self/status`), in KiB.
pub fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// The CSV header of the stream's output for `n` actuators.
pub fn csv_header(n: usize) -> String {
    let mut h = String::from("t");
    for i in 1..=n {
        h.push_str(&format!(",health_hat_{i}"));
    }
    for i in 1..=n {
        h.push_str(&format!(",health_sd_{i}"));
    }
    h.push_str(
        ",nis,nis_dof,nis_window_mean,nis_lower,nis_upper,verdict,alarms,events,recovery,latency_ms",
    );
    h
}

fn push_num(out: &mut String, v: Option<f64>) {
    use std::fmt::Write as _;
    if let Some(x) = v.filter(|x| x.is_finite()) {
        let _ = write!(out, "{x}");
    }
}

fn json_num(v: Option<f64>) -> serde_json::Value {
    v.and_then(serde_json::Number::from_f64)
        .map_or(serde_json::Value::Null, serde_json::Value::Number)
}

/// Format one output row into `out` (cleared first; no trailing newline).
fn format_row(out: &mut String, json: bool, t: f64, e: &Estimate, latency: Duration) {
    use std::fmt::Write as _;
    out.clear();
    let active: Vec<usize> = e
        .alarms
        .iter()
        .enumerate()
        .filter(|(_, a)| **a)
        .map(|(i, _)| i + 1)
        .collect();
    let events = &e.events;
    let latency_ms = latency.as_secs_f64() * 1e3;
    if json {
        let v = serde_json::json!({
            "t": json_num(Some(t)),
            "health_hat": e.health.iter().map(|&v| json_num(Some(v))).collect::<Vec<_>>(),
            "health_sd": e.sd.iter().map(|&v| json_num(Some(v))).collect::<Vec<_>>(),
            "nis": json_num(e.nis),
            "nis_dof": e.nis.map(|_| e.dof),
            "nis_window_mean": json_num(e.window_mean),
            "nis_lower": json_num(e.lower),
            "nis_upper": json_num(e.upper),
            "verdict": e.verdict_str(),
            "alarms": active,
            "events": events.iter().map(|a| serde_json::json!({
                "actuator": a.actuator,
                "kind": a.kind.as_str(),
                "probability": json_num(Some(a.probability)),
            })).collect::<Vec<_>>(),
            "recovery": e.recovery.map(|c| c.as_str()),
            "latency_ms": json_num(Some(latency_ms)),
        });
        let _ = write!(out, "{v}");
        return;
    }
    push_num(out, Some(t));
    for &v in e.health.iter().chain(&e.sd) {
        out.push(',');
        push_num(out, Some(v));
    }
    out.push(',');
    push_num(out, e.nis);
    out.push(',');
    if e.nis.is_some() {
        let _ = write!(out, "{}", e.dof);
    }
    for v in [e.window_mean, e.lower, e.upper] {
        out.push(',');
        push_num(out, v);
    }
    out.push(',');
    out.push_str(e.verdict_str());
    out.push(',');
    for (k, a) in active.iter().enumerate() {
        if k > 0 {
            out.push(' ');
        }
        let _ = write!(out, "A{a}");
    }
    out.push(',');
    for (k, a) in events.iter().enumerate() {
        if k > 0 {
            out.push(' ');
        }
        let kind = match a.kind {
            AlarmKind::Raised => "raised",
            AlarmKind::Cleared => "cleared",
        };
        let _ = write!(out, "{kind}:A{}", a.actuator);
    }
    out.push(',');
    if let Some(c) = e.recovery {
        out.push_str(c.as_str());
    }
    out.push(',');
    let _ = write!(out, "{latency_ms:.4}");
}

/// Longest line the stream reads (bytes, newline included). A longer line is a bad row: its
/// bytes are consumed up to its newline without being kept, so memory stays bounded (at most
/// `QUEUE_LINES` lines of this length wait in the queue) however long a line a sender writes.
/// 16 KiB holds a row of about 800 numeric columns.
pub const MAX_LINE_BYTES: usize = 16 * 1024;

/// A line as the reader thread hands it over.
enum Line {
    /// The line's text.
    Text(String),
    /// A line longer than [`MAX_LINE_BYTES`], discarded; its length in bytes.
    TooLong(u64),
    /// A line that is not UTF-8 text, a bad row; what is wrong with it
    /// ([`crate::samples::not_utf8`]).
    NotUtf8(String),
}

impl Line {
    fn text(&self) -> &str {
        match self {
            Line::Text(s) => s,
            Line::TooLong(_) | Line::NotUtf8(_) => "",
        }
    }

    /// What makes the line unreadable, if anything.
    fn problem(&self) -> Option<String> {
        match self {
            Line::Text(_) => None,
            Line::TooLong(len) => Some(format!(
                "the line is {len} bytes long (at most {MAX_LINE_BYTES})"
            )),
            Line::NotUtf8(why) => Some(why.clone()),
        }
    }
}

/// A line from the reader thread, stamped on arrival (`None` at end of input; `Err` on a
/// read error).
type Arrival = Result<Option<(Line, Instant)>, String>;

/// Read one line of at most `cap` bytes into `buf` (cleared first); a longer line is consumed to
/// its end with only its first `cap` bytes kept. Returns the line's full length in bytes, `None`
/// at end of input.
fn read_capped<R: BufRead>(
    input: &mut R,
    buf: &mut Vec<u8>,
    cap: usize,
) -> std::io::Result<Option<u64>> {
    buf.clear();
    let mut total = 0u64;
    loop {
        let avail = match input.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            return Ok((total > 0).then_some(total));
        }
        let (n, done) = match avail.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (avail.len(), false),
        };
        let room = cap.saturating_sub(buf.len());
        buf.extend_from_slice(&avail[..n.min(room)]);
        total += n as u64;
        input.consume(n);
        if done {
            return Ok(Some(total));
        }
    }
}

fn spawn_reader<R: BufRead + Send + 'static>(mut input: R) -> mpsc::Receiver<Arrival> {
    let (tx, rx) = mpsc::sync_channel::<Arrival>(QUEUE_LINES);
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        loop {
            let line = match read_capped(&mut input, &mut buf, MAX_LINE_BYTES) {
                Ok(None) => {
                    let _ = tx.send(Ok(None));
                    return;
                }
                Ok(Some(len)) if len > MAX_LINE_BYTES as u64 => Line::TooLong(len),
                // Invalid UTF-8 is a bad line, not the end of the stream.
                Ok(Some(_)) => match String::from_utf8(std::mem::take(&mut buf)) {
                    Ok(text) => Line::Text(text),
                    Err(e) => Line::NotUtf8(crate::samples::not_utf8(e.as_bytes())),
                },
                Err(e) => {
                    let _ = tx.send(Err(e.to_string()));
                    return;
                }
            };
            if tx.send(Ok(Some((line, Instant::now())))).is_err() {
                return;
            }
        }
    });
    rx
}

/// Run a stream: read the log from `input`, write estimates to `output`, report bad rows on
/// `diag`. `scenario` `None` chooses the embedded one for the log's column count. Returns the
/// report at end of input.
pub fn run_stream<R: BufRead + Send + 'static, W: Write, D: Write>(
    scenario: Option<&Scenario>,
    lab: &LabOptions,
    input: R,
    source_name: &str,
    mut output: W,
    mut diag: D,
    opts: StreamOptions,
) -> Result<StreamReport, StreamError> {
    let wall = Instant::now();
    let rx = spawn_reader(input);
    let io = |e: std::io::Error| StreamError::Io(format!("writing the estimates: {e}"));
    let recv = |rx: &mpsc::Receiver<Arrival>| -> Result<Option<(Line, Instant)>, StreamError> {
        match rx.recv() {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(e)) => Err(StreamError::Io(format!("{source_name}: cannot read: {e}"))),
            Err(_) => Ok(None),
        }
    };

    // Header: the first non-blank line.
    let mut line_no = 0usize;
    let (header, header_line) = loop {
        match recv(&rx)? {
            None => {
                return Err(StreamError::Header {
                    source_name: source_name.into(),
                    line: line_no.max(1),
                    message: "the input ended before a header".into(),
                });
            }
            Some((line, _)) => {
                line_no += 1;
                if let Some(message) = line.problem() {
                    return Err(StreamError::Header {
                        source_name: source_name.into(),
                        line: line_no,
                        message,
                    });
                }
                let line = line.text();
                // The input's byte-order mark starts its first line, blank or not: a BOM and a
                // blank line before the header was refused as a header whose first column is
                // `` (`replay` reads the same file).
                let line = match line_no {
                    1 => line.trim_start_matches('\u{feff}'),
                    _ => line,
                };
                if line.trim().is_empty() {
                    continue;
                }
                break (line.to_string(), line_no);
            }
        }
    };
    let (layout, sc, note) = RowLayout::parse(&header, scenario, lab.calibration.as_ref())
        .map_err(|message| StreamError::Header {
            source_name: source_name.into(),
            line: header_line,
            message,
        })?;
    let unused = match &layout {
        _ if lab.calibration.is_none() => None,
        RowLayout::Measurements(_) => {
            Some("the header names measurement columns, which hold angles (rad), not raw outputs")
        }
        RowLayout::Trial { header, .. } if header.signal == SignalKind::Bend => {
            Some("the header has bend_i columns (angles, rad), not raw_i")
        }
        RowLayout::Trial { .. } => None,
    };
    if let Some(what) = unused {
        return Err(StreamError::Header {
            source_name: source_name.into(),
            line: header_line,
            message: format!("{what}: {}", crate::samples::CALIBRATION_UNUSED),
        });
    }
    if let Some(note) = note {
        let _ = writeln!(diag, "{note}");
    }
    let unread = match &layout {
        RowLayout::Trial { header, .. } => {
            crate::samples::unread_sensor_columns(source_name, header, &sc)
        }
        RowLayout::Measurements(_) => None,
    };
    if opts.strict {
        layout
            .check_strict(source_name)
            .map_err(StreamError::Scenario)?;
        if let Some(what) = unread {
            return Err(StreamError::Scenario(format!("{what} (--strict)")));
        }
    } else {
        if let Some(note) = unknown_note(source_name, layout.unknown()) {
            let _ = writeln!(diag, "{note}");
        }
        if let Some(what) = unread {
            let _ = writeln!(diag, "{what}; ignored");
        }
    }
    let sc: &Scenario = &sc;
    let n_act = sc.n_actuators();
    let cfg = lab.estimator_config(sc);
    let mut est = Estimator::from_config(&cfg).map_err(|e| match e {
        EstimatorError::Config(c) => StreamError::Scenario(lab.config_error(&c, &sc.source)),
        e => StreamError::Estimator(e),
    })?;
    let mut present = vec![false; crate::samples::measurement_names(sc).len()];
    let mut buf = String::new();
    if !opts.json {
        writeln!(output, "{}", csv_header(n_act)).map_err(io)?;
        output.flush().map_err(io)?;
    }

    let mut hist = LatencyHistogram::default();
    let mut report = StreamReport {
        lines: 0,
        estimates: 0,
        bad_rows: 0,
        bad_row_list: Vec::new(),
        dropped: 0,
        deadline_misses: 0,
        latency_p50_s: 0.0,
        latency_p90_s: 0.0,
        latency_p99_s: 0.0,
        latency_max_s: 0.0,
        latency_mean_s: 0.0,
        lag_max_s: 0.0,
        wait_max_s: 0.0,
        dt_s: sc.dt,
        last_t: None,
        wall_s: 0.0,
        peak_rss_kib: None,
        alarms_and_recoveries: serde_json::Value::Null,
        consistency_fraction: 0.0,
        counters: None,
        final_estimate: Vec::new(),
        final_health_walk_sd: Vec::new(),
        scenario: None,
    };
    let mut changes = reach::metrics::ChangeTracker::new(n_act, cfg.filter.initial_health);
    let mut last_t: Option<f64> = None;
    let mut alarm_log = Vec::new();
    // The first intervals between consecutive accepted rows, for the period check.
    let mut intervals: Vec<f64> = Vec::with_capacity(CLOCK_INTERVALS);
    let mut period_checked = false;
    let mut gps_frame = crate::gps_frame::GpsFrameCheck::new(sc);
    let period_error = |intervals: &[f64]| {
        check_clock(intervals, sc)
            .err()
            .map(|m| StreamError::Period(format!("{source_name}: {m}")))
    };

    // Parse a line into a sample; bad rows are reported and counted here.
    let parse = |line: &Line,
                 line_no: usize,
                 last_t: Option<f64>,
                 est: &Estimator,
                 report: &mut StreamReport,
                 diag: &mut D,
                 intervals: &mut Vec<f64>,
                 gap_rows: &mut Vec<BadRow>,
                 folds: &mut CurveFolds|
     -> Option<SampleRow> {
        let problem = line.problem();
        if line.text().trim().is_empty() && problem.is_none() {
            return None;
        }
        report.lines += 1;
        let r = match (line, problem) {
            (Line::Text(line), None) => layout.parse_row(line, line_no, last_t),
            (_, reason) => Err(BadRow {
                line: line_no,
                column: None,
                reason: reason.unwrap_or_default(),
            }),
        }
        .and_then(|row| {
            est.check_time(row.t).map(|_| row).map_err(|reason| {
                let gap = matches!(reason, SampleProblem::Gap { .. });
                // One accepted row and no interval yet: the gap is the log's first interval.
                let units = if gap && last_t.is_some() && intervals.is_empty() {
                    crate::row_times::FIRST_INTERVAL_HINT
                } else {
                    ""
                };
                let bad = BadRow {
                    line: line_no,
                    column: Some("t".into()),
                    reason: format!("{reason}{units}"),
                };
                if gap {
                    gap_rows.push(bad.clone());
                }
                bad
            })
        })
        // After the time check, so that only a row the stream takes sets a sensor's side.
        .and_then(|row| match line {
            Line::Text(text) => layout.check_folds(text, line_no, folds).map(|()| row),
            _ => Ok(row),
        });
        if r.is_ok() {
            gap_rows.clear();
        }
        match r {
            Ok(row) => {
                if last_t.is_none() {
                    if let Some(w) = late_start_warning(source_name, est.config(), row.t) {
                        let _ = writeln!(diag, "{w}");
                    }
                }
                if let Some(prev) = last_t {
                    if intervals.len() < CLOCK_INTERVALS {
                        intervals.push(row.t - prev);
                    }
                    if let Some(w) = gap_warning(
                        source_name,
                        Some(line_no),
                        prev,
                        row.t,
                        crate::log_input::sample_interval(sc),
                    ) {
                        let _ = writeln!(diag, "{w}");
                    }
                }
                Some(row)
            }
            Err(bad) => {
                report.bad_rows += 1;
                if !opts.quiet_rows {
                    let _ = writeln!(
                        diag,
                        "{source_name}: line {}: {} (row skipped)",
                        bad.line,
                        bad.describe()
                    );
                }
                if report.bad_row_list.len() < LISTED_BAD_ROWS {
                    report.bad_row_list.push(bad);
                }
                None
            }
        }
    };

    let mut pending: Option<(Line, Instant)> = None;
    // Rows refused in a row for a gap beyond the estimator's limit (cleared by a good row).
    let mut gap_rows: Vec<BadRow> = Vec::new();
    let mut folds = layout.curve_folds();
    // Rows refused in a row as not increasing, with their times (line, t; cleared by a good
    // row): a clock that restarted runs on below the last accepted time.
    let mut back_rows = crate::row_times::Restart::default();
    // The last two accepted rows (time, line), to tell one row stamped ahead from a restart.
    let mut accepted: [Option<(f64, usize)>; 2] = [None, None];
    let mut ended = false;
    while !ended {
        let (line, arrived) = match pending.take() {
            Some(p) => p,
            None => match recv(&rx)? {
                Some(p) => p,
                None => break,
            },
        };
        line_no += 1;
        let Some(mut row) = parse(
            &line,
            line_no,
            last_t,
            &est,
            &mut report,
            &mut diag,
            &mut intervals,
            &mut gap_rows,
            &mut folds,
        ) else {
            if gap_rows.len() >= 2 {
                return Err(StreamError::Gap(format!(
                    "{source_name}: lines {} and {}: the log resumes beyond the estimator's longest \
                     gap ({}); it cannot predict across it (start a new stream from line {})",
                    gap_rows[0].line, gap_rows[1].line, gap_rows[0].reason, gap_rows[0].line
                )));
            }
            // Without this, a log whose clock restarted (T1.csv appended to itself) was skipped
            // row by row to its end, with exit status 0, or until the new clock passed the old
            // and its rows were estimated as the continuation of the first recording.
            let restarted = match (&line, last_t) {
                (Line::Text(text), Some(prev)) => layout
                    .parse_row(text, line_no, None)
                    .ok()
                    .filter(|r| r.t <= prev)
                    .and_then(|r| back_rows.went_back(line_no, r.t)),
                _ => None,
            };
            if let Some(crate::row_times::Restarted {
                first: (first, t0),
                last: (last, t1),
                rows,
            }) = restarted
            {
                if let Some((hint, (_, p_line))) = accepted[1].and_then(|l| {
                    crate::row_times::lone_ahead_hint(accepted[0], l, t0).map(|h| (h, l))
                }) {
                    return Err(StreamError::Restarted(format!(
                        "{source_name}: line {p_line}: lines {first} to {last} ({} s to {} s) \
                         are not after it, {rows} rows in a row refused as not increasing, not \
                         a restarted clock{hint}; the stream estimated it, so start a new stream \
                         from line {first} or fix the log",
                        Num(t0),
                        Num(t1)
                    )));
                }
                return Err(StreamError::Restarted(format!(
                    "{source_name}: lines {first} to {last}: the time went back from {} s to {} s \
                     and runs on from there ({} s at line {last}; {} rows in a row refused as not \
                     increasing): the log's clock restarted (a second recording appended?); start \
                     a new stream from line {first}",
                    Num(last_t.unwrap_or(f64::NAN)),
                    Num(t0),
                    Num(t1),
                    rows
                )));
            }
            continue;
        };
        back_rows.clear();
        if !period_checked && intervals.len() == CLOCK_INTERVALS {
            period_checked = true;
            if let Some(e) = period_error(&intervals) {
                return Err(e);
            }
        }
        let mut arrived = arrived;
        let period = match last_t {
            Some(p) => row.t - p,
            None => sc.dt,
        };
        let mut coast = false;
        if opts.drop_late && arrived.elapsed().as_secs_f64() > period {
            // Behind by more than a period: skip to the newest sample already waiting.
            loop {
                match rx.try_recv() {
                    Ok(Ok(Some((next, at)))) => {
                        // Skipping on would cross more than max_gap_s of log time, which the
                        // estimator refuses as a gap: take this sample, then go on dropping.
                        let beyond_gap = match &next {
                            Line::Text(text) => layout
                                .parse_row(text, line_no + 1, Some(row.t))
                                .is_ok_and(|r| {
                                    matches!(est.check_time(r.t), Err(SampleProblem::Gap { .. }))
                                }),
                            Line::TooLong(_) | Line::NotUtf8(_) => false,
                        };
                        if beyond_gap {
                            pending = Some((next, at));
                            break;
                        }
                        line_no += 1;
                        observe(&mut changes, &row);
                        if let Some(r) = parse(
                            &next,
                            line_no,
                            Some(row.t),
                            &est,
                            &mut report,
                            &mut diag,
                            &mut intervals,
                            &mut gap_rows,
                            &mut folds,
                        ) {
                            report.dropped += 1;
                            coast = true;
                            row = r;
                            arrived = at;
                        }
                    }
                    Ok(Ok(None)) => {
                        ended = true;
                        break;
                    }
                    Ok(Err(e)) => {
                        return Err(StreamError::Io(format!("{source_name}: cannot read: {e}")));
                    }
                    Err(_) => break,
                }
            }
        }
        let start = Instant::now();
        report.wait_max_s = report
            .wait_max_s
            .max(start.duration_since(arrived).as_secs_f64());
        observe(&mut changes, &row);
        for (p, v) in present.iter_mut().zip(&row.z) {
            *p = v.is_finite();
        }
        let sample = Sample {
            t: row.t,
            z: &row.z,
            present: &present,
            gap: if coast {
                GapPolicy::Coast
            } else {
                GapPolicy::Predict
            },
        };
        if let Some(w) = gps_frame.push(source_name, row.t, &row.z, &present) {
            let _ = writeln!(diag, "{w}");
        }
        let e = est.push(&sample)?;
        alarm_log.extend_from_slice(&e.events);
        let compute = start.elapsed();
        format_row(&mut buf, opts.json, row.t, e, compute);
        buf.push('\n');
        output.write_all(buf.as_bytes()).map_err(io)?;
        output.flush().map_err(io)?;
        // The figure the row printed: the percentiles and the misses count what each row's
        // `latency_ms` says (the write and flush go into `lag_max_s`, arrival to flush). A
        // second reading after the flush let a row that printed 9.9 ms count as a miss.
        hist.record(compute);
        if compute.as_secs_f64() > period {
            report.deadline_misses += 1;
        }
        report.lag_max_s = report.lag_max_s.max(arrived.elapsed().as_secs_f64());
        report.estimates += 1;
        last_t = Some(row.t);
        accepted = [accepted[1], Some((row.t, line_no))];
    }

    if let Some(w) = gps_frame.finish(source_name) {
        let _ = writeln!(diag, "{w}");
    }
    // A stream shorter than the check's intervals is checked at its end.
    if let Some(e) = period_error(&intervals).filter(|_| !period_checked) {
        return Err(e);
    }
    report.latency_p50_s = hist.quantile(0.50);
    report.latency_p90_s = hist.quantile(0.90);
    report.latency_p99_s = hist.quantile(0.99);
    report.latency_max_s = hist.max();
    report.latency_mean_s = hist.mean();
    report.last_t = last_t;
    report.wall_s = wall.elapsed().as_secs_f64();
    report.peak_rss_kib = peak_rss_kib();
    report.alarms_and_recoveries = crate::report::alarm_recovery_json(
        &est.alarm_summary(&reach::metrics::experiment_change_times(
            changes.change_times(),
            cfg.gait.ramp_s + cfg.delay_s,
        )),
        &alarm_log,
        est.recoveries(),
        est.counters().skipped_steps,
    );
    report.consistency_fraction = est.consistency_fraction();
    report.counters = Some(*est.counters());
    report.final_estimate = est.estimate().health.clone();
    report.final_health_walk_sd = est.health_walk_sd();
    report.scenario = Some(sc.clone());
    Ok(report)
}

/// The `summary.json` of a stream.
pub fn summary_json(sc: &Scenario, report: &StreamReport) -> serde_json::Value {
    let mut doc = serde_json::json!({
        "scenario": sc.name,
        "scenario_source": sc.source,
        "scenario_sha256": crate::report::scenario_hash(sc),
        "version": crate::report::VERSION,
        "mode": "stream",
    });
    if let (Some(o), Ok(serde_json::Value::Object(r))) =
        (doc.as_object_mut(), serde_json::to_value(report))
    {
        for (k, v) in r {
            if k == "alarms_and_recoveries" {
                if let serde_json::Value::Object(ar) = v {
                    o.extend(ar);
                }
            } else {
                o.insert(k, v);
            }
        }
    }
    doc
}

/// The end-of-stream report for stderr.
pub fn describe(report: &StreamReport) -> String {
    let ms = |s: f64| s * 1e3;
    let ar = &report.alarms_and_recoveries;
    format!(
        "stream: {} samples, {} estimates, {} bad rows, {} dropped; latency p50 {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} deadline misses ({:.2} %) against the sample period; {} gap samples; {} recoveries; {} alarm events",
        report.lines,
        report.estimates,
        report.bad_rows,
        report.dropped,
        ms(report.latency_p50_s),
        ms(report.latency_p90_s),
        ms(report.latency_p99_s),
        ms(report.latency_max_s),
        report.deadline_misses,
        100.0 * report.deadline_misses as f64 / report.estimates.max(1) as f64,
        report.counters.map_or(0, |c| c.gap_samples),
        ar["recoveries"].as_u64().unwrap_or(0),
        ar["alarm_events"].as_array().map_or(0, |a| a.len()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_quantiles_are_close() {
        let mut h = LatencyHistogram::default();
        for us in 1..=1000u64 {
            h.record(Duration::from_micros(us));
        }
        let p50 = h.quantile(0.5);
        assert!((p50 - 500e-6).abs() / 500e-6 < 0.025, "{p50}");
        let p99 = h.quantile(0.99);
        assert!((p99 - 990e-6).abs() / 990e-6 < 0.025, "{p99}");
        assert!((h.max() - 1e-3).abs() < 1e-12);
        assert_eq!(h.count(), 1000);
        assert_eq!(LatencyHistogram::default().quantile(0.5), 0.0);
    }

    #[test]
    fn csv_header_columns() {
        let h = csv_header(2);
        assert!(h.starts_with("t,health_hat_1,health_hat_2,health_sd_1,health_sd_2,nis,"));
        assert!(h.ends_with("latency_ms"));
    }
}
