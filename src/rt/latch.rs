//! The command latch: the last valid command, the watchdog and the safe state.
//!
//! Documented behaviour (README "HIL loop"):
//! * Before the first valid command the plant is `Ready`: no drive torque, safety brake
//!   applied (it holds the shaft), watchdog not armed.
//! * A valid command is applied from the next tick boundary on (up to one tick of latency).
//! * Watchdog: once armed, when the loop has listened for `watchdog_ns` without a valid
//!   command it trips: drive torque removed, safety brake applied, `FaultWatchdog` set, mode
//!   `SafeState`. Listening time is the loop's own running time (see [`super::pacer`]): a
//!   stall of the plant is never counted against the controller. `EmergencyStop = 1`, a
//!   supervision trip and (policy `trip`) a stall do the same. Recovery needs a fresh enable
//!   edge: a valid command with `DriveEnable = 0`, then one with `DriveEnable = 1` and
//!   `EmergencyStop = 0`.
//! * A plant fault (numerical, geometry, bad input) latches mode `Fault`; it is held by the
//!   plant state, not here.

use crate::can::dbc::DriveCommand;
use crate::plant::{Drive, Input};

/// Plant mode on the bus (`PlantStatus.PlantMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Waiting for the first valid command.
    Ready = 1,
    /// Applying commands.
    Running = 2,
    /// Watchdog, emergency stop, supervision or stall trip: brake applied, no torque.
    SafeState = 3,
    /// Plant fault latched.
    Fault = 4,
}

impl Mode {
    /// Name for logs and reports.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Mode::Ready => "Ready",
            Mode::Running => "Running",
            Mode::SafeState => "SafeState",
            Mode::Fault => "Fault",
        }
    }
}

/// Why the safe state was entered (the first cause of the current safe state).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafeCause {
    /// The controller went silent.
    Watchdog,
    /// `EmergencyStop = 1` from the controller.
    CommandedEmergencyStop,
    /// The shaft's e-stop (an injected event or the operator).
    ShaftEmergencyStop,
    /// A supervision function with action `trip`.
    Supervision,
    /// A loop stall under `hil.stall_policy = "trip"`.
    Stall,
    /// The operator claimed command authority for another client while the hoist ran.
    Handover,
}

impl SafeCause {
    /// Name for logs and reports.
    pub(crate) fn name(self) -> &'static str {
        match self {
            SafeCause::Watchdog => "watchdog",
            SafeCause::CommandedEmergencyStop => "emergency stop commanded",
            SafeCause::ShaftEmergencyStop => "shaft emergency stop",
            SafeCause::Supervision => "supervision trip",
            SafeCause::Stall => "loop stall",
            SafeCause::Handover => "command authority handed over by the operator",
        }
    }
}

/// Latched command and safe-state logic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLatch {
    /// Last valid command's torque, N m.
    pub torque_nm: f64,
    /// Last valid command's enable.
    pub(crate) enable: bool,
    /// Last valid command's brake release.
    pub(crate) brake_release: bool,
    /// Armed by the first valid command.
    pub armed: bool,
    /// Listening time since the last valid command, ns.
    pub(crate) silent_ns: u64,
    /// Safe state latched.
    pub(crate) safe: bool,
    /// The first cause of the safe state in force.
    pub(crate) cause: Option<SafeCause>,
    /// The watchdog tripped (until recovery).
    pub watchdog_fault: bool,
    /// An emergency stop is latched (commanded or the shaft's).
    pub(crate) estop: bool,
    /// A supervision function opened the safety circuit.
    pub(crate) supervision_trip: bool,
    /// A stall opened the safety circuit (policy `trip`).
    pub stall_trip: bool,
    /// A `DriveEnable = 0` was seen while safe (first half of the recovery edge).
    pub(crate) saw_disable: bool,
    /// The last command recovered from the safe state (the loop resets the supervision
    /// latches and clears this).
    pub(crate) recovered: bool,
}

impl Default for CommandLatch {
    fn default() -> Self {
        Self {
            torque_nm: 0.0,
            enable: false,
            brake_release: false,
            armed: false,
            silent_ns: 0,
            safe: false,
            cause: None,
            watchdog_fault: false,
            estop: false,
            supervision_trip: false,
            stall_trip: false,
            saw_disable: false,
            recovered: false,
        }
    }
}

impl CommandLatch {
    fn enter_safe(&mut self, c: SafeCause) {
        if !self.safe {
            self.cause = Some(c);
        }
        self.safe = true;
        self.saw_disable = false;
    }

    /// Apply one valid command (already checked).
    pub(crate) fn command(&mut self, c: &DriveCommand) {
        self.apply(
            c.torque_command as f64,
            c.drive_enable,
            c.brake_release,
            c.emergency_stop,
        );
    }

    /// Apply one command's fields: the DriveCommand rule for any source (the bus through
    /// [`Self::command`], the FMU's inputs each tick). An emergency stop enters the safe state;
    /// leaving it takes the drive disabled and then enabled again, without the stop.
    pub(crate) fn apply(
        &mut self,
        torque_nm: f64,
        enable: bool,
        brake_release: bool,
        emergency_stop: bool,
    ) {
        self.armed = true;
        self.silent_ns = 0;
        self.torque_nm = torque_nm;
        self.enable = enable;
        self.brake_release = brake_release;
        if emergency_stop {
            self.enter_safe(SafeCause::CommandedEmergencyStop);
            self.estop = true;
        } else if self.safe {
            if !enable {
                self.saw_disable = true;
            } else if self.saw_disable {
                *self = Self {
                    recovered: true,
                    ..Self {
                        torque_nm: self.torque_nm,
                        enable: self.enable,
                        brake_release: self.brake_release,
                        armed: true,
                        ..Self::default()
                    }
                };
            }
        }
    }

    /// Credit `listened_ns` of listening without a valid command; trips the watchdog after
    /// `watchdog_ns`. Returns true on a new trip.
    pub(crate) fn listen(&mut self, listened_ns: u64, watchdog_ns: u64) -> bool {
        if !self.armed {
            return false;
        }
        self.silent_ns = self.silent_ns.saturating_add(listened_ns);
        if self.silent_ns >= watchdog_ns && !self.watchdog_fault {
            self.trip_watchdog();
            return true;
        }
        false
    }

    /// Trip the watchdog now (lockstep silence).
    pub(crate) fn trip_watchdog(&mut self) {
        self.enter_safe(SafeCause::Watchdog);
        self.watchdog_fault = true;
    }

    /// Open the safety circuit on a supervision trip (latched like an emergency stop).
    pub(crate) fn trip_supervision(&mut self) {
        self.enter_safe(SafeCause::Supervision);
        self.supervision_trip = true;
    }

    /// Open the safety circuit on a loop stall (policy `trip`).
    pub(crate) fn trip_stall(&mut self) {
        self.enter_safe(SafeCause::Stall);
        self.stall_trip = true;
    }

    /// The operator handed command authority to another client: the safe state, left by
    /// the new commander's enable edge.
    pub(crate) fn handover(&mut self) {
        self.enter_safe(SafeCause::Handover);
    }

    /// The shaft's own emergency-stop button (an injected event): as `EmergencyStop = 1`.
    pub(crate) fn emergency_stop(&mut self) {
        self.enter_safe(SafeCause::ShaftEmergencyStop);
        self.estop = true;
    }

    /// Mode for the status frame (`faulted`: the plant holds a fault).
    pub(crate) fn mode(&self, faulted: bool) -> Mode {
        if faulted {
            Mode::Fault
        } else if self.safe {
            Mode::SafeState
        } else if self.armed {
            Mode::Running
        } else {
            Mode::Ready
        }
    }

    /// The plant input this state gives (`brake_nm`: the safety brake's torque when applied).
    pub fn input(&self, faulted: bool, brake_nm: f64) -> Input {
        let running = self.armed && !self.safe && !faulted;
        let torque = if running && self.enable {
            self.torque_nm
        } else {
            0.0
        };
        let brake = if running && self.brake_release {
            0.0
        } else {
            brake_nm
        };
        Input {
            drive: Drive::Torque { torque_nm: torque },
            brake_torque_nm: brake,
            commanded_torque_nm: if self.armed { self.torque_nm } else { 0.0 },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn cmd(enable: bool, estop: bool) -> DriveCommand {
        DriveCommand {
            torque_command: 1000,
            drive_enable: enable,
            brake_release: true,
            emergency_stop: estop,
            ..Default::default()
        }
    }

    #[test]
    fn ready_running_watchdog_and_recovery_by_enable_edge() {
        let brake = 0.8e6;
        let mut s = CommandLatch::default();
        assert_eq!(s.mode(false), Mode::Ready);
        assert_eq!(
            s.input(false, brake).brake_torque_nm,
            brake,
            "Ready holds the brake"
        );
        for _ in 0..100 {
            assert!(!s.listen(MS, 5 * MS), "not armed before the first command");
        }
        s.command(&cmd(true, false));
        assert_eq!(s.mode(false), Mode::Running);
        assert_eq!(
            s.input(false, brake),
            Input {
                drive: Drive::Torque { torque_nm: 1000.0 },
                brake_torque_nm: 0.0,
                commanded_torque_nm: 1000.0,
            }
        );
        for k in 0..4 {
            assert!(!s.listen(MS, 5 * MS), "ms {k}");
        }
        assert!(s.listen(MS, 5 * MS), "5 ms of silence trips");
        assert_eq!(s.cause, Some(SafeCause::Watchdog));
        assert_eq!(s.mode(false), Mode::SafeState);
        s.command(&cmd(true, false));
        assert_eq!(
            s.mode(false),
            Mode::SafeState,
            "enable held high does not recover"
        );
        s.command(&cmd(false, false));
        s.command(&cmd(true, false));
        assert_eq!(s.mode(false), Mode::Running, "fresh enable edge recovers");
        assert!(s.recovered && s.cause.is_none() && !s.watchdog_fault);
        s.command(&cmd(true, true));
        assert!(s.estop && s.mode(false) == Mode::SafeState);
        assert_eq!(s.cause, Some(SafeCause::CommandedEmergencyStop));
        s.trip_supervision();
        assert_eq!(
            s.cause,
            Some(SafeCause::CommandedEmergencyStop),
            "the first cause stays"
        );
        assert_eq!(s.mode(true), Mode::Fault, "a plant fault wins");
    }
}
