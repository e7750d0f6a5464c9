//! The plant: physics validated against closed forms, energy balance, convergence and cross-model agreement; golden traces; the drum and brake; numerical faults; property tests.
//!
//! One test binary per layer (docs/architecture.md); run one module with
//! `cargo test --release --test plant MODULE::`.

#[path = "../common/mod.rs"]
mod common;

mod drum_brake;
mod lumped_imex;
mod lumped_termination;
mod numerical_fault;
mod plant_golden;
mod prop_plant;
mod rope_set;
mod validation_convergence;
mod validation_energy;
mod validation_static_and_frequency;
