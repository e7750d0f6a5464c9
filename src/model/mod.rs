//! The one reader of the TOML schema for the plant: [`build`] turns a validated [`Config`]
//! into a [`plant::Model`] of the plant's own types (parameters, rope model, hoist-layer
//! limits, motion law), so physics never imports the schema. [`check`] refuses configs that
//! are well-formed key by key but describe a hoist that cannot work.

pub mod check;
pub mod cost;
pub mod hoist;
pub mod params;
pub mod settings;

pub use check::{check as check_config, load as load_config, parse as parse_config};
pub use params::params;

use crate::config::{Config, MotionLawKind, RopeModelKind, TripConfig};
use crate::plant::motion::{LawKind, MotionLaw, TripSpec};
use crate::plant::rope::{galerkin, lumped, massless, Rope, RopeKind};
use crate::plant::{self, rope::basis::BasisKind};

/// Build the plant model of a validated configuration.
pub fn build(cfg: &Config) -> plant::Model {
    let params = params(cfg);
    let (kind, rope, resolution) = match cfg.model.rope {
        RopeModelKind::Galerkin => (
            RopeKind::Galerkin,
            Rope::Galerkin(Box::new(galerkin::GalerkinModel::new(
                BasisKind::Sine,
                cfg.model.modes,
            ))),
            cfg.model.modes,
        ),
        RopeModelKind::GalerkinSc => (
            RopeKind::GalerkinSc,
            Rope::Galerkin(Box::new(galerkin::GalerkinModel::new(
                BasisKind::StaticCorrected,
                cfg.model.modes,
            ))),
            cfg.model.modes,
        ),
        RopeModelKind::Lumped => (
            RopeKind::Lumped,
            Rope::Lumped(Box::new(lumped::LumpedModel::new(
                &params,
                cfg.model.segments,
            ))),
            cfg.model.segments,
        ),
        RopeModelKind::Massless => (
            RopeKind::Massless,
            Rope::Massless(Box::new(massless::MasslessModel)),
            0,
        ),
    };
    plant::Model {
        hoist: hoist::hoist_params(cfg, &params),
        params,
        kind,
        resolution,
        rope,
        motion: motion_law(&cfg.trip),
        dt_s: cfg.sim.dt_s,
    }
}

/// The plant's motion law of a configured trip.
pub fn motion_law(t: &TripConfig) -> MotionLaw {
    MotionLaw::new(&TripSpec {
        law: match t.law {
            MotionLawKind::Trapezoid => LawKind::Trapezoid,
            MotionLawKind::Sine => LawKind::Sine,
            MotionLawKind::SCurve => LawKind::SCurve,
        },
        start_depth1_m: t.start_depth1_m,
        target_depth1_m: t.target_depth1_m,
        acceleration_m_s2: t.acceleration_m_s2,
        max_speed_m_s: t.max_speed_m_s,
        jerk_m_s3: t.jerk_m_s3,
        start_delay_s: t.start_delay_s,
    })
}
