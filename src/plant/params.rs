//! The plant's physical parameters in SI units: built once from the configuration by
//! [`crate::model`] (the plant never reads the TOML schema), copied into the live set an
//! injected fault may change.

/// Index of a hoisting-rope branch: 0 = branch 1 (cabin 1, the loaded one), 1 = branch 2.
pub type Branch = usize;

/// Direction of each branch's length change per unit of drum surface travel:
/// positive drum angle raises cabin 1, so l1 = l1_0 - R phi and l2 = l2_0 + R phi.
pub const BRANCH_SIGN: [f64; 2] = [-1.0, 1.0];

/// Everything physical the plant needs. `Copy` (plain numbers): the hoist layer keeps a live
/// copy that injected faults change, and derives the rope-side set from it while the rope slips.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Gravitational acceleration, m/s^2.
    pub g_m_s2: f64,
    /// Rope radius on the wheel, m.
    pub radius_m: f64,
    /// Moment of inertia of the wheel alone, kg m^2.
    pub wheel_inertia_kg_m2: f64,
    /// Rope length lying on the wheel (wrap * R), m.
    pub rope_on_wheel_m: f64,
    /// Coulomb friction torque, N m.
    pub coulomb_friction_nm: f64,
    /// Viscous friction, N m per rad/s.
    pub viscous_friction_nm_per_rad_s: f64,
    /// Hoisting rope mass per length, kg/m.
    pub rho_c_kg_m: f64,
    /// Axial stiffness EA, N.
    pub ea_n: f64,
    /// Kelvin-Voigt retardation time, s.
    pub eta_s: f64,
    /// Breaking strength, N.
    pub breaking_strength_n: f64,
    /// Tail rope mass per length, kg/m.
    pub rho_b_kg_m: f64,
    /// Mass of cabin 1 and cabin 2 including payload, kg.
    pub cabin_mass_kg: [f64; 2],
    /// Tail-loop depth H, m: l1 + l2 = H, tail below branch i is H - l_i.
    pub depth_m: f64,
    /// Shortest allowed branch, m.
    pub min_branch_m: f64,
    /// Nominal branch lengths at the start, m.
    pub l0_m: [f64; 2],
}

impl Params {
    /// Nominal branch length for a drum angle, m.
    #[inline]
    pub fn branch_length_m(&self, b: Branch, phi_rad: f64) -> f64 {
        self.l0_m[b] + BRANCH_SIGN[b] * self.radius_m * phi_rad
    }

    /// Tail rope length hanging below the cabin of a branch of nominal length `l`, m.
    #[inline]
    pub fn tail_length_m(&self, l: f64) -> f64 {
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
    pub fn rope_side(&self) -> Self {
        Self {
            wheel_inertia_kg_m2: 0.0,
            coulomb_friction_nm: 0.0,
            viscous_friction_nm_per_rad_s: 0.0,
            ..*self
        }
    }
}
