//! The real-time driver: absolute deadlines on a [`Clock`], the [`Pacer`]'s overrun, catch-up
//! and stall policy, frames read up to each tick's deadline. With [`super::clock::FakeClock`]
//! the same driver runs deterministically in tests.

use super::clock::Clock;
use super::hooks::TickHooks;
use super::pacer::{Pacer, PacerConfig};
use super::stats::Counters;
use super::stop::{StopCheck, StopWhen};
use super::tick::{HilLoop, Read, TickTime};
use crate::can::Bus;
use std::sync::atomic::AtomicBool;

/// Run in real time until a stop condition. `spin_ns` is clamped to a quarter period: a
/// SCHED_FIFO thread that never sleeps (spin >= period, e.g. 100 us at 10 kHz) is stopped by
/// RT throttling for ~50 ms each second (measured).
pub fn run_realtime<B: Bus, H: TickHooks, C: Clock>(
    lp: &mut HilLoop<B, H>,
    clock: &C,
    pacing: PacerConfig,
    spin_ns: u64,
    stop: &AtomicBool,
    when: StopWhen,
) {
    let spin_ns = spin_ns.min(pacing.period_ns / 4);
    let mut pacer = Pacer::new(pacing, clock.now_ns());
    let mut check = StopCheck::new(when);
    loop {
        clock.wait_until(pacer.next_deadline_ns(), spin_ns);
        let plan = pacer.start(clock.now_ns());
        let t = TickTime {
            read: Read::UpTo(plan.deadline_ns),
            listened_ns: plan.listened_ns,
            late_ns: Some(plan.late_ns),
            catch_up: plan.catch_up,
            skipped: plan.skipped,
            stall: plan.stall,
            force_publish: false,
        };
        lp.tick(&t, clock);
        if pacer.finish(clock.now_ns()) {
            Counters::add(&lp.counters().overruns, 1);
        }
        if check.now(lp, stop) {
            break;
        }
    }
    lp.publish_stats();
}
