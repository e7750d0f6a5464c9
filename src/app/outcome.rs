//! What a finished run leaves for its verdict and its printing: [`RunOutcome`], and where a
//! signal caught it ([`Interruption`]).

use crate::can::Bus;
use crate::rt::log::LoopEvent;
use crate::rt::stats::Report;
use crate::rt::HilLoop;

/// What a finished run reports.
#[derive(Debug)]
pub struct RunOutcome {
    /// Statistics.
    pub report: Report,
    /// Final plant outputs.
    pub(crate) final_out: crate::plant::Outputs,
    /// The loop's events (mode changes with causes, stalls, supervision trips).
    pub(crate) events: Vec<LoopEvent>,
    /// The scenario report, if a scenario ran.
    pub(crate) scenario: Option<crate::scenario::report::ScenarioReport>,
    /// Why the recording stopped early (a write failed), if it did.
    pub(crate) recording_error: Option<String>,
    /// A signal ended the run.
    pub(crate) interrupted: Option<Interruption>,
    /// The console, still serving: [`crate::console::Console::end`] shows the verdict.
    pub(crate) console: Option<crate::console::Console>,
}

/// `SIGINT`, `SIGTERM` or `signal N`.
pub(crate) fn signal_name(sig: i32) -> String {
    match sig {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        s => format!("signal {s}"),
    }
}

/// Where a signal caught the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Interruption {
    /// The signal.
    pub(crate) signal: i32,
    /// Ticks done.
    pub(crate) tick: u64,
    /// Plant time, s.
    pub(crate) t_s: f64,
    /// Cabin 1's depth, m.
    pub(crate) depth_m: f64,
    /// Cabin 1's speed, m/s (up positive).
    pub(crate) speed_m_s: f64,
    /// The plant's mode.
    pub(crate) mode: crate::rt::latch::Mode,
}

impl Interruption {
    /// Of a loop stopped now by `signal`.
    pub(crate) fn of<B: Bus, H: crate::rt::hooks::TickHooks>(
        signal: i32,
        lp: &HilLoop<B, H>,
    ) -> Self {
        let c = &lp.outputs().cabin[0];
        Self {
            signal,
            tick: lp.ticks(),
            t_s: lp.t_s(),
            depth_m: c.depth_m,
            speed_m_s: -c.velocity_m_s,
            mode: lp.mode(),
        }
    }
    /// The verdict's line.
    pub(crate) fn text(&self) -> String {
        format!(
            "interrupted by {} at t = {:.3} s (tick {}): cabin 1 at {:.3} m moving {:+.2} m/s (up +), mode {}; the run did not end by itself",
            signal_name(self.signal),
            self.t_s,
            self.tick,
            self.depth_m,
            self.speed_m_s,
            self.mode.name()
        )
    }
}
