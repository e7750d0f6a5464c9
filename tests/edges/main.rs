//! The binary's edges: the commands end to end, config errors, exports, the FMU, and the one shared build.
//!
//! One test binary per layer (docs/architecture.md); run one module with
//! `cargo test --release --test edges MODULE::`.

#[path = "../common/mod.rs"]
mod common;

mod cli;
mod config_errors;
mod export;
mod fmu;
mod one_build;
mod package;
