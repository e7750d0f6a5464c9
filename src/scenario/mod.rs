//! Commissioning rehearsals: scripted fault injection and automated expectations.
//!
//! A scenario file ([`mod@file`]) names a shaft, how the reference controller drives, events that
//! fire at a time, a depth or a condition ([`event`]), and expectations ([`expect`]). The
//! [`engine`] runs inside the HIL loop's tick without allocating; the [`runner`] closes the
//! loop with the reference controller in virtual time and writes the [`report`]. A campaign
//! file expands into cases ([`sweep`]); a runner takes its share ([`shard`]).

pub(crate) mod engine;
pub mod event;
pub(crate) mod expect;
pub mod file;
pub(crate) mod junit;
pub mod live;
pub mod report;
pub mod runner;
pub(crate) mod shard;
pub mod signal;
#[cfg(target_os = "linux")]
pub mod socket;
pub(crate) mod sweep;

pub use engine::EventEngine;
pub use file::{Scenario, ScenarioError};
