//! The loop's own events (mode changes with their cause, stalls, supervision trips) in a
//! fixed-size log the tick writes without allocating; reports and verdicts read it after the
//! run, and the recorder writes every event to `events.csv`.

use super::action::{Origin, Outcome, Request};
use super::latch::{Mode, SafeCause};
use super::source::{Client, Handover, SessionEnd};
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
    /// A client took command authority.
    CommandSource {
        /// The new commander.
        client: Client,
        /// The one before (None: none this run).
        previous: Option<Client>,
        /// How it took authority.
        how: Handover,
    },
    /// The commander's session ended.
    CommanderLost {
        /// The commander it was.
        client: Client,
        /// Why.
        why: SessionEnd,
    },
    /// A supervision function tripped.
    SupervisionTrip {
        /// Which.
        function: Function,
        /// The value that tripped it (in the function's unit).
        value: f64,
    },
    /// A rope of a head-rope set passed its own capstan limit (its tension ratio across the
    /// wheel above `e^(mu_s theta)`) while the set gripped: on a real wheel that rope would
    /// slip in its groove; the model keeps it gripping (with its creep).
    RopeCapstan {
        /// The rope, 1-based.
        rope: u8,
        /// Its tension ratio, -.
        ratio: f64,
        /// The static capstan limit, -.
        limit: f64,
    },
    /// A signal ended the run (SIGINT, SIGTERM).
    Interrupted {
        /// The signal number.
        signal: i32,
    },
    /// An operator's request (the console or `hoistsim inject`) was taken.
    Operator {
        /// What.
        request: Request,
        /// What the loop did.
        outcome: Outcome,
        /// Who sent it.
        origin: Origin,
        /// Injections an undo ended.
        undone: u16,
    },
}

impl LoopEventKind {
    /// Short kind name (the `events.csv` column).
    pub fn name(&self) -> &'static str {
        match self {
            LoopEventKind::Mode { .. } => "mode",
            LoopEventKind::Stall { .. } => "stall",
            LoopEventKind::CommandSource { .. } => "command-source",
            LoopEventKind::CommanderLost { .. } => "commander-lost",
            LoopEventKind::SupervisionTrip { .. } => "supervision-trip",
            LoopEventKind::Operator { .. } => "operator",
            LoopEventKind::Interrupted { .. } => "interrupted",
            LoopEventKind::RopeCapstan { .. } => "rope-capstan",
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
            LoopEventKind::CommandSource {
                client,
                previous,
                how,
            } => {
                let before = previous.map_or(String::new(), |p| {
                    format!("; before: client {} (connection #{})", p.number, p.conn)
                });
                format!(
                    "client {} (connection #{}) commands: {}{before}",
                    client.number,
                    client.conn,
                    how.name()
                )
            }
            LoopEventKind::CommanderLost { client, why } => format!(
                "client {} (connection #{}) no longer commands: {}",
                client.number,
                client.conn,
                why.name()
            ),
            LoopEventKind::SupervisionTrip { function, value } => {
                format!("{} at {:.4} {}", function.name(), value, function.unit())
            }
            LoopEventKind::RopeCapstan { rope, ratio, limit } => format!(
                "rope {rope} past its own capstan limit: tension ratio {ratio:.3} > {limit:.3} while the set grips (its slip alone is not modelled)"
            ),
            LoopEventKind::Interrupted { signal } => format!(
                "{}: the run was interrupted before it ended by itself",
                match *signal {
                    2 => "SIGINT".to_string(),
                    15 => "SIGTERM".to_string(),
                    s => format!("signal {s}"),
                }
            ),
            LoopEventKind::Operator {
                request,
                outcome,
                origin,
                undone,
            } => {
                let what = match request {
                    Request::Start { action, duration_s } => format!(
                        "inject {}{}",
                        action.name(),
                        duration_s.map_or(String::new(), |d| format!(" for {d} s"))
                    ),
                    Request::Undo { kind } => format!("undo {kind} ({undone} ended)"),
                    Request::Claim { client } => {
                        format!("claim command authority for client {client}")
                    }
                };
                let r = if outcome.applied() {
                    String::new()
                } else {
                    format!(" ({})", outcome.message())
                };
                format!("{what} from the {}{r}", origin.name())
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
    pub(crate) t_s: f64,
    /// What.
    pub kind: LoopEventKind,
}

/// Events kept in memory (the first ones; later ones are only counted and recorded).
pub(crate) const LOG_CAPACITY: usize = 256;

/// The log.
#[derive(Debug, Clone)]
pub struct LoopLog {
    events: [Option<LoopEvent>; LOG_CAPACITY],
    len: usize,
    /// Events beyond the capacity (still in the recording), count.
    pub(crate) overflow: u64,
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
    pub(crate) fn push(&mut self, e: LoopEvent) {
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
