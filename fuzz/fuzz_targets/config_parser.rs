//! Any text as a config: parse, validate key by key and check its physics must refuse or
//! accept, never panic; an accepted
//! config must build a plant and a hoist that step a few ticks without panicking (a plant
//! fault is an answer, a panic is a bug).
#![no_main]

use hoistsim::plant::hoist::{self, Hoist, HoistState};
use hoistsim::plant::{Input, Model};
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
    let model = Model::new(&cfg);
    let mut state = model.initial_state();
    let h = Hoist::new(&cfg, &model);
    let mut hs = HoistState::new(&h, &model, &mut state);
    let input = Input::torque(cfg.hil.max_drive_torque_nm * 0.5);
    for _ in 0..5 {
        if hoist::step(&h, &model, &mut state, &mut hs, &input).is_err() {
            break;
        }
    }
});
