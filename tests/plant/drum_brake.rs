//! Torque mode: the mechanical brake holds the unbalanced shaft, slips when too weak, and
//! stops a moving drum; the prescribed trip's torque drives the same motion in torque mode.

use crate::common;

use common::*;
use hoistsim::config::RopeModelKind::{self, *};
use hoistsim::plant::Input;

const MODELS: [(RopeModelKind, usize); 3] = [(Lumped, 100), (GalerkinSc, 3), (Massless, 0)];

#[test]
fn brake_holds_the_static_unbalance_and_slips_when_too_weak() {
    for (rope, res) in MODELS {
        let m = hoistsim::model::build(&case1(rope, res));
        let unbalance = m.params.static_holding_torque_nm(930.0); // ~389 kN m
        let mut st = hoistsim::plant::Data::rope_at_rest(&m);
        let held = Input {
            brake_torque_nm: 2.0 * unbalance,
            ..Input::torque(0.0)
        };
        let out = run(&m, &mut st, &held, 2000);
        assert!(
            out.iter()
                .all(|o| o.drum_stuck && o.drum_speed_rad_s == 0.0),
            "{rope:?}"
        );
        let dry = out.last().unwrap().dry_friction_torque_nm;
        assert!(
            (dry - unbalance).abs() < 0.02 * unbalance,
            "{rope:?}: brake carries {dry} of {unbalance}"
        );
        let weak = Input {
            brake_torque_nm: 0.5 * unbalance,
            ..Input::torque(0.0)
        };
        let out = run(&m, &mut st, &weak, 2000);
        let last = out.last().unwrap();
        assert!(
            !last.drum_stuck && last.drum_speed_rad_s < -0.05,
            "{rope:?}: loaded cabin must run down"
        );
    }
}

#[test]
fn brake_stops_a_running_drum() {
    for (rope, res) in MODELS {
        let mut c = case1(rope, res);
        c.hoist_rope.damping_time_s = 0.002;
        let m = hoistsim::model::build(&c);
        let mut st = hoistsim::plant::Data::rope_at_rest(&m);
        // 13.3 s of the prescribed start: full speed
        run(&m, &mut st, &Input::prescribed(), 13_300);
        let v0 = st.out.drum_speed_rad_s * m.params.radius_m;
        assert!(v0 > 9.0);
        let depth0 = st.out.cabin[0].depth_m;
        // A brake whose rigid deceleration stays well below g, so the ropes stay taut. (A much
        // harder brake stops the light wheel before the ascending loaded cabin, the rope goes
        // slack and the cabin flies on: the slack-rope hazard the supervision must catch.)
        let cap = 6.0e5; // above the ~0.37 MN m static unbalance, so it also holds
        let brake = Input {
            brake_torque_nm: cap,
            ..Input::torque(0.0)
        };
        let out = run(&m, &mut st, &brake, 12_000);
        assert!(
            out.iter().any(|o| o.drum_stuck),
            "{rope:?}: drum never stopped"
        );
        let tail = &out[out.len() - 4000..];
        let rest = tail.iter().map(|o| o.cabin[0].depth_m).sum::<f64>() / tail.len() as f64;
        let distance = depth0 - rest;
        // Hand calculation, rigid ropes: all moving mass referred to the rope, decelerated by
        // brake + unbalance: m_eff = J_eff/R^2 + cabins + tail + hoisting rope.
        let p = &m.params;
        let m_eff = p.wheel_and_rope_inertia_kg_m2() / p.radius_m.powi(2)
            + p.cabin_mass_kg[0]
            + p.cabin_mass_kg[1]
            + (p.rho_b_kg_m + p.rho_c_kg_m) * p.depth_m;
        let decel =
            (cap + p.static_holding_torque_nm(st.out.branch[0].length_m)) / p.radius_m / m_eff;
        let hand = v0 * v0 / (2.0 * decel);
        assert!(
            (distance / hand - 1.0).abs() < 0.15,
            "{rope:?}: cabin 1 stops in {distance} m, hand estimate {hand} m"
        );
        assert!(out.last().unwrap().drum_stuck, "{rope:?}: must stay held");
        assert_eq!(
            out.last().unwrap().slack_elements,
            0,
            "{rope:?}: a gentle stop keeps the rope taut"
        );
    }
}

#[test]
fn a_negative_or_non_finite_brake_torque_is_a_fault_not_a_silent_zero() {
    use hoistsim::plant::PlantFault;
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        let m = hoistsim::model::build(&case1(Lumped, 50));
        let mut st = hoistsim::plant::Data::rope_at_rest(&m);
        let input = Input {
            brake_torque_nm: bad,
            ..Input::torque(0.0)
        };
        assert_eq!(
            hoistsim::plant::rope::step(&m, &m.params, &mut st, &input),
            Err(PlantFault::BadInput),
            "{bad}"
        );
        assert_eq!(st.fault, Some(PlantFault::BadInput));
    }
}
