//! `reach stream` on logs of any sensor type (issue 15): rows whose columns are `t` and the
//! scenario's measurement names (`reach simulate`'s `measurements.csv`), REACH's own run.mcap
//! and ROS 2 bags of `sensor_msgs/msg/Imu` on stdin give the estimates `reach replay` gives for
//! the same file (every estimate.csv column, ≤ 1e-9), with the stream's row checks.
//!
//! The runs are the fixtures' IMU and GPS scenarios cut to 1.5 s (A1 fails at 1 s) and a fish
//! with bend sensors on two of its five actuators (`t,bend_2,bend_4`, no trial-log header).

use std::path::Path;

use crate::cli;
use cli::{Table, ok, replay, samples_after_t0, scratch, simulate, stream, write_ros2_bag};

const IMU: &str = include_str!("../fixtures/scenarios/imu-linear.toml");
const GPS: &str = include_str!("../fixtures/scenarios/gps-linear.toml");
const TWO_BENDS: &str =
    "[run]\nduration = 1.5\n\n[[sensors]]\nkind = \"bend\"\nactuators = [2, 4]\n";

/// Replay `log` into `out` and stream it; returns the replay's estimate table and the largest
/// difference of the stream's rows from it over every estimate.csv column.
fn stream_vs_replay(log: &Path, sc: Option<&Path>, out: &Path) -> (Table, f64) {
    ok(replay(log, sc, out, &[]));
    let replayed = Table::estimate(out);
    let streamed = Table::of_stream(stream(log, sc, &[]));
    let d = replayed.max_diff(&streamed);
    (replayed, d)
}

/// Not vacuous: every sample after t = 0 was an update with all `dof` measurement components
/// (`rows` rows in all).
fn assert_updates(est: &Table, rows: usize, dof: usize) {
    assert_eq!(est.rows.len(), rows);
    let dofs = est.column("nis_dof");
    assert!(dofs[1..].iter().all(|d| *d == dof.to_string()), "{dofs:?}");
}

/// ... and the estimate of A1 (failed at 1 s) has fallen below every other actuator's by the
/// end (1.5 s), which the IMU run shows (GPS alone and two bend sensors do not in 1.5 s).
fn assert_sees_a1_fail(est: &Table) {
    let last = |i: usize| *est.numbers(&format!("health_hat_{i}")).last().unwrap();
    for i in 2..=5 {
        assert!(last(1) < last(i), "A1 {} vs A{i} {}", last(1), last(i));
    }
}

/// `measurements.csv` of an IMU run, a GPS run and a two-bend-sensor run streams to its replay's
/// estimates; a log with a gap gives the replay's estimates too and the gap is warned about by
/// line.
#[test]
fn measurement_tables_stream_like_their_replay() {
    for (name, scenario, dof) in [
        ("imu", IMU, 15),
        ("gps", GPS, 2),
        ("two-bends", TWO_BENDS, 2),
    ] {
        let dir = scratch(&format!("stream-sensors-csv-{name}"));
        let (sc, sim) = simulate(&dir, scenario, &["--duration", "1.5"]);
        let header = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
        let header = header.lines().next().unwrap().to_string();
        let (est, d) = stream_vs_replay(&sim.join("measurements.csv"), Some(&sc), &dir.join("r"));
        assert!(
            d <= 1e-9,
            "{name} ({header}): stream and replay differ by {d}"
        );
        assert_updates(&est, 151, dof);
        if name == "imu" {
            assert_sees_a1_fail(&est);
        }
    }
    // Rows t = 0.60..0.69 s (file lines 62..=71) left out: the row at t = 0.7 s, now line 62,
    // comes 11 periods after the one before it (10 samples missing).
    let dir = scratch("stream-sensors-gap");
    let (sc, sim) = simulate(&dir, IMU, &["--duration", "1.5"]);
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let gap = dir.join("gap.csv");
    std::fs::write(
        &gap,
        [&lines[..61], &lines[71..]].concat().join("\n") + "\n",
    )
    .unwrap();
    let (est, d) = stream_vs_replay(&gap, Some(&sc), &dir.join("r"));
    assert!(d <= 1e-9, "gap: stream and replay differ by {d}");
    assert_eq!(est.rows.len(), 141);
    let out = ok(stream(&gap, Some(&sc), &[]));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("<stdin>: line 62: warning: a gap of 0.110 s"),
        "{err}"
    );
    assert!(err.contains("10 gap samples"), "{err}");
}

/// run.mcap of an IMU run on stdin streams (with the scenario recorded in it, no --config) to
/// the estimates of `reach replay run.mcap`, and to those of its measurements.csv stream.
#[test]
fn run_mcap_of_an_imu_run_streams_like_its_replay() {
    let dir = scratch("stream-sensors-mcap");
    let (sc, sim) = simulate(&dir, IMU, &["--duration", "1.5"]);
    let mcap = sim.join("run.mcap");
    let (est, d) = stream_vs_replay(&mcap, None, &dir.join("r"));
    assert!(d <= 1e-9, "run.mcap: stream and replay differ by {d}");
    assert_updates(&est, 151, 15);
    assert_sees_a1_fail(&est);
    let from_mcap = Table::of_stream(stream(&mcap, Some(&sc), &[]));
    let from_csv = Table::of_stream(stream(&sim.join("measurements.csv"), Some(&sc), &[]));
    // measurements.csv rounds values for text (run.mcap keeps every f64).
    let d = from_mcap.max_diff(&from_csv);
    assert!(
        d <= 1e-9,
        "run.mcap and measurements.csv streams differ by {d}"
    );
}

/// A ROS 2 bag of five sensor_msgs/msg/Imu topics (/imu_1../imu_5, the default topic names),
/// written by mcap-ros2-support from an IMU run's samples, streams to its replay's estimates.
#[test]
fn ros2_imu_bag_streams_like_its_replay() {
    let dir = scratch("stream-sensors-ros2");
    let (sc, sim) = simulate(&dir, IMU, &["--duration", "1.5"]);
    let csv = dir.join("samples.csv");
    samples_after_t0(&sim, &csv);
    let bag = dir.join("robot.mcap");
    assert_eq!(write_ros2_bag(&csv, &bag), "wrote 750 messages");
    let (est, d) = stream_vs_replay(&bag, Some(&sc), &dir.join("r"));
    assert!(d <= 1e-9, "ROS 2 bag: stream and replay differ by {d}");
    assert_updates(&est, 150, 15);
    assert_sees_a1_fail(&est);
}

/// Bad rows of a measurement table: a NaN and a word are named by line and column; the stream
/// reports, counts and skips them (it never stops on a row), replay exits 2. A column that is
/// no measurement of the scenario is named and ignored, and refused with --strict (exit 2, line
/// 1); a missing measurement column or a table without --config exits 2 naming it.
#[test]
fn bad_measurement_rows_are_named_by_line_and_column() {
    let dir = scratch("stream-sensors-bad");
    let (sc, sim) = simulate(&dir, IMU, &["--duration", "1.5"]);
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let lines: Vec<String> = text.lines().map(String::from).collect();
    let cols: Vec<&str> = lines[0].split(',').collect();
    let with_cell = |line: usize, col: &str, cell: &str| {
        let j = cols.iter().position(|c| *c == col).unwrap();
        let mut l = lines.clone();
        let mut f: Vec<&str> = l[line - 1].split(',').collect();
        f[j] = cell;
        l[line - 1] = f.join(",");
        l.join("\n") + "\n"
    };
    let cases = [
        (
            "nan",
            with_cell(21, "imu_3_ay", "NaN"),
            "line 21: column imu_3_ay: not a finite number: \"NaN\" (a missing sample is an empty cell)",
        ),
        (
            "text",
            with_cell(41, "imu_2_wz", "abc"),
            "line 41: column imu_2_wz: not a number: \"abc\"",
        ),
    ];
    for (name, bad, want) in &cases {
        let path = dir.join(format!("{name}.csv"));
        std::fs::write(&path, bad).unwrap();
        let out = replay(&path, Some(&sc), &dir.join(format!("r-{name}")), &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "replay {name}: {err}");
        assert!(
            err.contains(&path.display().to_string()) && err.contains(want),
            "{err}"
        );
        let out = stream(&path, Some(&sc), &[]);
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(
            err.contains(&format!("<stdin>: {want} (row skipped)")),
            "{err}"
        );
        assert!(
            err.contains("151 samples, 150 estimates, 1 bad rows"),
            "{err}"
        );
        assert_eq!(Table::of_stream(out).rows.len(), 150);
    }

    // An extra column `temp_C`: ignored (named), the plain estimates; refused with --strict.
    let extra: String = lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            format!(
                "{l},{}\n",
                if i == 0 {
                    "temp_C".into()
                } else {
                    format!("{}", 20 + i % 3)
                }
            )
        })
        .collect();
    let path = dir.join("extra.csv");
    std::fs::write(&path, &extra).unwrap();
    let plain = Table::of_stream(stream(&sim.join("measurements.csv"), Some(&sc), &[]));
    let out = stream(&path, Some(&sc), &[]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        err.contains("line 1 (header): ignoring unknown column(s) temp_C"),
        "{err}"
    );
    assert_eq!(Table::of_stream(out).max_diff(&plain), 0.0);
    let replayed = dir.join("r-extra");
    ok(replay(&path, Some(&sc), &replayed, &[]));
    assert_eq!(Table::estimate(&replayed).max_diff(&plain), 0.0);
    for out in [
        stream(&path, Some(&sc), &["--strict"]),
        replay(&path, Some(&sc), &dir.join("r-strict"), &["--strict"]),
    ] {
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains("line 1 (header): unknown column(s) temp_C (--strict"),
            "{err}"
        );
    }

    // A measurement of the scenario missing, and a table without its scenario.
    let missing: String = lines
        .iter()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect();
    let path = dir.join("missing.csv");
    std::fs::write(&path, missing).unwrap();
    let out = stream(&path, Some(&sc), &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("line 1 (header)") && err.contains("`imu_5_wz`"),
        "{err}"
    );
    let out = stream(&sim.join("measurements.csv"), None, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("line 1 (header)") && err.contains("--config"),
        "{err}"
    );
}
