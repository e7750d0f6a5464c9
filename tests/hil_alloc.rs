//! After warm-up a HIL tick (read, check, latch, step, encode, write, stats) allocates nothing.

use hoistsim::can::memory::MemoryBus;
use hoistsim::can::Bus;
use hoistsim::controller::RefController;
use hoistsim::rt::hil::HilLoop;
use hoistsim::rt::stats::{stats_channel, Counters, PhaseHists};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
thread_local! { static COUNTING: Cell<bool> = const { Cell::new(false) }; }

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn a_hil_tick_allocates_nothing_after_warm_up() {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/paper-case1.toml");
    let cfg = hoistsim::config::Config::load(&path).unwrap();
    let (plant_bus, mut ctrl_bus) = MemoryBus::pair(256);
    let (pipe, mut sink) = stats_channel();
    let mut lp = HilLoop::new(
        &cfg,
        plant_bus,
        Arc::new(Counters::default()),
        pipe,
        None,
        1,
    );
    let mut ctrl = RefController::new(&cfg);
    let mut tick = |lp: &mut HilLoop<MemoryBus>, count: bool| {
        while let Ok(Some(f)) = ctrl_bus.recv() {
            ctrl.on_frame(&f);
        }
        let _ = ctrl_bus.send(&ctrl.command(0));
        COUNTING.with(|c| c.set(count));
        lp.read_all();
        let (s, w) = lp.step_and_publish(false);
        PhaseHists::record(&mut lp.pipe.cur.step, s);
        PhaseHists::record(&mut lp.pipe.cur.write, w);
        if lp.state.tick % 1000 == 0 {
            lp.pipe.publish();
        }
        COUNTING.with(|c| c.set(false));
        sink.drain();
    };
    for _ in 0..2000 {
        tick(&mut lp, false);
    }
    let before = ALLOCS.load(Ordering::SeqCst);
    for _ in 0..20_000 {
        tick(&mut lp, true); // 20 s of trip: start, acceleration, cruise; nodes released
    }
    assert_eq!(ALLOCS.load(Ordering::SeqCst) - before, 0);
    assert!(
        lp.state.out.cabin[0].velocity_m_s < -5.0,
        "the trip really ran"
    );
}
