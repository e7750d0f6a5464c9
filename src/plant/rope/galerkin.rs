//! The paper's Lagrange-Galerkin rope model (eqs. 1-17), derived for time-varying branch
//! lengths with the shape functions of [`super::basis`]. Generalised coordinates
//! s = [phi, p_1 (N), p_2 (N)]; the equations are
//! `M(s) s'' = Q - M'(s) s' + dT/ds - dU/ds - dPhi/ds'` (derivation in `docs/model.md`),
//! integrated with classical RK4 and a sub-step chosen every tick from the stiffest mode of
//! the shorter branch.

use super::basis::{BasisKind, Table, Tables, Vector, MAX_MODES};
use super::linalg::{cholesky, cholesky_solve};
use super::{RopeModel, StepCtx};
use crate::plant::drum::{self, DrumState};
use crate::plant::motion::MotionLaw;
use crate::plant::output::Outputs;
use crate::plant::params::{Params, BRANCH_SIGN};
use crate::plant::{Drive, Input, PlantFault};

/// Longest state vector: phi, omega, 2N p, 2N p', 4 work integrals (drive, dissipation,
/// friction, changing tail mass).
const DIM_MAX: usize = 2 + 4 * MAX_MODES + 4;
const I_PHI: usize = 0;
const I_OMEGA: usize = 1;
const I_P: usize = 2;

/// Immutable part of the Galerkin model.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GalerkinModel {
    /// Integral tables of the basis.
    pub(crate) tables: Tables,
}

impl GalerkinModel {
    /// Build for `modes` shape functions per branch.
    pub(crate) fn new(kind: BasisKind, modes: usize) -> Self {
        Self {
            tables: Tables::new(kind, modes),
        }
    }

    fn dim(&self) -> usize {
        2 + 4 * self.tables.n + 4
    }
    fn ip(&self, b: usize, k: usize) -> usize {
        I_P + b * self.tables.n + k
    }
    fn iv(&self, b: usize, k: usize) -> usize {
        I_P + 2 * self.tables.n + b * self.tables.n + k
    }
    fn iw(&self) -> usize {
        2 + 4 * self.tables.n
    }
}

/// Mutable Galerkin state and RK4 buffers (fixed size: no heap use while stepping). The
/// drum coordinate is the shared [`DrumState`]; `y` holds a working copy of its angle and
/// speed for the integrator, loaded at the start of each step and stored back at its end.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GalerkinState {
    y: [f64; DIM_MAX],
    k: [[f64; DIM_MAX]; 4],
    tmp: [f64; DIM_MAX],
    /// Wheel-end and cabin-end tension were below zero at the last tick (per branch).
    compressed: [[bool; 2]; 2],
    /// Transitions into compression: the linear model cannot go slack, so a negative
    /// tension marks where a real rope would be slack. Counted as slack events.
    slack_events: u64,
}

/// How the drum moves during an evaluation.
#[derive(Debug, Clone, Copy)]
enum DrumMode {
    /// Free drum: motor torque and a dry-friction torque held constant over the sub-step.
    Torque { motor_nm: f64, dry_nm: f64 },
    /// Prescribed by the motion law (time-dependent).
    Law,
    /// Held at rest (stuck on brake/friction).
    Held,
}

/// Result of one evaluation of the equations of motion.
#[derive(Debug, Clone, Copy)]
struct Eval {
    phi: f64,
    omega: f64,
    alpha: f64,
    pdd: [Vector; 2],
    /// Generalised force on phi the motion needs (drive + friction), N m.
    q_needed: f64,
    motor_nm: f64,
    dry_nm: f64,
    diss_w: f64,
    /// Power of the changing tail masses (rigid formulation), W.
    mass_change_w: f64,
    ok: bool,
}

#[inline]
fn dot(a: &Vector, b: &Vector, n: usize) -> f64 {
    let mut s = 0.0;
    for i in 0..n {
        s += a[i] * b[i];
    }
    s
}
#[inline]
fn matvec(m: &Table, x: &Vector, n: usize) -> Vector {
    let mut r = [0.0; MAX_MODES];
    for i in 0..n {
        let mut s = 0.0;
        for j in 0..n {
            s += m[i][j] * x[j];
        }
        r[i] = s;
    }
    r
}
#[inline]
fn mat_t_vec(m: &Table, x: &Vector, n: usize) -> Vector {
    let mut r = [0.0; MAX_MODES];
    for i in 0..n {
        let mut s = 0.0;
        for j in 0..n {
            s += m[j][i] * x[j];
        }
        r[i] = s;
    }
    r
}
#[inline]
fn quad(m: &Table, x: &Vector, y: &Vector, n: usize) -> f64 {
    dot(x, &matvec(m, y, n), n)
}

/// Per-branch pieces of the equations.
struct BranchTerms {
    m_pp: Table,
    b_phi_p: Vector,
    m_phiphi: f64,
    mdot_s_phi: f64,
    mdot_s_p: Vector,
    dt_dphi: f64,
    dt_dp: Vector,
    du_dphi: f64,
    du_dp: Vector,
    dphi_domega: f64,
    dphi_dpd: Vector,
    diss_w: f64,
    mass_change_w: f64,
}

impl GalerkinModel {
    fn unpack(&self, y: &[f64; DIM_MAX], b: usize) -> (Vector, Vector) {
        let n = self.tables.n;
        let mut p = [0.0; MAX_MODES];
        let mut pd = [0.0; MAX_MODES];
        for k in 0..n {
            p[k] = y[self.ip(b, k)];
            pd[k] = y[self.iv(b, k)];
        }
        (p, pd)
    }

    fn branch_terms(
        &self,
        prm: &Params,
        b: usize,
        phi: f64,
        omega: f64,
        p: &Vector,
        pd: &Vector,
    ) -> BranchTerms {
        let t = &self.tables;
        let n = t.n;
        let sig = BRANCH_SIGN[b];
        let r = prm.radius_m;
        let rho = prm.rho_c_kg_m;
        let rhob = prm.rho_b_kg_m;
        let g = prm.g_m_s2;
        let ea = prm.ea_n;
        let l = prm.branch_length_m(b, phi);
        let c = sig * r * omega; // dl/dt
        let me = prm.end_mass_kg(b, l);
        // The rigid tail formulation takes the end mass as moving with the cabin without
        // carrying momentum in or out: no dM/dt in the momentum, no dT/dphi from it.
        let flux = prm.tail_flux();
        let medot = if flux { -rhob * c } else { 0.0 };

        let ap = dot(&t.a, p, n);
        let apd = dot(&t.a, pd, n);
        let bp = matvec(&t.b, p, n);
        let pbp = dot(p, &bp, n);
        let pbpd = dot(&bp, pd, n);
        let cp = dot(&t.c, p, n);
        let cpd = dot(&t.c, pd, n);
        let ep = dot(&t.e, p, n);
        let epd = dot(&t.e, pd, n);
        let dtp = mat_t_vec(&t.d, p, n);
        let dtpd = mat_t_vec(&t.d, pd, n);
        let dpd = matvec(&t.d, pd, n);
        let npd = matvec(&t.nn, pd, n);
        let pdnpd = dot(pd, &npd, n);
        let kp = matvec(&t.k, p, n);
        let pkp = dot(p, &kp, n);

        // Mass matrix blocks.
        let m_phiphi = rho * r * r * (l + 2.0 * ap + pbp / l) + me * r * r;
        let mut b_phi_p = [0.0; MAX_MODES];
        let mut m_pp = [[0.0; MAX_MODES]; MAX_MODES];
        for i in 0..n {
            b_phi_p[i] = sig * r * (rho * (l * t.c[i] + dtp[i]) + me * t.e[i]);
            for j in 0..n {
                m_pp[i][j] = rho * l * t.nn[i][j] + me * t.e[i] * t.e[j];
            }
        }
        // Time derivative of the mass matrix times the velocities.
        let mdot_phiphi =
            rho * r * r * (c + 2.0 * apd + 2.0 * pbpd / l - c * pbp / (l * l)) + medot * r * r;
        let mut mdot_phip = [0.0; MAX_MODES];
        for i in 0..n {
            mdot_phip[i] = sig * r * (rho * (c * t.c[i] + dtpd[i]) + medot * t.e[i]);
        }
        let mdot_s_phi = mdot_phiphi * omega + dot(&mdot_phip, pd, n);
        let mut mdot_s_p = [0.0; MAX_MODES];
        for i in 0..n {
            mdot_s_p[i] = mdot_phip[i] * omega + rho * c * npd[i] + medot * t.e[i] * epd;
        }
        // Partial derivatives of the kinetic energy at fixed velocities.
        let v_cab = c + epd;
        let dt_dl = 0.5 * rho * (c * c * (1.0 - pbp / (l * l)) + 2.0 * c * cpd + pdnpd);
        let dt_dphi = if flux {
            sig * r * dt_dl - 0.5 * rhob * sig * r * v_cab * v_cab
        } else {
            sig * r * dt_dl
        };
        let mass_change_w = if flux {
            0.0
        } else {
            -0.5 * rhob * c * v_cab * v_cab
        };
        let mut dt_dp = [0.0; MAX_MODES];
        for i in 0..n {
            dt_dp[i] = rho * (c * c * (t.a[i] + bp[i] / l) + c * dpd[i]);
        }
        // Potential energy gradient.
        let du_dl = -0.5 * ea * pkp / (l * l) - rho * g * (l + cp) + rhob * g * (l + ep)
            - prm.cabin_mass_kg[b] * g;
        let du_dphi = sig * r * du_dl;
        let mut du_dp = [0.0; MAX_MODES];
        for i in 0..n {
            du_dp[i] = ea / l * kp[i] - rho * g * l * t.c[i] - me * g * t.e[i];
        }
        // Kelvin-Voigt dissipation of the material strain rate.
        let mut dphi_dpd = [0.0; MAX_MODES];
        let mut dphi_domega = 0.0;
        let mut diss_w = 0.0;
        if prm.eta_s > 0.0 {
            let k_eta = ea * prm.eta_s / l;
            let kpd = matvec(&t.k, pd, n);
            let gp = matvec(&t.g, p, n);
            let pdgp = dot(pd, &gp, n);
            let php = quad(&t.h, p, p, n);
            let cl = c / l;
            for i in 0..n {
                dphi_dpd[i] = k_eta * (kpd[i] + cl * gp[i]);
            }
            dphi_domega = k_eta * sig * r / l * (pdgp + cl * php);
            diss_w = k_eta * (dot(pd, &kpd, n) + 2.0 * cl * pdgp + cl * cl * php);
        }
        BranchTerms {
            m_pp,
            b_phi_p,
            m_phiphi,
            mdot_s_phi,
            mdot_s_p,
            dt_dphi,
            dt_dp,
            du_dphi,
            du_dp,
            dphi_domega,
            dphi_dpd,
            diss_w,
            mass_change_w,
        }
    }

    /// Evaluate accelerations for state `y` at time `t`.
    fn eval(
        &self,
        prm: &Params,
        law: &MotionLaw,
        y: &[f64; DIM_MAX],
        t_s: f64,
        mode: DrumMode,
    ) -> Eval {
        let n = self.tables.n;
        let (phi, omega, alpha_law) = match mode {
            DrumMode::Torque { .. } => (y[I_PHI], y[I_OMEGA], 0.0),
            DrumMode::Law => {
                let k = law.at(t_s);
                (
                    k.s_m / prm.radius_m,
                    k.v_m_s / prm.radius_m,
                    k.a_m_s2 / prm.radius_m,
                )
            }
            DrumMode::Held => (y[I_PHI], 0.0, 0.0),
        };
        let j_eff = prm.wheel_and_rope_inertia_kg_m2();
        let mut m_phiphi = j_eff;
        let mut r_phi = 0.0;
        let mut r_p = [[0.0; MAX_MODES]; 2];
        let mut m_pp = [[[0.0; MAX_MODES]; MAX_MODES]; 2];
        let mut bvec = [[0.0; MAX_MODES]; 2];
        let mut diss_w = 0.0;
        let mut mass_change_w = 0.0;
        for b in 0..2 {
            let (p, pd) = self.unpack(y, b);
            let bt = self.branch_terms(prm, b, phi, omega, &p, &pd);
            mass_change_w += bt.mass_change_w;
            m_phiphi += bt.m_phiphi;
            r_phi += -bt.mdot_s_phi + bt.dt_dphi - bt.du_dphi - bt.dphi_domega;
            for i in 0..n {
                r_p[b][i] = -bt.mdot_s_p[i] + bt.dt_dp[i] - bt.du_dp[i] - bt.dphi_dpd[i];
            }
            m_pp[b] = bt.m_pp;
            bvec[b] = bt.b_phi_p;
            diss_w += bt.diss_w;
        }
        let mut ok = true;
        for mp in m_pp.iter_mut() {
            ok &= cholesky(mp, n);
        }
        let mut pdd = [[0.0; MAX_MODES]; 2];
        let visc = prm.viscous_friction_nm_per_rad_s * omega;
        let (alpha, q_needed, motor_nm, dry_nm) = match mode {
            DrumMode::Torque { motor_nm, dry_nm } => {
                // Schur complement on the block-diagonal p part.
                let q = motor_nm + dry_nm - visc;
                let mut num = r_phi + q;
                let mut den = m_phiphi;
                let mut w = [[0.0; MAX_MODES]; 2];
                let mut z = [[0.0; MAX_MODES]; 2];
                for b in 0..2 {
                    w[b] = r_p[b];
                    cholesky_solve(&m_pp[b], n, &mut w[b]);
                    z[b] = bvec[b];
                    cholesky_solve(&m_pp[b], n, &mut z[b]);
                    num -= dot(&bvec[b], &w[b], n);
                    den -= dot(&bvec[b], &z[b], n);
                }
                let alpha = num / den;
                for b in 0..2 {
                    for i in 0..n {
                        pdd[b][i] = w[b][i] - z[b][i] * alpha;
                    }
                }
                (alpha, q, motor_nm, dry_nm)
            }
            DrumMode::Law | DrumMode::Held => {
                let alpha = alpha_law;
                let mut q = m_phiphi * alpha - r_phi;
                for b in 0..2 {
                    let mut rhs = [0.0; MAX_MODES];
                    for i in 0..n {
                        rhs[i] = r_p[b][i] - bvec[b][i] * alpha;
                    }
                    cholesky_solve(&m_pp[b], n, &mut rhs);
                    pdd[b] = rhs;
                    q += dot(&bvec[b], &rhs, n);
                }
                // Motor torque = needed generalised force + friction it must overcome.
                let cap = prm.coulomb_friction_nm;
                let dry = if omega != 0.0 {
                    -cap * omega.signum()
                } else {
                    0.0
                };
                (alpha, q, q + visc - dry, dry)
            }
        };
        Eval {
            phi,
            omega,
            alpha,
            pdd,
            q_needed,
            motor_nm,
            dry_nm,
            diss_w,
            mass_change_w,
            ok: ok && alpha.is_finite(),
        }
    }

    fn deriv(
        &self,
        prm: &Params,
        law: &MotionLaw,
        y: &[f64; DIM_MAX],
        t_s: f64,
        mode: DrumMode,
        dy: &mut [f64; DIM_MAX],
    ) -> bool {
        let n = self.tables.n;
        let e = self.eval(prm, law, y, t_s, mode);
        dy[I_PHI] = e.omega;
        dy[I_OMEGA] = e.alpha;
        for b in 0..2 {
            for k in 0..n {
                dy[self.ip(b, k)] = y[self.iv(b, k)];
                dy[self.iv(b, k)] = e.pdd[b][k];
            }
        }
        let iw = self.iw();
        let visc = prm.viscous_friction_nm_per_rad_s;
        dy[iw] = e.motor_nm * e.omega; // drive work
        dy[iw + 1] = e.diss_w; // dissipated
        dy[iw + 2] = visc * e.omega * e.omega - e.dry_nm * e.omega; // friction work
        dy[iw + 3] = e.mass_change_w; // changing tail mass
        e.ok
    }

    fn rk4(
        &self,
        prm: &Params,
        law: &MotionLaw,
        st: &mut GalerkinState,
        t_s: f64,
        h: f64,
        mode: DrumMode,
    ) -> bool {
        let dim = self.dim();
        let mut ok = true;
        let (k, tmp, y) = (&mut st.k, &mut st.tmp, &mut st.y);
        ok &= self.deriv(prm, law, y, t_s, mode, &mut k[0]);
        for i in 0..dim {
            tmp[i] = y[i] + 0.5 * h * k[0][i];
        }
        ok &= self.deriv(prm, law, tmp, t_s + 0.5 * h, mode, &mut k[1]);
        for i in 0..dim {
            tmp[i] = y[i] + 0.5 * h * k[1][i];
        }
        ok &= self.deriv(prm, law, tmp, t_s + 0.5 * h, mode, &mut k[2]);
        for i in 0..dim {
            tmp[i] = y[i] + h * k[2][i];
        }
        ok &= self.deriv(prm, law, tmp, t_s + h, mode, &mut k[3]);
        for i in 0..dim {
            y[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        }
        ok
    }

    /// Largest stable RK4 sub-step for the current branch lengths, s.
    fn max_substep_s(&self, prm: &Params, y: &[f64; DIM_MAX]) -> f64 {
        let l_min = prm
            .branch_length_m(0, y[I_PHI])
            .min(prm.branch_length_m(1, y[I_PHI]))
            .max(0.5 * prm.min_branch_m);
        let w = prm.wave_speed_m_s() * self.tables.lambda_max.sqrt() / l_min;
        let zeta = 0.5 * prm.eta_s * w;
        let lam = if zeta < 1.0 {
            w
        } else {
            w * (zeta + (zeta * zeta - 1.0).sqrt())
        };
        // RK4's stability boundary is ~2.6-2.8 |lambda h|; keep a margin.
        2.0 / lam
    }

    /// Static equilibrium at rest with drum angle 0 (solves K p = f per branch).
    fn init_state(&self, prm: &Params) -> GalerkinState {
        let n = self.tables.n;
        let t = &self.tables;
        let mut y = [0.0; DIM_MAX];
        for b in 0..2 {
            let l = prm.l0_m[b];
            let me = prm.end_mass_kg(b, l);
            let mut kk = [[0.0; MAX_MODES]; MAX_MODES];
            let mut f = [0.0; MAX_MODES];
            for i in 0..n {
                for j in 0..n {
                    kk[i][j] = prm.ea_n / l * t.k[i][j];
                }
                f[i] = prm.g_m_s2 * (prm.rho_c_kg_m * l * t.c[i] + me * t.e[i]);
            }
            let okc = cholesky(&mut kk, n);
            debug_assert!(okc);
            cholesky_solve(&kk, n, &mut f);
            for i in 0..n {
                y[self.ip(b, i)] = f[i];
            }
        }
        GalerkinState {
            y,
            k: [[0.0; DIM_MAX]; 4],
            tmp: [0.0; DIM_MAX],
            compressed: [[false; 2]; 2],
            slack_events: 0,
        }
    }

    /// Advance one tick of `dt_s` (classical RK4, sub-step from the shorter branch).
    fn step_tick(
        &self,
        cx: &StepCtx<'_>,
        st: &mut GalerkinState,
        drum: &mut DrumState,
        input: &Input,
        out: &mut Outputs,
    ) -> Result<(), PlantFault> {
        let (prm, law, t_s, dt_s) = (cx.params, cx.law, cx.t_s, cx.dt_s);
        st.y[I_PHI] = drum.angle_rad;
        st.y[I_OMEGA] = drum.speed_rad_s;
        let nsub = (dt_s / self.max_substep_s(prm, &st.y)).ceil().max(1.0);
        if nsub > super::MAX_SUBSTEPS as f64 {
            return Err(PlantFault::Numerical);
        }
        let nsub = nsub as u32;
        let h = dt_s / nsub as f64;
        let cap = prm.coulomb_friction_nm + input.brake_torque_nm;
        let mut ok = true;
        let mut last_mode = DrumMode::Law;
        for i in 0..nsub {
            let ts = t_s + i as f64 * h;
            let mode = match input.drive {
                Drive::Prescribed => DrumMode::Law,
                Drive::Torque { torque_nm } => {
                    // The net torque on the drum (what holding it needs, opposed by the drive)
                    // matters only at rest: a moving drum's friction opposes its motion.
                    drum.speed_rad_s = st.y[I_OMEGA];
                    let net = if drum.stuck || drum.speed_rad_s == 0.0 {
                        torque_nm - self.eval(prm, law, &st.y, ts, DrumMode::Held).q_needed
                    } else {
                        0.0
                    };
                    // The inertia only sets the acceleration, which RK4 computes itself.
                    drum.resolve(net, cap, 1.0);
                    if drum.stuck {
                        DrumMode::Held
                    } else {
                        DrumMode::Torque {
                            motor_nm: torque_nm,
                            dry_nm: drum.dry_nm,
                        }
                    }
                }
            };
            let omega0 = st.y[I_OMEGA];
            ok &= self.rk4(prm, law, st, ts, h, mode);
            match mode {
                DrumMode::Law => {
                    let k = law.at(ts + h);
                    st.y[I_PHI] = k.s_m / prm.radius_m;
                    st.y[I_OMEGA] = k.v_m_s / prm.radius_m;
                    drum.stuck = false;
                }
                DrumMode::Held => st.y[I_OMEGA] = 0.0,
                DrumMode::Torque { .. } => {
                    let before = st.y[I_OMEGA];
                    let (w, stuck) = drum::clip_zero_crossing(omega0, before, cap);
                    if stuck {
                        // The drum coordinate carries the rope's and cabins' rigid motion: the
                        // kinetic energy the stop removes went into the brake (friction work).
                        let k0 = self.energy(prm, &st.y, before).0;
                        let k1 = self.energy(prm, &st.y, w).0;
                        let iw = self.iw();
                        st.y[iw + 2] += k0 - k1;
                    }
                    st.y[I_OMEGA] = w;
                    drum.stuck = stuck;
                }
            }
            last_mode = mode;
        }
        drum.angle_rad = st.y[I_PHI];
        drum.speed_rad_s = st.y[I_OMEGA];
        if !ok {
            return Err(PlantFault::Numerical);
        }
        let motor_input = match input.drive {
            Drive::Torque { torque_nm } => Some(torque_nm),
            Drive::Prescribed => None,
        };
        let at = StepCtx {
            t_s: t_s + dt_s,
            ..*cx
        };
        self.fill_outputs(&at, st, drum.stuck, last_mode, motor_input, out);
        drum.accel_rad_s2 = out.drum_accel_rad_s2;
        drum.motor_nm = out.drive_torque_nm;
        drum.dry_nm = out.dry_friction_torque_nm;
        out.substeps = nsub;
        let mut now = 0;
        for b in 0..2 {
            let ends = [out.branch[b].tension_drum_n, out.branch[b].tension_cabin_n];
            for (e, t) in ends.iter().enumerate() {
                let c = *t < 0.0;
                if c && !st.compressed[b][e] {
                    st.slack_events += 1;
                }
                st.compressed[b][e] = c;
                now += c as u32;
            }
        }
        out.slack_events = st.slack_events;
        out.slack_elements = now;
        Ok(())
    }

    /// Energy terms of state `y` (kinetic, elastic, gravitational), J.
    fn energy(&self, prm: &Params, y: &[f64; DIM_MAX], omega: f64) -> (f64, f64, f64) {
        let t = &self.tables;
        let n = t.n;
        let r = prm.radius_m;
        let rho = prm.rho_c_kg_m;
        let g = prm.g_m_s2;
        let mut kin = 0.5 * prm.wheel_and_rope_inertia_kg_m2() * omega * omega;
        let mut el = 0.0;
        let mut gr = 0.0;
        for b in 0..2 {
            let (p, pd) = self.unpack(y, b);
            let l = prm.branch_length_m(b, y[I_PHI]);
            let c = BRANCH_SIGN[b] * r * omega;
            let me = prm.end_mass_kg(b, l);
            let ap = dot(&t.a, &p, n);
            let pbp = quad(&t.b, &p, &p, n);
            let dtp = mat_t_vec(&t.d, &p, n);
            let mut cross = 0.0;
            for i in 0..n {
                cross += pd[i] * (l * t.c[i] + dtp[i]);
            }
            let v = c + dot(&t.e, &pd, n);
            kin += 0.5
                * rho
                * (c * c * (l + 2.0 * ap + pbp / l)
                    + 2.0 * c * cross
                    + l * quad(&t.nn, &pd, &pd, n))
                + 0.5 * me * v * v;
            el += 0.5 * prm.ea_n / l * quad(&t.k, &p, &p, n);
            let lt = prm.tail_length_m(l);
            gr += -rho * g * (0.5 * l * l + l * dot(&t.c, &p, n))
                - me * g * (l + dot(&t.e, &p, n))
                - 0.5 * prm.rho_b_kg_m * g * lt * lt;
        }
        (kin, el, gr)
    }

    /// `at.t_s` is the time the outputs belong to.
    fn fill_outputs(
        &self,
        at: &StepCtx<'_>,
        st: &GalerkinState,
        stuck: bool,
        mode: DrumMode,
        motor_input: Option<f64>,
        out: &mut Outputs,
    ) {
        let (prm, law, t_s) = (at.params, at.law, at.t_s);
        let t = &self.tables;
        let n = t.n;
        let e = self.eval(prm, law, &st.y, t_s, mode);
        let r = prm.radius_m;
        out.t_s = t_s;
        out.drum_angle_rad = e.phi;
        out.drum_speed_rad_s = e.omega;
        out.drum_accel_rad_s2 = e.alpha;
        match (mode, motor_input) {
            (DrumMode::Held, Some(m)) => {
                out.drive_torque_nm = m;
                out.dry_friction_torque_nm = e.q_needed - m;
            }
            _ => {
                out.drive_torque_nm = e.motor_nm;
                out.dry_friction_torque_nm = e.dry_nm;
            }
        }
        out.drum_stuck = stuck;
        for b in 0..2 {
            let (p, pd) = self.unpack(&st.y, b);
            let sig = BRANCH_SIGN[b];
            let l = prm.branch_length_m(b, e.phi);
            let c = sig * r * e.omega;
            let u = dot(&t.e, &p, n);
            let ud = dot(&t.e, &pd, n);
            let acc = sig * r * e.alpha + dot(&t.e, &e.pdd[b], n);
            let me = prm.end_mass_kg(b, l);
            // Load cell between rope and (cabin + tail): Newton on the end mass (plus, in the
            // momentum-flux formulation, the momentum the changing tail mass carries).
            let t_cabin = if prm.tail_flux() {
                me * (prm.g_m_s2 - acc) + prm.rho_b_kg_m * c * (c + ud)
            } else {
                me * (prm.g_m_s2 - acc)
            };
            // At the wheel: Newton on the whole branch, T(0) = T(l) + int_0^l rho (g - a) dx
            // with a the material acceleration. With U = int_0^l u dx = l sum C_k p_k and the
            // wheel-end strain eps0, int_0^l a dx = c' l + U'' - c^2 eps0 (docs/model.md).
            // The modal strain at x = 0 converges slowly in N (the mean tension at N = 1);
            // this integral converges with the accelerations.
            let cdot = sig * r * e.alpha;
            let eps0 = dot(&t.d0, &p, n) / l;
            let cp = dot(&t.c, &p, n);
            let cpd = dot(&t.c, &pd, n);
            let cpdd = dot(&t.c, &e.pdd[b], n);
            let u_int_dd = cdot * cp + 2.0 * c * cpd + l * cpdd;
            let accel_int = cdot * l + u_int_dd - c * c * eps0;
            out.branch[b].length_m = l;
            out.branch[b].elongation_m = u;
            out.branch[b].elongation_rate_m_s = ud;
            out.branch[b].tension_drum_n = t_cabin + prm.rho_c_kg_m * (prm.g_m_s2 * l - accel_int);
            out.branch[b].tension_cabin_n = t_cabin;
            out.cabin[b].depth_m = l + u;
            out.cabin[b].velocity_m_s = c + ud;
            out.cabin[b].acceleration_m_s2 = acc;
        }
        let (kin, el, gr) = self.energy(prm, &st.y, e.omega);
        let iw = self.iw();
        out.energy.kinetic_j = kin;
        out.energy.elastic_j = el;
        out.energy.gravitational_j = gr;
        out.energy.drive_work_j = st.y[iw];
        out.energy.dissipated_j = st.y[iw + 1];
        out.energy.friction_work_j = st.y[iw + 2];
        out.energy.mass_change_work_j = st.y[iw + 3];
    }
}

impl RopeModel for GalerkinModel {
    type State = GalerkinState;

    fn init(
        &self,
        prm: &Params,
        law: &MotionLaw,
        drum: &mut DrumState,
        out: &mut Outputs,
    ) -> GalerkinState {
        let st = self.init_state(prm);
        let at = StepCtx {
            params: prm,
            law,
            t_s: 0.0,
            dt_s: 0.0,
        };
        self.fill_outputs(&at, &st, drum.stuck, DrumMode::Held, None, out);
        st
    }

    fn step(
        &self,
        cx: &StepCtx<'_>,
        st: &mut GalerkinState,
        drum: &mut DrumState,
        input: &Input,
        out: &mut Outputs,
    ) -> Result<(), PlantFault> {
        self.step_tick(cx, st, drum, input, out)
    }

    /// The rigid motion of rope and cabins is part of the drum coordinate here.
    fn kinetic_at(&self, prm: &Params, st: &GalerkinState, drum: &DrumState, omega: f64) -> f64 {
        let mut y = st.y;
        y[I_PHI] = drum.angle_rad;
        self.energy(prm, &y, omega).0
    }
}
