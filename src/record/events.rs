//! `events.csv`: the loop's own events, `tick,t_s,kind,detail` (mode changes with their
//! cause, stalls, command-source changes, supervision trips). Written for people and reports;
//! `replay` does not need it.

use std::io::{self, Write};

/// The header row.
pub(crate) const HEADER: &str = "tick,t_s,kind,detail";

/// One row as read back.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRow {
    /// Tick.
    pub tick: u64,
    /// Plant time, s.
    pub t_s: f64,
    /// Kind (`mode`, `stall`, `command-source`, `supervision-trip`).
    pub kind: String,
    /// Detail text.
    pub detail: String,
}

/// Write the header.
pub(crate) fn write_header(w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "{HEADER}")
}

/// Write one row (commas in the detail become semicolons).
pub(crate) fn write_row(
    w: &mut impl Write,
    tick: u64,
    t_s: f64,
    kind: &str,
    detail: &str,
) -> io::Result<()> {
    writeln!(w, "{tick},{t_s},{kind},{}", detail.replace(',', ";"))
}

/// Parse the text (a cut-off last line is ignored).
pub fn parse(text: &str) -> Result<Vec<EventRow>, String> {
    let (body, _) = super::inputs::complete_lines(text);
    let mut lines = body.lines();
    match lines.next() {
        Some(HEADER) | None => {}
        _ => return Err(format!("line 1: expected the header {HEADER}")),
    }
    lines
        .enumerate()
        .map(|(n, l)| {
            let bad = || format!("line {}: expected {HEADER}", n + 2);
            let mut f = l.splitn(4, ',');
            let tick = f.next().and_then(|x| x.parse().ok()).ok_or_else(bad)?;
            let t_s = f.next().and_then(|x| x.parse().ok()).ok_or_else(bad)?;
            let kind = f.next().ok_or_else(bad)?.to_string();
            let detail = f.next().unwrap_or("").to_string();
            Ok(EventRow {
                tick,
                t_s,
                kind,
                detail,
            })
        })
        .collect()
}
