//! A fault that drives the model beyond what it can integrate (here an injected rope
//! stiffness a trillion times the real one) is caught for every rope model: the plant flags
//! FaultNumerical on the bus, enters mode Fault with drive off and brake demanded, and keeps
//! serving frames with finite values; it neither panics nor emits NaN.

use crate::common;

use common::{command_frame, config, with_model};
use hoistsim::can::dbc::{Message, PlantStatus};
use hoistsim::can::Bus;
use hoistsim::config::RopeModelKind;
use hoistsim::plant::hoist::faults::PlantFaultEvent;
use hoistsim::plant::PlantFault;
use hoistsim::scenario::event::Action;

#[test]
fn a_model_driven_unstable_flags_a_numerical_fault_and_keeps_serving() {
    // Every model of the registry (a new one is checked without editing this test).
    for &kind in RopeModelKind::ALL {
        let res = kind.reference_resolution();
        let cfg = with_model(config("rehearsal-shaft.toml"), kind, res);
        let (mut lp, mut ctrl, _) = common::memory_loop(&cfg);
        let mut k = 0u32;
        let mut tick = |lp: &mut hoistsim::rt::HilLoop<_, hoistsim::rt::hooks::NoHooks>,
                        ctrl: &mut hoistsim::can::memory::MemoryBus| {
            while let Ok(Some(_)) = ctrl.recv() {}
            let _ = ctrl.send(&command_frame(400_000, true, true, (k % 16) as u8));
            k += 1;
            common::vtick(lp);
        };
        for _ in 0..300 {
            tick(&mut lp, &mut ctrl);
        }
        assert!(lp.fault().is_none(), "{kind:?}: healthy before");
        lp.apply(
            Action::Plant(PlantFaultEvent::RopeStiffness {
                factor: 1e12,
                rope: None,
            }),
            true,
        );
        for _ in 0..3 {
            tick(&mut lp, &mut ctrl);
        }
        assert_eq!(lp.fault(), Some(PlantFault::Numerical), "{kind:?}");
        // The plant keeps ticking and publishing finite values with the fault flagged.
        let t0 = lp.ticks();
        for _ in 0..100 {
            tick(&mut lp, &mut ctrl);
        }
        assert_eq!(lp.ticks(), t0 + 100, "{kind:?}: still ticking");
        let input = lp
            .latch_state()
            .input(lp.fault().is_some(), lp.settings().brake_torque_nm);
        assert!(
            input.brake_torque_nm > 0.0,
            "{kind:?}: safe state demands the brake"
        );
        let mut status = None;
        let mut frames = 0;
        while let Ok(Some(f)) = ctrl.recv() {
            frames += 1;
            let m = Message::decode(f.id, f.extended, f.payload()).expect("plant frames decode");
            if let Message::PlantStatus(s) = m {
                status = Some(s);
            }
        }
        assert_eq!(frames, 7, "{kind:?}: a full publish of the last tick");
        let s = status.expect("status frame");
        assert!(s.fault_numerical, "{kind:?}");
        assert_eq!(s.plant_mode, PlantStatus::PLANT_MODE_FAULT, "{kind:?}");
        let o = &lp.outputs();
        assert!(
            o.drum_speed_rad_s.is_finite() && o.branch.iter().all(|b| b.tension_drum_n.is_finite())
        );
    }
}
