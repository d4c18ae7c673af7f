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

/// The spherical simplex set (n + 1 points) is exact on a linear model too; the square-root
/// form, which rotates the symmetric set's pairs, refuses it.
#[test]
fn the_simplex_set_equals_the_kalman_filter_and_the_square_root_form_refuses_it() {
    let e = run(SigmaScheme::Simplex, false);
    println!("Simplex: worst relative difference {e:.3e}");
    assert!(e < 1e-10, "{e}");
    let lin = model();
    let r = Ukf::new(
        &lin,
        &lin,
        &[0.0; 4],
        Covariance::Diagonal(vec![1.0; 4]),
        UkfOptions {
            scheme: SigmaScheme::Simplex,
            square_root: true,
            ..Default::default()
        },
    );
    let e = r.err().expect("square root with a simplex set").to_string();
    assert!(e.contains("symmetric"), "{e}");
}

/// The points themselves: `n + 1` of them, weight `1 / (n + 1)` each, all `sqrt(n)` whitened
/// standard deviations from the mean, with the mean and covariance of `(x, L L^T)` to
/// rounding, for a full lower-triangular `L` and for a general `n x r` factor.
#[test]
fn simplex_points_carry_the_mean_and_covariance() {
    use reach_filter::sigma::generate_simplex;
    let n = 7;
    let w = SigmaScheme::Simplex.weights(n).unwrap();
    assert_eq!(w.len(), n + 1);
    assert!((w.wi * (n + 1) as f64 - 1.0).abs() < 1e-15);
    assert_eq!((w.wm0, w.wc0), (w.wi, w.wi));
    let x: Vec<f64> = (0..n).map(|i| 0.3 * i as f64 - 1.0).collect();
    let l = Mat::from_fn(n, n, |i, j| match i.cmp(&j) {
        std::cmp::Ordering::Less => 0.0,
        std::cmp::Ordering::Equal => 1.0 + 0.1 * i as f64,
        std::cmp::Ordering::Greater => 0.2 * ((i * 3 + j) % 5) as f64 - 0.4,
    });
    let s = Mat::from_fn(n, 3, |i, j| ((i + 2 * j) % 4) as f64 * 0.5 - 0.7);
    for (f, lower) in [(l.as_ref(), true), (s.as_ref(), false)] {
        let r = f.ncols();
        let wr = SigmaScheme::Simplex.weights(r).unwrap();
        let mut pts = vec![0.0; n * (r + 1)];
        generate_simplex(&x, f, lower, wr.wi, &mut pts, &mut vec![0.0; n]);
        let want = f * f.transpose();
        for i in 0..n {
            let mean: f64 = (0..=r).map(|k| wr.wi * pts[k * n + i]).sum();
            assert!((mean - x[i]).abs() < 1e-12, "r {r}: mean[{i}] {mean}");
            for j in 0..n {
                let c: f64 = (0..=r)
                    .map(|k| wr.wi * (pts[k * n + i] - x[i]) * (pts[k * n + j] - x[j]))
                    .sum();
                assert!((c - want[(i, j)]).abs() < 1e-12, "r {r}: P[{i},{j}]");
            }
        }
    }
    // The radius, in whitened coordinates of L: solve L u = X - x.
    let mut pts = vec![0.0; n * (n + 1)];
    generate_simplex(&x, l.as_ref(), true, w.wi, &mut pts, &mut vec![0.0; n]);
    for k in 0..=n {
        let mut u = vec![0.0; n];
        for i in 0..n {
            let acc: f64 = (0..i).map(|j| l[(i, j)] * u[j]).sum();
            u[i] = (pts[k * n + i] - x[i] - acc) / l[(i, i)];
        }
        let radius = u.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((radius - w.gamma).abs() < 1e-12, "point {k}: {radius}");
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

/// The paired simplex set is exact on a linear model for any number of pairs, including all
/// of them (the symmetric set drawn from the reversed factor) and more than `n`.
#[test]
fn the_paired_simplex_set_equals_the_kalman_filter() {
    for pairs in [1, 2, 4, 9] {
        let s = SigmaScheme::PairedSimplex { pairs };
        let e = run(s, false);
        println!("{s:?}: worst relative difference {e:.3e}");
        assert!(e < 1e-10, "{s:?}: {e}");
        let w = s.weights(4).unwrap();
        assert_eq!(w.len(), 4 + pairs.min(4) + 1);
    }
    assert!(SigmaScheme::PairedSimplex { pairs: 0 }.weights(4).is_err());
}

/// The paired points: mean and covariance of `(x, P)`, all at `sqrt(n)` whitened standard
/// deviations, the simplex part leaving the paired coordinates at the mean, and every third
/// central moment that involves a paired coordinate zero (as for a Gaussian), while the
/// moments among the other coordinates are not (they are a simplex's).
#[test]
fn paired_points_cancel_every_third_moment_of_the_paired_coordinates() {
    use reach_filter::sigma::{generate_paired, generate_paired_factor};
    let (n, k) = (7, 2);
    let w = SigmaScheme::PairedSimplex { pairs: k }.weights(n).unwrap();
    let x: Vec<f64> = (0..n).map(|i| 0.3 * i as f64 - 1.0).collect();
    // Any lower factor with a positive diagonal is the Cholesky factor of J P J for the P below.
    let rev = Mat::from_fn(n, n, |i, j| match i.cmp(&j) {
        std::cmp::Ordering::Less => 0.0,
        std::cmp::Ordering::Equal => 1.0 + 0.1 * i as f64,
        std::cmp::Ordering::Greater => 0.2 * ((i * 3 + j) % 5) as f64 - 0.4,
    });
    let rr = &rev * rev.transpose();
    let p = Mat::from_fn(n, n, |i, j| rr[(n - 1 - i, n - 1 - j)]);
    let len = w.len();
    let mut pts = vec![0.0; n * len];
    generate_paired(&x, rev.as_ref(), &w, &mut pts, &mut vec![0.0; n]);
    // A row-major view of the same factor takes the indexed path: the same points.
    let rev_t = rev.transpose().to_owned();
    let mut pts_view = vec![0.0; n * len];
    generate_paired(&x, rev_t.transpose(), &w, &mut pts_view, &mut vec![0.0; n]);
    assert_eq!(pts, pts_view);
    let d = |q: usize, i: usize| pts[q * n + i] - x[i];
    let total: f64 = (0..len).map(|q| w.mean(q)).sum();
    assert!((total - 1.0).abs() < 1e-14, "{total}");
    for i in 0..n {
        let mean: f64 = (0..len).map(|q| w.mean(q) * d(q, i)).sum();
        assert!(mean.abs() < 1e-12, "mean[{i}] {mean}");
        for j in 0..n {
            let c: f64 = (0..len).map(|q| w.cov(q) * d(q, i) * d(q, j)).sum();
            assert!((c - p[(i, j)]).abs() < 1e-12, "P[{i},{j}] {c}");
        }
    }
    for q in 2 * k..len {
        for a in n - k..n {
            assert!(
                d(q, a).abs() < 1e-15,
                "simplex point {q} moved paired coordinate {a}"
            );
        }
    }
    let third = |a: usize, i: usize, j: usize| -> f64 {
        (0..len)
            .map(|q| w.cov(q) * d(q, a) * d(q, i) * d(q, j))
            .sum()
    };
    let mut body_third: f64 = 0.0;
    for i in 0..n {
        for j in 0..n {
            for a in n - k..n {
                assert!(third(a, i, j).abs() < 1e-12, "E[d{a} d{i} d{j}]");
            }
            for b in 0..n - k {
                body_third = body_third.max(third(b, i, j).abs());
            }
        }
    }
    assert!(
        body_third > 0.1,
        "the simplex part should carry third moments: {body_third}"
    );
    // Radius: whitened by P's Cholesky factor, every point lies sqrt(n) from the mean.
    let l = p.llt(faer::Side::Lower).unwrap();
    for q in 0..len {
        if w.mean(q) == 0.0 {
            continue;
        }
        let mut u = Mat::from_fn(n, 1, |i, _| d(q, i));
        l.L().solve_lower_triangular_in_place(u.as_mut());
        let radius = (0..n).map(|i| u[(i, 0)] * u[(i, 0)]).sum::<f64>().sqrt();
        assert!((radius - w.gamma).abs() < 1e-10, "point {q}: {radius}");
    }
    // A low-rank factor whose last k columns alone carry the last k coordinates.
    let r = 5;
    let s = Mat::from_fn(n, r, |i, j| {
        let paired_row = i >= n - k;
        let paired_col = j >= r - k;
        if paired_row != paired_col {
            0.0
        } else {
            ((i + 2 * j) % 4) as f64 * 0.5 - 0.7 + if i == j { 1.0 } else { 0.0 }
        }
    });
    let wr = SigmaScheme::PairedSimplex { pairs: k }.weights(r).unwrap();
    let mut pts = vec![0.0; n * wr.len()];
    generate_paired_factor(&x, s.as_ref(), &wr, &mut pts, &mut vec![0.0; n]);
    let want = &s * s.transpose();
    for i in 0..n {
        for j in 0..n {
            let c: f64 = (0..wr.len())
                .map(|q| wr.cov(q) * (pts[q * n + i] - x[i]) * (pts[q * n + j] - x[j]))
                .sum();
            assert!((c - want[(i, j)]).abs() < 1e-12, "low rank P[{i},{j}] {c}");
        }
    }
}

/// With the paired shape the filter keeps the factor of the reversed covariance, as
/// `Ukf::covariance_factor` says: `P = J L L^T J`, after the initial factorisation and after an
/// update's downdate.
#[test]
fn the_paired_shape_keeps_the_reversed_factor() {
    let lin = model();
    let n = 4;
    let p0 = Mat::from_fn(n, n, |i, j| if i == j { 2.0 + i as f64 } else { 0.3 });
    let mut ukf = Ukf::new(
        &lin,
        &lin,
        &[1.0, -2.0, 0.5, 0.3],
        p0,
        UkfOptions {
            scheme: SigmaScheme::PairedSimplex { pairs: 2 },
            ..Default::default()
        },
    )
    .unwrap();
    let check = |ukf: &Ukf<Linear, Linear>, when: &str| {
        let l = ukf.covariance_factor();
        let ll = l * l.transpose();
        let p = ukf.covariance();
        for i in 0..n {
            for j in 0..n {
                let rev = ll[(n - 1 - i, n - 1 - j)];
                assert!((rev - p[(i, j)]).abs() < 1e-12, "{when}: P[{i},{j}]");
            }
        }
    };
    check(&ukf, "initial");
    let q = Covariance::Full(cv_q(0.1, 0.5));
    let r = Covariance::Diagonal(vec![0.2, 0.3, 0.1]);
    ukf.predict(&lin, 0.0, 0.1, &q).unwrap();
    ukf.update(&lin, 0.1, &[0.5, -1.0, 0.2], &[true; 3], &r)
        .unwrap();
    check(&ukf, "after the update");
}
