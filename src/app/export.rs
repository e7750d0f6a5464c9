//! `hoistsim export RECORDING_OR_TRACE --mf4 FILE`: a recording as ASAM MDF 4
//! ([`crate::record::mf4`]) for the measurement tools a drive team already has: the trace,
//! and every CAN message of the recording decoded with the DBC into channels of its own.

use super::{Error, Result};
use crate::record::mf4::{Channel, Group};
use std::path::{Path, PathBuf};

/// `hoistsim export DIR|trace.csv`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recording directory or trace.csv.
    pub(crate) input: PathBuf,
    /// Output file (default DIR/trace.mf4 or TRACE.mf4).
    #[arg(long)]
    pub(crate) mf4: Option<PathBuf>,
}

/// Export a recording (or a trace.csv) as ASAM MDF 4.
pub fn exec(a: Args) -> Result<super::Ended> {
    let out = a.mf4.unwrap_or_else(|| default_out(&a.input));
    let e = mf4(&a.input, &out)?;
    println!(
        "wrote {} (MDF 4.10): trace {} records x {} channels; CAN {} messages, {} frames decoded with the DBC; bus log {} raw frames (CAN_DataFrame)",
        out.display(),
        e.rows,
        e.channels,
        e.can_messages,
        e.can_frames,
        e.bus_frames
    );
    if e.frames_not_in_dbc + e.lines_unparsed + e.error_frames > 0 {
        println!(
            "left out: {} frames the DBC does not define (id or length) from the decoded groups, {} error frames from the bus log, {} lines that are not candump records (or stamped before the recording's start) from both",
            e.frames_not_in_dbc, e.error_frames, e.lines_unparsed
        );
    }
    Ok(super::Ended::Pass)
}

/// Largest trace exported, bytes (the whole trace is held in memory once).
pub(crate) const MAX_TRACE_BYTES: u64 = 2 << 30;

/// Seconds since 1970 of `YYYY-MM-DDTHH:MM:SSZ` (the recordings' own format), if it is one.
pub(crate) fn parse_utc(s: &str) -> Option<u64> {
    let b = s.as_bytes();
    if b.len() != 20 || b[4] != b'-' || b[7] != b'-' || b[10] != b'T' || b[19] != b'Z' {
        return None;
    }
    let n = |r: std::ops::Range<usize>| s.get(r)?.parse::<i64>().ok();
    let (y, mo, d) = (n(0..4)?, n(5..7)?, n(8..10)?);
    let (h, mi, se) = (n(11..13)?, n(14..16)?, n(17..19)?);
    if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || h > 23 || mi > 59 || se > 60 {
        return None;
    }
    // Days from civil (Howard Hinnant's algorithm).
    let y2 = if mo <= 2 { y - 1 } else { y };
    let era = y2.div_euclid(400);
    let yoe = y2 - era * 400;
    let mp = (mo + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    u64::try_from(days * 86_400 + h * 3600 + mi * 60 + se).ok()
}

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct Exported {
    /// Trace records.
    pub(crate) rows: usize,
    /// Trace channels (the time included).
    pub(crate) channels: usize,
    /// CAN messages with at least one frame in the recording: one data group each.
    pub(crate) can_messages: usize,
    /// CAN frames decoded into those groups.
    pub(crate) can_frames: u64,
    /// Frames of `frames.log` left out: an id the DBC does not define or a payload length
    /// it does not allow (a hostile or corrupted command, say), or a remote or error frame.
    pub(crate) frames_not_in_dbc: u64,
    /// Frames in the raw bus-logging group (every frame of the log but error frames).
    pub(crate) bus_frames: u64,
    /// Error frames of the log: left out of the bus-logging group too.
    pub(crate) error_frames: u64,
    /// Lines of `frames.log` that are not candump records (left out).
    pub(crate) lines_unparsed: u64,
}

/// One data group per DBC message seen in `frames.log`: the frame time (s, the recording's
/// clock) as master, then every signal of the message in DBC order, physical values with the
/// DBC's units, decoded by the generated codec.
struct CanGroups {
    /// (message, its signals) in DBC order.
    messages: Vec<(&'static str, Vec<&'static crate::can::dbc::SignalInfo>)>,
    rows: Vec<Vec<Vec<f64>>>,
    /// Every frame of the log but error frames, raw, for the bus-logging group.
    bus: Vec<crate::record::mf4::BusFrame>,
    /// Error frames (not in the bus-logging group).
    error_frames: u64,
    frames: u64,
    not_in_dbc: u64,
    unparsed: u64,
}

fn can_groups(text: &str, epoch_us: u64) -> CanGroups {
    use crate::can::dbc::{Message, MESSAGES, SIGNALS};
    let messages: Vec<_> = MESSAGES
        .iter()
        .map(|(name, _, _)| {
            let sigs: Vec<_> = SIGNALS.iter().filter(|s| s.message == *name).collect();
            (*name, sigs)
        })
        .collect();
    let mut g = CanGroups {
        rows: vec![Vec::new(); messages.len()],
        bus: Vec::new(),
        error_frames: 0,
        messages,
        frames: 0,
        not_in_dbc: 0,
        unparsed: 0,
    };
    let (body, _) = crate::record::inputs::complete_lines(text);
    for (n, line) in body.lines().enumerate() {
        let parsed = crate::can::candump::parse_line(line).and_then(|(_, f)| {
            crate::record::meta::run_time(f, epoch_us).ok_or(crate::can::candump::ParseError {
                reason: "a time before the recording's start",
            })
        });
        let f = match parsed {
            Ok(f) => f,
            Err(e) => {
                if g.unparsed == 0 {
                    tracing::warn!(
                        line = n + 1,
                        "frames.log: {e}; such lines are left out and counted"
                    );
                }
                g.unparsed += 1;
                continue;
            }
        };
        if f.error {
            g.error_frames += 1;
        } else {
            let mut data = [0u8; 8];
            let n = f.payload().len().min(8);
            data[..n].copy_from_slice(&f.payload()[..n]);
            g.bus.push(crate::record::mf4::BusFrame {
                t_s: f.t_us as f64 * 1e-6,
                id: f.id,
                extended: f.extended,
                rtr: f.rtr,
                len: f.len,
                data,
            });
        }
        let m = if f.rtr || f.error {
            None
        } else {
            Message::decode(f.id, f.extended, f.payload()).ok()
        };
        let Some(m) = m else {
            g.not_in_dbc += 1;
            continue;
        };
        let Some(k) = g.messages.iter().position(|(name, _)| *name == m.name()) else {
            g.not_in_dbc += 1;
            continue;
        };
        let mut row = Vec::with_capacity(1 + g.messages[k].1.len());
        row.push(f.t_us as f64 * 1e-6);
        row.extend(
            g.messages[k]
                .1
                .iter()
                .map(|s| m.get(s.signal).unwrap_or(f64::NAN)),
        );
        g.rows[k].push(row);
        g.frames += 1;
    }
    g
}

fn read_bounded(path: &Path) -> Result<String> {
    let size = std::fs::metadata(path)
        .map_err(Error::input(format!("reading {}", path.display())))?
        .len();
    if size > MAX_TRACE_BYTES {
        return Err(Error::Usage(format!(
            "{}: {size} bytes is more than export reads ({MAX_TRACE_BYTES})",
            path.display()
        )));
    }
    std::fs::read_to_string(path).map_err(Error::input(format!("reading {}", path.display())))
}

/// Export `input` (a recording directory or a `trace.csv`) to `out`: the trace as one data
/// group with units from its column names and, for a recording, every CAN message of its
/// `frames.log` as a data group of its own with the DBC's signal names and units.
pub(crate) fn mf4(input: &Path, out: &Path) -> Result<Exported> {
    let (trace, meta) = if input.is_dir() {
        (
            input.join("trace.csv"),
            crate::record::meta::Meta::read(input).ok(),
        )
    } else {
        (input.to_path_buf(), None)
    };
    let text = read_bounded(&trace)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    if header.first() != Some(&"t_s") {
        return Err(Error::Usage(format!(
            "{}: not a hoistsim trace (its first column is not t_s)",
            trace.display()
        )));
    }
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        let r: Vec<f64> = l
            .split(',')
            .map(|f| f.parse().unwrap_or(f64::NAN))
            .collect();
        if r.len() != header.len() {
            // A cut-off last line of a crashed recording: stop there, as replay does.
            tracing::warn!(
                line = i + 2,
                "trace line with a wrong field count: export ends before it"
            );
            break;
        }
        rows.push(r);
    }
    let frames_log = input.join(crate::record::FRAMES);
    let can = if input.is_dir() && frames_log.is_file() {
        if let Some(m) = meta.as_ref() {
            if m.provenance.dbc_fnv64 != crate::provenance::DBC_FNV64 {
                tracing::warn!(
                    recorded = %m.provenance.dbc_fnv64,
                    built_in = crate::provenance::DBC_FNV64,
                    "the recording was made with another DBC; its frames are decoded with this build's"
                );
            }
        }
        let epoch_us = meta.as_ref().map_or(0, |m| m.frames_epoch_us());
        Some(can_groups(&read_bounded(&frames_log)?, epoch_us))
    } else {
        None
    };
    // The measurement starts at the frame log's epoch (microseconds), else at the
    // recording's start second.
    let start_ns = match meta.as_ref() {
        Some(m) if m.frames_epoch_us.is_some() => m.frames_epoch_us().saturating_mul(1000),
        Some(m) => parse_utc(&m.provenance.started_utc).map_or(0, |s| s * 1_000_000_000),
        None => 0,
    };
    let trace_channels = crate::record::mf4::trace_channels(&header);
    let mut groups = vec![Group {
        name: "hoistsim trace",
        channels: &trace_channels,
        rows: &rows,
    }];
    let mut names = Vec::new();
    let mut can_channels = Vec::new();
    if let Some(c) = can.as_ref() {
        for (k, (msg, sigs)) in c.messages.iter().enumerate() {
            if c.rows[k].is_empty() {
                continue;
            }
            let id = sigs.first().map_or(0, |s| s.id);
            names.push(format!("{msg} (CAN 0x{id:03X})"));
            let mut chans = vec![Channel {
                name: "t_s",
                unit: "s",
                comment: "frame time in the recording",
                choices: &[],
            }];
            chans.extend(sigs.iter().map(|s| Channel {
                name: s.signal,
                unit: s.unit,
                comment: msg,
                choices: s.choices,
            }));
            can_channels.push((k, chans));
        }
        for (i, (k, chans)) in can_channels.iter().enumerate() {
            groups.push(Group {
                name: &names[i],
                channels: chans,
                rows: &c.rows[*k],
            });
        }
    }
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(out).map_err(Error::io(format!("creating {}", out.display())))?,
    );
    let bus = can.as_ref().map_or(&[][..], |c| &c.bus[..]);
    crate::record::mf4::write(&mut f, &groups, bus, start_ns, crate::provenance::VERSION)
        .and_then(|_| std::io::Write::flush(&mut f))
        .map_err(Error::io(format!("writing {}", out.display())))?;
    Ok(Exported {
        rows: rows.len(),
        channels: header.len(),
        can_messages: can_channels.len(),
        can_frames: can.as_ref().map_or(0, |c| c.frames),
        bus_frames: bus.len() as u64,
        error_frames: can.as_ref().map_or(0, |c| c.error_frames),
        frames_not_in_dbc: can.as_ref().map_or(0, |c| c.not_in_dbc),
        lines_unparsed: can.as_ref().map_or(0, |c| c.unparsed),
    })
}

/// The default output name: `DIR/trace.mf4` or `TRACE.mf4`.
pub(crate) fn default_out(input: &Path) -> PathBuf {
    if input.is_dir() {
        input.join("trace.mf4")
    } else {
        input.with_extension("mf4")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn can_groups_decode_dbc_frames_and_count_the_rest() {
        let log = "(0.001000) hoist0 100#A63F0E0000000000\n\
                   (0.001000) hoist0 7FF#00\n\
                   (0.002000) hoist0 100#A63F\n\
                   not a frame\n\
                   (0.002000) hoist0 100#A73F0E0000000000\n\
                   (0.003000) hoist0 100#A8";
        let g = super::can_groups(log, 0);
        // Unknown id and a short PlantCabin1 are not in the DBC; the cut last line is ignored.
        assert_eq!((g.frames, g.not_in_dbc, g.unparsed), (2, 2, 1));
        let k = g
            .messages
            .iter()
            .position(|(m, _)| *m == "PlantCabin1")
            .unwrap();
        assert_eq!(g.rows[k].len(), 2);
        assert_eq!(g.rows[k][1][0], 0.002);
        assert_eq!(g.rows[k][0][1], 933.798); // Cabin1Depth, m
        assert_eq!(g.rows[k][1][1], 933.799);
    }

    #[test]
    fn utc_timestamps_parse_to_unix_seconds() {
        assert_eq!(super::parse_utc("1970-01-01T00:00:00Z"), Some(0));
        assert_eq!(
            super::parse_utc("2026-12-15T06:39:43Z"),
            Some(1_797_316_783)
        );
        assert_eq!(super::parse_utc("2026-13-15T06:39:43Z"), None);
        assert_eq!(super::parse_utc("yesterday"), None);
    }
}
