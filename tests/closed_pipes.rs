//! A stderr or stdout whose reader has gone (`reach ... | head` once `head` is done): every
//! command keeps the exit status its run decides (0, 1 or 2) and says which write failed, where
//! `eprintln!` and `print!` panicked (exit 101). Found by the robustness sweep of 2026-12-25
//! (`docs/results/replay.md`, "Sweep 12").

use std::io::Write;
use std::process::Stdio;

use crate::cli::{head_of_t1, reach, status, trials};

/// The write end of a pipe whose reader has already gone: what `| head -1` leaves once `head`
/// is done.
fn pipe_without_reader() -> Stdio {
    let mut sink = std::process::Command::new("true")
        .stdin(Stdio::piped())
        .spawn()
        .unwrap();
    let w = sink.stdin.take().unwrap();
    sink.wait().unwrap();
    Stdio::from(w)
}

/// `reach ARGS` with stdout a pipe whose reader has gone, stderr captured.
fn into_gone_reader(args: &[&str]) -> std::process::Output {
    reach()
        .args(args)
        .stdout(pipe_without_reader())
        .stderr(Stdio::piped())
        .output()
        .unwrap()
}

/// With stderr a pipe whose reader has gone (`reach stream < log 2>&1 | head -1` once `head`
/// is done), every message to stderr failed and `eprintln!` panicked: the exit status was 101
/// whatever happened, so a script could not tell a bad input (2) from a success (0).
#[test]
fn a_stderr_whose_reader_has_gone_keeps_the_exit_status() {
    for (what, text, code) in [
        ("a header alone", head_of_t1(0), 2),
        ("a short log", head_of_t1(30), 0),
    ] {
        let mut child = reach()
            .arg("stream")
            .arg("--calibration")
            .arg(trials().join("calibration.toml"))
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes before the stream has read (and so written) anything.
        drop(child.stderr.take());
        let mut stdin = child.stdin.take().unwrap();
        let _ = stdin.write_all(text.as_bytes());
        drop(stdin);
        let st = child.wait().unwrap();
        assert_eq!(st.code(), Some(code), "{what}: {st:?}");
    }
}

/// `reach scenario default | head -1` (or `calibrate` to stdout) whose reader had gone
/// panicked in `print!` (exit 101, a backtrace on stderr); now the failed write is a runtime
/// failure naming what was written, as `reach manpage` had it (exit 1).
#[test]
fn stdout_whose_reader_has_gone_is_a_write_failure_not_a_panic() {
    let markers = trials().join("markers.csv");
    for (what, args, written) in [
        (
            "scenario default",
            vec!["scenario", "default"],
            "the scenario",
        ),
        (
            "scenario ucsd-3",
            vec!["scenario", "ucsd-3"],
            "the scenario",
        ),
        (
            "calibrate",
            vec!["calibrate", markers.to_str().unwrap()],
            "the calibration",
        ),
    ] {
        let o = into_gone_reader(&args);
        let e = status(&o, 1, what);
        assert!(
            e.contains(&format!("error: writing {written} to stdout: Broken pipe"))
                && !e.contains("panicked"),
            "{what}: {e}"
        );
    }
}

/// `reach --help`, a command's `--help` and `--version` into a pipe whose reader has gone (or
/// `/dev/full`) exited 0 with nothing written: clap drops the failed write (sweep 13). Now
/// exit 1 naming what was written, as a command's own output; written, they still exit 0.
#[test]
fn help_and_version_that_cannot_be_written_exit_1() {
    for (args, written) in [
        (vec!["--help"], "the help"),
        (vec!["simulate", "--help"], "the help"),
        (vec!["help", "replay"], "the help"),
        (vec!["--version"], "the version"),
    ] {
        let o = into_gone_reader(&args);
        let e = status(&o, 1, &args.join(" "));
        assert!(
            e.contains(&format!("error: writing {written} to stdout: Broken pipe")),
            "{args:?}: {e}"
        );
        let o = reach().args(&args).output().unwrap();
        status(&o, 0, &args.join(" "));
        assert!(!o.stdout.is_empty(), "{args:?}");
    }
    // A usage error keeps its status and goes to stderr.
    let o = reach()
        .arg("--no-such-flag")
        .stdout(pipe_without_reader())
        .output()
        .unwrap();
    let e = status(&o, 2, "--no-such-flag");
    assert!(e.contains("unexpected argument '--no-such-flag'"), "{e}");
}
