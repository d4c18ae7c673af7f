//! After construction, `Stepper::step` and `ModalAnalysis::compute` allocate nothing. This
//! binary installs a counting global allocator, so it holds only this test.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use assrsim::{FishDesign, Gait, ModalAnalysis, Model, Stepper};

struct Counting;
static COUNT: AtomicUsize = AtomicUsize::new(0);
static ON: AtomicBool = AtomicBool::new(false);

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted(f: impl FnOnce()) -> usize {
    COUNT.store(0, Ordering::SeqCst);
    ON.store(true, Ordering::SeqCst);
    f();
    ON.store(false, Ordering::SeqCst);
    COUNT.load(Ordering::SeqCst)
}

#[test]
fn step_and_modal_analysis_allocate_nothing() {
    let v = counted(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert!(v >= 1, "counting allocator is not active");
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
