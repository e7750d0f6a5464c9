//! Every recording format, each in one module that both writes and reads it: the trace
//! ([`trace`]), the inputs applied per tick ([`inputs`]), the injected plant faults and
//! supervision resets ([`faults`]), the loop's events ([`events`]) and the run's metadata with
//! its provenance ([`meta`]). The frames are a candump log ([`crate::can::candump`]). The
//! real-time side's writer thread is [`crate::rt::record`].

pub mod events;
pub mod faults;
pub mod inputs;
pub mod meta;
pub mod mf4;
pub mod trace;

/// File names inside a recording directory.
pub const FRAMES: &str = "frames.log";
/// Trace file.
pub const TRACE: &str = "trace.csv";
/// Inputs file (replay).
pub const INPUTS: &str = "inputs.csv";
/// Plant faults file (replay).
pub const FAULTS: &str = "faults.csv";
/// Loop events (mode changes with causes, stalls, command-source changes, trips).
pub const EVENTS: &str = "events.csv";
/// Config copy.
pub const CONFIG: &str = "config.toml";
/// Run metadata.
pub const META: &str = "meta.json";
/// Every file of a recording.
pub const FILES: [&str; 7] = [FRAMES, TRACE, INPUTS, FAULTS, EVENTS, CONFIG, META];
