//! A counting global allocator for the allocation tests (`#[path]`-included by each test binary
//! that checks a hot path allocates nothing; a binary has one global allocator, so each such
//! binary holds only its allocation test).
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static COUNT: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only the thread inside `counted` counts. Counting every thread made the tests flaky on a
    // busy core (4 to 6 allocations, about one run in six with the test pinned to a loaded
    // core), most likely through libtest's main thread: it blocks on its result channel after
    // spawning the test thread, which may allocate a waiter entry, and when the scheduler runs
    // it only after the test has started counting, that was charged to the code under test (not
    // traced to the allocation itself). The hot paths these tests measure run serially
    // (`parallel = false`), on the calling thread.
    // A `const` thread-local without destructor: reading it never allocates.
    static ON: Cell<bool> = const { Cell::new(false) };
}

fn on() -> bool {
    ON.with(Cell::get)
}

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if on() {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if on() {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if on() {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on the calling thread.
pub fn counted(f: impl FnOnce()) -> usize {
    COUNT.store(0, Ordering::SeqCst);
    ON.with(|on| on.set(true));
    f();
    ON.with(|on| on.set(false));
    COUNT.load(Ordering::SeqCst)
}

/// Panics unless the counter sees a `Vec` allocation (the allocator is installed and counting).
pub fn assert_counting() {
    let n = counted(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert!(n >= 1, "counting allocator is not active");
}
