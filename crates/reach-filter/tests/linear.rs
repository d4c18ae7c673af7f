//! On a linear-Gaussian model every sigma-point scheme (standard and square-root form) equals
//! the exact Kalman filter, including updates with missing rows.

use crate::common;
use common::*;
use faer::Mat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use reach_filter::{Covariance, SigmaScheme, Ukf, UkfOptions};

fn schemes() -> Vec<SigmaScheme> {
    vec![
        SigmaScheme::Paper {
            n_sigma: 3f64.sqrt(),
        },
        SigmaScheme::Paper { n_sigma: 2.0 },
        SigmaScheme::Paper { n_sigma: 1.5 },
        SigmaScheme::Julier { kappa: 0.0 },
        SigmaScheme::Julier { kappa: -1.0 },
        SigmaScheme::Julier { kappa: 2.0 },
        SigmaScheme::Merwe {
            alpha: 1e-2,
            beta: 2.0,
            kappa: 0.0,
        },
        SigmaScheme::Merwe {
            alpha: 0.5,
            beta: 2.0,
            kappa: 0.0,
        },
        SigmaScheme::Merwe {
            alpha: 1.0,
            beta: 0.0,
            kappa: 1.0,
        },
    ]
}

fn model() -> Linear {
    let dt = 0.1;
    Linear {
        f: vec![
            vec![1.0, 0.0, dt, 0.0],
            vec![0.0, 1.0, 0.0, dt],
            vec![0.0, 0.0, 1.0, 0.05],
            vec![0.0, 0.0, -0.05, 1.0],
        ],
        h: vec![
            vec![1.0, 0.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0, 0.0],
            vec![0.5, 0.0, 1.0, -0.3],
        ],
    }
}

fn run(scheme: SigmaScheme, square_root: bool) -> f64 {
    let lin = model();
    let n = 4;
    let x0 = [1.0, -2.0, 0.5, 0.3];
    let p0m = Mat::from_fn(n, n, |i, j| if i == j { 2.0 + i as f64 } else { 0.3 });
    let q = Covariance::Full(cv_q(0.1, 0.5));
    let r = Covariance::Diagonal(vec![0.2, 0.3, 0.1]);
    let mut ukf = Ukf::new(
        &lin,
        &lin,
        &x0,
        p0m.clone(),
        UkfOptions {
            scheme,
            square_root,
            ..Default::default()
        },
    )
    .unwrap();
    let mut kf = Kf {
        x: x0.to_vec(),
        p: mat_to_m(p0m.as_ref()),
    };
    let qm = to_m(&q);
    let rm = to_m(&r);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst: f64 = 0.0;
    for k in 0..100 {
        ukf.predict(&lin, k as f64 * 0.1, 0.1, &q).unwrap();
        kf.predict(&lin.f, &qm);
        let z: Vec<f64> = (0..3)
            .map(|_| {
                let e: f64 = StandardNormal.sample(&mut rng);
                3.0 * e
            })
            .collect();
        // Multi-rate: row 2 only every third step, row 0 missing every fifth; step 13 empty.
        let present = [k % 5 != 0 && k != 13, k != 13, k % 3 == 0 && k != 13];
        let inn = ukf.update(&lin, k as f64 * 0.1, &z, &present, &r).unwrap();
        let nis = kf.update(&lin.h, &rm, &z, &present);
        assert_eq!(inn.dof, present.iter().filter(|&&p| p).count());
        worst = worst.max((inn.nis - nis).abs() / nis.abs().max(1.0));
        for i in 0..n {
            worst = worst.max((ukf.state()[i] - kf.x[i]).abs() / kf.x[i].abs().max(1.0));
            for j in 0..n {
                let a = ukf.covariance()[(i, j)];
                let b = kf.p[i][j];
                worst = worst.max((a - b).abs() / b.abs().max(1.0));
                assert_eq!(a, ukf.covariance()[(j, i)], "P must be exactly symmetric");
            }
        }
    }
    worst
}

#[test]
fn every_scheme_equals_the_kalman_filter() {
    for s in schemes() {
        let e = run(s, false);
        println!("{s:?}: worst relative difference {e:.3e}");
        assert!(e < 1e-10, "{s:?}: {e}");
    }
}

#[test]
fn square_root_form_equals_the_kalman_filter() {
    for s in schemes() {
        let e = run(s, true);
        println!("{s:?} (square root): worst relative difference {e:.3e}");
        assert!(e < 1e-10, "{s:?}: {e}");
    }
}

/// With alpha = 1e-3 the sigma points sit 1e-3 standard deviations from the mean, so storing
/// them in f64 loses ~3 digits and `W_i ~ 1e5` amplifies the rounding of the mean: the
/// agreement is ~1e-9 instead of ~1e-14. This is a property of the scheme, not of the filter.
#[test]
fn tiny_alpha_merwe_is_exact_up_to_its_conditioning() {
    let s = SigmaScheme::Merwe {
        alpha: 1e-3,
        beta: 2.0,
        kappa: 0.0,
    };
    let e = run(s, false).max(run(s, true));
    println!("alpha = 1e-3: worst relative difference {e:.3e}");
    assert!(e < 1e-8, "{e}");
}

#[test]
fn weights_are_inspectable_and_equivalent() {
    let n = 5;
    // Paper form is Julier with kappa = n_sigma^2 - n.
    let ns = 2.5;
    let a = SigmaScheme::Paper { n_sigma: ns }.weights(n).unwrap();
    let b = SigmaScheme::Julier {
        kappa: ns * ns - n as f64,
    }
    .weights(n)
    .unwrap();
    assert!((a.gamma - b.gamma).abs() < 1e-15);
    assert!((a.wm0 - b.wm0).abs() < 1e-15 && (a.wi - b.wi).abs() < 1e-15);
    // n_sigma = sqrt(n) gives W_0 = 0.
    let c = SigmaScheme::Paper {
        n_sigma: (n as f64).sqrt(),
    }
    .weights(n)
    .unwrap();
    assert!(c.wm0.abs() < 1e-15);
    for s in schemes() {
        let w = s.weights(n).unwrap();
        let sm: f64 = w.mean_weights().iter().sum();
        assert!((sm - 1.0).abs() < 1e-9, "{s:?}");
        assert!((2.0 * w.wi * w.gamma * w.gamma - 1.0).abs() < 1e-12);
        assert_eq!(w.len(), 2 * n + 1);
    }
    let m = SigmaScheme::Merwe {
        alpha: 0.5,
        beta: 2.0,
        kappa: 0.0,
    }
    .weights(n)
    .unwrap();
    let lambda = 0.25 * n as f64 - n as f64;
    assert!((m.wm0 - lambda / (n as f64 + lambda)).abs() < 1e-14);
    assert!((m.wc0 - (m.wm0 + 1.0 - 0.25 + 2.0)).abs() < 1e-14);
    assert!(SigmaScheme::Paper { n_sigma: 0.0 }.weights(n).is_err());
    assert!(SigmaScheme::Julier { kappa: -5.0 }.weights(n).is_err());
    assert!(
        SigmaScheme::Merwe {
            alpha: 0.0,
            beta: 2.0,
            kappa: 0.0
        }
        .weights(n)
        .is_err()
    );
    assert!(
        SigmaScheme::Merwe {
            alpha: f64::NAN,
            beta: 2.0,
            kappa: 0.0
        }
        .weights(n)
        .is_err()
    );
}
