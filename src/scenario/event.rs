//! What a scenario event does (its action) and when it fires (its trigger).

use super::signal::Signal;

pub use crate::rt::action::Action;

/// Every kind an event or an injection can name (the loop's vocabulary, declared in
/// [`crate::rt::action`]).
pub(crate) use crate::rt::action::KINDS;

/// When an event fires.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Trigger {
    /// At the next tick (live injection).
    Now,
    /// At this plant time, s.
    AtTime(f64),
    /// When cabin `cabin` (0/1) passes this depth in either direction, m.
    AtDepth {
        /// Cabin index.
        cabin: usize,
        /// Depth, m.
        depth_m: f64,
    },
    /// When a signal goes above (or below) a value.
    When {
        /// The signal.
        signal: Signal,
        /// True: fires when above; false: when below.
        above: bool,
        /// Threshold, in the signal's unit.
        value: f64,
    },
}
