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
/// 59.3 %, GPS 96.9 %. The scenarios' original noise gives bend 84.5 %, IMU 0 %, and an ideal
/// filter's fraction averages 95 % with a 10th percentile of 92 % (crates/reach/tests/noise.rs).
const BEND_MIN: f64 = 0.82;
const IMU_MIN: f64 = 0.57;
const GPS_MIN: f64 = 0.95;

fn check(file: &str, min_fraction: f64, worst_rating: Rating) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/scenarios/tuned")
        .join(file);
    let mut sc = Scenario::from_path(&path).unwrap();
    sc.seed = HELD_OUT_SEED;
    sc.duration = DURATION_S;
    let rec = run::run(&sc, &RunOptions::default()).unwrap();
    let m = rec.metrics.unwrap();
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
