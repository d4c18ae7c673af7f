//! A user-defined sigma-point set through the `SigmaPoints` trait: Julier's set written from
//! its formulas reproduces the built-in `SigmaScheme::Julier` run to 1e-12 (standard,
//! square-root and low-rank predicts), and a set that breaks the weight identities is refused.

use crate::common;
use common::{RangeBearing, cv_q};
use faer::Mat;
use reach_filter::{Covariance, FilterError, SigmaPoints, SigmaScheme, Ukf, UkfOptions, Weights};

/// Julier, Uhlmann and Durrant-Whyte (1995): `X_i = x ± sqrt(n + kappa) L[:, i]`,
/// `W_0 = kappa / (n + kappa)`, `W_i = 1 / (2 (n + kappa))`.
struct MyJulier {
    kappa: f64,
}
impl SigmaPoints for MyJulier {
    fn weights(&self, n: usize) -> Result<Weights, FilterError> {
        let c = n as f64 + self.kappa;
        Ok(Weights::symmetric(
            n,
            c.sqrt(),
            self.kappa / c,
            self.kappa / c,
            1.0 / (2.0 * c),
        ))
    }
}

/// Weights that do not sum to one.
struct Broken;
impl SigmaPoints for Broken {
    fn weights(&self, n: usize) -> Result<Weights, FilterError> {
        Ok(Weights::symmetric(n, 1.0, 0.5, 0.5, 0.5))
    }
}

fn run<S: SigmaPoints>(scheme: S, square_root: bool, low_rank: bool) -> (Vec<f64>, Mat<f64>) {
    let m = RangeBearing { dt: 1.0 };
    let opts = UkfOptions {
        square_root,
        ..Default::default()
    }
    .with_sigma_points(scheme);
    let mut u = Ukf::new(
        &m,
        &m,
        &[100.0, 50.0, 1.0, -0.5],
        Covariance::Diagonal(vec![10.0, 10.0, 1.0, 1.0]),
        opts,
    )
    .unwrap();
    let q = Covariance::Full(cv_q(1.0, 0.01));
    let r = Covariance::Diagonal(vec![1.0, 4e-6]);
    let lr = Mat::from_fn(4, 2, |i, j| if i % 2 == j { 1.0 } else { 0.1 });
    for k in 0..20 {
        let kf = k as f64;
        if low_rank && k % 5 == 0 {
            u.set_covariance_factor(lr.as_ref()).unwrap();
        }
        u.predict(&m, kf, 1.0, &q).unwrap();
        let (px, py) = (100.0 + kf, 50.0 - 0.5 * kf);
        let z = [px.hypot(py) + 0.3 * (kf * 0.7).sin(), py.atan2(px)];
        u.update(&m, kf, &z, &[true, k % 4 != 3], &r).unwrap();
    }
    (u.state().to_vec(), u.covariance().to_owned())
}

#[test]
fn a_user_defined_julier_set_matches_the_built_in_one() {
    for kappa in [0.0, 1.0, -1.0] {
        for (sr, lr) in [(false, false), (true, false), (false, true)] {
            let (x1, p1) = run(SigmaScheme::Julier { kappa }, sr, lr);
            let (x2, p2) = run(MyJulier { kappa }, sr, lr);
            let mut worst = 0.0_f64;
            for i in 0..4 {
                worst = worst.max((x1[i] - x2[i]).abs() / (1.0 + x1[i].abs()));
                for j in 0..4 {
                    worst = worst.max((p1[(i, j)] - p2[(i, j)]).abs() / (1.0 + p1[(i, j)].abs()));
                }
            }
            println!(
                "kappa {kappa}, sqrt {sr}, low-rank {lr}: largest relative difference {worst:.1e}"
            );
            assert!(worst <= 1e-12, "kappa {kappa}: {worst:e}");
        }
    }
    // The set is really used: a different kappa gives a different (if close) estimate.
    let (a, _) = run(MyJulier { kappa: 0.0 }, false, false);
    let (b, _) = run(MyJulier { kappa: 2.0 }, false, false);
    assert!(a.iter().zip(&b).any(|(p, q)| p != q));
}

#[test]
fn a_set_that_breaks_the_weight_identities_is_refused() {
    let m = RangeBearing { dt: 1.0 };
    let e = Ukf::new(
        &m,
        &m,
        &[0.0; 4],
        Covariance::Diagonal(vec![1.0; 4]),
        UkfOptions::default().with_sigma_points(Broken),
    )
    .err()
    .expect("weights summing to 4.5 must be refused");
    assert!(
        matches!(
            e,
            FilterError::InvalidParameter {
                name: "sigma.wm0",
                ..
            }
        ),
        "{e:?}"
    );
    println!("{e}");
}
