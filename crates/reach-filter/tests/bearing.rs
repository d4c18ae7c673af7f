//! A target crossing the ±pi bearing cut: with the measurement hooks (wrapped residual,
//! circular mean) the estimate stays within a few noise standard deviations of the truth and
//! the NIS stays chi-square sized; with plain arithmetic the same run misreads the bearing at
//! the cut (an innovation of order pi) and, on most draws, its position error grows. The closure models
//! (`FnProcess`, `FnMeasurement` with the bearing row declared an angle) give the same bits as
//! the trait models.

use crate::common;
use common::{Radar, RangeBearing, cv_q, fn_cv, fn_radar};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use reach_filter::{
    Covariance, MeasurementModel, ProcessModel, SigmaScheme, Ukf, UkfOptions, wrap_angle,
};

const SR: f64 = 0.5; // range std [m]
const SB: f64 = 0.005; // bearing std [rad]
const STEPS: usize = 40;

struct Run {
    /// Largest position error after acquisition [m].
    max_err: f64,
    /// Largest NIS over the run.
    max_nis: f64,
    /// Position error at the end [m].
    final_err: f64,
    /// Largest |bearing innovation| after acquisition [rad].
    max_bearing_innovation: f64,
    /// The bits of every step's posterior mean, variances and NIS.
    bits: Vec<u64>,
}

/// The trait models: `Radar { hooks }`.
fn run(hooks: bool, square_root: bool, parallel: bool) -> Run {
    run_seeded(hooks, square_root, parallel, 7)
}

/// [`run`] on the noise draws of `seed`.
fn run_seeded(hooks: bool, square_root: bool, parallel: bool, seed: u64) -> Run {
    run_with(
        &RangeBearing { dt: 1.0 },
        &Radar { hooks },
        square_root,
        parallel,
        seed,
    )
}

fn run_with<P: ProcessModel, M: MeasurementModel>(
    cv: &P,
    radar: &M,
    square_root: bool,
    parallel: bool,
    seed: u64,
) -> Run {
    // West of the radar at 100 m, drifting south at 0.25 m/s across the +pi -> -pi cut
    // (at step 11), acquired with a 4 m position uncertainty: for many steps the sigma
    // points and the measurements fall on both sides of the cut.
    let mut truth = [-100.0_f64, 3.0, 0.5, -0.25];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let nr = Normal::new(0.0, SR).unwrap();
    let nb = Normal::new(0.0, SB).unwrap();
    let x0 = [truth[0] + 3.0, truth[1] - 3.0, 0.3, 0.0];
    let mut ukf = Ukf::new(
        cv,
        radar,
        &x0,
        Covariance::Diagonal(vec![16.0, 16.0, 0.25, 0.25]),
        UkfOptions {
            scheme: SigmaScheme::Merwe {
                alpha: 1.0,
                beta: 2.0,
                kappa: 0.0,
            },
            square_root,
            parallel,
            ..Default::default()
        },
    )
    .unwrap();
    let q = Covariance::Full(cv_q(1.0, 1e-3));
    let r = Covariance::Diagonal(vec![SR * SR, SB * SB]);
    let (mut max_err, mut max_nis, mut max_v) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut crossed = false;
    let mut bits = Vec::new();
    for k in 0..STEPS {
        truth[0] += truth[2];
        truth[1] += truth[3];
        let z = [
            truth[0].hypot(truth[1]) + nr.sample(&mut rng),
            wrap_angle(truth[1].atan2(truth[0]) + nb.sample(&mut rng)),
        ];
        crossed |= truth[1] < 0.0;
        ukf.predict(cv, k as f64, 1.0, &q).unwrap();
        let inn = ukf.update(radar, k as f64, &z, &[true, true], &r).unwrap();
        bits.extend(ukf.state().iter().map(|v| v.to_bits()));
        bits.extend((0..4).map(|i| ukf.variance(i).to_bits()));
        bits.push(inn.nis.to_bits());
        let err = (ukf.state()[0] - truth[0]).hypot(ukf.state()[1] - truth[1]);
        // After acquisition (the initial error is 4.2 m).
        if k >= 5 {
            max_err = max_err.max(err);
            max_v = max_v.max(ukf.innovation()[1].abs());
        }
        max_nis = max_nis.max(inn.nis);
    }
    assert!(crossed && truth[1] < -5.0, "the run must cross the cut");
    let final_err = (ukf.state()[0] - truth[0]).hypot(ukf.state()[1] - truth[1]);
    Run {
        max_err,
        max_nis,
        final_err,
        max_bearing_innovation: max_v,
        bits,
    }
}

/// At 100 m the bearing noise is 0.5 m cross-range and the range noise 0.5 m, so a filter
/// that handles the cut keeps the position error after acquisition within 3 sigma of either
/// measurement alone. With dof 2 a NIS above 25 has probability 4e-6 per step.
const TOL_POS: f64 = 1.5;
const TOL_NIS: f64 = 25.0;
/// The smallest bearing innovation that counts as misreading the cut (see
/// [`hooks_track_across_the_bearing_cut_and_plain_arithmetic_does_not`]). Units: rad.
const PLAIN_MIN_INNOVATION: f64 = 0.5;

/// A run that handles the cut: bearing innovations within 6 sigma, position within
/// [`TOL_POS`], NIS within [`TOL_NIS`].
fn assert_tracks(good: &Run) {
    assert!(
        good.max_bearing_innovation < 6.0 * SB,
        "{:.4}",
        good.max_bearing_innovation
    );
    assert!(good.max_err < TOL_POS, "{:.3} m", good.max_err);
    assert!(good.max_nis < TOL_NIS, "{:.2}", good.max_nis);
}

#[test]
fn hooks_track_across_the_bearing_cut_and_plain_arithmetic_does_not() {
    for (sr, par) in [(false, false), (true, false), (false, true)] {
        let good = run(true, sr, par);
        println!(
            "hooks, sqrt {sr}, parallel {par}: max error {:.3} m, final {:.3} m, max NIS {:.2}, max |v_b| {:.4} rad",
            good.max_err, good.final_err, good.max_nis, good.max_bearing_innovation
        );
        assert_tracks(&good);
    }
    let plain = run(false, false, false);
    println!(
        "plain: max error {:.3} m, final {:.3} m, max NIS {:.3e}, max |v_b| {:.4} rad",
        plain.max_err, plain.final_err, plain.max_nis, plain.max_bearing_innovation
    );
    // The same run without the hooks: at the cut the bearing innovation is of order pi (the
    // plain mean of points on both sides of the cut is far from either), against 6 sigma
    // (0.03 rad) with the hooks. How far depends on how the points straddle the cut: on 2000
    // fresh seeds it was 0.78 to 2 pi rad (28 below 1 rad), so the pass mark is 0.5 rad,
    // 17 times the hooks' bound.
    assert!(
        plain.max_bearing_innovation > PLAIN_MIN_INNOVATION,
        "{:.4}",
        plain.max_bearing_innovation
    );
    // The estimate degrades, and on some draws diverges (hundreds of metres), but not on every
    // draw: on 91 of 2000 fresh seeds the points that straddle the cut inflated S enough to
    // discard the bearing there, and the plain run's largest error was no larger than the
    // hooked one's. So the comparison is over ten seeds, and the plain run must be worse on
    // most of them: at a per-seed rate of 4.5 % five or more exceptions in ten have
    // probability 5e-5.
    let worse = (7..17)
        .filter(|&seed| {
            let plain = run_seeded(false, false, false, seed);
            let good = run_seeded(true, false, false, seed);
            println!(
                "seed {seed}: max error plain {:.3} m, hooks {:.3} m",
                plain.max_err, good.max_err
            );
            plain.max_err > good.max_err
        })
        .count();
    assert!(worse >= 6, "plain arithmetic worse on {worse} of 10 seeds");
}

#[test]
fn hooks_are_bit_identical_in_serial_and_parallel() {
    let a = run(true, false, false);
    let b = run(true, false, true);
    assert_eq!(a.max_err.to_bits(), b.max_err.to_bits());
    assert_eq!(a.final_err.to_bits(), b.final_err.to_bits());
    assert_eq!(a.max_nis.to_bits(), b.max_nis.to_bits());
}

#[test]
fn closure_models_give_the_bits_of_the_trait_models() {
    let (cv, bearing_is_angle, plain) = (fn_cv(), fn_radar().angles(&[1]), fn_radar());
    for (sr, par) in [(false, false), (true, false), (false, true)] {
        let want = run(true, sr, par);
        let got = run_with(&cv, &bearing_is_angle, sr, par, 7);
        assert_eq!(got.bits.len(), 9 * STEPS);
        assert!(
            got.bits == want.bits,
            "sqrt {sr}, parallel {par}: angle row"
        );
        let want = run(false, sr, par);
        let got = run_with(&cv, &plain, sr, par, 7);
        assert!(
            got.bits == want.bits,
            "sqrt {sr}, parallel {par}: no angle row"
        );
    }
    // And serial and parallel agree for closures called from the rayon pool.
    let serial = run_with(&cv, &bearing_is_angle, false, false, 7);
    let parallel = run_with(&cv, &bearing_is_angle, false, true, 7);
    assert!(serial.bits == parallel.bits);
}

#[test]
fn a_declared_angle_row_crosses_the_bearing_cut() {
    let cv = fn_cv();
    let good = run_with(&cv, &fn_radar().angles(&[1]), false, false, 7);
    println!(
        "closure, bearing declared: max error {:.3} m, max NIS {:.2}, max |v_b| {:.4} rad",
        good.max_err, good.max_nis, good.max_bearing_innovation
    );
    assert_tracks(&good);
    // Undeclared, the same closure misreads the bearing at the cut.
    let plain = run_with(&cv, &fn_radar(), false, false, 7);
    assert!(
        plain.max_bearing_innovation > PLAIN_MIN_INNOVATION,
        "{:.4}",
        plain.max_bearing_innovation
    );
}

#[test]
fn wrap_angle_maps_into_the_half_open_interval() {
    use std::f64::consts::PI;
    for (a, want) in [
        (0.0, 0.0),
        (PI, -PI),
        (-PI, -PI),
        (3.0 * PI, -PI),
        (PI - 1e-12, PI - 1e-12),
        (2.0 * PI + 0.5, 0.5),
        (-2.0 * PI - 0.5, -0.5),
    ] {
        let w = wrap_angle(a);
        assert!((-PI..PI).contains(&w), "{a} -> {w}");
        assert!((w - want).abs() < 1e-9, "{a} -> {w}, want {want}");
    }
}
