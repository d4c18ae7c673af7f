//! A heading in the state crossing the ±pi cut, modelled with a closure (`FnProcess` with the
//! heading declared an angle) and with the equivalent trait implementation (the state hooks
//! written by hand): the two give the same bits, track the heading across the cut, and the
//! same closure without the declaration loses the heading there. Also: an angle index outside
//! the model's dimension is refused when the model is built.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use reach_filter::{
    Covariance, FnMeasurement, FnProcess, ProcessModel, Ukf, UkfOptions, Weights, circular_mean,
    weighted_mean, wrap_angle,
};

/// Compass noise on each component of the heading's unit vector. Units: 1.
const SC: f64 = 0.05;
const STEPS: usize = 40;
/// Turn rate of the truth. Units: rad per step.
const OMEGA: f64 = 0.05;

/// `x = [theta, omega]`: the heading turns at a constant rate and is kept in `[-pi, pi)` by
/// the process itself, as a heading model usually does, so that propagated sigma points fall
/// on both sides of the cut.
fn turn(x: &[f64], dt: f64, out: &mut [f64]) {
    out[0] = wrap_angle(x[0] + dt * x[1]);
    out[1] = x[1];
}

/// The closure model's equivalent written with the traits.
struct Turn;
impl ProcessModel for Turn {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
        turn(x, dt, out);
    }
    fn state_residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        out[0] = wrap_angle(a[0] - b[0]);
        out[1] = a[1] - b[1];
    }
    fn state_mean(&self, points: &[f64], w: &Weights, out: &mut [f64]) {
        weighted_mean(points, 2, w, out);
        out[0] = circular_mean(points, 2, 0, w);
    }
}

/// A compass: the heading's unit vector (smooth across the cut, so only the state hooks
/// matter).
#[allow(clippy::type_complexity)] // a closure's type cannot be named
fn compass() -> FnMeasurement<impl Fn(&[f64], f64, &mut [f64]) + Sync> {
    FnMeasurement::new(2, |x, _t, out| {
        let (s, c) = x[0].sin_cos();
        out[0] = c;
        out[1] = s;
    })
}

struct Run {
    /// Largest |heading error| after the first five steps. Units: rad.
    max_err: f64,
    /// Largest |heading error| over the filter's own heading sd after the first five steps.
    max_z: f64,
    /// Largest heading sd of the filter after the first five steps. Units: rad.
    max_sd: f64,
    /// The bits of every step's posterior mean, variances and NIS.
    bits: Vec<u64>,
}

fn run<P: ProcessModel>(process: &P, parallel: bool) -> Run {
    run_seeded(process, parallel, 3)
}

fn run_seeded<P: ProcessModel>(process: &P, parallel: bool, seed: u64) -> Run {
    let h = compass();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, SC).unwrap();
    // Starts 0.2 rad short of the cut (crossed at step 4) and ends 1.3 rad past it.
    let mut theta = std::f64::consts::PI - 0.2;
    let mut ukf = Ukf::new(
        process,
        &h,
        &[theta - 0.1, 0.0],
        Covariance::Diagonal(vec![0.04, 0.01]),
        UkfOptions {
            parallel,
            ..Default::default()
        },
    )
    .unwrap();
    let q = Covariance::Diagonal(vec![1e-6, 1e-6]);
    let r = Covariance::scalar(2, SC * SC);
    let (mut max_err, mut max_z, mut max_sd, mut bits) = (0.0_f64, 0.0_f64, 0.0_f64, Vec::new());
    for k in 0..STEPS {
        theta = wrap_angle(theta + OMEGA);
        let z = [
            theta.cos() + noise.sample(&mut rng),
            theta.sin() + noise.sample(&mut rng),
        ];
        ukf.predict(process, k as f64, 1.0, &q).unwrap();
        let inn = ukf.update(&h, k as f64, &z, &[true; 2], &r).unwrap();
        bits.extend(ukf.state().iter().map(|v| v.to_bits()));
        bits.extend((0..2).map(|i| ukf.variance(i).to_bits()));
        bits.push(inn.nis.to_bits());
        if k >= 5 {
            let err = wrap_angle(ukf.state()[0] - theta).abs();
            let sd = ukf.variance(0).sqrt();
            max_err = max_err.max(err);
            max_z = max_z.max(err / sd);
            max_sd = max_sd.max(sd);
        }
    }
    assert!(theta < -1.0, "the run must cross the cut");
    Run {
        max_err,
        max_z,
        max_sd,
        bits,
    }
}

#[allow(clippy::type_complexity)] // a closure's type cannot be named
fn closure_turn() -> FnProcess<impl Fn(&[f64], f64, f64, &mut [f64]) + Sync> {
    FnProcess::new(2, |x, _t, dt, out| turn(x, dt, out))
}

#[test]
fn a_declared_angle_state_gives_the_bits_of_the_trait_hooks() {
    let declared = closure_turn().angles(&[0]);
    for parallel in [false, true] {
        let want = run(&Turn, parallel);
        let got = run(&declared, parallel);
        assert_eq!(got.bits.len(), 5 * STEPS);
        assert!(got.bits == want.bits, "parallel {parallel}");
    }
    assert!(run(&declared, false).bits == run(&declared, true).bits);
}

/// Seeds of [`a_declared_angle_state_tracks_the_heading_across_the_cut`]: 20 runs of 40 steps,
/// well under a millisecond in all.
const SEEDS: std::ops::Range<u64> = 3..23;

#[test]
fn a_declared_angle_state_tracks_the_heading_across_the_cut() {
    let mut worst_plain = 0.0_f64;
    for seed in SEEDS {
        let good = run_seeded(&closure_turn().angles(&[0]), false, seed);
        let plain = run_seeded(&closure_turn(), false, seed);
        println!(
            "seed {seed}: heading error after acquisition: declared {:.4} rad ({:.2} sd, sd <= {:.4} rad), undeclared {:.4} rad",
            good.max_err, good.max_z, good.max_sd, plain.max_err
        );
        // Declared, the filter is consistent across the cut: its heading error stays within 5 of
        // its own sds at every step (a normal draw leaves 5 sd with probability 6e-7, so 35
        // steps with 2e-5 per run), and that sd is below one compass component's (after five
        // fixes with an unknown rate about SC / sqrt(2), the same on every seed: the covariance
        // does not depend on the draws). A fixed 0.1 rad, the bound once used, is 2.8 of those
        // sds and was exceeded on 23 of 2000 fresh seeds (largest 0.139 rad; the largest error
        // in sds, on any of them, 4.1).
        assert!(good.max_sd < SC, "seed {seed}: sd {:.4} rad", good.max_sd);
        assert!(
            good.max_z < 5.0,
            "seed {seed}: {:.4} rad, {:.2} sd",
            good.max_err,
            good.max_z
        );
        worst_plain = worst_plain.max(plain.max_err);
    }
    // Undeclared, the plain mean of points on both sides of the cut lies near 0, pi away, but
    // only on the runs whose sigma points straddle the cut as it is crossed: 901 of 2000 fresh
    // seeds ended more than 1 rad off (others as little as 0.02 rad). So the claim is about
    // the set: that none of 20 runs loses the heading has probability about 0.55^20 = 6e-6.
    assert!(
        worst_plain > 1.0,
        "undeclared, no run of {SEEDS:?} lost the heading: worst {worst_plain:.4} rad"
    );
}

#[test]
#[should_panic(expected = "measurement row 2 declared as an angle, but the dimension is 2")]
fn an_angle_row_outside_the_measurement_is_refused() {
    let _ = compass().angles(&[2]);
}

#[test]
#[should_panic(expected = "state component 5 declared as an angle, but the dimension is 2")]
fn an_angle_state_outside_the_state_is_refused() {
    let _ = closure_turn().angles(&[0, 5]);
}
