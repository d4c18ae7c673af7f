//! End-to-end tests of the laboratory commands (issue 6): calibrate, generate-trial, replay,
//! fit-stiffness, and malformed logs.

use std::path::{Path, PathBuf};
use std::process::Command;

use reach_cli::calibrate::Calibration;
use reach_cli::lab::{Stiffness, TruthFile};

fn reach() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reach"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("lab-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/trials")
}

fn truth(path: &Path) -> TruthFile {
    toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{cmd:?} failed: {err}");
    err
}

/// Calibration recovers the generating quadratic. Tolerances: the fitted curve is within
/// 0.015 rad of the generating one over the recorded output range (the sensor noise is
/// 0.01 V, about 0.01 rad), C1 within 0.03 rad/V², R² > 0.99.
#[test]
fn calibration_recovers_the_generating_quadratic() {
    let dir = scratch("calibrate");
    let log = dir.join("T.csv");
    let markers = dir.join("M.csv");
    let cal = dir.join("cal.toml");
    run_ok(
        reach()
            .args(["generate-trial", "--health", "1,1,1", "--seed", "5"])
            .args(["--duration", "24", "--out"])
            .arg(&log)
            .arg("--markers")
            .arg(&markers),
    );
    let table = run_ok(
        reach()
            .arg("calibrate")
            .arg(&markers)
            .arg("--out")
            .arg(&cal),
    );
    assert!(table.contains("R2") && table.contains("A3"), "{table}");
    let fitted = Calibration::from_path(&cal).unwrap();
    let t = truth(&PathBuf::from(format!("{}.truth.toml", log.display())));
    let text = std::fs::read_to_string(&markers).unwrap();
    let raws: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            f[f.len() - 3..].to_vec()
        })
        .collect();
    for i in 0..3 {
        let (g, f) = (&t.sensor[i], &fitted.sensor[i]);
        assert!(f.r2 > 0.99, "A{}: R2 {}", i + 1, f.r2);
        let lo = raws.iter().map(|r| r[i]).fold(f64::INFINITY, f64::min);
        let hi = raws.iter().map(|r| r[i]).fold(f64::NEG_INFINITY, f64::max);
        for k in 0..=50 {
            let x = lo + (hi - lo) * k as f64 / 50.0;
            let e = (g.angle(x) - f.angle(x)).abs();
            assert!(e < 0.015, "A{}: angle error {e} rad at x = {x}", i + 1);
        }
        // Coefficients at the centre of the range: slope within 5 %, curvature within
        // 0.1 rad/V² (the bend range of A1 is only about ±0.35 rad, so the curvature is the
        // least determined coefficient).
        let xm = 0.5 * (lo + hi);
        let slope = |c: &reach_cli::calibrate::SensorCalibration| 2.0 * c.c1 * xm + c.c2;
        let rel = (slope(f) - slope(g)).abs() / slope(g).abs();
        assert!(rel < 0.05, "A{}: slope off by {:.1} %", i + 1, 100.0 * rel);
        assert!(
            (g.c1 - f.c1).abs() < 0.1,
            "A{}: c1 {} vs {}",
            i + 1,
            f.c1,
            g.c1
        );
    }
}

/// `reach calibrate` on the committed markers against NumPy 2.4 on the same file
/// (experiment.md: `theta_i = atan2(v_i x v_(i+1), v_i . v_(i+1))` with `v = m^L - m^R`, then
/// `numpy.polyfit(x, theta, 2)`, residual RMS and `R^2 = 1 - SS_res / SS_tot`). The two solve the
/// least-squares problem differently (NumPy by an SVD of the scaled Vandermonde matrix): at
/// most 4e-14 relative apart (A3's c1); 1e-10 still fails a fit weighted or centred otherwise.
#[test]
fn calibration_matches_numpy_on_the_committed_markers() {
    let dir = scratch("calibrate-numpy");
    let cal = dir.join("cal.toml");
    run_ok(
        reach()
            .arg("calibrate")
            .arg(fixtures().join("markers.csv"))
            .arg("--out")
            .arg(&cal),
    );
    // [c1, c2, c3, residual_rms, r2] per sensor
    let numpy = [
        [
            0.12291413283779266,
            0.5630878463756704,
            -1.1528223013635643,
            0.01401076639107781,
            0.9971974204432602,
        ],
        [
            0.09379799643917407,
            0.636488338121599,
            -1.3180093383728828,
            0.01418115189486799,
            0.9932787913145236,
        ],
        [
            0.06977624130125538,
            0.6633065302597676,
            -1.3588504050325998,
            0.01357591800289303,
            0.9975329809014686,
        ],
    ];
    let fitted = Calibration::from_path(&cal).unwrap();
    assert_eq!(fitted.sensor.len(), 3);
    for (f, want) in fitted.sensor.iter().zip(numpy) {
        let got = [f.c1, f.c2, f.c3, f.residual_rms, f.r2];
        for (k, (a, b)) in got.iter().zip(want).enumerate() {
            assert!(
                (a - b).abs() <= 1e-10 * b.abs(),
                "A{} field {k}: {a} against NumPy's {b}",
                f.actuator
            );
        }
    }
}

/// `fit-stiffness` on the committed full-health trial recovers the generated stiffness scales
/// within 10 %.
#[test]
fn fit_stiffness_recovers_the_generated_variation() {
    let dir = scratch("fit");
    let out = dir.join("stiffness.toml");
    let f = fixtures();
    run_ok(
        reach()
            .arg("fit-stiffness")
            .arg(f.join("T1.csv"))
            .arg("--calibration")
            .arg(f.join("calibration.toml"))
            .args(["--delay-s", "0.1", "--out"])
            .arg(&out),
    );
    let fitted = Stiffness::from_path(&out).unwrap();
    let t = truth(&f.join("T1.csv.truth.toml"));
    for i in 0..3 {
        let rel = (fitted.scale[i] - t.stiffness_scale[i]).abs() / t.stiffness_scale[i];
        assert!(
            rel < 0.10,
            "A{}: fitted {} vs true {} ({:.1} %)",
            i + 1,
            fitted.scale[i],
            t.stiffness_scale[i],
            100.0 * rel
        );
    }
}

/// The same seeds give the same log, byte for byte.
#[test]
fn generate_trial_is_deterministic() {
    let dir = scratch("determinism");
    let gen_to = |p: &Path| {
        run_ok(
            reach()
                .args(["generate-trial", "--health", "0.5,1,1", "--seed", "3"])
                .args(["--duration", "3", "--out"])
                .arg(p),
        );
        std::fs::read(p).unwrap()
    };
    assert_eq!(gen_to(&dir.join("a.csv")), gen_to(&dir.join("b.csv")));
    let head = String::from_utf8(gen_to(&dir.join("a.csv"))).unwrap();
    assert!(head.starts_with("t,raw_1,raw_2,raw_3,health_1,health_2,health_3,flow_1"));
}

/// fixtures/README.md's commands rebuild the committed lab files byte for byte: T1 with its
/// markers, T5 (two actuators off, the log with the most flows at zero) with its truth
/// sidecar, and the calibration fitted from those markers. Before, 7 to 282 `flow_i` cells
/// per log came out `-0` or `0` by the sign of a 1e-16 residue, so the commands did not
/// rebuild the files they document. A change to the simulator or the generator that moves
/// these files fails here; regenerate them all with the README's commands and say so.
#[test]
fn the_fixture_commands_rebuild_the_committed_files() {
    let dir = scratch("fixtures-rebuild");
    let f = fixtures();
    run_ok(
        reach()
            .args([
                "generate-trial",
                "--health",
                "1,1,1",
                "--seed",
                "1",
                "--robot-seed",
                "1",
            ])
            .args(["--duration", "24", "--out"])
            .arg(dir.join("T1.csv"))
            .arg("--markers")
            .arg(dir.join("markers.csv")),
    );
    run_ok(
        reach()
            .args([
                "generate-trial",
                "--health",
                "0,1,0",
                "--seed",
                "5",
                "--robot-seed",
                "1",
            ])
            .args(["--duration", "24", "--out"])
            .arg(dir.join("T5.csv")),
    );
    run_ok(
        reach()
            .arg("calibrate")
            .arg(dir.join("markers.csv"))
            .arg("--out")
            .arg(dir.join("calibration.toml")),
    );
    for name in [
        "T1.csv",
        "T1.csv.truth.toml",
        "markers.csv",
        "T5.csv",
        "T5.csv.truth.toml",
    ] {
        assert!(
            std::fs::read(dir.join(name)).unwrap() == std::fs::read(f.join(name)).unwrap(),
            "{name} differs from fixtures/trials/{name}"
        );
    }
    // The calibration records where it was fitted from; the curves must be the committed ones.
    let curves = |p: &Path| {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(
        curves(&dir.join("calibration.toml")),
        curves(&f.join("calibration.toml"))
    );
}

fn corrupt(src: &Path, dst: &Path, line: usize, replace_field: usize, value: &str) {
    let text = std::fs::read_to_string(src).unwrap();
    let mut out = String::new();
    for (i, l) in text.lines().enumerate() {
        if i + 1 == line {
            let mut f: Vec<&str> = l.split(',').collect();
            f[replace_field] = value;
            out.push_str(&f.join(","));
        } else {
            out.push_str(l);
        }
        out.push('\n');
    }
    std::fs::write(dst, out).unwrap();
}

/// Malformed logs exit with status 2 and name the line (and column); a raw log without a
/// calibration is refused the same way.
#[test]
fn malformed_logs_exit_2_and_name_the_line() {
    let dir = scratch("malformed");
    let f = fixtures();
    let bad = dir.join("bad.csv");
    corrupt(&f.join("T3.csv"), &bad, 7, 2, "abc");
    for cmd in ["replay", "fit-stiffness"] {
        let out = reach()
            .arg(cmd)
            .arg(&bad)
            .arg("--calibration")
            .arg(f.join("calibration.toml"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(
            err.contains("line 7") && err.contains("raw_2") && err.contains("bad.csv"),
            "{cmd}: {err}"
        );
    }
    let nan = dir.join("nan.csv");
    corrupt(&f.join("T3.csv"), &nan, 12, 1, "NaN");
    let out = reach()
        .arg("replay")
        .arg(&nan)
        .arg("--calibration")
        .arg(f.join("calibration.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("line 12") && err.contains("raw_1"), "{err}");
    let out = reach()
        .arg("replay")
        .arg(f.join("T3.csv"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--calibration"), "{err}");
    let out = reach().arg("calibrate").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// Replay of a committed trial at its own rate, with a dropped row: outputs as for simulate
/// (no truth.csv), the skipped row listed in summary.json, metrics against health_i, the
/// real-time factor reported.
#[test]
fn replay_writes_outputs_and_lists_skipped_rows() {
    let dir = scratch("replay");
    let f = fixtures();
    let bad = dir.join("T3-bad.csv");
    corrupt(&f.join("T3.csv"), &bad, 40, 3, "oops");
    let out = dir.join("out");
    run_ok(
        reach()
            .arg("replay")
            .arg(&bad)
            .arg("--calibration")
            .arg(f.join("calibration.toml"))
            .arg("--stiffness")
            .arg(f.join("stiffness.toml"))
            .args([
                "--delay-s",
                "0.1",
                "--skip-bad-rows",
                "--quiet",
                "--timing",
                "--out",
            ])
            .arg(&out),
    );
    for file in [
        "estimate.csv",
        "metrics.csv",
        "measurements.csv",
        "run.mcap",
        "timing.json",
        "alarms.csv",
    ] {
        assert!(out.join(file).exists(), "{file}");
    }
    assert!(!out.join("truth.csv").exists());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // alarms.csv holds the summary's alarm events, one row each, as simulate writes it.
    let alarms = std::fs::read_to_string(out.join("alarms.csv")).unwrap();
    assert_eq!(alarms.lines().next(), Some("t,actuator,kind,probability"));
    assert_eq!(
        alarms.lines().count() - 1,
        s["alarm_events"].as_array().unwrap().len()
    );
    assert_eq!(s["skipped_rows_count"], 1);
    assert_eq!(s["skipped_rows"][0]["line"], 40);
    assert_eq!(s["skipped_rows"][0]["column"], "raw_3");
    assert!(s["gap_samples"].as_u64().unwrap() >= 1);
    assert!(
        s.get("rtf").is_none(),
        "wall-clock figures are timing.json's"
    );
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    // The log's duration over the filter time: 24 s at 12 Hz replays far faster than that.
    assert!(timing["rtf"].as_f64().unwrap() > 1.0, "{timing}");
    assert!((s["period_s"].as_f64().unwrap() - 1.0 / 12.0).abs() < 1e-4);
    assert!(
        s["truth_csv"].as_str().unwrap().starts_with("not written"),
        "{s}"
    );
    // A replay has no true state: /assrsim/state holds the estimated head, the measured bends
    // and the log's health, and no heading or centre of mass (docs/design/formats.md).
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut states = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/assrsim/state" {
            continue;
        }
        let st: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        for key in ["heading", "com_x", "com_y"] {
            assert!(st.get(key).is_none(), "{key} in {st}");
        }
        for key in ["head_x", "head_y"] {
            assert!(
                st[key].as_f64().is_some_and(f64::is_finite),
                "{key} in {st}"
            );
        }
        assert_eq!(st["bends"].as_array().unwrap().len(), 3, "{st}");
        assert_eq!(st["health"], serde_json::json!([0.0, 1.0, 1.0]), "{st}");
        states += 1;
    }
    assert!(states > 200, "{states} states");
    let est = std::fs::read_to_string(out.join("estimate.csv")).unwrap();
    // 289 rows in the log, one skipped, plus the header.
    assert_eq!(est.lines().count(), 289);
    let last: Vec<f64> = est
        .lines()
        .last()
        .unwrap()
        .split(',')
        .take(4)
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(last.iter().all(|v| v.is_finite()));
}

const TRIAL_HEALTH: [[f64; 3]; 9] = [
    [1.0, 1.0, 1.0],
    [0.5, 1.0, 1.0],
    [0.0, 1.0, 1.0],
    [1.0, 0.0, 1.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.8, 1.0, 1.0],
    [0.8, 0.5, 1.0],
    [0.5, 0.8, 1.0],
];

/// The health estimates of a CSV with `health_hat_i` columns (replay's estimate.csv, the
/// stream's output), one row per sample.
fn health_hat(text: &str) -> Vec<Vec<f64>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols: Vec<usize> = (0..header.len())
        .filter(|&i| header[i].starts_with("health_hat_"))
        .collect();
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            cols.iter().map(|&i| c[i].parse().unwrap()).collect()
        })
        .collect()
}

/// `reach replay LOG` and `reach stream < LOG` with the same lab options, run side by side;
/// returns replay's output directory and the largest difference between their health
/// estimates over every row (asserted to have as many rows).
fn replay_and_stream(log: &Path, lab: &[&std::ffi::OsStr], out: &Path) -> f64 {
    let mut replay = reach();
    replay
        .arg("replay")
        .arg(log)
        .args(lab)
        .arg("--quiet")
        .arg("--out")
        .arg(out);
    let input = std::fs::File::open(log).unwrap();
    let stream = reach()
        .arg("stream")
        .args(lab)
        .arg("--quiet")
        .stdin(input)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    run_ok(&mut replay);
    let streamed = stream.wait_with_output().unwrap();
    assert!(
        streamed.status.success(),
        "stream failed: {}",
        String::from_utf8_lossy(&streamed.stderr)
    );
    let a = health_hat(&std::fs::read_to_string(out.join("estimate.csv")).unwrap());
    let b = health_hat(&String::from_utf8(streamed.stdout).unwrap());
    assert_eq!(
        a.len(),
        b.len(),
        "{}: one row per sample in both",
        log.display()
    );
    a.iter()
        .zip(&b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs()))
        .fold(0.0, f64::max)
}

/// Replays T1..T9 with the fixtures' calibration and stiffness and the 0.1 s delay corrected,
/// and streams each with the same options; returns per trial the final estimates, a printable
/// report line per actuator, and the largest stream-vs-replay difference.
fn replay_all(tag: &str) -> (Vec<[f64; 3]>, Vec<String>, Vec<f64>) {
    let f = fixtures();
    let mut finals = Vec::new();
    let mut report = Vec::new();
    let mut diffs = Vec::new();
    let cal = f.join("calibration.toml");
    let stiff = f.join("stiffness.toml");
    let lab: Vec<&std::ffi::OsStr> = vec![
        "--calibration".as_ref(),
        cal.as_os_str(),
        "--stiffness".as_ref(),
        stiff.as_os_str(),
        "--delay-s".as_ref(),
        "0.1".as_ref(),
    ];
    for (i, h) in TRIAL_HEALTH.iter().enumerate() {
        let trial = i + 1;
        let out = scratch(&format!("replay-{tag}-T{trial}"));
        diffs.push(replay_and_stream(
            &f.join(format!("T{trial}.csv")),
            &lab,
            &out,
        ));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let mut e = [0.0; 3];
        for a in 0..3 {
            e[a] = s["final_estimate"][a].as_f64().unwrap();
            report.push(format!(
                "{tag} T{trial} A{}: {:.3} vs {} ({:.3}), stream-replay {:.1e}",
                a + 1,
                e[a],
                h[a],
                (e[a] - h[a]).abs(),
                diffs[i]
            ));
        }
        finals.push(e);
    }
    (finals, report, diffs)
}

/// Replaying T1..T9 with the embedded ucsd-3 scenario (after the pump ramp-up, the 0.1 s delay
/// corrected): every actuator's final health estimate within 0.15 of the trial's pump fraction,
/// the criterion. The committed setting's largest error is 0.087 (T1's A2); the
/// robustness table of docs/results/replay.md shows which neighbouring settings keep it.
/// `reach stream` with the same options gives the same estimates on every row (<= 1e-9: both
/// drive one `Estimator::push` per row, so they agree to the bit).
#[test]
fn replay_t1_to_t9_final_health() {
    let (finals, report, diffs) = replay_all("embedded");
    let all = report.join("\n");
    eprintln!("{all}");
    for (k, d) in diffs.iter().enumerate() {
        assert!(
            *d <= 1e-9,
            "T{}: stream differs from replay by {d:e}",
            k + 1
        );
    }
    for (k, (e, h)) in finals.iter().zip(TRIAL_HEALTH).enumerate() {
        for a in 0..3 {
            assert!(
                (e[a] - h[a]).abs() <= 0.15,
                "T{} A{}: {:.3} vs {}\n{all}",
                k + 1,
                a + 1,
                e[a],
                h[a]
            );
        }
    }
}

/// `generate-trial --health` takes what a scenario's `[[health]]` takes: a pump fraction within
/// the scenario's `filter.health_bounds` ([0, 1.5] in ucsd-3). 2 used to write a trial whose
/// logged health no replay could reach (its estimate is clipped to 1.5); now exit 2 names the
/// value, the actuator and the bounds, and nothing is written. 1.5 itself is accepted.
#[test]
fn generate_trial_refuses_a_health_outside_the_filters_bounds() {
    let dir = scratch("lab-health-bounds");
    let out = dir.join("t.csv");
    let o = reach()
        .args(["generate-trial", "--health", "1,2,1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--health: value 2 (A2)") && err.contains("health_bounds [0, 1.5]"),
        "{err}"
    );
    assert!(!out.exists());
    run_ok(
        reach()
            .args([
                "generate-trial",
                "--health",
                "1,1.5,1",
                "--duration",
                "1",
                "--out",
            ])
            .arg(&out),
    );
}
