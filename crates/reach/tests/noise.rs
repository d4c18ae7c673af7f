//! The derived noise against what the models imply: zero error when the filter model is the
//! truth, and, for a coarser filter model, errors only where the models differ.

use assrsim::{FishDesign, Gait, HealthSchedule, ModelOptions, Sensor};
use reach::EstimatorConfig;
use reach::noise::{DerivedNoise, NoiseError, derive_noise};
use reach::simulation::SimulationConfig;

fn setup(truth_eps: usize, filter_eps: usize) -> (SimulationConfig, EstimatorConfig) {
    let fish = FishDesign::preset("paper-sim-5").unwrap();
    let gait = Gait::preset("linear", &fish).unwrap();
    // A bend sensor and an IMU on actuator 3, so both kinds of measurement error show.
    let sensors = vec![Sensor::bend(3), Sensor::imu(3)];
    let sim = SimulationConfig {
        design: fish.clone().with_elements_per_segment(truth_eps),
        model_options: ModelOptions::default(),
        substeps: None,
        gait: gait.clone(),
        health: HealthSchedule::default(),
        sensors: sensors.clone(),
        dt: 0.01,
        duration: 1.5,
        seed: 1,
    };
    let est = EstimatorConfig::new(
        fish.with_elements_per_segment(filter_eps),
        gait,
        sensors,
        0.01,
    );
    (sim, est)
}

fn derive(truth_eps: usize, filter_eps: usize) -> DerivedNoise {
    let (sim, est) = setup(truth_eps, filter_eps);
    derive_noise(&sim, &est, [0.5, 1.5]).unwrap()
}

/// The filter model at the truth's resolution is the truth model: one step from the projected
/// (identical) state lands on the truth up to the integrator's state (the truth's stepper
/// carries the acceleration of its previous step, the filter's recomputes it), four orders
/// of magnitude below a coarse filter model's error in every block; the measurements agree
/// exactly.
#[test]
fn the_truth_model_has_no_model_error() {
    let d = derive(2, 2);
    let coarse = derive(2, 1);
    println!("same model {d:?}\ncoarse {coarse:?}");
    assert_eq!(d.samples, 100);
    for (same, c) in [
        (d.q_position_sd, coarse.q_position_sd),
        (d.q_angle_sd, coarse.q_angle_sd),
        (d.q_rate_sd, coarse.q_rate_sd),
        (d.q_angular_rate_sd, coarse.q_angular_rate_sd),
    ] {
        assert!(same < 1e-4 * c, "{same} against {c}");
    }
    assert!(d.r_model.iter().all(|&v| v < 1e-24), "{d:?}");
}

/// A coarser filter model errs: every block of Q is positive, the IMU rows (accelerations the
/// coarse model gets wrong) carry a measurement-model error, and the bend row none, because a
/// bend is the difference of the actuator's end-node angles and the projection copies those.
/// One filter step of 10 ms moves a node by the rate error times the step at most, so the
/// position error is well below the rate error (in m against m/s).
#[test]
fn a_coarse_filter_model_errs_where_the_models_differ() {
    let d = derive(4, 1);
    println!("{d:?}");
    for sd in [
        d.q_position_sd,
        d.q_angle_sd,
        d.q_rate_sd,
        d.q_angular_rate_sd,
    ] {
        assert!(sd > 0.0 && sd.is_finite(), "{d:?}");
    }
    assert!(d.q_position_sd < d.q_rate_sd, "{d:?}");
    assert!(d.r_model[0] < 1e-24, "bend row {}", d.r_model[0]);
    assert!(d.r_model[1..].iter().all(|&v| v > 1e-8), "{d:?}");
    // Two elements per segment are closer to the truth than one.
    let d2 = derive(4, 2);
    assert!(
        d2.q_angular_rate_sd < d.q_angular_rate_sd,
        "{d2:?} vs {d:?}"
    );
}

/// A filter node that sits at no truth node cannot be projected: named, not guessed.
#[test]
fn unmatched_resolutions_are_refused() {
    let (sim, est) = setup(2, 3);
    match derive_noise(&sim, &est, [0.5, 1.5]) {
        Err(NoiseError::Projection { arc_length_m, .. }) => {
            assert!(arc_length_m > 0.0 && arc_length_m < 0.2, "{arc_length_m}")
        }
        other => panic!("expected a projection error, got {other:?}"),
    }
    let (sim, est) = setup(4, 1);
    assert!(matches!(
        derive_noise(&sim, &est, [5.0, 6.0]),
        Err(NoiseError::EmptyWindow { .. })
    ));
}

/// What the windowed NIS test gives a perfectly consistent filter: NIS draws that are exactly
/// chi-square with 5 rows (bend sensors on five actuators) over 1000 updates (a 10 s run at
/// 100 Hz), window 50, alpha 0.05. Its run-wide consistent fraction averages about 1 - alpha,
/// and one run's fraction scatters around that, because 1000 updates hold only about 20
/// independent windows. So ">= 95 %" on a single run is the test's nominal rate, which an
/// ideal filter misses in about half of its runs; a threshold for one run must sit below it.
#[test]
fn an_ideal_filter_scatters_around_the_nominal_rate() {
    let mut noise = assrsim::SensorNoise::new(11);
    let runs = 200;
    let mut fractions: Vec<f64> = (0..runs)
        .map(|_| {
            let mut c = reach_filter::Consistency::new(50, 0.05).unwrap();
            for _ in 0..1000 {
                let nis: f64 = (0..5).map(|_| noise.standard_normal().powi(2)).sum();
                c.push(nis, 5);
            }
            c.fraction_consistent()
        })
        .collect();
    fractions.sort_by(f64::total_cmp);
    let mean = fractions.iter().sum::<f64>() / runs as f64;
    let below = fractions.iter().filter(|&&f| f < 0.95).count() as f64 / runs as f64;
    let p10 = fractions[runs / 10];
    println!("ideal filter: mean {mean:.3}, share below 95 % {below:.2}, 10th percentile {p10:.3}");
    // Measured: mean 0.952, 42 % of runs below 95 %, 10th percentile 0.917.
    assert!((mean - 0.95).abs() < 0.01, "mean {mean}");
    assert!(below > 0.25 && below < 0.6, "share below 95 %: {below}");
    assert!(p10 < 0.94 && p10 > 0.85, "10th percentile {p10}");
}
