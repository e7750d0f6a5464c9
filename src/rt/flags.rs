//! The loop's flags as a vocabulary declared once: the bit set the tick hands to its hooks
//! (scenario expectations watch them by name) and the names reports print.

/// A loop flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub(crate) enum LoopFlag {
    /// Watchdog tripped.
    Watchdog = 0,
    /// Emergency stop latched.
    EmergencyStop = 1,
    /// Safe state (any cause).
    SafeState = 2,
    /// Safety circuit opened by a supervision trip (or a stall under policy `trip`).
    SafetyCircuit = 3,
    /// Numerical fault.
    NumericalFault = 4,
    /// Any plant fault.
    PlantFault = 5,
    /// A command was rejected this tick.
    BadInput = 6,
    /// The wheel is held by the brake.
    DrumHeld = 7,
    /// The loop stalled beyond `hil.max_stall_ms` within the last second.
    TimingDegraded = 8,
}

/// Every flag with its name, in bit order.
pub(crate) const LOOP_FLAGS: [(LoopFlag, &str); 9] = [
    (LoopFlag::Watchdog, "watchdog"),
    (LoopFlag::EmergencyStop, "emergency-stop"),
    (LoopFlag::SafeState, "safe-state"),
    (LoopFlag::SafetyCircuit, "safety-circuit"),
    (LoopFlag::NumericalFault, "numerical-fault"),
    (LoopFlag::PlantFault, "plant-fault"),
    (LoopFlag::BadInput, "bad-input"),
    (LoopFlag::DrumHeld, "drum-held"),
    (LoopFlag::TimingDegraded, "timing-degraded"),
];

impl LoopFlag {
    /// By name.
    pub(crate) fn parse(s: &str) -> Option<Self> {
        LOOP_FLAGS.iter().find(|(_, n)| *n == s).map(|(f, _)| *f)
    }
    /// Name.
    pub(crate) fn name(self) -> &'static str {
        LOOP_FLAGS[self as usize].1
    }
    /// Bit in a flag set.
    pub(crate) fn bit(self) -> u16 {
        1 << self as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bits_are_distinct() {
        let mut all = 0u16;
        for (i, (f, n)) in LOOP_FLAGS.iter().enumerate() {
            assert_eq!(*f as usize, i);
            assert_eq!(LoopFlag::parse(n), Some(*f));
            assert_eq!(all & f.bit(), 0);
            all |= f.bit();
        }
    }
}
