//! `meta.json`: written when the recording starts (`complete: false`) and again when it ends
//! (`complete: true`, the tick count), with the run's provenance. A recording without its
//! final `meta.json` (a crash, kill -9) is truncated: `replay` uses its complete prefix.

use crate::provenance::Provenance;
use serde::{Deserialize, Serialize};

/// The metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Meta {
    /// Where the run came from.
    pub(crate) provenance: Provenance,
    /// Plant tick, s.
    pub(crate) dt_s: f64,
    /// A trace row every this many ticks.
    pub(crate) trace_every: u64,
    /// The recording ended normally.
    pub(crate) complete: bool,
    /// Ticks run (when complete).
    pub(crate) ticks: Option<u64>,
    /// Lines written to `frames.log` (when complete): `replay` refuses a complete recording
    /// whose frame log is missing, empty or shorter.
    #[serde(default)]
    pub(crate) frames_logged: Option<u64>,
    /// The wall-clock time `frames.log`'s zero stands for, microseconds since 1970 (UTC): the
    /// recording's start. Every frame line carries it plus the frame's time in the run, so
    /// candump tools, `log2asc` and python-can's converters see a real date; the readers
    /// here subtract it again. Absent in recordings from before it was written (their frame
    /// times count from 0).
    #[serde(default)]
    pub(crate) frames_epoch_us: Option<u64>,
    /// End, UTC (when complete).
    pub(crate) ended_utc: Option<String>,
    /// Why the recording stopped early, if it did (e.g. the disk was full).
    pub(crate) failure: Option<String>,
}

/// Largest `meta.json` read, bytes.
pub(crate) const MAX_BYTES: u64 = 64 * 1024;

impl Meta {
    /// Write atomically ([`super::write_atomic`]).
    pub(crate) fn write(&self, dir: &std::path::Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).expect("meta serialises") + "\n";
        super::write_atomic(&dir.join(super::META), text.as_bytes())
    }

    /// Read (bounded in size).
    pub(crate) fn read(dir: &std::path::Path) -> Result<Self, String> {
        use std::io::Read;
        let p = dir.join(super::META);
        let f = std::fs::File::open(&p).map_err(|e| e.to_string())?;
        let mut s = String::new();
        f.take(MAX_BYTES)
            .read_to_string(&mut s)
            .map_err(|e| e.to_string())?;
        serde_json::from_str(&s).map_err(|e| e.to_string())
    }

    /// `frames.log`'s epoch, microseconds (0 for a recording without one).
    pub(crate) fn frames_epoch_us(&self) -> u64 {
        self.frames_epoch_us.unwrap_or(0)
    }
}

/// A frame read from `frames.log` with its time made relative to the run again (the log's
/// epoch subtracted), or `None` for a frame stamped before the recording started (a log
/// that is not this recording's, or edited): its readers count such lines as unreadable.
pub(crate) fn run_time(mut f: crate::can::Frame, epoch_us: u64) -> Option<crate::can::Frame> {
    f.t_us = f.t_us.checked_sub(epoch_us)?;
    Some(f)
}
