//! The lumped model: each branch is a chain of point masses joined by massless Kelvin-Voigt
//! elements, in material coordinates. Node 0 is the cabin (plus its tail-rope side); node j
//! sits j * ds of unstretched rope above it. Only the top element, between the highest node
//! and the wheel, changes its unstretched length lambda as rope pays on or off the wheel:
//! below 0.5 ds its node is absorbed by the wheel, above 1.5 ds a new node is released
//! (interpolated in position and velocity). Elements carry tension only (they go slack,
//! and slack transitions are counted). Integration ([`Integrator`]): velocity Verlet with a
//! fixed sub-step, either all explicit (the sub-step from the shortest element's wave
//! frequency and its damping), or with the Kelvin-Voigt damping implicit (backward Euler,
//! one tridiagonal solve per branch and sub-step), whose sub-step follows from the elastic
//! wave frequency (and, at extreme damping or while the rope slips, from the top elements'
//! damping acting on the explicit drum).

use super::{RopeModel, StepCtx, MAX_SUBSTEPS};
use crate::plant::drum::DrumState;
use crate::plant::motion::MotionLaw;
use crate::plant::output::Outputs;
use crate::plant::params::{tree_sum, HeadRope, Params, BRANCH_SIGN, MAX_ROPES};
use crate::plant::{Drive, Input, PlantFault};

/// How the chain is integrated (`model.integrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Integrator {
    /// Velocity Verlet with every force explicit: the sub-step is bounded by the shortest
    /// element's wave frequency *and* its Kelvin-Voigt damping (372 sub-steps per 1 ms tick
    /// for eta = 5 ms at n = 800). Kept for comparison.
    #[serde(rename = "explicit")]
    Explicit,
    /// Velocity Verlet for the elastic, gravity and mass-change forces; the Kelvin-Voigt
    /// damping of the taut elements by backward Euler, one tridiagonal solve per branch and
    /// sub-step. Unconditionally stable in the damping of the chain, so the sub-step follows
    /// from the elastic wave frequency (the same as the explicit scheme's for eta = 0), and
    /// from the top elements' damping acting on the drum, which stays explicit (binding only
    /// while the rope slips or at extreme damping).
    #[serde(rename = "imex")]
    Imex,
    /// Whichever of the two costs less for the parameters in force, chosen each tick from
    /// their sub-step counts: `explicit` unless it needs more than [`AUTO_COST_RATIO`] times
    /// `imex`'s sub-steps (an implicit sub-step costs 7-8 explicit ones, measured at n = 100
    /// and 400). The explicit scheme also resolves a snapping dashpot where the implicit
    /// sub-step does not. The default.
    #[default]
    #[serde(rename = "auto")]
    Auto,
}

/// How many explicit sub-steps one implicit sub-step is worth when `auto` chooses (measured:
/// 7 at n = 100, 8 at n = 400; taken lower, so a tie goes to the more accurate explicit
/// scheme only when it is clearly cheaper).
pub(crate) const AUTO_COST_RATIO: u32 = 6;

impl Integrator {
    /// Name as in the config.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Explicit => "explicit",
            Integrator::Imex => "imex",
            Integrator::Auto => "auto",
        }
    }
}

/// The instruction set the chain's loops are compiled for, chosen once when the model is
/// built. Both give the same trace bit for bit: the loops are element-wise IEEE arithmetic
/// (Rust never fuses a multiply and an add on its own) and every sum has its order written
/// out, so only the vector width differs (a unit test compares the two).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Vector {
    /// What the target was built for (SSE2 on x86-64).
    Baseline,
    /// x86-64 with AVX2, detected at run time.
    Avx2,
}

impl Vector {
    /// The widest this CPU runs.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                return Vector::Avx2;
            }
        }
        Vector::Baseline
    }
}

/// Immutable part of the lumped model.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LumpedModel {
    /// Unstretched element length ds = shaft depth / segments, m.
    pub(crate) ds_m: f64,
    /// Node capacity per rope and branch.
    pub(crate) capacity: usize,
    /// Head ropes per side (`Params::rope_count`): one chain per rope and branch, all of a
    /// side ending at the one conveyance node.
    pub(crate) ropes: usize,
    /// The integration scheme.
    pub(crate) integrator: Integrator,
    /// The instruction set of the step's loops.
    pub(crate) vector: Vector,
}

/// One branch's chain (buffers sized at start-up; `n` of them in use).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Chain {
    n: usize,
    y: Vec<f64>,
    v: Vec<f64>,
    acc: Vec<f64>,
    /// Tension of the element above node j, N.
    t_el: Vec<f64>,
    /// Its elastic part (what the explicit kicks apply under [`Integrator::Imex`]), N.
    t_k: Vec<f64>,
    /// Scratch of the tridiagonal solve (the forward sweep's two coefficients).
    cp: Vec<f64>,
    dp: Vec<f64>,
    /// Node 0's acceleration with every force (under [`Integrator::Imex`] `acc` holds the
    /// explicit part only), m/s^2.
    acc0_total: f64,
    slack: Vec<bool>,
    /// Generalised pull of the top element on the wheel, N.
    pull: f64,
    /// Its damping part (the top dashpot's force on the wheel), N.
    pull_damp: f64,
}

/// What one rope's chain contributes to the conveyance node of its branch (node 0, shared by
/// every rope of the side), from one force evaluation.
#[derive(Debug, Clone, Copy, Default)]
struct AtConveyance {
    /// The tension the kicks apply at node 0 (elastic part under imex), N.
    kick_n: f64,
    /// The whole tension of the bottom element, N.
    total_n: f64,
    /// Mass rate of node 0 from the rope (its top element's while node 0 is the top node), kg/s.
    mdot_kg_s: f64,
}

/// Mutable lumped state (the drum coordinate is the shared [`DrumState`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LumpedState {
    /// Chain of rope `i` in branch `b` at `b * ropes + i`; node 0 of every chain of a branch is
    /// the one conveyance (equal position, velocity and acceleration in each).
    chains: Vec<Chain>,
    drive_work_j: f64,
    dissipated_j: f64,
    friction_work_j: f64,
    mass_change_j: f64,
    slack_events: u64,
    overflow: bool,
    /// Torque of both branches on the wheel for the current configuration, N m.
    tau_nm: f64,
    /// Dissipated power for the current configuration, W.
    diss_w: f64,
    /// Torque of the two top dashpots on the wheel for the current configuration, N m
    /// (under [`Integrator::Imex`] the drum's share of the damping, which stays explicit).
    damp_tau_nm: f64,
    /// Power of the changing tail mass for the current configuration (rigid formulation), W.
    mass_change_w: f64,
    /// The scheme the current forces were evaluated for (`explicit` or `imex`: under `auto`
    /// it can change between ticks, and the forces are then evaluated again first).
    scheme: Integrator,
    /// Creep of each rope of a set in its groove: unstretched rope it has passed from
    /// branch 1 to branch 2 beyond its groove's `r_i phi`, m (0 for one rope and for an
    /// identical set, bit for bit). See [`creep_rates`].
    creep_m: [f64; MAX_ROPES],
    /// Each rope's creep factor `kappa_i` of the current configuration: its unstretched
    /// payout rate is `r_i (1 + kappa_i) omega`, -.
    kappa: [f64; MAX_ROPES],
}

/// The radius rope `h` pays out at with creep factor `kappa`: `r_i (1 + kappa)`, its groove
/// radius exactly when `kappa` is 0, m. The wheel feels each rope's pull at it too, so the
/// kinematic constraint does no work (see docs/model.md, "Creep").
#[inline(always)]
fn payout_radius(h: &HeadRope, kappa: f64) -> f64 {
    h.groove_radius_m + h.groove_radius_m * kappa
}

/// Differential creep of a head-rope set (belt creep, Reynolds' theory): on the arc a rope
/// moves with its groove while it keeps the strain it arrived with, and slides (creeps) only
/// near the exit, where its strain changes to the leaving branch's; the unstretched rope a
/// groove delivers is therefore `r_i omega / (1 + eps_in,i)`, `eps_in,i` the strain of rope
/// i where it runs onto the wheel (the shortening branch). The paper's single rope pays out
/// `R omega`; a set keeps that for its mean and adds what differs between its ropes:
/// `kappa_i = (mean eps_in - eps_in,i) / (1 + eps_in,i)`. A rope pulled harder than the set
/// onto the wheel delivers less rope and so sheds load; a larger groove's extra payout is
/// balanced once `eps_in,i - mean = dr_i / R`, the tension difference `EA_i dr_i / R` a
/// groove difference settles at. A set whose strains are equal (one rope, identical ropes)
/// gets `kappa = 0` exactly.
#[inline(always)]
fn creep_rates(strain: &[f64], kappa: &mut [f64; MAX_ROPES]) {
    let k = strain.len();
    let (lo, hi) = strain
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &e| {
            (a.min(e), b.max(e))
        });
    if k < 2 || lo == hi {
        *kappa = [0.0; MAX_ROPES];
        return;
    }
    let mean = tree_sum(strain) / k as f64;
    for (kp, e) in kappa.iter_mut().zip(strain) {
        *kp = (mean - e) / (1.0 + e);
    }
}

impl LumpedModel {
    /// Build for `segments` elements over the shaft depth (the sub-step follows from the
    /// parameters in force each tick, see [`LumpedModel::substeps_for`]).
    pub(crate) fn new(prm: &Params, segments: usize) -> Self {
        let ds = prm.depth_m / segments as f64;
        // A rope of a set can be longer than the branch by its offset and by what its groove
        // pays out beyond the nominal over the whole shaft.
        let spread: f64 = prm
            .head_ropes()
            .iter()
            .map(|h| {
                h.length_offset_m.max(0.0)
                    + (h.groove_radius_m - prm.radius_m).abs() * prm.depth_m / prm.radius_m
            })
            .fold(0.0, f64::max);
        let extra = if spread > 0.0 && spread.is_finite() {
            (spread / ds).ceil().min(segments as f64) as usize + 1
        } else {
            0
        };
        Self {
            ds_m: ds,
            capacity: segments + 3 + extra,
            ropes: prm.head_ropes().len(),
            integrator: Integrator::default(),
            vector: Vector::detect(),
        }
    }

    /// The same chain with `integrator`.
    pub(crate) fn with_integrator(self, integrator: Integrator) -> Self {
        Self { integrator, ..self }
    }

    /// The scheme (never [`Integrator::Auto`]) and its sub-steps per tick for the parameters
    /// in force. An injected stiffness or damping change re-derives both; they never depend
    /// on the state.
    pub(crate) fn scheme_for(
        ds: f64,
        prm: &Params,
        dt_s: f64,
        integrator: Integrator,
    ) -> (Integrator, u32) {
        match integrator {
            Integrator::Auto => {
                let explicit = Self::substeps_for(ds, prm, dt_s, Integrator::Explicit);
                let imex = Self::substeps_for(ds, prm, dt_s, Integrator::Imex);
                if explicit <= AUTO_COST_RATIO.saturating_mul(imex) {
                    (Integrator::Explicit, explicit)
                } else {
                    (Integrator::Imex, imex)
                }
            }
            one => (one, Self::substeps_for(ds, prm, dt_s, one)),
        }
    }

    /// Sub-steps per tick of `integrator` (for `auto`, those of the scheme it chooses).
    pub(crate) fn substeps_for(ds: f64, prm: &Params, dt_s: f64, integrator: Integrator) -> u32 {
        if integrator == Integrator::Auto {
            return Self::scheme_for(ds, prm, dt_s, integrator).1;
        }
        // Stiffest local mode of the chain: 2 c / ds (interior and top element alike).
        let w = 2.0 * prm.wave_speed_m_s() / ds * 1.05;
        // The implicit damping takes no share of the explicit scheme's stability interval.
        let zeta = match integrator {
            Integrator::Explicit | Integrator::Auto => 0.5 * prm.eta_s * w,
            Integrator::Imex => 0.0,
        };
        // Linear stability needs w h < 2; the slack-taut impacts of an undamped rope rattling at
        // the top of the shaft need more margin (n = 400 with w h = 1.2 was measured to drift
        // and blow up), so keep w h <= 0.8.
        let mut h_max = 0.4 * 2.0 / (w * (zeta + (1.0 + zeta * zeta).sqrt()));
        if integrator == Integrator::Imex {
            // The drum coordinate stays explicit, and the top elements' damping pulls on it:
            // rate 2 EA eta / (lambda_min m_drum) with lambda_min = ds / 2. Keep h times it
            // <= 1. Never binding for a wheel at the paper's damping (eta = 5 ms, n = 800:
            // h <= 1.7 ms), but it is while the rope slips, when the drum is the rope on the
            // wheel alone (~56 kg: 46 sub-steps there), and at extreme damping (eta = 1 s: 15).
            let m_drum = prm.wheel_and_rope_inertia_kg_m2() / (prm.radius_m * prm.radius_m);
            let gamma = 2.0 * prm.ea_n * prm.eta_s / (0.5 * ds) / m_drum;
            if gamma.is_finite() && gamma > 0.0 {
                h_max = h_max.min(1.0 / gamma);
            }
        }
        let n = (dt_s / h_max).ceil();
        if n.is_finite() {
            n.clamp(1.0, 1.0e6) as u32
        } else {
            1
        }
    }

    /// The rope's own mass lumped at node `j` of chain `ch` (rope length `l`), kg: half of
    /// each element beside it. The conveyance node (j = 0) carries the conveyance too, once
    /// per branch ([`Self::conveyance_kg`]).
    #[inline(always)]
    fn own_mass(&self, rho: f64, ch: &Chain, j: usize, l: f64) -> f64 {
        let lam = l - (ch.n - 1) as f64 * self.ds_m;
        let above = if j + 1 == ch.n { lam } else { self.ds_m };
        let below = if j == 0 { 0.0 } else { self.ds_m };
        0.5 * rho * (above + below)
    }

    /// Mass of the conveyance node of branch `b`: every rope's own share at node 0 and what
    /// hangs at the branch's end (cabin and tail rope, at the branch's nominal length `lb`), kg.
    #[inline(always)]
    fn conveyance_kg(&self, prm: &Params, b: usize, chains: &[Chain], ls: &[f64], lb: f64) -> f64 {
        let k = chains.len();
        let mut own = [0.0; MAX_ROPES];
        for i in 0..k {
            own[i] = self.own_mass(prm.ropes[i].rho_kg_m, &chains[i], 0, ls[i]);
        }
        tree_sum(&own[..k]) + prm.end_mass_kg(b, lb)
    }

    /// One rope's chain hanging at rest from the wheel with `extra_kg` hung at node 0 besides
    /// its own mass: tensions from the weight below each element, positions from the wheel
    /// down.
    fn hang(&self, prm: &Params, h: &HeadRope, l: f64, extra_kg: f64) -> Chain {
        let full = self.top_index(l);
        let mut ch = Chain {
            n: full + 1,
            y: vec![0.0; self.capacity],
            v: vec![0.0; self.capacity],
            acc: vec![0.0; self.capacity],
            t_el: vec![0.0; self.capacity],
            t_k: vec![0.0; self.capacity],
            cp: vec![0.0; self.capacity],
            dp: vec![0.0; self.capacity],
            acc0_total: 0.0,
            slack: vec![false; self.capacity],
            pull: 0.0,
            pull_damp: 0.0,
        };
        // Weight carried by the element above node j, then positions from the wheel down.
        let mut w = 0.0;
        for j in 0..ch.n {
            let m = self.own_mass(h.rho_kg_m, &ch, j, l);
            w += prm.g_m_s2 * if j == 0 { m + extra_kg } else { m };
            ch.t_el[j] = w;
        }
        let lam = l - full as f64 * self.ds_m;
        let top = ch.n - 1;
        ch.y[top] = lam * (1.0 + ch.t_el[top] / h.ea_n);
        for j in (0..top).rev() {
            ch.y[j] = ch.y[j + 1] + self.ds_m * (1.0 + ch.t_el[j] / h.ea_n);
        }
        ch
    }

    /// Static equilibrium of the discrete chains at rest, drum angle 0. The ropes of a branch
    /// share its conveyance: rope i's end sits at `a_i + b_i S_i` for a share `S_i` of the
    /// conveyance's weight (`a_i` under its own weight alone, `b_i = l_i / EA_i`), so the
    /// shares that put every end at one depth are the compliance-weighted ones corrected by
    /// the ends' differences. Worked in masses, so one rope takes the whole conveyance and a
    /// set of identical ropes takes equal shares, bit for bit.
    fn init_state(&self, prm: &Params) -> LumpedState {
        let k = self.ropes;
        let mut chains = Vec::with_capacity(2 * k);
        for b in 0..2 {
            let m_end = prm.end_mass_kg(b, prm.l0_m[b]);
            let ls: [f64; MAX_ROPES] = std::array::from_fn(|i| prm.rope_length_m(b, i, 0.0));
            let alone: [f64; MAX_ROPES] = std::array::from_fn(|i| {
                if i < k {
                    self.hang(prm, &prm.ropes[i], ls[i], 0.0).y[0]
                } else {
                    0.0
                }
            });
            let compliance: [f64; MAX_ROPES] = std::array::from_fn(|i| ls[i] / prm.ropes[i].ea_n);
            let inv: [f64; MAX_ROPES] = std::array::from_fn(|i| 1.0 / compliance[i]);
            let inv_sum = tree_sum(&inv[..k]);
            let w: [f64; MAX_ROPES] = std::array::from_fn(|i| inv[i] / inv_sum);
            let wa: [f64; MAX_ROPES] = std::array::from_fn(|i| w[i] * alone[i]);
            let mean = tree_sum(&wa[..k]);
            let first = chains.len();
            for i in 0..k {
                let share_kg = m_end * w[i] - (alone[i] - mean) / (compliance[i] * prm.g_m_s2);
                chains.push(self.hang(prm, &prm.ropes[i], ls[i], share_kg));
            }
            // One conveyance: the ends agree to rounding; take the first rope's.
            let y0 = chains[first].y[0];
            for ch in &mut chains[first..] {
                ch.y[0] = y0;
            }
        }
        LumpedState {
            chains,
            drive_work_j: 0.0,
            dissipated_j: 0.0,
            mass_change_j: 0.0,
            friction_work_j: 0.0,
            slack_events: 0,
            overflow: false,
            tau_nm: 0.0,
            diss_w: 0.0,
            damp_tau_nm: 0.0,
            mass_change_w: 0.0,
            // At rest both schemes' forces are the same (no strain rate); the first tick
            // evaluates them again if it chooses imex.
            scheme: Integrator::Explicit,
            creep_m: [0.0; MAX_ROPES],
            kappa: [0.0; MAX_ROPES],
        }
    }

    /// Element tensions, node accelerations and the pull on the wheel for one rope's chain
    /// in one branch (rope length `l`, payout rate `c` at its groove). Interior elements and
    /// nodes go in branch-free passes the compiler vectorises (interior nodes all weigh
    /// `rho ds`); the top node and the top element, whose masses and length change, are done
    /// on their own; node 0, the conveyance every rope of the branch shares, gets its
    /// acceleration from [`Self::conveyance`] once all the branch's ropes are evaluated. The
    /// arithmetic of each value, and the order the dissipation is summed in, are those of a
    /// plain loop over the chain (the golden traces hold it). Returns the dissipated power,
    /// W, and what the chain contributes at the conveyance.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)] // the chain's state, its geometry and the scheme
    fn forces(
        &self,
        prm: &Params,
        h: &HeadRope,
        ch: &mut Chain,
        l: f64,
        c: f64,
        slack_events: &mut u64,
        scheme: Integrator,
    ) -> (f64, AtConveyance) {
        let ea = h.ea_n;
        let eta = prm.eta_s;
        let ds = self.ds_m;
        let g = prm.g_m_s2;
        let n = ch.n;
        let top = n - 1;
        let lam = l - top as f64 * ds;
        // The kicks apply the whole tension (explicit), or its elastic part (the damping is
        // the implicit step's, [`Self::damp`]).
        let imex = scheme == Integrator::Imex;
        let mt = self.own_mass(h.rho_kg_m, ch, top, l);
        // = own_mass of an interior node, 0.5 rho (ds + ds), bit for bit.
        let m_int = 0.5 * h.rho_kg_m * (ds + ds);
        // Variable mass (d(m v)/dt = F): the top node's half of the top element grows and
        // shrinks with lambda (the tail rope's at the conveyance is the branch's).
        let mdot_top = 0.5 * h.rho_kg_m * c;
        let Chain {
            y,
            v,
            acc,
            t_el,
            t_k,
            cp: diss_el,
            slack,
            pull,
            pull_damp,
            ..
        } = ch;
        let (y, v, acc) = (&y[..n], &v[..n], &mut acc[..n]);
        let (t_el, t_k, slack) = (&mut t_el[..n], &mut t_k[..n], &mut slack[..n]);
        let diss_el = &mut diss_el[..n];
        // Interior elements 0..top (between node j and j + 1), branch-free, with their slack
        // bookkeeping (taut exactly when the tension is positive). The dissipation function
        // is only the explicit scheme's booking (imex books what its solve takes).
        let inv_ds = 1.0 / ds;
        let mut new_slack = if imex || eta == 0.0 {
            interior_elements::<false>(y, v, t_el, t_k, diss_el, slack, top, ea, eta, ds, inv_ds)
        } else {
            interior_elements::<true>(y, v, t_el, t_k, diss_el, slack, top, ea, eta, ds, inv_ds)
        };
        // The top element (to the wheel, length lambda).
        let yt = y[top];
        let eps_t = yt / lam - 1.0;
        let rate_t = (v[top] * lam - yt * c) / (lam * lam);
        let te_t = ea * (eps_t + eta * rate_t);
        let taut_t = eps_t > 0.0 && te_t > 0.0;
        if taut_t {
            t_el[top] = te_t;
            t_k[top] = ea * eps_t;
        } else {
            t_el[top] = 0.0;
            t_k[top] = 0.0;
        }
        *pull = if taut_t {
            ea * eps_t * (1.0 + 0.5 * eps_t) + ea * eta * rate_t * (1.0 + eps_t)
        } else {
            0.0
        };
        *pull_damp = if taut_t {
            ea * eta * rate_t * (1.0 + eps_t)
        } else {
            0.0
        };
        new_slack += u64::from(!taut_t && !slack[top]);
        slack[top] = !taut_t;
        *slack_events += new_slack;
        // The dissipation, summed from the cabin up as one loop over the chain would
        // (explicit scheme only: the imex booking does not use it).
        let mut diss = 0.0;
        if eta != 0.0 && !imex {
            for d in diss_el[..top].iter() {
                diss += *d;
            }
            if taut_t {
                diss += ea * eta * rate_t * rate_t * lam;
            }
        }
        let t: &[f64] = if imex { t_k } else { t_el };
        let at = AtConveyance {
            kick_n: t[0],
            total_n: t_el[0],
            mdot_kg_s: if top == 0 { mdot_top } else { 0.0 },
        };
        // Nodes above the conveyance: the interior (branch-free), the top node.
        if top > 0 {
            let w = m_int * g;
            let inv_m = 1.0 / m_int;
            for (a, ts) in acc[1..top].iter_mut().zip(t[..top].windows(2)) {
                *a = (w + ts[0] - ts[1]) * inv_m;
            }
            let f = mt * g + t[top - 1] - t[top] - mdot_top * v[top];
            acc[top] = f / mt;
        }
        (diss, at)
    }

    /// The conveyance node of branch `b` from its ropes' contributions `at` (mass `m_kg`, the
    /// tail's momentum flux at payout rate `c` of the branch): its acceleration under the
    /// kicks' forces and with every force (what the outputs show), written into node 0 of
    /// every chain of the branch.
    #[inline(always)]
    fn conveyance(
        &self,
        prm: &Params,
        chains: &mut [Chain],
        at: &[AtConveyance],
        m_kg: f64,
        c: f64,
    ) {
        let g = prm.g_m_s2;
        let mdot_tail = if prm.tail_flux() {
            0.0 - prm.rho_b_kg_m * c
        } else {
            0.0
        };
        let k = chains.len();
        let (mut mdots, mut kicks, mut totals) =
            ([0.0; MAX_ROPES], [0.0; MAX_ROPES], [0.0; MAX_ROPES]);
        for (i, a) in at.iter().enumerate().take(k) {
            mdots[i] = a.mdot_kg_s;
            kicks[i] = a.kick_n;
            totals[i] = a.total_n;
        }
        let mdot = mdot_tail + tree_sum(&mdots[..k]);
        let kick = tree_sum(&kicks[..k]);
        let total = tree_sum(&totals[..k]);
        let v0 = chains[0].v[0];
        let below0 = 0.0;
        let a0 = (m_kg * g + below0 - kick - mdot * v0) / m_kg;
        // With the damping too (equal to `a0` bit for bit when the two tensions are: always
        // explicit, or imex with eta = 0).
        let a_total = (m_kg * g - total - mdot * v0) / m_kg;
        for ch in chains.iter_mut() {
            ch.acc[0] = a0;
            ch.acc0_total = a_total;
        }
    }

    /// The implicit Kelvin-Voigt damping of one branch over `h` (backward Euler):
    /// `(M + h D) v' = M v + h f`, with `D` the damping of the elements taut at the last
    /// force evaluation (EA eta / ds per interior element, EA eta / lambda for the top one)
    /// and `f` the top elements' pull towards the rope's payout at the wheel (the strain rate
    /// of rope i's top element is `(v_top - y_top c_i / lambda) / lambda`, the drum's part
    /// held). The branch's chains meet at the conveyance node (mass `m_conv`), so the matrix
    /// is a star of tridiagonal arms: each arm is eliminated from the wheel down to node 1
    /// (Thomas' algorithm, in the chain's own scratch: `cp` the multiplier on the node
    /// below, `dp` the reduced right-hand side), the conveyance's row collects every arm's
    /// remainder in a fixed order and is solved, and each arm is substituted back upwards.
    /// Symmetric, diagonally dominant and positive: no pivoting is needed. O(n) per rope.
    ///
    /// Returns the kinetic energy the step took from the chains, J: the damping's whole
    /// effect on them, booked as dissipation exactly (backward Euler's own numerical
    /// damping, 1/2 dv' M dv, included), so the energy balance closes whatever the sub-step
    /// resolves.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)] // the branch's chains, their geometry and the step
    fn damp(
        &self,
        prm: &Params,
        chains: &mut [Chain],
        ls: &[f64],
        cs: &[f64],
        m_conv: f64,
        h: f64,
    ) -> f64 {
        if prm.eta_s == 0.0 {
            return 0.0;
        }
        let ds = self.ds_m;
        let k = chains.len();
        let v0_old = chains[0].v[0];
        let mut kin2_before = m_conv * v0_old * v0_old;
        // The conveyance row's diagonal and right-hand side contributed by each arm.
        let mut diag0 = [0.0f64; MAX_ROPES];
        let mut rhs0 = [0.0f64; MAX_ROPES];
        for (i, ch) in chains.iter_mut().enumerate() {
            let rope = &prm.ropes[i];
            let ke = rope.ea_n * prm.eta_s;
            let (l, c) = (ls[i], cs[i]);
            let top = ch.n - 1;
            let lam = l - top as f64 * ds;
            let kd = |ch: &Chain, j: usize| -> f64 {
                if ch.slack[j] {
                    0.0
                } else if j == top {
                    ke / lam
                } else {
                    ke / ds
                }
            };
            let pay = |ch: &Chain| h * kd(ch, top) * ch.y[top] * c / lam;
            if top == 0 {
                // The conveyance hangs straight from the wheel on this rope.
                diag0[i] = h * kd(ch, 0);
                rhs0[i] = pay(ch);
                continue;
            }
            let mt = self.own_mass(rope.rho_kg_m, ch, top, l);
            let m_int = 0.5 * rope.rho_kg_m * (ds + ds);
            // Row j: -h kd(j-1) v(j-1) + (m + h (kd(j-1) + kd(j))) v(j) - h kd(j) v(j+1) = rhs;
            // after eliminating above: v(j) = dp(j) - cp(j) v(j-1).
            let mut k_above = kd(ch, top);
            let mut cp_above = 0.0;
            let mut dp_above = 0.0;
            for j in (1..=top).rev() {
                let m = if j == top { mt } else { m_int };
                kin2_before += m * ch.v[j] * ch.v[j];
                let k_below = kd(ch, j - 1);
                let mut rhs = m * ch.v[j];
                if j == top {
                    rhs += pay(ch);
                }
                let upper = if j == top { 0.0 } else { -h * k_above };
                let lower = -h * k_below;
                let den = m + h * (k_below + k_above) - upper * cp_above;
                ch.cp[j] = lower / den;
                ch.dp[j] = (rhs - upper * dp_above) / den;
                cp_above = ch.cp[j];
                dp_above = ch.dp[j];
                k_above = k_below;
            }
            // Node 0's share of the bottom element (damping k_above now) and the arm's rest.
            let upper0 = -h * k_above;
            diag0[i] = h * k_above - upper0 * ch.cp[1];
            rhs0[i] = -upper0 * ch.dp[1];
        }
        let v0 = (m_conv * v0_old + tree_sum(&rhs0[..k])) / (m_conv + tree_sum(&diag0[..k]));
        let mut kin2_after = m_conv * v0 * v0;
        for (i, ch) in chains.iter_mut().enumerate() {
            ch.v[0] = v0;
            let top = ch.n - 1;
            if top == 0 {
                continue;
            }
            let rope = &prm.ropes[i];
            let mt = self.own_mass(rope.rho_kg_m, ch, top, ls[i]);
            let m_int = 0.5 * rope.rho_kg_m * (ds + ds);
            for j in 1..=top {
                ch.v[j] = ch.dp[j] - ch.cp[j] * ch.v[j - 1];
                let m = if j == top { mt } else { m_int };
                kin2_after += m * ch.v[j] * ch.v[j];
            }
        }
        0.5 * (kin2_before - kin2_after)
    }

    /// Torque of branch `b` on the wheel (positive raises cabin 1), N m: each rope's pull and
    /// the weight and momentum of the rope its groove lets out, and the tail rope's terms at
    /// the conveyance (the branch's nominal length `lb`).
    #[inline(always)]
    fn wheel_torque(
        &self,
        prm: &Params,
        b: usize,
        chains: &[Chain],
        lb: f64,
        kappa: &[f64; MAX_ROPES],
    ) -> f64 {
        let sig = BRANCH_SIGN[b];
        let r = prm.radius_m;
        let k = chains.len();
        let v0 = chains[0].v[0];
        let y0 = chains[0].y[0];
        let (mut pulls, mut momenta, mut weights) =
            ([0.0; MAX_ROPES], [0.0; MAX_ROPES], [0.0; MAX_ROPES]);
        for (i, ch) in chains.iter().enumerate() {
            let rho_i = payout_radius(&prm.ropes[i], kappa[i]);
            let h = &prm.ropes[i];
            let (vt, yt) = (ch.v[ch.n - 1], ch.y[ch.n - 1]);
            pulls[i] = sig * rho_i * ch.pull;
            momenta[i] = 0.25 * h.rho_kg_m * sig * rho_i * vt * vt;
            weights[i] = 0.5 * h.rho_kg_m * sig * rho_i * prm.g_m_s2 * yt;
        }
        let (pull, momentum, weight) = (
            tree_sum(&pulls[..k]),
            tree_sum(&momenta[..k]),
            tree_sum(&weights[..k]),
        );
        // -dU/dphi and dT/dphi of the phi-dependent masses, see docs/model.md (the rigid tail
        // formulation takes the tail's kinetic energy as independent of phi).
        let tail_kinetic = if prm.tail_flux() {
            0.5 * prm.rho_b_kg_m * sig * r * v0 * v0
        } else {
            0.0
        };
        pull - tail_kinetic + momentum + weight
            - prm.rho_b_kg_m * sig * r * prm.g_m_s2 * (y0 + prm.tail_length_m(lb))
    }

    /// Nominal length of rope `i` in branch `b`: [`Params::rope_length_m`] and the rope's
    /// creep (`creep_m`), m.
    #[inline(always)]
    fn rope_len(
        &self,
        prm: &Params,
        creep_m: &[f64; MAX_ROPES],
        b: usize,
        i: usize,
        phi: f64,
    ) -> f64 {
        prm.rope_length_m(b, i, phi) + BRANCH_SIGN[b] * creep_m[i]
    }

    /// Index of the top node for nominal branch length `l`: the one rule that places the top
    /// element's unstretched length in [0.5, 1.5) ds, k = floor(l / ds - 0.5) (at least 0).
    /// Insert and absorb both follow from this single number, so at a length where the two
    /// interval tests would both hold in floating point (l - k ds rounding across 0.5 ds or
    /// 1.5 ds) remeshing still decides once; testing the two ends separately alternated insert
    /// and absorb forever at such lengths (case 2 with 800 segments, l = 511.5 m).
    #[inline(always)]
    fn top_index(&self, l: f64) -> usize {
        let k = (l / self.ds_m - 0.5).floor();
        if k >= 0.0 {
            // Saturates for absurd lengths; the capacity check below turns that into a fault.
            k.min(usize::MAX as f64 / 2.0) as usize
        } else {
            0 // also NaN: the output check reports the non-finite state
        }
    }

    /// Move nodes between chain and wheel so that the top node index is [`Self::top_index`].
    /// Bounded: at most one insert or absorb per node boundary crossed, never more than the
    /// chain's capacity; a target beyond the capacity sets `overflow` (a numerical fault).
    #[inline(always)]
    fn remesh(&self, ch: &mut Chain, l: f64, c: f64, overflow: &mut bool) {
        let ds = self.ds_m;
        let want = self.top_index(l) + 1;
        if want > ch.y.len() {
            *overflow = true;
            return;
        }
        if want < ch.n {
            ch.n = want; // absorbed by the wheel: their rope is now on the drum
            return;
        }
        while ch.n < want {
            let top = ch.n - 1;
            let lam = l - top as f64 * ds;
            let f = (lam - ds) / lam;
            ch.y[ch.n] = f * ch.y[top];
            ch.v[ch.n] = (1.0 - f) * c + f * ch.v[top];
            ch.slack[ch.n] = ch.slack[top];
            ch.n += 1;
        }
    }

    /// [`Self::step_tick`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_tick_avx2(
        &self,
        cx: &StepCtx<'_>,
        st: &mut LumpedState,
        drum: &mut DrumState,
        input: &Input,
        out: &mut Outputs,
    ) -> Result<(), PlantFault> {
        self.step_tick(cx, st, drum, input, out)
    }

    /// Advance one tick (velocity Verlet with a fixed sub-step).
    #[inline(always)]
    fn step_tick(
        &self,
        cx: &StepCtx<'_>,
        st: &mut LumpedState,
        drum: &mut DrumState,
        input: &Input,
        out: &mut Outputs,
    ) -> Result<(), PlantFault> {
        let (prm, law, t_s, dt_s) = (cx.params, cx.law, cx.t_s, cx.dt_s);
        // A fixed sub-step: choosing it from the state (e.g. finer while slack) breaks the
        // integrator's symplectic structure and was measured to pump energy into a rattling
        // slack rope; see docs/validation.md.
        let (scheme, nsub) = Self::scheme_for(self.ds_m, prm, dt_s, self.integrator);
        if nsub > MAX_SUBSTEPS {
            // Parameters (an injected stiffness, a huge tick) this chain cannot integrate
            // stably within a tick in real time: a numerical fault, not a stalled loop.
            return Err(PlantFault::Numerical);
        }
        if scheme != st.scheme {
            // The kicks apply the forces of the scheme in force (the elastic part under
            // imex, every force under explicit): evaluate them again for the new one.
            st.scheme = scheme;
            self.refresh(prm, st, drum);
        }
        let h = dt_s / nsub as f64;
        let r = prm.radius_m;
        let j_eff = prm.wheel_and_rope_inertia_kg_m2();
        let cap = prm.coulomb_friction_nm + input.brake_torque_nm;
        let bv = prm.viscous_friction_nm_per_rad_s;
        // Velocity Verlet (kick-drift-kick): synchronous velocities, so the sub-step may change
        // between ticks without pumping energy; one force evaluation per sub-step.
        let hh = 0.5 * h;
        for sub in 0..nsub {
            let ts = t_s + sub as f64 * h;
            let (motor0, dry0, diss0, mc0, dtau0) = (
                drum.motor_nm,
                drum.dry_nm,
                st.diss_w,
                st.mass_change_w,
                st.damp_tau_nm,
            );
            let mut damp_loss_j = 0.0;
            match input.drive {
                Drive::Prescribed => drum.speed_rad_s = law.at(ts + 0.5 * h).v_m_s / r,
                Drive::Torque { .. } => {
                    if !drum.stuck {
                        drum.kick(0.5 * h, cap);
                    }
                }
            }
            let w_half = drum.speed_rad_s;
            let k = self.ropes;
            if k > 1 {
                // Each rope's creep over the sub-step, from the strains it runs onto the
                // wheel with at its start (the shortening branch's top elements).
                let entering = if w_half >= 0.0 { 0 } else { 1 };
                let mut strain = [0.0; MAX_ROPES];
                for (i, e) in strain.iter_mut().enumerate().take(k) {
                    let ch = &st.chains[entering * k + i];
                    let top = ch.n - 1;
                    let l = self.rope_len(prm, &st.creep_m, entering, i, drum.angle_rad);
                    *e = (ch.y[top] / (l - top as f64 * self.ds_m) - 1.0).max(0.0);
                }
                creep_rates(&strain[..k], &mut st.kappa);
                for i in 0..k {
                    st.creep_m[i] += h * prm.ropes[i].groove_radius_m * st.kappa[i] * w_half;
                }
            }
            match input.drive {
                Drive::Prescribed => drum.angle_rad = law.at(ts + h).s_m / r,
                Drive::Torque { .. } => drum.angle_rad += h * w_half,
            }
            for b in 0..2 {
                let side = &mut st.chains[b * k..(b + 1) * k];
                let mut ls = [0.0; MAX_ROPES];
                let mut cs = [0.0; MAX_ROPES];
                for (i, ch) in side.iter_mut().enumerate() {
                    let n = ch.n;
                    let (y, v, a) = (&mut ch.y[..n], &mut ch.v[..n], &ch.acc[..n]);
                    // One pass: the previous sub-step's closing half kick (its forces are the
                    // ones in `acc`) and this one's opening half kick as one full kick, the
                    // drift.
                    let kick = if sub == 0 { hh } else { h };
                    for ((y, v), a) in y.iter_mut().zip(v.iter_mut()).zip(a) {
                        *v += kick * a;
                        *y += h * *v;
                    }
                    ls[i] = self.rope_len(prm, &st.creep_m, b, i, drum.angle_rad);
                    cs[i] = BRANCH_SIGN[b] * payout_radius(&prm.ropes[i], st.kappa[i]) * w_half;
                    self.remesh(ch, ls[i], cs[i], &mut st.overflow);
                }
                if scheme == Integrator::Imex {
                    let lb = prm.branch_length_m(b, drum.angle_rad);
                    let m_conv = self.conveyance_kg(prm, b, side, &ls, lb);
                    damp_loss_j += self.damp(prm, side, &ls[..k], &cs[..k], m_conv, h);
                }
            }
            self.refresh(prm, st, drum);
            // Drum acceleration in the new configuration.
            match input.drive {
                Drive::Prescribed => {
                    let k = law.at(ts + h);
                    let w_end = k.v_m_s / r;
                    drum.accel_rad_s2 = k.a_m_s2 / r;
                    drum.dry_nm = if w_end != 0.0 {
                        -prm.coulomb_friction_nm * w_end.signum()
                    } else {
                        0.0
                    };
                    drum.motor_nm =
                        j_eff * drum.accel_rad_s2 - st.tau_nm + bv * w_end - drum.dry_nm;
                    drum.stuck = false;
                }
                Drive::Torque { torque_nm } => {
                    drum.motor_nm = torque_nm;
                    drum.resolve(torque_nm - bv * w_half + st.tau_nm, cap, j_eff);
                }
            }
            st.drive_work_j += 0.5 * (motor0 + drum.motor_nm) * w_half * h;
            st.friction_work_j += (bv * w_half * w_half - 0.5 * (dry0 + drum.dry_nm) * w_half) * h;
            st.dissipated_j += match scheme {
                Integrator::Explicit | Integrator::Auto => 0.5 * (diss0 + st.diss_w) * h,
                // What the implicit step took from the chain, less the work the top dashpots
                // did on the drum (explicit: the drum's own quadrature, its mid-step speed).
                Integrator::Imex => damp_loss_j - 0.5 * (dtau0 + st.damp_tau_nm) * w_half * h,
            };
            st.mass_change_j += 0.5 * (mc0 + st.mass_change_w) * h;
            match input.drive {
                Drive::Prescribed => drum.speed_rad_s = law.at(ts + h).v_m_s / r,
                Drive::Torque { .. } => {
                    if !drum.stuck {
                        drum.kick(0.5 * h, cap);
                    }
                }
            }
        }
        // The last sub-step's closing half kick: synchronous velocities for the outputs.
        for ch in st.chains.iter_mut() {
            let n = ch.n;
            for (v, a) in ch.v[..n].iter_mut().zip(&ch.acc[..n]) {
                *v += hh * a;
            }
        }
        if st.overflow {
            return Err(PlantFault::Numerical);
        }
        self.fill_outputs(prm, st, drum, t_s + dt_s, out);
        out.substeps = nsub;
        Ok(())
    }

    /// Outputs of the current state.
    #[inline(always)]
    fn fill_outputs(
        &self,
        prm: &Params,
        st: &LumpedState,
        drum: &DrumState,
        t_s: f64,
        out: &mut Outputs,
    ) {
        let r = prm.radius_m;
        let g = prm.g_m_s2;
        let k = self.ropes;
        out.t_s = t_s;
        drum.write_outputs(out);
        let mut kin =
            0.5 * prm.wheel_and_rope_inertia_kg_m2() * drum.speed_rad_s * drum.speed_rad_s;
        let mut el = 0.0;
        let mut gr = 0.0;
        let mut slack_now: u32 = 0;
        for b in 0..2 {
            let side = &st.chains[b * k..(b + 1) * k];
            let lb = prm.branch_length_m(b, drum.angle_rad);
            let cb = BRANCH_SIGN[b] * r * drum.speed_rad_s;
            let mut ls = [0.0; MAX_ROPES];
            for (i, l) in ls.iter_mut().enumerate().take(k) {
                *l = self.rope_len(prm, &st.creep_m, b, i, drum.angle_rad);
            }
            // The conveyance once, then each rope's top node, interior and top element; the
            // interior nodes (all of mass m_int) and elements (rest length ds) in one pass.
            let (v0, y0) = (side[0].v[0], side[0].y[0]);
            let m0 = self.conveyance_kg(prm, b, side, &ls, lb);
            kin += 0.5 * m0 * v0 * v0;
            gr -= m0 * g * y0;
            let mut t_drum = [0.0; MAX_ROPES];
            let mut t_cabin = [0.0; MAX_ROPES];
            for (i, ch) in side.iter().enumerate() {
                let h = &prm.ropes[i];
                let l = ls[i];
                let top = ch.n - 1;
                let lam = l - top as f64 * self.ds_m;
                let n = ch.n;
                if top > 0 {
                    let mt = self.own_mass(h.rho_kg_m, ch, top, l);
                    kin += 0.5 * mt * ch.v[top] * ch.v[top];
                    gr -= mt * g * ch.y[top];
                    let m_int = 0.5 * h.rho_kg_m * (self.ds_m + self.ds_m);
                    let sums = interior_energy(&ch.y[..n], &ch.v[..n], top, 1.0 / self.ds_m);
                    kin += 0.5 * m_int * sums.v2;
                    gr -= m_int * g * sums.y;
                    el += 0.5 * h.ea_n * self.ds_m * sums.eps2;
                }
                let eps_t = ch.y[top] / lam - 1.0;
                if eps_t > 0.0 {
                    el += 0.5 * h.ea_n * eps_t * eps_t * lam;
                }
                let slack_here = ch.slack[..n].iter().filter(|s| **s).count();
                slack_now = slack_now.saturating_add(u32::try_from(slack_here).unwrap_or(u32::MAX));
                t_drum[i] = ch.t_el[top];
                t_cabin[i] = ch.t_el[0];
                out.rope_tension_n[b][i] = [ch.t_el[top], ch.t_el[0]];
            }
            let lt = prm.tail_length_m(lb);
            gr -= 0.5 * prm.rho_b_kg_m * g * lt * lt;
            out.branch[b].length_m = lb;
            out.branch[b].elongation_m = y0 - lb;
            out.branch[b].elongation_rate_m_s = v0 - cb;
            out.branch[b].tension_drum_n = tree_sum(&t_drum[..k]);
            out.branch[b].tension_cabin_n = tree_sum(&t_cabin[..k]);
            out.cabin[b].depth_m = y0;
            out.cabin[b].velocity_m_s = v0;
            out.cabin[b].acceleration_m_s2 = side[0].acc0_total;
        }
        out.energy.kinetic_j = kin;
        out.energy.elastic_j = el;
        out.energy.gravitational_j = gr;
        out.energy.drive_work_j = st.drive_work_j;
        out.energy.dissipated_j = st.dissipated_j;
        out.energy.mass_change_work_j = st.mass_change_j;
        out.energy.friction_work_j = st.friction_work_j;
        out.slack_events = st.slack_events;
        out.slack_elements = slack_now;
        for i in 0..k {
            out.rope_creep_m[i] = st.creep_m[i];
            out.rope_creep_speed_m_s[i] =
                prm.ropes[i].groove_radius_m * st.kappa[i] * drum.speed_rad_s;
        }
    }

    /// Element tensions, node accelerations, wheel torque and dissipation of the current
    /// configuration (after every sub-step, so outputs and the next sub-step see fresh forces).
    #[inline(always)]
    fn refresh(&self, prm: &Params, st: &mut LumpedState, drum: &DrumState) {
        let r = prm.radius_m;
        let k = self.ropes;
        let mut tau = 0.0;
        let mut diss = 0.0;
        let mut mass_change = 0.0;
        let mut damp_tau = 0.0;
        for b in 0..2 {
            let lb = prm.branch_length_m(b, drum.angle_rad);
            let cb = BRANCH_SIGN[b] * r * drum.speed_rad_s;
            let side = &mut st.chains[b * k..(b + 1) * k];
            let mut ls = [0.0; MAX_ROPES];
            let mut at = [AtConveyance::default(); MAX_ROPES];
            let mut d = [0.0; MAX_ROPES];
            let mut pd = [0.0; MAX_ROPES];
            for (i, ch) in side.iter_mut().enumerate() {
                let h = &prm.ropes[i];
                let rho_i = payout_radius(h, st.kappa[i]);
                ls[i] = self.rope_len(prm, &st.creep_m, b, i, drum.angle_rad);
                let c = BRANCH_SIGN[b] * rho_i * drum.speed_rad_s;
                (d[i], at[i]) = self.forces(prm, h, ch, ls[i], c, &mut st.slack_events, st.scheme);
                pd[i] = BRANCH_SIGN[b] * rho_i * ch.pull_damp;
            }
            let m0 = self.conveyance_kg(prm, b, side, &ls, lb);
            self.conveyance(prm, side, &at[..k], m0, cb);
            diss += tree_sum(&d[..k]);
            tau += self.wheel_torque(prm, b, side, lb, &st.kappa);
            damp_tau += tree_sum(&pd[..k]);
            if !prm.tail_flux() {
                // 1/2 dM/dt V^2 with dM/dt = -rho_b c (the tail shortens as the branch grows).
                let v0 = side[0].v[0];
                mass_change -= 0.5 * prm.rho_b_kg_m * cb * v0 * v0;
            }
        }
        st.tau_nm = tau;
        st.diss_w = diss;
        st.damp_tau_nm = damp_tau;
        st.mass_change_w = mass_change;
    }
}

impl RopeModel for LumpedModel {
    type State = LumpedState;

    fn init(
        &self,
        prm: &Params,
        _law: &MotionLaw,
        drum: &mut DrumState,
        out: &mut Outputs,
    ) -> LumpedState {
        let mut st = self.init_state(prm);
        self.refresh(prm, &mut st, drum);
        self.fill_outputs(prm, &st, drum, 0.0, out);
        st
    }

    fn step(
        &self,
        cx: &StepCtx<'_>,
        st: &mut LumpedState,
        drum: &mut DrumState,
        input: &Input,
        out: &mut Outputs,
    ) -> Result<(), PlantFault> {
        match self.vector {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Vector::Avx2` is only chosen where the CPU was detected to run AVX2.
            Vector::Avx2 => unsafe { self.step_tick_avx2(cx, st, drum, input, out) },
            _ => self.step_tick(cx, st, drum, input, out),
        }
    }

    /// The chain's nodes carry their own momentum: only the wheel and the rope arc on it move
    /// with the drum coordinate.
    fn kinetic_at(&self, prm: &Params, _st: &LumpedState, _drum: &DrumState, omega: f64) -> f64 {
        0.5 * prm.wheel_and_rope_inertia_kg_m2() * omega * omega
    }

    /// Velocity Verlet carries the drum's acceleration over to the next half-kick: recompute
    /// it for the inertia and torque it will be integrated with.
    fn retarget(&self, prm: &Params, st: &mut LumpedState, drum: &mut DrumState, torque_nm: f64) {
        if drum.stuck {
            return;
        }
        let j = prm.wheel_and_rope_inertia_kg_m2();
        drum.motor_nm = torque_nm;
        drum.dry_nm = 0.0;
        drum.accel_rad_s2 =
            (torque_nm - prm.viscous_friction_nm_per_rad_s * drum.speed_rad_s + st.tau_nm) / j;
    }
}

/// Tensions of the interior elements `0..top` of a chain (element j between nodes j and
/// j + 1, rest length `ds`), their elastic parts, with `DISS` their dissipation, and the
/// slack flags; returns the number of elements that went slack. One pass the compiler
/// vectorises: every index is checked once, up front.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn interior_elements<const DISS: bool>(
    y: &[f64],
    v: &[f64],
    t_el: &mut [f64],
    t_k: &mut [f64],
    diss_el: &mut [f64],
    slack: &mut [bool],
    top: usize,
    ea: f64,
    eta: f64,
    ds: f64,
    inv_ds: f64,
) -> u64 {
    let (y, v) = (&y[..top + 1], &v[..top + 1]);
    let (t_el, t_k, diss_el, slack) = (
        &mut t_el[..top],
        &mut t_k[..top],
        &mut diss_el[..top],
        &mut slack[..top],
    );
    let mut new_slack = 0u64;
    for j in 0..top {
        let eps = (y[j] - y[j + 1]) * inv_ds - 1.0;
        let rate = (v[j] - v[j + 1]) * inv_ds;
        let te = ea * (eps + eta * rate);
        let taut = eps > 0.0 && te > 0.0;
        t_el[j] = if taut { te } else { 0.0 };
        t_k[j] = if taut { ea * eps } else { 0.0 };
        if DISS {
            diss_el[j] = if taut {
                ea * eta * rate * rate * ds
            } else {
                0.0
            };
        }
        new_slack += u64::from(!taut & !slack[j]);
        slack[j] = !taut;
    }
    new_slack
}

/// Sums over a chain's interior for its energies: `v^2` and `y` of nodes `1..top`, and the
/// squared strain of the taut interior elements `0..top`.
struct InteriorSums {
    v2: f64,
    y: f64,
    eps2: f64,
}

/// [`InteriorSums`] in four interleaved partial sums each (a fixed order, so the result is
/// the same on every run, and one the compiler vectorises).
fn interior_energy(y: &[f64], v: &[f64], top: usize, inv_ds: f64) -> InteriorSums {
    let (y, v) = (&y[..top + 1], &v[..top + 1]);
    InteriorSums {
        v2: sum4(&v[1..top], |x| x * x),
        y: sum4(&y[1..top], |x| x),
        eps2: strain_sq4(&y[..top], &y[1..], inv_ds),
    }
}

/// Sum of `f(x)` over `xs` in four interleaved partial sums, then the remainder.
#[inline(always)]
fn sum4(xs: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut a = [0.0f64; 4];
    let mut chunks = xs.chunks_exact(4);
    for c in &mut chunks {
        for k in 0..4 {
            a[k] += f(c[k]);
        }
    }
    let mut s = (a[0] + a[1]) + (a[2] + a[3]);
    for x in chunks.remainder() {
        s += f(*x);
    }
    s
}

/// Sum of the squared positive strains `(lo - hi) / ds - 1` of consecutive node pairs.
#[inline(always)]
fn strain_sq4(lo: &[f64], hi: &[f64], inv_ds: f64) -> f64 {
    let sq = |a: f64, b: f64| {
        let eps = (a - b) * inv_ds - 1.0;
        if eps > 0.0 {
            eps * eps
        } else {
            0.0
        }
    };
    let n = lo.len().min(hi.len());
    let (lo, hi) = (&lo[..n], &hi[..n]);
    let mut acc = [0.0f64; 4];
    let mut a = lo.chunks_exact(4);
    let mut b = hi.chunks_exact(4);
    for (ca, cb) in (&mut a).zip(&mut b) {
        for k in 0..4 {
            acc[k] += sq(ca[k], cb[k]);
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in a.remainder().iter().zip(b.remainder()) {
        s += sq(*x, *y);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::Vector;
    use crate::plant::rope::Rope;
    use crate::plant::{step, Data, Input, Model};

    fn model(name: &str, vector: Vector) -> Model {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config")
            .join(name);
        let cfg = crate::config::Config::load(&path).expect("a shipped config");
        let mut m = crate::model::build(&cfg);
        match &mut m.rope {
            Rope::Lumped(l) => l.vector = vector,
            _ => panic!("{name} is not a lumped shaft"),
        }
        m
    }

    /// Both instruction sets give the same trace bit for bit, tick by tick: the undamped
    /// trip that rattles slack at its end (case 1) and a damped one (the implicit solve),
    /// prescribed and then under a constant torque. Only meaningful where the CPU runs AVX2;
    /// elsewhere the two models are the same and the test says so.
    #[test]
    fn the_avx2_and_baseline_steps_give_the_same_trace_bit_for_bit() {
        if Vector::detect() != Vector::Avx2 {
            eprintln!("this CPU has no AVX2: both paths are the baseline here");
        }
        for name in ["paper-case1.toml", "paper-case2-damped-5ms.toml"] {
            let (a, b) = (model(name, Vector::detect()), model(name, Vector::Baseline));
            let (mut da, mut db) = (Data::new(&a), Data::new(&b));
            let ticks = ((a.motion.end_time_s() + 2.0) / a.dt_s) as usize;
            let mut slack = 0;
            for k in 0..ticks + 5000 {
                let input = if k < ticks {
                    Input::prescribed()
                } else {
                    Input::torque(0.5 * da.out.drive_torque_nm)
                };
                let ra = step(&a, &mut da, &input);
                let rb = step(&b, &mut db, &input);
                assert_eq!(ra.is_ok(), rb.is_ok(), "{name}: tick {k}");
                assert!(da.out == db.out, "{name}: the traces part at tick {k}");
                slack = da.out.slack_events;
            }
            if name == "paper-case1.toml" {
                assert!(slack > 100, "case 1 rattles slack ({slack} events)");
            }
        }
    }
    /// `auto` switching scheme mid-run, as an injected damping fault makes it: eta x 1000
    /// (1 ms -> 1 s) takes it from explicit (2 sub-steps) to imex (15), and back; the run
    /// stays unfaulted and its energy balance closes across both switches to 1e-4. (It does
    /// not tell the forces' re-evaluation at a switch from its absence: at one sub-step that
    /// differs by less than the balance can see.)
    #[test]
    fn auto_switches_scheme_when_the_damping_changes_and_the_balance_still_closes() {
        let m = model("paper-case2-damped.toml", Vector::detect());
        let mut d = Data::rope_at_rest(&m);
        let e0 = d.initial_mechanical_j;
        let mut heavy = m.params;
        heavy.eta_s *= 1000.0;
        let mut seen = Vec::new();
        let mut worst: f64 = 0.0;
        for k in 0..30_000 {
            let prm = if (10_000..20_000).contains(&k) {
                &heavy
            } else {
                &m.params
            };
            crate::plant::rope::step(&m, prm, &mut d, &Input::prescribed())
                .expect("every tick steps");
            if seen.last() != Some(&d.out.substeps) {
                seen.push(d.out.substeps);
            }
            let e = &d.out.energy;
            let scale = e.kinetic_j + e.drive_work_j.abs() + e.dissipated_j;
            worst = worst.max(e.residual_j(e0).abs() / scale.max(1e3));
        }
        assert_eq!(seen, vec![2, 15, 2], "explicit, imex, explicit again");
        assert!(worst < 1e-4, "energy residual {worst} of the energy moved");
    }
}
