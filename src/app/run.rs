//! `hoistsim run`: the plant on a bus at a fixed rate (real time) or in lockstep.
//!
//! Threads: the real-time thread runs the loop (no allocation, no formatting after warm-up);
//! this thread merges statistics, prints the live status line and the rate-limited warnings;
//! a tokio runtime serves socketcand clients (with the same real-time scheduling as the loop,
//! one priority below, when `--fifo` is given); the recorder writes files.
//!
//! The bus is opened (a socketcand port bound) by [`open_bus`] before anything else starts, so
//! a taken port fails at once.

use crate::can::any::{AnyBus, BusSpec};
use crate::can::command::Reject;
use crate::can::Bus;
use crate::config::Config;
use crate::rt::clock::MonotonicClock;
use crate::rt::lockstep::{run_lockstep, LockstepEnd};
use crate::rt::log::LoopEvent;
use crate::rt::realtime::run_realtime;
use crate::rt::record;
use crate::rt::sched::{setup_current_thread, RtOptions, RtSetup};
use crate::rt::settings::{pacer_config, watchdog_ms, LoopSettings, Transport};
use crate::rt::stats::{stats_channel, Counters, Percentiles, PhaseHists, Report};
use crate::rt::stop::StopWhen;
use crate::rt::HilLoop;
use crate::scenario::EventEngine;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Options of a run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Tick rate, Hz (sets dt = 1/rate).
    pub rate_hz: f64,
    /// Lockstep instead of real time.
    pub lockstep: bool,
    /// Record into this directory.
    pub record: Option<PathBuf>,
    /// Overwrite an existing recording there.
    pub force: bool,
    /// Write the statistics report here.
    pub stats_json: Option<PathBuf>,
    /// Stop after this much simulated time, s.
    pub duration_s: Option<f64>,
    /// Stop once safe and held this long (simulated s).
    pub exit_on_safe_stop_s: Option<f64>,
    /// Real-time thread options.
    pub rt: RtOptions,
    /// Spin this long before each deadline, us.
    pub spin_us: u64,
    /// Live status line period, s (0 = off).
    pub status_every_s: f64,
    /// A scenario whose events and expectations run inside the loop.
    pub scenario: Option<crate::scenario::Scenario>,
    /// Serve live injections (`hoistsim inject`) on this unix socket.
    pub inject_socket: Option<PathBuf>,
    /// Append one JSON line of interval statistics here every `stats_every_s` (soak runs).
    pub stats_log: Option<PathBuf>,
    /// Interval of `stats_log`, s (wall clock).
    pub stats_every_s: f64,
    /// Set to stop the run (signals, an embedding caller).
    pub stop: Arc<AtomicBool>,
    /// Serve the operator console (`--console ADDR`).
    pub console: Option<crate::console::ConsoleOptions>,
}

/// A run that could not start or went wrong at run time.
#[derive(Debug, Error)]
pub enum RunError {
    /// The bus could not be opened.
    #[error("bus {spec}: {message}")]
    Bus {
        /// The spec.
        spec: String,
        /// What went wrong.
        message: String,
    },
    /// The scenario does not fit the shaft.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The operator console could not start.
    #[error(transparent)]
    Console(#[from] crate::console::ConsoleError),
    /// The live-injection socket.
    #[error("inject socket {path}: {source}")]
    Inject {
        /// Its path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The recording directory or its files.
    #[error("recording {path}: {source}")]
    Recording {
        /// The directory.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A statistics file (`--stats-json`, `--stats-log`).
    #[error("statistics file {path}: {source}")]
    Stats {
        /// The file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A thread of the run.
    #[error("{0}")]
    Thread(String),
    /// Asked for something the safe defaults refuse (e.g. a non-loopback address without
    /// `--allow-remote`).
    #[error("{0}")]
    NotPermitted(String),
}

/// What a finished run reports.
pub struct RunOutcome {
    /// Statistics.
    pub report: Report,
    /// Final plant outputs.
    pub final_out: crate::plant::Outputs,
    /// Plant fault, if any.
    pub fault: Option<crate::plant::PlantFault>,
    /// Watchdog tripped during the run.
    pub watchdog_tripped: bool,
    /// The loop's events (mode changes with causes, stalls, supervision trips).
    pub events: Vec<LoopEvent>,
    /// The scenario report, if a scenario ran.
    pub scenario: Option<crate::scenario::report::ScenarioReport>,
    /// Why the recording stopped early (a write failed), if it did.
    pub recording_error: Option<String>,
}

/// Wait for the recorder: its write error, if it stopped early.
fn join_recorder(
    h: Option<std::thread::JoinHandle<std::io::Result<u64>>>,
) -> Result<Option<String>, RunError> {
    match h.map(|h| h.join()) {
        None | Some(Ok(Ok(_))) => Ok(None),
        Some(Ok(Err(e))) => Ok(Some(e.to_string())),
        Some(Err(_)) => Err(RunError::Thread("the recorder thread panicked".into())),
    }
}

/// Make SIGINT/SIGTERM set `stop` (the run then ends cleanly: statistics and recording are
/// written).
pub fn stop_on_signals(stop: &Arc<AtomicBool>) -> std::io::Result<()> {
    signal_hook::flag::register(libc::SIGINT, stop.clone())?;
    signal_hook::flag::register(libc::SIGTERM, stop.clone())?;
    Ok(())
}

/// Who may reach the bus (socketcand; README "Security").
#[derive(Debug, Clone, Default)]
pub struct Access {
    /// Listening on an address other than loopback is allowed (`--allow-remote`).
    pub allow_remote: bool,
    /// Only these peers may connect (`--allow-client`).
    pub allow: Option<Vec<std::net::IpAddr>>,
    /// The one client allowed to command (`--command-client`).
    pub commander: Option<std::net::SocketAddr>,
}

/// An opened bus and the runtime that serves it.
pub struct OpenBus {
    bus: AnyBus,
    runtime: Option<tokio::runtime::Runtime>,
    transport: Transport,
    io_warnings: Arc<Mutex<Vec<String>>>,
    fixed_source: Option<u16>,
}

impl OpenBus {
    /// The socketcand address, when serving one.
    pub fn socketcand_addr(&self) -> Option<std::net::SocketAddr> {
        match &self.bus {
            AnyBus::Server(s) => Some(s.local_addr()),
            _ => None,
        }
    }
    /// The transport.
    pub fn transport(&self) -> Transport {
        self.transport
    }
}

/// Open the bus now: bind a socketcand port (a taken one fails here), open a SocketCAN
/// interface. `io_rt`: scheduling for the socketcand I/O threads.
pub fn open_bus(spec: &BusSpec, io_rt: &RtOptions, access: &Access) -> Result<OpenBus, RunError> {
    let err = |m: String| RunError::Bus {
        spec: format!("{spec:?}"),
        message: m,
    };
    let io_warnings: Arc<Mutex<Vec<String>>> = Arc::default();
    match spec {
        BusSpec::Socketcand(addr) => {
            let bind: std::net::SocketAddr = addr.parse().map_err(|e| {
                err(format!(
                    "{addr}: {e} (give an IP address, e.g. 127.0.0.1:29536)"
                ))
            })?;
            if !bind.ip().is_loopback() {
                if !access.allow_remote {
                    return Err(RunError::NotPermitted(format!(
                        "listening on {bind} would let other hosts drive the hoist; pass --allow-remote to mean it (README \"Security\")"
                    )));
                }
                tracing::warn!(
                    %bind,
                    allow = ?access.allow,
                    commander = ?access.commander,
                    "SOCKETCAND IS LISTENING BEYOND THIS HOST (--allow-remote): anyone who reaches {bind} can connect; only an authenticated tunnel makes that safe, and nothing here replaces a hard-wired safety circuit"
                );
            }
            let reserved_ids = crate::can::dbc::MESSAGES
                .iter()
                .filter(|(_, id, ext)| !ext && *id != crate::can::dbc::DriveCommand::ID)
                .map(|(_, id, _)| *id)
                .collect();
            // The I/O threads get the loop's real-time treatment (one priority below).
            let io = io_rt.clone();
            let w = io_warnings.clone();
            let setup: Arc<dyn Fn() + Send + Sync> = Arc::new(move || {
                let s = setup_current_thread(&io);
                if let Ok(mut g) = w.lock() {
                    g.extend(s.warnings);
                }
            });
            let cfg = crate::can::socketcand::ServerConfig {
                bind,
                thread_setup: Some(crate::can::socketcand::server::ThreadSetup(setup.clone())),
                allow: access.allow.clone(),
                commander: access.commander,
                reserved_ids,
                ..Default::default()
            };
            let bound = crate::can::socketcand::server::bind(cfg)
                .map_err(|e| err(format!("cannot listen on {addr}: {e}")))?;
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(1)
                .thread_name("hoistsim-io")
                .on_thread_start(move || setup())
                .enable_all()
                .build()
                .map_err(|e| err(format!("starting the I/O runtime: {e}")))?;
            let bus = crate::can::socketcand::server::serve(runtime.handle(), bound)
                .map_err(|e| err(format!("serving {addr}: {e}")))?;
            Ok(OpenBus {
                bus: AnyBus::Server(bus),
                runtime: Some(runtime),
                transport: Transport::Socketcand,
                io_warnings,
                fixed_source: access.commander.map(|_| 1),
            })
        }
        #[cfg(all(target_os = "linux", feature = "socketcan"))]
        BusSpec::SocketCan(iface) => Ok(OpenBus {
            bus: crate::can::socketcan_bus::open(iface)
                .map(AnyBus::SocketCan)
                .map_err(|e| err(e.to_string()))?,
            runtime: None,
            transport: Transport::SocketCan,
            io_warnings,
            fixed_source: None,
        }),
        #[cfg(not(all(target_os = "linux", feature = "socketcan")))]
        BusSpec::SocketCan(iface) => Err(err(crate::can::socketcan_bus::open(iface)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default())),
        BusSpec::Null => Ok(OpenBus {
            bus: AnyBus::Null,
            runtime: None,
            transport: Transport::Null,
            io_warnings,
            fixed_source: None,
        }),
    }
}

/// Start a recording of `cfg` into `dir` (refusing an existing one unless `force`).
pub fn start_recording(
    dir: &std::path::Path,
    cfg: &Config,
    config_text: &str,
    force: bool,
    counters: &Arc<Counters>,
) -> Result<
    (
        record::Recorder,
        std::thread::JoinHandle<std::io::Result<u64>>,
    ),
    RunError,
> {
    let spec = record::RecordingSpec {
        dir,
        config_text,
        iface: "hoist0",
        initial_mechanical_j: crate::plant::Data::new(&crate::model::build(cfg))
            .initial_mechanical_j,
        dt_s: cfg.sim.dt_s,
        trace_every: cfg.sim.trace_every as u64,
        capacity: 1 << 16,
        force,
    };
    record::start(&spec, counters.clone()).map_err(|e| match e {
        record::StartError::Exists(m) => RunError::NotPermitted(format!(
            "{m} already holds a recording (pass --force to overwrite it)"
        )),
        record::StartError::Io(source) => RunError::Recording {
            path: dir.display().to_string(),
            source,
        },
    })
}

/// The scheduling of the socketcand I/O threads for a loop scheduled `rt`: the same, one
/// FIFO priority below the loop, not pinned (they share the other CPU with the controller).
pub fn io_thread_options(rt: &RtOptions) -> RtOptions {
    RtOptions {
        fifo_priority: rt.fifo_priority.map(|p| (p - 1).max(1)),
        mlockall: false,
        cpu: None,
    }
}

/// Run the plant on an opened bus. `config_text` is stored with a recording for replay.
pub fn run(
    cfg: &Config,
    config_text: &str,
    open: OpenBus,
    o: &RunOptions,
) -> Result<RunOutcome, RunError> {
    let OpenBus {
        bus,
        runtime,
        transport,
        io_warnings,
        fixed_source,
    } = open;
    if let Some(a) = match &bus {
        AnyBus::Server(s) => Some(s.local_addr()),
        _ => None,
    } {
        // Machine-readable line for scripts and tests (port 0 picks a free port).
        println!("socketcand listening on {a} (bus hoist0)");
    }
    let describe = bus.describe();
    let server_stats = match &bus {
        AnyBus::Server(s) => Some(s.stats.clone()),
        _ => None,
    };
    let counters = Arc::new(Counters::default());
    let (pipe, mut sink) = stats_channel();
    let (recorder, rec_thread) = match &o.record {
        Some(dir) => {
            let (r, h) = start_recording(dir, cfg, config_text, o.force, &counters)?;
            // Lockstep has no deadline to protect: never lose a record there.
            (Some(if o.lockstep { r.lossless() } else { r }), Some(h))
        }
        None => (None, None),
    };
    let hooks = match &o.scenario {
        Some(s) => {
            s.check_against(cfg)?;
            Some(EventEngine::from_scenario(s))
        }
        None => None,
    };
    let settings =
        LoopSettings::from_config(cfg, transport, o.lockstep).with_fixed_source(fixed_source);
    let mut lp = HilLoop::new(cfg, settings, bus, hooks, counters.clone(), pipe, recorder);
    // Operators inject through the unix socket and the console: one channel, one path.
    let injector = if o.inject_socket.is_some() || o.console.is_some() {
        let (injector, live) = crate::scenario::live::channel(cfg);
        lp.set_injections(live.rx, live.acks);
        Some(injector)
    } else {
        None
    };
    if let (Some(p), Some(inj)) = (&o.inject_socket, &injector) {
        crate::scenario::live::listen(p, inj.clone()).map_err(|source| RunError::Inject {
            path: p.display().to_string(),
            source,
        })?;
        tracing::info!(socket = %p.display(), "live fault injection: hoistsim inject --socket {} KIND [key=value ...]", p.display());
    }
    let snapshot = lp.snapshot();
    let _console = match &o.console {
        Some(co) => Some(start_console(
            co,
            crate::console::ConsoleSources {
                cell: snapshot.clone(),
                counters: counters.clone(),
                info: crate::console::info::Info::new(cfg, o.scenario.as_ref()),
                injector: injector.clone(),
                trip: None,
            },
        )?),
        None => None,
    };
    let mode = if o.lockstep { "lockstep" } else { "realtime" };
    let wd_ms = watchdog_ms(cfg, transport);
    tracing::info!(bus = %describe, mode, rate_hz = o.rate_hz, model = %lp.model().label(), "plant ready: Ready state, safety brake applied, waiting for the first valid DriveCommand");
    if o.lockstep {
        tracing::info!(
            silence_s = cfg.hil.lockstep_silence_s,
            "watchdog in force: lockstep, wall-clock silence"
        );
    } else {
        tracing::info!(
            watchdog_ms = wd_ms,
            transport = transport.name(),
            max_stall_ms = cfg.hil.max_stall_ms,
            stall_policy = ?cfg.hil.stall_policy,
            "watchdog in force"
        );
    }
    let pacing = pacer_config(cfg);
    let silence = Duration::from_secs_f64(cfg.hil.lockstep_silence_s);
    let (spin, lock, rt_opts) = (o.spin_us * 1000, o.lockstep, o.rt.clone());
    let when = StopWhen {
        max_ticks: o.duration_s.map(|d| (d * o.rate_hz).round() as u64),
        safe_and_held_s: o.exit_on_safe_stop_s,
    };
    let stop = o.stop.clone();
    let handle = std::thread::Builder::new()
        .name("hoistsim-rt".into())
        .spawn(move || -> (HilLoop<AnyBus, Option<EventEngine>>, RtSetup) {
            let setup = setup_current_thread(&rt_opts);
            let clock = MonotonicClock;
            if !lock || run_lockstep(&mut lp, &clock, silence, &stop, when) == LockstepEnd::Silence
            {
                // Real time, or the lockstep controller went silent: the watchdog tripped;
                // keep the plant alive in real time.
                run_realtime(&mut lp, &clock, pacing, spin, &stop, when);
            }
            lp.finish();
            (lp, setup)
        })
        .map_err(|e| RunError::Thread(format!("starting the real-time thread: {e}")))?;

    let mut status = StatusLine::new(o.status_every_s);
    let mut stats_log = StatsLog::open(o)?;
    let mut warn = Warnings::default();
    let mut last_trips = 0u64;
    let mut last_source_changes = 0u64;
    let mut window = PhaseHists::new();
    while !handle.is_finished() {
        std::thread::sleep(Duration::from_millis(50));
        sink.drain(&mut window);
        status.maybe_print(&snapshot, &counters, server_stats.as_deref(), &mut window);
        if let Some(l) = stats_log.as_mut() {
            l.maybe_write(&mut sink, &counters)?;
        }
        let trips = Counters::get(&counters.supervision_trips);
        if trips > last_trips {
            last_trips = trips;
            if let Some((f, t_s, value)) = snapshot.read().and_then(|v| latest_trip(&v)) {
                tracing::warn!(
                    function = f.name(),
                    t_s,
                    value,
                    unit = f.unit(),
                    total = trips,
                    "supervision trip"
                );
            }
        }
        warn.maybe_log(&counters);
        let changes = Counters::get(&counters.command_source_changes);
        if changes > last_source_changes {
            last_source_changes = changes;
            tracing::warn!(
                client = Counters::get(&counters.command_source),
                changes,
                "audit: command source is now this client (its connection is logged above); commands from any other client are rejected"
            );
        }
    }
    let (mut lp, setup) = handle
        .join()
        .map_err(|_| RunError::Thread("the real-time thread panicked".into()))?;
    for w in &setup.warnings {
        tracing::warn!("{w}");
    }
    if let Ok(mut w) = io_warnings.lock() {
        w.sort();
        w.dedup();
        for w in w.iter() {
            tracing::warn!("socketcand I/O threads: {w}");
        }
    }
    sink.drain(&mut window);
    lp.close_recorder();
    let recording_error = join_recorder(rec_thread)?;
    let mut report = Report::new(mode, o.rate_hz, &sink.total, &counters, setup)
        .with_watchdog(if o.lockstep { 0.0 } else { wd_ms }, transport.name());
    if let AnyBus::Server(s) = lp.bus() {
        report = report.with_server(&s.stats, s.clients(), &counters);
    }
    let scenario = o
        .scenario
        .as_ref()
        .map(|s| crate::scenario::runner::report_of(s, cfg, &lp));
    if let Some(p) = &o.inject_socket {
        let _ = std::fs::remove_file(p);
    }
    if let Some(p) = &o.stats_json {
        std::fs::write(
            p,
            serde_json::to_string_pretty(&report).expect("report serialises") + "\n",
        )
        .map_err(|source| RunError::Stats {
            path: p.display().to_string(),
            source,
        })?;
    }
    drop(runtime);
    Ok(RunOutcome {
        report,
        final_out: *lp.outputs(),
        fault: lp.fault(),
        watchdog_tripped: lp.latch_state().watchdog_fault,
        events: lp.log().iter().copied().collect(),
        scenario,
        recording_error,
    })
}

/// The live status line: the last window's lateness percentiles, stalls and overruns.
struct StatusLine {
    every: Duration,
    last: Instant,
    prev: [u64; 5],
}

impl StatusLine {
    fn new(every_s: f64) -> Self {
        Self {
            every: Duration::from_secs_f64(every_s.max(0.0)),
            last: Instant::now(),
            prev: [0; 5],
        }
    }
    fn maybe_print(
        &mut self,
        snapshot: &crate::rt::snapshot::SnapshotCell,
        c: &Counters,
        server: Option<&crate::can::socketcand::ServerStats>,
        window: &mut PhaseHists,
    ) {
        if self.every.is_zero() || self.last.elapsed() < self.every {
            return;
        }
        self.last = Instant::now();
        let s = snapshot.read().unwrap_or_default();
        let g = Counters::get;
        let now = [
            g(&c.overruns),
            g(&c.catch_up_ticks),
            g(&c.stalls),
            g(&c.frames_rx),
            g(&c.rejected),
        ];
        let d: Vec<u64> = now.iter().zip(&self.prev).map(|(a, b)| a - b).collect();
        self.prev = now;
        let lat = Percentiles::of(&window.lateness);
        let gap = Percentiles::of(&window.command_gap);
        window.reset();
        let srv = server
            .map(|st| {
                let g =
                    |a: &std::sync::atomic::AtomicU64| a.load(std::sync::atomic::Ordering::Relaxed);
                format!(
                    " | clients {} refused {} dropped {}",
                    g(&st.clients_now),
                    g(&st.refused),
                    g(&st.to_plant_dropped) + g(&st.slow_clients_dropped)
                )
            })
            .unwrap_or_default();
        tracing::info!(
            "t={:7.2}s {:9} cabin1 {:8.3} m {:+6.2} m/s | T1 wheel {:7.1} kN | torque {:8.1} kNm | late p50/p99/max {:.0}/{:.0}/{:.0} us | cmd gap max {:.1} ms | overruns {} catch-up {} stalls {} | rx {} rej {}{}",
            s.t_s,
            ["?", "Ready", "Running", "SafeState", "Fault"].get(s.mode as usize).unwrap_or(&"?"),
            s.cabin_depth_m[0],
            -s.cabin_velocity_m_s[0],
            s.tension_drum_n[0] / 1e3,
            s.drive_torque_nm / 1e3,
            lat.p50_us,
            lat.p99_us,
            lat.max_us,
            gap.max_us / 1e3,
            d[0],
            d[1],
            d[2],
            d[3],
            d[4],
            srv,
        );
    }
}

/// `--stats-log`: one JSON line of interval statistics per interval.
struct StatsLog {
    w: std::io::BufWriter<std::fs::File>,
    path: String,
    every_s: f64,
    last: Instant,
    started: Instant,
    prev: [u64; 8],
}

impl StatsLog {
    fn open(o: &RunOptions) -> Result<Option<Self>, RunError> {
        let Some(p) = &o.stats_log else {
            return Ok(None);
        };
        let path = p.display().to_string();
        let err = |source| RunError::Stats {
            path: path.clone(),
            source,
        };
        let f = std::fs::File::create(p).map_err(err)?;
        let mut l = Self {
            w: std::io::BufWriter::new(f),
            path: path.clone(),
            every_s: o.stats_every_s,
            last: Instant::now(),
            started: Instant::now(),
            prev: [0; 8],
        };
        l.line(
            serde_json::json!({"t_s": 0.0, "rss_kb": crate::rt::stats::rss_kb(), "start": true}),
        )?;
        Ok(Some(l))
    }
    fn line(&mut self, v: serde_json::Value) -> Result<(), RunError> {
        use std::io::Write;
        let r = writeln!(self.w, "{v}").and_then(|_| self.w.flush());
        r.map_err(|source| RunError::Stats {
            path: self.path.clone(),
            source,
        })
    }
    fn maybe_write(
        &mut self,
        sink: &mut crate::rt::stats::StatsSink,
        c: &Counters,
    ) -> Result<(), RunError> {
        if self.last.elapsed().as_secs_f64() < self.every_s {
            return Ok(());
        }
        self.last = Instant::now();
        let (lat, step) = sink.take_interval();
        let g = Counters::get;
        let now = [
            g(&c.ticks),
            g(&c.overruns),
            g(&c.frames_rx),
            g(&c.frames_tx),
            g(&c.tx_dropped),
            g(&c.record_dropped),
            g(&c.catch_up_ticks),
            g(&c.stalls),
        ];
        let d: Vec<u64> = now.iter().zip(&self.prev).map(|(a, b)| a - b).collect();
        self.prev = now;
        self.line(serde_json::json!({
            "t_s": self.started.elapsed().as_secs_f64(),
            "ticks": d[0], "overruns": d[1], "frames_rx": d[2], "frames_tx": d[3],
            "tx_dropped": d[4], "record_dropped": d[5], "catch_up_ticks": d[6], "stalls": d[7],
            "missed_cycles_total": g(&c.missed_cycles),
            "catch_up_ticks_total": g(&c.catch_up_ticks),
            "stalls_total": g(&c.stalls),
            "max_stall_ms": g(&c.max_stall_ns) as f64 / 1e6,
            "watchdog_trips_total": g(&c.watchdog_trips),
            "supervision_trips_total": g(&c.supervision_trips),
            "lateness_us": {"p50": lat.p50_us, "p99": lat.p99_us, "p999": lat.p999_us, "max": lat.max_us},
            "step_us": {"p50": step.p50_us, "p99": step.p99_us, "max": step.max_us},
            "rss_kb": crate::rt::stats::rss_kb(),
        }))
    }
}

/// Rate-limited warnings: at most one line per counter per second, summing what happened
/// between.
#[derive(Default)]
struct Warnings {
    last: Option<Instant>,
    prev: [u64; 8],
    prev_rej: [u64; Reject::ALL.len()],
}

impl Warnings {
    fn maybe_log(&mut self, c: &Counters) {
        if self
            .last
            .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
        {
            return;
        }
        self.last = Some(Instant::now());
        let g = Counters::get;
        let now = [
            g(&c.overruns),
            g(&c.stalls),
            g(&c.tx_dropped),
            g(&c.bus_errors),
            g(&c.watchdog_trips),
            g(&c.record_dropped),
            g(&c.saturated_signals),
            g(&c.injections_refused),
        ];
        let names = [
            "overruns",
            "stalls",
            "tx_dropped",
            "bus_errors",
            "watchdog_trips",
            "record_dropped",
            "saturated_signals",
            "injections_refused",
        ];
        for i in 0..now.len() {
            if now[i] > self.prev[i] {
                if names[i] == "stalls" {
                    tracing::warn!(
                        new = now[i] - self.prev[i],
                        total = now[i],
                        max_stall_ms = g(&c.max_stall_ns) as f64 / 1e6,
                        "the loop stalled (host stall, SIGSTOP or debugger): timing invalid"
                    );
                } else {
                    tracing::warn!(
                        counter = names[i],
                        new = now[i] - self.prev[i],
                        total = now[i],
                        "loop counter increased"
                    );
                }
            }
        }
        self.prev = now;
        for (i, r) in Reject::ALL.iter().enumerate() {
            let v = g(&c.rejected_by_kind[i]);
            if v > self.prev_rej[i] {
                tracing::warn!(
                    kind = r.name(),
                    new = v - self.prev_rej[i],
                    total = v,
                    "command frames rejected (not applied)"
                );
                self.prev_rej[i] = v;
            }
        }
    }
}

/// Start the console and say where it is: the URL with the token on stdout (for the operator
/// and for scripts), the view-only URL in the log.
pub fn start_console(
    o: &crate::console::ConsoleOptions,
    src: crate::console::ConsoleSources,
) -> Result<crate::console::Console, crate::console::ConsoleError> {
    let c = crate::console::start(o, src)?;
    println!("console: {}", c.url());
    tracing::info!(
        view_only = %c.view_url(),
        remote = o.allow_remote,
        "operator console serving (controls need the token in the URL above)"
    );
    Ok(c)
}

/// Scripted "as fast as possible" mode: the plant and the built-in reference controller in this
/// process over an in-memory bus, in virtual time (batch tests, CI). Optionally recorded.
pub fn run_fast(
    cfg: &Config,
    config_text: &str,
    record_dir: Option<&std::path::Path>,
    force: bool,
    after_done_ticks: u64,
) -> Result<RunOutcome, RunError> {
    let counters = Arc::new(Counters::default());
    let (pipe, mut sink) = stats_channel();
    let (recorder, rec_thread) = match record_dir {
        Some(dir) => {
            let (r, h) = start_recording(dir, cfg, config_text, force, &counters)?;
            (Some(r.lossless()), Some(h))
        }
        None => (None, None),
    };
    let (plant_bus, mut ctrl_bus) = crate::can::memory::MemoryBus::pair(256);
    let settings = LoopSettings::from_config(cfg, Transport::InProcess, true);
    let mut lp = HilLoop::new(
        cfg,
        settings,
        plant_bus,
        crate::rt::hooks::NoHooks,
        counters.clone(),
        pipe,
        recorder,
    );
    let mut ctrl = crate::controller::RefController::new(cfg);
    let limit = ((crate::model::motion_law(&cfg.trip).end_time_s() + 60.0) / cfg.sim.dt_s) as u64;
    crate::rt::virtual_time::run_virtual(
        &mut lp,
        &mut ctrl_bus,
        &mut ctrl,
        &crate::rt::clock::MonotonicClock,
        after_done_ticks,
        limit,
    );
    lp.finish();
    let mut window = PhaseHists::new();
    sink.drain(&mut window);
    lp.close_recorder();
    let recording_error = join_recorder(rec_thread)?;
    let report = Report::new(
        "fast",
        1.0 / cfg.sim.dt_s,
        &sink.total,
        &counters,
        RtSetup::default(),
    );
    Ok(RunOutcome {
        report,
        final_out: *lp.outputs(),
        fault: lp.fault(),
        watchdog_tripped: lp.latch_state().watchdog_fault,
        events: lp.log().iter().copied().collect(),
        scenario: None,
        recording_error,
    })
}

/// The supervision function that tripped last in a live view: (function, time, value).
pub fn latest_trip(
    v: &crate::rt::snapshot::LiveView,
) -> Option<(crate::plant::hoist::supervision::Function, f64, f64)> {
    use crate::plant::hoist::supervision::FUNCTIONS;
    FUNCTIONS
        .iter()
        .enumerate()
        .filter(|(i, _)| v.trip_t_s[*i].is_finite())
        .max_by(|a, b| v.trip_t_s[a.0].total_cmp(&v.trip_t_s[b.0]))
        .map(|(i, f)| (*f, v.trip_t_s[i], v.trip_value[i]))
}
