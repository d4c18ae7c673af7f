//! The tuned noise presets (`fixtures/scenarios/tuned/`, found by `reach tune --blocks` or
//! `--tune-r` on seed 1, see `docs/results/noise.md`) on a seed the search never saw: the windowed NIS test
//! must pass at least as often as measured there, and the rating must stay.

use std::path::Path;

use reach::metrics::Rating;
use reach_cli::run::{self, RunOptions};
use reach_cli::scenario::Scenario;

/// Held-out seed: the presets were tuned on seed 1 only.
const HELD_OUT_SEED: u64 = 7;

/// The scenarios' own length: 1000 updates, about 20 independent windows of 50. Shorter runs
/// scatter more (bend at 5 s on seed 7: 78 %), and 10 s take a few seconds here.
const DURATION_S: f64 = 10.0;

/// Thresholds just below what seed 7 measured (the runs are deterministic): bend 84.5 %, IMU
/// 66.9 % (with the corrected ends an IMU filter now takes by default; 59.3 % with the lumped
/// ones), GPS 96.9 %. The scenarios' original noise gives bend 84.5 %, IMU 0 %, and an ideal
/// filter's fraction averages 95 % with a 10th percentile of 92 % (crates/reach/tests/noise.rs).
const BEND_MIN: f64 = 0.82;
const IMU_MIN: f64 = 0.65;
const GPS_MIN: f64 = 0.95;

/// The IMU preset with the change detector re-opening health and body, on seed 7: 70.9 % with
/// the corrected ends (70.4 % lumped; the plain preset 66.9 %).
const IMU_CHANGE_BODY_MIN: f64 = 0.69;

/// Run a preset on the held-out seed, with its A1 failure moved to `failed`.
fn run_preset(file: &str, failed: usize) -> reach::metrics::RunMetrics {
    let (path, text) = preset_text(file);
    run_text(&text, &path, failed, HELD_OUT_SEED, None)
}

/// A preset's path and text.
fn preset_text(file: &str) -> (std::path::PathBuf, String) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/scenarios/tuned")
        .join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    (path, text)
}

/// Run a preset's (possibly edited) text on `seed` with its A1 failure moved to `failed`,
/// keeping only the sensors on the actuators `only` (all when None).
fn run_text(
    text: &str,
    path: &Path,
    failed: usize,
    seed: u64,
    only: Option<&[usize]>,
) -> reach::metrics::RunMetrics {
    let file = path.display();
    assert_eq!(
        text.matches("\nactuator = 1\n").count(),
        1,
        "{file}: one failure"
    );
    let text = text.replace("\nactuator = 1\n", &format!("\nactuator = {failed}\n"));
    let mut sc = Scenario::from_toml(&text, &path.display().to_string()).unwrap();
    if let Some(only) = only {
        let keep: Vec<usize> = (0..sc.sensors.len())
            .filter(|&i| sc.sensors[i].actuator.is_some_and(|a| only.contains(&a)))
            .collect();
        let sensors = keep.iter().map(|&i| sc.sensors[i].clone()).collect();
        let r: Vec<Vec<f64>> = keep
            .iter()
            .map(|&i| sc.filter_covariance[i].clone())
            .collect();
        // set_sensors takes R from the sensors; the preset's filter R is set back after it.
        sc.set_sensors(sensors);
        sc.filter_covariance = r;
    }
    sc.seed = seed;
    sc.duration = DURATION_S;
    run::run(&sc, &RunOptions::default())
        .unwrap()
        .metrics
        .unwrap()
}

fn check(file: &str, min_fraction: f64, worst_rating: Rating) {
    let m = run_preset(file, 1);
    println!(
        "{file}: consistent {:.3}, rating {:?}, rise {:?}, rms {:.3}",
        m.consistency_fraction, m.rating, m.rise_time_s, m.rms
    );
    assert!(
        m.consistency_fraction >= min_fraction,
        "{file}: consistent fraction {} < {min_fraction}",
        m.consistency_fraction
    );
    assert!(m.rating <= worst_rating, "{file}: rating {:?}", m.rating);
}

#[test]
fn bend_preset_is_consistent_on_a_held_out_seed() {
    check("bend-linear.toml", BEND_MIN, Rating::Excellent);
}

#[test]
fn imu_preset_is_consistent_on_a_held_out_seed() {
    check("imu-linear.toml", IMU_MIN, Rating::Excellent);
}

#[test]
fn gps_preset_is_consistent_on_a_held_out_seed() {
    // GPS on the head cannot tell which actuator failed (rated poor before and after tuning):
    // only the consistency is at stake.
    check("gps-linear.toml", GPS_MIN, Rating::Poor);
}

#[test]
fn imu_change_body_preset_is_consistent_on_a_held_out_seed() {
    check(
        "imu-linear-change-body.toml",
        IMU_CHANGE_BODY_MIN,
        Rating::Excellent,
    );
}

/// Run a preset with its filter model's ends pinned to `"lumped"`, the default before
/// 2026-12-21: the change detector's tests measure what it does against a filter model whose
/// error is large (with the corrected ends, now an IMU filter's default, the plain preset
/// already gives 55.9 % on the A3 case below and rates S14 excellent on seeds 10-13).
fn run_lumped(
    file: &str,
    failed: usize,
    seed: u64,
    only: Option<&[usize]>,
) -> reach::metrics::RunMetrics {
    let (path, text) = preset_text(file);
    run_text(&with_end_mass(&text, "lumped"), &path, failed, seed, only)
}

/// Two IMUs, at A1 and A4 (the paper's S14), on an A2 failure, lumped ends: on fresh seeds
/// 9-13 the plain preset diverges after it (rated poor on seeds 10-13), while with the
/// detector re-opening health every one of the 25 runs S14 x A1..A5 rates excellent. Seeds 10
/// and 11, both poor plain, are checked here.
#[test]
fn with_the_change_detector_two_imus_follow_an_a2_failure() {
    for seed in [10, 11] {
        let plain = run_lumped("imu-linear.toml", 2, seed, Some(&[1, 4]));
        let change = run_lumped("imu-linear-change.toml", 2, seed, Some(&[1, 4]));
        println!(
            "S14 A2 seed {seed}: plain {:?} rms {:.3}, detector {:?} rms {:.3}",
            plain.rating, plain.rms, change.rating, change.rms
        );
        assert_eq!(change.rating, Rating::Excellent, "seed {seed}");
        assert!(change.rms < plain.rms, "seed {seed}");
    }
}

/// After a mid-body failure (A3), with lumped ends, the plain IMU preset's NIS lies far from
/// its bounds (held-out seeds 4-13: 6-25 % consistent); the same preset with the change detector re-opening health
/// and body gives 37-49 % on the
/// same seeds, all rated excellent. The pass mark, a gain of at least 15 points, is below the
/// smallest gain measured there (seed 12: 17.7).
#[test]
fn the_change_detector_keeps_the_imu_filter_consistent_after_a_mid_body_failure() {
    let plain = run_lumped("imu-linear.toml", 3, HELD_OUT_SEED, None);
    let change = run_lumped("imu-linear-change-body.toml", 3, HELD_OUT_SEED, None);
    println!(
        "A3: plain {:.3} {:?}, with the detector {:.3} {:?}",
        plain.consistency_fraction, plain.rating, change.consistency_fraction, change.rating
    );
    assert!(
        change.consistency_fraction >= plain.consistency_fraction + 0.15,
        "with the detector {} vs plain {}",
        change.consistency_fraction,
        plain.consistency_fraction
    );
    assert_eq!(change.rating, Rating::Excellent);
}

/// A preset's text with `end_mass` set under `[filter_model]`.
fn with_end_mass(text: &str, end_mass: &str) -> String {
    assert_eq!(text.matches("\n[filter_model]\n").count(), 1);
    text.replace(
        "\n[filter_model]\n",
        &format!("\n[filter_model]\nend_mass = \"{end_mass}\"\n"),
    )
}

/// `[filter_model] end_mass = "corrected"` on the plain IMU preset, nothing else changed: on
/// held-out seeds 3-7 it raised the consistent fraction by 7.6-10.5 points (seed 7: 59.3 % to
/// 66.9 %) and lowered every actuator's health RMS (`docs/results/noise.md`, "The corrected
/// end mass in the filter model"). The pass mark, a gain of 4 points, is about half the
/// smallest gain measured there.
#[test]
fn corrected_ends_make_the_imu_filter_more_consistent() {
    let (path, text) = preset_text("imu-linear.toml");
    let lumped = run_text(
        &with_end_mass(&text, "lumped"),
        &path,
        1,
        HELD_OUT_SEED,
        None,
    );
    let corrected = run_text(
        &with_end_mass(&text, "corrected"),
        &path,
        1,
        HELD_OUT_SEED,
        None,
    );
    // left out, an IMU filter takes the corrected ends (`default_filter_end_mass`)
    let default = run_text(&text, &path, 1, HELD_OUT_SEED, None);
    assert_eq!(default.consistency_fraction, corrected.consistency_fraction);
    println!(
        "imu-linear.toml, seed {HELD_OUT_SEED}: lumped {:.3} (rms {:.4}), corrected {:.3} (rms {:.4})",
        lumped.consistency_fraction, lumped.rms, corrected.consistency_fraction, corrected.rms
    );
    assert!(corrected.consistency_fraction >= lumped.consistency_fraction + 0.04);
    assert!(corrected.rms < lumped.rms);
    assert_eq!(corrected.rating, Rating::Excellent);
}
