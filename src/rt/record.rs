//! Recording, off the real-time thread: every frame in and out (candump log), the plant
//! trace, the inputs per tick, the plant faults and the loop's events (formats:
//! [`crate::record`]). The loop pushes `Copy` records into a bounded, preallocated queue; in
//! real time a full queue is counted, never waited on ([`Recorder::lossless`] waits instead,
//! for runs without deadlines).
//!
//! Crash-safe: `meta.json` (with provenance) is written first and again at the end. The
//! trace is the recording's commit log: its rows are held back and written only after
//! everything recorded before them (frames, inputs, faults, events) has been written and
//! synced to disk, at least once a second. So every complete row of `trace.csv` on disk, after
//! a kill -9 or a power loss, has its inputs and frames on disk too, and `replay` reproduces
//! the prefix bit for bit.
//! A write error (a full disk) stops the recording at once and loudly (one error line, the
//! reason in `meta.json`) while the loop runs on; the run's statistics are still written and
//! its verdict says the recording failed.

use super::stats::{Counters, SharedCounters};
use crate::can::candump;
use crate::can::Frame;
use crate::plant::hoist::faults::PlantFaultEvent;
use crate::plant::{Input, Outputs};
use crate::record::faults::FaultRow;
use crate::record::meta::Meta;
use crate::record::{events, faults, inputs, trace};
use crate::record::{CONFIG, EVENTS, FAULTS, FILES, FRAMES, INPUTS, TRACE};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::time::{Duration, Instant};

/// One record. Passed by value through a preallocated channel (boxing the large trace variant
/// would allocate on the real-time thread).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)]
pub(crate) enum Record {
    /// A frame the plant received.
    Rx(Frame),
    /// A frame the plant sent.
    Tx(Frame),
    /// Plant outputs of a traced tick.
    Trace(Outputs),
    /// The input applied from this tick on (recorded when it changes).
    Input {
        /// Tick number (1 = the first step).
        tick: u64,
        /// The input.
        input: Input,
    },
    /// A plant fault started (`on`) or ended before tick `tick`.
    Fault {
        /// Tick number it applies from.
        tick: u64,
        /// The fault.
        fault: PlantFaultEvent,
        /// Start or end.
        on: bool,
    },
    /// A loop event (mode change, stall, command source, supervision trip).
    Event(super::log::LoopEvent),
    /// The supervision latches were reset (recovery edge) before tick `tick`.
    Reset {
        /// Tick number it applies from.
        tick: u64,
    },
    /// End of the run after `ticks` ticks.
    End {
        /// Ticks run.
        ticks: u64,
    },
}

/// The loop's end of the recorder.
#[derive(Debug)]
pub struct Recorder {
    tx: SyncSender<Record>,
    counters: SharedCounters,
    lossless: bool,
}

impl Recorder {
    /// Queue a record; a full queue is counted (real time), or waited for ([`Self::lossless`]).
    /// After the writer stopped (a write error) every record is counted as dropped.
    #[inline]
    pub(crate) fn push(&mut self, r: Record) {
        let lost = if self.lossless {
            self.tx.send(r).is_err()
        } else {
            self.tx.try_send(r).is_err()
        };
        if lost {
            Counters::add(&self.counters.record_dropped, 1);
        }
    }

    /// Wait for room instead of dropping: for virtual-time runs, which have no deadline and
    /// would otherwise outrun the writer and lose records.
    pub(crate) fn lossless(mut self) -> Self {
        self.lossless = true;
        self
    }
}

/// What a recording needs to know at start.
#[derive(Debug, Clone)]
pub struct RecordingSpec<'a> {
    /// Directory (created).
    pub dir: &'a Path,
    /// The config text stored for replay.
    pub config_text: &'a str,
    /// Interface name in the candump log.
    pub iface: &'a str,
    /// Mechanical energy at the start (the trace's energy residual reference), J.
    pub initial_mechanical_j: f64,
    /// Plant tick, s.
    pub dt_s: f64,
    /// Trace every this many ticks.
    pub trace_every: u64,
    /// Queue capacity, records.
    pub capacity: usize,
    /// Overwrite an existing recording in `dir`.
    pub force: bool,
}

/// A recording that could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// `dir` holds a recording and `force` was not given.
    #[error("{0} already holds a recording (pass --force to overwrite it)")]
    Exists(String),
    /// Files.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Start the writer thread. The thread's result is the tick count, or the write error that
/// stopped it.
pub fn start(
    spec: &RecordingSpec<'_>,
    counters: SharedCounters,
) -> Result<(Recorder, std::thread::JoinHandle<std::io::Result<u64>>), StartError> {
    let dir = spec.dir;
    if dir.exists() {
        let ours: Vec<PathBuf> = FILES
            .iter()
            .map(|f| dir.join(f))
            .filter(|p| p.symlink_metadata().is_ok())
            .collect();
        if !ours.is_empty() {
            if !spec.force {
                return Err(StartError::Exists(dir.display().to_string()));
            }
            // Remove (never follow) what is there: a link is removed, not its target.
            for p in ours {
                std::fs::remove_file(&p)?;
            }
        }
    }
    std::fs::create_dir_all(dir)?;
    let create = |name: &str| {
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(dir.join(name))
    };
    {
        let mut f = create(CONFIG)?;
        f.write_all(spec.config_text.as_bytes())?;
    }
    // One instant for the recording's start: the metadata's start second and the frame log's
    // epoch agree.
    let epoch_us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64);
    let mut provenance = crate::provenance::Provenance::now(spec.config_text);
    provenance.started_utc = crate::provenance::utc(epoch_us / 1_000_000);
    let meta = Meta {
        provenance,
        dt_s: spec.dt_s,
        trace_every: spec.trace_every,
        complete: false,
        ticks: None,
        frames_logged: None,
        frames_epoch_us: Some(epoch_us),
        ended_utc: None,
        failure: None,
    };
    meta.write(dir)?;
    let files = Files {
        frames: BufWriter::new(create(FRAMES)?),
        trace: create(TRACE)?,
        held: Vec::with_capacity(TRACE_HOLD_BYTES),
        inputs: BufWriter::new(create(INPUTS)?),
        faults: BufWriter::new(create(FAULTS)?),
        events: BufWriter::new(create(EVENTS)?),
    };
    let (tx, rx) = sync_channel(spec.capacity);
    let dir: PathBuf = dir.to_path_buf();
    let iface = spec.iface.to_string();
    let e0 = spec.initial_mechanical_j;
    let h = std::thread::Builder::new()
        .name("recorder".into())
        .spawn(move || {
            let mut meta = meta;
            let r = writer(files, &iface, e0, epoch_us, rx);
            match &r {
                Ok((ticks, frames)) => {
                    meta.complete = true;
                    meta.ticks = Some(*ticks);
                    meta.frames_logged = Some(*frames);
                    meta.ended_utc = Some(crate::provenance::utc_now());
                }
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                    tracing::error!(dir = %dir.display(), "recording ended early: the loop stopped without ending it (the run failed to start or crashed); the recording is truncated");
                    meta.failure = Some(e.to_string());
                }
                Err(e) => {
                    tracing::error!(dir = %dir.display(), error = %e, "RECORDING STOPPED: a write failed; the loop runs on, the recording is truncated");
                    meta.failure = Some(e.to_string());
                }
            }
            // Best effort on a full disk: the metadata is small and written atomically.
            if let Err(e) = meta.write(&dir) {
                tracing::error!(error = %e, "recording: cannot update meta.json");
            }
            r.map(|(ticks, _)| ticks)
        })?;
    Ok((
        Recorder {
            tx,
            counters,
            lossless: false,
        },
        h,
    ))
}

struct Files {
    frames: BufWriter<std::fs::File>,
    /// The trace file, written only by [`Files::commit`].
    trace: std::fs::File,
    /// Trace rows not yet committed.
    held: Vec<u8>,
    inputs: BufWriter<std::fs::File>,
    faults: BufWriter<std::fs::File>,
    events: BufWriter<std::fs::File>,
}

/// Trace bytes held back at most before a commit (besides the commit once a second).
pub(crate) const TRACE_HOLD_BYTES: usize = 64 << 10;

impl Files {
    /// Write and sync everything recorded so far, then the held trace rows: a trace row
    /// never reaches the disk before the records that precede it.
    fn commit(&mut self) -> std::io::Result<()> {
        for w in [
            &mut self.frames,
            &mut self.inputs,
            &mut self.faults,
            &mut self.events,
        ] {
            w.flush()?;
            w.get_ref().sync_data()?;
        }
        if !self.held.is_empty() {
            self.trace.write_all(&self.held)?;
            self.held.clear();
        }
        Ok(())
    }
}

/// Everything is committed (synced, and the held-back trace written after the other files) at
/// least this often.
pub(crate) const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// Write every record until the end marker: (ticks, frame lines written).
/// Frame lines carry `epoch_us` plus the frame's time in the run.
fn writer(
    mut f: Files,
    iface: &str,
    e0: f64,
    epoch_us: u64,
    rx: Receiver<Record>,
) -> std::io::Result<(u64, u64)> {
    let mut frames = 0u64;
    faults::write_header(&mut f.faults)?;
    trace::write_header(&mut f.held)?;
    inputs::write_header(&mut f.inputs)?;
    events::write_header(&mut f.events)?;
    f.commit()?;
    let mut line = String::with_capacity(64);
    let mut last_flush = Instant::now();
    let ticks = loop {
        let r = match rx.recv_timeout(Duration::from_millis(250)) {
            Ok(r) => r,
            Err(RecvTimeoutError::Timeout) => {
                f.commit()?;
                last_flush = Instant::now();
                continue;
            }
            // The loop went away without an end marker (it panicked): keep what there is.
            Err(RecvTimeoutError::Disconnected) => {
                f.commit()?;
                return Err(std::io::Error::new(
                    std::io::ErrorKind::BrokenPipe,
                    "the loop ended without an end marker",
                ));
            }
        };
        match r {
            Record::Rx(mut fr) | Record::Tx(mut fr) => {
                fr.t_us = fr.t_us.saturating_add(epoch_us);
                candump::format_line(&mut line, iface, &fr);
                writeln!(f.frames, "{line}")?;
                frames += 1;
            }
            Record::Trace(o) => {
                trace::write_row(&mut f.held, &o, e0)?;
                if f.held.len() >= TRACE_HOLD_BYTES {
                    f.commit()?;
                    last_flush = Instant::now();
                }
            }
            Record::Input { tick, input } => inputs::write_row(&mut f.inputs, tick, &input)?,
            Record::Fault { tick, fault, on } => {
                tracing::info!(tick, fault = fault.name(), on, "plant fault injected");
                faults::write_row(&mut f.faults, &FaultRow::Fault(tick, on, fault))?;
            }
            Record::Reset { tick } => faults::write_row(&mut f.faults, &FaultRow::Reset(tick))?,
            Record::Event(e) => events::write_row(
                &mut f.events,
                e.tick,
                e.t_s,
                e.kind.name(),
                &e.kind.detail(),
            )?,
            Record::End { ticks } => break ticks,
        }
        if last_flush.elapsed() >= FLUSH_EVERY {
            f.commit()?;
            last_flush = Instant::now();
        }
    };
    f.commit()?;
    f.trace.sync_data()?;
    Ok((ticks, frames))
}
