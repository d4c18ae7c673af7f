//! [`BatchStepper`]: four states advanced in SIMD lanes give [`Stepper::step`]'s bits, lane by
//! lane (from a fresh acceleration, as for sigma points), on the meshes the filter uses, with both end masses, with healths that differ per lane
//! and through the scalar fallbacks.

use assrsim::{
    BatchStepper, EndMass, FishDesign, Gait, LANES, Model, ModelOptions, State, Stepper,
};

fn model(elements_per_segment: usize, end_mass: EndMass) -> Model {
    let d = FishDesign::preset("paper-sim-5")
        .unwrap()
        .with_elements_per_segment(elements_per_segment);
    let opts = ModelOptions {
        end_mass,
        ..ModelOptions::default()
    };
    Model::with_options(&d, opts).unwrap()
}

/// A swimming state, then each lane nudged differently, as sigma points are.
fn lane_states(m: &Model, gait: &Gait, dt: f64) -> Vec<State> {
    let mut st = m.initial_state();
    let mut stepper = Stepper::new(m, dt);
    let health = vec![1.0; m.n_actuators()];
    for k in 0..60 {
        stepper.step(m, gait, &health, &mut st, k as f64 * dt);
    }
    (0..LANES)
        .map(|l| {
            let mut s = st.clone();
            let j = (5 * l + 1) % s.q.len();
            s.q[j] += 1e-3 * (l as f64 + 1.0);
            let nv = s.v.len();
            s.v[(j + 7) % nv] -= 1e-2 * l as f64;
            s
        })
        .collect()
}

fn check(m: &Model, turn: f64) -> u64 {
    let dt = 0.01;
    let gait = Gait::preset("linear", m.design()).unwrap();
    let scalar = Stepper::new(m, dt);
    let mut batch = BatchStepper::from_stepper(m, &scalar).unwrap();
    assert_eq!(batch.substeps(), scalar.substeps());
    let mut states = lane_states(m, &gait, dt);
    // a whole turn added to a node angle exercises the wrap's scalar fallback
    states[2].q[5] += turn;
    let na = m.n_actuators();
    let healths: Vec<Vec<f64>> = (0..LANES)
        .map(|l| (0..na).map(|k| 1.0 - 0.1 * ((k + l) % 4) as f64).collect())
        .collect();
    let mut reference = states.clone();
    let mut steppers: Vec<Stepper> = (0..LANES).map(|_| scalar.clone()).collect();
    for (l, s) in states.iter().enumerate() {
        batch.load(l, &s.q, &s.v, &healths[l]);
    }
    let t0 = 0.6;
    for k in 0..20 {
        let t = t0 + k as f64 * dt;
        batch.step(m, &gait, t);
        for l in 0..LANES {
            // a sigma point never continues the previous step: no first-same-as-last
            steppers[l].invalidate();
            steppers[l].step(m, &gait, &healths[l], &mut reference[l], t);
        }
    }
    let mut out = m.initial_state();
    for (l, r) in reference.iter().enumerate() {
        batch.store(l, &mut out.q, &mut out.v);
        assert!(r.q.iter().all(|x| x.is_finite()));
        for (i, (a, b)) in out.q.iter().zip(&r.q).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "lane {l} q[{i}]: {a} vs {b}");
        }
        for (i, (a, b)) in out.v.iter().zip(&r.v).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "lane {l} v[{i}]: {a} vs {b}");
        }
    }
    assert_eq!(
        batch.counters().force_evals,
        20 * (scalar.substeps() as u64 + 1)
    );
    batch.counters().scalar_fixups
}

#[test]
fn lanes_reproduce_the_scalar_stepper_bit_for_bit() {
    for eps in [1, 2, 4] {
        for end in [EndMass::Lumped, EndMass::Corrected] {
            let fixups = check(&model(eps, end), 0.0);
            assert_eq!(
                fixups, 0,
                "{eps} el, {end:?}: a swimming fish needs no fallback"
            );
        }
    }
}

#[test]
fn the_scalar_fallbacks_keep_the_bits() {
    // node angles a whole turn away from their chord: the wrap falls back, every sub-step
    let m = model(2, EndMass::Corrected);
    let fixups = check(&m, 4.0 * std::f64::consts::PI);
    assert!(fixups > 0, "the wrap fallback was exercised");
}

#[test]
fn rigid_groups_are_refused() {
    let d = FishDesign::preset("ucsd-3").unwrap();
    let m = Model::new(&d).unwrap();
    assert!(!BatchStepper::supports(&m));
    let err = BatchStepper::from_stepper(&m, &Stepper::new(&m, 0.01)).unwrap_err();
    assert!(err.to_string().contains("all free"), "{err}");
    assert!(BatchStepper::supports(&model(1, EndMass::Lumped)));
}

/// `BatchStepper::accelerations` gives `Stepper::accelerations` per lane, to the bit (the IMU
/// measurement model's input).
#[test]
fn lane_accelerations_match_the_scalar_ones() {
    let m = model(2, EndMass::Corrected);
    let gait = Gait::preset("linear", m.design()).unwrap();
    let mut scalar = Stepper::new(&m, 0.01);
    let mut batch = BatchStepper::from_stepper(&m, &scalar).unwrap();
    let states = lane_states(&m, &gait, 0.01);
    let healths: Vec<Vec<f64>> = (0..LANES)
        .map(|l| vec![1.0 - 0.2 * l as f64; m.n_actuators()])
        .collect();
    for (l, s) in states.iter().enumerate() {
        batch.load(l, &s.q, &s.v, &healths[l]);
    }
    batch.accelerations(&m, &gait, 0.73);
    let mut got = vec![0.0; m.n_dof()];
    for (l, s) in states.iter().enumerate() {
        batch.acceleration(l, &mut got);
        let want = scalar.accelerations(&m, &gait, &healths[l], s, 0.73);
        assert!(want.iter().any(|a| a.abs() > 1e-3));
        for (i, (a, b)) in got.iter().zip(want).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "lane {l} acc[{i}]: {a} vs {b}");
        }
    }
}
