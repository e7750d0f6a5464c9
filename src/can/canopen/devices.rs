//! The object tables of the plant's CANopen devices, declared once: the SDO server serves
//! them, the PDOs map them and [`super::eds`] writes the EDS files from them. Units are in
//! the parameter names where CiA leaves them to the device.

use super::od::{sub, Access, DataType as T, Dictionary, ObjectKind, Sub};

/// Which device a node is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The hoist drive (CiA 402, cyclic synchronous torque).
    Drive,
    /// A linear absolute shaft encoder on a cabin (CiA 406), 0 = cabin 1.
    ShaftEncoder(u8),
    /// The drum's multi-turn rotary encoder (CiA 406).
    DrumEncoder,
    /// The rope load cells (CiA 404 analogue inputs), four channels.
    LoadCells,
}

impl Kind {
    /// Every device kind the plant presents, in node order.
    pub const ALL: [Kind; 5] = [
        Kind::Drive,
        Kind::ShaftEncoder(0),
        Kind::ShaftEncoder(1),
        Kind::DrumEncoder,
        Kind::LoadCells,
    ];
    /// File stem of its EDS and name in logs.
    pub fn stem(self) -> &'static str {
        match self {
            Kind::Drive => "hoist-drive",
            Kind::ShaftEncoder(0) => "shaft-encoder-cabin1",
            Kind::ShaftEncoder(_) => "shaft-encoder-cabin2",
            Kind::DrumEncoder => "drum-encoder",
            Kind::LoadCells => "rope-load-cells",
        }
    }
    /// Device name 0x1008.
    pub(crate) fn device_name(self) -> &'static str {
        match self {
            Kind::Drive => "hoistsim hoist drive (CiA 402)",
            Kind::ShaftEncoder(0) => "hoistsim shaft encoder cabin 1 (CiA 406)",
            Kind::ShaftEncoder(_) => "hoistsim shaft encoder cabin 2 (CiA 406)",
            Kind::DrumEncoder => "hoistsim drum encoder (CiA 406)",
            Kind::LoadCells => "hoistsim rope load cells (CiA 404)",
        }
    }
    /// Device type 0x1000: the profile number in the low word, the device's kind in the
    /// high word (402: servo drive; 406: multi-turn absolute rotary 2, absolute linear 7;
    /// 404: analogue input 0x0002).
    pub(crate) fn device_type(self) -> u32 {
        match self {
            Kind::Drive => 0x0002_0192,
            Kind::ShaftEncoder(_) => 0x0007_0196,
            Kind::DrumEncoder => 0x0002_0196,
            Kind::LoadCells => 0x0002_0194,
        }
    }
    /// Product code 0x1018:2.
    pub(crate) fn product_code(self) -> u32 {
        match self {
            Kind::Drive => 0x402,
            Kind::ShaftEncoder(_) => 0x4061,
            Kind::DrumEncoder => 0x4062,
            Kind::LoadCells => 0x404,
        }
    }
}

/// Constants a device table takes from the shaft's config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DeviceConstants {
    /// Motor rated torque, mN m (0x6076).
    pub(crate) rated_torque_mnm: u32,
    /// Default max torque, per mille of rated (0x6072).
    pub(crate) max_torque_per_mille: u16,
    /// Drum encoder counts per revolution (0x6001 / 0x6501).
    pub(crate) counts_per_rev: u32,
    /// The node id heartbeat consumer 0x1016:1 watches (the master).
    pub(crate) master_node_id: u8,
    /// Heartbeat producer time 0x1017 default, ms.
    pub(crate) heartbeat_ms: u16,
    /// Heartbeat consumer time default, ms (0 = off until the master configures it).
    pub(crate) consumer_ms: u16,
    /// Head ropes per side: a set (more than one) adds four channels per rope to the load
    /// cells (`0x6130:5..`).
    pub(crate) ropes: u8,
}

/// Names of a set's per-rope load-cell channels `0x6130:5..`, rope-major.
const ROPE_CELLS: [&str; 4 * crate::plant::MAX_ROPES] = [
    "Rope 1 branch 1 at the wheel (N)",
    "Rope 1 branch 1 at cabin 1 (N)",
    "Rope 1 branch 2 at the wheel (N)",
    "Rope 1 branch 2 at cabin 2 (N)",
    "Rope 2 branch 1 at the wheel (N)",
    "Rope 2 branch 1 at cabin 1 (N)",
    "Rope 2 branch 2 at the wheel (N)",
    "Rope 2 branch 2 at cabin 2 (N)",
    "Rope 3 branch 1 at the wheel (N)",
    "Rope 3 branch 1 at cabin 1 (N)",
    "Rope 3 branch 2 at the wheel (N)",
    "Rope 3 branch 2 at cabin 2 (N)",
    "Rope 4 branch 1 at the wheel (N)",
    "Rope 4 branch 1 at cabin 1 (N)",
    "Rope 4 branch 2 at the wheel (N)",
    "Rope 4 branch 2 at cabin 2 (N)",
    "Rope 5 branch 1 at the wheel (N)",
    "Rope 5 branch 1 at cabin 1 (N)",
    "Rope 5 branch 2 at the wheel (N)",
    "Rope 5 branch 2 at cabin 2 (N)",
    "Rope 6 branch 1 at the wheel (N)",
    "Rope 6 branch 1 at cabin 1 (N)",
    "Rope 6 branch 2 at the wheel (N)",
    "Rope 6 branch 2 at cabin 2 (N)",
    "Rope 7 branch 1 at the wheel (N)",
    "Rope 7 branch 1 at cabin 1 (N)",
    "Rope 7 branch 2 at the wheel (N)",
    "Rope 7 branch 2 at cabin 2 (N)",
    "Rope 8 branch 1 at the wheel (N)",
    "Rope 8 branch 1 at cabin 1 (N)",
    "Rope 8 branch 2 at the wheel (N)",
    "Rope 8 branch 2 at cabin 2 (N)",
];

/// Names of their physical-unit entries `0x6131:5..`.
const ROPE_UNITS: [&str; 4 * crate::plant::MAX_ROPES] = [
    "Unit 5", "Unit 6", "Unit 7", "Unit 8", "Unit 9", "Unit 10", "Unit 11", "Unit 12", "Unit 13",
    "Unit 14", "Unit 15", "Unit 16", "Unit 17", "Unit 18", "Unit 19", "Unit 20", "Unit 21",
    "Unit 22", "Unit 23", "Unit 24", "Unit 25", "Unit 26", "Unit 27", "Unit 28", "Unit 29",
    "Unit 30", "Unit 31", "Unit 32", "Unit 33", "Unit 34", "Unit 35", "Unit 36",
];

/// CiA 303-2 physical unit "newton" (0x21) in the unit byte of 0x6131.
pub(crate) const UNIT_NEWTON: u32 = 0x0021_0000;

/// Software version 0x100A.
const SOFTWARE: &str = concat!("hoistsim ", env!("CARGO_PKG_VERSION"));

/// A mapping entry `index:sub:bits` as 0x1600/0x1A00 sub-entries hold it.
pub(crate) const fn map(index: u16, sub: u8, bits: u8) -> u32 {
    (index as u32) << 16 | (sub as u32) << 8 | bits as u32
}

const DRIVE_RPDO1: &[u32] = &[map(0x6040, 0, 16), map(0x6071, 0, 16)];
const DRIVE_TPDO1: &[u32] = &[map(0x6041, 0, 16), map(0x6077, 0, 16), map(0x6064, 0, 32)];
const DRIVE_TPDO2: &[u32] = &[map(0x606C, 0, 32), map(0x603F, 0, 16), map(0x6061, 0, 8)];
const ENCODER_TPDO1: &[u32] = &[map(0x6004, 0, 32), map(0x6030, 1, 16)];
const CELLS_TPDO1: &[u32] = &[map(0x6130, 1, 32), map(0x6130, 2, 32)];
const CELLS_TPDO2: &[u32] = &[map(0x6130, 3, 32), map(0x6130, 4, 32)];

/// The default PDOs of a kind: (RPDO mappings, TPDO mappings), at most [`PDOS`] each; an
/// empty mapping is a PDO that starts invalid.
pub(crate) fn default_pdos(kind: Kind) -> (&'static [&'static [u32]], &'static [&'static [u32]]) {
    match kind {
        Kind::Drive => (&[DRIVE_RPDO1, &[]], &[DRIVE_TPDO1, DRIVE_TPDO2]),
        Kind::ShaftEncoder(_) | Kind::DrumEncoder => (&[], &[ENCODER_TPDO1, &[]]),
        Kind::LoadCells => (&[], &[CELLS_TPDO1, CELLS_TPDO2]),
    }
}

/// Number of RPDOs and TPDOs every node offers.
pub(crate) const PDOS: usize = 2;

/// The dictionary of one device at node `id`.
pub(crate) fn dictionary(kind: Kind, id: u8, c: &DeviceConstants) -> Dictionary {
    let mut d = Dictionary::new();
    let ro = |n, t, v| sub(0, n, t, Access::Ro, false, v);
    d.var(
        0x1000,
        sub(
            0,
            "Device type",
            T::U32,
            Access::Const,
            false,
            kind.device_type(),
        ),
    );
    d.var(0x1001, sub(0, "Error register", T::U8, Access::Ro, true, 0));
    d.var(
        0x1005,
        sub(0, "COB-ID SYNC", T::U32, Access::Rw, false, 0x80).range(1, 0x7FF),
    );
    d.text(0x1008, "Manufacturer device name", kind.device_name());
    d.text(0x1009, "Manufacturer hardware version", "virtual");
    d.text(0x100A, "Manufacturer software version", SOFTWARE);
    d.var(0x1014, ro("COB-ID EMCY", T::U32, 0x80 + id as u32));
    if kind == Kind::Drive {
        d.record(
            0x1016,
            "Consumer heartbeat time",
            ObjectKind::Array,
            &[sub(
                1,
                "Consumer heartbeat time 1 (node id << 16 | ms)",
                T::U32,
                Access::Rw,
                false,
                (c.master_node_id as u32) << 16 | c.consumer_ms as u32,
            )
            .range(0, 0x007F_FFFF)],
        );
    }
    d.var(
        0x1017,
        sub(
            0,
            "Producer heartbeat time (ms)",
            T::U16,
            Access::Rw,
            false,
            c.heartbeat_ms as u32,
        ),
    );
    d.record(
        0x1018,
        "Identity object",
        ObjectKind::Record,
        &[
            sub(1, "Vendor-ID", T::U32, Access::Ro, false, 0),
            sub(
                2,
                "Product code",
                T::U32,
                Access::Ro,
                false,
                kind.product_code(),
            ),
            sub(3, "Revision number", T::U32, Access::Ro, false, 0x0001_0000),
            sub(4, "Serial number", T::U32, Access::Ro, false, id as u32),
        ],
    );
    let (rpdos, tpdos) = default_pdos(kind);
    for i in 0..PDOS {
        if i < rpdos.len() {
            pdo_params(&mut d, false, i, id, rpdos[i]);
        }
    }
    for (i, m) in tpdos.iter().enumerate().take(PDOS) {
        pdo_params(&mut d, true, i, id, m);
    }
    match kind {
        Kind::Drive => drive(&mut d, c),
        Kind::ShaftEncoder(_) => {
            encoder_common(&mut d, "Speed value (mm/s)");
            d.record(
                0x6005,
                "Linear encoder measuring step settings",
                ObjectKind::Record,
                &[sub(
                    1,
                    "Position step setting (nm)",
                    T::U32,
                    Access::Rw,
                    false,
                    1000,
                )
                .range(1000, 1_000_000)],
            );
        }
        Kind::DrumEncoder => {
            d.var(
                0x6001,
                ro("Measuring units per revolution", T::U32, c.counts_per_rev),
            );
            d.var(
                0x6002,
                ro("Total measuring range in measuring units", T::U32, 0),
            );
            encoder_common(&mut d, "Speed value (mrad/s)");
            d.var(
                0x6501,
                ro("Single-turn resolution (counts)", T::U32, c.counts_per_rev),
            );
            d.var(
                0x6502,
                ro("Number of distinguishable revolutions", T::U16, 0),
            );
        }
        Kind::LoadCells => {
            let ch = |s, n| sub(s, n, T::Real32, Access::Ro, true, 0);
            let u = |s, n| sub(s, n, T::U32, Access::Const, false, UNIT_NEWTON);
            // One rope per side: four channels, the branches ("rope 1" and "rope 2" of the
            // paper's two-branch hoist). A set: the branches' sums, then each rope's cells.
            let set = c.ropes > 1;
            let branch = if set {
                [
                    "Branch 1 at the wheel, all ropes (N)",
                    "Branch 1 at cabin 1, all ropes (N)",
                    "Branch 2 at the wheel, all ropes (N)",
                    "Branch 2 at cabin 2, all ropes (N)",
                ]
            } else {
                [
                    "Rope 1 at the wheel (N)",
                    "Rope 1 at the cabin (N)",
                    "Rope 2 at the wheel (N)",
                    "Rope 2 at the cabin (N)",
                ]
            };
            let k = if set {
                4 * (c.ropes as usize).min(crate::plant::MAX_ROPES)
            } else {
                0
            };
            let mut cells = [ch(1, branch[0]); 4 + 4 * crate::plant::MAX_ROPES];
            let mut units = [u(1, "Unit 1"); 4 + 4 * crate::plant::MAX_ROPES];
            for (j, name) in branch.iter().enumerate() {
                cells[j] = ch(1 + j as u8, name);
            }
            for (j, name) in ["Unit 1", "Unit 2", "Unit 3", "Unit 4"].iter().enumerate() {
                units[j] = u(1 + j as u8, name);
            }
            for j in 0..k {
                cells[4 + j] = ch(5 + j as u8, ROPE_CELLS[j]);
                units[4 + j] = u(5 + j as u8, ROPE_UNITS[j]);
            }
            d.record(
                0x6130,
                "AI input PV (N)",
                ObjectKind::Array,
                &cells[..4 + k],
            );
            d.record(
                0x6131,
                "AI physical unit PV",
                ObjectKind::Array,
                &units[..4 + k],
            );
        }
    }
    d.finish()
}

fn encoder_common(d: &mut Dictionary, speed: &'static str) {
    d.var(
        0x6000,
        sub(0, "Operating parameters", T::U16, Access::Rw, false, 0).range(0, 0),
    );
    d.var(
        0x6004,
        sub(0, "Position value (steps)", T::I32, Access::Ro, true, 0),
    );
    d.record(
        0x6030,
        "Speed value",
        ObjectKind::Array,
        &[sub(1, speed, T::I16, Access::Ro, true, 0)],
    );
}

fn drive(d: &mut Dictionary, c: &DeviceConstants) {
    let rw = |n, t, v| sub(0, n, t, Access::Rw, true, v);
    let ro = |n, t, v| sub(0, n, t, Access::Ro, true, v);
    d.var(0x603F, ro("Error code", T::U16, 0));
    d.var(0x6040, rw("Controlword", T::U16, 0));
    d.var(0x6041, ro("Statusword", T::U16, 0x0240));
    d.var(
        0x605A,
        sub(0, "Quick stop option code", T::I16, Access::Rw, false, 2).range(0, 2),
    );
    d.var(0x6060, rw("Modes of operation", T::I8, 10).range(10, 10));
    d.var(0x6061, ro("Modes of operation display", T::I8, 10));
    d.var(0x6064, ro("Position actual value (counts)", T::I32, 0));
    d.var(0x606C, ro("Velocity actual value (counts/s)", T::I32, 0));
    d.var(0x6071, rw("Target torque (per mille of rated)", T::I16, 0));
    d.var(
        0x6072,
        rw(
            "Max torque (per mille of rated)",
            T::U16,
            c.max_torque_per_mille as u32,
        ),
    );
    d.var(
        0x6076,
        sub(
            0,
            "Motor rated torque (mNm)",
            T::U32,
            Access::Ro,
            false,
            c.rated_torque_mnm,
        ),
    );
    d.var(
        0x6077,
        ro("Torque actual value (per mille of rated)", T::I16, 0),
    );
    d.var(
        0x6502,
        sub(
            0,
            "Supported drive modes",
            T::U32,
            Access::Const,
            false,
            1 << 9,
        ),
    );
}

/// Communication and mapping parameters of PDO `i` (RPDO: 0x1400/0x1600, TPDO:
/// 0x1800/0x1A00) with its default mapping; a PDO without a default mapping starts invalid
/// (COB-ID bit 31).
fn pdo_params(d: &mut Dictionary, tx: bool, i: usize, id: u8, mapping: &[u32]) {
    let base = if tx { 0x180 } else { 0x200 } + 0x100 * i as u32 + id as u32;
    let cob = if mapping.is_empty() {
        base | 0x8000_0000
    } else {
        base
    };
    let comm = if tx { 0x1800 } else { 0x1400 } + i as u16;
    let typ = sub(
        2,
        "Transmission type",
        T::U8,
        Access::Rw,
        false,
        if tx { 1 } else { 255 },
    );
    let cob_id = sub(1, "COB-ID used by PDO", T::U32, Access::Rw, false, cob);
    if tx {
        d.record(
            comm,
            "TPDO communication parameter",
            ObjectKind::Record,
            &[
                cob_id,
                typ,
                sub(3, "Inhibit time (100 us)", T::U16, Access::Rw, false, 0),
                sub(5, "Event timer (ms)", T::U16, Access::Rw, false, 0),
            ],
        );
    } else {
        d.record(
            comm,
            "RPDO communication parameter",
            ObjectKind::Record,
            &[cob_id, typ],
        );
    }
    let mut subs: [Sub; 9] = [sub(0, "", T::U32, Access::Rw, false, 0); 9];
    subs[0] = sub(
        0,
        "Number of mapped objects",
        T::U8,
        Access::Rw,
        false,
        mapping.len() as u32,
    )
    .range(0, 8);
    const NAMES: [&str; 8] = [
        "Mapped object 1",
        "Mapped object 2",
        "Mapped object 3",
        "Mapped object 4",
        "Mapped object 5",
        "Mapped object 6",
        "Mapped object 7",
        "Mapped object 8",
    ];
    for (k, s) in subs.iter_mut().enumerate().skip(1) {
        *s = sub(
            k as u8,
            NAMES[k - 1],
            T::U32,
            Access::Rw,
            false,
            mapping.get(k - 1).copied().unwrap_or(0),
        );
    }
    let m = if tx { 0x1A00 } else { 0x1600 } + i as u16;
    let name = if tx {
        "TPDO mapping parameter"
    } else {
        "RPDO mapping parameter"
    };
    d.record(m, name, ObjectKind::Record, &subs);
}
