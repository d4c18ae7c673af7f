//! Nonlinear range-bearing tracking: NIS and NEES consistency, and the verdicts for a
//! mis-specified R.

use crate::common;
use common::*;
use faer::Mat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use reach_filter::{Consistency, Covariance, SigmaScheme, Ukf, UkfOptions, Verdict, chi2_bounds};

const DT: f64 = 1.0;
const SQ: f64 = 0.01; // process noise spectral density
const SR: f64 = 1.0; // range std [m]
const SB: f64 = 0.002; // bearing std [rad]

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Draw `w ~ N(0, Q)` with the Cholesky factor of the CV model's Q.
fn draw_q(rng: &mut ChaCha8Rng) -> [f64; 4] {
    let a = SQ * DT.powi(3) / 3.0;
    let b = SQ * DT.powi(2) / 2.0;
    let c = SQ * DT;
    let l11 = a.sqrt();
    let l21 = b / l11;
    let l22 = (c - l21 * l21).sqrt();
    let (e1, e2, e3, e4) = (gauss(rng), gauss(rng), gauss(rng), gauss(rng));
    [l11 * e1, l11 * e2, l21 * e1 + l22 * e3, l21 * e2 + l22 * e4]
}

struct Run {
    nis: Vec<(f64, usize)>,
    nees: Vec<f64>,
}

/// Simulate `steps` steps with truth noise R and a filter using `r_scale * R`.
fn run(seed: u64, steps: usize, r_scale: f64, square_root: bool) -> Run {
    let model = RangeBearing { dt: DT };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut truth = [2000.0, 1500.0, -1.0, 1.5];
    let p0 = Mat::from_fn(4, 4, |i, j| {
        if i != j {
            0.0
        } else if i < 2 {
            25.0
        } else {
            0.25
        }
    });
    let x0 = [
        truth[0] + 5.0 * gauss(&mut rng),
        truth[1] + 5.0 * gauss(&mut rng),
        truth[2] + 0.5 * gauss(&mut rng),
        truth[3] + 0.5 * gauss(&mut rng),
    ];
    let mut ukf = Ukf::new(
        &model,
        &model,
        &x0,
        p0,
        UkfOptions {
            scheme: SigmaScheme::Merwe {
                alpha: 1.0,
                beta: 2.0,
                kappa: 0.0,
            },
            square_root,
            ..Default::default()
        },
    )
    .unwrap();
    let q = Covariance::Full(cv_q(DT, SQ));
    let r = Covariance::Diagonal(vec![r_scale * SR * SR, r_scale * SB * SB]);
    let mut out = Run {
        nis: vec![],
        nees: vec![],
    };
    for k in 0..steps {
        let w = draw_q(&mut rng);
        for i in 0..2 {
            truth[i] += DT * truth[i + 2];
        }
        for i in 0..4 {
            truth[i] += w[i];
        }
        let z = [
            (truth[0] * truth[0] + truth[1] * truth[1]).sqrt() + SR * gauss(&mut rng),
            truth[1].atan2(truth[0]) + SB * gauss(&mut rng),
        ];
        ukf.predict(&model, k as f64, DT, &q).unwrap();
        let inn = ukf.update(&model, k as f64, &z, &[true, true], &r).unwrap();
        out.nis.push((inn.nis, inn.dof));
        // NEES e^T P^-1 e via the reference inverse.
        let e: Vec<f64> = (0..4).map(|i| truth[i] - ukf.state()[i]).collect();
        let pi = inv(&mat_to_m(ukf.covariance()));
        let mut nees = 0.0;
        for a in 0..4 {
            for b in 0..4 {
                nees += e[a] * pi[a][b] * e[b];
            }
        }
        out.nees.push(nees);
    }
    out
}

/// A consistent filter's time-averaged NIS leaves its two-sided 1 - alpha bounds on a fraction
/// alpha of the seeds, by construction: with the 95 % bounds one seed in 20 fails (18 of 300
/// fresh seeds did). The pass mark is the 99.9 % bounds, which a consistent filter leaves on
/// one seed in 1000. They are [1.80, 2.21] here (2000 dof), so they still catch an R off by 20 %
/// (a mean NIS near 2 / 1.2 = 1.67 or 2 / 0.8 = 2.5 where R dominates S).
#[test]
fn time_averaged_nis_is_inside_its_99_9_percent_bounds() {
    let r = run(1, 1000, 1.0, false);
    let sum: f64 = r.nis.iter().map(|x| x.0).sum();
    let dof: usize = r.nis.iter().map(|x| x.1).sum();
    let mean = sum / r.nis.len() as f64;
    let (lo, hi) = chi2_bounds(dof, r.nis.len(), 0.001);
    println!("time-averaged NIS {mean:.4} in [{lo:.4}, {hi:.4}] (dof {dof})");
    assert!(lo < mean && mean < hi);
}

#[test]
fn monte_carlo_nees_is_inside_its_bounds() {
    let runs = 50;
    let steps = 100;
    let all: Vec<Run> = (0..runs)
        .map(|s| run(100 + s as u64, steps, 1.0, false))
        .collect();
    let (lo, hi) = chi2_bounds(4 * runs, runs, 0.05);
    let mut inside = 0;
    let mut total = 0.0;
    for k in 0..steps {
        let avg: f64 = all.iter().map(|r| r.nees[k]).sum::<f64>() / runs as f64;
        total += avg;
        if lo < avg && avg < hi {
            inside += 1;
        }
    }
    let overall = total / steps as f64;
    println!(
        "MC-average NEES ({runs} runs): overall {overall:.3}, per-step bounds [{lo:.3}, {hi:.3}], {inside}/{steps} steps inside"
    );
    assert!(lo < overall && overall < hi);
    // Each step's average is inside its 95 % bounds with probability 0.95, but the 100 steps
    // are not independent draws (the same 50 filters at consecutive steps): over 300 fresh
    // seeds the count inside averaged 95.0 with sd 3.2, 1.5 times the binomial sd 2.2, and
    // went as low as 83 (the former pass mark, 90, failed on 16 of 300). 80 is 4.6 such sds
    // below 95.
    assert!(inside >= 80, "{inside}");
}

fn verdicts(seed: u64, r_scale: f64) -> (f64, Verdict, [usize; 3]) {
    let r = run(seed, 500, r_scale, false);
    let mut c = Consistency::new(50, 0.05).unwrap();
    let mut counts = [0; 3];
    let mut last = Verdict::Consistent;
    for &(nis, dof) in &r.nis {
        let s = c.push(nis, dof);
        last = s.verdict;
        counts[match s.verdict {
            Verdict::Consistent => 0,
            Verdict::Biased => 1,
            Verdict::Conservative => 2,
        }] += 1;
    }
    (c.fraction_consistent(), last, counts)
}

/// 500 updates hold only ten independent windows of 50, so one run's consistent fraction
/// scatters around 1 - alpha = 0.95: over 300 fresh seeds its sd was 0.043 and it fell to
/// 0.79 (at or below 0.85 on 10 of them). Averaged over ten seeds the sd is about 0.014, and
/// 0.85 is 7 of those below 0.95 (seeds 2-11 here: 0.924, seed 9 alone 0.838; the lowest
/// mean of ten consecutive fresh seeds was 0.931).
#[test]
fn correct_r_is_mostly_consistent() {
    let fractions: Vec<f64> = (2..12)
        .map(|seed| {
            let (frac, _, counts) = verdicts(seed, 1.0);
            println!(
                "seed {seed}, R x 1: fraction consistent {frac:.3}, counts [cons, biased, conserv] {counts:?}"
            );
            frac
        })
        .collect();
    let mean = fractions.iter().sum::<f64>() / fractions.len() as f64;
    println!("R x 1: mean fraction consistent over ten seeds {mean:.3}");
    assert!(mean > 0.85, "{mean}");
}

#[test]
fn r_times_ten_is_conservative_and_r_over_ten_is_biased() {
    let (f10, last10, c10) = verdicts(2, 10.0);
    println!("R x 10: fraction consistent {f10:.3}, counts {c10:?}, last {last10}");
    assert_eq!(last10, Verdict::Conservative);
    assert!(c10[2] as f64 > 0.9 * 500.0);
    let (f01, last01, c01) = verdicts(2, 0.1);
    println!("R x 0.1: fraction consistent {f01:.3}, counts {c01:?}, last {last01}");
    assert_eq!(last01, Verdict::Biased);
    assert!(c01[1] as f64 > 0.9 * 500.0);
    assert_eq!(last10.to_string(), "conservative");
    assert_eq!(last01.to_string(), "biased");
    assert_eq!(Verdict::Consistent.to_string(), "consistent");
}

#[test]
fn square_root_form_matches_standard_on_a_nonlinear_problem() {
    let a = run(3, 300, 1.0, false);
    let b = run(3, 300, 1.0, true);
    let mut worst: f64 = 0.0;
    for (x, y) in a.nis.iter().zip(&b.nis) {
        worst = worst.max((x.0 - y.0).abs() / x.0.abs().max(1.0));
    }
    for (x, y) in a.nees.iter().zip(&b.nees) {
        worst = worst.max((x - y).abs() / x.abs().max(1.0));
    }
    println!(
        "square root vs standard, range-bearing, 300 steps: worst relative NIS/NEES difference {worst:.3e}"
    );
    assert!(worst < 1e-9);
}
