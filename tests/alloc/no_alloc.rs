//! The plant step must not touch the heap: a counting global allocator proves it.

use crate::common;

use common::*;
use hoistsim::config::RopeModelKind;
use hoistsim::plant::Input;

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
                let before = crate::allocs();
                crate::count(true);
                for _ in 0..3000 {
                    // 3 s: the lumped chain releases/absorbs nodes in prescribed mode
                    let _ = tick(&mut st);
                }
                crate::count(false);
                let after = crate::allocs();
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
