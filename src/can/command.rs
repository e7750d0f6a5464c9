//! Checks on incoming command frames. A frame that fails any check is counted by kind and
//! not applied; nothing here panics, allocates or logs (the caller logs, rate-limited, from
//! the counters).

use super::crc::crc8_sae_j1850;
use super::dbc::{DriveCommand, MESSAGES};
use super::frame::Frame;

/// Why a frame was not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// An id no message of the DBC has.
    UnknownId,
    /// A DBC id the plant does not accept as a command (e.g. a plant frame sent by a client).
    NotACommand,
    /// Standard/extended mismatch for the command id.
    IdType,
    /// Wrong payload length.
    Dlc,
    /// Remote frame.
    Remote,
    /// Error frame.
    ErrorFrame,
    /// CRC mismatch.
    Crc,
    /// Alive counter did not advance.
    AliveFrozen,
    /// Alive counter skipped (the new value becomes the reference).
    AliveJump,
    /// Torque command beyond the configured drive limit or not finite.
    TorqueRange,
    /// A valid command from a client that is not the command source (another client holds
    /// it, or `--command-client` names another).
    NotCommandSource,
    /// CANopen: an SDO request answered with an abort code.
    SdoAbort,
    /// CANopen: a PDO or SDO request in an NMT state that does not take it.
    NmtState,
    /// CANopen: a controlword CiA 402 has no transition for in the drive's state.
    Transition,
}

/// Kinds of [`Reject`], the size of every per-kind table.
pub(crate) const REJECT_KINDS: usize = 14;

impl Reject {
    /// Every kind, in counter order.
    pub(crate) const ALL: [Reject; REJECT_KINDS] = [
        Reject::UnknownId,
        Reject::NotACommand,
        Reject::IdType,
        Reject::Dlc,
        Reject::Remote,
        Reject::ErrorFrame,
        Reject::Crc,
        Reject::AliveFrozen,
        Reject::AliveJump,
        Reject::TorqueRange,
        Reject::NotCommandSource,
        Reject::SdoAbort,
        Reject::NmtState,
        Reject::Transition,
    ];
    /// Short name for logs and statistics.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Reject::UnknownId => "unknown_id",
            Reject::NotACommand => "not_a_command",
            Reject::IdType => "id_type",
            Reject::Dlc => "dlc",
            Reject::Remote => "remote_frame",
            Reject::ErrorFrame => "error_frame",
            Reject::Crc => "crc",
            Reject::AliveFrozen => "alive_frozen",
            Reject::AliveJump => "alive_jump",
            Reject::TorqueRange => "torque_range",
            Reject::NotCommandSource => "not_command_source",
            Reject::SdoAbort => "sdo_abort",
            Reject::NmtState => "nmt_state",
            Reject::Transition => "cia402_transition",
        }
    }
}

/// Rejection counters, one per [`Reject`] kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RejectCounters {
    /// Counts indexed like [`Reject::ALL`].
    pub by_kind: [u64; REJECT_KINDS],
}

impl RejectCounters {
    /// Count of one kind.
    pub fn get(&self, r: Reject) -> u64 {
        self.by_kind[r as usize]
    }
    /// All rejections.
    pub fn total(&self) -> u64 {
        self.by_kind.iter().sum()
    }
}

/// Validates command frames and tracks the alive counter.
#[derive(Debug, Clone)]
pub struct CommandChecker {
    max_torque_nm: f64,
    max_alive_delta: u8,
    last_alive: Option<u8>,
    /// Command-id frames rejected since the last valid one (their counters are unknown).
    lost_since_valid: u8,
    /// Rejections so far.
    pub(crate) rejected: RejectCounters,
    /// Frames accepted.
    pub(crate) accepted: u64,
}

/// Fill the CRC of an encoded drive command in place (controller side).
pub fn seal_command(bytes: &mut [u8; 8]) {
    bytes[7] = crc8_sae_j1850(&bytes[..7]);
}

impl CommandChecker {
    /// Accept torque commands up to `max_torque_nm` in magnitude, an alive counter that
    /// advances by exactly 1.
    pub fn new(max_torque_nm: f64) -> Self {
        Self::with_alive_delta(max_torque_nm, 1)
    }

    /// As [`Self::new`], accepting alive-counter steps of 1 to `max_alive_delta` (E2E
    /// protection profiles allow a configured delta for lost frames). Frames of the command
    /// id that were rejected before the alive check (bad CRC, bad DLC) widen the allowed step
    /// by one each: a corrupted frame never costs the next good one.
    pub(crate) fn with_alive_delta(max_torque_nm: f64, max_alive_delta: u8) -> Self {
        Self {
            max_torque_nm,
            max_alive_delta: max_alive_delta.clamp(1, 14),
            last_alive: None,
            lost_since_valid: 0,
            rejected: RejectCounters::default(),
            accepted: 0,
        }
    }

    /// Forget the alive-counter reference (a new command source).
    pub(crate) fn resync(&mut self) {
        self.last_alive = None;
        self.lost_since_valid = 0;
    }

    fn reject(&mut self, r: Reject) -> Result<DriveCommand, Reject> {
        self.rejected.by_kind[r as usize] += 1;
        Err(r)
    }

    /// Check one received frame; `Ok` only for a valid drive command.
    pub fn check(&mut self, f: &Frame) -> Result<DriveCommand, Reject> {
        let c = self.check_frame(f)?;
        self.check_sequence(&c)
    }

    /// The checks of the frame alone (kind, id, length, CRC): `Ok` for a well-formed drive
    /// command, whoever sent it.
    pub(crate) fn check_frame(&mut self, f: &Frame) -> Result<DriveCommand, Reject> {
        if f.error {
            return self.reject(Reject::ErrorFrame);
        }
        if f.rtr {
            return self.reject(Reject::Remote);
        }
        if f.id != DriveCommand::ID {
            let known = MESSAGES
                .iter()
                .any(|(_, id, ext)| *id == f.id && *ext == f.extended);
            return self.reject(if known {
                Reject::NotACommand
            } else {
                Reject::UnknownId
            });
        }
        if f.extended != DriveCommand::EXTENDED {
            return self.reject(Reject::IdType);
        }
        let cmd = match DriveCommand::decode(f.payload()) {
            Ok(c) => c,
            Err(_) => {
                self.lost_since_valid = self.lost_since_valid.saturating_add(1);
                return self.reject(Reject::Dlc);
            }
        };
        if crc8_sae_j1850(&f.data[..7]) != f.data[7] {
            self.lost_since_valid = self.lost_since_valid.saturating_add(1);
            return self.reject(Reject::Crc);
        }
        Ok(cmd)
    }

    /// A command from a client that is not the command source (counted, not applied).
    pub(crate) fn reject_source(&mut self) -> Reject {
        self.rejected.by_kind[Reject::NotCommandSource as usize] += 1;
        Reject::NotCommandSource
    }

    /// The checks of the sequence (alive counter, torque range) of the command source's
    /// well-formed commands.
    pub(crate) fn check_sequence(&mut self, cmd: &DriveCommand) -> Result<DriveCommand, Reject> {
        let cmd = *cmd;
        let alive = cmd.alive_counter & 0x0F;
        if let Some(last) = self.last_alive {
            let step = alive.wrapping_sub(last) & 0x0F;
            if step == 0 {
                return self.reject(Reject::AliveFrozen);
            }
            let allowed = self
                .max_alive_delta
                .saturating_add(self.lost_since_valid)
                .min(15);
            if step > allowed {
                self.last_alive = Some(alive);
                self.lost_since_valid = 0;
                return self.reject(Reject::AliveJump);
            }
        }
        self.last_alive = Some(alive);
        self.lost_since_valid = 0;
        let t = cmd.torque_command as f64;
        if t.abs() > self.max_torque_nm {
            return self.reject(Reject::TorqueRange);
        }
        self.accepted += 1;
        Ok(cmd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(cmd: &DriveCommand) -> Frame {
        let mut b = cmd.encode().unwrap();
        seal_command(&mut b);
        Frame::new(DriveCommand::ID, false, &b, 0)
    }

    fn cmd(torque: i32, alive: u8) -> DriveCommand {
        DriveCommand {
            torque_command: torque,
            drive_enable: true,
            brake_release: true,
            emergency_stop: false,
            alive_counter: alive,
            command_crc: 0,
        }
    }

    #[test]
    fn each_bad_frame_is_rejected_by_kind_and_good_ones_pass() {
        let mut c = CommandChecker::new(3.0e6);
        assert!(c.check(&frame(&cmd(400_000, 0))).is_ok());
        assert!(c.check(&frame(&cmd(400_000, 1))).is_ok());
        assert_eq!(c.check(&frame(&cmd(400_000, 1))), Err(Reject::AliveFrozen));
        assert_eq!(c.check(&frame(&cmd(400_000, 5))), Err(Reject::AliveJump));
        assert!(
            c.check(&frame(&cmd(400_000, 6))).is_ok(),
            "resynchronised after a jump"
        );
        assert_eq!(
            c.check(&frame(&cmd(4_000_000, 7))),
            Err(Reject::TorqueRange)
        );
        let mut bad = frame(&cmd(1, 8));
        bad.data[7] ^= 1;
        assert_eq!(c.check(&bad), Err(Reject::Crc));
        let mut short = frame(&cmd(1, 8));
        short.len = 7;
        assert_eq!(c.check(&short), Err(Reject::Dlc));
        let mut ext = frame(&cmd(1, 8));
        ext.extended = true;
        assert_eq!(c.check(&ext), Err(Reject::IdType));
        let mut rtr = frame(&cmd(1, 8));
        rtr.rtr = true;
        assert_eq!(c.check(&rtr), Err(Reject::Remote));
        let mut err = frame(&cmd(1, 8));
        err.error = true;
        assert_eq!(c.check(&err), Err(Reject::ErrorFrame));
        assert_eq!(
            c.check(&Frame::new(0x7FF, false, &[0; 8], 0)),
            Err(Reject::UnknownId)
        );
        assert_eq!(
            c.check(&Frame::new(0x100, false, &[0; 8], 0)),
            Err(Reject::NotACommand)
        );
        assert_eq!(c.reject_source(), Reject::NotCommandSource);
        for r in &Reject::ALL[..11] {
            assert_eq!(c.rejected.get(*r), 1, "{r:?}");
        }
        assert_eq!(c.accepted, 3);
    }

    #[test]
    fn a_bad_frame_never_costs_the_next_good_one() {
        let mut c = CommandChecker::new(3.0e6);
        assert!(c.check(&frame(&cmd(1, 0))).is_ok());
        // Alive 1 arrives corrupted; alive 2 is the next good frame: a step of 2, accepted.
        let mut bad = frame(&cmd(1, 1));
        bad.data[2] ^= 0x40;
        assert_eq!(c.check(&bad), Err(Reject::Crc));
        assert!(
            c.check(&frame(&cmd(1, 2))).is_ok(),
            "the good frame after a bad one"
        );
        // A step of 2 without a bad frame in between is still a jump (delta 1, as before).
        assert_eq!(c.check(&frame(&cmd(1, 4))), Err(Reject::AliveJump));
        // A configured delta accepts lost frames up to it, across the wrap.
        let mut d = CommandChecker::with_alive_delta(3.0e6, 3);
        assert!(d.check(&frame(&cmd(1, 14))).is_ok());
        assert!(
            d.check(&frame(&cmd(1, 1))).is_ok(),
            "14 -> 1 is a step of 3"
        );
        assert_eq!(d.check(&frame(&cmd(1, 5))), Err(Reject::AliveJump));
        assert_eq!(d.check(&frame(&cmd(1, 5))), Err(Reject::AliveFrozen));
    }
}
