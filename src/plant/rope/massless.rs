//! The classical baseline the paper argues against: each branch is a weightless Kelvin-Voigt
//! spring of stiffness EA / l(t) between the wheel and the cabin. The rope's mass moves
//! rigidly with the wheel (it adds rho (l1 + l2 + wrap R) R^2 to the drum inertia) and its
//! weight acts on the wheel, but it neither stretches the rope nor oscillates.

use super::{RopeModel, StepCtx};
use crate::plant::drum::DrumState;
use crate::plant::motion::MotionLaw;
use crate::plant::output::Outputs;
use crate::plant::params::{Params, BRANCH_SIGN};
use crate::plant::{Drive, Input, PlantFault};

/// Immutable part of the massless model: nothing beyond the parameters (its sub-step follows
/// from the parameters in force, see [`MasslessModel::substeps_for`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct MasslessModel;

/// Mutable state: the two cabins (the drum coordinate is the shared [`DrumState`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MasslessState {
    y: [f64; 2],
    v: [f64; 2],
    acc: [f64; 2],
    t_spring: [f64; 2],
    pull: [f64; 2],
    drive_work_j: f64,
    dissipated_j: f64,
    mass_change_j: f64,
    friction_work_j: f64,
    slack_events: u64,
    slack: [bool; 2],
}

impl MasslessModel {
    /// Sub-steps per tick (they resolve the stiffest cabin mode at the shortest branch) for the parameters in force (re-derived after an injected fault).
    pub(crate) fn substeps_for(prm: &Params, dt_s: f64) -> u32 {
        let m_min = prm.cabin_mass_kg[0].min(prm.cabin_mass_kg[1]);
        let w = (prm.ea_n / (prm.min_branch_m * 0.5 * m_min)).sqrt();
        let zeta = 0.5 * prm.eta_s * w;
        let h_max = 0.5 * 2.0 / (w * (zeta + (1.0 + zeta * zeta).sqrt()));
        let n = (dt_s / h_max).ceil();
        if n.is_finite() {
            n.clamp(1.0, 1.0e6) as u32
        } else {
            1
        }
    }

    /// The part of the kinetic energy that depends on the drum speed, at `omega`, J (the
    /// cabins' kinetic energy does not depend on it).
    pub(crate) fn drum_kinetic_at(prm: &Params, omega: f64) -> f64 {
        0.5 * Self::j_eff(prm) * omega * omega
    }

    fn j_eff(prm: &Params) -> f64 {
        prm.wheel_and_rope_inertia_kg_m2() + prm.rho_c_kg_m * prm.depth_m * prm.radius_m.powi(2)
    }

    /// Static equilibrium at rest, drum angle 0.
    fn init_state(&self, prm: &Params, drum: &DrumState) -> MasslessState {
        let mut y = [0.0; 2];
        for (b, yb) in y.iter_mut().enumerate() {
            let l = prm.l0_m[b];
            *yb = l * (1.0 + prm.g_m_s2 * prm.end_mass_kg(b, l) / prm.ea_n);
        }
        let mut st = MasslessState {
            y,
            v: [0.0; 2],
            acc: [0.0; 2],
            t_spring: [0.0; 2],
            pull: [0.0; 2],
            drive_work_j: 0.0,
            dissipated_j: 0.0,
            mass_change_j: 0.0,
            friction_work_j: 0.0,
            slack_events: 0,
            slack: [false; 2],
        };
        self.forces(prm, &mut st, drum);
        st
    }

    /// Spring tensions, cabin accelerations, torque on the wheel; returns (torque,
    /// dissipated power, power of the changing tail mass).
    fn forces(&self, prm: &Params, st: &mut MasslessState, drum: &DrumState) -> (f64, f64, f64) {
        let r = prm.radius_m;
        let mut tau = 0.0;
        let mut diss = 0.0;
        let mut mass_change = 0.0;
        for b in 0..2 {
            let sig = BRANCH_SIGN[b];
            let l = prm.branch_length_m(b, drum.angle_rad);
            let c = sig * r * drum.speed_rad_s;
            let eps = st.y[b] / l - 1.0;
            let rate = (st.v[b] * l - st.y[b] * c) / (l * l);
            let te = prm.ea_n * (eps + prm.eta_s * rate);
            let taut = eps > 0.0 && te > 0.0;
            if !taut && !st.slack[b] {
                st.slack_events += 1;
            }
            st.slack[b] = !taut;
            let (t, pull) = if taut {
                diss += prm.ea_n * prm.eta_s * rate * rate * l;
                (
                    te,
                    prm.ea_n * eps * (1.0 + 0.5 * eps) + prm.ea_n * prm.eta_s * rate * (1.0 + eps),
                )
            } else {
                (0.0, 0.0)
            };
            st.t_spring[b] = t;
            st.pull[b] = pull;
            let me = prm.end_mass_kg(b, l);
            // spring pull + rigid rope weight + variable tail mass (see docs/model.md)
            let tail_kinetic = if prm.tail_flux() {
                let mdot = -prm.rho_b_kg_m * c;
                st.acc[b] = (me * prm.g_m_s2 - t - mdot * st.v[b]) / me;
                0.5 * prm.rho_b_kg_m * sig * r * st.v[b] * st.v[b]
            } else {
                st.acc[b] = (me * prm.g_m_s2 - t) / me;
                mass_change -= 0.5 * prm.rho_b_kg_m * c * st.v[b] * st.v[b];
                0.0
            };
            tau += sig * r * (pull + prm.rho_c_kg_m * prm.g_m_s2 * l)
                - tail_kinetic
                - prm.rho_b_kg_m * sig * r * prm.g_m_s2 * (st.y[b] + prm.tail_length_m(l));
        }
        (tau, diss, mass_change)
    }

    /// Advance one tick (symplectic Euler with a fixed sub-step).
    fn step_tick(
        &self,
        cx: &StepCtx<'_>,
        st: &mut MasslessState,
        drum: &mut DrumState,
        input: &Input,
        out: &mut Outputs,
    ) -> Result<(), PlantFault> {
        let (prm, law, t_s, dt_s) = (cx.params, cx.law, cx.t_s, cx.dt_s);
        let nsub = Self::substeps_for(prm, dt_s);
        if nsub > super::MAX_SUBSTEPS {
            return Err(PlantFault::Numerical);
        }
        let h = dt_s / nsub as f64;
        let r = prm.radius_m;
        let j_eff = Self::j_eff(prm);
        let cap = prm.coulomb_friction_nm + input.brake_torque_nm;
        let bv = prm.viscous_friction_nm_per_rad_s;
        for i in 0..nsub {
            let ts = t_s + i as f64 * h;
            let (tau, diss, mass_change) = self.forces(prm, st, drum);
            let omega0 = drum.speed_rad_s;
            match input.drive {
                Drive::Prescribed => {
                    let k0 = law.at(ts);
                    let k1 = law.at(ts + h);
                    drum.accel_rad_s2 = k0.a_m_s2 / r;
                    let dry = if omega0 != 0.0 {
                        -prm.coulomb_friction_nm * omega0.signum()
                    } else {
                        0.0
                    };
                    drum.motor_nm = j_eff * drum.accel_rad_s2 - tau + bv * omega0 - dry;
                    drum.dry_nm = dry;
                    drum.speed_rad_s = k1.v_m_s / r;
                    drum.angle_rad = k1.s_m / r;
                    drum.stuck = false;
                }
                Drive::Torque { torque_nm } => {
                    drum.motor_nm = torque_nm;
                    drum.resolve(torque_nm - bv * omega0 + tau, cap, j_eff);
                    if !drum.stuck {
                        if let Some(w_dyn) = drum.kick(h, cap) {
                            // The stop ends the sub-step at rest instead of at w_dyn: the work
                            // below (trapezoid over the clipped speed) misses -J w0 w_dyn / 2,
                            // which the brake took.
                            st.friction_work_j += -0.5 * j_eff * omega0 * w_dyn;
                        }
                    }
                    drum.angle_rad += drum.speed_rad_s * h;
                }
            }
            let w_avg = 0.5 * (omega0 + drum.speed_rad_s);
            st.drive_work_j += drum.motor_nm * w_avg * h;
            st.friction_work_j += (bv * w_avg * w_avg - drum.dry_nm * w_avg) * h;
            st.dissipated_j += diss * h;
            st.mass_change_j += mass_change * h;
            for b in 0..2 {
                st.v[b] += st.acc[b] * h;
                st.y[b] += st.v[b] * h;
            }
        }
        self.forces(prm, st, drum);
        self.fill_outputs(prm, st, drum, t_s + dt_s, out);
        out.substeps = nsub;
        Ok(())
    }

    /// Outputs of the current state.
    fn fill_outputs(
        &self,
        prm: &Params,
        st: &MasslessState,
        drum: &DrumState,
        t_s: f64,
        out: &mut Outputs,
    ) {
        let r = prm.radius_m;
        let g = prm.g_m_s2;
        out.t_s = t_s;
        drum.write_outputs(out);
        let mut kin = 0.5 * Self::j_eff(prm) * drum.speed_rad_s * drum.speed_rad_s;
        let mut el = 0.0;
        let mut gr = 0.0;
        for b in 0..2 {
            let sig = BRANCH_SIGN[b];
            let l = prm.branch_length_m(b, drum.angle_rad);
            let c = sig * r * drum.speed_rad_s;
            let me = prm.end_mass_kg(b, l);
            kin += 0.5 * me * st.v[b] * st.v[b];
            let eps = st.y[b] / l - 1.0;
            if eps > 0.0 {
                el += 0.5 * prm.ea_n * eps * eps * l;
            }
            let lt = prm.tail_length_m(l);
            gr -= prm.rho_c_kg_m * g * 0.5 * l * l
                + me * g * st.y[b]
                + 0.5 * prm.rho_b_kg_m * g * lt * lt;
            out.branch[b].length_m = l;
            out.branch[b].elongation_m = st.y[b] - l;
            out.branch[b].elongation_rate_m_s = st.v[b] - c;
            // The rigid rope's weight and inertia load the wheel end.
            out.branch[b].tension_drum_n =
                st.t_spring[b] + prm.rho_c_kg_m * l * (g - sig * r * drum.accel_rad_s2);
            out.branch[b].tension_cabin_n = st.t_spring[b];
            out.cabin[b].depth_m = st.y[b];
            out.cabin[b].velocity_m_s = st.v[b];
            out.cabin[b].acceleration_m_s2 = st.acc[b];
        }
        out.energy.kinetic_j = kin;
        out.energy.elastic_j = el;
        out.energy.gravitational_j = gr;
        out.energy.drive_work_j = st.drive_work_j;
        out.energy.dissipated_j = st.dissipated_j;
        out.energy.mass_change_work_j = st.mass_change_j;
        out.energy.friction_work_j = st.friction_work_j;
        out.slack_events = st.slack_events;
        out.slack_elements = st.slack.iter().filter(|s| **s).count() as u32;
    }
}

impl RopeModel for MasslessModel {
    type State = MasslessState;

    fn init(
        &self,
        prm: &Params,
        _law: &MotionLaw,
        drum: &mut DrumState,
        out: &mut Outputs,
    ) -> MasslessState {
        let st = self.init_state(prm, drum);
        self.fill_outputs(prm, &st, drum, 0.0, out);
        st
    }

    fn step(
        &self,
        cx: &StepCtx<'_>,
        st: &mut MasslessState,
        drum: &mut DrumState,
        input: &Input,
        out: &mut Outputs,
    ) -> Result<(), PlantFault> {
        self.step_tick(cx, st, drum, input, out)
    }

    fn kinetic_at(&self, prm: &Params, _st: &MasslessState, _drum: &DrumState, omega: f64) -> f64 {
        Self::drum_kinetic_at(prm, omega)
    }
}
