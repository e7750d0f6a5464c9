//! The CiA 402 (IEC 61800-7-201) drive state machine: controlword 0x6040 in, statusword
//! 0x6041 out. A controlword the current state has no transition for is ignored (the
//! statusword stays). Pure: the plant's emergency stop and faults reach it as calls.

/// The drive's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DriveState {
    /// Switch on disabled (after boot, after a fault reset, after disable voltage).
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on (no torque).
    SwitchedOn,
    /// Operation enabled: the drive applies the target torque, the brake is released.
    OperationEnabled,
    /// Quick stop active: the plant's emergency stop (drive off, safety brake applied).
    QuickStopActive,
    /// Fault reaction active (one tick: the plant goes to its safe state).
    FaultReactionActive,
    /// Fault.
    Fault,
}

impl DriveState {
    /// Every state, in the order the console's `canopen.drive_states` names them.
    pub(crate) const ALL: [DriveState; 7] = [
        DriveState::SwitchOnDisabled,
        DriveState::ReadyToSwitchOn,
        DriveState::SwitchedOn,
        DriveState::OperationEnabled,
        DriveState::QuickStopActive,
        DriveState::FaultReactionActive,
        DriveState::Fault,
    ];
    /// Its place in [`DriveState::ALL`].
    pub(crate) fn index(self) -> usize {
        DriveState::ALL.iter().position(|s| *s == self).unwrap_or(0)
    }
    /// The statusword's state bits (0-3, 5, 6) and voltage enabled (4).
    pub(crate) fn statusword_bits(self) -> u16 {
        match self {
            DriveState::SwitchOnDisabled => 0x0040,
            DriveState::ReadyToSwitchOn => 0x0031,
            DriveState::SwitchedOn => 0x0033,
            DriveState::OperationEnabled => 0x0037,
            DriveState::QuickStopActive => 0x0017,
            DriveState::FaultReactionActive => 0x001F,
            DriveState::Fault => 0x0018,
        }
    }
    /// Name for logs and docs.
    pub(crate) fn name(self) -> &'static str {
        match self {
            DriveState::SwitchOnDisabled => "switch on disabled",
            DriveState::ReadyToSwitchOn => "ready to switch on",
            DriveState::SwitchedOn => "switched on",
            DriveState::OperationEnabled => "operation enabled",
            DriveState::QuickStopActive => "quick stop active",
            DriveState::FaultReactionActive => "fault reaction active",
            DriveState::Fault => "fault",
        }
    }
}

/// The device control commands of the controlword (CiA 402 table "command coding").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Command {
    /// Shutdown: 0xxx x110.
    Shutdown,
    /// Switch on: 0xxx 0111.
    SwitchOn,
    /// Switch on + enable operation: 0xxx 1111.
    EnableOperation,
    /// Disable voltage: 0xxx xx0x.
    DisableVoltage,
    /// Quick stop: 0xxx x01x.
    QuickStop,
    /// Fault reset: the 0 -> 1 edge of bit 7.
    FaultReset,
}

/// Decode a controlword (the fault-reset edge needs the previous word).
pub(crate) fn command(cw: u16, previous: u16) -> Option<Command> {
    if cw & 0x80 != 0 {
        return (previous & 0x80 == 0).then_some(Command::FaultReset);
    }
    if cw & 0x02 == 0 {
        return Some(Command::DisableVoltage);
    }
    if cw & 0x04 == 0 {
        return Some(Command::QuickStop);
    }
    match cw & 0x0F {
        0x06 | 0x0E => Some(Command::Shutdown),
        0x07 => Some(Command::SwitchOn),
        0x0F => Some(Command::EnableOperation),
        _ => None,
    }
}

/// What a command did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Transition {
    /// The state changed (CiA 402 transition number).
    To(DriveState, u8),
    /// The command is valid but changes nothing here (e.g. shutdown when ready).
    Same,
    /// CiA 402 has no such transition from this state: ignored.
    Forbidden,
}

/// The state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Cia402 {
    /// Current state.
    pub(crate) state: DriveState,
    /// The last controlword written.
    pub(crate) controlword: u16,
}

impl Default for Cia402 {
    fn default() -> Self {
        Self {
            state: DriveState::SwitchOnDisabled,
            controlword: 0,
        }
    }
}

impl Cia402 {
    /// Apply a controlword. `fault_clearable`: whether the plant would leave its safe state
    /// (a latched plant fault cannot be reset).
    pub(crate) fn write(&mut self, cw: u16, fault_clearable: bool) -> Transition {
        use DriveState as S;
        let prev = self.controlword;
        self.controlword = cw;
        if cw == prev {
            // A cyclic RPDO repeats the controlword: nothing new is asked.
            return Transition::Same;
        }
        let Some(c) = command(cw, prev) else {
            return if cw & 0x80 != 0 {
                Transition::Same
            } else {
                Transition::Forbidden
            };
        };
        let to = |s: DriveState, n: u8| Transition::To(s, n);
        let t = match (self.state, c) {
            (S::SwitchOnDisabled, Command::Shutdown) => to(S::ReadyToSwitchOn, 2),
            (S::ReadyToSwitchOn, Command::SwitchOn) => to(S::SwitchedOn, 3),
            (S::ReadyToSwitchOn, Command::EnableOperation) => to(S::OperationEnabled, 34),
            (S::SwitchedOn, Command::EnableOperation) => to(S::OperationEnabled, 4),
            (S::OperationEnabled, Command::SwitchOn) => to(S::SwitchedOn, 5),
            (S::SwitchedOn, Command::Shutdown) => to(S::ReadyToSwitchOn, 6),
            (S::ReadyToSwitchOn, Command::DisableVoltage | Command::QuickStop) => {
                to(S::SwitchOnDisabled, 7)
            }
            (S::OperationEnabled, Command::Shutdown) => to(S::ReadyToSwitchOn, 8),
            (S::OperationEnabled, Command::DisableVoltage) => to(S::SwitchOnDisabled, 9),
            (S::SwitchedOn, Command::DisableVoltage | Command::QuickStop) => {
                to(S::SwitchOnDisabled, 10)
            }
            (S::OperationEnabled, Command::QuickStop) => to(S::QuickStopActive, 11),
            (S::QuickStopActive, Command::DisableVoltage) => to(S::SwitchOnDisabled, 12),
            (S::Fault, Command::FaultReset) if fault_clearable => to(S::SwitchOnDisabled, 15),
            (S::Fault, Command::FaultReset) => Transition::Forbidden,
            (S::ReadyToSwitchOn, Command::Shutdown) => Transition::Same,
            (S::SwitchOnDisabled, Command::DisableVoltage | Command::QuickStop) => Transition::Same,
            (S::QuickStopActive, Command::QuickStop) => Transition::Same,
            (S::OperationEnabled, Command::EnableOperation) => Transition::Same,
            (S::SwitchedOn, Command::SwitchOn) => Transition::Same,
            (_, Command::FaultReset) => Transition::Same,
            _ => Transition::Forbidden,
        };
        if let Transition::To(s, _) = t {
            self.state = s;
        }
        t
    }

    /// A fault (plant, supervision, watchdog, heartbeat): fault reaction active, then (at
    /// [`Self::settle`]) fault. True if it is new.
    pub(crate) fn fault(&mut self) -> bool {
        if matches!(
            self.state,
            DriveState::Fault | DriveState::FaultReactionActive
        ) {
            return false;
        }
        self.state = DriveState::FaultReactionActive;
        true
    }

    /// End of a tick (after the statusword went out): the fault reaction is complete (the
    /// plant is in its safe state); a quick stop ends in switch on disabled.
    pub(crate) fn settle(&mut self) {
        match self.state {
            DriveState::FaultReactionActive => self.state = DriveState::Fault,
            DriveState::QuickStopActive => self.state = DriveState::SwitchOnDisabled,
            _ => {}
        }
    }

    /// Applying torque (and the brake released).
    pub(crate) fn enabled(&self) -> bool {
        self.state == DriveState::OperationEnabled
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use DriveState as S;

    #[test]
    fn every_transition_of_the_standard_and_a_forbidden_one_ignored() {
        let mut d = Cia402::default();
        assert_eq!(d.write(0x0F, true), Transition::Forbidden, "SOD: enable op");
        assert_eq!(d.state, S::SwitchOnDisabled);
        assert_eq!(d.write(0x06, true), Transition::To(S::ReadyToSwitchOn, 2));
        assert_eq!(d.write(0x07, true), Transition::To(S::SwitchedOn, 3));
        assert_eq!(d.write(0x0F, true), Transition::To(S::OperationEnabled, 4));
        assert_eq!(d.write(0x07, true), Transition::To(S::SwitchedOn, 5));
        assert_eq!(d.write(0x06, true), Transition::To(S::ReadyToSwitchOn, 6));
        assert_eq!(d.write(0x00, true), Transition::To(S::SwitchOnDisabled, 7));
        d.write(0x06, true);
        d.write(0x0F, true);
        assert_eq!(d.write(0x06, true), Transition::To(S::ReadyToSwitchOn, 8));
        d.write(0x0F, true);
        assert_eq!(d.write(0x00, true), Transition::To(S::SwitchOnDisabled, 9));
        d.write(0x06, true);
        d.write(0x07, true);
        assert_eq!(d.write(0x02, true), Transition::To(S::SwitchOnDisabled, 10));
        d.write(0x06, true);
        d.write(0x0F, true);
        assert_eq!(d.write(0x0B, true), Transition::To(S::QuickStopActive, 11));
        assert_eq!(d.state.statusword_bits() & 0x20, 0, "quick stop bit low");
        assert_eq!(d.write(0x00, true), Transition::To(S::SwitchOnDisabled, 12));
        d.write(0x06, true);
        d.write(0x0F, true);
        d.write(0x0B, true);
        assert_eq!(
            d.write(0x0F, true),
            Transition::Forbidden,
            "no transition 16"
        );
        d.settle();
        assert_eq!(d.state, S::SwitchOnDisabled, "a quick stop ends disabled");
        d.write(0x06, true);
        d.write(0x0F, true);
        assert!(d.fault());
        assert_eq!(d.state, S::FaultReactionActive);
        d.settle();
        assert_eq!(d.state.statusword_bits(), 0x0018);
        assert_eq!(
            d.write(0x0F, true),
            Transition::Same,
            "a repeated word asks nothing"
        );
        assert_eq!(d.write(0x07, true), Transition::Forbidden);
        assert_eq!(
            d.write(0x80, false),
            Transition::Forbidden,
            "latched plant fault"
        );
        assert_eq!(d.write(0x00, true), Transition::Forbidden);
        assert_eq!(d.write(0x80, true), Transition::To(S::SwitchOnDisabled, 15));
        assert_eq!(d.write(0x80, true), Transition::Same, "no edge, no reset");
    }
}
