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

    /// Wheel inertia plus the rope lying on the wheel, kg m^2.
    pub fn wheel_and_rope_inertia_kg_m2(&self) -> f64 {
        self.wheel_inertia_kg_m2 + self.rho_c_kg_m * self.rope_on_wheel_m * self.radius_m.powi(2)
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

    /// Longitudinal wave speed sqrt(EA / rho), m/s.
    pub fn wave_speed_m_s(&self) -> f64 {
        (self.ea_n / self.rho_c_kg_m).sqrt()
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
