//! `faults.csv`: the injected plant faults (start and end) and the supervision resets (the
//! recovery edge), each with the tick it applies from: `tick,on,kind,a,b,c`. `replay`
//! applies them at the same ticks.

use crate::plant::hoist::faults::PlantFaultEvent;
use std::io::{self, Write};

/// The header row.
pub const HEADER: &str = "tick,on,kind,a,b,c";
/// The kind of a supervision reset row.
pub(crate) const RESET_KIND: &str = "supervision-reset";

/// One row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultRow {
    /// A plant fault (start or end).
    Fault(u64, bool, PlantFaultEvent),
    /// The supervision latches were reset (recovery edge).
    Reset(u64),
}

impl FaultRow {
    /// Its tick.
    pub(crate) fn tick(&self) -> u64 {
        match self {
            FaultRow::Fault(t, _, _) | FaultRow::Reset(t) => *t,
        }
    }
}

/// Write the header.
pub(crate) fn write_header(w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "{HEADER}")
}

/// Write one row.
pub(crate) fn write_row(w: &mut impl Write, row: &FaultRow) -> io::Result<()> {
    match row {
        FaultRow::Fault(tick, on, f) => writeln!(w, "{}", f.csv_row(*tick, *on)),
        FaultRow::Reset(tick) => writeln!(w, "{tick},1,{RESET_KIND},0.0,0.0,0.0"),
    }
}

/// Parse the text; ticks must not decrease; a cut-off last line is ignored (reported).
pub(crate) fn parse(text: &str) -> Result<(Vec<FaultRow>, bool), String> {
    let (body, truncated) = super::inputs::complete_lines(text);
    let mut lines = body.lines();
    match lines.next() {
        Some(HEADER) => {}
        None if truncated || body.is_empty() => return Ok((Vec::new(), true)),
        _ => return Err(format!("line 1: expected the header {HEADER}")),
    }
    let reset = format!(",1,{RESET_KIND},0.0,0.0,0.0");
    let mut v: Vec<FaultRow> = Vec::new();
    for (n, line) in lines.enumerate() {
        let bad = || format!("line {}: expected {HEADER}", n + 2);
        let row = match line.strip_suffix(reset.as_str()) {
            Some(t) => FaultRow::Reset(t.parse().map_err(|_| bad())?),
            None => {
                let (t, on, f) = PlantFaultEvent::parse_csv_row(line).ok_or_else(bad)?;
                FaultRow::Fault(t, on, f)
            }
        };
        if v.last().is_some_and(|last| last.tick() > row.tick()) {
            return Err(format!("line {}: tick {} goes back", n + 2, row.tick()));
        }
        v.push(row);
    }
    Ok((v, truncated))
}

/// Refuse a row that softens a rope the recorded shaft does not have (`ropes` per side): the
/// plant would ignore it, and a replay must not pass over a row it cannot apply.
pub(crate) fn check_ropes(rows: &[FaultRow], ropes: usize) -> Result<(), String> {
    for r in rows {
        if let FaultRow::Fault(t, _, PlantFaultEvent::RopeStiffness { rope: Some(i), .. }) = r {
            if usize::from(*i) >= ropes {
                return Err(format!(
                    "the rope-stiffness row at tick {t} names rope {}, but the recorded shaft has {ropes} rope(s) per side",
                    i + 1
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_for_a_rope_the_shaft_lacks_is_refused() {
        let text = format!("{HEADER}\n5,1,rope-stiffness,0.6,3.0,0.0\n");
        let (rows, cut) = parse(&text).expect("a well-formed row");
        assert!(!cut);
        assert!(check_ropes(&rows, 4).is_ok());
        let e = check_ropes(&rows, 2).unwrap_err();
        assert!(e.contains("names rope 3") && e.contains("2 rope(s)"), "{e}");
        let all = format!("{HEADER}\n5,1,rope-stiffness,0.6,0.0,0.0\n");
        assert!(check_ropes(&parse(&all).unwrap().0, 1).is_ok());
    }
}
