//! The reference drive controller: what the demo and the end-to-end tests close the loop with.
//! It speaks only the DBC: it decodes plant frames and produces sealed `DriveCommand` frames.
//!
//! Sequence: enable with the brake applied and the static holding torque (0.2 s), release the
//! brake and follow the configured trip profile (trapezoid, sine, S-curve) with drum position
//! and speed feedback (PD on the encoder, collocated, so it stays stable with any rope model)
//! and torque feed-forward (rigid-body inertia + the static unbalance along the trip), hold the
//! target for `settle_s`, apply the brake, disable. Gains follow from the rigid-body mass and a
//! 2 rad/s position bandwidth.

use crate::can::command::seal_command;
use crate::can::dbc::{DriveCommand, Message};
use crate::can::Frame;
use crate::config::Config;
use crate::model::Params;
use crate::plant::motion::MotionLaw;
use std::f64::consts::TAU;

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
}

/// Latest plant measurements decoded from the bus.
#[derive(Debug, Clone, Copy, Default)]
pub struct Measured {
    /// Drum angle from the encoder (unwrapped), rad.
    pub drum_angle_rad: f64,
    /// Drum speed, rad/s.
    pub drum_speed_rad_s: f64,
    /// Cabin 1 depth, m.
    pub cabin1_depth_m: f64,
    /// Plant tick counter of the last status frame.
    pub tick: u16,
    /// Status frames seen.
    pub status_frames: u64,
    /// Plant mode.
    pub mode: u8,
    last_count: Option<i32>,
    turns: i64,
}

/// The controller.
#[derive(Debug, Clone)]
pub struct RefController {
    params: Params,
    law: MotionLaw,
    counts_per_rev: f64,
    dt_s: f64,
    kp_nm_per_rad: f64,
    kd_nm_s_per_rad: f64,
    m_rigid_kg: f64,
    /// Current phase.
    pub phase: Phase,
    t_phase_s: f64,
    alive: u8,
    /// Latest measurements.
    pub meas: Measured,
    /// Hold the target this long before braking, s.
    pub settle_s: f64,
    /// Last torque commanded, N m.
    pub last_torque_nm: f64,
    /// Drive torque limit (the plant's `hil.max_drive_torque_nm`), N m.
    pub torque_limit_nm: f64,
    /// Commands whose torque was saturated at the limit (reported, never silent).
    pub saturated_commands: u64,
    /// Rope travel at the start of the current trip (0 for the first), m.
    pub origin_m: f64,
    /// Trips completed.
    pub trips_done: u64,
    trip: crate::config::TripConfig,
}

impl RefController {
    /// Build from the same configuration the plant uses (a commissioned controller knows the
    /// shaft's nominal parameters).
    pub fn new(cfg: &Config) -> Self {
        let p = Params::from_config(cfg);
        let mut trip = cfg.trip.clone();
        trip.start_delay_s = 0.0;
        let law = MotionLaw::from_trip(&trip);
        let trip_cfg = trip.clone();
        let r = p.radius_m;
        let m_rigid = p.wheel_and_rope_inertia_kg_m2() / (r * r)
            + p.cabin_mass_kg[0]
            + p.cabin_mass_kg[1]
            + (p.rho_c_kg_m + p.rho_b_kg_m) * p.depth_m;
        let wc = 2.0;
        let j = m_rigid * r * r;
        Self {
            params: p,
            law,
            counts_per_rev: cfg.hil.encoder_counts_per_rev as f64,
            dt_s: cfg.sim.dt_s,
            kp_nm_per_rad: j * wc * wc,
            kd_nm_s_per_rad: 2.0 * 0.9 * wc * j,
            m_rigid_kg: m_rigid,
            phase: Phase::Enable,
            t_phase_s: 0.0,
            alive: 0,
            meas: Measured::default(),
            settle_s: 3.0,
            last_torque_nm: 0.0,
            torque_limit_nm: cfg.hil.max_drive_torque_nm,
            saturated_commands: 0,
            origin_m: 0.0,
            trips_done: 0,
            trip: trip_cfg,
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
        self.law = MotionLaw::from_trip(&self.trip);
        self.phase = Phase::Enable;
        self.t_phase_s = 0.0;
        self.trips_done += 1;
    }

    /// Take in one plant frame.
    pub fn on_frame(&mut self, f: &Frame) {
        let Ok(m) = Message::decode(f.id, f.extended, f.payload()) else {
            return;
        };
        match m {
            Message::PlantDrum(d) => {
                let c = d.encoder_count;
                if let Some(last) = self.meas.last_count {
                    let delta = c.wrapping_sub(last) as i64;
                    self.meas.turns += delta;
                } else {
                    self.meas.turns = c as i64;
                }
                self.meas.last_count = Some(c);
                self.meas.drum_angle_rad = self.meas.turns as f64 / self.counts_per_rev * TAU;
                self.meas.drum_speed_rad_s = d.drum_speed_rad_s;
            }
            Message::PlantCabin1(c) => self.meas.cabin1_depth_m = c.cabin1_depth_m,
            Message::PlantStatus(s) => {
                self.meas.tick = s.tick_counter;
                self.meas.mode = s.plant_mode;
                self.meas.status_frames += 1;
            }
            _ => {}
        }
    }

    fn holding_torque_nm(&self, travel_m: f64) -> f64 {
        let l1 = self.params.l0_m[0] - travel_m;
        self.params.static_holding_torque_nm(l1.clamp(
            self.params.min_branch_m,
            self.params.depth_m - self.params.min_branch_m,
        ))
    }

    /// The next command (advance the controller clock by one tick).
    pub fn command(&mut self, t_us: u64) -> Frame {
        let r = self.params.radius_m;
        let (torque, enable, release) = match self.phase {
            Phase::Enable => (self.holding_torque_nm(self.origin_m), true, false),
            Phase::Trip | Phase::Settle | Phase::Brake => {
                let t = if self.phase == Phase::Trip {
                    self.t_phase_s
                } else {
                    f64::INFINITY
                };
                let k = self.law.at(t.min(self.law.end_time_s() + 1.0));
                let s = self.origin_m + k.s_m;
                let ff = self.holding_torque_nm(s) + self.m_rigid_kg * r * k.a_m_s2;
                let e = s / r - self.meas.drum_angle_rad;
                let ed = k.v_m_s / r - self.meas.drum_speed_rad_s;
                (
                    ff + self.kp_nm_per_rad * e + self.kd_nm_s_per_rad * ed,
                    true,
                    self.phase != Phase::Brake,
                )
            }
            Phase::Done => (0.0, false, false),
        };
        // phase transitions on the controller clock
        self.t_phase_s += self.dt_s;
        let next = match self.phase {
            Phase::Enable if self.t_phase_s >= 0.2 => Some(Phase::Trip),
            Phase::Trip if self.t_phase_s >= self.law.end_time_s() => Some(Phase::Settle),
            Phase::Settle if self.t_phase_s >= self.settle_s => Some(Phase::Brake),
            // Long enough for a safety brake to reach its full torque (dead time + rise
            // up to 1.4 s) before the drive lets go.
            Phase::Brake if self.t_phase_s >= 1.5 => Some(Phase::Done),
            _ => None,
        };
        if let Some(n) = next {
            self.phase = n;
            self.t_phase_s = 0.0;
        }
        let lim = self.torque_limit_nm;
        if torque.abs() > lim || !torque.is_finite() {
            self.saturated_commands += 1;
        }
        let torque = if torque.is_finite() {
            torque.clamp(-lim, lim)
        } else {
            0.0
        };
        self.last_torque_nm = torque;
        let cmd = DriveCommand {
            torque_command: torque.round() as i32,
            drive_enable: enable,
            brake_release: release,
            emergency_stop: false,
            alive_counter: self.alive,
            command_crc: 0,
        };
        self.alive = (self.alive + 1) & 0x0F;
        let mut b = cmd
            .encode()
            .expect("the drive limit is validated to fit the DBC range");
        seal_command(&mut b);
        Frame::new(DriveCommand::ID, false, &b, t_us)
    }

    /// Trip complete.
    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }
}
