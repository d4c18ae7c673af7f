//! `batch_width` with `ProcessModel::f_batch` and `MeasurementModel::h_batch`: the filter hands
//! the models consecutive groups of that many sigma points (a shorter last group), serially and
//! in parallel, and models whose batches keep `f`'s and `h`'s bits give the unbatched filter's
//! bits.

use std::sync::Mutex;

use reach_filter::{Covariance, MeasurementModel, ProcessModel, Ukf, UkfOptions};

/// A nonlinear pendulum-like map on `n` coordinates, with `width` points per batch; every
/// `f_batch` call records the size of its group.
struct Swing {
    n: usize,
    width: usize,
    groups: Mutex<Vec<usize>>,
}

impl ProcessModel for Swing {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        self.n
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
        for i in 0..self.n {
            out[i] = x[i] + dt * x[(i + 1) % self.n].sin();
        }
    }
    fn batch_width(&self) -> usize {
        self.width
    }
    fn f_batch(&self, ws: &mut (), x: &[f64], t: f64, dt: f64, out: &mut [f64]) {
        let k = x.len() / self.n;
        assert_eq!(out.len(), x.len());
        assert!((1..=self.width).contains(&k), "group of {k}");
        self.groups.lock().unwrap().push(k);
        for (xi, oi) in x.chunks(self.n).zip(out.chunks_mut(self.n)) {
            self.f(ws, xi, t, dt, oi);
        }
    }
}

/// `z = [x0^2, sin x1]`, with `width` points per batch, recording its groups too.
struct Square {
    width: usize,
    groups: Mutex<Vec<usize>>,
}

impl MeasurementModel for Square {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
        out[0] = x[0] * x[0];
        out[1] = x[1].sin();
    }
    fn batch_width(&self) -> usize {
        self.width
    }
    fn h_batch(&self, ws: &mut (), x: &[f64], t: f64, out: &mut [f64]) {
        let k = out.len() / 2;
        assert!((1..=self.width).contains(&k), "group of {k}");
        assert_eq!(x.len() % k, 0);
        self.groups.lock().unwrap().push(k);
        let n = x.len() / k;
        for (xi, oi) in x.chunks(n).zip(out.chunks_mut(2)) {
            self.h(ws, xi, t, oi);
        }
    }
}

type Run = (Vec<f64>, Vec<f64>, Vec<usize>, Vec<usize>);

fn run(n: usize, width: usize, parallel: bool) -> Run {
    let model = Swing {
        n,
        width,
        groups: Mutex::new(Vec::new()),
    };
    let meas = Square {
        width,
        groups: Mutex::new(Vec::new()),
    };
    let x0: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
    let mut ukf = Ukf::new(
        &model,
        &meas,
        &x0,
        Covariance::Diagonal(vec![0.04; n]),
        UkfOptions {
            parallel,
            ..Default::default()
        },
    )
    .unwrap();
    let q = Covariance::Diagonal(vec![1e-4; n]);
    let r = Covariance::Diagonal(vec![1e-2, 1e-2]);
    for k in 0..5 {
        let t = k as f64 * 0.1;
        ukf.predict(&model, t, 0.1, &q).unwrap();
        let z = [0.2 + 0.01 * k as f64, 0.3];
        ukf.update(&meas, t + 0.1, &z, &[true, true], &r).unwrap();
    }
    let p: Vec<f64> = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| ukf.covariance()[(i, j)])
        .collect();
    let mut groups = model.groups.into_inner().unwrap();
    groups.sort_unstable();
    let mut mgroups = meas.groups.into_inner().unwrap();
    mgroups.sort_unstable();
    (ukf.state().to_vec(), p, groups, mgroups)
}

#[test]
fn groups_of_the_batch_width_give_the_unbatched_bits() {
    // n = 4: 9 points in groups 3 3 3; n = 5: 11 points in groups 3 3 3 2
    for (n, expect) in [(4, vec![3, 3, 3]), (5, vec![2, 3, 3, 3])] {
        let (x1, p1, g1, m1) = run(n, 1, false);
        assert!(
            g1.is_empty() && m1.is_empty(),
            "width 1 calls f and h, not the batches"
        );
        for parallel in [false, true] {
            let (x3, p3, g3, m3) = run(n, 3, parallel);
            // five predicts, each with the groups of `expect` (sorted, as parallel calls
            // arrive in any order)
            let mut all: Vec<usize> = expect.iter().flat_map(|&k| [k; 5]).collect();
            all.sort_unstable();
            assert_eq!(g3, all, "n = {n}, parallel {parallel}");
            assert_eq!(m3, all, "h_batch: n = {n}, parallel {parallel}");
            assert_eq!(
                x1.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                x3.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "n = {n}, parallel {parallel}"
            );
            assert_eq!(
                p1.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                p3.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }
}
