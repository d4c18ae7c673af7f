//! `output::mcap_out`: a recording with every topic reads back with the `mcap` crate, every
//! message validates against its channel's JSON schema, and log times are simulation times.

use std::collections::{BTreeMap, HashMap};
use std::fs;
use std::path::{Path, PathBuf};

use reach_cli::output::OutputError;
use reach_cli::output::mcap_out::{
    BodyScene, FRAME_TRANSFORM_SCHEMA_NAME, McapRecorder, SCENE_UPDATE_SCHEMA_NAME, TOPIC_ALARMS,
    TOPIC_BODY, TOPIC_FRAME, TOPIC_HEALTH, TOPIC_MEASUREMENTS, TOPIC_NIS, TOPIC_STATE, TOPICS,
    centroid, schema_for,
};
use serde_json::Value;

use crate::json_schema;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("output_mcap_{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

const SCENARIO: &str = "[run]\nduration = 0.003\ndt = 0.001\nseed = 7\n";

fn names() -> Vec<String> {
    ["bend_1", "bend_2", "gps_x"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// The body nodes of `write_recording` at step `k`: a NaN node at step 1.
fn body_nodes(k: usize) -> [[f64; 2]; 4] {
    let nan = if k == 1 { f64::NAN } else { 0.07 };
    [[0.0, 0.0], [0.05, 0.01], [nan, 0.0], [0.1, -0.01]]
}

/// Writes a small recording exercising every topic, with NaN and missing values.
fn write_recording(path: &Path) {
    let names = names();
    let mut rec = McapRecorder::create(path, &names).unwrap();
    let mut meta = BTreeMap::new();
    meta.insert("scenario_toml".to_string(), SCENARIO.to_string());
    meta.insert("version".to_string(), "0.1.0".to_string());
    rec.metadata("scenario", meta);
    for k in 0..3 {
        let t = 0.001 * k as f64;
        let truth = [1.0, 1.0 - 0.1 * k as f64];
        rec.health(
            t,
            &[0.98, 0.5],
            &[0.01, 0.02],
            if k == 2 { None } else { Some(&truth) },
        )
        .unwrap();
        rec.nis(
            t,
            if k == 0 { None } else { Some(3.2) },
            2,
            if k < 2 { None } else { Some(f64::NAN) },
            Some(1.1),
            Some(f64::INFINITY),
            "consistent",
        )
        .unwrap();
        rec.measurements(t, &names, &[Some(0.1), None, Some(f64::NAN)])
            .unwrap();
        rec.state(
            t,
            if k == 1 { f64::NAN } else { 0.01 },
            0.0,
            0.1,
            -0.05,
            0.0,
            &[0.1, -0.2],
            &[1e-3, if k == 1 { f64::NEG_INFINITY } else { -1e-3 }],
            &truth,
        )
        .unwrap();
        rec.body(t, &body_nodes(k)).unwrap();
    }
    rec.alarm(0.002, 2, "raised", 0.97).unwrap();
    rec.alarm(0.003, 2, "cleared", f64::NAN).unwrap();
    rec.finish().unwrap();
}

/// The expected log time (ns) of a message: its `t` field, for the scene update the entity
/// time stamp, for the frame transform its time stamp.
fn message_time_ns(topic: &str, msg: &Value) -> u64 {
    let ns =
        |ts: &Value| ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap();
    match topic {
        TOPIC_BODY => ns(&msg["entities"][0]["timestamp"]),
        TOPIC_FRAME => ns(&msg["timestamp"]),
        _ => (msg["t"].as_f64().unwrap() * 1e9).round() as u64,
    }
}

#[test]
fn every_topic_reads_back_and_validates() {
    let dir = scratch("roundtrip");
    let path = dir.join("run.mcap");
    write_recording(&path);
    let bytes = fs::read(&path).unwrap();

    // Summary: every topic has a channel with a JSON schema.
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let mut schema_index = HashMap::new();
    let mut schemas = Vec::new();
    for topic in TOPICS {
        let channel = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap_or_else(|| panic!("no channel for {topic}"));
        assert_eq!(channel.message_encoding, "json", "{topic}");
        let schema = channel.schema.as_ref().expect("channel has a schema");
        assert_eq!(schema.encoding, "jsonschema", "{topic}");
        let (name, expected) = schema_for(topic, &names()).unwrap();
        assert_eq!(schema.name, name);
        let parsed: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(parsed, expected, "{topic}: stored schema differs");
        schema_index.insert(topic.to_string(), schemas.len());
        schemas.push(parsed);
    }
    let body = summary
        .channels
        .values()
        .find(|c| c.topic == TOPIC_BODY)
        .unwrap();
    assert_eq!(body.schema.as_ref().unwrap().name, SCENE_UPDATE_SCHEMA_NAME);
    assert_eq!(SCENE_UPDATE_SCHEMA_NAME, "foxglove.SceneUpdate");
    let frame = summary
        .channels
        .values()
        .find(|c| c.topic == TOPIC_FRAME)
        .unwrap();
    assert_eq!(
        frame.schema.as_ref().unwrap().name,
        FRAME_TRANSFORM_SCHEMA_NAME
    );
    assert_eq!(FRAME_TRANSFORM_SCHEMA_NAME, "foxglove.FrameTransform");

    // Messages: each is JSON, valid against its schema, timed at its simulation time.
    let mut per_topic: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let topic = message.channel.topic.clone();
        let value: Value = serde_json::from_slice(&message.data)
            .unwrap_or_else(|e| panic!("{topic}: message is not JSON: {e}"));
        assert_eq!(message.log_time, message.publish_time, "{topic}");
        assert_eq!(message.log_time, message_time_ns(&topic, &value), "{topic}");
        per_topic.entry(topic).or_default().push(value);
    }
    // One validation pass for all messages (validate() checks each schema itself first).
    let instances: Vec<(usize, &Value)> = per_topic
        .iter()
        .flat_map(|(topic, msgs)| msgs.iter().map(|m| (schema_index[topic], m)))
        .collect();
    for ((k, value), verdict) in instances
        .iter()
        .zip(json_schema::validate(&schemas, &instances))
    {
        assert!(
            verdict.is_none(),
            "{}: {value} fails its schema: {verdict:?}",
            TOPICS[*k]
        );
    }
    let counts: BTreeMap<&str, usize> = per_topic
        .iter()
        .map(|(k, v)| (k.as_str(), v.len()))
        .collect();
    assert_eq!(
        counts,
        BTreeMap::from([
            (TOPIC_ALARMS, 2),
            (TOPIC_BODY, 3),
            (TOPIC_FRAME, 2),
            (TOPIC_HEALTH, 3),
            (TOPIC_MEASUREMENTS, 3),
            (TOPIC_NIS, 3),
            (TOPIC_STATE, 3),
        ])
    );

    // Exact time stamps: 0, 1 ms, 2 ms.
    let health = &per_topic[TOPIC_HEALTH];
    let times: Vec<f64> = health.iter().map(|m| m["t"].as_f64().unwrap()).collect();
    assert_eq!(times, vec![0.0, 0.001, 0.002]);

    // Unknown and non-finite values are left out of their messages (Foxglove's JSON-schema
    // reader takes no nullable types), and nothing is null.
    let absent = |m: &Value, k: &str| m.as_object().unwrap().get(k).is_none();
    assert_eq!(health[1]["estimate"][1].as_f64(), Some(0.5));
    assert!(absent(&health[2], "truth"));
    assert_eq!(health[0]["truth"][1].as_f64(), Some(1.0));
    let nis = &per_topic[TOPIC_NIS];
    assert!(absent(&nis[0], "nis"));
    assert_eq!(nis[1]["nis"].as_f64(), Some(3.2));
    assert!(absent(&nis[0], "window_mean"));
    assert!(absent(&nis[2], "window_mean"));
    assert!(absent(&nis[2], "upper"));
    assert_eq!(nis[2]["lower"].as_f64(), Some(1.1));
    assert_eq!(nis[2]["dof"].as_u64(), Some(2));
    assert_eq!(nis[2]["verdict"], "consistent");
    let meas = &per_topic[TOPIC_MEASUREMENTS][0]["values"];
    assert_eq!(meas["bend_1"].as_f64(), Some(0.1));
    assert!(absent(meas, "bend_2"));
    assert!(absent(meas, "gps_x"));
    let state = &per_topic[TOPIC_STATE];
    assert!(absent(&state[1], "head_x"));
    assert_eq!(state[0]["head_x"].as_f64(), Some(0.01));
    // An array with a non-finite element is left out whole; the others stay.
    assert!(absent(&state[1], "torques"));
    assert_eq!(state[1]["bends"][1].as_f64(), Some(-0.2));
    assert_eq!(state[0]["torques"][1].as_f64(), Some(-1e-3));
    let alarms = &per_topic[TOPIC_ALARMS];
    assert_eq!(alarms[0]["kind"], "raised");
    assert_eq!(alarms[0]["actuator"].as_u64(), Some(2));
    assert!(absent(&alarms[1], "probability"));
    fn no_null(v: &Value) -> bool {
        match v {
            Value::Null => false,
            Value::Array(a) => a.iter().all(no_null),
            Value::Object(o) => o.values().all(no_null),
            _ => true,
        }
    }
    for (topic, msgs) in &per_topic {
        assert!(msgs.iter().all(no_null), "{topic} holds a null");
    }
    assert_eq!(
        alarms
            .iter()
            .map(|a| a["t"].as_f64().unwrap())
            .collect::<Vec<_>>(),
        vec![0.002, 0.003]
    );

    // The body: one entity in frame "world" with one LINE_STRIP of the finite nodes at z = 0.
    let scene = &per_topic[TOPIC_BODY][1];
    let entities = scene["entities"].as_array().unwrap();
    assert_eq!(entities.len(), 1);
    assert_eq!(entities[0]["frame_id"], "world");
    let lines = entities[0]["lines"].as_array().unwrap();
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0]["type"], 0);
    let points = lines[0]["points"].as_array().unwrap();
    assert_eq!(points.len(), 3, "the NaN node is left out");
    assert_eq!(points[1]["x"].as_f64(), Some(0.05));
    assert_eq!(points[1]["y"].as_f64(), Some(0.01));
    assert!(points.iter().all(|p| p["z"].as_f64() == Some(0.0)));
    assert_eq!(entities[0]["timestamp"]["nsec"].as_u64(), Some(1_000_000));

    // The fish frame: one per body message whose nodes are all finite (not at step 1, where a
    // node is NaN), at the nodes' mean, z = 0, no rotation, stamped with the message time.
    let frames = &per_topic[TOPIC_FRAME];
    let stamps: Vec<u64> = frames
        .iter()
        .map(|f| message_time_ns(TOPIC_FRAME, f))
        .collect();
    assert_eq!(stamps, vec![0, 2_000_000]);
    for (f, k) in frames.iter().zip([0, 2]) {
        assert_eq!(f["parent_frame_id"], "world");
        assert_eq!(f["child_frame_id"], "fish");
        let c = centroid(&body_nodes(k)).unwrap();
        assert_eq!(f["translation"]["x"].as_f64(), Some(c[0]));
        assert_eq!(f["translation"]["y"].as_f64(), Some(c[1]));
        assert_eq!(f["translation"]["z"].as_f64(), Some(0.0));
        assert_eq!(
            f["rotation"],
            serde_json::json!({"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0})
        );
    }
    assert!((frames[0]["translation"]["x"].as_f64().unwrap() - 0.055).abs() < 1e-15);
    assert!(centroid(&body_nodes(1)).is_none());
    assert!(centroid(&[]).is_none());

    // Every chunk holds messages: a chunk of only schemas and channels (what a metadata record
    // written before the messages leaves) makes Foxglove's reader refuse the file.
    assert!(!summary.chunk_indexes.is_empty());
    for c in &summary.chunk_indexes {
        assert!(
            c.message_index_length > 0 && !c.message_index_offsets.is_empty(),
            "a chunk without messages: {c:?}"
        );
    }

    // The metadata record carries the scenario and version.
    let index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "scenario")
        .expect("a scenario metadata record");
    let meta = mcap::read::metadata(&bytes, index).unwrap();
    assert_eq!(meta.metadata["scenario_toml"], SCENARIO);
    assert_eq!(meta.metadata["version"], "0.1.0");

    // No temporary file is left next to the recording.
    let names: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("run.mcap")]);
}

/// What Foxglove's JSON-schema reader needs (its `parseJsonSchema`, foxglove/studio
/// `packages/mcap-support`): one `"type"` string on every node that has one, and `properties`
/// on every object. A list such as `["number", "null"]` makes it drop the whole channel.
fn foxglove_readable(node: &Value, at: &str) -> Result<(), String> {
    match node {
        Value::Object(o) => {
            if let Some(t) = o.get("type") {
                let Some(t) = t.as_str() else {
                    return Err(format!("{at}: type {t} is not one string"));
                };
                if t == "object" && !o.contains_key("properties") {
                    return Err(format!("{at}: an object without properties"));
                }
            }
            for (k, v) in o {
                foxglove_readable(v, &format!("{at}/{k}"))?;
            }
            Ok(())
        }
        Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| foxglove_readable(v, &format!("{at}/{i}"))),
        _ => Ok(()),
    }
}

#[test]
fn every_reach_schema_is_one_foxglove_reads() {
    // The vendored SceneUpdate is Foxglove's own, read by name, and left out; the official
    // FrameTransform, as simple as REACH's, is checked with them.
    for topic in TOPICS.iter().filter(|t| **t != TOPIC_BODY) {
        let (_, schema) = schema_for(topic, &names()).unwrap();
        foxglove_readable(&schema, topic).unwrap_or_else(|e| panic!("{e}"));
    }
    // The check itself catches what Foxglove refused.
    let nullable = serde_json::json!({"properties": {"x": {"type": ["number", "null"]}}});
    assert!(foxglove_readable(&nullable, "t").is_err());
    let open = serde_json::json!({"type": "object", "additionalProperties": {"type": "number"}});
    assert!(foxglove_readable(&open, "t").is_err());
}

#[test]
fn schemas_reject_what_they_should() {
    let check = |topic: &str, message: Value| {
        let (_, schema) = schema_for(topic, &names()).unwrap();
        json_schema::is_valid(&schema, &message)
    };
    // A number field holding a string, a missing field, an unknown alarm kind.
    assert!(!check(
        TOPIC_HEALTH,
        serde_json::json!({"t": 0.0, "estimate": ["x"], "sd": []})
    ));
    assert!(!check(
        TOPIC_HEALTH,
        serde_json::json!({"t": 0.0, "estimate": [], "sd": [], "truth": null})
    ));
    assert!(check(
        TOPIC_HEALTH,
        serde_json::json!({"t": 0.0, "estimate": [1.0], "sd": [0.1]})
    ));
    assert!(!check(
        TOPIC_HEALTH,
        serde_json::json!({"t": 0.0, "estimate": []})
    ));
    assert!(!check(
        TOPIC_ALARMS,
        serde_json::json!({"t": 0.0, "actuator": 1, "kind": "maybe", "probability": 0.5})
    ));
    assert!(check(
        TOPIC_ALARMS,
        serde_json::json!({"t": 0.0, "actuator": 1, "kind": "raised"})
    ));
    // A quantity the recording does not measure, or a null, is refused.
    assert!(!check(
        TOPIC_MEASUREMENTS,
        serde_json::json!({"t": 0.0, "values": {"bend_9": 0.1}})
    ));
    assert!(!check(
        TOPIC_MEASUREMENTS,
        serde_json::json!({"t": 0.0, "values": {"bend_1": null}})
    ));
    assert!(check(
        TOPIC_MEASUREMENTS,
        serde_json::json!({"t": 0.0, "values": {"bend_1": 0.1}})
    ));
    // The scene schema insists on numbers in points (Foxglove has no nullable numbers).
    let mut scene = serde_json::json!({"deletions": [], "entities": [{
        "timestamp": {"sec": 0, "nsec": 0}, "frame_id": "world", "id": "body",
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [{"type": 0,
            "pose": {"position": {"x": 0, "y": 0, "z": 0},
                     "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
            "thickness": 2, "scale_invariant": true,
            "points": [{"x": 0.0, "y": 0.0, "z": 0.0}],
            "color": {"r": 1, "g": 0, "b": 0, "a": 1}, "colors": [], "indices": []}],
        "triangles": [], "texts": [], "models": []}]});
    assert!(check(TOPIC_BODY, scene.clone()));
    scene["entities"][0]["lines"][0]["points"][0]["x"] = Value::Null;
    assert!(!check(TOPIC_BODY, scene.clone()));
    scene["entities"][0]["lines"][0]["points"][0]["x"] = 0.0.into();
    scene["entities"][0]["lines"][0]["type"] = 7.into();
    assert!(!check(TOPIC_BODY, scene));
    // The frame schema insists on numbers in the translation, and on both frame ids.
    let mut frame = serde_json::json!({
        "timestamp": {"sec": 1, "nsec": 5}, "parent_frame_id": "world", "child_frame_id": "fish",
        "translation": {"x": 0.5, "y": -0.1, "z": 0.0},
        "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
    assert!(check(TOPIC_FRAME, frame.clone()));
    frame["translation"]["x"] = Value::Null;
    assert!(!check(TOPIC_FRAME, frame.clone()));
    frame["translation"]["x"] = 0.5.into();
    frame.as_object_mut().unwrap().remove("child_frame_id");
    assert!(!check(TOPIC_FRAME, frame));
}

#[test]
fn bad_input_is_an_error_naming_the_file() {
    let dir = scratch("bad_input");
    let path = dir.join("run.mcap");
    let mut rec = McapRecorder::create(&path, &names()).unwrap();
    assert_eq!(rec.path(), path.as_path());
    let err = rec.alarm(0.0, 1, "bogus", 0.5).unwrap_err();
    assert!(matches!(err, OutputError::Invalid { .. }));
    assert!(err.to_string().contains("run.mcap"), "{err}");
    assert!(rec.health(-1.0, &[1.0], &[0.1], None).is_err());
    assert!(rec.health(f64::NAN, &[1.0], &[0.1], None).is_err());
    assert!(rec.health(0.0, &[1.0], &[0.1, 0.2], None).is_err());
    assert!(rec.health(0.0, &[1.0], &[0.1], Some(&[])).is_err());
    assert!(rec.measurements(0.0, &["bend_1".to_string()], &[]).is_err());
    // Other quantities than the schema's, and non-finite array elements, are refused.
    assert!(
        rec.measurements(0.0, &["bend_9".to_string()], &[None])
            .is_err()
    );
    let err = rec.health(0.0, &[f64::NAN], &[0.1], None).unwrap_err();
    assert!(err.to_string().contains("estimate[0]"), "{err}");
    assert!(rec.health(0.0, &[1.0], &[0.1, 0.2], Some(&[1.0])).is_err());
    assert!(rec.body(f64::INFINITY, &[]).is_err());
    // A refused scene writes no fish frame either (the count below).
    let nodes = [[0.0, 0.0], [0.1, 0.0]];
    let bad_scene = BodyScene {
        truth: None,
        estimate: Some(&nodes),
        estimate_actuators: &[(0, 1)],
        health: &[1.0],
        alarm: &[],
        sensors: &[],
        estimate_head_covariance: None,
    };
    assert!(rec.scene(0.0, &bad_scene).is_err());
    assert!(rec.scene(-1.0, &bad_scene).is_err());
    // The recorder is still usable after rejected input.
    rec.health(0.0, &[1.0], &[0.1], None).unwrap();
    rec.finish().unwrap();
    let bytes = fs::read(&path).unwrap();
    let n = mcap::MessageStream::new(&bytes).unwrap().count();
    assert_eq!(n, 1);
}

#[test]
fn dropping_an_unfinished_recording_leaves_no_file() {
    let dir = scratch("unfinished");
    let path = dir.join("run.mcap");
    {
        let mut rec = McapRecorder::create(&path, &names()).unwrap();
        rec.health(0.0, &[1.0], &[0.1], Some(&[1.0])).unwrap();
        rec.body(0.0, &[[0.0, 0.0], [0.1, 0.0]]).unwrap();
    }
    assert!(!path.exists());
    assert_eq!(fs::read_dir(&dir).unwrap().count(), 0);
}

#[test]
fn long_recordings_span_several_chunks() {
    let dir = scratch("long");
    let path = dir.join("run.mcap");
    let mut rec = McapRecorder::create(&path, &names()).unwrap();
    let nodes: Vec<[f64; 2]> = (0..41).map(|i| [0.01 * i as f64, 0.0]).collect();
    let steps = 4000;
    for k in 0..steps {
        let t = 0.001 * k as f64;
        rec.body(t, &nodes).unwrap();
        rec.health(t, &[1.0; 5], &[0.05; 5], Some(&[1.0; 5]))
            .unwrap();
    }
    rec.finish().unwrap();
    let bytes = fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() > 1, "expected several chunks");
    // Per step the fish frame, the body and the health.
    assert_eq!(summary.stats.unwrap().message_count, 3 * steps as u64);
    let mut last = 0;
    for (i, m) in mcap::MessageStream::new(&bytes).unwrap().enumerate() {
        let m = m.unwrap();
        assert!(m.log_time >= last, "messages in time order");
        last = m.log_time;
        if i == 3 * (steps - 1) {
            assert_eq!(
                m.channel.topic, TOPIC_FRAME,
                "the frame comes before its body"
            );
            assert_eq!(
                m.log_time,
                (0.001 * (steps - 1) as f64 * 1e9).round() as u64
            );
        }
    }
}

/// With `locate`, a scene writes its estimated head and a measurement row with both GPS
/// values writes that fix as `foxglove.LocationFix`; a head that is not finite, or a GPS row
/// missing a value, writes none; `locate` twice is refused. The origin itself maps to the
/// origin's latitude and longitude.
#[test]
fn located_recordings_write_the_head_and_the_fixes_in_latitude_and_longitude() {
    let dir = scratch("located");
    let path = dir.join("run.mcap");
    let names: Vec<String> = ["gps_x", "gps_y"].iter().map(|s| s.to_string()).collect();
    let mut rec = McapRecorder::create(&path, &names).unwrap();
    let origin = reach_cli::geodetic::GpsOrigin {
        latitude: 32.8665,
        longitude: -117.2571,
        altitude: 0.0,
        heading_deg: 57.0,
    };
    rec.locate(origin, Some([0.25, 0.25])).unwrap();
    assert!(rec.locate(origin, None).is_err());
    fn scene(nodes: &[[f64; 2]]) -> BodyScene<'_> {
        BodyScene {
            truth: None,
            estimate: Some(nodes),
            estimate_actuators: &[(0, 1)],
            health: &[1.0],
            alarm: &[false],
            sensors: &[],
            // 2 cm sd along the world's x, 1 cm across.
            estimate_head_covariance: Some([4e-4, 0.0, 1e-4]),
        }
    }
    rec.scene(0.0, &scene(&[[0.0, 0.0], [-0.1, 0.0]])).unwrap();
    rec.scene(0.01, &scene(&[[f64::NAN, 0.0], [-0.1, 0.0]]))
        .unwrap();
    // A covariance that is no covariance (a diverging filter's) is written as unknown.
    for (k, bad) in [
        [-1e61, 0.0, -1e61],
        [1e-4, 2e-4, 1e-4],
        [f64::INFINITY, 0.0, 1.0],
    ]
    .into_iter()
    .enumerate()
    {
        rec.scene(
            0.02 + 0.01 * k as f64,
            &BodyScene {
                estimate_head_covariance: Some(bad),
                ..scene(&[[0.0, 0.0], [-0.1, 0.0]])
            },
        )
        .unwrap();
    }
    rec.measurements(0.0, &names, &[Some(3.0), Some(-4.0)])
        .unwrap();
    rec.measurements(0.01, &names, &[Some(3.0), None]).unwrap();
    rec.finish().unwrap();
    let bytes = fs::read(&path).unwrap();
    let fixes: Vec<(String, Value)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic.starts_with("/reach/fix/"))
        .map(|m| {
            (
                m.channel.topic.clone(),
                serde_json::from_slice(&m.data).unwrap(),
            )
        })
        .collect();
    assert_eq!(fixes.len(), 5, "{fixes:?}");
    for (topic, fix) in &fixes[1..4] {
        assert_eq!(topic, "/reach/fix/estimate");
        assert_eq!(fix["position_covariance_type"], 0, "{fix}");
        assert_eq!(
            fix["position_covariance"],
            serde_json::json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            "{fix}"
        );
    }
    let (topic, head) = &fixes[0];
    assert_eq!(topic, "/reach/fix/estimate");
    assert!((head["latitude"].as_f64().unwrap() - 32.8665).abs() < 1e-12);
    assert!((head["longitude"].as_f64().unwrap() + 117.2571).abs() < 1e-12);
    // The head's covariance in east-north-up: the 2 cm sd lies along the heading (57 degrees
    // east of north), and the variance along any direction is the world frame's.
    assert_eq!(head["position_covariance_type"], 3);
    let k: Vec<f64> = head["position_covariance"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let (sb, cb) = 57f64.to_radians().sin_cos();
    let along = sb * (k[0] * sb + k[1] * cb) + cb * (k[3] * sb + k[4] * cb);
    let across = cb * (k[0] * cb - k[1] * sb) - sb * (k[3] * cb - k[4] * sb);
    assert!(
        (along - 4e-4).abs() < 1e-15 && (across - 1e-4).abs() < 1e-15,
        "{k:?}"
    );
    assert_eq!((k[2], k[5], k[8]), (0.0, 0.0, 0.0), "up is not estimated");
    let (topic, gps) = &fixes[4];
    assert_eq!(topic, "/reach/fix/gps");
    let back = origin.world(
        gps["latitude"].as_f64().unwrap(),
        gps["longitude"].as_f64().unwrap(),
    );
    assert!(
        (back[0] - 3.0).abs() < 1e-8 && (back[1] + 4.0).abs() < 1e-8,
        "{back:?}"
    );
    // The GPS's own isotropic R (0.5 m sd) at any heading.
    assert_eq!(gps["position_covariance_type"], 3);
    let k = &gps["position_covariance"];
    for (i, want) in [0.25, 0.0, 0.0, 0.0, 0.25, 0.0, 0.0, 0.0, 0.0]
        .iter()
        .enumerate()
    {
        assert!((k[i].as_f64().unwrap() - want).abs() < 1e-15, "{k}");
    }
}
