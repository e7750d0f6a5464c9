//! The plant model in the MuJoCo style: an immutable [`Model`] built once from the config,
//! a mutable [`State`] that owns every buffer a step needs, and an [`Input`] latched per tick.
//! [`step`] takes `(&Model, &mut State, &Input)` and does no I/O, no clock reads, no heap
//! allocation and no logging.

pub mod check;
pub mod params;

pub use check::{load as load_config, parse as parse_config};

pub use params::{Branch, Params, BRANCH_SIGN};

pub use crate::plant::{step, Drive, Input, Model, Outputs, PlantFault, State};
