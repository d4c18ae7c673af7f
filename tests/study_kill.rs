//! A study killed with SIGKILL resumes to the same `runs.csv` and `summary.md` as an
//! uninterrupted one (issue 17, item 3): the `reach` binary runs a reduced gaits study (15 short
//! runs, one at a time) and is killed when the first, the eighth and the last run file has
//! appeared; `reach study` on the same directory then finishes it, to the byte, and the run files
//! kept from before the kill are untouched.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Short runs: the failure at 0.5 s, 1.5 s in all (as in tests/study.rs).
const SHORT: &str = "[run]\nduration = 1.5\nseed = 7\n[[health]]\nactuator = 1\ntime = 0.5\nvalue = 0.0\n[[sensors]]\nkind = \"bend\"\nactuators = [1, 2, 3, 4, 5]\n";

const RUNS: usize = 15;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("study-kill-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn study(cfg: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_reach"));
    c.args(["study", "gaits", "--quiet", "--jobs", "1", "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// Finished run files (`runs/<id>.csv`, not the series nor temporaries).
fn finished(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir.join("runs")) else {
        return Vec::new();
    };
    rd.filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy().into_owned();
            !n.starts_with('.') && n.ends_with(".csv") && !n.ends_with(".series.csv")
        })
        .collect()
}

#[test]
fn a_study_killed_at_three_points_resumes_to_the_same_tables() {
    let root = scratch("root");
    let cfg = root.join("short.toml");
    std::fs::write(&cfg, SHORT).unwrap();
    let reference = root.join("whole");
    assert!(study(&cfg, &reference).status().unwrap().success());
    let ref_dir = reference.join("gaits");
    let ref_csv = std::fs::read_to_string(ref_dir.join("runs.csv")).unwrap();
    let ref_md = std::fs::read(ref_dir.join("summary.md")).unwrap();
    assert_eq!(ref_csv.lines().count(), RUNS + 1);

    for kill_after in [1, RUNS / 2 + 1, RUNS] {
        let out = root.join(format!("killed-{kill_after}"));
        let dir = out.join("gaits");
        let mut child = study(&cfg, &out).spawn().unwrap();
        let t0 = Instant::now();
        // Poll the run directory; kill as soon as `kill_after` runs are done.
        let status = loop {
            if finished(&dir).len() >= kill_after {
                child.kill().unwrap(); // SIGKILL on Unix
                break child.wait().unwrap();
            }
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            assert!(t0.elapsed() < Duration::from_secs(300), "study hung");
            std::thread::sleep(Duration::from_millis(1));
        };
        let done = finished(&dir);
        if status.success() {
            // The last run's file and the tables raced the poll: still a valid kill point
            // only if the whole study was written, which the comparison below checks.
            assert_eq!(kill_after, RUNS, "exited before the kill at {kill_after}");
        } else {
            assert!(
                done.len() >= kill_after && done.len() <= RUNS,
                "{kill_after}: {} runs",
                done.len()
            );
        }
        let kept: Vec<(PathBuf, Vec<u8>)> = done
            .iter()
            .map(|p| (p.clone(), std::fs::read(p).unwrap()))
            .collect();
        let resumed = study(&cfg, &out).status().unwrap();
        assert!(resumed.success(), "resume after a kill at {kill_after}");
        let csv = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
        assert_eq!(csv, ref_csv, "runs.csv after a kill at run {kill_after}");
        assert_eq!(
            std::fs::read(dir.join("summary.md")).unwrap(),
            ref_md,
            "summary.md after a kill at run {kill_after}"
        );
        // Runs finished before the kill were not redone: their files are unchanged and their
        // rows are in runs.csv as written then.
        for (p, bytes) in &kept {
            assert_eq!(&std::fs::read(p).unwrap(), bytes, "{}", p.display());
            let row = String::from_utf8(bytes.clone()).unwrap();
            let row = row.lines().nth(1).unwrap();
            assert!(csv.lines().any(|l| l == row), "{row} kept in runs.csv");
        }
        // No temporary left behind by the killed process survives the resume.
        for d in [dir.clone(), dir.join("runs")] {
            for e in std::fs::read_dir(&d).unwrap() {
                let n = e.unwrap().file_name().to_string_lossy().into_owned();
                assert!(!n.contains(".tmp-"), "{}: stale temporary {n}", d.display());
            }
        }
    }
}
