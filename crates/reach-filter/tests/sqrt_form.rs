//! The square-root form equals the standard form on a well-conditioned problem and survives
//! an ill-conditioned one where the standard form loses positive definiteness.

use crate::common;
use common::*;
use faer::Mat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use reach_filter::{Covariance, FilterError, SigmaScheme, Ukf, UkfOptions};

fn opts(sr: bool) -> UkfOptions {
    UkfOptions {
        scheme: SigmaScheme::Merwe {
            alpha: 1.0,
            beta: 2.0,
            kappa: 0.0,
        },
        square_root: sr,
        ..Default::default()
    }
}

#[test]
fn square_root_equals_standard_on_a_well_conditioned_nonlinear_problem() {
    let model = RangeBearing { dt: 1.0 };
    let x0 = [1000.0, 800.0, 2.0, -1.0];
    let p0 = Mat::from_fn(4, 4, |i, j| {
        if i != j {
            0.5
        } else if i < 2 {
            30.0
        } else {
            1.0
        }
    });
    let mut a = Ukf::new(&model, &model, &x0, p0.clone(), opts(false)).unwrap();
    let mut b = Ukf::new(&model, &model, &x0, p0, opts(true)).unwrap();
    let q = Covariance::Full(cv_q(1.0, 0.05));
    let r = Covariance::Diagonal(vec![4.0, 1e-5]);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut worst: f64 = 0.0;
    for k in 0..200 {
        a.predict(&model, k as f64, 1.0, &q).unwrap();
        b.predict(&model, k as f64, 1.0, &q).unwrap();
        let z = [
            1280.0
                + 2.0 * k as f64
                + 2.0 * {
                    let g: f64 = StandardNormal.sample(&mut rng);
                    g
                },
            0.67 - 0.001 * k as f64
                + 0.003 * {
                    let g: f64 = StandardNormal.sample(&mut rng);
                    g
                },
        ];
        let present = [true, k % 3 != 0];
        let ia = a.update(&model, k as f64, &z, &present, &r).unwrap();
        let ib = b.update(&model, k as f64, &z, &present, &r).unwrap();
        worst = worst.max((ia.nis - ib.nis).abs() / ia.nis.max(1.0));
        for i in 0..4 {
            worst = worst.max((a.state()[i] - b.state()[i]).abs() / a.state()[i].abs().max(1.0));
            for j in 0..4 {
                let (pa, pb) = (a.covariance()[(i, j)], b.covariance()[(i, j)]);
                worst = worst.max((pa - pb).abs() / pa.abs().max(1.0));
            }
        }
    }
    println!("square root vs standard, 200 steps: worst relative difference {worst:.3e}");
    assert!(worst < 1e-9);
}

/// Exact posterior of a linear problem in information form, `(P^-1 + H^T R^-1 H)^-1`, which
/// is well conditioned here.
fn info_posterior(p: &M, h: &M, r: &M) -> M {
    let ri = inv(r);
    inv(&add(&inv(p), &mul(&mul(&tr(h), &ri), h), 1.0))
}

#[test]
fn square_root_survives_an_ill_conditioned_update_where_the_standard_form_fails() {
    // Three states with a large, correlated prior, measured through a mixing H by a very
    // precise sensor: P^+ is ~1e-12 next to P^- ~ 1e6, so `P^- - K S K^T` is pure cancellation.
    let lin = Linear {
        f: vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ],
        h: vec![
            vec![1.0, 0.3, -0.2],
            vec![0.1, 1.0, 0.4],
            vec![-0.3, 0.2, 1.0],
        ],
    };
    let p0 = Mat::from_fn(3, 3, |i, j| if i == j { 1e6 } else { 4e5 });
    let x0 = [0.0, 0.0, 0.0];
    let r = Covariance::Diagonal(vec![1e-12, 1e-12, 1e-12]);
    let q = Covariance::Diagonal(vec![0.0, 0.0, 0.0]);
    let z = [1.0, 2.0, 3.0];
    let all = [true, true, true];

    let mut std_form = Ukf::new(&lin, &lin, &x0, p0.clone(), opts(false)).unwrap();
    let mut std_failed = None;
    for k in 0..20 {
        let res = std_form
            .predict(&lin, 0.0, 1.0, &q)
            .and_then(|_| std_form.update(&lin, 0.0, &z, &all, &r));
        if let Err(e) = res {
            std_failed = Some((k, e));
            break;
        }
    }
    println!("standard form: {std_failed:?}");
    let (_, e) = std_failed.expect("the standard form should fail on this problem");
    assert!(matches!(e, FilterError::NotPositiveDefinite { .. }));
    assert!(std_form.state().iter().all(|v| v.is_finite()));

    let mut sr = Ukf::new(&lin, &lin, &x0, p0.clone(), opts(true)).unwrap();
    let mut p_ref = mat_to_m(p0.as_ref());
    let rm = to_m(&r);
    for _ in 0..20 {
        sr.predict(&lin, 0.0, 1.0, &q).unwrap();
        sr.update(&lin, 0.0, &z, &all, &r).unwrap();
        p_ref = info_posterior(&p_ref, &lin.h, &rm);
    }
    let p = sr.covariance();
    let mut worst: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            worst = worst.max(
                (p[(i, j)] - p_ref[i][j]).abs()
                    / p_ref[i][i].abs().sqrt()
                    / p_ref[j][j].abs().sqrt(),
            );
        }
    }
    // The estimate solves H x = z.
    let hx: Vec<f64> = lin
        .h
        .iter()
        .map(|row| row.iter().zip(sr.state()).map(|(a, b)| a * b).sum())
        .collect();
    println!(
        "square-root form after 20 updates: P error (correlation units) {worst:.3e}, H x = {hx:?}"
    );
    assert!(worst < 1e-3);
    for (a, b) in hx.iter().zip(&z) {
        assert!((a - b).abs() < 1e-5);
    }
    let l = sr.covariance_factor();
    for i in 0..3 {
        assert!(l[(i, i)] > 0.0);
    }
}
