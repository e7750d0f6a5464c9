//! Recording, off the real-time thread: every frame in and out (candump log), the plant
//! trace, and the plant inputs per tick (the replay file). The loop pushes `Copy` records into
//! a bounded, preallocated queue; a full queue is counted, never waited on.

use crate::can::candump;
use crate::can::Frame;
use crate::plant::faults::PlantFaultEvent;
use crate::plant::{Drive, Input, Outputs};
use crate::rt::stats::{Counters, SharedCounters};
use crate::sim::trace;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

/// One record. Passed by value through a preallocated channel (boxing the large trace variant
/// would allocate on the real-time thread).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)]
pub enum Record {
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
    /// A loop event (mode change, stall, supervision trip).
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

/// Header of `events.csv`.
pub const EVENTS_HEADER: &str = "tick,t_s,kind,detail";

/// The loop's end of the recorder.
pub struct Recorder {
    tx: SyncSender<Record>,
    counters: SharedCounters,
    lossless: bool,
}

impl Recorder {
    /// Queue a record; a full queue is counted (real time), or waited for ([`Self::lossless`]).
    #[inline]
    pub fn push(&mut self, r: Record) {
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
    pub fn lossless(mut self) -> Self {
        self.lossless = true;
        self
    }
}

/// File names inside a recording directory.
pub const FRAMES: &str = "frames.log";
/// Trace file.
pub const TRACE: &str = "trace.csv";
/// Inputs file (replay).
pub const INPUTS: &str = "inputs.csv";
/// Plant faults file (replay).
pub const FAULTS: &str = "faults.csv";
/// Loop events (mode changes with causes, stalls, supervision trips).
pub const EVENTS: &str = "events.csv";
/// Config copy.
pub const CONFIG: &str = "config.toml";
/// Run metadata.
pub const META: &str = "meta.json";

/// Start the writer thread for `dir` (created). `config_text` is stored for replay.
pub fn start(
    dir: &Path,
    config_text: &str,
    iface: &str,
    initial_mechanical_j: f64,
    capacity: usize,
    counters: SharedCounters,
) -> std::io::Result<(Recorder, std::thread::JoinHandle<std::io::Result<u64>>)> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join(CONFIG), config_text)?;
    let (tx, rx) = sync_channel(capacity);
    let dir: PathBuf = dir.to_path_buf();
    let iface = iface.to_string();
    let h = std::thread::Builder::new()
        .name("recorder".into())
        .spawn(move || writer(&dir, &iface, initial_mechanical_j, rx))?;
    Ok((
        Recorder {
            tx,
            counters,
            lossless: false,
        },
        h,
    ))
}

fn writer(dir: &Path, iface: &str, e0: f64, rx: Receiver<Record>) -> std::io::Result<u64> {
    let mut frames = BufWriter::new(std::fs::File::create(dir.join(FRAMES))?);
    let mut tr = BufWriter::new(std::fs::File::create(dir.join(TRACE))?);
    let mut inputs = BufWriter::new(std::fs::File::create(dir.join(INPUTS))?);
    let mut faults = BufWriter::new(std::fs::File::create(dir.join(FAULTS))?);
    let mut events = BufWriter::new(std::fs::File::create(dir.join(EVENTS))?);
    writeln!(events, "{EVENTS_HEADER}")?;
    writeln!(faults, "{}", crate::plant::faults::CSV_HEADER)?;
    trace::write_header(&mut tr)?;
    writeln!(inputs, "tick,drive_torque_nm,brake_torque_nm")?;
    let mut line = String::with_capacity(64);
    let mut ticks = 0;
    for r in rx {
        match r {
            Record::Rx(f) | Record::Tx(f) => {
                candump::format_line(&mut line, iface, &f);
                writeln!(frames, "{line}")?;
            }
            Record::Trace(o) => trace::write_row(&mut tr, &o, e0)?,
            Record::Input { tick, input } => {
                let t = match input.drive {
                    Drive::Torque { torque_nm } => torque_nm,
                    Drive::Prescribed => f64::NAN,
                };
                writeln!(inputs, "{tick},{t},{}", input.brake_torque_nm)?;
            }
            Record::Fault { tick, fault, on } => {
                tracing::info!(tick, fault = fault.name(), on, "plant fault injected");
                writeln!(faults, "{}", fault.csv_row(tick, on))?;
            }
            Record::Event(e) => {
                writeln!(
                    events,
                    "{},{},{},{}",
                    e.tick,
                    e.t_s,
                    e.kind.name(),
                    e.kind.detail().replace(',', ";")
                )?;
            }
            Record::Reset { tick } => {
                writeln!(
                    faults,
                    "{tick},1,{},0.0,0.0,0.0",
                    crate::plant::faults::RESET_KIND
                )?;
            }
            Record::End { ticks: t } => {
                ticks = t;
                break;
            }
        }
    }
    frames.flush()?;
    tr.flush()?;
    inputs.flush()?;
    faults.flush()?;
    events.flush()?;
    std::fs::write(dir.join(META), format!("{{\"ticks\": {ticks}}}\n"))?;
    Ok(ticks)
}
