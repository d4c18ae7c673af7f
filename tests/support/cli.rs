//! What the command-line tests share (tests/mcap_input.rs, tests/stream_sensors.rs,
//! tests/refusals.rs and others): the built binary, scratch directories, the trial fixtures,
//! exit-status checks, simulated runs, ROS 2 bags from the independent Python writer, and
//! estimate tables compared cell by cell.
//!
//! Each test file uses a part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// fixtures/trials: the synthetic ucsd-3 logs, their markers, calibration and stiffness.
pub fn trials() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/trials")
}

/// The stderr of a command that exited with `code` (`what` names it in the failure).
pub fn status(o: &Output, code: i32, what: &str) -> String {
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "{what}: stderr: {e}");
    e
}

/// The header and first `rows` rows of T1 (12 Hz raw columns).
pub fn head_of_t1(rows: usize) -> String {
    let text = std::fs::read_to_string(trials().join("T1.csv")).unwrap();
    text.lines()
        .take(rows + 1)
        .map(|l| format!("{l}\n"))
        .collect()
}

/// The `reach` binary under test.
pub fn reach() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reach"))
}

/// An empty directory of the test target's scratch space.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Run a command that must succeed (its stderr in the panic message otherwise).
pub fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A finished command's output, which must be a success (its stderr in the panic message).
pub fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `reach simulate` of a scenario given as TOML text (written to `dir/scenario.toml`), with
/// extra arguments; returns the scenario file and the output directory `dir/sim`.
pub fn simulate(dir: &Path, scenario: &str, extra: &[&str]) -> (PathBuf, PathBuf) {
    let sc = dir.join("scenario.toml");
    std::fs::write(&sc, scenario).unwrap();
    let out = dir.join("sim");
    run_ok(
        reach()
            .args(["simulate", "--quiet", "--config"])
            .arg(&sc)
            .arg("--out")
            .arg(&out)
            .args(extra),
    );
    (sc, out)
}

/// `reach replay LOG --out OUT [--config SC] EXTRA...` (not checked).
pub fn replay(log: &Path, sc: Option<&Path>, out: &Path, extra: &[&str]) -> Output {
    let mut cmd = reach();
    cmd.args(["replay", "--quiet"])
        .arg(log)
        .arg("--out")
        .arg(out)
        .args(extra);
    if let Some(sc) = sc {
        cmd.arg("--config").arg(sc);
    }
    cmd.output().unwrap()
}

/// `reach stream [--config SC] EXTRA... < INPUT` (not checked).
pub fn stream(input: &Path, sc: Option<&Path>, extra: &[&str]) -> Output {
    let mut cmd = reach();
    cmd.arg("stream").args(extra);
    if let Some(sc) = sc {
        cmd.arg("--config").arg(sc);
    }
    cmd.stdin(Stdio::from(std::fs::File::open(input).unwrap()))
        .output()
        .unwrap()
}

/// `measurements.csv` of a simulated run without its first row: at t = 0 no sensor has a
/// sample, which a bag cannot carry. Written to `dest`.
pub fn samples_after_t0(sim: &Path, dest: &Path) {
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    assert!(lines[1].starts_with("0,") && lines[1].split(',').skip(1).all(str::is_empty));
    lines.remove(1);
    std::fs::write(dest, lines.join("\n") + "\n").unwrap();
}

/// A ROS 2 bag of the samples of `csv` (imu_K_* columns as sensor_msgs/msg/Imu on /imu_K, bend
/// columns as one Float64MultiArray on /bends, gps_x and gps_y as geometry_msgs/msg/PoseStamped
/// on /gps), written by the independent writer of PyPI
/// `mcap-ros2-support` (tests/python/write_ros2_bag.py; CI installs it). Returns its report line
/// (`wrote N messages`).
pub fn write_ros2_bag(csv: &Path, bag: &Path) -> String {
    write_ros2_bag_with(csv, bag, &[])
}

/// [`write_ros2_bag`] with the script's options (`--navsatfix LAT LON HEADING_DEG`: the GPS as
/// `sensor_msgs/msg/NavSatFix`, placed by PyPI `pymap3d`, which CI installs).
pub fn write_ros2_bag_with(csv: &Path, bag: &Path, options: &[&str]) -> String {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/write_ros2_bag.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(csv)
        .arg(bag)
        .args(options)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 (CI installs it): {e}"));
    assert!(
        out.status.success(),
        "{} failed; are mcap-ros2-support and pymap3d installed (`pip install mcap-ros2-support pymap3d`)?\n{}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// A CSV table: its header and its rows of cells.
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Cells as written.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Parse CSV text (the first line is the header).
    pub fn parse(text: &str) -> Table {
        let mut lines = text.lines();
        let header = lines
            .next()
            .unwrap_or("")
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        Table { header, rows }
    }

    /// `dir/estimate.csv`.
    pub fn estimate(dir: &Path) -> Table {
        Table::parse(&std::fs::read_to_string(dir.join("estimate.csv")).unwrap())
    }

    /// The estimate rows a successful `reach stream` wrote (CSV), less the wall-clock
    /// `latency_ms` column.
    pub fn of_stream(out: Output) -> Table {
        let out = ok(out);
        let mut t = Table::parse(&String::from_utf8(out.stdout).unwrap());
        t.drop_column("latency_ms");
        t
    }

    /// Remove column `name` (a wall-clock column, say) from the header and every row.
    pub fn drop_column(&mut self, name: &str) {
        if let Some(j) = self.header.iter().position(|c| c == name) {
            self.header.remove(j);
            for r in &mut self.rows {
                r.remove(j);
            }
        }
    }

    /// The cells of column `name`.
    pub fn column(&self, name: &str) -> Vec<&str> {
        let j = self
            .header
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header));
        self.rows.iter().map(|r| r[j].as_str()).collect()
    }

    /// Column `name` as numbers (an empty cell is NaN).
    pub fn numbers(&self, name: &str) -> Vec<f64> {
        self.column(name)
            .iter()
            .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
            .collect()
    }

    /// The largest difference from `other` over every column of `self` (which `other` must
    /// have too, with as many rows): numbers compared as numbers, with an empty cell only where
    /// the other's is empty; other cells (the verdict) must be equal.
    pub fn max_diff(&self, other: &Table) -> f64 {
        assert_eq!(self.rows.len(), other.rows.len(), "row counts differ");
        let mut d: f64 = 0.0;
        for name in &self.header {
            for (k, (a, b)) in self.column(name).iter().zip(other.column(name)).enumerate() {
                match (a.parse::<f64>(), b.parse::<f64>()) {
                    (Ok(u), Ok(v)) => d = d.max((u - v).abs()),
                    _ => assert_eq!(*a, b, "column {name}, data row {}", k + 1),
                }
            }
        }
        d
    }
}

/// The largest difference between the estimate.csv files of two output directories (same
/// header).
pub fn max_diff(a: &Path, b: &Path) -> f64 {
    let (ta, tb) = (Table::estimate(a), Table::estimate(b));
    assert_eq!(ta.header, tb.header);
    ta.max_diff(&tb)
}
