//! Rope slip on the friction (Koepe) wheel.
//!
//! While the rope grips, wheel and rope move as one body and the rope model carries the
//! wheel's inertia, friction and brake (as before). After every tick the capstan condition is
//! checked on the rope tensions at the wheel: the rope slips when
//! `T_high / T_low > e^(mu_s theta)` (Euler-Eytelwein; a slack low side always slips). Then
//! the two bodies part:
//! * the rope side is stepped by the rope model with the wheel's inertia, friction and brake
//!   removed, driven by the kinetic friction force the lining transmits,
//!   `F_k = (e^(mu_k theta) - 1) / (e^(mu_k theta) + 1) * (T1 + T2)`, directed along the
//!   wheel's motion relative to the rope;
//! * the wheel is a rigid body of its own inertia with the drive torque, the reaction of
//!   `F_k`, its bearing friction and the brake (stick-slip to ground).
//!
//! The rope grips again when the relative speed crosses zero with the tension ratio back
//! inside the static limit; the wheel then takes the rope's speed and the kinetic energy of
//! the difference is booked as friction work, so the energy balance still closes.
//! Prescribed-kinematics runs (batch) never slip: the wheel's motion is imposed on the rope.

use super::drum;
use super::{step_with, Drive, Input, PlantFault, State};
use crate::config::Config;
use crate::model::params::Params;

/// Immutable traction parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TractionParams {
    /// Slip modelled.
    pub enabled: bool,
    /// e^(mu_s theta).
    pub e_static: f64,
    /// e^(mu_k theta).
    pub e_kinetic: f64,
}

impl TractionParams {
    /// From a validated configuration.
    pub fn from_config(cfg: &Config) -> Self {
        let th = cfg.drum.wrap_angle_rad;
        Self {
            enabled: cfg.traction.slip_model,
            e_static: (cfg.traction.mu_static * th).exp(),
            e_kinetic: (cfg.traction.mu_kinetic * th).exp(),
        }
    }
}

/// The wheel as its own body, and the slip bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelState {
    /// The rope slips (the bodies are apart).
    pub slipping: bool,
    /// Wheel angle, rad.
    pub angle_rad: f64,
    /// Wheel speed, rad/s.
    pub speed_rad_s: f64,
    /// Wheel acceleration, rad/s^2.
    pub accel_rad_s2: f64,
    /// Wheel held by brake/friction while apart.
    pub stuck: bool,
    /// Dry friction + brake torque on the wheel while apart, N m.
    pub dry_nm: f64,
    /// Accumulated slip (wheel surface minus rope travel), m.
    pub slip_m: f64,
    /// Rope travel angle (the rope model's drum coordinate), rad.
    pub rope_angle_rad: f64,
    /// Rope travel speed at the wheel, rad/s.
    pub rope_speed_rad_s: f64,
    /// Rope speed and tension sum at the wheel, low-pass filtered over [`CONTACT_TAU_S`]: what
    /// the lining's friction responds to while slipping.
    pub contact_speed_rad_s: f64,
    /// See `contact_speed_rad_s`: the two wheel-end tensions, N.
    pub contact_tension_n: [f64; 2],
    /// Slip episodes since the start, count.
    pub slip_events: u64,
    /// Tension ratio across the wheel after the last tick, -.
    pub ratio: f64,
    /// The bodies parted or joined at the end of the last tick.
    pub switched: bool,
    /// The rope model was stepped apart from the wheel (with the rope-side parameters) this
    /// tick, so its energy outputs leave the wheel's kinetic energy out. Not `slipping`: at
    /// the tick slip starts the step was still coupled, at the tick the rope grips it was
    /// apart.
    pub stepped_apart: bool,
    /// Energy corrections for the energy balance while apart, J (cumulative).
    pub extra_drive_j: f64,
    /// See `extra_drive_j`.
    pub extra_friction_j: f64,
}

/// Time constant of the rope-lining contact while slipping, s. The rope arc on the wheel is
/// light (tens of kg at the rim) and rings against the rope's stiffness at several hundred
/// rad/s; the friction the lining transmits follows the arc's mean motion and the mean
/// tensions over this time, not each ring of the arc. Without it the kinetic friction,
/// applied once per tick from the previous tick's state, pumps that ringing (measured: an
/// undamped 200 m shaft gained 0.3 MJ in 60 ms).
pub const CONTACT_TAU_S: f64 = 0.01;

/// Tension ratio high/low of the two drum-end tensions (infinite if the low side is slack
/// while the high side pulls, 1 if both are slack).
#[inline]
pub fn tension_ratio(t1: f64, t2: f64) -> f64 {
    let (hi, lo) = if t1 >= t2 { (t1, t2) } else { (t2, t1) };
    if lo > 0.0 {
        hi / lo
    } else if hi > 0.0 {
        f64::INFINITY
    } else {
        1.0
    }
}

/// One tick of the rope model with the wheel coupled or apart. `live` are the parameters in
/// force, `rope_side` the same with the wheel's inertia and friction removed.
#[allow(clippy::too_many_arguments)]
pub fn step(
    tp: &TractionParams,
    model: &super::Model,
    live: &Params,
    rope_side: &Params,
    state: &mut State,
    w: &mut WheelState,
    motor_nm: f64,
    brake_nm: f64,
    prescribed: bool,
) -> Result<(), PlantFault> {
    let dt = model.dt_s;
    let r = live.radius_m;
    if prescribed || !w.slipping {
        let input = if prescribed {
            Input {
                drive: Drive::Prescribed,
                brake_torque_nm: 0.0,
            }
        } else {
            Input {
                drive: Drive::Torque {
                    torque_nm: motor_nm,
                },
                brake_torque_nm: brake_nm,
            }
        };
        if w.switched && !prescribed {
            state.retarget_drum(live, motor_nm);
        }
        w.switched = false;
        w.stepped_apart = false;
        let r0 = step_with(model, live, state, &input);
        let o = &state.out;
        w.rope_angle_rad = o.drum_angle_rad;
        w.rope_speed_rad_s = o.drum_speed_rad_s;
        w.speed_rad_s = o.drum_speed_rad_s;
        w.accel_rad_s2 = o.drum_accel_rad_s2;
        w.angle_rad = o.drum_angle_rad + w.slip_m / r;
        w.stuck = o.drum_stuck;
        w.dry_nm = o.dry_friction_torque_nm;
        w.ratio = tension_ratio(o.branch[0].tension_drum_n, o.branch[1].tension_drum_n);
        r0?;
        if tp.enabled && !prescribed && w.ratio > tp.e_static {
            w.slipping = true;
            w.switched = true;
            w.slip_events += 1;
            w.contact_speed_rad_s = w.rope_speed_rad_s;
            w.contact_tension_n = [
                o.branch[0].tension_drum_n.max(0.0),
                o.branch[1].tension_drum_n.max(0.0),
            ];
        }
        return Ok(());
    }
    // Apart: the lining's kinetic friction couples the two bodies.
    let [c1, c2] = w.contact_tension_n;
    let fk = (tp.e_kinetic - 1.0) / (tp.e_kinetic + 1.0) * (c1 + c2);
    let rope_phi0 = w.rope_angle_rad;
    let v_rel0 = w.speed_rad_s - w.contact_speed_rad_s;
    let dir = if v_rel0 != 0.0 {
        v_rel0.signum()
    } else {
        (c1 - c2).signum()
    };
    let on_rope_nm = r * fk * dir;
    // What the rope model has booked as drive work so far (its outputs carry our extra terms
    // on top: see `fill_outputs`).
    if w.switched {
        state.retarget_drum(rope_side, on_rope_nm);
    }
    w.switched = false;
    w.stepped_apart = true;
    let booked0 = state.out.energy.drive_work_j - w.extra_drive_j;
    let res = step_with(model, rope_side, state, &Input::torque(on_rope_nm));
    let booked = state.out.energy.drive_work_j - booked0;
    w.rope_angle_rad = state.out.drum_angle_rad;
    w.rope_speed_rad_s = state.out.drum_speed_rad_s;
    let rope_dphi = w.rope_angle_rad - rope_phi0;
    let rope_w1 = w.rope_speed_rad_s;
    // The wheel: J w' = motor - R F_k dir - b w - dry.
    let j = live.wheel_inertia_kg_m2;
    let bv = live.viscous_friction_nm_per_rad_s;
    let cap = live.coulomb_friction_nm + brake_nm;
    let w0 = w.speed_rad_s;
    let net = motor_nm - on_rope_nm - bv * w0;
    if (w.stuck || w0 == 0.0) && drum::holds(net, cap) {
        w.stuck = true;
        w.dry_nm = -net;
        w.accel_rad_s2 = 0.0;
        w.speed_rad_s = 0.0;
    } else {
        w.dry_nm = drum::sliding_torque_nm(w0, net, cap);
        w.accel_rad_s2 = (net + w.dry_nm) / j;
        let (w1, stuck) = drum::clip_zero_crossing(w0, w0 + w.accel_rad_s2 * dt, cap);
        w.speed_rad_s = w1;
        w.stuck = stuck;
    }
    let dphi = 0.5 * (w0 + w.speed_rad_s) * dt;
    w.angle_rad += dphi;
    w.slip_m += r * (dphi - rope_dphi);
    // Energy: the rope model booked `booked` (= on_rope * rope_dphi up to its quadrature) as
    // drive work; the true drive work is motor * dphi; the lining dissipates what the wheel
    // gave it minus what the rope got; the wheel's own friction takes the rest.
    let _ = rope_dphi;
    w.extra_drive_j += motor_nm * dphi - booked;
    w.extra_friction_j += on_rope_nm * dphi - booked + (bv * w0 - w.dry_nm) * dphi;
    let o = &state.out;
    w.ratio = tension_ratio(o.branch[0].tension_drum_n, o.branch[1].tension_drum_n);
    let k = 1.0 - (-dt / CONTACT_TAU_S).exp();
    w.contact_speed_rad_s += (rope_w1 - w.contact_speed_rad_s) * k;
    for (b, c) in w.contact_tension_n.iter_mut().enumerate() {
        *c += (o.branch[b].tension_drum_n.max(0.0) - *c) * k;
    }
    res?;
    let v_rel1 = w.speed_rad_s - w.contact_speed_rad_s;
    let [c1, c2] = w.contact_tension_n;
    if (v_rel1 == 0.0 || v_rel1.signum() != dir) && tension_ratio(c1, c2) <= tp.e_static {
        // Grip again: a perfectly inelastic impact of the wheel and the rope side in the drum
        // coordinate. The rope side's inertia M there is the curvature of its kinetic energy in
        // the drum speed (the rope arc for the lumped model, arc plus rigid rope motion for the
        // Galerkin and massless models); momentum is kept and the kinetic energy lost is booked
        // to the lining, exactly.
        let k = |om: f64| model.rope_kinetic_at(rope_side, state, om);
        let m = (k(rope_w1 + 1.0) + k(rope_w1 - 1.0) - 2.0 * k(rope_w1)).max(0.0);
        let wc = (j * w.speed_rad_s + m * rope_w1) / (j + m);
        w.extra_friction_j +=
            k(rope_w1) + 0.5 * j * w.speed_rad_s * w.speed_rad_s - k(wc) - 0.5 * j * wc * wc;
        // This tick's outputs were filled at the rope speed before the impact.
        state.out.energy.kinetic_j += k(wc) - k(rope_w1);
        w.speed_rad_s = wc;
        w.rope_speed_rad_s = wc;
        state.set_rope_speed_rad_s(wc);
        w.slipping = false;
        w.switched = true;
    }
    Ok(())
}

/// Write the wheel's view into the outputs (drum = wheel; the rope travel goes to
/// `hoist.rope_speed_m_s`; energy terms include the wheel while apart).
pub fn fill_outputs(live: &Params, w: &WheelState, motor_nm: f64, out: &mut super::Outputs) {
    let r = live.radius_m;
    out.hoist.rope_speed_m_s = w.rope_speed_rad_s * r;
    out.hoist.slip_m = w.slip_m;
    out.hoist.slipping = w.slipping;
    out.hoist.traction_ratio = w.ratio;
    out.energy.drive_work_j += w.extra_drive_j;
    out.energy.friction_work_j += w.extra_friction_j;
    if w.stepped_apart {
        out.energy.kinetic_j += 0.5 * live.wheel_inertia_kg_m2 * w.speed_rad_s * w.speed_rad_s;
    }
    if w.slipping {
        out.drum_angle_rad = w.angle_rad;
        out.drum_speed_rad_s = w.speed_rad_s;
        out.drum_accel_rad_s2 = w.accel_rad_s2;
        out.drum_stuck = w.stuck;
        out.dry_friction_torque_nm = w.dry_nm;
        out.drive_torque_nm = motor_nm;
    } else {
        out.drum_angle_rad = w.angle_rad;
    }
}

/// The rope-side parameters: the wheel's inertia, bearing friction and brake belong to the
/// wheel while the rope slips.
pub fn rope_side(live: &Params) -> Params {
    let mut p = live.clone();
    p.wheel_inertia_kg_m2 = 0.0;
    p.coulomb_friction_nm = 0.0;
    p.viscous_friction_nm_per_rad_s = 0.0;
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratio_is_high_over_low_and_infinite_when_slack() {
        assert_eq!(tension_ratio(2.0, 1.0), 2.0);
        assert_eq!(tension_ratio(1.0, 4.0), 4.0);
        assert_eq!(tension_ratio(1.0, 0.0), f64::INFINITY);
        assert_eq!(tension_ratio(0.0, -1.0), 1.0);
    }
}
