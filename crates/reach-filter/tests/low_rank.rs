//! The low-rank predict of `Ukf::set_covariance_factor`: on a linear model it gives the exact
//! `F x`, `F S S^T F^T + Q` with only `2r + 1` model calls; on a nonlinear one it equals the
//! full-rank predict of a prior whose covariance has that rank (the unscented transform only
//! needs points along the covariance's column space).

use std::sync::atomic::{AtomicUsize, Ordering};

use faer::Mat;
use reach_filter::{
    Covariance, FilterError, MeasurementModel, ProcessModel, SigmaScheme, Ukf, UkfOptions,
};

const N: usize = 6;

/// `x' = F x` with a fixed dense F (or, when `cubic`, `x'_i = (F x)_i + 0.3 x_i^3`), counting
/// its calls.
struct Lin {
    f: [[f64; N]; N],
    cubic: bool,
    calls: AtomicUsize,
}
impl Lin {
    fn new(cubic: bool) -> Lin {
        let mut f = [[0.0; N]; N];
        for (i, row) in f.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = if i == j {
                    0.9
                } else {
                    0.1 * ((i * 7 + j * 3) % 5) as f64 - 0.2
                };
            }
        }
        Lin {
            f,
            cubic,
            calls: AtomicUsize::new(0),
        }
    }
    fn apply(&self, x: &[f64], out: &mut [f64]) {
        for i in 0..N {
            out[i] = (0..N).map(|j| self.f[i][j] * x[j]).sum::<f64>();
            if self.cubic {
                out[i] += 0.3 * x[i].powi(3);
            }
        }
    }
}
impl ProcessModel for Lin {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        N
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _: f64, _: f64, out: &mut [f64]) {
        self.calls.fetch_add(1, Ordering::Relaxed);
        self.apply(x, out);
    }
}
struct First;
impl MeasurementModel for First {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        1
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _: f64, out: &mut [f64]) {
        out[0] = x[0];
    }
}

/// An `N x 2` factor (rank 2), lower-trapezoidal so that it is also the first two columns of
/// the Cholesky factor of `S S^T` (up to a column's sign): the full-rank filter then draws the
/// same points.
fn factor() -> Mat<f64> {
    Mat::from_fn(N, 2, |i, j| match (i, j) {
        (_, 0) => 0.3 + 0.1 * i as f64,
        (0, 1) => 0.0,
        _ => 0.2 * (i as f64 - 2.5),
    })
}

fn x0() -> Vec<f64> {
    (0..N).map(|i| 0.1 * i as f64 - 0.2).collect()
}

fn q() -> Covariance {
    Covariance::Diagonal(vec![1e-3; N])
}

fn filter(model: &Lin, scheme: SigmaScheme) -> Ukf<Lin, First> {
    let opts = UkfOptions {
        scheme,
        ..UkfOptions::default()
    };
    Ukf::new(model, &First, &x0(), Covariance::scalar(N, 1.0), opts).unwrap()
}

/// The simplex set takes `r + 1` points where the symmetric ones take `2r + 1`.
#[test]
fn linear_predict_is_exact_with_2r_plus_1_calls() {
    let model = Lin::new(false);
    let s = factor();
    for (scheme, calls, full) in [
        (SigmaScheme::Paper { n_sigma: 2.0 }, 2 * 2 + 1, 2 * N + 1),
        (
            SigmaScheme::Merwe {
                alpha: 0.3,
                beta: 2.0,
                kappa: 0.0,
            },
            2 * 2 + 1,
            2 * N + 1,
        ),
        (SigmaScheme::Simplex, 2 + 1, N + 1),
    ] {
        let mut ukf = filter(&model, scheme);
        ukf.set_covariance_factor(s.as_ref()).unwrap();
        model.calls.store(0, Ordering::Relaxed);
        ukf.predict(&model, 0.0, 0.1, &q()).unwrap();
        assert_eq!(model.calls.load(Ordering::Relaxed), calls, "{scheme:?}");
        let mut fx = vec![0.0; N];
        model.apply(&x0(), &mut fx);
        // F S, then F S S^T F^T + Q
        let mut fs = Mat::<f64>::zeros(N, 2);
        for c in 0..2 {
            let col: Vec<f64> = (0..N).map(|i| s[(i, c)]).collect();
            let mut out = vec![0.0; N];
            model.apply(&col, &mut out);
            for i in 0..N {
                fs[(i, c)] = out[i];
            }
        }
        let p = ukf.covariance();
        for i in 0..N {
            assert!((ukf.state()[i] - fx[i]).abs() < 1e-12, "{scheme:?} x[{i}]");
            for j in 0..N {
                let e = fs[(i, 0)] * fs[(j, 0)]
                    + fs[(i, 1)] * fs[(j, 1)]
                    + if i == j { 1e-3 } else { 0.0 };
                assert!((p[(i, j)] - e).abs() < 1e-12, "{scheme:?} P[{i},{j}]");
            }
        }
        // The factor served one predict: the next one uses all 2n + 1 points again.
        model.calls.store(0, Ordering::Relaxed);
        ukf.predict(&model, 0.1, 0.1, &q()).unwrap();
        assert_eq!(model.calls.load(Ordering::Relaxed), full, "{scheme:?}");
    }
}

/// On a nonlinear f the low-rank predict equals the full-rank one of `P = S S^T + eps I` as
/// eps -> 0, when the scheme's spread does not depend on the dimension (the paper form) and the
/// full filter's Cholesky factor starts with the columns of `S`.
#[test]
fn nonlinear_predict_matches_the_full_rank_limit() {
    let model = Lin::new(true);
    let s = factor();
    let scheme = SigmaScheme::Paper { n_sigma: 2.0 };
    let mut low = filter(&model, scheme);
    low.set_covariance_factor(s.as_ref()).unwrap();
    low.predict(&model, 0.0, 0.1, &q()).unwrap();
    let mut full = filter(&model, scheme);
    let eps = 1e-10;
    let mut p = Mat::<f64>::zeros(N, N);
    for i in 0..N {
        for j in 0..N {
            p[(i, j)] =
                s[(i, 0)] * s[(j, 0)] + s[(i, 1)] * s[(j, 1)] + if i == j { eps } else { 0.0 };
        }
    }
    full.set_covariance(Covariance::Full(p)).unwrap();
    full.predict(&model, 0.0, 0.1, &q()).unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..N {
        worst = worst.max((low.state()[i] - full.state()[i]).abs());
        for j in 0..N {
            worst = worst.max((low.covariance()[(i, j)] - full.covariance()[(i, j)]).abs());
        }
    }
    // eps-sized sigma offsets through a cubic change the moments by O(eps) (1e-10 here); the
    // paper weights differ in W_0 between n and r, which matters only for points that coincide
    // with the mean.
    assert!(worst < 1e-6, "largest difference {worst:e}");
    // and the cubic term makes the difference from a linear predict visible
    let mut lin = filter(&Lin::new(false), scheme);
    lin.set_covariance_factor(s.as_ref()).unwrap();
    lin.predict(&Lin::new(false), 0.0, 0.1, &q()).unwrap();
    let d: f64 = (0..N)
        .map(|i| (lin.state()[i] - low.state()[i]).abs())
        .sum();
    assert!(
        d > 1e-3,
        "the cubic term should move the mean (moved {d:e})"
    );
}

#[test]
fn bad_factors_are_errors() {
    let model = Lin::new(false);
    let mut ukf = filter(&model, SigmaScheme::Paper { n_sigma: 2.0 });
    assert!(matches!(
        ukf.set_covariance_factor(Mat::<f64>::zeros(N - 1, 2).as_ref()),
        Err(FilterError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        ukf.set_covariance_factor(Mat::<f64>::zeros(N, 0).as_ref()),
        Err(FilterError::InvalidParameter { .. })
    ));
    let mut bad = factor();
    bad[(1, 1)] = f64::NAN;
    assert!(matches!(
        ukf.set_covariance_factor(bad.as_ref()),
        Err(FilterError::NonFinite { .. })
    ));
    let sq = UkfOptions {
        square_root: true,
        ..UkfOptions::default()
    };
    let mut sr = Ukf::new(&model, &First, &x0(), Covariance::scalar(N, 1.0), sq).unwrap();
    assert!(matches!(
        sr.set_covariance_factor(factor().as_ref()),
        Err(FilterError::InvalidParameter { .. })
    ));
}
