//! The command line as clap parses it: the commands, their options and their help texts.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use reach_cli::study::Shard;

/// REACH: real-time estimator of actuator control and health for soft swimming robots.
#[derive(Debug, Parser)]
#[command(name = "reach", version = reach_cli::BUILD, about, long_about = None)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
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
        /// Also write timing.json: wall time, filter time, real-time factor and the filter's
        /// per-stage budget, the only figures that differ between two runs of the same scenario
        /// and seed (so that no other file holds them).
        #[arg(long)]
        timing: bool,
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
    /// Each study writes into OUT/<study>/ (runs.csv, summary.md, SVG figures, and timing.md
    /// with --timing); per-run results under runs/ make an interrupted study resume where it
    /// stopped.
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
        /// Also write timing.json: wall time, filter time, real-time factor and the filter's
        /// per-stage budget, the only figures that differ between two runs of the same scenario
        /// and seed (so that no other file holds them).
        #[arg(long)]
        timing: bool,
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
pub(crate) enum ScenarioCommand {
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
pub(crate) struct StudyArgs {
    /// Base scenario (fish, duration, filter settings, seed, failure time); default: embedded.
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Parallel runs, at least 1 (default: all cores; never more than the runs to do).
    #[arg(long)]
    pub(crate) jobs: Option<usize>,
    /// Run only every N-th run, starting at the I-th (1-based): I/N.
    #[arg(long)]
    pub(crate) shard: Option<Shard>,
    /// Parent directory; the study writes into OUT/<study>/.
    #[arg(long, default_value = "study")]
    pub(crate) out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub(crate) quiet: bool,
    /// Filter-model elements per segment for every run (default: the scenario's).
    #[arg(long)]
    pub(crate) filter_elements: Option<usize>,
    /// Run length of every run, overriding the scenario's. Units: s.
    #[arg(long)]
    pub(crate) duration: Option<f64>,
    /// Also keep each run's real-time factor (runs/<id>.timing.csv) and write timing.md, the
    /// only files that differ between two studies of the same scenario and seed.
    #[arg(long)]
    pub(crate) timing: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub(crate) enum PlacementSensor {
    Imu,
    Bend,
}

#[derive(Debug, Subcommand)]
pub(crate) enum StudyCommand {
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
