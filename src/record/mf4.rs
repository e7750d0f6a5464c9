//! ASAM MDF 4.1 writer for `hoistsim export RECORDING_OR_TRACE --mf4 FILE`: data groups of
//! one channel group each (sorted), a time master channel first and every other channel an
//! IEEE 754 double with its unit. The trace's units come from its column names' suffixes
//! (`_m` m, `_n` N, `_m_s2` m/s^2, ...) by [`unit_of`]; the CAN groups' from the DBC (see
//! `app::export`). Little-endian, written in one pass; what asammdf, CANape and other MDF
//! readers open.
//!
//! Block layout (MDF 4.1): the 64-byte identification block, then HD, FH with its MD comment,
//! and per group DG, CG, one CN per channel with its TX name, unit and comment, and the DT
//! block with the records.

use std::io::{self, Write};

/// The unit of a trace column, from its name's suffix ([`super::trace::unit_of`]); "" for a
/// count or a flag.
pub(crate) fn unit_of(column: &str) -> &'static str {
    super::trace::unit_of(column).map_or("", |(text, _)| text)
}

/// The channels of a trace's columns (the first, `t_s`, is the master), units from the names.
pub(crate) fn trace_channels<'a>(columns: &[&'a str]) -> Vec<Channel<'a>> {
    columns
        .iter()
        .map(|c| Channel {
            name: c,
            unit: unit_of(c),
            comment: "",
            choices: &[],
        })
        .collect()
}

/// Blocks are laid out in a buffer; links are absolute file offsets.
struct Blocks {
    buf: Vec<u8>,
}

impl Blocks {
    fn at(&self) -> u64 {
        self.buf.len() as u64
    }
    fn pad8(&mut self) {
        while !self.buf.len().is_multiple_of(8) {
            self.buf.push(0);
        }
    }
    /// A block: header, links, data (padded to 8 bytes); returns its offset.
    fn block(&mut self, id: &[u8; 4], links: &[u64], data: &[u8]) -> u64 {
        self.pad8();
        let at = self.at();
        let len = 24 + 8 * links.len() + data.len();
        let len = len.div_ceil(8) * 8;
        self.buf.extend_from_slice(b"##");
        self.buf.extend_from_slice(&id[2..]);
        self.buf.extend_from_slice(&[0; 4]);
        self.buf.extend_from_slice(&(len as u64).to_le_bytes());
        self.buf
            .extend_from_slice(&(links.len() as u64).to_le_bytes());
        for l in links {
            self.buf.extend_from_slice(&l.to_le_bytes());
        }
        self.buf.extend_from_slice(data);
        self.pad8();
        at
    }
    /// A text block (TX or MD), zero-terminated.
    fn text(&mut self, id: &[u8; 4], s: &str) -> u64 {
        let mut d = s.as_bytes().to_vec();
        d.push(0);
        self.block(id, &[], &d)
    }
    /// Overwrite the link `index` of the block at `block` (patched once the target exists).
    fn patch(&mut self, block: u64, index: usize, target: u64) {
        let p = block as usize + 24 + 8 * index;
        self.buf[p..p + 8].copy_from_slice(&target.to_le_bytes());
    }
}

/// One channel of a [`Group`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Channel<'a> {
    /// Name.
    pub(crate) name: &'a str,
    /// Unit ("" for none).
    pub(crate) unit: &'a str,
    /// Comment ("" for none).
    pub(crate) comment: &'a str,
    /// Value table (value, text): written as a value-to-text conversion, so a reader shows
    /// the text (a DBC `VAL_`); empty for none. The stored values stay the numbers.
    pub(crate) choices: &'a [(i64, &'a str)],
}

/// One data group with one channel group: channel 0 is the master (time, s); every row holds
/// one f64 per channel (a missing value is written as NaN).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Group<'a> {
    /// The channel group's acquisition name.
    pub(crate) name: &'a str,
    /// Channels, the master first.
    pub(crate) channels: &'a [Channel<'a>],
    /// Records.
    pub(crate) rows: &'a [Vec<f64>],
}

/// One raw CAN frame of a bus-logging group (see [`write()`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BusFrame {
    /// Time since the measurement's start, s.
    pub(crate) t_s: f64,
    /// Identifier (11 or 29 bits).
    pub(crate) id: u32,
    /// 29-bit identifier.
    pub(crate) extended: bool,
    /// A remote frame (no data; `len` is its DLC).
    pub(crate) rtr: bool,
    /// Payload length, bytes (0..=8).
    pub(crate) len: u8,
    /// Payload (the first `len` bytes).
    pub(crate) data: [u8; 8],
}

/// MDF 4.1 data types used here.
const UINT_LE: u8 = 0;
const REAL_LE: u8 = 4;
const BYTE_ARRAY: u8 = 10;
/// Channel flag: the channel is part of a bus event (ASAM MDF bus logging).
const CN_BUS_EVENT: u32 = 0x400;
/// Channel-group flags: bus event, plain bus event.
const CG_BUS_EVENT: u16 = 0x2 | 0x4;
/// Source information: source type bus, bus type CAN.
const SOURCE_BUS: u8 = 2;
const BUS_CAN: u8 = 2;

/// A channel as laid out in a record.
struct Cn<'a> {
    name: &'a str,
    unit: &'a str,
    comment: &'a str,
    choices: &'a [(i64, &'a str)],
    master: bool,
    dtype: u8,
    byte_offset: u32,
    bits: u32,
    flags: u32,
    /// Members of a structure channel (the bus event's fields), by composition.
    children: Vec<Cn<'a>>,
}

impl<'a> Cn<'a> {
    fn member(name: &'a str, dtype: u8, byte_offset: u32, bytes: u32) -> Self {
        Cn {
            name,
            unit: "",
            comment: "",
            choices: &[],
            master: false,
            dtype,
            byte_offset,
            bits: 8 * bytes,
            flags: CN_BUS_EVENT,
            children: Vec::new(),
        }
    }
}

/// A channel group as written: its channels, records and whether it logs a bus.
struct Layout<'a> {
    name: &'a str,
    bus: bool,
    channels: Vec<Cn<'a>>,
    record_bytes: usize,
    cycles: u64,
    data: Vec<u8>,
}

/// A [`Group`] of f64 channels as a layout.
fn values_layout<'a>(g: &Group<'a>) -> Layout<'a> {
    let channels = g
        .channels
        .iter()
        .enumerate()
        .map(|(i, ch)| Cn {
            name: ch.name,
            unit: ch.unit,
            comment: ch.comment,
            choices: ch.choices,
            master: i == 0,
            dtype: REAL_LE,
            byte_offset: (8 * i) as u32,
            bits: 64,
            flags: 0,
            children: Vec::new(),
        })
        .collect();
    let rec_bytes = 8 * g.channels.len();
    let mut data = Vec::with_capacity(g.rows.len() * rec_bytes);
    for r in g.rows {
        for c in 0..g.channels.len() {
            data.extend_from_slice(&r.get(c).copied().unwrap_or(f64::NAN).to_le_bytes());
        }
    }
    Layout {
        name: g.name,
        bus: false,
        channels,
        record_bytes: rec_bytes,
        cycles: g.rows.len() as u64,
        data,
    }
}

/// Bus channel number written for every frame (one bus per recording).
const BUS_CHANNEL: u8 = 1;

/// The ASAM MDF bus-logging group of `frames` (all data frames, or all remote frames): the
/// time master, then the `CAN_DataFrame` (`CAN_RemoteFrame`) structure with its members
/// BusChannel, ID, IDE, DLC, DataLength, DataBytes (data frames only) and Dir, as python-can's
/// `MF4Writer` and Vector's loggers lay it out (classic CAN: 8 data bytes). Dir is 0 (Rx): the
/// log is what a bus logger saw.
fn bus_layout<'a>(frames: &[&BusFrame], remote: bool) -> Layout<'a> {
    let (parent, names): (&'a str, [&'a str; 7]) = if remote {
        (
            "CAN_RemoteFrame",
            [
                "CAN_RemoteFrame.BusChannel",
                "CAN_RemoteFrame.ID",
                "CAN_RemoteFrame.IDE",
                "CAN_RemoteFrame.DLC",
                "CAN_RemoteFrame.DataLength",
                "",
                "CAN_RemoteFrame.Dir",
            ],
        )
    } else {
        (
            "CAN_DataFrame",
            [
                "CAN_DataFrame.BusChannel",
                "CAN_DataFrame.ID",
                "CAN_DataFrame.IDE",
                "CAN_DataFrame.DLC",
                "CAN_DataFrame.DataLength",
                "CAN_DataFrame.DataBytes",
                "CAN_DataFrame.Dir",
            ],
        )
    };
    let mut children = vec![
        Cn::member(names[0], UINT_LE, 8, 1),
        Cn::member(names[1], UINT_LE, 9, 4),
        Cn::member(names[2], UINT_LE, 13, 1),
        Cn::member(names[3], UINT_LE, 14, 1),
        Cn::member(names[4], UINT_LE, 15, 1),
    ];
    let mut next = 16;
    if !remote {
        children.push(Cn::member(names[5], BYTE_ARRAY, next, 8));
        next += 8;
    }
    children.push(Cn::member(names[6], UINT_LE, next, 1));
    let record_bytes = next as usize + 1;
    let structure = Cn {
        name: parent,
        unit: "",
        comment: "",
        choices: &[],
        master: false,
        dtype: BYTE_ARRAY,
        byte_offset: 8,
        bits: 8 * (record_bytes as u32 - 8),
        flags: CN_BUS_EVENT,
        children,
    };
    let time = Cn {
        name: "t",
        unit: "s",
        comment: "frame time since the measurement's start",
        choices: &[],
        master: true,
        dtype: REAL_LE,
        byte_offset: 0,
        bits: 64,
        flags: 0,
        children: Vec::new(),
    };
    let mut data = Vec::with_capacity(frames.len() * record_bytes);
    for f in frames {
        data.extend_from_slice(&f.t_s.to_le_bytes());
        data.push(BUS_CHANNEL);
        data.extend_from_slice(&f.id.to_le_bytes());
        data.push(u8::from(f.extended));
        data.push(f.len);
        data.push(if remote { 0 } else { f.len });
        if !remote {
            data.extend_from_slice(&f.data);
        }
        data.push(0); // Dir: Rx
    }
    Layout {
        name: "CAN",
        bus: true,
        channels: vec![time, structure],
        record_bytes,
        cycles: frames.len() as u64,
        data,
    }
}

/// Write `groups` as MDF 4.1 to `w`, one data group each, in order, then (when `bus` holds
/// any) the raw frames as ASAM MDF bus-logging groups (data frames, then remote frames, if
/// any). `start_ns`: the measurement's start, ns since 1970 (UTC); every time channel counts
/// from it.
pub(crate) fn write(
    w: &mut impl Write,
    groups: &[Group],
    bus: &[BusFrame],
    start_ns: u64,
    tool_version: &str,
) -> io::Result<()> {
    if groups.is_empty() || groups.iter().any(|g| g.channels.is_empty()) {
        return Err(io::Error::other(
            "an MDF file needs a group, and every group its master channel",
        ));
    }
    let mut layouts: Vec<Layout> = groups.iter().map(values_layout).collect();
    let data: Vec<&BusFrame> = bus.iter().filter(|f| !f.rtr).collect();
    let remote: Vec<&BusFrame> = bus.iter().filter(|f| f.rtr).collect();
    if !data.is_empty() {
        layouts.push(bus_layout(&data, false));
    }
    if !remote.is_empty() {
        layouts.push(bus_layout(&remote, true));
    }
    write_layouts(w, &layouts, start_ns, tool_version)
}

/// A value-to-text conversion (CC type 7): the values, a TX per text, and an empty default.
fn value_to_text(b: &mut Blocks, choices: &[(i64, &str)]) -> u64 {
    let mut refs: Vec<u64> = choices.iter().map(|(_, t)| b.text(b"##TX", t)).collect();
    refs.push(0); // default: none (the number shows)
    let mut links = vec![0u64; 4]; // name, unit, comment, inverse
    links.extend(refs);
    let mut d = Vec::new();
    d.push(7); // value to text
    d.push(0); // precision
    d.extend_from_slice(&0u16.to_le_bytes()); // flags
    d.extend_from_slice(&((choices.len() + 1) as u16).to_le_bytes()); // ref count
    d.extend_from_slice(&(choices.len() as u16).to_le_bytes()); // value count
    d.extend_from_slice(&0f64.to_le_bytes()); // physical range (flags say unused)
    d.extend_from_slice(&0f64.to_le_bytes());
    for (v, _) in choices {
        d.extend_from_slice(&(*v as f64).to_le_bytes());
    }
    b.block(b"##CC", &links, &d)
}

/// Write the channel list `chans` (and their members), linked in order; returns the first.
fn write_channels(b: &mut Blocks, chans: &[Cn], source: u64) -> u64 {
    let mut first = 0;
    let mut prev: Option<u64> = None;
    for ch in chans {
        let composition = if ch.children.is_empty() {
            0
        } else {
            write_channels(b, &ch.children, 0)
        };
        let tx = b.text(b"##TX", ch.name);
        let tx_unit = if ch.unit.is_empty() {
            0
        } else {
            b.text(b"##TX", ch.unit)
        };
        let tx_comment = if ch.comment.is_empty() {
            0
        } else {
            b.text(b"##TX", ch.comment)
        };
        let cc = if ch.choices.is_empty() {
            0
        } else {
            value_to_text(b, ch.choices)
        };
        let mut d = Vec::new();
        d.push(if ch.master { 2 } else { 0 }); // type: master / fixed-length value
        d.push(if ch.master { 1 } else { 0 }); // sync: time
        d.push(ch.dtype);
        d.push(0); // bit offset
        d.extend_from_slice(&ch.byte_offset.to_le_bytes());
        d.extend_from_slice(&ch.bits.to_le_bytes());
        d.extend_from_slice(&ch.flags.to_le_bytes());
        d.extend_from_slice(&0u32.to_le_bytes()); // invalidation bit
        d.push(0); // precision
        d.push(0);
        d.extend_from_slice(&0u16.to_le_bytes()); // attachments
        for _ in 0..6 {
            d.extend_from_slice(&0f64.to_le_bytes()); // ranges and limits (flags say unused)
        }
        let si = if ch.master { 0 } else { source };
        let cn = b.block(
            b"##CN",
            &[0, composition, tx, si, cc, 0, tx_unit, tx_comment],
            &d,
        );
        match prev {
            None => first = cn,
            Some(p) => b.patch(p, 0, cn),
        }
        prev = Some(cn);
    }
    first
}

fn write_layouts(
    w: &mut impl Write,
    groups: &[Layout],
    start_ns: u64,
    tool_version: &str,
) -> io::Result<()> {
    let bytes: usize = groups.iter().map(|g| g.data.len()).sum();
    let mut b = Blocks {
        buf: Vec::with_capacity(4096 + bytes),
    };
    // Identification block (64 bytes, no block header).
    b.buf.extend_from_slice(b"MDF     ");
    b.buf.extend_from_slice(b"4.10    ");
    b.buf.extend_from_slice(b"hoistsim");
    b.buf.extend_from_slice(&[0; 4]);
    b.buf.extend_from_slice(&410u16.to_le_bytes());
    b.buf.extend_from_slice(&[0; 30]);
    b.buf.extend_from_slice(&[0; 4]); // unfinalised flags: none
    debug_assert_eq!(b.buf.len(), 64);
    // HD: links dg_first, fh_first, ch_first, at_first, ev_first, md_comment.
    let mut hd_data = Vec::new();
    hd_data.extend_from_slice(&start_ns.to_le_bytes());
    hd_data.extend_from_slice(&0i16.to_le_bytes()); // tz offset, min
    hd_data.extend_from_slice(&0i16.to_le_bytes()); // dst offset, min
    hd_data.push(0); // time flags: UTC
    hd_data.push(0); // time class: local PC
    hd_data.push(0); // flags
    hd_data.push(0);
    hd_data.extend_from_slice(&0f64.to_le_bytes());
    hd_data.extend_from_slice(&0f64.to_le_bytes());
    let hd = b.block(b"##HD", &[0; 6], &hd_data);
    // FH with its (required) MD comment naming the tool.
    let fh_md = b.text(
        b"##MD",
        &format!(
            "<FHcomment xmlns=\"http://www.asam.net/mdf/v4\"><TX>exported from a hoistsim recording</TX><tool_id>hoistsim</tool_id><tool_vendor>hoistsim</tool_vendor><tool_version>{tool_version}</tool_version></FHcomment>"
        ),
    );
    let mut fh_data = Vec::new();
    fh_data.extend_from_slice(&start_ns.to_le_bytes());
    fh_data.extend_from_slice(&[0; 8]);
    let fh = b.block(b"##FH", &[0, fh_md], &fh_data);
    b.patch(hd, 1, fh);
    let mut prev_dg: Option<u64> = None;
    for g in groups {
        // DG: links dg_next, cg_first, data, md_comment; rec id size 0.
        let dg = b.block(b"##DG", &[0; 4], &[0; 8]);
        match prev_dg {
            None => b.patch(hd, 0, dg),
            Some(p) => b.patch(p, 0, dg),
        }
        prev_dg = Some(dg);
        // The bus's source: SI links name, path, comment; data type, bus type, flags.
        let si = if g.bus {
            let name = b.text(b"##TX", "CAN");
            let mut d = vec![SOURCE_BUS, BUS_CAN, 0];
            d.extend_from_slice(&[0; 5]);
            b.block(b"##SI", &[name, 0, 0], &d)
        } else {
            0
        };
        // CG: links cg_next, cn_first, tx_acq_name, si_acq_source, sr_first, md_comment.
        let mut cg_data = Vec::new();
        cg_data.extend_from_slice(&0u64.to_le_bytes()); // record id
        cg_data.extend_from_slice(&g.cycles.to_le_bytes()); // cycle count
        cg_data.extend_from_slice(&(if g.bus { CG_BUS_EVENT } else { 0 }).to_le_bytes());
        cg_data.extend_from_slice(&(if g.bus { u16::from(b'.') } else { 0 }).to_le_bytes()); // path separator
        cg_data.extend_from_slice(&[0; 4]);
        cg_data.extend_from_slice(&(g.record_bytes as u32).to_le_bytes()); // data bytes
        cg_data.extend_from_slice(&0u32.to_le_bytes()); // invalidation bytes
        let cg_name = b.text(b"##TX", g.name);
        let cg = b.block(b"##CG", &[0, 0, cg_name, si, 0, 0], &cg_data);
        b.patch(dg, 1, cg);
        // CN: links cn_next, composition, tx_name, si_source, cc_conversion, data, md_unit,
        // md_comment.
        let first = write_channels(&mut b, &g.channels, si);
        b.patch(cg, 1, first);
        let dt = b.block(b"##DT", &[], &g.data);
        b.patch(dg, 2, dt);
    }
    w.write_all(&b.buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_come_from_the_longest_suffix() {
        assert_eq!(unit_of("cabin1_depth_m"), "m");
        assert_eq!(unit_of("cabin1_velocity_m_s"), "m/s");
        assert_eq!(unit_of("drum_accel_rad_s2"), "rad/s^2");
        assert_eq!(unit_of("tension1_drum_n"), "N");
        assert_eq!(unit_of("drive_torque_nm"), "N m");
        assert_eq!(unit_of("slipping"), "");
    }

    #[test]
    fn blocks_are_aligned_and_linked() {
        let mut out = Vec::new();
        let channels = trace_channels(&["t_s", "x_m"]);
        let rows = [vec![0.0, 1.0], vec![0.1, 2.0]];
        let g = Group {
            name: "trace",
            channels: &channels,
            rows: &rows,
        };
        write(&mut out, &[g], &[], 0, "0").unwrap();
        assert_eq!(&out[..8], b"MDF     ");
        assert_eq!(&out[64..68], b"##HD");
        assert_eq!(out.len() % 8, 0);
        // The HD's first link points at a DG block.
        let dg = u64::from_le_bytes(out[88..96].try_into().unwrap()) as usize;
        assert_eq!(&out[dg..dg + 4], b"##DG");
        assert!(write(&mut Vec::new(), &[], &[], 0, "0").is_err());
    }

    /// The link `i` of the block at `at`.
    fn link(out: &[u8], at: usize, i: usize) -> usize {
        let p = at + 24 + 8 * i;
        u64::from_le_bytes(out[p..p + 8].try_into().unwrap()) as usize
    }
    fn text_at(out: &[u8], at: usize) -> &str {
        let end = out[at + 24..].iter().position(|b| *b == 0).unwrap();
        std::str::from_utf8(&out[at + 24..at + 24 + end]).unwrap()
    }

    #[test]
    fn a_bus_log_is_a_can_bus_event_group_with_its_record_layout() {
        let channels = trace_channels(&["t_s"]);
        let rows = [vec![0.0]];
        let g = Group {
            name: "trace",
            channels: &channels,
            rows: &rows,
        };
        let f = BusFrame {
            t_s: 0.5,
            id: 0x123,
            extended: false,
            rtr: false,
            len: 3,
            data: [1, 2, 3, 0, 0, 0, 0, 0],
        };
        let mut out = Vec::new();
        write(&mut out, &[g], &[f], 0, "0").unwrap();
        let dg1 = link(&out, 64, 0);
        let dg2 = link(&out, dg1, 0);
        assert_eq!(&out[dg2..dg2 + 4], b"##DG");
        let cg = link(&out, dg2, 1);
        assert_eq!(&out[cg..cg + 4], b"##CG");
        // flags: bus event + plain bus event; 25-byte records; one cycle.
        let d = cg + 24 + 8 * 6;
        assert_eq!(
            u64::from_le_bytes(out[d + 8..d + 16].try_into().unwrap()),
            1
        );
        assert_eq!(
            u16::from_le_bytes(out[d + 16..d + 18].try_into().unwrap()),
            6
        );
        assert_eq!(
            u32::from_le_bytes(out[d + 24..d + 28].try_into().unwrap()),
            25
        );
        assert_eq!(text_at(&out, link(&out, cg, 2)), "CAN");
        let si = link(&out, cg, 3);
        assert_eq!(&out[si + 24 + 24..si + 24 + 26], &[SOURCE_BUS, BUS_CAN]);
        // the master, then the structure whose members are BusChannel .. Dir
        let time = link(&out, cg, 1);
        let frame = link(&out, time, 0);
        assert_eq!(text_at(&out, link(&out, frame, 2)), "CAN_DataFrame");
        let mut m = link(&out, frame, 1);
        let mut names = Vec::new();
        while m != 0 {
            names.push(text_at(&out, link(&out, m, 2)).to_string());
            m = link(&out, m, 0);
        }
        assert_eq!(
            names,
            [
                "BusChannel",
                "ID",
                "IDE",
                "DLC",
                "DataLength",
                "DataBytes",
                "Dir"
            ]
            .map(|n| format!("CAN_DataFrame.{n}"))
        );
        // the record: time, bus 1, id, IDE, DLC, length, data, Dir
        let dt = link(&out, dg2, 2);
        let rec = &out[dt + 24..dt + 24 + 25];
        assert_eq!(f64::from_le_bytes(rec[..8].try_into().unwrap()), 0.5);
        assert_eq!(
            &rec[8..],
            &[1, 0x23, 1, 0, 0, 0, 3, 3, 1, 2, 3, 0, 0, 0, 0, 0, 0]
        );
    }

    #[test]
    fn a_value_table_is_a_value_to_text_conversion() {
        let channels = [
            Channel {
                name: "t_s",
                unit: "s",
                comment: "",
                choices: &[],
            },
            Channel {
                name: "mode",
                unit: "",
                comment: "",
                choices: &[(0, "Init"), (3, "SafeState")],
            },
        ];
        let rows = [vec![0.0, 3.0]];
        let g = Group {
            name: "status",
            channels: &channels,
            rows: &rows,
        };
        let mut out = Vec::new();
        write(&mut out, &[g], &[], 0, "0").unwrap();
        let cg = link(&out, link(&out, 64, 0), 1);
        let mode = link(&out, link(&out, cg, 1), 0);
        let cc = link(&out, mode, 4);
        assert_eq!(&out[cc..cc + 4], b"##CC");
        assert_eq!(text_at(&out, link(&out, cc, 4)), "Init");
        assert_eq!(text_at(&out, link(&out, cc, 5)), "SafeState");
        assert_eq!(link(&out, cc, 6), 0, "no default text");
        let links = 4 + 3;
        let d = cc + 24 + 8 * links;
        assert_eq!(out[d], 7, "value to text");
        let v =
            |i: usize| f64::from_le_bytes(out[d + 24 + 8 * i..d + 32 + 8 * i].try_into().unwrap());
        assert_eq!((v(0), v(1)), (0.0, 3.0));
    }
}
