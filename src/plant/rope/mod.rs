//! The rope layer: hoisting ropes of varying length between the wheel and the two cabins,
//! with the tail ropes below, behind one contract ([`RopeModel`]).
//!
//! Models: [`galerkin`] (the paper's Lagrange-Galerkin formulation with sine modes, or a
//! static-corrected basis), [`lumped`] (n masses joined by massless Kelvin-Voigt elements, the
//! high-fidelity model) and [`massless`] (the weightless-spring baseline).
//!
//! # The contract
//!
//! A rope model is an immutable part (built once: tables, segment length) and a mutable
//! `State` that owns every buffer its step needs. Besides its own state it is handed:
//! * the **drum coordinate** ([`DrumState`], rad, rad/s, rad/s^2, N m): the rope travel at
//!   the wheel, shared by every model, not owned by any. While the rope grips, the drum is
//!   the wheel plus the rope lying on it; while it slips, the hoist layer hands in the
//!   rope-side parameters ([`Params::rope_side`]) and drives the drum with the lining's
//!   friction torque. The model integrates it and decides stick or slip with
//!   [`DrumState::resolve`] and [`DrumState::kick`], never with its own copy;
//! * the **parameters in force** ([`StepCtx::params`], SI units): the model's, changed by an
//!   injected fault, or the rope-side set;
//! * the **input** ([`Input`]): prescribed kinematics, or a drive torque (N m, positive
//!   raises cabin 1) and a brake torque capacity (N m, >= 0; checked before the call).
//!
//! A step advances exactly one tick of [`StepCtx::dt_s`] from [`StepCtx::t_s`] and fills
//! every rope field of [`Outputs`]: `t_s`, the drum's angle, speed, acceleration, drive and
//! dry-friction torques and `drum_stuck`; per branch the nominal length, cabin-end
//! elongation and its rate, the tensions at the wheel and at the cabin (a set's sums); each
//! head rope's two tensions (`rope_tension_n`: only a model with ropes of its own, the lumped
//! chain, writes them; for the others the dispatch reports the branch as rope 0); per cabin depth,
//! velocity and acceleration; the energy terms (kinetic including the drum coordinate,
//! elastic, gravitational, and the cumulative drive, dissipation and friction work, so that
//! [`super::Energy::residual_j`] stays constant for an exact model); slack events and
//! elements; sub-steps. It leaves `Outputs::hoist` alone (that is the hoist layer's).
//!
//! It must not allocate, read a clock, log or panic; every loop in it has a bound, and a
//! bound hit, a non-finite state or an impossible parameter set returns
//! [`PlantFault::Numerical`]. [`step`] checks the outputs after every model the same way.
//!
//! A fifth model is one file implementing [`RopeModel`] and one entry in the `rope_models!`
//! registry below: its name, what sets its resolution and how it is built. The config's
//! `model.rope`, the command line's `--model` and the tests that run every model take it
//! from there (docs/architecture.md, "Add a rope model").

pub(crate) mod basis;
pub(crate) mod galerkin;
pub(crate) mod linalg;
pub(crate) mod lumped;
pub(crate) mod massless;

use super::drum::DrumState;
use super::motion::MotionLaw;
use super::output::Outputs;
use super::params::Params;
use super::{Data, Drive, Input, Model, PlantFault};

/// Most sub-steps a tick may take, in every model: beyond it the parameters in force (an
/// injected stiffness, a huge tick) cannot be integrated stably within a tick in real time,
/// and the step returns a numerical fault instead of stalling the loop.
pub(crate) const MAX_SUBSTEPS: u32 = 100_000;

/// What a rope model's step needs besides its own data and state.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepCtx<'a> {
    /// Physical parameters in force.
    pub(crate) params: &'a Params,
    /// The prescribed trip (used in [`Drive::Prescribed`]).
    pub(crate) law: &'a MotionLaw,
    /// Time at the start of the tick, s.
    pub(crate) t_s: f64,
    /// Tick length, s.
    pub(crate) dt_s: f64,
}

/// The written contract every rope model implements (see the module documentation).
pub(crate) trait RopeModel {
    /// Everything that changes, with every buffer the step needs (sized at build time).
    type State;

    /// Static equilibrium at rest with the drum held at angle 0 (`drum` is at rest on entry),
    /// computed by the model itself; fills the rope fields of `out` for that state.
    fn init(
        &self,
        prm: &Params,
        law: &MotionLaw,
        drum: &mut DrumState,
        out: &mut Outputs,
    ) -> Self::State;

    /// Advance one tick (see the contract above).
    fn step(
        &self,
        cx: &StepCtx<'_>,
        st: &mut Self::State,
        drum: &mut DrumState,
        input: &Input,
        out: &mut Outputs,
    ) -> Result<(), PlantFault>;

    /// Kinetic energy of `st` as if the drum coordinate moved at `omega_rad_s`, up to a term
    /// that does not depend on it, J. Its curvature in `omega` is the rope side's inertia in
    /// the drum coordinate: the hoist layer uses it to book the rope gripping the wheel again
    /// as an exact, momentum-keeping impact.
    fn kinetic_at(&self, prm: &Params, st: &Self::State, drum: &DrumState, omega_rad_s: f64)
        -> f64;

    /// The drum coordinate's inertia or drive torque changes at this tick boundary (slip
    /// starts or ends): a model that carries the drum's acceleration across ticks recomputes
    /// it for the parameters and torque it will be integrated with. Default: nothing to do.
    fn retarget(
        &self,
        _prm: &Params,
        _st: &mut Self::State,
        _drum: &mut DrumState,
        _torque_nm: f64,
    ) {
    }
}

/// What sets a model's resolution: the config key (and command-line flag) it reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resolution {
    /// None: the model has no discretisation.
    None,
    /// `model.modes` (`--modes`): basis functions per branch, shown as `N`.
    Modes,
    /// `model.segments` (`--segments`): elements over the shaft depth, shown as `n`.
    Segments,
}

/// Declares the rope models once. Each line is a kind: its variant, its name (config
/// `model.rope`, `--model`, reports), what it is, what sets its resolution, the resolution
/// the cross-model tests and golden traces run it at, its model type and how it is built
/// from the parameters and the resolution. Everything else follows from this list: the
/// [`RopeKind`] vocabulary (with `ALL`, names, parsing), the immutable [`Rope`] and mutable
/// [`RopeData`] enums, their dispatch to [`RopeModel`], and [`Rope::build`].
macro_rules! rope_models {
    ($($(#[$doc:meta])* $variant:ident = $name:literal, $what:literal, $res:ident, $test_res:literal
        => $model:ty, |$p:ident, $n:ident| $build:expr;)+) => {
        /// Which rope model (the registry's kinds; `model.rope` in a config).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
        pub enum RopeKind {
            $($(#[$doc])* #[serde(rename = $name)] $variant,)+
        }

        impl RopeKind {
            /// Every kind, in the registry's order.
            pub const ALL: &'static [RopeKind] = &[$(RopeKind::$variant,)+];

            /// Name as in the config (`model.rope`), the command line and reports.
            pub fn name(self) -> &'static str {
                match self { $(RopeKind::$variant => $name,)+ }
            }

            /// One line on what the model is (command-line help, docs).
            pub(crate) fn what(self) -> &'static str {
                match self { $(RopeKind::$variant => $what,)+ }
            }

            /// What sets its resolution.
            pub fn resolution(self) -> Resolution {
                match self { $(RopeKind::$variant => Resolution::$res,)+ }
            }

            /// The resolution the cross-model tests and the golden traces run it at.
            pub fn reference_resolution(self) -> usize {
                match self { $(RopeKind::$variant => $test_res,)+ }
            }

            /// Symbol of the resolution in labels: `N` modes, `n` segments, none for a
            /// model without one.
            pub(crate) fn resolution_symbol(self) -> Option<&'static str> {
                match self.resolution() {
                    Resolution::None => None,
                    Resolution::Modes => Some("N"),
                    Resolution::Segments => Some("n"),
                }
            }
        }

        /// The rope model in use: its immutable part.
        #[derive(Debug, Clone, PartialEq)]
        pub(crate) enum Rope {
            $($(#[$doc])* $variant(Box<$model>),)+
        }

        /// The rope model in use: its mutable state.
        #[derive(Debug, Clone, PartialEq)]
        pub(crate) enum RopeData {
            $($(#[$doc])* $variant(Box<<$model as RopeModel>::State>),)+
        }

        impl Rope {
            /// Build the model of `kind` for these parameters at `resolution` (ignored by a
            /// model without one).
            pub(crate) fn build(kind: RopeKind, params: &Params, resolution: usize) -> Self {
                match kind {
                    $(RopeKind::$variant => {
                        let ($p, $n): (&Params, usize) = (params, resolution);
                        let _ = ($p, $n);
                        Rope::$variant(Box::new($build))
                    })+
                }
            }

            /// [`RopeModel::init`] of the model in use.
            pub(crate) fn init(
                &self,
                prm: &Params,
                law: &MotionLaw,
                drum: &mut DrumState,
                out: &mut Outputs,
            ) -> RopeData {
                let st = match self {
                    $(Rope::$variant(m) => RopeData::$variant(Box::new(m.init(prm, law, drum, out))),)+
                };
                self.fill_rope_tensions(out);
                st
            }

            /// [`RopeModel::step`] of the model in use (a state of another model is a
            /// numerical fault, never a panic).
            pub(crate) fn step(
                &self,
                cx: &StepCtx<'_>,
                st: &mut RopeData,
                drum: &mut DrumState,
                input: &Input,
                out: &mut Outputs,
            ) -> Result<(), PlantFault> {
                let r = match (self, st) {
                    $((Rope::$variant(m), RopeData::$variant(s)) => m.step(cx, s, drum, input, out),)+
                    #[allow(unreachable_patterns)]
                    _ => Err(PlantFault::Numerical),
                };
                self.fill_rope_tensions(out);
                r
            }

            /// [`RopeModel::kinetic_at`] of the model in use.
            pub(crate) fn kinetic_at(
                &self,
                prm: &Params,
                st: &RopeData,
                drum: &DrumState,
                omega_rad_s: f64,
            ) -> f64 {
                match (self, st) {
                    $((Rope::$variant(m), RopeData::$variant(s)) => m.kinetic_at(prm, s, drum, omega_rad_s),)+
                    #[allow(unreachable_patterns)]
                    _ => f64::NAN,
                }
            }

            /// [`RopeModel::retarget`] of the model in use.
            pub(crate) fn retarget(
                &self,
                prm: &Params,
                st: &mut RopeData,
                drum: &mut DrumState,
                torque_nm: f64,
            ) {
                match (self, st) {
                    $((Rope::$variant(m), RopeData::$variant(s)) => m.retarget(prm, s, drum, torque_nm),)+
                    #[allow(unreachable_patterns)]
                    _ => {}
                }
            }
        }
    };
}

rope_models! {
    /// The paper's Lagrange-Galerkin formulation, sine modes X_i = sin((2i-1) pi x / 2l).
    Galerkin = "galerkin", "the paper's Lagrange-Galerkin sine modes", Modes, 3
        => galerkin::GalerkinModel, |_p, n| galerkin::GalerkinModel::new(basis::BasisKind::Sine, n);
    /// Galerkin with a static-correction function x/l before the paper's sines.
    GalerkinSc = "galerkin-sc", "Galerkin with the static-correction function x/l", Modes, 2
        => galerkin::GalerkinModel, |_p, n| galerkin::GalerkinModel::new(basis::BasisKind::StaticCorrected, n);
    /// n point masses joined by massless Kelvin-Voigt elements (material coordinates).
    Lumped = "lumped", "the lumped n-mass chain", Segments, 100
        => lumped::LumpedModel, |p, n| lumped::LumpedModel::new(p, n);
    /// Weightless springs; the rope moves rigidly with the wheel (classical baseline).
    Massless = "massless", "weightless springs (the classical baseline)", None, 0
        => massless::MasslessModel, |_p, _n| massless::MasslessModel;
}

impl Rope {
    /// A model with one equivalent rope per side reports its branch as rope 0 of the set; the
    /// lumped chain, which models each rope of a set, fills every rope itself.
    #[inline]
    fn fill_rope_tensions(&self, out: &mut Outputs) {
        if !matches!(self, Rope::Lumped(_)) {
            for b in 0..2 {
                let br = &out.branch[b];
                out.rope_tension_n[b][0] = [br.tension_drum_n, br.tension_cabin_n];
            }
        }
    }
}

/// Advance the rope layer alone by one tick, with the physical parameters `params` in force:
/// the model's for a batch run, the live (fault-changed) or rope-side set when the hoist layer
/// calls it. Checks the input and the outputs; a failure latches `data.fault` and freezes the
/// state. No allocation, no I/O, no panics.
pub fn step(
    model: &Model,
    params: &Params,
    data: &mut Data,
    input: &Input,
) -> Result<(), PlantFault> {
    if let Some(f) = data.fault {
        return Err(f);
    }
    let torque_ok = match input.drive {
        Drive::Torque { torque_nm } => torque_nm.is_finite(),
        Drive::Prescribed => true,
    };
    if !torque_ok || !input.brake_torque_nm.is_finite() || input.brake_torque_nm < 0.0 {
        data.fault = Some(PlantFault::BadInput);
        return Err(PlantFault::BadInput);
    }
    let cx = StepCtx {
        params,
        law: &model.motion,
        t_s: data.t_s,
        dt_s: model.dt_s,
    };
    let r = model
        .rope
        .step(&cx, &mut data.rope, &mut data.drum, input, &mut data.out);
    data.tick += 1;
    data.t_s = model.dt_s * data.tick as f64;
    let r = r.and_then(|_| check_outputs(params, &data.out));
    if let Err(f) = r {
        data.fault = Some(f);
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
