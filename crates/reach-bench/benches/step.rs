//! Cost of one 0.01 s output step (all sub-steps) of the paper fish at truth resolution
//! (4 elements per actuator) and at 1 element per actuator, plus the lab fish.
//! Run: `cargo bench -p assrsim --bench step`.

use std::hint::black_box;

use assrsim::{FishDesign, Gait, Model, Stepper};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench_case(c: &mut Criterion, label: &str, preset: &str, k: usize) {
    let design = FishDesign::preset(preset)
        .expect("preset")
        .with_elements_per_segment(k);
    let model = Model::new(&design).expect("model");
    let gait = Gait::preset("linear", &design).expect("gait");
    let health = vec![1.0; model.n_actuators()];
    let dt = 0.01;
    let mut stepper = Stepper::new(&model, dt);
    // start from a swimming state
    let mut state = model.initial_state();
    let mut t = 0.0;
    for _ in 0..300 {
        stepper.step(&model, &gait, &health, &mut state, t);
        t += dt;
    }
    let start = state.clone();
    // Load-independent figure: on-CPU time of this thread (from /proc/thread-self/schedstat,
    // in ns) over a fixed number of steps, next to the wall time. On a shared machine criterion's
    // wall-clock numbers include time the thread was descheduled.
    {
        let mut st = state.clone();
        let mut tt = t;
        let n = 20_000u32;
        let cpu0 = on_cpu_ns();
        let w0 = std::time::Instant::now();
        for k in 0..n {
            if k % 500 == 0 {
                st.clone_from(&start);
                tt = t;
            }
            stepper.step(&model, &gait, &health, &mut st, tt);
            tt += dt;
        }
        let wall = w0.elapsed().as_secs_f64() / n as f64;
        if let (Some(a), Some(b)) = (cpu0, on_cpu_ns()) {
            let cpu = (b - a) as f64 * 1e-9 / n as f64;
            eprintln!(
                "{label}: on-CPU {:.2} us/step (real-time factor {:.0}x), wall {:.2} us/step",
                cpu * 1e6,
                dt / cpu,
                wall * 1e6
            );
        }
    }
    let t_start = t;
    eprintln!(
        "{label}: {} nodes, {} DOF, {} sub-steps of {:.3e} s per {dt} s step",
        model.n_nodes(),
        model.n_dof(),
        stepper.substeps(),
        stepper.substep()
    );
    let mut k_step = 0u32;
    c.bench_function(label, |b| {
        b.iter(|| {
            // restart periodically so the run stays in the swimming regime
            if k_step == 500 {
                state.clone_from(&start);
                t = t_start;
                k_step = 0;
            }
            stepper.step(&model, black_box(&gait), &health, &mut state, t);
            t += dt;
            k_step += 1;
            black_box(state.q[0])
        })
    });
}

fn on_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

fn benches(c: &mut Criterion) {
    bench_case(c, "step_paper-sim-5_4el", "paper-sim-5", 4);
    bench_case(c, "step_paper-sim-5_1el", "paper-sim-5", 1);
    bench_case(c, "step_ucsd-3_4el_rigid", "ucsd-3", 4);
    bench_case(c, "step_ucsd-3_1el_rigid", "ucsd-3", 1);
}

criterion_group! {
    name = step;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = benches
}
criterion_main!(step);
