//! Real-time side: the staged tick over private state ([`tick`]), its drivers ([`realtime`],
//! [`lockstep`], [`virtual_time`]) behind a [`clock::Clock`], the pacing and stall policy
//! ([`pacer`]), the command latch and watchdog ([`latch`]), plant frame encoding
//! ([`frames`]), actions and injections ([`action`]), the traits that scenarios and
//! controllers implement ([`hooks`]), the lock-free live view ([`snapshot`]), statistics,
//! recording and thread set-up.

pub mod action;
pub mod busfault;
pub mod clock;
pub(crate) mod flags;
pub(crate) mod frames;
pub mod hooks;
pub mod latch;
pub mod lockstep;
pub mod log;
pub mod pacer;
pub mod realtime;
pub mod record;
pub mod sched;
pub mod session;
pub mod snapshot;
pub(crate) mod source;
pub mod stats;
pub mod stop;
pub mod tick;
pub mod virtual_time;

pub use tick::{HilLoop, Read, TickOutcome, TickTime};
