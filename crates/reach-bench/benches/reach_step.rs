//! One REACH sample through `Estimator::push` (predict + update) on the default scenario (bend
//! sensors on all five actuators) at 1, 2 and 4 filter elements per segment (4 is the
//! paper-fidelity 20-element model), and on the IMU scenario (five IMUs, 2 elements per
//! segment), each serial (one thread) and parallel (the rayon pool, 2 threads on the 2-core
//! box). Prints the real-time factor (simulated seconds per wall-clock second; one step is
//! dt = 0.01 s of swimming). The `_bathe` cases run the filter model with the implicit step
//! (`[filter_model] integrator = "bathe"`, 3 or 6 iterations per stage) and print how many
//! sigma points fell back to the explicit stepper.
//!
//! First, issue 14's lever 2 side by side: the real-time factor of every explicit case with the
//! sigma points propagated one at a time and four at a time in SIMD lanes
//! (`batch_sigma_points`, the default; same bits), interleaved in one run, best of three.
//! Then lever 3: the filter model's sub-step at 0.6 (the default), 0.9 and 1.0 of its
//! stability limit (`[filter_model] safety`), also interleaved. Then lever 4: the spherical
//! simplex set (`n + 1` sigma points) against the symmetric one (`2n + 1`), at both sub-steps.
//! Then the thread counts: serial against parallel, with the parallel estimator pushed from a
//! front end's (non-pool) thread and from inside the pool.
//! Run with a filter that matches no case (`--test zzz`) to print the four tables alone.

use std::hint::black_box;
use std::time::Duration;

use assrsim::{ImplicitSettings, Integrator};
use criterion::{Criterion, criterion_group, criterion_main};
use reach::config::SigmaKind;
use reach::{Estimator, Sample};
use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};

fn scenario(
    elements: usize,
    parallel: bool,
    substeps: Option<usize>,
    implicit: Option<usize>,
) -> Scenario {
    // Set in the resolved scenario, not by editing the TOML text: a text edit that no longer
    // matches the embedded file would silently bench the default resolution.
    let mut sc = Scenario::from_toml(DEFAULT_SCENARIO, "bench").expect("valid bench scenario");
    sc.filter_design = sc.filter_design.with_elements_per_segment(elements);
    sc.filter_resolution_default = false;
    sc.filter_substeps = substeps;
    sc.filter.parallel = parallel;
    if let Some(iterations) = implicit {
        sc.filter_integrator = Integrator::Implicit(ImplicitSettings {
            iterations,
            ..Default::default()
        });
    }
    sc
}

/// The IMU scenario (`fixtures/scenarios/imu-linear.toml`: five IMUs, 2 elements per segment).
fn imu_scenario(parallel: bool) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/scenarios/imu-linear.toml");
    let mut sc = Scenario::from_path(&path).expect("valid IMU scenario");
    sc.filter.parallel = parallel;
    sc
}

/// The estimator of [`scenario`] (or [`imu_scenario`] for `elements == 0`) with the given
/// sigma-point set and sub-step safety factor.
fn with_sigma(elements: usize, parallel: bool, sigma: SigmaKind, safety: f64) -> Estimator {
    let mut sc = if elements == 0 {
        imu_scenario(parallel)
    } else {
        scenario(elements, parallel, None, None)
    };
    sc.filter_options.safety = safety;
    sc.filter.sigma = sigma;
    Estimator::from_config(&sc.estimator_config()).expect("filter set-up")
}

/// Wall time per `push` over `steps` samples from time `*t` on.
fn per_push(
    reach: &mut Estimator,
    z: &[f64],
    present: &[bool],
    dt: f64,
    t: &mut f64,
    steps: usize,
) -> f64 {
    let start = std::time::Instant::now();
    for _ in 0..steps {
        *t += dt;
        black_box(
            reach
                .push(&Sample::new(*t, z, present))
                .expect("push")
                .health[0],
        );
    }
    start.elapsed().as_secs_f64() / steps as f64
}

/// Real-time factors without and with batched sigma points, interleaved (best of three rounds
/// of 1 s of swimming each, so that other jobs on the machine count against both alike).
fn batching_side_by_side() {
    eprintln!("case | n | sub-steps | one at a time | batched x4 | ratio");
    for (label, elements, parallel) in [
        ("default_1el_serial", 1, false),
        ("default_1el_parallel", 1, true),
        ("default_2el_serial", 2, false),
        ("default_2el_parallel", 2, true),
        ("paper_20el_serial", 4, false),
        ("paper_20el_parallel", 4, true),
        ("imu_2el_serial", 0, false),
        ("imu_2el_parallel", 0, true),
    ] {
        let sc = if elements == 0 {
            imu_scenario(parallel)
        } else {
            scenario(elements, parallel, None, None)
        };
        let mut cfg = sc.estimator_config();
        let mut best = [f64::INFINITY; 2];
        let mut reaches = [false, true].map(|on| {
            cfg.filter.batch_sigma_points = on;
            Estimator::from_config(&cfg).expect("filter set-up")
        });
        let m = reaches[0].model().measurement_dim();
        let z: Vec<f64> = (0..m).map(|i| 0.05 * (i as f64).sin()).collect();
        let present = vec![true; m];
        let mut ts = [0.0; 2];
        for _ in 0..3 {
            for k in 0..2 {
                let p = per_push(&mut reaches[k], &z, &present, sc.dt, &mut ts[k], 100);
                best[k] = best[k].min(p);
            }
        }
        eprintln!(
            "{label} | {} | {} | {:.1}x | {:.1}x | {:.2}",
            reaches[0].model().state_dim(),
            reaches[0].model().substeps(),
            sc.dt / best[0],
            sc.dt / best[1],
            best[0] / best[1]
        );
    }
}

/// The filter model's explicit sub-step at 0.6 (the default), 0.9 and 1.0 of its damped
/// stability limit (`[filter_model] safety`), interleaved, best of three rounds of 1 s each.
/// Batched sigma points throughout. The accuracy side of this lever is in
/// `docs/results/perf.md` ("Lever 3").
fn safety_side_by_side() {
    eprintln!(
        "case | n | sub-steps at 0.6 / 0.9 / 1.0 | real-time factor at 0.6 / 0.9 / 1.0 | 1.0 vs 0.6"
    );
    for (label, elements, parallel) in [
        ("default_1el_serial", 1, false),
        ("paper_20el_serial", 4, false),
        ("paper_20el_parallel", 4, true),
        ("imu_2el_serial", 0, false),
    ] {
        let safeties = [0.6, 0.9, 1.0];
        let mut reaches = safeties.map(|s| {
            let mut sc = if elements == 0 {
                imu_scenario(parallel)
            } else {
                scenario(elements, parallel, None, None)
            };
            sc.filter_options.safety = s;
            Estimator::from_config(&sc.estimator_config()).expect("filter set-up")
        });
        let dt = 0.01;
        let m = reaches[0].model().measurement_dim();
        let z: Vec<f64> = (0..m).map(|i| 0.05 * (i as f64).sin()).collect();
        let present = vec![true; m];
        let mut best = [f64::INFINITY; 3];
        let mut ts = [0.0; 3];
        for _ in 0..3 {
            for k in 0..3 {
                let p = per_push(&mut reaches[k], &z, &present, dt, &mut ts[k], 100);
                best[k] = best[k].min(p);
            }
        }
        let sub = reaches.each_ref().map(|r| r.model().substeps());
        eprintln!(
            "{label} | {} | {} / {} / {} | {:.1}x / {:.1}x / {:.1}x | {:.2}",
            reaches[0].model().state_dim(),
            sub[0],
            sub[1],
            sub[2],
            dt / best[0],
            dt / best[1],
            dt / best[2],
            best[0] / best[2]
        );
    }
}

/// Lever 4: the symmetric paper set (`2n + 1` points, the default) against the spherical
/// simplex set (`sigma = "simplex"`, `n + 1` points), each at the default sub-step and at
/// `safety = 1.0`, interleaved, best of three rounds of 1 s each, batched sigma points
/// throughout. The accuracy side is in `docs/results/perf.md` ("Lever 4").
fn simplex_side_by_side() {
    eprintln!(
        "case | n | points symmetric / simplex | real-time factor symmetric / simplex at 0.6 | at 1.0 | simplex vs symmetric at 0.6 / 1.0"
    );
    for (label, elements, parallel) in [
        ("default_1el_serial", 1, false),
        ("paper_20el_serial", 4, false),
        ("paper_20el_parallel", 4, true),
        ("imu_2el_serial", 0, false),
        ("imu_2el_parallel", 0, true),
    ] {
        let cases = [
            (SigmaKind::Paper, 0.6),
            (SigmaKind::Simplex, 0.6),
            (SigmaKind::Paper, 1.0),
            (SigmaKind::Simplex, 1.0),
        ];
        let mut reaches =
            cases.map(|(sigma, safety)| with_sigma(elements, parallel, sigma, safety));
        let dt = 0.01;
        let n = reaches[0].model().state_dim();
        let m = reaches[0].model().measurement_dim();
        let z: Vec<f64> = (0..m).map(|i| 0.05 * (i as f64).sin()).collect();
        let present = vec![true; m];
        let mut best = [f64::INFINITY; 4];
        let mut ts = [0.0; 4];
        for _ in 0..3 {
            for k in 0..4 {
                let p = per_push(&mut reaches[k], &z, &present, dt, &mut ts[k], 100);
                best[k] = best[k].min(p);
            }
        }
        eprintln!(
            "{label} | {n} | {} / {} | {:.1}x / {:.1}x | {:.1}x / {:.1}x | {:.2} / {:.2}",
            2 * n + 1,
            n + 1,
            dt / best[0],
            dt / best[1],
            dt / best[2],
            dt / best[3],
            best[0] / best[1],
            best[2] / best[3]
        );
    }
}

/// Goal 1's two thread counts measured together: each case serial, parallel pushed from this
/// (non-pool) thread as every front end pushes, and parallel with the whole loop inside a
/// 2-thread pool (`ThreadPool::install`), the bound for how the parallel sigma points are
/// handed to the pool. Interleaved, best of seven rounds; batched sigma points throughout.
/// The simplex set at `safety = 1.0` is the fastest paper-fidelity option; the last two cases
/// are the full set drawn health first and the paired simplex set that approximates it.
fn threads_side_by_side() {
    eprintln!(
        "case | n | sigma points | real-time factor serial / parallel / parallel inside the pool | parallel vs serial | inside vs serial"
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("a 2-thread pool");
    for (label, elements, sigma, safety) in [
        ("default_1el", 1, SigmaKind::Paper, 0.6),
        ("imu_2el", 0, SigmaKind::Paper, 0.6),
        ("paper_20el", 4, SigmaKind::Paper, 0.6),
        ("paper_20el_simplex_safety1", 4, SigmaKind::Simplex, 1.0),
        ("paper_20el_health_first", 4, SigmaKind::HealthFirst, 0.6),
        (
            "paper_20el_paired_simplex_safety1",
            4,
            SigmaKind::PairedSimplex,
            1.0,
        ),
    ] {
        let mut reaches =
            [false, true, true].map(|parallel| with_sigma(elements, parallel, sigma, safety));
        let dt = 0.01;
        let n = reaches[0].model().state_dim();
        let points = match sigma {
            SigmaKind::Simplex => n + 1,
            SigmaKind::PairedSimplex => n + reaches[0].model().n_actuators() + 1,
            _ => 2 * n + 1,
        };
        let m = reaches[0].model().measurement_dim();
        let z: Vec<f64> = (0..m).map(|i| 0.05 * (i as f64).sin()).collect();
        let present = vec![true; m];
        // About 0.3 s of wall time per case and round whatever the model's cost.
        let steps = if elements == 1 { 400 } else { 60 };
        let mut best = [f64::INFINITY; 3];
        let mut ts = [0.0; 3];
        for _ in 0..7 {
            for k in 0..3 {
                let (reach, t) = (&mut reaches[k], &mut ts[k]);
                let p = if k == 2 {
                    pool.install(|| per_push(reach, &z, &present, dt, t, steps))
                } else {
                    per_push(reach, &z, &present, dt, t, steps)
                };
                best[k] = best[k].min(p);
            }
        }
        eprintln!(
            "{label} | {n} | {points} | {:.1}x / {:.1}x / {:.1}x | {:.2} | {:.2}",
            dt / best[0],
            dt / best[1],
            dt / best[2],
            best[0] / best[1],
            best[0] / best[2]
        );
    }
}

fn bench(c: &mut Criterion) {
    batching_side_by_side();
    safety_side_by_side();
    simplex_side_by_side();
    threads_side_by_side();
    let mut group = c.benchmark_group("reach_step");
    group.measurement_time(Duration::from_secs(5));
    group.sample_size(20);
    // The last case runs the 20-element filter model at a fixed 24 sub-steps per step instead
    // of the count from assrsim's stability limit (see docs/results/stream.md).
    for (label, elements, parallel, substeps, implicit) in [
        ("default_1el_serial", 1, false, None, None),
        ("default_1el_parallel", 1, true, None, None),
        ("default_1el_serial_bathe", 1, false, None, Some(3)),
        ("default_2el_serial", 2, false, None, None),
        ("default_2el_parallel", 2, true, None, None),
        ("paper_20el_serial", 4, false, None, None),
        ("paper_20el_parallel", 4, true, None, None),
        ("paper_20el_parallel_24sub", 4, true, Some(24), None),
        ("paper_20el_parallel_bathe", 4, true, None, Some(3)),
        ("paper_20el_parallel_bathe6", 4, true, None, Some(6)),
        ("imu_2el_serial", 0, false, None, None),
        ("imu_2el_parallel", 0, true, None, None),
    ] {
        // elements 0: the IMU scenario at its own resolution.
        let sc = if elements == 0 {
            imu_scenario(parallel)
        } else {
            scenario(elements, parallel, substeps, implicit)
        };
        let mut reach = Estimator::from_config(&sc.estimator_config()).expect("filter set-up");
        // n = 6 per node (3 DOF and their rates) x (5 segments x per segment + 1 nodes) + 5
        // health: 41, 71 and 131 at 1, 2 and 4 elements per segment.
        let per_segment = if elements == 0 { 2 } else { elements };
        assert_eq!(
            reach.model().state_dim(),
            6 * (5 * per_segment + 1) + 5,
            "{label}"
        );
        let m = reach.model().measurement_dim();
        // A plausible measurement: the bends of a gently swimming fish.
        let z: Vec<f64> = (0..m).map(|i| 0.05 * (i as f64).sin()).collect();
        let present = vec![true; m];
        let dt = sc.dt;
        let mut t = 0.0;
        group.bench_function(label, |b| {
            b.iter(|| {
                t += dt;
                let e = reach
                    .push(&Sample::new(t, black_box(&z), &present))
                    .expect("push");
                black_box(e.health[0])
            })
        });
        // A fixed run of 100 steps (1 s of swimming) gives the real-time factor directly.
        let per_step = per_push(&mut reach, &z, &present, dt, &mut t, 100);
        eprintln!(
            "{label}: n = {}, {} sigma points, {} sub-steps: {:.1} us per step over 100 steps -> real-time factor {:.1}x; implicit fallbacks {} of {} steps",
            reach.model().state_dim(),
            2 * reach.model().state_dim() + 1,
            reach.model().substeps(),
            per_step * 1e6,
            dt / per_step,
            reach.counters().implicit_fallbacks,
            reach.counters().steps,
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
