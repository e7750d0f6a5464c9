//! Allocation: the plant step and the HIL tick allocate nothing after warm-up (one counting allocator for the binary; each thread counts its own).
//!
//! One test binary per layer (docs/architecture.md); run one module with
//! `cargo test --release --test alloc MODULE::`.

#[path = "../common/mod.rs"]
mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts the allocations of the threads that asked for it (the harness's own threads and
/// the other tests allocate too; counting them made the tests flaky on a busy machine).
struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// Count this thread's allocations from now on (`true`) or stop (`false`).
pub fn count(on: bool) {
    COUNTING.with(|c| c.set(on));
}

/// Allocations this thread made while counting.
pub fn allocs() -> u64 {
    ALLOCS.with(|a| a.get())
}

mod hil_alloc;
mod no_alloc;
