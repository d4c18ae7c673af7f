//! The progress of the long commands (issue 16): each library call behind a command reports
//! positions 1, 2, ... up to the length its bar is given (so the bar is full exactly when the
//! work ends), and with stderr not a terminal the commands write no bar at all.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

use reach_cli::calibrate::Calibration;
use reach_cli::lab::{self, TrialOptions};
use reach_cli::log_input::LabOptions;
use reach_cli::observability::{self, ObservabilityOptions};
use reach_cli::run::{self, RunOptions};
use reach_cli::samples::SampleLog;
use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};
use reach_cli::{replay, trial, tune};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/trials")
}

/// The positions a progress callback was handed, in order.
#[derive(Default)]
struct Positions(Mutex<Vec<u64>>);

impl Positions {
    fn push(&self, pos: u64) {
        self.0.lock().unwrap().push(pos);
    }
    /// Asserts that the positions were 1, 2, ..., `len`.
    fn assert_counted_to(&self, len: u64, what: &str) {
        let got = self.0.lock().unwrap();
        let want: Vec<u64> = (1..=len).collect();
        assert!(
            *got == want,
            "{what}: positions {:?} .. {:?} ({} of them), want 1 ..= {len}",
            got.first(),
            got.last(),
            got.len()
        );
    }
}

fn short_default(duration: f64) -> Scenario {
    let text = DEFAULT_SCENARIO.replace("duration = 10.0", &format!("duration = {duration:?}"));
    assert_ne!(text, DEFAULT_SCENARIO);
    Scenario::from_toml(&text, "short default").unwrap()
}

#[test]
fn simulate_counts_its_steps() {
    let sc = short_default(1.0);
    let seen = Positions::default();
    let tick = |k: u64| seen.push(k);
    let opts = RunOptions {
        truth_only: false,
        progress: Some(&tick),
    };
    run::run(&sc, &opts).unwrap();
    seen.assert_counted_to(sc.n_steps() as u64, "simulate");
}

#[test]
fn tune_counts_its_evaluations() {
    let sc = short_default(1.0);
    for tune_r in [false, true] {
        let seen = Positions::default();
        tune::tune(&sc, false, tune_r, false, 2, None, Some(&|k| seen.push(k))).unwrap();
        seen.assert_counted_to(tune::evaluations(2, tune_r, false, false), "tune");
    }
    assert_eq!(tune::evaluations(2, false, false, false), 3);
    assert_eq!(tune::evaluations(12, true, false, false), 25);
    // The block search stops a block after its first gain, so its length is a maximum: one
    // sweep tries each of the 4 blocks at least once and at most twice.
    let seen = Positions::default();
    tune::tune(&sc, false, false, true, 1, None, Some(&|k| seen.push(k))).unwrap();
    let got = seen.0.lock().unwrap().clone();
    let max = tune::evaluations(1, false, false, true);
    assert_eq!(max, 9);
    assert!(
        got.len() >= 5 && got.len() as u64 <= max && got.iter().copied().eq(1..=got.len() as u64),
        "block search positions {got:?}, at most {max}"
    );
}

#[test]
fn observability_counts_its_simulations() {
    let sc = short_default(2.0);
    let opts = ObservabilityOptions {
        kinds: vec![assrsim::SensorKind::Bend, assrsim::SensorKind::Imu],
        placements: vec![vec![1], vec![2, 3]],
        duration: Some(2.0),
        skip_s: 1.0,
        ..Default::default()
    };
    let count = std::sync::atomic::AtomicU64::new(0);
    let rows = observability::analyse(
        &sc,
        &opts,
        Some(&|| {
            count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }),
    )
    .unwrap();
    assert_eq!(rows.len(), 4);
    let n = sc.n_actuators();
    assert_eq!(observability::simulations(&opts, n), (2 * 2 * n) as u64);
    assert_eq!(count.into_inner(), observability::simulations(&opts, n));
}

#[test]
fn generate_trial_and_replay_count_frames_and_samples() {
    let sc = lab::ucsd3_scenario();
    let seen = Positions::default();
    let g = lab::generate_trial(
        &sc,
        &TrialOptions {
            health: vec![1.0, 0.5, 1.0],
            seed: 2,
            robot_seed: 0,
            duration: 3.0,
            delay_s: 0.1,
            raw_noise_v: 0.01,
            marker_noise_m: lab::DEFAULT_MARKER_NOISE_M,
        },
        Some(&|k| seen.push(k)),
    )
    .unwrap();
    let frames = lab::trial_frames(3.0, sc.dt);
    seen.assert_counted_to(frames, "generate-trial");
    // One log row per frame, after the header.
    assert_eq!(g.log.lines().count() as u64, frames + 1);

    let log = trial::read_trial(&fixtures().join("T3.csv"), false).unwrap();
    let cal = Calibration::from_path(&fixtures().join("calibration.toml")).unwrap();
    let samples = SampleLog::from_trial(&sc, &log, Some(&cal)).unwrap();
    let opts = LabOptions {
        calibration: Some(cal),
        ..LabOptions::default()
    };
    let seen = Positions::default();
    replay::replay_samples_with_progress(&sc, &samples, &opts, Some(&|k| seen.push(k))).unwrap();
    seen.assert_counted_to(samples.len() as u64, "replay");
}

#[test]
fn fit_stiffness_counts_to_its_most_evaluations() {
    let sc = lab::ucsd3_scenario();
    let log = trial::read_trial(&fixtures().join("T1.csv"), false).unwrap();
    let opts = LabOptions {
        calibration: Some(Calibration::from_path(&fixtures().join("calibration.toml")).unwrap()),
        ..LabOptions::default()
    };
    let z = replay::angles(&sc, &log, &opts).unwrap();
    let fi = lab::fit_inputs(&sc, &log, 0.1);
    // The counting does not depend on the log's length, so the fit sees the first 3 s of its
    // window only (lab.rs's test fits the whole log).
    let n =
        fi.t.iter()
            .position(|&t| t > fi.t_start + 3.0)
            .unwrap_or(fi.t.len());
    let seen: Mutex<Vec<(u64, u64)>> = Mutex::default();
    let tick = |done: u64, total: u64| seen.lock().unwrap().push((done, total));
    let fit = lab::fit_stiffness(
        &sc,
        &fi.health,
        &fi.t[..n],
        &z[..n],
        log.period(),
        fi.t_start,
        Some(&tick),
    )
    .unwrap();
    let seen = seen.into_inner().unwrap();
    let total = lab::fit_evaluations(3);
    // 1 nominal, 2 sweeps x 3 actuators x 13 grid points, 12 x (3 + 1) Levenberg-Marquardt.
    assert_eq!(total, 1 + 78 + 48);
    assert!(seen.iter().all(|&(_, t)| t == total), "{seen:?}");
    let mut done: Vec<u64> = seen.iter().map(|&(d, _)| d).collect();
    // The bar is full at the end, however early the iterations stopped ...
    assert_eq!(done.last(), Some(&total));
    if done.len() as u64 != total {
        done.pop();
    }
    // ... and before that it counted every simulation (and skipped grid point) by one: the
    // whole grid search, then n + 1 per iteration (the Jacobian and the candidate step).
    let k = done.len() as u64;
    assert!(done == (1..=k).collect::<Vec<u64>>(), "{done:?}");
    assert_eq!(k, 1 + 78 + 4 * fit.iterations as u64);
}

/// Runs `reach` with stderr piped and returns its stderr.
fn stderr_of(args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_reach"))
        .args(args)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(out.status.success(), "{args:?}: {err}");
    err
}

#[test]
fn without_a_terminal_no_bar_is_written() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("progress-pipe");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("T.csv");
    let f = fixtures();
    let generated = stderr_of(&[
        "generate-trial".as_ref(),
        "--health".as_ref(),
        "1,1,1".as_ref(),
        "--duration".as_ref(),
        "3".as_ref(),
        "--out".as_ref(),
        log.as_os_str(),
    ]);
    let replayed = stderr_of(&[
        "replay".as_ref(),
        f.join("T3.csv").as_os_str(),
        "--calibration".as_ref(),
        f.join("calibration.toml").as_os_str(),
        "--delay-s".as_ref(),
        "0.1".as_ref(),
        "--out".as_ref(),
        dir.join("out").as_os_str(),
    ]);
    for (what, err) in [("generate-trial", generated), ("replay", replayed)] {
        // Only the commands' own report lines: a bar is drawn with carriage returns and
        // escape sequences (cursor moves, line clears), and its unit would show.
        assert!(
            !err.contains('\r') && !err.contains('\u{1b}'),
            "{what}: {err:?}"
        );
        assert!(
            !err.contains(" frames (") && !err.contains(" samples ("),
            "{what}: {err:?}"
        );
    }
}
