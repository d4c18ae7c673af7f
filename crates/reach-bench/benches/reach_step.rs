//! One REACH sample through `Estimator::push` (predict + update with bend sensors on all five actuators) on the default
//! scenario, and with the paper-fidelity 20-element filter model. Prints the real-time factor
//! (simulated seconds per wall-clock second; one step is dt = 0.01 s of swimming).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use reach::{Estimator, Sample};
use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};

fn scenario(elements: usize, parallel: bool, substeps: Option<usize>) -> Scenario {
    let sub = substeps.map_or(String::new(), |n| format!("\nsubsteps = {n}"));
    let mut text = DEFAULT_SCENARIO.replace(
        "[filter_model]\nelements_per_segment = 1",
        &format!("[filter_model]{sub}\nelements_per_segment = {elements}"),
    );
    text = text.replace("parallel = true", &format!("parallel = {parallel}"));
    Scenario::from_toml(&text, "bench").expect("valid bench scenario")
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("reach_step");
    group.measurement_time(Duration::from_secs(5));
    group.sample_size(20);
    // The last case runs the 20-element filter model at a fixed 24 sub-steps per step instead
    // of the count from assrsim's stability limit (see docs/results/stream.md).
    for (label, elements, parallel, substeps) in [
        ("default_1el_serial", 1, false, None),
        ("default_1el_parallel", 1, true, None),
        ("paper_20el_serial", 4, false, None),
        ("paper_20el_parallel", 4, true, None),
        ("paper_20el_parallel_24sub", 4, true, Some(24)),
    ] {
        let sc = scenario(elements, parallel, substeps);
        let mut reach = Estimator::from_config(&sc.estimator_config()).expect("filter set-up");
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
        let start = std::time::Instant::now();
        for _ in 0..100 {
            t += dt;
            black_box(
                reach
                    .push(&Sample::new(t, &z, &present))
                    .expect("push")
                    .health[0],
            );
        }
        let per_step = start.elapsed().as_secs_f64() / 100.0;
        eprintln!(
            "{label}: n = {}, {} sigma points, {} sub-steps: {:.1} us per step over 100 steps -> real-time factor {:.1}x",
            reach.model().state_dim(),
            2 * reach.model().state_dim() + 1,
            reach.model().substeps(),
            per_step * 1e6,
            dt / per_step
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
