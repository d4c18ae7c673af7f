//! End-to-end tests of the CLI conventions and input checks (issues 16 item 4, 17 items 1 and 3):
//! completions and man page, `simulate --duration/--seed`, `--out` that is a file or cannot be
//! written, each error printed once, out-of-domain values refused naming file and field, the
//! sample-period check of replay and stream, gap warnings, and the harmless variants a lab
//! produces (CRLF, byte-order mark, blank lines, unknown columns, `--strict`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn reach() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reach"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("inputs-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn trials() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/trials")
}

fn calibration() -> String {
    trials().join("calibration.toml").display().to_string()
}

/// The header and the first `rows` data rows of the committed trial T1 (12 Hz, raw columns).
fn short_log(rows: usize) -> String {
    let text = std::fs::read_to_string(trials().join("T1.csv")).unwrap();
    text.lines()
        .take(rows + 1)
        .map(|l| format!("{l}\n"))
        .collect()
}

fn run(cmd: &mut Command, stdin: Option<&[u8]>) -> Output {
    if let Some(input) = stdin {
        use std::io::Write;
        cmd.stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = cmd.spawn().unwrap();
        let mut pipe = child.stdin.take().unwrap();
        let data = input.to_vec();
        let writer = std::thread::spawn(move || {
            let _ = pipe.write_all(&data);
        });
        let out = child.wait_with_output().unwrap();
        writer.join().unwrap();
        out
    } else {
        cmd.output().unwrap()
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_status(o: &Output, code: i32, what: &str) -> String {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{what}: stderr: {e}");
    e
}

fn replay(log: &Path, extra: &[&str], out: &Path) -> Output {
    run(
        reach()
            .arg("replay")
            .arg(log)
            .args(["--calibration", &calibration(), "--quiet", "--out"])
            .arg(out)
            .args(extra),
        None,
    )
}

fn stream(input: &[u8], extra: &[&str]) -> Output {
    run(
        reach()
            .args(["stream", "--calibration", &calibration()])
            .args(extra),
        Some(input),
    )
}

/// The stream's estimate rows without the (timing-dependent) latency column.
fn stream_estimates(o: &Output) -> Vec<String> {
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string())
        .collect()
}

#[test]
fn completions_and_manual_page() {
    for (shell, mark) in [
        ("bash", "_reach()"),
        ("zsh", "#compdef reach"),
        ("fish", "complete -c reach"),
    ] {
        let o = run(reach().args(["completions", shell]), None);
        assert_status(&o, 0, shell);
        let s = String::from_utf8_lossy(&o.stdout);
        assert!(
            s.contains(mark) && s.contains("fit-stiffness"),
            "{shell}: {s}"
        );
    }
    let o = run(reach().arg("manpage"), None);
    assert_status(&o, 0, "manpage");
    let man = String::from_utf8_lossy(&o.stdout);
    assert!(man.starts_with(".ie") || man.contains(".TH reach"), "{man}");
    assert!(man.contains("simulate") && man.contains("replay"), "{man}");
    let dir = scratch("man");
    let o = run(reach().args(["man", "--out"]).arg(&dir), None);
    assert_status(&o, 0, "man --out");
    let page = std::fs::read_to_string(dir.join("reach-simulate.1")).unwrap();
    assert!(
        page.contains(".TH reach-simulate") && page.contains("duration"),
        "{page}"
    );
    assert!(dir.join("reach.1").is_file() && dir.join("reach-study-placement.1").is_file());
}

/// `--duration` sets the run length (rows of truth.csv), `--seed` the noise draws (same seed,
/// same bytes; another seed, other measurements); `--plot` with `--truth-only` is refused.
#[test]
fn simulate_duration_and_seed_overrides() {
    let dir = scratch("overrides");
    let sim = |name: &str, seed: &str| {
        let out = dir.join(name);
        let o = run(
            reach()
                .args([
                    "simulate",
                    "--truth-only",
                    "--quiet",
                    "--duration",
                    "0.2",
                    "--seed",
                    seed,
                    "--out",
                ])
                .arg(&out),
            None,
        );
        assert_status(&o, 0, name);
        (
            std::fs::read_to_string(out.join("truth.csv")).unwrap(),
            std::fs::read_to_string(out.join("measurements.csv")).unwrap(),
        )
    };
    let (truth, a) = sim("a", "7");
    // Header plus t = 0, 0.01, ..., 0.2 (the default step is 0.01 s).
    assert_eq!(truth.lines().count(), 1 + 21, "{truth}");
    let last_t: f64 = truth
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((last_t - 0.2).abs() < 1e-9, "{last_t}");
    let (_, b) = sim("b", "7");
    let (_, c) = sim("c", "8");
    assert_eq!(a, b);
    assert_ne!(a, c);

    for bad in ["-1", "nan", "0"] {
        let o = run(
            reach()
                .args([
                    "simulate",
                    "--truth-only",
                    "--quiet",
                    &format!("--duration={bad}"),
                    "--out",
                ])
                .arg(dir.join("bad")),
            None,
        );
        let e = assert_status(&o, 2, bad).to_lowercase();
        assert!(e.contains("--duration") && e.contains(bad), "{e}");
    }
    let o = run(
        reach()
            .args(["simulate", "--truth-only", "--plot", "--out"])
            .arg(dir.join("plot")),
        None,
    );
    let e = assert_status(&o, 2, "--plot --truth-only");
    assert!(e.contains("--plot") && e.contains("--truth-only"), "{e}");
    assert!(!dir.join("plot").exists());
}

/// An `--out` directory that names an existing file is bad input (exit 2), refused before any
/// work, and the file is left as it was.
#[test]
fn out_that_is_a_file_exits_2() {
    let dir = scratch("out-file");
    let file = dir.join("taken");
    std::fs::write(&file, "keep me\n").unwrap();
    let log = dir.join("log.csv");
    std::fs::write(&log, short_log(20)).unwrap();
    let f = file.to_str().unwrap();
    let cases: Vec<(&str, Output)> = vec![
        (
            "simulate",
            run(reach().args(["simulate", "--truth-only", "--out", f]), None),
        ),
        ("replay", replay(&log, &[], &file)),
        ("stream", stream(short_log(20).as_bytes(), &["--out", f])),
        (
            "study",
            run(reach().args(["study", "sensors", "--out", f]), None),
        ),
        ("manpage", run(reach().args(["manpage", "--out", f]), None)),
    ];
    for (what, o) in cases {
        let e = assert_status(&o, 2, what);
        assert!(
            e.contains(f) && e.contains("not a directory"),
            "{what}: {e}"
        );
        assert_eq!(e.lines().count(), 1, "{what}: {e}");
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me\n");
}

/// Whether this process can write into a directory without write permission (root can).
fn writes_past_permissions(dir: &Path) -> bool {
    let probe = dir.join("probe");
    let ok = std::fs::write(&probe, "x").is_ok();
    let _ = std::fs::remove_file(&probe);
    ok
}

/// An `--out` that cannot be written exits 1 with one line naming the path, the operating
/// system's reason once, and no file left behind. The unwritable places: a path under a regular
/// file (unwritable for root too), /proc, and, when not running as root, a read-only directory.
#[test]
fn unwritable_out_exits_1_with_one_line_and_no_partial_file() {
    let dir = scratch("unwritable");
    let file = dir.join("plain");
    std::fs::write(&file, "x").unwrap();
    let log = dir.join("log.csv");
    std::fs::write(&log, short_log(20)).unwrap();
    let markers = trials().join("markers.csv");
    let under_file = file.join("sub");
    let mut cases: Vec<(String, PathBuf, Output)> = vec![
        (
            "simulate under a file".into(),
            under_file.clone(),
            run(
                reach()
                    .args([
                        "simulate",
                        "--truth-only",
                        "--quiet",
                        "--duration",
                        "0.05",
                        "--out",
                    ])
                    .arg(&under_file),
                None,
            ),
        ),
        (
            "calibrate under a file".into(),
            under_file.join("cal.toml"),
            run(
                reach()
                    .arg("calibrate")
                    .arg(&markers)
                    .arg("--out")
                    .arg(under_file.join("cal.toml")),
                None,
            ),
        ),
        (
            "replay into /proc".into(),
            PathBuf::from("/proc/reach-test-out"),
            replay(&log, &[], Path::new("/proc/reach-test-out")),
        ),
    ];
    let ro = dir.join("read-only");
    std::fs::create_dir_all(&ro).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    }
    let root = writes_past_permissions(&ro);
    if root {
        eprintln!("running as root: the read-only directory case is covered by the cases above");
    } else {
        let out = ro.join("out");
        let o = run(
            reach()
                .args([
                    "simulate",
                    "--truth-only",
                    "--quiet",
                    "--duration",
                    "0.05",
                    "--out",
                ])
                .arg(&out),
            None,
        );
        cases.push(("simulate into a read-only directory".into(), out.clone(), o));
        let target = ro.join("cal.toml");
        let o = run(
            reach()
                .arg("calibrate")
                .arg(&markers)
                .arg("--out")
                .arg(&target),
            None,
        );
        cases.push(("calibrate into a read-only directory".into(), target, o));
    }
    for (what, path, o) in &cases {
        let e = assert_status(o, 1, what);
        let errors: Vec<&str> = e.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{what}: {e}");
        let line = errors[0];
        assert!(
            line.contains(&path.display().to_string())
                || line.contains(&file.display().to_string()),
            "{what}: {line}"
        );
        // The OS reason ("(os error N)") appears once.
        assert_eq!(line.matches("os error").count(), 1, "{what}: {line}");
    }
    // Nothing left behind: the scratch directory holds only what the test put there.
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["log.csv", "plain", "read-only"]);
    assert_eq!(std::fs::read_dir(&ro).unwrap().count(), 0);
    assert!(!Path::new("/proc/reach-test-out").exists());
}

/// Every file of `dir` with its bytes (a symbolic link as its target's name), by name.
fn dir_contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            let bytes = match std::fs::read_link(e.path()) {
                Ok(target) => target.display().to_string().into_bytes(),
                Err(_) => std::fs::read(e.path()).unwrap(),
            };
            (name, bytes)
        })
        .collect();
    v.sort();
    v
}

/// A run whose output set fails part-way (its `run.mcap` a link to a file in /proc, where no
/// file can be created, even by root; the CSVs come before it) exits 1 naming the path, and
/// leaves the directory as the earlier run left it: every file byte for byte, the figures that
/// run drew (which a run without --plot removes) too, no new file and no temporary. The files
/// of a run used to be renamed into place one by one, so the CSVs were the new run's beside
/// the old summary.json. For `simulate` and `replay` alike.
#[test]
fn a_run_whose_outputs_fail_part_way_leaves_the_earlier_run_as_it_was() {
    let dir = scratch("set");
    let blocked = Path::new("/proc/version");
    assert!(blocked.is_file());
    let log = dir.join("log.csv");
    std::fs::write(&log, short_log(30)).unwrap();
    let simulate = |out: &Path, seed: &str, extra: &[&str]| {
        run(
            reach()
                .args(["simulate", "--quiet", "--duration", "0.3", "--seed", seed])
                .args(extra)
                .arg("--out")
                .arg(out),
            None,
        )
    };
    type Second<'a> = Box<dyn Fn(&Path) -> Output + 'a>;
    let cases: [(&str, Second); 2] = [
        ("simulate", Box::new(|out: &Path| simulate(out, "2", &[]))),
        (
            "replay",
            Box::new(|out: &Path| replay(&log, &["--delay-s", "0.05"], out)),
        ),
    ];
    for (what, second) in cases {
        let out = dir.join(what);
        let first = match what {
            "simulate" => simulate(&out, "1", &["--plot"]),
            _ => replay(&log, &["--plot"], &out),
        };
        assert_status(&first, 0, what);
        assert!(out.join("health.svg").exists() && out.join("estimate.csv").exists());
        std::fs::remove_file(out.join("run.mcap")).unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(blocked, out.join("run.mcap")).unwrap();
        let before = dir_contents(&out);
        let o = second(&out);
        let e = assert_status(&o, 1, what);
        let errors: Vec<&str> = e.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{what}: {e}");
        assert!(
            errors[0].contains(&out.display().to_string()) && errors[0].contains("/proc/version"),
            "{what}: {e}"
        );
        assert!(!e.contains("panicked"), "{what}: {e}");
        assert!(
            dir_contents(&out) == before,
            "{what}: the earlier run's files changed: {:?}",
            dir_contents(&out)
                .iter()
                .filter(|f| !before.contains(f))
                .map(|f| &f.0)
                .collect::<Vec<_>>()
        );
        // Not vacuous: without the blocked file the same run replaces them.
        std::fs::remove_file(out.join("run.mcap")).unwrap();
        assert_status(&second(&out), 0, what);
        let after = dir_contents(&out);
        assert!(
            !after.iter().any(|(n, _)| n == "health.svg"),
            "{what}: stale figure kept"
        );
        let changed =
            |name: &str| after.iter().find(|f| f.0 == name) != before.iter().find(|f| f.0 == name);
        assert!(changed("estimate.csv") && changed("summary.json"), "{what}");
    }
}

/// A missing input file's OS reason is printed once.
#[test]
fn each_error_is_printed_once() {
    let o = run(
        reach().args(["simulate", "--config", "/nonexistent/scenario.toml"]),
        None,
    );
    let e = assert_status(&o, 2, "missing config");
    assert_eq!(e.lines().count(), 1, "{e}");
    assert_eq!(e.matches("os error").count(), 1, "{e}");
    assert_eq!(e.matches("/nonexistent/scenario.toml").count(), 1, "{e}");
}

/// Out-of-domain values exit 2 naming the file (or option) and the field.
#[test]
fn out_of_domain_values_exit_2_naming_file_and_field() {
    let dir = scratch("domain");
    let log = dir.join("log.csv");
    std::fs::write(&log, short_log(20)).unwrap();
    let l = log.to_str().unwrap();
    let cal = calibration();

    for value in ["nan", "inf", "-0.5"] {
        let sc = dir.join(format!("health-{value}.toml"));
        std::fs::write(
            &sc,
            format!("[[health]]\nactuator = 1\ntime = 1.0\nvalue = {value}\n"),
        )
        .unwrap();
        let o = run(
            reach()
                .args(["simulate", "--truth-only", "--config"])
                .arg(&sc)
                .arg("--out")
                .arg(dir.join("o")),
            None,
        );
        let e = assert_status(&o, 2, value);
        assert!(
            e.contains(&sc.display().to_string()) && e.contains("health[0].value"),
            "{e}"
        );
    }

    for scale in ["[1.0, 0.0, 1.0]", "[1.0, -2.0, 1.0]", "[1.0, nan, 1.0]"] {
        let st = dir.join("stiffness.toml");
        std::fs::write(&st, format!("scale = {scale}\n")).unwrap();
        let s = st.to_str().unwrap();
        let o = replay(&log, &["--stiffness", s], &dir.join("o"));
        let e = assert_status(&o, 2, scale);
        assert!(e.contains(s) && e.contains("scale[1]"), "{e}");
        let o = stream(short_log(20).as_bytes(), &["--stiffness", s]);
        let e = assert_status(&o, 2, scale);
        assert!(e.contains(s) && e.contains("scale[1]"), "{e}");
    }

    for delay in ["-0.1", "nan", "inf"] {
        let arg = format!("--delay-s={delay}");
        let cases = [
            ("replay", replay(&log, &[&arg], &dir.join("o"))),
            ("stream", stream(short_log(20).as_bytes(), &[&arg])),
            (
                "fit-stiffness",
                run(
                    reach().args(["fit-stiffness", l, "--calibration", &cal, &arg]),
                    None,
                ),
            ),
        ];
        for (what, o) in cases {
            let e = assert_status(&o, 2, &format!("{what} {arg}")).to_lowercase();
            assert!(e.contains("--delay-s") && e.contains(delay), "{what}: {e}");
        }
    }

    // A calibration for two sensors against a log with three raw columns.
    let full = std::fs::read_to_string(trials().join("calibration.toml")).unwrap();
    let two = full[..full.rfind("[[sensor]]").unwrap()].to_string();
    let cal2 = dir.join("cal2.toml");
    std::fs::write(&cal2, two).unwrap();
    let c2 = cal2.to_str().unwrap();
    let o = run(
        reach()
            .args(["replay", l, "--quiet", "--calibration", c2, "--out"])
            .arg(dir.join("o")),
        None,
    );
    let e = assert_status(&o, 2, "replay cal2");
    assert!(
        e.contains(c2) && e.contains(l) && e.contains("2 sensors") && e.contains("3 raw columns"),
        "{e}"
    );
    let o = run(
        reach().args(["fit-stiffness", l, "--calibration", c2]),
        None,
    );
    let e = assert_status(&o, 2, "fit-stiffness cal2");
    assert!(e.contains(c2) && e.contains("2 sensors"), "{e}");
    let o = run(
        reach().args(["stream", "--calibration", c2]),
        Some(short_log(20).as_bytes()),
    );
    let e = assert_status(&o, 2, "stream cal2");
    assert!(
        e.contains("<stdin>") && e.contains("line 1") && e.contains("2 sensors"),
        "{e}"
    );
}

/// The log with its times scaled by `k` (so at `1/k` times the rate).
fn rescaled(text: &str, k: f64) -> String {
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for l in lines {
        let (t, rest) = l.split_once(',').unwrap();
        out.push_str(&format!("{},{rest}\n", t.parse::<f64>().unwrap() * k));
    }
    out
}

/// A log at another rate than the scenario's run.dt is refused by replay (whole-log median) and
/// by stream (median of the first intervals, or of all of a short stream), both exit 2; a log
/// 0.5 % off the rate (inside the 1 % tolerance) is accepted by both.
#[test]
fn sample_period_mismatch_exits_2_in_replay_and_stream() {
    let dir = scratch("period");
    for (k, ok) in [(0.5, false), (1.03, false), (1.005, true)] {
        let text = rescaled(&short_log(20), k);
        let log = dir.join(format!("log-{k}.csv"));
        std::fs::write(&log, &text).unwrap();
        let o = replay(&log, &[], &dir.join("o"));
        let s = stream(text.as_bytes(), &[]);
        if ok {
            assert_status(&o, 0, "replay within tolerance");
            assert_status(&s, 0, "stream within tolerance");
            continue;
        }
        let e = assert_status(&o, 2, "replay");
        assert!(
            e.contains(&log.display().to_string()) && e.contains("run.dt") && e.contains("1 %"),
            "{e}"
        );
        let e = assert_status(&s, 2, "stream");
        assert!(
            e.contains("<stdin>") && e.contains("run.dt") && e.contains("1 %"),
            "{e}"
        );
        // A stream of three rows (two intervals) is checked at its end.
        let short: String = text.lines().take(4).map(|l| format!("{l}\n")).collect();
        let e = assert_status(&stream(short.as_bytes(), &[]), 2, "short stream");
        assert!(e.contains("run.dt"), "{e}");
    }
}

/// The log with its times scaled by `rate` and each stamp moved by up to `jitter` seconds (a
/// fixed pseudo-random pattern, the same for every call), as a lab clock stamps its samples.
fn jittered(text: &str, rate: f64, jitter: f64) -> String {
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for (k, l) in lines.enumerate() {
        let (t, rest) = l.split_once(',').unwrap();
        let s = ((k * 7919 + 13) % 201) as f64 / 100.0 - 1.0;
        let t = (t.parse::<f64>().unwrap() * rate + jitter * s).max(0.0);
        out.push_str(&format!("{t},{rest}\n"));
    }
    out
}

/// The named numeric columns of a CSV table, by row.
fn table_columns(text: &str, prefixes: &[&str]) -> Vec<Vec<f64>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols: Vec<usize> = (0..header.len())
        .filter(|&i| prefixes.iter().any(|p| header[i].starts_with(p)))
        .collect();
    assert!(!cols.is_empty(), "{header:?}");
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            cols.iter()
                .map(|&i| c[i].parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect()
}

/// One estimator, one clock policy: the same jittery log gets the same answer from replay and
/// from stream, both accepting it with the same estimates bit for bit, or both refusing it
/// (exit 2) for the same reason. A jittery clock passed replay (the median of all its
/// intervals) and failed the stream (the median of its first five), or the other way round. At
/// the documented tolerance (the right rate, every stamp within ±10 % of a period of its
/// nominal time) both accept; 3 % off the rate, both refuse whatever the jitter.
#[test]
fn a_jittery_clock_gets_one_answer_from_replay_and_stream() {
    let dir = scratch("jitter");
    let plain = short_log(40);
    let dt = 1.0 / 12.0;
    for (rate, jitter, accepted) in [
        (1.0, 0.0, true),
        (1.0, 0.03, true),
        (1.0, 0.06, true),
        (1.0, 0.10, true),
        (1.005, 0.05, true),
        (1.03, 0.10, false),
        (0.97, 0.05, false),
    ] {
        let what = format!("rate x {rate}, jitter ±{} % of a period", 100.0 * jitter);
        let text = jittered(&plain, rate, jitter * dt);
        let log = dir.join(format!("log-{rate}-{jitter}.csv"));
        std::fs::write(&log, &text).unwrap();
        let out = dir.join(format!("out-{rate}-{jitter}"));
        let o = replay(&log, &[], &out);
        let s = stream(text.as_bytes(), &[]);
        let (re, se) = (stderr(&o), stderr(&s));
        match (o.status.code(), s.status.code()) {
            (Some(0), Some(0)) => {
                let est = std::fs::read_to_string(out.join("estimate.csv")).unwrap();
                let cols = ["t", "health_hat_", "health_sd_", "nis"];
                let (a, b) = (
                    table_columns(&est, &cols),
                    table_columns(&String::from_utf8_lossy(&s.stdout), &cols),
                );
                assert_eq!(a.len(), b.len(), "{what}: one row per sample in both");
                for (x, y) in a.iter().zip(&b) {
                    assert!(
                        x.iter()
                            .zip(y)
                            .all(|(u, v)| u.to_bits() == v.to_bits() || u.is_nan() && v.is_nan()),
                        "{what}: replay {x:?} and stream {y:?} differ"
                    );
                }
            }
            (Some(2), Some(2)) => {
                let reason = |e: &str, name: &str| {
                    let line = e.lines().find(|l| l.starts_with("error: ")).unwrap_or(e);
                    line.split_once(&format!("{name}: "))
                        .map_or(line.to_string(), |(_, r)| r.to_string())
                };
                let (a, b) = (
                    reason(&re, &log.display().to_string()),
                    reason(&se, "<stdin>"),
                );
                assert!(a.contains("run.dt"), "{what}: {a}");
                assert_eq!(
                    a, b,
                    "{what}: replay and stream refuse for different reasons"
                );
                assert!(!out.join("estimate.csv").exists(), "{what}");
            }
            (r, st) => {
                panic!("{what}: replay exits {r:?}, stream {st:?}\nreplay: {re}\nstream: {se}")
            }
        }
        assert_eq!(o.status.success(), accepted, "{what}: {re}");
    }
}

/// A gap of many periods is warned about on stderr and its missing samples counted: 20 rows
/// removed from a 12 Hz log give one gap of 21 periods, so 20 gap samples in both summaries.
#[test]
fn gaps_are_warned_about_and_counted() {
    let dir = scratch("gaps");
    let full = short_log(60);
    let text: String = full
        .lines()
        .enumerate()
        .filter(|(i, _)| !(21..=40).contains(i))
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let log = dir.join("gap.csv");
    std::fs::write(&log, &text).unwrap();
    let out = dir.join("replay");
    let o = run(
        reach()
            .arg("replay")
            .arg(&log)
            .args(["--calibration", &calibration(), "--out"])
            .arg(&out),
        None,
    );
    let e = assert_status(&o, 0, "replay");
    assert_eq!(e.matches("warning: a gap").count(), 1, "{e}");
    assert!(
        e.contains("21 sample periods") && e.contains("20 gap samples"),
        "{e}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["gap_samples"].as_u64(), Some(20), "{s}");

    let sout = dir.join("stream");
    let o = stream(text.as_bytes(), &["--out", sout.to_str().unwrap()]);
    let e = assert_status(&o, 0, "stream");
    // The row after the gap is data row 21, line 22 of the input.
    assert!(e.contains("<stdin>: line 22: warning: a gap"), "{e}");
    assert!(e.contains("20 gap samples"), "{e}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sout.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["counters"]["gap_samples"].as_u64(), Some(20), "{s}");
}

/// The log with an extra `temp_C` column after `t` (values that would change the estimate if
/// they were read as a sensor).
fn with_extra_column(text: &str) -> String {
    let mut out = String::new();
    for (i, l) in text.lines().enumerate() {
        let (t, rest) = l.split_once(',').unwrap();
        let extra = if i == 0 {
            "temp_C".to_string()
        } else {
            format!("{}", 20 + i)
        };
        out.push_str(&format!("{t},{extra},{rest}\n"));
    }
    out
}

fn quoted_names(text: &str) -> String {
    let (header, rows) = text.split_once('\n').unwrap();
    let names: Vec<String> = header.split(',').map(|c| format!("\"{c}\"")).collect();
    format!("{}\n{rows}", names.join(","))
}

fn quoted_cells(text: &str) -> String {
    text.lines()
        .map(|l| {
            let cells: Vec<String> = l.split(',').map(|c| format!("\"{c}\"")).collect();
            cells.join(",") + "\n"
        })
        .collect()
}

/// CRLF endings, a UTF-8 byte-order mark, trailing blank lines, RFC 4180 double quotes (R's
/// `write.csv` on the names, pandas' `QUOTE_ALL` on every cell) and an unknown column give the
/// same estimates as the plain log, in replay and in stream; the unknown column is named on
/// stderr, and `--strict` refuses it (exit 2).
#[test]
fn harmless_variants_give_the_plain_estimates() {
    let dir = scratch("variants");
    let plain = short_log(24);
    let variants = [
        ("crlf", plain.replace('\n', "\r\n")),
        ("bom", format!("\u{feff}{plain}")),
        ("blank", format!("{plain}\n\n \r\n\n")),
        ("r-names", quoted_names(&plain)),
        ("quote-all", quoted_cells(&plain)),
        ("extra", with_extra_column(&plain)),
        (
            "all",
            format!(
                "\u{feff}{}\r\n\r\n",
                with_extra_column(&plain).replace('\n', "\r\n")
            ),
        ),
    ];
    let replay_estimate = |name: &str, text: &str, extra: &[&str]| -> (Output, Option<String>) {
        let log = dir.join(format!("{name}.csv"));
        std::fs::write(&log, text).unwrap();
        let out = dir.join(format!("out-{name}"));
        let o = replay(&log, extra, &out);
        let est = std::fs::read_to_string(out.join("estimate.csv")).ok();
        (o, est)
    };
    let (o, base) = replay_estimate("plain", &plain, &[]);
    assert_status(&o, 0, "plain replay");
    let base = base.unwrap();
    let s = stream(plain.as_bytes(), &[]);
    assert_status(&s, 0, "plain stream");
    let base_stream = stream_estimates(&s);
    assert_eq!(base_stream.len(), 1 + 24);
    for (name, text) in &variants {
        let (o, est) = replay_estimate(name, text, &[]);
        let e = assert_status(&o, 0, name);
        assert_eq!(est.as_deref(), Some(base.as_str()), "replay {name}");
        let s = stream(text.as_bytes(), &[]);
        let se = assert_status(&s, 0, name);
        assert_eq!(stream_estimates(&s), base_stream, "stream {name}");
        let named = name == &"extra" || name == &"all";
        assert_eq!(
            e.contains("ignoring unknown column(s) temp_C"),
            named,
            "replay {name}: {e}"
        );
        assert_eq!(
            se.contains("ignoring unknown column(s) temp_C"),
            named,
            "stream {name}: {se}"
        );
        if named {
            let (o, _) = replay_estimate(&format!("{name}-strict"), text, &["--strict"]);
            let e = assert_status(&o, 2, "replay --strict");
            assert!(
                e.contains("temp_C") && e.contains("line 1") && e.contains("--strict"),
                "{e}"
            );
            let s = stream(text.as_bytes(), &["--strict"]);
            let e = assert_status(&s, 2, "stream --strict");
            assert!(e.contains("<stdin>") && e.contains("temp_C"), "{e}");
        }
    }
}

/// A log that starts before the gait (t < 0) is refused at its line, in replay and stream, and
/// replay leaves no output behind (the MCAP writer cannot take a negative log time, and the
/// CSVs used to be written before it failed).
#[test]
fn negative_times_exit_2_naming_the_line() {
    let dir = scratch("negative-time");
    let log = dir.join("neg.csv");
    let text = short_log(30);
    let mut lines: Vec<&str> = text.lines().collect();
    let first = lines[1].split_once(',').unwrap().1.to_string();
    let shifted = format!("-0.5,{first}");
    lines[1] = &shifted;
    std::fs::write(&log, lines.join("\n") + "\n").unwrap();
    let out = dir.join("out");
    let e = assert_status(&replay(&log, &[], &out), 2, "replay");
    assert!(
        e.contains("neg.csv") && e.contains("line 2") && e.contains("negative"),
        "{e}"
    );
    assert!(!out.exists(), "replay left {}", out.display());
    let e = assert_status(
        &stream((lines.join("\n") + "\n").as_bytes(), &[]),
        0,
        "stream",
    );
    assert!(e.contains("line 2") && e.contains("negative"), "{e}");
}

/// A filter whose every step fails even after the recovery (here a modal-rate prior of
/// 1e4 rad/s on the lab fish, which puts sigma points where the model cannot step) still
/// completes the run (its outputs say what happened) but warns on stderr, also under --quiet,
/// instead of reporting only a rating. (A calibration that maps raw outputs to 1e300 rad did
/// this until such angles became bad rows.)
#[test]
fn skipped_steps_are_warned_about() {
    let dir = scratch("skipped-steps");
    let log = dir.join("short.csv");
    std::fs::write(&log, short_log(40)).unwrap();
    let o = run(reach().args(["scenario", "ucsd-3"]), None);
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("\np0_angular_rate_sd = 0.1 "), "{text}");
    let cfg = dir.join("wild.toml");
    std::fs::write(
        &cfg,
        text.replace("\np0_angular_rate_sd = 0.1 ", "\np0_angular_rate_sd = 1e4 "),
    )
    .unwrap();
    let out = dir.join("out");
    let o = run(
        reach()
            .arg("replay")
            .arg(&log)
            .arg("--calibration")
            .arg(trials().join("calibration.toml"))
            .arg("--config")
            .arg(&cfg)
            .args(["--quiet", "--out"])
            .arg(&out),
        None,
    );
    let e = assert_status(&o, 0, "replay");
    assert!(
        e.contains("warning") && e.contains("skipped") && e.contains("short.csv"),
        "{e}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["skipped_steps"].as_u64().unwrap() > 0, "{summary}");
    // Every step skipped: the estimate is the prior, which matches the log's constant health
    // labels, yet no estimation was done, so the run is not rated on it.
    assert_eq!(summary["rating"], "poor", "{summary}");
    // The committed calibration gives no such warning.
    let o = replay(&log, &[], &dir.join("good"));
    let e = assert_status(&o, 0, "replay, good calibration");
    assert!(!e.contains("skipped"), "{e}");
}

/// A model too fine to step (its explicit stability limit asks for more than 1e5 sub-steps per
/// step, or the truth has more than 1 000 elements) is refused up front with exit 2 naming the
/// section, for the truth and for the filter model; before, 1 000 elements per segment panicked
/// in the stepper after 20 s of building dense matrices.
#[test]
fn models_too_fine_to_step_exit_2() {
    let dir = scratch("too-fine");
    let cases = [
        (
            "[truth]\nelements_per_segment = 100\n",
            "`truth`",
            "sub-steps",
        ),
        (
            "[truth]\nelements_per_segment = 1000\n",
            "`truth`",
            "at most 1000",
        ),
        (
            "[filter_model]\nelements_per_segment = 100\n",
            "`filter_model`",
            "sub-steps",
        ),
    ];
    for (k, (text, field, what)) in cases.iter().enumerate() {
        let sc = dir.join(format!("fine-{k}.toml"));
        std::fs::write(&sc, text).unwrap();
        let out = dir.join(format!("o{k}"));
        let o = run(
            reach()
                .args(["simulate", "--config"])
                .arg(&sc)
                .arg("--out")
                .arg(&out),
            None,
        );
        let e = assert_status(&o, 2, text);
        assert!(
            e.contains(&sc.display().to_string()) && e.contains(field) && e.contains(what),
            "{e}"
        );
        assert!(!out.exists());
    }
}

/// A stiffness file whose scale count does not fit the fish is named in the error (not the log
/// or the scenario), in replay and stream.
#[test]
fn a_stiffness_file_of_the_wrong_length_is_named() {
    let dir = scratch("stiffness-count");
    let log = dir.join("log.csv");
    std::fs::write(&log, short_log(20)).unwrap();
    let st = dir.join("two.toml");
    std::fs::write(&st, "scale = [1.0, 1.0]\n").unwrap();
    let s = st.to_str().unwrap();
    let e = assert_status(
        &replay(&log, &["--stiffness", s], &dir.join("o")),
        2,
        "replay",
    );
    assert!(e.contains(s) && e.contains("2 scales"), "{e}");
    let e = assert_status(
        &stream(short_log(20).as_bytes(), &["--stiffness", s]),
        2,
        "stream",
    );
    assert!(e.contains(s) && e.contains("2 scales"), "{e}");
}

/// A bend log of some actuators only (bend_1, bend_3, bend_5) without a scenario says how to read
/// it; with the scenario that places those sensors it replays.
#[test]
fn a_log_of_some_actuators_points_to_config() {
    let dir = scratch("sparse-bend");
    let log = dir.join("b135.csv");
    let mut text = String::from("t,bend_1,bend_3,bend_5\n");
    for k in 0..100 {
        text.push_str(&format!("{:.2},0.01,0.02,0.01\n", k as f64 * 0.01));
    }
    std::fs::write(&log, text).unwrap();
    let o = run(
        reach()
            .arg("replay")
            .arg(&log)
            .args(["--quiet", "--out"])
            .arg(dir.join("o1")),
        None,
    );
    let e = assert_status(&o, 2, "no --config");
    assert!(e.contains("b135.csv") && e.contains("--config"), "{e}");
    let sc = dir.join("s135.toml");
    std::fs::write(&sc, "[[sensors]]\nkind = \"bend\"\nactuators = [1, 3, 5]\n").unwrap();
    let o = run(
        reach()
            .arg("replay")
            .arg(&log)
            .arg("--config")
            .arg(&sc)
            .args(["--quiet", "--out"])
            .arg(dir.join("o2")),
        None,
    );
    assert_status(&o, 0, "with --config");
}

/// A gap beyond the estimator's 10 s is an error, and no warning before it claims that the
/// filter predicts through it.
#[test]
fn a_gap_beyond_the_limit_is_an_error_without_a_contradicting_warning() {
    let dir = scratch("huge-gap");
    let text = short_log(30);
    let shifted: String = text
        .lines()
        .enumerate()
        .map(|(k, l)| {
            if k > 20 {
                let (t, rest) = l.split_once(',').unwrap();
                format!("{},{rest}\n", t.parse::<f64>().unwrap() + 100.0)
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let log = dir.join("gap.csv");
    std::fs::write(&log, shifted).unwrap();
    let e = assert_status(&replay(&log, &[], &dir.join("o")), 2, "replay");
    assert!(
        e.contains("more than the 10 s") && e.contains("line 22"),
        "{e}"
    );
    assert!(!e.contains("warning"), "{e}");
}

/// A duration beyond the 2e6-step bound of `run.duration` is refused as the option, before any
/// record is allocated or any file written (it used to abort out of memory).
#[test]
fn huge_durations_exit_2_before_anything_is_written() {
    let dir = scratch("huge-duration");
    let study = dir.join("study");
    let trial = dir.join("x.csv");
    let cases: [Vec<std::ffi::OsString>; 3] = [
        vec![
            "study".into(),
            "sensors".into(),
            "--quiet".into(),
            "--jobs".into(),
            "1".into(),
            "--shard".into(),
            "15/15".into(),
            "--out".into(),
            study.clone().into(),
        ],
        vec![
            "generate-trial".into(),
            "--health".into(),
            "1,1,1".into(),
            "--out".into(),
            trial.clone().into(),
        ],
        vec![
            "observability".into(),
            "--sensor".into(),
            "bend".into(),
            "--placements".into(),
            "S1".into(),
        ],
    ];
    for args in cases {
        let o = run(reach().args(&args).args(["--duration", "1e12"]), None);
        let e = assert_status(&o, 2, &format!("{args:?}"));
        assert!(
            e.contains("--duration") && e.contains("2e6 steps") && e.contains("reach stream"),
            "{e}"
        );
    }
    assert!(!study.exists() && !trial.exists());
    // 3e6 steps of the default's 0.01 s: within the former 1e8, but some 4 GB of records
    // (`simulate --duration 9e5` aborted allocating). The option and the scenario key alike.
    let sim = dir.join("sim");
    let cfg = dir.join("long.toml");
    std::fs::write(&cfg, "[run]\nduration = 30000.0\n").unwrap();
    for (args, says) in [
        (
            ["--duration", "30000"],
            "--duration: must be a number of seconds",
        ),
        (
            ["--config", cfg.to_str().unwrap()],
            "run.duration`: 30000 s at dt = 0.01 s is 3e6 steps, more than 2e6",
        ),
    ] {
        let o = run(
            reach()
                .args(["simulate", "--quiet"])
                .args(args)
                .arg("--out")
                .arg(&sim),
            None,
        );
        let e = assert_status(&o, 2, says);
        assert!(e.contains(says) && e.contains("1.3 kB a step"), "{e}");
    }
    assert!(!sim.exists());
}

/// generate-trial writes its log, truth sidecar and markers all or none: an output path that
/// cannot be written is refused (exit 2, naming it) before the trial is simulated.
#[test]
fn generate_trial_writes_all_outputs_or_none() {
    let dir = scratch("trial-outputs");
    let gen_trial = |out: &Path, extra: &[&std::ffi::OsStr]| {
        run(
            reach()
                .args(["generate-trial", "--health", "1,1,1", "--duration", "0.2"])
                .arg("--out")
                .arg(out)
                .args(extra),
            None,
        )
    };
    let a = dir.join("a.csv");
    let markers = dir.join("nope/m.csv");
    let o = gen_trial(&a, &["--markers".as_ref(), markers.as_os_str()]);
    let e = assert_status(&o, 2, "markers in a missing directory");
    assert!(e.contains(&markers.display().to_string()), "{e}");
    let b = dir.join("b.csv");
    std::fs::create_dir(dir.join("b.csv.truth.toml")).unwrap();
    let o = gen_trial(&b, &[]);
    let e = assert_status(&o, 2, "a directory where the sidecar goes");
    assert!(e.contains("b.csv.truth.toml: is a directory"), "{e}");
    let mut left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    left.sort();
    assert_eq!(left, ["b.csv.truth.toml"]);
}

/// A trial of the 5-actuator paper fish has no pump flows to write (the pump capacities are the
/// lab fish's): its log leaves the flow columns out instead of writing NaN.
#[test]
fn generate_trial_of_a_five_actuator_fish_writes_no_nan() {
    let dir = scratch("trial-five");
    let cfg = dir.join("d02.toml");
    std::fs::write(&cfg, "[run]\nduration = 0.2\n").unwrap();
    let out = dir.join("gp.csv");
    let o = run(
        reach()
            .args(["generate-trial", "--health", "1,1,1,1,1", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(&out),
        None,
    );
    assert_status(&o, 0, "five actuators");
    let log = std::fs::read_to_string(&out).unwrap();
    assert!(log.starts_with("t,raw_1,"), "{log}");
    assert!(!log.lines().next().unwrap().contains("flow_"), "{log}");
    assert!(!log.contains("NaN"), "{log}");
}

/// An error about the stiffness scales names the stiffness file's own key, `scale`: it said
/// "field `stiffness_scale`", the estimator's name, which the file does not have.
#[test]
fn a_stiffness_count_error_names_the_files_key() {
    let dir = scratch("stiffness-key");
    let log = dir.join("log.csv");
    std::fs::write(&log, short_log(20)).unwrap();
    let st = dir.join("four.toml");
    std::fs::write(&st, "scale = [1.0, 1.0, 1.0, 1.0]\n").unwrap();
    let s = st.to_str().unwrap();
    let want = format!("{s}: field `scale`: 4 scales for a fish with 3 actuators");
    let e = assert_status(
        &replay(&log, &["--stiffness", s], &dir.join("o")),
        2,
        "replay",
    );
    assert!(e.contains(&want), "{e}");
    assert!(!dir.join("o").exists());
    let e = assert_status(
        &stream(short_log(20).as_bytes(), &["--stiffness", s]),
        2,
        "stream",
    );
    assert!(e.contains(&want), "{e}");
}

/// A GPS log in another frame (a motion-capture frame whose origin is not the fish's start)
/// gets a warning naming the offset from replay and stream alike, and the same log in the
/// simulation's frame gets none. The shift, 3 m and -2 m, is two body lengths and more off.
#[test]
fn a_gps_log_in_another_frame_is_warned_about() {
    let dir = scratch("gps-frame");
    let scenario =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/gps-linear.toml");
    let sim = dir.join("sim");
    let o = run(
        reach()
            .args(["simulate", "--quiet", "--duration", "2", "--config"])
            .arg(&scenario)
            .arg("--out")
            .arg(&sim),
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let shifted: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let cells: Vec<&str> = l.split(',').collect();
            if i == 0 || cells[1].is_empty() {
                return format!("{l}\n");
            }
            let x: f64 = cells[1].parse().unwrap();
            let y: f64 = cells[2].parse().unwrap();
            format!("{},{},{}\n", cells[0], x + 3.0, y - 2.0)
        })
        .collect();
    let right = dir.join("right.csv");
    let moved = dir.join("moved.csv");
    std::fs::write(&right, &text).unwrap();
    std::fs::write(&moved, &shifted).unwrap();
    for (log, warns) in [(&right, false), (&moved, true)] {
        let replay = run(
            reach()
                .arg("replay")
                .arg(log)
                .arg("--config")
                .arg(&scenario)
                .args(["--quiet", "--out"])
                .arg(dir.join("out")),
            None,
        );
        let bytes = std::fs::read(log).unwrap();
        let stream = run(
            reach()
                .args(["stream", "--quiet", "--config"])
                .arg(&scenario),
            Some(&bytes),
        );
        for (what, o) in [("replay", &replay), ("stream", &stream)] {
            assert!(
                o.status.success(),
                "{what}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            let e = String::from_utf8_lossy(&o.stderr);
            let said = e
                .lines()
                .filter(|l| l.contains("warning: the GPS fixes of the first 1 s"))
                .collect::<Vec<_>>();
            assert_eq!(
                said.len(),
                usize::from(warns),
                "{what} {}: {e}",
                log.display()
            );
            if warns {
                assert!(
                    said[0].contains("from the origin where the filter's fish starts")
                        && said[0].contains("world frame"),
                    "{what}: {}",
                    said[0]
                );
            }
        }
    }
}
