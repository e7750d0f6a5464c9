//! When a run stops: a shutdown flag (signals, an embedding caller), a tick limit, or the
//! plant resting in its safe state.

use super::hooks::TickHooks;
use super::tick::HilLoop;
use crate::can::Bus;
use std::sync::atomic::{AtomicBool, Ordering};

/// Stop conditions.
#[derive(Debug, Clone, Copy, Default)]
pub struct StopWhen {
    /// After this many ticks.
    pub max_ticks: Option<u64>,
    /// Once in the safe state with the drum held for this long (simulated s).
    pub safe_and_held_s: Option<f64>,
}

/// Tracks [`StopWhen`] over a run.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StopCheck {
    when: StopWhen,
    held_since: Option<f64>,
}

impl StopCheck {
    /// For these conditions.
    pub(crate) fn new(when: StopWhen) -> Self {
        Self {
            when,
            held_since: None,
        }
    }
    /// Should the run stop now?
    pub(crate) fn now<B: Bus, H: TickHooks>(
        &mut self,
        lp: &HilLoop<B, H>,
        stop: &AtomicBool,
    ) -> bool {
        if stop.load(Ordering::Relaxed) {
            return true;
        }
        if self.when.max_ticks.is_some_and(|m| lp.ticks() >= m) {
            return true;
        }
        if let Some(h) = self.when.safe_and_held_s {
            if lp.is_safe() && lp.outputs().drum_stuck {
                let t0 = *self.held_since.get_or_insert(lp.t_s());
                return lp.t_s() - t0 >= h;
            }
            self.held_since = None;
        }
        false
    }
}

/// How a run is told to stop from outside (signals, an embedding caller), and which signal
/// asked: the run then ends cleanly and its verdict says INTERRUPTED.
#[derive(Debug, Clone, Default)]
pub(crate) struct Shutdown {
    /// Set to stop the run (by a signal, or by the command itself).
    pub(crate) stop: std::sync::Arc<AtomicBool>,
    /// The signal that arrived (0: none).
    pub(crate) signal: std::sync::Arc<std::sync::atomic::AtomicUsize>,
}

impl Shutdown {
    /// The same signal record with another stop flag (a command that stops its plant itself).
    pub(crate) fn with_stop(&self, stop: std::sync::Arc<AtomicBool>) -> Self {
        Self {
            stop,
            signal: self.signal.clone(),
        }
    }
    /// The signal that arrived, if one did.
    pub(crate) fn received(&self) -> Option<i32> {
        match self.signal.load(Ordering::Relaxed) {
            0 => None,
            s => Some(s as i32),
        }
    }
}
