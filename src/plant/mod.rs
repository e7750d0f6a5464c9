//! The plant: drum, brake, ropes and cabins behind one interface. Every rope model takes
//! the same [`Input`] and fills the same [`Outputs`], so models can be compared in one run.
//!
//! Rope models: [`galerkin`] (the paper's formulation, sine modes, or a static-corrected
//! basis), [`lumped`] (n masses joined by massless Kelvin-Voigt elements, the high-fidelity
//! model) and [`massless`] (the weightless-spring baseline).

pub mod actuator;
pub mod basis;
pub mod drum;
pub mod faults;
pub mod galerkin;
pub mod hoist;
pub mod linalg;
pub mod lumped;
pub mod massless;
pub mod motion;
pub mod output;
pub mod sensors;
pub mod supervision;
pub mod traction;

use crate::config::{Config, RopeModelKind};
use crate::model::params::Params;
use motion::MotionLaw;
use thiserror::Error;

pub use output::{BranchOut, CabinOut, Energy, HoistOut, Outputs, Sensed};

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
}

impl Input {
    /// Prescribed kinematics, brake released.
    pub fn prescribed() -> Self {
        Self {
            drive: Drive::Prescribed,
            brake_torque_nm: 0.0,
        }
    }
    /// Torque drive, brake released.
    pub fn torque(torque_nm: f64) -> Self {
        Self {
            drive: Drive::Torque { torque_nm },
            brake_torque_nm: 0.0,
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

/// What a rope model's step needs besides its own data and state.
#[derive(Debug, Clone, Copy)]
pub struct StepCtx<'a> {
    /// Physical parameters.
    pub params: &'a Params,
    /// The prescribed trip (used in [`Drive::Prescribed`]).
    pub law: &'a MotionLaw,
    /// Time at the start of the tick, s.
    pub t_s: f64,
    /// Tick length, s.
    pub dt_s: f64,
}

/// Immutable per-model data.
#[derive(Debug, Clone, PartialEq)]
pub enum RopeModel {
    /// Lagrange-Galerkin.
    Galerkin(Box<galerkin::GalerkinModel>),
    /// Lumped masses.
    Lumped(lumped::LumpedModel),
    /// Weightless springs.
    Massless(massless::MasslessModel),
}

/// Mutable per-model state.
#[derive(Debug, Clone, PartialEq)]
pub enum RopeState {
    /// Lagrange-Galerkin.
    Galerkin(Box<galerkin::GalerkinState>),
    /// Lumped masses.
    Lumped(Box<lumped::LumpedState>),
    /// Weightless springs.
    Massless(Box<massless::MasslessState>),
}

/// Everything immutable about a plant run.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Physical parameters.
    pub params: Params,
    /// Rope model kind (for reports).
    pub kind: RopeModelKind,
    /// Resolution: modes (Galerkin) or segments (lumped), 0 for massless.
    pub resolution: usize,
    /// Rope model data.
    pub rope: RopeModel,
    /// The prescribed trip.
    pub motion: MotionLaw,
    /// Tick, s.
    pub dt_s: f64,
}

/// Mutable plant state: owns every buffer a step uses.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Ticks done.
    pub tick: u64,
    /// Time, s.
    pub t_s: f64,
    /// Outputs after the last tick (or of the initial state).
    pub out: Outputs,
    /// Mechanical energy at the start, J (reference for the energy residual).
    pub initial_mechanical_j: f64,
    /// Latched fault, if any.
    pub fault: Option<PlantFault>,
    /// Rope model state.
    pub rope: RopeState,
}

impl State {
    /// Set the rope model's drum (rope travel) speed: the rope grips the wheel again after a
    /// slip and both move at their common speed, rad/s.
    pub fn set_rope_speed_rad_s(&mut self, omega: f64) {
        match &mut self.rope {
            RopeState::Galerkin(s) => s.set_drum_speed_rad_s(omega),
            RopeState::Lumped(s) => s.set_drum_speed_rad_s(omega),
            RopeState::Massless(s) => s.set_drum_speed_rad_s(omega),
        }
        self.out.drum_speed_rad_s = omega;
    }

    /// The drum coordinate's inertia or drive torque changes at this tick boundary (slip
    /// starts or ends): let a model that carries its acceleration across ticks recompute it.
    pub fn retarget_drum(&mut self, params: &Params, torque_nm: f64) {
        if let RopeState::Lumped(s) = &mut self.rope {
            s.retarget_drum(params, torque_nm);
        }
    }
}

impl Model {
    /// Kinetic energy of `state` as if its drum (rope travel) coordinate moved at `omega`,
    /// with parameters `params`, up to a term that does not depend on `omega`, J. Used to make
    /// the rope gripping the wheel again an exactly booked, momentum-keeping impact.
    pub fn rope_kinetic_at(&self, params: &Params, state: &State, omega: f64) -> f64 {
        match (&self.rope, &state.rope) {
            (RopeModel::Galerkin(m), RopeState::Galerkin(s)) => m.kinetic_at(params, s, omega),
            (RopeModel::Lumped(_), _) => {
                0.5 * params.wheel_and_rope_inertia_kg_m2() * omega * omega
            }
            _ => massless::MasslessModel::drum_kinetic_at(params, omega),
        }
    }

    /// Build from a validated configuration.
    pub fn new(cfg: &Config) -> Self {
        let params = Params::from_config(cfg);
        let dt = cfg.sim.dt_s;
        let (rope, resolution) = match cfg.model.rope {
            RopeModelKind::Galerkin => (
                RopeModel::Galerkin(Box::new(galerkin::GalerkinModel::new(
                    basis::BasisKind::Sine,
                    cfg.model.modes,
                ))),
                cfg.model.modes,
            ),
            RopeModelKind::GalerkinSc => (
                RopeModel::Galerkin(Box::new(galerkin::GalerkinModel::new(
                    basis::BasisKind::StaticCorrected,
                    cfg.model.modes,
                ))),
                cfg.model.modes,
            ),
            RopeModelKind::Lumped => (
                RopeModel::Lumped(lumped::LumpedModel::new(&params, cfg.model.segments, dt)),
                cfg.model.segments,
            ),
            RopeModelKind::Massless => (
                RopeModel::Massless(massless::MasslessModel::new(&params, dt)),
                0,
            ),
        };
        Self {
            params,
            kind: cfg.model.rope,
            resolution,
            rope,
            motion: MotionLaw::from_trip(&cfg.trip),
            dt_s: dt,
        }
    }

    /// Label such as `lumped n=100` or `galerkin N=3`.
    pub fn label(&self) -> String {
        match self.rope {
            RopeModel::Galerkin(_) => format!("{} N={}", self.kind.name(), self.resolution),
            RopeModel::Lumped(_) => format!("{} n={}", self.kind.name(), self.resolution),
            RopeModel::Massless(_) => self.kind.name().to_string(),
        }
    }

    /// The state at static equilibrium, at rest, drum held, computed by the model itself.
    pub fn initial_state(&self) -> State {
        let mut out = Outputs::default();
        let p = &self.params;
        let rope = match &self.rope {
            RopeModel::Galerkin(m) => {
                let s = m.init_state(p);
                m.initial_outputs(p, &self.motion, &s, &mut out);
                RopeState::Galerkin(Box::new(s))
            }
            RopeModel::Lumped(m) => {
                let mut s = m.init_state(p);
                m.refresh(p, &mut s);
                m.fill_outputs(p, &s, 0.0, &mut out);
                RopeState::Lumped(Box::new(s))
            }
            RopeModel::Massless(m) => {
                let s = m.init_state(p);
                m.fill_outputs(p, &s, 0.0, &mut out);
                RopeState::Massless(Box::new(s))
            }
        };
        // Holding torque the drum needs at rest (reported as the drive torque before a start).
        out.drive_torque_nm = p.static_holding_torque_nm(p.l0_m[0]);
        State {
            tick: 0,
            t_s: 0.0,
            initial_mechanical_j: out.energy.mechanical_j(),
            out,
            fault: None,
            rope,
        }
    }
}

/// Advance the plant by one tick of `model.dt_s`. No allocation, no I/O, no panics: a
/// failure latches a [`PlantFault`] and freezes the state.
pub fn step(model: &Model, state: &mut State, input: &Input) -> Result<(), PlantFault> {
    step_with(model, &model.params, state, input)
}

/// [`step`] with the physical parameters in force now (`params` instead of `model.params`):
/// the hoist layer passes a copy changed by an injected fault (payload, rope stiffness) or
/// the rope-side parameters while the rope slips on the wheel. The discretisation (basis,
/// segments, sub-steps) stays the model's.
pub fn step_with(
    model: &Model,
    params: &Params,
    state: &mut State,
    input: &Input,
) -> Result<(), PlantFault> {
    if let Some(f) = state.fault {
        return Err(f);
    }
    let torque_ok = match input.drive {
        Drive::Torque { torque_nm } => torque_nm.is_finite(),
        Drive::Prescribed => true,
    };
    if !torque_ok || !input.brake_torque_nm.is_finite() || input.brake_torque_nm < 0.0 {
        state.fault = Some(PlantFault::BadInput);
        return Err(PlantFault::BadInput);
    }
    let p = params;
    let cx = StepCtx {
        params: p,
        law: &model.motion,
        t_s: state.t_s,
        dt_s: model.dt_s,
    };
    let out = &mut state.out;
    let r = match (&model.rope, &mut state.rope) {
        (RopeModel::Galerkin(m), RopeState::Galerkin(s)) => m.step(&cx, s, input, out),
        (RopeModel::Lumped(m), RopeState::Lumped(s)) => m.step(&cx, s, input, out),
        (RopeModel::Massless(m), RopeState::Massless(s)) => m.step(&cx, s, input, out),
        _ => Err(PlantFault::Numerical),
    };
    state.tick += 1;
    state.t_s = model.dt_s * state.tick as f64;
    let r = r.and_then(|_| check_outputs(p, &state.out));
    if let Err(f) = r {
        state.fault = Some(f);
    }
    r
}

fn check_outputs(p: &Params, o: &Outputs) -> Result<(), PlantFault> {
    let mut finite = o.drum_angle_rad.is_finite()
        && o.drum_speed_rad_s.is_finite()
        && o.drive_torque_nm.is_finite();
    for b in 0..2 {
        let br = &o.branch[b];
        finite &= br.elongation_m.is_finite()
            && br.tension_drum_n.is_finite()
            && br.tension_cabin_n.is_finite()
            && o.cabin[b].velocity_m_s.is_finite();
        // A stretch beyond 5 % strain is far past rope failure: the integration exploded.
        // (A large negative elongation is a slack rope, which is physics, not a fault.)
        finite &= br.elongation_m < 0.05 * br.length_m.max(1.0) + 1.0;
    }
    if !finite {
        return Err(PlantFault::Numerical);
    }
    let lo = p.min_branch_m;
    let hi = p.depth_m - p.min_branch_m;
    for b in 0..2 {
        let l = o.branch[b].length_m;
        // Nominal length outside the shaft, or a cabin thrown above the wheel on a slack rope.
        if !(lo - 1e-9..=hi + 1e-9).contains(&l) || o.cabin[b].depth_m < 0.0 {
            return Err(PlantFault::GeometryLimit);
        }
    }
    Ok(())
}
