//! A target crossing the ±pi bearing cut: with the measurement hooks (wrapped residual,
//! circular mean) the estimate stays within a few noise standard deviations of the truth and
//! the NIS stays chi-square sized; with plain arithmetic the same run misreads the bearing at
//! the cut (an innovation of order pi) and its position error grows.

mod common;
use common::{Radar, RangeBearing, cv_q};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use reach_filter::{Covariance, SigmaScheme, Ukf, UkfOptions, wrap_angle};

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
}

fn run(hooks: bool, square_root: bool, parallel: bool) -> Run {
    let cv = RangeBearing { dt: 1.0 };
    let radar = Radar { hooks };
    // West of the radar at 100 m, drifting south at 0.25 m/s across the +pi -> -pi cut
    // (at step 11), acquired with a 4 m position uncertainty: for many steps the sigma
    // points and the measurements fall on both sides of the cut.
    let mut truth = [-100.0_f64, 3.0, 0.5, -0.25];
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let nr = Normal::new(0.0, SR).unwrap();
    let nb = Normal::new(0.0, SB).unwrap();
    let x0 = [truth[0] + 3.0, truth[1] - 3.0, 0.3, 0.0];
    let mut ukf = Ukf::new(
        &cv,
        &radar,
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
    for k in 0..STEPS {
        truth[0] += truth[2];
        truth[1] += truth[3];
        let z = [
            truth[0].hypot(truth[1]) + nr.sample(&mut rng),
            wrap_angle(truth[1].atan2(truth[0]) + nb.sample(&mut rng)),
        ];
        crossed |= truth[1] < 0.0;
        ukf.predict(&cv, k as f64, 1.0, &q).unwrap();
        let inn = ukf.update(&radar, k as f64, &z, &[true, true], &r).unwrap();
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
    }
}

/// At 100 m the bearing noise is 0.5 m cross-range and the range noise 0.5 m, so a filter
/// that handles the cut keeps the position error after acquisition within 3 sigma of either
/// measurement alone. With dof 2 a NIS above 25 has probability 4e-6 per step.
const TOL_POS: f64 = 1.5;
const TOL_NIS: f64 = 25.0;

#[test]
fn hooks_track_across_the_bearing_cut_and_plain_arithmetic_does_not() {
    for (sr, par) in [(false, false), (true, false), (false, true)] {
        let good = run(true, sr, par);
        println!(
            "hooks, sqrt {sr}, parallel {par}: max error {:.3} m, final {:.3} m, max NIS {:.2}, max |v_b| {:.4} rad",
            good.max_err, good.final_err, good.max_nis, good.max_bearing_innovation
        );
        assert!(
            good.max_bearing_innovation < 6.0 * SB,
            "{:.4}",
            good.max_bearing_innovation
        );
        assert!(good.max_err < TOL_POS, "{:.3} m", good.max_err);
        assert!(good.max_nis < TOL_NIS, "{:.2}", good.max_nis);
    }
    let plain = run(false, false, false);
    println!(
        "plain: max error {:.3} m, final {:.3} m, max NIS {:.3e}, max |v_b| {:.4} rad",
        plain.max_err, plain.final_err, plain.max_nis, plain.max_bearing_innovation
    );
    // The same run without the hooks: at the cut the bearing innovation is of order pi (the
    // plain mean of points on both sides of the cut is far from either), against 6 sigma
    // with the hooks. The estimate degrades rather than diverging, because the points that
    // straddle the cut also inflate S, which discards the bearing at those steps.
    assert!(
        plain.max_bearing_innovation > 1.0,
        "{:.4}",
        plain.max_bearing_innovation
    );
    let good = run(true, false, false);
    assert!(plain.max_err > good.max_err, "{:.3} m", plain.max_err);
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
