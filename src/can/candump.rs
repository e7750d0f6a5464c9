//! candump log format, `(SECS.USECS) IFACE ID#DATA` (and `ID#R` for remote frames), written
//! without the ` R`/` T` direction suffix some writers add (Wireshark rejects it). Readable by
//! `cantools decode`, python-can's `LogReader` and `canplayer`.

use super::frame::{Frame, MAX_DATA};
use std::fmt::Write as _;
use thiserror::Error;

/// Format one frame as a log line (no newline) into `out` (cleared first; reuse it to avoid
/// allocating per frame).
pub fn format_line(out: &mut String, iface: &str, f: &Frame) {
    out.clear();
    let _ = write!(
        out,
        "({}.{:06}) {} ",
        f.t_us / 1_000_000,
        f.t_us % 1_000_000,
        iface
    );
    if f.extended {
        let _ = write!(out, "{:08X}#", f.id & 0x1FFF_FFFF);
    } else {
        let _ = write!(out, "{:03X}#", f.id & 0x7FF);
    }
    if f.rtr {
        out.push('R');
        return;
    }
    for b in f.payload() {
        let _ = write!(out, "{b:02X}");
    }
}

/// A line that is not a candump log record.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[error("not a candump log line: {reason}")]
pub struct ParseError {
    /// What is wrong.
    pub reason: &'static str,
}

fn err(reason: &'static str) -> ParseError {
    ParseError { reason }
}

/// Parse one log line into (interface, frame).
pub fn parse_line(line: &str) -> Result<(String, Frame), ParseError> {
    let line = line.trim();
    let rest = line.strip_prefix('(').ok_or(err("missing '('"))?;
    let (ts, rest) = rest.split_once(')').ok_or(err("missing ')'"))?;
    let (secs, usecs) = ts.split_once('.').ok_or(err("timestamp without '.'"))?;
    let secs: u64 = secs.parse().map_err(|_| err("bad seconds"))?;
    if usecs.len() != 6 {
        return Err(err("microseconds must have 6 digits"));
    }
    let usecs: u64 = usecs.parse().map_err(|_| err("bad microseconds"))?;
    let mut parts = rest.split_whitespace();
    let iface = parts.next().ok_or(err("missing interface"))?.to_string();
    let rec = parts.next().ok_or(err("missing ID#DATA"))?;
    let (id_s, data_s) = rec.split_once('#').ok_or(err("missing '#'"))?;
    let extended = id_s.len() > 3;
    let id = u32::from_str_radix(id_s, 16).map_err(|_| err("bad id"))?;
    if (!extended && id > 0x7FF) || id > 0x1FFF_FFFF || id_s.is_empty() {
        return Err(err("id out of range"));
    }
    let t_us = secs
        .checked_mul(1_000_000)
        .and_then(|s| s.checked_add(usecs))
        .ok_or(err("timestamp overflow"))?;
    let mut f = Frame {
        id,
        extended,
        t_us,
        ..Default::default()
    };
    if data_s == "R" || data_s.starts_with('R') {
        f.rtr = true;
        return Ok((iface, f));
    }
    if data_s.len() % 2 != 0 || data_s.len() / 2 > MAX_DATA {
        return Err(err("odd or too long data"));
    }
    for i in 0..data_s.len() / 2 {
        f.data[i] = u8::from_str_radix(data_s.get(2 * i..2 * i + 2).ok_or(err("bad data"))?, 16)
            .map_err(|_| err("bad data"))?;
    }
    f.len = (data_s.len() / 2) as u8;
    Ok((iface, f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_standard_extended_and_remote() {
        let mut s = String::new();
        let f = Frame::new(0x100, false, &[0xDE, 0xAD, 0x01], 12_000_345);
        format_line(&mut s, "hoist0", &f);
        assert_eq!(s, "(12.000345) hoist0 100#DEAD01");
        assert_eq!(parse_line(&s).unwrap(), ("hoist0".to_string(), f));
        let e = Frame::new(0x18FF_0001, true, &[], 1);
        format_line(&mut s, "vcan0", &e);
        assert_eq!(s, "(0.000001) vcan0 18FF0001#");
        assert_eq!(parse_line(&s).unwrap().1, e);
        let mut r = Frame::new(0x200, false, &[], 5);
        r.rtr = true;
        format_line(&mut s, "vcan0", &r);
        assert_eq!(s, "(0.000005) vcan0 200#R");
        assert!(parse_line(&s).unwrap().1.rtr);
        for bad in [
            "",
            "(1.5) x 1#00",
            "(1.000000) x",
            "(1.000000) x 800#00",
            "(1.000000) x 1#0",
        ] {
            assert!(parse_line(bad).is_err(), "{bad}");
        }
    }
}
