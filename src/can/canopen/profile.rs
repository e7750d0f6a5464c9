//! The CANopen profile: the plant as five slave nodes (the CiA 402 drive, three CiA 406
//! encoders, the CiA 404 load cells) over the same plant view the DBC profile encodes.
//! Frames in give the drive's command, SYNCs and rejections; each tick's view gives TPDOs,
//! heartbeats and EMCYs. Pure: no bus, no clock (plant time comes in the view), no allocation
//! after [`CanOpen::new`].

use super::devices::{DeviceConstants, Kind};
use super::node::{emcy, Effect, Nmt, Node};
use crate::can::command::Reject;
use crate::can::Frame;

/// Node ids and device constants of a shaft (`[canopen]` in the config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanOpenSettings {
    /// Node ids in [`Kind::ALL`] order: drive, shaft encoder cabin 1, cabin 2, drum
    /// encoder, load cells.
    pub(crate) node_ids: [u8; 5],
    /// The master's node id (its heartbeat is consumed by the drive).
    pub(crate) master_node_id: u8,
    /// Motor rated torque 0x6076, N m.
    pub(crate) rated_torque_nm: f64,
    /// Drive limit (`hil.max_drive_torque_nm`), N m: 0x6072's default.
    pub(crate) max_torque_nm: f64,
    /// Producer heartbeat time default, ms.
    pub(crate) heartbeat_ms: u16,
    /// Consumer heartbeat time default, ms (0 = off until configured).
    pub(crate) consumer_heartbeat_ms: u16,
    /// Drum encoder counts per revolution.
    pub(crate) counts_per_rev: u32,
    /// Head ropes per side (1-8): a set adds each rope's load cells to the load-cell node.
    pub(crate) ropes: u8,
}

impl Default for CanOpenSettings {
    fn default() -> Self {
        Self {
            node_ids: [1, 2, 3, 4, 5],
            master_node_id: 0x7F,
            rated_torque_nm: 1.5e6,
            max_torque_nm: 3.0e6,
            heartbeat_ms: 100,
            consumer_heartbeat_ms: 0,
            counts_per_rev: 8192,
            ropes: 1,
        }
    }
}

impl CanOpenSettings {
    /// The constants the device tables take.
    pub(crate) fn constants(&self) -> DeviceConstants {
        DeviceConstants {
            rated_torque_mnm: (self.rated_torque_nm * 1e3).round() as u32,
            max_torque_per_mille: (self.max_torque_nm / self.rated_torque_nm * 1e3)
                .floor()
                .min(u16::MAX as f64) as u16,
            counts_per_rev: self.counts_per_rev,
            master_node_id: self.master_node_id,
            heartbeat_ms: self.heartbeat_ms,
            consumer_ms: self.consumer_heartbeat_ms,
            ropes: self.ropes,
        }
    }
}

/// Why the plant is in its safe state, as the drive reports it (0x603F and EMCY).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Trouble {
    /// No valid command within the watchdog time (RPDO time-out).
    Watchdog,
    /// A supervision function tripped (its number, as `PlantSupervision.TripFunction`).
    Supervision(u8),
    /// The plant's numerical fault.
    Numerical,
    /// A branch left the shaft's length range.
    Geometry,
    /// The shaft's emergency stop (injected or the operator's).
    ShaftEmergencyStop,
    /// A loop stall under `hil.stall_policy = "trip"`.
    Stall,
    /// The operator handed command authority to another client.
    Handover,
}

impl Trouble {
    /// Its error code.
    pub(crate) fn code(self) -> u16 {
        match self {
            Trouble::Watchdog => emcy::RPDO_TIMEOUT,
            Trouble::Supervision(f) => 0xFF00 | f as u16,
            Trouble::Numerical => 0x6100,
            Trouble::Geometry => 0xFF10,
            Trouble::ShaftEmergencyStop => 0xFF20,
            Trouble::Stall => 0xFF21,
            Trouble::Handover => 0xFF22,
        }
    }
}

/// What the plant shows the nodes at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PlantView {
    /// Plant time, us.
    pub(crate) now_us: u64,
    /// Drum encoder count.
    pub(crate) drum_count: i32,
    /// Drum speed, rad/s.
    pub(crate) drum_speed_rad_s: f64,
    /// Drive torque applied, N m.
    pub(crate) torque_nm: f64,
    /// Sensed cabin depths, m.
    pub(crate) cabin_depth_m: [f64; 2],
    /// Cabin speeds, m/s.
    pub(crate) cabin_speed_m_s: [f64; 2],
    /// Load cells [branch][wheel, cabin], N.
    pub(crate) tension_n: [[f64; 2]; 2],
    /// A set's per-rope load cells `[branch][rope][wheel, cabin]`, N.
    pub(crate) rope_tension_n: [[[f64; 2]; crate::plant::MAX_ROPES]; 2],
    /// Why the plant is safe, if it is (a commanded quick stop is not trouble).
    pub(crate) trouble: Option<Trouble>,
    /// A fault reset would be honoured (no latched plant fault).
    pub(crate) fault_clearable: bool,
}

/// What one received frame did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Received {
    /// A SYNC (the tick in lockstep).
    pub(crate) sync: bool,
    /// The drive's command changed: latch [`CanOpen::command`].
    pub(crate) command: bool,
    /// The drive left operational while enabled: the watchdog policy applies.
    pub(crate) lost_master: bool,
    /// Counted and not applied (or answered with an SDO abort).
    pub(crate) reject: Option<Reject>,
}

/// The drive's command, as the latch takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DriveCommand {
    /// Torque, N m.
    pub(crate) torque_nm: f64,
    /// Operation enabled.
    pub(crate) enable: bool,
    /// The brake released (operation enabled).
    pub(crate) brake_release: bool,
    /// A quick stop: the plant's emergency stop.
    pub(crate) emergency_stop: bool,
}

/// Counters of the profile (the final statistics show them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CanOpenCounters {
    /// SDO requests answered with an abort.
    pub sdo_aborts: u64,
    /// RPDOs of the wrong length (EMCY 0x8210).
    pub rpdo_bad_length: u64,
    /// PDOs received outside NMT operational.
    pub pdo_not_operational: u64,
    /// Controlwords CiA 402 has no transition for (ignored).
    pub forbidden_transitions: u64,
    /// SYNCs received.
    pub syncs: u64,
    /// EMCY messages sent.
    pub emcy_sent: u64,
    /// Frames for node ids this plant does not present (ignored).
    pub foreign: u64,
    /// Frames that did not fit a node's outbox (lost).
    pub outbox_overflow: u64,
}

const DRIVE: usize = 0;

/// Controlword bit 14 (manufacturer-specific in CiA 402): keep the safety brake applied while
/// operation is enabled, so the drive holds its torque against the brake before a trip and
/// while the brake engages after it (the DBC's `DriveEnable` without `BrakeRelease`).
pub(crate) const BRAKE_HOLD: u16 = 1 << 14;

/// The drive's state for the live view (see [`CanOpen::drive_live`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct DriveLive {
    /// CiA 402 state: index in [`super::cia402::DriveState::ALL`].
    pub(crate) state: usize,
    /// NMT state: index in [`Nmt::ALL`].
    pub(crate) nmt: usize,
    /// Statusword 0x6041.
    pub(crate) statusword: u16,
    /// Error code 0x603F (0: none).
    pub(crate) error_code: u16,
}

/// The five nodes.
#[derive(Debug, Clone)]
pub struct CanOpen {
    nodes: Vec<Node>,
    settings: CanOpenSettings,
    counters: CanOpenCounters,
    /// A SYNC arrived since the last publish.
    synced: bool,
    /// The trouble of the last view (faults on its rising edge).
    last_trouble: Option<Trouble>,
}

impl CanOpen {
    /// Boot the nodes (boot-up messages queued).
    pub fn new(settings: CanOpenSettings) -> Self {
        let c = settings.constants();
        let nodes = Kind::ALL
            .iter()
            .zip(settings.node_ids)
            .map(|(k, id)| Node::new(*k, id, &c))
            .collect();
        Self {
            nodes,
            settings,
            counters: CanOpenCounters::default(),
            synced: false,
            last_trouble: None,
        }
    }

    /// Counters.
    pub fn counters(&self) -> CanOpenCounters {
        let mut c = self.counters;
        c.outbox_overflow = self.nodes.iter().map(|n| n.out.overflow).sum();
        c
    }

    /// The drive's CiA 402 state name and NMT state (logs, console, tests).
    pub fn drive_state(&self) -> (&'static str, &'static str) {
        let d = &self.nodes[DRIVE];
        (d.drive.state.name(), d.nmt.name())
    }

    /// The drive as the console shows it: its CiA 402 state (index in
    /// [`super::cia402::DriveState::ALL`]), NMT state (index in [`Nmt::ALL`]), statusword 0x6041 and
    /// error code 0x603F as last published.
    pub(crate) fn drive_live(&self) -> DriveLive {
        let d = &self.nodes[DRIVE];
        DriveLive {
            state: d.drive.state.index(),
            nmt: d.nmt.index(),
            statusword: d.od.get(0x6041, 0) as u16,
            error_code: d.error_code,
        }
    }

    /// Whether `f` is addressed to this plant (command authority applies to it): NMT,
    /// SYNC, the master's heartbeat, an SDO request or an RPDO of one of its nodes.
    pub(crate) fn addressed(&self, f: &Frame) -> bool {
        if f.extended || f.error {
            return false;
        }
        let id = f.id as u16;
        id == 0
            || id == self.sync_cob()
            || id == 0x700 + self.settings.master_node_id as u16
            || self
                .nodes
                .iter()
                .any(|n| id == 0x600 + n.id as u16 || n.rpdo_index(id).is_some())
    }

    fn sync_cob(&self) -> u16 {
        (self.nodes[DRIVE].od.get(0x1005, 0) & 0x7FF) as u16
    }

    /// One received frame (authority already judged).
    pub(crate) fn on_frame(&mut self, f: &Frame) -> Received {
        let mut r = Received::default();
        if f.error {
            r.reject = Some(Reject::ErrorFrame);
            return r;
        }
        if f.rtr {
            r.reject = Some(Reject::Remote);
            return r;
        }
        if f.extended {
            r.reject = Some(Reject::IdType);
            return r;
        }
        let id = f.id as u16;
        let data = f.payload();
        if id == 0 {
            if data.len() != 2 {
                r.reject = Some(Reject::Dlc);
                return r;
            }
            if !matches!(data[0], 0x01 | 0x02 | 0x80 | 0x81 | 0x82) {
                r.reject = Some(Reject::NotACommand);
                return r;
            }
            let mut any = false;
            for n in self.nodes.iter_mut() {
                if data[1] == 0 || data[1] == n.id {
                    any = true;
                    let fx = n.nmt_command(data[0]);
                    r.lost_master |= fx.left_operational;
                    r.command |= fx.command;
                }
            }
            if !any {
                self.counters.foreign += 1;
            }
            return r;
        }
        if id == self.sync_cob() {
            if data.len() > 1 {
                r.reject = Some(Reject::Dlc);
                return r;
            }
            self.counters.syncs += 1;
            self.synced = true;
            r.sync = true;
            for k in 0..self.nodes.len() {
                if self.nodes[k].nmt == Nmt::Operational {
                    let fx = self.nodes[k].sync();
                    self.tally(&fx, &mut r);
                }
            }
            return r;
        }
        if id == 0x700 + self.settings.master_node_id as u16 {
            if data.len() != 1 {
                r.reject = Some(Reject::Dlc);
                return r;
            }
            self.nodes[DRIVE].heartbeat_seen();
            return r;
        }
        for k in 0..self.nodes.len() {
            let n = &mut self.nodes[k];
            let fx = if id == 0x600 + n.id as u16 {
                if n.nmt == Nmt::Stopped {
                    r.reject = Some(Reject::NmtState);
                    return r;
                }
                let Ok(req) = <[u8; 8]>::try_from(data) else {
                    r.reject = Some(Reject::Dlc);
                    return r;
                };
                n.sdo_request(&req)
            } else if let Some(i) = n.rpdo_index(id) {
                n.rpdo(i, data)
            } else {
                continue;
            };
            self.tally(&fx, &mut r);
            return r;
        }
        self.counters.foreign += 1;
        r.reject = Some(Reject::UnknownId);
        r
    }

    fn tally(&mut self, fx: &Effect, r: &mut Received) {
        let c = &mut self.counters;
        r.command |= fx.command;
        if fx.forbidden {
            c.forbidden_transitions += 1;
            r.reject = Some(Reject::Transition);
        }
        if fx.aborted.is_some() {
            c.sdo_aborts += 1;
            r.reject = Some(Reject::SdoAbort);
        }
        if fx.not_operational {
            c.pdo_not_operational += 1;
            r.reject = Some(Reject::NmtState);
        }
        if fx.bad_length {
            c.rpdo_bad_length += 1;
            c.emcy_sent += 1;
            r.reject = Some(Reject::Dlc);
        }
        if fx.torque_range {
            r.reject = Some(Reject::TorqueRange);
        }
    }

    /// The drive's command now. A quick stop is handed over once.
    pub(crate) fn command(&mut self) -> DriveCommand {
        let d = &mut self.nodes[DRIVE];
        let per_mille = d.od.get(0x6071, 0) as u16 as i16 as f64;
        let enable = d.drive.enabled();
        let estop = std::mem::take(&mut d.quick_stop);
        let hold_brake = d.drive.controlword & BRAKE_HOLD != 0;
        DriveCommand {
            torque_nm: per_mille * self.settings.rated_torque_nm / 1e3,
            enable,
            brake_release: enable && !hold_brake,
            emergency_stop: estop,
        }
    }

    /// Plant time advances: heartbeats due; true if the master's heartbeat was just lost
    /// (the drive faulted with EMCY 0x8130; the watchdog policy applies).
    pub(crate) fn advance(&mut self, now_us: u64) -> bool {
        let mut lost = false;
        for n in self.nodes.iter_mut() {
            if n.advance(now_us) {
                self.counters.emcy_sent += 1;
                lost = true;
            }
        }
        lost
    }

    /// Publish the plant's view: the process objects updated, a new trouble faults the
    /// drive (EMCY), the TPDOs of a SYNC received since the last publish and the event
    /// TPDOs due; then the drive's transient states settle.
    /// Returns the values sent at the limit of their object's type.
    pub(crate) fn publish(&mut self, v: &PlantView) -> u32 {
        let mut sat = 0u32;
        let mut sat32 = 0u32;
        let mut sat_i16 = |x: f64| sat_to(x, i16::MIN as f64, i16::MAX as f64, &mut sat) as i16;
        let rated = self.settings.rated_torque_nm;
        let cpr = self.settings.counts_per_rev as f64;
        for n in self.nodes.iter_mut() {
            n.now_us = v.now_us;
            n.fault_clearable = v.fault_clearable;
            let a = n.live.a;
            let mut set = |slot: usize, raw: u32| n.od.set(a[slot] as usize, raw);
            match n.kind {
                Kind::Drive => {
                    set(1, sat_i16(v.torque_nm / rated * 1e3) as u16 as u32);
                    set(2, v.drum_count as u32);
                    let counts_s = v.drum_speed_rad_s * cpr / std::f64::consts::TAU;
                    set(3, sat_i32(counts_s, &mut sat32) as u32);
                }
                Kind::ShaftEncoder(c) => {
                    let step_nm = n.od.get(0x6005, 1).max(1) as f64;
                    let c = c as usize;
                    let steps = sat_i32(v.cabin_depth_m[c] * 1e9 / step_nm, &mut sat32);
                    n.od.set(a[0] as usize, steps as u32);
                    n.od.set(
                        a[1] as usize,
                        sat_i16(v.cabin_speed_m_s[c] * 1e3) as u16 as u32,
                    );
                }
                Kind::DrumEncoder => {
                    set(0, v.drum_count as u32);
                    set(1, sat_i16(v.drum_speed_rad_s * 1e3) as u16 as u32);
                }
                Kind::LoadCells => {
                    for (k, t) in [
                        v.tension_n[0][0],
                        v.tension_n[0][1],
                        v.tension_n[1][0],
                        v.tension_n[1][1],
                    ]
                    .into_iter()
                    .enumerate()
                    {
                        set(k, (t as f32).to_bits());
                    }
                    for (j, &at) in n.live.cells.iter().enumerate() {
                        if at != u16::MAX {
                            let (i, q) = (j / 4, j % 4);
                            let t = v.rope_tension_n[q / 2][i][q % 2];
                            n.od.set(at as usize, (t as f32).to_bits());
                        }
                    }
                }
            }
        }
        if v.trouble.is_some() && self.last_trouble.is_none() {
            let d = &mut self.nodes[DRIVE];
            if let Some(t) = v.trouble {
                if d.drive.fault() {
                    d.error_code = t.code();
                    let info = match t {
                        Trouble::Supervision(f) => f,
                        _ => 0,
                    };
                    d.emcy(t.code(), info);
                    self.counters.emcy_sent += 1;
                }
            }
        }
        self.last_trouble = v.trouble;
        let d = &mut self.nodes[DRIVE];
        d.set_statusword();
        let code_at = d.live.a[4] as usize;
        d.od.set(code_at, d.error_code as u32);
        let synced = std::mem::take(&mut self.synced);
        for n in self.nodes.iter_mut().rev() {
            if synced {
                n.tpdos_on_sync();
            }
            n.tpdos_on_timer();
        }
        let d = &mut self.nodes[DRIVE];
        d.drive.settle();
        sat + sat32
    }

    /// One bus-side step as the loop does it, for tests and fuzzing: `f` received (authority
    /// granted), plant time advanced to `now_us`, a view of a plant at rest published, and
    /// the frames the nodes queued moved into `out`. Returns how many; whether the frame was
    /// a SYNC, a changed command or refused, as the loop would count it.
    pub fn feed(&mut self, f: &Frame, now_us: u64, out: &mut [Frame]) -> (usize, bool, bool, bool) {
        let r = self.on_frame(f);
        if r.command {
            let _ = self.command();
        }
        self.advance(now_us);
        let view = PlantView {
            now_us,
            drum_count: 0,
            drum_speed_rad_s: 0.0,
            torque_nm: 0.0,
            cabin_depth_m: [930.0, 30.0],
            cabin_speed_m_s: [0.0; 2],
            tension_n: [[4.0e5, 3.9e5], [2.5e5, 2.4e5]],
            rope_tension_n: [[[0.0; 2]; crate::plant::MAX_ROPES]; 2],
            trouble: None,
            fault_clearable: true,
        };
        self.publish(&view);
        (
            self.drain(out, now_us),
            r.sync,
            r.command,
            r.reject.is_some(),
        )
    }

    /// Every node's heartbeat now (the lockstep presence beacon before the first SYNC).
    pub(crate) fn heartbeats_now(&mut self) {
        for n in self.nodes.iter_mut() {
            n.heartbeat_now();
        }
    }

    /// Move the queued frames into `out` (sensor nodes first, the drive last); returns how
    /// many. Frames that do not fit stay queued.
    pub(crate) fn drain(&mut self, out: &mut [Frame], t_us: u64) -> usize {
        let mut k = 0;
        for n in self.nodes.iter_mut().rev() {
            let q = &mut n.out;
            let take = q.n.min(out.len() - k);
            for i in 0..take {
                let (cob, b, len) = q.frames[i];
                out[k] = Frame::new(cob as u32, false, &b[..len as usize], t_us);
                k += 1;
            }
            q.frames.copy_within(take..q.n, 0);
            q.n -= take;
        }
        k
    }
}

/// `x` rounded into [lo, hi]; a value outside (or not finite) is counted in `sat`.
fn sat_to(x: f64, lo: f64, hi: f64, sat: &mut u32) -> f64 {
    let r = x.round();
    if r.is_finite() && r >= lo && r <= hi {
        r
    } else {
        *sat += 1;
        if r.is_finite() {
            r.clamp(lo, hi)
        } else {
            0.0
        }
    }
}

fn sat_i32(x: f64, sat: &mut u32) -> i32 {
    sat_to(x, i32::MIN as f64, i32::MAX as f64, sat) as i32
}
