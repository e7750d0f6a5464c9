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

/// Write `groups` as MDF 4.1 to `w`, one data group each, in order. `start_ns`: the
/// measurement's start, ns since 1970 (UTC).
pub(crate) fn write_groups(
    w: &mut impl Write,
    groups: &[Group],
    start_ns: u64,
    tool_version: &str,
) -> io::Result<()> {
    if groups.is_empty() || groups.iter().any(|g| g.channels.is_empty()) {
        return Err(io::Error::other(
            "an MDF file needs a group, and every group its master channel",
        ));
    }
    let cells: usize = groups.iter().map(|g| g.rows.len() * g.channels.len()).sum();
    let mut b = Blocks {
        buf: Vec::with_capacity(4096 + cells * 8),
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
        // CG: links cg_next, cn_first, tx_acq_name, si_acq_source, sr_first, md_comment.
        let rec_bytes = 8 * g.channels.len();
        let mut cg_data = Vec::new();
        cg_data.extend_from_slice(&0u64.to_le_bytes()); // record id
        cg_data.extend_from_slice(&(g.rows.len() as u64).to_le_bytes()); // cycle count
        cg_data.extend_from_slice(&0u16.to_le_bytes()); // flags
        cg_data.extend_from_slice(&0u16.to_le_bytes()); // path separator
        cg_data.extend_from_slice(&[0; 4]);
        cg_data.extend_from_slice(&(rec_bytes as u32).to_le_bytes()); // data bytes
        cg_data.extend_from_slice(&0u32.to_le_bytes()); // invalidation bytes
        let cg_name = b.text(b"##TX", g.name);
        let cg = b.block(b"##CG", &[0, 0, cg_name, 0, 0, 0], &cg_data);
        b.patch(dg, 1, cg);
        // CN: links cn_next, composition, tx_name, si_source, cc_conversion, data, md_unit,
        // md_comment.
        let mut prev: Option<u64> = None;
        for (i, ch) in g.channels.iter().enumerate() {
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
            let mut d = Vec::new();
            let master = i == 0;
            d.push(if master { 2 } else { 0 }); // type: master / fixed-length value
            d.push(if master { 1 } else { 0 }); // sync: time
            d.push(4); // IEEE 754 little endian
            d.push(0); // bit offset
            d.extend_from_slice(&((8 * i) as u32).to_le_bytes()); // byte offset
            d.extend_from_slice(&64u32.to_le_bytes()); // bit count
            d.extend_from_slice(&0u32.to_le_bytes()); // flags
            d.extend_from_slice(&0u32.to_le_bytes()); // invalidation bit
            d.push(0); // precision
            d.push(0);
            d.extend_from_slice(&0u16.to_le_bytes()); // attachments
            for _ in 0..6 {
                d.extend_from_slice(&0f64.to_le_bytes()); // ranges and limits (flags say unused)
            }
            let cn = b.block(b"##CN", &[0, 0, tx, 0, 0, 0, tx_unit, tx_comment], &d);
            match prev {
                None => b.patch(cg, 1, cn),
                Some(p) => b.patch(p, 0, cn),
            }
            prev = Some(cn);
        }
        // DT: the records.
        let mut data = Vec::with_capacity(g.rows.len() * rec_bytes);
        for r in g.rows {
            for c in 0..g.channels.len() {
                data.extend_from_slice(&r.get(c).copied().unwrap_or(f64::NAN).to_le_bytes());
            }
        }
        let dt = b.block(b"##DT", &[], &data);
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
        write_groups(&mut out, &[g], 0, "0").unwrap();
        assert_eq!(&out[..8], b"MDF     ");
        assert_eq!(&out[64..68], b"##HD");
        assert_eq!(out.len() % 8, 0);
        // The HD's first link points at a DG block.
        let dg = u64::from_le_bytes(out[88..96].try_into().unwrap()) as usize;
        assert_eq!(&out[dg..dg + 4], b"##DG");
        assert!(write_groups(&mut Vec::new(), &[], 0, "0").is_err());
    }
}
