//! The one estimator through its public API: configuration errors name the field, refused
//! samples leave it unchanged, and the delay correction, stiffness scales and health restart
//! do what their docs say.

use assrsim::{
    EndMass, FishDesign, Gait, HealthSchedule, ImplicitSettings, Integrator, ModelOptions, Sensor,
    SensorKind,
};
use reach::{
    Estimate, Estimator, EstimatorConfig, EstimatorError, Sample, SampleProblem, SimulationConfig,
    simulate,
};
use reach_filter::MeasurementModel;

fn bend_sensors(n: usize) -> Vec<Sensor> {
    (1..=n)
        .map(|a| Sensor {
            kind: SensorKind::Bend,
            actuator: Some(a),
            covariance: Sensor::default_covariance(SensorKind::Bend),
            rate_hz: None,
        })
        .collect()
}

/// The paper fish with a one-element-per-segment filter model, bend sensors on all five.
fn config() -> EstimatorConfig {
    let design = FishDesign::preset("paper-sim-5").unwrap();
    let gait = Gait::preset("linear", &design).unwrap();
    let mut cfg = EstimatorConfig::new(
        design.with_elements_per_segment(1),
        gait,
        bend_sensors(5),
        0.01,
    );
    cfg.filter.parallel = false;
    cfg
}

/// 1.5 s of the paper fish with A1 failing at 0.5 s: times and measurements (first row empty).
fn measurements() -> (Vec<f64>, Vec<Vec<f64>>) {
    measurements_of(bend_sensors(5))
}

/// [`measurements`] of any sensors.
fn measurements_of(sensors: Vec<Sensor>) -> (Vec<f64>, Vec<Vec<f64>>) {
    let design = FishDesign::preset("paper-sim-5").unwrap();
    let gait = Gait::preset("linear", &design).unwrap();
    let sim = SimulationConfig {
        design: design.with_elements_per_segment(2),
        model_options: ModelOptions::default(),
        substeps: None,
        gait,
        health: HealthSchedule::single(1, 0.5, 0.0),
        sensors,
        dt: 0.01,
        duration: 1.5,
        seed: 3,
    };
    let rec = simulate(&sim, None, None).unwrap();
    let z = rec
        .measurements
        .iter()
        .map(|m| m.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
        .collect();
    (rec.t, z)
}

fn run(cfg: &EstimatorConfig, t: &[f64], z: &[Vec<f64>], shift: f64) -> Vec<Estimate> {
    let mut est = Estimator::from_config(cfg).unwrap();
    let present = vec![true; z[0].len()];
    t.iter()
        .zip(z)
        .map(|(&tk, zk)| {
            est.push(&Sample::new(tk + shift, zk, &present))
                .unwrap()
                .clone()
        })
        .collect()
}

fn field_of(cfg: &EstimatorConfig) -> String {
    match Estimator::from_config(cfg) {
        Err(EstimatorError::Config(e)) => e.field,
        Err(e) => panic!("not a configuration error: {e}"),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn configuration_errors_name_the_field() {
    let mut c = config();
    c.sensors.clear();
    assert_eq!(field_of(&c), "sensors");
    let mut c = config();
    c.delay_s = -0.1;
    assert_eq!(field_of(&c), "delay_s");
    let mut c = config();
    c.stiffness_scale = Some(vec![1.0, 1.0, 0.0, 1.0, 1.0]);
    assert_eq!(field_of(&c), "stiffness_scale[2]");
    let mut c = config();
    c.stiffness_scale = Some(vec![1.0; 3]);
    assert_eq!(field_of(&c), "stiffness_scale");
    let mut c = config();
    c.filter.modal_sigma_points = true;
    assert_eq!(field_of(&c), "filter.modal_sigma_points");
    let mut c = config();
    c.filter.health_bounds = [1.0, 0.0];
    assert_eq!(field_of(&c), "filter.health_bounds");
    // Bounds of ±1e300 let an initial health of 1e300 through, and the filter then failed on
    // every step; a step of 1e-300 let a run's clock and body stand still.
    c.filter.health_bounds = [0.0, 1e300];
    assert_eq!(field_of(&c), "filter.health_bounds");
    c.filter.health_bounds = [
        -reach::config::MAX_HEALTH_BOUND,
        reach::config::MAX_HEALTH_BOUND,
    ];
    assert!(c.validate().is_ok());
    let mut c = config();
    c.dt = 1e-300;
    assert_eq!(field_of(&c), "dt");
    c.dt = reach::config::MIN_DT;
    assert!(c.validate().is_ok());
    let mut c = config();
    c.steps_per_sample = 0;
    assert_eq!(field_of(&c), "steps_per_sample");
    c.steps_per_sample = reach::config::MAX_STEPS_PER_SAMPLE + 1;
    assert_eq!(field_of(&c), "steps_per_sample");
    c.steps_per_sample = reach::config::MAX_STEPS_PER_SAMPLE;
    assert!(c.validate().is_ok());
    c.delay_s = reach::config::MAX_GAP_S * 1.01;
    assert_eq!(field_of(&c), "delay_s");
    c.delay_s = reach::config::MAX_GAP_S;
    assert!(c.validate().is_ok());
    // Found by the fourth sweep of 2026-12-24: no health variance at all froze the estimate.
    for (p0, q) in [(0.0, 0.0), (1e-200, 0.0), (0.0, 5e-324)] {
        let mut c = config();
        c.filter.p0_health_sd = p0;
        c.filter.q_health_sd = q;
        assert_eq!(field_of(&c), "filter.q_health_sd", "{p0} {q}");
    }
    for (p0, q) in [(0.1, 0.0), (0.0, 0.03)] {
        let mut c = config();
        c.filter.p0_health_sd = p0;
        c.filter.q_health_sd = q;
        assert!(c.validate().is_ok(), "{p0} {q}");
    }
    let implicit = |iterations, fail_tol| {
        let mut c = config();
        c.integrator = Integrator::Implicit(ImplicitSettings {
            iterations,
            fail_tol,
            ..Default::default()
        });
        c
    };
    assert_eq!(field_of(&implicit(0, 1e-3)), "filter_model.iterations");
    assert_eq!(field_of(&implicit(21, 1e-3)), "filter_model.iterations");
    assert_eq!(field_of(&implicit(3, f64::NAN)), "filter_model.fail_tol");
    assert_eq!(field_of(&implicit(3, 0.0)), "filter_model.fail_tol");
    // The extremes the sweep of 2026-12-24 found running: a tolerance no step can meet, and
    // one that passes everything.
    assert_eq!(field_of(&implicit(3, 1e-300)), "filter_model.fail_tol");
    assert_eq!(field_of(&implicit(3, 1e300)), "filter_model.fail_tol");
    for ok in [reach::config::MIN_FAIL_TOL, reach::config::MAX_FAIL_TOL] {
        assert!(implicit(3, ok).validate().is_ok(), "{ok}");
    }
}

/// The implicit filter model (Bathe, default settings) is an approximation of the explicit
/// one, not another filter: on the same samples it follows the failure and ends within half
/// the explicit run's posterior sd of its health, and almost every sigma point converges (a
/// miss falls back to explicit). The step's truncation error perturbs the model a little, so
/// the two runs differ by a fraction of their spread: on 520 fresh seeds (1000-1519) of this
/// 1.5 s run by at most 0.28 sd. `docs/results/perf.md`'s 0.02 is for converged 10 s runs
/// (0.004-0.012 there on seeds 11-18); here, 0.5 s after the failure, 11 of the 520 differed
/// by more (up to 0.024). A filter that is another filter, the plain simplex set, differs by
/// up to 0.8 sd (perf.md, lever 4).
#[test]
fn the_implicit_filter_model_gives_the_explicit_answer() {
    let (t, z) = measurements();
    let explicit = run(&config(), &t, &z, 0.0);
    let mut cfg = config();
    cfg.integrator = Integrator::Implicit(ImplicitSettings::default());
    let mut est = Estimator::from_config(&cfg).unwrap();
    let present = vec![true; z[0].len()];
    let mut last = None;
    for (&tk, zk) in t.iter().zip(&z) {
        last = Some(est.push(&Sample::new(tk, zk, &present)).unwrap().clone());
    }
    let (a, b) = (explicit.last().unwrap(), &last.unwrap().health);
    let (sd, a) = (&a.sd, &a.health);
    println!(
        "explicit {a:.3?} sd {sd:.3?}\nimplicit {b:.3?}\n{:?}",
        est.counters()
    );
    assert!(a[0] < 0.5 && b[0] < 0.5, "A1 fails at 0.5 s: {a:?} {b:?}");
    for ((x, y), s) in a.iter().zip(b).zip(sd) {
        assert!((x - y).abs() <= 0.5 * s, "{a:?} vs {b:?} (sd {sd:?})");
    }
    let propagations = est.counters().steps * (2 * est.model().state_dim() as u64 + 1);
    assert!(
        est.counters().implicit_fallbacks * 100 < propagations,
        "{} of {propagations} propagations fell back",
        est.counters().implicit_fallbacks
    );
}

/// A refused sample returns the reason and changes nothing: the next good sample gives what it
/// gives without the refused one.
#[test]
fn refused_samples_leave_the_estimator_unchanged() {
    let (t, z) = measurements();
    let cfg = config();
    let reference = run(&cfg, &t[..20], &z[..20], 0.0);
    let mut est = Estimator::from_config(&cfg).unwrap();
    let present = vec![true; 5];
    for k in 0..20 {
        if k == 10 {
            let short = [0.0; 4];
            let problems = [
                est.push(&Sample::new(t[k], &short, &present)).unwrap_err(),
                est.push(&Sample::new(t[k - 1], &z[k], &present))
                    .unwrap_err(),
                est.push(&Sample::new(t[k] + 11.0, &z[k], &present))
                    .unwrap_err(),
                est.push(&Sample::new(f64::NAN, &z[k], &present))
                    .unwrap_err(),
            ];
            let reasons: Vec<SampleProblem> = problems
                .into_iter()
                .map(|e| match e {
                    EstimatorError::Sample { reason, .. } => reason,
                    e => panic!("{e}"),
                })
                .collect();
            assert!(matches!(
                reasons[0],
                SampleProblem::Dimension {
                    what: "z",
                    expected: 5,
                    got: 4
                }
            ));
            assert!(matches!(reasons[1], SampleProblem::NotIncreasing { .. }));
            assert!(matches!(reasons[2], SampleProblem::Gap { .. }));
            assert_eq!(reasons[3], SampleProblem::NonFiniteTime);
            assert_eq!(est.counters().samples, 10);
        }
        let e = est.push(&Sample::new(t[k], &z[k], &present)).unwrap();
        assert_eq!(e, &reference[k], "k = {k}");
    }
}

/// A log stamped `delay` late, replayed with `delay_s = delay`, gives the estimates of the
/// on-time log (the model time is the stamp minus the delay; only round-off in `t + d - d`
/// differs), and unit stiffness scales change nothing.
#[test]
fn delay_correction_and_unit_stiffness_scales() {
    let (t, z) = measurements();
    let cfg = config();
    let on_time = run(&cfg, &t, &z, 0.0);
    let mut delayed = cfg.clone();
    delayed.delay_s = 0.1;
    let late = run(&delayed, &t, &z, 0.1);
    for (a, b) in on_time.iter().zip(&late) {
        for i in 0..5 {
            assert!((a.health[i] - b.health[i]).abs() <= 1e-9, "t = {}", a.t);
        }
    }
    // Without the correction the same late stamps give other estimates.
    let uncorrected = run(&cfg, &t, &z, 0.1);
    let d: f64 = on_time
        .iter()
        .zip(&uncorrected)
        .map(|(a, b)| (a.health[1] - b.health[1]).abs())
        .fold(0.0, f64::max);
    assert!(d > 1e-6, "the delay must matter: {d:e}");
    let mut unit = cfg.clone();
    unit.stiffness_scale = Some(vec![1.0; 5]);
    assert_eq!(run(&unit, &t, &z, 0.0), on_time);
    // A1 fails at 0.5 s; after 1 s the estimator has found it.
    assert!(on_time.last().unwrap().health[0] < 0.3);
}

/// The health restart runs once, at the first sample after the gait's ramp, and puts health
/// back to its initial value with the P0 spread.
#[test]
fn health_restart_after_the_ramp() {
    let (t, z) = measurements();
    let mut cfg = config();
    cfg.gait.ramp_s = 0.8;
    cfg.filter.restart_health_after_ramp = true;
    let mut est = Estimator::from_config(&cfg).unwrap();
    let present = vec![true; 5];
    let mut restarted_at = None;
    for k in 0..t.len() {
        let before = est.counters().health_restarts;
        let sd = est.push(&Sample::new(t[k], &z[k], &present)).unwrap().sd[0];
        if est.counters().health_restarts > before {
            restarted_at = Some((t[k], sd));
        }
    }
    let (tr, _) = restarted_at.expect("a restart");
    // The restart runs before the step to the first sample past the ramp (t_prev >= ramp_s).
    assert!((tr - 0.81).abs() < 1e-9, "restart at {tr}");
    assert_eq!(est.counters().health_restarts, 1);
}

/// The change detector ([`reach::change`]): with a health random walk too small to follow the
/// A1 failure, the innovations after it trip the detector. For either response, a detecting
/// push ends with every health sd at least `p0_health_sd` (the re-opening follows that sample's
/// update), the first detection comes soon after the failure, and the estimate follows it.
#[test]
fn a_detected_change_reopens_health_and_the_failure_is_followed() {
    use reach::change::ChangeResponse;
    let (t, z) = measurements();
    for response in [ChangeResponse::Health, ChangeResponse::HealthAndBody] {
        let mut cfg = config();
        cfg.filter.q_health_sd = 1e-5;
        cfg.change.enabled = true;
        cfg.change.response = response;
        let mut est = Estimator::from_config(&cfg).unwrap();
        let present = vec![true; 5];
        let mut detections = Vec::new();
        for k in 0..t.len() {
            let before = est.counters().health_changes;
            let e = est
                .push(&Sample::new(t[k], &z[k], &present))
                .unwrap()
                .clone();
            if est.counters().health_changes > before {
                for sd in &e.sd {
                    let floor = cfg.filter.p0_health_sd * (1.0 - 1e-12);
                    assert!(*sd >= floor, "{response:?}: {:?}", e.sd);
                }
                detections.push(t[k]);
            }
        }
        // The failure is at 0.5 s; a detection needs a full window of large innovations after
        // it. One before it is a false detection, which this filter makes more often than
        // alpha: with so small a random walk the one-element model is not consistent with the
        // two-element truth (a constant fish: 178 detections in 100 runs of 1.5 s). Before
        // 0.5 s, 5 of 150 fresh seeds (1000-1149) had one and none had two, so one is allowed;
        // the first after the failure came at 0.51-0.59 s on all 150.
        let before = detections.iter().filter(|&&d| d <= 0.5).count();
        assert!(before <= 1, "{response:?}: detections {detections:?}");
        let first = detections.iter().copied().find(|&d| d > 0.5);
        let first = first.unwrap_or_else(|| panic!("{response:?}: no detection after the failure"));
        assert!(first < 0.8, "{response:?}: first detection at {first}");
        let a1 = est.estimate().health[0];
        assert!(
            a1 < 0.5,
            "{response:?}: one second after the failure A1 = {a1}"
        );
    }
}

/// The implicit integrator keeps the estimator's determinism: its iteration matrix is shared
/// read-only and every sigma point's step depends only on its own input, so parallel sigma
/// points give the serial estimates to the bit.
#[test]
fn the_implicit_filter_model_is_bit_identical_in_serial_and_parallel() {
    let (t, z) = measurements();
    let mut cfg = config();
    cfg.integrator = Integrator::Implicit(ImplicitSettings::default());
    let serial = run(&cfg, &t, &z, 0.0);
    cfg.filter.parallel = true;
    let parallel = run(&cfg, &t, &z, 0.0);
    for (a, b) in serial.iter().zip(&parallel) {
        assert_eq!(a.health, b.health, "t = {}", a.t);
        assert_eq!(a.sd, b.sd, "t = {}", a.t);
    }
}

/// A parallel estimator pushed from outside the rayon pool moves each sample onto a pool
/// thread; pushed from a pool thread (a study's runs) it runs in place. Both give the serial
/// bits.
#[test]
fn parallel_pushes_from_inside_and_outside_the_pool_give_the_serial_bits() {
    let (t, z) = measurements();
    let mut cfg = config();
    let serial = run(&cfg, &t, &z, 0.0);
    cfg.filter.parallel = true;
    let outside = run(&cfg, &t, &z, 0.0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let inside = pool.install(|| run(&cfg, &t, &z, 0.0));
    for ((a, b), c) in serial.iter().zip(&outside).zip(&inside) {
        assert_eq!(a.health, b.health, "outside, t = {}", a.t);
        assert_eq!(a.sd, b.sd, "outside, t = {}", a.t);
        assert_eq!(a.health, c.health, "inside, t = {}", a.t);
        assert_eq!(a.sd, c.sd, "inside, t = {}", a.t);
    }
}

/// Runs `cfg` batched (serial, then parallel) and one point at a time, and asserts the three
/// give the same estimates to the bit and follow A1's failure.
fn assert_batching_keeps_the_bits(mut cfg: EstimatorConfig, t: &[f64], z: &[Vec<f64>], what: &str) {
    assert!(cfg.filter.batch_sigma_points, "the default");
    let batched = run(&cfg, t, z, 0.0);
    cfg.filter.parallel = true;
    let parallel = run(&cfg, t, z, 0.0);
    cfg.filter.batch_sigma_points = false;
    cfg.filter.parallel = false;
    let single = run(&cfg, t, z, 0.0);
    for ((a, b), c) in batched.iter().zip(&single).zip(&parallel) {
        assert_eq!(a.health, b.health, "{what}, t = {}", a.t);
        assert_eq!(a.sd, b.sd, "{what}, t = {}", a.t);
        assert_eq!(
            a.nis.map(f64::to_bits),
            b.nis.map(f64::to_bits),
            "{what}, t = {}",
            a.t
        );
        assert_eq!(a.health, c.health, "{what} parallel, t = {}", a.t);
    }
    assert!(
        single.last().unwrap().health[0] < 0.5,
        "{what}: A1's failure is followed"
    );
}

/// Sigma points in SIMD lanes (`batch_sigma_points`, the default) give the point-by-point
/// estimates to the bit, serial and parallel, on the one- and two-element filter models; the
/// corrected end mass is covered by the two-element case, as for an IMU filter. Only the speed
/// may differ (`cargo bench -p reach-bench --bench reach_step`).
#[test]
fn batched_sigma_points_give_the_point_by_point_bits() {
    let (t, z) = measurements();
    for (eps, end_mass) in [(1, EndMass::Lumped), (2, EndMass::Corrected)] {
        let mut cfg = config();
        cfg.design = FishDesign::preset("paper-sim-5")
            .unwrap()
            .with_elements_per_segment(eps);
        cfg.model_options.end_mass = end_mass;
        assert_batching_keeps_the_bits(cfg.clone(), &t, &z, &format!("{eps} el"));
        // A last group of one point is stepped on its own (the paired set at n = 71 has
        // 77 = 19 x 4 + 1 points; the sets above leave groups of three).
        if eps == 2 {
            cfg.filter.sigma = reach::SigmaKind::PairedSimplex;
            let est = Estimator::from_config(&cfg).unwrap();
            let n = est.model().state_dim();
            assert_eq!((n + 5 + 1) % assrsim::LANES, 1, "n = {n}");
            assert_batching_keeps_the_bits(cfg, &t, &z, "2 el, paired simplex");
        }
    }
}

/// With IMUs, the measurement model's accelerations come from the lanes too (`h_batch`): the
/// same bits as one point at a time, serial and parallel.
#[test]
fn batched_imu_accelerations_give_the_point_by_point_bits() {
    let sensors: Vec<Sensor> = [1, 3, 5].into_iter().map(Sensor::imu).collect();
    let (t, z) = measurements_of(sensors.clone());
    let mut cfg = config();
    cfg.design = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(2);
    cfg.model_options.end_mass = EndMass::Corrected;
    cfg.sensors = sensors;
    let est = Estimator::from_config(&cfg).unwrap();
    assert_eq!(MeasurementModel::batch_width(est.model()), assrsim::LANES);
    assert_batching_keeps_the_bits(cfg, &t, &z, "three IMUs");
}

/// A model too fine to step is a typed configuration error naming its section, for the filter
/// (`EstimatorConfig::validate`) and for the truth (`SimulationConfig::validate`); `simulate`
/// on such a truth returns an error instead of panicking in the stepper.
#[test]
fn models_too_fine_to_step_are_refused() {
    let fish = |k| {
        FishDesign::preset("paper-sim-5")
            .unwrap()
            .with_elements_per_segment(k)
    };
    let mut cfg = config();
    cfg.design = fish(100);
    let e = cfg.validate().unwrap_err();
    assert_eq!(e.field, "filter_model");
    assert!(e.message.contains("sub-steps"), "{}", e.message);
    assert!(e.message.contains("use fewer elements"), "{}", e.message);
    // The same model with its sub-steps fixed is not held to the bound on their count, but a
    // count whose sub-step lies beyond the explicit limit is refused naming the key (10 ran
    // into a blow-up; at 1503 DOF the limit comes from a Rayleigh quotient, never above the
    // exact omega_max, so the count it asks for steps).
    cfg.substeps = Some(10);
    let e = cfg.validate().unwrap_err();
    assert_eq!(e.field, "filter_model.substeps");
    assert!(
        e.message.contains("at least 6847 are needed"),
        "{}",
        e.message
    );
    cfg.substeps = Some(6847);
    cfg.validate().unwrap();
    // A material whose stability limit overflows: no mesh helps, and the advice says so.
    cfg.substeps = None;
    cfg.design = fish(1);
    cfg.design.segments[0].youngs_modulus = 1e300;
    let e = cfg.validate().unwrap_err();
    assert_eq!(e.field, "filter_model");
    assert!(
        e.message.contains("youngs_modulus") && !e.message.contains("fewer elements"),
        "{}",
        e.message
    );

    let design = FishDesign::preset("paper-sim-5").unwrap();
    let gait = Gait::preset("linear", &design).unwrap();
    let mut sim = SimulationConfig {
        design: fish(4),
        model_options: ModelOptions::default(),
        substeps: None,
        gait,
        health: HealthSchedule::single(1, 0.5, 0.0),
        sensors: bend_sensors(5),
        dt: 0.01,
        duration: 0.02,
        seed: 3,
    };
    sim.validate().unwrap();
    sim.design = fish(100);
    let e = sim.validate().unwrap_err();
    assert_eq!(e.field, "truth");
    assert!(
        e.message.contains("sub-steps per 0.01 s step"),
        "{}",
        e.message
    );
    sim.design = fish(201);
    let e = sim.validate().unwrap_err();
    assert!(e.message.contains("1005 elements"), "{}", e.message);
    // A step the stepper refuses (here a NaN dt, which validation would also refuse) comes
    // back as an error from `simulate`; `Stepper::new` used to panic on it.
    sim.design = fish(1);
    sim.dt = f64::NAN;
    assert!(matches!(
        simulate(&sim, None, None),
        Err(reach::SimulationError::TruthStep(_))
    ));
}

/// The spherical simplex set (`sigma = "simplex"`, `n + 1` points instead of `2n + 1`) runs
/// through the same estimator: batched and parallel give its point-by-point bits, and it ends
/// where the symmetric set ends to within twice the symmetric run's posterior sd. Both
/// approximate the same posterior to second order and differ only by third-order terms, so a
/// difference beyond the posterior's own spread would be a bug, not the set (measured on
/// held-out seeds, docs/results/perf.md, lever 4: at most 0.8 sd).
#[test]
fn the_simplex_set_follows_the_failure_as_the_symmetric_set_does() {
    let (t, z) = measurements();
    let mut cfg = config();
    cfg.filter.sigma = reach::SigmaKind::Simplex;
    assert_batching_keeps_the_bits(cfg.clone(), &t, &z, "simplex");
    let sym = run(&config(), &t, &z, 0.0);
    let spx = run(&cfg, &t, &z, 0.0);
    let (a, b) = (sym.last().unwrap(), spx.last().unwrap());
    println!(
        "symmetric {:.3?} sd {:.3?}\nsimplex   {:.3?}",
        a.health, a.sd, b.health
    );
    for i in 0..a.health.len() {
        assert!(
            (a.health[i] - b.health[i]).abs() <= 2.0 * a.sd[i],
            "A{}: {a:?} vs {b:?}",
            i + 1
        );
    }
}

/// The paired simplex set draws health's pairs exactly as the full health-first set does and
/// a simplex over the body that leaves health at its mean, so every third moment that involves
/// health is a Gaussian's (`reach-filter`'s `paired_points_cancel_every_third_moment...`). What
/// is left between the two runs is the body's own odd moments, which the bend sensors observe
/// directly: on held-out 10 s runs the final health differed by at most 0.0043 at one element
/// per segment and 0.0015 at four (docs/results/perf.md, lever 6), a twentieth of the posterior
/// sd, against up to 0.8 sd for the plain simplex set. A quarter of the sd is the bound here.
#[test]
fn the_paired_simplex_set_gives_the_health_first_answer() {
    let (t, z) = measurements();
    let mut hf = config();
    hf.filter.sigma = reach::SigmaKind::HealthFirst;
    let mut ps = config();
    ps.filter.sigma = reach::SigmaKind::PairedSimplex;
    assert_batching_keeps_the_bits(ps.clone(), &t, &z, "paired simplex");
    let full = run(&hf, &t, &z, 0.0);
    let paired = run(&ps, &t, &z, 0.0);
    let (a, b) = (full.last().unwrap(), paired.last().unwrap());
    let plain = {
        let mut c = config();
        c.filter.sigma = reach::SigmaKind::Simplex;
        run(&c, &t, &z, 0.0).last().unwrap().health.clone()
    };
    println!(
        "health first   {:.4?} sd {:.3?}\npaired simplex {:.4?}\nsimplex        {plain:.4?}",
        a.health, a.sd, b.health
    );
    // The failed actuator is followed by both.
    assert!(a.health[0] < 0.5 && b.health[0] < 0.5, "{a:?} {b:?}");
    for i in 0..a.health.len() {
        assert!(
            (a.health[i] - b.health[i]).abs() <= 0.25 * a.sd[i],
            "A{}: {:?} vs {:?} (sd {:?})",
            i + 1,
            a.health,
            b.health,
            a.sd
        );
    }
    let mut par = ps.clone();
    par.filter.parallel = true;
    let p = run(&par, &t, &z, 0.0);
    assert_eq!(
        p.last().unwrap().health,
        b.health,
        "parallel and serial paired runs must agree to the bit"
    );
}

/// A modal-reset cutoff no sample resolves and a Merwe alpha whose weights cancel every digit
/// are refused by `EstimatorConfig::validate`, for the CLI and the Python package alike
/// (`reset_modes_below_hz = 1e300` and `alpha = 1e-300` were accepted). At their bounds (the
/// Nyquist frequency of dt = 0.01 s, 50 Hz; alpha = 1e-4) they are accepted. So is a Merwe
/// beta outside [0, 1000] (`beta = 1e300` was accepted), and at its bounds accepted.
#[test]
fn a_reset_cutoff_beyond_nyquist_and_a_vanishing_alpha_are_refused() {
    for (fc, ok) in [
        (1e300, false),
        (50.000001, false),
        (0.02, false),
        (5e-324, false),
        (50.0, true),
        (2.0, true),
    ] {
        let mut cfg = config();
        cfg.filter.reset_modes_below_hz = Some(fc);
        match cfg.validate() {
            Ok(()) => assert!(ok, "reset_modes_below_hz = {fc} accepted"),
            Err(e) => {
                assert!(!ok, "reset_modes_below_hz = {fc} refused: {}", e.message);
                assert_eq!(e.field, "filter.reset_modes_below_hz");
                assert!(
                    e.message
                        .contains("Nyquist frequency of the samples, 1 / (2 dt) = 50 Hz"),
                    "{}",
                    e.message
                );
            }
        }
    }
    for (alpha, ok) in [(1e-300, false), (1e-5, false), (1e-4, true), (1e-3, true)] {
        let mut cfg = config();
        cfg.filter.sigma = reach::config::SigmaKind::Merwe;
        cfg.filter.alpha = alpha;
        match cfg.validate() {
            Ok(()) => assert!(ok, "alpha = {alpha} accepted"),
            Err(e) => {
                assert!(!ok, "alpha = {alpha} refused: {}", e.message);
                assert_eq!(e.field, "filter.alpha");
                assert!(e.message.contains("is below 1e-4"), "{}", e.message);
            }
        }
    }
    // Merwe beta = kurtosis - 1 of the prior: at least 0, at most 1000 (1e300 failed every
    // step with exit 0).
    for (beta, ok) in [
        (1e300, false),
        (1000.1, false),
        (-0.1, false),
        (f64::NAN, false),
        (0.0, true),
        (2.0, true),
        (1000.0, true),
    ] {
        let mut cfg = config();
        cfg.filter.sigma = reach::config::SigmaKind::Merwe;
        cfg.filter.beta = beta;
        match cfg.validate() {
            Ok(()) => assert!(ok, "beta = {beta} accepted"),
            Err(e) => {
                assert!(!ok, "beta = {beta} refused: {}", e.message);
                assert_eq!(e.field, "filter.beta");
                assert!(e.message.contains("kurtosis"), "{}", e.message);
            }
        }
    }
}

/// A sigma-point set wider than ten times sqrt(n) standard deviations is refused, naming its
/// key (`n_sigma = 1e10`, Merwe `alpha = 1e10` and Julier `kappa = 1e300` ran, the filter failing
/// on every step, with exit 0); the paper's sqrt(n), Merwe's alpha = 1 and ten times sqrt(n)
/// are accepted.
#[test]
fn a_sigma_set_far_wider_than_sqrt_n_is_refused() {
    use reach::config::SigmaKind;
    let n = {
        let cfg = config();
        let model = assrsim::Model::new(&cfg.design).unwrap();
        (2 * model.n_dof() + 5) as f64
    };
    let cases: [(SigmaKind, f64, f64, bool, &str); 8] = [
        (SigmaKind::Paper, 1e10, 0.0, false, "filter.n_sigma"),
        (
            SigmaKind::Paper,
            10.0 * n.sqrt() * 1.001,
            0.0,
            false,
            "filter.n_sigma",
        ),
        (SigmaKind::Paper, 10.0 * n.sqrt() * 0.999, 0.0, true, ""),
        (SigmaKind::Paper, n.sqrt(), 0.0, true, ""),
        (SigmaKind::Merwe, 1e10, 0.0, false, "filter.alpha"),
        (SigmaKind::Merwe, 1.0, 0.0, true, ""),
        (SigmaKind::Merwe, 1.0, 1e300, false, "filter.kappa"),
        (SigmaKind::Julier, 0.0, 1e300, false, "filter.kappa"),
    ];
    for (sigma, scale, kappa, ok, field) in cases {
        let mut cfg = config();
        cfg.filter.sigma = sigma;
        match sigma {
            SigmaKind::Paper => cfg.filter.n_sigma = Some(scale),
            _ => cfg.filter.alpha = scale,
        }
        cfg.filter.kappa = kappa;
        let what = format!("{sigma:?} {scale} kappa {kappa}");
        match cfg.validate() {
            Ok(()) => assert!(ok, "{what} accepted"),
            Err(e) => {
                assert!(!ok, "{what} refused: {}", e.message);
                assert_eq!(e.field, field, "{what}: {}", e.message);
                assert!(
                    e.message.contains("standard deviations from the mean"),
                    "{}",
                    e.message
                );
            }
        }
    }
}

/// A safety factor so small that the model needs too many sub-steps is named as the cause:
/// `safety = 1e-6` was refused as a model to mesh more coarsely and `5e-324` as a material to
/// check, with the field `filter_model` or `truth` only. A model the default safety cannot step
/// either keeps the mesh advice.
#[test]
fn a_tiny_safety_factor_is_named_as_the_cause() {
    for safety in [1e-6, 5e-324] {
        let mut cfg = config();
        cfg.model_options.safety = safety;
        let e = cfg.validate().unwrap_err();
        assert_eq!(e.field, "filter_model.safety", "{safety}: {}", e.message);
        assert!(
            e.message.contains("at the default 0.6 it needs") && e.message.contains("raise it"),
            "{}",
            e.message
        );
    }
    let mut cfg = config();
    cfg.model_options.safety = 0.3;
    cfg.validate().unwrap();
    cfg.design = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(100);
    let e = cfg.validate().unwrap_err();
    assert_eq!(e.field, "filter_model");
    assert!(e.message.contains("use fewer elements"), "{}", e.message);

    let design = FishDesign::preset("paper-sim-5").unwrap();
    let mut sim = SimulationConfig {
        design: design.clone().with_elements_per_segment(4),
        model_options: ModelOptions {
            safety: 1e-5,
            ..ModelOptions::default()
        },
        substeps: None,
        gait: Gait::preset("linear", &design).unwrap(),
        health: HealthSchedule::single(1, 0.5, 0.0),
        sensors: bend_sensors(5),
        dt: 0.01,
        duration: 0.02,
        seed: 3,
    };
    let e = sim.validate().unwrap_err();
    assert_eq!(e.field, "truth.safety", "{}", e.message);
    sim.model_options.safety = 0.6;
    sim.validate().unwrap();
}

/// The adaptive health noise ([`reach::health_noise`]) does what its doc says: it starts at
/// `q_health_sd^2`, moves within its bounds on updates, stays put on a sample without rows,
/// grows most on the actuator that failed, and a recovery puts it back where it started.
#[test]
fn the_adaptive_health_noise_follows_the_corrections_and_restarts_on_a_recovery() {
    let (t, z) = measurements();
    let mut cfg = config();
    cfg.health_noise.adaptive = true;
    let hn = cfg.health_noise;
    let start = cfg.filter.q_health_sd * cfg.filter.q_health_sd;
    let mut est = Estimator::from_config(&cfg).unwrap();
    let off = est.model().health_offset();
    let health_q = |est: &Estimator| -> Vec<f64> {
        (0..5)
            .map(|i| est.process_noise().get(off + i, off + i))
            .collect()
    };
    assert_eq!(health_q(&est), vec![start; 5]);
    let body: Vec<f64> = (0..off).map(|i| est.process_noise().get(i, i)).collect();
    let all = vec![true; 5];
    let k_fail = t.iter().position(|&tk| tk > 0.5).unwrap();
    for k in 0..k_fail {
        est.push(&Sample::new(t[k], &z[k], &all)).unwrap();
    }
    let q = health_q(&est);
    for &v in &q {
        assert!(v != start && v >= hn.min_sd * hn.min_sd && v <= hn.max_sd * hn.max_sd);
    }
    // The body block is never touched.
    assert_eq!(
        (0..off)
            .map(|i| est.process_noise().get(i, i))
            .collect::<Vec<_>>(),
        body
    );
    // A sample with no rows is a predict: no correction, no change.
    let none = vec![false; 5];
    est.push(&Sample::new(t[k_fail], &z[k_fail], &none))
        .unwrap();
    assert_eq!(health_q(&est), q);
    // 0.15 s after the failure at 0.5 s, A1's random walk is the widest.
    let k_later = t.iter().position(|&tk| tk > 0.65).unwrap();
    for k in k_fail + 1..k_later {
        est.push(&Sample::new(t[k], &z[k], &all)).unwrap();
    }
    let q = health_q(&est);
    assert!(q[1..].iter().all(|&v| q[0] > v), "{q:?}");
    // A model that blows up on the next step: the recovery restarts the law.
    let dt = cfg.filter_dt();
    est.inject_fault(Some((t[k_later - 1] - 0.1 * dt, t[k_later] - 0.1 * dt)));
    est.push(&Sample::new(t[k_later], &z[k_later], &all))
        .unwrap();
    assert!(!est.recoveries().is_empty());
    assert_eq!(health_q(&est), vec![start; 5]);
}

/// A filter whose R is a ninth of the sensors' noise is biased in every full window, but
/// never ten times over the bound, so only `biased_updates` catches it. Each time the
/// windowed test has said biased that many updates in a row, the health variances are
/// re-opened to P0 with the body, the event is a `biased` recovery, and the count starts
/// again; with the setting at 0, or the divergence criteria off, nothing happens.
#[test]
fn a_filter_biased_for_long_reopens_health_and_body() {
    use reach::recovery::RecoveryCause;
    let (t, z) = measurements();
    let present = vec![true; 5];
    let mut cfg = config();
    for s in &mut cfg.sensors {
        for v in &mut s.covariance {
            *v /= 9.0;
        }
    }
    cfg.divergence.biased_updates = 40;
    let mut est = Estimator::from_config(&cfg).unwrap();
    let mut at = Vec::new();
    for k in 0..t.len() {
        let before = est.recoveries().len();
        let e = est
            .push(&Sample::new(t[k], &z[k], &present))
            .unwrap()
            .clone();
        if est.recoveries().len() > before {
            let r = est.recoveries().last().unwrap();
            assert_eq!(r.cause, RecoveryCause::Biased, "at {}", t[k]);
            let floor = cfg.filter.p0_health_sd * (1.0 - 1e-12);
            assert!(e.sd.iter().all(|&sd| sd >= floor), "{:?}", e.sd);
            at.push(k);
        }
    }
    // The window is full at update 50 (sample 50: sample 0 has no measurement), so the
    // 40th biased full window in a row is at sample 89, and the next 40 later.
    assert_eq!(at, vec![89, 129], "recoveries at samples {at:?}");

    // Off with 0, and off with the divergence criteria (as formats.md says).
    for (updates, enabled) in [(0, true), (40, false)] {
        cfg.divergence.biased_updates = updates;
        cfg.divergence.enabled = enabled;
        let mut est = Estimator::from_config(&cfg).unwrap();
        for k in 0..t.len() {
            est.push(&Sample::new(t[k], &z[k], &present)).unwrap();
        }
        assert!(est.recoveries().is_empty(), "{:?}", est.recoveries());
    }
}

/// The biased count runs on across a re-inflation of another cause: that keeps health and
/// restarts the window, so a filter whose NIS recoveries keep emptying the window (IMUs on A1
/// and A4, A2 failing: six of them, every health ending at 0) is still re-opened. The R/9
/// filter is biased in every full window; with a window of 20, `nis_factor = 1` and
/// `nis_updates = 30` its NIS recovery comes 30 full windows in, before the 50 that
/// `biased_updates` asks.
#[test]
fn the_biased_count_runs_on_across_an_nis_recovery() {
    use reach::recovery::RecoveryCause;
    let (t, z) = measurements();
    let present = vec![true; 5];
    let mut cfg = config();
    for s in &mut cfg.sensors {
        for v in &mut s.covariance {
            *v /= 9.0;
        }
    }
    cfg.consistency.window = 20;
    cfg.divergence.nis_factor = 1.0;
    cfg.divergence.nis_updates = 30;
    cfg.divergence.biased_updates = 50;
    let mut est = Estimator::from_config(&cfg).unwrap();
    let mut at = Vec::new();
    for k in 0..t.len() {
        let before = est.recoveries().len();
        est.push(&Sample::new(t[k], &z[k], &present)).unwrap();
        for r in &est.recoveries()[before..] {
            at.push((k, r.cause));
        }
    }
    // Full windows from sample 20: the 30th over the bound is sample 49, an NIS recovery,
    // and those 30 are biased too. The window is full again at sample 69 (20 updates after
    // the reset), and the 20 more biased ones the count needs end at sample 88, before the
    // next NIS recovery (30 in, at 98). Had the re-inflation ended the count, it would never
    // reach 50.
    assert!(
        at.starts_with(&[(49, RecoveryCause::Nis), (88, RecoveryCause::Biased)]),
        "{at:?}"
    );
}

/// `sample_steps` is the longest run of steps between two samples of the fastest sensor on the
/// schedule `simulate` samples it on (`sampled`), so a log of those samples alone is judged
/// and counted in its own periods: 1 whenever a sensor reads every step.
#[test]
fn sample_steps_is_the_fastest_sensors_longest_interval() {
    use reach::simulation::{sample_steps, sampled};
    let at = |rates: &[Option<f64>]| -> Vec<Sensor> {
        rates
            .iter()
            .map(|&r| Sensor {
                rate_hz: r,
                ..Sensor::bend(1)
            })
            .collect()
    };
    let dt = 0.01;
    for (rates, want) in [
        (vec![None], 1.0),
        (vec![Some(50.0), None], 1.0),
        (vec![Some(200.0)], 1.0),
        (vec![Some(100.0)], 1.0),
        (vec![Some(50.0)], 2.0),
        (vec![Some(20.0), Some(50.0)], 2.0),
        (vec![Some(30.0)], 4.0),
        (vec![Some(10.0)], 10.0),
    ] {
        assert_eq!(sample_steps(&at(&rates), dt), want, "{rates:?}");
        let fastest = rates
            .iter()
            .map(|r| r.unwrap_or(f64::INFINITY))
            .fold(0.0, f64::max);
        let r = fastest.is_finite().then_some(fastest);
        let ks: Vec<usize> = (0..1000).filter(|&k| sampled(r, k, dt)).collect();
        let longest = ks.windows(2).map(|w| w[1] - w[0]).max().unwrap();
        assert_eq!(longest as f64, want, "{rates:?}");
    }
    assert!(sample_steps(&at(&[Some(1e-300)]), dt) > 1e300);
}
