//! `hoistsim run`: the plant on a bus at a fixed rate (real time) or in lockstep.
//!
//! Threads: the real-time thread runs the loop (no allocation, no formatting after warm-up);
//! this thread merges statistics, prints the live status line and the rate-limited warnings;
//! a tokio runtime serves socketcand clients; the recorder writes files.

use crate::can::any::{AnyBus, BusSpec};
use crate::can::command::Reject;
use crate::can::Bus;
use crate::config::Config;
use crate::rt::hil::{publish_every, run_lockstep, run_realtime, HilLoop, LockstepEnd, StopWhen};
use crate::rt::record;
use crate::rt::sched::{setup_current_thread, RtOptions, RtSetup};
use crate::rt::stats::{stats_channel, Counters, Report};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Options of a run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Bus.
    pub bus: BusSpec,
    /// Tick rate, Hz (sets dt = 1/rate).
    pub rate_hz: f64,
    /// Lockstep instead of real time.
    pub lockstep: bool,
    /// Record into this directory.
    pub record: Option<PathBuf>,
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
}

/// A run that could not start.
#[derive(Debug, Error)]
pub enum RunError {
    /// The bus.
    #[error("bus {spec}: {message}")]
    Bus {
        /// The spec.
        spec: String,
        /// What went wrong.
        message: String,
    },
    /// Files.
    #[error("recording: {0}")]
    Io(#[from] std::io::Error),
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
    /// The scenario report, if a scenario ran.
    pub scenario: Option<crate::scenario::report::ScenarioReport>,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Make SIGINT/SIGTERM stop the loop cleanly (statistics and recording are written).
pub fn install_signal_handlers() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// The global stop flag (set by signals or by an embedding caller such as `demo`).
pub fn stop_flag() -> &'static AtomicBool {
    &STOP
}

fn open_bus(spec: &BusSpec, rt: &tokio::runtime::Runtime) -> Result<AnyBus, RunError> {
    let err = |m: String| RunError::Bus {
        spec: format!("{spec:?}"),
        message: m,
    };
    match spec {
        BusSpec::Socketcand(addr) => {
            let bind = addr.parse().map_err(|e| {
                err(format!(
                    "{addr}: {e} (give an IP address, e.g. 127.0.0.1:29536)"
                ))
            })?;
            let cfg = crate::can::socketcand::ServerConfig {
                bind,
                ..Default::default()
            };
            let bus = crate::can::socketcand::start(rt.handle(), cfg)
                .map_err(|e| err(format!("cannot listen on {addr}: {e}")))?;
            Ok(AnyBus::Server(bus))
        }
        #[cfg(all(target_os = "linux", feature = "socketcan"))]
        BusSpec::SocketCan(iface) => crate::can::socketcan_bus::open(iface)
            .map(AnyBus::SocketCan)
            .map_err(|e| err(e.to_string())),
        #[cfg(not(all(target_os = "linux", feature = "socketcan")))]
        BusSpec::SocketCan(iface) => Err(err(crate::can::socketcan_bus::open(iface)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default())),
        BusSpec::Null => Ok(AnyBus::Null),
    }
}

/// Run the plant. `config_text` is stored with a recording for replay.
pub fn run(cfg: &Config, config_text: &str, o: &RunOptions) -> Result<RunOutcome, RunError> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("hoistsim-io")
        .enable_all()
        .build()?;
    let bus = open_bus(&o.bus, &rt)?;
    if let AnyBus::Server(s) = &bus {
        // Machine-readable line for scripts and tests (port 0 picks a free port).
        println!("socketcand listening on {} (bus hoist0)", s.local_addr());
    }
    let describe = bus.describe();
    let counters = Arc::new(Counters::default());
    let (pipe, mut sink) = stats_channel();
    let plant_model = crate::plant::Model::new(cfg);
    let (recorder, rec_thread) = match &o.record {
        Some(dir) => {
            let e0 = plant_model.initial_state().initial_mechanical_j;
            let (r, h) = record::start(dir, config_text, "hoist0", e0, 1 << 16, counters.clone())?;
            (Some(r), Some(h))
        }
        None => (None, None),
    };
    let mut lp = HilLoop::new(
        cfg,
        bus,
        counters.clone(),
        pipe,
        recorder,
        publish_every(cfg, o.lockstep),
    );
    if let Some(s) = &o.scenario {
        s.check_against(cfg).map_err(|e| RunError::Bus {
            spec: "scenario".into(),
            message: e.to_string(),
        })?;
        lp.events = crate::scenario::EventEngine::from_scenario(s);
    }
    if let Some(p) = &o.inject_socket {
        lp.inject_rx = Some(
            crate::rt::inject::listen(p, cfg).map_err(|e| RunError::Bus {
                spec: format!("inject socket {}", p.display()),
                message: e.to_string(),
            })?,
        );
        tracing::info!(socket = %p.display(), "live fault injection: hoistsim inject --socket {} KIND [key=value ...]", p.display());
    }
    let snapshot = lp.snapshot.clone();
    let mode = if o.lockstep { "lockstep" } else { "realtime" };
    tracing::info!(bus = %describe, mode, rate_hz = o.rate_hz, model = %lp.model.label(), "plant ready: Ready state, safety brake applied, waiting for the first valid DriveCommand");
    let (rate, spin, lock, rt_opts) = (o.rate_hz, o.spin_us * 1000, o.lockstep, o.rt.clone());
    let when = StopWhen {
        max_ticks: o.duration_s.map(|d| (d * rate).round() as u64),
        safe_and_held_s: o.exit_on_safe_stop_s,
    };
    let handle = std::thread::Builder::new()
        .name("hoistsim-rt".into())
        .spawn(move || -> (HilLoop<AnyBus>, RtSetup) {
            let setup = setup_current_thread(&rt_opts);
            if lock {
                if run_lockstep(&mut lp, &STOP, when) == LockstepEnd::Silence {
                    // The controller went silent: the watchdog tripped; keep the plant alive in real time.
                    run_realtime(&mut lp, rate, spin, &STOP, when);
                }
            } else {
                run_realtime(&mut lp, rate, spin, &STOP, when);
            }
            lp.finish();
            (lp, setup)
        })?;

    // Statistics, status line and rate-limited warnings, off the real-time thread.
    let mut last_status = Instant::now();
    let mut last = [0u64; 7];
    let mut last_trips = 0u64;
    let mut stats_log = match &o.stats_log {
        Some(p) => Some(std::io::BufWriter::new(std::fs::File::create(p)?)),
        None => None,
    };
    let started = Instant::now();
    let mut last_log = Instant::now();
    let mut last_log_counts = [0u64; 6];
    if let Some(w) = stats_log.as_mut() {
        use std::io::Write;
        writeln!(
            w,
            "{}",
            serde_json::json!({"t_s": 0.0, "rss_kb": crate::rt::stats::rss_kb(), "start": true})
        )?;
        w.flush()?;
    }
    let mut last_rej = [0u64; 10];
    let mut last_warn = Instant::now();
    while !handle.is_finished() {
        std::thread::sleep(Duration::from_millis(50));
        let interval = sink.drain();
        let c = &counters;
        let now = [
            Counters::get(&c.overruns),
            Counters::get(&c.tx_dropped),
            Counters::get(&c.bus_errors),
            Counters::get(&c.watchdog_trips),
            Counters::get(&c.record_dropped),
            Counters::get(&c.saturated_signals),
            Counters::get(&c.injections_refused),
        ];
        if o.status_every_s > 0.0 && last_status.elapsed().as_secs_f64() >= o.status_every_s {
            last_status = Instant::now();
            let s = snapshot.lock().map(|g| *g).unwrap_or_default();
            let (p50, p99, max) = interval.unwrap_or((0, 0, 0));
            tracing::info!(
                "t={:7.2}s mode={} cabin1 {:8.3} m {:+6.2} m/s | T1 wheel {:7.1} kN cabin {:7.1} kN | T2 wheel {:7.1} kN | torque {:8.1} kNm | late p50/p99/max {:.0}/{:.0}/{:.0} us | rx {} tx {} rej {}",
                s.out.t_s,
                ["?", "Ready", "Running", "SafeState", "Fault"].get(s.mode as usize).unwrap_or(&"?"),
                s.out.cabin[0].depth_m,
                -s.out.cabin[0].velocity_m_s,
                s.out.branch[0].tension_drum_n / 1e3,
                s.out.branch[0].tension_cabin_n / 1e3,
                s.out.branch[1].tension_drum_n / 1e3,
                s.out.drive_torque_nm / 1e3,
                p50 as f64 / 1e3,
                p99 as f64 / 1e3,
                max as f64 / 1e3,
                Counters::get(&c.frames_rx),
                Counters::get(&c.frames_tx),
                Counters::get(&c.rejected),
            );
        }
        if let Some(w) = stats_log.as_mut() {
            if last_log.elapsed().as_secs_f64() >= o.stats_every_s {
                use std::io::Write;
                last_log = Instant::now();
                let (lat, step) = sink.take_interval();
                let g = |x: &std::sync::atomic::AtomicU64| Counters::get(x);
                let now_c = [
                    g(&c.ticks),
                    g(&c.overruns),
                    g(&c.frames_rx),
                    g(&c.frames_tx),
                    g(&c.tx_dropped),
                    g(&c.record_dropped),
                ];
                let d: Vec<u64> = now_c
                    .iter()
                    .zip(&last_log_counts)
                    .map(|(a, b)| a - b)
                    .collect();
                last_log_counts = now_c;
                writeln!(
                    w,
                    "{}",
                    serde_json::json!({
                        "t_s": started.elapsed().as_secs_f64(),
                        "ticks": d[0], "overruns": d[1], "frames_rx": d[2], "frames_tx": d[3],
                        "tx_dropped": d[4], "record_dropped": d[5],
                        "missed_cycles_total": g(&c.missed_cycles),
                        "catch_up_ticks_total": g(&c.catch_up_ticks),
                        "watchdog_trips_total": g(&c.watchdog_trips),
                        "lateness_us": {"p50": lat.p50_us, "p99": lat.p99_us, "p999": lat.p999_us, "max": lat.max_us},
                        "step_us": {"p50": step.p50_us, "p99": step.p99_us, "max": step.max_us},
                        "rss_kb": crate::rt::stats::rss_kb(),
                    })
                )?;
                w.flush()?;
            }
        }
        let trips = Counters::get(&c.supervision_trips);
        if trips > last_trips {
            last_trips = trips;
            let s = snapshot.lock().map(|g| *g).unwrap_or_default();
            if let Some(t) = s.last_trip {
                tracing::warn!(
                    function = t.function.name(),
                    t_s = t.t_s,
                    value = t.value,
                    unit = t.function.unit(),
                    total = trips,
                    "supervision trip"
                );
            }
        }
        // Warnings: at most one line per counter per second, summing what happened between.
        if last_warn.elapsed() >= Duration::from_secs(1) {
            let names = [
                "overruns",
                "tx_dropped",
                "bus_errors",
                "watchdog_trips",
                "record_dropped",
                "saturated_signals",
                "injections_refused",
            ];
            for i in 0..now.len() {
                if now[i] > last[i] {
                    tracing::warn!(
                        counter = names[i],
                        new = now[i] - last[i],
                        total = now[i],
                        "loop counter increased"
                    );
                }
            }
            last = now;
            for (i, r) in Reject::ALL.iter().enumerate() {
                let v = Counters::get(&c.rejected_by_kind[i]);
                if v > last_rej[i] {
                    tracing::warn!(
                        kind = r.name(),
                        new = v - last_rej[i],
                        total = v,
                        "command frames rejected (not applied)"
                    );
                    last_rej[i] = v;
                }
            }
            last_warn = Instant::now();
        }
    }
    let (mut lp, setup) = handle
        .join()
        .map_err(|_| std::io::Error::other("real-time thread panicked"))?;
    for w in &setup.warnings {
        tracing::warn!("{w}");
    }
    sink.drain();
    drop(lp.recorder.take());
    if let Some(h) = rec_thread {
        match h.join() {
            Ok(r) => {
                r?;
            }
            Err(_) => return Err(std::io::Error::other("recorder thread panicked").into()),
        }
    }
    let report = Report::new(mode, rate, &sink.total, &counters, setup);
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
        )?;
    }
    drop(rt);
    Ok(RunOutcome {
        report,
        final_out: lp.state.out,
        fault: lp.sup.fault,
        watchdog_tripped: lp.sup.watchdog_fault,
        scenario,
    })
}

/// Scripted "as fast as possible" mode: the plant and the built-in reference controller in this
/// process over an in-memory bus, in lockstep (batch tests, CI). Optionally recorded.
pub fn run_fast(
    cfg: &Config,
    config_text: &str,
    record_dir: Option<&std::path::Path>,
    after_done_ticks: u64,
) -> Result<RunOutcome, RunError> {
    let counters = Arc::new(Counters::default());
    let (pipe, mut sink) = stats_channel();
    let (recorder, rec_thread) = match record_dir {
        Some(dir) => {
            let e0 = crate::plant::Model::new(cfg)
                .initial_state()
                .initial_mechanical_j;
            let (r, h) = record::start(dir, config_text, "hoist0", e0, 1 << 16, counters.clone())?;
            (Some(r), Some(h))
        }
        None => (None, None),
    };
    let (plant_bus, mut ctrl_bus) = crate::can::memory::MemoryBus::pair(256);
    let mut lp = HilLoop::new(cfg, plant_bus, counters.clone(), pipe, recorder, 1);
    let mut ctrl = crate::controller::RefController::new(cfg);
    let limit = ((crate::plant::motion::MotionLaw::from_trip(&cfg.trip).end_time_s() + 60.0)
        / cfg.sim.dt_s) as u64;
    crate::rt::hil::run_with_controller(&mut lp, &mut ctrl_bus, &mut ctrl, after_done_ticks, limit);
    lp.finish();
    sink.drain();
    drop(lp.recorder.take());
    if let Some(h) = rec_thread {
        h.join()
            .map_err(|_| std::io::Error::other("recorder thread panicked"))??;
    }
    let report = Report::new(
        "fast",
        1.0 / cfg.sim.dt_s,
        &sink.total,
        &counters,
        RtSetup::default(),
    );
    Ok(RunOutcome {
        report,
        final_out: lp.state.out,
        fault: lp.sup.fault,
        watchdog_tripped: lp.sup.watchdog_fault,
        scenario: None,
    })
}
