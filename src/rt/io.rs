//! The plant's bus-facing state: commands latched at tick boundaries, the watchdog and safe
//! state, and the plant frames built from the outputs.
//!
//! Documented behaviour (README "HIL loop"):
//! * Before the first valid command the plant is `Ready`: no drive torque, safety brake
//!   applied (it holds the shaft), watchdog not armed.
//! * A valid command is applied from the next tick boundary on (up to one tick of latency).
//! * Watchdog: once armed, more than `watchdog_ticks` ticks without a valid command (or, in
//!   lockstep, `lockstep_silence_s` of wall-clock silence) trips it: drive torque removed,
//!   safety brake applied, `FaultWatchdog` set, mode `SafeState`. `EmergencyStop = 1` does the
//!   same. Recovery needs a fresh enable edge: a valid command with `DriveEnable = 0`, then one
//!   with `DriveEnable = 1` and `EmergencyStop = 0`.
//! * A plant fault (numerical, geometry, bad input) latches mode `Fault`; the plant keeps
//!   publishing its (frozen) state and status.

use crate::can::dbc::{
    DriveCommand, PlantCabin1, PlantCabin2, PlantDrum, PlantElongation, PlantStatus,
    PlantSupervision, PlantTensions,
};
use crate::can::Frame;
use crate::config::HilConfig;
use crate::plant::supervision::SupervisionState;
use crate::plant::{Drive, Input, Outputs, PlantFault};

/// Plant mode on the bus (`PlantStatus.PlantMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Waiting for the first valid command.
    Ready = 1,
    /// Applying commands.
    Running = 2,
    /// Watchdog or emergency stop: brake applied, no torque.
    SafeState = 3,
    /// Plant fault latched.
    Fault = 4,
}

/// Latched command and supervision state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supervisor {
    /// Last valid command's torque, N m.
    pub torque_nm: f64,
    /// Last valid command's enable.
    pub enable: bool,
    /// Last valid command's brake release.
    pub brake_release: bool,
    /// Armed by the first valid command.
    pub armed: bool,
    /// Ticks since the last valid command.
    pub ticks_since_valid: u32,
    /// Safe state latched.
    pub safe: bool,
    /// The safe state came from the watchdog.
    pub watchdog_fault: bool,
    /// The safe state came from an emergency stop.
    pub estop: bool,
    /// A `DriveEnable = 0` was seen while safe (first half of the recovery edge).
    pub saw_disable: bool,
    /// Plant fault, if any.
    pub fault: Option<PlantFault>,
    /// The safe state came from a supervision function whose action is `trip`.
    pub supervision_trip: bool,
    /// The last command recovered from the safe state (the loop resets the supervision
    /// latches and clears this).
    pub recovered: bool,
}

impl Default for Supervisor {
    fn default() -> Self {
        Self {
            torque_nm: 0.0,
            enable: false,
            brake_release: false,
            armed: false,
            ticks_since_valid: 0,
            safe: false,
            watchdog_fault: false,
            estop: false,
            saw_disable: false,
            fault: None,
            supervision_trip: false,
            recovered: false,
        }
    }
}

impl Supervisor {
    /// Apply one valid command (already checked).
    pub fn command(&mut self, c: &DriveCommand) {
        self.armed = true;
        self.ticks_since_valid = 0;
        self.torque_nm = c.torque_command as f64;
        self.enable = c.drive_enable;
        self.brake_release = c.brake_release;
        if c.emergency_stop {
            self.safe = true;
            self.estop = true;
            self.saw_disable = false;
        } else if self.safe {
            if !c.drive_enable {
                self.saw_disable = true;
            } else if self.saw_disable {
                self.safe = false;
                self.estop = false;
                self.watchdog_fault = false;
                self.saw_disable = false;
                self.supervision_trip = false;
                self.recovered = true;
            }
        }
    }

    /// Count a tick; trips the watchdog when due. Returns true on a new trip.
    pub fn tick(&mut self, watchdog_ticks: u32) -> bool {
        if !self.armed {
            return false;
        }
        self.ticks_since_valid = self.ticks_since_valid.saturating_add(1);
        if self.ticks_since_valid > watchdog_ticks && !self.watchdog_fault {
            self.trip_watchdog();
            return true;
        }
        false
    }

    /// Trip the watchdog now (lockstep silence).
    pub fn trip_watchdog(&mut self) {
        self.safe = true;
        self.watchdog_fault = true;
        self.saw_disable = false;
    }

    /// Open the safety circuit on a supervision trip (latched like an emergency stop).
    pub fn trip_supervision(&mut self) {
        self.safe = true;
        self.supervision_trip = true;
        self.saw_disable = false;
    }

    /// The shaft's own emergency-stop button (an injected event): as `EmergencyStop = 1`.
    pub fn emergency_stop(&mut self) {
        self.safe = true;
        self.estop = true;
        self.saw_disable = false;
    }

    /// Mode for the status frame.
    pub fn mode(&self) -> Mode {
        if self.fault.is_some() {
            Mode::Fault
        } else if self.safe {
            Mode::SafeState
        } else if self.armed {
            Mode::Running
        } else {
            Mode::Ready
        }
    }

    /// The plant input this state gives.
    pub fn input(&self, h: &HilConfig) -> Input {
        let running = self.armed && !self.safe && self.fault.is_none();
        let torque = if running && self.enable {
            self.torque_nm
        } else {
            0.0
        };
        let brake = if running && self.brake_release {
            0.0
        } else {
            h.brake_torque_nm
        };
        Input {
            drive: Drive::Torque { torque_nm: torque },
            brake_torque_nm: brake,
        }
    }
}

/// Flags gathered between two status frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StatusFlags {
    /// A command was rejected.
    pub bad_input: bool,
    /// The bus reported an error.
    pub bus_error: bool,
    /// A plant frame could not be queued.
    pub tx_overflow: bool,
    /// A signal was saturated.
    pub saturated: bool,
}

/// Number of plant frames per publish instant.
pub const PLANT_FRAMES: usize = 7;

/// Encode the plant frames of one publish instant, status last (lockstep controllers wait
/// for it as the end-of-tick marker). Sensor values (shaft position, load cells, encoder) go
/// on the bus; the truth stays in the trace. Returns the number of saturated signals.
#[allow(clippy::too_many_arguments)]
pub fn plant_frames(
    out: &mut [Frame; PLANT_FRAMES],
    o: &Outputs,
    sup: &Supervisor,
    flags: StatusFlags,
    tick: u64,
    rejected_total: u64,
    input: &Input,
    hsup: &SupervisionState,
    fault_injected: bool,
    radius_m: f64,
) -> u32 {
    let mut sat = 0;
    let t_us = (o.t_s * 1e6).round() as u64;
    let c = |i: usize| &o.cabin[i];
    let b = |i: usize| &o.branch[i];
    let s = &o.hoist.sensed;
    let f1 = PlantCabin1 {
        cabin1_depth_m: s.cabin_depth_m[0],
        cabin1_velocity_m_s: c(0).velocity_m_s,
        cabin1_accel_m_s2: c(0).acceleration_m_s2,
    };
    let f2 = PlantCabin2 {
        cabin2_depth_m: s.cabin_depth_m[1],
        cabin2_velocity_m_s: c(1).velocity_m_s,
        cabin2_accel_m_s2: c(1).acceleration_m_s2,
    };
    let ft = PlantTensions {
        tension1_drum_kn: s.tension_n[0][0] / 1e3,
        tension1_cabin_kn: s.tension_n[0][1] / 1e3,
        tension2_drum_kn: s.tension_n[1][0] / 1e3,
        tension2_cabin_kn: s.tension_n[1][1] / 1e3,
    };
    let fe = PlantElongation {
        elongation1_m: b(0).elongation_m,
        elongation2_m: b(1).elongation_m,
        elongation_rate1_m_s: b(0).elongation_rate_m_s,
        elongation_rate2_m_s: b(1).elongation_rate_m_s,
    };
    let fd = PlantDrum {
        drum_speed_rad_s: o.drum_speed_rad_s,
        encoder_count: s.encoder_count,
        drive_torque_applied_knm: o.drive_torque_nm / 1e3,
    };
    let (trip_function, trip_value) = match hsup.last {
        Some(t) => {
            let v = match t.function.unit() {
                "N" => t.value / 1e3,
                _ => t.value,
            };
            (t.function as u8 + 1, if v.is_finite() { v } else { 0.0 })
        }
        None => (0, 0.0),
    };
    let sw = s.switches;
    let bit = |k: u8| sw & (1 << k) != 0;
    let ratio = o.hoist.traction_ratio;
    let fsv = PlantSupervision {
        trip_function,
        trip_value,
        traction_ratio: if ratio.is_finite() { ratio } else { 5.1 },
        slip_speed_m_s: o.drum_speed_rad_s * radius_m - o.hoist.rope_speed_m_s,
        cabin1_slowdown_top: bit(0),
        cabin1_limit_top: bit(1),
        cabin1_slowdown_bottom: bit(2),
        cabin1_limit_bottom: bit(3),
        cabin2_slowdown_top: bit(4),
        cabin2_limit_top: bit(5),
        cabin2_slowdown_bottom: bit(6),
        cabin2_limit_bottom: bit(7),
    };
    let mode = sup.mode();
    let lb = |f: crate::plant::supervision::Function| hsup.latched & f.bit() != 0;
    use crate::plant::supervision::Function as F;
    let fs = PlantStatus {
        plant_mode: mode as u8,
        drive_enabled: matches!(input.drive, Drive::Torque { torque_nm } if torque_nm != 0.0)
            || (sup.enable && mode == Mode::Running),
        brake_released: o.hoist.brake_torque_nm == 0.0,
        drum_stuck: o.drum_stuck,
        slack_rope: o.slack_elements > 0,
        fault_watchdog: sup.watchdog_fault,
        fault_numerical: sup.fault == Some(PlantFault::Numerical),
        fault_geometry: sup.fault == Some(PlantFault::GeometryLimit),
        fault_bad_input: flags.bad_input || sup.fault == Some(PlantFault::BadInput),
        fault_bus_error: flags.bus_error,
        emergency_stop_active: sup.estop,
        fault_tx_overflow: flags.tx_overflow,
        signal_saturated: flags.saturated,
        tick_counter: (tick & 0xFFFF) as u16,
        frames_rejected: (rejected_total & 0xFFFF) as u16,
        overwind: lb(F::Overwind),
        underwind: lb(F::Underwind),
        overspeed: lb(F::Overspeed),
        slack_rope_trip: lb(F::SlackRope),
        overload: lb(F::Overload),
        rope_slip: lb(F::RopeSlip),
        brake_decel_high: lb(F::BrakeDecelHigh),
        brake_decel_low: lb(F::BrakeDecelLow),
        safety_circuit_open: sup.supervision_trip,
        fault_injected,
    };
    let frame = |id: u32, bytes: [u8; 8]| Frame::new(id, false, &bytes, t_us);
    out[0] = frame(PlantCabin1::ID, f1.encode_saturating(&mut sat));
    out[1] = frame(PlantCabin2::ID, f2.encode_saturating(&mut sat));
    out[2] = frame(PlantTensions::ID, ft.encode_saturating(&mut sat));
    out[3] = frame(PlantElongation::ID, fe.encode_saturating(&mut sat));
    out[4] = frame(PlantDrum::ID, fd.encode_saturating(&mut sat));
    out[5] = frame(PlantSupervision::ID, fsv.encode_saturating(&mut sat));
    let mut status_sat = 0;
    let mut st = fs;
    st.signal_saturated |= sat > 0;
    out[6] = frame(PlantStatus::ID, st.encode_saturating(&mut status_sat));
    sat + status_sat
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let h = HilConfig::default();
        let mut s = Supervisor::default();
        assert_eq!(s.mode(), Mode::Ready);
        assert_eq!(
            s.input(&h).brake_torque_nm,
            h.brake_torque_nm,
            "Ready holds the brake"
        );
        for _ in 0..100 {
            assert!(!s.tick(5), "not armed before the first command");
        }
        s.command(&cmd(true, false));
        assert_eq!(s.mode(), Mode::Running);
        assert_eq!(
            s.input(&h),
            Input {
                drive: Drive::Torque { torque_nm: 1000.0 },
                brake_torque_nm: 0.0
            }
        );
        for k in 0..5 {
            assert!(!s.tick(5), "tick {k}");
        }
        assert!(s.tick(5), "6th silent tick trips");
        assert_eq!(s.mode(), Mode::SafeState);
        assert_eq!(s.input(&h).brake_torque_nm, h.brake_torque_nm);
        s.command(&cmd(true, false));
        assert_eq!(
            s.mode(),
            Mode::SafeState,
            "enable held high does not recover"
        );
        s.command(&cmd(false, false));
        s.command(&cmd(true, false));
        assert_eq!(s.mode(), Mode::Running, "fresh enable edge recovers");
        s.command(&cmd(true, true));
        assert!(s.estop && s.mode() == Mode::SafeState);
    }
}
