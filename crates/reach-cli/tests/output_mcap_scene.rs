//! The Foxglove scene of `run.mcap` (issue 15): every `/assrsim/body` message of a simulated run
//! and of a replay validates against the official `foxglove.SceneUpdate` JSON schema (vendored
//! from `@foxglove/schemas`, src/output/foxglove/README.md), shows the true and the estimated
//! body and the sensors, and colours each actuator by its estimated health; every `/reach/frame`
//! message validates against the official `foxglove.FrameTransform` schema and puts the `fish`
//! frame at the estimated body's centroid; the shipped layout (docs/foxglove/reach-layout.json)
//! names only topics, fields and frames the recording has, and its camera follows `fish`.

use std::path::{Path, PathBuf};
use std::process::Command;

use reach_cli::output::mcap_out::{
    BODY_FRAME_ID, FISH_FRAME_ID, TOPIC_BODY, TOPIC_FRAME, TOPICS, health_colour, schema_for,
};
use serde_json::Value;

use crate::json_schema;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("scene-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A vendored official Foxglove schema (`SceneUpdate`, `FrameTransform`), read from its file.
fn vendored(name: &str) -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("src/output/foxglove")
        .join(format!("{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn official_schema() -> Value {
    vendored("SceneUpdate")
}

fn layout() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/foxglove/reach-layout.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The layout's 3D panel configuration.
fn three_d(layout: &Value) -> &Value {
    layout["configById"]
        .as_object()
        .unwrap()
        .iter()
        .find(|(k, _)| k.starts_with("3D!"))
        .expect("a 3D panel")
        .1
}

/// Every message of `topic` as (log time in ns, JSON).
fn timed_messages(path: &Path, topic: &str) -> Vec<(u64, Value)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| (m.log_time, serde_json::from_slice(&m.data).unwrap()))
        .collect()
}

/// Every message of `topic` as JSON.
fn messages(path: &Path, topic: &str) -> Vec<Value> {
    timed_messages(path, topic)
        .into_iter()
        .map(|(_, v)| v)
        .collect()
}

fn stamp_ns(ts: &Value) -> u64 {
    ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap()
}

fn xy(p: &Value) -> [f64; 2] {
    [p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap()]
}

/// The estimated body's nodes, head to tail, from a scene message's `estimate` entity: the
/// paper fish is actuators only, one line per actuator, each sharing its first node with the
/// previous line's last.
fn estimate_nodes(scene: &Value) -> Vec<[f64; 2]> {
    let lines = entity(scene, "estimate").expect("estimated body")["lines"]
        .as_array()
        .unwrap();
    let mut nodes = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let points = line["points"].as_array().unwrap();
        nodes.extend(points.iter().skip(usize::from(i > 0)).map(xy));
    }
    nodes
}

/// What the `fish` frame messages of a recording show, for the layout checks.
struct Frames {
    /// Child frame ids published.
    children: Vec<String>,
    /// Largest distance from the centroid to a node of the estimated body (m).
    reach: f64,
    /// Length of the estimated body along its nodes (m), at the last message.
    length: f64,
    /// Centroid x at the first and the last message (m).
    first_x: f64,
    last_x: f64,
}

/// Every `/reach/frame` message validates against the official `foxglove.FrameTransform`
/// schema; there is one per scene message, at its time, putting `fish` in `world` at the mean of
/// the estimated body's nodes (inside their bounding box), z = 0, without rotation.
fn check_frames(path: &Path, scenes: &[Value]) -> Frames {
    let schema = vendored("FrameTransform");
    assert_eq!(schema_for(TOPIC_FRAME, &[]).unwrap().1, schema);
    let frames = timed_messages(path, TOPIC_FRAME);
    let instances: Vec<(usize, &Value)> = frames.iter().map(|(_, m)| (0, m)).collect();
    for (k, verdict) in json_schema::validate(&[schema], &instances)
        .iter()
        .enumerate()
    {
        if let Some(e) = verdict {
            panic!(
                "{}: frame message {k} is not a foxglove.FrameTransform: {e}",
                path.display()
            );
        }
    }
    assert_eq!(frames.len(), scenes.len(), "one frame per scene message");
    let mut out = Frames {
        children: Vec::new(),
        reach: 0.0,
        length: 0.0,
        first_x: f64::NAN,
        last_x: f64::NAN,
    };
    for (k, ((log_time, f), scene)) in frames.iter().zip(scenes).enumerate() {
        let stamp = stamp_ns(&f["timestamp"]);
        assert_eq!(stamp, *log_time, "frame {k}: time stamp is the log time");
        assert_eq!(
            stamp,
            stamp_ns(&scene["entities"][0]["timestamp"]),
            "frame {k}: at its scene's time"
        );
        assert_eq!(f["parent_frame_id"], BODY_FRAME_ID);
        assert_eq!(f["child_frame_id"], FISH_FRAME_ID);
        let child = f["child_frame_id"].as_str().unwrap().to_string();
        if !out.children.contains(&child) {
            out.children.push(child);
        }
        assert_eq!(
            f["rotation"],
            serde_json::json!({"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}),
            "frame {k}"
        );
        assert_eq!(f["translation"]["z"].as_f64(), Some(0.0), "frame {k}");
        let c = xy(&f["translation"]);
        let nodes = estimate_nodes(scene);
        assert!(nodes.len() >= 2, "frame {k}");
        let (lo, hi) = nodes.iter().fold(
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            },
        );
        assert!(
            (0..2).all(|i| lo[i] <= c[i] && c[i] <= hi[i]),
            "frame {k}: centroid {c:?} outside the body's box {lo:?}..{hi:?}"
        );
        let n = nodes.len() as f64;
        let mean = [0, 1].map(|i| nodes.iter().map(|p| p[i]).sum::<f64>() / n);
        assert!(
            (0..2).all(|i| (mean[i] - c[i]).abs() < 1e-9),
            "frame {k}: {c:?} is not the nodes' mean {mean:?}"
        );
        let dist = |p: &[f64; 2], q: &[f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
        out.reach = nodes.iter().map(|p| dist(p, &c)).fold(out.reach, f64::max);
        out.length = nodes.windows(2).map(|w| dist(&w[0], &w[1])).sum();
        if k == 0 {
            out.first_x = c[0];
        }
        out.last_x = c[0];
    }
    out
}

fn entity<'a>(msg: &'a Value, id: &str) -> Option<&'a Value> {
    msg["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == id)
}

fn validate_all(path: &Path) -> Vec<Value> {
    let msgs = messages(path, TOPIC_BODY);
    assert!(!msgs.is_empty());
    let instances: Vec<(usize, &Value)> = msgs.iter().map(|m| (0, m)).collect();
    let verdicts = json_schema::validate(&[official_schema()], &instances);
    for (k, verdict) in verdicts.iter().enumerate() {
        if let Some(e) = verdict {
            panic!(
                "{}: scene message {k} is not a foxglove.SceneUpdate: {e}",
                path.display()
            );
        }
    }
    msgs
}

/// A run with an IMU on A3 and bend sensors; A1 fails at 1 s.
#[test]
fn scene_messages_validate_and_show_health() {
    let dir = scratch("sim");
    let sc = dir.join("sc.toml");
    std::fs::write(
        &sc,
        "[run]\nduration = 2.0\n\n[[sensors]]\nkind = \"imu\"\nactuators = [3]\n\n[[sensors]]\nkind = \"bend\"\nactuators = [1, 2, 3, 4, 5]\n",
    )
    .unwrap();
    let out = dir.join("sim");
    let st = Command::new(env!("CARGO_BIN_EXE_reach"))
        .args(["simulate", "--quiet", "--config"])
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let run = out.join("run.mcap");
    // The recording carries the official schema itself.
    assert_eq!(schema_for(TOPIC_BODY, &[]).unwrap().1, official_schema());
    let msgs = validate_all(&run);
    let health = messages(&run, "/reach/health");
    assert_eq!(msgs.len(), health.len());
    // The fish frame: valid, one per scene message, at the estimated body's centroid; it moves
    // with the fish (it swims along +x).
    let frames = check_frames(&run, &msgs);
    assert!(
        frames.last_x - frames.first_x > 0.1,
        "the fish frame stays at x = {} .. {}",
        frames.first_x,
        frames.last_x
    );
    // The layout's camera follows a frame this recording publishes, and its top-down view
    // (orthographic: the panel's height is `distance` metres) shows the whole fish about its
    // centroid with a margin, the fish taking up at least a third of the height.
    let layout = layout();
    let cfg = three_d(&layout);
    let follow = cfg["followTf"].as_str().unwrap();
    assert!(
        frames.children.iter().any(|c| c == follow),
        "the layout follows frame {follow}, the recording publishes {:?}",
        frames.children
    );
    let distance = cfg["cameraState"]["distance"].as_f64().unwrap();
    assert!((frames.length - 1.0).abs() < 0.05, "{}", frames.length);
    assert!(
        distance / 2.0 >= 1.25 * frames.reach && distance <= 3.0 * frames.length,
        "distance {distance} m for a fish reaching {} m from its centroid, {} m long",
        frames.reach,
        frames.length
    );
    let last = msgs.last().unwrap();
    let body = entity(last, "body").expect("true body");
    assert_eq!(body["lines"][0]["points"].as_array().unwrap().len(), 21);
    let est = entity(last, "estimate").expect("estimated body");
    // The paper fish is actuators from head to tail, so no grey passive part: one line per
    // actuator, coloured by its estimated health.
    let lines = est["lines"].as_array().unwrap();
    assert_eq!(lines.len(), 5);
    assert!(
        lines
            .iter()
            .all(|l| l["points"].as_array().unwrap().len() >= 2),
        "a line strip of fewer than two points draws nothing"
    );
    let h_last = &health.last().unwrap()["estimate"];
    for k in 0..5 {
        let h = h_last[k].as_f64().unwrap();
        let c = health_colour(h);
        assert!(
            (lines[k]["color"]["r"].as_f64().unwrap() - c[0]).abs() < 1e-12,
            "A{}",
            k + 1
        );
        assert!(
            (lines[k]["color"]["g"].as_f64().unwrap() - c[1]).abs() < 1e-12,
            "A{}",
            k + 1
        );
    }
    // A1 failed: red-dominant; A2 healthy: green-dominant (health below 0.5 vs above 0.8).
    assert!(
        h_last[0].as_f64().unwrap() < 0.5 && h_last[1].as_f64().unwrap() > 0.8,
        "{h_last}"
    );
    assert!(lines[0]["color"]["r"].as_f64() > lines[0]["color"]["g"].as_f64());
    assert!(lines[1]["color"]["g"].as_f64() > lines[1]["color"]["r"].as_f64());
    // The estimate lies near the truth (the filter tracks the body to within 5 cm).
    let head = |e: &Value, i: usize| {
        let p = &e["lines"][i]["points"][0];
        [p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap()]
    };
    let (a, b) = (head(body, 0), head(est, 0));
    assert!(
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() < 0.05,
        "{a:?} {b:?}"
    );
    // Six sensors, labelled.
    let sensors = entity(last, "sensors").expect("sensors");
    assert_eq!(sensors["spheres"].as_array().unwrap().len(), 6);
    let labels: Vec<&str> = sensors["texts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["text"].as_str().unwrap())
        .collect();
    assert!(
        labels.contains(&"imu_3") && labels.contains(&"bend_5"),
        "{labels:?}"
    );
    // Each label sits above its sphere, not on it (Foxglove centres a label on its point and
    // hid the sphere under it).
    for (sphere, label) in sensors["spheres"]
        .as_array()
        .unwrap()
        .iter()
        .zip(sensors["texts"].as_array().unwrap())
    {
        let y = |v: &Value| v["pose"]["position"]["y"].as_f64().unwrap();
        let size = sphere["size"]["x"].as_f64().unwrap();
        assert!(y(label) - y(sphere) > size, "{label}");
    }
    // Some message shows the A1 alarm raised (thick line and label) once the failure is found.
    let alarmed = msgs.iter().any(|m| {
        entity(m, "estimate").is_some_and(|e| {
            e["texts"]
                .as_array()
                .unwrap()
                .iter()
                .any(|t| t["text"] == "A1 alarm")
                && e["lines"][0]["thickness"].as_f64() == Some(12.0)
        })
    });
    assert!(alarmed, "no scene message shows the A1 alarm");

    // A replay of the recording: no true body, the estimate and the sensors; still valid.
    let rep = dir.join("replay");
    let st = Command::new(env!("CARGO_BIN_EXE_reach"))
        .args(["replay", "--quiet"])
        .arg(&run)
        .arg("--out")
        .arg(&rep)
        .status()
        .unwrap();
    assert!(st.success());
    let msgs = validate_all(&rep.join("run.mcap"));
    let last = msgs.last().unwrap();
    assert!(entity(last, "body").is_none());
    assert!(entity(last, "estimate").is_some() && entity(last, "sensors").is_some());
    // The replay has the fish frame too: it comes from the estimate, not the truth.
    let frames = check_frames(&rep.join("run.mcap"), &msgs);
    assert_eq!(frames.children, vec![FISH_FRAME_ID.to_string()]);
}

/// The shipped layout names the 3D topic, frames and message paths that exist in the schemas
/// and the recording, and its camera follows the fish from above.
#[test]
fn layout_names_existing_topics_and_fields() {
    let layout = layout();
    let panels = layout["configById"].as_object().unwrap();
    assert!(panels.keys().any(|k| k.starts_with("3D!")));
    assert_eq!(panels.keys().filter(|k| k.starts_with("Plot!")).count(), 2);
    let three_d = three_d(&layout);
    assert!(three_d["topics"][TOPIC_BODY]["visible"].as_bool().unwrap());
    for topic in three_d["topics"].as_object().unwrap().keys() {
        assert!(
            TOPICS.contains(&topic.as_str()),
            "3D panel: no topic {topic}"
        );
    }
    // The camera follows the fish frame's position (the view keeps world's orientation), seen
    // from straight above, orthographic.
    assert_eq!(three_d["followTf"], FISH_FRAME_ID);
    assert_eq!(three_d["followMode"], "follow-position");
    let camera = &three_d["cameraState"];
    assert_eq!(camera["perspective"].as_bool(), Some(false));
    assert_eq!(camera["phi"].as_f64(), Some(0.0));
    assert_eq!(camera["targetOffset"], serde_json::json!([0, 0, 0]));
    // Frames named are the recording's; the axes and labels of both are hidden (fish's sit on
    // the body, world's at the origin, which the fish swims over).
    let frames = [BODY_FRAME_ID, FISH_FRAME_ID];
    let transforms = three_d["transforms"].as_object().unwrap();
    for (key, cfg) in transforms {
        let frame = key
            .strip_prefix("frame:")
            .unwrap_or_else(|| panic!("{key}"));
        assert!(frames.contains(&frame), "3D panel: no frame {frame}");
        assert_eq!(cfg["visible"].as_bool(), Some(false), "{key}");
    }
    for frame in frames {
        assert!(
            transforms.contains_key(&format!("frame:{frame}")),
            "{frame}"
        );
    }
    for (id, layer) in three_d["layers"].as_object().unwrap() {
        if let Some(frame) = layer["frameId"].as_str() {
            assert!(frames.contains(&frame), "layer {id}: no frame {frame}");
        }
    }
    let mut n = 0;
    for (_, cfg) in panels.iter().filter(|(k, _)| k.starts_with("Plot!")) {
        for path in cfg["paths"].as_array().unwrap() {
            let v = path["value"].as_str().unwrap();
            let (topic, field) = v.split_once('.').unwrap();
            let field = field.split('[').next().unwrap();
            let (_, schema) =
                schema_for(topic, &[]).unwrap_or_else(|| panic!("{v}: no topic {topic}"));
            assert!(
                schema["properties"].get(field).is_some(),
                "{v}: no field {field}"
            );
            n += 1;
        }
    }
    assert!(n >= 13, "{n} plotted paths");
    // Every panel the layout tree names is configured.
    fn leaves(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::String(s) => out.push(s.clone()),
            Value::Object(o) => {
                for k in ["first", "second"] {
                    if let Some(c) = o.get(k) {
                        leaves(c, out);
                    }
                }
            }
            _ => {}
        }
    }
    let mut ids = Vec::new();
    leaves(&layout["layout"], &mut ids);
    assert_eq!(ids.len(), 3);
    for id in ids {
        assert!(panels.contains_key(&id), "{id}");
    }
}

/// The map layout (docs/foxglove/reach-map-layout.json, for a recording with a `[log]
/// gps_origin`) is the shipped layout with a Map panel added: every other panel is configured
/// as there (so the checks above hold for it too), and the Map panel follows and colours the
/// two fix topics the recorder writes, no other.
#[test]
fn the_map_layout_is_the_shipped_one_with_the_fix_topics_on_a_map() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/foxglove/reach-map-layout.json");
    let map: Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    let base = layout();
    let panels = map["configById"].as_object().unwrap();
    for (id, cfg) in base["configById"].as_object().unwrap() {
        assert_eq!(panels.get(id), Some(cfg), "panel {id}");
    }
    let extra: Vec<&String> = panels
        .keys()
        .filter(|k| !base["configById"].as_object().unwrap().contains_key(*k))
        .collect();
    assert_eq!(extra, ["map!fixes"]);
    let m = &panels["map!fixes"];
    use reach_cli::output::mcap_out::{TOPIC_FIX_ESTIMATE, TOPIC_FIX_GPS};
    assert_eq!(m["followTopic"], TOPIC_FIX_ESTIMATE);
    let coloured: Vec<&String> = m["topicColors"].as_object().unwrap().keys().collect();
    assert_eq!(coloured, [TOPIC_FIX_ESTIMATE, TOPIC_FIX_GPS]);
    // Every panel of the configuration is placed in the mosaic, once.
    fn leaves<'a>(n: &'a Value, out: &mut Vec<&'a str>) {
        match n {
            Value::String(s) => out.push(s),
            Value::Object(o) => {
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            _ => panic!("not a mosaic node: {n}"),
        }
    }
    let mut placed = Vec::new();
    leaves(&map["layout"], &mut placed);
    placed.sort_unstable();
    let mut ids: Vec<&str> = panels.keys().map(String::as_str).collect();
    ids.sort_unstable();
    assert_eq!(placed, ids);
}
