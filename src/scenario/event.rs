//! What a scenario event does (its action) and when it fires (its trigger).

use super::signal::Signal;
use crate::plant::faults::PlantFaultEvent;

/// What an event does.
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

/// Every event kind name (for error messages and the docs).
pub const KINDS: [&str; 15] = [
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

/// When an event fires.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trigger {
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
