//! Whole runs in real time and lockstep, plant and controller as processes: judged by their verdicts (a run the plant declared timing-invalid is run again, never failed for the host's load).
//!
//! One test binary per layer (docs/architecture.md); run one module with
//! `cargo test --release --test e2e MODULE::`.

#[path = "../common/mod.rs"]
mod common;

/// Every test here runs plant and controller processes, in real time or in lockstep with a
/// real-time tail; two at once on a 2-core machine starve each other (measured: 12 % of a
/// real-time plant's ticks overran beside another test's trip, and a lockstep plant's 0.5 s
/// silence watchdog tripped). One at a time across the whole binary, whatever the runner's
/// thread count.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Hold this for the whole test (a test that panicked while holding it poisons nothing here).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

mod canopen_e2e;
mod e2e_socketcand;
mod realtime_e2e;
mod verdicts;
