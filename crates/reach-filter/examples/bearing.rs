//! filterpy's range-bearing UKF ported (`examples/bearing_filterpy.py` is the original): a
//! constant-velocity target west of the radar crosses the ±pi bearing cut.
//! Run: cargo run -p reach-filter --example bearing
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use reach_filter::*;

struct Cv;
impl ProcessModel for Cv {
    type Workspace = ();
    fn state_dim(&self) -> usize {
        4
    }
    fn workspace(&self) {}
    fn f(&self, _: &mut (), x: &[f64], _t: f64, dt: f64, out: &mut [f64]) {
        out.copy_from_slice(&[x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]]);
    }
}

struct Radar;
impl MeasurementModel for Radar {
    type Workspace = ();
    fn measurement_dim(&self) -> usize {
        2
    }
    fn workspace(&self) {}
    fn h(&self, _: &mut (), x: &[f64], _t: f64, out: &mut [f64]) {
        out.copy_from_slice(&[x[0].hypot(x[1]), x[1].atan2(x[0])]);
    }
    fn measurement_residual(&self, rows: &[usize], a: &[f64], b: &[f64], out: &mut [f64]) {
        for k in 0..rows.len() {
            out[k] = if rows[k] == 1 {
                wrap_angle(a[k] - b[k])
            } else {
                a[k] - b[k]
            };
        }
    }
    fn measurement_mean(&self, rows: &[usize], z: &[f64], w: &Weights, out: &mut [f64]) {
        weighted_mean(z, rows.len(), w, out);
        if let Some(k) = rows.iter().position(|&r| r == 1) {
            out[k] = circular_mean(z, rows.len(), k, w);
        }
    }
}

fn main() -> Result<(), FilterError> {
    let scheme = SigmaScheme::Merwe {
        alpha: 1.0,
        beta: 2.0,
        kappa: 0.0,
    };
    let x0 = [-100.0, 15.0, 0.5, -1.0];
    let p0 = Covariance::Diagonal(vec![10.0, 10.0, 1.0, 1.0]);
    let mut ukf = Ukf::new(
        &Cv,
        &Radar,
        &x0,
        p0,
        UkfOptions {
            scheme,
            ..Default::default()
        },
    )?;
    let q = Covariance::scalar(4, 0.01);
    let r = Covariance::Diagonal(vec![0.25, 1e-4]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut truth = x0;
    for k in 0..30 {
        truth = [truth[0] + truth[2], truth[1] + truth[3], truth[2], truth[3]];
        let n: [f64; 2] = [
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        ];
        let z = [
            truth[0].hypot(truth[1]) + 0.5 * n[0],
            truth[1].atan2(truth[0]) + 0.01 * n[1],
        ];
        ukf.predict(&Cv, k as f64, 1.0, &q)?;
        let inn = ukf.update(&Radar, k as f64, &[z[0], wrap_angle(z[1])], &[true; 2], &r)?;
        println!(
            "{k:2} bearing {:+.3} est ({:8.2}, {:6.2}) nis {:5.2}",
            z[1],
            ukf.state()[0],
            ukf.state()[1],
            inn.nis
        );
    }
    Ok(())
}
