//! The Cramér–Rao analysis against closed forms, and its physics on the fish.
#![allow(clippy::single_range_in_vec_init)] // one sensor: its components are the range 0..1

use assrsim::{FishDesign, Gait, ModelOptions, Sensor};
use reach::observability::{ObservabilityConfig, Sensitivities, bound};

/// Two springs driven at their own frequencies, one displacement sensor that sees their sum:
/// `y_k = h1 sin(w1 t_k) + h2 sin(w2 t_k)` with noise variance r. The information is
/// `F = (1/r) [[Saa, Sab], [Sab, Sbb]]`, so `var(h1) >= r Sbb / (Saa Sbb - Sab^2)`.
#[test]
fn linear_toy_matches_the_closed_form() {
    let r = 0.04;
    let (w1, w2) = (2.0, 3.1);
    let ts: Vec<f64> = (1..=400).map(|k| 0.01 * k as f64).collect();
    let run = |h: &[f64]| -> Result<Vec<Vec<Option<f64>>>, ()> {
        Ok(ts
            .iter()
            .map(|&t| vec![Some(h[0] * (w1 * t).sin() + h[1] * (w2 * t).sin())])
            .collect())
    };
    let sens = Sensitivities::by_central_differences(
        &[1.0, 1.0],
        0.05,
        vec![0..1],
        vec![r],
        &[false],
        run,
    )
    .unwrap();
    let b = bound(&sens.fisher(&[0]));
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    for &t in &ts {
        let (a, c) = ((w1 * t).sin(), (w2 * t).sin());
        saa += a * a;
        sbb += c * c;
        sab += a * c;
    }
    let det = saa * sbb - sab * sab;
    let sd1 = (r * sbb / det).sqrt();
    let sd2 = (r * saa / det).sqrt();
    let corr = -sab / (saa * sbb).sqrt();
    println!(
        "sd {:?} vs ({sd1}, {sd2}), corr {} vs {corr}",
        b.sd, b.correlation[0][1]
    );
    assert!((b.sd[0] / sd1 - 1.0).abs() < 1e-9);
    assert!((b.sd[1] / sd2 - 1.0).abs() < 1e-9);
    assert!((b.correlation[0][1] - corr).abs() < 1e-9);
    assert!(b.condition.is_finite() && b.condition > 1.0);
}

/// Two springs the sensor cannot tell apart (same frequency): only their sum is observed, so
/// both bounds are infinite and the information is singular.
#[test]
fn indistinguishable_springs_are_unbounded() {
    let ts: Vec<f64> = (1..=200).map(|k| 0.01 * k as f64).collect();
    let run = |h: &[f64]| -> Result<Vec<Vec<Option<f64>>>, ()> {
        Ok(ts
            .iter()
            .map(|&t| vec![Some((h[0] + h[1]) * (2.0 * t).sin())])
            .collect())
    };
    let sens = Sensitivities::by_central_differences(
        &[1.0, 1.0],
        0.05,
        vec![0..1],
        vec![0.01],
        &[false],
        run,
    )
    .unwrap();
    let b = bound(&sens.fisher(&[0]));
    assert!(b.sd.iter().all(|s| s.is_infinite()), "{:?}", b.sd);
    assert!(b.condition.is_infinite());
    // No sensor at all: no information.
    let none = bound(&sens.fisher(&[]));
    assert!(none.sd.iter().all(|s| s.is_infinite()));
}

fn fish(sensors: Vec<Sensor>) -> ObservabilityConfig {
    let design = FishDesign::preset("paper-sim-5").unwrap();
    let gait = Gait::paper_default(design.n_actuators());
    let n = design.n_actuators();
    ObservabilityConfig {
        design,
        model_options: ModelOptions::default(),
        substeps: None,
        gait,
        sensors,
        dt: 0.01,
        duration: 6.0,
        skip_s: 1.0,
        health: vec![1.0; n],
        delta: 0.05,
    }
}

/// On the fish, a bend sensor on an actuator bounds that actuator's health more tightly than
/// any actuator without one, and more sensors never lose information.
#[test]
fn a_bend_sensor_bounds_its_own_actuator_best() {
    let cands: Vec<Sensor> = (1..=5).map(Sensor::bend).collect();
    let sens = Sensitivities::of_fish(&fish(cands)).unwrap();
    for k in 0..5 {
        let b = bound(&sens.fisher(&[k]));
        println!("bend on A{}: sd {:?}", k + 1, b.sd);
        for a in 0..5 {
            if a != k {
                assert!(b.sd[k] < b.sd[a], "A{}: {:?}", k + 1, b.sd);
            }
        }
    }
    let all: Vec<usize> = (0..5).collect();
    let full = bound(&sens.fisher(&all));
    let three = bound(&sens.fisher(&[1, 3, 4]));
    println!(
        "S12345 {:?}\nS245 {:?} cond {:.3e}",
        full.sd, three.sd, three.condition
    );
    for a in 0..5 {
        assert!(full.sd[a] <= three.sd[a] * (1.0 + 1e-9), "A{}", a + 1);
    }
}

/// Bad settings are refused with the field named, not simulated.
#[test]
fn bad_settings_name_the_field() {
    let mut c = fish(vec![Sensor::bend(1)]);
    c.delta = 0.0;
    let e = Sensitivities::of_fish(&c).unwrap_err().to_string();
    assert!(e.starts_with("delta:"), "{e}");
    let mut c = fish(vec![]);
    c.delta = 0.05;
    let e = Sensitivities::of_fish(&c).unwrap_err().to_string();
    assert!(e.starts_with("sensors:"), "{e}");
    let mut c = fish(vec![Sensor::bend(1)]);
    c.health.pop();
    let e = Sensitivities::of_fish(&c).unwrap_err().to_string();
    assert!(e.starts_with("health:"), "{e}");
    let mut c = fish(vec![Sensor::bend(1)]);
    c.skip_s = f64::NAN;
    let e = Sensitivities::of_fish(&c).unwrap_err().to_string();
    assert!(e.starts_with("skip_s:"), "{e}");
    // An operating health outside [0, 10] names its actuator.
    for (bad, shown) in [(f64::NAN, "NaN"), (-0.1, "-0.1"), (10.5, "10.5")] {
        let mut c = fish(vec![Sensor::bend(1)]);
        c.health[2] = bad;
        let e = Sensitivities::of_fish(&c).unwrap_err().to_string();
        assert_eq!(e, format!("health: A3's health {shown} is not in [0, 10]"));
    }
}

/// At a failed actuator's operating point (health 0, where the differences probe -delta), a
/// bend sensor on it still bounds it more tightly than any actuator without one: the failed
/// actuator's bend carries its health's signature even when it drives no torque.
#[test]
fn a_failed_actuator_is_bounded_by_its_own_bend_sensor() {
    let mut c = fish((1..=5).map(Sensor::bend).collect());
    c.health[1] = 0.0;
    let sens = Sensitivities::of_fish(&c).unwrap();
    let b = bound(&sens.fisher(&[1]));
    println!("A2 failed, bend on A2: sd {:?}", b.sd);
    assert!(b.sd[1].is_finite(), "{:?}", b.sd);
    for a in [0, 2, 3, 4] {
        assert!(b.sd[1] < b.sd[a], "A{}: {:?}", a + 1, b.sd);
    }
}
