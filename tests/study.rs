//! End-to-end tests of `reach study` (issue: studies): every subcommand on a reduced study,
//! sharding and merging, resuming.

use std::path::{Path, PathBuf};
use std::process::Command;

use reach_cli::scenario::Scenario;
use reach_cli::study::{self, Shard, StudyKind, StudyOptions};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("study-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Short runs: the failure at 0.5 s, 1.5 s in all.
const SHORT: &str = "[run]\nduration = 1.5\nseed = 7\n[[health]]\nactuator = 1\ntime = 0.5\nvalue = 0.0\n[[sensors]]\nkind = \"bend\"\nactuators = [1, 2, 3, 4, 5]\n";

fn opts(jobs: usize, shard: Option<Shard>) -> StudyOptions<'static> {
    StudyOptions {
        jobs,
        shard,
        progress: None,
        warn: None,
        timing: false,
    }
}

#[test]
fn every_study_subcommand_runs_a_reduced_study() {
    let out = scratch("cli");
    let cfg = out.join("short.toml");
    std::fs::write(&cfg, SHORT).unwrap();
    let bin = env!("CARGO_BIN_EXE_reach");
    for args in [
        vec!["study", "sensors"],
        vec!["study", "gaits"],
        vec!["study", "consistency"],
        vec![
            "study",
            "placement",
            "--sensor",
            "bend",
            "--duration",
            "0.8",
        ],
    ] {
        let status = Command::new(bin)
            .args(&args)
            .arg("--quiet")
            .arg("--config")
            .arg(&cfg)
            .arg("--out")
            .arg(&out)
            .status()
            .unwrap();
        assert!(status.success(), "{args:?}");
    }
    let expect = [
        (
            "sensors",
            15,
            vec![
                "rms.svg",
                "rise_time.svg",
                "health_bend.svg",
                "health_imu.svg",
                "health_gps.svg",
            ],
        ),
        ("gaits", 15, vec!["gaits_rms.svg", "gaits_rise_time.svg"]),
        (
            "consistency",
            3,
            vec!["nis_bend.svg", "nis_imu.svg", "nis_gps.svg"],
        ),
        ("placement-bend", 150, vec!["placement_bend.svg"]),
    ];
    for (dir, runs, figures) in expect {
        let d = out.join(dir);
        let csv = std::fs::read_to_string(d.join("runs.csv")).unwrap();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "study,sensor,placement,gait,failed_actuator,seed,rise_time_s,settling_time_s,rms,rating,consistency_fraction,final_health_sd,health_bound"
        );
        assert_eq!(lines.count(), runs, "{dir}");
        assert!(
            std::fs::read_to_string(d.join("summary.md"))
                .unwrap()
                .starts_with("# ")
        );
        for f in figures {
            let svg =
                std::fs::read_to_string(d.join(f)).unwrap_or_else(|e| panic!("{dir}/{f}: {e}"));
            assert!(svg.starts_with("<svg"), "{dir}/{f}");
        }
    }
    // The placement grid covers 5 + 10 + 10 + 5 placements against A1..A5.
    let csv = std::fs::read_to_string(out.join("placement-bend/runs.csv")).unwrap();
    let placements: std::collections::BTreeSet<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap())
        .collect();
    assert_eq!(placements.len(), 30);
    assert!(placements.contains("S2345") && placements.contains("S1"));
    // Every placement run carries the filter's final sd and the Cramér–Rao bound of its failed
    // actuator. A bend sensor on the failed actuator itself resolves it better than the same
    // number of sensors elsewhere (its own segment's curvature answers its torque directly).
    let field = |l: &str, i: usize| -> f64 { l.split(',').nth(i).unwrap().parse().unwrap() };
    let row = |p: &str, a: &str| {
        csv.lines()
            .find(|l| l.starts_with(&format!("placement-bend,bend,{p},linear,{a},")))
            .unwrap_or_else(|| panic!("{p} {a}"))
    };
    for l in csv.lines().skip(1) {
        let (sd, bound) = (field(l, 11), field(l, 12));
        assert!(sd.is_finite() && sd > 0.0, "{l}");
        assert!(bound > 0.0, "{l}");
    }
    for a in 1..=5 {
        let own = field(row(&format!("S{a}"), &format!("A{a}")), 12);
        for other in (1..=5).filter(|&o| o != a) {
            let elsewhere = field(row(&format!("S{other}"), &format!("A{a}")), 12);
            assert!(
                own < elsewhere,
                "A{a}: own sensor {own} vs S{other} {elsewhere}"
            );
        }
    }
    let summary = std::fs::read_to_string(out.join("placement-bend/summary.md")).unwrap();
    assert!(
        summary.contains("## The filter against the Cramér–Rao bound"),
        "{summary}"
    );
    // With bend sensors on all five actuators the A1 failure of the short runs is found.
    let sensors = std::fs::read_to_string(out.join("sensors/runs.csv")).unwrap();
    let bend_a1 = sensors
        .lines()
        .find(|l| l.starts_with("sensors,bend,S12345,linear,A1,"))
        .unwrap();
    let rise: f64 = bend_a1.split(',').nth(6).unwrap().parse().unwrap();
    assert!(rise < 1.0, "bend sensors find A1 within 1 s: {rise}");
}

#[test]
fn two_shards_merged_equal_the_unsharded_study() {
    let base = Scenario::from_toml(SHORT, "short").unwrap();
    let whole = scratch("whole");
    let r = study::run_study(StudyKind::Gaits, &base, &whole, opts(2, None)).unwrap();
    assert!(r.finalized && r.executed == 15);
    let s1 = scratch("shard1");
    let s2 = scratch("shard2");
    let r1 = study::run_study(
        StudyKind::Gaits,
        &base,
        &s1,
        opts(1, Some(Shard { index: 1, count: 2 })),
    )
    .unwrap();
    let r2 = study::run_study(
        StudyKind::Gaits,
        &base,
        &s2,
        opts(1, Some(Shard { index: 2, count: 2 })),
    )
    .unwrap();
    assert_eq!((r1.executed, r2.executed), (8, 7));
    assert!(!r1.finalized && !r2.finalized);
    let merged = scratch("merged");
    let m = study::merge(&merged, &[s1, s2]).unwrap();
    assert!(m.finalized);
    let a = std::fs::read_to_string(whole.join("runs.csv")).unwrap();
    let b = std::fs::read_to_string(merged.join("runs.csv")).unwrap();
    assert_eq!(a, b);
    for f in ["summary.md", "gaits_rms.svg", "gaits_rise_time.svg"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f} differs"
        );
    }
    // Every per-run series file is identical too (they are the figures' inputs).
    for entry in std::fs::read_dir(whole.join("runs")).unwrap() {
        let p = entry.unwrap().path();
        if p.to_string_lossy().ends_with(".series.csv") {
            let name = p.file_name().unwrap();
            assert_eq!(
                std::fs::read(&p).unwrap(),
                std::fs::read(merged.join("runs").join(name)).unwrap()
            );
        }
    }
}

#[test]
fn a_resumed_study_skips_the_runs_already_done() {
    let base = Scenario::from_toml(SHORT, "short").unwrap();
    let dir = scratch("resume");
    let first = study::run_study(StudyKind::Consistency, &base, &dir, opts(1, None)).unwrap();
    assert_eq!(first.executed, 3);
    let before = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    // Lose one finished run, as an interruption would have.
    let lost = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            p.to_string_lossy().contains("-imu-") && !p.to_string_lossy().ends_with(".series.csv")
        })
        .unwrap();
    std::fs::remove_file(&lost).unwrap();
    let again = study::run_study(StudyKind::Consistency, &base, &dir, opts(1, None)).unwrap();
    assert_eq!((again.executed, again.skipped), (1, 2));
    assert!(again.finalized);
    let after = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    assert_eq!(before, after);
    // A different study in the same directory is refused rather than mixed in.
    let other = Scenario::from_toml(&SHORT.replace("seed = 7", "seed = 8"), "short").unwrap();
    assert!(study::run_study(StudyKind::Consistency, &other, &dir, opts(1, None)).is_err());
}

/// The same plan and seed give the same bytes in every file of the study directory; the
/// wall-clock figures are written only with `--timing`, into files of their own, and a study
/// finished again without them drops an older `timing.md`.
#[test]
fn a_study_run_twice_writes_the_same_bytes_and_timing_only_when_asked() {
    let dir = scratch("same-bytes");
    let relative = |d: &Path| -> Vec<(PathBuf, Vec<u8>)> {
        snapshot(d)
            .into_iter()
            .map(|(p, b)| (p.strip_prefix(d).unwrap().to_path_buf(), b))
            .collect()
    };
    let mut runs = Vec::new();
    for name in ["a", "b"] {
        let (code, err) = study_cli(&["consistency"], &dir.join(name));
        assert_eq!(code, 0, "{err}");
        runs.push(relative(&dir.join(name).join("consistency")));
    }
    assert_eq!(runs[0], runs[1], "two studies of one plan and seed differ");
    let names: Vec<String> = runs[0]
        .iter()
        .map(|(p, _)| p.display().to_string())
        .collect();
    assert!(names.contains(&"runs.csv".to_string()), "{names:?}");
    assert!(
        !names.iter().any(|n| n.contains("timing")),
        "timing without --timing: {names:?}"
    );
    let (code, err) = study_cli(&["consistency", "--timing"], &dir.join("t"));
    assert_eq!(code, 0, "{err}");
    let timed_dir = dir.join("t/consistency");
    let timed = relative(&timed_dir);
    let (timing, rest): (Vec<_>, Vec<_>) = timed
        .into_iter()
        .partition(|(p, _)| p.to_string_lossy().contains("timing"));
    assert_eq!(
        rest, runs[0],
        "--timing changed a file other than the timing ones"
    );
    assert_eq!(timing.len(), 4, "timing.md and three runs' timing files");
    for (p, b) in &timing {
        let text = String::from_utf8(b.clone()).unwrap();
        if p == Path::new("timing.md") {
            assert!(text.contains("| 3 of 3 |"), "{text}");
        } else {
            let rtf: f64 = text.strip_prefix("rtf\n").unwrap().trim().parse().unwrap();
            assert!(rtf > 0.0 && rtf.is_finite(), "{}: {text}", p.display());
        }
    }
    // A damaged timing file is named, as a damaged row is, before any run.
    let (first, _) = timing.iter().find(|(p, _)| p.starts_with("runs")).unwrap();
    std::fs::write(timed_dir.join(first), "rtf\nfast\n").unwrap();
    let (code, err) = study_cli(&["consistency", "--timing"], &dir.join("t"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&timed_dir.join(first).display().to_string())
            && err.contains("`fast` is not a positive finite number"),
        "{err}"
    );
    // The runs' timing files gone, the study finished again (no run to do) leaves no timing.md.
    for (p, _) in &timing {
        if p.starts_with("runs") {
            std::fs::remove_file(timed_dir.join(p)).unwrap();
        }
    }
    let (code, err) = study_cli(&["consistency"], &dir.join("t"));
    assert_eq!(code, 0, "{err}");
    assert_eq!(relative(&timed_dir), runs[0]);
}

/// `reach study ARGS --quiet --duration 0.2 --jobs 1 --out OUT`: exit status and stderr.
fn study_cli(args: &[&str], out: &Path) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_reach"))
        .arg("study")
        .args(args)
        .args(["--quiet", "--duration", "0.2", "--jobs", "1", "--out"])
        .arg(out)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn merge_cli(out: &Path, shards: &[&Path]) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_reach"))
        .args(["study", "merge", "--out"])
        .arg(out)
        .args(shards)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Every file under `dir` with its bytes (empty when `dir` does not exist).
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                files.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    files.sort();
    files
}

/// The two shards of the consistency study (3 runs) under `dir`: `dir/s1`, `dir/s2`.
fn consistency_shards(dir: &Path) -> (PathBuf, PathBuf) {
    for i in 1..=2 {
        let shard = format!("{i}/2");
        let (code, err) = study_cli(
            &["consistency", "--shard", &shard],
            &dir.join(format!("s{i}")),
        );
        assert_eq!(code, 0, "{err}");
    }
    (dir.join("s1/consistency"), dir.join("s2/consistency"))
}

#[test]
fn a_refused_merge_leaves_out_as_it_was_and_names_the_input() {
    let dir = scratch("merge-refused");
    let (s1, s2) = consistency_shards(&dir);
    // A complete study of another plan as --out: refused, and its runs are not replaced.
    let cfg = dir.join("other.toml");
    std::fs::write(&cfg, "[run]\nseed = 9\n").unwrap();
    let other = dir.join("other");
    let (code, err) = study_cli(&["consistency", "--config", cfg.to_str().unwrap()], &other);
    assert_eq!(code, 0, "{err}");
    let foreign = other.join("consistency");
    let before = snapshot(&foreign);
    let (code, err) = merge_cli(&foreign, &[&s1, &s2]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("different study"), "{err}");
    assert_eq!(snapshot(&foreign), before);
    // Shards of different plans: nothing is created.
    let m = dir.join("m");
    let (code, err) = merge_cli(&m, &[&s1, &foreign]);
    assert_eq!(code, 2, "{err}");
    assert!(!m.exists(), "{err}");
    // A truncated run file is named as the shard holds it, and nothing is created.
    let run = std::fs::read_dir(s2.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| !p.to_string_lossy().ends_with(".series.csv"))
        .unwrap();
    let text = std::fs::read(&run).unwrap();
    std::fs::write(&run, &text[..50]).unwrap();
    let (code, err) = merge_cli(&m, &[&s1, &s2]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&format!("{}: header differs", run.display())),
        "{err}"
    );
    assert!(!m.exists(), "{err}");
}

#[test]
fn merge_refuses_two_different_copies_of_a_run() {
    let dir = scratch("merge-copies");
    let (s1, s2) = consistency_shards(&dir);
    let copy = dir.join("copy");
    std::fs::create_dir_all(copy.join("runs")).unwrap();
    std::fs::copy(s1.join("study.json"), copy.join("study.json")).unwrap();
    for e in std::fs::read_dir(s1.join("runs")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, copy.join("runs").join(p.file_name().unwrap())).unwrap();
    }
    // Identical copies merge.
    let (code, err) = merge_cli(&dir.join("same"), &[&s1, &copy, &s2]);
    assert_eq!(code, 0, "{err}");
    let run = std::fs::read_dir(copy.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| !p.to_string_lossy().ends_with(".series.csv"))
        .unwrap();
    let text = std::fs::read_to_string(&run).unwrap();
    // Copies whose wall-clock records differ (`runs/<id>.timing.csv`, kept with --timing) are
    // the same result, as the same run re-done on another machine gives: the first is kept.
    let timing = run.with_extension("timing.csv");
    std::fs::write(&timing, "rtf\n123.5\n").unwrap();
    std::fs::write(
        s1.join("runs").join(timing.file_name().unwrap()),
        "rtf\n99.5\n",
    )
    .unwrap();
    let (code, err) = merge_cli(&dir.join("retimed"), &[&s1, &copy, &s2]);
    assert_eq!(code, 0, "{err}");
    let kept = dir.join("retimed/runs").join(timing.file_name().unwrap());
    assert_eq!(std::fs::read_to_string(kept).unwrap(), "rtf\n99.5\n");
    let md = std::fs::read_to_string(dir.join("retimed/timing.md")).unwrap();
    assert!(
        md.contains("| 1 of 3 |") && md.contains("| 99.5 | 99.5 |"),
        "{md}"
    );
    std::fs::remove_file(&timing).unwrap();
    // Another result of the same run (its rms, column 9, changed).
    let other: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<&str> = l.split(',').collect();
            if i == 1 {
                f[8] = "0.5";
            }
            format!("{}\n", f.join(","))
        })
        .collect();
    assert_ne!(other, text);
    std::fs::write(&run, other).unwrap();
    let m = dir.join("m");
    let (code, err) = merge_cli(&m, &[&s1, &copy, &s2]);
    assert_eq!(code, 2, "{err}");
    let original = s1.join("runs").join(run.file_name().unwrap());
    assert!(
        err.contains(&run.display().to_string()) && err.contains(&original.display().to_string()),
        "{err}"
    );
    assert!(!m.exists());
}

/// A shard directory tampered with: a run file holding another run (copied over, or from another
/// study), a file of no planned run, a number a run never writes, two rows in one file, a run
/// list edited in study.json. Each merged without a word into tables of the wrong runs.
#[test]
fn merge_refuses_run_files_that_are_not_the_runs_their_plan_names() {
    let dir = scratch("merge-tampered");
    let (s1, s2) = consistency_shards(&dir);
    let runs = |d: &Path| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d.join("runs"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| !p.to_string_lossy().ends_with(".series.csv"))
            .collect();
        v.sort();
        v
    };
    let refused = |what: &str, expect: &str| {
        let m = dir.join("m");
        let (code, err) = merge_cli(&m, &[&s1, &s2]);
        assert_eq!(code, 2, "{what}: {err}");
        assert!(err.contains(expect), "{what}: {err}");
        assert!(!m.exists(), "{what}: {err}");
    };
    let (gps, imu) = (runs(&s1)[0].clone(), runs(&s2)[0].clone());
    let imu_text = std::fs::read_to_string(&imu).unwrap();
    // Another run's result under this run's name.
    std::fs::copy(&gps, &imu).unwrap();
    refused(
        "copied over",
        &format!(
            "{}: holds the result of another run (consistency gps  linear A1",
            imu.display()
        ),
    );
    std::fs::write(&imu, &imu_text).unwrap();
    // A run of no planned run.
    let stray = s2.join("runs/0007-imu-S12345-A1.csv");
    std::fs::write(&stray, &imu_text).unwrap();
    refused(
        "stray",
        &format!(
            "{}: is no run of this study (its plan in study.json has no run `0007-imu-S12345-A1`)",
            stray.display()
        ),
    );
    std::fs::remove_file(&stray).unwrap();
    // Numbers no run writes, a rating no run has, a second row.
    let row: Vec<String> = imu_text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(String::from)
        .collect();
    let with = |k: usize, v: &str| {
        let mut f = row.clone();
        f[k] = v.into();
        format!("{}\n{}\n", imu_text.lines().next().unwrap(), f.join(","))
    };
    for (k, v, expect) in [
        (8, "NaN", "column rms: `NaN` is not a finite number"),
        (
            10,
            "inf",
            "column consistency_fraction: `inf` is not a finite number",
        ),
        (
            9,
            "superb",
            "column rating: `superb` is none of excellent, good",
        ),
    ] {
        std::fs::write(&imu, with(k, v)).unwrap();
        refused(v, &format!("{}: line 2, {expect}", imu.display()));
    }
    std::fs::write(&imu, format!("{imu_text}{}\n", row.join(","))).unwrap();
    refused("two rows", "line 3: a run file holds one data row");
    std::fs::write(&imu, &imu_text).unwrap();
    let series = s2.join("runs/0001-imu-S12345-A1.series.csv");
    let series_text = std::fs::read_to_string(&series).unwrap();
    let line3 = series_text.lines().nth(2).unwrap();
    let nan = format!("NaN{}", &line3[line3.find(',').unwrap()..]);
    std::fs::write(&series, series_text.replacen(line3, &nan, 1)).unwrap();
    refused("series NaN", "line 3: malformed series row");
    std::fs::write(&series, &series_text).unwrap();
    // A run list edited in study.json (in every shard, so the shards still agree).
    for s in [&s1, &s2] {
        let p = s.join("study.json");
        let text = std::fs::read_to_string(&p).unwrap();
        let edited = text.replace("\"0001-imu-S12345-A1\",", "");
        assert_ne!(edited, text);
        std::fs::write(&p, edited).unwrap();
    }
    refused(
        "edited study.json",
        "study.json: its run list (2 runs) is not the plan of its scenario (3 runs; they differ at entry 2)",
    );
}

#[test]
fn merge_of_a_directory_without_study_json_names_it_and_the_study_inside() {
    let dir = scratch("merge-nostudy");
    let (code, err) = merge_cli(&dir.join("m"), &[&dir.join("nonexist")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nonexist: no such directory"), "{err}");
    let inner = dir.join("out/sensors");
    std::fs::create_dir_all(&inner).unwrap();
    std::fs::write(inner.join("study.json"), "{}").unwrap();
    let (code, err) = merge_cli(&dir.join("m"), &[&dir.join("out")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("holds no study.json"), "{err}");
    assert!(err.contains(&inner.display().to_string()), "{err}");
    assert!(!dir.join("m").exists());
}

#[test]
fn a_refused_study_writes_nothing() {
    let dir = scratch("study-refused");
    // A filter model too large for any run: refused as the option, before OUT/sensors exists.
    let fe = dir.join("fe");
    let (code, err) = study_cli(&["consistency", "--filter-elements", "5000"], &fe);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--filter-elements 5000"), "{err}");
    assert!(!fe.exists());
    // Someone else's directory: no study.json appears in it.
    let foreign = dir.join("foreign/consistency");
    std::fs::create_dir_all(foreign.join("runs")).unwrap();
    std::fs::write(foreign.join("notes.txt"), "notes\n").unwrap();
    let (code, err) = study_cli(&["consistency"], &dir.join("foreign"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no study.json"), "{err}");
    assert!(!foreign.join("study.json").exists());
    // A runs/ that is a file is named, not its parent.
    let blocked = dir.join("blocked/consistency");
    std::fs::create_dir_all(&blocked).unwrap();
    std::fs::write(blocked.join("runs"), "").unwrap();
    let (code, err) = study_cli(&["consistency"], &dir.join("blocked"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&format!(
            "{}: exists and is not a directory",
            blocked.join("runs").display()
        )),
        "{err}"
    );
}

/// A fish of `n` equal 0.2 m actuators with a bend sensor on each (the sweep of robots not in
/// the fixtures, 2026-12-24).
fn fish_of(n: usize) -> String {
    let seg = "[[fish.segments]]\nkind = \"actuator\"\nlength = 0.2\nelements = 4\nyoungs_modulus = 1e6\ndensity = 1000.0\nsection = { shape = \"circle\", diameter = 0.1 }\n";
    let acts: Vec<String> = (1..=n).map(|i| i.to_string()).collect();
    format!(
        "[run]\nduration = 1.5\n[fish]\n{}[[sensors]]\nkind = \"bend\"\nactuators = [{}]\n",
        seg.repeat(n),
        acts.join(", ")
    )
}

/// The placement plan is every placement of 1..=min(n, 4) sensors (Σ C(n, k), as
/// docs/design/experiment.md says) on any fish: a 1-actuator fish used to get an empty plan
/// (empty tables, exit 0) and a 3-actuator one lost its placement with a sensor on each.
#[test]
fn placement_plans_cover_every_placement_on_small_fish() {
    for (n, placements) in [(1, 1), (3, 7), (4, 15), (5, 30), (7, 98)] {
        let base = Scenario::from_toml(&fish_of(n), "fish").unwrap();
        let plan = study::plan(
            StudyKind::Placement {
                sensor: assrsim::SensorKind::Bend,
            },
            &base,
        )
        .unwrap();
        let distinct: std::collections::BTreeSet<&str> =
            plan.iter().map(|r| r.placement.as_str()).collect();
        assert_eq!(distinct.len(), placements, "n = {n}: {distinct:?}");
        assert_eq!(plan.len(), placements * n, "n = {n}");
        let all: String = (1..=n.min(4)).map(|i| i.to_string()).collect();
        assert!(distinct.contains(format!("S{all}").as_str()), "n = {n}");
    }
}

/// A study whose IMU runs get a filter model too coarse for the IMU (`--filter-elements 1`)
/// says so once on stderr, as `simulate` does for one such scenario; with the per-type default
/// or a fine enough resolution it says nothing (the runs themselves go ahead either way).
#[test]
fn a_study_with_a_coarse_imu_filter_warns_once() {
    let dir = scratch("study-coarse-imu");
    let (code, err) = study_cli(&["consistency", "--filter-elements", "1"], &dir.join("one"));
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        err.matches("warning: study consistency").count(),
        1,
        "{err}"
    );
    assert!(
        err.contains(
            "1 of its 3 runs put an IMU on a filter-model segment of fewer than 2 elements"
        ),
        "{err}"
    );
    for args in [
        &["consistency"][..],
        &["consistency", "--filter-elements", "2"],
    ] {
        let (code, err) = study_cli(args, &dir.join(format!("ok{}", args.len())));
        assert_eq!(code, 0, "{err}");
        // (study_cli's 0.2 s runs end before the failure, which has its own warning)
        assert!(!err.contains("IMU"), "{args:?}: {err}");
    }
}

/// Found by the sixth bad-input sweep (2026-12-25): the manifest was compared whole, so the
/// same scenario read from another path (`x.toml` and `./x.toml`, a copy on another machine)
/// was "a different study": `study merge` of two such shards and a resume into a shard's
/// directory both exited 2. The path is no part of the plan; a scenario that differs only in
/// `[health_noise]` still is a different study.
#[test]
fn the_same_scenario_from_another_path_is_the_same_study() {
    let dir = scratch("same-scenario-other-path");
    let text = "[run]\nseed = 9\n\n[health_noise]\nadaptive = true\n";
    let (a, b) = (dir.join("a/c.toml"), dir.join("b/c.toml"));
    for p in [&a, &b] {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    for (i, cfg) in [(1, &a), (2, &b)] {
        let shard = format!("{i}/3");
        let (code, err) = study_cli(
            &[
                "consistency",
                "--shard",
                &shard,
                "--config",
                cfg.to_str().unwrap(),
            ],
            &dir.join(format!("s{i}")),
        );
        assert_eq!(code, 0, "shard {i}: {err}");
    }
    let (s1, s2) = (dir.join("s1/consistency"), dir.join("s2/consistency"));
    let (code, err) = merge_cli(&dir.join("m"), &[&s1, &s2]);
    assert_eq!(code, 0, "merge: {err}");
    // The third shard resumed into the first's directory from the other path finishes it.
    let (code, err) = study_cli(
        &[
            "consistency",
            "--shard",
            "3/3",
            "--config",
            b.to_str().unwrap(),
        ],
        &dir.join("s1"),
    );
    assert_eq!(code, 0, "resume: {err}");
    // Another [health_noise] is another study, in a resume and in a merge.
    let c = dir.join("c.toml");
    std::fs::write(
        &c,
        text.replace("adaptive = true", "adaptive = true\nmemory = 0.9"),
    )
    .unwrap();
    let second_of_c = |out: &str| {
        study_cli(
            &[
                "consistency",
                "--shard",
                "2/3",
                "--config",
                c.to_str().unwrap(),
            ],
            &dir.join(out),
        )
    };
    let (code, err) = second_of_c("s1");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("different study"), "{err}");
    let (code, err) = second_of_c("s3");
    assert_eq!(code, 0, "{err}");
    let (code, err) = merge_cli(&dir.join("m2"), &[&s1, &dir.join("s3/consistency")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("planned a different study"), "{err}");
}

/// Found by the sixth bad-input sweep (2026-12-25): the scenario was compared as text, so the
/// same file saved with CRLF line ends, a trailing blank line or another comment was "a
/// different study" (exit 2) on resume and in `study merge`. It is the same TOML document, so
/// the same runs; a changed value is still another study.
#[test]
fn a_scenario_saved_with_crlf_or_another_comment_is_the_same_study() {
    let dir = scratch("same-scenario-crlf");
    let lf = "[run]\nseed = 9\n\n[health_noise]\nadaptive = true\n";
    let variants = [
        ("lf.toml", lf.to_string()),
        ("crlf.toml", lf.replace('\n', "\r\n")),
        (
            "comment.toml",
            format!("# the same study\n{}\n\n", lf.replace("true", "true  # on")),
        ),
    ];
    for (name, text) in &variants {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let cfg = |name: &str| dir.join(name).to_str().unwrap().to_string();
    for (i, (name, _)) in variants.iter().enumerate() {
        let shard = format!("{}/3", i + 1);
        let (code, err) = study_cli(
            &["consistency", "--shard", &shard, "--config", &cfg(name)],
            &dir.join("resumed"),
        );
        assert_eq!(code, 0, "{name} resumed: {err}");
        let (code, err) = study_cli(
            &["consistency", "--shard", &shard, "--config", &cfg(name)],
            &dir.join(format!("s{i}")),
        );
        assert_eq!(code, 0, "{name}: {err}");
    }
    let shards: Vec<PathBuf> = (0..3)
        .map(|i| dir.join(format!("s{i}/consistency")))
        .collect();
    let refs: Vec<&Path> = shards.iter().map(PathBuf::as_path).collect();
    let (code, err) = merge_cli(&dir.join("m"), &refs);
    assert_eq!(code, 0, "merge: {err}");
    let resumed = std::fs::read_to_string(dir.join("resumed/consistency/runs.csv")).unwrap();
    let merged = std::fs::read_to_string(dir.join("m/runs.csv")).unwrap();
    assert_eq!(resumed, merged);
    std::fs::write(dir.join("seed.toml"), lf.replace("seed = 9", "seed = 10")).unwrap();
    let (code, err) = study_cli(
        &[
            "consistency",
            "--shard",
            "1/3",
            "--config",
            &cfg("seed.toml"),
        ],
        &dir.join("resumed"),
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("different study"), "{err}");
}

/// Found by the sixth bad-input sweep (2026-12-25): `reach study --out OUT` writes into
/// `OUT/<study>/`, `study merge --out` into the directory it names. Given a study directory
/// (the shard's own, or a merged one), a resume started a second study inside it,
/// `OUT/consistency/consistency/`, with exit 0, and the one meant never got its runs. Now exit 2
/// naming study.json and the --out to give, and nothing is written.
#[test]
fn a_study_given_a_study_directory_as_out_is_refused_with_the_parent_to_give() {
    let dir = scratch("out-is-a-study-dir");
    let (code, err) = study_cli(&["consistency", "--shard", "1/3"], &dir.join("p"));
    assert_eq!(code, 0, "{err}");
    let own = dir.join("p/consistency");
    let before = snapshot(&own);
    let (code, err) = study_cli(&["consistency", "--shard", "2/3"], &own);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&format!(
            "--out {}: is a study directory (it holds study.json)",
            own.display()
        )) && err.contains(&format!(
            "give its parent: --out {}",
            dir.join("p").display()
        )),
        "{err}"
    );
    assert_eq!(snapshot(&own), before, "wrote into {}", own.display());
    // A merged study directory, named otherwise: how to resume it is said.
    let m = dir.join("merged");
    let (code, err) = merge_cli(&m, &[&own]);
    assert_eq!(code, 0, "{err}");
    let (code, err) = study_cli(&["consistency", "--shard", "2/3"], &m);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("move it to DIR/consistency and give --out DIR"),
        "{err}"
    );
    assert!(!m.join("consistency").exists());
    // Its parent resumes it.
    let (code, err) = study_cli(&["consistency", "--shard", "2/3"], &dir.join("p"));
    assert_eq!(code, 0, "{err}");
}

/// `study.json` records the build that planned the study (`reach --version`'s), and the runs of
/// one study come from one build: a shard of another build is not merged, a study directory of
/// another build is not resumed, and a `study.json` from before builds were recorded is named
/// as such. Before, a shard run by an older binary merged without a word (the package version
/// is 0.1.0 on every commit).
#[test]
fn a_study_of_another_build_is_neither_resumed_nor_merged() {
    let dir = scratch("other-build");
    let (s1, s2) = consistency_shards(&dir);
    let this = reach_cli::BUILD;
    assert!(
        this.starts_with(&format!("{} (", env!("CARGO_PKG_VERSION"))) && this.ends_with(')'),
        "{this}"
    );
    let version = Command::new(env!("CARGO_BIN_EXE_reach"))
        .arg("--version")
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&version.stdout),
        format!("reach {this}\n")
    );
    let json = s2.join("study.json");
    let text = std::fs::read_to_string(&json).unwrap();
    let field = format!("\"reach_build\": \"{this}\"");
    assert!(text.contains(&field), "{text}");
    let other = "0.1.0 (000000000000)";
    std::fs::write(
        &json,
        text.replace(&field, &format!("\"reach_build\": \"{other}\"")),
    )
    .unwrap();

    let m = dir.join("m");
    let (code, err) = merge_cli(&m, &[&s1, &s2]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&json.display().to_string())
            && err.contains(&format!("planned by reach {other}"))
            && err.contains(&format!("by reach {this}"))
            && err.contains("one build"),
        "{err}"
    );
    assert!(!m.exists());

    // Resumed by this build: refused before any run, and the shard is left as it was.
    let before = snapshot(&s2);
    let (code, err) = study_cli(&["consistency", "--shard", "2/2"], &dir.join("s2"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&json.display().to_string())
            && err.contains(&format!(
                "planned by reach {other}, and this is reach {this}"
            )),
        "{err}"
    );
    assert_eq!(snapshot(&s2), before);

    // A study.json from before builds were recorded.
    std::fs::write(
        &json,
        text.replace(&format!("{field},\n"), "")
            .replace(&format!(",\n  {field}"), ""),
    )
    .unwrap();
    assert!(
        !std::fs::read_to_string(&json)
            .unwrap()
            .contains("reach_build")
    );
    let (code, err) = study_cli(&["consistency", "--shard", "2/2"], &dir.join("s2"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("a build of reach that did not record itself"),
        "{err}"
    );

    // The same build resumes and merges as before.
    std::fs::write(&json, &text).unwrap();
    let (code, err) = study_cli(&["consistency", "--shard", "2/2"], &dir.join("s2"));
    assert_eq!(code, 0, "{err}");
    let (code, err) = merge_cli(&m, &[&s1, &s2]);
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::read_to_string(m.join("study.json"))
            .unwrap()
            .contains(&field)
    );
}

/// A run's series cut at a line boundary (its header alone, or its first rows) read row by row
/// and was resumed and merged as done: the figure then drew that run short, or not at all
/// (sweep 13). Blank lines after it (an editor's final newline) were refused as a malformed row,
/// where the run file takes them.
#[test]
fn a_series_cut_short_is_not_resumed_and_blank_lines_after_it_are() {
    let dir = scratch("series-cut");
    let (s1, s2) = consistency_shards(&dir);
    let series = s2.join("runs/0001-imu-S12345-A1.series.csv");
    let text = std::fs::read_to_string(&series).unwrap();
    // 0.2 s at run.dt = 0.01: t = 0, 0.01, ..., 0.2.
    assert_eq!(text.lines().count(), 1 + 21);
    std::fs::write(&series, format!("{text}\n\n")).unwrap();
    let (code, err) = study_cli(&["consistency", "--shard", "2/2"], &dir.join("s2"));
    assert_eq!(code, 0, "blank lines: {err}");
    let m = dir.join("m");
    let (code, err) = merge_cli(&m, &[&s1, &s2]);
    assert_eq!(code, 0, "blank lines: {err}");
    std::fs::remove_dir_all(&m).unwrap();
    for keep in [1, 6] {
        let cut: String = text.lines().take(keep).map(|l| format!("{l}\n")).collect();
        std::fs::write(&series, &cut).unwrap();
        let (code, err) = study_cli(&["consistency", "--shard", "2/2"], &dir.join("s2"));
        assert_eq!(code, 2, "{keep}: {err}");
        let says = format!(
            "{}: holds {} samples, the run writes 21 (one per step from t = 0): cut short or \
             joined; a damaged result of an earlier run, not resumed",
            series.display(),
            keep - 1
        );
        assert!(err.contains(&says), "{keep}: {err}");
        let (code, err) = merge_cli(&m, &[&s1, &s2]);
        assert_eq!(code, 2, "{keep}: {err}");
        assert!(
            err.contains(&format!("{}: holds {} samples", series.display(), keep - 1)),
            "{err}"
        );
        assert!(!m.exists());
    }
}

/// `study.json` and the run files opened and saved in an editor that adds a UTF-8 byte-order
/// mark (as one on Windows does): the resume refused them as "not a study manifest: expected
/// value at line 1 column 1" and "header differs from the runs.csv header" (sweep 13), where
/// every other text input, CRLF line ends here included, takes it.
#[test]
fn a_study_whose_files_were_saved_with_a_byte_order_mark_resumes() {
    let dir = scratch("study-bom");
    let out = dir.join("o");
    let (code, err) = study_cli(&["consistency"], &out);
    assert_eq!(code, 0, "{err}");
    let study = out.join("consistency");
    let before = std::fs::read_to_string(study.join("runs.csv")).unwrap();
    let mut files = vec![study.join("study.json")];
    for e in std::fs::read_dir(study.join("runs")).unwrap() {
        files.push(e.unwrap().path());
    }
    for p in &files {
        let text = std::fs::read_to_string(p).unwrap();
        std::fs::write(p, format!("\u{feff}{}", text.replace('\n', "\r\n"))).unwrap();
    }
    std::fs::remove_file(study.join("runs.csv")).unwrap();
    let (code, err) = study_cli(&["consistency"], &out);
    assert_eq!(code, 0, "{err}");
    let after = std::fs::read_to_string(study.join("runs.csv")).unwrap();
    assert_eq!(before, after);
    let (code, err) = merge_cli(&dir.join("m"), &[&study]);
    assert_eq!(code, 0, "{err}");
}
