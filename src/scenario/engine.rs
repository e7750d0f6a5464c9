//! The event engine inside the HIL tick: fires scenario events on their triggers and live
//! injections at the next tick, undoes timed ones, and tracks the expectations. Everything is
//! sized at construction; a tick neither allocates nor formats.

use super::event::{Action, Trigger};
use super::expect::{Expect, ExpectState, Reference};
use super::file::{Event, Scenario};
use crate::plant::Outputs;

/// Live injections that can be active at once.
pub const LIVE_SLOTS: usize = 16;
/// Most actions applied in one tick.
pub const MAX_ACTIONS_PER_TICK: usize = 32;

/// Run state of one event.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EventRun {
    /// Fire time, s.
    pub fired_s: Option<f64>,
    /// Cabin 1 depth when it fired, m.
    pub fired_depth1_m: f64,
    /// Undo at this tick.
    pub end_tick: Option<u64>,
    /// Undone.
    pub undone: bool,
    prev: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Live {
    action: Action,
    end_tick: Option<u64>,
}

/// Engine state.
#[derive(Debug, Clone)]
pub struct EventEngine {
    /// Scenario events.
    pub events: Vec<Event>,
    /// Their run state.
    pub runs: Vec<EventRun>,
    /// Expectations.
    pub expects: Vec<Expect>,
    /// Their tracking state.
    pub states: Vec<ExpectState>,
    live: [Option<Live>; LIVE_SLOTS],
    /// Live injections refused because every slot was busy, count.
    pub live_refused: u64,
    /// Live injections applied, count.
    pub live_applied: u64,
    /// Actions that could not be applied in their tick (more than [`MAX_ACTIONS_PER_TICK`]), count.
    pub actions_deferred: u64,
    actions: [(Action, bool); MAX_ACTIONS_PER_TICK],
    n_actions: usize,
    /// Highest rope tension seen, N.
    pub peak_tension_n: f64,
    /// Lowest rope tension seen, N.
    pub min_tension_n: f64,
    /// Highest wheel surface speed seen, m/s.
    pub peak_speed_m_s: f64,
    /// Largest accumulated slip seen, m.
    pub max_slip_m: f64,
}

impl Default for EventEngine {
    fn default() -> Self {
        Self::new(Vec::new(), Vec::new())
    }
}

impl EventEngine {
    /// Build for these events and expectations (the only allocation).
    pub fn new(events: Vec<Event>, expects: Vec<Expect>) -> Self {
        let states = expects
            .iter()
            .map(|x| {
                let idx = match &x.reference {
                    Reference::Event(n) => events.iter().position(|e| &e.name == n),
                    _ => None,
                };
                ExpectState::new(x, idx)
            })
            .collect();
        Self {
            runs: vec![EventRun::default(); events.len()],
            events,
            expects,
            states,
            live: [None; LIVE_SLOTS],
            live_refused: 0,
            live_applied: 0,
            actions_deferred: 0,
            actions: [(Action::BusOff, false); MAX_ACTIONS_PER_TICK],
            n_actions: 0,
            peak_tension_n: f64::NEG_INFINITY,
            min_tension_n: f64::INFINITY,
            peak_speed_m_s: 0.0,
            max_slip_m: 0.0,
        }
    }

    /// From a validated scenario.
    pub fn from_scenario(s: &Scenario) -> Self {
        Self::new(s.events.clone(), s.expects.clone())
    }

    fn push(&mut self, a: Action, on: bool) -> bool {
        if self.n_actions < MAX_ACTIONS_PER_TICK {
            self.actions[self.n_actions] = (a, on);
            self.n_actions += 1;
            true
        } else {
            self.actions_deferred += 1;
            false
        }
    }

    /// Queue a live injection for the next tick; false if it is timed and every slot is busy
    /// (counted here and, by the loop, in `injections_refused`, which the status thread logs).
    pub fn inject(&mut self, action: Action, duration_ticks: Option<u64>, tick: u64) -> bool {
        if let Some(d) = duration_ticks {
            // A timed injection needs a slot to be undone later.
            let Some(i) = self.live.iter().position(|s| s.is_none()) else {
                self.live_refused += 1;
                return false;
            };
            self.live[i] = Some(Live {
                action,
                end_tick: Some(tick + d.max(1)),
            });
        }
        self.live_applied += 1;
        self.push(action, true)
    }

    /// Decide what happens at the start of tick `tick` (plant time `t_s`, outputs of the last
    /// tick `out`): returns the actions to apply, `(action, start)`; `start = false` undoes.
    pub fn poll(
        &mut self,
        tick: u64,
        t_s: f64,
        out: &Outputs,
        dt_s: f64,
        radius_m: f64,
    ) -> &[(Action, bool)] {
        // Live injections were pushed by `inject`; keep them, then add this tick's.
        for i in 0..self.live.len() {
            if let Some(l) = self.live[i] {
                if l.end_tick.is_some_and(|e| tick >= e) {
                    self.live[i] = None;
                    self.push(l.action, false);
                }
            }
        }
        for i in 0..self.events.len() {
            let e = &self.events[i];
            let r = &mut self.runs[i];
            if r.fired_s.is_none() {
                let fire = match e.trigger {
                    Trigger::Now => true,
                    Trigger::AtTime(t) => t_s + 0.5 * dt_s >= t,
                    Trigger::AtDepth { cabin, depth_m } => {
                        let d = out.cabin[cabin].depth_m;
                        let p = r.prev;
                        r.prev = d;
                        tick > 0 && (p - depth_m) * (d - depth_m) <= 0.0 && p != d
                    }
                    Trigger::When {
                        signal,
                        above,
                        value,
                    } => {
                        let v = signal.value(out, radius_m);
                        if above {
                            v > value
                        } else {
                            v < value
                        }
                    }
                };
                if fire {
                    let action = e.action;
                    let dur = e.duration_s;
                    let r = &mut self.runs[i];
                    r.fired_s = Some(t_s);
                    r.fired_depth1_m = out.cabin[0].depth_m;
                    r.end_tick = dur.map(|d| tick + ((d / dt_s).round() as u64).max(1));
                    self.push(action, true);
                }
            } else if !r.undone && r.end_tick.is_some_and(|t| tick >= t) {
                r.undone = true;
                let action = e.action;
                self.push(action, false);
            }
        }
        let n = self.n_actions;
        self.n_actions = 0;
        &self.actions[..n]
    }

    /// The `i`-th action of the last [`Self::poll`].
    pub fn action_at(&self, i: usize) -> (Action, bool) {
        self.actions[i]
    }

    /// Track the expectations on the outputs of the tick just done.
    pub fn observe(&mut self, out: &Outputs, radius_m: f64, new_trips: u16, flags: u8) {
        for b in &out.branch {
            self.peak_tension_n = self
                .peak_tension_n
                .max(b.tension_drum_n.max(b.tension_cabin_n));
            self.min_tension_n = self
                .min_tension_n
                .min(b.tension_drum_n.min(b.tension_cabin_n));
        }
        self.peak_speed_m_s = self
            .peak_speed_m_s
            .max((out.drum_speed_rad_s * radius_m).abs());
        self.max_slip_m = self.max_slip_m.max(out.hoist.slip_m.abs());
        for i in 0..self.expects.len() {
            let fired = self.states[i]
                .event_index
                .and_then(|k| self.runs[k].fired_s);
            self.states[i].observe(&self.expects[i], out, radius_m, fired, new_trips, flags);
        }
    }

    /// Any event or live injection in force (fired, not undone, with a duration) or permanent.
    pub fn any_active(&self) -> bool {
        self.live.iter().any(|l| l.is_some())
            || self.runs.iter().any(|r| r.fired_s.is_some() && !r.undone)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timed_injections_beyond_the_slots_are_refused_permanent_ones_never() {
        let mut e = EventEngine::default();
        for _ in 0..LIVE_SLOTS {
            assert!(e.inject(Action::BusOff, Some(100), 0));
        }
        assert!(!e.inject(Action::BusOff, Some(100), 0), "every slot busy");
        assert_eq!(e.live_refused, 1);
        assert!(
            e.inject(Action::EmergencyStop, None, 0),
            "a permanent one needs no slot"
        );
        let out = Outputs::default();
        let n = e.poll(0, 0.0, &out, 0.001, 2.25).len();
        assert_eq!(
            n,
            LIVE_SLOTS + 1,
            "the accepted ones apply at the next tick"
        );
        let undone = e.poll(100, 0.1, &out, 0.001, 2.25).len();
        assert_eq!(undone, LIVE_SLOTS, "and the timed ones are undone on time");
    }
}
