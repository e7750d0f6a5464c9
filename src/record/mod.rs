//! Every recording format, each in one module that both writes and reads it: the trace
//! ([`trace`]), the inputs applied per tick ([`inputs`]), the injected plant faults and
//! supervision resets ([`faults`]), the loop's events ([`events`]) and the run's metadata with
//! its provenance ([`meta`]). The frames are a candump log ([`crate::can::candump`]). The
//! real-time side's writer thread is [`crate::rt::record`].

pub mod events;
pub mod faults;
pub mod inputs;
pub(crate) mod meta;
pub(crate) mod mf4;
pub mod trace;

/// File names inside a recording directory.
pub const FRAMES: &str = "frames.log";
/// Trace file.
pub(crate) const TRACE: &str = "trace.csv";
/// Inputs file (replay).
pub(crate) const INPUTS: &str = "inputs.csv";
/// Plant faults file (replay).
pub(crate) const FAULTS: &str = "faults.csv";
/// Loop events (mode changes with causes, stalls, command-source changes, trips).
pub(crate) const EVENTS: &str = "events.csv";
/// Config copy.
pub(crate) const CONFIG: &str = "config.toml";
/// Run metadata.
pub(crate) const META: &str = "meta.json";
/// Every file of a recording.
pub(crate) const FILES: [&str; 7] = [FRAMES, TRACE, INPUTS, FAULTS, EVENTS, CONFIG, META];

/// Write `bytes` to `path` atomically: into a fresh temporary file beside it (created
/// exclusively, so never through a link someone left there), synced, then renamed over
/// `path`. On any failure (a full disk) the temporary file is removed and `path` keeps what it
/// held before: never a half-written or empty file.
pub(crate) fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    let r = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_data()?;
        std::fs::rename(&tmp, path)
    })();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}
