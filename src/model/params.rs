//! The plant's physical parameters from the configuration.

use crate::config::{Config, DrumInertiaShape, TailFormulationKind};
use crate::plant::params::{equivalent_rope, tree_sum};
use crate::plant::{HeadRope, Params, TailFormulation, MAX_ROPES};

/// Derive the parameters (the config is assumed validated).
pub fn params(cfg: &Config) -> Params {
    let r = 0.5 * cfg.drum.diameter_m;
    let j = cfg
        .drum
        .inertia_kg_m2
        .unwrap_or(match cfg.drum.inertia_shape {
            DrumInertiaShape::Ring => cfg.drum.mass_kg * r * r,
            DrumInertiaShape::Disc => 0.5 * cfg.drum.mass_kg * r * r,
        });
    let l1 = cfg.trip.start_depth1_m;
    let hr = &cfg.hoist_rope;
    let wrap = cfg.drum.wrap_angle_rad;
    let count = hr.ropes_per_side.clamp(1, MAX_ROPES);
    let mut ropes = [HeadRope::default(); MAX_ROPES];
    for (i, rope) in ropes.iter_mut().enumerate().take(count) {
        let own = hr.rope.get(i).cloned().unwrap_or_default();
        let radius = r + own.groove_radius_offset_m;
        *rope = HeadRope {
            length_offset_m: own.length_offset_m,
            ..equivalent_rope(
                own.axial_stiffness_n.unwrap_or(hr.axial_stiffness_n),
                own.mass_per_length_kg_m.unwrap_or(hr.mass_per_length_kg_m),
                radius,
                wrap * radius,
            )
        };
    }
    let used = &ropes[..count];
    let ea: Vec<f64> = used.iter().map(|h| h.ea_n).collect();
    let rho: Vec<f64> = used.iter().map(|h| h.rho_kg_m).collect();
    let mut p = Params {
        g_m_s2: cfg.physics.gravity_m_s2,
        radius_m: r,
        wheel_inertia_kg_m2: j,
        rope_on_wheel_m: cfg.drum.wrap_angle_rad * r,
        coulomb_friction_nm: cfg.drum.coulomb_friction_torque_nm,
        viscous_friction_nm_per_rad_s: cfg.drum.viscous_friction_nm_per_rad_s,
        rho_c_kg_m: tree_sum(&rho),
        ea_n: tree_sum(&ea),
        eta_s: cfg.hoist_rope.damping_time_s,
        // The set's: every branch tension the plant reports and supervises is the set's sum.
        breaking_strength_n: count as f64 * cfg.hoist_rope.breaking_strength_n,
        rho_b_kg_m: cfg.tail_rope.ropes as f64 * cfg.tail_rope.mass_per_length_kg_m,
        cabin_mass_kg: [
            cfg.cabins.empty_mass_kg + cfg.cabins.payload1_kg,
            cfg.cabins.empty_mass_kg + cfg.cabins.payload2_kg,
        ],
        depth_m: cfg.shaft.depth_m,
        min_branch_m: cfg.shaft.min_branch_length_m,
        l0_m: [l1, cfg.shaft.depth_m - l1],
        tail: match cfg.tail_rope.formulation {
            TailFormulationKind::MomentumFlux => TailFormulation::MomentumFlux,
            TailFormulationKind::Rigid => TailFormulation::Rigid,
        },
        rope_count: count,
        ropes,
        ropes_on_wheel_kg_m2: 0.0,
    };
    p.ropes_on_wheel_kg_m2 = p.arcs_inertia_kg_m2();
    p
}
