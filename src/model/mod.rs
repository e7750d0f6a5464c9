//! The one reader of the TOML schema for the plant: [`build`] turns a validated [`Config`]
//! into a [`plant::Model`] of the plant's own types (parameters, rope model, hoist-layer
//! limits, motion law), so physics never imports the schema. [`check`] refuses configs that
//! are well-formed key by key but describe a hoist that cannot work.

pub(crate) mod check;
pub(crate) mod compliance;
pub(crate) mod cost;
pub(crate) mod hoist;
pub(crate) mod params;
pub mod settings;

pub use check::{check as check_config, load as load_config, parse as parse_config};
pub use params::params;

use crate::config::{Config, MotionLawKind, TripConfig};
use crate::plant;
use crate::plant::motion::{LawKind, MotionLaw, TripSpec};
use crate::plant::rope::{Resolution, Rope};

/// Build the plant model of a validated configuration.
pub fn build(cfg: &Config) -> plant::Model {
    let params = params(cfg);
    let kind = cfg.model.rope;
    let resolution = match kind.resolution() {
        Resolution::None => 0,
        Resolution::Modes => cfg.model.modes,
        Resolution::Segments => cfg.model.segments,
    };
    let rope = match Rope::build(kind, &params, resolution) {
        Rope::Lumped(m) => Rope::Lumped(Box::new(m.with_integrator(cfg.model.integrator))),
        other => other,
    };
    plant::Model {
        hoist: hoist::hoist_params(cfg, &params),
        rope,
        params,
        kind,
        resolution,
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
