//! `hoistsim export RECORDING_OR_TRACE --mf4 FILE`: a trace as ASAM MDF 4
//! ([`crate::record::mf4`]) for the measurement tools a drive team already has.

use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// Largest trace exported, bytes (the whole trace is held in memory once).
pub const MAX_TRACE_BYTES: u64 = 2 << 30;

/// Seconds since 1970 of `YYYY-MM-DDTHH:MM:SSZ` (the recordings' own format), if it is one.
pub fn parse_utc(s: &str) -> Option<u64> {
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

/// Export `input` (a recording directory or a `trace.csv`) to `out`; returns (rows, channels).
pub fn mf4(input: &Path, out: &Path) -> Result<(usize, usize)> {
    let (trace, meta) = if input.is_dir() {
        (
            input.join("trace.csv"),
            crate::record::meta::Meta::read(input).ok(),
        )
    } else {
        (input.to_path_buf(), None)
    };
    let size = std::fs::metadata(&trace)
        .map_err(Error::io(format!("reading {}", trace.display())))?
        .len();
    if size > MAX_TRACE_BYTES {
        return Err(Error::Usage(format!(
            "{}: {size} bytes is more than export reads ({MAX_TRACE_BYTES})",
            trace.display()
        )));
    }
    let text = std::fs::read_to_string(&trace)
        .map_err(Error::io(format!("reading {}", trace.display())))?;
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
    let start_ns = meta
        .as_ref()
        .and_then(|m| parse_utc(&m.provenance.started_utc))
        .map_or(0, |s| s * 1_000_000_000);
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(out).map_err(Error::io(format!("creating {}", out.display())))?,
    );
    crate::record::mf4::write(&mut f, &header, &rows, start_ns, crate::provenance::VERSION)
        .and_then(|_| std::io::Write::flush(&mut f))
        .map_err(Error::io(format!("writing {}", out.display())))?;
    Ok((rows.len(), header.len()))
}

/// The default output name: `DIR/trace.mf4` or `TRACE.mf4`.
pub fn default_out(input: &Path) -> PathBuf {
    if input.is_dir() {
        input.join("trace.mf4")
    } else {
        input.with_extension("mf4")
    }
}

#[cfg(test)]
mod tests {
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
