//! The hoist layer's parameters from the configuration: actuators, traction, sensors and
//! supervision limits, with the defaults that depend on the shaft derived here.

use crate::config::{BrakeModeKind, Config, SupervisionProfile, TripAction};
use crate::plant::hoist::actuator::{first_order_gain, ActuatorParams, BrakeMode};
use crate::plant::hoist::sensors::SensorParams;
use crate::plant::hoist::supervision::{Action, SupervisionParams};
use crate::plant::hoist::traction::TractionParams;
use crate::plant::hoist::HoistParams;
use crate::plant::Params;

/// Every hoist-layer parameter of a validated configuration.
pub(crate) fn hoist_params(cfg: &Config, p: &Params) -> HoistParams {
    let stops = stop_depths_m(cfg, p);
    HoistParams {
        traction: traction(cfg),
        actuators: actuators(cfg, p),
        sensors: sensors(cfg, stops),
        supervision: supervision(cfg, p, stops),
    }
}

/// Normal stop depth of each cabin at the trip's two ends, `[top, bottom]`: the nominal branch
/// length plus the static stretch there, m.
pub(crate) fn stop_depths_m(cfg: &Config, p: &Params) -> [[f64; 2]; 2] {
    let a = cfg.trip.start_depth1_m;
    let b = cfg.trip.target_depth1_m;
    let mut out = [[0.0; 2]; 2];
    for (c, o) in out.iter_mut().enumerate() {
        let ends = if c == 0 {
            [a, b]
        } else {
            [p.depth_m - a, p.depth_m - b]
        };
        let (lo, hi) = (ends[0].min(ends[1]), ends[0].max(ends[1]));
        *o = [
            lo + p.static_elongation_m(c, lo),
            hi + p.static_elongation_m(c, hi),
        ];
    }
    out
}

/// Capstan limits of the friction wheel.
pub(crate) fn traction(cfg: &Config) -> TractionParams {
    let th = cfg.drum.wrap_angle_rad;
    TractionParams {
        enabled: cfg.traction.slip_model,
        e_static: (cfg.traction.mu_static * th).exp(),
        e_kinetic: (cfg.traction.mu_kinetic * th).exp(),
    }
}

/// Mass of the whole hoist moving rigidly, referred to the rope on the wheel: wheel inertia
/// over R^2, the hoisting rope (both branches and the arc on the wheel), the tail rope, both
/// cabins, kg.
pub(crate) fn rigid_mass_kg(p: &Params) -> f64 {
    p.wheel_inertia_kg_m2 / (p.radius_m * p.radius_m)
        + p.rho_c_kg_m * (p.depth_m + p.rope_on_wheel_m)
        + p.rho_b_kg_m * p.depth_m
        + p.cabin_mass_kg[0]
        + p.cabin_mass_kg[1]
}

/// Largest static unbalance torque anywhere in the shaft, N m.
pub(crate) fn max_unbalance_nm(p: &Params) -> f64 {
    let (lo, hi) = (p.min_branch_m, p.depth_m - p.min_branch_m);
    let mid = 0.5 * p.depth_m;
    [lo, mid, hi]
        .iter()
        .map(|&l| p.static_holding_torque_nm(l).abs())
        .fold(0.0, f64::max)
}

/// The safety brake's mode with its derived defaults (see `docs/supervision.md`).
pub(crate) fn brake_mode(cfg: &Config, p: &Params) -> BrakeMode {
    let a = &cfg.actuators;
    let full = cfg.hil.brake_torque_nm;
    let inertia_nm = rigid_mass_kg(p) * p.radius_m * a.brake_target_decel_m_s2;
    match a.brake_mode {
        BrakeModeKind::SingleStage => BrakeMode::SingleStage,
        BrakeModeKind::TwoStage => {
            let stage1 = a
                .brake_stage1_torque_nm
                .unwrap_or(inertia_nm + max_unbalance_nm(p))
                .min(full);
            BrakeMode::TwoStage {
                stage1_level: if full > 0.0 { stage1 / full } else { 1.0 },
                stage2_delay_s: a.brake_stage2_delay_s.unwrap_or(
                    a.brake_apply_delay_s + cfg.trip.max_speed_m_s / a.brake_target_decel_m_s2,
                ),
            }
        }
        BrakeModeKind::ConstantDeceleration => {
            let wc = std::f64::consts::TAU * a.brake_control_bandwidth_hz;
            let kp = rigid_mass_kg(p) * p.radius_m * wc;
            BrakeMode::ConstantDeceleration {
                setpoint_m_s2: a.brake_target_decel_m_s2,
                kp_nm_per_m_s: kp,
                ki_nm_per_m: kp * wc / 4.0,
                inertia_nm,
                pressure_gain: first_order_gain(cfg.sim.dt_s, a.brake_pressure_time_constant_s),
                // A quarter of the loop's period: passes the deceleration, rejects the wheel
                // ringing against the ropes (several hertz).
                speed_filter_gain: first_order_gain(cfg.sim.dt_s, 0.25 / (wc.max(1e-9))),
                hold_speed_m_s: a.brake_hold_speed_m_s,
            }
        }
    }
}

/// Drive and safety brake.
pub(crate) fn actuators(cfg: &Config, p: &Params) -> ActuatorParams {
    let a = &cfg.actuators;
    ActuatorParams {
        brake_mode: brake_mode(cfg, p),
        drive_limit_nm: a
            .drive_torque_limit_nm
            .unwrap_or(cfg.hil.max_drive_torque_nm),
        drive_tau_s: a.drive_time_constant_s,
        brake_full_nm: cfg.hil.brake_torque_nm,
        apply_delay_s: a.brake_apply_delay_s,
        rise_s: a.brake_rise_time_s,
        release_delay_s: a.brake_release_delay_s,
        fall_s: a.brake_release_time_s,
        drive_gain: first_order_gain(cfg.sim.dt_s, a.drive_time_constant_s),
    }
}

/// Sensors, with each cabin's normal stop depths `[top, bottom]` placing the switches.
pub(crate) fn sensors(cfg: &Config, stops_m: [[f64; 2]; 2]) -> SensorParams {
    let s = &cfg.sensors;
    let mut slowdown_m = [[0.0; 2]; 2];
    let mut limit_m = [[0.0; 2]; 2];
    for c in 0..2 {
        slowdown_m[c] = [
            s.slowdown_top_depth_m
                .unwrap_or(stops_m[c][0] + s.slowdown_distance_m),
            s.slowdown_bottom_depth_m
                .unwrap_or(stops_m[c][1] - s.slowdown_distance_m),
        ];
        limit_m[c] = [
            s.limit_top_depth_m
                .unwrap_or(stops_m[c][0] - s.limit_overtravel_m),
            s.limit_bottom_depth_m
                .unwrap_or(stops_m[c][1] + s.limit_overtravel_m),
        ];
    }
    SensorParams {
        counts_per_rev: cfg.hil.encoder_counts_per_rev as f64,
        position_resolution_m: s.shaft_position_resolution_m,
        load_noise_n: s.load_cell_noise_n,
        load_tau_s: s.load_cell_filter_time_s,
        load_gain: first_order_gain(cfg.sim.dt_s, s.load_cell_filter_time_s),
        seed: s.seed,
        slowdown_m,
        limit_m,
        ropes: cfg.hoist_rope.ropes_per_side,
    }
}

/// The plant's action of a configured supervision action.
pub(crate) fn action(a: TripAction) -> Action {
    match a {
        TripAction::Trip => Action::Trip,
        TripAction::Report => Action::Report,
    }
}

/// The smallest and the largest static hoisting-rope tension at the wheel over the travel
/// (both branches, at both ends of the shaft: cabin and tail rope there), N.
pub(crate) fn static_tension_range_n(p: &Params) -> (f64, f64) {
    let (lo, hi) = (p.min_branch_m, p.depth_m - p.min_branch_m);
    [0, 1]
        .iter()
        .flat_map(|&b| [lo, hi].map(|l| p.static_tension_drum_n(b, l)))
        .fold((f64::INFINITY, 0.0f64), |(a, z), t| (a.min(t), z.max(t)))
}

/// `supervision.slack_tension_n` when unset: Quebec's load monitoring (S-2.1 r. 14
/// s. 253.2 (1)) opens the safety circuit below 60 % of the empty conveyance's weight; the
/// paper profile and the others use 5 % of it.
pub(crate) fn default_slack_n(cfg: &Config, p: &Params) -> f64 {
    let weight = cfg.cabins.empty_mass_kg * p.g_m_s2;
    match cfg.supervision.profile {
        SupervisionProfile::Quebec => 0.6 * weight,
        _ => 0.05 * weight,
    }
}

/// `supervision.overload_tension_n` when unset: Quebec (s. 253.2 (2)) opens the safety
/// circuit above the largest static load plus 10 % of the rope's breaking strength; the paper
/// profile and the others at 90 % of the breaking strength.
pub(crate) fn default_overload_n(cfg: &Config, p: &Params) -> f64 {
    match cfg.supervision.profile {
        SupervisionProfile::Quebec => static_tension_range_n(p).1 + 0.1 * p.breaking_strength_n,
        _ => 0.9 * p.breaking_strength_n,
    }
}

/// Supervision limits; `stops_m` from the trip's end points.
pub(crate) fn supervision(cfg: &Config, p: &Params, stops_m: [[f64; 2]; 2]) -> SupervisionParams {
    let s = &cfg.supervision;
    let slack_n = s.slack_tension_n.unwrap_or(default_slack_n(cfg, p));
    let mut overwind_m = [0.0; 2];
    let mut underwind_m = [0.0; 2];
    for c in 0..2 {
        overwind_m[c] = s
            .overwind_depth_m
            .unwrap_or(stops_m[c][0] - s.overwind_margin_m);
        underwind_m[c] = s
            .underwind_depth_m
            .unwrap_or(stops_m[c][1] + s.underwind_margin_m);
    }
    SupervisionParams {
        stops_m,
        overwind_m,
        underwind_m,
        speed_mid_m_s: s.overspeed_factor * cfg.trip.max_speed_m_s,
        speed_creep_m_s: s.overspeed_creep_m_s,
        speed_decel_m_s2: s
            .overspeed_decel_m_s2
            .unwrap_or(1.5 * cfg.trip.acceleration_m_s2),
        slack_n,
        overload_n: s.overload_tension_n.unwrap_or(default_overload_n(cfg, p)),
        min_static_sf: s.min_static_safety_factor,
        breaking_n: p.breaking_strength_n,
        decel_min_max_m_s2: (s.brake_decel_min_m_s2, s.brake_decel_max_m_s2),
        decel_window_s: s.brake_decel_window_s,
        actions: [
            action(s.overwind_action),
            action(s.underwind_action),
            action(s.overspeed_action),
            action(s.slack_action),
            action(s.overload_action),
            action(s.slip_action),
            action(s.brake_decel_action),
            action(s.brake_decel_action),
            action(s.rope_imbalance_action),
        ],
        ropes: p.rope_count,
        imbalance_fraction: s.rope_imbalance_fraction,
        imbalance_floor_n: slack_n / p.rope_count as f64,
    }
}
