//! After the first step, `predict` and `update` allocate nothing (serial mode). This binary
//! installs a counting global allocator, so it holds only this test.
mod common;
#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use common::{Chain, Radar, RangeBearing, fn_cv, fn_radar};
use counting_alloc::{assert_counting, counted};

use faer::Mat;
use reach_filter::{
    Covariance, JitterPolicy, MeasurementModel, ProcessModel, SigmaScheme, Ukf, UkfOptions,
};

fn count_steps(n: usize, m: usize, square_root: bool) -> usize {
    count_steps_with(n, m, square_root, false)
}

/// `low_rank`: before every predict the covariance is replaced by a rank-3 factor (the
/// low-rank predict of `Ukf::set_covariance_factor`).
fn count_steps_with(n: usize, m: usize, square_root: bool, low_rank: bool) -> usize {
    let model = Chain { n, m };
    let x0: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
    let p0 = Mat::from_fn(n, n, |i, j| if i == j { 0.5 } else { 0.0 });
    let q = Covariance::Diagonal(vec![1e-4; n]);
    let r = Covariance::Diagonal(vec![0.01; m]);
    let mut ukf = Ukf::new(
        &model,
        &model,
        &x0,
        p0,
        UkfOptions {
            scheme: SigmaScheme::Paper {
                n_sigma: ((n + 1) as f64).sqrt(),
            },
            parallel: false,
            jitter: Some(JitterPolicy::relative(1e-9)),
            bounds: vec![(n - 1, -0.5, 1.5)],
            square_root,
        },
    )
    .unwrap();
    // A measurement consistent with the state (h at x0, slightly offset).
    let mut z = vec![0.0; m];
    reach_filter::MeasurementModel::h(&model, &mut (), &x0, 0.0, &mut z);
    for (j, v) in z.iter_mut().enumerate() {
        *v += 0.01 * (j % 3) as f64;
    }
    let masks: Vec<Vec<bool>> = vec![
        vec![true; m],
        (0..m).map(|j| j % 2 == 0).collect(),
        vec![false; m],
        (0..m).map(|j| j != 1).collect(),
    ];
    let factor = Mat::from_fn(n, 3, |i, j| if i % 3 == j { 0.3 } else { 0.01 });
    let mut step = |k: usize| {
        let t = k as f64 * 0.01;
        if low_rank {
            ukf.set_covariance_factor(factor.as_ref()).unwrap();
        }
        ukf.predict(&model, t, 0.01, &q).unwrap();
        let inn = ukf
            .update(&model, t, &z, &masks[k % masks.len()], &r)
            .unwrap();
        std::hint::black_box(inn);
    };
    // The first step runs outside the count: faer's matrix kernels read the CPU cache sizes
    // from /sys once per process (a lazily initialised static), and which kernel a product
    // takes (and so which cache is read first) depends on the CPU. That is one-time process
    // set-up, not per-sample work.
    step(0);
    counted(|| {
        for k in 1..13 {
            step(k);
        }
    })
}

/// The range-bearing tracker with the measurement hooks (wrapped residual, circular mean),
/// as trait models or as closure models.
fn count_steps_hooks(square_root: bool, closures: bool) -> usize {
    if closures {
        count_steps_models(&fn_cv(), &fn_radar().angles(&[1]), square_root)
    } else {
        count_steps_models(
            &RangeBearing { dt: 1.0 },
            &Radar { hooks: true },
            square_root,
        )
    }
}

fn count_steps_models<P: ProcessModel, M: MeasurementModel>(
    cv: &P,
    radar: &M,
    square_root: bool,
) -> usize {
    let mut ukf = Ukf::new(
        cv,
        radar,
        &[-100.0, 5.0, 0.0, -1.0],
        Covariance::Diagonal(vec![1.0; 4]),
        UkfOptions {
            square_root,
            ..Default::default()
        },
    )
    .unwrap();
    let q = Covariance::Diagonal(vec![1e-3; 4]);
    let r = Covariance::Diagonal(vec![0.25, 1e-4]);
    let mut step = |k: usize| {
        let y = 5.0 - k as f64;
        let z = [(100.0_f64).hypot(y), y.atan2(-100.0)];
        ukf.predict(cv, k as f64, 1.0, &q).unwrap();
        let present = [true, k % 2 == 0];
        std::hint::black_box(ukf.update(radar, k as f64, &z, &present, &r).unwrap());
    };
    step(0);
    counted(|| {
        for k in 1..13 {
            step(k);
        }
    })
}

#[test]
fn predict_and_update_allocate_nothing() {
    assert_counting();
    for (sr, closures) in [(false, false), (true, false), (false, true), (true, true)] {
        let c = count_steps_hooks(sr, closures);
        println!(
            "range-bearing with hooks, square_root = {sr}, closures = {closures}: {c} allocations in 12 steps"
        );
        assert_eq!(c, 0, "hooks, square_root = {sr}, closures = {closures}");
    }
    for &(n, m) in &[(8, 3), (41, 5), (131, 5), (131, 25)] {
        for sr in [false, true] {
            let c = count_steps(n, m, sr);
            println!("n = {n}, m = {m}, square_root = {sr}: {c} allocations in 12 predict+update");
            assert_eq!(c, 0, "n = {n}, m = {m}, square_root = {sr}");
        }
        let c = count_steps_with(n, m, false, true);
        println!("n = {n}, m = {m}, low-rank predict: {c} allocations in 12 factor+predict+update");
        assert_eq!(c, 0, "n = {n}, m = {m}, low-rank predict");
    }
}
