//! The plant: physics only, in the MuJoCo split. [`Model`] is everything constant (physical
//! parameters, the rope model's discretisation, the hoist layer's parameters, the motion law,
//! the tick), built once from the configuration by [`crate::model`]; [`Data`] is everything
//! that changes (rope state, the drum coordinate, wheel, actuators, sensors, supervision, the
//! live fault-changed parameters, outputs, the latched fault). [`step`] takes
//! `(&Model, &mut Data, &Input)` and steps the whole hoist; [`rope::step`] steps the rope
//! layer alone (batch validation). No step does I/O, reads a clock, allocates or logs.
//!
//! Two layers, one folder each: [`rope`] (rope models behind one contract) and [`hoist`]
//! (wheel and slip, actuators, sensors, supervision, injected faults). [`drum`] is the one
//! stick-slip body both use.

pub(crate) mod drum;
pub mod hoist;
pub(crate) mod motion;
pub(crate) mod output;
pub(crate) mod params;
pub mod rope;

use drum::DrumState;
use hoist::{HoistData, HoistParams};
use motion::MotionLaw;
use rope::{Rope, RopeData, RopeKind};
use thiserror::Error;

pub use output::{BranchOut, CabinOut, Energy, HoistOut, Outputs, Sensed};
pub use params::{HeadRope, MAX_ROPES};
pub(crate) use params::{Params, TailFormulation, BRANCH_SIGN};

/// How the drum is driven this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// Motor torque on the drum, N m (positive raises cabin 1). What the HIL loop uses.
    Torque {
        /// Drive torque, N m.
        torque_nm: f64,
    },
    /// The drum follows the model's motion law exactly; the plant reports the torque needed.
    Prescribed,
}

/// Inputs latched for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Input {
    /// Drive.
    pub drive: Drive,
    /// Mechanical brake torque capacity acting now, N m (>= 0; 0 = released; negative is a
    /// `BadInput` fault, never silently taken as 0).
    pub brake_torque_nm: f64,
    /// What the controller under test asked for, N m, before the safety chain cut it (its
    /// last valid command's torque, whatever the plant's mode; 0 without a controller). Not
    /// used by the physics: copied to the outputs so the trace shows the request beside the
    /// torque the plant applied.
    pub commanded_torque_nm: f64,
}

impl Input {
    /// Prescribed kinematics, brake released.
    pub fn prescribed() -> Self {
        Self {
            drive: Drive::Prescribed,
            brake_torque_nm: 0.0,
            commanded_torque_nm: 0.0,
        }
    }
    /// Torque drive, brake released (the torque commanded as applied).
    pub fn torque(torque_nm: f64) -> Self {
        Self {
            drive: Drive::Torque { torque_nm },
            brake_torque_nm: 0.0,
            commanded_torque_nm: torque_nm,
        }
    }
    /// Torque drive with this brake torque (the torque commanded as applied).
    pub(crate) fn torque_braked(torque_nm: f64, brake_torque_nm: f64) -> Self {
        Self {
            drive: Drive::Torque { torque_nm },
            brake_torque_nm,
            commanded_torque_nm: torque_nm,
        }
    }
}

/// Why the plant stopped integrating. Once set, the state is frozen and every later step
/// returns the same fault (the caller decides about the safe state).
#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum PlantFault {
    /// Non-finite or exploding state, or a lost positive-definiteness (numerical instability).
    #[error("numerical fault: the rope model became unstable (non-finite or exploding state)")]
    Numerical,
    /// A branch left [min_branch_length, depth - min_branch_length]: the cabin is in the
    /// headframe or the sump.
    #[error("geometry limit: a branch left the shaft's allowed length range")]
    GeometryLimit,
    /// An input was not a finite number, or the brake torque was negative.
    #[error("bad input: drive or brake torque is not finite, or the brake torque is negative")]
    BadInput,
}

/// Everything constant about a plant run.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Physical parameters (the base an injected fault is undone to).
    pub params: Params,
    /// Rope model kind (for reports).
    pub kind: RopeKind,
    /// Resolution: modes (Galerkin) or segments (lumped), 0 for massless.
    pub(crate) resolution: usize,
    /// Rope model data.
    pub(crate) rope: Rope,
    /// Hoist-layer parameters.
    pub(crate) hoist: HoistParams,
    /// The prescribed trip.
    pub(crate) motion: MotionLaw,
    /// Tick, s.
    pub dt_s: f64,
}

/// Everything that changes: owns every buffer a step uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Data {
    /// Ticks done.
    pub(crate) tick: u64,
    /// Time, s.
    pub(crate) t_s: f64,
    /// Outputs after the last tick (or of the initial state).
    pub out: Outputs,
    /// Mechanical energy at the start, J (reference for the energy residual).
    pub initial_mechanical_j: f64,
    /// Latched fault, if any.
    pub fault: Option<PlantFault>,
    /// The drum (rope travel) coordinate, shared by every rope model.
    pub(crate) drum: DrumState,
    /// Rope model state.
    pub(crate) rope: RopeData,
    /// Hoist-layer state.
    pub hoist: HoistData,
}

impl Model {
    /// Label such as `lumped n=100` or `galerkin N=3`.
    pub(crate) fn label(&self) -> String {
        match self.kind.resolution_symbol() {
            Some(sym) => format!("{} {sym}={}", self.kind.name(), self.resolution),
            None => self.kind.name().to_string(),
        }
    }
}

impl Data {
    /// The whole hoist at rest: the rope at static equilibrium (computed by the rope model
    /// itself), drum and wheel held, the brake applied, the sensors reading that state.
    pub fn new(model: &Model) -> Self {
        let mut d = Self::rope_at_rest(model);
        hoist::start(model, &mut d);
        d
    }

    /// The rope layer at rest, for [`rope::step`] alone (batch runs): the hoist layer's
    /// outputs stay zero, since nothing steps it.
    pub fn rope_at_rest(model: &Model) -> Self {
        let mut out = Outputs::default();
        let p = &model.params;
        let mut drum = DrumState::held();
        let rope = model.rope.init(p, &model.motion, &mut drum, &mut out);
        // Holding torque the drum needs at rest (reported as the drive torque before a start).
        out.drive_torque_nm = p.static_holding_torque_nm(p.l0_m[0]);
        Self {
            tick: 0,
            t_s: 0.0,
            initial_mechanical_j: out.energy.mechanical_j(),
            out,
            fault: None,
            drum,
            rope,
            hoist: HoistData::at_rest(model),
        }
    }
}

/// Advance the whole hoist by one tick of `model.dt_s` ([`hoist::step`]: actuators, wheel and
/// rope with slip, sensors, supervision). No allocation, no I/O, no panics: a failure latches
/// a [`PlantFault`] in `data.fault` and freezes the state.
pub fn step(model: &Model, data: &mut Data, input: &Input) -> Result<(), PlantFault> {
    hoist::step(model, data, input)
}
