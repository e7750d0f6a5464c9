//! Real-time side: absolute-deadline scheduler, lockstep (virtual-time) mode, watchdog and
//! safe state, per-phase timing and lateness histograms, recording.

pub mod busfault;
pub mod hil;
pub mod inject;
pub mod io;
pub mod record;
pub mod sched;
pub mod stats;
