//! The `reach` command.

#![forbid(unsafe_code)]

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use reach_cli::progress::Progress;
use reach_cli::report::{self, Outputs};
use reach_cli::run::{self, RunOptions};
use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};
use reach_cli::study::{self, Shard, StudyKind, StudyOptions};

/// `eprintln!` that drops a failed write: std's panics when stderr is a pipe whose reader has
/// gone (`reach ... 2>&1 | head`), and the exit status was then 101 for every outcome, a bad
/// input's 2 included.
macro_rules! eprintln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

mod lab_cmd;

/// REACH: real-time estimator of actuator control and health for soft swimming robots.
#[derive(Debug, Parser)]
#[command(name = "reach", version = reach_cli::BUILD, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Truth simulation with sensor noise, REACH filtering and metrics.
    ///
    /// With no --config it runs the embedded default scenario (paper fish, linear gait, bend
    /// sensors on all five actuators, A1 fails to 0 at t = 1 s, 10 s).
    Simulate {
        /// Scenario file (TOML); see `reach scenario default`.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output directory (created; an existing file there is refused with exit 2).
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Also write health.svg and nis.svg (the filter's figures: not with --truth-only,
        /// which runs no filter).
        #[arg(long, conflicts_with = "truth_only")]
        plot: bool,
        /// The simulator alone (no filter): truth.csv, measurements.csv, run.mcap (no filter
        /// topics) and summary.json.
        #[arg(long)]
        truth_only: bool,
        /// Run length, overriding the scenario's `run.duration`. Units: s.
        #[arg(long)]
        duration: Option<f64>,
        /// Seed of the noise draws, overriding the scenario's `run.seed`.
        #[arg(long)]
        seed: Option<u64>,
        /// No progress bar, no summary on stderr.
        #[arg(long)]
        quiet: bool,
    },
    /// The paper's studies: sensor types, placements, gaits, consistency.
    ///
    /// Each study writes into OUT/<study>/ (runs.csv, summary.md, timing.md, SVG figures);
    /// per-run results under runs/ make an interrupted study resume where it stopped.
    Study {
        #[command(subcommand)]
        which: StudyCommand,
    },
    /// Scale Q (and optionally R) until the windowed NIS lies inside its bounds.
    ///
    /// Prints the before/after table. Exits with status 1 when the best point found stays
    /// below --target (the files are written anyway and hold the best found).
    Tune {
        /// Scenario file (TOML); default: the embedded default.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Also tune the measurement noise R (after Q).
        #[arg(long)]
        tune_r: bool,
        /// First derive Q and R from the filter model's own error against the truth (one
        /// filter step from the projected truth state on the same torques, over two gait
        /// periods after the ramp; R = the sensors' noise + the measurement model's error);
        /// the factors then scale the derived noise. Writes explicit [[sensors]] with --out.
        #[arg(long)]
        derive: bool,
        /// Joint search instead of one factor: Q of the pose DOF, of the rates, of health, and
        /// R, each in turn x/÷ 10^step (step 1 halved per sweep; --iterations sweeps), keeping
        /// a change that raises the consistent fraction without a worse rating. Writes explicit
        /// [[sensors]] with --out.
        #[arg(long)]
        blocks: bool,
        /// Bisection steps per factor, 1 to 64 (0 with --derive: the derived noise alone; past
        /// about 58 a step only repeats a point already run).
        #[arg(long, default_value_t = 8)]
        iterations: usize,
        /// Consistent-fraction target in (0, 1] (0 is reached by any run and is refused);
        /// default: 1 - alpha of the scenario's [consistency].
        #[arg(long)]
        target: Option<f64>,
        /// Write the tuned scenario (TOML) to this file: the input scenario with the tuned
        /// process-noise sds and, with --tune-r, explicit [[sensors]] with the tuned R.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write the report (every point tried) as JSON to this file.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Live REACH: trial-log rows from stdin as they arrive, one estimate row per sample on
    /// stdout (flushed at once).
    ///
    /// Input: a trial log (header `t,bend_1..bend_n` or `t,raw_1..raw_n` with --calibration,
    /// optional health_i/flow_i), or, with --config, a table of the scenario's measurement
    /// columns (header `t` and names such as bend_2, imu_3_ax, gps_x, as in `reach simulate`'s
    /// measurements.csv; empty cell = no sample), for any sensors; other columns are named on
    /// stderr and ignored unless --strict. An MCAP file (REACH run.mcap or ROS 2 bag) on stdin is
    /// read whole and streamed as such a table. The clock of the first 20 sample intervals (their span over the periods it
    /// holds) must lie within 1 % of the scenario's run.dt (else exit 2, the check `reach
    /// replay` makes of the same intervals); a gap of 5
    /// periods or more is warned about on stderr and counted (gap samples). Output: CSV `t,health_hat_1..n,health_sd_1..n,nis,nis_dof,
    /// nis_window_mean,nis_lower,nis_upper,verdict,alarms,events,recovery,latency_ms` or JSON
    /// lines. Bad rows are reported on stderr, counted and skipped (always: a live stream
    /// cannot be re-read). At end of input the latency percentiles and deadline misses go to
    /// stderr (and summary.json with --out). The estimates equal `reach replay`'s on the same
    /// rows with the same options.
    Stream {
        #[command(flatten)]
        lab: LabArgs,
        /// JSON lines instead of CSV.
        #[arg(long)]
        json: bool,
        /// When more than one period behind, skip to the newest waiting sample (counted).
        #[arg(long)]
        drop_late: bool,
        /// Write summary.json into this directory at end of input.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Do not report bad rows one by one on stderr (the count is still reported).
        #[arg(long)]
        quiet: bool,
    },
    /// Bend-sensor calibration from a markers CSV: a least-squares quadratic per sensor.
    ///
    /// Prints C1..C3, the residual RMS and R² per sensor and writes the calibration TOML to
    /// --out (default: stdout).
    Calibrate {
        /// Markers CSV (t, m1L_x, m1L_y, m1R_x, m1R_y, ..., raw_1..raw_n).
        markers: PathBuf,
        /// Calibration TOML to write.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A synthetic laboratory log of the ucsd-3 fish (see fixtures/README.md).
    ///
    /// Writes FILE (the log), FILE.truth.toml (true stiffness scales, sensor quadratics, delay,
    /// seeds) and with --markers the matching calibration markers file.
    GenerateTrial {
        /// Pump fraction (health) per actuator, e.g. 1,0.5,1, within the scenario's `[filter] health_bounds`.
        #[arg(long, value_delimiter = ',', required = true)]
        health: Vec<f64>,
        /// Seed of this trial's noise draws.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Seed of the robot: its stiffness scales and sensor curves (same robot = same seed).
        #[arg(long, default_value_t = 1)]
        robot_seed: u64,
        /// Trial length (s); default: the scenario's run.duration.
        #[arg(long)]
        duration: Option<f64>,
        /// Measurement delay (s).
        #[arg(long, default_value_t = reach_cli::lab::DEFAULT_DELAY_S)]
        delay_s: f64,
        /// Raw sensor noise standard deviation, 0 to 1 (V).
        #[arg(long, default_value_t = reach_cli::lab::DEFAULT_RAW_NOISE_V)]
        raw_noise: f64,
        /// Scenario (fish, gait, rate); default: the embedded ucsd-3 scenario.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The log to write.
        #[arg(long)]
        out: PathBuf,
        /// Also write the markers file for `reach calibrate`.
        #[arg(long)]
        markers: Option<PathBuf>,
    },
    /// REACH on a recorded trial log, read whole; the same estimator and options as
    /// `reach stream`.
    ///
    /// The clock of the log's first 20 sample intervals (their span over the periods it holds,
    /// as `reach stream` judges it) must lie within 1 % of the scenario's run.dt, or when every sensor reads slower than the step be whole steps up to the fastest sensor's interval (else exit 2); a gap of 5 sample periods or more is warned about on stderr and counted (gap_samples in
    /// summary.json). CRLF line endings, a UTF-8 byte-order mark and blank lines are accepted;
    /// unknown columns are named on stderr and ignored unless --strict.
    Replay {
        /// Trial log CSV (t, raw_i or bend_i, optional health_i, flow_i).
        trial: PathBuf,
        #[command(flatten)]
        lab: LabArgs,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Also write health.svg and nis.svg.
        #[arg(long)]
        plot: bool,
        /// No summary on stderr.
        #[arg(long)]
        quiet: bool,
    },
    /// Actuator stiffness scales from a full-health trial (least squares on bend amplitudes and
    /// relative phases); the TOML is read by `reach replay --stiffness`.
    FitStiffness {
        /// Trial log CSV at known (normally full) health.
        trial: PathBuf,
        /// Scenario; default: the embedded ucsd-3 scenario.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Calibration TOML (required for raw_i logs).
        #[arg(long)]
        calibration: Option<PathBuf>,
        /// Measurement delay of the log (s); only shifts the time axis.
        #[arg(long, default_value_t = 0.0)]
        delay_s: f64,
        /// Stiffness TOML to write (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Rank sensor placements by the Cramér–Rao bound on actuator health, before any filter.
    ///
    /// Simulates the scenario's fish and gait at full health and with each actuator's health
    /// moved by ±delta, and from the measurement sensitivities bounds every actuator's health
    /// sd for each placement (docs/design/experiment.md, "Observability"). Prints the ranking
    /// (best first per type) with the most confused actuator pair.
    Observability {
        /// Scenario (fish, gait, dt, duration); default: the embedded default.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Sensor type (default: both IMU and bend).
        #[arg(long, value_enum)]
        sensor: Option<PlacementSensor>,
        /// `all` (every placement of 1..n sensors, on a fish of at most 12 actuators) or a
        /// comma list such as `S14,S245` (`S1.2.13` on a fish of 10 or more actuators, where
        /// `S12` is A12 alone, as the table labels it).
        #[arg(long, default_value = "all")]
        placements: String,
        /// End of the analysed window (default: the scenario's duration). Units: s.
        #[arg(long)]
        duration: Option<f64>,
        /// Start-up transient left out of the information. Units: s.
        #[arg(long, default_value_t = 1.0)]
        skip_s: f64,
        /// Finite-difference step of the health, in [1e-6, 1) (below, the difference of two
        /// runs is round-off).
        #[arg(long, default_value_t = 0.05)]
        delta: f64,
        /// Operating health, constant over the run, one value per actuator in [0, 10]: the
        /// bounds are linearised there, so `1,0,1,1,1` bounds what the sensors still see of a
        /// fish whose A2 has failed. Default: full health. Units: 1.
        #[arg(long)]
        health: Option<String>,
        /// Also write observability.csv and observability.svg into this directory.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Scenario utilities.
    Scenario {
        #[command(subcommand)]
        what: ScenarioCommand,
    },
    /// Shell completion script on stdout (e.g. `reach completions bash > /etc/bash_completion.d/reach`).
    Completions {
        /// The shell to complete for.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// The manual page (roff) of `reach` on stdout, or with --out one page per command
    /// (reach.1, reach-simulate.1, ...) in a directory.
    #[command(alias = "man")]
    Manpage {
        /// Directory to write the pages into (created).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Debug, Subcommand)]
enum ScenarioCommand {
    /// Print the embedded default scenario as commented TOML.
    Default,
    /// Print the embedded ucsd-3 (laboratory fish) replay scenario.
    #[command(name = "ucsd-3")]
    Ucsd3,
}

/// The lab options `replay` and `stream` share: the same estimator configuration for a log.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct LabArgs {
    /// Scenario (fish, gait, filter); default: the embedded ucsd-3 scenario for a log with
    /// three sensor columns, else the embedded default (said on stderr).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Calibration TOML from `reach calibrate` (required for raw_i logs).
    #[arg(long)]
    pub(crate) calibration: Option<PathBuf>,
    /// Stiffness scales TOML from `reach fit-stiffness` (applied to the filter model).
    #[arg(long)]
    pub(crate) stiffness: Option<PathBuf>,
    /// Measurement delay to correct: a row stamped t shows the body at t - delay. Units: s.
    #[arg(long, default_value_t = 0.0)]
    pub(crate) delay_s: f64,
    /// Drop malformed rows (listed in summary.json; the filter predicts through the gap).
    /// `stream` always skips them.
    #[arg(long)]
    pub(crate) skip_bad_rows: bool,
    /// Turn the scenario's body-covariance reset off (`[filter] reset_body_covariance`).
    #[arg(long)]
    pub(crate) keep_body_covariance: bool,
    /// Turn the scenario's health restart after the pump ramp off
    /// (`[filter] restart_health_after_ramp`; the ucsd-3 scenario has it on, because ramp and
    /// health multiply each other during the ramp).
    #[arg(long)]
    pub(crate) no_health_restart: bool,
    /// Filter steps per log sample (predict-only steps in between; the scenario's process
    /// noise is per filter step).
    #[arg(long, default_value_t = 1)]
    pub(crate) steps_per_sample: usize,
    /// Refuse a log with columns other than t, raw_i/bend_i, health_i, flow_i (exit 2);
    /// without it they are named on stderr and ignored.
    #[arg(long)]
    pub(crate) strict: bool,
}

#[derive(Debug, Clone, clap::Args)]
struct StudyArgs {
    /// Base scenario (fish, duration, filter settings, seed, failure time); default: embedded.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Parallel runs, at least 1 (default: all cores; never more than the runs to do).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only every N-th run, starting at the I-th (1-based): I/N.
    #[arg(long)]
    shard: Option<Shard>,
    /// Parent directory; the study writes into OUT/<study>/.
    #[arg(long, default_value = "study")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Filter-model elements per segment for every run (default: the scenario's).
    #[arg(long)]
    filter_elements: Option<usize>,
    /// Run length of every run, overriding the scenario's. Units: s.
    #[arg(long)]
    duration: Option<f64>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum PlacementSensor {
    Imu,
    Bend,
}

#[derive(Debug, Subcommand)]
enum StudyCommand {
    /// GPS, IMU and bend sensor on every actuator, each actuator failing in turn.
    Sensors(StudyArgs),
    /// Every placement of 1..4 sensors (default: both IMU and bend), each actuator failing in turn.
    Placement {
        /// Sensor type (default: both).
        #[arg(long, value_enum)]
        sensor: Option<PlacementSensor>,
        #[command(flatten)]
        args: StudyArgs,
    },
    /// Linear, low- and high-offset turning gaits, five seeds each.
    Gaits(StudyArgs),
    /// Windowed NIS against its bounds over time for each sensor type.
    Consistency(StudyArgs),
    /// Join shard directories of one study into OUT and write its tables and figures.
    Merge {
        /// The merged study directory.
        #[arg(long)]
        out: PathBuf,
        /// Shard directories (each holding study.json and runs/).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

/// A failure with its exit status: 2 for bad input, 1 for a runtime failure.
struct Failure {
    status: u8,
    error: anyhow::Error,
}

fn bad_input(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        status: 2,
        error: error.into(),
    }
}

fn runtime(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        status: 1,
        error: error.into(),
    }
}

/// Writes `text` to stdout, a failed write being a runtime failure naming `what` (exit 1, as
/// `manpage` and `completions` have it): `print!` panicked on a pipe whose reader had gone
/// (`reach scenario default | head -1` once `head` is done, a closed pipe), exit 101 with a
/// backtrace on stderr.
pub(crate) fn to_stdout(what: &str, text: &str) -> Result<(), Failure> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .with_context(|| format!("writing {what} to stdout"))
        .map_err(runtime)
}

/// The error and its causes on one line, each text once: a cause whose text is already shown
/// (a library error that prints its source in its own message, as `path: os error` does) is
/// left out, and a cause that repeats the path its context names loses that prefix.
fn error_line(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        let text = match text.split_once(": ") {
            Some((head, rest)) if !line.is_empty() && line.contains(head) => rest.to_string(),
            _ => text,
        };
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// An output directory given as --out, checked before any work: an existing non-directory
/// there is bad input (exit 2). A directory that does not exist yet is created and removed
/// again at once (with any parents it needed), so that a path no directory can be made at (a
/// file among its parents, a place like `/proc`, no permission) fails now rather than after
/// the whole run, as the same write failure it would have been (exit 1, the system's reason
/// once; `tests/inputs.rs`).
pub(crate) fn check_out_dir(out: &std::path::Path) -> Result<(), Failure> {
    match std::fs::metadata(out) {
        Ok(m) if !m.is_dir() => Err(bad_input(anyhow::anyhow!(
            "--out {}: exists and is not a directory (give a directory, or a new name)",
            out.display()
        ))),
        Ok(_) => Ok(()),
        Err(_) => {
            // Deepest first, so that they can be removed in this order.
            let missing: Vec<&std::path::Path> = out
                .ancestors()
                .filter(|a| !a.as_os_str().is_empty())
                .take_while(|a| std::fs::symlink_metadata(a).is_err())
                .collect();
            match std::fs::create_dir_all(out) {
                Ok(()) => {
                    for m in &missing {
                        let _ = std::fs::remove_dir(m);
                    }
                    Ok(())
                }
                Err(e) => Err(runtime(anyhow::Error::new(e).context(format!(
                    "--out {}: cannot create the directory (checked before the run)",
                    out.display()
                )))),
            }
        }
    }
}

/// A run's outputs are renamed into `out` when complete, so one of their names taken there by
/// something other than a regular file (a directory, a FIFO, a device) would fail only after
/// the whole run (a directory), or be replaced by a regular file (a FIFO): refused before any
/// work instead. A symbolic link to a regular file is written through, as elsewhere.
pub(crate) fn check_run_files(out: &std::path::Path, files: &[PathBuf]) -> Result<(), Failure> {
    for p in files {
        if let Ok(m) = std::fs::metadata(p) {
            if !m.is_file() {
                return Err(bad_input(anyhow::anyhow!(
                    "--out {}: {} exists and is not a regular file ({}), which the run's output \
                     of that name would have to replace; remove it or give another --out",
                    out.display(),
                    p.display(),
                    if m.is_dir() {
                        "a directory"
                    } else {
                        "a FIFO, device or socket"
                    }
                )));
            }
        }
    }
    Ok(())
}

/// A file as the file system names it: canonical where it exists, else its canonical parent
/// joined with its name (an output not yet written), else as given.
fn file_identity(p: &std::path::Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match (std::fs::canonicalize(&parent), p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_path_buf(),
    }
}

/// Refuse (exit 2, before any work) a command whose outputs would overwrite one of its inputs
/// or each other: the sweep of 2026-12-23 found `calibrate m.csv --out m.csv` replacing the
/// markers with the calibration, and `tune --out F --report F` losing the tuned scenario.
/// Each entry is the option's name and its path.
pub(crate) fn distinct_files(
    inputs: &[(&str, Option<&std::path::Path>)],
    outputs: &[(&str, Option<&std::path::Path>)],
) -> Result<(), Failure> {
    let ids = |v: &[(&str, Option<&std::path::Path>)]| -> Vec<(String, PathBuf, PathBuf)> {
        v.iter()
            .filter_map(|(name, p)| {
                p.map(|p| (name.to_string(), p.to_path_buf(), file_identity(p)))
            })
            .collect()
    };
    let (ins, outs) = (ids(inputs), ids(outputs));
    for (k, (oname, opath, oid)) in outs.iter().enumerate() {
        let clash = ins
            .iter()
            .chain(outs[..k].iter())
            .find(|(_, _, id)| id == oid);
        if let Some((name, path, _)) = clash {
            return Err(bad_input(anyhow::anyhow!(
                "{oname} {}: the same file as {name} {}; it would be overwritten (give another name)",
                opath.display(),
                path.display()
            )));
        }
    }
    Ok(())
}

/// An output file given as an option (`tune --out`, `--report`, `generate-trial --markers`):
/// checked before any work instead of after a whole tune. A directory in its place, a parent
/// that does not exist or is no directory are wrong arguments (exit 2); a parent that cannot be
/// reached otherwise (permissions) is the same runtime failure (exit 1, with the OS reason) as
/// a write that fails.
pub(crate) fn check_out_file(option: &str, path: Option<&std::path::Path>) -> Result<(), Failure> {
    let Some(path) = path else { return Ok(()) };
    if path.is_dir() {
        return Err(bad_input(anyhow::anyhow!(
            "{option} {}: is a directory (give a file name)",
            path.display()
        )));
    }
    // Every output is renamed into place (output/atomic.rs), so a device or FIFO there
    // (`--out /dev/null`) would be replaced by a regular file: as root, /dev/null itself.
    if let Ok(m) = std::fs::metadata(path) {
        if !m.is_file() {
            return Err(bad_input(anyhow::anyhow!(
                "{option} {}: is not a regular file (a device, FIFO or socket), which the \
                 output, written under a temporary name and renamed, would replace (give a \
                 file name; calibrate and fit-stiffness write to stdout without --out)",
                path.display()
            )));
        }
    }
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => match std::fs::metadata(d) {
            Ok(m) if m.is_dir() => Ok(()),
            Ok(_) => Err(bad_input(anyhow::anyhow!(
                "{option} {}: {} is not a directory",
                path.display(),
                d.display()
            ))),
            // A path naming no directory is a wrong argument, like a missing input file; other
            // failures (permissions, a dead mount) are the system's, with its reason.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(bad_input(anyhow::anyhow!(
                "{option} {}: directory {} does not exist",
                path.display(),
                d.display()
            ))),
            Err(e) => Err(runtime(anyhow::Error::new(e).context(format!(
                "{option} {}: cannot write into {}",
                path.display(),
                d.display()
            )))),
        },
        _ => Ok(()),
    }
}

fn manpage(out: Option<PathBuf>) -> Result<(), Failure> {
    use clap::CommandFactory;
    let render = |cmd: clap::Command| -> Vec<u8> {
        let mut buf = Vec::new();
        clap_mangen::Man::new(cmd)
            .render(&mut buf)
            .expect("rendering into memory");
        buf
    };
    let mut cmd = Cli::command().disable_help_subcommand(true);
    cmd.build();
    let Some(dir) = out else {
        use std::io::Write;
        return std::io::stdout()
            .write_all(&render(cmd))
            .context("writing the manual page to stdout")
            .map_err(runtime);
    };
    check_out_dir(&dir)?;
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("creating {}", dir.display()))
        .map_err(runtime)?;
    // One page per command, named as clap_mangen names them (reach.1, reach-simulate.1, ...).
    fn pages(cmd: &clap::Command, out: &mut Vec<clap::Command>) {
        for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
            pages(sub, out);
        }
        out.push(cmd.clone());
    }
    let mut all = Vec::new();
    pages(&cmd, &mut all);
    let named: Vec<(PathBuf, clap::Command)> = all
        .into_iter()
        .map(|page| {
            (
                dir.join(clap_mangen::Man::new(page.clone()).get_filename()),
                page,
            )
        })
        .collect();
    // A directory or FIFO under one page's name failed after the pages before it were written.
    let paths: Vec<PathBuf> = named.iter().map(|(p, _)| p.clone()).collect();
    check_run_files(&dir, &paths)?;
    for (path, page) in named {
        reach_cli::output::write_atomic(path, &render(page)).map_err(runtime)?;
    }
    Ok(())
}

fn load_scenario(config: &Option<PathBuf>) -> Result<Scenario, Failure> {
    match config {
        Some(p) => Scenario::from_path(p).map_err(bad_input),
        None => Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>").map_err(bad_input),
    }
}

fn simulate(
    config: Option<PathBuf>,
    out: PathBuf,
    plot: bool,
    truth_only: bool,
    duration: Option<f64>,
    seed: Option<u64>,
    quiet: bool,
) -> Result<(), Failure> {
    check_out_dir(&out)?;
    let run_files = report::RUN_FILES.map(|name| out.join(name));
    check_run_files(&out, &run_files)?;
    let outputs: Vec<(&str, Option<&std::path::Path>)> = run_files
        .iter()
        .map(|p| ("the output", Some(p.as_path())))
        .collect();
    distinct_files(&[("--config", config.as_deref())], &outputs)?;
    let mut sc = load_scenario(&config)?;
    if let Some(d) = duration {
        if let Some(e) = reach_cli::scenario::duration_override_problem(&sc, d) {
            return Err(bad_input(anyhow::anyhow!(e)));
        }
        sc.duration = d;
    }
    if let Some(s) = seed {
        sc.seed = s;
    }
    if !truth_only && let Some(w) = sc.imu_resolution_warning() {
        eprintln!("{w}");
    }
    // An event after the run's end never happens; say so rather than rate a run that never saw
    // its failure (with or without --quiet: it changes what the run means).
    for w in sc.late_health_warnings() {
        eprintln!("{w}");
    }
    let bar = Progress::new(
        if truth_only {
            "simulating"
        } else {
            "filtering"
        },
        "steps",
        sc.n_steps() as u64,
        !quiet,
    );
    let tick = |k: u64| bar.set(k);
    let opts = RunOptions {
        truth_only,
        progress: Some(&tick),
    };
    let rec = run::run(&sc, &opts)
        .with_context(|| format!("running scenario {}", sc.source))
        .map_err(runtime)?;
    bar.finish();
    let outputs = Outputs::from_scenario(&sc, plot);
    report::write_all(&out, &sc, &rec, outputs, serde_json::json!({}))
        .with_context(|| format!("writing outputs to {}", out.display()))
        .map_err(runtime)?;
    for w in report::filter_warnings(&sc.source, rec.counters.as_ref()) {
        eprintln!("{w}");
    }
    // A sensor that never sampled (`rate = 1e-300`: one sample per 1e300 s) ran silently in
    // the sweep of 2026-12-24; with or without --quiet, as the event warning above.
    if let Some(w) = report::unsampled_warning(&sc, &rec) {
        eprintln!("{w}");
    }
    if !quiet {
        match &rec.metrics {
            Some(m) => {
                let rise = m
                    .rise_time_s
                    .map_or("never".to_string(), |r| format!("{r:.2} s"));
                eprintln!(
                    "{}: rating {}, rise time {}, RMS {:.4}, consistency {:.0} %, {:.0}x real time -> {}",
                    sc.name,
                    m.rating,
                    rise,
                    m.rms,
                    100.0 * m.consistency_fraction,
                    m.rtf,
                    out.display()
                );
                let truth: Vec<f64> = m.actuators.iter().map(|a| a.true_health_final).collect();
                for l in reach_cli::report::final_health_lines(
                    rec.estimate.last(),
                    Some(("true", &truth)),
                ) {
                    eprintln!("{l}");
                }
            }
            None => eprintln!(
                "{}: simulated {} s ({} sub-steps per step) in {:.3} s -> {}",
                sc.name,
                sc.duration,
                rec.truth_substeps,
                rec.wall_time.as_secs_f64(),
                out.display()
            ),
        }
    }
    Ok(())
}

fn study_cmd(which: StudyCommand) -> Result<(), Failure> {
    let (kinds, args) = match which {
        StudyCommand::Merge { out, dirs } => {
            check_out_dir(&out)?;
            let r = study::merge(&out, &dirs).map_err(|e| match e {
                study::StudyError::Invalid { .. }
                | study::StudyError::Usage(_)
                | study::StudyError::Config { .. } => bad_input(e),
                _ => runtime(e),
            })?;
            if r.finalized {
                eprintln!("merged {} runs into {}", r.planned, out.display());
            } else {
                eprintln!(
                    "merged {} of {} runs into {}; the study is incomplete (run the missing shards, then merge again)",
                    r.skipped,
                    r.planned,
                    out.display()
                );
            }
            return Ok(());
        }
        StudyCommand::Sensors(a) => (vec![StudyKind::Sensors], a),
        StudyCommand::Gaits(a) => (vec![StudyKind::Gaits], a),
        StudyCommand::Consistency(a) => (vec![StudyKind::Consistency], a),
        StudyCommand::Placement { sensor, args } => {
            let kinds = match sensor {
                Some(PlacementSensor::Imu) => vec![StudyKind::Placement {
                    sensor: assrsim::SensorKind::Imu,
                }],
                Some(PlacementSensor::Bend) => vec![StudyKind::Placement {
                    sensor: assrsim::SensorKind::Bend,
                }],
                None => vec![
                    StudyKind::Placement {
                        sensor: assrsim::SensorKind::Imu,
                    },
                    StudyKind::Placement {
                        sensor: assrsim::SensorKind::Bend,
                    },
                ],
            };
            (kinds, args)
        }
    };
    check_out_dir(&args.out)?;
    check_not_a_study_dir(&args.out, &kinds)?;
    let mut base = load_scenario(&args.config)?;
    if let Some(k) = args.filter_elements {
        if k == 0 {
            return Err(bad_input(anyhow::anyhow!(
                "--filter-elements: must be at least 1"
            )));
        }
        base.filter_design = base.filter_design.clone().with_elements_per_segment(k);
        base.filter_resolution_default = false;
        base.refresh_filter_damping();
        base.estimator_config()
            .validate()
            .map_err(|e| bad_input(anyhow::anyhow!("--filter-elements {k}: {}", e.message)))?;
    }
    if let Some(d) = args.duration {
        // NaN and at most a step here; an infinity is left to the common bound below, which
        // names it (refused here, `--duration inf` "must be longer than the step", which it is).
        if d.is_nan() || d <= base.dt {
            return Err(bad_input(anyhow::anyhow!(
                "--duration: must be longer than the step ({} s), got {}",
                reach::error::Num(base.dt),
                reach::error::Num(d)
            )));
        }
        if let Some(e) = reach_cli::scenario::duration_override_problem(&base, d) {
            return Err(bad_input(anyhow::anyhow!(e)));
        }
        base.duration = d;
    }
    // As `simulate` warns of an event after the end: every run would be rated on a failure it
    // never saw (with or without --quiet: it changes what the study means).
    let fail = study::failure_time(&base);
    if fail >= base.duration {
        eprintln!(
            "warning: {}: every run's failure (at t = {} s: the first [[health]] event, else 1 s) is at or after the run's end ({} s, run.duration or --duration): it never happens, so no run can find it",
            base.source,
            reach::error::Num(fail),
            reach::error::Num(base.duration)
        );
    }
    // Each run fails one actuator, to 0 at once at `fail`: a base scenario's other events, or
    // its event's value and ramp, ran unused without a word.
    let events = &base.health.events;
    if events.len() > 1
        || events
            .first()
            .is_some_and(|e| e.value != 0.0 || e.ramp_s != 0.0)
    {
        // Say what is not used: one event's value or ramp, or the events after the first.
        let unused = match events.len() {
            1 => "its one event's value and ramp are not used".to_string(),
            n => format!(
                "its other {} event{} and the first one's value and ramp are not used",
                n - 1,
                if n == 2 { "" } else { "s" }
            ),
        };
        eprintln!(
            "warning: {}: a study fails one actuator per run, to health 0 at once at t = {} s \
             (the first [[health]] event's time); of the base scenario's [[health]], {unused}",
            base.source,
            reach::error::Num(fail),
        );
    }
    if args.jobs == Some(0) {
        return Err(bad_input(anyhow::anyhow!(
            "--jobs: must be at least 1 (leave it out for one run per core), got 0"
        )));
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    for kind in kinds {
        let dir = args.out.join(kind.name());
        // The number of runs is known once the study has made its plan.
        let bar = Progress::new(&kind.name(), "runs", 0, !args.quiet);
        let tick = |done: u64, total: u64| bar.set_of(done, total);
        let opts = StudyOptions {
            jobs,
            shard: args.shard,
            progress: Some(&tick),
            warn: Some(&|w: &str| eprintln!("{w}")),
        };
        let r = study::run_study(kind, &base, &dir, opts).map_err(|e| match e {
            study::StudyError::Usage(_)
            | study::StudyError::Invalid { .. }
            | study::StudyError::Config { .. } => bad_input(e),
            // The bound's settings come from the scenario and --duration (a run too short for
            // the bound's window): the input's fault, not the machine's.
            study::StudyError::Bound(reach::observability::ObservabilityError::Config {
                ..
            }) => bad_input(anyhow::Error::new(e).context(
                "the run length (--duration or run.duration) must reach past the bound's window",
            )),
            _ => runtime(e),
        })?;
        bar.finish();
        if !args.quiet {
            eprintln!(
                "{}: {} runs planned, {} run now, {} already done, {:.1} s{} -> {}",
                kind.name(),
                r.planned,
                r.executed,
                r.skipped,
                r.wall_s,
                if r.finalized {
                    ""
                } else {
                    " (shard: merge to finish)"
                },
                dir.display()
            );
        }
    }
    Ok(())
}

/// `reach study --out OUT` writes into `OUT/<study>/`, while `study merge --out` names the
/// study directory itself. Given a study directory (one holding `study.json`, as a merge or
/// an earlier run leaves it), a resume started a second study inside it, `OUT/<study>/<study>/`,
/// with exit 0, and the study the user meant never got its runs.
fn check_not_a_study_dir(out: &std::path::Path, kinds: &[StudyKind]) -> Result<(), Failure> {
    if !out.join("study.json").exists() {
        return Ok(());
    }
    let names: Vec<String> = kinds.iter().map(|k| k.name()).collect();
    let own = out
        .file_name()
        .and_then(|n| n.to_str())
        .filter(|n| names.iter().any(|k| k == n));
    let hint = match own {
        Some(_) => {
            let parent = out
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(std::path::Path::new("."));
            format!("to resume it, give its parent: --out {}", parent.display())
        }
        None => format!(
            "to resume it, move it to DIR/{} and give --out DIR (`study merge --out` names the \
             study directory itself, a study's --out the directory above it)",
            names[0]
        ),
    };
    Err(bad_input(anyhow::anyhow!(
        "--out {}: is a study directory (it holds study.json), but the study writes into {}: \
         that would start a second study inside this one; {hint}",
        out.display(),
        names
            .iter()
            .map(|n| out.join(n).display().to_string())
            .collect::<Vec<_>>()
            .join(" and ")
    )))
}

fn tune_cmd(
    config: Option<PathBuf>,
    derive: bool,
    blocks: bool,
    tune_r: bool,
    iterations: usize,
    target: Option<f64>,
    out: Option<PathBuf>,
    report_path: Option<PathBuf>,
) -> Result<(), Failure> {
    use reach_cli::tune::{self, TunePoint, format_percent, format_scale};
    if iterations == 0 && !derive {
        return Err(bad_input(anyhow::anyhow!(
            "--iterations: must be at least 1 (0 only with --derive), got 0"
        )));
    }
    if iterations > tune::MAX_ITERATIONS {
        return Err(bad_input(anyhow::anyhow!(
            "--iterations: at most {max}, got {iterations}: each step halves the search \
             interval (8 decades of scale; a --blocks sweep halves its step), so after about 58 \
             steps the next point equals the last to a double's precision and every further \
             step only repeats a point already run (default 8)",
            max = tune::MAX_ITERATIONS
        )));
    }
    // A fraction of at least 0 is reached by every run, so `--target 0` made the exit status
    // say nothing while reading like a real threshold.
    if let Some(t) = target
        && !(t > 0.0 && t <= 1.0)
    {
        return Err(bad_input(anyhow::anyhow!(
            "--target: must lie in (0, 1] (a consistent fraction; 0 is reached by any run), got {}",
            reach::error::Num(t)
        )));
    }
    let sc = load_scenario(&config)?;
    if let Some(w) = sc.imu_resolution_warning() {
        eprintln!("{w}");
    }
    let bar = Progress::new(
        "tuning",
        "evaluations",
        tune::evaluations(iterations, tune_r, derive, blocks),
        true,
    );
    let r = tune::tune(
        &sc,
        derive,
        tune_r,
        blocks,
        iterations,
        target,
        Some(&|k| bar.set(k)),
    )
    .map_err(|e| {
        // A run too short to hold the derivation's window, or the NIS window, is the
        // scenario's fault (exit 2).
        let derive_window = matches!(
            e,
            tune::TuneError::Derive(
                reach::noise::NoiseError::EmptyWindow { .. } | reach::noise::NoiseError::Config(_)
            )
        );
        let input = derive_window || matches!(e, tune::TuneError::TooShort { .. });
        let e = anyhow::Error::new(e).context(format!(
            "tuning scenario {}{}",
            sc.source,
            if derive_window {
                " (run.duration: the run must reach past the window)"
            } else {
                ""
            }
        ));
        if input { bad_input(e) } else { runtime(e) }
    })?;
    bar.finish();
    let mut table = String::new();
    let row = |name: &str, p: &TunePoint| {
        format!(
            "{name:<7} Q x {:<10.4e} blocks {:?} R x {:<10.4e} mean NIS/row {:>7.3}  consistent {:>5.1} %  RMS {:.4}  rise {}  {:?}",
            p.q_scale,
            p.q_blocks.map(format_scale),
            p.r_scale,
            p.mean_nis_per_row,
            100.0 * p.consistency_fraction,
            p.rms,
            p.rise_time_s
                .map_or("never".into(), |r| format!("{r:.2} s")),
            p.rating
        ) + "\n"
    };
    table += &row("before", &r.before);
    if let Some(d) = &r.derived {
        let rows: Vec<String> = d.r_model.iter().map(|v| format!("{v:.3e}")).collect();
        table += &(format!(
            "derived over [{}, {}] s ({} samples): Q sds position {:.3e} m, angle {:.3e} rad, \
             rate {:.3e} m/s, angular rate {:.3e} rad/s per step; R model error per row [{}]",
            d.window_s[0],
            d.window_s[1],
            d.samples,
            d.q_position_sd,
            d.q_angle_sd,
            d.q_rate_sd,
            d.q_angular_rate_sd,
            rows.join(", ")
        ) + "\n");
        table += &row("derived", &r.tried[0]);
    }
    table += &row("after", &r.after);
    table += &format!(
        "target consistent fraction {} %\n",
        format_percent(r.target_fraction)
    );
    to_stdout("the tune table", &table)?;
    if let Some(path) = &out {
        let text = tune::tuned_toml(&sc, &r)
            .with_context(|| format!("writing the tuned scenario {}", path.display()))
            .map_err(runtime)?;
        reach_cli::output::write_atomic(path, text.as_bytes()).map_err(runtime)?;
    }
    if let Some(path) = &report_path {
        let text = serde_json::to_string_pretty(&r).expect("serialisable");
        reach_cli::output::write_atomic(path, format!("{text}\n").as_bytes()).map_err(runtime)?;
    }
    if !r.target_reached {
        let kept = match (&out, &report_path) {
            (Some(o), _) => format!("written to {} as the best found", o.display()),
            (None, Some(j)) => format!("reported in {} as the best found", j.display()),
            (None, None) => "give --out to keep the best found".into(),
        };
        return Err(runtime(anyhow::anyhow!(
            "tune: the consistency target {} % was not reached: best {} % at Q x {}, R x {} ({kept})",
            format_percent(r.target_fraction),
            format_percent(r.after.consistency_fraction),
            format_scale(r.after.q_scale),
            format_scale(r.after.r_scale),
        )));
    }
    Ok(())
}

fn stream_cmd(
    lab: LabArgs,
    json: bool,
    drop_late: bool,
    out: Option<PathBuf>,
    quiet: bool,
) -> Result<(), Failure> {
    use reach_cli::stream::{self, StreamError, StreamOptions};
    if let Some(dir) = &out {
        check_out_dir(dir)?;
        check_run_files(dir, &[dir.join("summary.json")])?;
    }
    let sc = lab
        .config
        .as_deref()
        .map(Scenario::from_path)
        .transpose()
        .map_err(bad_input)?;
    let mut options = lab_cmd::lab_options(&lab)?;
    let stdout = std::io::stdout().lock();
    let stderr = std::io::stderr();
    let opts = StreamOptions {
        json,
        drop_late,
        quiet_rows: quiet,
        strict: lab.strict,
    };
    // An MCAP file on stdin (REACH recording or ROS 2 bag, any sensors) becomes table rows.
    let (input, sc, from_mcap) = reach_cli::samples::stream_input(
        std::io::BufReader::new(std::io::stdin()),
        sc,
        options.calibration.as_ref(),
    )
    .map_err(|m| bad_input(anyhow::anyhow!(m)))?;
    if from_mcap {
        // Its rows are angles already, calibrated on the way where the bag held raw outputs.
        options.calibration = None;
    }
    if let Some(w) = sc.as_ref().and_then(Scenario::imu_resolution_warning) {
        eprintln!("{w}");
    }
    let report = stream::run_stream(
        sc.as_ref(),
        &options,
        input,
        "<stdin>",
        stdout,
        stderr,
        opts,
    )
    .map_err(|e| match e {
        StreamError::Header { .. }
        | StreamError::Scenario(_)
        | StreamError::Period(_)
        | StreamError::Gap(_)
        | StreamError::Restarted(_) => bad_input(e),
        _ => runtime(e),
    })?;
    eprintln!("{}", stream::describe(&report));
    for w in reach_cli::report::filter_warnings("<stdin>", report.counters.as_ref()) {
        eprintln!("{w}");
    }
    // A header and not one row: nothing was estimated, and the latencies above are no
    // measurement (they were reported as 0 ms, with a summary.json of them, exit 0).
    if report.estimates == 0 && report.bad_rows == 0 {
        return Err(bad_input(anyhow::anyhow!(
            "<stdin>: the input ended after its header, before the first row: nothing was \
             estimated (nothing written with --out)"
        )));
    }
    // Rows came and none was usable: the input was wrong throughout, not a run that went well.
    if report.estimates == 0 && report.bad_rows > 0 {
        let first = report
            .bad_row_list
            .first()
            .map(|b| format!(" (the first: line {}: {})", b.line, b.describe()))
            .unwrap_or_default();
        return Err(bad_input(anyhow::anyhow!(
            "<stdin>: no row was accepted: {} bad rows{first}",
            report.bad_rows
        )));
    }
    // Rows came and not one held a sample: the filter only predicted throughout (a sensor that
    // never reported, or a table of other sensors' columns), which is no estimate.
    if report.estimates > 0
        && report
            .counters
            .as_ref()
            .is_some_and(|c| c.updates == 0 && c.skipped_steps == 0)
    {
        // One row estimated and no update: normally the row at the estimator's start time,
        // which takes the initial estimate and no update whatever it holds. A one-row log, or
        // one whose other rows were all bad, was said to have "every sensor cell empty" though
        // its row had samples.
        if report.estimates == 1 {
            let bad = report
                .bad_row_list
                .first()
                .map(|b| {
                    format!(
                        ", the other {} bad (the first: line {}: {})",
                        report.bad_rows,
                        b.line,
                        b.describe()
                    )
                })
                .unwrap_or_default();
            return Err(bad_input(anyhow::anyhow!(
                "<stdin>: only one row was estimated{bad}, and it made no measurement update \
                 (a row at the estimator's start time takes the initial estimate without one; \
                 a row with every sensor cell empty has none): nothing was estimated from the \
                 log (nothing written with --out)"
            )));
        }
        return Err(bad_input(anyhow::anyhow!(
            "<stdin>: no row held a sample: every sensor cell of all {} rows was empty, so the \
             filter only predicted (nothing written with --out)",
            report.estimates
        )));
    }
    if let (Some(dir), Some(sc)) = (out, &report.scenario) {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating {}", dir.display()))
            .map_err(runtime)?;
        report::write_summary(&dir, &stream::summary_json(sc, &report))
            .with_context(|| format!("writing {}", dir.join("summary.json").display()))
            .map_err(runtime)?;
    }
    Ok(())
}

/// `S14,S245` -> [[1, 4], [2, 4, 5]]; `all` -> [] (every placement). Each actuator must be
/// one of the fish's `n_actuators`.
fn parse_placements(s: &str, n_actuators: usize) -> Result<Vec<Vec<usize>>, Failure> {
    if s.trim() == "all" {
        return Ok(Vec::new());
    }
    let placements: Vec<Vec<usize>> = s
        .split(',')
        .map(|p| {
            let p = p.trim();
            let digits = p.strip_prefix('S').unwrap_or(p);
            // `S1.2.13`, as a fish of 10 or more actuators labels them (`study::placement_label`).
            // On such a fish a label without dots is one actuator (the table's `S12` is A12
            // alone): read digit by digit, `S12` ran A1 and A2, the placement labelled `S1.2`.
            let dotted = digits.contains('.');
            let large = n_actuators >= 10;
            let numbers: Vec<&str> = if dotted || large {
                digits.split('.').collect()
            } else {
                digits.matches(|_| true).collect()
            };
            if numbers.is_empty()
                || numbers
                    .iter()
                    .any(|d| d.is_empty() || !d.chars().all(|c| c.is_ascii_digit()))
            {
                return Err(bad_input(anyhow::anyhow!(
                    "--placements: {p:?} is not a placement like S245 (actuator digits) or S1.2.13"
                )));
            }
            let Ok(acts) = numbers
                .iter()
                .map(|d| d.parse::<usize>())
                .collect::<Result<Vec<usize>, _>>()
            else {
                return Err(bad_input(anyhow::anyhow!(
                    "--placements: {p:?} names an actuator beyond any fish"
                )));
            };
            if let Some(a) = acts.iter().find(|&&a| a == 0 || a > n_actuators) {
                let hint = if large && !dotted && digits.len() > 1 {
                    " (on a fish of 10 or more actuators the numbers are separated, as the \
                     table labels them: S1.2.13; run together they are one actuator)"
                } else {
                    ""
                };
                return Err(bad_input(anyhow::anyhow!(
                    "--placements: {p:?} names A{a}, not one of this fish's actuators A1..A{n_actuators}{hint}"
                )));
            }
            // One sensor per actuator, as a scenario's `actuators` list is checked: S11 would
            // count one sensor's information twice.
            if let Some(a) = acts
                .iter()
                .enumerate()
                .find_map(|(i, a)| acts[..i].contains(a).then_some(a))
            {
                return Err(bad_input(anyhow::anyhow!(
                    "--placements: {p:?} lists A{a} twice (one sensor per actuator)"
                )));
            }
            Ok(acts)
        })
        .collect::<Result<_, _>>()?;
    let sorted: Vec<Vec<usize>> = placements
        .iter()
        .map(|p| {
            let mut q = p.clone();
            q.sort_unstable();
            q
        })
        .collect();
    for (j, q) in sorted.iter().enumerate() {
        if sorted[..j].contains(q) {
            return Err(bad_input(anyhow::anyhow!(
                "--placements: {} is given twice",
                reach_cli::study::placement_label(q, n_actuators)
            )));
        }
    }
    Ok(placements)
}

/// `--health 1,0,1,1,1`: one number per actuator (its range is checked by the library, which
/// names the actuator).
fn parse_health(s: &str, n_actuators: usize) -> Result<Vec<f64>, Failure> {
    let values: Vec<f64> = s
        .split(',')
        .enumerate()
        .map(|(i, v)| {
            v.trim().parse::<f64>().map_err(|_| {
                bad_input(anyhow::anyhow!(
                    "--health: value {} ({:?}) is not a number",
                    i + 1,
                    v.trim()
                ))
            })
        })
        .collect::<Result<_, _>>()?;
    if values.len() != n_actuators {
        return Err(bad_input(anyhow::anyhow!(
            "--health: {} values for a fish of {n_actuators} actuators",
            values.len()
        )));
    }
    Ok(values)
}

fn observability_cmd(
    config: Option<PathBuf>,
    sensor: Option<PlacementSensor>,
    placements: &str,
    duration: Option<f64>,
    skip_s: f64,
    delta: f64,
    health: Option<&str>,
    out: Option<PathBuf>,
) -> Result<(), Failure> {
    use reach_cli::observability::{self, ObservabilityOptions};
    if let Some(dir) = &out {
        check_out_dir(dir)?;
        check_run_files(dir, &observability::FILES.map(|f| dir.join(f)))?;
    }
    let sc = load_scenario(&config)?;
    if let Some(d) = duration {
        if let Some(e) = reach_cli::scenario::duration_override_problem(&sc, d) {
            return Err(bad_input(anyhow::anyhow!(e)));
        }
    }
    let kinds = match sensor {
        None => vec![assrsim::SensorKind::Imu, assrsim::SensorKind::Bend],
        Some(PlacementSensor::Imu) => vec![assrsim::SensorKind::Imu],
        Some(PlacementSensor::Bend) => vec![assrsim::SensorKind::Bend],
    };
    let opts = ObservabilityOptions {
        kinds,
        placements: parse_placements(placements, sc.n_actuators())?,
        duration,
        skip_s,
        delta,
        health: health
            .map(|h| parse_health(h, sc.n_actuators()))
            .transpose()?,
    };
    let bar = Progress::new(
        "observability",
        "simulations",
        observability::simulations(&opts, sc.n_actuators()),
        true,
    );
    let rows = observability::analyse(&sc, &opts, Some(&|| bar.inc())).map_err(|e| match e {
        // The library names its settings; here they came from flags, so the flag is named.
        reach::observability::ObservabilityError::Config { field, message } => {
            let flag = match field {
                "skip_s" => "--skip-s",
                "delta" => "--delta",
                "duration" => "--duration (or the scenario's run.duration)",
                "placements" => "--placements",
                "health" => "--health",
                other => other,
            };
            bad_input(anyhow::anyhow!("{flag}: {message}"))
        }
        _ => runtime(e),
    })?;
    bar.finish();
    to_stdout(
        "the ranking",
        &observability::table(&rows, sc.n_actuators()),
    )?;
    if let Some(dir) = out {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating {}", dir.display()))
            .map_err(runtime)?;
        observability::write(&dir, &rows, sc.n_actuators())
            .with_context(|| format!("writing into {}", dir.display()))
            .map_err(runtime)?;
    }
    Ok(())
}

/// Print clap's help, version or usage error, and the status for it. clap's own
/// `Error::exit` drops a failed write: `reach --help > /dev/full` (or into a pipe whose reader
/// has gone) exited 0 with nothing written, where every command's own output exits 1 naming
/// stdout. A usage error keeps its status 2 whether stderr took it or not.
fn clap_exit(e: &clap::Error) -> ExitCode {
    use std::io::Write;
    let code = e.exit_code();
    let written = e.print().and_then(|()| std::io::stdout().flush());
    match written {
        Err(w) if code == 0 => {
            let what = if e.kind() == clap::error::ErrorKind::DisplayVersion {
                "the version"
            } else {
                "the help"
            };
            eprintln!("error: writing {what} to stdout: {w}");
            ExitCode::from(1)
        }
        _ => ExitCode::from(u8::try_from(code).unwrap_or(2)),
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_exit(&e),
    };
    let result = match cli.command {
        Command::Simulate {
            config,
            out,
            plot,
            truth_only,
            duration,
            seed,
            quiet,
        } => simulate(config, out, plot, truth_only, duration, seed, quiet),
        Command::Study { which } => study_cmd(which),
        Command::Tune {
            config,
            derive,
            blocks,
            tune_r,
            iterations,
            target,
            out,
            report,
        } => distinct_files(
            &[("--config", config.as_deref())],
            &[("--out", out.as_deref()), ("--report", report.as_deref())],
        )
        .and_then(|()| check_out_file("--out", out.as_deref()))
        .and_then(|()| check_out_file("--report", report.as_deref()))
        .and_then(|()| {
            tune_cmd(
                config, derive, blocks, tune_r, iterations, target, out, report,
            )
        }),
        Command::Stream {
            lab,
            json,
            drop_late,
            out,
            quiet,
        } => stream_cmd(lab, json, drop_late, out, quiet),
        Command::Observability {
            config,
            sensor,
            placements,
            duration,
            skip_s,
            delta,
            health,
            out,
        } => observability_cmd(
            config,
            sensor,
            &placements,
            duration,
            skip_s,
            delta,
            health.as_deref(),
            out,
        ),
        Command::Scenario {
            what: ScenarioCommand::Default,
        } => to_stdout("the scenario", DEFAULT_SCENARIO),
        Command::Scenario {
            what: ScenarioCommand::Ucsd3,
        } => to_stdout("the scenario", reach_cli::lab::UCSD3_SCENARIO),
        Command::Calibrate { markers, out } => {
            distinct_files(&[("markers", Some(&markers))], &[("--out", out.as_deref())])
                .and_then(|()| check_out_file("--out", out.as_deref()))
                .and_then(|()| lab_cmd::calibrate(markers, out))
        }
        Command::GenerateTrial {
            health,
            seed,
            robot_seed,
            duration,
            delay_s,
            raw_noise,
            config,
            out,
            markers,
        } => {
            // The name generate_trial gives the truth file beside the log.
            let truth = PathBuf::from(format!("{}.truth.toml", out.display()));
            distinct_files(
                &[("--config", config.as_deref())],
                &[
                    ("--out", Some(&out)),
                    ("the truth file", Some(&truth)),
                    ("--markers", markers.as_deref()),
                ],
            )
            .and_then(|()| {
                lab_cmd::generate_trial(
                    health, seed, robot_seed, duration, delay_s, raw_noise, config, out, markers,
                )
            })
        }
        Command::Replay {
            trial,
            lab,
            out,
            plot,
            quiet,
        } => lab_cmd::replay(trial, lab, out, plot, quiet),
        Command::FitStiffness {
            trial,
            config,
            calibration,
            delay_s,
            out,
        } => distinct_files(
            &[
                ("the trial log", Some(&trial)),
                ("--config", config.as_deref()),
                ("--calibration", calibration.as_deref()),
            ],
            &[("--out", out.as_deref())],
        )
        .and_then(|()| check_out_file("--out", out.as_deref()))
        .and_then(|()| lab_cmd::fit_stiffness(trial, config, calibration, delay_s, out)),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            use std::io::Write;
            // Into memory first: the generator panics on a write error (a closed pipe).
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "reach", &mut script);
            std::io::stdout()
                .write_all(&script)
                .context("writing the completion script to stdout")
                .map_err(runtime)
        }
        Command::Manpage { out } => manpage(out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", error_line(&f.error));
            ExitCode::from(f.status)
        }
    }
}
