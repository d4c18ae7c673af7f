//! Cost of one 0.01 s output step (all sub-steps) of the paper fish at truth resolution
//! (4 elements per actuator) and at 1 element per actuator, plus the lab fish; and accuracy per
//! cost of the dry 1 m rod (issue 14, goal 5) at 10, 20 and 40 elements with the lumped and the
//! corrected end mass: the first three bending frequencies' error against the continuum limit
//! next to the on-CPU cost per simulated second.
//! Then goal 2: the dry rod at 10 to 80 elements by the explicit stepper and by the implicit
//! trajectory (lever 8), cost per simulated second side by side and the 40 / 20 ratio.
//! Then issue 14's lever 2: [`BatchStepper`] (four sigma points in SIMD lanes) against four
//! scalar steps from fresh accelerations, as the filter propagates its points, at 1, 2 and 4
//! elements per segment: on-CPU time per state-step and the ratio, in one run.
//! Run: `cargo bench -p reach-bench --bench step`.

use std::hint::black_box;

use assrsim::{
    BatchStepper, EndMass, FishDesign, Gait, HydroParams, ImplicitTrajectory, LANES, Model,
    ModelOptions, Stepper, TrajectorySettings,
};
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

/// The dry rod (`paper-sim-5` without water), swimming gait, `k` elements per segment.
fn dry_rod(k: usize, end_mass: EndMass) -> Model {
    let mut d = FishDesign::preset("paper-sim-5")
        .expect("preset")
        .with_elements_per_segment(k);
    d.hydro = HydroParams::off();
    let opts = ModelOptions {
        end_mass,
        ..ModelOptions::default()
    };
    Model::with_options(&d, opts).expect("model")
}

fn bending(m: &Model) -> [f64; 3] {
    let f = m.natural_frequencies(false);
    [f[3], f[4], f[5]]
}

/// Goal 5's table: per model, the worst relative error of the first three dry bending
/// frequencies against the continuum limit (Richardson from the corrected model at 40 and 80
/// elements, `l^4`) and the on-CPU time per simulated second.
fn accuracy_per_cost() {
    let (a, b) = (
        bending(&dry_rod(8, EndMass::Corrected)),
        bending(&dry_rod(16, EndMass::Corrected)),
    );
    let limit: Vec<f64> = (0..3).map(|i| b[i] + (b[i] - a[i]) / 15.0).collect();
    eprintln!("dry rod, continuum limit of the first three bending modes: {limit:.5?} Hz");
    for end_mass in [EndMass::Lumped, EndMass::Corrected] {
        for k in [2, 4, 8] {
            let m = dry_rod(k, end_mass);
            let f = bending(&m);
            let err: Vec<f64> = (0..3).map(|i| 100.0 * (f[i] / limit[i] - 1.0)).collect();
            let gait = Gait::preset("linear", m.design()).expect("gait");
            let health = vec![1.0; m.n_actuators()];
            let mut stepper = Stepper::new(&m, 0.01);
            let mut st = m.initial_state();
            let n = 3_000u32;
            // The same 30 s trajectory, repeated for at least 1 s of wall time: the thread's
            // on-CPU clock advances in scheduler ticks (4 ms here), which one 30 ms run of the
            // 10-element rod would quantise by 13 %.
            let (cpu0, w0) = (on_cpu_ns(), std::time::Instant::now());
            let mut reps = 0u32;
            while reps == 0 || w0.elapsed().as_secs_f64() < 1.0 {
                st = m.initial_state();
                stepper.invalidate();
                for s in 0..n {
                    stepper.step(&m, &gait, &health, &mut st, s as f64 * 0.01);
                }
                reps += 1;
            }
            let wall = w0.elapsed().as_secs_f64();
            let cpu = match (cpu0, on_cpu_ns()) {
                (Some(x), Some(y)) => (y - x) as f64 * 1e-9,
                _ => wall,
            };
            let sim = (reps * n) as f64 * 0.01;
            eprintln!(
                "dry rod {:>2} el {end_mass:?}: errors {:+.3} {:+.3} {:+.3} %, {} sub-steps, \
                 {:.3} ms on-CPU per simulated s (wall {:.3})",
                m.n_elements(),
                err[0],
                err[1],
                err[2],
                stepper.substeps(),
                1e3 * cpu / sim,
                1e3 * wall / sim,
            );
            black_box(st.q[0]);
        }
    }
}

/// Goal 2's table: the dry rod (lumped ends, linear gait) at 10, 20, 40 and 80 elements, by
/// the explicit reference and by the implicit trajectory: on-CPU ms per simulated second, steps
/// per 0.01 s, the cost at 40 elements over the cost at 20, and how far the implicit bends are
/// from the explicit ones (RMS difference over their RMS, 10 s).
fn linear_in_the_mesh() {
    let mut cost = [[0.0f64; 4]; 2];
    for (ki, k) in [2usize, 4, 8, 16].into_iter().enumerate() {
        let m = dry_rod(k, EndMass::Lumped);
        let gait = Gait::preset("linear", m.design()).expect("gait");
        let health = vec![1.0; m.n_actuators()];
        let mut explicit = Stepper::new(&m, 0.01);
        let mut implicit = ImplicitTrajectory::new(&m, 0.01, TrajectorySettings::default());
        let mut bends = [Vec::new(), Vec::new()];
        for (which, out) in bends.iter_mut().enumerate() {
            let mut st = m.initial_state();
            // the 80-element explicit rod costs about 0.4 s per simulated s: 3 s of it
            let n = if k == 16 { 300u32 } else { 3_000 };
            let (cpu0, w0) = (on_cpu_ns(), std::time::Instant::now());
            let mut reps = 0u32;
            while reps == 0 || w0.elapsed().as_secs_f64() < 1.0 {
                st = m.initial_state();
                explicit.invalidate();
                implicit.invalidate();
                out.clear();
                for s in 0..n {
                    let t = f64::from(s) * 0.01;
                    if which == 0 {
                        explicit.step(&m, &gait, &health, &mut st, t);
                    } else {
                        implicit.step(&m, &gait, &health, &mut st, t);
                    }
                    if s < 1_000 {
                        out.extend((0..m.n_actuators()).map(|a| m.bend(&st, a)));
                    }
                }
                reps += 1;
            }
            let wall = w0.elapsed().as_secs_f64();
            let cpu = match (cpu0, on_cpu_ns()) {
                (Some(x), Some(y)) => (y - x) as f64 * 1e-9,
                _ => wall,
            };
            cost[which][ki] = 1e3 * cpu / (f64::from(reps * n) * 0.01);
            black_box(st.q[0]);
        }
        let (mut d2, mut r2) = (0.0, 0.0);
        for (x, r) in bends[1].iter().zip(&bends[0]) {
            d2 += (x - r) * (x - r);
            r2 += r * r;
        }
        eprintln!(
            "linear in the mesh, dry rod {:>2} el: explicit {:>3} sub-steps {:>8.3} ms on-CPU per \
             simulated s; implicit {} steps {:>7.3} ms (explicit/implicit {:.2}); implicit \
             bends {:.2e} from explicit",
            m.n_elements(),
            explicit.substeps(),
            cost[0][ki],
            implicit.substeps(),
            cost[1][ki],
            cost[0][ki] / cost[1][ki],
            (d2 / r2).sqrt()
        );
    }
    eprintln!(
        "linear in the mesh: cost at 40 el / cost at 20 el: explicit {:.2}, implicit {:.2} \
         (goal <= 2.5); 80 / 40: explicit {:.2}, implicit {:.2}",
        cost[0][2] / cost[0][1],
        cost[1][2] / cost[1][1],
        cost[0][3] / cost[0][2],
        cost[1][3] / cost[1][2]
    );
}

/// On-CPU µs per state-step of the scalar stepper and of the batch, `k` elements per segment.
fn batch_vs_scalar(k: usize, end_mass: EndMass) {
    let design = FishDesign::preset("paper-sim-5")
        .expect("preset")
        .with_elements_per_segment(k);
    let opts = ModelOptions {
        end_mass,
        ..ModelOptions::default()
    };
    let model = Model::with_options(&design, opts).expect("model");
    let gait = Gait::preset("linear", &design).expect("gait");
    let health = vec![1.0; model.n_actuators()];
    let dt = 0.01;
    let mut stepper = Stepper::new(&model, dt);
    let mut start = model.initial_state();
    for j in 0..300 {
        stepper.step(&model, &gait, &health, &mut start, j as f64 * dt);
    }
    let t0 = 3.0;
    let reps = (80_000 / (k * k)).max(4000);
    let mut best = [f64::INFINITY; 2];
    // best of three rounds, alternating, against the other jobs of a shared machine
    for _ in 0..3 {
        let mut st = start.clone();
        let a = on_cpu_ns();
        for j in 0..reps * LANES {
            if j % 100 == 0 {
                st.clone_from(&start);
            }
            stepper.invalidate();
            stepper.step(&model, &gait, &health, &mut st, t0 + (j % 100) as f64 * dt);
        }
        let b = on_cpu_ns();
        let mut batch = BatchStepper::from_stepper(&model, &stepper).expect("batchable");
        for j in 0..reps {
            if j % 100 == 0 {
                for l in 0..LANES {
                    batch.load(l, &start.q, &start.v, &health);
                }
            }
            batch.step(&model, &gait, t0 + (j % 100) as f64 * dt);
        }
        let c = on_cpu_ns();
        black_box(st.q[0]);
        if let (Some(a), Some(b), Some(c)) = (a, b, c) {
            let per = (reps * LANES) as f64 * 1e3;
            best[0] = best[0].min((b - a) as f64 / per);
            best[1] = best[1].min((c - b) as f64 / per);
        }
    }
    eprintln!(
        "batch {k} el {end_mass:?}: {} sub-steps; on-CPU per state-step: scalar {:.2} us, batch of {LANES} {:.2} us; scalar/batch {:.2}",
        stepper.substeps(),
        best[0],
        best[1],
        best[0] / best[1]
    );
}

fn on_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

fn benches(c: &mut Criterion) {
    accuracy_per_cost();
    linear_in_the_mesh();
    for (k, end) in [
        (1, EndMass::Lumped),
        (2, EndMass::Corrected),
        (4, EndMass::Lumped),
    ] {
        batch_vs_scalar(k, end);
    }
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
