//! reach-filter against filterpy 2.0 itself, as an independent implementation: filterpy's
//! range-bearing tracker (`tests/python/filterpy_bearing.py`, the original of
//! `examples/bearing.rs`) and reach-filter with the same model, points (Merwe's and Julier's),
//! noise and hooks (wrapped bearing residual, circular mean), fed the same 30 measurements
//! across the ±pi bearing cut. Both redraw the update's points from `(x^-, P^-)` (filterpy at the end of its
//! `predict`, `sigmas_f = points_fn.sigma_points(x, P)`), so every step's mean, covariance and
//! NIS must agree to round-off. Needs python3 with filterpy (`.ci/run` installs it); without
//! it the test fails and says so.

use std::io::Write;
use std::process::{Command, Stdio};

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use reach_filter::{
    Covariance, FnMeasurement, FnProcess, SigmaScheme, Ukf, UkfOptions, wrap_angle,
};

/// Per step: x (4), P (16, row-major), NIS.
type Steps = Vec<[f64; 21]>;

/// The measurements of `examples/bearing.rs` (ChaCha8, seed 1).
fn measurements() -> Vec<[f64; 2]> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut truth: [f64; 4] = [-100.0, 15.0, 0.5, -1.0];
    (0..30)
        .map(|_| {
            truth = [truth[0] + truth[2], truth[1] + truth[3], truth[2], truth[3]];
            let n: [f64; 2] = [0; 2].map(|_| StandardNormal.sample(&mut rng));
            let range = truth[0].hypot(truth[1]) + 0.5 * n[0];
            let bearing = truth[1].atan2(truth[0]) + 0.01 * n[1];
            [range, wrap_angle(bearing)]
        })
        .collect()
}

fn reach_filter(z: &[[f64; 2]], scheme: SigmaScheme) -> Steps {
    let fx = FnProcess::new(4, |x, _t, dt, out| {
        out.copy_from_slice(&[x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]])
    });
    let hx = FnMeasurement::new(2, |x, _t, out| {
        out.copy_from_slice(&[x[0].hypot(x[1]), x[1].atan2(x[0])])
    })
    .angles(&[1]);
    let opts = UkfOptions {
        scheme,
        ..UkfOptions::default()
    };
    let p0 = Covariance::Diagonal(vec![10.0, 10.0, 1.0, 1.0]);
    let mut ukf = Ukf::new(&fx, &hx, &[-100.0, 15.0, 0.5, -1.0], p0, opts).unwrap();
    let q = Covariance::scalar(4, 0.01);
    let r = Covariance::Diagonal(vec![0.25, 1e-4]);
    z.iter()
        .enumerate()
        .map(|(k, zk)| {
            ukf.predict(&fx, k as f64, 1.0, &q).unwrap();
            let nis = ukf.update(&hx, k as f64, zk, &[true; 2], &r).unwrap().nis;
            let mut row = [0.0; 21];
            row[..4].copy_from_slice(ukf.state());
            for i in 0..4 {
                for j in 0..4 {
                    row[4 + 4 * i + j] = ukf.covariance()[(i, j)];
                }
            }
            row[20] = nis;
            row
        })
        .collect()
}

fn filterpy(z: &[[f64; 2]], points: &str) -> Steps {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/filterpy_bearing.py"
    );
    let mut child = Command::new("python3")
        .arg(script)
        .arg(points)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let input: String = z.iter().map(|[r, b]| format!("{r:?} {b:?}\n")).collect();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{script} failed (it needs python3 with filterpy: python3 -m pip install filterpy): {err}"
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            v.try_into().expect("21 values per step")
        })
        .collect()
}

/// The largest difference of any value of any step, relative to that value's scale (1 for the
/// angle-sized entries, so round-off near zero is not inflated).
fn max_rel(a: &Steps, b: &Steps) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y))
        .map(|(u, v)| (u - v).abs() / u.abs().max(v.abs()).max(1.0))
        .fold(0.0, f64::max)
}

/// Merwe's points (the default, filterpy's MerweScaledSigmaPoints(4, alpha=1, beta=2,
/// kappa=0)) and Julier's (JulierSigmaPoints(4, kappa=1)).
#[test]
fn the_filter_gives_filterpys_numbers() {
    let z = measurements();
    let merwe = UkfOptions::default().scheme;
    for (points, scheme) in [
        ("merwe", merwe),
        ("julier", SigmaScheme::Julier { kappa: 1.0 }),
    ] {
        let fp = filterpy(&z, points);
        assert_eq!(fp.len(), 30, "{points}");
        let d = max_rel(&reach_filter(&z, scheme), &fp);
        eprintln!("{points}: largest relative difference from filterpy over 30 steps: {d:e}");
        // Round-off only: the sums run in another order (1e-13 seen), over 30 steps of a
        // covariance that shrinks by 80 times. A filter off by one term, such as an update
        // that reused the propagated points instead of redrawing, is 1e-2 off here.
        assert!(d < 1e-9, "{points}: reach-filter against filterpy: {d:e}");
        // Not a vacuous comparison: the filter converges.
        assert!(
            fp[29][4] < 1.0,
            "{points}: P[0][0] at the end, from 10: {}",
            fp[29][4]
        );
    }
    // And the run crosses the bearing cut, where the hooks matter.
    let bearings = z.iter().map(|v| v[1]);
    assert!(bearings.clone().any(|b| b > 3.0) && bearings.clone().any(|b| b < -3.0));
}
