//! The reference drive controller: what the demo and the end-to-end tests close the loop with.
//! It speaks only the DBC: it decodes plant frames and produces sealed `DriveCommand` frames.
//!
//! Sequence: enable with the brake applied and the static holding torque (0.2 s), release the
//! brake and follow the configured trip profile (trapezoid, sine, S-curve) with drum position
//! and speed feedback (PID on the encoder, collocated, so it stays stable with any rope model)
//! and torque feed-forward (rigid-body inertia + the static unbalance along the trip), hold the
//! target for `settle_s`, apply the brake, disable. Gains follow from the rigid-body mass and a
//! 2 rad/s position bandwidth.
//!
//! It survives gaps (a stalled host, lost plant frames, its own stall):
//! * its reference runs on its own clock (the time passed to [`RefController::command`]), so a
//!   stall of the controller skips ahead instead of replaying missed commands against stale
//!   measurements;
//! * the torque it commands moves at most [`SLEW_NM_PER_S`] (a drive's torque ramp);
//! * the position measurement is carried forward by its age at the measured speed;
//! * an integral term trims the static error at the target (Settle phase only), clamped to
//!   [`INTEGRAL_MAX_NM`] and stopped while the output is limited or the measurements are
//!   stale (anti-windup);
//! * measurements older than [`STALE_S`] are not fed back: the feedback torque is held at its
//!   last fresh value while the feed-forward goes on (counted in `stale_commands`); older than
//!   [`LOST_S`], the plant counts as lost: the controller applies the brake, disables the drive
//!   and ends its trip as failed (`feedback_lost`).

use crate::can::command::seal_command;
use crate::can::dbc::{DriveCommand, Message};
use crate::can::Frame;
use crate::config::Config;
use crate::plant::motion::MotionLaw;
use crate::plant::Params;
use std::f64::consts::TAU;

pub(crate) mod canopen_master;

/// Largest change of the commanded torque per second, N m/s: a drive's torque ramp (the full
/// 3 MN m in 0.15 s). The position loop's own torque rate on the elastic rope needs more
/// than 5 MN m/s: a 5 MN m/s limit was measured to limit-cycle into overload trips.
pub(crate) const SLEW_NM_PER_S: f64 = 20.0e6;
/// Measurements older than this are not fed back, s (5 publish periods at 100 Hz).
pub(crate) const STALE_S: f64 = 0.05;
/// Largest torque of the integral term (anti-windup clamp), N m.
pub(crate) const INTEGRAL_MAX_NM: f64 = 1.0e5;
/// Measurements older than this mean the plant is lost, s.
pub(crate) const LOST_S: f64 = 0.5;

/// Controller phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Enabled, brake applied, holding torque.
    Enable,
    /// Following the profile (brake released).
    Trip,
    /// Holding the target.
    Settle,
    /// Brake applied, torque still on.
    Brake,
    /// Disabled: trip complete.
    Done,
    /// The plant's frames stopped for longer than [`LOST_S`], or the plant stayed in its safe
    /// state: brake applied, drive disabled.
    Aborted,
    /// The plant reported SafeState or Fault during the trip: torque to zero, drive
    /// disabled, brake applied at once, as a drive controller does on a safety-chain trip.
    /// The trip is abandoned; the controller stays here (it does not re-enable).
    PlantSafe,
}

/// One command of the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Command {
    /// Drive torque, N m.
    pub(crate) torque_nm: f64,
    /// Drive enabled.
    pub(crate) enable: bool,
    /// Safety brake released.
    pub(crate) brake_release: bool,
}

/// Latest plant measurements decoded from the bus.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Measured {
    /// Drum angle from the encoder (unwrapped), rad.
    pub(crate) drum_angle_rad: f64,
    /// Drum speed, rad/s.
    pub(crate) drum_speed_rad_s: f64,
    /// Cabin 1 depth, m.
    pub(crate) cabin1_depth_m: f64,
    /// Plant tick counter of the last status frame.
    pub(crate) tick: u16,
    /// Status frames seen.
    pub(crate) status_frames: u64,
    /// Plant mode.
    pub(crate) mode: u8,
    /// The plant reports a stall (`TimingDegraded`).
    pub(crate) timing_degraded: bool,
    /// Controller time of the last drum frame, s.
    pub(crate) at_s: Option<f64>,
    last_count: Option<i32>,
    turns: i64,
}

/// The controller.
#[derive(Debug, Clone)]
pub struct RefController {
    params: Params,
    law: MotionLaw,
    counts_per_rev: f64,
    kp_nm_per_rad: f64,
    kd_nm_s_per_rad: f64,
    ki_nm_per_rad_s: f64,
    m_rigid_kg: f64,
    /// Current phase.
    pub phase: Phase,
    phase_start_s: Option<f64>,
    now_s: f64,
    alive: u8,
    /// Latest measurements.
    pub(crate) meas: Measured,
    /// Hold the target this long before braking, s.
    pub(crate) settle_s: f64,
    /// Last torque commanded, N m.
    pub(crate) last_torque_nm: f64,
    last_t_s: Option<f64>,
    integral_nm: f64,
    held_feedback_nm: f64,
    /// Drive torque limit (the plant's `hil.max_drive_torque_nm`), N m.
    pub(crate) torque_limit_nm: f64,
    /// Commands whose torque was saturated at the limit (reported, never silent).
    pub saturated_commands: u64,
    /// Commands whose torque change was held to the slew limit.
    pub(crate) slew_limited_commands: u64,
    /// Commands computed without fresh measurements (feedback held).
    pub(crate) stale_commands: u64,
    /// The plant's frames stopped for longer than [`LOST_S`] (the trip was abandoned).
    pub(crate) feedback_lost: bool,
    /// The plant went to its safe state (or faulted) during the trip, at this controller
    /// time, s: the controller disabled the drive and applied the brake.
    pub(crate) plant_safe_at_s: Option<f64>,
    /// Rope travel at the start of the current trip (0 for the first), m.
    pub(crate) origin_m: f64,
    /// Trips completed.
    pub trips_done: u64,
    trip: crate::config::TripConfig,
    /// An operator's start/stop (the console); `None`: the trip runs by itself.
    control: Option<std::sync::Arc<crate::rt::hooks::TripControl>>,
    /// A normal stop in progress: (controller time it began, travel then, speed then), with
    /// the trip's acceleration as deceleration.
    stopping: Option<(f64, f64, f64)>,
}

impl RefController {
    /// Build from the same configuration the plant uses (a commissioned controller knows the
    /// shaft's nominal parameters).
    pub fn new(cfg: &Config) -> Self {
        let p = crate::model::params(cfg);
        let mut trip = cfg.trip.clone();
        trip.start_delay_s = 0.0;
        let law = crate::model::motion_law(&trip);
        let r = p.radius_m;
        let m_rigid = p.wheel_and_rope_inertia_kg_m2() / (r * r)
            + p.cabin_mass_kg[0]
            + p.cabin_mass_kg[1]
            + (p.rho_c_kg_m + p.rho_b_kg_m) * p.depth_m;
        let wc = 2.0;
        let j = m_rigid * r * r;
        let kp = j * wc * wc;
        Self {
            params: p,
            law,
            counts_per_rev: cfg.hil.encoder_counts_per_rev as f64,
            kp_nm_per_rad: kp,
            kd_nm_s_per_rad: 2.0 * 0.9 * wc * j,
            // Integral time 5 s: a tenth of the bandwidth, it only trims the static error.
            ki_nm_per_rad_s: kp / 5.0,
            m_rigid_kg: m_rigid,
            phase: Phase::Enable,
            phase_start_s: None,
            now_s: 0.0,
            alive: 0,
            meas: Measured::default(),
            settle_s: 3.0,
            last_torque_nm: 0.0,
            last_t_s: None,
            integral_nm: 0.0,
            held_feedback_nm: 0.0,
            torque_limit_nm: cfg.hil.max_drive_torque_nm,
            saturated_commands: 0,
            slew_limited_commands: 0,
            stale_commands: 0,
            feedback_lost: false,
            plant_safe_at_s: None,
            origin_m: 0.0,
            trips_done: 0,
            trip,
            control: None,
            stopping: None,
        }
    }

    /// Let an operator start and stop the trip ([`crate::rt::hooks::TripControl`]): the
    /// controller waits at the start while it says `Hold`, and on `Stop` decelerates to a
    /// standstill at the trip's acceleration, holds and ends the trip there.
    pub(crate) fn with_control(mut self, c: std::sync::Arc<crate::rt::hooks::TripControl>) -> Self {
        self.control = Some(c);
        self
    }

    /// The reference (travel, speed, acceleration) at `elapsed` s into the trip, including a
    /// normal stop if one was asked for.
    fn reference(&mut self, elapsed: f64, t_s: f64) -> crate::plant::motion::Kinematics {
        use crate::rt::hooks::TripRequest;
        let law = self.law.at(elapsed.min(self.law.end_time_s() + 1.0));
        if self.stopping.is_none()
            && self.phase == Phase::Trip
            && self
                .control
                .as_ref()
                .is_some_and(|c| c.get() == TripRequest::Stop)
        {
            self.stopping = Some((t_s, law.s_m, law.v_m_s));
            tracing::info!(
                at_s = t_s,
                "controller: operator stop: decelerating to a standstill"
            );
        }
        match self.stopping {
            None => law,
            Some((t0, s0, v0)) => {
                let a = self.trip.acceleration_m_s2.max(1e-6);
                let t_stop = v0.abs() / a;
                let t = (t_s - t0).min(t_stop);
                let dir = v0.signum();
                crate::plant::motion::Kinematics {
                    s_m: s0 + v0 * t - 0.5 * dir * a * t * t,
                    v_m_s: v0 - dir * a * t,
                    a_m_s2: if t < t_stop { -dir * a } else { 0.0 },
                }
            }
        }
    }

    /// Start the trip back (shuttle mode, e.g. `tools/soak`): from where the last trip ended
    /// to where it started, same law. Call when [`Self::done`].
    pub fn next_trip(&mut self) {
        let end = self.law.at(self.law.end_time_s() + 1.0).s_m;
        self.origin_m += end;
        std::mem::swap(
            &mut self.trip.start_depth1_m,
            &mut self.trip.target_depth1_m,
        );
        self.law = crate::model::motion_law(&self.trip);
        self.phase = Phase::Enable;
        self.phase_start_s = None;
        self.integral_nm = 0.0;
        self.trips_done += 1;
    }

    /// Take in one plant frame of the DBC (received at the controller's current time).
    pub fn on_frame(&mut self, f: &Frame) {
        let Ok(m) = Message::decode(f.id, f.extended, f.payload()) else {
            return;
        };
        match m {
            Message::PlantDrum(d) => self.measure_drum(d.encoder_count, d.drum_speed_rad_s),
            Message::PlantCabin1(c) => self.meas.cabin1_depth_m = c.cabin1_depth_m,
            Message::PlantStatus(s) => {
                self.measure_status(s.tick_counter, s.plant_mode, s.timing_degraded)
            }
            _ => {}
        }
    }

    /// The drum encoder's count (wrapping) and the drum speed, rad/s, measured now.
    pub(crate) fn measure_drum(&mut self, count: i32, speed_rad_s: f64) {
        if let Some(last) = self.meas.last_count {
            let delta = count.wrapping_sub(last) as i64;
            self.meas.turns += delta;
        } else {
            self.meas.turns = count as i64;
        }
        self.meas.last_count = Some(count);
        self.meas.drum_angle_rad = self.meas.turns as f64 / self.counts_per_rev * TAU;
        self.meas.drum_speed_rad_s = speed_rad_s;
        self.meas.at_s = Some(self.now_s);
    }

    /// Cabin 1's measured depth, m.
    pub(crate) fn measure_cabin1(&mut self, depth_m: f64) {
        self.meas.cabin1_depth_m = depth_m;
    }

    /// The plant's status: its tick counter, mode (`PlantStatus.PlantMode` values) and
    /// whether its timing is degraded.
    pub(crate) fn measure_status(&mut self, tick: u16, mode: u8, timing_degraded: bool) {
        self.meas.tick = tick;
        self.meas.mode = mode;
        self.meas.timing_degraded = timing_degraded;
        self.meas.status_frames += 1;
    }

    fn holding_torque_nm(&self, travel_m: f64) -> f64 {
        let l1 = self.params.l0_m[0] - travel_m;
        self.params.static_holding_torque_nm(l1.clamp(
            self.params.min_branch_m,
            self.params.depth_m - self.params.min_branch_m,
        ))
    }

    /// Age of the last drum measurement at the controller's time `t_s`, s (infinite before
    /// the first).
    pub(crate) fn measurement_age_s(&self, t_s: f64) -> f64 {
        self.meas.at_s.map_or(f64::INFINITY, |a| t_s - a)
    }

    /// The command at controller time `t_s` (monotonic, s; the plant's time in virtual time)
    /// as a DBC `DriveCommand` frame.
    pub fn command(&mut self, t_s: f64) -> Frame {
        let c = self.command_values(t_s);
        let cmd = DriveCommand {
            torque_command: c.torque_nm.round() as i32,
            drive_enable: c.enable,
            brake_release: c.brake_release,
            emergency_stop: false,
            alive_counter: self.alive,
            command_crc: 0,
        };
        self.alive = (self.alive + 1) & 0x0F;
        let mut b = cmd
            .encode()
            .expect("the drive limit is validated to fit the DBC range");
        seal_command(&mut b);
        Frame::new(DriveCommand::ID, false, &b, (t_s * 1e6).round() as u64)
    }

    /// The command at controller time `t_s`, whatever the profile carries it.
    pub(crate) fn command_values(&mut self, t_s: f64) -> Command {
        let dt = self.last_t_s.map_or(0.0, |l| (t_s - l).max(0.0));
        self.last_t_s = Some(t_s);
        self.now_s = t_s;
        let start = *self.phase_start_s.get_or_insert(t_s);
        let elapsed = t_s - start;
        let r = self.params.radius_m;
        let age = self.measurement_age_s(t_s);
        let moving = matches!(self.phase, Phase::Trip | Phase::Settle | Phase::Brake);
        if moving && age > LOST_S && !self.feedback_lost {
            self.feedback_lost = true;
            self.phase = Phase::Aborted;
            tracing::warn!(
                age_s = age,
                "controller: no plant frames for longer than {LOST_S} s: brake applied, drive disabled, trip abandoned"
            );
        }
        // The plant's safety chain opened (SafeState, Fault): stop driving at once.
        let active = matches!(
            self.phase,
            Phase::Enable | Phase::Trip | Phase::Settle | Phase::Brake
        );
        if active && matches!(self.meas.mode, 3 | 4) {
            self.phase = Phase::PlantSafe;
            self.phase_start_s = Some(t_s);
            self.plant_safe_at_s = Some(t_s);
            self.integral_nm = 0.0;
            tracing::warn!(
                t_s,
                mode = if self.meas.mode == 3 { "SafeState" } else { "Fault" },
                "controller: the plant reports its safe state: torque to zero, drive disabled, brake applied"
            );
        }
        let lim = self.torque_limit_nm;
        let (target, enable, release) = match self.phase {
            Phase::Enable => (self.holding_torque_nm(self.origin_m), true, false),
            Phase::Trip | Phase::Settle | Phase::Brake => {
                let t = if self.phase == Phase::Trip {
                    elapsed
                } else {
                    f64::INFINITY
                };
                let k = self.reference(t, t_s);
                let s = self.origin_m + k.s_m;
                let ff = self.holding_torque_nm(s) + self.m_rigid_kg * r * k.a_m_s2;
                let fb = if age <= STALE_S {
                    // The encoder reading is `age` old: carry it forward at the measured
                    // speed (frames come every publish period, 10 ms by default).
                    let theta = self.meas.drum_angle_rad + self.meas.drum_speed_rad_s * age;
                    let e = s / r - theta;
                    let ed = k.v_m_s / r - self.meas.drum_speed_rad_s;
                    // The integral trims the static error at the target only (while moving it
                    // would integrate the loop's own delay into an overshoot); anti-windup: it
                    // stops while the output is limited and is clamped.
                    let limited = self.last_torque_nm.abs() >= lim;
                    if self.phase == Phase::Settle && !limited {
                        self.integral_nm = (self.integral_nm + self.ki_nm_per_rad_s * e * dt)
                            .clamp(-INTEGRAL_MAX_NM, INTEGRAL_MAX_NM);
                    }
                    let fb = self.kp_nm_per_rad * e + self.kd_nm_s_per_rad * ed + self.integral_nm;
                    self.held_feedback_nm = fb;
                    fb
                } else {
                    self.stale_commands += 1;
                    self.held_feedback_nm
                };
                (ff + fb, true, self.phase != Phase::Brake)
            }
            Phase::Done | Phase::Aborted | Phase::PlantSafe => (0.0, false, false),
        };
        let held = self
            .control
            .as_ref()
            .is_some_and(|c| c.get() == crate::rt::hooks::TripRequest::Hold);
        let stopped = self.stopping.is_some_and(|(t0, _, v0)| {
            t_s - t0 >= v0.abs() / self.trip.acceleration_m_s2.max(1e-6)
        });
        let next = match self.phase {
            // Held by the operator: stay enabled with the brake applied, and start the 0.2 s
            // enable time only when released.
            Phase::Enable if held => {
                self.phase_start_s = Some(t_s);
                None
            }
            Phase::Enable if elapsed + 1e-9 >= 0.2 => Some(Phase::Trip),
            Phase::Trip if stopped || elapsed + 1e-9 >= self.law.end_time_s() => {
                Some(Phase::Settle)
            }
            Phase::Settle if elapsed + 1e-9 >= self.settle_s => Some(Phase::Brake),
            // Long enough for a safety brake to reach its full torque (dead time + rise
            // up to 1.4 s) before the drive lets go.
            Phase::Brake if elapsed + 1e-9 >= 1.5 => Some(Phase::Done),
            _ => None,
        };
        if let Some(n) = next {
            self.phase = n;
            self.phase_start_s = Some(t_s);
        }
        let mut torque = if target.is_finite() { target } else { 0.0 };
        if !target.is_finite() || target.abs() > lim {
            self.saturated_commands += 1;
            torque = torque.clamp(-lim, lim);
        }
        // Slew limit (the first command starts from wherever it must).
        if dt > 0.0 && enable {
            let step = SLEW_NM_PER_S * dt;
            let d = torque - self.last_torque_nm;
            if d.abs() > step {
                torque = self.last_torque_nm + step.copysign(d);
                self.slew_limited_commands += 1;
            }
        }
        self.last_torque_nm = if enable { torque } else { 0.0 };
        Command {
            torque_nm: self.last_torque_nm,
            enable,
            brake_release: release,
        }
    }

    /// Trip complete (or abandoned: see [`Self::feedback_lost`]).
    pub fn done(&self) -> bool {
        matches!(self.phase, Phase::Done | Phase::Aborted)
    }

    /// Nothing left to do: the trip is done or abandoned, or the plant went safe during it
    /// and the drum has come to rest (a controller process may then end).
    pub(crate) fn finished(&self) -> bool {
        self.done() || (self.phase == Phase::PlantSafe && self.meas.drum_speed_rad_s.abs() < 1e-3)
    }

    /// Trip complete as planned.
    pub(crate) fn succeeded(&self) -> bool {
        self.phase == Phase::Done
    }
}

impl crate::rt::hooks::InProcessController for RefController {
    fn on_frame(&mut self, f: &Frame) {
        RefController::on_frame(self, f)
    }
    fn command(&mut self, t_s: f64) -> Frame {
        RefController::command(self, t_s)
    }
    fn done(&self) -> bool {
        RefController::done(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::dbc::{DriveCommand, PlantDrum};

    fn cfg() -> Config {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/rehearsal-shaft.toml");
        Config::load(&p).unwrap()
    }

    fn drum(count: i32, speed: f64) -> Frame {
        let b = PlantDrum {
            drum_speed_rad_s: speed,
            encoder_count: count,
            drive_torque_applied_knm: 0.0,
        }
        .encode()
        .unwrap();
        Frame::new(PlantDrum::ID, false, &b, 0)
    }

    fn decoded(f: &Frame) -> DriveCommand {
        DriveCommand::decode(f.payload()).unwrap()
    }

    /// Into the trip (brake released), measurements fresh, at `t_s`.
    fn tripping() -> (RefController, f64) {
        let mut c = RefController::new(&cfg());
        let mut t = 0.0;
        while t < 1.0 {
            c.on_frame(&drum(0, 0.0));
            c.command(t);
            t += 0.001;
        }
        assert_eq!(c.phase, Phase::Trip);
        (c, t)
    }

    #[test]
    fn stale_measurements_hold_the_feedback_and_lost_ones_abandon_the_trip() {
        let (mut c, mut t) = tripping();
        // No more frames: within STALE_S the feedback still acts, then it is held.
        let mut held = None;
        while t < 1.0 + LOST_S + 0.01 {
            let f = c.command(t);
            let age = c.measurement_age_s(t);
            if age > STALE_S && held.is_none() {
                held = Some(c.held_feedback_nm);
            }
            if let Some(h) = held {
                if c.phase == Phase::Trip {
                    assert_eq!(c.held_feedback_nm, h, "held at {t}");
                }
            }
            t += 0.001;
            if c.done() {
                let d = decoded(&f);
                assert!(
                    !d.drive_enable && !d.brake_release,
                    "brake applied, drive off"
                );
                break;
            }
        }
        assert!(c.stale_commands > 0);
        assert!(c.feedback_lost && c.phase == Phase::Aborted && !c.succeeded());
    }

    fn status(mode: u8) -> Frame {
        use crate::can::dbc::PlantStatus;
        let b = PlantStatus {
            plant_mode: mode,
            ..Default::default()
        }
        .encode()
        .unwrap();
        Frame::new(PlantStatus::ID, false, &b, 0)
    }

    #[test]
    fn a_safe_plant_gets_zero_torque_the_drive_disabled_and_the_brake_applied() {
        for mode in [3u8, 4] {
            let (mut c, mut t) = tripping();
            c.on_frame(&status(2));
            assert!(decoded(&c.command(t)).drive_enable);
            // SafeState (or Fault) while the trip runs, with a feedback that would saturate.
            c.on_frame(&status(mode));
            c.on_frame(&drum(-4_000_000, 9.0));
            let before = c.saturated_commands;
            for _ in 0..2000 {
                t += 0.001;
                let d = decoded(&c.command(t));
                assert!(
                    d.torque_command == 0
                        && !d.drive_enable
                        && !d.brake_release
                        && !d.emergency_stop,
                    "mode {mode}: {d:?}"
                );
            }
            assert_eq!(c.phase, Phase::PlantSafe);
            assert_eq!(
                c.saturated_commands, before,
                "no saturated command while safe"
            );
            assert!(c.plant_safe_at_s.is_some() && !c.succeeded());
            assert!(!c.done(), "the rehearsal decides when it ends");
            c.on_frame(&drum(-4_000_000, 0.0));
            assert!(
                c.finished(),
                "a controller process may end once the drum rests"
            );
        }
    }

    #[test]
    fn the_commanded_torque_moves_at_most_the_slew_rate() {
        let (mut c, mut t) = tripping();
        let mut last = c.last_torque_nm;
        // A wild measurement (a jump of a whole revolution) asks for a huge step.
        for k in 0..50 {
            c.on_frame(&drum(if k % 2 == 0 { 100_000 } else { -100_000 }, 0.0));
            let f = c.command(t);
            let tq = decoded(&f).torque_command as f64;
            assert!(
                (tq - last).abs() <= SLEW_NM_PER_S * 0.001 + 1.0,
                "{last} -> {tq}"
            );
            last = tq;
            t += 0.001;
        }
        assert!(c.slew_limited_commands > 0);
    }
}
