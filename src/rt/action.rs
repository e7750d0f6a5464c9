//! What the loop can be told to do besides commands: the action vocabulary (faults, bus
//! faults, the shaft's e-stop), the live injections with their timed undo, and the bounded
//! per-tick action queue. Scenario events and live injections both end up here.

use crate::plant::hoist::faults::PlantFaultEvent;

/// What an event or an injection does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// A fault in the plant (physics or sensors).
    Plant(PlantFaultEvent),
    /// Drop received command frames with this probability (1 = all).
    CommandDrop {
        /// Probability, -.
        probability: f64,
    },
    /// Hold received command frames this long (rounded to whole ticks, at least one).
    CommandDelay {
        /// Delay, s.
        delay_s: f64,
    },
    /// Flip a bit in every received command frame (the CRC check then rejects it).
    CommandCorrupt,
    /// Do not send plant frames, with this probability (1 = none sent).
    PlantFrameDrop {
        /// Probability, -.
        probability: f64,
    },
    /// Bus-off: nothing received or sent.
    BusOff,
    /// The controller falls silent.
    ControllerSilence,
    /// The shaft's emergency-stop button.
    EmergencyStop,
}

/// Every kind of action, by name: the one list the scenario files, `hoistsim inject`, the
/// console's fault menu and the live view's fault slots use ([`Action::name`] is one of these).
pub(crate) const KINDS: [&str; 15] = [
    "payload",
    "rope-stiffness",
    "rope-damping",
    "brake-fade",
    "encoder-freeze",
    "encoder-drift",
    "load-cell-stuck",
    "load-cell-offset",
    "command-drop",
    "command-delay",
    "command-corrupt",
    "plant-frame-drop",
    "bus-off",
    "controller-silence",
    "emergency-stop",
];

impl Action {
    /// This action's index in [`KINDS`].
    pub(crate) fn kind_index(&self) -> usize {
        let n = self.name();
        KINDS.iter().position(|k| *k == n).unwrap_or(0)
    }
    /// Short name.
    pub(crate) fn name(&self) -> &'static str {
        match self {
            Action::Plant(p) => p.name(),
            Action::CommandDrop { .. } => "command-drop",
            Action::CommandDelay { .. } => "command-delay",
            Action::CommandCorrupt => "command-corrupt",
            Action::PlantFrameDrop { .. } => "plant-frame-drop",
            Action::BusOff => "bus-off",
            Action::ControllerSilence => "controller-silence",
            Action::EmergencyStop => "emergency-stop",
        }
    }
}

/// Where a live injection came from (logged with it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// `hoistsim inject` over the unix socket.
    Socket,
    /// The operator console.
    Console,
}

impl Origin {
    /// Name in the log.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Origin::Socket => "inject socket",
            Origin::Console => "console",
        }
    }
}

/// What an operator asks of the loop (the inject socket, the console).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// Start `action`, undone after `duration_s` (None: until undone).
    Start {
        /// What.
        action: Action,
        /// How long, s.
        duration_s: Option<f64>,
    },
    /// End the operator's injections of this kind now; each is undone with its own
    /// parameters (a payload removes the mass it added), so an undo needs none.
    Undo {
        /// The kind (`brake-fade`, `payload`, ...).
        kind: &'static str,
    },
    /// Command authority for this client: the commander's session ends (the plant goes to
    /// its safe state if it was running) and only this client may take authority next.
    Claim {
        /// Client number.
        client: u16,
    },
}

impl Request {
    /// The kind's name, or `claim`.
    pub fn name(&self) -> &'static str {
        match self {
            Request::Start { action, .. } => action.name(),
            Request::Undo { kind } => kind,
            Request::Claim { .. } => "claim",
        }
    }
}

/// One request for the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    /// What.
    pub request: Request,
    /// Its number, for the acknowledgement ([`InjectionAcks`]).
    pub seq: u64,
    /// Who sent it.
    pub(crate) origin: Origin,
}

impl Injection {
    /// The duration in whole ticks of `dt_s` (at least one; saturating, never wrapping).
    pub(crate) fn duration_ticks(&self, dt_s: f64) -> Option<u64> {
        match self.request {
            Request::Start { duration_s, .. } => {
                duration_s.map(|d| ((d / dt_s).round().clamp(1.0, u64::MAX as f64 / 2.0)) as u64)
            }
            _ => None,
        }
    }
}

/// What the loop did with a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Done.
    Applied,
    /// Refused: every injection slot holds a fault.
    SlotsBusy,
    /// Refused: no operator injection of that kind is in force.
    NothingToUndo,
    /// Refused: `--commander` pins another client, or there is no such client.
    ClaimRefused,
}

impl Outcome {
    const ALL: [Outcome; 4] = [
        Outcome::Applied,
        Outcome::SlotsBusy,
        Outcome::NothingToUndo,
        Outcome::ClaimRefused,
    ];
    /// Applied.
    pub(crate) fn applied(self) -> bool {
        self == Outcome::Applied
    }
    /// Words for the answer and the log.
    pub(crate) fn message(self) -> &'static str {
        match self {
            Outcome::Applied => "applied",
            Outcome::SlotsBusy => "refused: every injection slot holds a fault (undo one first)",
            Outcome::NothingToUndo => "refused: no operator injection of that kind is in force",
            Outcome::ClaimRefused => {
                "refused: --commander pins another client, or the client number is 0"
            }
        }
    }
}

/// Acknowledgements the loop writes for the requests it took, so the sender answers only
/// with what really happened. Fixed size, atomics only: the loop writes without allocating;
/// the sender polls for its number.
#[derive(Debug)]
pub struct InjectionAcks {
    slots: [std::sync::atomic::AtomicU64; ACK_SLOTS],
}

/// Acknowledgement slots (more requests in flight than this overwrite the oldest).
pub(crate) const ACK_SLOTS: usize = 64;

impl Default for InjectionAcks {
    fn default() -> Self {
        Self {
            slots: std::array::from_fn(|_| std::sync::atomic::AtomicU64::new(u64::MAX)),
        }
    }
}

impl InjectionAcks {
    /// The loop took request `seq` with this outcome.
    pub fn record(&self, seq: u64, o: Outcome) {
        let code = Outcome::ALL.iter().position(|x| *x == o).unwrap_or(0) as u64;
        self.slots[(seq as usize) % ACK_SLOTS].store(
            (seq & (u64::MAX >> 8)) << 8 | code,
            std::sync::atomic::Ordering::Release,
        );
    }
    /// What the loop did with `seq`, if it has taken it.
    pub(crate) fn get(&self, seq: u64) -> Option<Outcome> {
        let v = self.slots[(seq as usize) % ACK_SLOTS].load(std::sync::atomic::Ordering::Acquire);
        (v != u64::MAX && v >> 8 == seq & (u64::MAX >> 8))
            .then(|| Outcome::ALL.get((v & 0xff) as usize).copied())
            .flatten()
    }
}

/// The actions of one tick, `(action, start)`; `start = false` undoes. Sized at start-up for
/// the most a tick can produce, so nothing is ever dropped; a push beyond that (a hook that
/// under-declared) is counted in `overflow` and the action is kept for the next tick.
#[derive(Debug, Clone)]
pub struct ActionQueue {
    buf: Vec<(Action, bool)>,
    len: usize,
    carried: Vec<(Action, bool)>,
    carried_len: usize,
    /// Actions that did not fit in their tick and were applied one tick later, count.
    pub(crate) overflow: u64,
}

impl ActionQueue {
    /// Room for `capacity` actions a tick (the only allocation).
    pub fn new(capacity: usize) -> Self {
        let c = capacity.max(1);
        Self {
            buf: vec![(Action::BusOff, false); c],
            len: 0,
            carried: vec![(Action::BusOff, false); c],
            carried_len: 0,
            overflow: 0,
        }
    }
    /// Queue one action for this tick.
    pub(crate) fn push(&mut self, a: Action, start: bool) {
        if self.len < self.buf.len() {
            self.buf[self.len] = (a, start);
            self.len += 1;
        } else if self.carried_len < self.carried.len() {
            self.carried[self.carried_len] = (a, start);
            self.carried_len += 1;
            self.overflow += 1;
        } else {
            // Two ticks' worth at once: keep the newest in the last carried place, count it.
            self.carried[self.carried_len - 1] = (a, start);
            self.overflow += 1;
        }
    }
    /// The actions queued for this tick.
    pub fn as_slice(&self) -> &[(Action, bool)] {
        &self.buf[..self.len]
    }
    /// Start the next tick: what was carried over comes first.
    pub fn clear(&mut self) {
        self.len = 0;
        for i in 0..self.carried_len {
            self.buf[i] = self.carried[i];
        }
        self.len = self.carried_len;
        self.carried_len = 0;
    }
}

/// Operator injections in force at once (each undoable by its kind).
pub(crate) const LIVE_SLOTS: usize = 16;

/// One operator injection in force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Live {
    /// What.
    pub(crate) action: Action,
    /// Undone at this tick (`u64::MAX`: until the operator undoes it).
    pub(crate) end_tick: u64,
}

/// Operator injections (`hoistsim inject`, the console) in force: kept so that an undo of a
/// kind ends each with its own parameters, and so that the console can name each with its
/// remaining time. The shaft's e-stop needs no slot (it is latched, and left by the enable
/// edge, not undone).
#[derive(Debug, Clone, Default)]
pub(crate) struct LiveActions {
    slots: [Option<Live>; LIVE_SLOTS],
    /// Injections refused because every slot was busy, count.
    pub(crate) refused: u64,
    /// Injections applied, count.
    pub(crate) applied: u64,
}

impl LiveActions {
    /// Take an injection at tick `tick`: queue it now and keep it for its undo (after
    /// `duration_ticks`, or when the operator says); refused (counted) if every slot is busy.
    pub(crate) fn inject(
        &mut self,
        q: &mut ActionQueue,
        action: Action,
        duration_ticks: Option<u64>,
        tick: u64,
    ) -> Outcome {
        if action != Action::EmergencyStop {
            let Some(i) = self.slots.iter().position(|s| s.is_none()) else {
                self.refused += 1;
                return Outcome::SlotsBusy;
            };
            self.slots[i] = Some(Live {
                action,
                end_tick: duration_ticks.map_or(u64::MAX, |d| tick.saturating_add(d.max(1))),
            });
        }
        self.applied += 1;
        q.push(action, true);
        Outcome::Applied
    }
    /// End every injection of `kind` now, each with its own parameters; how many.
    pub(crate) fn undo(&mut self, q: &mut ActionQueue, kind: &str) -> usize {
        let mut n = 0;
        for s in self.slots.iter_mut() {
            if let Some(l) = *s {
                if l.action.name() == kind {
                    *s = None;
                    q.push(l.action, false);
                    n += 1;
                }
            }
        }
        n
    }

    /// Queue the undo of every timed injection due at `tick`.
    pub(crate) fn due(&mut self, q: &mut ActionQueue, tick: u64) {
        for s in self.slots.iter_mut() {
            if let Some(l) = *s {
                if tick >= l.end_tick {
                    *s = None;
                    q.push(l.action, false);
                }
            }
        }
    }
    /// An operator injection is in force.
    pub(crate) fn any_active(&self) -> bool {
        self.slots.iter().any(|s| s.is_some())
    }
    /// The injections in force, in slot order.
    pub(crate) fn active(&self) -> impl Iterator<Item = &Live> {
        self.slots.iter().flatten()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn injections_beyond_the_slots_are_refused_the_estop_never() {
        let mut q = ActionQueue::new(LIVE_SLOTS * 2 + 1);
        let mut l = LiveActions::default();
        for _ in 0..LIVE_SLOTS {
            assert!(l.inject(&mut q, Action::BusOff, Some(100), 0).applied());
        }
        assert_eq!(
            l.inject(&mut q, Action::BusOff, None, 0),
            Outcome::SlotsBusy,
            "every slot busy"
        );
        assert_eq!(l.refused, 1);
        assert!(
            l.inject(&mut q, Action::EmergencyStop, None, 0).applied(),
            "the e-stop needs no slot"
        );
        assert_eq!(q.as_slice().len(), LIVE_SLOTS + 1);
        q.clear();
        l.due(&mut q, 99);
        assert!(q.as_slice().is_empty());
        l.due(&mut q, 100);
        assert_eq!(
            q.as_slice().len(),
            LIVE_SLOTS,
            "the timed ones are undone on time"
        );
        assert!(!l.any_active());
    }

    #[test]
    fn an_undo_by_kind_ends_each_injection_with_its_own_parameters() {
        use crate::plant::hoist::faults::PlantFaultEvent;
        let mut q = ActionQueue::new(8);
        let mut l = LiveActions::default();
        let a = Action::Plant(PlantFaultEvent::Payload {
            cabin: 0,
            delta_kg: 5000.0,
        });
        let b = Action::Plant(PlantFaultEvent::Payload {
            cabin: 1,
            delta_kg: 700.0,
        });
        l.inject(&mut q, a, None, 0);
        l.inject(&mut q, b, Some(10), 0);
        l.inject(&mut q, Action::BusOff, None, 0);
        q.clear();
        assert_eq!(l.undo(&mut q, "payload"), 2);
        assert_eq!(q.as_slice(), &[(a, false), (b, false)]);
        assert_eq!(l.undo(&mut q, "payload"), 0, "nothing left of that kind");
        assert_eq!(l.active().count(), 1);
    }

    #[test]
    fn acks_carry_the_outcome_of_their_own_request() {
        let acks = InjectionAcks::default();
        assert_eq!(acks.get(5), None);
        acks.record(5, Outcome::NothingToUndo);
        assert_eq!(acks.get(5), Some(Outcome::NothingToUndo));
        acks.record(5 + ACK_SLOTS as u64, Outcome::Applied);
        assert_eq!(acks.get(5), None, "overwritten by a newer request");
        assert_eq!(acks.get(5 + ACK_SLOTS as u64), Some(Outcome::Applied));
    }

    #[test]
    fn a_full_queue_carries_actions_to_the_next_tick_and_counts_them() {
        let mut q = ActionQueue::new(2);
        for _ in 0..3 {
            q.push(Action::BusOff, true);
        }
        assert_eq!(q.as_slice().len(), 2);
        assert_eq!(q.overflow, 1);
        q.clear();
        assert_eq!(q.as_slice().len(), 1, "carried, not dropped");
    }
}
