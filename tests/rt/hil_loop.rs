//! The HIL loop in-process: plant + reference controller over an in-memory bus in lockstep.

use crate::common;

use common::*;
use hoistsim::can::memory::MemoryBus;
use hoistsim::controller::RefController;
use hoistsim::rt::clock::MonotonicClock;
use hoistsim::rt::stats::Counters;
use hoistsim::rt::virtual_time::run_virtual;

/// The reference controller against the plant in virtual time, in memory, up to 200 s;
/// `extra_ticks` run on after the controller is done.
fn a_reference_trip(
    cfg: &hoistsim::config::Config,
    extra_ticks: u64,
) -> (common::MemoryLoop, RefController, std::sync::Arc<Counters>) {
    let (mut lp, mut ctrl_bus, counters) = memory_loop(cfg);
    let mut ctrl = RefController::new(cfg);
    run_virtual(
        &mut lp,
        &mut ctrl_bus,
        &mut ctrl,
        &MonotonicClock,
        extra_ticks,
        200_000,
    );
    (lp, ctrl, counters)
}

#[test]
fn reference_controller_completes_a_case1_trip_and_stops_at_the_target() {
    let cfg = config("paper-case2-damped.toml");
    let (lp, ctrl, counters) = a_reference_trip(&cfg, 2000);
    assert!(ctrl.done(), "controller finished, phase {:?}", ctrl.phase);
    assert_eq!(
        ctrl.saturated_commands, 0,
        "a normal trip stays inside the drive limit"
    );
    let o = *lp.outputs();
    let p = &lp.model().params;
    let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
    eprintln!(
        "final depth {} target {} ticks {} stuck {} rejected {}",
        o.cabin[0].depth_m,
        target,
        lp.ticks(),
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
    assert_eq!(lp.fault(), None);
}

#[test]
fn rejected_commands_are_not_applied_and_show_in_the_status_frame() {
    use hoistsim::can::command::Reject;
    use hoistsim::can::dbc::{DriveCommand, PlantStatus};
    use hoistsim::can::{Bus, Frame};
    let cfg = config("paper-case1.toml");
    let (mut lp, mut ctrl, counters) = memory_loop(&cfg);
    let good = |torque: i32, alive: u8| {
        let mut b = [0u8; 8];
        b.copy_from_slice(command_frame(torque, true, true, alive).payload());
        b
    };
    let status = |ctrl: &mut MemoryBus| {
        let mut last = None;
        while let Ok(Some(f)) = ctrl.recv() {
            if f.id == PlantStatus::ID {
                last = Some(PlantStatus::decode(f.payload()).unwrap());
            }
        }
        last.expect("a status frame")
    };
    // one good command: Running
    ctrl.send(&Frame::new(DriveCommand::ID, false, &good(100_000, 0), 0))
        .unwrap();
    common::vtick(&mut lp);
    let s = status(&mut ctrl);
    assert_eq!(s.plant_mode, PlantStatus::PLANT_MODE_RUNNING);
    assert!(!s.fault_bad_input);
    // bad ones: CRC, DLC, unknown id, extended id, RTR, alive frozen, torque beyond the limit
    let mut bad_crc = good(999_999, 1);
    bad_crc[7] ^= 0xFF;
    let mut rtr = Frame::new(DriveCommand::ID, false, &good(999_999, 1), 0);
    rtr.rtr = true;
    let frames = [
        Frame::new(DriveCommand::ID, false, &bad_crc, 0),
        Frame::new(DriveCommand::ID, false, &good(999_999, 1)[..6], 0),
        Frame::new(0x7AB, false, &[0; 8], 0),
        Frame::new(DriveCommand::ID, true, &good(999_999, 1), 0),
        rtr,
        Frame::new(DriveCommand::ID, false, &good(999_999, 0), 0),
        Frame::new(DriveCommand::ID, false, &good(8_000_000, 1), 0),
    ];
    for f in &frames {
        ctrl.send(f).unwrap();
    }
    common::vtick(&mut lp);
    let s = status(&mut ctrl);
    assert!(s.fault_bad_input);
    assert_eq!(s.frames_rejected, 7);
    assert_eq!(
        lp.latch_state().torque_nm,
        100_000.0,
        "no rejected torque was applied"
    );
    for r in [
        Reject::Crc,
        Reject::Dlc,
        Reject::UnknownId,
        Reject::IdType,
        Reject::Remote,
        Reject::AliveFrozen,
        Reject::TorqueRange,
    ] {
        assert_eq!(lp.rejections().get(r), 1, "{r:?}");
    }
    assert_eq!(Counters::get(&counters.rejected), 7);
    // the flag clears on the next status after a clean interval
    ctrl.send(&Frame::new(DriveCommand::ID, false, &good(100_000, 2), 0))
        .unwrap();
    common::vtick(&mut lp);
    assert!(!status(&mut ctrl).fault_bad_input);
}

#[test]
fn a_plant_fault_latches_fault_mode_and_the_plant_keeps_serving_its_frozen_state() {
    use hoistsim::can::dbc::PlantStatus;
    use hoistsim::can::Bus;
    let mut cfg = config("paper-case1.toml");
    // Supervision set to report only: nothing brakes the runaway, the geometry limit ends it.
    use hoistsim::config::TripAction::Report;
    let v = &mut cfg.supervision;
    v.overwind_action = Report;
    v.overspeed_action = Report;
    v.slack_action = Report;
    v.overload_action = Report;
    v.slip_action = Report;
    let (mut lp, mut ctrl, _counters) = memory_loop(&cfg);
    // Full drive torque upwards with the brake released: the loaded cabin runs into the headframe.
    let mut last_status = None;
    for k in 0..400_000u32 {
        ctrl.send(&command_frame(2_500_000, true, true, (k % 16) as u8))
            .unwrap();
        common::vtick(&mut lp);
        while let Ok(Some(f)) = ctrl.recv() {
            if f.id == PlantStatus::ID {
                last_status = Some(PlantStatus::decode(f.payload()).unwrap());
            }
        }
        if lp.fault().is_some() && k % 1000 == 999 {
            break;
        }
    }
    let s = last_status.unwrap();
    assert_eq!(lp.fault(), Some(hoistsim::plant::PlantFault::GeometryLimit));
    assert_eq!(s.plant_mode, PlantStatus::PLANT_MODE_FAULT);
    assert!(
        s.fault_geometry && !s.brake_released && !s.drive_enabled,
        "fault means the safe-state input"
    );
    let frozen = *lp.outputs();
    let tick = lp.ticks();
    common::vtick(&mut lp);
    assert_eq!(lp.ticks(), tick + 1, "ticks go on");
    assert_eq!(
        lp.outputs().cabin[0].depth_m,
        frozen.cabin[0].depth_m,
        "state frozen"
    );
    assert!(ctrl.recv().unwrap().is_some(), "frames still published");
}

#[test]
fn reference_controller_follows_every_motion_law_to_the_target() {
    use hoistsim::config::MotionLawKind;
    for law in [
        MotionLawKind::Trapezoid,
        MotionLawKind::Sine,
        MotionLawKind::SCurve,
    ] {
        let mut cfg = config("paper-case2-damped.toml");
        cfg.trip.law = law;
        cfg.trip.jerk_m_s3 = Some(0.5);
        cfg.validate().unwrap();
        let (lp, ctrl, _counters) = a_reference_trip(&cfg, 1000);
        let p = &lp.model().params;
        let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
        let depth = lp.outputs().cabin[0].depth_m;
        assert!(ctrl.done(), "{law:?}");
        assert!(
            (depth - target).abs() < 0.03,
            "{law:?}: stopped at {depth} m, target {target} m"
        );
        assert_eq!(ctrl.saturated_commands, 0, "{law:?}");
    }
}

#[test]
fn the_shuttling_reference_controller_drives_there_and_back() {
    use hoistsim::can::Bus;
    let mut cfg = config("rehearsal-shaft.toml");
    cfg.trip.target_depth1_m = 700.0; // a short trip: 230 m up, then back down
    cfg.validate().unwrap();
    let (mut lp, mut bus, _c) = memory_loop(&cfg);
    let mut ctrl = hoistsim::controller::RefController::new(&cfg);
    let p = hoistsim::model::params(&cfg);
    let mut depth_after_first = None;
    for _ in 0..200_000 {
        while let Ok(Some(f)) = bus.recv() {
            ctrl.on_frame(&f);
        }
        if ctrl.done() {
            if ctrl.trips_done == 0 {
                depth_after_first = Some(lp.outputs().cabin[0].depth_m);
                ctrl.next_trip();
            } else {
                break;
            }
        }
        let _ = bus.send(&ctrl.command(lp.t_s()));
        common::vtick(&mut lp);
    }
    let up = depth_after_first.expect("the first trip ended");
    let back = lp.outputs().cabin[0].depth_m;
    let target_up = 700.0 + p.static_elongation_m(0, 700.0);
    let target_back = 930.0 + p.static_elongation_m(0, 930.0);
    // Measured the tick the controller is done, with the cabin still bouncing on its rope.
    assert!((up - target_up).abs() < 0.25, "up: {up} vs {target_up}");
    assert!(
        (back - target_back).abs() < 0.25,
        "back: {back} vs {target_back}"
    );
    assert!(
        lp.hoist_state().sup.counts.iter().all(|c| *c == 0),
        "nothing tripped: {:?}",
        lp.hoist_state().sup.counts
    );
}
