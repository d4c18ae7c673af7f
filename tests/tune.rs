//! End-to-end tests of `reach tune` (issue item 6): the tuned scenario file, its
//! reproducibility, R tuning and the consistency target.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use reach_cli::run::{self, RunOptions};
use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};

fn reach() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reach"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("tune-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The embedded default scenario shortened to 2 s.
fn short_scenario() -> String {
    assert!(DEFAULT_SCENARIO.contains("duration = 10.0"));
    DEFAULT_SCENARIO.replace("duration = 10.0", "duration = 2.0")
}

fn run_tune(dir: &Path, scenario: &str, extra: &[&str]) -> (Output, PathBuf, PathBuf) {
    let config = dir.join("scenario.toml");
    std::fs::write(&config, scenario).unwrap();
    let (tuned, report) = (dir.join("T.toml"), dir.join("R.json"));
    let out = reach()
        .arg("tune")
        .arg("--config")
        .arg(&config)
        .args(extra)
        .arg("--out")
        .arg(&tuned)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    (out, tuned, report)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn report_json(path: &Path) -> (String, serde_json::Value) {
    let text = std::fs::read_to_string(path).unwrap();
    let value = serde_json::from_str(&text).unwrap();
    (text, value)
}

/// `report.after[key]` read exactly: serde_json's default float parser may be one ulp off, so
/// the number's text (the report is pretty-printed, `after` before `tried`) is parsed by `str`.
fn after_exact(text: &str, value: &serde_json::Value, key: &str) -> f64 {
    let from = text.find("\"after\"").expect("an `after` object");
    let needle = format!("\"{key}\":");
    let at = from + text[from..].find(&needle).expect("the key in `after`") + needle.len();
    let number: String = text[at..]
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-' | '+'))
        .collect();
    let x: f64 = number.parse().unwrap();
    let approx = value["after"][key].as_f64().unwrap();
    assert!(
        (x - approx).abs() <= 1e-15 * x.abs().max(1.0),
        "{x} vs {approx}"
    );
    x
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-12 * b.abs(),
        "{what}: {a} differs from {b}"
    );
}

/// Q only: the tuned file resolves, its five process-noise sds are the original's times
/// sqrt(after.q_scale), and running it reproduces the reported consistent fraction exactly.
/// Three steps, so that the chosen Q scale is not 1 (the first bisection point is).
/// The scenario's process-noise sds are set 100x below the default's (Q x 1e-4), so that the
/// search must move Q on every seed: the bisection's first point is the scenario's own Q, which
/// the default's Q would often win (the search kept Q x 1 on four of five fresh seeds), while
/// a Q this small leaves the filter overconfident on every seed (Q x 1000 won on all nine
/// seeds tried).
#[test]
fn tuned_file_carries_the_scaled_q_and_reproduces_the_fraction() {
    let dir = scratch("q");
    let text = short_scenario()
        .replace("q_position_sd = 1e-5 ", "q_position_sd = 1e-7 ")
        .replace("q_rate_sd = 0.001 ", "q_rate_sd = 1e-5 ")
        .replace("q_health_sd = 0.03 ", "q_health_sd = 3e-4 ");
    assert_eq!(text.matches("e-7 ").count(), 1, "{text}");
    assert_eq!(text.matches("= 1e-5 ").count(), 1, "{text}");
    assert_eq!(text.matches("= 3e-4 ").count(), 1, "{text}");
    let (out, tuned, report) = run_tune(&dir, &text, &["--iterations", "3", "--target", "0.01"]);
    assert!(out.status.success(), "tune failed: {}", stderr(&out));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("before") && table.contains("after"),
        "{table}"
    );

    let (json_text, json) = report_json(&report);
    let q_scale = after_exact(&json_text, &json, "q_scale");
    assert_eq!(json["after"]["r_scale"].as_f64(), Some(1.0));
    assert!(
        q_scale != 1.0,
        "the search should move Q off the original: {json_text}"
    );

    let tuned_text = std::fs::read_to_string(&tuned).unwrap();
    assert!(
        tuned_text.starts_with('#') && tuned_text.contains("reach tune"),
        "{tuned_text}"
    );
    let original = Scenario::from_toml(&text, "original").unwrap();
    let t = Scenario::from_path(&tuned).unwrap();
    let k = q_scale.sqrt();
    let (a, b) = (&original.filter, &t.filter);
    close(b.q_position_sd, a.q_position_sd * k, "q_position_sd");
    close(b.q_rate_sd, a.q_rate_sd * k, "q_rate_sd");
    close(b.q_angle_sd, a.q_angle_sd * k, "q_angle_sd");
    close(
        b.q_angular_rate_sd,
        a.q_angular_rate_sd * k,
        "q_angular_rate_sd",
    );
    close(b.q_health_sd, a.q_health_sd * k, "q_health_sd");
    assert_eq!(t.filter_covariance, original.filter_covariance);
    assert_eq!(t.duration, 2.0);

    let rec = run::run(&t, &RunOptions::default()).unwrap();
    let fraction = rec.metrics.unwrap().consistency_fraction;
    assert_eq!(
        fraction,
        after_exact(&json_text, &json, "consistency_fraction")
    );
}

/// With --tune-r the tuned file lists every physical sensor with the tuned R. The scenario's
/// filter R is set 50x the true noise so that the search moves R off the original (and off
/// the true noise: the tuned R is 5x it).
#[test]
fn tune_r_writes_the_scaled_filter_covariance() {
    let dir = scratch("r");
    let text = short_scenario().replace(
        "actuators = [1, 2, 3, 4, 5]\n",
        "actuators = [1, 2, 3, 4, 5]\nfilter_covariance = [0.05]\n",
    );
    let (out, tuned, report) = run_tune(
        &dir,
        &text,
        &["--tune-r", "--iterations", "3", "--target", "0.01"],
    );
    assert!(out.status.success(), "tune failed: {}", stderr(&out));
    let (json_text, json) = report_json(&report);
    let r_scale = after_exact(&json_text, &json, "r_scale");
    assert!(
        r_scale != 1.0,
        "the search should move R off the original: {json_text}"
    );

    let original = Scenario::from_toml(&text, "original").unwrap();
    assert_eq!(original.filter_covariance, vec![vec![0.05]; 5]);
    let t = Scenario::from_path(&tuned).unwrap();
    assert_eq!(t.sensors, original.sensors, "the true sensor noise is kept");
    assert_eq!(t.filter_covariance.len(), original.filter_covariance.len());
    for (i, (rt, ro)) in t
        .filter_covariance
        .iter()
        .zip(&original.filter_covariance)
        .enumerate()
    {
        assert_eq!(rt.len(), ro.len());
        for (x, y) in rt.iter().zip(ro) {
            close(*x, y * r_scale, &format!("sensor {i} filter_covariance"));
        }
    }
    assert_ne!(t.filter_covariance[0], t.sensors[0].covariance);
    let table: toml::Table = std::fs::read_to_string(&tuned).unwrap().parse().unwrap();
    let sensors = table["sensors"].as_array().unwrap();
    assert_eq!(
        sensors.len(),
        5,
        "one [[sensors]] entry per physical sensor"
    );

    let rec = run::run(&t, &RunOptions::default()).unwrap();
    assert_eq!(
        rec.metrics.unwrap().consistency_fraction,
        after_exact(&json_text, &json, "consistency_fraction")
    );
}

/// A target above 1 is bad input (exit 2, naming --target); so are zero iterations.
/// An unreachable target exits 1 saying so, and the tuned file is still written and resolves.
/// Unreachable: a 1 s run whose filter R is 100x the true noise, so every windowed NIS lies
/// below its lower bound (conservative) and the fraction is 0 at the one point tried. (A
/// window longer than the run does not do it: a partly filled window is tested against the
/// bounds for its count, and that run scores 100 %.)
#[test]
fn the_target_is_checked_and_enforced() {
    let dir = scratch("target");
    let text = short_scenario();
    let (out, tuned, _) = run_tune(&dir, &text, &["--iterations", "1", "--target", "1.01"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--target"), "{}", stderr(&out));
    assert!(!tuned.exists());
    let (out, _, _) = run_tune(&dir, &text, &["--iterations", "0"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--iterations"), "{}", stderr(&out));

    let text = DEFAULT_SCENARIO
        .replace("duration = 10.0", "duration = 1.0")
        .replace(
            "actuators = [1, 2, 3, 4, 5]\n",
            "actuators = [1, 2, 3, 4, 5]\nfilter_covariance = [0.1]\n",
        );
    let (out, tuned, report) = run_tune(&dir, &text, &["--iterations", "1", "--target", "1.0"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("target 100 % was not reached") && err.contains("best 0 %"),
        "{err}"
    );
    assert!(err.contains("T.toml"), "{err}");
    let t = Scenario::from_path(&tuned).unwrap();
    assert_eq!((t.duration, t.filter_covariance[0][0]), (1.0, 0.1));
    let (_, json) = report_json(&report);
    assert_eq!(json["target_reached"], serde_json::Value::Bool(false));
    assert_eq!(json["after"]["consistency_fraction"].as_f64(), Some(0.0));

    // Without --target the target is 1 - alpha of [consistency] (alpha = 0.05).
    let (out, _, _) = run_tune(&dir, &text, &["--iterations", "1"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("target 95 % was not reached"), "{err}");
}

/// A target the consistent fraction cannot meaningfully be held to is bad input before any
/// run: 0 (and -0) is reached by every run, so the exit status would say nothing; below 0,
/// above 1 and NaN are no fraction. Each exits 2 naming --target and the range, and writes
/// nothing.
#[test]
fn a_target_outside_zero_to_one_is_refused_before_any_run() {
    let dir = scratch("target-range");
    let text = short_scenario();
    for bad in ["0", "-0", "-0.5", "1.5", "NaN", "inf", "-inf"] {
        let (out, tuned, report) = run_tune(
            &dir,
            &text,
            &["--iterations", "1", &format!("--target={bad}")],
        );
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "--target {bad}: {err}");
        assert!(
            err.contains("--target") && err.contains("(0, 1]"),
            "--target {bad}: {err}"
        );
        assert!(!err.contains("panicked"), "--target {bad}: {err}");
        assert!(
            !tuned.exists() && !report.exists(),
            "--target {bad} wrote output"
        );
    }
}

/// `--blocks`: the joint search keeps only changes that raise the consistent fraction without a
/// worse rating, its tuned file carries the block factors and reproduces the reported
/// fraction; `--derive --iterations 0` writes the derived noise (bend sensors: their model
/// error is zero, so R stays the sensors' noise, and the rates' Q grows from the defaults).
#[test]
fn block_search_and_derived_noise() {
    let dir = scratch("blocks");
    let text = short_scenario();
    let (out, tuned, report) = run_tune(
        &dir,
        &text,
        &["--blocks", "--iterations", "1", "--target", "0.01"],
    );
    assert!(out.status.success(), "tune failed: {}", stderr(&out));
    let (json_text, json) = report_json(&report);
    let before = json["before"]["consistency_fraction"].as_f64().unwrap();
    let after = after_exact(&json_text, &json, "consistency_fraction");
    assert!(after >= before, "{json_text}");
    let rank = |r: &str| {
        ["excellent", "good", "acceptable", "poor"]
            .iter()
            .position(|x| *x == r)
    };
    assert!(
        rank(json["after"]["rating"].as_str().unwrap())
            <= rank(json["before"]["rating"].as_str().unwrap()),
        "{json_text}"
    );
    // One sweep: 4 blocks, each tried up and down at most.
    let tried = json["tried"].as_array().unwrap().len();
    assert!((2..=9).contains(&tried), "{tried} points tried");
    let t = Scenario::from_path(&tuned).unwrap();
    let rec = run::run(&t, &RunOptions::default()).unwrap();
    assert_eq!(rec.metrics.unwrap().consistency_fraction, after);

    let dir = scratch("derive");
    let (out, tuned, report) = run_tune(
        &dir,
        &text,
        &["--derive", "--iterations", "0", "--target", "0.01"],
    );
    assert!(out.status.success(), "tune failed: {}", stderr(&out));
    let (_, json) = report_json(&report);
    let d = &json["derived"];
    assert_eq!(d["window_s"][0].as_f64(), Some(0.5));
    assert_eq!(d["window_s"][1].as_f64(), Some(2.0));
    let t = Scenario::from_path(&tuned).unwrap();
    let original = Scenario::from_toml(&text, "original").unwrap();
    assert_eq!(t.filter_covariance, vec![vec![0.001]; 5]);
    close(
        t.filter.q_rate_sd,
        d["q_rate_sd"].as_f64().unwrap(),
        "q_rate_sd",
    );
    assert!(
        t.filter.q_rate_sd > original.filter.q_rate_sd,
        "{}",
        t.filter.q_rate_sd
    );
    assert_eq!(t.filter.q_health_sd, original.filter.q_health_sd);
}
