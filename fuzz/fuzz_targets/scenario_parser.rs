//! Any text as a scenario file and as a live-injection line: refused with a reason or
//! accepted, never a panic; an accepted scenario builds its event engine and polls it.
#![no_main]

use hoistsim::plant::Outputs;
use hoistsim::rt::action::ActionQueue;
use hoistsim::scenario::file::parse_live;
use hoistsim::scenario::{EventEngine, Scenario};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = parse_live(text);
    if let Ok(s) = Scenario::from_toml_str(text, std::path::Path::new(".")) {
        let mut e = EventEngine::from_scenario(&s);
        let mut out = Outputs::default();
        let mut q = ActionQueue::new(64);
        for tick in 0..50u64 {
            out.t_s = tick as f64 * 0.1;
            out.cabin[0].depth_m = 500.0 - tick as f64;
            q.clear();
            e.poll(tick, out.t_s, &out, 0.1, 2.25, &mut q);
            let _ = q.as_slice().len();
            e.observe(&out, 2.25, 0, 0);
        }
        for (x, st) in e.expects.iter().zip(&e.states) {
            let _ = st.judge(x);
        }
    }
});
