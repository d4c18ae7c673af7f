//! After construction, `Stepper::step` (lumped and corrected end masses), `BatchStepper`'s
//! load, step, store and accelerations, `ModalAnalysis::compute`, `IterationMatrix::refresh`,
//! `ImplicitStepper::step` and `ImplicitTrajectory::step` allocate nothing. This
//! binary installs a counting global allocator, so it holds only this test.
#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{assert_counting, counted};

use assrsim::{
    BatchStepper, EndMass, FishDesign, Gait, ImplicitSettings, ImplicitStepper, ImplicitTrajectory,
    IterationMatrix, LANES, ModalAnalysis, Model, ModelOptions, Scheme, Stepper,
    TrajectorySettings,
};

#[test]
fn step_and_modal_analysis_allocate_nothing() {
    assert_counting();
    // ucsd-3: rigid groups (central-difference stiffness); paper-sim-5: all nodes free, with
    // the lumped and the corrected end mass (its 3x3 end solve).
    for (preset, k, end_mass) in [
        ("ucsd-3", 2, EndMass::Lumped),
        ("paper-sim-5", 1, EndMass::Lumped),
        ("paper-sim-5", 2, EndMass::Corrected),
    ] {
        let d = FishDesign::preset(preset)
            .unwrap()
            .with_elements_per_segment(k);
        let opts = ModelOptions {
            end_mass,
            ..ModelOptions::default()
        };
        let model = Model::with_options(&d, opts).unwrap();
        let gait = Gait::paper_default(model.n_actuators());
        let health = vec![0.8; model.n_actuators()];
        let mut st = model.initial_state();
        let mut stepper = Stepper::new(&model, 0.01);
        let mut ma = ModalAnalysis::new(&model);
        // First calls outside the count (lazily sized caches, thread-local scratch).
        stepper.step(&model, &gait, &health, &mut st, 0.0);
        ma.compute(&model, &st, true).unwrap();
        let c = counted(|| {
            for i in 1..20 {
                stepper.step(&model, &gait, &health, &mut st, 0.01 * i as f64);
            }
        });
        assert_eq!(c, 0, "{preset}: Stepper::step allocated {c} times");
        let c = counted(|| {
            for _ in 0..3 {
                ma.compute(&model, &st, true).unwrap();
            }
        });
        assert_eq!(c, 0, "{preset}: ModalAnalysis::compute allocated {c} times");
        if BatchStepper::supports(&model) {
            let mut batch = BatchStepper::from_stepper(&model, &stepper).unwrap();
            let mut acc = vec![0.0; model.n_dof()];
            // the first step outside the count (pulp's one-time feature detection)
            batch.step(&model, &gait, 0.2);
            let c = counted(|| {
                for i in 0..5 {
                    for l in 0..LANES {
                        batch.load(l, &st.q, &st.v, &health);
                    }
                    batch.step(&model, &gait, 0.2 + 0.01 * i as f64);
                    batch.store(i % LANES, &mut st.q, &mut st.v);
                    batch.accelerations(&model, &gait, 0.3);
                    batch.acceleration(i % LANES, &mut acc);
                }
            });
            assert_eq!(c, 0, "{preset}: BatchStepper allocated {c} times");
        }
        let mut mat = IterationMatrix::new(&model, 0.01, Scheme::Bathe);
        let mut imp = ImplicitStepper::new(&model, ImplicitSettings::default());
        // Converged or not (the error path must not allocate either).
        let _ = imp.step_refreshing(&model, &gait, &health, &mut st, 0.2, &mut mat);
        let c = counted(|| {
            for i in 21..30 {
                let t = 0.01 * i as f64;
                let _ = imp.step_refreshing(&model, &gait, &health, &mut st, t, &mut mat);
            }
        });
        assert_eq!(c, 0, "{preset}: the implicit step allocated {c} times");
        let mut tr = ImplicitTrajectory::new(&model, 0.01, TrajectorySettings::default());
        let c = counted(|| {
            for i in 30..40 {
                tr.step(&model, &gait, &health, &mut st, 0.01 * i as f64);
            }
        });
        assert_eq!(
            c, 0,
            "{preset}: the implicit trajectory allocated {c} times"
        );
    }
}
