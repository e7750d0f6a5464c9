//! The loop's clock: monotonic nanoseconds and an absolute-deadline wait. The real clock is
//! CLOCK_MONOTONIC with `clock_nanosleep(TIMER_ABSTIME)` to `spin` before the deadline and
//! then a busy wait (on this VM p99 wake-up lateness ~7 us, where sleeping to the deadline
//! gives 54-75 us). [`FakeClock`] is a settable clock for tests of the pacing, stall and
//! watchdog policies: waiting jumps to the deadline, and a test can script stalls.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// A monotonic clock the drivers wait on.
pub trait Clock {
    /// Now, ns (monotonic; the same clock as [`crate::can::Frame::rx_ns`]).
    fn now_ns(&self) -> u64;
    /// Return at or after `deadline_ns` (at once if it has passed), waking `spin_ns` early
    /// and spinning.
    fn wait_until(&self, deadline_ns: u64, spin_ns: u64);
}

/// CLOCK_MONOTONIC.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    #[inline]
    fn now_ns(&self) -> u64 {
        crate::can::frame::monotonic_ns()
    }
    #[inline]
    fn wait_until(&self, deadline_ns: u64, spin_ns: u64) {
        wait_until(deadline_ns, spin_ns);
    }
}

/// Sleep until `deadline_ns` (absolute, CLOCK_MONOTONIC), waking `spin_ns` early and spinning.
/// Returns the lateness after the deadline, ns (0 if woken exactly on time).
#[inline]
pub(crate) fn wait_until(deadline_ns: u64, spin_ns: u64) -> u64 {
    let now = crate::can::frame::monotonic_ns;
    let wake = deadline_ns.saturating_sub(spin_ns);
    #[cfg(not(target_os = "linux"))]
    if now() < wake {
        std::thread::sleep(std::time::Duration::from_nanos(wake - now()));
    }
    #[cfg(target_os = "linux")]
    if now() < wake {
        let ts = libc::timespec {
            tv_sec: (wake / 1_000_000_000) as libc::time_t,
            tv_nsec: (wake % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: absolute sleep on a valid timespec; EINTR just ends the sleep early.
        unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            );
        }
    }
    loop {
        let t = now();
        if t >= deadline_ns {
            return t - deadline_ns;
        }
        std::hint::spin_loop();
    }
}

/// A clock for tests: time moves only when a driver waits (to the deadline) or a test
/// advances it; scripted stalls make a wait overshoot. Shareable (`Arc` inside) so a test bus
/// can stamp arrivals on the same time line.
#[derive(Debug, Clone, Default)]
pub struct FakeClock {
    now: Arc<AtomicU64>,
    /// (the first wait for a deadline at or after this, extra ns it oversleeps), in order.
    stalls: Arc<Mutex<Vec<(u64, u64)>>>,
}

impl FakeClock {
    /// Starting at `t0_ns`.
    pub fn new(t0_ns: u64) -> Self {
        let c = Self::default();
        c.now.store(t0_ns, Ordering::SeqCst);
        c
    }
    /// Let the wait for the first deadline at or after `at_ns` oversleep by `stall_ns` (a host
    /// stall, SIGSTOP, a debugger).
    pub fn stall_at(&self, at_ns: u64, stall_ns: u64) {
        let mut s = self.stalls.lock().expect("test clock");
        s.push((at_ns, stall_ns));
        s.sort();
    }
    /// The shared time cell (for a test bus that stamps arrivals).
    pub fn handle(&self) -> Arc<AtomicU64> {
        self.now.clone()
    }
}

impl Clock for FakeClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::SeqCst)
    }
    fn wait_until(&self, deadline_ns: u64, _spin_ns: u64) {
        let mut t = self.now_ns().max(deadline_ns);
        let mut s = self.stalls.lock().expect("test clock");
        if let Some(i) = s.iter().position(|(at, _)| deadline_ns >= *at) {
            t += s.remove(i).1;
        }
        self.now.store(t, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_real_wait_never_returns_early() {
        let c = MonotonicClock;
        for _ in 0..50 {
            let d = c.now_ns() + 200_000;
            c.wait_until(d, 50_000);
            assert!(c.now_ns() >= d);
        }
    }

    #[test]
    fn the_fake_clock_jumps_to_deadlines_and_oversleeps_on_a_scripted_stall() {
        let c = FakeClock::new(1_000);
        c.wait_until(5_000, 0);
        assert_eq!(c.now_ns(), 5_000);
        c.wait_until(4_000, 0);
        assert_eq!(c.now_ns(), 5_000, "a past deadline returns at once");
        c.stall_at(7_000, 300);
        c.wait_until(6_000, 0);
        assert_eq!(c.now_ns(), 6_000);
        c.wait_until(8_000, 0);
        assert_eq!(c.now_ns(), 8_300);
        c.wait_until(9_000, 0);
        assert_eq!(c.now_ns(), 9_000, "a stall fires once");
    }
}
