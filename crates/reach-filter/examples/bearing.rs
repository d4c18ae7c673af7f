//! filterpy's range-bearing UKF ported (`examples/bearing_filterpy.py` is the original): a
//! constant-velocity target west of the radar crosses the ±pi bearing cut. Same model, noise,
//! steps and printed lines; the random draws differ (ChaCha8 here, numpy's PCG64 there).
//! Lines of code (non-blank lines that are not comments, `grep -cvE '^\s*(//|#|$)'` on both
//! files): 30 here, 37 in the filterpy original (whose filter is a function that the filterpy
//! cross-check, `tests/filterpy.rs`, imports).
//! Run: cargo run -p reach-filter --example bearing
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use reach_filter::*;

fn main() -> Result<(), FilterError> {
    let fx = FnProcess::new(4, |x, _t, dt, out| {
        out.copy_from_slice(&[x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]])
    });
    let hx = FnMeasurement::new(2, |x, _t, out| {
        out.copy_from_slice(&[x[0].hypot(x[1]), x[1].atan2(x[0])])
    })
    .angles(&[1]); // the bearing: filterpy's residual_z (wrapped) and z_mean (circular)
    let x0 = [-100.0, 15.0, 0.5, -1.0];
    let p0 = Covariance::Diagonal(vec![10.0, 10.0, 1.0, 1.0]);
    // The default sigma points are MerweScaledSigmaPoints(4, alpha=1.0, beta=2.0, kappa=0.0).
    let mut ukf = Ukf::new(&fx, &hx, &x0, p0, UkfOptions::default())?;
    let q = Covariance::scalar(4, 0.01);
    let r = Covariance::Diagonal(vec![0.25, 1e-4]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut truth = x0;
    for k in 0..30 {
        truth = [truth[0] + truth[2], truth[1] + truth[3], truth[2], truth[3]];
        let n: [f64; 2] = [0; 2].map(|_| StandardNormal.sample(&mut rng));
        let range = truth[0].hypot(truth[1]) + 0.5 * n[0];
        let bearing = truth[1].atan2(truth[0]) + 0.01 * n[1];
        ukf.predict(&fx, k as f64, 1.0, &q)?;
        let inn = ukf.update(&hx, k as f64, &[range, wrap_angle(bearing)], &[true; 2], &r)?;
        let (px, py, nis) = (ukf.state()[0], ukf.state()[1], inn.nis);
        println!("{k:2} bearing {bearing:+.3} est ({px:8.2}, {py:6.2}) nis {nis:5.2}");
    }
    Ok(())
}
