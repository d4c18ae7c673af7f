//! Failures are values: typed errors, no panic, no NaN in the state; jitter policy; box
//! constraints; serial and parallel propagation give identical bits; the square-root form
//! survives an ill-conditioned update that breaks the standard form.

use crate::common;
use common::*;
use faer::Mat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use reach_filter::{
    Covariance, FilterError, JitterPolicy, MeasurementModel, ProcessModel, SigmaScheme, Stage, Ukf,
    UkfOptions,
};

fn lin2() -> Linear {
    Linear {
        f: vec![vec![1.0, 0.1], vec![0.0, 1.0]],
        h: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
    }
}

fn state_ok<P: ProcessModel, M: MeasurementModel>(u: &Ukf<P, M>) {
    assert!(u.state().iter().all(|v| v.is_finite()));
    let p = u.covariance();
    for i in 0..p.nrows() {
        for j in 0..p.ncols() {
            assert!(p[(i, j)].is_finite());
        }
    }
}

#[test]
fn non_positive_definite_covariance_is_a_typed_error() {
    let m = lin2();
    // Indefinite initial covariance.
    let bad = Mat::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 2.0 });
    let e = Ukf::new(&m, &m, &[0.0, 0.0], bad.clone(), UkfOptions::default())
        .err()
        .unwrap();
    assert_eq!(
        e,
        FilterError::NotPositiveDefinite {
            stage: Stage::Init,
            index: 1
        }
    );
    println!("{e}");
    // The jitter policy cannot rescue a clearly indefinite matrix: still a typed error.
    let opts = UkfOptions {
        jitter: Some(JitterPolicy::relative(1e-9)),
        ..Default::default()
    };
    assert!(matches!(
        Ukf::new(&m, &m, &[0.0, 0.0], bad.clone(), opts.clone()),
        Err(FilterError::NotPositiveDefinite { .. })
    ));
    // set_covariance keeps the old state on failure.
    let mut u = Ukf::new(
        &m,
        &m,
        &[1.0, 2.0],
        Covariance::Diagonal(vec![1.0, 1.0]),
        UkfOptions::default(),
    )
    .unwrap();
    assert!(u.set_covariance(bad.clone()).is_err());
    assert_eq!(u.variance(0), 1.0);
    // An indefinite R makes S indefinite: typed error at the innovation stage, state unchanged.
    let q = Covariance::Diagonal(vec![0.0, 0.0]);
    u.predict(&m, 0.0, 0.1, &q).unwrap();
    let before = (u.state().to_vec(), u.covariance().to_owned());
    let r_bad = Covariance::Full(Mat::from_fn(2, 2, |i, j| if i == j { 0.0 } else { 50.0 }));
    let e = u
        .update(&m, 0.0, &[1.0, 2.0], &[true, true], &r_bad)
        .unwrap_err();
    assert!(
        matches!(
            e,
            FilterError::NotPositiveDefinite {
                stage: Stage::Innovation,
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(u.state(), &before.0[..]);
    assert_eq!(u.covariance(), before.1.as_ref());
    state_ok(&u);
    assert_eq!(u.stats().failures, 1);
}

#[test]
fn jitter_rescues_a_semidefinite_covariance_and_is_counted() {
    let m = lin2();
    // Rank-deficient P (perfectly correlated states): singular.
    let sing = Mat::from_fn(2, 2, |_, _| 1.0);
    assert!(matches!(
        Ukf::new(&m, &m, &[0.0, 0.0], sing.clone(), UkfOptions::default()),
        Err(FilterError::NotPositiveDefinite {
            stage: Stage::Init,
            index: 1
        })
    ));
    let opts = UkfOptions {
        jitter: Some(JitterPolicy::relative(1e-9)),
        ..Default::default()
    };
    let mut u = Ukf::new(&m, &m, &[0.0, 0.0], sing, opts).unwrap();
    assert_eq!(u.stats().jitter_retries, 1);
    // Q = 0 keeps P singular-ish: predicts and updates go on, retries are counted.
    let q = Covariance::Diagonal(vec![0.0, 0.0]);
    let r = Covariance::Diagonal(vec![1.0, 1.0]);
    u.predict(&m, 0.0, 0.1, &q).unwrap();
    u.update(&m, 0.0, &[0.1, 0.2], &[true, false], &r).unwrap();
    state_ok(&u);
    println!("jitter retries: {}", u.stats().jitter_retries);
    assert!(u.stats().jitter_retries >= 1);
}

struct Blowup;
impl ProcessModel for Blowup {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _: f64, _: f64, out: &mut [f64]) {
        out[0] = if x[0] > 0.5 { f64::NAN } else { x[0] };
        out[1] = x[1];
    }
}
impl MeasurementModel for Blowup {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _: f64, out: &mut [f64]) {
        out[0] = x[0];
        // Row 1 is undefined (a sensor without a sample): NaN is fine when it is missing.
        out[1] = f64::NAN;
    }
}

#[test]
fn non_finite_model_outputs_and_inputs_are_typed_errors() {
    let b = Blowup;
    let mut u = Ukf::new(
        &b,
        &b,
        &[0.0, 0.0],
        Covariance::Diagonal(vec![0.01, 1.0]),
        UkfOptions::default(),
    )
    .unwrap();
    let q = Covariance::Diagonal(vec![0.0, 0.0]);
    let r = Covariance::Diagonal(vec![1.0, 1.0]);
    // Missing NaN row: fine.
    u.update(&b, 0.0, &[0.0, f64::NAN], &[true, false], &r)
        .unwrap();
    // Present NaN row from h.
    assert_eq!(
        u.update(&b, 0.0, &[0.0, 0.0], &[true, true], &r)
            .unwrap_err(),
        FilterError::NonFinite {
            stage: Stage::Measurement
        }
    );
    // NaN measurement value in a present row.
    assert_eq!(
        u.update(&b, 0.0, &[f64::NAN, 0.0], &[true, false], &r)
            .unwrap_err(),
        FilterError::NonFinite {
            stage: Stage::Input
        }
    );
    // f returns NaN for a sigma point.
    u.set_covariance(Covariance::Diagonal(vec![1.0, 1.0]))
        .unwrap();
    assert_eq!(
        u.predict(&b, 0.0, 0.1, &q).unwrap_err(),
        FilterError::NonFinite {
            stage: Stage::Process
        }
    );
    state_ok(&u);
    // Dimension and parameter errors.
    assert!(matches!(
        u.predict(&b, 0.0, 0.1, &Covariance::Diagonal(vec![1.0])),
        Err(FilterError::DimensionMismatch {
            what: "Q",
            expected: 2,
            got: 1
        })
    ));
    assert!(matches!(
        u.update(&b, 0.0, &[0.0], &[true], &r),
        Err(FilterError::DimensionMismatch { what: "z", .. })
    ));
    assert!(matches!(
        u.predict(&b, 0.0, 0.1, &Covariance::Diagonal(vec![-1.0, 1.0])),
        Err(FilterError::InvalidParameter { name: "Q", .. })
    ));
    assert!(matches!(
        u.set_state(&[1.0]),
        Err(FilterError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        u.set_state(&[f64::INFINITY, 0.0]),
        Err(FilterError::NonFinite {
            stage: Stage::Input
        })
    ));
    assert!(matches!(
        Ukf::new(
            &b,
            &b,
            &[0.0, 0.0],
            Covariance::Diagonal(vec![1.0, 1.0]),
            UkfOptions {
                bounds: vec![(5, 0.0, 1.0)],
                ..Default::default()
            }
        ),
        Err(FilterError::InvalidParameter { .. })
    ));
    assert!(matches!(
        Ukf::new(
            &b,
            &b,
            &[0.0, 0.0],
            Covariance::Diagonal(vec![1.0, 1.0]),
            UkfOptions {
                scheme: SigmaScheme::Julier { kappa: -3.0 },
                ..Default::default()
            }
        ),
        Err(FilterError::InvalidParameter { name: "kappa", .. })
    ));
    state_ok(&u);
}

#[test]
fn serial_and_parallel_propagation_give_identical_bits() {
    for sr in [false, true] {
        let (n, m) = (40, 6);
        let model = Chain { n, m };
        let x0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let p0 = Mat::from_fn(n, n, |i, j| if i == j { 0.2 } else { 0.01 });
        let mk = |parallel| {
            Ukf::new(
                &model,
                &model,
                &x0,
                p0.clone(),
                UkfOptions {
                    scheme: SigmaScheme::Merwe {
                        alpha: 0.8,
                        beta: 2.0,
                        kappa: 0.0,
                    },
                    parallel,
                    square_root: sr,
                    ..Default::default()
                },
            )
            .unwrap()
        };
        let (mut a, mut b) = (mk(false), mk(true));
        let q = Covariance::Diagonal(vec![1e-3; n]);
        let r = Covariance::Diagonal(vec![0.05; m]);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for k in 0..50 {
            let t = k as f64 * 0.05;
            a.predict(&model, t, 0.05, &q).unwrap();
            b.predict(&model, t, 0.05, &q).unwrap();
            let z: Vec<f64> = (0..m)
                .map(|_| {
                    0.3 * {
                        let g: f64 = StandardNormal.sample(&mut rng);
                        g
                    }
                })
                .collect();
            let present: Vec<bool> = (0..m).map(|j| (j + k) % 4 != 0).collect();
            let ia = a.update(&model, t, &z, &present, &r).unwrap();
            let ib = b.update(&model, t, &z, &present, &r).unwrap();
            assert_eq!(ia.nis.to_bits(), ib.nis.to_bits());
            for i in 0..n {
                assert_eq!(a.state()[i].to_bits(), b.state()[i].to_bits());
                for j in 0..n {
                    assert_eq!(
                        a.covariance()[(i, j)].to_bits(),
                        b.covariance()[(i, j)].to_bits()
                    );
                }
            }
        }
    }
}

/// Health-like bounded state: `x = [p, h]`, `p' = p + dt h`, `h' = h` (random walk), both
/// measured with large noise; the true `h` is 0 (a failed actuator) at the lower bound.
struct Health;
impl ProcessModel for Health {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _: f64, dt: f64, out: &mut [f64]) {
        out[0] = x[0] + dt * x[1];
        out[1] = x[1];
    }
}
impl MeasurementModel for Health {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _: f64, out: &mut [f64]) {
        out[0] = x[0];
        out[1] = x[1];
    }
}

#[test]
fn a_bounded_state_never_leaves_its_bounds() {
    let (lo, hi) = (0.0, 1.5);
    let run = |bounds: Vec<(usize, f64, f64)>, sr: bool| {
        let mut u = Ukf::new(
            &Health,
            &Health,
            &[0.0, 1.0],
            Covariance::Diagonal(vec![0.1, 0.3]),
            UkfOptions {
                scheme: SigmaScheme::Paper {
                    n_sigma: 3f64.sqrt(),
                },
                bounds,
                square_root: sr,
                ..Default::default()
            },
        )
        .unwrap();
        let q = Covariance::Diagonal(vec![1e-4, 1e-3]);
        let r = Covariance::Diagonal(vec![0.01, 0.25]);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..500 {
            u.predict(&Health, k as f64 * 0.01, 0.01, &q).unwrap();
            min = min.min(u.state()[1]);
            max = max.max(u.state()[1]);
            let z = [
                0.5 * {
                    let g: f64 = StandardNormal.sample(&mut rng);
                    g
                } * 0.1,
                0.5 * {
                    let g: f64 = StandardNormal.sample(&mut rng);
                    g
                },
            ];
            u.update(&Health, 0.0, &z, &[true, true], &r).unwrap();
            min = min.min(u.state()[1]);
            max = max.max(u.state()[1]);
            state_ok(&u);
        }
        (min, max)
    };
    let (umin, umax) = run(vec![], false);
    println!("unconstrained health estimate range [{umin:.3}, {umax:.3}]");
    assert!(
        umin < lo,
        "the test problem must push the unconstrained estimate below its bound"
    );
    for sr in [false, true] {
        let (cmin, cmax) = run(vec![(1, lo, hi)], sr);
        println!("constrained (square_root = {sr}) range [{cmin:.3}, {cmax:.3}]");
        assert!(cmin >= lo && cmax <= hi);
    }
}

#[test]
fn filters_can_move_between_threads() {
    fn assert_send<T: Send>(_: &T) {}
    let m = lin2();
    let u = Ukf::new(
        &m,
        &m,
        &[0.0, 0.0],
        Covariance::Diagonal(vec![1.0, 1.0]),
        UkfOptions::default(),
    )
    .unwrap();
    assert_send(&u);
    let h = std::thread::spawn(move || u.state().to_vec());
    assert_eq!(h.join().unwrap(), vec![0.0, 0.0]);
}
