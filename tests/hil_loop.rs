//! The HIL loop in-process: plant + reference controller over an in-memory bus in lockstep.

mod common;

use common::*;
use hoistsim::can::memory::MemoryBus;
use hoistsim::controller::RefController;
use hoistsim::rt::hil::{run_with_controller, HilLoop};
use hoistsim::rt::stats::{stats_channel, Counters};
use std::sync::Arc;

#[test]
fn reference_controller_completes_a_case1_trip_and_stops_at_the_target() {
    let cfg = config("paper-case2-damped.toml");
    let (plant_bus, mut ctrl_bus) = MemoryBus::pair(64);
    let counters = Arc::new(Counters::default());
    let (pipe, _sink) = stats_channel();
    let mut lp = HilLoop::new(&cfg, plant_bus, counters.clone(), pipe, None, 1);
    let mut ctrl = RefController::new(&cfg);
    run_with_controller(&mut lp, &mut ctrl_bus, &mut ctrl, 2000, 200_000);
    assert!(ctrl.done(), "controller finished, phase {:?}", ctrl.phase);
    let o = lp.state.out;
    let p = &lp.model.params;
    let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
    eprintln!(
        "final depth {} target {} ticks {} stuck {} rejected {}",
        o.cabin[0].depth_m,
        target,
        lp.state.tick,
        o.drum_stuck,
        Counters::get(&counters.rejected)
    );
    assert!(
        (o.cabin[0].depth_m - target).abs() < 0.05,
        "stopped at {} m, target {target} m",
        o.cabin[0].depth_m
    );
    assert!(o.drum_stuck, "brake holds at the end");
    assert_eq!(Counters::get(&counters.rejected), 0);
    assert_eq!(lp.sup.fault, None);
}
