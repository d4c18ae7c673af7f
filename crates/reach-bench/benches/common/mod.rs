//! The cheap model shared by the benchmark and the profiling example: the filter's own
//! algebra dominates the step, not the model.

use faer::Mat;
use reach_filter::{Covariance, MeasurementModel, ProcessModel, SigmaScheme, Ukf, UkfOptions};

/// A nearly free model: a stable linear map plus a small nonlinearity on one coordinate.
pub struct Cheap {
    pub n: usize,
    pub m: usize,
}

impl ProcessModel for Cheap {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        self.n
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
        // The shift map x_i + dt (x_{i+1} - x_i), cyclic. Written without `(i + 1) % n`: that
        // divided on every entry and was 10 % of the step at n = 131, which the model is meant
        // not to be.
        let n = self.n;
        for ((o, &xi), &xn) in out.iter_mut().zip(x).zip(&x[1..n]) {
            *o = xi + dt * (xn - xi);
        }
        out[n - 1] = x[n - 1] + dt * (x[0] - x[n - 1]);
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

/// One benchmark case: the model, its filter and the fixed inputs of a step.
pub struct Case {
    pub model: Cheap,
    pub ukf: Ukf<Cheap, Cheap>,
    pub q: Covariance,
    pub r: Covariance,
    pub z: Vec<f64>,
    pub present: Vec<bool>,
}

impl Case {
    /// State dimension `n`, `m = 5` measurements, paper sigma points with `n_sigma = sqrt(3)`.
    pub fn new(n: usize, square_root: bool) -> Self {
        Self::with_scheme(
            n,
            square_root,
            SigmaScheme::Paper {
                n_sigma: 3f64.sqrt(),
            },
        )
    }

    /// As [`Case::new`] with another sigma-point set.
    pub fn with_scheme(n: usize, square_root: bool, scheme: SigmaScheme) -> Self {
        let m = 5;
        let model = Cheap { n, m };
        let x0: Vec<f64> = (0..n).map(|i| 0.01 * i as f64).collect();
        let p0 = Mat::from_fn(n, n, |i, j| if i == j { 0.1 } else { 0.0 });
        let ukf = Ukf::new(
            &model,
            &model,
            &x0,
            p0,
            UkfOptions {
                scheme,
                square_root,
                ..Default::default()
            },
        )
        .unwrap();
        Case {
            model,
            ukf,
            q: Covariance::Diagonal(vec![1e-4; n]),
            r: Covariance::Diagonal(vec![1e-2; m]),
            z: vec![0.1; m],
            present: vec![true; m],
        }
    }

    /// One predict + update; returns the NIS.
    pub fn step(&mut self) -> f64 {
        self.ukf.predict(&self.model, 0.0, 0.01, &self.q).unwrap();
        self.ukf
            .update(&self.model, 0.0, &self.z, &self.present, &self.r)
            .unwrap()
            .nis
    }
}
