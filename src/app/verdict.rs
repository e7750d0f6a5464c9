//! Verdicts: every command that runs a trip ends with PASS or FAILED and every reason, and
//! an exit code that matches (README "Exit codes": 0 pass; 1 failed verdict, failed
//! expectation or differing replay; 2 usage or config error; 3 runtime or I/O error).

use crate::rt::latch::{Mode, SafeCause};
use crate::rt::log::{LoopEvent, LoopEventKind};
use crate::rt::stats::Report;
use serde::Serialize;

/// A verdict: PASS when there is no reason against it; notes do not fail it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Verdict {
    /// Why it failed (empty: PASS).
    pub reasons: Vec<String>,
    /// What is worth knowing but does not fail the run.
    pub notes: Vec<String>,
}

impl Verdict {
    /// No reason against it.
    pub fn passed(&self) -> bool {
        self.reasons.is_empty()
    }
    /// Add a reason against it.
    pub fn fail(&mut self, r: impl Into<String>) {
        self.reasons.push(r.into());
    }
    /// Add a note.
    pub fn note(&mut self, n: impl Into<String>) {
        self.notes.push(n.into());
    }
    /// Merge another verdict's reasons and notes.
    pub fn merge(&mut self, o: Verdict) {
        self.reasons.extend(o.reasons);
        self.notes.extend(o.notes);
    }
    /// `verdict: PASS` / `verdict: FAILED`, then one line per reason and note.
    pub fn text(&self) -> String {
        let mut s = format!(
            "verdict: {}\n",
            if self.passed() { "PASS" } else { "FAILED" }
        );
        for r in &self.reasons {
            s += &format!("  - {r}\n");
        }
        for n in &self.notes {
            s += &format!("  (note) {n}\n");
        }
        s
    }
}

/// The verdict of a finished run: [`of_loop`] and the recording.
pub fn of_run(
    o: &super::run::RunOutcome,
    max_stall_ms: f64,
    commanded_estop_fails: bool,
) -> Verdict {
    let mut v = of_loop(&o.events, &o.report, max_stall_ms, commanded_estop_fails);
    if let Some(e) = &o.recording_error {
        v.fail(format!("recording failed and is truncated: {e}"));
    }
    v
}

/// What the loop's own record says about a run: safe states with their cause and time,
/// plant faults, supervision trips, watchdog trips, stalls over the limit, lost records.
/// `commanded_estop_fails`: a commanded emergency stop fails the run (the reference
/// controller never sends one) or is only noted (a controller under test may test it).
pub fn of_loop(
    events: &[LoopEvent],
    report: &Report,
    max_stall_ms: f64,
    commanded_estop_fails: bool,
) -> Verdict {
    let mut v = Verdict::default();
    let c = |k: &str| report.counters.get(k).copied().unwrap_or(0);
    for e in events {
        if let LoopEventKind::Mode {
            mode,
            cause,
            fault,
            parked,
        } = e.kind
        {
            match (mode, fault, cause) {
                (Mode::Fault, Some(f), _) => {
                    v.fail(format!("plant fault at t = {:.3} s: {f}", e.t_s))
                }
                (Mode::SafeState, _, Some(SafeCause::Watchdog)) if parked => v.note(format!(
                    "the controller stopped sending at t = {:.3} s after parking the hoist (drive disabled, brake applied): the watchdog ended the session",
                    e.t_s
                )),
                (Mode::SafeState, _, Some(SafeCause::CommandedEmergencyStop))
                    if !commanded_estop_fails =>
                {
                    v.note(format!(
                        "SafeState at t = {:.3} s: emergency stop commanded by the controller",
                        e.t_s
                    ))
                }
                (Mode::SafeState, _, Some(cause)) => {
                    v.fail(format!("SafeState at t = {:.3} s: {}", e.t_s, cause.name()))
                }
                _ => {}
            }
        }
    }
    let trips: Vec<&LoopEvent> = events
        .iter()
        .filter(|e| matches!(e.kind, LoopEventKind::SupervisionTrip { .. }))
        .collect();
    if c("supervision_trips") > 0 {
        let first = trips
            .first()
            .map(|e| format!(", first {} at t = {:.3} s", e.kind.detail(), e.t_s))
            .unwrap_or_default();
        v.fail(format!(
            "{} supervision trip(s){first}",
            c("supervision_trips")
        ));
    }
    let stalls = c("stalls");
    if stalls > 0 {
        v.fail(format!(
            "timing invalid: {stalls} stall(s) over hil.max_stall_ms = {max_stall_ms} ms (longest {:.1} ms)",
            c("max_stall_us") as f64 / 1e3
        ));
    }
    if c("missed_cycles") > 0 {
        v.fail(format!(
            "timing invalid: {} deadline(s) skipped beyond the catch-up limit",
            c("missed_cycles")
        ));
    }
    if c("record_dropped") > 0 {
        v.fail(format!(
            "recording incomplete: {} record(s) dropped",
            c("record_dropped")
        ));
    }
    if c("catch_up_ticks") > 0 {
        v.note(format!(
            "{} overrun(s), {} tick(s) caught up after short delays",
            c("overruns"),
            c("catch_up_ticks")
        ));
    }
    if c("frames_rejected") > 0 {
        v.note(format!(
            "{} command frame(s) rejected (see the rejected_* counters)",
            c("frames_rejected")
        ));
    }
    v
}
