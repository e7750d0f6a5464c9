//! The loop's own events (mode changes with their cause, stalls, supervision trips) in a
//! fixed-size log the tick writes without allocating; reports and verdicts read it after the
//! run, and the recorder writes every event to `events.csv`.

use super::action::{Action, Origin};
use super::latch::{Mode, SafeCause};
use crate::plant::hoist::supervision::Function;
use crate::plant::PlantFault;

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopEventKind {
    /// The plant mode changed.
    Mode {
        /// The new mode.
        mode: Mode,
        /// Cause of the safe state, if it is one.
        cause: Option<SafeCause>,
        /// The plant fault, if faulted.
        fault: Option<PlantFault>,
        /// The last valid command had the drive disabled and the brake applied: the hoist
        /// was parked (a watchdog trip then only ends a session).
        parked: bool,
    },
    /// The loop woke from a stall of this length.
    Stall {
        /// Gap beyond one period, ns.
        ns: u64,
    },
    /// A client became the command source.
    CommandSource {
        /// The new source (client number).
        client: u16,
        /// The one before (0 = none).
        previous: u16,
    },
    /// A supervision function tripped.
    SupervisionTrip {
        /// Which.
        function: Function,
        /// The value that tripped it (in the function's unit).
        value: f64,
    },
    /// An operator's live injection (the console or `hoistsim inject`) was taken.
    Injection {
        /// What.
        action: Action,
        /// It ended an injection of that kind instead of starting one.
        undo: bool,
        /// Applied (false: refused, every timed slot busy).
        applied: bool,
        /// Who sent it.
        origin: Origin,
        /// Its duration, s (None: until undone).
        duration_s: Option<f64>,
    },
}

impl LoopEventKind {
    /// Short kind name (the `events.csv` column).
    pub fn name(&self) -> &'static str {
        match self {
            LoopEventKind::Mode { .. } => "mode",
            LoopEventKind::Stall { .. } => "stall",
            LoopEventKind::CommandSource { .. } => "command-source",
            LoopEventKind::SupervisionTrip { .. } => "supervision-trip",
            LoopEventKind::Injection { .. } => "operator",
        }
    }
    /// The detail as text (off the real-time thread).
    pub fn detail(&self) -> String {
        match self {
            LoopEventKind::Mode {
                mode, cause, fault, ..
            } => match (fault, cause) {
                (Some(f), _) => format!("{}: {f}", mode.name()),
                (None, Some(c)) if *mode == Mode::SafeState => {
                    format!("{}: {}", mode.name(), c.name())
                }
                _ => mode.name().to_string(),
            },
            LoopEventKind::Stall { ns } => format!("{:.1} ms", *ns as f64 / 1e6),
            LoopEventKind::CommandSource { client, previous } => match previous {
                0 => format!("client {client} commands"),
                p => format!("client {client} commands (after client {p} went silent)"),
            },
            LoopEventKind::SupervisionTrip { function, value } => {
                format!("{} at {:.4} {}", function.name(), value, function.unit())
            }
            LoopEventKind::Injection {
                action,
                undo,
                applied,
                origin,
                duration_s,
            } => {
                let what = if *undo { "undo" } else { "inject" };
                let d = duration_s.map_or(String::new(), |d| format!(" for {d} s"));
                let r = if *applied {
                    ""
                } else {
                    " (refused: every timed slot busy)"
                };
                format!("{what} {}{d} from the {}{r}", action.name(), origin.name())
            }
        }
    }
}

/// One event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopEvent {
    /// Tick count when it happened.
    pub tick: u64,
    /// Plant time, s.
    pub t_s: f64,
    /// What.
    pub kind: LoopEventKind,
}

/// Events kept in memory (the first ones; later ones are only counted and recorded).
pub const LOG_CAPACITY: usize = 256;

/// The log.
#[derive(Debug, Clone)]
pub struct LoopLog {
    events: [Option<LoopEvent>; LOG_CAPACITY],
    len: usize,
    /// Events beyond the capacity (still in the recording), count.
    pub overflow: u64,
}

impl Default for LoopLog {
    fn default() -> Self {
        Self {
            events: [None; LOG_CAPACITY],
            len: 0,
            overflow: 0,
        }
    }
}

impl LoopLog {
    /// Keep one event.
    pub fn push(&mut self, e: LoopEvent) {
        if self.len < LOG_CAPACITY {
            self.events[self.len] = Some(e);
            self.len += 1;
        } else {
            self.overflow += 1;
        }
    }
    /// The events kept, in order.
    pub fn iter(&self) -> impl Iterator<Item = &LoopEvent> {
        self.events[..self.len].iter().flatten()
    }
}
