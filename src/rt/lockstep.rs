//! The lockstep (virtual-time over a bus) driver: one tick per valid command frame, every
//! plant frame published each tick with `PlantStatus` last. A result does not depend on
//! machine load. Before the first command the plant sends a presence beacon (its status)
//! every 100 ms; once armed, `hil.lockstep_silence_s` of wall-clock silence trips the
//! watchdog and the caller continues in real time.

use super::clock::Clock;
use super::hooks::TickHooks;
use super::stop::{StopCheck, StopWhen};
use super::tick::{HilLoop, Read, TickOutcome, TickTime};
use crate::can::Bus;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How a lockstep run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LockstepEnd {
    /// A stop condition was met.
    Stopped,
    /// The controller went silent: the watchdog tripped; continue in real time.
    Silence,
}

/// Run in lockstep until a stop condition or controller silence.
pub(crate) fn run_lockstep<B: Bus, H: TickHooks, C: Clock>(
    lp: &mut HilLoop<B, H>,
    clock: &C,
    silence: Duration,
    stop: &AtomicBool,
    when: StopWhen,
) -> LockstepEnd {
    let mut check = StopCheck::new(when);
    loop {
        let armed = lp.latch_state().armed;
        let wait = if armed {
            silence
        } else {
            Duration::from_millis(100)
        };
        let t = TickTime {
            read: Read::OneCommand(wait),
            listened_ns: 0, // the wall-clock silence below is the watchdog here
            late_ns: None,
            catch_up: false,
            skipped: 0,
            stall: None,
            force_publish: true,
        };
        if lp.tick(&t, clock) == TickOutcome::NoCommand {
            if stop.load(Ordering::Relaxed) {
                return LockstepEnd::Stopped;
            }
            if armed {
                lp.trip_watchdog();
                return LockstepEnd::Silence;
            }
            lp.publish_status_only(); // presence beacon while waiting for the first command
            continue;
        }
        if lp.ticks().is_multiple_of(1000) {
            lp.publish_stats();
        }
        if check.now(lp, stop) {
            lp.publish_stats();
            return LockstepEnd::Stopped;
        }
    }
}
