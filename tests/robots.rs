//! Logs of robots other than the fixtures' (the robot sweep of 2026-12-24: 3, 4, 6 and 8
//! actuators, shorter and longer bodies, other sensors). A log is estimated with the model of
//! the robot that wrote it; one read with another robot's scenario is refused, naming the
//! difference, instead of being estimated with the wrong body (a four-actuator recording read
//! as an eight-actuator fish put four actuators without sensors near 0 health, silently).

use std::path::Path;
use std::process::Output;

use crate::cli::{Table, ok, replay, scratch, simulate, stream};

/// Four 0.2 m actuators (0.8 m), bend sensors on all, A3 failing to 0 at 1 s, 2.5 s.
fn four(length: f64) -> String {
    let seg = format!(
        "[[fish.segments]]\nkind = \"actuator\"\nlength = {length}\nelements = 4\n\
         youngs_modulus = 1e6\ndensity = 1000.0\nsection = {{ shape = \"circle\", diameter = 0.1 }}\n"
    );
    format!(
        "[run]\nduration = 2.5\n[[health]]\nactuator = 3\ntime = 1.0\nvalue = 0.0\n\
         [fish]\n{}",
        seg.repeat(4)
    )
}

fn refused(o: &Output, needles: &[&str]) {
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "expected exit 2: {e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks {n:?}: {e}");
    }
}

fn final_health(dir: &Path) -> Vec<f64> {
    let t = Table::estimate(dir);
    (1..=4)
        .map(|i| *t.numbers(&format!("health_hat_{i}")).last().unwrap())
        .collect()
}

/// A four-actuator fish's run.mcap replays with its recorded scenario to the failure it
/// recorded (A3 below 0.3 at the end, 1.5 s after it failed; the healthy ones within 0.3 of
/// 1: the run's own estimates, 0.07 and 1.00-1.05). Read with the scenario of another robot it
/// is refused (exit 2) by replay and stream alike, naming what differs: the actuator count
/// (the default five-actuator fish), a segment length (the same four actuators, 0.25 m), or a
/// sensor the recording does not carry.
#[test]
fn a_recording_is_refused_with_another_robots_scenario() {
    let dir = scratch("robots-mcap");
    let (_, sim) = simulate(&dir, &four(0.2), &[]);
    let mcap = sim.join("run.mcap");
    let own = dir.join("own");
    ok(replay(&mcap, None, &own, &[]));
    let h = final_health(&own);
    assert!(h[2] < 0.3, "A3 failed but is estimated {h:?}");
    for i in [0, 1, 3] {
        assert!((h[i] - 1.0).abs() < 0.3, "A{} healthy but {h:?}", i + 1);
    }

    let five = dir.join("five.toml");
    std::fs::write(&five, "[run]\nduration = 2.5\n").unwrap();
    let longer = dir.join("longer.toml");
    std::fs::write(&longer, four(0.25)).unwrap();
    let more_sensors = dir.join("imu.toml");
    std::fs::write(
        &more_sensors,
        four(0.2) + "[[sensors]]\nkind = \"imu\"\nactuators = [2]\n",
    )
    .unwrap();
    for (sc, needles) in [
        (&five, &["4 actuators", "five.toml 5"][..]),
        (&longer, &["segment 1", "length 0.2 m against 0.25 m"][..]),
        (&more_sensors, &["imu_2_ax", "no such sensor"][..]),
    ] {
        refused(&replay(&mcap, Some(sc), &dir.join("x"), &[]), needles);
        assert!(!dir.join("x").exists());
        refused(&stream(&mcap, Some(sc), &[]), needles);
    }
}

/// A measurement table whose columns name an actuator the scenario's fish does not have
/// (`imu_5_*`, `bend_5` of a five-actuator robot read with a four-actuator scenario) is refused
/// naming those columns, where they were ignored as extra columns and the log estimated with
/// the wrong body; the same table with its own scenario is read.
#[test]
fn a_table_naming_actuators_beyond_the_fish_is_refused() {
    let dir = scratch("robots-table");
    let sc5 = "[run]\nduration = 0.3\n[[sensors]]\nkind = \"imu\"\nactuators = [5]\n\
               [[sensors]]\nkind = \"bend\"\nactuators = [1, 2, 3, 4]\n";
    let (own, sim) = simulate(&dir, sc5, &["--truth-only"]);
    let log = sim.join("measurements.csv");
    let four_sc = dir.join("four.toml");
    std::fs::write(
        &four_sc,
        four(0.2).replace("duration = 2.5", "duration = 0.3")
            + "[[sensors]]\nkind = \"bend\"\nactuators = [2, 3, 4]\n",
    )
    .unwrap();
    let needles = ["imu_5_ax", "imu_5_wz", "has 4", "another robot"];
    refused(&replay(&log, Some(&four_sc), &dir.join("x"), &[]), &needles);
    refused(&stream(&log, Some(&four_sc), &[]), &needles);
    ok(replay(&log, Some(&own), &dir.join("own"), &[]));
}

/// A trial log numbers every actuator. Read with a scenario that has no bend sensor on A1,
/// its `bend_1` column fed nothing, and `replay` and `stream` said nothing of it. Now both name
/// the column and where the scenario's sensors sit, and `--strict` refuses the log.
#[test]
fn a_trial_column_that_feeds_no_sensor_is_named_and_refused_with_strict() {
    let dir = scratch("robots-unread");
    let (_, sim) = simulate(&dir, "[run]\nduration = 0.3\n", &["--truth-only"]);
    let log = sim.join("measurements.csv");
    let no1 = dir.join("no1.toml");
    std::fs::write(
        &no1,
        "[run]\nduration = 0.3\n[[sensors]]\nkind = \"bend\"\nactuators = [2, 3, 4, 5]\n",
    )
    .unwrap();
    let says = "bend_1 feeds no sensor of";
    let where_ = "whose bend sensors sit on A2, A3, A4, A5";
    for o in [
        ok(replay(&log, Some(&no1), &dir.join("a"), &[])),
        ok(stream(&log, Some(&no1), &[])),
    ] {
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains(says) && e.contains(where_) && e.contains("; ignored"),
            "{e}"
        );
    }
    refused(
        &replay(&log, Some(&no1), &dir.join("b"), &["--strict"]),
        &[says, "(--strict)"],
    );
    refused(
        &stream(&log, Some(&no1), &["--strict"]),
        &[says, "(--strict)"],
    );
    // Every column read: nothing said.
    let o = ok(replay(&log, None, &dir.join("c"), &[]));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("feeds no sensor"));
}

/// `generate-trial` writes the commanded pump flows (`flow_i`, ml/min) for the lab fish only,
/// whose pumps they are: on ucsd-3 a flow peaks at health × the pump's capacity once the 3 s
/// ramp is over (A1 575 ml/min at health 1, A2 345 × 0.5; within 5 %, the square wave's
/// smoothing). A three-actuator fish that is not ucsd-3 has pumps of unknown capacity, and its
/// log leaves the columns out, where it was given the lab's capacities.
#[test]
fn generate_trial_writes_pump_flows_for_the_lab_fish_only() {
    let dir = scratch("robots-flows");
    let gen_to = |cfg: Option<&Path>, out: &Path, duration: &str| {
        let mut cmd = crate::cli::reach();
        cmd.args([
            "generate-trial",
            "--health",
            "1,0.5,1",
            "--duration",
            duration,
        ]);
        if let Some(c) = cfg {
            cmd.arg("--config").arg(c);
        }
        ok(cmd.arg("--out").arg(out).output().unwrap());
        Table::parse(&std::fs::read_to_string(out).unwrap())
    };
    let lab = gen_to(None, &dir.join("lab.csv"), "4");
    for (name, peak) in [("flow_1", 575.0), ("flow_2", 0.5 * 345.0)] {
        let max = lab.numbers(name).iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(
            max <= peak * 1.0001 && max >= 0.95 * peak,
            "{name} peaks at {max}, expected about {peak}"
        );
    }
    let three = dir.join("three.toml");
    let seg = "[[fish.segments]]\nkind = \"actuator\"\nlength = 0.25\nelements = 2\n\
               youngs_modulus = 1e6\ndensity = 1000.0\nsection = { shape = \"circle\", diameter = 0.08 }\n";
    std::fs::write(&three, format!("[fish]\n{}", seg.repeat(3))).unwrap();
    let other = gen_to(Some(&three), &dir.join("other.csv"), "0.2");
    assert!(
        !other.header.iter().any(|h| h.starts_with("flow_")),
        "{:?}",
        other.header
    );
    assert!(other.header.iter().any(|h| h == "health_3"));
}

/// `n` actuators of 0.05 m, one element each: the cheapest fish of many actuators.
fn many(n: usize) -> String {
    let seg = "[[fish.segments]]\nkind = \"actuator\"\nlength = 0.05\nelements = 1\n\
               youngs_modulus = 1e6\ndensity = 1000.0\n\
               section = { shape = \"circle\", diameter = 0.1 }\n";
    format!("[run]\nduration = 2.0\n[fish]\n{}", seg.repeat(n))
}

/// The placements of a fish grow as 2^n (observability) and as n^5 (the placement study):
/// on 40 actuators `observability` ran out of memory enumerating them and `study placement`
/// planned for hours without a word. Both now refuse at once (exit 2, nothing written),
/// naming the count and what to do instead; a 12-actuator fish still ranks `all`.
#[test]
fn placements_of_a_fish_of_many_actuators_are_refused_before_any_work() {
    use crate::cli::reach;
    let dir = scratch("robots-many");
    let forty = dir.join("forty.toml");
    std::fs::write(&forty, many(40)).unwrap();
    let t0 = std::time::Instant::now();
    let o = reach()
        .args(["observability", "--sensor", "bend", "--config"])
        .arg(&forty)
        .output()
        .unwrap();
    refused(
        &o,
        &[
            "--placements: `all` on a fish of 40 actuators",
            "list the placements",
        ],
    );
    let o = reach()
        .args(["study", "placement", "--quiet", "--config"])
        .arg(&forty)
        .arg("--out")
        .arg(dir.join("study"))
        .output()
        .unwrap();
    refused(
        &o,
        &[
            "of 40 actuators, is 4083600 runs",
            "reach observability --placements",
        ],
    );
    assert!(!dir.join("study").exists());
    assert!(t0.elapsed().as_secs() < 10, "{:?}", t0.elapsed());
    // A chosen placement of the same fish is ranked.
    ok(reach()
        .args([
            "observability",
            "--sensor",
            "bend",
            "--placements",
            "S1.40",
            "--config",
        ])
        .arg(&forty)
        .output()
        .unwrap());
    let twelve = dir.join("twelve.toml");
    std::fs::write(&twelve, many(12)).unwrap();
    let o = ok(reach()
        .args([
            "observability",
            "--sensor",
            "bend",
            "--duration",
            "1.5",
            "--config",
        ])
        .arg(&twelve)
        .output()
        .unwrap());
    // Header, rule and 2^12 - 1 placements.
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 2 + 4095);
}

/// Bend sensors at 20 Hz on a fish stepped at `run.dt = 0.01` s.
const AT_20_HZ: &str = "[run]\nduration = 1.0\n[[health]]\nactuator = 2\ntime = 0.5\nvalue = 0.0\n\
                        [[sensors]]\nkind = \"bend\"\nactuators = [1, 2, 3, 4, 5]\nrate = 20.0\n";

fn final_estimate(dir: &Path) -> Vec<f64> {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    s["final_estimate"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// A robot whose every sensor reads slower than the step logs a row only when they read: here
/// every 0.05 s at `run.dt = 0.01`, as a ROS 2 bag or a logger writes it. `replay` and `stream`
/// refused it ("sample period 0.05 s differs from the scenario's run.dt"), while `simulate`'s
/// own table of the same samples (a row every step, four in five empty) replayed. Now the rows
/// 0.05 s apart give that table's final health, no gap is counted or warned about (each row
/// was five periods of `run.dt` after the last), and a clock 3 % slow or a log sparser than
/// its sensors is still refused.
#[test]
fn a_log_of_sensors_slower_than_the_step_replays_like_the_table_of_every_step() {
    let dir = scratch("robots-rate");
    let (sc, sim) = simulate(&dir, AT_20_HZ, &["--truth-only"]);
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let rows: Vec<&str> = lines.filter(|l| !l.ends_with(",,,,,")).collect();
    let write = |name: &str, rows: &[&str], scale: f64| {
        let p = dir.join(name);
        let mut s = format!("{header}\n");
        for r in rows {
            let (t, rest) = r.split_once(',').unwrap();
            s += &format!("{},{rest}\n", t.parse::<f64>().unwrap() * scale);
        }
        std::fs::write(&p, s).unwrap();
        p
    };
    let sparse = write("at20.csv", &rows, 1.0);
    ok(replay(
        &sim.join("measurements.csv"),
        Some(&sc),
        &dir.join("every"),
        &[],
    ));
    let o = ok(replay(&sparse, Some(&sc), &dir.join("rows"), &[]));
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("warning: a gap"),
        "{o:?}"
    );
    let (a, b) = (
        final_estimate(&dir.join("every")),
        final_estimate(&dir.join("rows")),
    );
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-9, "{a:?} against {b:?}");
    }
    assert!(b[1] < 0.5, "A2 failed but is estimated {b:?}");
    let s = std::fs::read_to_string(dir.join("rows/summary.json")).unwrap();
    assert!(s.contains("\"gap_samples\": 0"), "{s}");
    let o = ok(stream(&sparse, Some(&sc), &[]));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !e.contains("warning: a gap") && e.contains(" 0 gap samples"),
        "{e}"
    );
    let last = Table::of_stream(o).numbers("health_hat_2");
    assert!((last.last().unwrap() - b[1]).abs() < 1e-9);
    let slow = write("slow.csv", &rows, 1.03);
    refused(
        &replay(&slow, Some(&sc), &dir.join("x"), &[]),
        &["sample period 0.0515 s"],
    );
    let thin: Vec<&str> = rows.iter().step_by(2).copied().collect();
    let thin = write("thin.csv", &thin, 1.0);
    refused(
        &replay(&thin, Some(&sc), &dir.join("x"), &[]),
        &["sample period 0.1 s"],
    );
    refused(&stream(&thin, Some(&sc), &[]), &["sample period 0.1 s"]);
}

/// Markers recorded while an actuator was failed barely bend it: `calibrate` fitted its sensor
/// at r2 = 0.064 (six actuators) or 0.702 (the four here) and wrote it without a word, and a
/// replay through it was refused later for outputs across the curve's turning point. It now
/// warns on stderr naming the actuator (the file is still written); markers of a healthy
/// trial of the same robot give no warning.
#[test]
fn calibrate_warns_of_a_sensor_its_markers_do_not_bend() {
    let dir = scratch("robots-calibrate");
    let seg = "[[fish.segments]]\nkind = \"actuator\"\nlength = 0.2\nelements = 1\n\
               youngs_modulus = 1e6\ndensity = 1000.0\nsection = { shape = \"circle\", diameter = 0.1 }\n";
    let sc = dir.join("four.toml");
    std::fs::write(
        &sc,
        format!(
            "[run]\ndt = 0.05\n[gait]\nramp_s = 0.5\n[fish]\n{}",
            seg.repeat(4)
        ),
    )
    .unwrap();
    let calibrate = |health: &str| {
        let (log, markers) = (
            dir.join(format!("{health}.csv")),
            dir.join(format!("{health}.m.csv")),
        );
        ok(crate::cli::reach()
            .args([
                "generate-trial",
                "--duration",
                "3",
                "--health",
                health,
                "--config",
            ])
            .arg(&sc)
            .arg("--out")
            .arg(&log)
            .arg("--markers")
            .arg(&markers)
            .output()
            .unwrap());
        let out = dir.join(format!("{health}.toml"));
        let o = ok(crate::cli::reach()
            .arg("calibrate")
            .arg(&markers)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap());
        assert!(out.exists());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = calibrate("1,1,0,1");
    assert!(
        e.contains("warning: A3's fit has r2 = 0.") && e.contains("below 0.9"),
        "{e}"
    );
    assert_eq!(e.matches("warning").count(), 1, "{e}");
    let e = calibrate("1,1,1,1");
    assert!(!e.contains("warning"), "{e}");
}
