//! MCAP files as `reach replay` / `reach stream` input: REACH's own `run.mcap` and ROS 2 bags
//! (see docs/design/formats-mcap.md).
//!
//! **REACH recordings** (a `/reach/measurements` channel, JSON): each message's `t` and
//! `values{name: value}` is one sample; a quantity left out (or `null`, as recordings before
//! the Foxglove-compatible schemas wrote it) has no sample. The recording's scenario
//! (metadata `reach`/`scenario`) is the default scenario.
//!
//! **ROS 2 bags** (channels with message encoding `cdr`): `sensor_msgs/msg/Imu` feeds an IMU
//! (`linear_acceleration.x`, `.y`, `angular_velocity.z` → `imu_k_ax`, `imu_k_ay`, `imu_k_wz`),
//! `std_msgs/msg/Float64` one bend row, `std_msgs/msg/Float64MultiArray` one bend row per
//! entry, `sensor_msgs/msg/JointState` one bend row per `position` entry (at its
//! `header.stamp`; by index, or by the joint's `name` when the topic maps a table of names), and `geometry_msgs/msg/PointStamped` or `PoseStamped` the GPS (`point.x`, `.y` or
//! `pose.position.x`, `.y` → `gps_x`, `gps_y`: a position fix or a motion-capture pose in the
//! world frame, m), or `sensor_msgs/msg/NavSatFix` the GPS (latitude and longitude placed in the
//! world frame from `[log] gps_origin`, see [`crate::geodetic`]; a message without a fix is no
//! sample). The scenario's `[log.topics]` maps topics to measurement names (default:
//! `/imu_k` for the IMU on actuator k, `/bend_k` for its bend sensor, `/gps` for the GPS);
//! `[log] ignore` lists topics to skip.
//! Times: the stamped types' `header.stamp`; the headerless std_msgs types use the message's
//! log time.
//! Messages are sorted by that time (stable), and the messages within `[log] sync_window_s`
//! (default: half a step) of a sample's first one make that sample, one per topic, at the mean
//! of their times; one topic twice at the same time is an error. With `--calibration` bend
//! values are raw sensor outputs (voltages) mapped to angles, else angles (rad).
//!
//! Every error names the file, the topic and the message's log time (s).
//!
//! # Modules
//! - `structure`: the file's records checked before reading; `routes`: topics to measurement
//!   rows from `[log]`; `ros2`: the ROS 2 messages decoded from CDR.

use std::collections::BTreeMap;

use reach::error::Num;
use serde::Deserialize;

use crate::calibrate::Calibration;
use crate::samples::{SampleLog, measurement_names};
use crate::scenario::Scenario;

mod ros2;
mod routes;
mod structure;

use ros2::*;
use routes::*;
use structure::*;

pub use routes::log_section;
pub(crate) use routes::topics_problem;

/// The 8 bytes every MCAP file starts with.
pub const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The longest record read (1 GiB): far above any sensor message, and what keeps a corrupt
/// length from overflowing the reader.
const MAX_RECORD_BYTES: usize = 1 << 30;

/// Topic of a REACH recording's sensor samples.
pub const REACH_MEASUREMENTS: &str = crate::output::mcap_out::TOPIC_MEASUREMENTS;

/// Whether `bytes` start like an MCAP file.
pub fn is_mcap(bytes: &[u8]) -> bool {
    bytes.starts_with(MCAP_MAGIC)
}

/// `[log]` of a scenario: how a ROS 2 bag's topics feed the scenario's measurements.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct LogSection {
    /// Topic → measurement name (`"imu_3"` for an Imu topic, `"bend_2"` for a Float64),
    /// names (a Float64MultiArray's or JointState's entries in order; `""` skips an entry), or
    /// a table of a JointState's joint names → measurement names.
    #[serde(default)]
    pub topics: BTreeMap<String, TopicTarget>,
    /// Topics in the bag that feed nothing (any other unmapped topic is an error).
    #[serde(default)]
    pub ignore: Vec<String>,
    /// Messages stamped within this window of a sample's first message join that sample
    /// (ROS's approximate-time synchronisation), unless their topic is already in it.
    /// Default: half of `run.dt`. Units: s; `0 <= sync_window_s < run.dt`.
    pub sync_window_s: Option<f64>,
    /// Where and which way the head starts, for `sensor_msgs/msg/NavSatFix` GPS topics
    /// (latitude and longitude); none: such a topic is refused.
    pub gps_origin: Option<crate::geodetic::GpsOrigin>,
}

impl LogSection {
    /// The sample window in ns for a scenario step `dt` (s), or why the given one cannot be
    /// used. Why a window at all: the drivers of a robot's sensors stamp their messages with
    /// their own clocks, so one sample's messages differ by a fraction of a millisecond, and
    /// grouping only equal stamps made every message a sample of its own.
    pub fn sync_window_ns(&self, dt: f64) -> Result<u64, String> {
        let w = self.sync_window_s.unwrap_or(0.5 * dt);
        if !(w.is_finite() && w >= 0.0 && w < dt) {
            return Err(format!(
                "[log] sync_window_s = {}: must be at least 0 and less than run.dt = {} s \
                 (a window of a whole step would merge consecutive samples)",
                reach::error::Num(w),
                reach::error::Num(dt)
            ));
        }
        Ok((w * 1e9).round() as u64)
    }

    /// Why `ignore` cannot be used as given, if it cannot: a topic listed twice, an empty
    /// topic name, or a topic both ignored and mapped in `topics` (the list would silently win
    /// and the sensor it maps get no sample). Found by the sweep of 2026-12-24.
    pub fn ignore_problem(&self) -> Option<String> {
        for (i, t) in self.ignore.iter().enumerate() {
            if t.is_empty() {
                return Some(format!("[log] ignore: entry {i} is an empty topic name"));
            }
            if self.ignore[..i].contains(t) {
                return Some(format!("[log] ignore lists the topic {t:?} twice"));
            }
            if self.topics.contains_key(t) {
                return Some(format!(
                    "[log] ignore lists the topic {t:?}, which [log.topics] maps: a topic is either read or \
                     ignored, not both"
                ));
            }
        }
        None
    }
}

/// What one topic feeds.
#[derive(Debug, Clone, serde::Serialize)]
#[serde(untagged)]
pub enum TopicTarget {
    /// One sensor (`imu_k`) or one measurement row (`bend_k`).
    One(String),
    /// A Float64MultiArray's or JointState's entries, in order.
    Many(Vec<String>),
    /// A JointState's joints by `name`: joint name → measurement (`""` skips the joint).
    /// Why by name: ROS identifies a joint by its name, not its place, and a driver (or
    /// `joint_state_broadcaster`) may order the joints as it likes, add joints that are no
    /// bend sensor, or publish each joint in a message of its own.
    Named(BTreeMap<String, String>),
}

/// By hand rather than `untagged`, whose error ("data did not match any variant") names
/// neither the entry nor what it should be.
impl<'de> Deserialize<'de> for TopicTarget {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let name = |v: toml::Value, at: String| match v {
            toml::Value::String(s) => Ok(s),
            other => Err(D::Error::custom(format!(
                "{at}: expected a measurement name (a string), got {other}"
            ))),
        };
        match toml::Value::deserialize(d)? {
            toml::Value::String(s) => Ok(TopicTarget::One(s)),
            toml::Value::Array(a) => a
                .into_iter()
                .enumerate()
                .map(|(i, v)| name(v, format!("entry {i}")))
                .collect::<Result<_, _>>()
                .map(TopicTarget::Many),
            toml::Value::Table(t) => t
                .into_iter()
                .map(|(j, v)| name(v, format!("joint {j:?}")).map(|n| (j, n)))
                .collect::<Result<_, _>>()
                .map(TopicTarget::Named),
            other => Err(D::Error::custom(format!(
                "expected a measurement name, a list of names, or a table of joint names, got \
                 {other}"
            ))),
        }
    }
}

/// A bad MCAP log (exit 2).
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}: {message}")]
pub struct McapInError {
    /// File name.
    pub file: String,
    /// What is wrong, naming the topic and log time where there is one.
    pub message: String,
}

/// One message read from the file.
#[derive(Debug, Clone)]
struct RawMessage {
    topic: String,
    schema: String,
    encoding: String,
    log_time: u64,
    data: Vec<u8>,
}

/// A whole MCAP file, read and checked for completeness.
#[derive(Debug, Clone)]
pub struct McapLog {
    file: String,
    messages: Vec<RawMessage>,
    scenario_text: Option<String>,
}

fn secs(ns: u64) -> f64 {
    ns as f64 / 1e9
}

impl McapLog {
    /// Read every message (in file order) and the REACH metadata. A file cut short is an
    /// error naming the last complete message.
    pub fn parse(bytes: &[u8], file: &str) -> Result<McapLog, McapInError> {
        let err = |message: String| McapInError {
            file: file.into(),
            message,
        };
        // mcap's `MessageStream` reads records with no length limit, and a corrupt record
        // length near u64::MAX overflows inside it (a panic, found by
        // fuzz/fuzz_targets/mcap_log.rs); its sans-io reader takes a limit, so it is driven
        // here. The bytes fed are at most the file's, so memory stays bounded by the file.
        // The CRCs too (mcap checks none by default): zstd alone let one flipped bit in 60
        // through into the estimates, silently. The summary section's CRC (in the footer) as
        // well: the message reader reads on through the summary to the end magic, and a
        // damaged summary is a damaged file, which a tool reading the index would misread. A
        // writer that left a CRC at 0 computed none, and that part goes unchecked, as the
        // format says.
        let opts = mcap::sans_io::LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD_BYTES)
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true);
        // Only a compressed chunk hides records from the structural walk.
        check_structure(bytes)
            .and_then(|compressed| match compressed {
                true => check_attachments(bytes),
                false => Ok(()),
            })
            .map_err(|e| err(format!("corrupt: {e}")))?;
        let mut reader = mcap::sans_io::MessageReader::new_with_options(opts);
        let mut rest = bytes;
        let mut messages: Vec<RawMessage> = Vec::new();
        while let Some(event) = reader.next_event() {
            let event = event.map_err(|e| {
                err(match messages.last() {
                    Some(l) => format!(
                        "truncated or corrupt after the message on topic {} at log time {} s: {e}",
                        l.topic,
                        secs(l.log_time)
                    ),
                    None => format!("truncated or corrupt before the first message: {e}"),
                })
            })?;
            let m = match event {
                mcap::sans_io::MessageReadEvent::ReadRequest(need) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                    continue;
                }
                mcap::sans_io::MessageReadEvent::Message(m) => m,
            };
            messages.push(RawMessage {
                topic: m.channel.topic.clone(),
                schema: m
                    .channel
                    .schema
                    .as_ref()
                    .map_or(String::new(), |s| s.name.clone()),
                encoding: m.channel.message_encoding.clone(),
                log_time: m.log_time,
                data: m.data.into_owned(),
            });
        }
        // The message stream stops at the data end without checking the footer; a file whose
        // summary or footer is cut off is still incomplete.
        if !bytes.ends_with(MCAP_MAGIC) || bytes.len() < 2 * MCAP_MAGIC.len() {
            let last = messages.last().map_or("no message".to_string(), |l| {
                format!(
                    "the last message on topic {} at log time {} s",
                    l.topic,
                    secs(l.log_time)
                )
            });
            return Err(err(format!(
                "truncated: the file does not end with the MCAP magic (read up to {last})"
            )));
        }
        let mut scenario_text = None;
        for rec in mcap::read::LinearReader::new(bytes).map_err(|e| err(e.to_string()))? {
            match rec {
                Ok(mcap::records::Record::Metadata(m)) if m.name == "reach" => {
                    // An empty one is none: read, it would be the embedded default.
                    scenario_text = m
                        .metadata
                        .get("scenario")
                        .filter(|t| !crate::scenario::holds_no_key(t))
                        .cloned();
                }
                Ok(_) => {}
                Err(e) => return Err(err(format!("corrupt record: {e}"))),
            }
        }
        Ok(McapLog {
            file: file.into(),
            messages,
            scenario_text,
        })
    }

    fn err(&self, message: String) -> McapInError {
        McapInError {
            file: self.file.clone(),
            message,
        }
    }

    /// Whether this is a REACH recording (has `/reach/measurements`).
    pub fn is_reach(&self) -> bool {
        self.messages.iter().any(|m| m.topic == REACH_MEASUREMENTS)
    }

    /// The scenario to use without `--config`: a REACH recording's own, else the embedded one
    /// for the number of `/bend_k` topics (as for a trial log's columns); with a line for stderr.
    pub fn default_scenario(&self) -> Result<(Scenario, Option<String>), McapInError> {
        if self.is_reach() {
            let text = self.scenario_text.as_deref().ok_or_else(|| {
                self.err("a REACH recording without its scenario metadata: give --config".into())
            })?;
            let source = format!("{} (recorded scenario)", self.file);
            let sc = Scenario::from_toml(text, &source).map_err(|e| self.err(e.to_string()))?;
            let note = format!("no --config: using the scenario recorded in {}", self.file);
            return Ok((sc, Some(note)));
        }
        let mut topics: Vec<&str> = self.messages.iter().map(|m| m.topic.as_str()).collect();
        topics.sort();
        topics.dedup();
        let n = topics
            .iter()
            .filter(|t| {
                t.strip_prefix("/bend_")
                    .is_some_and(|k| k.parse::<usize>().is_ok())
            })
            .count();
        if n == 0 {
            return Err(self.err(
                "a ROS 2 bag without /bend_k topics: give the scenario with its [log.topics] (--config)"
                    .into(),
            ));
        }
        let (sc, note) = crate::log_input::scenario_for_columns(n);
        // As a trial log of that many columns is refused: a bag of a four-actuator robot was
        // read with the five-actuator default and refused for its missing `/bend_5`, which
        // asked for a topic the robot does not have rather than for its scenario.
        if n != sc.n_actuators() {
            return Err(self.err(format!(
                "{n} /bend_k topics but the fish of {} has {} actuators (give the scenario of \
                 the robot that wrote the log, --config)",
                sc.source,
                sc.n_actuators()
            )));
        }
        Ok((sc, Some(note.replace("sensor columns", "/bend_k topics"))))
    }

    /// The samples for `sc` (bend values through `calibration` when given).
    pub fn samples(
        &self,
        sc: &Scenario,
        calibration: Option<&Calibration>,
    ) -> Result<SampleLog, McapInError> {
        if self.is_reach() {
            // Its bend values are the angles the recorded run estimated from: a calibration
            // would be ignored here, and summary.json would name it as applied.
            if calibration.is_some() {
                return Err(self.err(format!(
                    "a REACH recording holds angles (rad), not raw outputs: {}",
                    crate::samples::CALIBRATION_UNUSED
                )));
            }
            self.reach_samples(sc)
        } else {
            self.ros2_samples(sc, calibration)
        }
    }

    fn reach_samples(&self, sc: &Scenario) -> Result<SampleLog, McapInError> {
        let names = measurement_names(sc);
        self.check_recorded_robot(sc, &names)?;
        let mut t = Vec::new();
        let mut z = Vec::new();
        for m in self
            .messages
            .iter()
            .filter(|m| m.topic == REACH_MEASUREMENTS)
        {
            let at = |what: String| {
                self.err(format!(
                    "topic {} at log time {} s: {what}",
                    m.topic,
                    secs(m.log_time)
                ))
            };
            if m.encoding != "json" {
                return Err(at(format!(
                    "message encoding {:?}, expected json",
                    m.encoding
                )));
            }
            let v: serde_json::Value =
                serde_json::from_slice(&m.data).map_err(|e| at(format!("not JSON: {e}")))?;
            let ti = v["t"]
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| at("no finite number `t`".into()))?;
            if ti < 0.0 {
                return Err(at(format!(
                    "t = {} s is negative: times count from the gait's start, t = 0",
                    Num(ti)
                )));
            }
            if ti >= crate::trial::MAX_LOG_TIME_S {
                return Err(at(format!("t: {}", crate::trial::log_time_too_large(ti))));
            }
            let values = v["values"]
                .as_object()
                .ok_or_else(|| at("no object `values`".into()))?;
            if let Some(k) = values.keys().find(|k| !names.contains(k)) {
                return Err(at(format!(
                    "`{k}` is not a measurement of the scenario ({}): {names:?}",
                    sc.source
                )));
            }
            let mut row = Vec::with_capacity(names.len());
            for n in &names {
                row.push(match values.get(n) {
                    // Left out (this recorder) or null (recordings before it): no sample.
                    None | Some(serde_json::Value::Null) => f64::NAN,
                    Some(x) => {
                        let v = x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                            at(format!("`{n}` is not a finite number or null: {x}"))
                        })?;
                        if let Some(why) = crate::samples::implausible_measurement(n, v) {
                            return Err(at(format!("`{n}`: {why}")));
                        }
                        v
                    }
                });
            }
            if let Some(&prev) = t.last() {
                if ti <= prev {
                    return Err(at(format!(
                        "t = {} s does not increase (previous: {} s)",
                        Num(ti),
                        Num(prev)
                    )));
                }
                // Named here, at its message, rather than by the estimator's refusal later.
                if ti - prev > reach::config::MAX_GAP_S {
                    return Err(at(format!(
                        "t = {} s is {} s after the previous sample's, more than the {} s the \
                         estimator predicts through",
                        Num(ti),
                        Num(ti - prev),
                        Num(reach::config::MAX_GAP_S)
                    )));
                }
            }
            t.push(ti);
            z.push(row);
        }
        self.finish(names, t, z)
    }

    /// A REACH recording read with another scenario (`--config`) must come from the same robot:
    /// the body its recorded scenario swam ([`crate::scenario::body_mismatch`]) and every
    /// measurement the scenario expects (a sensor the robot did not carry would never get a
    /// sample, and the filter would run on fewer sensors than its scenario says, silently).
    /// Without the recorded scenario (or one this version no longer reads) every measurement of
    /// the scenario must occur in some message instead.
    fn check_recorded_robot(&self, sc: &Scenario, names: &[String]) -> Result<(), McapInError> {
        let recorded = self.scenario_text.as_deref().and_then(|text| {
            Scenario::from_toml(text, &format!("{} (recorded scenario)", self.file)).ok()
        });
        let measured: Vec<String> = match &recorded {
            Some(rec) => {
                if let Some(why) = crate::scenario::body_mismatch(
                    &rec.truth_design,
                    "the recorded robot",
                    &sc.truth_design,
                    &format!("the fish of {}", sc.source),
                ) {
                    return Err(self.err(format!(
                        "{why}: the log comes from another robot; replay it with its own \
                         scenario (leave --config out to use the recorded one)"
                    )));
                }
                measurement_names(rec)
            }
            None => {
                let mut seen: Vec<String> = Vec::new();
                for m in self
                    .messages
                    .iter()
                    .filter(|m| m.topic == REACH_MEASUREMENTS)
                {
                    let v: serde_json::Value = match serde_json::from_slice(&m.data) {
                        Ok(v) => v,
                        Err(_) => continue, // named, with its time, by the reading below
                    };
                    if let Some(values) = v["values"].as_object() {
                        for (k, x) in values {
                            if !x.is_null() && !seen.contains(k) {
                                seen.push(k.clone());
                            }
                        }
                    }
                }
                seen
            }
        };
        let missing: Vec<&str> = names
            .iter()
            .filter(|n| !measured.contains(n))
            .map(String::as_str)
            .collect();
        if !missing.is_empty() {
            return Err(self.err(format!(
                "the scenario ({}) measures {} but the recording has no such sensor ({}): \
                 it comes from a robot with other sensors; give the scenario of the robot that \
                 recorded it",
                sc.source,
                missing.join(", "),
                if recorded.is_some() {
                    "recorded scenario"
                } else {
                    "no message holds it"
                }
            )));
        }
        Ok(())
    }

    fn finish(
        &self,
        names: Vec<String>,
        t: Vec<f64>,
        z: Vec<Vec<f64>>,
    ) -> Result<SampleLog, McapInError> {
        if t.len() < 2 {
            return Err(self.err(format!("needs at least two samples, found {}", t.len())));
        }
        Ok(SampleLog {
            file: self.file.clone(),
            names,
            t,
            z,
            health: None,
            skipped: Vec::new(),
            unknown: Vec::new(),
            notes: Vec::new(),
        })
    }

    fn ros2_samples(
        &self,
        sc: &Scenario,
        calibration: Option<&Calibration>,
    ) -> Result<SampleLog, McapInError> {
        let names = measurement_names(sc);
        let log: LogSection = log_section(sc).map_err(|e| self.err(e))?;
        let window = log
            .sync_window_ns(sc.dt)
            .map_err(|e| self.err(format!("{}: {e}", sc.source)))?;
        let routes = routes(sc, &log, &names).map_err(|e| self.err(e))?;
        // NavSatFix messages without a fix, per topic; and whether a fix has been placed yet.
        let mut no_fix: BTreeMap<&str, usize> = BTreeMap::new();
        let mut notes = Vec::new();
        let mut placed = false;
        // Rows of a bend sensor's measurement (calibrated when a calibration is given).
        let bend_actuator: Vec<Option<usize>> = sc
            .sensors
            .iter()
            .flat_map(|s| {
                let a = (s.kind == assrsim::SensorKind::Bend)
                    .then_some(s.actuator)
                    .flatten();
                vec![a; s.dim()]
            })
            .collect();
        if let Some(c) = calibration {
            for a in bend_actuator.iter().flatten() {
                if *a > c.sensor.len() {
                    return Err(self.err(format!(
                        "the calibration has {} sensors, none for the bend sensor on A{a}",
                        c.sensor.len()
                    )));
                }
            }
        }
        // (time ns, topic index, row, value, log time ns) in file order, then sorted by time.
        let mut values: Vec<(u64, usize, usize, f64, u64)> = Vec::new();
        let mut topic_ids: Vec<&str> = Vec::new();
        // Per topic, in file order (the order a recorder received the messages): the latest
        // time so far, and the run of messages since then stamped before it, each later than
        // the one before, as (log time, time) in ns. RESTART_ROWS of them are a clock that
        // restarted (a second recording appended), not messages that arrived out of order.
        let mut clocks: Vec<(u64, Vec<(u64, u64)>)> = Vec::new();
        // Per topic: the stamp before the latest, and the latest's log time, to tell one
        // message stamped ahead (the run resumes after the stamp before it) from a restart.
        let mut before_latest: Vec<(Option<u64>, u64)> = Vec::new();
        for m in &self.messages {
            let at = |what: String| {
                self.err(format!(
                    "topic {} at log time {} s: {what}",
                    m.topic,
                    secs(m.log_time)
                ))
            };
            if log.ignore.contains(&m.topic) {
                continue;
            }
            let Some(route) = routes.get(&m.topic) else {
                let mapped: Vec<&String> = routes.keys().collect();
                return Err(at(format!(
                    "unknown topic: not in the scenario's [log.topics] (mapped: {mapped:?}); map it or list it in [log] ignore"
                )));
            };
            if m.encoding != "cdr" {
                return Err(at(format!(
                    "message encoding {:?}, expected cdr",
                    m.encoding
                )));
            }
            let decoded = decode(&m.schema, &m.data).map_err(at)?;
            let (stamp, rows, vals) = match (&decoded, route) {
                (Decoded::Imu { stamp, v }, Route::Imu(_)) => (*stamp, route.rows(), v.to_vec()),
                (Decoded::Position { stamp, v, .. }, Route::Position(_)) => {
                    (*stamp, route.rows(), v.to_vec())
                }
                (Decoded::Float64(x), Route::Rows(r)) if r.len() == 1 => {
                    (m.log_time, route.rows(), vec![*x])
                }
                (
                    Decoded::Fix {
                        stamp,
                        fixed,
                        latitude,
                        longitude,
                    },
                    Route::Position(_),
                ) => {
                    let Some(origin) = log.gps_origin else {
                        return Err(at(format!(
                            "a sensor_msgs/msg/NavSatFix (latitude, longitude) needs the fish's \
                             start in that frame: give [log] gps_origin = {{ latitude, \
                             longitude, heading_deg }} in {} (the head's position and the \
                             heading, clockwise from north, at t = 0)",
                            sc.source
                        )));
                    };
                    // A receiver publishes while it has no fix (at power-up, under a bridge);
                    // the coordinates of such a message mean nothing, so it is no sample.
                    if !fixed {
                        *no_fix.entry(m.topic.as_str()).or_default() += 1;
                        continue;
                    }
                    for (what, v, lim) in [
                        ("latitude", latitude, 90.0),
                        ("longitude", longitude, 180.0),
                    ] {
                        if !(v.is_finite() && v.abs() <= lim) {
                            return Err(at(format!(
                                "{what} = {}: not a {what} in degrees (-{lim}..={lim})",
                                Num(*v)
                            )));
                        }
                    }
                    let xy = origin.world(*latitude, *longitude);
                    let far = xy[0].hypot(xy[1]);
                    let range = assrsim::Sensor::max_noise_sd(assrsim::SensorKind::Gps)[0];
                    if xy.iter().any(|v| v.abs() > range) {
                        return Err(at(format!(
                            "the fix ({}°, {}°) lies {} km from [log] gps_origin, beyond the \
                             GPS's full range of ±{} km of the start: is the origin the robot's \
                             start (latitude and longitude not swapped)?",
                            Num(*latitude),
                            Num(*longitude),
                            Num((far / 1e3).round()),
                            Num(range / 1e3)
                        )));
                    }
                    // 1 km: farther than a lab or lake run starts from its origin, though within
                    // the GPS's range.
                    if !placed && far > 1e3 {
                        notes.push(format!(
                            "{}: warning: topic {} at log time {} s: the first fix is {} m from \
                             [log] gps_origin, where the head starts; is the origin the robot's \
                             start (latitude and longitude not swapped)?",
                            self.file,
                            m.topic,
                            secs(m.log_time),
                            Num(far.round())
                        ));
                    }
                    placed = true;
                    (*stamp, route.rows(), xy.to_vec())
                }
                (
                    Decoded::Joints {
                        stamp,
                        name,
                        position,
                    },
                    Route::Joints(joints),
                ) => (
                    *stamp,
                    joint_rows(name, position, joints).map_err(at)?,
                    position.clone(),
                ),
                (Decoded::Array(xs), Route::Rows(r))
                | (Decoded::Joints { position: xs, .. }, Route::Rows(r)) => {
                    if xs.len() != r.len() {
                        return Err(at(format!(
                            "{} entries but [log.topics] maps {}",
                            xs.len(),
                            r.len()
                        )));
                    }
                    let stamp = match &decoded {
                        Decoded::Joints { stamp, .. } => *stamp,
                        _ => m.log_time,
                    };
                    (stamp, route.rows(), xs.clone())
                }
                _ => {
                    return Err(at(format!(
                        "wrong message type {}: the topic feeds {}",
                        m.schema,
                        route.describe(&names)
                    )));
                }
            };
            if let Some(i) = vals.iter().position(|v| !v.is_finite()) {
                return Err(at(format!(
                    "{} is not finite: {}",
                    decoded.field(i),
                    vals[i]
                )));
            }
            let ti = match topic_ids.iter().position(|t| *t == m.topic) {
                Some(i) => i,
                None => {
                    topic_ids.push(&m.topic);
                    clocks.push((stamp, Vec::new()));
                    before_latest.push((None, m.log_time));
                    topic_ids.len() - 1
                }
            };
            let (latest, back) = &mut clocks[ti];
            if stamp > *latest {
                before_latest[ti] = (Some(*latest), m.log_time);
                *latest = stamp;
                back.clear();
            } else if stamp < *latest {
                if back.last().is_some_and(|&(_, b)| stamp <= b) {
                    back.clear();
                }
                back.push((m.log_time, stamp));
                let (before, latest_log_time) = before_latest[ti];
                let resumes = back[0].1;
                if back.len() >= crate::stream::RESTART_ROWS
                    && let Some(b) =
                        before.filter(|&b| resumes > b && *latest - b > 2 * (resumes - b))
                {
                    return Err(self.err(format!(
                        "topic {} at log time {} s: a message stamped {} s, {} s after the one \
                         before it ({} s), and the {} messages after it (log times {} s to {} \
                         s) go on from {} s: that message's stamp looks wrong, one message ahead \
                         of its neighbours, not a restarted clock (fix the bag, or list the \
                         topic in [log] ignore)",
                        m.topic,
                        secs(latest_log_time),
                        secs(*latest),
                        secs(*latest - b),
                        secs(b),
                        back.len(),
                        secs(back[0].0),
                        secs(m.log_time),
                        secs(resumes)
                    )));
                }
                if back.len() >= crate::stream::RESTART_ROWS {
                    return Err(self.err(format!(
                        "topic {} from log time {} s to {} s: {} messages in a row stamped {} s \
                         to {} s, before the topic's latest stamp {} s, each later than the one \
                         before: its clock restarted (a second recording appended to the \
                         first?), and sorted by stamp the two would interleave; split the log \
                         there",
                        m.topic,
                        secs(back[0].0),
                        secs(m.log_time),
                        back.len(),
                        secs(back[0].1),
                        secs(stamp),
                        secs(*latest)
                    )));
                }
            }
            for (i, (row, v)) in rows.iter().zip(vals).enumerate() {
                if let Some(row) = *row {
                    let v = match (calibration, bend_actuator[row]) {
                        (Some(c), Some(a)) => {
                            let s = &c.sensor[a - 1];
                            let angle = s.angle(v);
                            // A non-finite sample is taken for a missing one downstream.
                            if !angle.is_finite() {
                                return Err(at(format!(
                                    "{} = {} gives no finite angle through the calibration's \
                                     sensor[{}] (theta = {} x^2 + {} x + {})",
                                    decoded.field(i),
                                    reach::error::Num(v),
                                    a - 1,
                                    reach::error::Num(s.c1),
                                    reach::error::Num(s.c2),
                                    reach::error::Num(s.c3)
                                )));
                            }
                            angle
                        }
                        _ => v,
                    };
                    // The full ranges of a measurement table's rows (a bend beyond a turn, an IMU
                    // beyond 1000 m/s² or 100 rad/s, a GPS beyond 10 km): 1e300 on an Imu topic
                    // made the filter fail on every step of a replay that exited 0.
                    let why = match (bend_actuator[row], calibration) {
                        (Some(_), Some(_)) => crate::trial::implausible_calibrated_bend(v),
                        _ => crate::samples::implausible_measurement(&names[row], v),
                    };
                    if let Some(why) = why {
                        return Err(at(format!("{}: {why}", decoded.field(i))));
                    }
                    values.push((stamp, ti, row, v, m.log_time));
                }
            }
        }
        // Stable: messages of one topic with one stamp stay in file order.
        values.sort_by_key(|v| v.0);
        let mut t = Vec::new();
        let mut z: Vec<Vec<f64>> = Vec::new();
        // The open sample: its first stamp, and per row the topic and stamp that filled it.
        let mut first: Option<u64> = None;
        let mut seen: Vec<(usize, usize, u64)> = Vec::new();
        let close = |seen: &[(usize, usize, u64)], t: &mut Vec<f64>| {
            // The sample's time is the mean of its messages' stamps (one per topic), the best
            // estimate of the instant the sensors were read.
            let mut topics: Vec<(usize, u64)> = seen.iter().map(|&(a, _, s)| (a, s)).collect();
            topics.sort_unstable();
            topics.dedup();
            let sum: u128 = topics.iter().map(|&(_, s)| u128::from(s)).sum();
            // Divided by 1e9, not multiplied by 1e-9 (which is not exact): a stamp of whole ns
            // then reads back as the double nearest its decimal time, as a CSV log's `t` does,
            // so a bag of a log's samples replays exactly like the log. `* 1e-9` made
            // 30 000 000 ns 0.030000000000000002 s, one unit in the last place off the CSV's
            // 0.03, and a filter that kept recovering on a nine-actuator fish ended 1.5 of
            // health apart from the CSV's replay (the robot sweep of 2026-12-25).
            t.push(sum as f64 / topics.len() as f64 / 1e9);
        };
        for (stamp, ti, row, v, log_time) in values {
            if let Some((_, _, s)) = seen.iter().find(|&&(a, r, _)| a == ti && r == row) {
                if *s == stamp {
                    return Err(self.err(format!(
                        "topic {} at log time {} s: a second message stamped {} s (one sample \
                         per topic and stamp)",
                        topic_ids[ti],
                        secs(log_time),
                        secs(stamp)
                    )));
                }
            }
            let joins = first.is_some_and(|f| stamp == f || stamp - f < window)
                && !seen.iter().any(|&(a, r, _)| a == ti && r == row);
            if !joins {
                if first.is_some() {
                    close(&seen, &mut t);
                }
                first = Some(stamp);
                z.push(vec![f64::NAN; names.len()]);
                seen.clear();
            }
            seen.push((ti, row, stamp));
            z.last_mut().expect("a row was pushed")[row] = v;
        }
        if first.is_some() {
            close(&seen, &mut t);
        }
        for (topic, route) in &routes {
            if !topic_ids.contains(&topic.as_str()) {
                return Err(self.err(format!(
                    "topic {topic} (feeding {}) has no message in the log",
                    route.describe(&names)
                )));
            }
            // A joint mapped by name that no message carries would leave its sensor without a
            // sample for the whole run: a renamed joint, most likely.
            if let Route::Joints(joints) = route {
                for (j, r) in joints {
                    if let Some(r) = r.filter(|&r| z.iter().all(|row| row[r].is_nan())) {
                        return Err(self.err(format!(
                            "topic {topic}: no message names the joint {j:?} (feeding {}); the \
                             joints it names are not in [log.topics.\"{topic}\"] or are mapped \
                             to \"\"",
                            names[r]
                        )));
                    }
                }
            }
        }
        for (topic, n) in no_fix {
            notes.push(format!(
                "{}: warning: topic {topic}: {n} sensor_msgs/msg/NavSatFix message{} without a \
                 fix (status -1) gave no sample",
                self.file,
                if n == 1 { "" } else { "s" }
            ));
        }
        let mut log = self.finish(names, t, z)?;
        log.notes = notes;
        Ok(log)
    }
}

/// The rows a JointState's entries feed, by joint name, or why the message cannot be read
/// that way. A mapped joint the message leaves out has no sample from it (a driver may publish
/// each joint in a message of its own); a joint the table does not know is an error, as an
/// unmapped topic is, so that a renamed joint is not dropped silently.
fn joint_rows(
    name: &[String],
    position: &[f64],
    joints: &BTreeMap<String, Option<usize>>,
) -> Result<Vec<Option<usize>>, String> {
    if name.len() != position.len() {
        return Err(format!(
            "name has {} entries and position {}: [log.topics] maps this topic's joints by \
             name, so every position needs its name",
            name.len(),
            position.len()
        ));
    }
    let mut rows = Vec::with_capacity(name.len());
    for (i, j) in name.iter().enumerate() {
        if name[..i].contains(j) {
            return Err(format!("joint {j:?} appears twice (name[{i}])"));
        }
        match joints.get(j) {
            Some(r) => rows.push(*r),
            None => {
                return Err(format!(
                    "joint {j:?} (name[{i}]) is not in the topic's [log.topics] table (it maps \
                     {:?}); map it to a measurement, or to \"\" to skip it",
                    joints.keys().collect::<Vec<_>>()
                ));
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests;
