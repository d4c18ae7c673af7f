//! Chi-square bounds and the windowed NIS monitor.

use reach_filter::{
    Consistency, FilterError, Verdict, chi2_bounds, chi2_quantiles, try_chi2_bounds,
};

#[test]
fn chi_square_bounds_match_published_quantiles() {
    let (lo, hi) = chi2_quantiles(100, 0.05).unwrap();
    println!("chi2inv(0.025; 100) = {lo:.7}, chi2inv(0.975; 100) = {hi:.7}");
    assert!((lo / 74.2219 - 1.0).abs() < 1e-6, "{lo}");
    assert!((hi / 129.5612 - 1.0).abs() < 1e-6, "{hi}");
    // b = chi2inv / N
    let (bl, bu) = chi2_bounds(100, 50, 0.05);
    assert!((bl - lo / 50.0).abs() < 1e-12 && (bu - hi / 50.0).abs() < 1e-12);
    // Further published values: chi2inv(0.025; 2) = 0.050636, chi2inv(0.975; 2) = 7.377759,
    // chi2inv(0.05; 10) = 3.940299, chi2inv(0.95; 10) = 18.307038.
    let (a, b) = chi2_quantiles(2, 0.05).unwrap();
    assert!((a / 0.0506356 - 1.0).abs() < 1e-5 && (b / 7.377759 - 1.0).abs() < 1e-6);
    let (a, b) = chi2_quantiles(10, 0.1).unwrap();
    assert!((a / 3.940299 - 1.0).abs() < 1e-6 && (b / 18.307038 - 1.0).abs() < 1e-6);
}

/// The quantiles at the window sizes the studies use (N = 50 updates of GPS 2, bend 5 and
/// five IMUs 15 rows; one update of five rows at warm-up; one row) and the change detector's
/// one-sided 1 - 1e-3 quantile (`chi2_quantiles(d, 2e-3).1`), against SciPy 1.17:
/// `python3 -c "from scipy.stats import chi2; print(chi2.ppf(0.025, 250), chi2.ppf(0.975, 250))"`
/// and so on. statrs inverts the CDF numerically; 1e-9 relative leaves room for that and still
/// catches a quantile taken at alpha instead of alpha/2, or a dof off by one (1e-3 at 750).
#[test]
fn chi_square_quantiles_match_scipy() {
    let two_sided = [
        (1, 0.0009820691171752555, 5.023886187314888),
        (5, 0.8312116134866625, 12.832501994030027),
        (100, 74.22192747492373, 129.5611971858366),
        (250, 208.09779814500047, 295.6886281787862),
        (750, 676.0026142707586, 827.7852704009148),
    ];
    for (dof, lo, hi) in two_sided {
        let (a, b) = chi2_quantiles(dof, 0.05).unwrap();
        assert!((a / lo - 1.0).abs() < 1e-9, "dof {dof}: {a} against {lo}");
        assert!((b / hi - 1.0).abs() < 1e-9, "dof {dof}: {b} against {hi}");
    }
    for (dof, q) in [(25, 52.619655776172834), (75, 118.59909476379528)] {
        let b = chi2_quantiles(dof, 2e-3).unwrap().1;
        assert!((b / q - 1.0).abs() < 1e-9, "dof {dof}: {b} against {q}");
    }
}

#[test]
fn alpha_and_window_are_validated() {
    for alpha in [0.0, 1.0, -0.1, 1.5, f64::NAN] {
        assert!(matches!(
            Consistency::new(50, alpha),
            Err(FilterError::InvalidParameter { name: "alpha", .. })
        ));
        assert!(try_chi2_bounds(10, 5, alpha).is_err());
        // The unchecked form never panics.
        assert_eq!(chi2_bounds(10, 5, alpha), (0.0, f64::INFINITY));
    }
    assert!(Consistency::new(0, 0.05).is_err());
    assert!(try_chi2_bounds(0, 5, 0.05).is_err());
    assert!(try_chi2_bounds(5, 0, 0.05).is_err());
}

#[test]
fn window_mean_warm_up_and_missing_rows() {
    let mut c = Consistency::new(3, 0.05).unwrap();
    // Warm-up: the window holds what it has.
    let s = c.push(2.0, 2);
    assert_eq!((s.count, s.dof), (1, 2));
    assert_eq!(s.mean, 2.0);
    let (lo, hi) = chi2_bounds(2, 1, 0.05);
    assert_eq!((s.lower, s.upper), (lo, hi));
    let s = c.push(1.0, 1); // one row missing
    assert_eq!((s.count, s.dof), (2, 3));
    assert_eq!(s.mean, 1.5);
    // Empty update: ignored.
    let s2 = c.push(0.0, 0);
    assert_eq!(s2, s);
    c.push(3.0, 2);
    let s = c.push(4.0, 2); // window now {1, 3, 4} with dof 1 + 2 + 2
    assert_eq!((s.count, s.dof), (3, 5));
    assert!((s.mean - 8.0 / 3.0).abs() < 1e-15);
    let (lo, hi) = chi2_bounds(5, 3, 0.05);
    assert_eq!((s.lower, s.upper), (lo, hi));
    assert_eq!(c.steps(), 4);
    // Each distinct dof computed once: 2, 3, 5 (and 5 reused).
    c.push(1.0, 1);
    assert_eq!(c.cached_bounds(), 3);
}

#[test]
fn verdicts_follow_the_bounds() {
    let mut c = Consistency::new(10, 0.05).unwrap();
    for _ in 0..10 {
        assert_eq!(c.push(2.0, 2).verdict, Verdict::Consistent);
    }
    assert_eq!(c.fraction_consistent(), 1.0);
    let mut b = Consistency::new(10, 0.05).unwrap();
    let mut last = None;
    for _ in 0..10 {
        last = Some(b.push(20.0, 2));
    }
    assert_eq!(last.unwrap().verdict, Verdict::Biased);
    let mut s = Consistency::new(10, 0.05).unwrap();
    for _ in 0..10 {
        last = Some(s.push(0.01, 2));
    }
    assert_eq!(last.unwrap().verdict, Verdict::Conservative);
    assert_eq!(s.fraction_consistent(), 0.0);
    // NaN is never reported consistent.
    let mut nan = Consistency::new(5, 0.05).unwrap();
    assert_eq!(nan.push(f64::NAN, 2).verdict, Verdict::Biased);
}
