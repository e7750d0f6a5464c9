//! Expectations: what must follow in a rehearsal, tracked tick by tick (no allocation) and
//! judged at the end with the measured value beside the limit.

use super::signal::Signal;
use crate::plant::hoist::supervision::Function;
use crate::plant::Outputs;

/// Which supervision function(s).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FunctionSel {
    /// Any function.
    Any,
    /// This one.
    One(Function),
}

impl FunctionSel {
    fn mask(self) -> u16 {
        match self {
            FunctionSel::Any => 0xFF,
            FunctionSel::One(f) => f.bit(),
        }
    }
    fn name(self) -> &'static str {
        match self {
            FunctionSel::Any => "any",
            FunctionSel::One(f) => f.name(),
        }
    }
}

pub(crate) use crate::rt::flags::LoopFlag as Flag;

/// Where an expectation's clock starts.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Reference {
    /// At the start of the run.
    Start,
    /// When the named event fires.
    Event(String),
    /// When cabin `cabin` first passes `depth_m`.
    Depth {
        /// Cabin index.
        cabin: usize,
        /// Depth, m.
        depth_m: f64,
    },
}

/// What is expected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ExpectKind {
    /// The function trips after the reference (within `within_s`, if given).
    Trip {
        /// Function.
        function: FunctionSel,
        /// Deadline after the reference, s.
        within_s: Option<f64>,
    },
    /// The function never trips (after the reference).
    NoTrip {
        /// Function.
        function: FunctionSel,
    },
    /// The signal's peak stays below a value.
    Max {
        /// Signal.
        signal: Signal,
        /// Limit.
        below: f64,
    },
    /// The signal's low stays above a value.
    Min {
        /// Signal.
        signal: Signal,
        /// Limit.
        above: f64,
    },
    /// The signal's value at the end lies within bounds.
    Final {
        /// Signal.
        signal: Signal,
        /// Lower bound.
        above: Option<f64>,
        /// Upper bound.
        below: Option<f64>,
    },
    /// Cabin 1 travels less than this after the reference (the stopping distance), m.
    StopDistance {
        /// Limit, m.
        below_m: f64,
        /// Lower limit (a stop this short decelerated too hard), m.
        above_m: Option<f64>,
    },
    /// The flag is set after the reference (within `within_s`), or at the end if no window.
    Flag {
        /// Flag.
        flag: Flag,
        /// Deadline after the reference, s.
        within_s: Option<f64>,
    },
}

/// One expectation.
#[derive(Debug, Clone, PartialEq)]
pub struct Expect {
    /// Row label for the report.
    pub label: String,
    /// What.
    pub(crate) kind: ExpectKind,
    /// From when.
    pub(crate) reference: Reference,
}

impl Expect {
    /// The bound it is judged against, in words (`< 900000`, `in (29.9, 30.3)`, `within
    /// 0.010 s`), for reports and CI failure messages.
    pub(crate) fn bound(&self) -> String {
        let range = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => format!("in ({a}, {b})"),
            (Some(a), None) => format!("> {a}"),
            (None, Some(b)) => format!("< {b}"),
            (None, None) => "any".into(),
        };
        match self.kind {
            ExpectKind::Trip { function, within_s } => match within_s {
                Some(w) => format!("{} trips within {w} s", function.name()),
                None => format!("{} trips", function.name()),
            },
            ExpectKind::NoTrip { function } => format!("{} never trips", function.name()),
            ExpectKind::Max { signal, below } => format!("peak {} < {below}", signal.name()),
            ExpectKind::Min { signal, above } => format!("lowest {} > {above}", signal.name()),
            ExpectKind::Final {
                signal,
                above,
                below,
            } => format!("final {} {}", signal.name(), range(above, below)),
            ExpectKind::StopDistance { below_m, above_m } => {
                format!("stop distance {} m", range(above_m, Some(below_m)))
            }
            ExpectKind::Flag { flag, within_s } => match within_s {
                Some(w) => format!("{} set within {w} s", flag.name()),
                None => format!("{} set at the end", flag.name()),
            },
        }
    }
}

/// Tracking state of one expectation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpectState {
    /// Reference time, once known, s.
    pub t_ref_s: Option<f64>,
    /// Event index for `Reference::Event`.
    pub(crate) event_index: Option<usize>,
    /// First hit after the reference (trip, flag), s.
    pub(crate) t_hit_s: Option<f64>,
    /// A hit before the reference.
    pub(crate) early_hit_s: Option<f64>,
    /// Peak / low / final / distance so far.
    pub value: f64,
    /// When `value` was measured (the peak's or low's time, the end, the hit), plant s;
    /// NaN until then.
    pub(crate) t_value_s: f64,
    /// Cabin 1 depth at the reference, m.
    pub(crate) d0_m: f64,
    prev_depth_m: f64,
    started: bool,
}

impl ExpectState {
    /// Fresh.
    pub(crate) fn new(x: &Expect, event_index: Option<usize>) -> Self {
        let value = match x.kind {
            ExpectKind::Max { .. } => f64::NEG_INFINITY,
            ExpectKind::Min { .. } => f64::INFINITY,
            _ => 0.0,
        };
        Self {
            t_ref_s: matches!(x.reference, Reference::Start).then_some(0.0),
            event_index,
            t_hit_s: None,
            early_hit_s: None,
            value,
            t_value_s: f64::NAN,
            d0_m: f64::NAN,
            prev_depth_m: f64::NAN,
            started: false,
        }
    }

    /// Track one tick. `fired_s` is the fire time of the referenced event, if fired;
    /// `new_trips` the supervision trips of this tick; `flags` the loop flags now.
    pub(crate) fn observe(
        &mut self,
        x: &Expect,
        out: &Outputs,
        radius_m: f64,
        fired_s: Option<f64>,
        new_trips: u16,
        flags: u16,
    ) {
        let t = out.t_s;
        if self.t_ref_s.is_none() {
            match &x.reference {
                Reference::Start => {}
                Reference::Event(_) => self.t_ref_s = fired_s,
                Reference::Depth { cabin, depth_m } => {
                    let d = out.cabin[*cabin].depth_m;
                    let p = self.prev_depth_m;
                    if p.is_finite() && (p - depth_m) * (d - depth_m) <= 0.0 && p != d {
                        self.t_ref_s = Some(t);
                    }
                    self.prev_depth_m = d;
                }
            }
        }
        let after = self.t_ref_s.is_some();
        if after && !self.started {
            self.started = true;
            self.d0_m = out.cabin[0].depth_m;
        }
        match x.kind {
            ExpectKind::Trip { function, .. } | ExpectKind::NoTrip { function }
                if new_trips & function.mask() != 0 =>
            {
                if after {
                    if self.t_hit_s.is_none() {
                        self.t_value_s = t;
                    }
                    self.t_hit_s.get_or_insert(t);
                } else {
                    self.early_hit_s.get_or_insert(t);
                }
            }
            ExpectKind::Flag { flag, within_s } => {
                let on = flags & flag.bit() != 0;
                if on && after && self.t_hit_s.is_none() {
                    self.t_hit_s = Some(t);
                    if within_s.is_some() {
                        self.t_value_s = t;
                    }
                }
                self.value = if on { 1.0 } else { 0.0 };
                if within_s.is_none() {
                    self.t_value_s = t;
                }
            }
            ExpectKind::Max { signal, .. } if after => {
                let v = signal.value(out, radius_m);
                if v > self.value {
                    self.value = v;
                    self.t_value_s = t;
                }
            }
            ExpectKind::Min { signal, .. } if after => {
                let v = signal.value(out, radius_m);
                if v < self.value {
                    self.value = v;
                    self.t_value_s = t;
                }
            }
            ExpectKind::Final { signal, .. } => {
                self.value = signal.value(out, radius_m);
                self.t_value_s = t;
            }
            ExpectKind::StopDistance { .. } if after => {
                let v = (out.cabin[0].depth_m - self.d0_m).abs();
                if v > self.value {
                    self.value = v;
                    self.t_value_s = t;
                }
            }
            _ => {}
        }
    }

    /// Does it pass with what was seen so far? (The verdict at the end; while running, the
    /// console's live lamp.) No allocation: the real-time thread calls it for the live view.
    pub(crate) fn passes(&self, x: &Expect) -> bool {
        let Some(r) = self.t_ref_s else {
            return false;
        };
        match x.kind {
            ExpectKind::Trip { within_s, .. } => self
                .t_hit_s
                .is_some_and(|t| within_s.is_none_or(|w| t - r <= w + 1e-9)),
            ExpectKind::NoTrip { .. } => self.t_hit_s.is_none(),
            ExpectKind::Max { below, .. } => self.value < below,
            ExpectKind::Min { above, .. } => self.value > above,
            ExpectKind::Final { above, below, .. } => {
                above.is_none_or(|a| self.value > a) && below.is_none_or(|b| self.value < b)
            }
            ExpectKind::StopDistance { below_m, above_m } => {
                self.value < below_m && above_m.is_none_or(|a| self.value > a)
            }
            ExpectKind::Flag { within_s, .. } => match within_s {
                Some(w) => self.t_hit_s.is_some_and(|t| t - r <= w + 1e-9),
                None => self.value > 0.5,
            },
        }
    }

    /// The live state for the console: 0 its reference has not happened yet, 1 passing so
    /// far, 2 failing now.
    pub(crate) fn live_state(&self, x: &Expect) -> u64 {
        match (self.t_ref_s, self.passes(x)) {
            (None, _) => 0,
            (Some(_), true) => 1,
            (Some(_), false) => 2,
        }
    }

    /// Judge at the end: (pass, what was measured). An expectation whose reference (an event,
    /// a depth) never happened checked nothing: it fails, whatever its kind.
    pub fn judge(&self, x: &Expect) -> (bool, String) {
        let Some(r) = self.t_ref_s else {
            return (
                false,
                "the reference never happened: nothing was checked".into(),
            );
        };
        let rel = |t: f64| t - r;
        let text = match x.kind {
            ExpectKind::Trip { function, .. } => match self.t_hit_s {
                Some(t) => format!(
                    "{} tripped {:.3} s after the reference (t = {t:.3} s)",
                    function.name(),
                    rel(t)
                ),
                None => match self.early_hit_s {
                    Some(t) => format!(
                        "{} tripped at t = {t:.3} s, before the reference, and not again",
                        function.name()
                    ),
                    None => format!("{} never tripped", function.name()),
                },
            },
            ExpectKind::NoTrip { function } => match self.t_hit_s {
                Some(t) => format!("{} tripped at t = {t:.3} s", function.name()),
                None => format!("{} did not trip", function.name()),
            },
            ExpectKind::Max { signal, .. } => {
                format!("peak {} = {:.4}", signal.name(), self.value)
            }
            ExpectKind::Min { signal, .. } => {
                format!("lowest {} = {:.4}", signal.name(), self.value)
            }
            ExpectKind::Final { signal, .. } => {
                format!("final {} = {:.4}", signal.name(), self.value)
            }
            ExpectKind::StopDistance { .. } => {
                format!("cabin 1 travelled {:.3} m after the reference", self.value)
            }
            ExpectKind::Flag { flag, within_s } => match (within_s, self.t_hit_s) {
                (Some(_), Some(t)) => {
                    format!("{} set {:.3} s after the reference", flag.name(), rel(t))
                }
                (Some(_), None) => format!("{} never set after the reference", flag.name()),
                (None, _) => format!("{} at the end: {}", flag.name(), self.value > 0.5),
            },
        };
        (self.passes(x), text)
    }
}
