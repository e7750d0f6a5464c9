//! What plugs into the tick from above, as traits `rt` defines (dependencies point down:
//! `scenario` and `controller` implement these, `rt` never names them).

use super::action::ActionQueue;
use crate::can::Frame;
use crate::plant::Outputs;

/// The tick as a hook sees it.
#[derive(Debug, Clone, Copy)]
pub struct TickView<'a> {
    /// Ticks done (before the tick for [`TickHooks::due`], after it for
    /// [`TickHooks::observe`]).
    pub(crate) tick: u64,
    /// Plant time, s.
    pub(crate) t_s: f64,
    /// Tick length, s.
    pub(crate) dt_s: f64,
    /// Outputs (of the last tick for `due`, of this tick for `observe`).
    pub(crate) out: &'a Outputs,
    /// Wheel radius in force, m.
    pub(crate) radius_m: f64,
}

/// Scenario-style hooks: actions due at a tick, and what each tick showed.
pub trait TickHooks: Send {
    /// The most actions one call of [`Self::due`] can queue (sizes the queue at start-up).
    fn max_actions_per_tick(&self) -> usize;
    /// Queue the actions due at the start of the tick.
    fn due(&mut self, at: &TickView<'_>, q: &mut ActionQueue);
    /// After the tick: its outputs, the supervision trips new this tick, the loop flags now
    /// ([`super::flags::LoopFlag`] bits).
    fn observe(&mut self, at: &TickView<'_>, new_trips: u16, flags: u16);
    /// A hook action (a timed fault) is in force now (`PlantStatus.FaultInjected`).
    fn any_active(&self) -> bool;
    /// Fill the hook's part of the live view (a scenario's events and expectations).
    /// Called at the publish rate on the real-time thread: no allocation, no lock.
    fn live(&self, _view: &mut super::snapshot::LiveView) {}
}

/// No hooks.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoHooks;

impl TickHooks for NoHooks {
    fn max_actions_per_tick(&self) -> usize {
        0
    }
    fn due(&mut self, _: &TickView<'_>, _: &mut ActionQueue) {}
    fn observe(&mut self, _: &TickView<'_>, _: u16, _: u16) {}
    fn any_active(&self) -> bool {
        false
    }
}

impl<H: TickHooks> TickHooks for Option<H> {
    fn max_actions_per_tick(&self) -> usize {
        self.as_ref().map_or(0, |h| h.max_actions_per_tick())
    }
    fn due(&mut self, at: &TickView<'_>, q: &mut ActionQueue) {
        if let Some(h) = self {
            h.due(at, q)
        }
    }
    fn observe(&mut self, at: &TickView<'_>, new_trips: u16, flags: u16) {
        if let Some(h) = self {
            h.observe(at, new_trips, flags)
        }
    }
    fn any_active(&self) -> bool {
        self.as_ref().is_some_and(|h| h.any_active())
    }
    fn live(&self, view: &mut super::snapshot::LiveView) {
        if let Some(h) = self {
            h.live(view)
        }
    }
}

/// A controller that runs in the loop's process on the virtual-time driver (the reference
/// controller in `run --fast` and the scenario runner).
pub trait InProcessController {
    /// Take in one plant frame.
    fn on_frame(&mut self, f: &Frame);
    /// The command for plant time `t_s` (the controller's clock is the plant's here).
    fn command(&mut self, t_s: f64) -> Frame;
    /// Its trip is over.
    fn done(&self) -> bool;
}

/// An operator's start/stop of the in-process controller's trip (the console's buttons). A
/// single atomic: the console writes, the controller reads each command (lock-free).
#[derive(Debug, Default)]
pub struct TripControl(std::sync::atomic::AtomicU8);

/// What [`TripControl`] asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TripRequest {
    /// Drive the trip (the default).
    Run,
    /// Wait at the start, brake applied, until told to run.
    Hold,
    /// Stop now at the trip's deceleration (a normal stop, not an e-stop) and end the trip.
    Stop,
}

impl TripControl {
    /// Starting in `r`.
    pub fn new(r: TripRequest) -> Self {
        let c = Self::default();
        c.set(r);
        c
    }
    /// Ask for `r`.
    pub(crate) fn set(&self, r: TripRequest) {
        let v = match r {
            TripRequest::Run => 0,
            TripRequest::Hold => 1,
            TripRequest::Stop => 2,
        };
        self.0.store(v, std::sync::atomic::Ordering::Release);
    }
    /// What is asked now.
    pub(crate) fn get(&self) -> TripRequest {
        match self.0.load(std::sync::atomic::Ordering::Acquire) {
            1 => TripRequest::Hold,
            2 => TripRequest::Stop,
            _ => TripRequest::Run,
        }
    }
}
