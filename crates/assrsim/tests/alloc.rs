//! After construction, `Stepper::step` and `ModalAnalysis::compute` allocate nothing. This
//! binary installs a counting global allocator, so it holds only this test.
#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{assert_counting, counted};

use assrsim::{FishDesign, Gait, ModalAnalysis, Model, Stepper};

#[test]
fn step_and_modal_analysis_allocate_nothing() {
    assert_counting();
    // ucsd-3: rigid groups (central-difference stiffness); paper-sim-5: all nodes free.
    for (preset, k) in [("ucsd-3", 2), ("paper-sim-5", 1)] {
        let d = FishDesign::preset(preset)
            .unwrap()
            .with_elements_per_segment(k);
        let model = Model::new(&d).unwrap();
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
    }
}
