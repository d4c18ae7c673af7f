//! The `run.mcap` recording: JSON messages with JSON schemas, readable by Foxglove and the
//! official `mcap` readers.
//!
//! Message encoding `json`, schema encoding `jsonschema`; every message's log time and publish
//! time is its simulation time in nanoseconds.
//!
//! The schemas keep to what Foxglove's JSON-schema reader accepts, checked by opening a
//! recording in Foxglove (`docs/foxglove/check/`): one `"type"` string per field (a list such
//! as `["number", "null"]` makes Foxglove drop the whole channel) and `properties` on every
//! object. So a value that is unknown or not finite is left out of its message, and such fields
//! are optional in the schema: `nis` without a measurement, the window's mean and bounds before
//! the window is full, a quantity without a sample in `values`. An array of the truth side
//! (`truth` health, the state's `bends`, `torques`, `health`) with a non-finite element, such as
//! a replay's unknown health or a missing bend sample, is left out whole rather than shift the
//! others; the estimator's arrays (`estimate`, `sd`) are always finite, and the recorder refuses
//! a non-finite element there.
//!
//! The metadata record is written after the messages, just before the summary: written first,
//! it would close a chunk holding only schemas and channels, a chunk without message indexes,
//! which Foxglove's MCAP reader refuses when a read starts at the first message time.
//!
//! | topic | schema | content |
//! | --- | --- | --- |
//! | `/reach/health` | `reach.Health` | `t`, `estimate[]`, `sd[]`, `truth[]` (left out when unknown) |
//! | `/reach/nis` | `reach.Nis` | `t`, `nis`, `dof`, `window_mean`, `lower`, `upper`, `verdict` |
//! | `/reach/measurements` | `reach.Measurements` | `t`, `values{name: value}` (a quantity without a sample left out) |
//! | `/reach/alarms` | `reach.Alarm` | `t`, `actuator`, `kind` (`raised`/`cleared`), `probability` |
//! | `/assrsim/state` | `assrsim.State` | `t`, head pose, centre of mass, `bends[]`, `torques[]`, `health[]` |
//! | `/assrsim/body` | `foxglove.SceneUpdate` | frame `world`: entity `body` (true body), `estimate` (estimated body, each actuator coloured by its health, thick while alarmed), `sensors` (spheres and labels) |
//! | `/reach/frame` | `foxglove.FrameTransform` | frame `fish` in `world`: translation = centroid of the estimated body's nodes (z = 0), rotation identity |
//! | `/reach/fix/estimate` | `foxglove.LocationFix` | only with a `[log] gps_origin`: the estimated head (the estimated body's first node) in latitude and longitude, one per scene message |
//! | `/reach/fix/gps` | `foxglove.LocationFix` | only with a `[log] gps_origin`: each GPS sample (`gps_x`, `gps_y`) in latitude and longitude |
//!
//! The two `LocationFix` topics ([`McapRecorder::locate`]) are what Foxglove's Map panel draws:
//! a robot with a GNSS receiver is shown on the map, its fixes beside the head REACH estimates.
//! Their altitude is the origin's. Their `position_covariance` (type 3, known; east-north-up,
//! up not estimated and 0) is the filter's posterior covariance of the head for the estimate
//! and the filter's R of the GPS for the samples: the Map panel draws its largest sd as a
//! circle around each point.
//!
//! The `fish` frame is what the shipped layout's 3D camera follows (`docs/foxglove/`); the
//! scene's entities stay in `world`. One frame message goes with each scene message, at the
//! same time, written just before it. Its centroid is the mean of the nodes the scene draws as
//! the estimated body ([`BodyScene::estimate`]; the nodes given to [`McapRecorder::body`]), so a
//! replay has it too. A scene without that body, or with a node that is not finite, has no
//! frame message at that time (Foxglove's schema takes no nulls, and a mean of the finite nodes
//! only would jump): Foxglove then takes the frame from the messages around that time (during
//! playback the last one).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use serde_json::{Map, Value, json};

use super::OutputError;
use super::atomic::AtomicFile;

/// Topic of the health estimates ([`McapRecorder::health`]).
pub const TOPIC_HEALTH: &str = "/reach/health";
/// Topic of the filter-consistency (NIS) records ([`McapRecorder::nis`]).
pub const TOPIC_NIS: &str = "/reach/nis";
/// Topic of the sensor samples ([`McapRecorder::measurements`]).
pub const TOPIC_MEASUREMENTS: &str = "/reach/measurements";
/// Topic of actuator-failure alarms ([`McapRecorder::alarm`]).
pub const TOPIC_ALARMS: &str = "/reach/alarms";
/// Topic of the simulated truth state ([`McapRecorder::state`]).
pub const TOPIC_STATE: &str = "/assrsim/state";
/// Topic of the body outline for Foxglove's 3D panel ([`McapRecorder::body`]).
pub const TOPIC_BODY: &str = "/assrsim/body";
/// Topic of the `fish` frame, the estimated body's centroid in `world`, for Foxglove's 3D
/// camera to follow (written by [`McapRecorder::scene`] and [`McapRecorder::body`]).
pub const TOPIC_FRAME: &str = "/reach/frame";
/// Topic of the estimated head in latitude and longitude ([`McapRecorder::locate`]).
pub const TOPIC_FIX_ESTIMATE: &str = "/reach/fix/estimate";
/// Topic of the GPS samples in latitude and longitude ([`McapRecorder::locate`]).
pub const TOPIC_FIX_GPS: &str = "/reach/fix/gps";
/// Schema name of the two fix topics, the one Foxglove's Map panel reads.
pub const LOCATION_FIX_SCHEMA_NAME: &str = "foxglove.LocationFix";
/// Every topic a recorder registers, in registration order (the fix topics only when asked,
/// [`McapRecorder::locate`]).
pub const TOPICS: [&str; 7] = [
    TOPIC_HEALTH,
    TOPIC_NIS,
    TOPIC_MEASUREMENTS,
    TOPIC_ALARMS,
    TOPIC_STATE,
    TOPIC_BODY,
    TOPIC_FRAME,
];
/// Schema name of the body topic, the one Foxglove recognises for 3D scene entities.
pub const SCENE_UPDATE_SCHEMA_NAME: &str = "foxglove.SceneUpdate";
/// Schema name of the frame topic, the one Foxglove recognises for a transform between frames.
pub const FRAME_TRANSFORM_SCHEMA_NAME: &str = "foxglove.FrameTransform";
/// Frame id of the scene entities, and the parent of [`FISH_FRAME_ID`].
pub const BODY_FRAME_ID: &str = "world";
/// Frame id of the fish: origin at the estimated body's centroid, axes parallel to `world`'s.
pub const FISH_FRAME_ID: &str = "fish";

/// Index of each topic in [`TOPICS`].
#[derive(Clone, Copy)]
enum Topic {
    Health = 0,
    Nis = 1,
    Measurements = 2,
    Alarms = 3,
    State = 4,
    Body = 5,
    Frame = 6,
}

/// Writes a REACH run as an MCAP file through an [`AtomicFile`].
///
/// Schemas and channels for all topics are registered at creation; [`finish`](Self::finish)
/// writes the summary and renames the file into place. A recorder dropped without `finish`
/// leaves no file behind.
pub struct McapRecorder {
    path: PathBuf,
    writer: Writer<AtomicFile>,
    channel_ids: [u16; TOPICS.len()],
    sequences: [u32; TOPICS.len()],
    /// Metadata records, written by [`finish`](Self::finish) after the messages.
    metadata: Vec<Metadata>,
    /// The quantities of `/reach/measurements`, as its schema lists them.
    measurement_names: Vec<String>,
    /// The fix topics, once [`locate`](Self::locate) registered them.
    fixes: Option<LocationFixes>,
}

/// The `foxglove.LocationFix` topics of a recording with a map origin.
struct LocationFixes {
    origin: crate::geodetic::GpsOrigin,
    /// Channel ids of [`TOPIC_FIX_ESTIMATE`] and [`TOPIC_FIX_GPS`].
    channels: [u16; 2],
    sequences: [u32; 2],
    /// Rows of `gps_x` and `gps_y` among the measurements.
    gps_rows: Option<[usize; 2]>,
    /// The filter's variances of `gps_x` and `gps_y`. Units: m^2.
    gps_variance: Option<[f64; 2]>,
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

/// Inserts `key: x` into `message` when `x` is a finite number; otherwise the key is left out
/// (the schema has it optional).
fn put(message: &mut Value, key: &str, x: Option<f64>) {
    if let (Some(x), Some(o)) = (x.filter(|x| x.is_finite()), message.as_object_mut()) {
        o.insert(key.to_string(), Value::from(x));
    }
}

/// Inserts `key: xs` into `message` when every element is finite; otherwise the key is left out.
fn put_array(message: &mut Value, key: &str, xs: Option<&[f64]>) {
    if let (Some(xs), Some(o)) = (
        xs.filter(|xs| xs.iter().all(|x| x.is_finite())),
        message.as_object_mut(),
    ) {
        o.insert(
            key.to_string(),
            Value::Array(xs.iter().map(|&x| Value::from(x)).collect()),
        );
    }
}

fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

fn number_array(description: &str) -> Value {
    json!({"type": "array", "items": {"type": "number"}, "description": description})
}

fn time_field() -> Value {
    json!({
        "type": "number",
        "minimum": 0,
        "description": "simulation time (s); the message log time is this in ns"
    })
}

/// An object schema with exactly the listed properties, all required except `optional` ones.
fn strict_object(
    title: &str,
    description: &str,
    properties: Vec<(&str, Value)>,
    optional: &[&str],
) -> Value {
    let required: Vec<Value> = properties
        .iter()
        .filter(|(k, _)| !optional.contains(k))
        .map(|(k, _)| json!(k))
        .collect();
    let props: Map<String, Value> = properties
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": props,
        "required": required,
        "additionalProperties": false
    })
}

fn health_schema() -> Value {
    strict_object(
        "reach.Health",
        "REACH actuator health estimate at one time step",
        vec![
            ("t", time_field()),
            (
                "estimate",
                number_array("estimated health per actuator (1 = healthy, 0 = failed)"),
            ),
            (
                "sd",
                number_array("standard deviation of the estimate per actuator"),
            ),
            (
                "truth",
                number_array(
                    "true health per actuator; left out when unknown (a replayed log without health)",
                ),
            ),
        ],
        &["truth"],
    )
}

fn nis_schema() -> Value {
    strict_object(
        "reach.Nis",
        "Normalised innovation squared of one filter update and its windowed consistency test",
        vec![
            ("t", time_field()),
            (
                "nis",
                number("NIS of this update; left out when there was no measurement"),
            ),
            (
                "dof",
                json!({"type": "integer", "minimum": 0, "description": "measurement dimension"}),
            ),
            (
                "window_mean",
                number("mean NIS over the consistency window; left out until it is full"),
            ),
            (
                "lower",
                number("lower chi-square bound of the window mean; left out until it is full"),
            ),
            (
                "upper",
                number("upper chi-square bound of the window mean; left out until it is full"),
            ),
            (
                "verdict",
                json!({"type": "string", "description": "consistency verdict of the window"}),
            ),
        ],
        &["nis", "window_mean", "lower", "upper"],
    )
}

fn measurements_schema(names: &[String]) -> Value {
    let quantities: Map<String, Value> = names
        .iter()
        .map(|n| (n.clone(), json!({"type": "number"})))
        .collect();
    strict_object(
        "reach.Measurements",
        "Sensor samples at one time step, keyed by measured quantity (as in measurements.csv)",
        vec![
            ("t", time_field()),
            (
                "values",
                json!({
                    "type": "object",
                    "properties": quantities,
                    "additionalProperties": false,
                    "description": "value per quantity, e.g. bend_2, imu_3_ax, gps_x; a quantity left out has no sample"
                }),
            ),
        ],
        &[],
    )
}

fn alarm_schema() -> Value {
    strict_object(
        "reach.Alarm",
        "An actuator-failure alarm raised or cleared",
        vec![
            ("t", time_field()),
            (
                "actuator",
                json!({"type": "integer", "minimum": 0, "description": "actuator number (A1 = 1)"}),
            ),
            (
                "kind",
                json!({"type": "string", "enum": ["raised", "cleared"]}),
            ),
            (
                "probability",
                number("probability that the actuator has failed"),
            ),
        ],
        &["probability"],
    )
}

fn state_schema() -> Value {
    strict_object(
        "assrsim.State",
        "Simulated (true) state of the swimmer at one time step",
        vec![
            ("t", time_field()),
            ("head_x", number("head position x (m)")),
            ("head_y", number("head position y (m)")),
            ("heading", number("heading angle (rad)")),
            ("com_x", number("centre of mass x (m)")),
            ("com_y", number("centre of mass y (m)")),
            (
                "bends",
                number_array("bend angle per actuator (rad); left out when one is unknown"),
            ),
            (
                "torques",
                number_array("applied actuator torque per actuator (N m)"),
            ),
            (
                "health",
                number_array(
                    "true health per actuator (1 = healthy, 0 = failed); left out when unknown",
                ),
            ),
        ],
        &[
            "head_x", "head_y", "heading", "com_x", "com_y", "bends", "torques", "health",
        ],
    )
}

// ---- foxglove.SceneUpdate -------------------------------------------------------------------

/// The official `foxglove.SceneUpdate` JSON schema, vendored from `@foxglove/schemas`
/// (output/foxglove/README.md: version and MIT licence); Foxglove selects its 3D rendering by
/// the schema name.
pub const SCENE_UPDATE_SCHEMA_JSON: &str = include_str!("foxglove/SceneUpdate.json");

fn scene_update_schema() -> Value {
    serde_json::from_str(SCENE_UPDATE_SCHEMA_JSON).expect("the vendored schema is valid JSON")
}

/// The official `foxglove.FrameTransform` JSON schema, vendored from `@foxglove/schemas` as
/// [`SCENE_UPDATE_SCHEMA_JSON`] is; Foxglove takes a channel of this schema name as transforms.
pub const FRAME_TRANSFORM_SCHEMA_JSON: &str = include_str!("foxglove/FrameTransform.json");

fn frame_transform_schema() -> Value {
    serde_json::from_str(FRAME_TRANSFORM_SCHEMA_JSON).expect("the vendored schema is valid JSON")
}

/// The official `foxglove.LocationFix` JSON schema, vendored from `@foxglove/schemas` as
/// [`SCENE_UPDATE_SCHEMA_JSON`] is; Foxglove's Map panel draws a channel of this schema name.
pub const LOCATION_FIX_SCHEMA_JSON: &str = include_str!("foxglove/LocationFix.json");

/// The JSON schema registered for `topic` (one of [`TOPICS`]) in a recording whose
/// measurements are the quantities `names`, or `None` for an unknown topic.
///
/// Exposed so that tests and tools can validate messages without reading them back.
pub fn schema_for(topic: &str, names: &[String]) -> Option<(&'static str, Value)> {
    match topic {
        TOPIC_HEALTH => Some(("reach.Health", health_schema())),
        TOPIC_NIS => Some(("reach.Nis", nis_schema())),
        TOPIC_MEASUREMENTS => Some(("reach.Measurements", measurements_schema(names))),
        TOPIC_ALARMS => Some(("reach.Alarm", alarm_schema())),
        TOPIC_STATE => Some(("assrsim.State", state_schema())),
        TOPIC_BODY => Some((SCENE_UPDATE_SCHEMA_NAME, scene_update_schema())),
        TOPIC_FRAME => Some((FRAME_TRANSFORM_SCHEMA_NAME, frame_transform_schema())),
        _ => None,
    }
}

/// What [`McapRecorder::scene`] draws at one time step.
#[derive(Debug, Clone, Copy)]
pub struct BodyScene<'a> {
    /// True node positions, head to tail (m); `None` when unknown (a replayed log).
    pub truth: Option<&'a [[f64; 2]]>,
    /// The estimator's posterior-mean node positions, head to tail (m).
    pub estimate: Option<&'a [[f64; 2]]>,
    /// First and last node of each actuator in `estimate` (its model's numbering).
    pub estimate_actuators: &'a [(usize, usize)],
    /// Estimated health per actuator (1 = healthy).
    pub health: &'a [f64],
    /// Alarm raised per actuator.
    pub alarm: &'a [bool],
    /// The sensors' positions.
    pub sensors: &'a [SensorMark],
    /// The posterior covariance of the estimated head's position, `[xx, xy, yy]` in the world
    /// frame (m^2); it gives `/reach/fix/estimate` its `position_covariance`.
    pub estimate_head_covariance: Option<[f64; 3]>,
}

/// A sensor drawn in the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorMark {
    /// `imu`, `bend` or `gps`.
    pub kind: &'static str,
    /// Label shown beside it (`imu_3`).
    pub label: String,
    /// Position in the world frame. Units: m.
    pub position: [f64; 2],
}

fn finite(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// The mean of `nodes`, or `None` when there are none or the mean is not finite (a node with a
/// non-finite coordinate makes it so).
pub fn centroid(nodes: &[[f64; 2]]) -> Option<[f64; 2]> {
    if nodes.is_empty() {
        return None;
    }
    let n = nodes.len() as f64;
    let (sx, sy) = nodes
        .iter()
        .fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
    Some([sx / n, sy / n]).filter(finite)
}

fn stamp(log_time: u64) -> Value {
    json!({"sec": log_time / 1_000_000_000, "nsec": log_time % 1_000_000_000})
}

fn rgba(c: [f64; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

fn pose(p: &[f64; 2], z: f64) -> Value {
    json!({
        "position": {"x": p[0], "y": p[1], "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    })
}

/// Diameter of a sensor's sphere in the scene: an eighth of a paper-fish actuator (0.2 m), so
/// that it shows at the shipped layout's zoom. Units: m.
pub const SENSOR_SPHERE_M: f64 = 0.025;
/// How far above its sphere (world +y) a sensor's label sits. Units: m.
pub const SENSOR_LABEL_OFFSET_M: f64 = 0.03;

/// Health 0 → red, 1 → green (clamped; a non-finite health is grey).
pub fn health_colour(h: f64) -> [f64; 4] {
    if !h.is_finite() {
        return [0.6, 0.6, 0.6, 1.0];
    }
    let h = h.clamp(0.0, 1.0);
    [1.0 - h, 0.2 + 0.6 * h, 0.2, 1.0]
}

fn line_strip(nodes: &[[f64; 2]], thickness: f64, colour: [f64; 4]) -> Value {
    let points: Vec<Value> = nodes
        .iter()
        .filter(|p| finite(p))
        .map(|p| json!({"x": p[0], "y": p[1], "z": 0.0}))
        .collect();
    json!({
        "type": 0,
        "pose": pose(&[0.0, 0.0], 0.0),
        "thickness": thickness,
        "scale_invariant": true,
        "points": points,
        "color": rgba(colour),
        "colors": [],
        "indices": []
    })
}

fn text(p: &[f64; 2], s: &str, colour: [f64; 4]) -> Value {
    json!({
        "pose": pose(p, 0.01),
        "billboard": true,
        "font_size": 14.0,
        "scale_invariant": true,
        "color": rgba(colour),
        "text": s
    })
}

fn entity(
    stamp: &Value,
    id: &str,
    lines: Vec<Value>,
    spheres: Vec<Value>,
    texts: Vec<Value>,
) -> Value {
    json!({
        "timestamp": stamp,
        "frame_id": BODY_FRAME_ID,
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": false,
        "metadata": [],
        "arrows": [],
        "cubes": [],
        "spheres": spheres,
        "cylinders": [],
        "lines": lines,
        "triangles": [],
        "texts": texts,
        "models": []
    })
}

/// Writes `message` on channel `channel_id` at `log_time` (ns, also its publish time) with the
/// channel's next sequence number.
fn emit(
    writer: &mut Writer<AtomicFile>,
    path: &Path,
    channel_id: u16,
    sequence: &mut u32,
    log_time: u64,
    message: &Value,
) -> Result<(), OutputError> {
    let data = serde_json::to_vec(message).expect("a JSON value always serialises");
    let header = MessageHeader {
        channel_id,
        sequence: *sequence,
        log_time,
        publish_time: log_time,
    };
    *sequence = sequence.wrapping_add(1);
    writer
        .write_to_known_channel(&header, &data)
        .map_err(|source| OutputError::Mcap {
            path: path.to_path_buf(),
            source,
        })
}

impl McapRecorder {
    /// Creates the recording at `path` (written under a temporary name until
    /// [`finish`](Self::finish)) and registers the schema and channel of every topic; the
    /// measurements are the quantities `measurement_names` (the `measurements.csv` columns).
    ///
    /// Chunks are zstd-compressed on the calling thread (no compression worker threads, so many
    /// recorders can run in parallel in a study).
    pub fn create(
        path: impl AsRef<Path>,
        measurement_names: &[String],
    ) -> Result<Self, OutputError> {
        let path = path.as_ref().to_path_buf();
        let file = AtomicFile::create(&path)?;
        let mcap_err = |source| OutputError::Mcap {
            path: path.clone(),
            source,
        };
        let options = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0);
        let mut writer = options.create(file).map_err(mcap_err)?;
        let mut channel_ids = [0u16; TOPICS.len()];
        for (i, topic) in TOPICS.iter().enumerate() {
            let (name, schema) =
                schema_for(topic, measurement_names).expect("every listed topic has a schema");
            let data = serde_json::to_vec(&schema).expect("a JSON value always serialises");
            let schema_id = writer
                .add_schema(name, "jsonschema", &data)
                .map_err(mcap_err)?;
            channel_ids[i] = writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        Ok(Self {
            path,
            writer,
            channel_ids,
            sequences: [0; TOPICS.len()],
            metadata: Vec::new(),
            measurement_names: measurement_names.to_vec(),
            fixes: None,
        })
    }

    /// Registers [`TOPIC_FIX_ESTIMATE`] and [`TOPIC_FIX_GPS`] (`foxglove.LocationFix`), with
    /// `origin` placing the world frame on the globe: from now on each [`scene`](Self::scene)
    /// also writes the estimated head, and each [`measurements`](Self::measurements) with a GPS
    /// sample that sample, in latitude and longitude. Called once, before the messages.
    ///
    /// `gps_variance`: the variances of the GPS's x and y (m^2, the filter's R), which give
    /// `/reach/fix/gps` its `position_covariance`.
    pub fn locate(
        &mut self,
        origin: crate::geodetic::GpsOrigin,
        gps_variance: Option<[f64; 2]>,
    ) -> Result<(), OutputError> {
        if self.fixes.is_some() {
            return Err(self.invalid("the fix topics are registered already".into()));
        }
        let mcap_err = |source| OutputError::Mcap {
            path: self.path.clone(),
            source,
        };
        let schema = self
            .writer
            .add_schema(
                LOCATION_FIX_SCHEMA_NAME,
                "jsonschema",
                LOCATION_FIX_SCHEMA_JSON.as_bytes(),
            )
            .map_err(mcap_err)?;
        let mut channels = [0u16; 2];
        for (c, topic) in channels.iter_mut().zip([TOPIC_FIX_ESTIMATE, TOPIC_FIX_GPS]) {
            *c = self
                .writer
                .add_channel(schema, topic, "json", &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        let row = |n: &str| self.measurement_names.iter().position(|x| x == n);
        self.fixes = Some(LocationFixes {
            origin,
            channels,
            sequences: [0; 2],
            gps_rows: row("gps_x").zip(row("gps_y")).map(|(x, y)| [x, y]),
            gps_variance,
        });
        Ok(())
    }

    /// One `foxglove.LocationFix` of world point `xy` (m) on fix topic `which` (0: estimate,
    /// 1: GPS) at log time `log_time`; nothing without [`locate`](Self::locate), or for a
    /// point that is not finite (Foxglove's schema takes no nulls).
    /// `covariance`, `[xx, xy, yy]` in the world frame (m^2), becomes its east-north-up
    /// `position_covariance` (type 3, known); without one, or with one that is not finite or
    /// not positive semidefinite, the type is 0 (unknown) with zeros. Why the check: a filter
    /// about to diverge hands over its P as it is, and on the GPS fixture (seed 8) the head's
    /// block was -2.6e61 m^2 one step before the recovery; the Map panel takes its square root.
    fn fix(
        &mut self,
        which: usize,
        log_time: u64,
        xy: [f64; 2],
        covariance: Option<[f64; 3]>,
    ) -> Result<(), OutputError> {
        let Some(f) = self.fixes.as_mut() else {
            return Ok(());
        };
        if !(xy[0].is_finite() && xy[1].is_finite()) {
            return Ok(());
        }
        let [latitude, longitude] = f.origin.geodetic(xy);
        let (position_covariance, position_covariance_type) = match covariance.filter(|c| {
            c.iter().all(|v| v.is_finite())
                && c[0] >= 0.0
                && c[2] >= 0.0
                && c[0] * c[2] >= c[1] * c[1]
        }) {
            Some(c) => (f.origin.enu_covariance(c), 3),
            None => ([0.0; 9], 0),
        };
        let frame_id = ["estimate", "gps"][which];
        let message = json!({
            "timestamp": stamp(log_time),
            "frame_id": frame_id,
            "latitude": latitude,
            "longitude": longitude,
            "altitude": f.origin.altitude,
            "position_covariance": position_covariance,
            "position_covariance_type": position_covariance_type
        });
        emit(
            &mut self.writer,
            &self.path,
            f.channels[which],
            &mut f.sequences[which],
            log_time,
            &message,
        )
    }

    /// `xs` as a JSON array, refusing a non-finite element (`field` names it in the error).
    fn finite_array(&self, topic: &str, field: &str, xs: &[f64]) -> Result<Value, OutputError> {
        if let Some(i) = xs.iter().position(|x| !x.is_finite()) {
            return Err(self.invalid(format!(
                "{topic}: {field}[{i}] is {}, not a finite number",
                xs[i]
            )));
        }
        Ok(Value::Array(xs.iter().map(|&x| Value::from(x)).collect()))
    }

    /// The final path of the recording.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn invalid(&self, message: String) -> OutputError {
        OutputError::Invalid {
            path: self.path.clone(),
            message,
        }
    }

    /// Simulation time `t` (s) as a log time in ns; negative or non-finite times are rejected.
    fn log_time(&self, topic: &str, t: f64) -> Result<u64, OutputError> {
        if !t.is_finite() || t < 0.0 {
            return Err(self.invalid(format!(
                "{topic}: time stamp {t} s is not a finite, non-negative number"
            )));
        }
        let ns = (t * 1e9).round();
        if ns >= u64::MAX as f64 {
            return Err(self.invalid(format!("{topic}: time stamp {t} s is too large")));
        }
        Ok(ns as u64)
    }

    fn write(&mut self, topic: Topic, t: f64, message: &Value) -> Result<(), OutputError> {
        let index = topic as usize;
        let log_time = self.log_time(TOPICS[index], t)?;
        emit(
            &mut self.writer,
            &self.path,
            self.channel_ids[index],
            &mut self.sequences[index],
            log_time,
            message,
        )
    }

    /// `/reach/health`: the estimated health and its standard deviation per actuator at
    /// simulation time `t` (s), and the true health when known (`None` for replayed logs).
    ///
    /// `sd` and `truth` must have as many entries as `estimate`.
    pub fn health(
        &mut self,
        t: f64,
        estimate: &[f64],
        sd: &[f64],
        truth: Option<&[f64]>,
    ) -> Result<(), OutputError> {
        if sd.len() != estimate.len() || truth.is_some_and(|h| h.len() != estimate.len()) {
            return Err(self.invalid(format!(
                "{TOPIC_HEALTH}: {} estimates, {} standard deviations and {} true values",
                estimate.len(),
                sd.len(),
                truth.map_or("no".to_string(), |h| h.len().to_string())
            )));
        }
        let mut message = json!({
            "t": t,
            "estimate": self.finite_array(TOPIC_HEALTH, "estimate", estimate)?,
            "sd": self.finite_array(TOPIC_HEALTH, "sd", sd)?,
        });
        put_array(&mut message, "truth", truth);
        self.write(Topic::Health, t, &message)
    }

    /// `/reach/nis`: the normalised innovation squared of the update at time `t` (s) (`None`
    /// when there was no measurement), its degrees of freedom, the windowed mean with its lower
    /// and upper chi-square bounds (`None` before the window is full), and the verdict text.
    pub fn nis(
        &mut self,
        t: f64,
        nis: Option<f64>,
        dof: usize,
        window_mean: Option<f64>,
        lower: Option<f64>,
        upper: Option<f64>,
        verdict: &str,
    ) -> Result<(), OutputError> {
        let mut message = json!({"t": t, "dof": dof, "verdict": verdict});
        put(&mut message, "nis", nis);
        put(&mut message, "window_mean", window_mean);
        put(&mut message, "lower", lower);
        put(&mut message, "upper", upper);
        self.write(Topic::Nis, t, &message)
    }

    /// `/reach/measurements`: the sensor samples at time `t` (s) as an object `values` keyed by
    /// quantity name (the `measurements.csv` column names); a quantity with `None` (no sample)
    /// or a non-finite value is left out.
    ///
    /// `names` must be the names the recorder was created with, and `values` as long.
    pub fn measurements(
        &mut self,
        t: f64,
        names: &[String],
        values: &[Option<f64>],
    ) -> Result<(), OutputError> {
        if names.len() != values.len() {
            return Err(self.invalid(format!(
                "{TOPIC_MEASUREMENTS}: {} names but {} values",
                names.len(),
                values.len()
            )));
        }
        if names != self.measurement_names.as_slice() {
            return Err(self.invalid(format!(
                "{TOPIC_MEASUREMENTS}: quantities {names:?} differ from the schema's {:?}",
                self.measurement_names
            )));
        }
        let map: Map<String, Value> = names
            .iter()
            .zip(values)
            .filter_map(|(n, v)| {
                v.filter(|x| x.is_finite())
                    .map(|x| (n.clone(), Value::from(x)))
            })
            .collect();
        let message = json!({"t": t, "values": map});
        self.write(Topic::Measurements, t, &message)?;
        if let Some([x, y]) = self.fixes.as_ref().and_then(|f| f.gps_rows) {
            if let (Some(gx), Some(gy)) = (values[x], values[y]) {
                let log_time = self.log_time(TOPIC_FIX_GPS, t)?;
                let covariance = self.fixes.as_ref().and_then(|f| f.gps_variance);
                self.fix(
                    1,
                    log_time,
                    [gx, gy],
                    covariance.map(|[vx, vy]| [vx, 0.0, vy]),
                )?;
            }
        }
        Ok(())
    }

    /// `/reach/alarms`: an alarm of `kind` `"raised"` or `"cleared"` for `actuator` (its number,
    /// A1 = 1) at time `t` (s), with the estimated failure probability in [0, 1].
    pub fn alarm(
        &mut self,
        t: f64,
        actuator: usize,
        kind: &str,
        probability: f64,
    ) -> Result<(), OutputError> {
        if kind != "raised" && kind != "cleared" {
            return Err(self.invalid(format!(
                "{TOPIC_ALARMS}: alarm kind {kind:?} is neither \"raised\" nor \"cleared\""
            )));
        }
        let mut message = json!({"t": t, "actuator": actuator, "kind": kind});
        put(&mut message, "probability", Some(probability));
        self.write(Topic::Alarms, t, &message)
    }

    /// `/assrsim/state`: the true state at time `t` (s): head position (m), heading (rad),
    /// centre of mass (m), and per actuator the bend angle (rad), applied torque (N m) and true
    /// health (1 = healthy).
    pub fn state(
        &mut self,
        t: f64,
        head_x: f64,
        head_y: f64,
        heading: f64,
        com_x: f64,
        com_y: f64,
        bends: &[f64],
        torques: &[f64],
        health: &[f64],
    ) -> Result<(), OutputError> {
        let mut message = json!({"t": t});
        put_array(&mut message, "bends", Some(bends));
        put_array(&mut message, "torques", Some(torques));
        put_array(&mut message, "health", Some(health));
        put(&mut message, "head_x", Some(head_x));
        put(&mut message, "head_y", Some(head_y));
        put(&mut message, "heading", Some(heading));
        put(&mut message, "com_x", Some(com_x));
        put(&mut message, "com_y", Some(com_y));
        self.write(Topic::State, t, &message)
    }

    /// `/assrsim/body`: the body's node positions (m, world frame, head first) at time `t` (s)
    /// as a `foxglove.SceneUpdate` with one entity `body` in frame `world` holding one
    /// `LINE_STRIP` at z = 0.
    ///
    /// Foxglove's schema has no null numbers, so nodes with a non-finite coordinate are left out
    /// of the strip. Before it, [`TOPIC_FRAME`] gets the `fish` frame at the nodes' centroid
    /// (none when a node is not finite).
    pub fn body(&mut self, t: f64, nodes_xy: &[[f64; 2]]) -> Result<(), OutputError> {
        let log_time = self.log_time(TOPIC_BODY, t)?;
        self.frame(t, log_time, nodes_xy)?;
        let points: Vec<Value> = nodes_xy
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| json!({"x": p[0], "y": p[1], "z": 0.0}))
            .collect();
        let identity_pose = json!({
            "position": {"x": 0.0, "y": 0.0, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
        });
        let line = json!({
            "type": 0,
            "pose": identity_pose,
            "thickness": 4.0,
            "scale_invariant": true,
            "points": points,
            "color": {"r": 0.95, "g": 0.45, "b": 0.1, "a": 1.0},
            "colors": [],
            "indices": []
        });
        let entity = json!({
            "timestamp": stamp(log_time),
            "frame_id": BODY_FRAME_ID,
            "id": "body",
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": false,
            "metadata": [],
            "arrows": [],
            "cubes": [],
            "spheres": [],
            "cylinders": [],
            "lines": [line],
            "triangles": [],
            "texts": [],
            "models": []
        });
        let message = json!({"deletions": [], "entities": [entity]});
        self.write(Topic::Body, t, &message)
    }

    /// `/assrsim/body`: the full scene at time `t` (s) as one `foxglove.SceneUpdate` in frame
    /// `world`: entity `body` (the true body, a thin orange line; left out when `scene.truth`
    /// is `None`, as in a replay), entity `estimate` (the filter's posterior-mean body, one
    /// line per actuator coloured by its estimated health from red at 0 to green at 1, drawn
    /// thicker with a label while its alarm is raised; the passive parts grey) and entity
    /// `sensors` (a sphere and a label per sensor, on the true body when there is one).
    ///
    /// Nodes with a non-finite coordinate are left out (Foxglove's schema has no nulls).
    ///
    /// Before it, [`TOPIC_FRAME`] gets the `fish` frame at the centroid of `scene.estimate`
    /// (none without an estimate, or when one of its nodes is not finite).
    pub fn scene(&mut self, t: f64, scene: &BodyScene<'_>) -> Result<(), OutputError> {
        let log_time = self.log_time(TOPIC_BODY, t)?;
        let n = scene.health.len();
        if scene.alarm.len() != n || scene.estimate_actuators.len() != n {
            return Err(self.invalid(format!(
                "{TOPIC_BODY}: {n} health values, {} alarm states and {} actuator spans",
                scene.alarm.len(),
                scene.estimate_actuators.len()
            )));
        }
        self.frame(t, log_time, scene.estimate.unwrap_or(&[]))?;
        if let Some(head) = scene.estimate.and_then(|e| e.first()) {
            self.fix(0, log_time, *head, scene.estimate_head_covariance)?;
        }
        let stamp = stamp(log_time);
        let mut entities = Vec::new();
        if let Some(nodes) = scene.truth {
            let line = line_strip(nodes, 2.0, [0.95, 0.45, 0.1, 1.0]);
            entities.push(entity(&stamp, "body", vec![line], vec![], vec![]));
        }
        if let Some(nodes) = scene.estimate.filter(|n| !n.is_empty()) {
            let mut lines = Vec::new();
            let mut texts = Vec::new();
            let grey = [0.6, 0.6, 0.6, 1.0];
            let first = scene.estimate_actuators.first().map_or(0, |a| a.0);
            let last = scene.estimate_actuators.last().map_or(0, |a| a.1);
            // A passive end drawn only where the model has nodes beyond the actuators (a
            // one-point strip draws nothing and only clutters the scene).
            let head = &nodes[..=first.min(nodes.len() - 1)];
            let tail = &nodes[last.min(nodes.len())..];
            for part in [head, tail] {
                if part.len() > 1 {
                    lines.push(line_strip(part, 6.0, grey));
                }
            }
            for (k, &(a, b)) in scene.estimate_actuators.iter().enumerate() {
                let span = &nodes[a.min(nodes.len())..(b + 1).min(nodes.len())];
                let colour = health_colour(scene.health[k]);
                let thick = if scene.alarm[k] { 12.0 } else { 6.0 };
                lines.push(line_strip(span, thick, colour));
                if scene.alarm[k] {
                    if let Some(p) = span.get(span.len() / 2).filter(|p| finite(p)) {
                        texts.push(text(p, &format!("A{} alarm", k + 1), [1.0, 0.2, 0.2, 1.0]));
                    }
                }
            }
            entities.push(entity(&stamp, "estimate", lines, vec![], texts));
        }
        let mut spheres = Vec::new();
        let mut texts = Vec::new();
        for s in scene.sensors {
            if !finite(&s.position) {
                continue;
            }
            let colour = match s.kind {
                "imu" => [0.2, 0.8, 1.0, 1.0],
                "gps" => [1.0, 0.9, 0.2, 1.0],
                _ => [1.0, 1.0, 1.0, 1.0],
            };
            // Foxglove centres a label on its point: the label sits above the sphere (+y in the
            // world frame) so that both stay visible.
            spheres.push(json!({
                "pose": pose(&s.position, 0.003),
                "size": {"x": SENSOR_SPHERE_M, "y": SENSOR_SPHERE_M, "z": SENSOR_SPHERE_M},
                "color": rgba(colour)
            }));
            let above = [s.position[0], s.position[1] + SENSOR_LABEL_OFFSET_M];
            texts.push(text(&above, &s.label, colour));
        }
        if !spheres.is_empty() {
            entities.push(entity(&stamp, "sensors", vec![], spheres, texts));
        }
        let message = json!({"deletions": [], "entities": entities});
        self.write(Topic::Body, t, &message)
    }

    /// `/reach/frame`: the `fish` frame at time `t` (s, `log_time` in ns) as a
    /// `foxglove.FrameTransform` from `world`, translated to the centroid of `nodes` at z = 0
    /// with the identity rotation; nothing when the centroid is not finite (or there are no
    /// nodes).
    fn frame(&mut self, t: f64, log_time: u64, nodes: &[[f64; 2]]) -> Result<(), OutputError> {
        let Some(c) = centroid(nodes) else {
            return Ok(());
        };
        let message = json!({
            "timestamp": stamp(log_time),
            "parent_frame_id": BODY_FRAME_ID,
            "child_frame_id": FISH_FRAME_ID,
            "translation": {"x": c[0], "y": c[1], "z": 0.0},
            "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
        });
        self.write(Topic::Frame, t, &message)
    }

    /// Adds an MCAP metadata record `name` holding `map` (e.g. `name = "scenario"` with the
    /// scenario TOML and the program version).
    ///
    /// The record is kept and written by [`finish`](Self::finish), after the messages (see
    /// the module documentation for why).
    pub fn metadata(&mut self, name: &str, map: BTreeMap<String, String>) {
        self.metadata.push(Metadata {
            name: name.to_string(),
            metadata: map,
        });
    }

    /// Writes the metadata records, the summary and the footer, then commits the file to its
    /// final name.
    pub fn finish(mut self) -> Result<(), OutputError> {
        let mcap_err = |source| OutputError::Mcap {
            path: self.path.clone(),
            source,
        };
        for record in std::mem::take(&mut self.metadata) {
            self.writer.write_metadata(&record).map_err(mcap_err)?;
        }
        self.writer.finish().map_err(mcap_err)?;
        self.writer.into_inner().commit()
    }
}
