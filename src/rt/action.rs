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

impl Action {
    /// Short name.
    pub fn name(&self) -> &'static str {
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
    pub fn name(self) -> &'static str {
        match self {
            Origin::Socket => "inject socket",
            Origin::Console => "console",
        }
    }
}

/// One injection for the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    /// What.
    pub action: Action,
    /// Undone after this long, s (None = stays).
    pub duration_s: Option<f64>,
    /// Its number, for the acknowledgement ([`InjectionAcks`]).
    pub seq: u64,
    /// End an injection of this kind now (and forget its timed undo) instead of starting one.
    pub undo: bool,
    /// Who sent it.
    pub origin: Origin,
}

impl Injection {
    /// The duration in whole ticks of `dt_s` (at least one; saturating, never wrapping).
    pub fn duration_ticks(&self, dt_s: f64) -> Option<u64> {
        self.duration_s
            .map(|d| ((d / dt_s).round().clamp(1.0, u64::MAX as f64 / 2.0)) as u64)
    }
}

/// Acknowledgements the loop writes for the injections it took (applied or refused), so the
/// sender can answer `ok` only for what really happened. Fixed size, atomics only: the loop
/// writes without allocating; the sender polls for its number.
#[derive(Debug)]
pub struct InjectionAcks {
    slots: [std::sync::atomic::AtomicU64; ACK_SLOTS],
}

/// Acknowledgement slots (more injections in flight than this overwrite the oldest).
pub const ACK_SLOTS: usize = 64;

impl Default for InjectionAcks {
    fn default() -> Self {
        Self {
            slots: std::array::from_fn(|_| std::sync::atomic::AtomicU64::new(u64::MAX)),
        }
    }
}

impl InjectionAcks {
    /// The loop took injection `seq`: applied or refused.
    pub fn record(&self, seq: u64, applied: bool) {
        self.slots[(seq as usize) % ACK_SLOTS].store(
            seq << 1 | applied as u64,
            std::sync::atomic::Ordering::Release,
        );
    }
    /// What the loop did with `seq`, if it has taken it.
    pub fn get(&self, seq: u64) -> Option<bool> {
        let v = self.slots[(seq as usize) % ACK_SLOTS].load(std::sync::atomic::Ordering::Acquire);
        (v != u64::MAX && v >> 1 == seq).then_some(v & 1 == 1)
    }
}

/// Live injections that can be timed (undone later) at once.
pub const LIVE_SLOTS: usize = 16;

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
    pub overflow: u64,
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
    pub fn push(&mut self, a: Action, start: bool) {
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

#[derive(Debug, Clone, Copy, PartialEq)]
struct Live {
    action: Action,
    end_tick: u64,
}

/// Live injections (`hoistsim inject`, the console) waiting to be undone.
#[derive(Debug, Clone, Default)]
pub struct LiveActions {
    slots: [Option<Live>; LIVE_SLOTS],
    /// Timed injections refused because every slot was busy, count.
    pub refused: u64,
    /// Injections applied, count.
    pub applied: u64,
}

impl LiveActions {
    /// Take an injection at tick `tick`: queue it now and, if timed, its undo after
    /// `duration_ticks`; false (refused, counted) if it is timed and every slot is busy.
    pub fn inject(
        &mut self,
        q: &mut ActionQueue,
        action: Action,
        duration_ticks: Option<u64>,
        tick: u64,
    ) -> bool {
        if let Some(d) = duration_ticks {
            let Some(i) = self.slots.iter().position(|s| s.is_none()) else {
                self.refused += 1;
                return false;
            };
            self.slots[i] = Some(Live {
                action,
                end_tick: tick.saturating_add(d.max(1)),
            });
        }
        self.applied += 1;
        q.push(action, true);
        true
    }
    /// End every injection of `action`'s kind now: forget its timed undo and queue the undo.
    pub fn undo(&mut self, q: &mut ActionQueue, action: Action) {
        for s in self.slots.iter_mut() {
            if s.is_some_and(|l| l.action.name() == action.name()) {
                *s = None;
            }
        }
        q.push(action, false);
    }

    /// Queue the undo of every timed injection due at `tick`.
    pub fn due(&mut self, q: &mut ActionQueue, tick: u64) {
        for s in self.slots.iter_mut() {
            if let Some(l) = *s {
                if tick >= l.end_tick {
                    *s = None;
                    q.push(l.action, false);
                }
            }
        }
    }
    /// A timed injection is in force.
    pub fn any_active(&self) -> bool {
        self.slots.iter().any(|s| s.is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timed_injections_beyond_the_slots_are_refused_permanent_ones_never() {
        let mut q = ActionQueue::new(LIVE_SLOTS * 2 + 1);
        let mut l = LiveActions::default();
        for _ in 0..LIVE_SLOTS {
            assert!(l.inject(&mut q, Action::BusOff, Some(100), 0));
        }
        assert!(
            !l.inject(&mut q, Action::BusOff, Some(100), 0),
            "every slot busy"
        );
        assert_eq!(l.refused, 1);
        assert!(
            l.inject(&mut q, Action::EmergencyStop, None, 0),
            "a permanent one needs no slot"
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
