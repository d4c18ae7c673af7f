//! One predict + update of the filter's own algebra with a cheap model (n = 41, 71, 131; m = 5;
//! serial), standard and square-root form. Run: `cargo bench -p reach-filter --bench ukf`.
//!
//! After criterion's figures the run prints a table with the square-root / standard ratio per
//! `n`, measured in this run with the two forms interleaved (alternating blocks of steps, median
//! per form), so that a change of machine load affects both forms alike. A third column runs
//! the standard form with the spherical simplex set (`n + 1` points instead of `2n + 1`;
//! issue 14's lever 4) in the same rotation.

mod common;

use common::Case;
use criterion::{BenchmarkId, Criterion};
use std::hint::black_box;
use std::time::Instant;

const DIMS: [usize; 3] = [41, 71, 131];

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("predict_update");
    for &n in &DIMS {
        for &sr in &[false, true] {
            let mut case = Case::new(n, sr);
            let name = if sr { "square_root" } else { "standard" };
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| black_box(case.step()))
            });
        }
    }
    g.finish();
}

/// Median time of one step over `blocks` blocks of `steps` steps, the three cases (standard,
/// square root, standard with the simplex set) in rotation.
fn interleaved(n: usize, blocks: usize) -> [f64; 3] {
    let mut cases = [
        Case::new(n, false),
        Case::new(n, true),
        Case::with_scheme(n, false, reach_filter::SigmaScheme::Simplex),
    ];
    // About 20 ms per block and form on the standard form's first estimate.
    for c in &mut cases {
        black_box(c.step());
    }
    let t0 = Instant::now();
    black_box(cases[0].step());
    let per = t0.elapsed().as_secs_f64().max(1e-6);
    let steps = ((0.02 / per) as usize).clamp(5, 2000);
    let mut times = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..blocks {
        for (c, t) in cases.iter_mut().zip(times.iter_mut()) {
            let t0 = Instant::now();
            for _ in 0..steps {
                black_box(c.step());
            }
            t.push(t0.elapsed().as_secs_f64() / steps as f64);
        }
    }
    times.map(|mut v| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    })
}

fn ratios() {
    println!("\npredict + update, interleaved medians (this run):");
    println!(
        "{:>5} {:>14} {:>16} {:>14} {:>14} {:>17}",
        "n",
        "standard (us)",
        "square-root (us)",
        "sqrt/standard",
        "simplex (us)",
        "simplex/standard"
    );
    for &n in &DIMS {
        let [s, r, x] = interleaved(n, 31);
        println!(
            "{n:>5} {:>14.1} {:>16.1} {:>14.2} {:>14.1} {:>17.2}",
            s * 1e6,
            r * 1e6,
            r / s,
            x * 1e6,
            x / s
        );
    }
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c);
    c.final_summary();
    ratios();
}
