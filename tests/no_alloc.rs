//! The plant step must not touch the heap: a counting global allocator proves it.

mod common;

use common::*;
use hoistsim::config::RopeModelKind;
use hoistsim::plant::Input;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// Counts allocations of this test's thread only (the harness's own threads allocate too, and
/// counting them made the test flaky on a busy machine).
struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
thread_local! { static COUNTING: Cell<bool> = const { Cell::new(false) }; }

fn counting() -> bool {
    COUNTING.try_with(|c| c.get()).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn plant_steps_allocate_nothing() {
    // Every model of the registry (a new one is checked without editing this test).
    for &rope in RopeModelKind::ALL {
        let res = rope.reference_resolution();
        let mut c = case1(rope, res);
        c.hoist_rope.damping_time_s = 0.002;
        c.drum.coulomb_friction_torque_nm = 1000.0;
        let m = hoistsim::model::build(&c);
        for input in [
            Input::prescribed(),
            Input::torque(4.0e5),
            Input {
                brake_torque_nm: 2e6,
                ..Input::torque(0.0)
            },
        ] {
            // The rope layer alone (batch) and the whole hoist (HIL).
            for whole in [false, true] {
                let tick = |st: &mut hoistsim::plant::Data| {
                    if whole {
                        hoistsim::plant::step(&m, st, &input)
                    } else {
                        hoistsim::plant::rope::step(&m, &m.params, st, &input)
                    }
                };
                let mut st = if whole {
                    hoistsim::plant::Data::new(&m)
                } else {
                    hoistsim::plant::Data::rope_at_rest(&m)
                };
                tick(&mut st).unwrap(); // warm-up
                let before = ALLOCS.load(Ordering::SeqCst);
                COUNTING.with(|c| c.set(true));
                for _ in 0..3000 {
                    // 3 s: the lumped chain releases/absorbs nodes in prescribed mode
                    let _ = tick(&mut st);
                }
                COUNTING.with(|c| c.set(false));
                let after = ALLOCS.load(Ordering::SeqCst);
                assert_eq!(
                    after - before,
                    0,
                    "{rope:?} {input:?} whole hoist {whole}: {} allocations in 3000 steps",
                    after - before
                );
            }
        }
    }
}
