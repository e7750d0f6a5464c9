//! Configuration: the TOML file a user writes, parsed with `serde` (unknown keys rejected).
//!
//! Every quantity carries its SI unit in its key name. The file describes the shaft, the
//! ropes, the cabins, the trip and the numerical model; [`crate::plant::Params`] derives
//! everything else (branch lengths of the Koepe geometry, inertia, static tensions) from it,
//! so no length is typed twice. Validation lives in [`validate`].

mod error;
pub(crate) mod hoist;
pub(crate) mod keys;
pub mod reference;
pub mod validate;

use serde::{Deserialize, Serialize};
use std::path::Path;

pub use error::ConfigError;
pub use hoist::{
    ActuatorsConfig, BrakeModeKind, SensorsConfig, SupervisionConfig, SupervisionProfile,
    TractionConfig, TripAction,
};

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Free-text description shown by `hoistsim check`.
    #[serde(default)]
    pub(crate) description: String,
    /// Physical constants.
    #[serde(default)]
    pub physics: PhysicsConfig,
    /// The friction wheel (Koepe drum).
    pub drum: DrumConfig,
    /// The hoisting rope (both branches over the wheel).
    pub hoist_rope: HoistRopeConfig,
    /// The tail (balancing) rope hanging below both cabins.
    pub tail_rope: TailRopeConfig,
    /// The two conveyances.
    pub cabins: CabinsConfig,
    /// Shaft geometry.
    pub shaft: ShaftConfig,
    /// The trip: start, target and motion law.
    pub trip: TripConfig,
    /// Which rope model and its resolution.
    #[serde(default)]
    pub model: ModelConfig,
    /// Integration and run settings.
    #[serde(default)]
    pub sim: SimConfig,
    /// Hardware-in-the-loop settings (bus-facing plant behaviour).
    #[serde(default)]
    pub hil: HilConfig,
    /// Rope slip on the friction wheel.
    #[serde(default)]
    pub traction: TractionConfig,
    /// Drive and safety brake actuators.
    #[serde(default)]
    pub actuators: ActuatorsConfig,
    /// Sensors between the plant's truth and the bus.
    #[serde(default)]
    pub sensors: SensorsConfig,
    /// Hoist supervision functions.
    #[serde(default)]
    pub supervision: SupervisionConfig,
    /// The CANopen profile's nodes (used with `hil.profile = "canopen"` or `--profile
    /// canopen`).
    #[serde(default)]
    pub canopen: CanOpenConfig,
}

/// Which codec the plant speaks on the bus (`hil.profile`, `--profile`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Profile {
    /// The project's DBC (`can-dbc/hoist.dbc`): one command frame, seven plant frames.
    #[default]
    Dbc,
    /// CANopen slave nodes: a CiA 402 drive, CiA 406 encoders, CiA 404 load cells
    /// (`docs/canopen.md`, EDS files in `can-dbc/eds/`).
    Canopen,
}

/// The CANopen profile's node ids and device constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CanOpenConfig {
    /// Node id of the hoist drive (CiA 402).
    pub(crate) drive_node_id: u8,
    /// Node id of cabin 1's shaft encoder (CiA 406, linear).
    pub(crate) shaft_encoder1_node_id: u8,
    /// Node id of cabin 2's shaft encoder (CiA 406, linear).
    pub(crate) shaft_encoder2_node_id: u8,
    /// Node id of the drum encoder (CiA 406, rotary).
    pub(crate) drum_encoder_node_id: u8,
    /// Node id of the rope load cells (CiA 404).
    pub(crate) load_cells_node_id: u8,
    /// Node id of the CANopen master whose heartbeat the drive consumes.
    pub(crate) master_node_id: u8,
    /// Motor rated torque (0x6076; target and actual torque are per mille of it), N m.
    pub(crate) motor_rated_torque_nm: f64,
    /// Producer heartbeat time of every node (0x1017 default), ms; 0 = off.
    pub(crate) heartbeat_producer_ms: u16,
    /// The drive's consumer heartbeat time for the master (0x1016:1 default), ms; 0 = off
    /// until the master configures it.
    pub(crate) heartbeat_consumer_ms: u16,
}

impl Default for CanOpenConfig {
    fn default() -> Self {
        Self {
            drive_node_id: 1,
            shaft_encoder1_node_id: 2,
            shaft_encoder2_node_id: 3,
            drum_encoder_node_id: 4,
            load_cells_node_id: 5,
            master_node_id: 0x7F,
            motor_rated_torque_nm: 1.5e6,
            heartbeat_producer_ms: 100,
            heartbeat_consumer_ms: 0,
        }
    }
}

impl CanOpenConfig {
    /// The node ids in device order (drive, encoder 1, encoder 2, drum encoder, load cells).
    pub(crate) fn node_ids(&self) -> [u8; 5] {
        [
            self.drive_node_id,
            self.shaft_encoder1_node_id,
            self.shaft_encoder2_node_id,
            self.drum_encoder_node_id,
            self.load_cells_node_id,
        ]
    }
}

/// Hardware-in-the-loop settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HilConfig {
    /// Mechanical (safety) brake torque capacity when applied, N m. Must exceed the static
    /// unbalance (0.49 MN m at the end of the paper's trip) so an applied brake holds the shaft,
    /// and must not stop the light wheel faster than the ascending loaded cabin can follow:
    /// 1.5 MN m at full speed was measured to throw the rope slack, 0.6-1.0 MN m do not.
    /// Default 0.8 MN m.
    pub brake_torque_nm: f64,
    /// Largest drive torque command accepted, N m (larger commands are rejected and counted).
    pub max_drive_torque_nm: f64,
    /// Watchdog for every transport, ms of the loop's listening time without a valid command
    /// (unset: the transport's own default below).
    pub(crate) watchdog_ms: Option<f64>,
    /// Watchdog on SocketCAN and in virtual time, ms: hardware-like.
    pub watchdog_socketcan_ms: f64,
    /// Watchdog on socketcand (TCP), ms: a soft-real-time default sized from the command gaps
    /// measured on a shared 2-core VM (README "Timing").
    pub(crate) watchdog_socketcand_ms: f64,
    /// Lockstep mode: wall-clock silence before the watchdog trips and the plant runs on in
    /// real time in its safe state, s.
    pub(crate) lockstep_silence_s: f64,
    /// A gap between two tick starts longer than the period plus this is a stall: flagged
    /// (`TimingDegraded`), counted, logged, and the run's timing is invalid, ms.
    pub(crate) max_stall_ms: f64,
    /// What a stall does: `catch-up`, `pause` or `trip` (README "Timing").
    pub stall_policy: StallPolicy,
    /// A real-time run in which more than this share of ticks overran their period is
    /// timing-invalid (INCONCLUSIVE), %: the plant did not keep its rate.
    pub(crate) max_overrun_percent: f64,
    /// Most missed deadlines run back to back after a stall; the rest are skipped (counted).
    pub max_catch_up_ticks: u32,
    /// Largest alive-counter step a command may take (1 = every frame; more lets a protocol
    /// lose frames, as E2E profiles allow). A frame rejected for its CRC or length widens the
    /// next step by one in any case.
    pub(crate) max_alive_delta: u8,
    /// Plant frames are published every this many ticks (lockstep: every tick).
    pub(crate) publish_every_ticks: u32,
    /// Drum encoder resolution, counts per revolution.
    pub(crate) encoder_counts_per_rev: u32,
    /// The codec on the bus: `dbc` (the default) or `canopen`.
    pub profile: Profile,
}

impl Default for HilConfig {
    fn default() -> Self {
        Self {
            brake_torque_nm: 0.8e6,
            max_drive_torque_nm: 3.0e6,
            watchdog_ms: None,
            watchdog_socketcan_ms: 5.0,
            watchdog_socketcand_ms: 200.0,
            lockstep_silence_s: 0.5,
            max_stall_ms: 50.0,
            stall_policy: StallPolicy::CatchUp,
            max_overrun_percent: 5.0,
            max_catch_up_ticks: 500,
            max_alive_delta: 1,
            publish_every_ticks: 10,
            encoder_counts_per_rev: 8192,
            profile: Profile::Dbc,
        }
    }
}

/// What the real-time loop does about a stall of its own (`hil.stall_policy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StallPolicy {
    /// Run the missed ticks back to back (up to `max_catch_up_ticks`): plant time stays
    /// locked to the wall clock the controller lives on. The stall is flagged. The default.
    CatchUp,
    /// Plant time stops for the stall and resumes: no catch-up, the plant falls behind the
    /// wall clock by the stall. The stall is flagged.
    Pause,
    /// Catch up as `catch-up`, then open the safety circuit: the run is not trusted past a
    /// stall.
    Trip,
}

/// Physical constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Gravitational acceleration, m/s^2.
    pub gravity_m_s2: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self { gravity_m_s2: 9.81 }
    }
}

/// How the drum's moment of inertia is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum DrumInertiaShape {
    /// Thin ring at the rope radius: J = m R^2 (flywheel-type hoist, the default).
    Ring,
    /// Uniform solid disc: J = m R^2 / 2.
    Disc,
}

/// The friction wheel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrumConfig {
    /// Rope-centre diameter of the wheel, m (the paper's D).
    pub diameter_m: f64,
    /// Mass of the rotating hoist (wheel, shaft, rotor), kg.
    pub(crate) mass_kg: f64,
    /// Shape used to derive the inertia from `mass_kg` when `inertia_kg_m2` is not given.
    #[serde(default = "default_inertia_shape")]
    pub(crate) inertia_shape: DrumInertiaShape,
    /// Explicit moment of inertia about the wheel axis, kg m^2 (overrides `inertia_shape`).
    #[serde(default)]
    pub(crate) inertia_kg_m2: Option<f64>,
    /// Coulomb (dry) friction torque of bearings and gearbox, N m (acts against rotation).
    #[serde(default)]
    pub coulomb_friction_torque_nm: f64,
    /// Viscous friction coefficient, N m per rad/s.
    #[serde(default)]
    pub viscous_friction_nm_per_rad_s: f64,
    /// Rope wrap angle on the wheel, rad (pi for the paper's geometry). Sets the rope length
    /// on the wheel (wrap * R).
    #[serde(default = "default_wrap")]
    pub(crate) wrap_angle_rad: f64,
    /// Thickness of the tread lining the grooves are cut in, m: the most a groove's radius
    /// can differ from the nominal (`hoist_rope.rope.groove_radius_offset_m`). Needed only
    /// when a groove is given an offset; there is no default to assume.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lining_thickness_m: Option<f64>,
}

fn default_inertia_shape() -> DrumInertiaShape {
    DrumInertiaShape::Ring
}
fn default_wrap() -> f64 {
    std::f64::consts::PI
}

/// The hoisting rope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoistRopeConfig {
    /// Mass per unit length, kg/m (the paper's rho_c = r_c).
    pub mass_per_length_kg_m: f64,
    /// Axial stiffness EA, N.
    pub axial_stiffness_n: f64,
    /// Kelvin-Voigt retardation time eta, s (damping stress = E * eta * strain rate). 0 = undamped.
    #[serde(default)]
    pub damping_time_s: f64,
    /// Minimum breaking strength, N.
    pub breaking_strength_n: f64,
    /// Head ropes per side, 1-8 (default 1). With one, the values above are the equivalent
    /// rope of the whole set (the paper's); with more, they are each rope's, and every rope
    /// is modelled on its own, sharing the wheel and both conveyances (lumped model only).
    #[serde(default = "one")]
    pub ropes_per_side: usize,
    /// How each rope of the set differs from the values above (optional; when given, one
    /// entry per rope, in groove order).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rope: Vec<HeadRopeConfig>,
}

/// One rope of a head-rope set (`[[hoist_rope.rope]]`): its differences from the set's
/// values. Every key is optional.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadRopeConfig {
    /// This rope's axial stiffness EA, N (default `hoist_rope.axial_stiffness_n`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axial_stiffness_n: Option<f64>,
    /// This rope's mass per length, kg/m (default `hoist_rope.mass_per_length_kg_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_per_length_kg_m: Option<f64>,
    /// Its groove's radius minus the wheel's rope radius, m (tread wear; default 0). A larger
    /// groove pays out more rope per turn, so the set's tensions creep apart while it grips.
    #[serde(default)]
    pub groove_radius_offset_m: f64,
    /// Its unstretched length beyond the set's in each branch, m (a stretched rope; default
    /// 0). A longer rope carries less of the conveyance.
    #[serde(default)]
    pub length_offset_m: f64,
}

fn one() -> usize {
    1
}

/// The tail (balancing) rope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TailRopeConfig {
    /// Mass per unit length, kg/m (the paper's rho_b = r_b): of each tail rope when there are
    /// several.
    pub mass_per_length_kg_m: f64,
    /// Tail ropes below each conveyance, 0-4 (default 1): they hang as one rigid mass per
    /// length, `ropes x mass_per_length_kg_m`; 0 is a hoist without balance ropes.
    #[serde(default = "one")]
    pub ropes: usize,
    /// How the changing tail-rope mass below each cabin enters its equation of motion (see
    /// `docs/model.md`): `momentum-flux` (Lagrange's equations with the tail length a
    /// function of the drum angle, d(MV)/dt = F; the default) or `rigid` (the paper's eq. 7
    /// read as a mass moving rigidly with the cabin, M dV/dt = F).
    #[serde(default)]
    pub formulation: TailFormulationKind,
}

/// The tail-rope formulation (`tail_rope.formulation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TailFormulationKind {
    /// d(M V)/dt = F: the mass joining or leaving a cabin's tail carries its momentum; the
    /// energy balance closes with the drum, no source term.
    #[default]
    MomentumFlux,
    /// M dV/dt = F: the paper's eq. 7 with the tail mass moving rigidly with its cabin; the
    /// changing mass does work 1/2 dM/dt V^2, booked as `mass_change_work_j`.
    Rigid,
}

impl TailFormulationKind {
    /// Name as in the config.
    pub(crate) fn name(self) -> &'static str {
        match self {
            TailFormulationKind::MomentumFlux => "momentum-flux",
            TailFormulationKind::Rigid => "rigid",
        }
    }
}

/// The conveyances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CabinsConfig {
    /// Mass of each empty cabin, kg (the paper's m0).
    pub empty_mass_kg: f64,
    /// Payload in cabin 1 (the loaded cabin on branch 1), kg.
    pub payload1_kg: f64,
    /// Payload in cabin 2, kg.
    #[serde(default)]
    pub(crate) payload2_kg: f64,
}

/// Shaft geometry (Koepe, eq. 15 of the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShaftConfig {
    /// Depth of the tail-rope loop below the wheel axis, m. The geometry follows from it:
    /// l1 + l2 = depth (hoisting branches), l3 = depth - l1, l4 = depth - l2 (tail branches),
    /// so l1 + l3 = l2 + l4 holds by construction.
    pub depth_m: f64,
    /// Shortest allowed branch length, m: the plant refuses to go shorter (the cabin would be
    /// in the headframe). Sets the numerical stiffness bound.
    #[serde(default = "default_min_branch")]
    pub min_branch_length_m: f64,
}

fn default_min_branch() -> f64 {
    10.0
}

/// Motion law of the prescribed trip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionLawKind {
    /// Constant acceleration, constant speed, constant deceleration (paper, case 1).
    Trapezoid,
    /// Half-sine acceleration pulses, eq. 18 of the paper, with peak a1 = pi * a0 / 2.
    Sine,
    /// Jerk-limited S-curve (seven phases).
    SCurve,
}

/// The trip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TripConfig {
    /// Start depth of cabin 1 as nominal (unstretched) rope length l1 from the wheel, m.
    pub start_depth1_m: f64,
    /// Target depth of cabin 1 as nominal rope length, m.
    pub target_depth1_m: f64,
    /// Motion law.
    pub law: MotionLawKind,
    /// Acceleration of the trapezoid law a0, m/s^2; the sine law peaks at pi/2 times this;
    /// the S-curve's maximum acceleration.
    pub(crate) acceleration_m_s2: f64,
    /// Maximum (cruise) speed, m/s.
    pub max_speed_m_s: f64,
    /// Jerk limit of the S-curve, m/s^3 (S-curve only).
    #[serde(default)]
    pub jerk_m_s3: Option<f64>,
    /// Time at rest before the trip starts, s.
    #[serde(default)]
    pub start_delay_s: f64,
}

/// Which rope model: the plant's registry of rope models ([`crate::plant::rope::RopeKind`]),
/// named in `model.rope` by the registry's names.
pub use crate::plant::rope::RopeKind as RopeModelKind;

/// Rope model selection and resolution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// The rope model.
    pub rope: RopeModelKind,
    /// Galerkin modes per branch, 1..=10.
    pub modes: usize,
    /// Lumped model: segments over the shaft depth (segment length = depth / segments), 2..=2000.
    pub segments: usize,
    /// Lumped model: the integration scheme, `auto` (the default: whichever of the two is
    /// cheaper for the parameters in force, each tick), `explicit` (every force explicit;
    /// the sub-step also bounded by the damping) or `imex` (the Kelvin-Voigt damping
    /// implicit; the sub-step from the elastic wave frequency alone). docs/model.md.
    pub integrator: LumpedIntegrator,
}

pub use crate::plant::rope::lumped::Integrator as LumpedIntegrator;

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            rope: RopeModelKind::Lumped,
            modes: 3,
            segments: 100,
            integrator: LumpedIntegrator::default(),
        }
    }
}

/// Integration and run settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Plant tick, s (the fixed step every output is produced at; the models sub-step inside
    /// it as their stability requires).
    pub dt_s: f64,
    /// Time simulated after the trip ends, s.
    pub settle_s: f64,
    /// Write every k-th tick to the trace (1 = every tick).
    pub trace_every: usize,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt_s: 1e-3,
            settle_s: 5.0,
            trace_every: 10,
        }
    }
}

impl Config {
    /// Parse a TOML string and validate it.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            message: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Read, parse and validate a file (see [`read_text`]).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::from_toml_str(&read_text(path)?)
    }
}

/// Largest config or scenario file read, bytes (the shipped ones are a few kB).
pub(crate) const MAX_FILE_BYTES: u64 = 1 << 20;

/// Read a config or scenario file: a regular file of at most [`MAX_FILE_BYTES`]. A device
/// (`/dev/zero`), a FIFO or a larger file is refused with a clear error, never read until
/// memory runs out or blocked on.
pub fn read_text(path: &Path) -> Result<String, ConfigError> {
    use std::io::Read;
    let io = |m: String| ConfigError::Io {
        path: path.display().to_string(),
        message: m,
    };
    if path.as_os_str() == "-" {
        // Standard input (how `scenario --realtime` hands its controller a config: no file).
        let mut text = String::new();
        std::io::stdin()
            .take(MAX_FILE_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(|e| io(e.to_string()))?;
        if text.len() as u64 > MAX_FILE_BYTES {
            return Err(io(format!("larger than the {MAX_FILE_BYTES} byte limit")));
        }
        return Ok(text);
    }
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return match embedded(path) {
                Some(text) => {
                    tracing::info!(path = %path.display(), "no such file here: using the copy built into hoistsim");
                    Ok(text.to_string())
                }
                None => Err(io(e.to_string())),
            };
        }
        Err(e) => return Err(io(e.to_string())),
    };
    if !meta.is_file() {
        return Err(io("not a regular file".into()));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(io(format!(
            "{} bytes: larger than the {} byte limit",
            meta.len(),
            MAX_FILE_BYTES
        )));
    }
    let f = std::fs::File::open(path).map_err(|e| io(e.to_string()))?;
    let mut text = String::new();
    f.take(MAX_FILE_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| io(e.to_string()))?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(io(format!("larger than the {MAX_FILE_BYTES} byte limit")));
    }
    Ok(text)
}

mod embedded_files {
    include!(concat!(env!("OUT_DIR"), "/embedded_configs.rs"));
}

/// The shipped copy of `path` if it names one relative to the repository
/// (`config/paper-case1.toml`, `config/scenarios/../rehearsal-shaft.toml`): resolved lexically,
/// so a missing file elsewhere is never replaced by a shipped one.
pub(crate) fn embedded(path: &Path) -> Option<&'static str> {
    if path.is_absolute() {
        return None;
    }
    let mut parts: Vec<String> = Vec::new();
    for c in path.components() {
        match c {
            std::path::Component::Normal(s) => parts.push(s.to_string_lossy().into_owned()),
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir => {
                parts.pop()?;
            }
            _ => return None,
        }
    }
    let key = parts.join("/");
    embedded_files::EMBEDDED
        .iter()
        .find(|(n, _)| *n == key)
        .map(|(_, t)| *t)
}
