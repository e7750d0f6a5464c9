//! One way to run the plant. A [`Session`] is assembled from what the caller built (the
//! [`Model`] and [`LoopSettings`] from `model/`, a bus, the hooks), takes an optional recording
//! and the operators' injections, and runs one [`Driver`] (real time, lockstep, or virtual time
//! with an in-process controller) under [`StopWhen`] until it ends by itself or is told to
//! stop. It returns one [`Ended`]. `run`, `run --fast`, `demo`, `scenario` and `run
//! --scenario` all run through here; replay and the FMU step the plant through the same
//! plant-side function the tick uses ([`super::tick::advance_plant`]).

use super::action::{Injection, InjectionAcks};
use super::clock::{Clock, MonotonicClock};
use super::hooks::{InProcessController, TickHooks, TripControl, TripRequest};
use super::lockstep::run_lockstep_with_rest;
use super::pacer::PacerConfig;
use super::realtime::run_realtime;
use super::record::{Recorder, RecordingSpec, StartError};
use super::sched::RtSetup;
use super::snapshot::SnapshotCell;
use super::stats::{stats_channel, PhaseHists, SharedCounters, StatsSink};
use super::stop::{Shutdown, StopCheck, StopWhen};
use super::tick::HilLoop;
use super::virtual_time::tick_virtual;
use crate::can::memory::MemoryBus;
use crate::can::Bus;
use crate::model::settings::LoopSettings;
use crate::plant::Model;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

/// How the loop is driven.
pub(crate) enum Driver<'a> {
    /// Over a bus, against a controller elsewhere.
    Bus(BusDriver),
    /// Virtual time with a controller in this process.
    Virtual(Virtual<'a>),
}

/// The drivers of a loop whose controller is on the bus (these also run on a thread of
/// their own: [`Session::spawn`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BusDriver {
    /// Real time: absolute deadlines and the pacer's overrun, catch-up and stall policy.
    Realtime {
        /// Spin this long before each deadline, ns (at most a quarter period is used).
        spin_ns: u64,
    },
    /// Lockstep: one tick per valid command. When the armed controller falls silent the
    /// watchdog trips and the plant runs on in real time until it rests on its brake (held
    /// 1 s, at most 60 s), then the run ends by itself.
    Lockstep {
        /// Spin of the real-time rest, ns.
        spin_ns: u64,
    },
}

/// The virtual-time driver: the controller takes the plant's frames and sends one command
/// per tick over its end of an in-memory bus.
pub(crate) struct Virtual<'a> {
    /// The controller.
    pub(crate) controller: &'a mut dyn InProcessController,
    /// Its end of the bus.
    pub(crate) bus: &'a mut MemoryBus,
    /// Publish every plant frame every tick.
    pub(crate) force_publish: bool,
    /// Pace to the wall clock (a watched rehearsal; in 5 ms steps). Plant time stays
    /// virtual: a late step is late on the screen only.
    pub(crate) pace: bool,
    /// Ticks while this says [`TripRequest::Hold`] do not count against the tick limit.
    pub(crate) hold: Option<Arc<TripControl>>,
    /// End this many ticks after the controller's trip is done.
    pub(crate) after_done_ticks: Option<u64>,
}

/// A run ready to go.
pub(crate) struct Session<B: Bus, H: TickHooks> {
    lp: HilLoop<B, H>,
    sink: StatsSink,
    recording: Option<std::thread::JoinHandle<std::io::Result<u64>>>,
}

/// What a run left: the loop (its plant, log, counters), the statistics, and how it ended.
pub(crate) struct Ended<B: Bus, H: TickHooks> {
    /// The loop as it ended.
    pub(crate) lp: HilLoop<B, H>,
    /// The statistics side, every histogram handed over.
    pub(crate) sink: StatsSink,
    /// Why the recording stopped early (a write failed), if it did.
    pub(crate) recording_error: Option<String>,
    /// The signal that stopped the run, if one did (already an `Interrupted` event).
    pub(crate) interrupted_by: Option<i32>,
    /// What the real-time thread set-up achieved (spawned runs).
    pub(crate) setup: RtSetup,
}

impl<B: Bus, H: TickHooks> Session<B, H> {
    /// A session of `model` on `bus` (the loop's only allocations happen here).
    pub(crate) fn new(model: Model, settings: LoopSettings, bus: B, hooks: H) -> Self {
        let counters = SharedCounters::default();
        let (pipe, sink) = stats_channel();
        Self {
            lp: HilLoop::new(model, settings, bus, hooks, counters, pipe, None),
            sink,
            recording: None,
        }
    }

    /// Record into `dir` from now on (make it the last fallible step of an assembly: a run
    /// refused at start then leaves no half recording). `lossless`: the loop waits for the
    /// writer instead of counting a dropped record (virtual time, lockstep).
    pub(crate) fn record(
        &mut self,
        dir: &std::path::Path,
        config_text: &str,
        iface: &str,
        force: bool,
        lossless: bool,
    ) -> Result<(), StartError> {
        let spec = RecordingSpec {
            dir,
            config_text,
            iface,
            initial_mechanical_j: self.lp.plant().initial_mechanical_j,
            dt_s: self.lp.model().dt_s,
            trace_every: self.lp.settings().trace_every,
            capacity: 1 << 16,
            force,
        };
        let (r, h): (Recorder, _) = super::record::start(&spec, self.lp.counters().clone())?;
        self.lp.record_into(if lossless { r.lossless() } else { r });
        self.recording = Some(h);
        Ok(())
    }

    /// Take the operators' injections from this channel and acknowledge each.
    pub(crate) fn injections(
        &mut self,
        rx: std::sync::mpsc::Receiver<Injection>,
        acks: Arc<InjectionAcks>,
    ) {
        self.lp.set_injections(rx, acks);
    }

    /// The live view (console, status line).
    pub(crate) fn snapshot(&self) -> Arc<SnapshotCell> {
        self.lp.snapshot()
    }

    /// The loop's counters.
    pub(crate) fn counters(&self) -> SharedCounters {
        self.lp.counters().clone()
    }

    /// The loop before it runs.
    pub(crate) fn plant(&self) -> &HilLoop<B, H> {
        &self.lp
    }

    /// Run in this thread until `when` or `stop`.
    pub(crate) fn run(self, driver: Driver<'_>, when: StopWhen, stop: &Shutdown) -> Ended<B, H> {
        let Self {
            mut lp,
            sink,
            recording,
        } = self;
        drive(&mut lp, driver, when, stop);
        end(lp, sink, recording, stop, RtSetup::default())
    }
}

impl<B: Bus + Send + 'static, H: TickHooks + 'static> Session<B, H> {
    /// Run on a thread of its own (named `hoistsim-rt`), set up first by `setup` (scheduling,
    /// memory locking, pinning). The caller watches the run through [`Running`].
    pub(crate) fn spawn(
        self,
        driver: BusDriver,
        when: StopWhen,
        stop: Shutdown,
        setup: impl FnOnce() -> RtSetup + Send + 'static,
    ) -> std::io::Result<Running<B, H>> {
        let Self {
            mut lp,
            sink,
            recording,
        } = self;
        let handle = std::thread::Builder::new()
            .name("hoistsim-rt".into())
            .spawn(move || {
                let s = setup();
                drive(&mut lp, Driver::Bus(driver), when, &stop);
                (lp, stop, s)
            })?;
        Ok(Running {
            handle,
            sink,
            recording,
        })
    }
}

/// A spawned run, watched from another thread.
pub(crate) struct Running<B: Bus, H: TickHooks> {
    handle: std::thread::JoinHandle<(HilLoop<B, H>, Shutdown, RtSetup)>,
    sink: StatsSink,
    recording: Option<std::thread::JoinHandle<std::io::Result<u64>>>,
}

impl<B: Bus, H: TickHooks> Running<B, H> {
    /// The run has ended (call [`Self::join`]).
    pub(crate) fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }
    /// Take the histograms the loop handed over since the last call into `window`.
    pub(crate) fn drain(&mut self, window: &mut PhaseHists) {
        self.sink.drain(window);
    }
    /// The statistics side (interval logs).
    pub(crate) fn sink_mut(&mut self) -> &mut StatsSink {
        &mut self.sink
    }
    /// Wait for the end. Err: the loop's thread panicked.
    pub(crate) fn join(self) -> Result<Ended<B, H>, String> {
        let (lp, stop, setup) = self
            .handle
            .join()
            .map_err(|_| "the real-time thread panicked".to_string())?;
        Ok(end(lp, self.sink, self.recording, &stop, setup))
    }
}

/// The driver loop of every run.
fn drive<B: Bus, H: TickHooks>(
    lp: &mut HilLoop<B, H>,
    driver: Driver<'_>,
    when: StopWhen,
    stop: &Shutdown,
) {
    let clock = MonotonicClock;
    let pacing = PacerConfig::of(lp.settings());
    match driver {
        Driver::Bus(BusDriver::Realtime { spin_ns }) => {
            run_realtime(lp, &clock, pacing, spin_ns, &stop.stop, when)
        }
        Driver::Bus(BusDriver::Lockstep { spin_ns }) => {
            // After the controller leaves: real time until the hoist rests on its brake.
            run_lockstep_with_rest(lp, &clock, pacing, spin_ns, &stop.stop, when);
        }
        Driver::Virtual(v) => run_virtual(lp, v, when, stop, &clock),
    }
}

/// Virtual time: tick after tick until the tick limit (extended while the trip is held), a
/// stop rule, the controller's trip done for `after_done_ticks`, or `stop`.
fn run_virtual<B: Bus, H: TickHooks, K: Clock>(
    lp: &mut HilLoop<B, H>,
    v: Virtual<'_>,
    when: StopWhen,
    stop: &Shutdown,
    clock: &K,
) {
    let Virtual {
        controller,
        bus,
        force_publish,
        pace,
        hold,
        after_done_ticks,
    } = v;
    let mut limit = when.max_ticks.unwrap_or(u64::MAX);
    let mut check = StopCheck::new(StopWhen {
        max_ticks: None,
        safe_and_held_s: when.safe_and_held_s,
    });
    let mut done_at = None;
    let wall0 = std::time::Instant::now();
    while lp.ticks() < limit {
        tick_virtual(lp, bus, controller, clock, force_publish);
        if stop.stop.load(Ordering::Relaxed) {
            break;
        }
        if hold.as_ref().is_some_and(|h| h.get() == TripRequest::Hold) {
            limit = limit.saturating_add(1);
        }
        if pace {
            let ahead = lp.ticks() as f64 * lp.model().dt_s - wall0.elapsed().as_secs_f64();
            if ahead > 0.005 {
                std::thread::sleep(Duration::from_secs_f64(ahead));
            }
        }
        if let Some(after) = after_done_ticks {
            if controller.done() {
                let d = *done_at.get_or_insert(lp.ticks());
                if lp.ticks() >= d + after {
                    break;
                }
            }
        }
        if check.now(lp, &stop.stop) {
            break;
        }
    }
    lp.publish_stats();
}

/// The end of every run: the signal recorded, the last trace row and the end marker, the
/// recording closed and its writer joined.
fn end<B: Bus, H: TickHooks>(
    mut lp: HilLoop<B, H>,
    mut sink: StatsSink,
    recording: Option<std::thread::JoinHandle<std::io::Result<u64>>>,
    stop: &Shutdown,
    setup: RtSetup,
) -> Ended<B, H> {
    let interrupted_by = stop.received();
    if let Some(sig) = interrupted_by {
        lp.interrupted(sig);
    }
    lp.finish();
    let mut window = PhaseHists::new();
    sink.drain(&mut window);
    lp.close_recorder();
    let recording_error = match recording.map(|h| h.join()) {
        None | Some(Ok(Ok(_))) => None,
        Some(Ok(Err(e))) => Some(e.to_string()),
        Some(Err(_)) => Some("the recorder thread panicked".into()),
    };
    Ended {
        lp,
        sink,
        recording_error,
        interrupted_by,
        setup,
    }
}
