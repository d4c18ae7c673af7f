//! `reach replay` of a 12 Hz laboratory log on the ucsd-3 fish, one core (`parallel = false`):
//! the first 12 s of fixtures/trials/T1.csv with the fixtures' calibration and stiffness, the
//! 0.1 s delay correction and the CLI's defaults (one filter step per sample; the scenario's
//! body-covariance reset and health restart after the ramp). Cases: the embedded `ucsd-3` scenario (`elements = [4,2,4,2,4,2,4]`,
//! n = 45, modal sigma points: 11 per prediction), the same with the full set of 2n + 1 = 91
//! (`modal_sigma_points = false`), and the embedded one at the truth's explicit-step safety
//! factor 0.6 instead of 0.85.
//!
//! Prints the real-time factor (log seconds per second spent in the filter, the `rtf` of
//! summary.json; best of five runs, on a shared machine the best is the least disturbed) next
//! to criterion's time for the whole replay call (which also builds the filter model).
//! Run: `cargo bench -p reach-cli --bench replay`.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use reach_cli::calibrate::Calibration;
use reach_cli::lab::Stiffness;
use reach_cli::log_input::LabOptions;
use reach_cli::replay::replay;
use reach_cli::scenario::Scenario;
use reach_cli::trial::{TrialLog, read_trial};

/// Log length replayed. Units: s.
const SLICE_S: f64 = 12.0;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

fn scenario(full_sigma: bool, safety: Option<f64>) -> Scenario {
    let mut t: toml::Table = reach_cli::lab::UCSD3_SCENARIO
        .parse()
        .expect("the scenario parses");
    let mut set = |table: &str, key: &str, v: toml::Value| {
        t.entry(table)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .expect("a table")
            .insert(key.into(), v);
    };
    if let Some(s) = safety {
        set("filter_model", "safety", toml::Value::Float(s));
    }
    if full_sigma {
        set("filter", "modal_sigma_points", toml::Value::Boolean(false));
    }
    let text = toml::to_string(&t).expect("serialises");
    Scenario::from_toml(&text, "bench").expect("valid bench scenario")
}

fn sliced_log() -> TrialLog {
    let mut log = read_trial(&fixtures().join("trials/T1.csv"), false).expect("fixture T1");
    let t0 = log.rows[0].t;
    log.rows.retain(|r| r.t - t0 <= SLICE_S + 1e-9);
    log
}

fn bench(c: &mut Criterion) {
    let f = fixtures().join("trials");
    let opts = LabOptions {
        calibration: Some(Calibration::from_path(&f.join("calibration.toml")).expect("cal")),
        stiffness: Some(
            Stiffness::from_path(&f.join("stiffness.toml"))
                .expect("stiffness")
                .scale,
        ),
        delay_s: 0.1,
        ..LabOptions::default()
    };
    let log = sliced_log();
    let mut group = c.benchmark_group("replay_ucsd3_12hz");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(4));
    group.warm_up_time(Duration::from_millis(500));
    for (label, full_sigma, safety) in [
        ("embedded", false, None),
        ("embedded_full_sigma", true, None),
        ("embedded_safety0.6", false, Some(0.6)),
    ] {
        let sc = scenario(full_sigma, safety);
        let mut best = 0.0f64;
        let mut substeps = 0;
        for _ in 0..5 {
            let r = replay(&sc, &log, &opts).expect("replay");
            let filter_s = r.record.filter_time.as_secs_f64();
            best = best.max(r.scenario.duration / filter_s.max(1e-12));
            substeps = r.record.filter_substeps;
        }
        eprintln!(
            "replay_ucsd3_12hz/{label}: n = {}, {substeps} sub-steps per filter step, \
             real-time factor {best:.1}x (best of 5, {SLICE_S} s of T1)",
            replay(&sc, &log, &opts).expect("replay").record.state_dim
        );
        group.bench_function(label, |b| {
            b.iter(|| black_box(replay(&sc, &log, &opts).expect("replay").record.t.len()))
        });
    }
    group.finish();
}

criterion_group!(replay_bench, bench);
criterion_main!(replay_bench);
