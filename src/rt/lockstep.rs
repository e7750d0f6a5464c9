//! The lockstep (virtual-time over a bus) driver: one tick per valid command frame, every
//! plant frame published each tick with `PlantStatus` last. A result does not depend on
//! machine load. Before the first command the plant sends a presence beacon (its status)
//! every 100 ms; once armed, `hil.lockstep_silence_s` of wall-clock silence trips the
//! watchdog and [`run_lockstep_with_rest`] continues in real time until the hoist rests.
//!
//! That real-time rest must not make the result depend on the machine's load either: until a
//! frame or an action (a live injection, the console) arrives in it, no input of the plant is timed (the watchdog has tripped, the plant
//! steps one fixed tick at a time), so a host stall there cannot change what the plant does.
//! Its stalls are counted apart (`tail_stalls`, `tail_max_stall_us`, `tail_missed_cycles`)
//! and leave the run timing-valid; the first such input makes the rest timed again,
//! and its stalls so far count as any stall. Under `hil.stall_policy = "trip"` a stall opens
//! the safety circuit, which changes the physics: every stall counts.

use super::clock::Clock;
use super::hooks::TickHooks;
use super::pacer::PacerConfig;
use super::realtime::run_realtime;
use super::stop::{StopCheck, StopWhen};
use super::tick::{HilLoop, Read, TickOutcome, TickTime};
use crate::can::Bus;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How a lockstep run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockstepEnd {
    /// A stop condition was met.
    Stopped,
    /// The controller went silent: the watchdog tripped; continue in real time.
    Silence,
}

/// Run in lockstep until a stop condition or controller silence; after silence, real time
/// until the hoist rests on its brake (at most a minute of plant time, never past
/// `when.max_ticks`), its stalls untimed until an input arrives (the module's text).
pub fn run_lockstep_with_rest<B: Bus, H: TickHooks, C: Clock>(
    lp: &mut HilLoop<B, H>,
    clock: &C,
    pacing: PacerConfig,
    spin_ns: u64,
    stop: &AtomicBool,
    when: StopWhen,
) -> LockstepEnd {
    let silence = Duration::from_nanos(lp.settings().lockstep_silence_ns);
    let end = run_lockstep(lp, clock, silence, stop, when);
    if end == LockstepEnd::Silence {
        let rest = StopWhen {
            max_ticks: Some(
                (lp.ticks() + (60.0 / lp.model().dt_s) as u64)
                    .min(when.max_ticks.unwrap_or(u64::MAX)),
            ),
            safe_and_held_s: when.safe_and_held_s.or(Some(1.0)),
        };
        lp.begin_untimed_rest();
        run_realtime(lp, clock, pacing, spin_ns, stop, rest);
        lp.end_untimed_rest();
    }
    end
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
