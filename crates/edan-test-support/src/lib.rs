//! Test helpers shared by edan's crates. [`CountingAllocator`] is the system allocator
//! with a per-thread counter, for the tests that prove a tick allocates nothing
//! (copper-rs's habit): install it in a test crate with
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: edan_test_support::CountingAllocator = edan_test_support::CountingAllocator;
//! ```
//!
//! and count a closure with [`count_allocations`]. Counting is per thread, so tests of one
//! binary running in parallel count only their own calls.

#![warn(missing_docs)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting allocations and reallocations made on a thread while
/// that thread counts.
pub struct CountingAllocator;

fn note() {
    // `try_with`: during thread teardown the thread-locals may be gone.
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
    }
}

// SAFETY: every call is forwarded to the system allocator unchanged; the counters are
// thread-local `Cell`s with const initializers, which allocate nothing.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(p, l, n) }
    }
}

/// Run `f`, counting the allocations this thread makes meanwhile (needs
/// [`CountingAllocator`] as the global allocator; without it the count is always zero,
/// which [`assert_counter_works`] catches).
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCS.with(|a| a.get());
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCS.with(|a| a.get()) - before)
}

/// Panic unless the counter sees an allocation made while counting (so a zero elsewhere
/// means something).
pub fn assert_counter_works() {
    let (v, n) = count_allocations(|| std::hint::black_box(vec![1u8; 3]));
    drop(v);
    assert!(n >= 1, "the counting allocator is not installed as the global allocator");
}

/// Start (`true`) or stop counting this thread's allocations (for loops that count only
/// some of their iterations).
pub fn counting(on: bool) {
    COUNTING.with(|c| c.set(on));
}

/// This thread's allocations counted so far.
pub fn allocations() -> usize {
    ALLOCS.with(|a| a.get())
}
