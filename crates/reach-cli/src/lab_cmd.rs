//! The laboratory subcommands: calibrate, generate-trial, replay, fit-stiffness.

use std::path::{Path, PathBuf};

use anyhow::Context;
use reach_cli::calibrate::{self, Calibration};
use reach_cli::lab::{self, FitInputs, Stiffness, TrialOptions};
use reach_cli::log_input::LabOptions;
use reach_cli::output::write_atomic;
use reach_cli::progress::Progress;
use reach_cli::replay::{self, ReplayError};
use reach_cli::report::{self, Outputs};
use reach_cli::scenario::Scenario;
use reach_cli::terminal::Shown;
use reach_cli::trial;

use crate::{Failure, LabArgs, bad_input, check_out_dir, runtime};

fn load(config: &Option<PathBuf>) -> Result<Scenario, Failure> {
    match config {
        Some(p) => Scenario::from_path(p).map_err(bad_input),
        None => Scenario::from_toml(lab::UCSD3_SCENARIO, "<embedded ucsd-3>").map_err(bad_input),
    }
}

fn write(path: &Path, text: &str) -> Result<(), Failure> {
    write_atomic(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
        .map_err(runtime)
}

/// Write every `(path, text)` or, on failure, none, and leave the files they would replace as
/// they were (one [`reach_cli::output::FileSet`]).
fn write_all_or_none(files: &[(&Path, &str)]) -> Result<(), Failure> {
    let set = reach_cli::output::FileSet::begin();
    for (path, text) in files {
        write(path, text)?;
    }
    set.commit()
        .context("writing the output files (none was written)")
        .map_err(runtime)
}

fn load_calibration(p: &Option<PathBuf>) -> Result<Option<Calibration>, Failure> {
    p.as_deref()
        .map(Calibration::from_path)
        .transpose()
        .map_err(bad_input)
}

pub(crate) fn calibrate(markers: PathBuf, out: Option<PathBuf>) -> Result<(), Failure> {
    let file = markers.display().to_string();
    let bytes = std::fs::read(&markers)
        .with_context(|| format!("{file}: cannot read"))
        .map_err(bad_input)?;
    let text = reach_cli::samples::utf8_text(bytes)
        .map_err(|(line, why)| bad_input(anyhow::anyhow!("{file}: line {line}: {why}")))?;
    let m = calibrate::parse_markers(&text, &file).map_err(bad_input)?;
    let cal = calibrate::calibrate(&m, &file).map_err(bad_input)?;
    eprintln!(
        "{}: {} frames, theta = C1 x^2 + C2 x + C3",
        Shown(&file),
        m.t.len()
    );
    eprintln!(
        "{:>6} {:>14} {:>14} {:>14} {:>14} {:>10}",
        "sensor", "C1", "C2", "C3", "resid RMS rad", "R2"
    );
    for s in &cal.sensor {
        eprintln!(
            "{:>6} {:>14.6e} {:>14.6e} {:>14.6e} {:>14.6e} {:>10.6}",
            format!("A{}", s.actuator),
            s.c1,
            s.c2,
            s.c3,
            s.residual_rms,
            s.r2
        );
    }
    for w in calibrate::fit_warnings(&cal, &file) {
        eprintln!("{w}");
    }
    let toml = cal.to_toml();
    match out {
        Some(p) => write(&p, &toml),
        None => crate::to_stdout("the calibration", &toml),
    }
}

pub(crate) fn generate_trial(
    health: Vec<f64>,
    seed: u64,
    robot_seed: u64,
    duration: Option<f64>,
    delay_s: f64,
    raw_noise: f64,
    config: Option<PathBuf>,
    out: PathBuf,
    markers: Option<PathBuf>,
) -> Result<(), Failure> {
    let sc = load(&config)?;
    let n = sc.n_actuators();
    if health.len() != n {
        return Err(bad_input(anyhow::anyhow!(
            "--health: {} values for a fish with {n} actuators",
            health.len()
        )));
    }
    if let Some((i, h)) = health
        .iter()
        .enumerate()
        .find(|(_, h)| !(h.is_finite() && **h >= 0.0))
    {
        return Err(bad_input(anyhow::anyhow!(
            "--health: value {} (A{}) must be a finite number >= 0",
            reach::error::Num(*h),
            i + 1
        )));
    }
    // As a scenario's [[health]] value: a pump fraction the filter's bounds exclude makes a
    // trial no replay of it can estimate (2 was written and then never reached).
    let [lo, hi] = sc.filter.health_bounds;
    if let Some((i, h)) = health
        .iter()
        .enumerate()
        .find(|(_, h)| !(lo..=hi).contains(*h))
    {
        return Err(bad_input(anyhow::anyhow!(
            "--health: value {} (A{}) lies outside the scenario's filter.health_bounds [{}, {}] ({}), which a replay clips its estimate to",
            reach::error::Num(*h),
            i + 1,
            reach::error::Num(lo),
            reach::error::Num(hi),
            sc.source
        )));
    }
    let duration = duration.unwrap_or(sc.duration);
    for (name, v, strict) in [
        ("--duration", duration, true),
        ("--delay-s", delay_s, false),
    ] {
        if !(v.is_finite() && (v > 0.0 || (!strict && v == 0.0))) {
            return Err(bad_input(anyhow::anyhow!(
                "{name}: must be a {} number, got {}",
                if strict { "positive" } else { "non-negative" },
                reach::error::Num(v)
            )));
        }
    }
    // Only the step bound, not the rest of `duration_override_problem`: a trial shorter than
    // the pump's ramp is a recording cut short, which `replay` takes as it is (a log sets the
    // run's length), so the generator that stands in for the laboratory writes one too.
    reach_cli::scenario::check_duration_override(duration, sc.dt)
        .map_err(|e| bad_input(anyhow::anyhow!(e)))?;
    let frames = lab::trial_frames(duration, sc.dt);
    if frames > lab::MAX_TRIAL_FRAMES {
        return Err(bad_input(anyhow::anyhow!(
            "--duration: a generated trial has at most {:e} frames (its log and markers are \
             built in memory, about 300 bytes a frame, and written all or none), {} s at the \
             scenario's {} s period, got {} s ({frames} frames)",
            lab::MAX_TRIAL_FRAMES as f64,
            reach::error::Num((lab::MAX_TRIAL_FRAMES - 1) as f64 * sc.dt),
            reach::error::Num(sc.dt),
            reach::error::Num(duration)
        )));
    }
    check_delay(delay_s)?;
    let max_noise = lab::MAX_RAW_NOISE_V;
    if !(raw_noise.is_finite() && (0.0..=max_noise).contains(&raw_noise)) {
        return Err(bad_input(anyhow::anyhow!(
            "--raw-noise: must be a standard deviation from 0 to {max_noise} V, got {} (the \
             generated sensors swing about 0.7 V over a gait cycle, so more buries the signal; \
             is it in mV?)",
            reach::error::Num(raw_noise)
        )));
    }
    let truth_path = PathBuf::from(format!("{}.truth.toml", out.display()));
    crate::check_out_file("--out", Some(&out))?;
    crate::check_out_file("--out (its truth sidecar)", Some(&truth_path))?;
    if let Some(m) = &markers {
        crate::check_out_file("--markers", Some(m))?;
    }
    let bar = Progress::new(
        "simulating the trial",
        "frames",
        lab::trial_frames(duration, sc.dt),
        true,
    );
    let g = lab::generate_trial(
        &sc,
        &TrialOptions {
            health,
            seed,
            robot_seed,
            duration,
            delay_s,
            raw_noise_v: raw_noise,
            marker_noise_m: lab::DEFAULT_MARKER_NOISE_M,
        },
        Some(&|k| bar.set(k)),
    )
    .map_err(runtime)?;
    bar.finish();
    let mut files = vec![(out.as_path(), g.log.as_str()), (&truth_path, &g.truth)];
    if let Some(m) = &markers {
        files.push((m, &g.markers));
    }
    write_all_or_none(&files)?;
    eprintln!(
        "{}: {duration} s at {:.3} Hz, stiffness scales {:?} -> {} (truth in {})",
        Shown(&sc.name),
        1.0 / sc.dt,
        g.robot.stiffness,
        Shown(&out.display().to_string()),
        Shown(&truth_path.display().to_string())
    );
    Ok(())
}

/// Read a log; unknown columns are refused with `strict`, else named on stderr.
fn read_log(
    trial: &Path,
    skip: bool,
    strict: bool,
    calibration: Option<&Calibration>,
) -> Result<trial::TrialLog, Failure> {
    let log = trial::read_trial_calibrated(trial, skip, calibration)
        .map_err(|e| match e {
            // fit-stiffness (the only caller without --skip-bad-rows) cannot drop a row.
            trial::TrialError::Row { file, row } if !skip => trial::TrialError::Row {
                file,
                row: row.without_skip_hint(),
            },
            e => e,
        })
        .map_err(bad_input)?;
    if strict {
        log.header
            .check_strict(&log.file)
            .map_err(|m| bad_input(anyhow::anyhow!(m)))?;
    } else if let Some(note) = log.header.unknown_note(&log.file) {
        eprintln!("{note}");
    }
    Ok(log)
}

fn replay_failure(e: ReplayError) -> Failure {
    match e {
        ReplayError::Input(_) => bad_input(e),
        ReplayError::Estimator(_) => runtime(e),
    }
}

/// `--delay-s`: a finite lag from 0 to the estimator's longest gap ([`reach::config::MAX_GAP_S`]),
/// as `reach::EstimatorConfig::validate` has it, but named as the option.
fn check_delay(delay_s: f64) -> Result<(), Failure> {
    let max = reach::config::MAX_GAP_S;
    if !(delay_s.is_finite() && (0.0..=max).contains(&delay_s)) {
        return Err(bad_input(anyhow::anyhow!(
            "--delay-s: must be a number of seconds from 0 to {max} (the longest gap the filter \
             predicts through), got {}",
            reach::error::Num(delay_s)
        )));
    }
    Ok(())
}

/// The lab options of `replay` and `stream`, files read and values checked (exit 2 naming the
/// option or file).
pub(crate) fn lab_options(lab: &LabArgs) -> Result<LabOptions, Failure> {
    if !(1..=reach::config::MAX_STEPS_PER_SAMPLE).contains(&lab.steps_per_sample) {
        return Err(bad_input(anyhow::anyhow!(
            "--steps-per-sample: must be 1 to {}, got {}",
            reach::config::MAX_STEPS_PER_SAMPLE,
            lab.steps_per_sample
        )));
    }
    check_delay(lab.delay_s)?;
    let stiffness = lab
        .stiffness
        .as_deref()
        .map(Stiffness::from_path)
        .transpose()
        .map_err(bad_input)?;
    // Stiffness::from_path has checked every scale (reach::stiffness::scale_problem).
    Ok(LabOptions {
        calibration: load_calibration(&lab.calibration)?,
        stiffness: stiffness.map(|s| s.scale),
        stiffness_source: lab.stiffness.as_ref().map(|p| p.display().to_string()),
        delay_s: lab.delay_s,
        steps_per_sample: lab.steps_per_sample,
        keep_body_covariance: lab.keep_body_covariance,
        no_health_restart: lab.no_health_restart,
    })
}

pub(crate) fn replay(
    trial_path: PathBuf,
    lab: LabArgs,
    out: PathBuf,
    plot: bool,
    timing: bool,
    quiet: bool,
) -> Result<(), Failure> {
    check_out_dir(&out)?;
    let run_files = report::RUN_FILES.map(|name| out.join(name));
    crate::check_run_files(&out, &run_files)?;
    let outputs: Vec<(&str, Option<&std::path::Path>)> = run_files
        .iter()
        .map(|p| ("the output", Some(p.as_path())))
        .collect();
    crate::distinct_files(
        &[
            ("the log", Some(&trial_path)),
            ("--config", lab.config.as_deref()),
            ("--calibration", lab.calibration.as_deref()),
            ("--stiffness", lab.stiffness.as_deref()),
        ],
        &outputs,
    )?;
    let config = lab
        .config
        .as_deref()
        .map(Scenario::from_path)
        .transpose()
        .map_err(bad_input)?;
    let opts = lab_options(&lab)?;
    // CSV trial logs (with the trial checks), CSV measurement tables and MCAP files, read once
    // by the library (reach_cli::samples::open_log), as Python's reach.replay reads them.
    let opened = reach_cli::samples::open_log(
        &trial_path,
        &reach_cli::samples::OpenOptions {
            config: config.as_ref(),
            calibration: opts.calibration.as_ref(),
            calibration_path: lab.calibration.as_deref(),
            skip_bad_rows: lab.skip_bad_rows,
            strict: lab.strict,
        },
    )
    .map_err(|m| bad_input(anyhow::anyhow!(m)))?;
    let (base, log) = (&opened.scenario, &opened.log);
    if let (Some(note), false) = (&opened.scenario_note, quiet) {
        eprintln!("{note}");
    }
    for w in &opened.warnings {
        eprintln!("{w}");
    }
    if let Some(w) = base.imu_resolution_warning() {
        eprintln!("{w}");
    }
    let late = log.t.first().and_then(|&t| {
        reach_cli::log_input::late_start_warning(&log.file, &opts.estimator_config(base), t)
    });
    if let Some(w) = late {
        eprintln!("{w}");
    }
    if let Some(w) = reach_cli::gps_frame::GpsFrameCheck::new(base).of_log(log) {
        eprintln!("{w}");
    }
    let bar = Progress::new(
        &format!("replaying {}", log.file),
        "samples",
        log.len() as u64,
        !quiet,
    );
    let r = replay::replay_samples_with_progress(base, log, &opts, Some(&|k| bar.set(k)))
        .map_err(replay_failure)?;
    bar.finish();
    let rec = &r.record;
    let sc = &r.scenario;
    let outputs = Outputs {
        timing,
        ..Outputs::from_scenario(sc, plot)
    };
    let rtf = sc.duration / rec.filter_time.as_secs_f64().max(1e-12);
    let extra = serde_json::json!({
        "command": "replay",
        "trial": log.file,
        "rows": log.len(),
        "period_s": r.period,
        "delay_s": opts.delay_s,
        "calibration": lab.calibration.as_ref().map(|p| p.display().to_string()),
        "stiffness": lab.stiffness.as_ref().map(|p| p.display().to_string()),
        "stiffness_scale": opts.stiffness,
        "skipped_rows_count": log.skipped.len(),
        "skipped_rows": log.skipped,
        "gap_samples": rec.counters.map_or(0, |c| c.gap_samples),
        "final_estimate": rec.estimate.last().map(|e| e.health.clone()),
        "truth_csv": "not written: a trial log has no truth (health_i columns, when present, are the reference)",
    });
    let io = |e: reach_cli::output::OutputError| {
        runtime(anyhow::Error::new(e).context(format!("writing outputs to {}", out.display())))
    };
    // One set, as simulate writes it: a write that fails part-way leaves the earlier run's
    // files as they were.
    report::write_all(
        &out,
        sc,
        rec,
        outputs,
        extra,
        Some((&log.file, opts.delay_s)),
    )
    .map_err(io)?;
    for w in report::filter_warnings(&log.file, rec.counters.as_ref()) {
        eprintln!("{w}");
    }
    if !quiet {
        eprintln!(
            "{}: {} rows ({} skipped, {} gap samples) at {:.3} Hz, {:.0}x real time -> {}",
            Shown(&log.file),
            log.len(),
            log.skipped.len(),
            rec.counters.map_or(0, |c| c.gap_samples),
            1.0 / r.period,
            rtf,
            Shown(&out.display().to_string())
        );
        let truth = log.health.as_ref().and_then(|h| h.last());
        for l in report::final_health_lines(
            rec.estimate.last(),
            truth.map(|h| ("log health", h.as_slice())),
        ) {
            eprintln!("{l}");
        }
        if let Some(m) = &rec.metrics {
            eprintln!("  rating {}, RMS {:.4}", m.rating, m.rms);
        }
    }
    Ok(())
}

pub(crate) fn fit_stiffness(
    trial_path: PathBuf,
    config: Option<PathBuf>,
    calibration: Option<PathBuf>,
    delay_s: f64,
    out: Option<PathBuf>,
) -> Result<(), Failure> {
    check_delay(delay_s)?;
    let sc = load(&config)?;
    let cal = load_calibration(&calibration)?;
    let log = read_log(&trial_path, false, false, cal.as_ref())?;
    reach_cli::samples::check_calibration_count(&log, cal.as_ref(), calibration.as_deref())
        .map_err(|m| bad_input(anyhow::anyhow!(m)))?;
    if log.header.signal == reach_cli::trial::SignalKind::Bend {
        reach_cli::samples::check_calibration_applies(
            &log.file,
            "its header has bend_i columns (angles, rad), not raw_i",
            cal.as_ref(),
        )
        .map_err(|m| bad_input(anyhow::anyhow!(m)))?;
    }
    if log.header.n != sc.n_actuators() {
        return Err(bad_input(anyhow::anyhow!(
            "{}: {} sensor columns but the fish has {} actuators",
            log.file,
            log.header.n,
            sc.n_actuators()
        )));
    }
    let opts = LabOptions {
        calibration: cal,
        ..LabOptions::default()
    };
    let z = replay::angles(&sc, &log, &opts).map_err(replay_failure)?;
    // A sensor without a single sample was fitted all the same, and refused only after the
    // whole fit (20 s) with an amplitude of NaN.
    let names = reach_cli::samples::measurement_names(&sc);
    if let Some(j) = (0..names.len()).find(|&j| z.iter().all(|r| r[j].is_nan())) {
        // Sensor column i of a log feeds the bend sensor of A i (measurement bend_i).
        let column = match log.header.signal {
            reach_cli::trial::SignalKind::Raw => names[j].replacen("bend_", "raw_", 1),
            _ => names[j].clone(),
        };
        return Err(bad_input(anyhow::anyhow!(
            "{}: column {column} holds no sample in any of the {} rows (every cell empty): \
             there is nothing to fit its actuator's stiffness against (a dead or disconnected \
             sensor?)",
            log.file,
            z.len()
        )));
    }
    lab::check_fit_health(&log).map_err(|m| bad_input(anyhow::anyhow!(m)))?;
    let FitInputs { health, t, t_start } = lab::fit_inputs(&sc, &log, delay_s);
    // The fit compares fundamental amplitudes and phases over whole gait periods after the
    // pump's ramp: a log that ends before one such period holds nothing to fit.
    let period_wave = 2.0 * std::f64::consts::PI / (sc.gait.c_w * sc.gait.omega).abs();
    let last = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if last.is_nan() || last < t_start + period_wave {
        return Err(bad_input(anyhow::anyhow!(
            "{}: the fit needs at least one gait period ({:.3} s) of samples after t = {:.3} s \
             (the gait's ramp and one settling period{}), but the log ends at t = {:.3} s",
            log.file,
            period_wave,
            t_start + delay_s,
            if delay_s > 0.0 {
                format!(", plus --delay-s {delay_s}")
            } else {
                String::new()
            },
            last + delay_s,
        )));
    }
    // Every evaluation simulates the fish from rest at the gait's t = 0 up to the log's end: a
    // log on another clock (t = 1000 s) cost 1000 s of simulation per evaluation (an hour-long
    // fit) and fitted a gait phase it cannot know.
    let first = t.first().copied().unwrap_or(0.0);
    if first > reach::config::MAX_GAP_S {
        return Err(bad_input(anyhow::anyhow!(
            "{}: the log starts at t = {} s, more than {} s after the gait's t = 0; the fit \
             simulates the fish from rest at t = 0, so the log's times must count from the \
             gait's start (subtract its first time if the gait began with the log)",
            log.file,
            reach::error::Num(first + delay_s),
            reach::error::Num(reach::config::MAX_GAP_S),
        )));
    }
    let bar = Progress::new(
        &format!("fitting stiffness scales to {}", log.file),
        "simulations",
        lab::fit_evaluations(sc.n_actuators()),
        true,
    );
    let tick = |done: u64, total: u64| bar.set_of(done, total);
    let fit = lab::fit_stiffness(&sc, &health, &t, &z, log.period(), t_start, Some(&tick))
        .map_err(runtime)?;
    bar.finish();
    eprintln!(
        "{}: health {:?}, {} iterations, residual {:.3e}",
        Shown(&log.file),
        health,
        fit.iterations,
        fit.residual
    );
    for i in 0..fit.scale.len() {
        eprintln!(
            "  A{}: stiffness scale {:.4} (fundamental bend amplitude measured {:.4} rad, fitted {:.4} rad)",
            i + 1,
            fit.scale[i],
            fit.measured_amplitude[i],
            fit.fitted_amplitude[i]
        );
    }
    if let Some(i) = fit.unexplained() {
        return Err(bad_input(anyhow::anyhow!(
            "{}: column {}{} (A{}): its fundamental bend amplitude is {} rad, but the best \
             fit gives {} rad (scale {:.4}), more than a factor {} apart: no stiffness explains \
             it, so nothing is written. A dead or disconnected sensor, a calibration of another \
             sensor, or a log of another fish gives this",
            log.file,
            if log.header.signal == reach_cli::trial::SignalKind::Bend {
                "bend_"
            } else {
                "raw_"
            },
            i + 1,
            i + 1,
            reach::error::Num(fit.measured_amplitude[i]),
            reach::error::Num(fit.fitted_amplitude[i]),
            fit.scale[i],
            lab::FIT_AMPLITUDE_FACTOR,
        )));
    }
    let text = Stiffness {
        scale: fit.scale.clone(),
    }
    .to_toml(&format!(
        "fitted by `reach fit-stiffness` from {} (residual {:.3e})",
        log.file, fit.residual
    ));
    match out {
        Some(p) => write(&p, &text),
        None => crate::to_stdout("the stiffness scales", &text),
    }
}
