//! Cross-check: a recording reads back with the official `mcap` Python reader
//! (`tests/python/read_mcap.py`). Requires `python3` with `pip install mcap`; the test fails,
//! rather than skips, when either is missing, because CI installs them.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;
use std::process::Command;

use reach_cli::output::mcap_out::{McapRecorder, TOPICS};

#[test]
fn recording_reads_back_with_the_python_mcap_reader() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("output_mcap_python");
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");

    let names = vec!["bend_1".to_string(), "imu_3_ax".to_string()];
    let mut rec = McapRecorder::create(&path, &names).unwrap();
    rec.metadata(
        "scenario",
        BTreeMap::from([
            ("scenario_toml".to_string(), "[run]\nseed = 1\n".to_string()),
            ("version".to_string(), "0.1.0".to_string()),
        ]),
    );
    for k in 0..2000 {
        let t = 0.001 * k as f64;
        let h = [1.0, if t > 1.0 { 0.0 } else { 1.0 }];
        rec.health(t, &[0.99, 0.5], &[0.01, 0.02], Some(&h))
            .unwrap();
        rec.nis(t, Some(1.5), 2, None, Some(1.1), Some(3.0), "consistent")
            .unwrap();
        rec.measurements(t, &names, &[Some(0.1 * t), None]).unwrap();
        rec.state(t, t, 0.0, 0.0, t - 0.1, 0.0, &[0.1, 0.2], &[0.0, 0.0], &h)
            .unwrap();
        let nodes: Vec<[f64; 2]> = (0..21)
            .map(|i| [t + 0.01 * i as f64, 0.01 * (t + i as f64).sin()])
            .collect();
        rec.body(t, &nodes).unwrap();
    }
    rec.alarm(1.2, 2, "raised", 0.9).unwrap();
    rec.finish().unwrap();

    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/read_mcap.py");
    let mut cmd = Command::new("python3");
    cmd.arg(&script).arg(&path).args(["--metadata", "scenario"]);
    for topic in TOPICS {
        cmd.args(["--topic", topic]);
    }
    let output = cmd.output().unwrap_or_else(|e| {
        panic!("cannot run python3 (CI must install it, with `pip install mcap`): {e}")
    });
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "{} failed ({}); is the `mcap` module installed (`pip install mcap`)?\nstdout:\n{stdout}\nstderr:\n{stderr}",
        script.display(),
        output.status
    );
    for (topic, count) in [
        ("/reach/health", 2000),
        ("/reach/nis", 2000),
        ("/reach/measurements", 2000),
        ("/reach/alarms", 1),
        ("/assrsim/state", 2000),
        ("/assrsim/body", 2000),
        ("/reach/frame", 2000),
    ] {
        assert!(
            stdout.lines().any(|l| l == format!("{topic}\t{count}")),
            "python reader did not count {count} messages on {topic}:\n{stdout}"
        );
    }
    assert!(stdout.contains("metadata\tscenario"), "{stdout}");
}
