//! The real-time side: the tick's policies with a fake clock, the loop, bus faults, recording and replay, command authority.
//!
//! One test binary per layer (docs/architecture.md); run one module with
//! `cargo test --release --test rt MODULE::`.

#[path = "../common/mod.rs"]
mod common;

mod access;
mod faults;
mod hil_loop;
mod recording;
mod rt_policies;
