//! One predict + update of the filter's own algebra with a cheap model (n = 41, 71, 131; m = 5;
//! serial). Run: `cargo bench -p reach-filter --bench ukf`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::Mat;
use reach_filter::{Covariance, MeasurementModel, ProcessModel, SigmaScheme, Ukf, UkfOptions};
use std::hint::black_box;

/// A nearly free model: a stable linear map plus a small nonlinearity on one coordinate.
struct Cheap {
    n: usize,
    m: usize,
}
impl ProcessModel for Cheap {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        self.n
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            out[i] = x[i] + dt * (x[(i + 1) % n] - x[i]);
        }
        out[0] += dt * x[0].sin();
    }
}
impl MeasurementModel for Cheap {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        self.m
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
        for j in 0..self.m {
            out[j] = x[(j * 13) % self.n];
        }
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("predict_update");
    for &n in &[41usize, 71, 131] {
        for &sr in &[false, true] {
            let m = 5;
            let model = Cheap { n, m };
            let x0: Vec<f64> = (0..n).map(|i| 0.01 * i as f64).collect();
            let p0 = Mat::from_fn(n, n, |i, j| if i == j { 0.1 } else { 0.0 });
            let q = Covariance::Diagonal(vec![1e-4; n]);
            let r = Covariance::Diagonal(vec![1e-2; m]);
            let mut ukf = Ukf::new(
                &model,
                &model,
                &x0,
                p0,
                UkfOptions {
                    scheme: SigmaScheme::Paper {
                        n_sigma: 3f64.sqrt(),
                    },
                    square_root: sr,
                    ..Default::default()
                },
            )
            .unwrap();
            let z = vec![0.1; m];
            let present = vec![true; m];
            let name = if sr { "square_root" } else { "standard" };
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| {
                    ukf.predict(&model, 0.0, 0.01, &q).unwrap();
                    black_box(ukf.update(&model, 0.0, &z, &present, &r).unwrap());
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
