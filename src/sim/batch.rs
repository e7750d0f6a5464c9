//! Run one prescribed trip of a [`Model`] to its end plus the settle time: the rope layer
//! alone ([`rope::step`]), the drum following the motion law.

use super::summary::{Analyzer, Summary};
use crate::plant::{rope, Data, Input, Model, Outputs};
use std::time::Instant;

/// What a batch run produces.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Outputs at the start and then every `trace_every`-th tick (and the last one).
    pub trace: Vec<Outputs>,
    /// Mechanical energy at the start, J.
    pub initial_mechanical_j: f64,
    /// Analysis of every tick.
    pub summary: Summary,
}

/// Run the model's motion law in prescribed mode. `progress` is called every 1000 ticks
/// with (ticks done, ticks total).
pub fn run_trip(
    model: &Model,
    settle_s: f64,
    trace_every: usize,
    mut progress: impl FnMut(u64, u64),
) -> RunResult {
    let mut state = Data::rope_at_rest(model);
    let total = ((model.motion.end_time_s() + settle_s) / model.dt_s).ceil() as u64;
    let mut an = Analyzer::new(
        model.label(),
        &model.params,
        &state.out,
        state.initial_mechanical_j,
    );
    // Grown as it fills; reserving the whole estimate up front allocated gigabytes for a tiny
    // sim.dt_s before the first tick.
    let mut trace = Vec::with_capacity((total as usize / trace_every.max(1) + 2).min(1 << 16));
    trace.push(state.out);
    let input = Input::prescribed();
    let t0 = Instant::now();
    let mut fault = None;
    for k in 1..=total {
        if let Err(f) = rope::step(model, &model.params, &mut state, &input) {
            fault = Some(f.to_string());
            break;
        }
        an.feed(&state.out);
        if k % trace_every as u64 == 0 || k == total {
            trace.push(state.out);
        }
        if k % 1000 == 0 {
            progress(k, total);
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    RunResult {
        trace,
        initial_mechanical_j: state.initial_mechanical_j,
        summary: an.finish(state.tick, wall, fault),
    }
}
