//! Verdicts, decided here for every command that runs a trip: one rule, four outcomes, one
//! exit code each (README "Verdicts and exit codes"):
//!
//! * **INTERRUPTED** (130): SIGINT or SIGTERM ended the run before it ended by itself; the
//!   verdict says when and in what state. It says nothing about the controller.
//! * **INCONCLUSIVE** (4): the plant declared the run's timing invalid (stalls over
//!   `hil.max_stall_ms`, skipped deadlines, overruns beyond `hil.max_overrun_percent`): the
//!   host, not the controller, decided it; run it again. Stalls in the real-time rest
//!   after a lockstep controller left, before any frame or action arrived, are a note: no
//!   input was timed there (`rt::lockstep`).
//! * **FAILED** (1): a reason against it (a plant fault, an unexpected safe state, a
//!   supervision trip outside a rehearsal, a missed target, a failed expectation, a lost
//!   record, a controller process that failed).
//! * **PASS** (0): none of the above. Notes (overruns caught up, rejected frames, a parked
//!   hoist's session ended by the watchdog) never fail a run.
//!
//! The same rule for `run`, `run --scenario`, `scenario` and `demo`: in a rehearsal the
//! scenario's expectations judge the plant's safe states and trips (an expected e-stop is
//! not a failure), outside one an unplanned safe state is.

use super::Ended;
use crate::rt::latch::{Mode, SafeCause};
use crate::rt::log::{LoopEvent, LoopEventKind};
use crate::rt::stats::Report;
use serde::{Deserialize, Serialize};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
pub(crate) enum Outcome {
    /// No reason against it.
    #[default]
    Pass,
    /// A reason against it.
    Failed,
    /// The plant declared its timing invalid.
    Inconclusive,
    /// A signal ended it.
    Interrupted,
}

impl Outcome {
    /// `PASS`, `FAILED`, `INCONCLUSIVE`, `INTERRUPTED`.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Outcome::Pass => "PASS",
            Outcome::Failed => "FAILED",
            Outcome::Inconclusive => "INCONCLUSIVE",
            Outcome::Interrupted => "INTERRUPTED",
        }
    }
    /// How the command ends.
    pub(crate) fn ended(self) -> Ended {
        match self {
            Outcome::Pass => Ended::Pass,
            Outcome::Failed => Ended::Failed,
            Outcome::Inconclusive => Ended::Inconclusive,
            Outcome::Interrupted => Ended::Interrupted,
        }
    }
}

/// A verdict: its outcome follows from what it holds.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct Verdict {
    /// The outcome (written for readers of `verdict.json`; recomputed from the rest).
    #[serde(default = "pass")]
    pub(crate) verdict: Outcome,
    /// Why it failed.
    #[serde(default)]
    pub(crate) reasons: Vec<String>,
    /// Why its timing is invalid (INCONCLUSIVE).
    #[serde(default)]
    pub(crate) timing: Vec<String>,
    /// The signal that ended it, with the time and state (INTERRUPTED).
    #[serde(default)]
    pub(crate) interrupted: Option<String>,
    /// What is worth knowing but does not fail the run.
    #[serde(default)]
    pub(crate) notes: Vec<String>,
}

fn pass() -> Outcome {
    Outcome::Pass
}

impl Verdict {
    /// The outcome: interrupted, else inconclusive, else failed, else pass.
    pub(crate) fn outcome(&self) -> Outcome {
        if self.interrupted.is_some() {
            Outcome::Interrupted
        } else if !self.timing.is_empty() {
            Outcome::Inconclusive
        } else if !self.reasons.is_empty() {
            Outcome::Failed
        } else {
            Outcome::Pass
        }
    }
    /// PASS.
    pub(crate) fn passed(&self) -> bool {
        self.outcome() == Outcome::Pass
    }
    /// Add a reason against it.
    pub(crate) fn fail(&mut self, r: impl Into<String>) {
        self.reasons.push(r.into());
        self.verdict = self.outcome();
    }
    /// The run's timing is invalid for this reason.
    pub(crate) fn timing_invalid(&mut self, r: impl Into<String>) {
        self.timing.push(r.into());
        self.verdict = self.outcome();
    }
    /// A signal ended the run.
    pub(crate) fn interrupt(&mut self, what: impl Into<String>) {
        self.interrupted = Some(what.into());
        self.verdict = self.outcome();
    }
    /// Add a note.
    pub(crate) fn note(&mut self, n: impl Into<String>) {
        self.notes.push(n.into());
    }
    /// Merge another verdict.
    pub(crate) fn merge(&mut self, o: Verdict) {
        self.reasons.extend(o.reasons);
        self.timing.extend(o.timing);
        if self.interrupted.is_none() {
            self.interrupted = o.interrupted;
        }
        self.notes.extend(o.notes);
        self.verdict = self.outcome();
    }
    /// Every line that says why it is not a pass (interruption, timing, reasons).
    pub(crate) fn against(&self) -> Vec<String> {
        let mut v: Vec<String> = self.interrupted.iter().cloned().collect();
        v.extend(self.timing.iter().cloned());
        v.extend(self.reasons.iter().cloned());
        v
    }
    /// `verdict: OUTCOME`, then one line per interruption, timing reason, reason and note.
    pub(crate) fn text(&self) -> String {
        let mut s = format!("verdict: {}\n", self.outcome().name());
        for r in self.against() {
            s += &format!("  - {r}\n");
        }
        for n in &self.notes {
            s += &format!("  (note) {n}\n");
        }
        s
    }
    /// Print [`Self::text`] on stdout; how the command ended.
    pub(crate) fn print(&self) -> Ended {
        print!("{}", self.text());
        self.outcome().ended()
    }
}

/// A signed distance as a person reads it: millimetres below a metre, metres above.
pub(crate) fn distance(m: f64) -> String {
    if m.abs() < 1.0 {
        format!("{:+.1} mm", m * 1e3)
    } else {
        format!("{m:+.3} m")
    }
}

/// The verdict of a rehearsal's report: every failed expectation is a reason.
pub(crate) fn of_scenario(r: &crate::scenario::report::ScenarioReport) -> Verdict {
    let mut v = Verdict::default();
    for x in r.expects.iter().filter(|x| !x.pass) {
        let at = x
            .at_s
            .map(|t| format!(" at t = {t:.3} s"))
            .unwrap_or_default();
        v.fail(format!(
            "expectation failed: {}: {}{at}; bound: {}",
            x.label, x.measured, x.bound
        ));
    }
    v
}

/// The verdict of a finished run: [`of_loop`] and the recording.
pub(crate) fn of_run(
    o: &super::outcome::RunOutcome,
    limits: &Limits,
    in_scenario: bool,
) -> Verdict {
    let mut v = of_loop(&o.events, &o.report, limits, in_scenario);
    if let Some(e) = &o.recording_error {
        v.fail(format!("recording failed and is truncated: {e}"));
    }
    if let Some(i) = &o.interrupted {
        v.interrupt(i.text());
    }
    v
}

/// Overruns a real-time run may have whatever its length (start-up), count.
pub(crate) const OVERRUN_ALLOWANCE: u64 = 20;

/// The timing limits a run is judged by (from `[hil]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Limits {
    /// `hil.max_stall_ms`.
    pub(crate) max_stall_ms: f64,
    /// `hil.max_overrun_percent`.
    pub(crate) max_overrun_percent: f64,
}

impl Limits {
    /// From a config.
    pub(crate) fn of(cfg: &crate::config::Config) -> Self {
        Self {
            max_stall_ms: cfg.hil.max_stall_ms,
            max_overrun_percent: cfg.hil.max_overrun_percent,
        }
    }
}

/// What the loop's own record says about a run: safe states with their cause and time,
/// plant faults, supervision trips, stalls and overruns over the limits, lost records.
/// `in_scenario`: a rehearsal's expectations judge its safe states and trips (they are
/// notes here); outside one an unplanned safe state fails the run. Everywhere an emergency
/// stop the controller commanded is its own decision (a note) and a watchdog trip after the
/// controller parked the hoist only ends its session (a note).
pub(crate) fn of_loop(
    events: &[LoopEvent],
    report: &Report,
    lim: &Limits,
    in_scenario: bool,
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
                (Mode::SafeState, _, Some(SafeCause::CommandedEmergencyStop)) => v.note(format!(
                    "SafeState at t = {:.3} s: emergency stop commanded by the controller",
                    e.t_s
                )),
                (Mode::SafeState, _, Some(cause)) if in_scenario => v.note(format!(
                    "SafeState at t = {:.3} s: {} (the scenario's expectations judge it)",
                    e.t_s,
                    cause.name()
                )),
                (Mode::SafeState, _, Some(cause)) => {
                    v.fail(format!("SafeState at t = {:.3} s: {}", e.t_s, cause.name()))
                }
                _ => {}
            }
        }
    }
    let first_trip = events
        .iter()
        .find(|e| matches!(e.kind, LoopEventKind::SupervisionTrip { .. }))
        .map(|e| format!(", first {} at t = {:.3} s", e.kind.detail(), e.t_s))
        .unwrap_or_default();
    if c("supervision_trips") > 0 {
        let t = format!("{} supervision trip(s){first_trip}", c("supervision_trips"));
        if in_scenario {
            v.note(format!("{t} (the scenario's expectations judge them)"));
        } else {
            v.fail(t);
        }
    }
    let capstan: Vec<&LoopEvent> = events
        .iter()
        .filter(|e| matches!(e.kind, LoopEventKind::RopeCapstan { .. }))
        .collect();
    if let Some(first) = capstan.first() {
        v.note(format!(
            "{} time(s) a rope of the set passed its own capstan limit while the set gripped, first at t = {:.3} s: {}; trust the run's per-rope tensions there only as far as that rope would hold",
            capstan.len(),
            first.t_s,
            first.kind.detail()
        ));
    }
    let stalls = c("stalls");
    if stalls > 0 {
        v.timing_invalid(format!(
            "timing invalid: {stalls} stall(s) over hil.max_stall_ms = {} ms (longest {:.1} ms)",
            lim.max_stall_ms,
            c("max_stall_us") as f64 / 1e3
        ));
    }
    if c("tail_stalls") > 0 || c("tail_missed_cycles") > 0 {
        v.note(format!(
            "{} stall(s) (longest {:.1} ms) and {} skipped deadline(s) in the real-time rest after the lockstep controller left: no frame or action arrived, so no input was timed and the plant's results cannot depend on them",
            c("tail_stalls"),
            c("tail_max_stall_us") as f64 / 1e3,
            c("tail_missed_cycles")
        ));
    }
    if c("missed_cycles") > 0 {
        v.timing_invalid(format!(
            "timing invalid: {} deadline(s) skipped beyond the catch-up limit",
            c("missed_cycles")
        ));
    }
    let ticks = c("ticks").max(1);
    let overrun_pct = 100.0 * c("overruns") as f64 / ticks as f64;
    // A handful of overruns at start (page faults, the first connections) is not a rate the
    // plant failed to keep: the budget applies beyond `OVERRUN_ALLOWANCE` of them.
    if report.mode == "realtime"
        && overrun_pct > lim.max_overrun_percent
        && c("overruns") > OVERRUN_ALLOWANCE
    {
        v.timing_invalid(format!(
            "timing invalid: {:.1} % of ticks overran their period ({} of {ticks}), more than hil.max_overrun_percent = {} %",
            overrun_pct,
            c("overruns"),
            lim.max_overrun_percent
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A report of `ticks` ticks of which `overruns` overran, in `mode`.
    fn report(mode: &str, ticks: u64, overruns: u64) -> Report {
        use crate::rt::stats::{Counters, PhaseHists};
        use std::sync::atomic::Ordering;
        let c = Counters::default();
        c.ticks.store(ticks, Ordering::Relaxed);
        c.overruns.store(overruns, Ordering::Relaxed);
        Report::new(mode, 1000.0, &PhaseHists::default(), &c, Default::default())
    }

    #[test]
    fn a_real_time_run_over_its_overrun_budget_is_inconclusive_never_a_pass() {
        let lim = Limits {
            max_stall_ms: 50.0,
            max_overrun_percent: 5.0,
        };
        let judge =
            |mode, ticks, overruns| of_loop(&[], &report(mode, ticks, overruns), &lim, false);
        // 5.2 % of 6000 ticks (the QEMU guest's run): over the budget.
        let v = judge("realtime", 6000, 310);
        assert_eq!(v.outcome(), Outcome::Inconclusive);
        assert!(
            v.timing
                .iter()
                .any(|r| r.contains("310 of 6000") && r.contains("hil.max_overrun_percent = 5")),
            "{:?}",
            v.timing
        );
        // At the budget, or a start-up handful in a short run: notes at most.
        assert_eq!(judge("realtime", 6000, 300).outcome(), Outcome::Pass);
        assert_eq!(
            judge("realtime", 100, OVERRUN_ALLOWANCE).outcome(),
            Outcome::Pass
        );
        assert_eq!(
            judge("realtime", 100, OVERRUN_ALLOWANCE + 1).outcome(),
            Outcome::Inconclusive
        );
        // Lockstep and virtual time have no period to overrun.
        assert_eq!(judge("lockstep", 6000, 6000).outcome(), Outcome::Pass);
    }

    #[test]
    fn stalls_of_the_untimed_lockstep_rest_are_a_note_and_the_runs_own_make_it_inconclusive() {
        use crate::rt::stats::{Counters, PhaseHists};
        use std::sync::atomic::Ordering;
        let lim = Limits {
            max_stall_ms: 50.0,
            max_overrun_percent: 5.0,
        };
        let judge = |tail: u64, own: u64| {
            let c = Counters::default();
            c.ticks.store(33_369, Ordering::Relaxed);
            c.tail_stalls.store(tail, Ordering::Relaxed);
            c.tail_max_stall_ns
                .store(tail * 51_524_000, Ordering::Relaxed);
            c.stalls.store(own, Ordering::Relaxed);
            let r = Report::new(
                "lockstep",
                1000.0,
                &PhaseHists::default(),
                &c,
                Default::default(),
            );
            of_loop(&[], &r, &lim, false)
        };
        let v = judge(1, 0);
        assert_eq!(v.outcome(), Outcome::Pass, "{:?}", v.timing);
        assert!(
            v.notes
                .iter()
                .any(|n| n.contains("1 stall(s) (longest 51.5 ms)")
                    && n.contains("no frame or action arrived")),
            "{:?}",
            v.notes
        );
        assert_eq!(judge(1, 1).outcome(), Outcome::Inconclusive);
        assert_eq!(judge(0, 1).outcome(), Outcome::Inconclusive);
    }

    #[test]
    fn interrupted_beats_inconclusive_beats_failed_beats_pass() {
        let mut v = Verdict::default();
        assert_eq!(v.outcome(), Outcome::Pass);
        v.note("n");
        assert!(v.passed());
        v.fail("a");
        assert_eq!(v.outcome(), Outcome::Failed);
        v.timing_invalid("t");
        assert_eq!(v.outcome(), Outcome::Inconclusive);
        v.interrupt("SIGINT");
        assert_eq!(v.outcome(), Outcome::Interrupted);
        assert_eq!(v.print(), Ended::Interrupted);
        let back: Verdict = serde_json::from_str(&serde_json::to_string(&v).unwrap()).unwrap();
        assert_eq!(back.outcome(), Outcome::Interrupted);
        assert!(serde_json::to_string(&v)
            .unwrap()
            .contains("\"verdict\":\"INTERRUPTED\""));
    }
}
