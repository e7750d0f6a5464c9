//! The plant's physical parameters in SI units: built once from the configuration by
//! [`crate::model`] (the plant never reads the TOML schema), copied into the live set an
//! injected fault may change.

/// Index of a hoisting-rope branch: 0 = branch 1 (cabin 1, the loaded one), 1 = branch 2.
pub(crate) type Branch = usize;

/// Direction of each branch's length change per unit of drum surface travel:
/// positive drum angle raises cabin 1, so l1 = l1_0 - R phi and l2 = l2_0 + R phi.
pub(crate) const BRANCH_SIGN: [f64; 2] = [-1.0, 1.0];

/// How the changing tail-rope mass below a cabin enters the cabin's equation of motion (see
/// `docs/model.md`, "The tail rope").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum TailFormulation {
    /// Lagrange's equations with the tail length a function of the drum angle: d(M V)/dt = F
    /// on the cabin, and the tail's kinetic energy varies with the drum angle (a torque on the
    /// wheel). The energy balance closes with no source term.
    MomentumFlux,
    /// The paper's eq. 7 read as a mass moving rigidly with its cabin: M dV/dt = F, no torque
    /// from the tail's kinetic energy. The changing mass does work 1/2 dM/dt V^2 on the system,
    /// booked as [`super::Energy::mass_change_work_j`].
    Rigid,
}

impl TailFormulation {
    /// Name as in the config (`tail_rope.formulation`).
    pub(crate) fn name(self) -> &'static str {
        match self {
            TailFormulation::MomentumFlux => "momentum-flux",
            TailFormulation::Rigid => "rigid",
        }
    }
}

/// Most head ropes a side may have (`hoist_rope.ropes_per_side`).
pub const MAX_ROPES: usize = 8;

/// One head rope of the set: what makes it differ from its neighbours. Every rope of a set
/// runs over the one wheel and carries both conveyances (branch 1 on one side of the wheel,
/// branch 2 on the other).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeadRope {
    /// Axial stiffness EA of this rope, N.
    pub ea_n: f64,
    /// Mass per length of this rope, kg/m.
    pub rho_kg_m: f64,
    /// Radius of its groove on the wheel (the drum's rope radius plus the groove's
    /// difference: tread wear), m.
    pub groove_radius_m: f64,
    /// Rope of it lying on the wheel (wrap x groove radius), m.
    pub(crate) on_wheel_m: f64,
    /// Unstretched length beyond the set's nominal, in each branch (a stretched rope), m.
    pub length_offset_m: f64,
}

/// Everything physical the plant needs. `Copy` (plain numbers): the hoist layer keeps a live
/// copy that injected faults change, and derives the rope-side set from it while the rope slips.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Gravitational acceleration, m/s^2.
    pub g_m_s2: f64,
    /// Rope radius on the wheel, m.
    pub radius_m: f64,
    /// Moment of inertia of the wheel alone, kg m^2.
    pub(crate) wheel_inertia_kg_m2: f64,
    /// Rope length lying on the wheel (wrap * R), m.
    pub(crate) rope_on_wheel_m: f64,
    /// Coulomb friction torque, N m.
    pub(crate) coulomb_friction_nm: f64,
    /// Viscous friction, N m per rad/s.
    pub(crate) viscous_friction_nm_per_rad_s: f64,
    /// Hoisting rope mass per length, kg/m.
    pub rho_c_kg_m: f64,
    /// Axial stiffness EA, N.
    pub ea_n: f64,
    /// Kelvin-Voigt retardation time, s.
    pub(crate) eta_s: f64,
    /// Breaking strength, N.
    pub(crate) breaking_strength_n: f64,
    /// Tail rope mass per length, kg/m.
    pub rho_b_kg_m: f64,
    /// Mass of cabin 1 and cabin 2 including payload, kg.
    pub cabin_mass_kg: [f64; 2],
    /// Tail-loop depth H, m: l1 + l2 = H, tail below branch i is H - l_i.
    pub depth_m: f64,
    /// Shortest allowed branch, m.
    pub(crate) min_branch_m: f64,
    /// Nominal branch lengths at the start, m.
    pub l0_m: [f64; 2],
    /// Tail-rope formulation.
    pub(crate) tail: TailFormulation,
    /// Head ropes per side, 1..=[`MAX_ROPES`]: a set of them shares the wheel and the two
    /// conveyances. One rope is today's equivalent rope; `ea_n` and `rho_c_kg_m` are always
    /// the set's sums (what a model with one equivalent rope per side uses).
    pub rope_count: usize,
    /// The ropes, `rope_count` of them in use.
    pub ropes: [HeadRope; MAX_ROPES],
    /// Inertia of the ropes lying on the wheel, each at its groove radius, kg m^2 (built once:
    /// [`Self::arcs_inertia_kg_m2`]; no fault changes a rope's mass or groove).
    pub(crate) ropes_on_wheel_kg_m2: f64,
}

impl Params {
    /// Nominal branch length for a drum angle, m.
    #[inline]
    pub(crate) fn branch_length_m(&self, b: Branch, phi_rad: f64) -> f64 {
        self.l0_m[b] + BRANCH_SIGN[b] * self.radius_m * phi_rad
    }

    /// Tail rope length hanging below the cabin of a branch of nominal length `l`, m.
    #[inline]
    pub(crate) fn tail_length_m(&self, l: f64) -> f64 {
        self.depth_m - l
    }

    /// Mass hanging at the end of branch `b` (cabin + its tail rope side), kg.
    #[inline]
    pub fn end_mass_kg(&self, b: Branch, l: f64) -> f64 {
        self.cabin_mass_kg[b] + self.rho_b_kg_m * self.tail_length_m(l)
    }

    /// Wheel inertia plus the ropes lying on the wheel, kg m^2 (each rope at its own groove
    /// radius; for one rope `rho_c l_wrap R^2`).
    pub fn wheel_and_rope_inertia_kg_m2(&self) -> f64 {
        self.wheel_inertia_kg_m2 + self.ropes_on_wheel_kg_m2
    }

    /// The ropes' arcs on the wheel as inertia, kg m^2 (what [`Self::ropes_on_wheel_kg_m2`]
    /// caches).
    pub(crate) fn arcs_inertia_kg_m2(&self) -> f64 {
        let mut on = [0.0; MAX_ROPES];
        let k = self.rope_count.clamp(1, MAX_ROPES);
        for (o, h) in on.iter_mut().zip(&self.ropes[..k]) {
            *o = h.rho_kg_m * h.on_wheel_m * h.groove_radius_m.powi(2);
        }
        tree_sum(&on[..k])
    }

    /// The ropes of the set in use.
    #[inline]
    pub(crate) fn head_ropes(&self) -> &[HeadRope] {
        &self.ropes[..self.rope_count.clamp(1, MAX_ROPES)]
    }

    /// Nominal (unstretched) length of rope `i` in branch `b` for a drum angle: the branch's
    /// nominal length, the rope's length offset, and the rope its own groove pays out, m.
    #[inline]
    pub(crate) fn rope_length_m(&self, b: Branch, i: usize, phi_rad: f64) -> f64 {
        let h = &self.ropes[i];
        self.l0_m[b] + h.length_offset_m + BRANCH_SIGN[b] * h.groove_radius_m * phi_rad
    }

    /// Scale rope `i`'s axial stiffness by `factor` from `base` (a rope that lost strands);
    /// the set's sum follows. A rope the set does not have changes nothing (the loaders
    /// refuse one: `scenario::file::check_payload`).
    pub(crate) fn scale_rope_stiffness_from(&mut self, base: &Params, i: usize, factor: f64) {
        if i >= self.head_ropes().len() {
            return;
        }
        self.ropes[i].ea_n = base.ropes[i].ea_n * factor;
        let mut ea = [0.0; MAX_ROPES];
        let k = self.head_ropes().len();
        for (e, r) in ea.iter_mut().zip(&self.ropes[..k]) {
            *e = r.ea_n;
        }
        self.ea_n = tree_sum(&ea[..k]);
    }

    /// How the ropes of a set share the conveyance of branch `b` at rest (drum at angle 0),
    /// N: the load each rope takes at the conveyance, closed form for continuous ropes
    /// hanging from the wheel. Rope i reaches down to `a_i + S_i l_i / EA_i` with
    /// `a_i = l_i + rho_i g l_i^2 / (2 EA_i)` under its own weight and the share `S_i`; every
    /// rope ends at the one conveyance and the shares carry its weight `M g`, so
    /// `S_i = k_i (Y - a_i)` with `k_i = EA_i / l_i` and `Y = (M g + sum k_i a_i) / sum k_i`.
    /// A share <= 0 is a rope that would hang slack. Unused entries are 0.
    pub fn static_rope_loads_n(&self, b: Branch) -> [f64; MAX_ROPES] {
        let g = self.g_m_s2;
        let mut out = [0.0; MAX_ROPES];
        let n = self.head_ropes().len();
        let l = |i: usize| self.l0_m[b] + self.ropes[i].length_offset_m;
        let k: [f64; MAX_ROPES] = std::array::from_fn(|i| self.ropes[i].ea_n / l(i));
        let a: [f64; MAX_ROPES] = std::array::from_fn(|i| {
            let h = &self.ropes[i];
            l(i) + 0.5 * h.rho_kg_m * g * l(i) * l(i) / h.ea_n
        });
        let ka: [f64; MAX_ROPES] = std::array::from_fn(|i| k[i] * a[i]);
        let y = (self.end_mass_kg(b, self.l0_m[b]) * g + tree_sum(&ka[..n])) / tree_sum(&k[..n]);
        for (i, o) in out.iter_mut().enumerate().take(n) {
            *o = k[i] * (y - a[i]);
        }
        out
    }

    /// Scale every rope's axial stiffness (and the set's sum) by `factor` from `base`.
    pub(crate) fn scale_stiffness_from(&mut self, base: &Params, factor: f64) {
        self.ea_n = base.ea_n * factor;
        for (r, b) in self.ropes.iter_mut().zip(base.ropes.iter()) {
            r.ea_n = b.ea_n * factor;
        }
    }

    /// Static tension at the wheel of branch `b` with nominal length `l`, N.
    pub fn static_tension_drum_n(&self, b: Branch, l: f64) -> f64 {
        self.g_m_s2 * (self.end_mass_kg(b, l) + self.rho_c_kg_m * l)
    }

    /// Closed-form static elongation of a branch (paper, Fig. 3): (P L + q L^2 / 2) / EA, m.
    pub fn static_elongation_m(&self, b: Branch, l: f64) -> f64 {
        let p = self.g_m_s2 * self.end_mass_kg(b, l);
        let q = self.g_m_s2 * self.rho_c_kg_m;
        (p * l + 0.5 * q * l * l) / self.ea_n
    }

    /// Whether the changing tail mass carries its momentum (the momentum-flux formulation).
    #[inline]
    pub(crate) fn tail_flux(&self) -> bool {
        self.tail == TailFormulation::MomentumFlux
    }

    /// Quasi-static elongation of branch `b`: the stretch it would have moving rigidly with
    /// the wheel at nominal length `l`, branch acceleration `a_m_s2` and length rate `c_m_s`
    /// (both positive as the cabin moves down), m. The cabin-end tension is
    /// `M (g - a)` plus, in the momentum-flux formulation, the tail's momentum flux
    /// `rho_b c^2`; the rope adds `rho_c (g - a)` per metre above it:
    /// `(T_cabin l + rho_c (g - a) l^2 / 2) / EA`. At rest it is [`Self::static_elongation_m`].
    pub(crate) fn quasi_static_elongation_m(
        &self,
        b: Branch,
        l: f64,
        a_m_s2: f64,
        c_m_s: f64,
    ) -> f64 {
        let g_eff = self.g_m_s2 - a_m_s2;
        let flux = if self.tail_flux() {
            self.rho_b_kg_m * c_m_s * c_m_s
        } else {
            0.0
        };
        let t_cabin = self.end_mass_kg(b, l) * g_eff + flux;
        (t_cabin * l + 0.5 * self.rho_c_kg_m * g_eff * l * l) / self.ea_n
    }

    /// Longitudinal wave speed sqrt(EA / rho), m/s (the fastest rope's of a set).
    pub fn wave_speed_m_s(&self) -> f64 {
        self.head_ropes()
            .iter()
            .map(|h| (h.ea_n / h.rho_kg_m).sqrt())
            .fold(0.0, f64::max)
    }

    /// Static drive torque that holds the drum at rest with branch 1 of nominal length `l1`, N m
    /// (positive = raising cabin 1).
    pub fn static_holding_torque_nm(&self, l1: f64) -> f64 {
        let l2 = self.depth_m - l1;
        self.radius_m * (self.static_tension_drum_n(0, l1) - self.static_tension_drum_n(1, l2))
    }

    /// These parameters without the wheel: its inertia, bearing friction and viscous friction
    /// belong to the wheel body while the rope slips on it, so the rope model is stepped
    /// with them removed.
    pub(crate) fn rope_side(&self) -> Self {
        Self {
            wheel_inertia_kg_m2: 0.0,
            coulomb_friction_nm: 0.0,
            viscous_friction_nm_per_rad_s: 0.0,
            ..*self
        }
    }
}

/// Sum of `xs` in a fixed binary tree (halves, recursively: the first half has `len / 2`
/// values): one value is itself, four equal values sum to four times one exactly, so a set of
/// identical ropes adds up to the single rope bit for bit; deterministic for any length. Up to
/// [`MAX_ROPES`] values the tree is written out (the plant sums over ropes in every sub-step).
#[inline(always)]
pub(crate) fn tree_sum(xs: &[f64]) -> f64 {
    match *xs {
        [] => 0.0,
        [a] => a,
        [a, b] => a + b,
        [a, b, c] => a + (b + c),
        [a, b, c, d] => (a + b) + (c + d),
        [a, b, c, d, e] => (a + b) + (c + (d + e)),
        [a, b, c, d, e, f] => (a + (b + c)) + (d + (e + f)),
        [a, b, c, d, e, f, g] => (a + (b + c)) + ((d + e) + (f + g)),
        [a, b, c, d, e, f, g, h] => ((a + b) + (c + d)) + ((e + f) + (g + h)),
        _ => tree_sum_long(xs),
    }
}

/// [`tree_sum`] beyond [`MAX_ROPES`] values, recursively.
fn tree_sum_long(xs: &[f64]) -> f64 {
    let (a, b) = xs.split_at(xs.len() / 2);
    tree_sum(a) + tree_sum(b)
}

/// One head rope with the set's nominal values (the single equivalent rope of a one-rope set).
pub(crate) fn equivalent_rope(
    ea_n: f64,
    rho_kg_m: f64,
    radius_m: f64,
    on_wheel_m: f64,
) -> HeadRope {
    HeadRope {
        ea_n,
        rho_kg_m,
        groove_radius_m: radius_m,
        on_wheel_m,
        length_offset_m: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The written-out trees are the recursive halving's, so the order a set sums in does not
    /// depend on its size's case; and equal values sum exactly for 1, 2, 4 and 8.
    #[test]
    fn tree_sum_is_the_halving_tree_and_exact_for_equal_powers_of_two() {
        fn halving(xs: &[f64]) -> f64 {
            match xs.len() {
                0 => 0.0,
                1 => xs[0],
                n => {
                    let (a, b) = xs.split_at(n / 2);
                    halving(a) + halving(b)
                }
            }
        }
        let xs: Vec<f64> = (0..20)
            .map(|i| 0.1 * (i as f64 + 1.0).sqrt() * 1e3_f64.powi(i % 3))
            .collect();
        for n in 0..=20 {
            assert_eq!(
                tree_sum(&xs[..n]).to_bits(),
                halving(&xs[..n]).to_bits(),
                "n = {n}"
            );
        }
        let x = 658_412.345_678_901_2_f64;
        for k in [1usize, 2, 4, 8] {
            let q = x / k as f64;
            assert_eq!(tree_sum(&vec![q; k]), x, "k = {k}");
        }
    }
}
