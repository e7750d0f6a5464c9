//! `hoistsim run`: the plant on a bus at a fixed rate (real time) or in lockstep.
//!
//! Threads: the real-time thread runs the loop (no allocation, no formatting after warm-up);
//! this thread merges statistics, prints the live status line and the rate-limited warnings;
//! a tokio runtime serves socketcand clients (with the same real-time scheduling as the loop,
//! one priority below, when `--fifo` is given); the recorder writes files.
//!
//! The bus is opened (a socketcand port bound) by [`super::bus::open_bus`] before anything
//! else starts, so a taken port fails at once.

use super::bus::{Access, OpenBus, PeerArg};
use super::error::RunError;
use super::monitor::{latest_trip, StatsLog, StatusLine, Warnings};
use super::outcome::{Interruption, RunOutcome};
use crate::can::any::{AnyBus, BusSpec};
use crate::can::Bus;
use crate::config::Config;
use crate::model::settings::{LoopSettings, Transport};
use crate::rt::record;
use crate::rt::sched::{setup_current_thread, RtOptions, RtSetup};
use crate::rt::session::{BusDriver, Driver, Session, Virtual};
use crate::rt::stats::{Counters, PhaseHists, Report};
use crate::rt::stop::StopWhen;
use crate::scenario::EventEngine;
use std::path::PathBuf;
use std::time::Duration;

/// `hoistsim run CONFIG`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Config file.
    pub(crate) config: PathBuf,
    /// socketcand:HOST:PORT (serve), socketcan:IFACE, or null.
    #[arg(long, default_value = "socketcand:127.0.0.1:29536")]
    pub(crate) bus: BusSpec,
    /// Tick rate; sets sim.dt_s = 1/rate (default: from the config).
    #[arg(long)]
    pub(crate) rate_hz: Option<f64>,
    /// Lockstep (virtual time): one tick per valid command frame.
    #[arg(long)]
    pub(crate) lockstep: bool,
    /// As fast as possible with the built-in reference controller in this process (no bus).
    #[arg(long, conflicts_with = "lockstep")]
    pub(crate) fast: bool,
    /// The codec on the bus: dbc (can-dbc/hoist.dbc) or canopen (CiA 402/406/404 nodes,
    /// docs/canopen.md); default: the config's hil.profile.
    #[arg(long, value_enum, conflicts_with = "fast")]
    pub(crate) profile: Option<crate::config::Profile>,
    /// Record frames, trace and inputs into this directory (replayable).
    #[arg(long)]
    pub(crate) record: Option<PathBuf>,
    /// Overwrite an existing recording in --record DIR.
    #[arg(long)]
    pub(crate) force: bool,
    /// Write loop statistics (JSON) here at exit.
    #[arg(long)]
    pub(crate) stats_json: Option<PathBuf>,
    /// Stop after this much simulated time, s.
    #[arg(long)]
    pub(crate) duration_s: Option<f64>,
    /// Exit once in the safe state with the drum held this long (simulated s).
    #[arg(long)]
    pub(crate) exit_on_safe_stop_s: Option<f64>,
    /// SCHED_FIFO priority for the loop thread (warns and continues if refused).
    #[arg(long)]
    pub(crate) fifo: Option<i32>,
    /// mlockall (warns and continues if refused).
    #[arg(long)]
    pub(crate) mlockall: bool,
    /// Pin the loop thread to this CPU.
    #[arg(long)]
    pub(crate) cpu: Option<usize>,
    /// Spin this long before each deadline, us.
    #[arg(long, default_value_t = 100)]
    pub(crate) spin_us: u64,
    /// Live status line period, s (0 = off).
    #[arg(long, default_value_t = 1.0)]
    pub(crate) status_every_s: f64,
    /// Run this scenario's events and expectations inside the loop (against whatever
    /// controller is on the bus); the report is printed at the end.
    #[arg(long)]
    pub(crate) scenario: Option<PathBuf>,
    /// Serve `hoistsim inject` on this unix socket (default: inject-PID.sock in the user's
    /// private runtime directory).
    #[arg(long)]
    pub(crate) inject_socket: Option<PathBuf>,
    /// Do not serve live injections.
    #[arg(long, conflicts_with = "inject_socket")]
    pub(crate) no_inject: bool,
    /// Append a JSON line of interval statistics (lateness percentiles, overruns, frames,
    /// RSS) to this file every --stats-every-s (soak runs).
    #[arg(long)]
    pub(crate) stats_log: Option<PathBuf>,
    /// Interval of --stats-log, s.
    #[arg(long, default_value_t = 60.0)]
    pub(crate) stats_every_s: f64,
    /// Let socketcand (and the console) listen on an address other than loopback (other
    /// hosts can then reach the plant: see README "Security").
    #[arg(long)]
    pub(crate) allow_remote: bool,
    /// Only this peer address may connect to socketcand (repeatable).
    #[arg(long, value_name = "IP")]
    pub(crate) allow_client: Vec<std::net::IpAddr>,
    /// Only this peer may ever command (IP, or IP:PORT): it alone gets client number 1,
    /// kept free for it; every other client's commands are rejected and counted.
    #[arg(long, value_name = "IP[:PORT]", alias = "command-client")]
    pub(crate) commander: Option<PeerArg>,
    /// The operator console.
    #[command(flatten)]
    pub(crate) console: super::ConsoleFlags,
}

/// Check a flag's value against its range.
fn flag_in(name: &str, v: f64, lo: f64, hi: f64, unit: &str) -> super::Result<()> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(super::Error::Usage(format!(
            "{name} {v:e}: must be in [{lo}, {hi}] {unit}"
        )))
    }
}

/// An output file's directory must exist now: a bad path fails before the run, not after it.
pub(crate) fn check_output_path(flag: &str, p: &std::path::Path) -> super::Result<()> {
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    if !dir.is_dir() {
        return Err(super::Error::Usage(format!(
            "{flag} {}: the directory {} does not exist",
            p.display(),
            dir.display()
        )));
    }
    Ok(())
}

/// Run the plant on a bus (or `--fast` with the reference controller in process); print the
/// statistics table, a scenario's report and the verdict.
pub fn exec(a: Args) -> super::Result<super::Ended> {
    let mut text = super::load_text(&a.config)?;
    let mut cfg = super::load(&a.config, None)?;
    if let Some(r) = a.rate_hz {
        flag_in("--rate-hz", r, 10.0, 100_000.0, "Hz")?;
        cfg.sim.dt_s = 1.0 / r;
        cfg.validate().map_err(|source| super::Error::Config {
            path: format!("{} with --rate-hz {r}", a.config.display()),
            source,
        })?;
        text = toml::to_string(&cfg).map_err(|e| super::Error::Usage(e.to_string()))?;
    }
    if let Some(p) = a.profile {
        cfg.hil.profile = p;
        cfg.validate().map_err(|source| super::Error::Config {
            path: format!("{} with --profile {p:?}", a.config.display()),
            source,
        })?;
        text = toml::to_string(&cfg).map_err(|e| super::Error::Usage(e.to_string()))?;
    }
    if let Some(d) = a.duration_s {
        flag_in("--duration-s", d, 1e-6, 1.0e6, "s")?;
    }
    if let Some(p) = &a.stats_json {
        check_output_path("--stats-json", p)?;
    }
    if let Some(p) = &a.stats_log {
        check_output_path("--stats-log", p)?;
    }
    let console = a.console.options(a.allow_remote)?;
    if a.fast {
        let o = run_fast_for(
            &cfg,
            &text,
            a.record.as_deref(),
            a.force,
            1000,
            a.duration_s,
        )?;
        let c = &o.final_out.cabin[0];
        println!(
            "fast run: {} ticks, cabin 1 at {:.3} m, {:+.3} m/s, drum held: {}",
            o.report.counters["ticks"], c.depth_m, c.velocity_m_s, o.final_out.drum_stuck
        );
        println!("{}", o.report.table());
        let mut v = super::verdict::of_run(&o, &super::verdict::Limits::of(&cfg), false);
        if let Some(p) = &a.stats_json {
            super::report::keep_json(p, &o.report, "the statistics", &mut v);
        }
        if let Some(dir) = &a.record {
            super::report::keep_stats(dir, &o.report, &mut v);
            super::report::keep_verdict(dir, &mut v);
        }
        return Ok(v.print());
    }
    let signals = install_signals().map_err(super::Error::io("installing the signal handlers"))?;
    if !a.lockstep {
        crate::model::cost::check_realtime(&cfg).map_err(super::Error::Usage)?;
    }
    let rt = RtOptions {
        fifo_priority: a.fifo,
        mlockall: a.mlockall,
        cpu: a.cpu,
    };
    let access = Access {
        allow_remote: a.allow_remote,
        allow: (!a.allow_client.is_empty()).then_some(a.allow_client.clone()),
        commander: a.commander.map(|c| c.0),
    };
    let open = super::bus::open_bus(&a.bus, &super::bus::io_thread_options(&rt), &access)?;
    let scenario = a
        .scenario
        .as_deref()
        .map(crate::scenario::Scenario::load)
        .transpose()?;
    let opts = RunOptions {
        rate_hz: 1.0 / cfg.sim.dt_s,
        lockstep: a.lockstep,
        record: a.record.clone(),
        force: a.force,
        stats_json: None,
        duration_s: a.duration_s,
        exit_on_safe_stop_s: a.exit_on_safe_stop_s,
        rt,
        spin_us: a.spin_us,
        status_every_s: a.status_every_s,
        scenario,
        inject_socket: (!a.no_inject).then(|| {
            a.inject_socket
                .clone()
                .unwrap_or_else(crate::scenario::socket::default_socket)
        }),
        stats_log: a.stats_log.clone(),
        stats_every_s: a.stats_every_s,
        signals,
        console,
    };
    let o = run(&cfg, &text, open, &opts)?;
    println!("{}", o.report.table());
    let mut v = super::verdict::of_run(&o, &super::verdict::Limits::of(&cfg), o.scenario.is_some());
    if let Some(r) = &o.scenario {
        print!("{}", r.text());
        v.merge(super::verdict::of_scenario(r));
    }
    if let Some(p) = &a.stats_json {
        super::report::keep_json(p, &o.report, "the statistics", &mut v);
    }
    if let Some(dir) = &opts.record {
        super::report::keep_stats(dir, &o.report, &mut v);
        super::report::keep_verdict(dir, &mut v);
    }
    if let Some(c) = &o.console {
        c.end(&v);
    }
    Ok(v.print())
}

/// Options of a run.
#[derive(Debug, Clone)]
pub(crate) struct RunOptions {
    /// Tick rate, Hz (sets dt = 1/rate).
    pub(crate) rate_hz: f64,
    /// Lockstep instead of real time.
    pub(crate) lockstep: bool,
    /// Record into this directory.
    pub(crate) record: Option<PathBuf>,
    /// Overwrite an existing recording there.
    pub(crate) force: bool,
    /// Write the statistics report here.
    pub(crate) stats_json: Option<PathBuf>,
    /// Stop after this much simulated time, s.
    pub(crate) duration_s: Option<f64>,
    /// Stop once safe and held this long (simulated s).
    pub(crate) exit_on_safe_stop_s: Option<f64>,
    /// Real-time thread options.
    pub(crate) rt: RtOptions,
    /// Spin this long before each deadline, us.
    pub(crate) spin_us: u64,
    /// Live status line period, s (0 = off).
    pub(crate) status_every_s: f64,
    /// A scenario whose events and expectations run inside the loop.
    pub(crate) scenario: Option<crate::scenario::Scenario>,
    /// Serve live injections (`hoistsim inject`) on this unix socket.
    pub(crate) inject_socket: Option<PathBuf>,
    /// Append one JSON line of interval statistics here every `stats_every_s` (soak runs).
    pub(crate) stats_log: Option<PathBuf>,
    /// Interval of `stats_log`, s (wall clock).
    pub(crate) stats_every_s: f64,
    /// Stops the run (signals, an embedding caller) and records the signal.
    pub(crate) signals: Signals,
    /// Serve the operator console (`--console ADDR`).
    pub(crate) console: Option<crate::console::ConsoleOptions>,
}

/// SIGINT and SIGTERM for a run: they set `stop` (the run then ends cleanly: statistics and
/// recording are written) and `signal` says which arrived (the verdict is INTERRUPTED).
pub(crate) type Signals = crate::rt::stop::Shutdown;

/// Catch SIGINT and SIGTERM from now on.
pub(crate) fn install_signals() -> std::io::Result<Signals> {
    let s = Signals::default();
    for sig in [libc::SIGINT, libc::SIGTERM] {
        signal_hook::flag::register_usize(sig, s.signal.clone(), sig as usize)?;
        signal_hook::flag::register(sig, s.stop.clone())?;
    }
    Ok(s)
}

/// Record the session into `dir` (refusing an existing recording unless `force`).
pub(crate) fn start_recording<B: Bus, H: crate::rt::hooks::TickHooks>(
    s: &mut Session<B, H>,
    dir: &std::path::Path,
    config_text: &str,
    force: bool,
    lossless: bool,
) -> Result<(), RunError> {
    s.record(dir, config_text, "hoist0", force, lossless)
        .map_err(|e| match e {
            record::StartError::Exists(m) => RunError::NotPermitted(format!(
                "{m} already holds a recording (pass --force to overwrite it)"
            )),
            record::StartError::Io(source) => RunError::Recording {
                path: dir.display().to_string(),
                source,
            },
        })
}

/// Run the plant on an opened bus. `config_text` is stored with a recording for replay.
pub(crate) fn run(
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
    let hooks = match &o.scenario {
        Some(s) => {
            s.check_against(cfg)?;
            Some(EventEngine::from_scenario(s))
        }
        None => None,
    };
    let settings = LoopSettings::of(cfg, transport, o.lockstep).with_fixed_source(fixed_source);
    let mut session = Session::new(crate::model::build(cfg), settings, bus, hooks);
    let counters = session.counters();
    // Operators inject through the unix socket and the console: one channel, one path.
    let injector = if o.inject_socket.is_some() || o.console.is_some() {
        let (injector, live) = crate::scenario::live::channel(cfg);
        session.injections(live.rx, live.acks);
        Some(injector)
    } else {
        None
    };
    let _served = match (&o.inject_socket, &injector) {
        (Some(p), Some(inj)) => {
            let served = crate::scenario::socket::listen(
                p,
                inj.clone(),
                crate::scenario::socket::PlantId::this(cfg.description.clone()),
            )
            .map_err(|source| RunError::Inject {
                path: p.display().to_string(),
                source,
            })?;
            tracing::info!(socket = %p.display(), "live fault injection: hoistsim inject KIND [key=value ...] (this plant: --pid {})", std::process::id());
            Some(served)
        }
        _ => None,
    };
    let snapshot = session.snapshot();
    let console = match &o.console {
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
    // The recording starts last, once nothing else can fail: a run refused at start leaves
    // no half recording behind. Lockstep has no deadline to protect: it never loses a record.
    if let Some(dir) = &o.record {
        start_recording(&mut session, dir, config_text, o.force, o.lockstep)?;
    }
    let mode = if o.lockstep { "lockstep" } else { "realtime" };
    let wd_ms = settings.watchdog_ms();
    tracing::info!(bus = %describe, mode, rate_hz = o.rate_hz, model = %session.plant().model().label(), "plant ready: Ready state, safety brake applied, waiting for the first valid DriveCommand");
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
    {
        let p = crate::model::params(cfg);
        let sup =
            crate::model::hoist::supervision(cfg, &p, crate::model::hoist::stop_depths_m(cfg, &p));
        tracing::info!(
            profile = cfg.supervision.profile.name(),
            slack_tension_n = sup.slack_n,
            overload_tension_n = sup.overload_n,
            "supervision in force (hoistsim check CONFIG reports the profile's rules)"
        );
    }
    let spin_ns = o.spin_us * 1000;
    let driver = if o.lockstep {
        BusDriver::Lockstep { spin_ns }
    } else {
        BusDriver::Realtime { spin_ns }
    };
    let when = StopWhen {
        max_ticks: o.duration_s.map(|d| (d * o.rate_hz).round() as u64),
        safe_and_held_s: o.exit_on_safe_stop_s,
    };
    let rt_opts = o.rt.clone();
    let mut running = session
        .spawn(driver, when, o.signals.clone(), move || {
            setup_current_thread(&rt_opts)
        })
        .map_err(|e| RunError::Thread(format!("starting the real-time thread: {e}")))?;

    let p = crate::model::params(cfg);
    let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
    let mut status = StatusLine::new(o.status_every_s, Some(target));
    let mut stats_log = StatsLog::open(o.stats_log.as_deref(), o.stats_every_s)?;
    let mut warn = Warnings::default();
    let mut last_trips = 0u64;
    let mut last_source_changes = 0u64;
    let mut window = PhaseHists::new();
    while !running.is_finished() {
        std::thread::sleep(Duration::from_millis(50));
        running.drain(&mut window);
        status.maybe_print(&snapshot, &counters, server_stats.as_deref(), &mut window);
        if let Some(l) = stats_log.as_mut() {
            l.maybe_write(running.sink_mut(), &counters)?;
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
        if status.folds_warnings() {
            warn.maybe_log(&counters, Some(&mut status));
        } else {
            warn.maybe_log(&counters, None);
        }
        let changes = Counters::get(&counters.command_source_changes);
        // Logged once the live view shows the change (it is published a few ticks later).
        let view = snapshot
            .read()
            .filter(|v| changes > last_source_changes && v.commander_changes >= changes);
        if let Some(v) = view {
            last_source_changes = v.commander_changes;
            if v.command_source != 0 {
                tracing::warn!(
                    client = v.command_source,
                    connection = v.command_conn,
                    changes,
                    "audit: client {} (connection #{}, its peer is in the connection log above) now holds command authority; commands from any other client are rejected",
                    v.command_source,
                    v.command_conn
                );
            } else {
                tracing::warn!(
                    changes,
                    "audit: nobody holds command authority now (the commander's session ended); the next commander must claim it while the plant is safe"
                );
            }
        }
    }
    super::terminal::finish();
    let ended = running.join().map_err(RunError::Thread)?;
    for w in &ended.setup.warnings {
        tracing::warn!("{w}");
    }
    if let Ok(mut w) = io_warnings.lock() {
        w.sort();
        w.dedup();
        for w in w.iter() {
            tracing::warn!("socketcand I/O threads: {w}");
        }
    }
    let lp = &ended.lp;
    let interrupted = ended.interrupted_by.map(|sig| Interruption::of(sig, lp));
    let mut report = Report::new(
        mode,
        o.rate_hz,
        &ended.sink.total,
        &counters,
        ended.setup.clone(),
    )
    .with_watchdog(if o.lockstep { 0.0 } else { wd_ms }, transport.name());
    if let AnyBus::Server(s) = lp.bus() {
        report = report.with_server(&s.stats, s.clients(), &counters);
    }
    let scenario = o
        .scenario
        .as_ref()
        .map(|s| crate::scenario::runner::report_of(s, lp));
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
        events: lp.log().iter().copied().collect(),
        scenario,
        recording_error: ended.recording_error.clone(),
        interrupted,
        console,
    })
}

/// Start the console and say where it is: the URL with the token on stdout (for the operator
/// and for scripts), the view-only URL in the log.
pub(crate) fn start_console(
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
    run_fast_for(cfg, config_text, record_dir, force, after_done_ticks, None)
}

/// [`run_fast`] ended after `duration_s` of plant time at the latest (`run --fast
/// --duration-s`), or at the trip's end as usual, whichever comes first.
pub(crate) fn run_fast_for(
    cfg: &Config,
    config_text: &str,
    record_dir: Option<&std::path::Path>,
    force: bool,
    after_done_ticks: u64,
    duration_s: Option<f64>,
) -> Result<RunOutcome, RunError> {
    let (plant_bus, mut ctrl_bus) = crate::can::memory::MemoryBus::pair(256);
    let settings = LoopSettings::of(cfg, Transport::InProcess, true).with_in_process_controller();
    let mut session = Session::new(
        crate::model::build(cfg),
        settings,
        plant_bus,
        crate::rt::hooks::NoHooks,
    );
    if let Some(dir) = record_dir {
        start_recording(&mut session, dir, config_text, force, true)?;
    }
    let counters = session.counters();
    let mut ctrl = crate::controller::RefController::new(cfg);
    let mut limit =
        ((crate::model::motion_law(&cfg.trip).end_time_s() + 60.0) / cfg.sim.dt_s) as u64;
    if let Some(d) = duration_s {
        limit = limit.min((d / cfg.sim.dt_s).round() as u64);
    }
    let ended = session.run(
        Driver::Virtual(Virtual {
            controller: &mut ctrl,
            bus: &mut ctrl_bus,
            force_publish: true,
            pace: false,
            hold: None,
            after_done_ticks: Some(after_done_ticks),
        }),
        StopWhen {
            max_ticks: Some(limit),
            safe_and_held_s: None,
        },
        &Signals::default(),
    );
    let lp = &ended.lp;
    let report = Report::new(
        "fast",
        1.0 / cfg.sim.dt_s,
        &ended.sink.total,
        &counters,
        RtSetup::default(),
    );
    Ok(RunOutcome {
        report,
        final_out: *lp.outputs(),
        events: lp.log().iter().copied().collect(),
        scenario: None,
        recording_error: ended.recording_error.clone(),
        interrupted: None,
        console: None,
    })
}
