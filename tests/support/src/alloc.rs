//! A counting global allocator for the tests that prove a hot path
//! allocates nothing: each such test binary installs it with
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: test_support::CountingAlloc = test_support::CountingAlloc;
//! ```
//!
//! and reads [`allocations`] around the code under test. Only the calling
//! thread's allocations are counted, so the harness's threads cannot disturb
//! the count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Forwards to the system allocator and counts this thread's allocations.
pub struct CountingAlloc;

thread_local! {
    // Const-initialised: reading it never allocates.
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations this thread made so far (under [`CountingAlloc`]; always 0
/// in a binary that did not install it).
pub fn allocations() -> u64 {
    COUNT.with(Cell::get)
}
