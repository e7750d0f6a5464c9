//! The reference controller as a CANopen master (`hoistsim controller --profile canopen`):
//! boots the plant's nodes (NMT, SDO configuration read back from the devices), then each
//! period sends RPDO1 (controlword, target torque) and a SYNC and takes the TPDOs into the
//! controller's measurements. It knows the plant only through the EDS's objects and the
//! config's node ids, as a PLC's CANopen manager does.

use super::{Command, RefController};
use crate::can::{Bus, Frame};
use crate::config::Config;
use std::time::{Duration, Instant};

/// The master's own node id is the config's; its heartbeat goes out every this many cycles.
const HEARTBEAT_EVERY: u64 = 100;

/// Controlword bit 14: hold the brake while operation is enabled (docs/canopen.md).
const BRAKE_HOLD: u16 = 1 << 14;

/// Why the boot failed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum BootError {
    /// No heartbeat or SDO answer in time.
    #[error("CANopen node {node}: no {what} within {secs} s")]
    Silent {
        /// Node id.
        node: u8,
        /// What was awaited.
        what: &'static str,
        /// Time-out, s.
        secs: u64,
    },
    /// An SDO request was aborted.
    #[error("CANopen node {node}: SDO 0x{index:04X}:{sub} aborted with 0x{code:08X}")]
    Aborted {
        /// Node id.
        node: u8,
        /// Index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Abort code.
        code: u32,
    },
    /// The bus failed.
    #[error("bus: {0}")]
    Bus(String),
}

/// The master's state.
#[derive(Debug, Clone)]
pub(crate) struct CanOpenMaster {
    drive: u8,
    encoder1: u8,
    drum: u8,
    master: u8,
    rated_nm: f64,
    counts_per_rev: f64,
    step_m: f64,
    consumer_ms: u16,
    statusword: u16,
    cycles: u64,
    /// Drive TPDO2s seen: one per SYNC, the last frame of a plant tick.
    pub(crate) ticks_seen: u64,
    /// Target torques beyond the 16-bit per-mille object, sent at its limit (the config's
    /// validation keeps the drive limit inside it, so this stays 0 unless the law asks more).
    pub(crate) torque_clamped: u64,
}

impl CanOpenMaster {
    /// The node ids of `cfg`; device constants are read over SDO at [`Self::boot`].
    pub(crate) fn new(cfg: &Config) -> Self {
        let c = &cfg.canopen;
        Self {
            drive: c.drive_node_id,
            encoder1: c.shaft_encoder1_node_id,
            drum: c.drum_encoder_node_id,
            master: c.master_node_id,
            rated_nm: c.motor_rated_torque_nm,
            counts_per_rev: cfg.hil.encoder_counts_per_rev as f64,
            step_m: 1e-6,
            consumer_ms: 500,
            statusword: 0,
            cycles: 0,
            ticks_seen: 0,
            torque_clamped: 0,
        }
    }

    fn wait_for<B: Bus>(
        bus: &mut B,
        node: u8,
        what: &'static str,
        mut want: impl FnMut(&Frame) -> bool,
    ) -> Result<Frame, BootError> {
        let limit = Duration::from_secs(10);
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            match bus.recv_timeout(Duration::from_millis(100)) {
                Ok(Some(f)) if want(&f) => return Ok(f),
                Ok(_) => {}
                Err(e) => return Err(BootError::Bus(e.to_string())),
            }
        }
        Err(BootError::Silent {
            node,
            what,
            secs: limit.as_secs(),
        })
    }

    fn sdo<B: Bus>(bus: &mut B, node: u8, req: [u8; 8]) -> Result<[u8; 8], BootError> {
        bus.send(&Frame::new(0x600 + node as u32, false, &req, 0))
            .map_err(|e| BootError::Bus(e.to_string()))?;
        let f = Self::wait_for(bus, node, "SDO answer", |f| {
            f.id == 0x580 + node as u32 && f.len == 8 && f.payload()[1..3] == req[1..3]
        })?;
        let p: [u8; 8] = f.payload().try_into().unwrap_or([0; 8]);
        if p[0] == 0x80 {
            return Err(BootError::Aborted {
                node,
                index: u16::from_le_bytes([req[1], req[2]]),
                sub: req[3],
                code: u32::from_le_bytes([p[4], p[5], p[6], p[7]]),
            });
        }
        Ok(p)
    }

    fn write<B: Bus>(
        bus: &mut B,
        node: u8,
        index: u16,
        sub: u8,
        v: &[u8],
    ) -> Result<(), BootError> {
        let i = index.to_le_bytes();
        let mut req = [
            0x23 | ((4 - v.len() as u8) << 2),
            i[0],
            i[1],
            sub,
            0,
            0,
            0,
            0,
        ];
        req[4..4 + v.len()].copy_from_slice(v);
        Self::sdo(bus, node, req).map(|_| ())
    }

    fn read_u32<B: Bus>(bus: &mut B, node: u8, index: u16, sub: u8) -> Result<u32, BootError> {
        let i = index.to_le_bytes();
        let p = Self::sdo(bus, node, [0x40, i[0], i[1], sub, 0, 0, 0, 0])?;
        Ok(u32::from_le_bytes([p[4], p[5], p[6], p[7]]))
    }

    /// Boot the plant's nodes: the drive's heartbeat awaited, NMT pre-operational, the
    /// configuration written and read back (mode 10, the heartbeat consumer of this master,
    /// the rated torque, the encoder's resolution), NMT start for all.
    pub(crate) fn boot<B: Bus>(&mut self, bus: &mut B) -> Result<(), BootError> {
        let hb = 0x700 + self.drive as u32;
        Self::wait_for(bus, self.drive, "heartbeat", |f| f.id == hb)?;
        let send = |bus: &mut B, id: u32, d: &[u8]| {
            bus.send(&Frame::new(id, false, d, 0))
                .map_err(|e| BootError::Bus(e.to_string()))
        };
        send(bus, 0, &[0x80, 0])?;
        Self::write(bus, self.drive, 0x6060, 0, &[10])?;
        let consumer = (self.master as u32) << 16 | self.consumer_ms as u32;
        Self::write(bus, self.drive, 0x1016, 1, &consumer.to_le_bytes())?;
        self.rated_nm = Self::read_u32(bus, self.drive, 0x6076, 0)? as f64 / 1e3;
        self.counts_per_rev = Self::read_u32(bus, self.drum, 0x6001, 0)?.max(1) as f64;
        self.step_m = Self::read_u32(bus, self.encoder1, 0x6005, 1)?.max(1) as f64 * 1e-9;
        send(bus, 0x700 + self.master as u32, &[0x05])?;
        send(bus, 0, &[0x01, 0])?;
        Ok(())
    }

    /// The controlword that moves the drive towards what `c` asks.
    fn controlword(&self, c: &Command) -> u16 {
        let state = self.statusword & 0x6F;
        let fault = self.statusword & 0x08 != 0;
        if !c.enable || fault {
            return 0x06;
        }
        let hold = if c.brake_release { 0 } else { BRAKE_HOLD };
        match state {
            0x21 => 0x07,
            0x23 | 0x27 => 0x0F | hold,
            _ => 0x06, // switch on disabled (or unknown): shutdown first
        }
    }

    /// The frames of one period: RPDO1 (controlword, target torque in per mille), the
    /// master's heartbeat every [`HEARTBEAT_EVERY`] periods, then the SYNC. Returns how many.
    pub(crate) fn frames(&mut self, c: &Command, t_us: u64, out: &mut [Frame; 3]) -> usize {
        let cw = self.controlword(c).to_le_bytes();
        let want = (c.torque_nm / self.rated_nm * 1e3).round();
        let pm = want.clamp(-32768.0, 32767.0);
        if pm != want {
            self.torque_clamped += 1;
        }
        let pm = pm as i16;
        let t = pm.to_le_bytes();
        let mut n = 0;
        out[n] = Frame::new(
            0x200 + self.drive as u32,
            false,
            &[cw[0], cw[1], t[0], t[1]],
            t_us,
        );
        n += 1;
        if self.cycles.is_multiple_of(HEARTBEAT_EVERY) {
            out[n] = Frame::new(0x700 + self.master as u32, false, &[0x05], t_us);
            n += 1;
        }
        out[n] = Frame::new(0x80, false, &[], t_us);
        n += 1;
        self.cycles += 1;
        n
    }

    /// Take one frame into the controller's measurements; true for the drive's TPDO2 (the
    /// last frame of a plant tick).
    pub(crate) fn on_frame(&mut self, f: &Frame, ctrl: &mut RefController) -> bool {
        let p = f.payload();
        let le32 = |b: &[u8]| i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        if f.id == 0x180 + self.drive as u32 && p.len() == 8 {
            self.statusword = u16::from_le_bytes([p[0], p[1]]);
            let speed = ctrl.meas.drum_speed_rad_s;
            ctrl.measure_drum(le32(&p[4..8]), speed);
        } else if f.id == 0x280 + self.drive as u32 && p.len() == 7 {
            self.ticks_seen += 1;
            let mode = if self.statusword & 0x08 != 0 {
                4 // fault: the plant's safe state or fault
            } else if self.statusword & 0x6F == 0x07 {
                3 // quick stop active: the plant's emergency stop
            } else {
                1
            };
            ctrl.measure_status((self.ticks_seen & 0xFFFF) as u16, mode, false);
            return true;
        } else if f.id == 0x180 + self.drum as u32 && p.len() == 6 {
            // The drum encoder's speed (mrad/s) is finer than the drive's counts/s.
            ctrl.meas.drum_speed_rad_s = i16::from_le_bytes([p[4], p[5]]) as f64 * 1e-3;
        } else if f.id == 0x180 + self.encoder1 as u32 && p.len() == 6 {
            ctrl.measure_cabin1(le32(&p[0..4]) as f64 * self.step_m);
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_target_torque_beyond_the_16_bit_object_is_sent_at_its_limit_and_counted() {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/rehearsal-shaft.toml");
        let mut m = CanOpenMaster::new(&Config::load(&p).unwrap());
        m.statusword = 0x27; // operation enabled
        let mut out = [Frame::new(0, false, &[], 0); 3];
        let torque = |m: &mut CanOpenMaster, nm: f64, out: &mut [Frame; 3]| {
            let c = Command {
                torque_nm: nm,
                enable: true,
                brake_release: true,
            };
            m.frames(&c, 0, out);
            i16::from_le_bytes([out[0].payload()[2], out[0].payload()[3]])
        };
        let rated = m.rated_nm;
        assert_eq!(torque(&mut m, 0.5 * rated, &mut out), 500);
        assert_eq!(m.torque_clamped, 0);
        assert_eq!(torque(&mut m, 40.0 * rated, &mut out), i16::MAX);
        assert_eq!(torque(&mut m, -40.0 * rated, &mut out), i16::MIN);
        assert_eq!(m.torque_clamped, 2, "each clamped command counted");
    }
}
