//! Configuration of the hoist around the rope model: traction (rope slip on the friction
//! wheel), actuators (drive torque limit and lag, safety brake delay and rise), sensors
//! (encoder, shaft position, load cells, switches) and the supervision functions with their
//! per-site limits. Every section is optional; the defaults are documented per key and, where
//! they depend on the shaft, derived from it (see [`crate::model::hoist::hoist_params`]).

use serde::{Deserialize, Serialize};

/// `[traction]`: the rope on the friction wheel (Euler-Eytelwein / capstan).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TractionConfig {
    /// Model rope slip on the wheel (true), or assume the rope always moves with it.
    pub slip_model: bool,
    /// Static friction coefficient between rope and wheel lining (-). Slip starts when the
    /// tension ratio across the wheel exceeds e^(mu_static * wrap_angle).
    pub(crate) mu_static: f64,
    /// Kinetic friction coefficient while slipping (-), <= `mu_static`.
    pub(crate) mu_kinetic: f64,
}

impl Default for TractionConfig {
    fn default() -> Self {
        Self {
            slip_model: true,
            mu_static: 0.25,
            mu_kinetic: 0.20,
        }
    }
}

/// `[actuators]`: what stands between a command and the torque on the wheel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorsConfig {
    /// Drive torque limit, N m: larger demands are applied at the limit (counted, flagged
    /// `SignalSaturated`-style in the trace as `drive_limited`). Default: `hil.max_drive_torque_nm`.
    pub(crate) drive_torque_limit_nm: Option<f64>,
    /// First-order time constant of the drive's torque response, s (0 = instantaneous).
    pub drive_time_constant_s: f64,
    /// Dead time from a brake-apply demand to the first brake torque, s.
    pub brake_apply_delay_s: f64,
    /// Time for the brake torque to rise linearly from 0 to full (`hil.brake_torque_nm`), s.
    pub brake_rise_time_s: f64,
    /// Dead time from a brake-release demand to the torque starting to fall, s.
    pub(crate) brake_release_delay_s: f64,
    /// Time for the brake torque to fall linearly from full to 0 on release, s.
    pub(crate) brake_release_time_s: f64,
    /// How the safety brake applies (see `docs/supervision.md`, "Safety brake modes"):
    /// `single-stage` (full torque after the dead time, the default), `two-stage` (a first
    /// stage sized for `brake_target_decel_m_s2`, full torque after
    /// `brake_stage2_delay_s`) or `constant-deceleration` (the brake torque follows a
    /// deceleration set-point from the measured wheel speed; full torque at standstill).
    pub(crate) brake_mode: BrakeModeKind,
    /// Deceleration the two-stage brake's first stage is sized for and the
    /// constant-deceleration brake's set-point, m/s^2.
    pub(crate) brake_target_decel_m_s2: f64,
    /// Two-stage: the first stage's torque, N m. Default: sized for
    /// `brake_target_decel_m_s2` with the largest static unbalance of the shaft pulling
    /// against it (the rigid hoist's inertia times the target plus that unbalance).
    pub(crate) brake_stage1_torque_nm: Option<f64>,
    /// Two-stage: time from the apply demand to the second stage starting to rise, s.
    /// Default: the dead time plus the time the first stage needs to stop the hoist from
    /// `trip.max_speed_m_s` at the target deceleration.
    pub(crate) brake_stage2_delay_s: Option<f64>,
    /// Constant deceleration: bandwidth of the speed-tracking controller, Hz (well below the
    /// rope's axial modes at the bottom of the shaft).
    pub(crate) brake_control_bandwidth_hz: f64,
    /// Constant deceleration: first-order time constant of the brake pressure following the
    /// controller's demand, s (the valve and the brake's own delay, on top of the dead time).
    pub(crate) brake_pressure_time_constant_s: f64,
    /// Constant deceleration: below this wheel speed the brake goes to full torque and holds,
    /// m/s.
    pub(crate) brake_hold_speed_m_s: f64,
}

/// Safety brake control mode (`actuators.brake_mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BrakeModeKind {
    /// Full torque after the dead time and the rise.
    #[default]
    SingleStage,
    /// A first stage sized for the target deceleration, the rest after a delay.
    TwoStage,
    /// Closed loop on the measured wheel speed, following a deceleration set-point.
    ConstantDeceleration,
}

impl Default for ActuatorsConfig {
    fn default() -> Self {
        Self {
            drive_torque_limit_nm: None,
            drive_time_constant_s: 0.02,
            brake_apply_delay_s: 0.10,
            brake_rise_time_s: 0.20,
            brake_release_delay_s: 0.10,
            brake_release_time_s: 0.20,
            brake_mode: BrakeModeKind::SingleStage,
            brake_target_decel_m_s2: 1.5,
            brake_stage1_torque_nm: None,
            brake_stage2_delay_s: None,
            brake_control_bandwidth_hz: 0.3,
            brake_pressure_time_constant_s: 0.05,
            brake_hold_speed_m_s: 0.1,
        }
    }
}

/// `[sensors]`: what the bus carries instead of the plant's truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsConfig {
    /// Seed of the load-cell noise (same seed, same run: deterministic).
    pub seed: u64,
    /// Resolution of the shaft (cabin) position measurement, m (values are quantised to it).
    pub(crate) shaft_position_resolution_m: f64,
    /// 1-sigma noise of each load cell, N.
    pub(crate) load_cell_noise_n: f64,
    /// Time constant of the load cells' first-order filter, s (0 = unfiltered).
    pub(crate) load_cell_filter_time_s: f64,
    /// Slow-down switches: this far before each cabin's normal stop (top and bottom), m.
    pub(crate) slowdown_distance_m: f64,
    /// Limit switches: this far beyond each cabin's normal stop, m.
    pub(crate) limit_overtravel_m: f64,
    /// Top slow-down switch as an absolute cabin depth for both cabins, m (overrides the distance).
    pub(crate) slowdown_top_depth_m: Option<f64>,
    /// Bottom slow-down switch as an absolute cabin depth, m.
    pub slowdown_bottom_depth_m: Option<f64>,
    /// Top limit switch as an absolute cabin depth, m (overrides the overtravel).
    pub limit_top_depth_m: Option<f64>,
    /// Bottom limit switch as an absolute cabin depth, m.
    pub(crate) limit_bottom_depth_m: Option<f64>,
}

impl Default for SensorsConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            shaft_position_resolution_m: 0.001,
            load_cell_noise_n: 1000.0,
            load_cell_filter_time_s: 0.02,
            slowdown_distance_m: 10.0,
            limit_overtravel_m: 0.3,
            slowdown_top_depth_m: None,
            slowdown_bottom_depth_m: None,
            limit_top_depth_m: None,
            limit_bottom_depth_m: None,
        }
    }
}

/// What a supervision function does when it trips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TripAction {
    /// Open the safety circuit: drive torque off, safety brake applied, latched until a fresh
    /// enable edge (like an emergency stop).
    Trip,
    /// Set the status bit, count and log only (the controller under test must act).
    Report,
}

/// `supervision.profile`: whose rules the supervision defaults and `hoistsim check`'s
/// compliance report follow (docs/supervision.md lists each rule with its section).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SupervisionProfile {
    /// The paper's case values (no jurisdiction): the validation cases run with it.
    #[default]
    Paper,
    /// Quebec, Regulation respecting occupational health and safety in mines (chapter S-2.1,
    /// r. 14): load monitoring of automated hoists (s. 253.2), safety circuit (s. 233).
    Quebec,
    /// New Brunswick, General Regulation 96-105 (Underground Mine): hoist safety devices
    /// (ss. 199, 200) and drum-hoist braking (s. 192).
    NewBrunswick,
    /// California Code of Regulations, Title 8, Mine Safety Orders, s. 7135: hoisting-rope
    /// safety factors by rope length.
    California,
    /// West Virginia, 36 CSR 1 s. 35 (wire ropes in shaft and slope construction): minimum
    /// rope strength at installation, the formula of 30 CFR 57.19021.
    WestVirginia,
}

impl SupervisionProfile {
    /// Every profile, in the order the docs list them.
    pub const ALL: [SupervisionProfile; 5] = [
        SupervisionProfile::Paper,
        SupervisionProfile::Quebec,
        SupervisionProfile::NewBrunswick,
        SupervisionProfile::California,
        SupervisionProfile::WestVirginia,
    ];

    /// Name as in the config.
    pub fn name(self) -> &'static str {
        match self {
            SupervisionProfile::Paper => "paper",
            SupervisionProfile::Quebec => "quebec",
            SupervisionProfile::NewBrunswick => "new-brunswick",
            SupervisionProfile::California => "california",
            SupervisionProfile::WestVirginia => "west-virginia",
        }
    }

    /// The profile called `name`, if there is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }
}

/// `[supervision]`: the hoist protection functions and their per-site limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisionConfig {
    /// Whose rules the defaults follow and `hoistsim check` reports compliance with.
    pub profile: SupervisionProfile,
    /// Overwind: a cabin shallower than its normal top stop minus this margin, m.
    pub overwind_margin_m: f64,
    /// Overwind limit as an absolute cabin depth for both cabins, m (overrides the margin).
    pub(crate) overwind_depth_m: Option<f64>,
    /// Action on overwind.
    pub overwind_action: TripAction,
    /// Underwind: a cabin deeper than its normal bottom stop plus this margin, m.
    pub(crate) underwind_margin_m: f64,
    /// Underwind limit as an absolute cabin depth for both cabins, m (overrides the margin).
    pub(crate) underwind_depth_m: Option<f64>,
    /// Action on underwind.
    pub(crate) underwind_action: TripAction,
    /// Overspeed envelope, mid-shaft part: this factor times `trip.max_speed_m_s` (-).
    pub(crate) overspeed_factor: f64,
    /// Overspeed envelope at a normal stop position (the creep speed allowed there), m/s.
    pub(crate) overspeed_creep_m_s: f64,
    /// Overspeed envelope near the ends: sqrt(creep^2 + 2 a d) with d the cabins' distance to
    /// their next stop; this is `a`, m/s^2. Default 1.5 * `trip.acceleration_m_s2`.
    pub(crate) overspeed_decel_m_s2: Option<f64>,
    /// Action on overspeed.
    pub overspeed_action: TripAction,
    /// Slack rope: a hoisting-rope tension (either end of either branch, or a lumped element)
    /// below this, N. Default 5 % of the weight of an empty cabin.
    pub(crate) slack_tension_n: Option<f64>,
    /// Action on slack rope.
    pub slack_action: TripAction,
    /// Overload: a rope tension above this, N. Default 90 % of `hoist_rope.breaking_strength_n`.
    pub(crate) overload_tension_n: Option<f64>,
    /// Overload: the static safety factor (breaking strength over the tension while the wheel
    /// is held) below this (-).
    pub min_static_safety_factor: f64,
    /// Action on overload.
    pub overload_action: TripAction,
    /// Action on rope slip (the capstan limit exceeded, rope and wheel speeds part).
    pub slip_action: TripAction,
    /// A safety-brake stop decelerating the wheel faster than this is "too high", m/s^2.
    pub(crate) brake_decel_max_m_s2: f64,
    /// A safety-brake stop decelerating the wheel slower than this is "too low", m/s^2.
    pub(crate) brake_decel_min_m_s2: f64,
    /// The stop's deceleration is measured over this window after the brake reached full
    /// torque (or until standstill, if sooner), s.
    pub(crate) brake_decel_window_s: f64,
    /// Action on a brake deceleration out of range.
    pub(crate) brake_decel_action: TripAction,
    /// Rope imbalance (a set only): a rope's tension departing from the mean of its set, at
    /// the same end of the same branch, by more than this fraction of the mean (-). No
    /// default: no public norm gives one, so the function is armed only when a site sets it.
    pub rope_imbalance_fraction: Option<f64>,
    /// Action on rope imbalance.
    pub rope_imbalance_action: TripAction,
}

impl Default for SupervisionConfig {
    fn default() -> Self {
        Self {
            profile: SupervisionProfile::Paper,
            overwind_margin_m: 1.0,
            overwind_depth_m: None,
            overwind_action: TripAction::Trip,
            underwind_margin_m: 1.0,
            underwind_depth_m: None,
            underwind_action: TripAction::Trip,
            overspeed_factor: 1.10,
            overspeed_creep_m_s: 1.0,
            overspeed_decel_m_s2: None,
            overspeed_action: TripAction::Trip,
            slack_tension_n: None,
            slack_action: TripAction::Trip,
            overload_tension_n: None,
            min_static_safety_factor: 1.25,
            overload_action: TripAction::Trip,
            slip_action: TripAction::Trip,
            brake_decel_max_m_s2: 5.0,
            brake_decel_min_m_s2: 1.0,
            brake_decel_window_s: 0.5,
            brake_decel_action: TripAction::Report,
            rope_imbalance_fraction: None,
            rope_imbalance_action: TripAction::Trip,
        }
    }
}
