//! The Foxglove scene of `run.mcap` (issue 15): every `/assrsim/body` message of a simulated run
//! and of a replay validates against the official `foxglove.SceneUpdate` JSON schema (vendored
//! from `@foxglove/schemas`, src/output/foxglove/README.md), shows the true and the estimated
//! body and the sensors, and colours each actuator by its estimated health; the shipped layout
//! (docs/foxglove/reach-layout.json) names only topics and fields the recording has.

use std::path::{Path, PathBuf};
use std::process::Command;

use reach_cli::output::mcap_out::{TOPIC_BODY, health_colour, schema_for};
use serde_json::Value;

use crate::json_schema;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("scene-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn official_schema() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/output/foxglove/SceneUpdate.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Every message of `topic` as JSON.
fn messages(path: &Path, topic: &str) -> Vec<Value> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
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
}

/// The shipped layout names the 3D topic and message paths that exist in the schemas.
#[test]
fn layout_names_existing_topics_and_fields() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/foxglove/reach-layout.json");
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    let panels = layout["configById"].as_object().unwrap();
    assert!(panels.keys().any(|k| k.starts_with("3D!")));
    assert_eq!(panels.keys().filter(|k| k.starts_with("Plot!")).count(), 2);
    let three_d = panels.iter().find(|(k, _)| k.starts_with("3D!")).unwrap().1;
    assert!(three_d["topics"][TOPIC_BODY]["visible"].as_bool().unwrap());
    // The world frame's axes and label sit at the origin, over the fish: hidden.
    assert_eq!(
        three_d["transforms"]["frame:world"]["visible"].as_bool(),
        Some(false)
    );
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
