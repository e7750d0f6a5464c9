//! hoistsim: a hardware-in-the-loop plant simulator of a deep-mine friction (Koepe) hoist.
//!
//! Layers: [`config`] (TOML, validated) -> [`model`] (immutable parameters, plant state) ->
//! [`plant`] (rope models, drum, brake, motion laws) -> [`sim`] (batch runs, traces,
//! summaries, plots) and [`analysis`] (closed forms used by `check` and the validation).
#![deny(missing_docs)]
// Numerical kernels index several same-length arrays in one loop; iterator chains would
// obscure the equations they transcribe.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod app;
pub mod can;
pub mod config;
pub mod console;
pub mod controller;
pub mod fmu;
pub mod model;
pub mod plant;
pub mod provenance;
pub mod record;
pub mod rt;
pub mod scenario;
pub mod sim;
pub mod xml;
