//! One CANopen slave node: NMT state, SDO server, PDOs (communication and mapping
//! parameters, dynamic mapping in pre-operational), heartbeat producer (and, on the drive,
//! consumer), EMCY, and for the drive the CiA 402 state machine. Pure and allocation-free
//! after construction: frames in, frames into the caller's outbox.

use super::cia402::{Cia402, DriveState, Transition};
use super::devices::{self, DeviceConstants, Kind, PDOS};
use super::od::{Abort, Access, DataType, Dictionary};
use super::sdo::{SdoServer, SdoTarget, Served, Upload};

/// NMT state (CiA 301 §7.3.2); initialisation is passed through at once (boot-up sent).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Nmt {
    /// SDO, SYNC, EMCY, NMT and heartbeat; no PDOs.
    PreOperational,
    /// Everything.
    Operational,
    /// NMT and heartbeat only.
    Stopped,
}

impl Nmt {
    /// Every state, in the order the console's `canopen.nmt_states` names them.
    pub(crate) const ALL: [Nmt; 3] = [Nmt::PreOperational, Nmt::Operational, Nmt::Stopped];
    /// Name for logs, the console and docs.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Nmt::PreOperational => "pre-operational",
            Nmt::Operational => "operational",
            Nmt::Stopped => "stopped",
        }
    }
    /// Its place in [`Nmt::ALL`].
    pub(crate) fn index(self) -> usize {
        Nmt::ALL.iter().position(|s| *s == self).unwrap_or(0)
    }
    /// The heartbeat's state byte.
    pub(crate) fn heartbeat(self) -> u8 {
        match self {
            Nmt::PreOperational => 0x7F,
            Nmt::Operational => 0x05,
            Nmt::Stopped => 0x04,
        }
    }
}

/// A resolved PDO: where its bytes come from or go to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Pdo {
    /// 11-bit COB-ID.
    pub(crate) cob: u16,
    /// Bit 31 of the COB-ID clear.
    pub(crate) valid: bool,
    /// Transmission type.
    pub(crate) ttype: u8,
    /// Event timer, ms (TPDO).
    pub(crate) event_ms: u16,
    /// Mapped entries (positions in the dictionary's entry list) and their sizes, bytes.
    pub(crate) map: [(u16, u8); 8],
    /// Number of mapped entries.
    pub(crate) n: u8,
    /// Payload length, bytes.
    pub(crate) bytes: u8,
    /// SYNCs since the last transmission.
    pub(crate) syncs: u8,
    /// Plant time of the next event-timer transmission, us.
    pub(crate) next_us: u64,
    /// An RPDO received, waiting for the SYNC.
    pub(crate) pending: Option<[u8; 8]>,
}

/// Positions of the entries the plant writes each tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Live {
    pub(crate) a: [u16; 6],
    /// The load-cell node of a set: each rope's cells (`0x6130:5..`), rope-major, then
    /// branch 1 wheel, branch 1 cabin, branch 2 wheel, branch 2 cabin (`u16::MAX`: none).
    pub(crate) cells: [u16; 4 * crate::plant::MAX_ROPES],
}

impl Default for Live {
    fn default() -> Self {
        Self {
            a: [u16::MAX; 6],
            cells: [u16::MAX; 4 * crate::plant::MAX_ROPES],
        }
    }
}

/// The heartbeat consumer (drive only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Consumer {
    /// Watched node id (0 = none).
    pub(crate) node: u8,
    /// Time-out, ms (0 = off).
    pub(crate) time_ms: u16,
    /// Plant time of the last heartbeat, us (monitoring starts with the first).
    pub(crate) last_us: Option<u64>,
    /// The time-out passed since the last heartbeat (reported once).
    pub(crate) lost: bool,
}

/// What a frame did to the node, for the profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Effect {
    /// The drive's command (state, target torque) may have changed.
    pub(crate) command: bool,
    /// A CiA 402 controlword asked for a transition the state does not have (ignored).
    pub(crate) forbidden: bool,
    /// An SDO request was answered with an abort.
    pub(crate) aborted: Option<Abort>,
    /// A PDO arrived while the node was not operational (ignored).
    pub(crate) not_operational: bool,
    /// An RPDO had the wrong length (not applied; EMCY 0x8210 sent).
    pub(crate) bad_length: bool,
    /// An RPDO asked for more torque than 0x6072 allows (not applied).
    pub(crate) torque_range: bool,
    /// The drive left operational while enabled (the master stopped it).
    pub(crate) left_operational: bool,
}

/// EMCY codes (CiA 301 / 402 / manufacturer 0xFFxx).
pub(crate) mod emcy {
    /// Error reset / no error.
    pub(crate) const NO_ERROR: u16 = 0x0000;
    /// Heartbeat of the master lost.
    pub(crate) const HEARTBEAT: u16 = 0x8130;
    /// PDO not processed due to length error.
    pub(crate) const PDO_LENGTH: u16 = 0x8210;
    /// RPDO time-out: the watchdog (no command within `hil.watchdog_ms`).
    pub(crate) const RPDO_TIMEOUT: u16 = 0x8250;
    /// Communication: the drive left NMT operational while enabled.
    pub(crate) const COMMUNICATION: u16 = 0x8100;
}

/// One node.
#[derive(Debug, Clone)]
pub(crate) struct Node {
    /// Node id, 1..=127.
    pub(crate) id: u8,
    /// Device.
    pub(crate) kind: Kind,
    /// Dictionary.
    pub(crate) od: Dictionary,
    /// Defaults, for resets (a copy of the first build).
    defaults: Dictionary,
    sdo: SdoServer,
    /// NMT state.
    pub(crate) nmt: Nmt,
    /// CiA 402 (the drive; unused elsewhere).
    pub(crate) drive: Cia402,
    /// RPDOs, TPDOs.
    pub(crate) rpdo: [Pdo; PDOS],
    pub(crate) tpdo: [Pdo; PDOS],
    /// Heartbeat consumer.
    pub(crate) consumer: Consumer,
    /// Plant time of the next heartbeat, us.
    next_heartbeat_us: u64,
    /// Plant time now, us.
    pub(crate) now_us: u64,
    /// Whether a fault reset would be honoured (no latched plant fault).
    pub(crate) fault_clearable: bool,
    /// The error code in force (0x603F on the drive; EMCY).
    pub(crate) error_code: u16,
    /// A quick stop was commanded and not yet handed to the plant.
    pub(crate) quick_stop: bool,
    /// Entries the plant fills.
    pub(crate) live: Live,
    /// Frames to send: (COB-ID, payload, length).
    pub(crate) out: Outbox,
}

/// Frames a node queues between two drains.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Outbox {
    pub(crate) frames: [(u16, [u8; 8], u8); 16],
    pub(crate) n: usize,
    /// Frames that did not fit (counted, reported).
    pub(crate) overflow: u64,
}

impl Outbox {
    pub(crate) fn push(&mut self, cob: u16, data: &[u8]) {
        if self.n == self.frames.len() {
            self.overflow += 1;
            return;
        }
        let mut b = [0u8; 8];
        let len = data.len().min(8);
        b[..len].copy_from_slice(&data[..len]);
        self.frames[self.n] = (cob, b, len as u8);
        self.n += 1;
    }
}

impl Node {
    /// Node `id` of `kind`, booted (boot-up queued, pre-operational).
    pub(crate) fn new(kind: Kind, id: u8, c: &DeviceConstants) -> Self {
        let od = devices::dictionary(kind, id, c);
        let mut n = Self {
            id,
            kind,
            defaults: od.clone(),
            od,
            sdo: SdoServer::default(),
            nmt: Nmt::PreOperational,
            drive: Cia402::default(),
            rpdo: [Pdo::default(); PDOS],
            tpdo: [Pdo::default(); PDOS],
            consumer: Consumer::default(),
            next_heartbeat_us: 0,
            now_us: 0,
            fault_clearable: true,
            error_code: 0,
            quick_stop: false,
            live: Live::default(),
            out: Outbox::default(),
        };
        n.live = n.live_positions();
        n.boot();
        n
    }

    fn live_positions(&self) -> Live {
        let at = |i: u16, s: u8| self.od.find(i, s).map_or(u16::MAX, |p| p as u16);
        let a = match self.kind {
            Kind::Drive => [
                at(0x6041, 0),
                at(0x6077, 0),
                at(0x6064, 0),
                at(0x606C, 0),
                at(0x603F, 0),
                at(0x1001, 0),
            ],
            Kind::ShaftEncoder(_) | Kind::DrumEncoder => [
                at(0x6004, 0),
                at(0x6030, 1),
                at(0x1001, 0),
                u16::MAX,
                u16::MAX,
                u16::MAX,
            ],
            Kind::LoadCells => [
                at(0x6130, 1),
                at(0x6130, 2),
                at(0x6130, 3),
                at(0x6130, 4),
                at(0x1001, 0),
                u16::MAX,
            ],
        };
        let mut cells = [u16::MAX; 4 * crate::plant::MAX_ROPES];
        if self.kind == Kind::LoadCells {
            for (j, c) in cells.iter_mut().enumerate() {
                *c = at(0x6130, 5 + j as u8);
            }
        }
        Live { a, cells }
    }

    /// Initialisation finished: boot-up, pre-operational, the PDOs resolved.
    fn boot(&mut self) {
        self.nmt = Nmt::PreOperational;
        self.sdo.reset();
        for i in 0..PDOS {
            self.resolve(false, i);
            self.resolve(true, i);
        }
        self.consumer = Consumer {
            node: 0,
            time_ms: 0,
            last_us: None,
            lost: false,
        };
        self.load_consumer();
        self.next_heartbeat_us = self.now_us + self.heartbeat_us();
        self.out.push(0x700 + self.id as u16, &[0x00]);
    }

    fn heartbeat_us(&self) -> u64 {
        self.od.get(0x1017, 0) as u64 * 1000
    }

    fn load_consumer(&mut self) {
        if self.kind == Kind::Drive {
            let v = self.od.get(0x1016, 1);
            self.consumer.node = ((v >> 16) & 0x7F) as u8;
            self.consumer.time_ms = (v & 0xFFFF) as u16;
        }
    }

    /// Reset communication (0x1000-0x1FFF to defaults) or the whole node.
    fn reset(&mut self, whole: bool) {
        for (e, d) in self.od.entries.iter_mut().zip(self.defaults.entries.iter()) {
            if whole || e.index < 0x2000 {
                e.value = d.value;
            }
        }
        if whole {
            self.drive = Cia402::default();
            self.error_code = 0;
        }
        self.boot();
    }

    /// An NMT command (already addressed to this node).
    pub(crate) fn nmt_command(&mut self, cs: u8) -> Effect {
        let was_enabled = self.kind == Kind::Drive && self.drive.enabled();
        let before = self.nmt;
        match cs {
            0x01 => self.nmt = Nmt::Operational,
            0x02 => self.nmt = Nmt::Stopped,
            0x80 => self.nmt = Nmt::PreOperational,
            0x81 => self.reset(true),
            0x82 => self.reset(false),
            _ => {}
        }
        let left = before == Nmt::Operational && self.nmt != Nmt::Operational;
        let mut e = Effect::default();
        if was_enabled && (left || cs == 0x81) {
            e.left_operational = true;
            e.command = true;
            self.fault(emcy::COMMUNICATION);
        }
        e
    }

    /// A fault with `code`: the drive's fault reaction, the error code and its EMCY.
    pub(crate) fn fault(&mut self, code: u16) {
        if self.kind == Kind::Drive && !self.drive.fault() {
            return;
        }
        self.error_code = code;
        self.emcy(code, 0);
    }

    /// Send an EMCY (in pre-operational and operational).
    pub(crate) fn emcy(&mut self, code: u16, info: u8) {
        let reg: u8 = if code == 0 {
            0
        } else if code >> 12 == 8 {
            0x11 // generic + communication
        } else if code >> 8 == 0xFF {
            0x81 // generic + manufacturer-specific
        } else {
            0x21 // generic + device profile
        };
        if self.live.a[self.error_register_slot()] != u16::MAX {
            self.od
                .set(self.live.a[self.error_register_slot()] as usize, reg as u32);
        }
        if self.nmt != Nmt::Stopped {
            let c = code.to_le_bytes();
            self.out
                .push(0x80 + self.id as u16, &[c[0], c[1], reg, info, 0, 0, 0, 0]);
        }
    }

    fn error_register_slot(&self) -> usize {
        match self.kind {
            Kind::Drive => 5,
            Kind::ShaftEncoder(_) | Kind::DrumEncoder => 2,
            Kind::LoadCells => 4,
        }
    }

    /// Re-read PDO `i`'s parameters from the dictionary.
    fn resolve(&mut self, tx: bool, i: usize) {
        let (comm, mapi) = if tx {
            (0x1800 + i as u16, 0x1A00 + i as u16)
        } else {
            (0x1400 + i as u16, 0x1600 + i as u16)
        };
        let mut p = Pdo::default();
        if self.od.object(comm).is_some() {
            let cob = self.od.get(comm, 1);
            p.cob = (cob & 0x7FF) as u16;
            p.valid = cob & 0x8000_0000 == 0;
            p.ttype = self.od.get(comm, 2) as u8;
            p.event_ms = if tx { self.od.get(comm, 5) as u16 } else { 0 };
            let n = self.od.get(mapi, 0).min(8) as usize;
            let mut bytes = 0u8;
            for k in 0..n {
                let m = self.od.get(mapi, k as u8 + 1);
                if let Ok(at) = self.od.find((m >> 16) as u16, (m >> 8) as u8) {
                    let b = (m & 0xFF) as u8 / 8;
                    p.map[p.n as usize] = (at as u16, b);
                    p.n += 1;
                    bytes += b;
                }
            }
            p.bytes = bytes;
        } else {
            p.valid = false;
        }
        if tx {
            p.next_us = self.now_us + p.event_ms as u64 * 1000;
            self.tpdo[i] = p;
        } else {
            self.rpdo[i] = p;
        }
    }

    /// Serve one SDO request.
    pub(crate) fn sdo_request(&mut self, req: &[u8; 8]) -> Effect {
        let mut out = None;
        let mut sdo = self.sdo;
        let mut fx = Effect::default();
        let served = {
            let mut t = Target {
                node: self,
                fx: &mut fx,
            };
            sdo.serve(req, &mut t, &mut out)
        };
        self.sdo = sdo;
        if let Served::Aborted(a) = served {
            fx.aborted = Some(a);
        }
        if let Some(r) = out {
            self.out.push(0x580 + self.id as u16, &r);
        }
        fx
    }

    /// The RPDO whose COB-ID is `cob`, if valid here.
    pub(crate) fn rpdo_index(&self, cob: u16) -> Option<usize> {
        self.rpdo.iter().position(|p| p.valid && p.cob == cob)
    }

    /// A received RPDO: checked, then applied now (transmission type 254/255) or at the
    /// next SYNC (0-240).
    pub(crate) fn rpdo(&mut self, i: usize, data: &[u8]) -> Effect {
        let mut fx = Effect::default();
        if self.nmt != Nmt::Operational {
            fx.not_operational = true;
            return fx;
        }
        let p = self.rpdo[i];
        if data.len() != p.bytes as usize {
            fx.bad_length = true;
            self.emcy(emcy::PDO_LENGTH, i as u8 + 1);
            return fx;
        }
        let mut b = [0u8; 8];
        b[..data.len()].copy_from_slice(data);
        if p.ttype <= 240 {
            self.rpdo[i].pending = Some(b);
            return fx;
        }
        self.apply_rpdo(i, &b)
    }

    /// Apply the RPDOs waiting for this SYNC.
    pub(crate) fn sync(&mut self) -> Effect {
        let mut fx = Effect::default();
        for i in 0..PDOS {
            if let Some(b) = self.rpdo[i].pending.take() {
                let e = self.apply_rpdo(i, &b);
                fx.command |= e.command;
                fx.forbidden |= e.forbidden;
                fx.torque_range |= e.torque_range;
            }
        }
        fx
    }

    fn apply_rpdo(&mut self, i: usize, b: &[u8; 8]) -> Effect {
        let p = self.rpdo[i];
        let mut fx = Effect::default();
        // Check the whole PDO before applying any of it.
        let mut off = 0usize;
        for k in 0..p.n as usize {
            let (at, n) = p.map[k];
            let e = self.od.entries[at as usize];
            let raw = le(&b[off..off + n as usize]);
            if e.index == 0x6071 && !self.torque_ok(e.ty.to_i64(raw)) {
                fx.torque_range = true;
                return fx;
            }
            off += n as usize;
        }
        let mut off = 0usize;
        for k in 0..p.n as usize {
            let (at, n) = p.map[k];
            let raw = le(&b[off..off + n as usize]);
            off += n as usize;
            let e = self.od.entries[at as usize];
            self.store(at as usize, e.index, raw, &mut fx);
        }
        fx.command = true;
        fx
    }

    fn torque_ok(&self, per_mille: i64) -> bool {
        per_mille.abs() <= self.od.get(0x6072, 0) as i64
    }

    /// Store a written value and apply its device rule (controlword: the state machine).
    fn store(&mut self, at: usize, index: u16, raw: u32, fx: &mut Effect) {
        self.od.set(at, raw);
        if self.kind == Kind::Drive && index == 0x6040 {
            let before = self.drive.state;
            match self.drive.write(raw as u16, self.fault_clearable) {
                Transition::Forbidden => fx.forbidden = true,
                Transition::To(DriveState::QuickStopActive, _) => self.quick_stop = true,
                Transition::To(DriveState::SwitchOnDisabled, 15) => {
                    self.error_code = 0;
                    self.emcy(emcy::NO_ERROR, 0);
                }
                _ => {}
            }
            if self.drive.state != before {
                self.set_statusword();
            }
            fx.command = true;
        }
        if self.kind == Kind::Drive && matches!(index, 0x6071 | 0x6072) {
            fx.command = true;
        }
    }

    /// The statusword from the state, remote (bit 9) always set.
    pub(crate) fn set_statusword(&mut self) {
        if self.kind == Kind::Drive {
            let sw = self.drive.state.statusword_bits() | 1 << 9;
            self.od.set(self.live.a[0] as usize, sw as u32);
        }
    }

    /// Advance plant time; heartbeats due, consumer time-out. True if the watched
    /// heartbeat was just lost.
    pub(crate) fn advance(&mut self, now_us: u64) -> bool {
        self.now_us = now_us;
        let hb = self.heartbeat_us();
        if hb > 0 && now_us >= self.next_heartbeat_us {
            self.out
                .push(0x700 + self.id as u16, &[self.nmt.heartbeat()]);
            self.next_heartbeat_us = now_us + hb;
        }
        let c = &mut self.consumer;
        if c.time_ms > 0 && !c.lost {
            if let Some(last) = c.last_us {
                if now_us.saturating_sub(last) > c.time_ms as u64 * 1000 {
                    c.lost = true;
                    self.fault(emcy::HEARTBEAT);
                    return true;
                }
            }
        }
        false
    }

    /// A heartbeat of the watched node.
    pub(crate) fn heartbeat_seen(&mut self) {
        self.consumer.last_us = Some(self.now_us);
        self.consumer.lost = false;
    }

    /// The heartbeat now (lockstep presence beacon).
    pub(crate) fn heartbeat_now(&mut self) {
        self.out
            .push(0x700 + self.id as u16, &[self.nmt.heartbeat()]);
    }

    /// TPDOs of this SYNC (operational only).
    pub(crate) fn tpdos_on_sync(&mut self) {
        if self.nmt != Nmt::Operational {
            return;
        }
        for i in 0..PDOS {
            let p = &mut self.tpdo[i];
            if !p.valid || p.ttype > 240 {
                continue;
            }
            p.syncs = p.syncs.saturating_add(1);
            if p.ttype == 0 || p.syncs >= p.ttype {
                p.syncs = 0;
                self.send_tpdo(i);
            }
        }
    }

    /// Event-timer TPDOs (transmission types 254/255) due now.
    pub(crate) fn tpdos_on_timer(&mut self) {
        if self.nmt != Nmt::Operational {
            return;
        }
        for i in 0..PDOS {
            let p = self.tpdo[i];
            if p.valid && p.ttype >= 254 && p.event_ms > 0 && self.now_us >= p.next_us {
                self.tpdo[i].next_us = self.now_us + p.event_ms as u64 * 1000;
                self.send_tpdo(i);
            }
        }
    }

    fn send_tpdo(&mut self, i: usize) {
        let p = self.tpdo[i];
        let mut b = [0u8; 8];
        let mut off = 0usize;
        for k in 0..p.n as usize {
            let (at, n) = p.map[k];
            let v = self.od.entries[at as usize].value.to_le_bytes();
            b[off..off + n as usize].copy_from_slice(&v[..n as usize]);
            off += n as usize;
        }
        self.out.push(p.cob, &b[..p.bytes as usize]);
    }
}

fn le(b: &[u8]) -> u32 {
    let mut a = [0u8; 4];
    a[..b.len()].copy_from_slice(b);
    u32::from_le_bytes(a)
}

/// The node as its SDO server's target.
struct Target<'a> {
    node: &'a mut Node,
    fx: &'a mut Effect,
}

impl SdoTarget for Target<'_> {
    fn sdo_read(&self, index: u16, sub: u8) -> Result<Upload, Abort> {
        let od = &self.node.od;
        let e = od.entries[od.find(index, sub)?];
        if e.ty == DataType::VisibleString {
            return Ok(Upload::Text(e.text));
        }
        Ok(Upload::Bytes(e.value.to_le_bytes(), e.ty.bytes()))
    }

    fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), Abort> {
        let n = &mut *self.node;
        if index == 0x6060 && n.kind == Kind::Drive && data.len() == 1 && data[0] != 10 {
            n.od.find(index, sub)?;
            return Err(Abort::InvalidValue);
        }
        let (at, raw) = n.od.check_write(index, sub, data)?;
        let pdo_comm = matches!(index, 0x1400..=0x1401 | 0x1800..=0x1801);
        let pdo_map = matches!(index, 0x1600..=0x1601 | 0x1A00..=0x1A01);
        if (pdo_comm || pdo_map) && n.nmt == Nmt::Operational {
            return Err(Abort::DeviceState);
        }
        if pdo_comm {
            let tx = index >= 0x1800;
            let i = (index & 0xFF) as usize;
            match sub {
                1 => {
                    let valid_now = n.od.get(index, 1) & 0x8000_0000 == 0;
                    let valid_new = raw & 0x8000_0000 == 0;
                    let same_id = (n.od.get(index, 1) & 0x7FF) == (raw & 0x7FF);
                    if raw & 0x2000_0000 != 0 || raw & 0x1FFF_F800 != 0 {
                        return Err(Abort::InvalidValue);
                    }
                    if valid_now && valid_new && !same_id {
                        return Err(Abort::InvalidValue);
                    }
                    if valid_new {
                        let m = if tx { 0x1A00 } else { 0x1600 } + i as u16;
                        if n.od.get(m, 0) == 0 {
                            return Err(Abort::InvalidValue);
                        }
                    }
                }
                2 if !(raw <= 240 || raw >= 254) => return Err(Abort::InvalidValue),
                _ => {}
            }
            n.od.set(at, raw);
            n.resolve(tx, i);
            return Ok(());
        }
        if pdo_map {
            let tx = index >= 0x1A00;
            let i = (index & 0xFF) as usize;
            let comm = if tx { 0x1800 } else { 0x1400 } + i as u16;
            let valid = n.od.get(comm, 1) & 0x8000_0000 == 0;
            if valid {
                return Err(Abort::InvalidValue);
            }
            if sub == 0 {
                let mut bits = 0u32;
                for k in 1..=raw {
                    let m = n.od.get(index, k as u8);
                    let e =
                        n.od.find((m >> 16) as u16, (m >> 8) as u8)
                            .map(|p| n.od.entries[p])?;
                    let writable = e.access == Access::Rw;
                    if !e.pdo || (m & 0xFF) as usize != e.ty.bytes() * 8 || (!tx && !writable) {
                        return Err(Abort::NotMappable);
                    }
                    bits += m & 0xFF;
                }
                if bits > 64 {
                    return Err(Abort::PdoLength);
                }
            } else if n.od.get(index, 0) != 0 {
                return Err(Abort::InvalidValue);
            }
            n.od.set(at, raw);
            n.resolve(tx, i);
            return Ok(());
        }
        if n.kind == Kind::Drive && index == 0x6071 && !n.torque_ok(DataType::I16.to_i64(raw)) {
            return Err(if (raw as u16 as i16) < 0 {
                Abort::TooLow
            } else {
                Abort::TooHigh
            });
        }
        n.store(at, index, raw, self.fx);
        match index {
            0x1016 => {
                n.load_consumer();
                n.consumer.last_us = None;
                n.consumer.lost = false;
            }
            0x1017 => n.next_heartbeat_us = n.now_us + n.heartbeat_us(),
            _ => {}
        }
        Ok(())
    }
}
