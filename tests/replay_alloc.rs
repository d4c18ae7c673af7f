//! The per-sample modal covariance reset of `reach replay` (embedded ucsd-3 scenario, modal
//! sigma points) allocates nothing once its workspace exists. This binary installs a counting
//! global allocator, so it holds only this test.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use reach::replay::CovarianceReset;
use reach::run::Reach;
use reach::scenario::Scenario;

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

#[test]
fn modal_reset_allocates_nothing() {
    let sc = Scenario::from_toml(reach::lab::UCSD3_SCENARIO, "ucsd-3").unwrap();
    assert!(sc.filter.modal_sigma_points && sc.filter.reset_modes_below_hz.is_some());
    let mut reach = Reach::new(&sc).unwrap();
    let mut resets = CovarianceReset::new(&reach);
    // One filter step so the reset starts from a posterior, and one reset outside the count.
    let n = sc.n_actuators();
    reach
        .step(0.0, sc.dt, &vec![0.0; n], &vec![true; n])
        .unwrap();
    resets.reset(&mut reach, &sc).unwrap();
    let before = reach.ukf.covariance().to_owned();
    // The reset gave the soft mode its variance (not only the health block).
    let off = reach.model.health_offset();
    let body_var: f64 = (0..off).map(|i| before[(i, i)]).sum();
    assert!(
        body_var > 1e-8,
        "no modal variance in the body block ({body_var:e})"
    );

    let v = std::hint::black_box(vec![1u8; 16]);
    COUNT.store(0, Ordering::SeqCst);
    ON.store(true, Ordering::SeqCst);
    for _ in 0..5 {
        resets.reset(&mut reach, &sc).unwrap();
    }
    ON.store(false, Ordering::SeqCst);
    let c = COUNT.load(Ordering::SeqCst);
    drop(v);
    assert_eq!(c, 0, "5 modal resets allocated {c} times");
    // Same estimate, same reset: the same covariance (deterministic).
    let after = reach.ukf.covariance();
    for j in 0..after.ncols() {
        for i in 0..after.nrows() {
            assert_eq!(
                after[(i, j)].to_bits(),
                before[(i, j)].to_bits(),
                "P[{i},{j}]"
            );
        }
    }
    // The counter works: a Vec allocation while counting is seen.
    ON.store(true, Ordering::SeqCst);
    let w = std::hint::black_box(vec![1u8; 16]);
    ON.store(false, Ordering::SeqCst);
    drop(w);
    assert!(
        COUNT.load(Ordering::SeqCst) > c,
        "counting allocator is not active"
    );
}
