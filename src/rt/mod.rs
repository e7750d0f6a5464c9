//! Real-time side: absolute-deadline scheduler, lockstep (virtual-time) mode, watchdog and
//! safe state, per-phase timing and lateness histograms, recording.

pub mod hil;
pub mod io;
pub mod record;
pub mod sched;
pub mod stats;
