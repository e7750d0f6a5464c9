//! After warm-up a HIL tick (read, check, latch, step, encode, write, stats) allocates nothing.

use hoistsim::can::memory::MemoryBus;
use hoistsim::can::Bus;
use hoistsim::controller::RefController;
use hoistsim::model::settings::{LoopSettings, Transport};
use hoistsim::rt::clock::MonotonicClock;
use hoistsim::rt::hooks::NoHooks;
use hoistsim::rt::stats::{stats_channel, Counters, PhaseHists};
use hoistsim::rt::HilLoop;
use std::sync::Arc;

#[test]
fn a_hil_tick_allocates_nothing_after_warm_up() {
    use hoistsim::rt::pacer::Stall;
    use hoistsim::rt::{Read, TickTime};
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/paper-case1.toml");
    let cfg = hoistsim::config::Config::load(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let (plant_bus, mut ctrl_bus) = MemoryBus::pair(256);
    let (pipe, mut sink) = stats_channel();
    let counters = Arc::new(Counters::default());
    let dir = tempfile::tempdir().unwrap();
    let spec = hoistsim::rt::record::RecordingSpec {
        dir: dir.path(),
        config_text: &text,
        iface: "hoist0",
        initial_mechanical_j: 0.0,
        dt_s: cfg.sim.dt_s,
        trace_every: cfg.sim.trace_every as u64,
        capacity: 1 << 20,
        force: false,
    };
    let (rec, rec_h) = hoistsim::rt::record::start(&spec, counters.clone()).unwrap();
    let settings = LoopSettings::of(&cfg, Transport::InProcess, false);
    let mut lp = HilLoop::new(
        hoistsim::model::build(&cfg),
        settings,
        plant_bus,
        NoHooks,
        counters.clone(),
        pipe,
        Some(rec),
    );
    let mut ctrl = RefController::new(&cfg);
    let mut window = PhaseHists::new();
    let clock = MonotonicClock;
    let mut n = 0u64;
    let mut tick = |lp: &mut HilLoop<MemoryBus, NoHooks>, count: bool| {
        while let Ok(Some(f)) = ctrl_bus.recv() {
            ctrl.on_frame(&f);
        }
        let _ = ctrl_bus.send(&ctrl.command(lp.t_s()));
        n += 1;
        // Alternate the drivers' tick kinds: virtual time, real time (with now and then a
        // stall and a catch-up tick, which log an event).
        let t = if n.is_multiple_of(2) {
            TickTime::virtual_time(1_000_000, false)
        } else {
            TickTime {
                read: Read::UpTo(u64::MAX - 1),
                listened_ns: 1_000_000,
                late_ns: Some(5_000),
                catch_up: n.is_multiple_of(101),
                skipped: 0,
                stall: n.is_multiple_of(997).then_some(Stall {
                    ns: 60_000_000,
                    skipped: 0,
                    paused_ns: 0,
                }),
                force_publish: false,
            }
        };
        crate::count(count);
        lp.tick(&t, &clock);
        crate::count(false);
        sink.drain(&mut window);
    };
    for _ in 0..2000 {
        tick(&mut lp, false);
    }
    let before = crate::allocs();
    for _ in 0..20_000 {
        tick(&mut lp, true); // 20 s of trip: start, acceleration, cruise; nodes released
    }
    assert_eq!(crate::allocs() - before, 0);
    assert!(
        lp.outputs().cabin[0].velocity_m_s < -5.0,
        "the trip really ran"
    );
    assert!(Counters::get(&counters.stalls) >= 10, "the stall path ran");
    lp.finish();
    lp.close_recorder();
    rec_h.join().unwrap().unwrap();
}
