//! Any text as a recording's `inputs.csv`, `faults.csv` or candump `frames.log`: parsed or
//! refused with the line, never a panic; accepted values are the ones written.
#![no_main]

use hoistsim::app::replay::{parse_faults, parse_inputs};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for prefix in [
        "tick,drive_torque_nm,brake_torque_nm\n",
        hoistsim::record::faults::HEADER,
    ] {
        let doc = format!("{prefix}\n{text}");
        let _ = parse_inputs(&doc);
        if let Ok(v) = parse_faults(&doc) {
            for r in v {
                if let hoistsim::record::faults::FaultRow::Fault(tick, on, f) = r {
                    let row = f.csv_row(tick, on);
                    let back = hoistsim::plant::hoist::faults::PlantFaultEvent::parse_csv_row(&row);
                    assert_eq!(back, Some((tick, on, f)), "{row}");
                }
            }
        }
    }
    let _ = parse_inputs(text);
    let _ = parse_faults(text);
    for line in text.lines() {
        let _ = hoistsim::can::candump::parse_line(line);
    }
});
