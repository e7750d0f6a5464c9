//! Batch simulation: run a whole prescribed trip faster than real time, analyse it, write
//! the trace (CSV), the summary (JSON) and plots (PNG).

pub(crate) mod batch;
pub(crate) mod parallel;
pub(crate) mod plot;
pub(crate) mod summary;

pub use batch::{run_trip, RunResult};
pub use summary::Summary;
