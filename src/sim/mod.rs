//! Batch simulation: run a whole prescribed trip faster than real time, analyse it, write
//! the trace (CSV), the summary (JSON) and plots (PNG).

pub mod batch;
pub mod plot;
pub mod summary;

pub use batch::{run_trip, RunResult};
pub use summary::Summary;
