//! A failed predict, update or set_covariance leaves the filter exactly as it was, in every
//! mode (standard, square-root, low-rank, parallel): the failure is injected (NaN from `f` or
//! `h`, an indefinite `R`, `Q` or `P`), the full observable state is compared bit for bit with
//! the state before the call, and the next good steps are compared bit for bit with a twin
//! filter that never saw the failure.

use faer::Mat;
use reach_filter::{
    Covariance, FilterError, FilterStats, MeasurementModel, ProcessModel, SigmaScheme, Ukf,
    UkfOptions,
};

/// Three coupled nonlinear states, two measurements; `nan` makes `f` and `h` return NaN.
struct Flaky {
    nan: bool,
}
impl ProcessModel for Flaky {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        3
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
        out[0] = x[0] + dt * x[1];
        out[1] = x[1] + dt * (0.2 * x[2].sin() - 0.1 * x[1]);
        out[2] = 0.9 * x[2] + 0.1 * x[0].cos();
        if self.nan {
            out[1] = f64::NAN;
        }
    }
}
impl MeasurementModel for Flaky {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
        out[0] = x[0] + 0.1 * x[2] * x[2];
        out[1] = x[1].atan2(1.0 + x[2] * x[2]);
        if self.nan {
            out[0] = f64::NAN;
        }
    }
}

const GOOD: Flaky = Flaky { nan: false };
const BAD: Flaky = Flaky { nan: true };

/// Everything a caller can observe, as bits.
#[derive(Debug, PartialEq)]
struct Snapshot {
    x: Vec<u64>,
    p: Vec<u64>,
    l: Vec<u64>,
    innovation: Vec<u64>,
    s: Vec<u64>,
    rows: Vec<usize>,
    counts: [u64; 3],
}

fn bits(m: faer::MatRef<'_, f64>) -> Vec<u64> {
    let mut v = Vec::new();
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            v.push(m[(i, j)].to_bits());
        }
    }
    v
}

fn snap(u: &Ukf<Flaky, Flaky>) -> Snapshot {
    let st: &FilterStats = u.stats();
    Snapshot {
        x: u.state().iter().map(|v| v.to_bits()).collect(),
        p: bits(u.covariance()),
        l: bits(u.covariance_factor()),
        innovation: u.innovation().iter().map(|v| v.to_bits()).collect(),
        s: bits(u.innovation_covariance()),
        rows: u.present_rows().to_vec(),
        counts: [st.predicts, st.updates, st.jitter_retries],
    }
}

fn q() -> Covariance {
    Covariance::Diagonal(vec![1e-3, 2e-3, 1e-3])
}
fn r() -> Covariance {
    Covariance::Diagonal(vec![0.01, 0.02])
}
/// Indefinite (a 2x2 block with off-diagonal larger than the diagonal).
fn indefinite(n: usize) -> Covariance {
    Covariance::Full(Mat::from_fn(n, n, |i, j| if i == j { 0.01 } else { 1.0 }))
}
fn factor() -> Mat<f64> {
    Mat::from_fn(3, 2, |i, j| 0.1 * (1 + i + 2 * j) as f64)
}

fn filter(opts: &UkfOptions) -> Ukf<Flaky, Flaky> {
    Ukf::new(
        &GOOD,
        &GOOD,
        &[0.3, -0.2, 0.5],
        Covariance::Diagonal(vec![0.2, 0.1, 0.3]),
        opts.clone(),
    )
    .unwrap()
}

fn good_step(u: &mut Ukf<Flaky, Flaky>, k: usize) {
    let t = k as f64 * 0.1;
    u.predict(&GOOD, t, 0.1, &q()).unwrap();
    let z = [0.3 + 0.01 * k as f64, -0.1];
    let present = [true, k % 3 != 1];
    u.update(&GOOD, t, &z, &present, &r()).unwrap();
}

/// One failing call.
type Failure = (
    &'static str,
    fn(&mut Ukf<Flaky, Flaky>) -> Result<(), FilterError>,
);

fn failures(square_root: bool) -> Vec<Failure> {
    let mut v: Vec<Failure> = vec![
        ("predict: NaN from f", |u| u.predict(&BAD, 1.0, 0.1, &q())),
        ("update: NaN from h", |u| {
            u.update(&BAD, 1.0, &[0.3, 0.0], &[true, true], &r())
                .map(|_| ())
        }),
        ("update: indefinite R", |u| {
            u.update(&GOOD, 1.0, &[0.3, 0.0], &[true, true], &indefinite(2))
                .map(|_| ())
        }),
        ("update: NaN in z", |u| {
            u.update(&GOOD, 1.0, &[f64::NAN, 0.0], &[true, true], &r())
                .map(|_| ())
        }),
        ("set_covariance: indefinite P", |u| {
            u.set_covariance(indefinite(3))
        }),
    ];
    if square_root {
        // Only the square-root form factorises Q.
        v.push(("predict: indefinite Q", |u| {
            u.predict(&GOOD, 1.0, 0.1, &indefinite(3))
        }));
    }
    v
}

/// In mode `opts` (with a pending low-rank factor when `low_rank`): every failure leaves the
/// snapshot unchanged and counts one failure; afterwards two good steps equal the twin's.
fn check(name: &str, opts: UkfOptions, low_rank: bool) {
    let mut a = filter(&opts);
    let mut twin = filter(&opts);
    for k in 0..3 {
        good_step(&mut a, k);
        good_step(&mut twin, k);
    }
    if low_rank {
        a.set_covariance_factor(factor().as_ref()).unwrap();
        twin.set_covariance_factor(factor().as_ref()).unwrap();
    }
    let before = snap(&a);
    assert_eq!(before, snap(&twin));
    let fails = failures(opts.square_root);
    let mut steps_failed = 0;
    for (what, fail) in &fails {
        assert!(fail(&mut a).is_err(), "{name}: {what} must fail");
        assert_eq!(snap(&a), before, "{name}: {what} changed the filter");
        // `failures` counts failed predicts and updates (not set_covariance).
        if !what.starts_with("set_") {
            steps_failed += 1;
        }
        assert_eq!(a.stats().failures, steps_failed, "{name}: {what}");
    }
    assert_eq!(twin.stats().failures, 0);
    for k in 3..5 {
        good_step(&mut a, k);
        good_step(&mut twin, k);
        assert_eq!(snap(&a), snap(&twin), "{name}: step {k} after the failures");
    }
    println!(
        "{name}: {} injected failures, state and next steps bit-identical",
        fails.len()
    );
}

fn opts(square_root: bool, parallel: bool) -> UkfOptions {
    UkfOptions {
        scheme: SigmaScheme::Merwe {
            alpha: 1.0,
            beta: 2.0,
            kappa: 0.0,
        },
        square_root,
        parallel,
        ..Default::default()
    }
}

#[test]
fn failed_steps_leave_the_standard_form_unchanged() {
    check("standard", opts(false, false), false);
}

#[test]
fn failed_steps_leave_the_square_root_form_unchanged() {
    check("square-root", opts(true, false), false);
}

#[test]
fn failed_steps_leave_a_pending_low_rank_factor_unchanged() {
    check("low-rank", opts(false, false), true);
}

#[test]
fn failed_steps_leave_the_parallel_modes_unchanged() {
    check("parallel", opts(false, true), false);
    check("parallel square-root", opts(true, true), false);
    check("parallel low-rank", opts(false, true), true);
}

/// The defect of issue 17: an update that fails right after `set_covariance_factor` must not
/// overwrite the factor the next predict draws from. The twin predicts from the factor
/// directly; the filter that saw the failed update must predict the same bits.
#[test]
fn failed_update_after_set_covariance_factor_keeps_the_low_rank_predict() {
    let o = opts(false, false);
    let mut a = filter(&o);
    let mut twin = filter(&o);
    for u in [&mut a, &mut twin] {
        good_step(u, 0);
        u.set_covariance_factor(factor().as_ref()).unwrap();
    }
    assert!(
        a.update(&BAD, 0.1, &[0.3, 0.0], &[true, true], &r())
            .is_err()
    );
    a.predict(&GOOD, 0.1, 0.1, &q()).unwrap();
    twin.predict(&GOOD, 0.1, 0.1, &q()).unwrap();
    assert_eq!(snap(&a), snap(&twin));
}
