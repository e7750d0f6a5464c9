//! Real-time pacing: absolute deadlines, overruns, catch-up and the stall policy, as one pure
//! state machine over a clock reading, so each policy is tested with a fake clock.
//!
//! Vocabulary (README "Loop statistics" defines these once):
//! * **overrun**: a tick that ended after the next tick's deadline;
//! * **catch-up tick**: a tick that started a whole period or more behind its deadline and so
//!   ran back to back with the one before, to bring plant time back to the wall clock;
//! * **missed cycle**: a deadline skipped without a tick (beyond [`PacerConfig::max_catch_up`]);
//! * **stall**: a wall-clock gap between two tick starts longer than the period plus
//!   [`PacerConfig::max_stall_ns`]: the loop could not run (host stall, SIGSTOP, debugger).
//!
//! The watchdog never counts time the loop was not running against the controller: each
//! tick is credited with the wall time since the previous tick start, but at most two periods
//! ([`TickPlan::listened_ns`]). Catch-up ticks, run microseconds apart, credit microseconds.

use crate::model::settings::LoopSettings;
pub(crate) use crate::model::settings::StallPolicy;

/// Pacing settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PacerConfig {
    /// Tick period, ns.
    pub period_ns: u64,
    /// Most missed deadlines caught up back to back; the rest are skipped (missed cycles).
    pub(crate) max_catch_up: u64,
    /// A gap between tick starts longer than the period plus this is a stall, ns.
    pub(crate) max_stall_ns: u64,
    /// What a stall does.
    pub(crate) policy: StallPolicy,
}

impl PacerConfig {
    /// The pacing of these loop settings.
    pub fn of(s: &LoopSettings) -> Self {
        Self {
            period_ns: s.period_ns,
            max_catch_up: s.max_catch_up_ticks,
            max_stall_ns: s.max_stall_ns,
            policy: s.stall_policy,
        }
    }
}

/// A stall the loop just woke from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stall {
    /// Its length: the gap between tick starts beyond one period, ns.
    pub ns: u64,
    /// Deadlines skipped because of it (beyond the catch-up limit, or all of it when paused).
    pub skipped: u64,
    /// Plant time stood still for it (policy `Pause`), ns.
    pub paused_ns: u64,
}

/// The plan of the tick about to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct TickPlan {
    /// The tick's nominal time (deadline) on the monotonic clock, ns: it reads frames that had
    /// arrived by then.
    pub(crate) deadline_ns: u64,
    /// How late it starts, ns.
    pub(crate) late_ns: u64,
    /// It runs a whole period or more behind its deadline (back to back).
    pub(crate) catch_up: bool,
    /// Time since the previous tick started that the watchdog credits, ns.
    pub(crate) listened_ns: u64,
    /// The loop just woke from a stall.
    pub(crate) stall: Option<Stall>,
    /// Deadlines skipped before this tick (missed cycles).
    pub(crate) skipped: u64,
}

/// The pacing state.
#[derive(Debug, Clone)]
pub(crate) struct Pacer {
    cfg: PacerConfig,
    next_ns: u64,
    prev_start_ns: Option<u64>,
}

impl Pacer {
    /// First deadline one period after `now_ns`.
    pub(crate) fn new(cfg: PacerConfig, now_ns: u64) -> Self {
        let cfg = PacerConfig {
            period_ns: cfg.period_ns.max(1),
            ..cfg
        };
        Self {
            next_ns: now_ns + cfg.period_ns,
            cfg,
            prev_start_ns: None,
        }
    }

    /// The deadline to wait for.
    pub(crate) fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }

    /// A tick starts at `now_ns` (after the wait): decide its deadline, lateness, catch-up,
    /// watchdog credit and any stall, and move the next deadline on.
    pub(crate) fn start(&mut self, now_ns: u64) -> TickPlan {
        let p = self.cfg.period_ns;
        let gap = self.prev_start_ns.map(|s| now_ns.saturating_sub(s));
        let mut stall = None;
        let mut skipped = 0;
        if let Some(g) = gap {
            let beyond = g.saturating_sub(p);
            if beyond > self.cfg.max_stall_ns {
                let mut st = Stall {
                    ns: beyond,
                    skipped: 0,
                    paused_ns: 0,
                };
                if self.cfg.policy == StallPolicy::Pause && now_ns > self.next_ns {
                    // Plant time stands still: this tick runs now as if on time.
                    st.paused_ns = now_ns - self.next_ns;
                    self.next_ns = now_ns;
                }
                stall = Some(st);
            }
        }
        // Deadlines more than the catch-up limit behind are skipped.
        if now_ns > self.next_ns {
            let behind = (now_ns - self.next_ns) / p;
            if behind > self.cfg.max_catch_up {
                skipped = behind - self.cfg.max_catch_up;
                self.next_ns += skipped * p;
                if let Some(s) = stall.as_mut() {
                    s.skipped = skipped;
                }
            }
        }
        let deadline = self.next_ns;
        let late = now_ns.saturating_sub(deadline);
        let listened = gap.map_or(p, |g| g.min(2 * p));
        self.prev_start_ns = Some(now_ns);
        self.next_ns += p;
        TickPlan {
            deadline_ns: deadline,
            late_ns: late,
            catch_up: late >= p,
            listened_ns: listened,
            stall,
            skipped,
        }
    }

    /// The tick ended at `now_ns`: an overrun if that is after the next deadline.
    pub(crate) fn finish(&self, now_ns: u64) -> bool {
        now_ns > self.next_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn pacer(policy: StallPolicy) -> Pacer {
        Pacer::new(
            PacerConfig {
                period_ns: MS,
                max_catch_up: 500,
                max_stall_ns: 50 * MS,
                policy,
            },
            0,
        )
    }

    #[test]
    fn on_time_ticks_credit_their_period_and_are_not_catch_up() {
        let mut p = pacer(StallPolicy::CatchUp);
        for k in 1..=10u64 {
            let t = p.start(k * MS + 5_000);
            assert_eq!(t.deadline_ns, k * MS);
            assert_eq!(t.late_ns, 5_000);
            assert!(!t.catch_up && t.stall.is_none() && t.skipped == 0);
            assert_eq!(t.listened_ns, MS);
            assert!(!p.finish(k * MS + 20_000));
        }
    }

    #[test]
    fn a_short_overrun_catches_up_without_a_stall_and_counts_ticks_once() {
        let mut p = pacer(StallPolicy::CatchUp);
        p.start(MS);
        // The next wake is 10 ms late: 10 deadlines behind, below the 50 ms stall limit.
        let t = p.start(12 * MS);
        assert!(t.stall.is_none());
        assert!(t.catch_up);
        assert_eq!(t.listened_ns, 2 * MS, "credit capped at two periods");
        let mut catch_up = 1;
        let mut now = 12 * MS;
        loop {
            now += 1_000; // a tick costs 1 us
            let t = p.start(now);
            if !t.catch_up {
                break;
            }
            catch_up += 1;
            assert_eq!(
                t.listened_ns, 1_000,
                "back-to-back ticks credit what they took"
            );
        }
        assert_eq!(catch_up, 10, "one per missed deadline");
    }

    #[test]
    fn a_stall_is_flagged_once_and_caught_up_within_the_limit() {
        let mut p = pacer(StallPolicy::CatchUp);
        p.start(MS);
        let t = p.start(MS + 300 * MS);
        let s = t.stall.expect("a 300 ms gap is a stall");
        assert_eq!(s.ns, 299 * MS);
        assert_eq!((s.skipped, s.paused_ns), (0, 0));
        assert_eq!(
            t.deadline_ns,
            2 * MS,
            "the first missed deadline runs first"
        );
        let mut now = 301 * MS;
        let mut n = 1;
        loop {
            now += 500;
            let t = p.start(now);
            assert!(t.stall.is_none(), "catching up is not a new stall");
            if !t.catch_up {
                break;
            }
            n += 1;
        }
        assert_eq!(n, 299);
    }

    #[test]
    fn a_stall_beyond_the_catch_up_limit_skips_the_rest() {
        let mut p = pacer(StallPolicy::CatchUp);
        p.start(MS);
        // Deadlines 2..=2000 ms are behind, 2001 ms is now: keep the last 500 behind.
        let t = p.start(2001 * MS);
        assert_eq!(t.skipped, 1499);
        assert_eq!(t.stall.unwrap().skipped, 1499);
        assert_eq!(t.deadline_ns, 1501 * MS);
        assert_eq!(t.late_ns, 500 * MS);
    }

    #[test]
    fn pause_stops_plant_time_instead_of_catching_up() {
        let mut p = pacer(StallPolicy::Pause);
        p.start(MS);
        let t = p.start(301 * MS);
        let s = t.stall.unwrap();
        assert_eq!(s.paused_ns, 299 * MS);
        assert_eq!(t.deadline_ns, 301 * MS);
        assert!(!t.catch_up);
        assert_eq!(p.next_deadline_ns(), 302 * MS);
    }
}
