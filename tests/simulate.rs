//! End-to-end tests of `reach simulate` (issue: reach simulate).

use std::path::{Path, PathBuf};
use std::process::Command;

use reach_cli::run::{self, RunOptions};
use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};

fn reach() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reach"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("e2e-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn header(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().next().unwrap_or_default().to_string()
}

fn numbered(prefix: &str, n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("{prefix}_{i}")).collect()
}

/// The product's main job: the embedded default finds A1's failure, rated excellent.
#[test]
fn default_scenario_finds_a1_failure_excellently() {
    let out = scratch("default");
    let status = reach()
        .args(["simulate", "--quiet", "--plot", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rise = summary["rise_time_s"].as_f64().expect("A1 is found");
    let rms = summary["rms"].as_f64().unwrap();
    assert!(rise < 1.0, "rise time {rise} s");
    assert!(rms < 0.15, "RMS {rms}");
    assert_eq!(summary["rating"], "excellent");
    for f in [
        "truth.csv",
        "measurements.csv",
        "estimate.csv",
        "metrics.csv",
        "run.mcap",
        "health.svg",
        "nis.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    check_run_mcap(&out.join("run.mcap"), 1001);
    summary_follows_from_the_csv_files(&out, &summary);
    // No temporary files are left behind.
    for entry in std::fs::read_dir(&out).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().to_string();
        assert!(!name.contains(".tmp"), "leftover temporary file {name}");
    }
}

/// The end-of-run report gives each actuator's final estimate with the filter's posterior sd
/// (those of estimate.csv's last row), and warns, with the count of summary.json, exactly when
/// the filter diverged and recovered: the GPS-only fixture with its filter model at the fish's
/// own material damping (not the positions-only default's larger one) recovers late in
/// the run, a fact of this deterministic scenario; the default never.
#[test]
fn the_report_gives_each_estimate_its_sd_and_warns_of_recoveries() {
    let gps = scratch("report-gps-scenario").join("gps.toml");
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/gps-linear.toml");
    std::fs::write(
        &gps,
        std::fs::read_to_string(fixture).unwrap() + "\n[filter_model]\nstructural_damping = 1e-4\n",
    )
    .unwrap();
    for (name, config) in [("default", None), ("gps", Some(&gps))] {
        let out = scratch(&format!("report-{name}"));
        let mut cmd = reach();
        cmd.args(["simulate", "--out"]).arg(&out);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let n = summary["recoveries"].as_u64().unwrap();
        let warned = e
            .lines()
            .filter(|l| l.contains("warning: the filter diverged and recovered"))
            .collect::<Vec<_>>();
        match n {
            0 => assert!(warned.is_empty(), "{name}: {e}"),
            _ => assert!(
                warned.len() == 1
                    && warned[0].contains(&format!("recovered {n} time"))
                    && warned[0].contains("in 1000 steps"),
                "{name}: {n} recoveries but {e}"
            ),
        }
        assert_eq!(n > 0, name == "gps", "{name}: {n} recoveries");
        let (head, rows) = table(&out.join("estimate.csv"));
        let last = rows.last().unwrap();
        for k in 1..=5 {
            let cell = |c: &str| -> f64 {
                let i = head.iter().position(|h| *h == format!("{c}_{k}")).unwrap();
                last[i].parse().unwrap()
            };
            let want = format!(
                "  A{k}: true {}, estimated {:.3} ± {:.3}",
                if k == 1 { "0.00" } else { "1.00" },
                cell("health_hat"),
                cell("health_sd")
            );
            assert!(e.lines().any(|l| l == want), "{name}: no {want:?} in {e}");
        }
    }
}

/// Reads a CSV file as a header and rows of cells.
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect());
    (lines.next().unwrap(), lines.collect())
}

/// The summary's figures recomputed from `estimate.csv` and `truth.csv` by the definitions
/// of the specification (`estimator.md`: RMS over the last 100 steps and all actuators, rise
/// and settling times of the 0.1 band, the windowed NIS mean over N = 50 updates and its
/// two-sided chi-square bounds at alpha = 0.05, the consistent fraction), sharing no code
/// with `reach::metrics` or `reach_filter::Consistency`. The bounds after warm-up (dof =
/// 50 x 5 bend rows = 250) are SciPy's: `chi2.ppf(0.025, 250) / 50`, `chi2.ppf(0.975, 250) / 50`.
fn summary_follows_from_the_csv_files(out: &Path, summary: &serde_json::Value) {
    let (eh, est) = table(&out.join("estimate.csv"));
    let (th, truth) = table(&out.join("truth.csv"));
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap();
    let num = |s: &str| s.parse::<f64>().unwrap();
    assert_eq!(est.len(), truth.len());
    let err: Vec<[f64; 5]> = est
        .iter()
        .zip(&truth)
        .map(|(e, t)| {
            assert_eq!(num(&e[0]), num(&t[0]), "the files share their time column");
            std::array::from_fn(|i| {
                num(&e[col(&eh, &format!("health_hat_{}", i + 1))])
                    - num(&t[col(&th, &format!("health_{}", i + 1))])
            })
        })
        .collect();
    let last: Vec<f64> = err[err.len() - 100..].iter().flatten().copied().collect();
    let rms = (last.iter().map(|e| e * e).sum::<f64>() / last.len() as f64).sqrt();
    let close = |a: f64, b: &serde_json::Value| (a - b.as_f64().unwrap()).abs() < 1e-12;
    assert!(close(rms, &summary["rms"]), "rms {rms}: {}", summary["rms"]);
    // A1 fails at t = 1 s: rise is the first sample in the band, settling the one after the
    // last sample outside it.
    let t: Vec<f64> = est.iter().map(|r| num(&r[0])).collect();
    let kc = t.iter().position(|&x| x >= 1.0 - 1e-9).unwrap();
    let inside = |k: usize| err[k][0].abs() <= 0.1;
    let rise = t[(kc..t.len()).find(|&k| inside(k)).unwrap()] - 1.0;
    let settle = t[(kc..t.len()).rev().find(|&k| !inside(k)).unwrap() + 1] - 1.0;
    assert!(close(rise, &summary["rise_time_s"]), "rise {rise}");
    assert!(
        close(settle, &summary["settling_time_s"]),
        "settling {settle}"
    );
    let (b_l, b_u) = (208.09779814500047 / 50.0, 295.6886281787862 / 50.0);
    let (mut nis, mut consistent) = (Vec::new(), 0);
    for r in est.iter().filter(|r| !r[col(&eh, "nis")].is_empty()) {
        nis.push(num(&r[col(&eh, "nis")]));
        assert_eq!(r[col(&eh, "nis_dof")], "5");
        let window = &nis[nis.len().saturating_sub(50)..];
        let mean = window.iter().sum::<f64>() / window.len() as f64;
        let got = num(&r[col(&eh, "nis_window_mean")]);
        assert!((got - mean).abs() <= 1e-12 * mean, "{got} against {mean}");
        let verdict = &r[col(&eh, "verdict")];
        if window.len() == 50 {
            let (lo, hi) = (
                num(&r[col(&eh, "nis_lower")]),
                num(&r[col(&eh, "nis_upper")]),
            );
            assert!((lo / b_l - 1.0).abs() < 1e-9 && (hi / b_u - 1.0).abs() < 1e-9);
            let want = if mean <= b_l {
                "conservative"
            } else if mean >= b_u {
                "biased"
            } else {
                "consistent"
            };
            assert_eq!(verdict, want, "at t = {}", r[0]);
        }
        consistent += usize::from(verdict == "consistent");
    }
    assert_eq!(nis.len(), 1000);
    let fraction = consistent as f64 / nis.len() as f64;
    assert!(
        close(fraction, &summary["consistency_fraction"]),
        "{fraction}"
    );
}

/// Column headers exactly as docs/design/formats.md gives them.
#[test]
fn output_headers_follow_the_formats_note() {
    let out = scratch("headers");
    let cfg = out.join("s.toml");
    std::fs::write(
        &cfg,
        "[run]\nduration = 0.5\nseed = 3\n[[sensors]]\nkind = \"gps\"\n[[sensors]]\nkind = \"imu\"\nactuators = [3]\n[[sensors]]\nkind = \"bend\"\nactuators = [2]\nrate = 50.0\n",
    )
    .unwrap();
    let status = reach()
        .args(["simulate", "--quiet", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let n = 5;
    let mut truth = vec![
        "t", "head_x", "head_y", "heading", "com_x", "com_y", "com_vx", "com_vy",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    truth.extend(numbered("bend", n));
    truth.extend(numbered("u", n));
    truth.extend(numbered("health", n));
    assert_eq!(header(&out.join("truth.csv")), truth.join(","));
    assert_eq!(
        header(&out.join("measurements.csv")),
        "t,gps_x,gps_y,imu_3_ax,imu_3_ay,imu_3_wz,bend_2"
    );
    let mut est = vec!["t".to_string()];
    est.extend(numbered("health_hat", n));
    est.extend(numbered("health_sd", n));
    est.extend(
        [
            "nis",
            "nis_dof",
            "nis_window_mean",
            "nis_lower",
            "nis_upper",
            "verdict",
        ]
        .map(String::from),
    );
    assert_eq!(header(&out.join("estimate.csv")), est.join(","));
    assert_eq!(
        header(&out.join("metrics.csv")),
        "actuator,true_health_final,rise_time_s,settling_time_s,rms"
    );
    // The 50 Hz bend sensor has a sample every other 100 Hz step: empty cells in between.
    let text = std::fs::read_to_string(out.join("measurements.csv")).unwrap();
    let bend: Vec<bool> = text
        .lines()
        .skip(2)
        .map(|l| !l.rsplit(',').next().unwrap().is_empty())
        .collect();
    assert!(bend.len() >= 40);
    let sampled = bend.iter().filter(|&&b| b).count();
    assert_eq!(
        sampled * 2,
        bend.len(),
        "50 Hz of 100 Hz steps: {sampled} of {}",
        bend.len()
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "rating",
        "rise_time_s",
        "settling_time_s",
        "rms",
        "consistency_fraction",
        "seed",
        "version",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
}

/// `summary.json`'s `final_health_walk_sd` is the configured `q_health_sd` with the fixed walk,
/// and with `[health_noise] adaptive` the law's end point, inside its bounds: on the default's
/// A1 failure the walk of the failed actuator, which then sits near 0 and is corrected little,
/// ends below the others' (seeds 5 and 7-14 measured: A1 at the floor 0.001 on all nine, the
/// others at 0.007-0.025).
#[test]
fn the_summary_states_the_health_walk_the_run_ended_on() {
    let adaptive = scratch("walk-scenario").join("adaptive.toml");
    let text = reach_cli::scenario::DEFAULT_SCENARIO;
    let off = "[health_noise]\nadaptive = false\n";
    assert_eq!(text.matches(off).count(), 1);
    std::fs::write(
        &adaptive,
        text.replace(off, "[health_noise]\nadaptive = true\n"),
    )
    .unwrap();
    for (name, config) in [("fixed", None), ("adaptive", Some(&adaptive))] {
        let out = scratch(&format!("walk-{name}"));
        let mut cmd = reach();
        cmd.args(["simulate", "--quiet", "--seed", "6", "--out"])
            .arg(&out);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        assert!(cmd.status().unwrap().success());
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let sd: Vec<f64> = summary["final_health_walk_sd"]
            .as_array()
            .unwrap_or_else(|| panic!("{name}: no final_health_walk_sd"))
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(sd.len(), 5, "{name}");
        if config.is_none() {
            assert!(sd.iter().all(|&v| (v - 0.03).abs() < 1e-15), "{sd:?}");
        } else {
            assert!(sd.iter().all(|&v| (1e-3..=0.1).contains(&v)), "{sd:?}");
            assert!(sd[1..].iter().all(|&v| sd[0] < v), "{sd:?}");
        }
    }
}

/// The same scenario and seed give byte-identical files, every one of them (the CSV files,
/// `summary.json`, `run.mcap` and the figures), also with the sigma points propagated one at a
/// time instead of in SIMD lanes (`[filter] batch_sigma_points = false`). The wall-clock
/// figures are `timing.json`'s, written only with `--timing`, which then holds the real-time
/// factor and the filter's stage budget.
#[test]
fn same_seed_gives_identical_files() {
    let cfg_text = "[run]\nduration = 1.5\nseed = 11\n[[sensors]]\nkind = \"imu\"\nactuators = [1, 4]\n[[sensors]]\nkind = \"bend\"\nactuators = [1, 2, 3, 4, 5]\n";
    // `reach simulate --quiet EXTRA --config CFG --out OUT`, which must succeed.
    let simulate = |cfg: &Path, out: &Path, extra: &[&str]| {
        let status = reach()
            .args(["simulate", "--quiet"])
            .args(extra)
            .arg("--config")
            .arg(cfg)
            .arg("--out")
            .arg(out)
            .status()
            .unwrap();
        assert!(status.success(), "{cfg:?} {extra:?}");
    };
    // One scenario file for the runs compared to the byte: its path is in summary.json.
    let configs = scratch("det-configs");
    let same = configs.join("s.toml");
    std::fs::write(&same, cfg_text).unwrap();
    let unbatched = configs.join("unbatched.toml");
    std::fs::write(
        &unbatched,
        format!("{cfg_text}[filter]\nbatch_sigma_points = false\n"),
    )
    .unwrap();
    let mut dirs = Vec::new();
    for i in 0..3 {
        let cfg = if i == 2 { &unbatched } else { &same };
        let out = scratch(&format!("det{i}"));
        simulate(cfg, &out, &["--plot"]);
        dirs.push(out);
    }
    let names = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let files = names(&dirs[0]);
    assert_eq!(
        files,
        [
            "alarms.csv",
            "estimate.csv",
            "health.svg",
            "measurements.csv",
            "metrics.csv",
            "nis.svg",
            "run.mcap",
            "summary.json",
            "truth.csv"
        ]
    );
    for d in &dirs[1..] {
        assert_eq!(names(d), files);
    }
    for f in &files {
        let a = std::fs::read(dirs[0].join(f)).unwrap();
        let b = std::fs::read(dirs[1].join(f)).unwrap();
        assert!(
            a == b,
            "{f} differs between two runs of the same scenario and seed"
        );
        let c = std::fs::read(dirs[2].join(f)).unwrap();
        // Only the scenario (its path and hash in summary.json, its text in run.mcap's
        // metadata) may tell the unbatched run apart.
        if f != "summary.json" && f != "run.mcap" {
            assert!(a == c, "{f} differs without batched sigma points");
        }
    }
    // --timing adds timing.json, and summary.json stays as it was.
    let cfg = &same;
    let out = scratch("det-timing");
    simulate(cfg, &out, &["--plot", "--timing"]);
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        std::fs::read(dirs[0].join("summary.json")).unwrap()
    );
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    let keys: Vec<&String> = timing.as_object().unwrap().keys().collect();
    assert_eq!(
        keys,
        ["filter_stages_s", "filter_time_s", "rtf", "wall_time_s"]
    );
    let filter = timing["filter_time_s"].as_f64().unwrap();
    assert!(filter > 0.0 && filter <= timing["wall_time_s"].as_f64().unwrap());
    assert!((timing["rtf"].as_f64().unwrap() - 1.5 / filter).abs() < 1e-9 * (1.5 / filter));
    assert_eq!(timing["filter_stages_s"]["updates"], 150);
    // A run without --timing into that directory removes the timing.json it would contradict.
    simulate(cfg, &out, &[]);
    assert!(!out.join("timing.json").exists());
    // A different seed changes the noise.
    let out = scratch("det-other");
    let cfg = out.join("s.toml");
    std::fs::write(&cfg, cfg_text.replace("seed = 11", "seed = 12")).unwrap();
    simulate(&cfg, &out, &[]);
    assert_ne!(
        std::fs::read(dirs[0].join("measurements.csv")).unwrap(),
        std::fs::read(out.join("measurements.csv")).unwrap()
    );
}

/// Invalid scenarios exit with status 2 and name the field (and the file).
#[test]
fn invalid_scenarios_exit_2_naming_the_field() {
    let out = scratch("invalid");
    let cases = [
        ("unknown-key.toml", "[run]\nduraton = 3.0\n", "duraton"),
        (
            "negative-duration.toml",
            "[run]\nduration = -2.0\n",
            "run.duration",
        ),
        (
            "missing-actuator.toml",
            "[[sensors]]\nkind = \"bend\"\nactuators = [2, 7]\n",
            "sensors[0].actuators",
        ),
        (
            "alpha.toml",
            "[consistency]\nalpha = 1.0\n",
            "consistency.alpha",
        ),
        (
            "alpha-neg.toml",
            "[consistency]\nalpha = -0.1\n",
            "consistency.alpha",
        ),
        // docs/design/formats.md's key table: each of these is refused, naming the field.
        (
            "initial-health.toml",
            "[filter]\ninitial_health = 1.7\n",
            "filter.initial_health`: 1.7 lies outside filter.health_bounds",
        ),
        (
            "iterations.toml",
            "[filter_model]\nintegrator = \"bathe\"\niterations = 21\n",
            "filter_model.iterations`: must lie in 1..=20",
        ),
        (
            "bend-noise.toml",
            "[[sensors]]\nkind = \"bend\"\nactuators = [1, 2]\ncovariance = [1e300]\n",
            "sensors[0].covariance`: component 0: a variance of 1e300 (an sd of 1e150 rad)",
        ),
        (
            "gyro-noise.toml",
            "[[sensors]]\nkind = \"imu\"\nactuators = [1]\n\
             filter_covariance = [0.0061, 0.0061, 1e5]\n",
            "filter_covariance`: component 2: a variance of 100000 (an sd of 316.227766017 rad/s) is \
             more than the largest noise such a sensor can have, an sd of 100 rad/s",
        ),
        (
            "omega.toml",
            "[gait]\nomega = 1e300\n",
            "gait.omega`: the gait's angular frequency c_w × omega = 1e300 rad/s is at or above \
             the Nyquist frequency of run.dt = 0.01 s",
        ),
        (
            "two-events.toml",
            "[[health]]\nactuator = 2\ntime = 1.0\nvalue = 0.5\n\
             [[health]]\nactuator = 2\ntime = 1.0\nvalue = 0.2\n",
            "health[1]`: A2 already has an event at t = 1 s",
        ),
    ];
    for (name, text, field) in cases {
        let cfg = out.join(name);
        std::fs::write(&cfg, text).unwrap();
        let o = reach()
            .args(["simulate", "--quiet", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(out.join("never"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
        assert!(
            stderr.contains(field),
            "{name}: error does not name {field}: {stderr}"
        );
        assert!(
            stderr.contains(name),
            "{name}: error does not name the file: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    }
    assert!(
        !out.join("never").exists(),
        "an invalid scenario must not create outputs"
    );
    let o = reach()
        .args(["simulate", "--config"])
        .arg(out.join("does-not-exist.toml"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// What docs/design/formats.md and model.md say of a scenario that leaves `[run] name` out:
/// the run is "unnamed" (only the embedded file sets "default"), and the paper fish's
/// 20-element truth takes 26 explicit sub-steps per 0.01 s (its stability limit at the
/// default safety factor, rounded up). Its `--truth-only` run.mcap has no filter topics.
#[test]
fn a_left_out_name_is_unnamed_and_the_paper_truth_takes_26_substeps() {
    let out = scratch("unnamed");
    let cfg = out.join("s.toml");
    std::fs::write(&cfg, "[run]\nduration = 0.2\n").unwrap();
    let o = reach()
        .args(["simulate", "--quiet", "--truth-only", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(out.join("o"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("o/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["scenario"], "unnamed", "{s}");
    assert_eq!(s["truth_substeps"], 26, "{s}");
    // --truth-only's run.mcap, as formats.md lists it: measurements, the true state and a
    // scene without the estimated body; nothing of the filter.
    let bytes = std::fs::read(out.join("o/run.mcap")).unwrap();
    let mut count = std::collections::BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/assrsim/body" {
            let scene: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let ids: Vec<&str> = scene["entities"]
                .as_array()
                .unwrap()
                .iter()
                .map(|e| e["id"].as_str().unwrap())
                .collect();
            assert!(
                ids.contains(&"body") && !ids.contains(&"estimate"),
                "{ids:?}"
            );
        }
        *count.entry(m.channel.topic.clone()).or_default() += 1;
    }
    for topic in ["/reach/measurements", "/assrsim/state", "/assrsim/body"] {
        assert!(
            count.get(topic).copied().unwrap_or(0) > 0,
            "{topic}: {count:?}"
        );
    }
    for topic in [
        "/reach/health",
        "/reach/nis",
        "/reach/alarms",
        "/reach/frame",
    ] {
        assert_eq!(count.get(topic), None, "{topic}: {count:?}");
    }
}

/// `reach scenario default` prints TOML that reads back as the same scenario.
#[test]
fn printed_default_scenario_round_trips() {
    let o = reach().args(["scenario", "default"]).output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(text, DEFAULT_SCENARIO);
    let s = Scenario::from_toml(&text, "printed").unwrap();
    assert_eq!(s.sensors.len(), 5);
}

/// An IMU on every actuator finds each single-actuator failure (A1..A5) within 3 s.
///
/// The IMU's accelerations depend on the bending shape inside each actuator, which the
/// one-element filter model cannot represent, so the IMU scenario uses two elements per
/// segment (fixtures/scenarios/imu-linear.toml does the same).
#[test]
fn imu_on_every_actuator_finds_each_failure_within_3_s() {
    for a in 1..=5 {
        let text = format!(
            "[run]\nduration = 5.0\nseed = {a}\n[filter_model]\nelements_per_segment = 2\n[[health]]\nactuator = {a}\ntime = 1.0\nvalue = 0.0\n[[sensors]]\nkind = \"imu\"\nactuators = [1, 2, 3, 4, 5]\n"
        );
        let sc = Scenario::from_toml(&text, "imu").unwrap();
        let rec = run::run(&sc, &RunOptions::default()).unwrap();
        let m = rec.metrics.unwrap();
        let rise = m.actuators[a - 1].rise_time_s;
        assert!(
            matches!(rise, Some(r) if r < 3.0),
            "A{a}: rise time {rise:?}, final estimate {:?}",
            rec.estimate.last().unwrap().health
        );
    }
}

/// IMUs on A1, A2 and A5 at the default noise, A2 failing: on some seeds the filter settles
/// after the failure in a wrong mode (A3 near its bound of 1.5, the windowed NIS 1.5 times its
/// upper bound for the rest of the run, never the 10 times of `nis_factor`). The default
/// `biased_updates` re-opens health and body and the run rates excellent; with it off the same
/// run rates poor. Seed 143 is one of seeds 131-150, run after the setting was fixed (by the
/// window statistics, docs/design/estimator.md): it is the one of the 20 that rated poor
/// without it, and all 20 rate excellent with it.
#[test]
fn a_filter_in_a_wrong_mode_is_reopened_and_recovers() {
    use reach::metrics::Rating;
    use reach::recovery::RecoveryCause;
    let base = "[run]\nseed = 143\n[[health]]\nactuator = 2\ntime = 1.0\nvalue = 0.0\n\
                [[sensors]]\nkind = \"imu\"\nactuators = [1, 2, 5]\n";
    let on = run::run(
        &Scenario::from_toml(base, "s125").unwrap(),
        &RunOptions::default(),
    )
    .unwrap();
    let off = run::run(
        &Scenario::from_toml(&format!("{base}[divergence]\nbiased_updates = 0\n"), "off").unwrap(),
        &RunOptions::default(),
    )
    .unwrap();
    let (m_on, m_off) = (on.metrics.unwrap(), off.metrics.unwrap());
    println!(
        "on: {:?} rms {:.3} {:?}\noff: {:?} rms {:.3}",
        m_on.rating, m_on.rms, on.recoveries, m_off.rating, m_off.rms
    );
    assert_eq!(m_off.rating, Rating::Poor);
    assert!(off.recoveries.is_empty(), "{:?}", off.recoveries);
    assert_eq!(m_on.rating, Rating::Excellent);
    assert!(
        !on.recoveries.is_empty()
            && on
                .recoveries
                .iter()
                .all(|r| r.cause == RecoveryCause::Biased),
        "{:?}",
        on.recoveries
    );
    let a3 = on.estimate.last().unwrap().health[2];
    assert!((a3 - 1.0).abs() < 0.2, "A3 ends at {a3}");
}

/// IMUs on A1 and A4 with the tuned preset, A2 failing: on some seeds the filter's NIS
/// recoveries (the window ten times over its bound) come one after another, each keeping the
/// health that has gone wrong, and every health ends near 0. The biased count runs on across
/// them, so health is re-opened and the run rates excellent; with `biased_updates = 0` the
/// same run rates poor. Seed 133 is one of seeds 131-140, run after the rule was fixed (it has
/// no setting to choose): S14 then rated excellent on 10 of 10 against 7, and S24 on 10 against
/// 6, where the count ended at each re-inflation (docs/results/placement.md).
#[test]
fn nis_recoveries_that_keep_a_wrong_health_are_followed_by_a_reopening() {
    use reach::metrics::Rating;
    use reach::recovery::RecoveryCause;
    let preset = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/scenarios/tuned/imu-linear.toml"),
    )
    .unwrap();
    let mut blocks = preset.split("[[sensors]]");
    let mut text = blocks.next().unwrap().to_string();
    for b in blocks.filter(|b| b.contains("actuators = [1]") || b.contains("actuators = [4]")) {
        text.push_str("[[sensors]]");
        text.push_str(b);
    }
    let text = text
        .replacen(
            "[[health]]\nactuator = 1\n",
            "[[health]]\nactuator = 2\n",
            1,
        )
        .replacen("seed = 1\n", "seed = 133\n", 1);
    assert_eq!(text.matches("[[sensors]]").count(), 2);
    assert!(text.contains("actuator = 2\n") && text.contains("seed = 133\n"));
    let on = run::run(
        &Scenario::from_toml(&text, "s14").unwrap(),
        &RunOptions::default(),
    )
    .unwrap();
    let off = run::run(
        &Scenario::from_toml(
            &format!("{text}\n[divergence]\nbiased_updates = 0\n"),
            "off",
        )
        .unwrap(),
        &RunOptions::default(),
    )
    .unwrap();
    let (m_on, m_off) = (on.metrics.unwrap(), off.metrics.unwrap());
    println!(
        "on: {:?} rms {:.3} {:?}\noff: {:?} rms {:.3} {:?}",
        m_on.rating, m_on.rms, on.recoveries, m_off.rating, m_off.rms, off.recoveries
    );
    assert_eq!(m_off.rating, Rating::Poor);
    assert!(off.recoveries.iter().all(|r| r.cause == RecoveryCause::Nis));
    assert!(off.recoveries.len() >= 2, "{:?}", off.recoveries);
    assert_eq!(m_on.rating, Rating::Excellent);
    let first_nis = on
        .recoveries
        .iter()
        .position(|r| r.cause == RecoveryCause::Nis);
    let biased = on
        .recoveries
        .iter()
        .position(|r| r.cause == RecoveryCause::Biased);
    assert!(
        matches!((first_nis, biased), (Some(n), Some(b)) if n < b),
        "{:?}",
        on.recoveries
    );
}

/// `run.mcap` of a run reads back with the `mcap` crate: every topic has a JSON-schema channel,
/// every message validates against it, log times are the simulation times, and the scenario is
/// in a metadata record.
fn check_run_mcap(path: &Path, samples: usize) {
    use reach_cli::output::mcap_out::{TOPIC_ALARMS, TOPICS};
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    // The map topics come only with a [log] gps_origin (tests/mcap_input.rs).
    assert!(
        summary
            .channels
            .values()
            .all(|c| !c.topic.starts_with("/reach/fix/")),
        "a run without a gps_origin has no fix topics"
    );
    let mut schema_index = std::collections::HashMap::new();
    let mut schemas = Vec::new();
    for topic in TOPICS {
        let ch = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap_or_else(|| panic!("run.mcap has no channel {topic}"));
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(
            (ch.message_encoding.as_str(), schema.encoding.as_str()),
            ("json", "jsonschema")
        );
        let parsed: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        schema_index.insert(topic.to_string(), schemas.len());
        schemas.push(parsed);
    }
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    let mut messages = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        if let Some(t) = v.get("t").and_then(|t| t.as_f64()) {
            assert_eq!(m.log_time, (t * 1e9).round() as u64, "{}", m.channel.topic);
        }
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        messages.push((schema_index[&m.channel.topic], v));
    }
    let instances: Vec<(usize, &serde_json::Value)> =
        messages.iter().map(|(k, v)| (*k, v)).collect();
    for ((k, _), verdict) in instances
        .iter()
        .zip(crate::json_schema::validate(&schemas, &instances))
    {
        assert!(verdict.is_none(), "{}: {verdict:?}", TOPICS[*k]);
    }
    for topic in TOPICS {
        if topic != TOPIC_ALARMS {
            assert_eq!(
                counts.get(topic).copied(),
                Some(samples),
                "{topic}: {counts:?}"
            );
        }
    }
    let meta = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).unwrap())
        .find(|m| m.name == "reach")
        .expect("a reach metadata record");
    assert!(meta.metadata["scenario"].contains("[run]"));
}

/// Every shipped scenario file reads and resolves.
#[test]
fn fixture_scenarios_resolve() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            Scenario::from_path(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 5, "{n} scenario files in {}", dir.display());
}

/// A control character in a name (here `run.name`) passed plotters' escaping into the SVG,
/// where XML 1.0 allows none: the figures did not open. It is replaced by U+FFFD, and so are
/// the noncharacters U+FFFE and U+FFFF, which XML does not allow either (sweep 13: the figure of
/// `name = "a\uFFFF"` did not parse).
#[test]
fn a_control_character_in_the_run_name_leaves_the_figures_well_formed() {
    let out = scratch("control-name");
    let sc = out.join("s.toml");
    std::fs::write(
        &sc,
        "[run]\nname = \"bell\\u0007 <&> \\uFFFE\\uFFFF\"\nduration = 0.3\n",
    )
    .unwrap();
    let o = reach()
        .args(["simulate", "--quiet", "--plot", "--config"])
        .arg(&sc)
        .arg("--out")
        .arg(out.join("o"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for fig in ["health.svg", "nis.svg"] {
        let svg = std::fs::read_to_string(out.join("o").join(fig)).unwrap();
        if let Err(e) = roxmltree::Document::parse(&svg) {
            panic!("{fig}: {e}");
        }
        assert!(
            svg.contains("bell\u{FFFD} &lt;&amp;&gt; \u{FFFD}\u{FFFD}"),
            "{fig}"
        );
    }
}

/// User text reaches stderr with its control characters escaped, the files keep it as given:
/// a `run.name` holding an escape sequence was printed as it was and recoloured the terminal
/// (sweep 13), as did a TOML line quoted in a parse error, a log's column, a stream's bad cell
/// and a carriage return in a flag's value (which rewrites the line before it).
#[test]
fn control_characters_of_user_text_reach_stderr_escaped() {
    let out = scratch("control-stderr");
    let has_raw = |bytes: &[u8]| bytes.iter().any(|&b| b == 0x1b || b == b'\r');
    let simulate = |config: &Path, dir: &Path| {
        reach()
            .args(["simulate", "--config"])
            .arg(config)
            .arg("--out")
            .arg(dir)
            .output()
            .unwrap()
    };
    let sc = out.join("s.toml");
    std::fs::write(&sc, "[run]\nname = \"a\\u001b[31mRED\"\nduration = 0.2\n").unwrap();
    let o = simulate(&sc, &out.join("o"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!has_raw(&o.stderr), "simulate: {e:?}");
    assert!(e.contains("a\\u{1b}[31mRED: rating"), "{e}");
    let summary = std::fs::read_to_string(out.join("o").join("summary.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert_eq!(doc["scenario"], "a\u{1b}[31mRED", "the file keeps the name");

    let bad = out.join("bad.toml");
    std::fs::write(&bad, "[run]\nname = \"x\u{1b}[31m\"\n").unwrap();
    let o = simulate(&bad, &out.join("o2"));
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !has_raw(&o.stderr) && e.contains("\"x\\u{1b}[31m\""),
        "toml: {e:?}"
    );
    assert!(!out.join("o2").exists(), "no output of a refused scenario");

    let log = out.join("l.csv");
    std::fs::write(&log, "t,bend_1\u{1b}[31m,x\n0,1,2\n").unwrap();
    let o = reach().arg("replay").arg(&log).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !has_raw(&o.stderr) && e.contains("`bend_1\\u{1b}[31m`"),
        "replay: {e:?}"
    );

    let rows = out.join("rows.csv");
    let t = [0.0, 1.0 / 12.0, 2.0 / 12.0];
    let body: String = t.iter().map(|t| format!("{t},0,0,0,1\n")).collect();
    std::fs::write(&rows, format!("t,bend_1,bend_2,bend_3,p\u{1b}[31m\n{body}")).unwrap();
    let o = reach()
        .arg("stream")
        .stdin(std::fs::File::open(&rows).unwrap())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!has_raw(&o.stderr), "stream: {e:?}");
    assert!(
        e.contains("unknown column(s) p\\u{1b}[31m (--strict"),
        "stream: {e}"
    );

    let o = reach()
        .args(["simulate", "--seed", "1\r2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !has_raw(&o.stderr) && e.contains("'1\\u{d}2'"),
        "clap: {e:?}"
    );
}

/// A command ended by SIGTERM or SIGINT while writing its outputs left their hidden
/// temporaries in --out (`simulate --duration 60`: six `.NAME.tmp-PID-N` files, 6 MB, which
/// no later run removes). Killed as soon as its first temporary appears, `simulate` and then
/// `replay` of that run's log now end by the signal with no temporary left, and with either no
/// output or the whole set (a set being renamed is finished first).
#[cfg(unix)]
#[test]
fn a_signal_while_the_outputs_are_written_leaves_no_temporary() {
    use std::os::unix::process::ExitStatusExt;
    let out = scratch("signal-temporaries");
    let entries = |d: &Path| -> Vec<String> {
        std::fs::read_dir(d)
            .map(|r| {
                r.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default()
    };
    let full = out.join("full");
    let o = reach()
        .args(["simulate", "--quiet", "--duration", "60", "--out"])
        .arg(&full)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut whole = entries(&full);
    whole.sort();
    let log = full.join("measurements.csv");
    for (signal, name, args) in [
        (
            "-TERM",
            "simulate",
            vec!["simulate", "--quiet", "--duration", "60"],
        ),
        (
            "-INT",
            "replay",
            vec!["replay", log.to_str().unwrap(), "--quiet"],
        ),
    ] {
        let dir = out.join(name);
        let mut child = reach()
            .args(&args)
            .arg("--out")
            .arg(&dir)
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        while !entries(&dir).iter().any(|n| n.contains(".tmp-")) {
            assert!(
                child.try_wait().unwrap().is_none(),
                "{name} ended before its outputs were seen"
            );
            assert!(
                t0.elapsed().as_secs() < 300,
                "{name}: no temporary in 300 s"
            );
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        let k = std::process::Command::new("kill")
            .arg(signal)
            .arg(child.id().to_string())
            .status()
            .unwrap();
        assert!(k.success());
        let status = child.wait().unwrap();
        let number = if signal == "-TERM" { 15 } else { 2 };
        assert_eq!(status.signal(), Some(number), "{name}: {status:?}");
        let mut left = entries(&dir);
        left.sort();
        assert!(
            left.iter().all(|n| !n.starts_with('.')),
            "{name}: temporaries left: {left:?}"
        );
        if name == "simulate" {
            assert!(
                left.is_empty() || left == whole,
                "{name}: a part of the set: {left:?}"
            );
        }
    }
}

/// A duration between two steps ran the nearest whole number of steps without a word:
/// `--duration 0.015` at the default dt 0.01 s wrote rows to t = 0.02 s, 1.005 stopped at 1 s.
/// It is said on stderr (with --quiet too: it changes what the run covers); a whole number of
/// steps, as 1/12 s written to 13 digits is, gets no warning.
#[test]
fn a_duration_between_steps_is_warned_about_with_the_steps_run() {
    let out = scratch("duration-steps");
    for (d, warned, last) in [
        (
            "0.015",
            Some(
                "1.5 steps of run.dt = 0.01 s, not a whole number: the run takes 2 steps, to t = 0.02 s",
            ),
            "0.02",
        ),
        ("1.005", Some("the run takes 100 steps, to t = 1 s"), "1"),
        ("0.02", None, "0.02"),
    ] {
        let dir = out.join(d);
        let o = reach()
            .args(["simulate", "--quiet", "--duration", d, "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let e = String::from_utf8_lossy(&o.stderr);
        match warned {
            Some(w) => assert!(
                e.contains(&format!(
                    "warning: <embedded default>: run.duration {d} s is "
                )) && e.contains(w),
                "{d}: {e}"
            ),
            None => assert!(!e.contains("not a whole number"), "{d}: {e}"),
        }
        let text = std::fs::read_to_string(dir.join("estimate.csv")).unwrap();
        let t = text.lines().last().unwrap().split(',').next().unwrap();
        assert_eq!(t, last, "{d}");
    }
    let sc = out.join("ucsd3.toml");
    std::fs::write(&sc, reach_cli::lab::UCSD3_SCENARIO).unwrap();
    let o = reach()
        .args(["simulate", "--quiet", "--duration", "4", "--config"])
        .arg(&sc)
        .arg("--out")
        .arg(out.join("u"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!e.contains("not a whole number"), "ucsd-3: {e}");
    // The run's end for the health events is the last step's: an event at 0.016 s of a 0.015 s
    // run (2 steps, to 0.02 s) happens at its last step, and was said never to.
    for (time, never) in [("0.016", false), ("0.021", true)] {
        let sc = out.join(format!("late-{time}.toml"));
        std::fs::write(
            &sc,
            format!("[[health]]\nactuator = 1\ntime = {time}\nvalue = 0.0\n"),
        )
        .unwrap();
        let dir = out.join(format!("late-{time}"));
        let o = reach()
            .args(["simulate", "--quiet", "--duration", "0.015", "--config"])
            .arg(&sc)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            e.contains(&format!(
                "(A1 at t = {time} s) is at or after the run's end (0.02 s)"
            )),
            never,
            "{time}: {e}"
        );
        assert_eq!(e.contains("never happens"), never, "{time}: {e}");
        let truth = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
        let header: Vec<&str> = truth.lines().next().unwrap().split(',').collect();
        let h1 = header.iter().position(|c| *c == "health_1").unwrap();
        let last: Vec<&str> = truth.lines().last().unwrap().split(',').collect();
        assert_eq!(
            last[h1] == "0",
            !never,
            "{time}: the last step's health_1 {}",
            last[h1]
        );
    }
}

/// The circle Foxglove's Map panel draws around the estimated head is the filter's own: on a
/// GPS run placed on the globe, `/reach/fix/estimate` carries the posterior covariance of the
/// head (type 3, known), and the true head lies inside its 95 % ellipse (normalised squared
/// error below chi-square(2)'s 95 % point, 5.99) on at least 75 % of the samples. A consistent
/// filter gives 95 %; one whose sds were half the true errors would give 53 %. (This run, seed
/// 1: 94 % in its first 3 s; seeds 2-7 of the late part 82-100 %.)
///
/// The run pins the filter model's damping to the fish's own (`structural_damping = 1e-4`,
/// not the positions-only default, see
/// `a_positions_only_filter_damps_the_modes_it_cannot_see`), so that its filter diverges and
/// the recovery is exercised: at 9.25 s one update took every health sd from 0.13 to 4.6e87
/// (the head's position variance to 1e159 m^2), which the estimator now catches as a runaway
/// covariance and re-inflates at once, so that no written sd carries it; the next step fails
/// and recovers once more.
/// Before the recovery kept the fish's rigid translation covariance
/// (`reach::covariance::reinflate`) it restarted the position from P0's 1 mm, and the true
/// head, 0.1 m off, lay outside the ellipse on every one of the 75 samples after it; now it
/// lies inside on at least half (measured: 56 of 75, the first 20 of them 2.5-3 sds out
/// while the GPS pulls the estimate back).
#[test]
fn the_estimated_heads_fix_carries_the_filters_covariance() {
    let dir = scratch("fix-covariance");
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/gps-linear.toml");
    let origin = reach_cli::geodetic::GpsOrigin {
        latitude: 32.8801,
        longitude: -117.234,
        altitude: 0.0,
        heading_deg: 30.0,
    };
    let text = format!(
        "{}\n[filter_model]\nstructural_damping = 1e-4\n\
         [log]\ngps_origin = {{ latitude = {}, longitude = {}, heading_deg = {} }}\n",
        std::fs::read_to_string(fixture).unwrap(),
        origin.latitude,
        origin.longitude,
        origin.heading_deg
    );
    let sc = dir.join("located.toml");
    std::fs::write(&sc, text).unwrap();
    let out = dir.join("out");
    let o = reach()
        .args(["simulate", "--quiet", "--config"])
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut truth = std::collections::BTreeMap::new();
    let mut fixes = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/assrsim/state" => {
                truth.insert(
                    m.log_time,
                    [v["head_x"].as_f64().unwrap(), v["head_y"].as_f64().unwrap()],
                );
            }
            "/reach/fix/estimate" => fixes.push((m.log_time, v)),
            _ => {}
        }
    }
    assert_eq!(fixes.len(), truth.len());
    let (sb, cb) = origin.heading_deg.to_radians().sin_cos();
    let mut inside = Vec::new();
    for (t, v) in &fixes {
        assert_eq!(v["position_covariance_type"], 3, "at {t} ns");
        let k: Vec<f64> = v["position_covariance"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(k[1], k[3], "symmetric at {t} ns");
        // Back to the world frame: C = A^T K A, A the world-to-east-north turn.
        let a = [[sb, -cb], [cb, sb]];
        let mut c = [[0.0; 2]; 2];
        for (i, row) in c.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                for p in 0..2 {
                    for q in 0..2 {
                        *x += a[p][i] * k[3 * p + q] * a[q][j];
                    }
                }
            }
        }
        let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
        assert!(
            c[0][0] > 0.0 && det > 0.0,
            "not positive definite at {t} ns: {c:?}"
        );
        let p = origin.world(
            v["latitude"].as_f64().unwrap(),
            v["longitude"].as_f64().unwrap(),
        );
        let h = truth[t];
        let d = [p[0] - h[0], p[1] - h[1]];
        let nees =
            (c[1][1] * d[0] * d[0] - 2.0 * c[0][1] * d[0] * d[1] + c[0][0] * d[1] * d[1]) / det;
        inside.push((*t, nees < 5.991));
    }
    let share = |from: u64| {
        let s: Vec<bool> = inside
            .iter()
            .filter(|(t, _)| *t >= from)
            .map(|x| x.1)
            .collect();
        (
            s.iter().filter(|&&x| x).count() as f64 / s.len() as f64,
            s.len(),
        )
    };
    let (all, _) = share(0);
    assert!(
        all >= 0.75,
        "the true head inside the 95 % ellipse on {all:.3} of the samples"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let events = summary["recovery_events"].as_array().unwrap();
    assert!(
        (1..=2).contains(&events.len()) && events[0]["cause"] == "runaway",
        "{events:?}"
    );
    let at = (events[0]["t"].as_f64().unwrap() * 1e9).round() as u64;
    // No sample carries the runaway covariance: every health sd written is one of health.
    let table = crate::cli::Table::estimate(&out);
    for k in 1..=5 {
        let sd = table.numbers(&format!("health_sd_{k}"));
        let worst = sd.iter().cloned().fold(0.0, f64::max);
        assert!(worst < 1.0, "health_sd_{k} reached {worst}");
    }
    let (after, n) = share(at);
    assert!(
        n > 50 && after >= 0.5,
        "after the recovery the true head inside the 95 % ellipse on {after:.3} of {n} samples"
    );
}

/// A filter that sees positions only does not see its model's shape. At the fish's own
/// material damping (1e-4 s) the model's bending modes near 100 rad/s keep a damping ratio of
/// 0.5 %, take up the sigma points' health spread every step and grow until the filter
/// diverges: on the GPS fixture its seeds 1, 6 and 8 each recovered at 9.25-9.37 s (seed 1
/// with nodal angular-rate sds of 800 rad/s one step before). The positions-only default gives
/// the filter model's second wet mode the damping ratio 3 % (the smallest that held seeds
/// 301-305 lay below 1.13 %), and these three runs and the hardest gait, turn-high (which
/// diverged on 10 of 10 held-out seeds at the fish's damping), then finish with no recovery,
/// every health sd a health's, and the summary stating the damping used; pinned back to
/// 1e-4 s, seed 1 diverges again, so the default is what holds it.
#[test]
fn a_positions_only_filter_damps_the_modes_it_cannot_see() {
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/gps-linear.toml");
    let text = std::fs::read_to_string(fixture).unwrap();
    let run = |name: &str, text: &str, seed: &str| {
        let dir = scratch(name);
        let (_, out) = crate::cli::simulate(&dir, text, &["--seed", seed]);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        (summary, out)
    };
    let turn = text.replace("preset = \"linear\"", "preset = \"turn-high\"");
    assert_ne!(turn, text);
    for (seed, text) in [("1", &text), ("6", &text), ("8", &text), ("2", &turn)] {
        let (s, out) = run(&format!("damped-{seed}"), text, seed);
        assert_eq!(
            s["recoveries"], 0,
            "seed {seed}: {:?}",
            s["recovery_events"]
        );
        // the damping the summary states gives the filter model's second wet mode 3 %
        let sc = Scenario::from_toml(text, "gps.toml").unwrap();
        let m = assrsim::Model::with_options(&sc.filter_design, sc.filter_options).unwrap();
        let mut modes = assrsim::ModalAnalysis::new(&m);
        modes.compute(&m, &m.initial_state(), true).unwrap();
        let omega = 2.0 * std::f64::consts::PI * modes.frequencies()[4];
        let beta = s["filter_structural_damping_s"].as_f64().unwrap();
        assert!(
            (beta * omega / 2.0 - 0.03).abs() < 1e-9,
            "seed {seed}: beta {beta} s gives the second mode {}",
            beta * omega / 2.0
        );
        let table = crate::cli::Table::estimate(&out);
        for k in 1..=5 {
            let worst = table
                .numbers(&format!("health_sd_{k}"))
                .iter()
                .cloned()
                .fold(0.0, f64::max);
            assert!(worst < 1.0, "seed {seed}: health_sd_{k} reached {worst}");
        }
    }
    let pinned = format!("{text}\n[filter_model]\nstructural_damping = 1e-4\n");
    let (s, _) = run("undamped-1", &pinned, "1");
    assert!(
        s["recoveries"].as_u64().unwrap() >= 1,
        "at the fish's own damping seed 1 no longer diverges: {s}"
    );
}
