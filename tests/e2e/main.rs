//! Whole runs in real time and lockstep, plant and controller as processes: judged by their verdicts (a run the plant declared timing-invalid is run again, never failed for the host's load).
//!
//! One test binary per layer (docs/architecture.md); run one module with
//! `cargo test --release --test e2e MODULE::`.

#[path = "../common/mod.rs"]
mod common;

mod canopen_e2e;
mod e2e_socketcand;
mod realtime_e2e;
mod verdicts;
