//! End-to-end tests of what the second bad-input sweep (2026-12-23) found mishandled: a panic
//! on a log too short to fit, outputs that overwrote their own inputs or mixed two runs,
//! temporaries left behind, lab variants refused (a byte-order mark on a markers file, blank
//! lines before a header), and values accepted that meant nothing (`S11`, a billion steps per
//! sample, an output file in a directory that does not exist). Each case exits 2 before any
//! work and names the option or file, or is accepted as the plain file is.

use std::path::Path;
use std::process::Output;

use crate::cli::{head_of_t1, reach, scratch, status, trials};

/// `reach replay LOG --calibration <committed> --quiet --out OUT`.
fn replay_calibrated(log: &Path, out: &Path) -> Output {
    reach()
        .arg("replay")
        .arg(log)
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .arg("--quiet")
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// `reach fit-stiffness LOG --calibration <committed> EXTRA... [--out OUT]`.
fn fit_calibrated(log: &Path, out: Option<&Path>, extra: &[&str]) -> Output {
    let mut c = reach();
    c.arg("fit-stiffness")
        .arg(log)
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .args(extra);
    if let Some(out) = out {
        c.arg("--out").arg(out);
    }
    c.output().unwrap()
}

/// `reach simulate --quiet --config DIR/NAME.toml --out OUT EXTRA...`, with `toml` written to
/// DIR/NAME.toml first.
fn simulate_toml(dir: &Path, name: &str, toml: &str, out: &Path, extra: &[&str]) -> Output {
    let sc = dir.join(format!("{name}.toml"));
    std::fs::write(&sc, toml).unwrap();
    reach()
        .args(["simulate", "--quiet", "--config"])
        .arg(&sc)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_log_too_short_to_fit_exits_2_instead_of_panicking() {
    let dir = scratch("refusals-fit-short");
    let log = dir.join("short.csv");
    // 40 rows at 12 Hz end at 3.25 s, inside the ucsd-3 gait's ramp and settling period.
    std::fs::write(&log, head_of_t1(40)).unwrap();
    let o = fit_calibrated(&log, None, &[]);
    let e = status(&o, 2, "fit-stiffness on 40 rows");
    assert!(
        e.contains(log.to_str().unwrap()) && e.contains("gait period") && !e.contains("panicked"),
        "{e}"
    );
}

#[test]
fn outputs_that_would_overwrite_an_input_exit_2_and_leave_it() {
    let dir = scratch("refusals-clobber");
    let markers = dir.join("m.csv");
    std::fs::copy(trials().join("markers.csv"), &markers).unwrap();
    let before = std::fs::read(&markers).unwrap();
    let o = reach()
        .arg("calibrate")
        .arg(&markers)
        .arg("--out")
        .arg(&markers)
        .output()
        .unwrap();
    let e = status(&o, 2, "calibrate --out its input");
    assert!(e.contains("--out") && e.contains("markers"), "{e}");
    assert_eq!(std::fs::read(&markers).unwrap(), before);

    // The same file by another spelling.
    let o = reach()
        .current_dir(&dir)
        .args(["calibrate", "m.csv", "--out", "./m.csv"])
        .output()
        .unwrap();
    status(&o, 2, "calibrate --out ./m.csv");

    // tune: --out and --report the same file, refused before the tune runs.
    let sc = dir.join("tune.toml");
    std::fs::write(&sc, "[run]\nduration = 0.3\n").unwrap();
    let f = dir.join("f.toml");
    let o = reach()
        .arg("tune")
        .arg("--config")
        .arg(&sc)
        .arg("--out")
        .arg(&f)
        .arg("--report")
        .arg(&f)
        .output()
        .unwrap();
    let e = status(&o, 2, "tune --out F --report F");
    assert!(e.contains("--report") && e.contains("--out"), "{e}");
    assert!(!f.exists());

    // replay of a log that sits in --out under an output's name.
    let out = dir.join("o");
    std::fs::create_dir(&out).unwrap();
    let log = out.join("measurements.csv");
    std::fs::write(&log, head_of_t1(30)).unwrap();
    let o = replay_calibrated(&log, &out);
    let e = status(&o, 2, "replay into the log's own name");
    assert!(
        e.contains("the log") && e.contains("measurements.csv"),
        "{e}"
    );
    assert_eq!(names(&out), ["measurements.csv"]);
}

#[test]
fn a_run_into_an_earlier_runs_directory_removes_what_it_does_not_write() {
    let dir = scratch("refusals-stale");
    let out = dir.join("o");
    let sim = |extra: &[&str]| {
        let o = simulate_toml(&dir, "s", "[run]\nduration = 0.2\n", &out, extra);
        status(&o, 0, "simulate");
    };
    sim(&["--plot"]);
    assert!(out.join("estimate.csv").exists() && out.join("health.svg").exists());
    // A file of the user's own stays.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    sim(&["--truth-only", "--seed", "5"]);
    assert_eq!(
        names(&out),
        [
            "measurements.csv",
            "notes.txt",
            "run.mcap",
            "summary.json",
            "truth.csv"
        ]
    );
    // replay writes no truth.csv: the simulated one goes, the user's file stays.
    let log = dir.join("t1.csv");
    std::fs::write(&log, head_of_t1(30)).unwrap();
    let o = replay_calibrated(&log, &out);
    status(&o, 0, "replay into the run's directory");
    let after = names(&out);
    assert!(
        !after.contains(&"truth.csv".to_string())
            && after.contains(&"notes.txt".to_string())
            && after.contains(&"estimate.csv".to_string()),
        "{after:?}"
    );
}

#[test]
fn a_failed_write_leaves_no_temporary_file() {
    let dir = scratch("refusals-temp");
    let out = dir.join("o");
    std::fs::create_dir_all(out.join("truth.csv")).unwrap();
    let o = simulate_toml(&dir, "s", "[run]\nduration = 0.2\n", &out, &[]);
    assert_ne!(o.status.code(), Some(0));
    assert_eq!(names(&out), ["truth.csv"]);
}

#[test]
fn a_byte_order_mark_and_leading_blank_lines_are_accepted() {
    let dir = scratch("refusals-variants");
    let plain = std::fs::read_to_string(trials().join("markers.csv")).unwrap();
    let calibrate = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let o = reach().arg("calibrate").arg(&p).output().unwrap();
        status(&o, 0, name);
        o.stdout
    };
    let want = calibrate("plain.csv", plain.clone());
    assert_eq!(calibrate("bom.csv", format!("\u{feff}{plain}")), want);
    assert_eq!(
        calibrate(
            "blank.csv",
            format!("\u{feff}\r\n\n{}", plain.replace('\n', "\r\n"))
        ),
        want
    );

    // replay: blank lines before the header, as stream already accepted them.
    let log = head_of_t1(30);
    let replay = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let out = dir.join(format!("o-{name}"));
        let o = replay_calibrated(&p, &out);
        status(&o, 0, name);
        std::fs::read_to_string(out.join("estimate.csv")).unwrap()
    };
    assert_eq!(
        replay("lead.csv", format!("\n\n{log}")),
        replay("plain.csv", log)
    );

    // A bad header after blank lines is named at its own line.
    let p = dir.join("badhead.csv");
    std::fs::write(&p, "\n\nx,raw_1\n0,1\n").unwrap();
    let o = reach()
        .arg("replay")
        .arg(&p)
        .arg("--quiet")
        .arg("--out")
        .arg(dir.join("o-bad"))
        .output()
        .unwrap();
    let e = status(&o, 2, "bad header after blank lines");
    assert!(e.contains("line 3 (header)"), "{e}");
}

#[test]
fn meaningless_arguments_exit_2_before_any_work() {
    let dir = scratch("refusals-args");
    for p in ["S11", "S1,S1", "S12,S21"] {
        let o = reach()
            .args([
                "observability",
                "--sensor",
                "bend",
                "--duration",
                "1.3",
                "--placements",
                p,
            ])
            .output()
            .unwrap();
        let e = status(&o, 2, p);
        assert!(
            e.contains("--placements") && e.contains("twice"),
            "{p}: {e}"
        );
    }

    let o = reach()
        .args(["stream", "--steps-per-sample", "1000000000"])
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let e = status(&o, 2, "--steps-per-sample 1e9");
    assert!(
        e.contains("--steps-per-sample") && e.contains("1000"),
        "{e}"
    );

    // A lag beyond the longest gap the filter predicts through (10 s) is a unit slip.
    for cmd in [
        &["stream"][..],
        &["generate-trial", "--health", "1,1,1", "--out", "x.csv"],
    ] {
        let o = reach()
            .current_dir(&dir)
            .args(cmd)
            .args(["--delay-s", "1e6"])
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let e = status(&o, 2, &format!("{cmd:?} --delay-s 1e6"));
        assert!(e.contains("--delay-s") && e.contains("1000000"), "{e}");
    }
    assert!(!dir.join("x.csv").exists());

    let sc = dir.join("t.toml");
    std::fs::write(&sc, "[run]\nduration = 0.3\n").unwrap();
    let o = reach()
        .arg("tune")
        .arg("--config")
        .arg(&sc)
        .arg("--out")
        .arg(dir.join("missing/x.toml"))
        .output()
        .unwrap();
    // A directory that does not exist is a wrong argument, as for generate-trial (exit 2),
    // refused before the tune.
    let e = status(&o, 2, "tune --out in a missing directory");
    assert!(e.contains("--out") && e.contains("does not exist"), "{e}");

    // --derive on a run too short for its window is the scenario's fault.
    let o = reach()
        .arg("tune")
        .arg("--config")
        .arg(&sc)
        .args(["--derive", "--iterations", "1"])
        .output()
        .unwrap();
    let e = status(&o, 2, "tune --derive on 0.3 s");
    assert!(e.contains("run.duration"), "{e}");
    // So is a plain tune of a run shorter than the NIS window (30 updates, window 50): every
    // window was partial, and the tune reported 100 % consistent.
    let o = reach()
        .arg("tune")
        .arg("--config")
        .arg(&sc)
        .args(["--iterations", "1"])
        .output()
        .unwrap();
    let e = status(&o, 2, "tune on 0.3 s");
    assert!(
        e.contains("run.duration")
            && e.contains("gives 30 filter updates, fewer than")
            && e.contains("window of 50"),
        "{e}"
    );

    let file = dir.join("plain-file");
    std::fs::write(&file, "x").unwrap();
    let o = reach()
        .args([
            "observability",
            "--sensor",
            "bend",
            "--placements",
            "S1",
            "--out",
        ])
        .arg(&file)
        .output()
        .unwrap();
    let e = status(&o, 2, "observability --out a file");
    assert!(e.contains("not a directory"), "{e}");
}

#[test]
fn a_stream_of_bad_rows_only_and_a_study_too_short_for_its_bound_exit_2() {
    // Every row has a trailing comma (one column too many): none is usable.
    let rows: String = head_of_t1(10)
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                format!("{l}\n")
            } else {
                format!("{l},\n")
            }
        })
        .collect();
    let o = stream_of(&rows);
    let e = status(&o, 2, "stream of bad rows");
    assert!(
        e.contains("no row was accepted") && e.contains("line 2"),
        "{e}"
    );

    let dir = scratch("refusals-bound");
    let out = dir.join("study");
    let o = reach()
        .args([
            "study",
            "placement",
            "--sensor",
            "bend",
            "--duration",
            "0.2",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let e = status(&o, 2, "placement study of 0.2 s");
    assert!(e.contains("--duration"), "{e}");
    assert!(!out.exists());
}

/// Rows of T1 with every time from row `from` on shifted by `shift` s.
fn jumped_log(rows: usize, from: usize, shift: f64, only_one: bool) -> String {
    head_of_t1(rows)
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let shifted = if only_one { i == from } else { i >= from };
            if i == 0 || !shifted {
                return format!("{l}\n");
            }
            let (t, rest) = l.split_once(',').unwrap();
            format!("{},{rest}\n", t.parse::<f64>().unwrap() + shift)
        })
        .collect()
}

fn stream_of(text: impl AsRef<[u8]>) -> Output {
    stream_of_with(text, &[])
}

/// `reach stream --calibration <committed> EXTRA...` on `text`.
fn stream_of_with(text: impl AsRef<[u8]>, extra: &[&str]) -> Output {
    let mut child = reach()
        .arg("stream")
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .args(extra)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // A refusal may exit before it reads its input, so a broken pipe is no error; a thread
    // writes so that a long input cannot block against a full stdout pipe.
    let mut pipe = child.stdin.take().unwrap();
    let data = text.as_ref().to_vec();
    let writer = std::thread::spawn(move || {
        use std::io::Write;
        let _ = pipe.write_all(&data);
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    out
}

#[test]
fn a_stream_skips_one_outlying_time_but_stops_where_the_log_jumps_past_the_gap_limit() {
    // Line 12 (data row 11) alone at +30 s: skipped, and the stream goes on.
    let o = stream_of(jumped_log(30, 11, 30.0, true));
    let e = status(&o, 0, "one outlier");
    assert!(e.contains("line 12") && e.contains("29 estimates"), "{e}");
    // Every row from line 12 on at +15 s: the log jumped; exit 2 naming lines 12 and 13, with
    // the estimates before the jump already written.
    let o = stream_of(jumped_log(30, 11, 15.0, false));
    let e = status(&o, 2, "a jump");
    assert!(
        e.contains("lines 12 and 13") && e.contains("new stream"),
        "{e}"
    );
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 11);
}

#[test]
fn a_health_event_after_the_runs_end_is_warned_about() {
    let dir = scratch("refusals-late-event");
    let o = simulate_toml(
        &dir,
        "s",
        "[run]\nduration = 0.2\n[[health]]\nactuator = 2\ntime = 50.0\nvalue = 0.0\n",
        &dir.join("o"),
        &["--truth-only"],
    );
    let e = status(&o, 0, "late event");
    assert!(
        e.contains("health[0]") && e.contains("never happens"),
        "{e}"
    );
    // The default failure (A1 at 1 s) inside a 10 s run: no such warning.
    let o = reach()
        .args([
            "simulate",
            "--quiet",
            "--truth-only",
            "--duration",
            "1.5",
            "--out",
        ])
        .arg(dir.join("d"))
        .output()
        .unwrap();
    let e = status(&o, 0, "default");
    assert!(!e.contains("never happens"), "{e}");
    // An event inside the run whose ramp reaches almost nothing of its change by the end
    // (found by the fourth sweep of 2026-12-24: it ran without a word); one that reaches part
    // of it, a degradation still under way, is not warned about.
    for (ramp, warned) in [("1e300", true), ("1000.0", true), ("1.0", false)] {
        let o = simulate_toml(
            &dir,
            "r",
            &format!(
                "[run]\nduration = 0.2\n[[health]]\nactuator = 2\ntime = 0.1\nvalue = 0.0\nramp_s = {ramp}\n"
            ),
            &dir.join(format!("r{ramp}")),
            &["--truth-only"],
        );
        let e = status(&o, 0, ramp);
        assert_eq!(
            e.contains("health[0] (A2 from t = 0.1 s, ramp_s = ")
                && e.contains("of its change by the run's end (0.2 s): it hardly happens"),
            warned,
            "{ramp}: {e}"
        );
    }
}

/// A truth that blows up is an error, not a run of NaN. `[truth] substeps` beyond the explicit
/// limit at rest blew up at once (1 sub-step: at 0.01 s; 13, one below the paper fish's limit
/// of 14: at 0.06 s) and is now refused up front naming the field and the count needed;
/// 14 runs 10 s of the default gait, but a square wave of 100 N·m pushes the moving fish past
/// it (at 0.41 s, where the default 26 sub-steps run), the runtime failure.
#[test]
fn a_truth_that_blows_up_is_an_error_not_a_run_of_nan() {
    let dir = scratch("refusals-blowup");
    let out = dir.join("o");
    for n in [1, 13] {
        let o = simulate_toml(
            &dir,
            "s",
            &format!("[run]\nduration = 0.2\n[truth]\nsubsteps = {n}\n"),
            &out,
            &[],
        );
        let e = status(&o, 2, "truth substeps below the limit");
        assert!(
            e.contains(&format!(
                "s.toml: field `truth.substeps`: {n} sub-steps per 0.01 s"
            )) && e.contains("stability limit 2 / omega_max = 0.00073785")
                && e.contains("at least 14 are needed"),
            "{e}"
        );
        assert!(!out.exists());
    }
    let square = "[gait]\namplitude = [100.0, 100.0, 100.0, 100.0, 100.0]\n\
                  waveform = { shape = \"square\", rise_s = 1e-9 }\n";
    let o = simulate_toml(
        &dir,
        "s",
        &format!("[run]\nduration = 1\n[truth]\nsubsteps = 14\n{square}"),
        &out,
        &["--truth-only"],
    );
    let e = status(&o, 1, "truth substeps 14, square wave");
    assert!(
        e.contains("blew up at t = 0.41 s") && e.contains("substeps"),
        "{e}"
    );
    assert!(!out.exists());
    let o = simulate_toml(
        &dir,
        "s",
        &format!("[run]\nduration = 1\n{square}"),
        &dir.join("runs"),
        &["--truth-only"],
    );
    status(&o, 0, "square wave at the default sub-steps");
    // The filter model's limit is checked the same way (sweep 13: 1 and 2 ran with 45 and 25
    // recoveries in 200 steps, rated poor); 3 is the paper filter model's limit.
    let o = simulate_toml(
        &dir,
        "f",
        "[run]\nduration = 0.2\n[filter_model]\nsubsteps = 2\n",
        &out,
        &[],
    );
    let e = status(&o, 2, "filter_model substeps 2");
    assert!(
        e.contains("field `filter_model.substeps`: 2 sub-steps") && e.contains("at least 3"),
        "{e}"
    );
    let o = simulate_toml(
        &dir,
        "f",
        "[run]\nduration = 0.2\n[filter_model]\nsubsteps = 3\n",
        &dir.join("runs"),
        &[],
    );
    status(&o, 0, "filter_model substeps 3");
    // An amplitude of 1e300 blew up the same way; it is now refused before the run.
    let o = simulate_toml(
        &dir,
        "s",
        "[run]\nduration = 0.2\n[gait]\namplitude = [1e300, 1.0, 1.0, 1.0, 1.0]\n",
        &out,
        &[],
    );
    let e = status(&o, 2, "amplitude 1e300");
    assert!(e.contains("field `gait.amplitude`: bends A1 by"), "{e}");
    assert!(!out.exists());
}

/// One row stamped ahead of its neighbours by less than the estimator's 10 s gap (line 152 of
/// a 100 Hz table moved 5 s on, to 6.5 s between 1.49 and 1.51 s) was taken for the rows after
/// it going wrong: `replay` named line 153 as "does not increase", `replay --skip-bad-rows` and
/// `stream` a restarted clock to split at line 153, and its bag a topic whose clock restarted.
/// Each now names line 152 (the message at 6.5 s) as the one wrong time; a clock that does
/// restart (the table appended to itself) is still said to.
#[test]
fn a_row_stamped_ahead_within_the_gap_is_named_not_taken_for_a_restart() {
    let dir = scratch("refusals-lone-ahead");
    let sim = dir.join("sim");
    let o = reach()
        .args(["simulate", "--quiet", "--duration", "3", "--out"])
        .arg(&sim)
        .output()
        .unwrap();
    status(&o, 0, "simulate");
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let ahead: String = lines
        .iter()
        .enumerate()
        .map(|(i, l)| match (i + 1, l.split_once(',')) {
            (152, Some((t, rest))) => format!("{},{rest}\n", t.parse::<f64>().unwrap() + 5.0),
            _ => format!("{l}\n"),
        })
        .collect();
    assert!(ahead.lines().nth(151).unwrap().starts_with("6.5,"));
    let log = dir.join("ahead.csv");
    std::fs::write(&log, &ahead).unwrap();
    let blame = "line 152's time 6.5 s is 5.01 s after line 151's 1.49 s";
    let replay = |extra: &[&str]| {
        reach()
            .arg("replay")
            .arg(&log)
            .args(["--quiet", "--out"])
            .arg(dir.join("o"))
            .args(extra)
            .output()
            .unwrap()
    };
    let e = status(&replay(&[]), 2, "replay");
    assert!(
        e.contains("line 153: column t: time 1.51 does not increase") && e.contains(blame),
        "{e}"
    );
    let e = status(&replay(&["--skip-bad-rows"]), 2, "replay --skip-bad-rows");
    assert!(
        e.contains("line 152: column t: lines 153 to 157 (1.51 s to 1.55 s) are not after it")
            && e.contains(blame)
            && !e.contains("clock restarted"),
        "{e}"
    );
    let stream = |input: &Path| {
        reach()
            .args(["stream", "--quiet"])
            .stdin(std::fs::File::open(input).unwrap())
            .output()
            .unwrap()
    };
    let e = status(&stream(&log), 2, "stream");
    assert!(
        e.contains("<stdin>: line 152: lines 153 to 157") && e.contains(blame),
        "{e}"
    );
    let bag = dir.join("ahead.mcap");
    crate::cli::write_ros2_bag(&log, &bag);
    let topics = dir.join("topics.toml");
    std::fs::write(
        &topics,
        "[log.topics]\n\"/bends\" = [\"bend_1\", \"bend_2\", \"bend_3\", \"bend_4\", \"bend_5\"]\n",
    )
    .unwrap();
    let o = reach()
        .arg("replay")
        .arg(&bag)
        .arg("--config")
        .arg(&topics)
        .args(["--quiet", "--out"])
        .arg(dir.join("b"))
        .output()
        .unwrap();
    let e = status(&o, 2, "replay of the bag");
    assert!(
        e.contains(
            "at log time 6.5 s: a message stamped 6.5 s, 5.01 s after the one before it (1.49 s)"
        ) && e.contains("not a restarted clock"),
        "{e}"
    );
    let twice = dir.join("twice.csv");
    std::fs::write(&twice, format!("{text}{}\n", lines[2..].join("\n"))).unwrap();
    let e = status(&stream(&twice), 2, "a restarted clock");
    assert!(
        e.contains("the log's clock restarted") && !e.contains("looks wrong"),
        "{e}"
    );
}

/// A lone time stamp far ahead in a log is one bad row: named at its line, dropped by
/// `--skip-bad-rows` with every row after it kept. Two such rows in a row are the log resuming
/// later: an error naming both lines, skipping or not. Times print short (`1e300`, not 301
/// digits; `50.083333`, not `50.083332999999996`).
#[test]
fn a_lone_outlying_time_is_a_bad_row_and_a_jump_names_both_lines() {
    let dir = scratch("refusals-outlier");
    // T1's 289 rows with line 101 (1-based) moved 50 s (or 1e300 s) ahead; `jump`: every row
    // from it on.
    let lone = dir.join("lone.csv");
    std::fs::write(&lone, jumped_log(289, 100, 50.0, true)).unwrap();
    let huge = dir.join("huge.csv");
    std::fs::write(&huge, jumped_log(289, 100, 1e300, true)).unwrap();
    let jump = dir.join("jump.csv");
    std::fs::write(&jump, jumped_log(289, 100, 50.0, false)).unwrap();
    let replay = |log: &Path, out: &str, skip: bool| {
        let mut c = reach();
        c.arg("replay")
            .arg(log)
            .arg("--calibration")
            .arg(trials().join("calibration.toml"))
            .arg("--quiet")
            .arg("--out")
            .arg(dir.join(out));
        if skip {
            c.arg("--skip-bad-rows");
        }
        c.output().unwrap()
    };

    let e = status(&replay(&lone, "a", false), 2, "lone outlier");
    assert!(
        e.contains("line 101") && e.contains("line 100") && e.contains("--skip-bad-rows"),
        "{e}"
    );
    assert!(!dir.join("a").exists());
    // fit-stiffness has no --skip-bad-rows, so its refusal does not offer one.
    let fit = dir.join("fit.toml");
    let e = status(
        &fit_calibrated(&lone, Some(&fit), &[]),
        2,
        "fit-stiffness outlier",
    );
    assert!(
        e.contains("line 101") && !e.contains("skip-bad-rows"),
        "{e}"
    );
    assert!(!fit.exists());
    // A log that resumes after the gap: fit-stiffness names the first row beyond it.
    let e = status(
        &fit_calibrated(&jump, Some(&fit), &[]),
        2,
        "fit-stiffness jump",
    );
    assert!(
        e.contains("line 101") && e.contains("50.083333 s after"),
        "{e}"
    );
    assert!(!fit.exists());
    let e = status(&replay(&huge, "b", false), 2, "1e300 outlier");
    assert!(e.contains("1e300") && !e.contains("0000000000"), "{e}");

    status(&replay(&lone, "c", true), 0, "lone outlier skipped");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("c/summary.json")).unwrap())
            .unwrap();
    let skipped = summary["skipped_rows"].as_array().unwrap();
    assert_eq!(skipped.len(), 1, "{skipped:?}");
    assert_eq!(skipped[0]["line"], 101);
    // Every row but the outlier reached the estimator: T1 has 289 data rows.
    assert_eq!(summary["rows"], 288, "{summary}");

    for skip in [false, true] {
        let e = status(&replay(&jump, "d", skip), 2, "a jump");
        let want: &[&str] = if skip {
            &["lines 101 and 102", "split the log at line 101"]
        } else {
            &["line 101", "50.083333 s after"]
        };
        for w in want {
            assert!(e.contains(w), "skip {skip}: {w}: {e}");
        }
        assert!(!dir.join("d").exists());
    }
}

/// Found by the per-key scenario sweep (2026-12-23, /tmp/toml-sweep): a scale whose square
/// overflows failed the filter at init (exit 1, naming `sigma.gamma` or no key at all), and a
/// square wave at a phase beyond 5.8e19 rad blew the truth up. Each refusal names the file and
/// key and leaves no output directory.
#[test]
fn scenario_values_that_overflowed_at_run_time_exit_2_or_run() {
    let dir = scratch("refusals-toml-sweep");
    for (i, (toml, code, key)) in [
        (
            "[filter]\np0_position_sd = 1e300\n",
            2,
            "filter.p0_position_sd",
        ),
        ("[filter]\nq_rate_sd = 1e300\n", 2, "filter.q_rate_sd"),
        ("[filter]\nn_sigma = 1e300\n", 2, "filter.n_sigma"),
        (
            "[filter]\nsigma = \"merwe\"\nalpha = 1e300\n",
            2,
            "filter.alpha",
        ),
        ("[fish]\nhydro = [1.0]\n", 2, "fish.hydro"),
        // Since the fifth sweep refused beyond a million turns (`gait.phase`: 1e20 rad names no
        // angle), the square wave's exact reduction is run at the bound.
        (
            "[gait]\nwaveform = { shape = \"square\", rise_s = 0.05 }\n\
             phase = [1e20, 0.5, 1.0, 1.5, 2.0]\n",
            2,
            "gait",
        ),
        (
            "[gait]\nwaveform = { shape = \"square\", rise_s = 0.05 }\n\
             phase = [6.2e6, 0.5, 1.0, 1.5, -6.2e6]\n",
            0,
            "",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let out = dir.join(format!("o{i}"));
        let toml_text = format!("[run]\nduration = 0.1\n{toml}");
        let o = simulate_toml(&dir, &format!("s{i}"), &toml_text, &out, &[]);
        let e = status(&o, code, toml);
        if code == 2 {
            assert!(
                e.contains(&format!("s{i}.toml")) && e.contains(&format!("field `{key}`")),
                "{toml}: {e}"
            );
            assert!(!out.exists(), "{toml}: left {out:?}");
        } else {
            assert!(out.join("truth.csv").exists(), "{toml}: {e}");
        }
    }
}

/// A log saved as UTF-16 (a spreadsheet's "Unicode text") or with a Latin-1 byte (`µ`) is
/// named as such, at its line, in `replay` (exit 2) and `stream` (the header: exit 2; a row: a
/// bad row, skipped). The stream used to report the Latin-1 row as "expected 4 columns, got 1".
#[test]
fn logs_that_are_not_utf8_are_named_as_such_at_their_line() {
    let dir = scratch("refusals-encoding");
    let text = head_of_t1(20);
    let mut utf16 = vec![0xff, 0xfe];
    utf16.extend(text.encode_utf16().flat_map(u16::to_le_bytes));
    let mut latin1 = text.clone().into_bytes();
    // The first byte of line 3 (1-based): the second data row.
    let third = text.match_indices('\n').nth(1).unwrap().0 + 1;
    latin1.insert(third + 2, 0xb5);
    for (name, bytes, line, want) in [
        ("u16.csv", &utf16, 1, "UTF-16"),
        ("latin1.csv", &latin1, 3, "(0xb5) is not UTF-8"),
    ] {
        let log = dir.join(name);
        std::fs::write(&log, bytes).unwrap();
        let out = dir.join(format!("o-{name}"));
        let e = status(&replay_calibrated(&log, &out), 2, name);
        assert!(
            e.contains(&format!("{name}: line {line}:")) && e.contains(want),
            "{e}"
        );
        assert!(!out.exists());
    }
    let e = status(&stream_of(&latin1), 0, "stream of a Latin-1 row");
    assert!(
        e.contains("line 3: byte 3 of the line (0xb5) is not UTF-8 text"),
        "{e}"
    );
}

/// A log whose clock counts milliseconds (T1's times × 1000): its first interval, 83 "s", is
/// beyond the estimator's gap. Both readers ask about the units rather than calling it a jump;
/// before, `stream` said only that the log resumed beyond the gap.
#[test]
fn a_log_in_milliseconds_is_asked_about_its_units_by_replay_and_stream() {
    let ms: String = head_of_t1(30)
        .lines()
        .enumerate()
        .map(|(i, l)| match (i, l.split_once(',')) {
            (0, _) | (_, None) => format!("{l}\n"),
            (_, Some((t, rest))) => format!("{},{rest}\n", t.parse::<f64>().unwrap() * 1000.0),
        })
        .collect();
    let dir = scratch("refusals-ms");
    let log = dir.join("ms.csv");
    std::fs::write(&log, &ms).unwrap();
    let o = reach()
        .arg("replay")
        .arg(&log)
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .arg("--out")
        .arg(dir.join("r"))
        .output()
        .unwrap();
    let e = status(&o, 2, "replay of a millisecond log");
    assert!(e.contains("line 3") && e.contains("in seconds?"), "{e}");
    let e = status(&stream_of(&ms), 2, "stream of a millisecond log");
    assert!(
        e.contains("lines 3 and 4") && e.contains("in seconds?"),
        "{e}"
    );
    // A later jump is not the first interval, and is not asked about.
    let e = status(
        &stream_of(jumped_log(30, 11, 30.0, false)),
        2,
        "a later jump",
    );
    assert!(!e.contains("in seconds?"), "{e}");
}

/// A log whose clock did not start with the gait (T1 with 1000 s added to every time, as a
/// DAQ's uptime would stamp it) is estimated as the scenario says, the gait law taken 1000 s
/// in, but no longer silently: `replay` and `stream` warn, naming the start and the remedy. A
/// start within the estimator's 10 s gap limit (predicted from t = 0) gets no warning.
#[test]
fn a_log_that_starts_long_after_the_gaits_origin_is_warned_about() {
    let dir = scratch("refusals-late-start");
    for (shift, warned) in [(1000.0, true), (5.0, false)] {
        let log = dir.join(format!("late-{shift}.csv"));
        let text = jumped_log(40, 1, shift, false);
        std::fs::write(&log, &text).unwrap();
        let replayed = replay_calibrated(&log, &dir.join(format!("out-{shift}")));
        let streamed = stream_of(&text);
        for (what, o) in [("replay", &replayed), ("stream", &streamed)] {
            let err = status(o, 0, what);
            let says = err.contains("warning: the log starts at t = ")
                && err.contains("after the gait's t = 0")
                && err.contains("subtract its first time");
            assert_eq!(says, warned, "{what}, shift {shift}: {err}");
        }
        if warned {
            let err = String::from_utf8_lossy(&replayed.stderr);
            assert!(err.contains(&log.display().to_string()), "{err}");
            assert!(err.contains("t = 1000 s"), "{err}");
        }
    }
}

/// A clock at or beyond 1.8e10 s (570 years; `run.mcap` stamps times in u64 nanoseconds, which
/// end at 1.8e10 s) is a bad row naming its line and `t`. `replay` estimated such a log (t =
/// 2e10 s), then failed writing run.mcap ("time stamp 20000000000 s is too large", exit 1) and
/// left estimate.csv and measurements.csv in the new output directory; `stream` took it.
/// Now both exit 2 and nothing is written.
#[test]
fn a_time_beyond_a_recordings_last_stamp_is_a_bad_row() {
    let dir = scratch("refusals-beyond-stamps");
    let log = dir.join("beyond.csv");
    let text = jumped_log(30, 1, 2e10, false);
    std::fs::write(&log, &text).unwrap();
    let out = dir.join("out");
    let err = status(&replay_calibrated(&log, &out), 2, "replay");
    let why = "time 20000000000 s is not below 18000000000 s (570 years)";
    assert!(
        err.contains(&log.display().to_string())
            && err.contains("line 2: column t: ")
            && err.contains(why),
        "{err}"
    );
    assert!(!out.exists(), "{:?}", names(&out));
    let err = status(&stream_of(&text), 2, "stream");
    assert!(
        err.contains("line 2: column t: ") && err.contains(why),
        "{err}"
    );
}

/// A trial log with some of its health_i columns (health_2 alone) names the rule, one per sensor
/// column or none, in replay and stream alike. It was refused as "columns health_1..health_1
/// are not complete (found health_2 at position 1); a log of sensors on some actuators only
/// needs the scenario that places them (--config)": advice for sensor columns, which a
/// scenario cannot help here.
#[test]
fn a_log_with_some_health_columns_is_told_to_give_all_or_none() {
    let dir = scratch("refusals-some-health");
    let text: String = head_of_t1(20)
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{},{},{},{},{}\n", f[0], f[1], f[2], f[3], f[5])
        })
        .collect();
    assert!(text.starts_with("t,raw_1,raw_2,raw_3,health_2\n"), "{text}");
    let log = dir.join("some-health.csv");
    std::fs::write(&log, &text).unwrap();
    let out = dir.join("out");
    let replayed = replay_calibrated(&log, &out);
    let streamed = stream_of(&text);
    for (what, o) in [("replay", &replayed), ("stream", &streamed)] {
        let err = status(o, 2, what);
        assert!(
            err.contains("line 1 (header)")
                && err.contains(
                    "health_i columns come one per sensor column (health_1..health_3) or not at all"
                )
                && !err.contains("--config"),
            "{what}: {err}"
        );
    }
    assert!(!out.exists());
}

/// A scenario file of no key (0 bytes, blank lines, only comments or a byte-order mark: a copy
/// that failed) is refused naming the file, by simulate and replay alike, and nothing is
/// written. It ran as the embedded default without a word (exit 0), where a run without
/// --config says on stderr which embedded scenario it took.
#[test]
fn a_scenario_file_of_no_key_is_refused_not_run_as_the_default() {
    let dir = scratch("refusals-empty-scenario");
    let log = dir.join("log.csv");
    std::fs::write(
        &log,
        "t,bend_1,bend_2,bend_3,bend_4,bend_5\n0,,,,,\n0.01,0,0,0,0,0\n0.02,0,0,0,0,0\n",
    )
    .unwrap();
    for (name, text) in [
        ("empty", &b""[..]),
        ("blank", b"\n\r\n  \n"),
        ("comments", b"# the robot's scenario\n# (to be filled in)\n"),
        ("bom", b"\xef\xbb\xbf"),
    ] {
        let sc = dir.join(format!("{name}.toml"));
        std::fs::write(&sc, text).unwrap();
        let out = dir.join(format!("sim-{name}"));
        let o = reach()
            .args(["simulate", "--quiet", "--duration", "0.1", "--config"])
            .arg(&sc)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let replayed = dir.join(format!("replay-{name}"));
        let r = reach()
            .args(["replay", "--quiet", "--config"])
            .arg(&sc)
            .arg(&log)
            .arg("--out")
            .arg(&replayed)
            .output()
            .unwrap();
        for (what, o, out) in [("simulate", &o, &out), ("replay", &r, &replayed)] {
            let err = status(o, 2, &format!("{what} {name}"));
            assert!(
                err.contains(&sc.display().to_string()) && err.contains("holds no section or key"),
                "{what} {name}: {err}"
            );
            assert!(!out.exists(), "{what} {name}");
        }
    }
}

/// `fit-stiffness` simulates the fish from rest at the gait's t = 0 up to the log's end, so a
/// log on another clock is refused (exit 2, naming the file and its start) instead of being
/// fitted: at t = 1000 s every evaluation simulated 1000 s, a fit of over an hour, against a
/// gait phase it cannot know. 20 s is enough to show it (beyond the 10 s the estimator
/// predicts from t = 0) and keeps the old behaviour, a fit, short.
#[test]
fn fit_stiffness_refuses_a_log_that_starts_long_after_the_gaits_origin() {
    let dir = scratch("refusals-fit-late");
    let log = dir.join("late.csv");
    std::fs::write(&log, jumped_log(40, 1, 20.0, false)).unwrap();
    let out = fit_calibrated(&log, Some(&dir.join("stiffness.toml")), &[]);
    let err = status(&out, 2, "fit-stiffness");
    assert!(err.contains(&log.display().to_string()), "{err}");
    assert!(err.contains("starts at t = 20 s"), "{err}");
    assert!(!err.contains("  "), "{err}");
    assert!(!dir.join("stiffness.toml").exists());
}

/// A trial log with fewer sensor columns than the scenario's fish has actuators (a 2-actuator
/// robot's log against the 5-actuator default) is refused by name, and the message says what
/// to give instead rather than leaving the user to guess at `--config`.
#[test]
fn a_log_of_another_robot_names_both_counts_and_asks_for_its_scenario() {
    let dir = scratch("refusals-other-robot");
    let log = dir.join("two.csv");
    std::fs::write(&log, "t,raw_1,raw_2\n0,1.5,1.6\n0.083333,1.5,1.6\n").unwrap();
    let o = reach()
        .arg("replay")
        .arg(&log)
        .arg("--config")
        .arg(trials().join("../scenarios/bend-linear.toml"))
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let e = status(&o, 2, "another robot's log");
    for want in [
        log.display().to_string(),
        "2 sensor columns".into(),
        "5 actuators".into(),
        "give the scenario of the robot that wrote the log".into(),
    ] {
        assert!(e.contains(&want), "{want}: {e}");
    }
    assert!(!dir.join("out").exists());
}

#[test]
fn an_imu_filter_model_given_one_element_per_segment_is_warned_about() {
    let dir = scratch("refusals-imu-coarse");
    // The window within the run's 30 updates, which `tune` needs.
    let imu = "[run]\nduration = 0.3\n[consistency]\nwindow = 10\n[[sensors]]\nkind = \"imu\"\nactuators = [2, 5]\n";
    let o = simulate_toml(
        &dir,
        "coarse",
        &format!("{imu}[filter_model]\nelements_per_segment = 1\n"),
        &dir.join("c"),
        &[],
    );
    let e = status(&o, 0, "coarse IMU model");
    let warned = |e: &str| {
        e.contains("coarse.toml: warning: the IMU on A2, A5") && e.contains("fewer than 2")
    };
    assert!(warned(&e), "{e}");
    // replay, stream and tune of the same scenario say it too.
    let config = dir.join("coarse.toml");
    let log = dir.join("c").join("measurements.csv");
    let replayed = reach()
        .args(["replay", "--quiet", "--config"])
        .arg(&config)
        .arg(&log)
        .arg("--out")
        .arg(dir.join("r"))
        .output()
        .unwrap();
    let streamed = reach()
        .args(["stream", "--quiet", "--config"])
        .arg(&config)
        .stdin(std::fs::File::open(&log).unwrap())
        .output()
        .unwrap();
    let tuned = reach()
        .args(["tune", "--iterations", "1", "--target", "0.01", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(dir.join("tuned.toml"))
        .output()
        .unwrap();
    for (what, o) in [
        ("replay", &replayed),
        ("stream", &streamed),
        ("tune", &tuned),
    ] {
        let e = status(o, 0, what);
        assert!(warned(&e), "{what}: {e}");
    }
    // The same sensors with the resolution left out (two elements): no warning; nor with
    // --truth-only, which runs no filter model.
    let o = simulate_toml(&dir, "default", imu, &dir.join("d"), &[]);
    assert!(!status(&o, 0, "default IMU model").contains("the IMU on"));
    let o = simulate_toml(
        &dir,
        "truth",
        &format!("{imu}[filter_model]\nelements_per_segment = 1\n"),
        &dir.join("t"),
        &["--truth-only"],
    );
    assert!(!status(&o, 0, "truth only").contains("the IMU on"));
}

/// `reach study consistency --quiet --duration 0.2 EXTRA... --out OUT` (3 runs of 0.2 s), killed
/// and failed after a minute (a `--jobs` of a hundred billion threads did not return).
fn consistency_study(out: &Path, extra: &[&str]) -> Output {
    within_a_minute(
        reach()
            .args(["study", "consistency", "--quiet", "--duration", "0.2"])
            .args(extra)
            .arg("--out")
            .arg(out),
    )
}

/// The output of `cmd`, killed and failed after a minute (a command that hangs, on a FIFO say).
fn within_a_minute(cmd: &mut std::process::Command) -> Output {
    let mut child = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("{cmd:?} ran for more than 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn study_jobs_of_zero_exits_2_and_more_jobs_than_runs_is_one_per_run() {
    let dir = scratch("refusals-study-jobs");
    let out = dir.join("zero");
    let e = status(&consistency_study(&out, &["--jobs", "0"]), 2, "--jobs 0");
    assert!(e.contains("--jobs: must be at least 1"), "{e}");
    assert!(!out.exists(), "{e}");
    // A typo of a count: three runs need three threads, not a hundred billion.
    let out = dir.join("huge");
    let o = consistency_study(&out, &["--jobs", "100000000000"]);
    status(&o, 0, "--jobs 100000000000");
    assert!(out.join("consistency/runs.csv").is_file());
}

#[test]
fn a_damaged_result_in_a_study_directory_is_refused_before_any_run() {
    let dir = scratch("refusals-study-damaged");
    let out = dir.join("s");
    // Shard 1/2 of the three runs: runs 0000 (GPS) and 0002 (bend); 0001 (IMU) is missing.
    status(
        &consistency_study(&out, &["--jobs", "1", "--shard", "1/2"]),
        0,
        "shard 1/2",
    );
    let runs = out.join("consistency/runs");
    let bend = runs.join("0002-bend-S12345-A1.csv");
    let good = std::fs::read_to_string(&bend).unwrap();
    let imu = runs.join("0001-imu-S12345-A1.csv");
    let refused = |what: &str, extra: &[&str], why: &str| {
        let e = status(&consistency_study(&out, extra), 2, what);
        assert!(
            e.contains(&format!("{}: {why}", bend.display()))
                && e.contains("remove it to run 0002-bend-S12345-A1 again"),
            "{what}: {e}"
        );
        assert!(!imu.exists(), "{what}: a run was run before the refusal");
    };
    // Truncated: was counted as done by the shard, and refused only after the missing runs.
    std::fs::write(&bend, &good[..60]).unwrap();
    refused(
        "truncated, shard",
        &["--jobs", "1", "--shard", "1/2"],
        "header differs",
    );
    refused("truncated, whole study", &["--jobs", "1"], "header differs");
    // Another run's result under this run's name.
    std::fs::write(&bend, good.replace(",A1,", ",A2,")).unwrap();
    refused(
        "another run's row",
        &["--jobs", "1"],
        "holds the result of another run",
    );
    // The row without the series the figures are drawn from.
    std::fs::write(&bend, &good).unwrap();
    let series = runs.join("0002-bend-S12345-A1.series.csv");
    let series_text = std::fs::read(&series).unwrap();
    std::fs::remove_file(&series).unwrap();
    refused("series missing", &["--jobs", "1"], "its series");
    // A directory where the run file goes: bad input (was exit 1 at the end, "Is a directory").
    std::fs::write(&series, &series_text).unwrap();
    std::fs::remove_file(&bend).unwrap();
    std::fs::create_dir(&bend).unwrap();
    refused(
        "directory",
        &["--jobs", "1"],
        "exists and is not a regular file (a directory), not a run file",
    );
    // Removed as the message says, the run is run again and the study completes.
    std::fs::remove_dir(&bend).unwrap();
    status(
        &consistency_study(&out, &["--jobs", "1"]),
        0,
        "after removal",
    );
    assert!(out.join("consistency/runs.csv").is_file() && bend.is_file());
}

#[test]
fn a_step_of_1e_minus_300_is_named_in_exponent_form_not_300_digits() {
    let dir = scratch("refusals-tiny-dt");
    let o = simulate_toml(
        &dir,
        "tiny",
        "[run]\nduration = 0.1\ndt = 1e-300\n",
        &dir.join("out"),
        &[],
    );
    let e = status(&o, 2, "dt = 1e-300");
    assert!(
        e.contains("field `run.duration`: 0.1 s at dt = 1e-300 s is 1e299 steps"),
        "{e}"
    );
    assert!(e.len() < 400, "{e}");
    let o = simulate_toml(
        &dir,
        "short",
        "[run]\nduration = 1e-300\n",
        &dir.join("out"),
        &[],
    );
    let e = status(&o, 2, "duration = 1e-300");
    assert!(
        e.contains("step 0.01 s is longer than the run (1e-300 s)"),
        "{e}"
    );
    let o = reach()
        .arg("replay")
        .arg(trials().join("T3.csv"))
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .args(["--delay-s", "1e300", "--quiet", "--out"])
        .arg(dir.join("r"))
        .output()
        .unwrap();
    let e = status(&o, 2, "--delay-s 1e300");
    assert!(e.contains("--delay-s: ") && e.contains("got 1e300"), "{e}");
    assert!(e.len() < 400, "{e}");
}

#[test]
fn merge_names_a_file_given_as_a_shard_and_a_directory_among_the_run_files() {
    let dir = scratch("refusals-merge-kinds");
    let shard = dir.join("s");
    status(
        &consistency_study(&shard, &["--jobs", "1", "--shard", "1/2"]),
        0,
        "shard 1/2",
    );
    let shard = shard.join("consistency");
    let merge = |out: &Path, dirs: &[&Path]| {
        reach()
            .args(["study", "merge", "--out"])
            .arg(out)
            .args(dirs)
            .output()
            .unwrap()
    };
    // A file as a shard: was exit 1, "FILE/study.json: Not a directory (os error 20)".
    let file = dir.join("notes.txt");
    std::fs::write(&file, "notes\n").unwrap();
    let out = dir.join("m");
    let e = status(&merge(&out, &[&shard, &file]), 2, "a file as a shard");
    assert!(
        e.contains(&format!("{}: not a directory", file.display())),
        "{e}"
    );
    assert!(!out.exists());
    // A directory named like a run file: was exit 1, "Is a directory (os error 21)".
    let odd = shard.join("runs/0001-imu-S12345-A1.csv");
    std::fs::create_dir(&odd).unwrap();
    let e = status(&merge(&out, &[&shard]), 2, "a directory among the runs");
    assert!(
        e.contains(&format!(
            "{}: is a directory, not a run file",
            odd.display()
        )),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn a_study_whose_failure_comes_after_the_runs_end_is_warned_about() {
    let dir = scratch("refusals-study-late-failure");
    // The default failure is at 1 s: runs of 0.2 s never see it.
    let o = consistency_study(&dir.join("short"), &["--jobs", "1"]);
    let e = status(&o, 0, "0.2 s runs");
    assert!(
        e.contains("warning: <embedded default>: every run's failure (at t = 1 s")
            && e.contains("the run's end (0.2 s"),
        "{e}"
    );
    let cfg = dir.join("early.toml");
    std::fs::write(&cfg, "[[health]]\nactuator = 1\ntime = 0.1\nvalue = 0.0\n").unwrap();
    let o = consistency_study(
        &dir.join("early"),
        &["--jobs", "1", "--config", cfg.to_str().unwrap()],
    );
    assert!(!status(&o, 0, "failure at 0.1 s").contains("warning"));
    // Two events, or one to 0.5: only the first event's time is used, and the warning says
    // what is not (it said "the rest ... (1 event)" of a lone event whose time it used).
    for (name, events, unused) in [
        (
            "two",
            "[[health]]\nactuator = 1\ntime = 0.1\nvalue = 0.0\n[[health]]\nactuator = 3\ntime = 0.15\nvalue = 0.5\n",
            "of the base scenario's [[health]], its other 1 event and the first one's value and ramp are not used",
        ),
        (
            "half",
            "[[health]]\nactuator = 2\ntime = 0.1\nvalue = 0.5\n",
            "of the base scenario's [[health]], its one event's value and ramp are not used",
        ),
    ] {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(&cfg, events).unwrap();
        let o = consistency_study(
            &dir.join(name),
            &["--jobs", "1", "--config", cfg.to_str().unwrap()],
        );
        let e = status(&o, 0, name);
        assert!(
            e.contains("a study fails one actuator per run, to health 0 at once at t = 0.1 s")
                && e.contains(unused),
            "{name}: {e}"
        );
    }
}

#[test]
fn observability_placements_take_the_dotted_labels_of_large_fish() {
    let run = |p: &str| {
        reach()
            .args(["observability", "--sensor", "bend", "--placements", p])
            .output()
            .unwrap()
    };
    // `S1.2` is `S12`, the label a fish of 10 or more actuators gives it.
    let dotted = run("S1.2");
    let plain = run("S12");
    status(&dotted, 0, "S1.2");
    assert_eq!(dotted.stdout, status_ok_stdout(&plain));
    for bad in ["S1..2", "S1.2.", "S", "", ".", "S.1"] {
        let e = status(&run(bad), 2, bad);
        assert!(
            e.contains(&format!("--placements: \"{bad}\" is not a placement")),
            "{e}"
        );
    }
    let e = status(&run("S99999999999999999999999.1"), 2, "huge");
    assert!(e.contains("names an actuator beyond any fish"), "{e}");
    // The embedded fish has A1..A5: A0 and A6 are named as the flag's, not the library's field.
    for (bad, a) in [("S0", 0), ("S26", 6), ("S1.6", 6)] {
        let e = status(&run(bad), 2, bad);
        assert!(
            e.contains(&format!(
                "--placements: \"{bad}\" names A{a}, not one of this fish's actuators A1..A5"
            )),
            "{e}"
        );
    }
}

/// The stdout of a command that exited 0.
fn status_ok_stdout(o: &Output) -> Vec<u8> {
    status(o, 0, "reference");
    o.stdout.clone()
}

#[test]
fn study_durations_out_of_range_are_named_in_exponent_form() {
    let dir = scratch("refusals-study-duration");
    for (d, shown) in [
        ("1e300", "to 2e6 steps, got 1e300"),
        ("1e-300", "longer than the step (0.01 s), got 1e-300"),
        // Sixth sweep (2026-12-25): was "must be longer than the step (0.01 s), got inf".
        ("inf", "to 2e6 steps, got inf"),
        ("nan", "longer than the step (0.01 s), got NaN"),
    ] {
        let o = reach()
            .args(["study", "consistency", "--quiet", "--duration", d, "--out"])
            .arg(dir.join("s"))
            .output()
            .unwrap();
        let e = status(&o, 2, d);
        assert!(
            e.contains("--duration: must be") && e.contains(shown),
            "{e}"
        );
        assert!(e.len() < 300, "{e}");
        assert!(!dir.join("s").exists());
    }
}

/// The header and first `rows` rows of the committed markers file.
fn head_of_markers(rows: usize) -> String {
    let text = std::fs::read_to_string(trials().join("markers.csv")).unwrap();
    text.lines()
        .take(rows + 1)
        .map(|l| format!("{l}\n"))
        .collect()
}

/// A stiffness scale of 1e300 passed the checks of the nominal filter model and panicked
/// (exit 101) when the estimator built its stepper. It is the stiffness file's error now:
/// since 2026-12-24 for its range (at most a thousandfold) before the model is built, in
/// `replay` and `stream` alike.
#[test]
fn a_stiffness_scale_too_stiff_to_step_exits_2_naming_the_file() {
    let dir = scratch("refusals-stiffness-huge");
    let st = dir.join("huge.toml");
    std::fs::write(&st, "scale = [1e300, 1.0, 1.0]\n").unwrap();
    let out = dir.join("out");
    let o = reach()
        .arg("replay")
        .arg(trials().join("T1.csv"))
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .arg("--stiffness")
        .arg(&st)
        .arg("--quiet")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let e = status(&o, 2, "replay with scale 1e300");
    let want = format!(
        "{}: field `scale[0]`: 1e300 lies outside 1e-3..=1e3",
        st.display()
    );
    assert!(e.contains(&want), "{e}");
    assert!(!out.exists());
    let o = reach()
        .arg("stream")
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .arg("--stiffness")
        .arg(&st)
        .stdin(std::fs::File::open(trials().join("T1.csv")).unwrap())
        .output()
        .unwrap();
    let e = status(&o, 2, "stream with scale 1e300");
    assert!(e.contains(&want), "{e}");
}

/// `fit-stiffness` and `calibrate` read their CSV with `read_to_string`, which said only
/// "stream did not contain valid UTF-8"; they name the line and byte now, as `replay` does.
#[test]
fn fit_stiffness_and_calibrate_name_the_line_of_a_byte_that_is_not_utf8() {
    let dir = scratch("refusals-encoding-lab");
    for (cmd, text) in [
        ("fit-stiffness", head_of_t1(20)),
        ("calibrate", head_of_markers(20)),
    ] {
        let mut latin1 = text.clone().into_bytes();
        let third = text.match_indices('\n').nth(1).unwrap().0 + 1;
        latin1.insert(third + 2, 0xb5);
        let log = dir.join(format!("{cmd}.csv"));
        std::fs::write(&log, &latin1).unwrap();
        let out = dir.join(format!("{cmd}.toml"));
        let mut c = reach();
        c.arg(cmd).arg(&log).arg("--out").arg(&out);
        if cmd == "fit-stiffness" {
            c.arg("--calibration")
                .arg(trials().join("calibration.toml"));
        }
        refused_as_not_utf8(&c.output().unwrap(), cmd, &log, "line 3: byte 3", &out);
    }
}

/// `o` exited 2 naming `file`, `at` (`line L: byte B`) and the Latin-1 `µ` there, and wrote no
/// `out`.
fn refused_as_not_utf8(o: &Output, what: &str, file: &Path, at: &str, out: &Path) {
    let e = status(o, 2, what);
    let want = format!(
        "{}: {at} of the line (0xb5) is not UTF-8 text",
        file.display()
    );
    assert!(e.contains(&want), "{what}: {e}");
    assert!(!out.exists(), "{what}");
}

/// `reach calibrate` of markers `rows` written to `dir/name` with `--out`: it must exit 2 and
/// write nothing; returns its stderr.
fn refused_calibration(dir: &Path, name: &str, rows: &[String]) -> String {
    let m = dir.join(name);
    std::fs::write(&m, rows.join("\n") + "\n").unwrap();
    let out = dir.join(format!("{name}.toml"));
    let o = reach()
        .arg("calibrate")
        .arg(&m)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let e = status(&o, 2, name);
    assert!(!out.exists(), "{name}: wrote {}", out.display());
    e
}

/// A frame whose pair of markers is far off its usual distance (one coordinate of 1e300 m, a
/// marker the tracker lost or swapped) read as a 90° bend and was fitted, exit 0. It exits 2
/// naming the line and pair, and nothing is written; the same markers in millimetres, every
/// distance scaled alike, are accepted.
#[test]
fn a_marker_pair_far_off_its_distance_is_refused() {
    let dir = scratch("refusals-markers-span");
    let lines: Vec<String> = head_of_markers(20).lines().map(str::to_string).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = header.iter().position(|c| *c == "m2L_y").unwrap();
    let edit = |k: usize, f: &dyn Fn(usize, &str) -> String| -> Vec<String> {
        lines
            .iter()
            .enumerate()
            .map(|(i, l)| {
                if i == 0 || (k != 0 && i != k) {
                    return l.clone();
                }
                l.split(',')
                    .enumerate()
                    .map(|(j, c)| f(j, c))
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    let far = edit(7, &|j, c| if j == col { "1e300".into() } else { c.into() });
    let e = refused_calibration(&dir, "far.csv", &far);
    assert!(
        e.contains("far.csv: line 8: markers m2L and m2R are 1e300 apart")
            && e.contains("lost or swapped"),
        "{e}"
    );
    // Swapped with the next pair's marker: the distance is the stations' spacing, not 40 mm.
    let m3l = header.iter().position(|c| *c == "m3L_y").unwrap();
    let swapped = edit(12, &|j, c| {
        let cells: Vec<&str> = lines[12].split(',').collect();
        match j {
            j if j == col - 1 => cells[m3l - 1].into(),
            j if j == col => cells[m3l].into(),
            _ => c.into(),
        }
    });
    let e = refused_calibration(&dir, "swapped.csv", &swapped);
    assert!(
        e.contains("swapped.csv: line 13: markers m2L and m2R are"),
        "{e}"
    );
    let mm = edit(0, &|j, c| {
        if j == 0 || j > 16 {
            c.into()
        } else {
            format!("{}", c.parse::<f64>().unwrap() * 1000.0)
        }
    });
    let m = dir.join("mm.csv");
    std::fs::write(&m, mm.join("\n") + "\n").unwrap();
    let o = reach().arg("calibrate").arg(&m).output().unwrap();
    status(&o, 0, "markers in mm");
}

/// Frames out of time order: a frame written twice counted twice in the fit, and swapped
/// frames read as a video that ran backwards; both were accepted. Each exits 2 naming both
/// lines, and nothing is written.
#[test]
fn repeated_or_reordered_marker_frames_are_refused() {
    let dir = scratch("refusals-markers-order");
    let lines: Vec<String> = head_of_markers(20).lines().map(str::to_string).collect();
    let mut repeated = lines.clone();
    repeated.insert(8, lines[7].clone());
    let mut swapped = lines.clone();
    swapped.swap(10, 11);
    for (name, rows, want) in [
        ("repeated.csv", repeated, "repeated.csv: line 9: t = "),
        ("swapped.csv", swapped, "swapped.csv: line 12: t = "),
    ] {
        let e = refused_calibration(&dir, name, &rows);
        assert!(
            e.contains(want) && e.contains("is not after the previous frame's"),
            "{name}: {e}"
        );
        let prev = if name == "repeated.csv" { 8 } else { 11 };
        assert!(e.contains(&format!("(line {prev})")), "{name}: {e}");
    }
}

/// Three frames fit the quadratic exactly: `calibrate` wrote residual 0, r2 = 1 and c1 = -1542
/// with exit 0. Fewer than 10 frames exit 2 naming the count and the minimum, nothing written;
/// the first 10 frames of the same file are calibrated.
#[test]
fn a_calibration_from_a_few_frames_is_refused() {
    let dir = scratch("refusals-markers-few");
    for frames in [3, 9] {
        let rows: Vec<String> = head_of_markers(frames)
            .lines()
            .map(str::to_string)
            .collect();
        let e = refused_calibration(&dir, &format!("few-{frames}.csv"), &rows);
        assert!(
            e.contains(&format!("{frames} frames")) && e.contains("at least 10"),
            "{frames}: {e}"
        );
    }
    let m = dir.join("ten.csv");
    std::fs::write(&m, head_of_markers(10)).unwrap();
    let out = dir.join("ten.toml");
    let o = reach()
        .arg("calibrate")
        .arg(&m)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    status(&o, 0, "ten.csv");
    assert!(out.exists());
}

/// Markers that show no bend: a pair whose two markers are at one point (a lost marker written
/// as 0,0) gave an angle of 0, and an actuator that never bent gave c1 = c2 = 0 and `r2 = nan`
/// in the written TOML. Both exit 2 naming the line or sensor, and nothing is written.
#[test]
fn markers_that_show_no_bend_are_refused_not_written_with_nan() {
    let dir = scratch("refusals-markers-no-bend");
    let text = head_of_markers(40);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let lost = {
        let mut l = lines.clone();
        let mut f: Vec<String> = l[5].split(',').map(str::to_string).collect();
        // m2L and m2R (columns 5..=8) both at the origin.
        for c in &mut f[5..=8] {
            *c = "0".into();
        }
        l[5] = f.join(",");
        l
    };
    // Every frame's markers those of the first frame; the raw outputs still vary.
    let first: Vec<String> = lines[1].split(',').map(str::to_string).collect();
    for l in lines.iter_mut().skip(1) {
        let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
        f[1..17].clone_from_slice(&first[1..17]);
        *l = f.join(",");
    }
    for (name, rows, want) in [
        (
            "lost.csv",
            lost,
            "lost.csv: line 6: markers m2L and m2R are at the same point (0, 0)".to_string(),
        ),
        (
            "still.csv",
            lines,
            "still.csv: sensor raw_1: the marker angle of A1 is".to_string(),
        ),
    ] {
        let e = refused_calibration(&dir, name, &rows);
        assert!(e.contains(&want), "{name}: {e}");
        if name == "still.csv" {
            assert!(
                e.contains("in all 40 frames") && e.contains("no bending"),
                "{e}"
            );
        }
    }
}

/// A markers file in another dialect said only "no raw_i columns"; it gets the trial log's
/// hint now. A file with classic Mac line ends (CR only) is one line, and the trial log's
/// readers said "column `1` appears twice"; all four name the line ends.
#[test]
fn csv_dialects_and_bare_cr_line_ends_are_named_in_every_reader() {
    let dir = scratch("refusals-dialects");
    let markers = head_of_markers(10);
    for (name, text, want) in [
        ("semi.csv", markers.replace(',', ";"), "separated by `;`"),
        ("tab.csv", markers.replace(',', "\t"), "separated by tabs"),
        ("upper.csv", markers.to_uppercase(), "lower case"),
        ("cr.csv", markers.replace('\n', "\r"), "bare CR"),
    ] {
        let m = dir.join(name);
        std::fs::write(&m, text).unwrap();
        let o = reach().arg("calibrate").arg(&m).output().unwrap();
        let e = status(&o, 2, name);
        assert!(
            e.contains(&format!("{}: line 1: ", m.display())) && e.contains(want),
            "{name}: {e}"
        );
    }
    let cr = head_of_t1(20).replace('\n', "\r");
    let log = dir.join("cr-log.csv");
    std::fs::write(&log, &cr).unwrap();
    let want = "line 1 (header): the lines end with a bare CR";
    let out = dir.join("out");
    let e = status(&replay_calibrated(&log, &out), 2, "replay of CR lines");
    assert!(e.contains(&format!("{}: {want}", log.display())), "{e}");
    assert!(!out.exists());
    let e = status(&stream_of(&cr), 2, "stream of CR lines");
    assert!(e.contains(&format!("<stdin>: {want}")), "{e}");
    let o = fit_calibrated(&log, None, &[]);
    let e = status(&o, 2, "fit-stiffness of CR lines");
    assert!(e.contains(&format!("{}: {want}", log.display())), "{e}");
}

/// `residual_rms` and `r2` are only reported, but a negative or NaN one was read silently, and
/// so were values no least-squares fit of angles can give (`residual_rms = 1e300`, `r2 = -1`).
#[test]
fn a_calibration_with_a_fit_quality_no_fit_has_is_refused() {
    let dir = scratch("refusals-calibration-quality");
    let good = std::fs::read_to_string(trials().join("calibration.toml")).unwrap();
    let rms_line = "residual_rms = 0.014010766391077819";
    let r2_line = "r2 = 0.9932787913145236";
    let with = |from: &str, to: &str| {
        let t = good.replacen(from, to, 1);
        assert!(t != good, "{from} is not in the fixture");
        t
    };
    let rms_want = "sensor[0].residual_rms: must lie in [0, pi] rad";
    let r2_want = "sensor[1].r2: must lie in [0, 1]";
    for (name, text, want, got) in [
        (
            "rms.toml",
            with(rms_line, "residual_rms = -1.0"),
            rms_want,
            "got -1",
        ),
        (
            "rms-huge.toml",
            with(rms_line, "residual_rms = 1e300"),
            rms_want,
            "got 1e300",
        ),
        (
            "rms-pi.toml",
            with(rms_line, "residual_rms = 3.2"),
            rms_want,
            "got 3.2",
        ),
        ("r2.toml", with(r2_line, "r2 = nan"), r2_want, "got NaN"),
        (
            "r2-negative.toml",
            with(r2_line, "r2 = -1.0"),
            r2_want,
            "got -1",
        ),
    ] {
        let cal = dir.join(name);
        std::fs::write(&cal, text).unwrap();
        let out = dir.join(format!("out-{name}"));
        let o = reach()
            .arg("replay")
            .arg(trials().join("T1.csv"))
            .arg("--calibration")
            .arg(&cal)
            .arg("--quiet")
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let e = status(&o, 2, name);
        assert!(e.contains(&format!("{}: {want}", cal.display())), "{e}");
        assert!(e.contains(got), "{e}");
        assert!(!out.exists());
    }
}

/// A ROS 2 bag of `topics` `std_msgs/msg/Float64` channels `/bend_1..`, `rows` messages on each,
/// row `i` at `log_time(i)` ns; `payload(row, topic)` is the CDR message (encapsulation header
/// included).
fn float64_bag(
    bag: &Path,
    topics: usize,
    rows: u64,
    log_time: impl Fn(u64) -> u64,
    payload: impl Fn(u64, usize) -> Vec<u8>,
) {
    let mut w = mcap::WriteOptions::new()
        .create(std::io::BufWriter::new(std::fs::File::create(bag).unwrap()))
        .unwrap();
    let ids: Vec<u16> = (1..=topics)
        .map(|k| {
            let s = w
                .add_schema("std_msgs/msg/Float64", "ros2msg", b"")
                .unwrap();
            w.add_channel(s, &format!("/bend_{k}"), "cdr", &Default::default())
                .unwrap()
        })
        .collect();
    for i in 0..rows {
        for (j, &id) in ids.iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: 0,
                log_time: log_time(i),
                publish_time: log_time(i),
            };
            w.write_to_known_channel(&header, &payload(i, j)).unwrap();
        }
    }
    w.finish().unwrap();
}

/// A ROS 2 message longer than its type (a Float64 with 8 more bytes, as a Float64MultiArray
/// declared as Float64 is) was read from its first bytes, silently; CDR pads at most 3.
#[test]
fn a_ros2_message_longer_than_its_type_exits_2_naming_the_topic() {
    let dir = scratch("refusals-cdr-long");
    let bag = dir.join("long.mcap");
    let mut data = vec![0u8, 1, 0, 0];
    data.extend(0.1f64.to_le_bytes());
    data.extend([0u8; 8]);
    float64_bag(&bag, 5, 20, |i| i * 10_000_000, |_, _| data.clone());
    let out = dir.join("out");
    let o = reach()
        .arg("replay")
        .arg(&bag)
        .arg("--quiet")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let e = status(&o, 2, "a long Float64");
    assert!(
        e.contains(&format!(
            "{}: topic /bend_1 at log time 0 s: ",
            bag.display()
        )) && e.contains("8 bytes left after the message (12 of 20 bytes decoded)"),
        "{e}"
    );
    assert!(!out.exists());
}

/// `observability --delta 1e-300` moved no health at all and ranked every placement
/// "unobservable" with exit 0; at 1e-12 its bounds were off by a factor of 3.
#[test]
fn observability_refuses_a_delta_at_round_off() {
    let o = reach()
        .args(["observability", "--delta", "1e-300", "--placements", "S1"])
        .output()
        .unwrap();
    let e = status(&o, 2, "--delta 1e-300");
    assert!(
        e.contains("delta: 1e-300 is not in [1e-6, 1)") && e.contains("round-off"),
        "{e}"
    );
    assert!(o.stdout.is_empty());
    // Above the range the reason is another, and was given as the round-off one.
    let o = reach()
        .args(["observability", "--delta", "1", "--placements", "S1"])
        .output()
        .unwrap();
    let e = status(&o, 2, "--delta 1");
    assert!(
        e.contains("delta: 1 is not in [1e-6, 1)") && e.contains("as large as full health"),
        "{e}"
    );
    // A --skip-s past the end was reported as the duration's fault alone.
    let o = reach()
        .args(["observability", "--skip-s", "1e300", "--placements", "S1"])
        .output()
        .unwrap();
    let e = status(&o, 2, "--skip-s 1e300");
    assert!(
        e.contains("skip_s = 1e300 s") && e.contains("skip_s must be less than the duration"),
        "{e}"
    );
}

/// A cell of 3 million digits reads as inf, and `replay` quoted all of it: a 3 MB error line
/// (and a 3 MB reason in summary.json with --skip-bad-rows). The message quotes its start and
/// its length, as `stream`'s capped line does.
#[test]
fn a_huge_cell_is_quoted_by_its_start_and_length() {
    let dir = scratch("refusals-huge-cell");
    let mut lines: Vec<String> = head_of_t1(20).lines().map(str::to_string).collect();
    let (t, rest) = lines[5].split_once(',').unwrap();
    let (_, rest) = rest.split_once(',').unwrap();
    lines[5] = format!("{t},{},{rest}", "9".repeat(3_000_000));
    let log = dir.join("huge-cell.csv");
    std::fs::write(&log, lines.join("\n") + "\n").unwrap();
    let out = dir.join("out");
    let e = status(&replay_calibrated(&log, &out), 2, "a 3 MB cell");
    assert!(e.len() < 1000, "{} bytes of stderr", e.len());
    assert!(
        e.contains(&format!(
            "{}: line 6: column raw_1: not a finite number: \"{}\"... (3000000 bytes)",
            log.display(),
            "9".repeat(40)
        )),
        "{e}"
    );
    assert!(!out.exists());
}

/// The TOML inputs said "cannot read: stream did not contain valid UTF-8" for a Latin-1 byte
/// (a `µ` in a comment); they name its line and byte, as the CSV readers do.
#[test]
fn toml_inputs_name_the_line_of_a_byte_that_is_not_utf8() {
    let dir = scratch("refusals-toml-encoding");
    let bad = dir.join("latin1.toml");
    std::fs::write(
        &bad,
        b"# fitted\n# 12 \xb5m markers\nscale = [1.0, 1.0, 1.0]\n",
    )
    .unwrap();
    let t1 = trials().join("T1.csv");
    let cal = trials().join("calibration.toml");
    let out = dir.join("out");
    for (what, flag) in [
        ("calibration", "--calibration"),
        ("stiffness", "--stiffness"),
        ("scenario", "--config"),
    ] {
        let mut c = reach();
        c.arg("replay")
            .arg(&t1)
            .arg("--quiet")
            .arg("--out")
            .arg(&out);
        if flag != "--calibration" {
            c.arg("--calibration").arg(&cal);
        }
        let o = c.arg(flag).arg(&bad).output().unwrap();
        refused_as_not_utf8(&o, what, &bad, "line 2: byte 6", &out);
    }
}

/// A raw output the calibration maps to no finite angle (1e200 through the quadratic, or any
/// output through `c1 = 1e308`) was taken for a missing sample, silently: `replay`,
/// `fit-stiffness` and `stream` ran with exit 0. It is a bad row naming its line and column.
#[test]
fn a_raw_value_the_calibration_overflows_is_a_bad_row() {
    let dir = scratch("refusals-calibration-overflow");
    let mut lines: Vec<String> = head_of_t1(40).lines().map(str::to_string).collect();
    let (t, rest) = lines[11].split_once(',').unwrap();
    let (_, rest) = rest.split_once(',').unwrap();
    lines[11] = format!("{t},1e200,{rest}");
    let text = lines.join("\n") + "\n";
    let log = dir.join("overflow.csv");
    std::fs::write(&log, &text).unwrap();
    let want =
        "line 12: column raw_1: 1e200 gives no finite angle through the calibration's sensor[0]";
    let out = dir.join("out");
    let e = status(&replay_calibrated(&log, &out), 2, "replay");
    assert!(e.contains(&format!("{}: {want}", log.display())), "{e}");
    assert!(!out.exists());
    let o = fit_calibrated(&log, None, &[]);
    let e = status(&o, 2, "fit-stiffness");
    assert!(e.contains(&format!("{}: {want}", log.display())), "{e}");
    let e = status(&stream_of(&text), 0, "stream");
    assert!(
        e.contains(&format!("<stdin>: {want}")) && e.contains("1 bad rows"),
        "{e}"
    );
    // A calibration that overflows every output: the first row names it.
    let cal = dir.join("c1-huge.toml");
    let good = std::fs::read_to_string(trials().join("calibration.toml")).unwrap();
    std::fs::write(
        &cal,
        good.replacen("c1 = 0.12291413283779119", "c1 = 1e308", 1),
    )
    .unwrap();
    let o = reach()
        .arg("replay")
        .arg(trials().join("T1.csv"))
        .arg("--calibration")
        .arg(&cal)
        .arg("--quiet")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let e = status(&o, 2, "replay through c1 = 1e308");
    assert!(
        e.contains("T1.csv: line 2: column raw_1: 1.51753 gives no finite angle")
            && e.contains("theta = 1e308 x^2"),
        "{e}"
    );
    assert!(!out.exists());
}

/// The same in a ROS 2 bag of raw outputs: the calibrated sample is refused naming the topic
/// and log time instead of being read as no sample.
#[test]
fn a_ros2_raw_value_the_calibration_overflows_exits_2_naming_the_topic() {
    let dir = scratch("refusals-calibration-overflow-bag");
    let bag = dir.join("raw.mcap");
    float64_bag(
        &bag,
        3,
        24,
        |i| i * 1_000_000_000 / 12,
        |i, j| {
            let v: f64 = if i == 10 && j == 1 { 1e200 } else { 1.6 };
            let mut data = vec![0u8, 1, 0, 0];
            data.extend(v.to_le_bytes());
            data
        },
    );
    let out = dir.join("out");
    let e = status(&replay_calibrated(&bag, &out), 2, "a raw 1e200 in a bag");
    assert!(
        e.contains(&format!(
            "{}: topic /bend_2 at log time 0.833333333 s: data = 1e200 gives no finite angle \
             through the calibration's sensor[1]",
            bag.display()
        )),
        "{e}"
    );
    assert!(!out.exists());
}

/// Values far out of range are printed as the estimator prints them (`-1e300`), not as 301
/// digits, in the scenario's, the stiffness file's and the flags' own checks.
#[test]
fn out_of_range_values_are_named_in_exponent_form_across_inputs() {
    let dir = scratch("refusals-exponent-form");
    for (i, (toml, field)) in [
        ("[run]\nduration = -1e300\n", "field `run.duration`"),
        (
            "[filter_model]\nsafety = 1e300\n",
            "field `filter_model.safety`",
        ),
        (
            "[[health]]\nactuator = 1\ntime = 1.0\nvalue = -1e300\n",
            "field `health[0].value`",
        ),
        ("[alarm]\nalpha = 1e300\n", "field `alarm.alpha`"),
        (
            "[divergence]\nnis_factor = -1e300\n",
            "field `divergence.nis_factor`",
        ),
        // These printed all 301 digits (the sweep of 2026-12-24).
        (
            "[alarm]\nthreshold = 1e300\n",
            "field `alarm.threshold`: 1e300",
        ),
        (
            "[consistency]\nalpha = 1e300\n",
            "field `consistency.alpha`",
        ),
        (
            "[health_change]\nenabled = true\nalpha = 1e300\n",
            "field `health_change.alpha`",
        ),
        (
            "[filter]\ninitial_health = 1e300\n",
            "field `filter.initial_health`: 1e300",
        ),
        (
            "[filter]\nhealth_bounds = [1e300, 1e299]\n",
            "field `filter.health_bounds`",
        ),
        (
            "[[health]]\nactuator = 1\ntime = 0.5\nvalue = 1e300\n",
            "field `health[0].value`: 1e300",
        ),
        (
            "[[sensors]]\nkind = \"bend\"\nactuators = [1]\nrate = 1e300\n",
            "field `sensors[0].rate`: 1e300 Hz",
        ),
        (
            "[[health]]\nactuator = 1\ntime = 1e300\nvalue = 0.0\n\
             [[health]]\nactuator = 1\ntime = 1e300\nvalue = 0.5\n",
            "field `health[1]`: A1 already has an event at t = 1e300 s",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let o = simulate_toml(
            &dir,
            &format!("s{i}"),
            toml,
            &dir.join(format!("o{i}")),
            &[],
        );
        let e = status(&o, 2, field);
        assert!(e.contains(field) && e.contains("e300"), "{e}");
        assert!(e.len() < 300, "{e}");
    }
    let stiffness = dir.join("stiffness.toml");
    std::fs::write(&stiffness, "scale = [-1e300, 1, 1]\n").unwrap();
    let replayed = reach()
        .arg("replay")
        .arg(trials().join("T1.csv"))
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .arg("--stiffness")
        .arg(&stiffness)
        .arg("--out")
        .arg(dir.join("r"))
        .output()
        .unwrap();
    let tuned = reach().args(["tune", "--target=1e300"]).output().unwrap();
    let generated = reach()
        .args([
            "generate-trial",
            "--health",
            "1,1,1",
            "--raw-noise=-1e300",
            "--out",
        ])
        .arg(dir.join("g.csv"))
        .output()
        .unwrap();
    for (what, o, says) in [
        (
            "stiffness",
            &replayed,
            "field `scale[0]`: must be a positive number, got -1e300",
        ),
        (
            "tune",
            &tuned,
            "--target: must lie in (0, 1] (a consistent fraction; 0 is reached by any run), got 1e300",
        ),
        (
            "generate-trial",
            &generated,
            "--raw-noise: must be a standard deviation from 0 to 1 V, got -1e300",
        ),
    ] {
        let e = status(o, 2, what);
        assert!(e.contains(says), "{what}: {e}");
    }
    assert!(!dir.join("r").exists() && !dir.join("g.csv").exists());
}

/// An --out where no directory can be made fails before the run, as the write failure
/// `inputs::unwritable_out_exits_1_with_one_line_and_no_partial_file` describes (exit 1, the
/// system's reason), and says so. The check creates a missing --out and removes it again: a
/// nested new --out still works, and a run refused for another reason leaves no directory.
/// A false-positive rate so small that `1 - alpha` is 1 to a double: the consistency test's
/// upper bound was infinite (every window "consistent", 100 %), and an alarm at
/// `alpha = 1e-17` was never raised on an actuator failed to 0, both with exit 0 (sweep 13).
/// At the bound, 1e-12, the run goes ahead.
#[test]
fn a_test_alpha_that_a_double_cannot_tell_from_0_is_refused() {
    let dir = scratch("refusals-tiny-alpha");
    for (i, (toml, field)) in [
        ("[consistency]\nalpha = 1e-17\n", "consistency.alpha"),
        ("[alarm]\nalpha = 1e-17\n", "alarm.alpha"),
        (
            "[health_change]\nenabled = true\nalpha = 1e-17\n",
            "health_change.alpha",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let o = simulate_toml(
            &dir,
            &format!("s{i}"),
            toml,
            &dir.join(format!("o{i}")),
            &["--duration", "0.2"],
        );
        let e = status(&o, 2, field);
        assert!(
            e.contains(&format!("s{i}.toml: field `{field}`: 1e-17 is below 1e-12")),
            "{e}"
        );
        assert!(!dir.join(format!("o{i}")).exists(), "{field}");
        let at_bound = toml.replace("1e-17", "1e-12");
        let o = simulate_toml(
            &dir,
            &format!("b{i}"),
            &at_bound,
            &dir.join(format!("b{i}")),
            &["--duration", "0.2"],
        );
        status(&o, 0, field);
    }
}

/// `[divergence] nis_updates` and `biased_updates` count consecutive updates; 2^63 - 1 was
/// accepted (sweep 13), a criterion that never fires. Above the longest NIS window, a million
/// updates, each is refused naming the field and how to turn the criterion off; the bound runs.
#[test]
fn divergence_counts_no_run_reaches_are_refused() {
    let dir = scratch("refusals-divergence-counts");
    for (i, (key, off)) in [
        ("nis_updates", "divergence.enabled = false"),
        ("biased_updates", "divergence.biased_updates = 0"),
    ]
    .into_iter()
    .enumerate()
    {
        for n in ["9223372036854775807", "1000001"] {
            let out = dir.join(format!("o{i}-{n}"));
            let o = simulate_toml(
                &dir,
                &format!("s{i}"),
                &format!("[divergence]\n{key} = {n}\n"),
                &out,
                &["--duration", "0.2"],
            );
            let e = status(&o, 2, key);
            assert!(
                e.contains(&format!(
                    "s{i}.toml: field `divergence.{key}`: must be at most 1000000 consecutive updates"
                )) && e.contains(&format!("got {n}")) && e.contains(off),
                "{e}"
            );
            assert!(!out.exists(), "{key} = {n}");
        }
        let o = simulate_toml(
            &dir,
            &format!("b{i}"),
            &format!("[divergence]\n{key} = 1000000\n"),
            &dir.join(format!("b{i}")),
            &["--duration", "0.2"],
        );
        status(&o, 0, key);
    }
}

#[test]
fn an_out_directory_is_checked_before_the_run_and_leaves_nothing_behind() {
    let dir = scratch("refusals-out-dir");
    let file = dir.join("plain-file");
    std::fs::write(&file, "x").unwrap();
    let short = "[run]\nduration = 0.05\n";
    let o = simulate_toml(&dir, "s", short, &file.join("sub"), &["--truth-only"]);
    let e = status(&o, 1, "under a file");
    assert!(
        e.contains("--out") && e.contains("checked before the run"),
        "{e}"
    );
    let nested = dir.join("a").join("b");
    status(
        &simulate_toml(&dir, "s", short, &nested, &["--truth-only"]),
        0,
        "nested",
    );
    assert!(nested.join("truth.csv").exists());
    let gone = dir.join("c").join("d");
    let o = simulate_toml(&dir, "bad", "[run]\nduration = -1.0\n", &gone, &[]);
    status(&o, 2, "bad scenario");
    assert!(
        !dir.join("c").exists(),
        "the probe left {}",
        dir.join("c").display()
    );
}

/// A directory that exists but takes no file: a mode-0555 directory, or (as root, who writes
/// through permission bits) `/sys`, which refuses a new file to anyone.
#[cfg(unix)]
fn unwritable_dir(dir: &Path) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let ro = dir.join("read-only");
    std::fs::create_dir_all(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    if std::fs::write(ro.join("probe"), "x").is_err() {
        return ro;
    }
    let sys = Path::new("/sys");
    assert!(
        std::fs::write(sys.join("reach-probe"), "x").is_err(),
        "no directory here refuses a new file"
    );
    sys.to_path_buf()
}

/// An existing `--out` directory, or an output file's directory, that takes no file was found
/// only when the outputs were written, after the work: `fit-stiffness --out /sys/s.toml`
/// failed after its 12 s fit, `simulate --out /sys` after the run. Each is now the runtime
/// failure it was (exit 1, the system's reason) before any work, and leaves nothing there.
#[cfg(unix)]
#[test]
fn an_output_directory_that_takes_no_file_is_found_before_the_work() {
    let dir = scratch("refusals-unwritable");
    let ro = unwritable_dir(&dir);
    let before: Vec<_> = std::fs::read_dir(&ro)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let o = simulate_toml(&dir, "s", "[run]\nduration = 0.2\n", &ro, &[]);
    let e = status(&o, 1, "simulate into an unwritable directory");
    assert!(
        e.contains(&format!(
            "--out {}: cannot write into the directory (checked before the run)",
            ro.display()
        )),
        "{e}"
    );
    let out = ro.join("s.toml");
    let o = fit_calibrated(&trials().join("T1.csv"), Some(&out), &["--delay-s", "0.1"]);
    let e = status(&o, 1, "fit-stiffness into an unwritable directory");
    assert!(
        e.contains(&format!(
            "--out {}: cannot write into {}",
            out.display(),
            ro.display()
        )),
        "{e}"
    );
    let o = reach()
        .args(["tune", "--iterations", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let e = status(&o, 1, "tune into an unwritable directory");
    assert!(e.contains("cannot write into"), "{e}");
    let after: Vec<_> = std::fs::read_dir(&ro)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(before, after, "nothing left in {}", ro.display());
}

/// An `--out` that is a symbolic link to nothing (or a loop of links) was "cannot create the
/// directory (checked before the run): File exists (os error 17)", exit 1, naming neither the
/// link nor its target. It is bad input naming both, exit 2; a link to a directory is written
/// through.
#[cfg(unix)]
#[test]
fn an_out_link_to_nothing_is_refused_naming_its_target() {
    let dir = scratch("refusals-out-dangling");
    let dangling = dir.join("dangling");
    std::os::unix::fs::symlink(dir.join("missing"), &dangling).unwrap();
    let looped = dir.join("loop");
    std::os::unix::fs::symlink(&looped, &looped).unwrap();
    for link in [&dangling, &looped] {
        let o = simulate_toml(&dir, "s", "[run]\nduration = 0.2\n", link, &[]);
        let e = status(&o, 2, "a link to nothing");
        assert!(
            e.contains(&format!("--out {}: is a symbolic link to ", link.display()))
                && e.contains("which does not exist or is a loop"),
            "{e}"
        );
    }
    assert!(!dir.join("missing").exists());
    let real = dir.join("real");
    std::fs::create_dir(&real).unwrap();
    let to_dir = dir.join("to-dir");
    std::os::unix::fs::symlink(&real, &to_dir).unwrap();
    let o = simulate_toml(&dir, "s", "[run]\nduration = 0.2\n", &to_dir, &[]);
    status(&o, 0, "a link to a directory");
    assert!(real.join("estimate.csv").exists());
}

// The third sweep (2026-12-24): outputs that replaced what their path named, a calibration
// ignored while summary.json named it, curves and figures that meant nothing.

/// Every output is renamed into place, so `--out` naming a FIFO or a device (`/dev/null`, which
/// as root is then a regular file) replaced it with exit 0; a symbolic link was replaced by the
/// file, leaving its target as it was. Such a node is refused before any work (exit 2); a link
/// is written through, as a shell's `>` writes.
#[cfg(unix)]
#[test]
fn an_output_on_a_fifo_is_refused_and_one_on_a_link_is_written_through() {
    use std::os::unix::fs::FileTypeExt;
    let dir = scratch("refusals-out-node");
    let fifo = dir.join("fifo");
    mkfifo(&fifo);
    let markers = trials().join("markers.csv");
    let o = reach()
        .arg("calibrate")
        .arg(&markers)
        .arg("--out")
        .arg(&fifo)
        .output()
        .unwrap();
    let e = status(&o, 2, "calibrate --out FIFO");
    assert!(
        e.contains("--out") && e.contains("fifo") && e.contains("not a regular file"),
        "{e}"
    );
    let log = dir.join("g.csv");
    let o = reach()
        .args(["generate-trial", "--health", "1,1,1", "--duration", "6"])
        .arg("--out")
        .arg(&log)
        .arg("--markers")
        .arg(&fifo)
        .output()
        .unwrap();
    let e = status(&o, 2, "generate-trial --markers FIFO");
    assert!(
        e.contains("--markers") && e.contains("not a regular file"),
        "{e}"
    );
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo()
    );
    assert_eq!(names(&dir), ["fifo"]);

    let target = dir.join("calibration-v2.toml");
    std::fs::write(&target, "old").unwrap();
    let link = dir.join("calibration.toml");
    std::os::unix::fs::symlink("calibration-v2.toml", &link).unwrap();
    let o = reach()
        .arg("calibrate")
        .arg(&markers)
        .arg("--out")
        .arg(&link)
        .output()
        .unwrap();
    status(&o, 0, "calibrate --out LINK");
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(&target)
            .unwrap()
            .contains("[[sensor]]")
    );
    assert_eq!(
        names(&dir),
        ["calibration-v2.toml", "calibration.toml", "fifo"]
    );

    // A link made ahead of its file (and a link to that link) creates the file through them,
    // as `>` does; the output replaced the first link by a regular file, the target absent.
    let ahead = dir.join("next.toml");
    std::os::unix::fs::symlink("via.toml", &ahead).unwrap();
    std::os::unix::fs::symlink("calibration-v3.toml", dir.join("via.toml")).unwrap();
    let o = reach()
        .arg("calibrate")
        .arg(&markers)
        .arg("--out")
        .arg(&ahead)
        .output()
        .unwrap();
    status(&o, 0, "calibrate --out LINK-TO-NOTHING-YET");
    assert!(
        std::fs::symlink_metadata(&ahead)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(dir.join("calibration-v3.toml"))
            .unwrap()
            .contains("[[sensor]]")
    );
}

/// `--calibration` maps raw_i outputs; a log of bend_i angles, a table of measurement columns
/// or a REACH recording has none, and the calibration was ignored with exit 0 while
/// summary.json named it as the one applied. Each is refused naming the log and the option.
#[test]
fn a_calibration_for_a_log_without_raw_outputs_is_refused() {
    let dir = scratch("refusals-calibration-unused");
    let sim = dir.join("sim");
    // With the filter: a --truth-only recording has no /reach/* topics, and reads as a bag.
    let o = simulate_toml(&dir, "s", "[run]\nduration = 0.3\n", &sim, &[]);
    status(&o, 0, "simulate");
    let cal = trials().join("calibration.toml");
    let bend = sim.join("measurements.csv");
    let imu = dir.join("imu");
    let imu_toml = "[run]\nduration = 0.3\n[[sensors]]\nkind = \"imu\"\nactuators = [1]\n";
    let o = simulate_toml(&dir, "imu", imu_toml, &imu, &["--truth-only"]);
    status(&o, 0, "simulate imu");
    let table = imu.join("measurements.csv");
    let sc = dir.join("imu.toml");
    for (what, log, config) in [
        ("bend log", &bend, false),
        ("measurement table", &table, true),
        ("REACH recording", &sim.join("run.mcap"), false),
    ] {
        let out = dir.join("out");
        let mut c = reach();
        c.arg("replay").arg(log).arg("--calibration").arg(&cal);
        if config {
            c.arg("--config").arg(&sc);
        }
        let o = c.arg("--out").arg(&out).output().unwrap();
        let e = status(&o, 2, what);
        let name = log.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            e.contains(&name) && e.contains("--calibration") && e.contains("angles"),
            "{what}: {e}"
        );
        assert!(
            !out.exists(),
            "{what}: the refused replay left {}",
            out.display()
        );
        let mut c = reach();
        c.arg("stream").arg("--calibration").arg(&cal);
        if config {
            c.arg("--config").arg(&sc);
        }
        let o = c.stdin(std::fs::File::open(log).unwrap()).output().unwrap();
        let e = status(&o, 2, &format!("stream of a {what}"));
        assert!(
            e.contains("--calibration") && e.contains("angles"),
            "{what}: {e}"
        );
        assert!(
            o.stdout.is_empty(),
            "{what}: {}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    let out = dir.join("stiffness.toml");
    let o = fit_calibrated(&bend, Some(&out), &[]);
    let e = status(&o, 2, "fit-stiffness");
    assert!(
        e.contains("measurements.csv") && e.contains("--calibration"),
        "{e}"
    );
    assert!(!out.exists());
}

/// A curve `c1 = c2 = 0` maps every raw output to one angle: the replay ran on sensors that
/// show no bend (what `calibrate` refuses to fit), and a coefficient that is not finite was
/// not named. So does a slope too small to move the angle by a nanoradian (`c2 = 1e-300`).
#[test]
fn a_calibration_without_slope_or_with_an_infinite_coefficient_names_it() {
    let dir = scratch("refusals-calibration-flat");
    let text = std::fs::read_to_string(trials().join("calibration.toml")).unwrap();
    let mut sensor = 0;
    let flat: Vec<String> = text
        .lines()
        .map(|l| {
            if l.starts_with("[[sensor]]") {
                sensor += 1;
            }
            match sensor == 2 && (l.starts_with("c1 = ") || l.starts_with("c2 = ")) {
                true => format!("{} = 0.0", &l[..2]),
                false => l.to_string(),
            }
        })
        .collect();
    let infinite = text.replacen("c3 = ", "c3 = inf # ", 1);
    // Not 0 but negligible (found by the fifth sweep): accepted, and replayed a constant.
    let tiny = flat.join("\n").replacen("c2 = 0.0", "c2 = 1e-300", 1);
    for (name, body, says) in [
        (
            "tiny",
            tiny,
            "sensor[1]: c1 = 0 and c2 = 1e-300 move the angle by less than 1e-9 rad over every \
             raw output a file may hold (|x| up to 1e150)",
        ),
        (
            "flat",
            flat.join("\n"),
            "sensor[1]: c1 = c2 = 0 maps every raw output",
        ),
        (
            "infinite",
            infinite,
            "sensor[0].c3: coefficients must be finite, got inf",
        ),
    ] {
        let cal = dir.join(format!("{name}.toml"));
        std::fs::write(&cal, body).unwrap();
        let out = dir.join(format!("o-{name}"));
        let o = reach()
            .arg("replay")
            .arg(trials().join("T1.csv"))
            .arg("--calibration")
            .arg(&cal)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let e = status(&o, 2, name);
        assert!(
            e.contains(&format!("{name}.toml")) && e.contains(says),
            "{e}"
        );
        assert!(!out.exists());
    }
}

/// Two messages that printed a value the file does not hold: `--skip-s 1e300` as 301 digits,
/// and a segment of 1e300 m as `segments[0] = 0e0` (the stiffness it gives, not a key).
#[test]
fn derived_values_are_named_as_such_and_in_exponent_form() {
    let dir = scratch("refusals-derived-values");
    let o = reach()
        .args(["observability", "--sensor", "bend", "--placements", "S1"])
        .args(["--duration", "2", "--skip-s", "1e300"])
        .output()
        .unwrap();
    let e = status(&o, 2, "observability --skip-s 1e300");
    assert!(e.contains("skip_s = 1e300 s") && e.len() < 200, "{e}");
    let seg = "[[fish.segments]]\nkind = \"actuator\"\nlength = 1e300\nelements = 4\n\
               youngs_modulus = 1e6\ndensity = 1000.0\nsection = { shape = \"circle\", diameter = 0.1 }\n";
    let o = simulate_toml(
        &dir,
        "long",
        &format!("[run]\nduration = 0.3\n[fish]\n{seg}"),
        &dir.join("o"),
        &[],
    );
    let e = status(&o, 2, "a 1e300 m segment");
    assert!(
        e.contains(
            "segments[0]: its element bending stiffness E I / l^3 at the head-side end = 0:"
        ) && e.contains("l = 2.5e299 m")
            && !e.contains("0e0"),
        "{e}"
    );
    assert!(!dir.join("o").exists());
}

/// A full-health trial whose `raw_2` never moves (a dead sensor) used to give a stiffness file
/// like any other, its A2 scale wherever the search stopped. The fit explains no bend of that
/// sensor (0 rad measured against the model's tenths of a radian), so it is refused naming the
/// column, and no file is written; the committed trial, whose amplitudes the fit matches to
/// 0.1 %, still fits (`lab::fit_stiffness_recovers_the_generated_variation`).
#[test]
fn a_stiffness_fit_that_explains_no_bend_of_a_sensor_writes_nothing() {
    let dir = scratch("refusals-dead-sensor");
    // The first 8 s of T1 (97 rows at 12 Hz: ramp, settling and a few gait periods) keep the
    // fit short.
    let mut first = None;
    let dead: Vec<String> = head_of_t1(97)
        .lines()
        .enumerate()
        .map(|(k, l)| {
            if k == 0 {
                return l.to_string();
            }
            let mut f: Vec<&str> = l.split(',').collect();
            let v = first.get_or_insert_with(|| f[2].to_string()).clone();
            f[2] = &v;
            f.join(",")
        })
        .collect();
    let log = dir.join("dead.csv");
    std::fs::write(&log, dead.join("\n") + "\n").unwrap();
    let out = dir.join("stiffness.toml");
    let o = fit_calibrated(&log, Some(&out), &["--delay-s", "0.1"]);
    let e = status(&o, 2, "fit-stiffness of a dead raw_2");
    assert!(e.contains("dead.csv: column raw_2 (A2)"), "{e}");
    assert!(e.contains("nothing is written"), "{e}");
    assert!(!out.exists());
}

/// An `--out` directory where a run's output name is taken by a directory (`summary.json/`)
/// failed only after the whole run (exit 1), and one taken by a FIFO (`estimate.csv`) was
/// replaced by a regular file. Both are refused before any work, naming the path, and the
/// directory is left as it was; `replay` checks the same names.
#[test]
fn a_run_output_name_taken_by_a_directory_or_fifo_is_refused_before_the_run() {
    let dir = scratch("refusals-run-file-kinds");
    let blocked = dir.join("blocked");
    std::fs::create_dir_all(blocked.join("summary.json")).unwrap();
    let o = reach()
        .args(["simulate", "--duration", "0.2", "--quiet", "--out"])
        .arg(&blocked)
        .output()
        .unwrap();
    let e = status(&o, 2, "simulate into a summary.json directory");
    assert!(
        e.contains("summary.json exists and is not a regular file (a directory)"),
        "{e}"
    );
    assert_eq!(names(&blocked), ["summary.json"]);
    let fifo_dir = dir.join("fifo");
    std::fs::create_dir_all(&fifo_dir).unwrap();
    let fifo = fifo_dir.join("estimate.csv");
    mkfifo(&fifo);
    let o = replay_calibrated(&trials().join("T1.csv"), &fifo_dir);
    let e = status(&o, 2, "replay into a directory with an estimate.csv FIFO");
    assert!(
        e.contains("estimate.csv exists and is not a regular file (a FIFO"),
        "{e}"
    );
    let m = std::fs::symlink_metadata(&fifo).unwrap();
    assert!(!m.is_file() && !m.is_dir(), "the FIFO is still there");
    assert_eq!(names(&fifo_dir), ["estimate.csv"]);
}

/// `mkfifo PATH`.
fn mkfifo(path: &Path) {
    let made = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(made.success());
}

#[test]
fn tune_iterations_beyond_round_off_exit_2_naming_the_bound() {
    let dir = scratch("refusals-tune-iterations");
    let sc = dir.join("t.toml");
    std::fs::write(&sc, "[run]\nduration = 0.3\n").unwrap();
    for n in ["65", "1000000000"] {
        for extra in [&[][..], &["--blocks"]] {
            let o = reach()
                .arg("tune")
                .arg("--config")
                .arg(&sc)
                .args(["--iterations", n])
                .args(extra)
                .arg("--report")
                .arg(dir.join("r.json"))
                .output()
                .unwrap();
            let e = status(&o, 2, &format!("tune --iterations {n} {extra:?}"));
            assert!(
                e.contains(&format!("--iterations: at most 64, got {n}"))
                    && e.contains("precision"),
                "{e}"
            );
            assert!(o.stdout.is_empty(), "the tune ran");
        }
    }
    assert_eq!(names(&dir), ["t.toml"]);
}

#[test]
fn generate_trial_refuses_a_raw_noise_beyond_the_sensors_swing() {
    let dir = scratch("refusals-raw-noise");
    for v in ["1e300", "1.5", "-0.1", "inf"] {
        let o = reach()
            .current_dir(&dir)
            .args(["generate-trial", "--health", "1,1,1", "--duration", "2"])
            .arg(format!("--raw-noise={v}"))
            .args(["--out", "g.csv", "--markers", "m.csv"])
            .output()
            .unwrap();
        let e = status(&o, 2, &format!("--raw-noise {v}"));
        assert!(
            e.contains("--raw-noise: must be a standard deviation from 0 to 1 V"),
            "{v}: {e}"
        );
        assert!(names(&dir).is_empty(), "{v}: {:?}", names(&dir));
    }
    // The bound itself is a trial (noisy, but a trial).
    let o = reach()
        .current_dir(&dir)
        .args(["generate-trial", "--health", "1,1,1", "--duration", "2"])
        .args(["--raw-noise", "1", "--out", "g.csv"])
        .output()
        .unwrap();
    status(&o, 0, "--raw-noise 1");
}

#[test]
fn an_output_name_taken_by_a_directory_or_fifo_is_refused_by_stream_observability_and_study() {
    let dir = scratch("refusals-out-file-kinds");
    let log = head_of_t1(30);

    // stream: refused before the first row, not after the whole input.
    let blocked = dir.join("stream-dir");
    std::fs::create_dir_all(blocked.join("summary.json")).unwrap();
    let fifo_dir = dir.join("stream-fifo");
    std::fs::create_dir_all(&fifo_dir).unwrap();
    mkfifo(&fifo_dir.join("summary.json"));
    for (out, kind) in [(&blocked, "(a directory)"), (&fifo_dir, "(a FIFO")] {
        let o = stream_of_with(&log, &["--quiet", "--out", out.to_str().unwrap()]);
        let e = status(&o, 2, &format!("stream --out {}", out.display()));
        assert!(
            e.contains(&format!(
                "summary.json exists and is not a regular file {kind}"
            )),
            "{e}"
        );
        assert!(o.stdout.is_empty(), "rows were streamed");
        assert_eq!(names(out), ["summary.json"]);
    }
    let m = std::fs::symlink_metadata(fifo_dir.join("summary.json")).unwrap();
    assert!(!m.is_file() && !m.is_dir(), "the FIFO is still there");

    // observability: the CSV was written, then the figure failed (or replaced the FIFO).
    let obs = dir.join("obs");
    std::fs::create_dir_all(&obs).unwrap();
    mkfifo(&obs.join("observability.svg"));
    let o = reach()
        .args(["observability", "--sensor", "bend", "--placements", "S1"])
        .args(["--duration", "1.3", "--out"])
        .arg(&obs)
        .output()
        .unwrap();
    let e = status(&o, 2, "observability into a FIFO");
    assert!(
        e.contains("observability.svg exists and is not a regular file (a FIFO"),
        "{e}"
    );
    assert_eq!(names(&obs), ["observability.svg"]);

    // study: a directory as summary.md failed only once the missing run had run; a FIFO as
    // study.json hung the study reading it (consistency_study kills it after 60 s).
    let out = dir.join("study");
    status(&consistency_study(&out, &[]), 0, "the first study");
    let sd = out.join("consistency");
    let run = sd.join("runs/0001-imu-S12345-A1.csv");
    std::fs::remove_file(&run).unwrap();
    std::fs::remove_file(sd.join("summary.md")).unwrap();
    std::fs::create_dir(sd.join("summary.md")).unwrap();
    let e = status(&consistency_study(&out, &[]), 2, "summary.md a directory");
    assert!(
        e.contains("summary.md") && e.contains("not a regular file (a directory)"),
        "{e}"
    );
    assert!(!run.exists(), "the missing run was run");
    std::fs::remove_dir(sd.join("summary.md")).unwrap();
    std::fs::rename(sd.join("study.json"), dir.join("study.json")).unwrap();
    mkfifo(&sd.join("study.json"));
    let e = status(&consistency_study(&out, &[]), 2, "study.json a FIFO");
    assert!(
        e.contains("study.json") && e.contains("not a regular file (a FIFO"),
        "{e}"
    );

    // merge: into a study directory whose timing.md is a directory, after runs.csv and
    // summary.md had been rewritten; and from a shard whose run file is a FIFO.
    std::fs::remove_file(sd.join("study.json")).unwrap();
    std::fs::rename(dir.join("study.json"), sd.join("study.json")).unwrap();
    status(&consistency_study(&out, &[]), 0, "the study completed");
    let merged = dir.join("merged");
    let merge = |into: &Path, from: &Path| {
        within_a_minute(
            reach()
                .args(["study", "merge", "--out"])
                .arg(into)
                .arg(from),
        )
    };
    status(&merge(&merged, &sd), 0, "the first merge");
    // (A study without --timing writes no timing.md, so the name is free for the directory.)
    assert!(!merged.join("timing.md").exists());
    std::fs::create_dir(merged.join("timing.md")).unwrap();
    std::fs::remove_file(merged.join("runs.csv")).unwrap();
    let e = status(&merge(&merged, &sd), 2, "merge into a timing.md directory");
    assert!(
        e.contains("timing.md") && e.contains("(a directory)"),
        "{e}"
    );
    assert!(
        !merged.join("runs.csv").exists(),
        "the merge wrote runs.csv"
    );
    std::fs::remove_file(&run).unwrap();
    mkfifo(&run);
    let e = status(
        &merge(&dir.join("merged-2"), &sd),
        2,
        "merge of a FIFO run file",
    );
    assert!(
        e.contains("0001-imu-S12345-A1.csv") && e.contains("(a FIFO"),
        "{e}"
    );
}

/// A raw output of 1e300 in a markers file overflowed the fit, which then refused the sensor as
/// one "with no varying output", naming no line; it is named at its line and column.
#[test]
fn a_markers_raw_output_too_large_to_fit_is_named_at_its_line() {
    let dir = scratch("refusals-markers-huge-raw");
    let mut lines: Vec<String> = head_of_markers(40).lines().map(str::to_string).collect();
    let mut f: Vec<String> = lines[11].split(',').map(str::to_string).collect();
    *f.last_mut().unwrap() = "1e300".into();
    lines[11] = f.join(",");
    let e = refused_calibration(&dir, "m.csv", &lines);
    assert!(
        e.contains("m.csv: line 12: column raw_3: 1e300 is too large a raw output"),
        "{e}"
    );
}

/// `generate-trial --duration 8e6` lay within the scenarios' former 1e8-step bound (96 million frames
/// at 12 Hz) and aborted allocating 23 GB up front (exit 134, "memory allocation failed"); it
/// is now past the runs' 2e6 steps, and a trial past 1e6 frames, within them, is refused before
/// it is simulated, as are 1e300 health values printed in full.
#[test]
fn generate_trial_refuses_a_trial_too_long_to_build_in_memory() {
    let dir = scratch("refusals-trial-frames");
    for (args, says) in [
        (
            &["--health", "1,1,1", "--duration", "8e6"][..],
            "--duration: must be a number of seconds from the step (0.0833333333333 s) to 2e6 steps",
        ),
        (
            &["--health", "1,1,1", "--duration", "100000"],
            "got 100000 s (1200001 frames)",
        ),
        (
            &["--health=1e300,1,1"],
            "--health: value 1e300 (A1) lies outside",
        ),
        (
            &["--health=-1e300,1,1"],
            "--health: value -1e300 (A1) must be a finite number",
        ),
    ] {
        let o = reach()
            .current_dir(&dir)
            .arg("generate-trial")
            .args(args)
            .args(["--out", "g.csv"])
            .output()
            .unwrap();
        let e = status(&o, 2, &format!("{args:?}"));
        assert!(e.contains(says) && e.len() < 400, "{args:?}: {e}");
    }
    assert!(names(&dir).is_empty(), "{:?}", names(&dir));
}

/// The first `rows` rows of T1 with the raw cells of the sensors `empty` (1-based) left empty.
fn t1_without(rows: usize, empty: &[usize]) -> String {
    head_of_t1(rows)
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<&str> = l.split(',').collect();
            for &s in empty.iter().filter(|_| i > 0) {
                f[s] = "";
            }
            format!("{}\n", f.join(","))
        })
        .collect()
}

/// A log without one sample (every sensor cell empty) was replayed and streamed as a run that
/// went well, exit 0: the filter only predicted. It is refused; a single sensor that never
/// reported is warned about; and fit-stiffness refuses such a sensor at once, not after the
/// whole fit with an amplitude of NaN.
#[test]
fn a_log_without_samples_is_refused_and_a_sensor_without_any_is_named() {
    let dir = scratch("refusals-no-samples");
    let log = dir.join("empty.csv");
    std::fs::write(&log, t1_without(40, &[1, 2, 3])).unwrap();
    let out = dir.join("o");
    let e = status(&replay_calibrated(&log, &out), 2, "replay of no samples");
    assert!(
        e.contains(
            "empty.csv: no row holds a sample: all 3 measurement(s) (bend_1, bend_2, bend_3)"
        ),
        "{e}"
    );
    assert!(!out.exists());
    let o = stream_of_with(
        t1_without(40, &[1, 2, 3]),
        &["--quiet", "--out", out.to_str().unwrap()],
    );
    let e = status(&o, 2, "stream of no samples");
    assert!(e.contains("<stdin>: no row held a sample"), "{e}");
    assert!(!out.exists());
    // One row, with samples: it was said to have every sensor cell empty. So was a log whose
    // rows after the first were all refused (a clock stuck at 1e300 s, where 1/12 s is lost;
    // such a time is now a bad row itself, beyond 1.8e10 s, so the clock here is stuck at 1000 s).
    let stuck: String = head_of_t1(5)
        .lines()
        .enumerate()
        .map(|(k, l)| match k {
            0 => format!("{l}\n"),
            _ => format!("1000{}\n", &l[l.find(',').unwrap()..]),
        })
        .collect();
    for (what, log, says) in [
        (
            "one row",
            head_of_t1(1),
            "<stdin>: only one row was estimated, and it made no measurement update (a row at \
             the estimator's start time takes the initial estimate without one;",
        ),
        (
            "a stuck clock",
            stuck,
            "<stdin>: only one row was estimated, the other 4 bad (the first: line 3: column t: \
             time 1000 does not increase",
        ),
    ] {
        let o = stream_of_with(log, &["--quiet", "--out", out.to_str().unwrap()]);
        let e = status(&o, 2, what);
        assert!(
            e.contains(says) && !e.contains("every sensor cell of all"),
            "{what}: {e}"
        );
        assert!(!out.exists());
    }

    let one = dir.join("one.csv");
    std::fs::write(&one, t1_without(40, &[2])).unwrap();
    let e = status(&replay_calibrated(&one, &out), 0, "replay without raw_2");
    assert!(
        e.contains("one.csv: warning: measurement(s) bend_2 hold no sample in any of the 40 rows"),
        "{e}"
    );
    let long = dir.join("long.csv");
    std::fs::write(&long, t1_without(120, &[2])).unwrap();
    let started = std::time::Instant::now();
    let e = status(
        &fit_calibrated(&long, None, &[]),
        2,
        "fit-stiffness without raw_2",
    );
    assert!(
        e.contains("long.csv: column raw_2 holds no sample in any of the 120 rows"),
        "{e}"
    );
    assert!(started.elapsed().as_secs() < 5, "the fit ran first");
}

/// A sensor whose `rate` is too low to sample within the run (1e-300 Hz) ran silently; the
/// run now says which measurements got no sample.
#[test]
fn simulate_warns_of_a_sensor_that_never_samples() {
    let dir = scratch("refusals-never-samples");
    let toml = "[run]\nduration = 0.3\n[[health]]\nactuator = 1\ntime = 0.1\nvalue = 0.0\n\
                [[sensors]]\nkind = \"bend\"\nactuators = [1]\nrate = 1e-300\n\
                [[sensors]]\nkind = \"bend\"\nactuators = [2]\n";
    let o = simulate_toml(&dir, "slow", toml, &dir.join("o"), &[]);
    let e = status(&o, 0, "a sensor at 1e-300 Hz");
    assert!(
        e.contains("measurement(s) bend_1 got no sample in the 0.3 s run") && !e.contains("bend_2"),
        "{e}"
    );
}

/// `manpage --out DIR` with a directory under one page's name wrote the pages before it and
/// then failed (exit 1): refused before any page, as a run's output files are.
#[test]
fn manpage_refuses_a_page_name_taken_by_a_directory_before_writing_any() {
    let dir = scratch("refusals-manpage");
    std::fs::create_dir_all(dir.join("reach-tune.1")).unwrap();
    let o = reach()
        .args(["manpage", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let e = status(&o, 2, "manpage into a reach-tune.1 directory");
    assert!(
        e.contains("reach-tune.1 exists and is not a regular file (a directory)"),
        "{e}"
    );
    assert_eq!(names(&dir), ["reach-tune.1"]);
}

/// A stream of a header and no row exited 0, reporting latencies of 0 ms and writing a
/// summary.json of them; it is refused as an input that ended before its first row.
#[test]
fn a_stream_of_a_header_alone_exits_2_and_writes_nothing() {
    let dir = scratch("refusals-stream-header-only");
    let out = dir.join("o");
    for text in [
        head_of_t1(0),
        head_of_t1(0).replace('\n', "\r\n") + "\r\n\r\n",
    ] {
        let o = stream_of_with(&text, &["--quiet", "--out", out.to_str().unwrap()]);
        let e = status(&o, 2, "a header alone");
        assert!(
            e.contains("<stdin>: the input ended after its header, before the first row"),
            "{e}"
        );
        assert!(!out.exists());
    }
}

/// `reach replay LOG EXTRA... --quiet --out OUT`.
fn replay_quiet(log: &Path, extra: &[&std::ffi::OsStr], out: &Path) -> Output {
    reach()
        .arg("replay")
        .arg(log)
        .args(extra)
        .args(["--quiet", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

/// A bend angle beyond a full turn of the actuator (±2π rad) is a bad row, naming its line and
/// column and asking whether the log is in degrees: a soft actuator bends a few tenths of a
/// radian, and a log in degrees was taken as a robot bending tens of radians. The same holds
/// for a trial log's `bend_i`, a measurement table's `bend_k` and a ROS 2 bag's bend message
/// (`mcap_input.rs`); an angle that a calibration makes of a raw output asks whether the
/// calibration is the sensor's.
#[test]
fn a_bend_angle_beyond_a_full_turn_is_a_bad_row_asking_for_degrees() {
    let dir = scratch("refusals-bend-degrees");
    let want = "beyond ±2π rad (a full turn of the actuator): are the angles in degrees?";
    // ucsd-3's three sensors (the embedded scenario for three columns), at its 12 Hz.
    let trial = dir.join("deg.csv");
    std::fs::write(
        &trial,
        "t,bend_1,bend_2,bend_3\n0,0.1,0.2,0.1\n0.083333,22.5,0.2,0.1\n",
    )
    .unwrap();
    let o = replay_quiet(&trial, &[], &dir.join("a"));
    let e = status(&o, 2, "a trial log in degrees");
    assert!(
        e.contains("line 3: column bend_1: a bend angle of 22.5 rad") && e.contains(want),
        "{e}"
    );
    // Within a full turn is a bend, however large for this fish.
    std::fs::write(
        &trial,
        "t,bend_1,bend_2,bend_3\n0,0.1,0.2,0.1\n0.083333,6.2,0.2,0.1\n",
    )
    .unwrap();
    let o = stream_of_with(std::fs::read_to_string(&trial).unwrap(), &["--quiet"]);
    assert!(!String::from_utf8_lossy(&o.stderr).contains(want));
    // A measurement table (bend sensors on A2 and A4 of the default fish).
    let sc = dir.join("two.toml");
    std::fs::write(&sc, "[[sensors]]\nkind = \"bend\"\nactuators = [2, 4]\n").unwrap();
    let table = dir.join("table.csv");
    std::fs::write(&table, "t,bend_4,bend_2\n0.01,0.1,0.1\n0.02,0.1,-40\n").unwrap();
    let o = replay_quiet(
        &table,
        &["--config".as_ref(), sc.as_os_str()],
        &dir.join("b"),
    );
    let e = status(&o, 2, "a table in degrees");
    assert!(
        e.contains("line 3: column bend_2: a bend angle of -40 rad") && e.contains(want),
        "{e}"
    );
    // A calibration whose curve sits 10 rad off.
    let cal = dir.join("off.toml");
    let text = std::fs::read_to_string(trials().join("calibration.toml")).unwrap();
    let shifted: String = text
        .lines()
        .map(|l| match l.strip_prefix("c3 = ") {
            Some(v) => format!("c3 = {}\n", v.parse::<f64>().unwrap() + 10.0),
            None => format!("{l}\n"),
        })
        .collect();
    std::fs::write(&cal, shifted).unwrap();
    let t1 = trials().join("T1.csv");
    let o = replay_quiet(
        &t1,
        &["--calibration".as_ref(), cal.as_os_str()],
        &dir.join("c"),
    );
    let e = status(&o, 2, "a calibration 10 rad off");
    assert!(
        e.contains("line 2: column raw_1")
            && e.contains("sensor[0]")
            && e.contains("beyond ±2π rad (a full turn of the actuator): is the calibration"),
        "{e}"
    );
    for d in ["a", "b", "c"] {
        assert!(!dir.join(d).exists(), "{d}");
    }
}

/// A stiffness scale a thousand times or more off nominal is refused, naming the entry: a
/// fitted scale lies near 1 (0.86 to 1.02 on the committed trials), and `scale = [1e-300]`
/// had replayed a fish with no bending stiffness. Within the range it is a correction.
#[test]
fn a_stiffness_scale_beyond_a_thousandfold_is_refused_naming_it() {
    let dir = scratch("refusals-stiffness-range");
    let t1 = trials().join("T1.csv");
    let cal = trials().join("calibration.toml");
    for (i, (scale, says)) in [
        (
            "[1e-300, 1, 1]",
            "field `scale[0]`: 1e-300 lies outside 1e-3..=1e3",
        ),
        (
            "[1, 1, 2000]",
            "field `scale[2]`: 2000 lies outside 1e-3..=1e3",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let s = dir.join(format!("s{i}.toml"));
        std::fs::write(&s, format!("scale = {scale}\n")).unwrap();
        let args = [
            "--calibration".as_ref(),
            cal.as_os_str(),
            "--stiffness".as_ref(),
            s.as_os_str(),
        ];
        let e = status(&replay_quiet(&t1, &args, &dir.join("r")), 2, scale);
        assert!(e.contains(says) && e.contains("youngs_modulus"), "{e}");
        assert!(!dir.join("r").exists());
    }
    let s = dir.join("ok.toml");
    std::fs::write(&s, "scale = [0.002, 1, 500]\n").unwrap();
    let args = [
        "--calibration".as_ref(),
        cal.as_os_str(),
        "--stiffness".as_ref(),
        s.as_os_str(),
    ];
    let head = dir.join("head.csv");
    std::fs::write(&head, head_of_t1(24)).unwrap();
    status(
        &replay_quiet(&head, &args, &dir.join("ok")),
        0,
        "scales within the range",
    );
}

// The third sweep (2026-12-24): leftovers of the second and values nobody had tried.

/// A step below a nanosecond is refused naming `run.dt`, whatever the duration: with
/// `duration = dt = 1e-300` the steps stayed under the bound and the run wrote times of 300
/// digits. A nanosecond itself is a step.
#[test]
fn a_step_below_a_nanosecond_is_refused_even_when_the_run_is_as_short() {
    let dir = scratch("refusals-sub-ns-dt");
    for (i, run) in [
        "duration = 1e-300\ndt = 1e-300",
        "duration = 1e-6\ndt = 1e-10",
    ]
    .into_iter()
    .enumerate()
    {
        let out = dir.join(format!("o{i}"));
        let o = simulate_toml(&dir, "tiny", &format!("[run]\n{run}\n"), &out, &[]);
        let e = status(&o, 2, run);
        assert!(
            e.contains("field `run.dt`:") && e.contains("shorter than the shortest step, 1e-9 s"),
            "{e}"
        );
        assert!(e.len() < 400, "{e}");
        assert!(!out.exists());
    }
    let o = simulate_toml(
        &dir,
        "ns",
        "[run]\nduration = 1e-8\ndt = 1e-9\n[[health]]\nactuator = 1\ntime = 0.0\nvalue = 0.5\n",
        &dir.join("ns"),
        &[],
    );
    status(&o, 0, "dt = 1e-9");
}

/// A noise variance below a double's resolution over the quantity's full range (an sd of
/// 1.4e-15 rad for a bend sensor) is refused naming the field: 1e-300 was accepted, changed no
/// bit of a reading, and as the filter's R made every update lean on the filter's jitter (the
/// run was the same for 1e-300 as for 5e-324). The smallest variance itself is accepted.
#[test]
fn a_noise_below_a_doubles_resolution_is_refused_naming_the_field() {
    let dir = scratch("refusals-tiny-noise");
    for (key, value, says) in [
        (
            "covariance",
            "[1e-300]",
            "sensors[0].covariance`: component 0",
        ),
        (
            "filter_covariance",
            "[1e-300]",
            "sensors[0].filter_covariance`: component 0",
        ),
        (
            "covariance",
            "[1.0, 1e-30, 1.0]",
            "sensors[0].covariance`: component 1",
        ),
    ] {
        let kind = if value.contains(',') { "imu" } else { "bend" };
        let toml = format!(
            "[run]\nduration = 0.2\n[[sensors]]\nkind = \"{kind}\"\nactuators = [1]\n{key} = {value}\n"
        );
        let out = dir.join("o");
        let e = status(&simulate_toml(&dir, "noise", &toml, &out, &[]), 2, &toml);
        assert!(
            e.contains(says) && e.contains("less than the smallest noise such a sensor can have"),
            "{e}"
        );
        assert!(!out.exists());
    }
    let toml = "[run]\nduration = 0.2\n[[sensors]]\nkind = \"bend\"\nactuators = [1, 2, 3, 4, 5]\n\
                covariance = [2e-30]\n";
    status(
        &simulate_toml(&dir, "least", toml, &dir.join("least"), &[]),
        0,
        "the least variance",
    );
}

/// Health bounds beyond ±10 are refused naming `filter.health_bounds`: `[0, 1e300]` was
/// accepted, and with `initial_health = 1e300` the filter failed on every step while the run
/// exited 0 with an RMS of inf.
#[test]
fn health_bounds_beyond_tenfold_are_refused() {
    let dir = scratch("refusals-health-bounds");
    for bounds in ["[-1e300, 1e300]", "[0.0, 1e300]", "[-11.0, 1.5]"] {
        let toml = format!("[run]\nduration = 0.2\n[filter]\nhealth_bounds = {bounds}\n");
        let out = dir.join("o");
        let e = status(&simulate_toml(&dir, "hb", &toml, &out, &[]), 2, bounds);
        assert!(
            e.contains("field `filter.health_bounds`:") && e.contains("reaches beyond ±10"),
            "{e}"
        );
        assert!(!out.exists());
    }
    let toml = "[run]\nduration = 0.2\n[filter]\nhealth_bounds = [-10.0, 10.0]\n";
    status(
        &simulate_toml(&dir, "ten", toml, &dir.join("ten"), &[]),
        0,
        "bounds of ±10",
    );
}

/// `[output] formats = []` asks for none of the optional files: the run writes `summary.json`
/// alone (its metrics, for a sweep that wants no series), and `--plot` still adds the figures.
#[test]
fn an_empty_formats_list_writes_the_summary_alone() {
    let dir = scratch("refusals-no-formats");
    let toml = "[run]\nduration = 0.3\n[output]\nformats = []\n";
    let out = dir.join("o");
    status(
        &simulate_toml(&dir, "none", toml, &out, &[]),
        0,
        "formats = []",
    );
    assert_eq!(names(&out), ["summary.json"]);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["rms"].is_number(), "{s}");
    let plotted = dir.join("p");
    status(
        &simulate_toml(&dir, "none", toml, &plotted, &["--plot"]),
        0,
        "formats = [] --plot",
    );
    assert_eq!(names(&plotted), ["health.svg", "nis.svg", "summary.json"]);
    let twice = dir.join("t");
    let toml = "[run]\nduration = 0.3\n[output]\nformats = [\"csv\", \"csv\"]\n";
    status(
        &simulate_toml(&dir, "twice", toml, &twice, &[]),
        0,
        "csv twice",
    );
    assert_eq!(
        names(&twice),
        [
            "alarms.csv",
            "estimate.csv",
            "measurements.csv",
            "metrics.csv",
            "summary.json",
            "truth.csv"
        ]
    );
}

/// A Slurm array larger than the study (`--shard 4/4` of the consistency study's 3 runs) gives
/// an empty shard: it exits 0 writing `study.json` alone, warns naming the counts, and the merge
/// takes it with the others (before, it finished silently with `--quiet`).
#[test]
fn a_shard_past_the_studys_runs_is_empty_and_merges() {
    let dir = scratch("refusals-empty-shard");
    let shard = |i: usize| {
        reach()
            .args([
                "study",
                "consistency",
                "--quiet",
                "--duration",
                "0.2",
                "--jobs",
                "1",
            ])
            .args(["--shard", &format!("{i}/4"), "--out"])
            .arg(dir.join(format!("s{i}")))
            .output()
            .unwrap()
    };
    for i in 1..=3 {
        status(&shard(i), 0, &format!("shard {i}/4"));
    }
    let e = status(&shard(4), 0, "shard 4/4");
    assert!(
        e.contains("shard 4/4 holds none of the study's 3 runs"),
        "{e}"
    );
    assert_eq!(names(&dir.join("s4/consistency")), ["runs", "study.json"]);
    assert!(names(&dir.join("s4/consistency/runs")).is_empty());
    // Run again (a resubmitted task): the same empty shard.
    status(&shard(4), 0, "shard 4/4 again");
    let mut merge = reach();
    merge.args(["study", "merge", "--out"]).arg(dir.join("m"));
    for i in 1..=4 {
        merge.arg(dir.join(format!("s{i}/consistency")));
    }
    status(&merge.output().unwrap(), 0, "merge with the empty shard");
    let rows = std::fs::read_to_string(dir.join("m/runs.csv")).unwrap();
    assert_eq!(rows.lines().count(), 4, "{rows}");
}

/// `[gait] tau_offset` is refused while `c_o` is 0 (the `linear` preset's, or given): the offset
/// torque is c_o × tau_offset, so `tau_offset = [1e300, ...]` ran as if left out. With a
/// turning preset's c_o it is the offset.
#[test]
fn a_torque_offset_without_its_gain_is_refused() {
    let dir = scratch("refusals-tau-offset");
    for (gait, says) in [
        (
            "tau_offset = [1e300, 0, 0, 0, 0]",
            "the `linear` preset's c_o",
        ),
        (
            "preset = \"turn-low\"\nc_o = 0.0\ntau_offset = [1, 0, 0, 0, 0]",
            "c_o given as 0",
        ),
    ] {
        let toml = format!("[run]\nduration = 0.2\n[gait]\n{gait}\n");
        let out = dir.join("o");
        let e = status(&simulate_toml(&dir, "g", &toml, &out, &[]), 2, gait);
        assert!(
            e.contains("field `gait.tau_offset`: has no effect with gait.c_o = 0")
                && e.contains(says),
            "{e}"
        );
        assert!(!out.exists());
    }
    let toml =
        "[run]\nduration = 0.2\n[gait]\npreset = \"turn-low\"\ntau_offset = [1, 0, 0, 0, 0]\n";
    status(
        &simulate_toml(&dir, "turn", toml, &dir.join("turn"), &[]),
        0,
        "an offset with c_o",
    );
}

/// `[truth] safety = 1e-300` is refused naming `truth.safety` (since the fifth sweep; before,
/// `truth` and a mesh to coarsen), with the sub-step count in exponent form: the message
/// printed it with all its 300 digits.
#[test]
fn a_tiny_safety_factor_names_the_sub_steps_in_exponent_form() {
    let dir = scratch("refusals-tiny-safety");
    for section in ["truth", "filter_model"] {
        let toml = format!("[run]\nduration = 0.2\n[{section}]\nsafety = 1e-300\n");
        let e = status(
            &simulate_toml(&dir, "safety", &toml, &dir.join("o"), &[]),
            2,
            section,
        );
        assert!(
            e.contains(&format!(
                "field `{section}.safety`: 1e-300 makes the explicit sub-step"
            )) && e.contains("e30")
                && e.contains("sub-steps per 0.01 s step"),
            "{e}"
        );
        assert!(e.len() < 500, "{e}");
    }
}

/// A trial log's `health_i` above ten times full torque is a bad row naming its line and
/// column, and asks whether the column is in percent: `health_1 = 1e300` was accepted and the
/// metrics' RMS overflowed to null; a lab logging 100 for a healthy pump gave RMS 99. Ten itself
/// is a health.
#[test]
fn a_logged_health_above_tenfold_is_a_bad_row() {
    let dir = scratch("refusals-log-health");
    let with_health = |v: &str| -> String {
        let text = head_of_t1(24);
        let mut lines = text.lines();
        let mut out = format!("{}\n", lines.next().unwrap());
        for (k, l) in lines.enumerate() {
            let mut cells: Vec<&str> = l.split(',').collect();
            if k == 3 {
                cells[4] = v;
            }
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out
    };
    let cal = trials().join("calibration.toml");
    let args = ["--calibration".as_ref(), cal.as_os_str()];
    for v in ["1e300", "100"] {
        let log = dir.join("h.csv");
        std::fs::write(&log, with_health(v)).unwrap();
        let e = status(&replay_quiet(&log, &args, &dir.join("o")), 2, v);
        assert!(
            e.contains("line 5: column health_1")
                && e.contains(&format!("health {v} is more than 10 times full torque"))
                && e.contains("in percent?"),
            "{e}"
        );
        assert!(!dir.join("o").exists());
    }
    let log = dir.join("ten.csv");
    std::fs::write(&log, with_health("10")).unwrap();
    status(&replay_quiet(&log, &args, &dir.join("ten")), 0, "health 10");
}

/// A measurement table's IMU or GPS value beyond its quantity's full range (1000 m/s², 100
/// rad/s, 10 km) is a bad row naming line and column, as a bend angle beyond a full turn is:
/// `imu_2_ax = 1e300` made the filter fail on every step of a replay that exited 0. The
/// simulation's own table replays.
#[test]
fn a_measurement_beyond_its_full_range_is_a_bad_row() {
    let dir = scratch("refusals-measurement-range");
    let sc = dir.join("imu-gps.toml");
    std::fs::write(
        &sc,
        "[run]\nduration = 0.3\n[[sensors]]\nkind = \"imu\"\nactuators = [2]\n\
         [[sensors]]\nkind = \"gps\"\n",
    )
    .unwrap();
    let sim = dir.join("sim");
    let o = reach()
        .args(["simulate", "--quiet", "--config"])
        .arg(&sc)
        .arg("--out")
        .arg(&sim)
        .output()
        .unwrap();
    status(&o, 0, "simulate");
    let table = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    assert!(
        table.starts_with("t,imu_2_ax,imu_2_ay,imu_2_wz,gps_x,gps_y\n"),
        "{table}"
    );
    let args = ["--config".as_ref(), sc.as_os_str()];
    for (col, v, says) in [
        (
            1,
            "1e300",
            "column imu_2_ax: an acceleration of 1e300 m/s² lies beyond ±1000 m/s²",
        ),
        (
            3,
            "-200",
            "column imu_2_wz: a yaw rate of -200 rad/s lies beyond ±100 rad/s",
        ),
        (
            4,
            "20000",
            "column gps_x: a GPS position of 20000 m lies beyond ±10000 m",
        ),
    ] {
        let bad: String = table
            .lines()
            .enumerate()
            .map(|(k, l)| {
                let mut cells: Vec<&str> = l.split(',').collect();
                if k == 3 {
                    cells[col] = v;
                }
                format!("{}\n", cells.join(","))
            })
            .collect();
        let log = dir.join("bad.csv");
        std::fs::write(&log, bad).unwrap();
        let e = status(&replay_quiet(&log, &args, &dir.join("o")), 2, says);
        assert!(e.contains("line 4: ") && e.contains(says), "{e}");
        assert!(!dir.join("o").exists());
    }
    status(
        &replay_quiet(&sim.join("measurements.csv"), &args, &dir.join("ok")),
        0,
        "the simulated table",
    );
}

/// A trial log's `health_i` with an empty cell is refused by `replay`, naming the column and
/// the time: the cell was read as NaN, and the run was rated "poor" with an RMS of null.
#[test]
fn an_empty_health_cell_is_refused_by_replay() {
    let dir = scratch("refusals-empty-health");
    let text = head_of_t1(24);
    let log: String = text
        .lines()
        .enumerate()
        .map(|(k, l)| {
            let mut cells: Vec<&str> = l.split(',').collect();
            if k == 5 {
                cells[5] = "";
            }
            format!("{}\n", cells.join(","))
        })
        .collect();
    let path = dir.join("gap.csv");
    std::fs::write(&path, log).unwrap();
    let cal = trials().join("calibration.toml");
    let args = ["--calibration".as_ref(), cal.as_os_str()];
    let e = status(
        &replay_quiet(&path, &args, &dir.join("o")),
        2,
        "empty health_2",
    );
    assert!(
        e.contains("gap.csv: column health_2: empty at t = 0.333333 s (1 of 24 rows)"),
        "{e}"
    );
    assert!(!dir.join("o").exists());
}

/// `fit-stiffness` refuses a log whose known health it cannot use, before the fit: an empty
/// `health_i` cell made every fitted amplitude NaN and the error blamed the sensor, and a health
/// that changes during the log was fitted as the first row's, silently.
#[test]
fn fit_stiffness_refuses_an_empty_or_changing_health() {
    let dir = scratch("refusals-fit-health");
    let text = std::fs::read_to_string(trials().join("T1.csv")).unwrap();
    let edit = |f: &dyn Fn(usize, &mut Vec<String>)| -> String {
        text.lines()
            .enumerate()
            .map(|(k, l)| {
                let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
                if k > 0 {
                    f(k, &mut cells);
                }
                format!("{}\n", cells.join(","))
            })
            .collect()
    };
    for (name, log, says) in [
        (
            "empty",
            edit(&|k, c| {
                if k == 1 {
                    c[4].clear();
                }
            }),
            "column health_1: empty at t = 0 s: the fit simulates the fish at the log's known health",
        ),
        (
            "changing",
            edit(&|k, c| {
                if k > 150 {
                    c[4] = "0.2".into();
                }
            }),
            "column health_1: changes from 1 to 0.2 at t = 12.5 s",
        ),
    ] {
        let path = dir.join(format!("{name}.csv"));
        std::fs::write(&path, log).unwrap();
        let out = dir.join("s.toml");
        let e = status(&fit_calibrated(&path, Some(&out), &[]), 2, name);
        assert!(e.contains(says), "{e}");
        assert!(!out.exists());
    }
}

/// `fit-stiffness` refuses a trial with a failed actuator before the fit: T3 (health 0, 1, 1)
/// exited 0 with A1's scale 19 % off the truth and A2's 20 %, fitted to a bend A1 does not
/// drive. T7 (0.8, 1, 1), a degraded but working actuator, is still fitted.
#[test]
fn fit_stiffness_refuses_a_trial_with_a_failed_actuator() {
    let dir = scratch("refusals-fit-failed");
    for (trial, says) in [
        (
            "T3.csv",
            "T3.csv: column health_1: 0 at t = 0 s: actuator A1 is failed (health below 0.1)",
        ),
        (
            "T5.csv",
            "T5.csv: column health_1: 0 at t = 0 s: actuator A1 is failed",
        ),
        (
            "T4.csv",
            "T4.csv: column health_2: 0 at t = 0 s: actuator A2 is failed",
        ),
    ] {
        let out = dir.join("s.toml");
        let o = fit_calibrated(&trials().join(trial), Some(&out), &["--delay-s", "0.1"]);
        let e = status(&o, 2, trial);
        assert!(e.contains(says), "{trial}: {e}");
        assert!(
            !e.contains("iterations"),
            "{trial}: fitted before refusing: {e}"
        );
        assert!(!out.exists(), "{trial}: wrote {}", out.display());
    }
    let out = dir.join("t7.toml");
    let o = fit_calibrated(&trials().join("T7.csv"), Some(&out), &["--delay-s", "0.1"]);
    status(&o, 0, "T7.csv");
    assert!(out.exists());
}

/// A `--duration` goes through the checks of the scenario's own `run.duration`: with
/// `[gait] ramp_s = 0.3` the scenario's `duration = 0.2` was refused, but `--duration 0.2`
/// ran a gait that never reached its amplitude, with exit 0. A run past the ramp is accepted.
#[test]
fn a_duration_override_is_checked_against_the_gait_ramp() {
    let dir = scratch("refusals-duration-ramp");
    let toml = "[run]\nduration = 20.0\n\n[gait]\nramp_s = 0.3\n";
    let says = "--duration 0.2: ";
    let field = "field `gait.ramp_s`: the amplitude ramp of 0.3 s is not shorter than the run \
                 (0.2 s: run.duration, or --duration)";
    let out = dir.join("sim");
    let o = simulate_toml(&dir, "ramp", toml, &out, &["--duration", "0.2"]);
    let e = status(&o, 2, "simulate --duration 0.2");
    assert!(e.contains(says) && e.contains(field), "{e}");
    assert!(!out.exists(), "wrote {}", out.display());
    let study = dir.join("study");
    let sc = dir.join("ramp.toml");
    let o = consistency_study(&study, &["--config", sc.to_str().unwrap(), "--jobs", "1"]);
    let e = status(&o, 2, "study --duration 0.2");
    assert!(e.contains(says) && e.contains(field), "{e}");
    assert!(!study.exists(), "wrote {}", study.display());
    let o = simulate_toml(
        &dir,
        "ramp",
        toml,
        &out,
        &["--duration", "0.4", "--truth-only"],
    );
    status(&o, 0, "simulate --duration 0.4");
}

/// A bad `[log]` is refused when the scenario is read, whatever the log: `sync_window_s` of a
/// whole step or more and a `gps_origin` off the globe were checked only where a ROS 2 bag is
/// read, so a scenario carrying them simulated and replayed CSV logs with exit 0. An `ignore`
/// list naming a topic twice, an empty topic or a mapped topic was accepted; a mapped topic
/// listed there was silently skipped.
#[test]
fn a_bad_log_section_is_refused_with_the_scenario() {
    let dir = scratch("refusals-log-section");
    for (name, log, want) in [
        (
            "window",
            "sync_window_s = 0.02",
            "field `log.sync_window_s`: [log] sync_window_s = 0.02: must be at least 0 and less than run.dt = 0.01 s",
        ),
        (
            "origin",
            "gps_origin = { latitude = 95, longitude = 0, heading_deg = 0 }",
            "field `log.gps_origin`: [log] gps_origin.latitude = 95: must be a number of degrees from -90 to 90",
        ),
        (
            "heading",
            "gps_origin = { latitude = 32.9, longitude = -117.3, heading_deg = inf }",
            "[log] gps_origin.heading_deg = inf",
        ),
        (
            "ignore-twice",
            "ignore = [\"/camera\", \"/camera\"]",
            "field `log.ignore`: [log] ignore lists the topic \"/camera\" twice",
        ),
        (
            "ignore-empty",
            "ignore = [\"/camera\", \"\"]",
            "field `log.ignore`: [log] ignore: entry 1 is an empty topic name",
        ),
        (
            "ignore-mapped",
            "ignore = [\"/bend_1\"]\ntopics = { \"/bend_1\" = \"bend_1\" }",
            "[log] ignore lists the topic \"/bend_1\", which [log.topics] maps",
        ),
    ] {
        let out = dir.join(name);
        let toml = format!("[run]\nduration = 0.2\n\n[log]\n{log}\n");
        let o = simulate_toml(&dir, name, &toml, &out, &[]);
        let e = status(&o, 2, name);
        assert!(e.contains(want), "{name}: no {want:?} in {e}");
        assert!(!out.exists(), "{name}: wrote {}", out.display());
    }
}

/// Found by the sixth bad-input sweep (2026-12-25): `[health_noise] min_sd = 1e-200` is
/// positive, but the law clamps to its square, which underflows to 0, the floor `min_sd = 0` is
/// refused for (the random walk can close). It ran with exit 0; now exit 2 naming the file and
/// the key, before any output. A floor of 1.5e-154, whose square is a normal number, runs.
#[test]
fn a_health_noise_floor_whose_square_underflows_is_refused() {
    let dir = scratch("refusals-health-noise-floor");
    for (name, keys, code) in [
        ("tiny", "min_sd = 1e-200\nmax_sd = 1e-200", 2),
        ("subnormal", "min_sd = 5e-324", 2),
        ("smallest", "min_sd = 1.5e-154", 0),
    ] {
        let out = dir.join(name);
        let toml = format!("[run]\nduration = 0.1\n\n[health_noise]\nadaptive = true\n{keys}\n");
        let o = simulate_toml(&dir, name, &toml, &out, &[]);
        let e = status(&o, code, name);
        if code == 2 {
            assert!(
                e.contains(&format!("{name}.toml"))
                    && e.contains("field `health_noise.min_sd`")
                    && e.contains("its square"),
                "{name}: {e}"
            );
            assert!(!out.exists(), "{name}: wrote {}", out.display());
        } else {
            assert!(out.join("summary.json").exists(), "{name}: {e}");
        }
    }
}

/// Found by the sixth bad-input sweep (2026-12-25): on a fish of 10 or more actuators the table
/// labels A12 alone `S12` and A1 with A2 `S1.2`, but `--placements S12` was read digit by digit
/// and ran A1 and A2 (its row labelled `S1.2`), silently. A label without dots is now one
/// actuator there, as the table prints it; run-together digits naming no actuator are refused
/// with exit 2, saying how to separate them.
#[test]
fn observability_placements_on_a_large_fish_read_the_labels_its_table_prints() {
    let dir = scratch("refusals-placements-large-fish");
    let seg = "[[fish.segments]]\nkind = \"actuator\"\nlength = 0.2\nelements = 4\n\
               youngs_modulus = 1e6\ndensity = 1000.0\n\
               section = { shape = \"circle\", diameter = 0.1 }\n";
    let cfg = dir.join("fish12.toml");
    std::fs::write(
        &cfg,
        format!(
            "[run]\nduration = 1.5\n[fish]\n{}[[sensors]]\nkind = \"bend\"\n\
             actuators = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]\n",
            seg.repeat(12)
        ),
    )
    .unwrap();
    let run = |p: &str| {
        reach()
            .args(["observability", "--sensor", "bend", "--skip-s", "0.5"])
            .arg("--config")
            .arg(&cfg)
            .args(["--placements", p])
            .output()
            .unwrap()
    };
    let labels = |o: &Output| -> Vec<String> {
        String::from_utf8_lossy(&status_ok_stdout(o))
            .lines()
            .filter(|l| l.starts_with("| bend |"))
            .map(|l| l.split('|').nth(2).unwrap().trim().to_string())
            .collect()
    };
    assert_eq!(labels(&run("S12")), ["S12"]);
    assert_eq!(labels(&run("S1.2")), ["S1.2"]);
    let mut both = labels(&run("S12,S1.2"));
    both.sort();
    assert_eq!(both, ["S1.2", "S12"]);
    let e = status(&run("S123"), 2, "S123");
    assert!(
        e.contains("--placements: \"S123\" names A123, not one of this fish's actuators A1..A12")
            && e.contains("S1.2.13"),
        "{e}"
    );
    let e = status(&run("S1.2,S2.1"), 2, "twice");
    assert!(e.contains("--placements: S1.2 is given twice"), "{e}");
}

/// Found by the sixth bad-input sweep (2026-12-25): `[health_noise] min_sd` above 10, the
/// largest `max_sd`, was refused naming `health_noise.max_sd` ("must lie in [min_sd, 10] =
/// [20, 10]"), a key the file did not give, and `min_sd = inf` as "must be a positive number".
/// Both name min_sd and its bound now (exit 2, no output).
#[test]
fn a_health_noise_floor_above_every_cap_names_min_sd() {
    let dir = scratch("refusals-health-noise-floor-high");
    for (name, keys) in [
        ("twenty", "min_sd = 20"),
        ("both", "min_sd = 20\nmax_sd = 20"),
        ("inf", "min_sd = inf"),
    ] {
        let out = dir.join(name);
        let toml = format!("[run]\nduration = 0.1\n\n[health_noise]\nadaptive = true\n{keys}\n");
        let o = simulate_toml(&dir, name, &toml, &out, &[]);
        let e = status(&o, 2, name);
        assert!(
            e.contains(&format!("{name}.toml"))
                && e.contains(
                    "field `health_noise.min_sd`: must be at most 10 (the largest max_sd)"
                ),
            "{name}: {e}"
        );
        assert!(!out.exists(), "{name}: wrote {}", out.display());
    }
}

/// A TOML integer is 64-bit signed, so a `[run] seed` above 2^63 - 1 cannot be written (the seed
/// itself is a u64, which `--seed` takes whole). It was refused with only the TOML library's
/// "u64 value was too large" at its line, naming neither the field nor the limit. Now it, and any
/// other integer past the limit, is named by its field (`sensors[1].rate` for an array of
/// tables) with the limit and the line, exit 2, nothing written; 2^63 - 1 itself is a seed.
#[test]
fn a_toml_integer_above_2_63_names_its_field_and_the_limit() {
    let dir = scratch("refusals-toml-i64");
    let run = "[run]\nduration = 0.05\n";
    for (i, (toml, field)) in [
        (format!("{run}seed = 9223372036854775808\n"), "run.seed"),
        (
            format!("{run}seed = 18446744073709551615 # u64::MAX\n"),
            "run.seed",
        ),
        (format!("{run}seed = 18446744073709551616\n"), "run.seed"),
        (
            format!("{run}[consistency]\nwindow = 9223372036854775808\n"),
            "consistency.window",
        ),
        (
            format!(
                "{run}[[sensors]]\nkind = \"bend\"\nactuators = [1]\n[[sensors]]\nkind = \
                 \"bend\"\nactuators = [2]\nrate = 9223372036854775808\n"
            ),
            "sensors[1].rate",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let out = dir.join(format!("o{i}"));
        let o = simulate_toml(&dir, &format!("s{i}"), &toml, &out, &["--truth-only"]);
        let e = status(&o, 2, field);
        let errors: Vec<&str> = e.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{field}: {e}");
        for want in [
            format!("s{i}.toml"),
            format!("field `{field}`"),
            "2^63 - 1 = 9223372036854775807".to_string(),
            "line ".to_string(),
        ] {
            assert!(errors[0].contains(&want), "{want}: {e}");
        }
        assert_eq!(errors[0].contains("--seed"), field == "run.seed", "{e}");
        assert!(!out.exists(), "{field}: {}", out.display());
    }
    let o = simulate_toml(
        &dir,
        "largest",
        &format!("{run}seed = 9223372036854775807\n"),
        &dir.join("largest"),
        &["--truth-only"],
    );
    status(&o, 0, "the largest seed TOML holds");
    let summary = std::fs::read_to_string(dir.join("largest").join("summary.json")).unwrap();
    assert!(summary.contains("9223372036854775807"), "{summary}");
}

/// A replay keeps a record per row, as a run does, so a log longer than the longest run is
/// refused before any output is written; at 2e6 steps the bound lies one row further on.
#[test]
fn a_log_longer_than_the_longest_run_is_refused_before_anything_is_written() {
    use std::io::Write;
    let dir = scratch("replay_too_long");
    let log = dir.join("long.csv");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&log).unwrap());
    writeln!(w, "t,bend_1,bend_2,bend_3,bend_4,bend_5").unwrap();
    // 2e6 + 1 steps: rows 0..=2_000_001 at the default's 0.01 s.
    for k in 0..=2_000_001u32 {
        writeln!(w, "{}.{:02},0,0,0,0,0", k / 100, k % 100).unwrap();
    }
    drop(w);
    let out = dir.join("out");
    let o = reach()
        .arg("replay")
        .arg(&log)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    let e = status(&o, 2, "a log of 2e6 + 1 steps");
    assert!(e.contains("long.csv"), "names the file: {e}");
    assert!(e.contains("2000002 rows"), "says how long it is: {e}");
    assert!(e.contains("more than 2e6"), "gives the bound: {e}");
    assert!(e.contains("reach stream"), "says what takes it: {e}");
    assert!(!out.exists(), "wrote nothing");
    std::fs::remove_file(&log).unwrap();
}
