//! Any text as a config: parse, validate key by key and check its physics must refuse or
//! accept, never panic; an accepted
//! config must build a plant and a hoist that step a few ticks without panicking (a plant
//! fault is an answer, a panic is a bug).
#![no_main]

use hoistsim::plant::{step, Data, Input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(cfg) = hoistsim::model::parse_config(text) else {
        return;
    };
    // Keep a case cheap enough to fuzz: the model's own limits allow 2000 segments.
    if cfg.model.segments > 200 || cfg.sim.dt_s < 1e-4 {
        return;
    }
    let model = hoistsim::model::build(&cfg);
    let mut state = Data::new(&model);
    let input = Input::torque(cfg.hil.max_drive_torque_nm * 0.5);
    for _ in 0..5 {
        if step(&model, &mut state, &input).is_err() {
            break;
        }
    }
});
