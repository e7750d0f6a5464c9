//! What every rope model reports after each tick (the same struct for all of them, so they
//! can be compared in one run). Signs: depths and cabin velocities are positive downwards;
//! drum angle and speed are positive when cabin 1 rises; torques are positive in that sense.

/// One cabin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CabinOut {
    /// Depth below the wheel axis, m (nominal rope length + elongation).
    pub depth_m: f64,
    /// Velocity, m/s, positive downwards.
    pub velocity_m_s: f64,
    /// Acceleration, m/s^2, positive downwards.
    pub acceleration_m_s2: f64,
}

/// One hoisting-rope branch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BranchOut {
    /// Nominal (unstretched) branch length l_i, m.
    pub length_m: f64,
    /// Elongation at the cabin u_i(l_i, t), m.
    pub elongation_m: f64,
    /// Rate of that elongation, m/s.
    pub(crate) elongation_rate_m_s: f64,
    /// Rope tension where the branch leaves the wheel, N.
    pub tension_drum_n: f64,
    /// Rope tension at the cabin attachment (load cell), N.
    pub tension_cabin_n: f64,
}

/// Energy terms, J. `kinetic + elastic + gravitational - drive_work + dissipated + friction_work
/// - mass_change_work` stays constant for an exact model ([`Energy::residual_j`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// Kinetic energy of drum, ropes and cabins.
    pub kinetic_j: f64,
    /// Elastic strain energy of the hoisting rope.
    pub elastic_j: f64,
    /// Gravitational potential energy (reference: the wheel axis).
    pub(crate) gravitational_j: f64,
    /// Energy dissipated by Kelvin-Voigt damping since the start (cumulative).
    pub dissipated_j: f64,
    /// Work done by the drive torque since the start (cumulative).
    pub drive_work_j: f64,
    /// Energy taken by drum friction and brake since the start (cumulative).
    pub friction_work_j: f64,
    /// Work done on the system by the changing tail-rope mass since the start, the integral
    /// of 1/2 dM/dt V^2 over both cabins (cumulative; zero in the momentum-flux formulation).
    pub mass_change_work_j: f64,
}

impl Energy {
    /// Mechanical energy now.
    pub fn mechanical_j(&self) -> f64 {
        self.kinetic_j + self.elastic_j + self.gravitational_j
    }
    /// Mechanical energy minus what entered minus what left, relative to `initial`.
    pub fn residual_j(&self, initial_mechanical_j: f64) -> f64 {
        self.mechanical_j() - initial_mechanical_j - self.drive_work_j
            + self.dissipated_j
            + self.friction_work_j
            - self.mass_change_work_j
    }
}

/// The plant's outputs after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Simulation time, s.
    pub t_s: f64,
    /// Drum angle since the start, rad.
    pub drum_angle_rad: f64,
    /// Drum speed, rad/s.
    pub drum_speed_rad_s: f64,
    /// Drum angular acceleration, rad/s^2.
    pub(crate) drum_accel_rad_s2: f64,
    /// Cabins 1 and 2.
    pub cabin: [CabinOut; 2],
    /// Branches 1 and 2 (a set's branch tensions are the sums over its ropes).
    pub branch: [BranchOut; 2],
    /// Tension of each head rope, `[branch][rope][end]` with end 0 where it leaves the wheel
    /// and 1 at the conveyance, N; ropes beyond the set's count stay 0 (a one-rope set's
    /// rope 0 is the branch).
    pub rope_tension_n: [[[f64; 2]; crate::plant::MAX_ROPES]; 2],
    /// Creep of each head rope of a set in its groove since the start: the unstretched rope
    /// it has passed from branch 1 to branch 2 beyond its groove's `r_i phi`, m (lumped
    /// model; 0 for one rope and for a set of identical ropes).
    pub rope_creep_m: [f64; crate::plant::MAX_ROPES],
    /// Each rope's creep speed relative to its groove now, m/s (`r_i kappa_i omega`).
    pub rope_creep_speed_m_s: [f64; crate::plant::MAX_ROPES],
    /// Drive (motor) torque acting on the drum, N m: the input in torque mode, the torque the
    /// motion needs in prescribed mode.
    pub drive_torque_nm: f64,
    /// Torque of the dry friction and brake acting now, N m.
    pub dry_friction_torque_nm: f64,
    /// The drum is held by brake/friction.
    pub drum_stuck: bool,
    /// Energy terms.
    pub energy: Energy,
    /// Rope elements that went slack since the start (lumped model), count.
    pub slack_events: u64,
    /// Elements slack right now, count.
    pub slack_elements: u32,
    /// Sub-steps the rope integrator took in the last tick (the `substeps` trace column).
    pub substeps: u32,
    /// What the hoist layer adds (actuators, traction, sensors, supervision); zero when the
    /// rope model is stepped on its own (batch `simulate`).
    pub hoist: HoistOut,
}

/// Sensor readings: what the bus carries (the rest of [`Outputs`] is the plant's truth).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sensed {
    /// Wheel encoder count since the start (wraps as i32), counts.
    pub encoder_count: i32,
    /// Shaft position measurement of cabins 1 and 2, m (quantised).
    pub(crate) cabin_depth_m: [f64; 2],
    /// Load cells, `[branch][end]` with end 0 = at the wheel, 1 = at the cabin, N (noisy, filtered).
    pub tension_n: [[f64; 2]; 2],
    /// A set's per-rope load cells, `[branch][rope][end]`, N (noisy, filtered; for one rope,
    /// rope 0 is the branch's cells).
    pub rope_tension_n: [[[f64; 2]; crate::plant::MAX_ROPES]; 2],
    /// Slow-down and limit switches, one bit each (see `plant::sensors::SW_*`).
    pub switches: u8,
}

/// The hoist layer's part of the outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HoistOut {
    /// What the controller asked for before the safety chain (its last valid command's
    /// torque, in any mode), N m.
    pub(crate) commanded_torque_nm: f64,
    /// Drive torque demanded of the drive after the safety chain (0 while safe or
    /// disabled), N m.
    pub drive_demand_nm: f64,
    /// The demand exceeded the drive's torque limit this tick.
    pub(crate) drive_limited: bool,
    /// Safety brake torque capacity acting now, N m.
    pub brake_torque_nm: f64,
    /// Rope speed at the wheel (rope travel, positive raising cabin 1), m/s.
    pub(crate) rope_speed_m_s: f64,
    /// Wheel surface travel minus rope travel since the start (accumulated slip), m.
    pub(crate) slip_m: f64,
    /// The rope slips on the wheel now.
    pub slipping: bool,
    /// Tension ratio across the wheel, high over low (infinite if the low side is slack), -.
    pub(crate) traction_ratio: f64,
    /// Sensor readings.
    pub sensed: Sensed,
    /// Supervision bits latched (see `plant::supervision::Function`).
    pub supervision_bits: u16,
}
