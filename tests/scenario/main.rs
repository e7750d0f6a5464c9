//! Rehearsals and operators: scenarios, live injection and its socket, the console, hardening against careless and hostile input.
//!
//! One test binary per layer (docs/architecture.md); run one module with
//! `cargo test --release --test scenario MODULE::`.

#[path = "../common/mod.rs"]
mod common;

mod campaigns;
mod console;
mod hardening;
mod inject;
mod inject_security;
mod scenarios;
