//! Live REACH (`reach stream`): trial-log rows in as they arrive, one estimate row out per
//! sample, flushed at once.
//!
//! **Input.** A trial log (experiment notes, "Trial logs") on a reader, line by line: the
//! header first, then data rows. `bend_i` columns are angles (rad); `raw_i` columns go through
//! a calibration ([`crate::calibrate`]). The log's sensor `i` feeds the scenario's bend sensor
//! on actuator `i`, so the scenario may use any subset of the log's sensors, but only bend
//! sensors (a log carries no IMU or GPS). Rows are parsed by [`TrialHeader::parse_row`], the
//! reader `reach replay` uses. A bad row (unparsable, non-finite, time not increasing, wrong
//! column count, or a time jump beyond [`MAX_GAP_S`]) is reported on stderr, counted and
//! skipped: the stream never stops on one; the filter sees the gap as missing measurements.
//!
//! **Time.** The filter starts at rest at t = 0 (or at the first row's time if that is
//! negative or beyond [`MAX_GAP_S`]). A row at time t is reached from the previous filter time
//! by `round(gap / dt)` steps of the scenario's `dt` (at least one): prediction-only steps over
//! the missing samples, then one step with the update. A row at the filter's own start time gets
//! the initial estimate (no update), as `reach simulate`'s first row does. The per-sample loop is
//! [`Live::push`], shared with the batch reader [`batch`].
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
//! [`Reach::coast`] (the mean through one model step per skipped sample, `Q` added per step)
//! instead of full sigma-point predictions, so it catches up instead of falling further behind.
//! Without `--drop-late` every sample is processed (and gets its row).

use std::io::{BufRead, Write};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::alarm::AlarmKind;
use crate::calibrate::Calibration;
use crate::run::{EstimateSample, Reach, RunError};
use crate::scenario::Scenario;
use crate::trial::{BadRow, SignalKind, TrialHeader, TrialLog, TrialRow};

/// A row whose time is more than this after the previous accepted row (or, for the first row,
/// after t = 0) is a bad row. Units: s.
pub const MAX_GAP_S: f64 = 10.0;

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
    /// The scenario cannot be fed from a trial log.
    #[error("{0}")]
    Scenario(String),
    /// Reading the input or writing the output failed.
    #[error("{0}")]
    Io(String),
    /// The filter failed beyond its recovery (runtime failure).
    #[error(transparent)]
    Run(#[from] RunError),
}

/// Maps a trial-log row to the scenario's measurement vector.
#[derive(Debug, Clone)]
pub struct Feed {
    /// For each measurement row of the scenario, the log's sensor index (0-based).
    source: Vec<usize>,
    calibration: Option<Calibration>,
}

impl Feed {
    /// Check that the scenario can be fed from a log with this header (every sensor a bend
    /// sensor on an actuator the log has; raw logs need a calibration covering every sensor).
    pub fn new(
        sc: &Scenario,
        header: &TrialHeader,
        calibration: Option<&Calibration>,
    ) -> Result<Feed, String> {
        let mut source = Vec::new();
        for (i, s) in sc.sensors.iter().enumerate() {
            match (s.kind, s.actuator) {
                (assrsim::SensorKind::Bend, Some(a)) if a <= header.n => source.push(a - 1),
                (assrsim::SensorKind::Bend, Some(a)) => {
                    return Err(format!(
                        "the scenario's bend sensor on A{a} has no column in the log (it has {} sensors)",
                        header.n
                    ));
                }
                (kind, _) => {
                    return Err(format!(
                        "the scenario's sensor {} is {kind:?}; a trial log carries bend sensors only",
                        i + 1
                    ));
                }
            }
        }
        if source.is_empty() {
            return Err("the scenario has no sensors".into());
        }
        let calibration = match header.signal {
            SignalKind::Raw => {
                let c = calibration.ok_or(
                    "the log has raw_i columns: give --calibration FILE to map them to angles",
                )?;
                if c.sensor.len() < header.n {
                    return Err(format!(
                        "the calibration covers {} sensors, the log has {}",
                        c.sensor.len(),
                        header.n
                    ));
                }
                Some(c.clone())
            }
            SignalKind::Bend => None,
        };
        Ok(Feed {
            source,
            calibration,
        })
    }

    /// Number of measurement rows.
    pub fn dim(&self) -> usize {
        self.source.len()
    }

    /// Fill `z` (angles, rad) from a row; `present` is true where the value is finite.
    pub fn fill(&self, row: &TrialRow, z: &mut [f64], present: &mut [bool]) {
        for ((zj, pj), &i) in z.iter_mut().zip(present.iter_mut()).zip(&self.source) {
            let x = row.signal[i];
            let v = match &self.calibration {
                Some(c) => c.sensor[i].angle(x),
                None => x,
            };
            *zj = v;
            *pj = v.is_finite();
        }
    }
}

/// REACH advanced by timestamped samples: the per-sample loop of `reach stream` and [`batch`].
pub struct Live {
    /// The estimator.
    pub reach: Reach,
    dt: f64,
    t_filter: Option<f64>,
    no_rows: Vec<bool>,
}

impl Live {
    /// REACH for a scenario, not started (the first sample fixes the time origin).
    pub fn new(sc: &Scenario) -> Result<Live, RunError> {
        let reach = Reach::new(sc)?;
        let m = reach.model.sensors().iter().map(|s| s.dim()).sum();
        Ok(Live {
            reach,
            dt: sc.dt,
            t_filter: None,
            no_rows: vec![false; m],
        })
    }

    /// The filter's current time (None before the first sample).
    pub fn time(&self) -> Option<f64> {
        self.t_filter
    }

    /// Whether a sample at `t` is acceptable (after the filter time, within [`MAX_GAP_S`]).
    pub fn check_time(&self, t: f64) -> Result<(), String> {
        let from = self.t_filter.unwrap_or(0.0);
        if self.t_filter.is_some() && t <= from {
            return Err(format!(
                "time {t} s does not exceed the filter time {from} s"
            ));
        }
        if t - from > MAX_GAP_S && self.t_filter.is_some() {
            return Err(format!(
                "time {t} s is {} s after the previous sample (more than {MAX_GAP_S} s)",
                t - from
            ));
        }
        Ok(())
    }

    fn origin(&mut self, t: f64) -> f64 {
        *self
            .t_filter
            .get_or_insert(if (0.0..=MAX_GAP_S).contains(&t) {
                0.0
            } else {
                t
            })
    }

    /// Number of filter steps from the filter time to `t`.
    fn steps_to(&self, from: f64, t: f64) -> usize {
        (((t - from) / self.dt).round() as usize).max(1)
    }

    /// Process one sample at `t` with measurement `z` (`present` false: missing) and return
    /// its estimate. With `coast`, the missing samples before it are crossed with
    /// [`Reach::coast`] instead of prediction steps (`--drop-late`).
    pub fn push(
        &mut self,
        t: f64,
        z: &[f64],
        present: &[bool],
        coast: bool,
    ) -> Result<EstimateSample, RunError> {
        let from = self.origin(t);
        if t <= from {
            // The start sample: the initial estimate, no update.
            return Ok(self.reach.estimate());
        }
        let steps = self.steps_to(from, t);
        let dt = self.dt;
        if coast && steps > 1 {
            self.reach.coast(from, dt, steps - 1)?;
        } else {
            for j in 0..steps - 1 {
                let no = std::mem::take(&mut self.no_rows);
                let r = self.reach.step(from + j as f64 * dt, dt, z, &no);
                self.no_rows = no;
                r?;
            }
        }
        let t_prev = if steps == 1 {
            from
        } else {
            from + (steps - 1) as f64 * dt
        };
        let e = self.reach.step(t_prev, dt, z, present)?;
        self.t_filter = Some(t);
        Ok(e)
    }
}

/// One estimate of [`batch`].
#[derive(Debug, Clone)]
pub struct BatchSample {
    /// Sample time. Units: s.
    pub t: f64,
    /// The estimate.
    pub estimate: EstimateSample,
}

/// REACH over a whole parsed log with the same per-sample loop as the stream (every row
/// processed): the reference `reach stream` must reproduce.
pub fn batch(
    sc: &Scenario,
    log: &TrialLog,
    calibration: Option<&Calibration>,
) -> Result<Vec<BatchSample>, StreamError> {
    let feed = Feed::new(sc, &log.header, calibration).map_err(|message| StreamError::Header {
        source_name: log.file.clone(),
        line: 1,
        message,
    })?;
    let mut live = Live::new(sc)?;
    let mut z = vec![0.0; feed.dim()];
    let mut present = vec![false; feed.dim()];
    let mut out = Vec::with_capacity(log.rows.len());
    for row in &log.rows {
        if live.check_time(row.t).is_err() {
            continue;
        }
        feed.fill(row, &mut z, &mut present);
        let estimate = live.push(row.t, &z, &present, false)?;
        out.push(BatchSample { t: row.t, estimate });
    }
    Ok(out)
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
fn format_row(
    out: &mut String,
    json: bool,
    t: f64,
    e: &EstimateSample,
    reach: &Reach,
    latency: Duration,
) {
    use std::fmt::Write as _;
    out.clear();
    let active: Vec<usize> = reach
        .alarms
        .active()
        .iter()
        .enumerate()
        .filter(|(_, a)| **a)
        .map(|(i, _)| i + 1)
        .collect();
    let events = reach.alarm_events();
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
            "verdict": e.verdict,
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
    out.push_str(&e.verdict);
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

/// A line from the reader thread, stamped on arrival (`None` at end of input; `Err` on a
/// read error).
type Arrival = Result<Option<(String, Instant)>, String>;

fn spawn_reader<R: BufRead + Send + 'static>(mut input: R) -> mpsc::Receiver<Arrival> {
    let (tx, rx) = mpsc::sync_channel::<Arrival>(QUEUE_LINES);
    std::thread::spawn(move || {
        loop {
            let mut line = String::new();
            match input.read_line(&mut line) {
                Ok(0) => {
                    let _ = tx.send(Ok(None));
                    return;
                }
                Ok(_) => {
                    if tx.send(Ok(Some((line, Instant::now())))).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    // Invalid UTF-8 is a bad line, not the end of the stream.
                    if e.kind() == std::io::ErrorKind::InvalidData {
                        if tx
                            .send(Ok(Some(("\u{fffd}".into(), Instant::now()))))
                            .is_err()
                        {
                            return;
                        }
                        continue;
                    }
                    let _ = tx.send(Err(e.to_string()));
                    return;
                }
            }
        }
    });
    rx
}

/// Change times from a log's `health_i` columns: the first row whose health differs from the
/// first row's.
struct ChangeTracker {
    first: Option<Vec<f64>>,
    change: Vec<Option<f64>>,
}

impl ChangeTracker {
    fn observe(&mut self, row: &TrialRow) {
        let Some(h) = &row.health else { return };
        match &self.first {
            None => self.first = Some(h.clone()),
            Some(f) => {
                for (i, (&a, &b)) in h.iter().zip(f).enumerate() {
                    if a != b && self.change[i].is_none() {
                        self.change[i] = Some(row.t);
                    }
                }
            }
        }
    }
}

/// Run a stream: read the log from `input`, write estimates to `output`, report bad rows on
/// `diag`. Returns the report at end of input.
pub fn run_stream<R: BufRead + Send + 'static, W: Write, D: Write>(
    sc: &Scenario,
    calibration: Option<&Calibration>,
    input: R,
    source_name: &str,
    mut output: W,
    mut diag: D,
    opts: StreamOptions,
) -> Result<StreamReport, StreamError> {
    let wall = Instant::now();
    let rx = spawn_reader(input);
    let io = |e: std::io::Error| StreamError::Io(format!("writing the estimates: {e}"));
    let recv = |rx: &mpsc::Receiver<Arrival>| -> Result<Option<(String, Instant)>, StreamError> {
        match rx.recv() {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(e)) => Err(StreamError::Io(format!("{source_name}: cannot read: {e}"))),
            Err(_) => Ok(None),
        }
    };

    // Header: the first non-blank line.
    let mut line_no = 0usize;
    let header = loop {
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
                if line.trim().is_empty() {
                    continue;
                }
                break TrialHeader::parse(&line).map_err(|message| StreamError::Header {
                    source_name: source_name.into(),
                    line: line_no,
                    message,
                })?;
            }
        }
    };
    let header_line = line_no;
    let feed = Feed::new(sc, &header, calibration).map_err(|message| StreamError::Header {
        source_name: source_name.into(),
        line: header_line,
        message,
    })?;
    let n_act = sc.n_actuators();
    let mut live = Live::new(sc)?;
    let mut z = vec![0.0; feed.dim()];
    let mut present = vec![false; feed.dim()];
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
        dt_s: sc.dt,
        last_t: None,
        wall_s: 0.0,
        peak_rss_kib: None,
        alarms_and_recoveries: serde_json::Value::Null,
    };
    let mut changes = ChangeTracker {
        first: None,
        change: vec![None; n_act],
    };
    let mut last_t: Option<f64> = None;
    let mut alarm_log = Vec::new();

    // Parse a line into a sample; bad rows are reported and counted here.
    let parse = |line: &str,
                 line_no: usize,
                 last_t: Option<f64>,
                 live: &Live,
                 report: &mut StreamReport,
                 diag: &mut D|
     -> Option<TrialRow> {
        if line.trim().is_empty() {
            return None;
        }
        report.lines += 1;
        let r = header.parse_row(line, line_no, last_t).and_then(|row| {
            live.check_time(row.t)
                .map(|_| row)
                .map_err(|reason| BadRow {
                    line: line_no,
                    column: Some("t".into()),
                    reason,
                })
        });
        match r {
            Ok(row) => Some(row),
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

    let mut pending: Option<(String, Instant)> = None;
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
        let Some(mut row) = parse(&line, line_no, last_t, &live, &mut report, &mut diag) else {
            continue;
        };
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
                        line_no += 1;
                        changes.observe(&row);
                        if let Some(r) =
                            parse(&next, line_no, Some(row.t), &live, &mut report, &mut diag)
                        {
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
        changes.observe(&row);
        feed.fill(&row, &mut z, &mut present);
        let e = live.push(row.t, &z, &present, coast)?;
        alarm_log.extend_from_slice(live.reach.alarm_events());
        let compute = start.elapsed();
        format_row(&mut buf, opts.json, row.t, &e, &live.reach, compute);
        buf.push('\n');
        output.write_all(buf.as_bytes()).map_err(io)?;
        output.flush().map_err(io)?;
        let compute = start.elapsed();
        hist.record(compute);
        if compute.as_secs_f64() > period {
            report.deadline_misses += 1;
        }
        report.lag_max_s = report.lag_max_s.max(arrived.elapsed().as_secs_f64());
        report.estimates += 1;
        last_t = Some(row.t);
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
        &live.reach.alarms.summary(&changes.change),
        &alarm_log,
        live.reach.recoveries(),
        live.reach.skipped_steps(),
    );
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
        "stream: {} samples, {} estimates, {} bad rows, {} dropped; latency p50 {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} deadline misses ({:.2} %) against the sample period; {} recoveries; {} alarm events",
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
