//! Every fault type does what it says, measured at the plant or on the bus.

use crate::common;

use common::{command_frame, config, memory_loop};
use hoistsim::can::command::Reject;
use hoistsim::can::dbc::PlantStatus;
use hoistsim::can::memory::MemoryBus;
use hoistsim::can::Bus;
use hoistsim::plant::hoist::faults::PlantFaultEvent as P;
use hoistsim::rt::hooks::NoHooks;
use hoistsim::rt::stats::Counters;
use hoistsim::rt::HilLoop;
use hoistsim::scenario::event::Action;

type Lp = HilLoop<MemoryBus, NoHooks>;

fn shaft() -> hoistsim::config::Config {
    config("rehearsal-shaft.toml")
}

/// Tick the loop `n` times with no commands (Ready: brake applied) and return the mean of
/// `f` over the last half.
fn settle(lp: &mut Lp, ctrl: &mut MemoryBus, n: usize, f: impl Fn(&Lp) -> f64) -> f64 {
    let mut acc = 0.0;
    for k in 0..n {
        common::vtick(lp);
        while let Ok(Some(_)) = ctrl.recv() {}
        if k >= n / 2 {
            acc += f(lp);
        }
    }
    acc / (n - n / 2) as f64
}

#[test]
fn payload_stiffness_and_damping_change_the_rope_as_the_closed_forms_say() {
    // Cabin 1 at the top (30 m): a short, stiff branch that settles quickly.
    let cfg = config("rehearsal-shaft-down.toml");
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    // A heavily damped rope (eta x 100 = 0.1 s) settles within the averaging windows.
    lp.apply(Action::Plant(P::RopeDamping { factor: 100.0 }), true);
    let t_cabin = |lp: &Lp| lp.outputs().branch[0].tension_cabin_n;
    let u = |lp: &Lp| lp.outputs().branch[0].elongation_m;
    let t0 = settle(&mut lp, &mut ctrl, 4000, t_cabin);
    let u0 = settle(&mut lp, &mut ctrl, 4000, u);
    lp.apply(
        Action::Plant(P::Payload {
            cabin: 0,
            delta_kg: 5000.0,
        }),
        true,
    );
    let t1 = settle(&mut lp, &mut ctrl, 8000, t_cabin);
    let dt = t1 - t0;
    assert!(
        (dt - 5000.0 * 9.81).abs() < 0.05 * 5000.0 * 9.81,
        "cabin tension +{dt} N"
    );
    let u1 = settle(&mut lp, &mut ctrl, 4000, u);
    lp.apply(
        Action::Plant(P::Payload {
            cabin: 0,
            delta_kg: 5000.0,
        }),
        false,
    );
    settle(&mut lp, &mut ctrl, 8000, u);
    lp.apply(
        Action::Plant(P::RopeStiffness {
            factor: 0.5,
            rope: None,
        }),
        true,
    );
    let u2 = settle(&mut lp, &mut ctrl, 8000, u);
    assert!(u1 > u0, "more payload, more stretch");
    // The sudden change shakes the hoist (the rope even slips a little on the wheel), so the
    // branch ends a little longer: compare with the closed form at the length it has now.
    let l1 = lp.outputs().branch[0].length_m;
    let closed = lp.hoist_state().live.static_elongation_m(0, l1);
    assert!((closed / lp.model().params.static_elongation_m(0, l1) - 2.0).abs() < 1e-12);
    assert!((u2 / closed - 1.0).abs() < 0.01, "half the stiffness, twice the static stretch: {u0} -> {u2} (closed form {closed} at l1 = {l1} m)");
    // Damping: the same payload step dissipates more with a 20x damping time.
    let diss = |factor: f64| {
        let (mut lp, mut ctrl, _) = memory_loop(&cfg);
        lp.apply(Action::Plant(P::RopeDamping { factor }), true);
        settle(&mut lp, &mut ctrl, 100, u);
        let d0 = lp.outputs().energy.dissipated_j;
        lp.apply(
            Action::Plant(P::Payload {
                cabin: 0,
                delta_kg: 5000.0,
            }),
            true,
        );
        settle(&mut lp, &mut ctrl, 3000, u);
        lp.outputs().energy.dissipated_j - d0
    };
    let (d1, d20) = (diss(1.0), diss(20.0));
    assert!(
        d20 > 3.0 * d1,
        "damping x20 dissipates more: {d1} J vs {d20} J"
    );
}

#[test]
fn brake_fade_lets_the_unbalance_run_the_hoist() {
    let cfg = shaft();
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    let d0 = settle(&mut lp, &mut ctrl, 500, |lp| lp.outputs().cabin[0].depth_m);
    assert!(
        lp.outputs().drum_stuck,
        "the healthy brake holds the 0.44 MN m unbalance"
    );
    lp.apply(Action::Plant(P::BrakeFade { remaining: 0.3 }), true);
    settle(&mut lp, &mut ctrl, 2000, |_| 0.0);
    assert_eq!(
        lp.outputs().hoist.brake_torque_nm,
        0.3 * cfg.hil.brake_torque_nm
    );
    assert!(!lp.outputs().drum_stuck, "0.24 MN m cannot hold it");
    assert!(
        lp.outputs().cabin[0].depth_m > d0 + 0.5,
        "the loaded cabin descends"
    );
}

#[test]
fn encoder_freeze_and_drift_change_only_the_measurement() {
    let cfg = shaft();
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    lp.apply(Action::Plant(P::BrakeFade { remaining: 0.3 }), true); // let the wheel turn
    settle(&mut lp, &mut ctrl, 500, |_| 0.0);
    lp.apply(Action::Plant(P::EncoderFreeze), true);
    let c0 = lp.outputs().hoist.sensed.encoder_count;
    let a0 = lp.outputs().drum_angle_rad;
    settle(&mut lp, &mut ctrl, 1000, |_| 0.0);
    assert_eq!(lp.outputs().hoist.sensed.encoder_count, c0, "frozen");
    assert!(
        (lp.outputs().drum_angle_rad - a0).abs() > 0.01,
        "while the wheel turns"
    );
    lp.apply(Action::Plant(P::EncoderFreeze), false);
    // Drift at rest: a held wheel, 1000 counts/s for 1 s.
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    settle(&mut lp, &mut ctrl, 200, |_| 0.0);
    let c0 = lp.outputs().hoist.sensed.encoder_count;
    lp.apply(
        Action::Plant(P::EncoderDrift {
            counts_per_s: 1000.0,
        }),
        true,
    );
    settle(&mut lp, &mut ctrl, 1000, |_| 0.0);
    let dc = lp.outputs().hoist.sensed.encoder_count - c0;
    assert!((dc - 1000).abs() <= 2, "drifted {dc} counts in 1 s");
}

#[test]
fn load_cells_stick_and_offset() {
    let cfg = shaft();
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    settle(&mut lp, &mut ctrl, 500, |_| 0.0);
    lp.apply(Action::Plant(P::LoadCellStuck { branch: 0, end: 1 }), true);
    let stuck = lp.outputs().hoist.sensed.tension_n[0][1];
    lp.apply(
        Action::Plant(P::LoadCellOffset {
            branch: 1,
            end: 0,
            offset_n: 20_000.0,
        }),
        true,
    );
    lp.apply(
        Action::Plant(P::Payload {
            cabin: 0,
            delta_kg: 5000.0,
        }),
        true,
    );
    let off = settle(&mut lp, &mut ctrl, 4000, |lp| {
        let o = &lp.outputs();
        o.hoist.sensed.tension_n[1][0] - o.branch[1].tension_drum_n
    });
    let truth = settle(&mut lp, &mut ctrl, 4000, |lp| {
        lp.outputs().branch[0].tension_cabin_n
    });
    assert_eq!(
        lp.outputs().hoist.sensed.tension_n[0][1],
        stuck,
        "stuck cell holds its value"
    );
    assert!(
        (truth - stuck).abs() > 30_000.0,
        "while the truth moved: {truth} vs {stuck}"
    );
    assert!(
        (off - 20_000.0).abs() < 1_000.0,
        "offset cell reads +20 kN: {off}"
    );
}

fn status_of(ctrl: &mut MemoryBus) -> Option<PlantStatus> {
    let mut last = None;
    while let Ok(Some(f)) = ctrl.recv() {
        if f.id == PlantStatus::ID {
            last = Some(PlantStatus::decode(f.payload()).unwrap());
        }
    }
    last
}

/// One tick with a valid command sent first.
fn tick_with_command(lp: &mut Lp, ctrl: &mut MemoryBus, k: u32) {
    while let Ok(Some(_)) = ctrl.recv() {} // keep only this tick's frames
    let _ = ctrl.send(&command_frame(400_000, true, false, (k % 16) as u8));
    common::vtick(lp);
}

#[test]
fn dropped_commands_and_controller_silence_trip_the_watchdog() {
    for action in [
        Action::CommandDrop { probability: 1.0 },
        Action::ControllerSilence,
    ] {
        let cfg = shaft();
        let (mut lp, mut ctrl, counters) = memory_loop(&cfg);
        for k in 0..50 {
            tick_with_command(&mut lp, &mut ctrl, k);
        }
        assert!(!lp.latch_state().watchdog_fault);
        lp.apply(action, true);
        let mut tripped_after = None;
        for k in 50..70 {
            tick_with_command(&mut lp, &mut ctrl, k);
            if lp.latch_state().watchdog_fault && tripped_after.is_none() {
                tripped_after = Some(k - 49);
            }
        }
        // The watchdog trips when the loop has listened 5 ms (SocketCAN-like default, 5 ticks
        // at 1 kHz) without a valid command: on the 5th silent tick.
        assert_eq!(
            tripped_after,
            Some((cfg.hil.watchdog_socketcan_ms / (cfg.sim.dt_s * 1e3)).round() as u32),
            "{action:?}"
        );
        assert_eq!(
            Counters::get(&counters.injected_rx_dropped),
            20,
            "{action:?}: every frame counted"
        );
    }
}

#[test]
fn delayed_commands_arrive_late_and_in_order() {
    let cfg = shaft();
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    lp.apply(Action::CommandDelay { delay_s: 0.05 }, true);
    let mut armed_at = None;
    for k in 0..100 {
        tick_with_command(&mut lp, &mut ctrl, k);
        if lp.latch_state().armed && armed_at.is_none() {
            armed_at = Some(lp.ticks());
        }
    }
    assert_eq!(
        armed_at,
        Some(51),
        "the first command is applied 50 ticks late"
    );
    assert_eq!(
        lp.rejections().total(),
        0,
        "in order: no alive-counter jumps"
    );
}

#[test]
fn corrupted_commands_fail_their_crc() {
    let cfg = shaft();
    let (mut lp, mut ctrl, counters) = memory_loop(&cfg);
    lp.apply(Action::CommandCorrupt, true);
    for k in 0..10 {
        tick_with_command(&mut lp, &mut ctrl, k);
    }
    assert_eq!(lp.rejections().get(Reject::Crc), 10);
    assert_eq!(Counters::get(&counters.injected_corrupted), 10);
    assert!(!lp.latch_state().armed, "no corrupted command was applied");
    assert!(status_of(&mut ctrl).unwrap().fault_bad_input);
}

#[test]
fn dropped_plant_frames_and_bus_off_are_counted_and_reported() {
    let cfg = shaft();
    let (mut lp, mut ctrl, counters) = memory_loop(&cfg);
    tick_with_command(&mut lp, &mut ctrl, 0);
    assert!(status_of(&mut ctrl).is_some());
    lp.apply(Action::PlantFrameDrop { probability: 1.0 }, true);
    for k in 1..11 {
        tick_with_command(&mut lp, &mut ctrl, k);
    }
    assert!(
        status_of(&mut ctrl).is_none(),
        "nothing reached the controller"
    );
    assert_eq!(
        Counters::get(&counters.injected_tx_dropped),
        70,
        "10 publishes x 7 frames"
    );
    lp.apply(Action::PlantFrameDrop { probability: 1.0 }, false);
    lp.apply(Action::BusOff, true);
    for k in 11..14 {
        tick_with_command(&mut lp, &mut ctrl, k);
    }
    assert!(status_of(&mut ctrl).is_none(), "bus-off: nothing sent");
    assert!(lp.latch_state().watchdog_fault || Counters::get(&counters.injected_rx_dropped) == 3);
    lp.apply(Action::BusOff, false);
    tick_with_command(&mut lp, &mut ctrl, 14);
    let s = status_of(&mut ctrl).expect("back on the bus");
    assert!(
        s.fault_bus_error,
        "the first status after bus-off reports it"
    );
    assert!(s.fault_injected || !lp.bus_faults_active());
}

#[test]
fn the_shaft_emergency_stop_latches_the_safe_state() {
    let cfg = shaft();
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    for k in 0..10 {
        tick_with_command(&mut lp, &mut ctrl, k);
    }
    lp.apply(Action::EmergencyStop, true);
    tick_with_command(&mut lp, &mut ctrl, 10);
    let s = status_of(&mut ctrl).unwrap();
    assert!(s.emergency_stop_active);
    assert_eq!(s.plant_mode, PlantStatus::PLANT_MODE_SAFE_STATE);
}

#[test]
fn a_payload_beyond_the_overload_limit_trips_overload() {
    let cfg = shaft();
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    settle(&mut lp, &mut ctrl, 200, |_| 0.0);
    lp.apply(
        Action::Plant(P::Payload {
            cabin: 0,
            delta_kg: 20_000.0,
        }),
        true,
    );
    settle(&mut lp, &mut ctrl, 3000, |_| 0.0);
    let f = hoistsim::plant::hoist::supervision::Function::Overload;
    assert!(lp.hoist_state().sup.counts[f as usize] >= 1);
    let t = lp.hoist_state().sup.first[f as usize].unwrap();
    assert!(
        t.value > 0.9 * cfg.hoist_rope.breaking_strength_n,
        "value {}",
        t.value
    );
    assert!(lp.outputs().hoist.supervision_bits & f.bit() != 0);
}

#[test]
fn switches_sit_at_their_configured_depths() {
    use hoistsim::plant::hoist::sensors::{
        SW_C1_LIMIT_TOP, SW_C1_SLOWDOWN_BOTTOM, SW_C1_SLOWDOWN_TOP,
    };
    // Cabin 1 rests at 933.80 m (bottom stop): the default bottom slow-down (10 m before) is on.
    let cfg = shaft();
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    settle(&mut lp, &mut ctrl, 10, |_| 0.0);
    let sw = lp.outputs().hoist.sensed.switches;
    assert!(
        sw & SW_C1_SLOWDOWN_BOTTOM != 0 && sw & SW_C1_SLOWDOWN_TOP == 0,
        "{sw:08b}"
    );
    // Configured absolute depths override: a top limit switch deeper than the cabin is on.
    let mut cfg = shaft();
    cfg.sensors.limit_top_depth_m = Some(940.0);
    cfg.sensors.slowdown_bottom_depth_m = Some(950.0);
    cfg.validate().unwrap();
    let (mut lp, mut ctrl, _) = memory_loop(&cfg);
    settle(&mut lp, &mut ctrl, 10, |_| 0.0);
    let sw = lp.outputs().hoist.sensed.switches;
    assert!(
        sw & SW_C1_LIMIT_TOP != 0 && sw & SW_C1_SLOWDOWN_BOTTOM == 0,
        "{sw:08b}"
    );
    cfg.sensors.limit_top_depth_m = Some(-1.0);
    assert!(cfg
        .validate()
        .unwrap_err()
        .to_string()
        .contains("sensors.limit_top_depth_m"));
}
