//! The real-time thread set-up: timer slack 1 ns, SCHED_FIFO, mlockall and CPU pinning, each
//! optional and each reported (warn and continue when not permitted). The absolute-deadline
//! wait is [`super::clock::wait_until`].

use std::time::Duration;

/// What the real-time set-up achieved (each item warns and continues when refused).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct RtSetup {
    /// PR_SET_TIMERSLACK to 1 ns succeeded.
    pub(crate) timer_slack_1ns: bool,
    /// SCHED_FIFO priority, if set.
    pub(crate) fifo_priority: Option<i32>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) succeeded.
    pub(crate) memory_locked: bool,
    /// Pinned to this CPU.
    pub(crate) cpu: Option<usize>,
    /// Warnings to log (from the non-real-time side).
    pub(crate) warnings: Vec<String>,
}

/// Requested real-time options.
#[derive(Debug, Clone, Default)]
pub(crate) struct RtOptions {
    /// SCHED_FIFO priority (1..=99), none = normal scheduling.
    pub(crate) fifo_priority: Option<i32>,
    /// Lock memory.
    pub(crate) mlockall: bool,
    /// Pin the calling thread to this CPU.
    pub(crate) cpu: Option<usize>,
}

/// Elsewhere than Linux (the FMU's targets, which never run the real-time loop): nothing is
/// applied, and each request asked for says so.
#[cfg(not(target_os = "linux"))]
pub(crate) fn setup_current_thread(o: &RtOptions) -> RtSetup {
    let mut s = RtSetup::default();
    s.warnings
        .push("real-time thread set-up is Linux-only: none applied".into());
    let _ = o;
    s
}

/// Apply to the calling thread (call it from the real-time thread before its loop).
#[cfg(target_os = "linux")]
pub(crate) fn setup_current_thread(o: &RtOptions) -> RtSetup {
    // SAFETY: prctl with PR_SET_TIMERSLACK and an integer argument.
    let slack_ok =
        unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) } == 0;
    let mut s = RtSetup {
        timer_slack_1ns: slack_ok,
        ..Default::default()
    };
    if !s.timer_slack_1ns {
        s.warnings.push(format!(
            "PR_SET_TIMERSLACK failed: {}",
            std::io::Error::last_os_error()
        ));
    }
    if let Some(p) = o.fifo_priority {
        let param = libc::sched_param { sched_priority: p };
        // SAFETY: valid sched_param for the calling thread (pid 0).
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            s.fifo_priority = Some(p);
        } else {
            s.warnings.push(format!(
                "SCHED_FIFO {p} refused ({}); running with normal scheduling",
                std::io::Error::last_os_error()
            ));
        }
    }
    if o.mlockall {
        // SAFETY: plain syscall.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            s.memory_locked = true;
        } else {
            s.warnings.push(format!(
                "mlockall refused ({}); pages may fault",
                std::io::Error::last_os_error()
            ));
        }
    }
    if let Some(cpu) = o.cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET within its size.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
                s.cpu = Some(cpu);
            } else {
                s.warnings.push(format!(
                    "pinning to CPU {cpu} refused ({})",
                    std::io::Error::last_os_error()
                ));
            }
        }
    }
    s
}

/// Period of a rate, ns.
pub(crate) fn period_ns(rate_hz: f64) -> u64 {
    Duration::from_secs_f64(1.0 / rate_hz).as_nanos() as u64
}
