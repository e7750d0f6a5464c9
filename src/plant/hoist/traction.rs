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

use crate::plant::drum::DrumState;
use crate::plant::output::Outputs;
use crate::plant::params::Params;
use crate::plant::{rope, Data, Input, Model, PlantFault};

/// Immutable traction parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TractionParams {
    /// Slip modelled.
    pub(crate) enabled: bool,
    /// e^(mu_s theta), -.
    pub(crate) e_static: f64,
    /// e^(mu_k theta), -.
    pub(crate) e_kinetic: f64,
}

/// The wheel as its own body, and the slip bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelState {
    /// The rope slips (the bodies are apart).
    pub slipping: bool,
    /// The wheel as a body: while the rope grips it follows the rope model's drum
    /// coordinate; while apart it is integrated here (`stuck`: held by brake and bearing
    /// friction; `dry_nm`: their torque).
    pub body: DrumState,
    /// Accumulated slip (wheel surface minus rope travel), m.
    pub(crate) slip_m: f64,
    /// Rope travel angle (the rope model's drum coordinate), rad.
    pub(crate) rope_angle_rad: f64,
    /// Rope travel speed at the wheel, rad/s.
    pub(crate) rope_speed_rad_s: f64,
    /// Rope speed and tension sum at the wheel, low-pass filtered over [`CONTACT_TAU_S`]: what
    /// the lining's friction responds to while slipping.
    pub(crate) contact_speed_rad_s: f64,
    /// See `contact_speed_rad_s`: the two wheel-end tensions, N.
    pub(crate) contact_tension_n: [f64; 2],
    /// Slip episodes since the start, count.
    pub(crate) slip_events: u64,
    /// Tension ratio across the wheel after the last tick, -.
    pub(crate) ratio: f64,
    /// The bodies parted or joined at the end of the last tick.
    pub(crate) switched: bool,
    /// The rope model was stepped apart from the wheel (with the rope-side parameters) this
    /// tick, so its energy outputs leave the wheel's kinetic energy out. Not `slipping`: at
    /// the tick slip starts the step was still coupled, at the tick the rope grips it was
    /// apart.
    pub(crate) stepped_apart: bool,
    /// A rope of a set is past its own capstan limit while the set grips (the gross slip
    /// of one rope alone is not modelled: the set slips as a whole, from the branches' sums).
    pub(crate) rope_over: bool,
    /// That began in the last tick (a rising edge): the loop logs it.
    pub(crate) rope_over_new: bool,
    /// Rising edges since the start, count.
    pub(crate) rope_over_events: u64,
    /// Ticks with a rope past its own limit while the set gripped, count.
    pub(crate) rope_over_ticks: u64,
    /// The rope (0-based) with the largest own tension ratio in the last tick, and that ratio.
    pub(crate) rope_worst: (u8, f64),
    /// Energy corrections for the energy balance while apart, J (cumulative).
    pub(crate) extra_drive_j: f64,
    /// See `extra_drive_j`.
    pub(crate) extra_friction_j: f64,
}

/// Time constant of the rope-lining contact while slipping, s. The rope arc on the wheel is
/// light (tens of kg at the rim) and rings against the rope's stiffness at several hundred
/// rad/s; the friction the lining transmits follows the arc's mean motion and the mean
/// tensions over this time, not each ring of the arc. Without it the kinetic friction,
/// applied once per tick from the previous tick's state, pumps that ringing (measured: an
/// undamped 200 m shaft gained 0.3 MJ in 60 ms).
pub(crate) const CONTACT_TAU_S: f64 = 0.01;

/// Tension ratio high/low of the two drum-end tensions (infinite if the low side is slack
/// while the high side pulls, 1 if both are slack).
#[inline]
pub(crate) fn tension_ratio(t1: f64, t2: f64) -> f64 {
    let (hi, lo) = if t1 >= t2 { (t1, t2) } else { (t2, t1) };
    if lo > 0.0 {
        hi / lo
    } else if hi > 0.0 {
        f64::INFINITY
    } else {
        1.0
    }
}

/// Each rope of a set against its own capstan limit while the set grips: the largest own
/// tension ratio, and whether some rope passes `e_static` (counted, its rising edge flagged).
#[inline]
fn watch_ropes(w: &mut WheelState, o: &Outputs, ropes: usize, e_static: f64) {
    w.rope_over_new = false;
    if ropes < 2 {
        return;
    }
    let mut worst = (0u8, 0.0_f64);
    for i in 0..ropes.min(crate::plant::MAX_ROPES) {
        let r = tension_ratio(o.rope_tension_n[0][i][0], o.rope_tension_n[1][i][0]);
        if r > worst.1 {
            worst = (i as u8, r);
        }
    }
    w.rope_worst = worst;
    let over = worst.1 > e_static;
    if over {
        w.rope_over_ticks += 1;
        if !w.rope_over {
            w.rope_over_new = true;
            w.rope_over_events += 1;
        }
    }
    w.rope_over = over;
}

/// One tick of the rope model with the wheel coupled or apart, with the live parameters of
/// `data.hoist` (the rope-side set derived from them while apart).
pub(crate) fn step(
    model: &Model,
    data: &mut Data,
    motor_nm: f64,
    brake_nm: f64,
    prescribed: bool,
) -> Result<(), PlantFault> {
    let tp = &model.hoist.traction;
    let dt = model.dt_s;
    let live = data.hoist.live;
    let r = live.radius_m;
    if prescribed || !data.hoist.wheel.slipping {
        let input = if prescribed {
            Input::prescribed()
        } else {
            Input::torque_braked(motor_nm, brake_nm)
        };
        if data.hoist.wheel.switched && !prescribed {
            model
                .rope
                .retarget(&live, &mut data.rope, &mut data.drum, motor_nm);
        }
        data.hoist.wheel.switched = false;
        data.hoist.wheel.stepped_apart = false;
        let r0 = rope::step(model, &live, data, &input);
        let o = &data.out;
        let w = &mut data.hoist.wheel;
        w.rope_angle_rad = o.drum_angle_rad;
        w.rope_speed_rad_s = o.drum_speed_rad_s;
        w.body = DrumState {
            angle_rad: o.drum_angle_rad + w.slip_m / r,
            speed_rad_s: o.drum_speed_rad_s,
            accel_rad_s2: o.drum_accel_rad_s2,
            stuck: o.drum_stuck,
            motor_nm,
            dry_nm: o.dry_friction_torque_nm,
        };
        w.ratio = tension_ratio(o.branch[0].tension_drum_n, o.branch[1].tension_drum_n);
        r0?;
        if tp.enabled {
            watch_ropes(w, o, live.rope_count, tp.e_static);
        }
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
    let rope_side = live.rope_side();
    let w = &mut data.hoist.wheel;
    let [c1, c2] = w.contact_tension_n;
    let fk = (tp.e_kinetic - 1.0) / (tp.e_kinetic + 1.0) * (c1 + c2);
    let rope_phi0 = w.rope_angle_rad;
    let v_rel0 = w.body.speed_rad_s - w.contact_speed_rad_s;
    let dir = if v_rel0 != 0.0 {
        v_rel0.signum()
    } else {
        (c1 - c2).signum()
    };
    let on_rope_nm = r * fk * dir;
    if w.switched {
        model
            .rope
            .retarget(&rope_side, &mut data.rope, &mut data.drum, on_rope_nm);
    }
    let w = &mut data.hoist.wheel;
    w.switched = false;
    w.stepped_apart = true;
    // What the rope model has booked as drive work so far (its outputs carry our extra terms
    // on top: see `fill_outputs`).
    let booked0 = data.out.energy.drive_work_j - w.extra_drive_j;
    let res = rope::step(model, &rope_side, data, &Input::torque(on_rope_nm));
    let booked = data.out.energy.drive_work_j - booked0;
    let w = &mut data.hoist.wheel;
    w.rope_angle_rad = data.out.drum_angle_rad;
    w.rope_speed_rad_s = data.out.drum_speed_rad_s;
    let rope_dphi = w.rope_angle_rad - rope_phi0;
    let rope_w1 = w.rope_speed_rad_s;
    // The wheel: J w' = motor - R F_k dir - b w - dry.
    let j = live.wheel_inertia_kg_m2;
    let bv = live.viscous_friction_nm_per_rad_s;
    let cap = live.coulomb_friction_nm + brake_nm;
    let b = &mut w.body;
    let w0 = b.speed_rad_s;
    b.motor_nm = motor_nm;
    b.resolve(motor_nm - on_rope_nm - bv * w0, cap, j);
    if b.stuck {
        b.speed_rad_s = 0.0;
    } else {
        b.kick(dt, cap);
    }
    let dphi = 0.5 * (w0 + b.speed_rad_s) * dt;
    b.angle_rad += dphi;
    w.slip_m += r * (dphi - rope_dphi);
    // Energy: the rope model booked `booked` (= on_rope * rope_dphi up to its quadrature) as
    // drive work; the true drive work is motor * dphi; the lining dissipates what the wheel
    // gave it minus what the rope got; the wheel's own friction takes the rest.
    w.extra_drive_j += motor_nm * dphi - booked;
    w.extra_friction_j += on_rope_nm * dphi - booked + (bv * w0 - w.body.dry_nm) * dphi;
    let o = &data.out;
    w.ratio = tension_ratio(o.branch[0].tension_drum_n, o.branch[1].tension_drum_n);
    let k = 1.0 - (-dt / CONTACT_TAU_S).exp();
    w.contact_speed_rad_s += (rope_w1 - w.contact_speed_rad_s) * k;
    for (b, c) in w.contact_tension_n.iter_mut().enumerate() {
        *c += (o.branch[b].tension_drum_n.max(0.0) - *c) * k;
    }
    res?;
    let v_rel1 = w.body.speed_rad_s - w.contact_speed_rad_s;
    let [c1, c2] = w.contact_tension_n;
    if (v_rel1 == 0.0 || v_rel1.signum() != dir) && tension_ratio(c1, c2) <= tp.e_static {
        // Grip again: a perfectly inelastic impact of the wheel and the rope side in the drum
        // coordinate. The rope side's inertia M there is the curvature of its kinetic energy in
        // the drum speed (the rope arc for the lumped model, arc plus rigid rope motion for the
        // Galerkin and massless models); momentum is kept and the kinetic energy lost is booked
        // to the lining, exactly.
        let (rope_m, rope_d, drum) = (&model.rope, &data.rope, &data.drum);
        let k = |om: f64| rope_m.kinetic_at(&rope_side, rope_d, drum, om);
        let m = (k(rope_w1 + 1.0) + k(rope_w1 - 1.0) - 2.0 * k(rope_w1)).max(0.0);
        let ww = w.body.speed_rad_s;
        let wc = (j * ww + m * rope_w1) / (j + m);
        w.extra_friction_j += k(rope_w1) + 0.5 * j * ww * ww - k(wc) - 0.5 * j * wc * wc;
        // This tick's outputs were filled at the rope speed before the impact.
        data.out.energy.kinetic_j += k(wc) - k(rope_w1);
        w.body.speed_rad_s = wc;
        w.rope_speed_rad_s = wc;
        data.drum.release_at(wc);
        data.out.drum_speed_rad_s = wc;
        w.slipping = false;
        w.switched = true;
    }
    Ok(())
}

/// Write the wheel's view into the outputs (drum = wheel; the rope travel goes to
/// `hoist.rope_speed_m_s`; energy terms include the wheel while apart).
pub(crate) fn fill_outputs(live: &Params, w: &WheelState, out: &mut Outputs) {
    let r = live.radius_m;
    let b = &w.body;
    out.hoist.rope_speed_m_s = w.rope_speed_rad_s * r;
    out.hoist.slip_m = w.slip_m;
    out.hoist.slipping = w.slipping;
    out.hoist.traction_ratio = w.ratio;
    out.energy.drive_work_j += w.extra_drive_j;
    out.energy.friction_work_j += w.extra_friction_j;
    if w.stepped_apart {
        out.energy.kinetic_j += 0.5 * live.wheel_inertia_kg_m2 * b.speed_rad_s * b.speed_rad_s;
    }
    if w.slipping {
        b.write_outputs(out);
    } else {
        out.drum_angle_rad = b.angle_rad;
    }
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
