//! `reach observability` end to end: the ranking, its files, and bad input.

use std::path::Path;
use std::process::Command;

fn reach() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reach"))
}

/// Bend sensors on A2, A4 and A5 leave A1 and A3 to be inferred through the body; the bound
/// on those two is an order of magnitude above the bound on a sensed actuator, and adding
/// A1's sensor (S1245) tightens A1 to the level of the sensed ones.
#[test]
fn ranks_placements_and_writes_its_files() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("observability_cli");
    let _ = std::fs::remove_dir_all(&dir);
    let out = reach()
        .args([
            "observability",
            "--sensor",
            "bend",
            "--placements",
            "S245,S1245",
        ])
        .args(["--duration", "4", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{stdout}");
    let csv = std::fs::read_to_string(dir.join("observability.csv")).unwrap();
    // The columns and the rounding docs/design/formats.md gives: 4 decimals, `condition` in
    // exponent form, the confused pair as actuator numbers.
    assert_eq!(
        csv.lines().next().unwrap(),
        "type,placement,worst_sd,sd_a1,sd_a2,sd_a3,sd_a4,sd_a5,confused_a,confused_b,\
         correlation,condition"
    );
    for line in csv.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        for c in cells[2..8].iter().chain(&cells[10..11]) {
            let decimals = c.split_once('.').map_or(0, |(_, d)| d.len());
            assert!(*c == "inf" || decimals == 4, "{c} in {line}");
        }
        for c in &cells[8..10] {
            assert!(
                (1..=5).contains(&c.parse::<usize>().unwrap()),
                "{c} in {line}"
            );
        }
        let (m, e) = cells[11]
            .split_once('e')
            .unwrap_or_else(|| panic!("{line}"));
        assert!(
            m.split_once('.').unwrap().1.len() == 4 && e.parse::<i32>().is_ok(),
            "{line}"
        );
    }
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{csv}");
    // Best first: S1245 bounds every actuator better than S245's worst.
    assert_eq!(rows[0][1], "S1245");
    assert_eq!(rows[1][1], "S245");
    let sd = |r: &Vec<&str>, a: usize| r[2 + a].parse::<f64>().unwrap();
    let s245 = &rows[1];
    for sensed in [2, 4, 5] {
        assert!(sd(s245, 1) > 5.0 * sd(s245, sensed), "{csv}");
        assert!(sd(s245, 3) > 5.0 * sd(s245, sensed), "{csv}");
    }
    assert!(sd(&rows[0], 1) < 2.0 * sd(&rows[0], 2), "{csv}");
    let svg = std::fs::read_to_string(dir.join("observability.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("S245"));
    assert!(stdout.contains("| bend | S245 |"), "{stdout}");
}

#[test]
fn bad_placements_and_settings_exit_2_naming_them() {
    for (args, needle) in [
        (vec!["--placements", "S19"], "placements"),
        (vec!["--placements", "X2"], "--placements"),
        (vec!["--delta", "0"], "--delta: "),
        (
            vec!["--duration", "0.5"],
            "--duration (or the scenario's run.duration): ",
        ),
        (vec!["--skip-s", "nan"], "--skip-s: "),
        (
            vec!["--health", "1,1,1,1"],
            "--health: 4 values for a fish of 5 actuators",
        ),
        (
            vec!["--health", "1,1,x,1,1"],
            "--health: value 3 (\"x\") is not a number",
        ),
        (
            vec!["--health", "1,1,1,1,inf"],
            "--health: A5's health inf is not in [0, 10]",
        ),
        (
            vec!["--health", "1,-0.5,1,1,1"],
            "--health: A2's health -0.5 is not in [0, 10]",
        ),
        (
            vec!["--skip-s", "100"],
            "--duration (or the scenario's run.duration): ",
        ),
    ] {
        let out = reach().arg("observability").args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}

/// `--health` left out is full health, as its help says: the same table to the digit as
/// `--health 1,1,1,1,1`. At a failed A2 the table changes, and A2 stays the best-bounded
/// actuator under its own bend sensor.
#[test]
fn health_left_out_is_full_health() {
    let table = |extra: &[&str]| {
        let out = reach()
            .args([
                "observability",
                "--sensor",
                "bend",
                "--placements",
                "S2,S245",
            ])
            .args(["--duration", "3"])
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let default = table(&[]);
    assert_eq!(default, table(&["--health", "1,1,1,1,1"]));
    let failed = table(&["--health", "1,0,1,1,1"]);
    println!("{default}\n{failed}");
    assert_ne!(default, failed);
    let s2 = failed
        .lines()
        .find(|l| l.starts_with("| bend | S2 |"))
        .unwrap();
    let sd: Vec<f64> = s2
        .split('|')
        .skip(4)
        .take(5)
        .map(|c| c.trim().parse().unwrap())
        .collect();
    assert!((0..5).all(|a| a == 1 || sd[1] < sd[a]), "{s2}");
}
