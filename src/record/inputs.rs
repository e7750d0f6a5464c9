//! `inputs.csv`: the plant input applied from each tick on, one row when it changes:
//! `tick,drive_torque_nm,brake_torque_nm,commanded_torque_nm` (a NaN torque = prescribed
//! kinematics; the last column is what the controller asked before the safety chain). Floats
//! in Rust's shortest round-trip form, so `replay` gets the exact values back.

use crate::plant::{Drive, Input};
use std::io::{self, Write};

/// The header row.
pub(crate) const HEADER: &str = "tick,drive_torque_nm,brake_torque_nm,commanded_torque_nm";

/// Write the header.
pub(crate) fn write_header(w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "{HEADER}")
}

/// Write one row.
pub(crate) fn write_row(w: &mut impl Write, tick: u64, input: &Input) -> io::Result<()> {
    let t = match input.drive {
        Drive::Torque { torque_nm } => torque_nm,
        Drive::Prescribed => f64::NAN,
    };
    writeln!(
        w,
        "{tick},{t},{},{}",
        input.brake_torque_nm, input.commanded_torque_nm
    )
}

/// Parse the text: rows with strictly increasing ticks. The error names the line. A last
/// line without its newline (a recording cut off mid-write) is ignored and reported by
/// `truncated`.
pub(crate) fn parse(text: &str) -> Result<(Vec<(u64, Input)>, bool), String> {
    let mut v: Vec<(u64, Input)> = Vec::new();
    let (body, truncated) = complete_lines(text);
    let mut lines = body.lines();
    match lines.next() {
        Some(HEADER) => {}
        None if truncated || body.is_empty() => return Ok((v, true)),
        _ => return Err(format!("line 1: expected the header {HEADER}")),
    }
    for (n, line) in lines.enumerate() {
        let bad = || format!("line {}: expected {HEADER}", n + 2);
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 4 {
            return Err(bad());
        }
        let tick: u64 = f[0].parse().map_err(|_| bad())?;
        let t: f64 = f[1].parse().map_err(|_| bad())?;
        let b: f64 = f[2].parse().map_err(|_| bad())?;
        let c: f64 = f[3].parse().map_err(|_| bad())?;
        if v.last().is_some_and(|(last, _)| *last >= tick) {
            return Err(format!("line {}: tick {tick} does not increase", n + 2));
        }
        let drive = if t.is_nan() {
            Drive::Prescribed
        } else {
            Drive::Torque { torque_nm: t }
        };
        v.push((
            tick,
            Input {
                drive,
                brake_torque_nm: b,
                commanded_torque_nm: c,
            },
        ));
    }
    Ok((v, truncated))
}

/// The complete lines of a text (up to its last newline) and whether a partial line was cut.
pub(crate) fn complete_lines(text: &str) -> (&str, bool) {
    match text.rfind('\n') {
        Some(i) => (&text[..=i], i + 1 < text.len()),
        None => ("", !text.is_empty()),
    }
}
