//! The plant's physical parameters from the configuration.

use crate::config::{Config, DrumInertiaShape, TailFormulationKind};
use crate::plant::{Params, TailFormulation};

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
    Params {
        g_m_s2: cfg.physics.gravity_m_s2,
        radius_m: r,
        wheel_inertia_kg_m2: j,
        rope_on_wheel_m: cfg.drum.wrap_angle_rad * r,
        coulomb_friction_nm: cfg.drum.coulomb_friction_torque_nm,
        viscous_friction_nm_per_rad_s: cfg.drum.viscous_friction_nm_per_rad_s,
        rho_c_kg_m: cfg.hoist_rope.mass_per_length_kg_m,
        ea_n: cfg.hoist_rope.axial_stiffness_n,
        eta_s: cfg.hoist_rope.damping_time_s,
        breaking_strength_n: cfg.hoist_rope.breaking_strength_n,
        rho_b_kg_m: cfg.tail_rope.mass_per_length_kg_m,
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
    }
}
