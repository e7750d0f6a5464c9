//! The event engine inside the HIL tick ([`TickHooks`]): fires scenario events on their
//! triggers, undoes timed ones, and tracks the expectations. Everything is sized at
//! construction; a tick neither allocates nor formats.

use super::event::Trigger;
use super::expect::{Expect, ExpectState, Reference};
use super::file::{Event, Scenario};
use crate::plant::Outputs;
use crate::rt::action::ActionQueue;
use crate::rt::hooks::{TickHooks, TickView};

/// Run state of one event.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EventRun {
    /// Fire time, s.
    pub fired_s: Option<f64>,
    /// Cabin 1 depth when it fired, m.
    pub(crate) fired_depth1_m: f64,
    /// Undo at this tick.
    pub(crate) end_tick: Option<u64>,
    /// Undone.
    pub(crate) undone: bool,
    prev: f64,
}

/// Engine state.
#[derive(Debug, Clone)]
pub struct EventEngine {
    /// Scenario events.
    pub(crate) events: Vec<Event>,
    /// Their run state.
    pub runs: Vec<EventRun>,
    /// Expectations.
    pub expects: Vec<Expect>,
    /// Their tracking state.
    pub states: Vec<ExpectState>,
    /// Highest rope tension seen, N.
    pub(crate) peak_tension_n: f64,
    /// Lowest rope tension seen, N.
    pub(crate) min_tension_n: f64,
    /// Highest wheel surface speed seen, m/s.
    pub(crate) peak_speed_m_s: f64,
    /// Largest accumulated slip seen, m.
    pub(crate) max_slip_m: f64,
}

impl Default for EventEngine {
    fn default() -> Self {
        Self::new(Vec::new(), Vec::new())
    }
}

impl EventEngine {
    /// Build for these events and expectations (the only allocation).
    pub(crate) fn new(events: Vec<Event>, expects: Vec<Expect>) -> Self {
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

    /// Queue what happens at the start of tick `tick` (plant time `t_s`, outputs of the last
    /// tick `out`); `start = false` undoes.
    pub fn poll(
        &mut self,
        tick: u64,
        t_s: f64,
        out: &Outputs,
        dt_s: f64,
        radius_m: f64,
        q: &mut ActionQueue,
    ) {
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
                    r.end_tick = dur
                        .map(|d| tick.saturating_add(((d / dt_s).round().clamp(1.0, 1e18)) as u64));
                    q.push(action, true);
                }
            } else if !r.undone && r.end_tick.is_some_and(|t| tick >= t) {
                r.undone = true;
                let action = e.action;
                q.push(action, false);
            }
        }
    }

    /// Track the expectations on the outputs of the tick just done.
    pub fn observe(&mut self, out: &Outputs, radius_m: f64, new_trips: u16, flags: u16) {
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

    /// Any event in force (fired, not undone, with a duration) or permanent.
    pub(crate) fn any_active(&self) -> bool {
        self.runs.iter().any(|r| r.fired_s.is_some() && !r.undone)
    }
}

impl TickHooks for EventEngine {
    fn max_actions_per_tick(&self) -> usize {
        // Each event fires or is undone at most once per tick.
        self.events.len()
    }
    fn due(&mut self, at: &TickView<'_>, q: &mut ActionQueue) {
        self.poll(at.tick, at.t_s, at.out, at.dt_s, at.radius_m, q);
    }
    fn observe(&mut self, at: &TickView<'_>, new_trips: u16, flags: u16) {
        EventEngine::observe(self, at.out, at.radius_m, new_trips, flags);
    }
    fn any_active(&self) -> bool {
        EventEngine::any_active(self)
    }
    fn live(&self, v: &mut crate::rt::snapshot::LiveView) {
        for (slot, r) in v.event_t_s.iter_mut().zip(&self.runs) {
            *slot = r.fired_s.unwrap_or(f64::NAN);
        }
        for (i, (x, st)) in self.expects.iter().zip(&self.states).enumerate() {
            if i >= crate::rt::snapshot::MAX_EXPECTS {
                break;
            }
            v.expect_value[i] = st.value;
            v.expect_state[i] = st.live_state(x);
        }
    }
}
