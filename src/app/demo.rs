//! `hoistsim demo`: the main job on a fresh machine. The plant serves socketcand on
//! 127.0.0.1 (bound before anything starts), the reference controller runs as a second
//! process and closes the loop over CAN frames, a live status line shows the trip, and a
//! verdict, a summary table and a PNG plot end it. No CAN hardware, no vcan, no root needed
//! (as root it takes SCHED_FIFO, mlockall and a CPU each for plant and controller).

use super::bus::{io_thread_options, open_bus, pass_stream, Access, CommanderSocket};
use super::child::ChildGuard;
use super::run::{run, RunOptions};
use super::verdict::{self, Verdict};
use super::{Error, Result};
use crate::can::any::BusSpec;
use crate::record::trace;
use crate::rt::latch::Mode;
use crate::rt::log::{LoopEvent, LoopEventKind};
use crate::rt::sched::RtOptions;
use crate::sim::plot;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// `hoistsim demo [CONFIG]`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Config file.
    #[arg(default_value = "config/paper-case2-damped.toml")]
    pub(crate) config: PathBuf,
    /// Lockstep (as fast as the processes exchange frames) instead of real time.
    #[arg(long)]
    pub(crate) lockstep: bool,
    /// socketcand TCP port on 127.0.0.1.
    #[arg(long, default_value_t = 29536)]
    pub(crate) port: u16,
    /// Output directory.
    #[arg(long, default_value = "out/demo")]
    pub(crate) out: PathBuf,
    /// Do not ask for real-time scheduling (SCHED_FIFO, mlockall, CPU pinning).
    #[arg(long)]
    pub(crate) no_rt: bool,
    /// The codec on the bus: dbc, or canopen (the reference controller is then a CANopen
    /// master; docs/canopen.md). Default: the config's hil.profile.
    #[arg(long, value_enum)]
    pub(crate) profile: Option<crate::config::Profile>,
    /// The operator console.
    #[command(flatten)]
    pub(crate) console: super::ConsoleOnlyFlags,
}

/// The main job: plant on socketcand + the reference controller as a second process, a
/// full trip closed over CAN, live status, summary table, plot and verdict.
pub fn exec(a: Args) -> Result<super::Ended> {
    let console = a.console.options()?;
    let signals =
        super::run::install_signals().map_err(Error::io("installing the signal handlers"))?;
    let d = demo(&DemoOptions {
        config: a.config,
        lockstep: a.lockstep,
        port: a.port,
        out: a.out.clone(),
        signals,
        realtime_scheduling: !a.no_rt,
        profile: a.profile,
        console,
    })?;
    println!("{}", d.summary);
    let rec = a.out.join("recording");
    let mut v = d.verdict;
    if rec.join(crate::record::META).exists() {
        super::report::keep_verdict(&rec, &mut v);
        let _ = std::fs::copy(
            a.out.join("stats.json"),
            rec.join(super::report::STATS_FILE),
        );
    }
    println!("wrote {} (recording/, stats.json, demo.png; `hoistsim report {}` makes the run's HTML page)", a.out.display(), rec.display());
    if let Some(c) = &d.console {
        c.end(&v);
    }
    Ok(v.print())
}

/// Demo options.
#[derive(Debug, Clone)]
pub(crate) struct DemoOptions {
    /// Config file.
    pub(crate) config: PathBuf,
    /// Lockstep (as fast as the two processes can exchange frames) instead of real time.
    pub(crate) lockstep: bool,
    /// TCP port of the socketcand server.
    pub(crate) port: u16,
    /// Output directory (recording, statistics, plot).
    pub(crate) out: PathBuf,
    /// Signals (they stop the demo: INTERRUPTED).
    pub(crate) signals: super::run::Signals,
    /// Ask for real-time scheduling (SCHED_FIFO, mlockall, one CPU each).
    pub(crate) realtime_scheduling: bool,
    /// The codec, when not the config's.
    pub(crate) profile: Option<crate::config::Profile>,
    /// Serve the operator console.
    pub(crate) console: Option<crate::console::ConsoleOptions>,
}

/// What the demo reports.
pub(crate) struct DemoOutcome {
    /// Summary text (table, loop statistics).
    pub(crate) summary: String,
    /// The verdict.
    pub(crate) verdict: Verdict,
    /// The console, if one served the demo (it shows the verdict when told).
    pub(crate) console: Option<crate::console::Console>,
}

/// The scheduling the demo asks for: plant loop FIFO 80 with memory locked on the last CPU,
/// its I/O one below, the controller FIFO 70 on CPU 0 (with one CPU: no pinning).
fn demo_scheduling() -> (RtOptions, Vec<String>) {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let plant = RtOptions {
        fifo_priority: Some(80),
        mlockall: true,
        cpu: (cpus > 1).then_some(cpus - 1),
    };
    let mut ctrl = vec!["--fifo".to_string(), "70".to_string()];
    if cpus > 1 {
        ctrl.extend(["--cpu".to_string(), "0".to_string()]);
    }
    (plant, ctrl)
}

fn describe(s: &crate::rt::sched::RtSetup) -> String {
    let mut parts = Vec::new();
    parts.push(match s.fifo_priority {
        Some(p) => format!("SCHED_FIFO {p}"),
        None => "normal scheduling".into(),
    });
    if s.memory_locked {
        parts.push("memory locked".into());
    }
    if let Some(c) = s.cpu {
        parts.push(format!("CPU {c}"));
    }
    parts.join(", ")
}

/// Run the demo.
pub(crate) fn demo(o: &DemoOptions) -> Result<DemoOutcome> {
    let config_err = |source| Error::Config {
        path: o.config.display().to_string(),
        source,
    };
    let text = super::read_config_text(&o.config).map_err(config_err)?;
    let mut cfg = crate::model::parse_config(&text).map_err(config_err)?;
    if let Some(p) = o.profile {
        // The controller process reads the same config, so it speaks the same profile.
        cfg.hil.profile = p;
        cfg.validate().map_err(config_err)?;
    }
    let cfg_text = toml::to_string(&cfg).expect("a validated config serialises");
    std::fs::create_dir_all(&o.out).map_err(Error::io(format!("creating {}", o.out.display())))?;
    let cfg_path = o.out.join("demo-config.toml");
    std::fs::write(&cfg_path, &cfg_text)
        .map_err(Error::io(format!("writing {}", cfg_path.display())))?;
    let addr = format!("127.0.0.1:{}", o.port);
    let (plant_rt, ctrl_rt) = if o.realtime_scheduling && !o.lockstep {
        demo_scheduling()
    } else {
        (RtOptions::default(), Vec::new())
    };
    // The controller's connection is bound first and pinned as the plant's only commander:
    // no other local process can take the hoist (its commands are rejected and counted).
    let commander =
        CommanderSocket::bind().map_err(Error::io("binding the controller's socket"))?;
    if !o.lockstep {
        crate::model::cost::check_realtime(&cfg).map_err(Error::Usage)?;
    }
    // Bind the plant's port: a taken port fails here, before a controller could reach
    // someone else's plant.
    let open = open_bus(
        &BusSpec::Socketcand(addr.clone()),
        &io_thread_options(&plant_rt),
        &Access {
            commander: Some(commander.local()),
            ..Access::default()
        },
    )?;
    let plant_addr = open
        .socketcand_addr()
        .ok_or_else(|| Error::Thread("the plant serves no socketcand address".into()))?;
    let rate = 1.0 / cfg.sim.dt_s;
    let opts = RunOptions {
        rate_hz: rate,
        lockstep: o.lockstep,
        record: Some(o.out.join("recording")),
        // The demo's output directory is its own: each run replaces the last.
        force: true,
        stats_json: Some(o.out.join("stats.json")),
        duration_s: None,
        exit_on_safe_stop_s: None,
        rt: plant_rt,
        spin_us: 100,
        status_every_s: 1.0,
        scenario: None,
        inject_socket: Some(crate::scenario::socket::default_socket()),
        stats_log: None,
        stats_every_s: 60.0,
        signals: o.signals.with_stop(Arc::new(AtomicBool::new(false))),
        console: o.console.clone(),
    };
    let plant_stop = opts.signals.stop.clone();
    let plant_cfg = cfg.clone();
    let plant = std::thread::spawn(move || run(&plant_cfg, &cfg_text, open, &opts));
    let stream = commander.connect(plant_addr).map_err(Error::io(format!(
        "connecting the controller's socket to {plant_addr}"
    )))?;
    let exe = std::env::current_exe().map_err(Error::io("finding this executable"))?;
    let mut cmd = std::process::Command::new(exe);
    let fd = pass_stream(&mut cmd, &stream);
    cmd.arg("controller")
        .arg(&cfg_path)
        .args(["--bus", &format!("socketcand-fd:{fd}")])
        .args(&ctrl_rt)
        .stdout(std::process::Stdio::piped());
    if o.lockstep {
        cmd.arg("--lockstep");
    }
    let mut child =
        ChildGuard::spawn(&mut cmd).map_err(Error::io("starting the controller process"))?;
    drop(stream);
    // Wait for the controller; stop it if the plant ends first or we are told to stop.
    let status = loop {
        if let Some(s) = child
            .try_wait()
            .map_err(Error::io("waiting for the controller process"))?
        {
            break Some(s);
        }
        if plant.is_finished() || o.signals.stop.load(Ordering::Relaxed) {
            child.kill();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let ctrl_out = child.take_stdout();
    plant_stop.store(true, Ordering::Relaxed);
    let outcome = plant
        .join()
        .map_err(|_| Error::Thread("the plant thread panicked".into()))??;
    println!(
        "scheduling: plant loop {}",
        describe(&outcome.report.rt_setup)
    );
    let mut v = verdict::of_run(&outcome, &verdict::Limits::of(&cfg), false);
    let interrupted = o.signals.received().is_some();
    if interrupted && v.interrupted.is_none() {
        v.interrupt(format!(
            "interrupted by {} before the trip ended",
            super::outcome::signal_name(o.signals.received().unwrap_or(0))
        ));
    }
    match status {
        Some(s) if s.success() => {}
        // A signal to the terminal's process group reaches the controller too.
        _ if interrupted => {}
        Some(s) => v.fail(format!("controller process failed: {s}")),
        None => v.fail("the plant ended before the controller finished its trip"),
    }
    let ctrl_report: Option<super::controller::ControllerReport> = ctrl_out
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok());
    if let Some(r) = &ctrl_report {
        println!("scheduling: controller {}", describe(&r.rt_setup));
        if !interrupted {
            v.merge(r.verdict());
        }
    }
    let rec = o.out.join("recording");
    let trace_p = rec.join(crate::record::TRACE);
    let p = crate::model::params(&cfg);
    let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
    let (summary, final_depth) = summarize(&trace_p, target, &outcome.report)?;
    let err = final_depth - target;
    if err.abs() > super::controller::TARGET_TOLERANCE_M && !interrupted {
        // One figure for the stop error: the plant's own final depth (the controller's
        // verdict saw the same, or it would name a different depth).
        v.reasons.retain(|r| !r.starts_with("target missed"));
        v.fail(format!(
            "target missed by {} (cabin 1 at {final_depth:.3} m, target {target:.3} m)",
            verdict::distance(err)
        ));
    }
    plot_trip(
        &trace_p,
        &o.out.join("demo.png"),
        target,
        &outcome.events,
        &cfg,
    )?;
    Ok(DemoOutcome {
        summary,
        verdict: v,
        console: outcome.console,
    })
}

/// Summary text and the final cabin-1 depth.
fn summarize(
    trace_path: &Path,
    target: f64,
    report: &crate::rt::stats::Report,
) -> Result<(String, f64)> {
    let c = trace::read_columns(
        trace_path,
        &[
            "t_s",
            "cabin1_depth_m",
            "elongation1_m",
            "tension1_drum_n",
            "tension2_drum_n",
            "drive_torque_nm",
            "slack_events",
        ],
    )
    .map_err(Error::io(format!("reading {}", trace_path.display())))?;
    let n = c[0].len();
    if n == 0 {
        return Err(Error::Io {
            what: format!("reading {}", trace_path.display()),
            source: std::io::Error::other("no trace rows"),
        });
    }
    let (imax, umax) =
        c[2].iter().enumerate().fold(
            (0, f64::MIN),
            |a, (i, v)| if *v > a.1 { (i, *v) } else { a },
        );
    let tmax = c[3].iter().chain(&c[4]).cloned().fold(f64::MIN, f64::max);
    let tmin = c[3].iter().chain(&c[4]).cloned().fold(f64::MAX, f64::min);
    let mut s = String::from(
        "\nDemo summary (paper case trip closed over CAN by the reference controller)\n",
    );
    s += &format!("  simulated time                 {:10.2} s\n", c[0][n - 1]);
    s += &format!("  cabin 1 final depth            {:10.3} m (target {:.3} m incl. static elongation, error {:+.1} mm)\n", c[1][n - 1], target, (c[1][n - 1] - target) * 1e3);
    s += &format!(
        "  max elongation branch 1        {:10.3} m at {:.2} s\n",
        umax, c[0][imax]
    );
    s += &format!(
        "  wheel tension range            {:10.1} .. {:.1} kN\n",
        tmin / 1e3,
        tmax / 1e3
    );
    s += &format!(
        "  peak drive torque              {:10.1} kN m\n",
        c[5].iter().fold(0.0f64, |a, v| a.max(v.abs())) / 1e3
    );
    s += &format!("  slack events                   {:10}\n", c[6][n - 1]);
    s += &report.table();
    Ok((s, c[1][n - 1]))
}

/// Safe-state intervals from the loop events, s.
pub(crate) fn safe_intervals(events: &[LoopEvent], end_s: f64) -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    let mut from = None;
    for e in events {
        if let LoopEventKind::Mode { mode, .. } = e.kind {
            let safe = matches!(mode, Mode::SafeState | Mode::Fault);
            match (safe, from) {
                (true, None) => from = Some(e.t_s),
                (false, Some(a)) => {
                    v.push((a, e.t_s));
                    from = None;
                }
                _ => {}
            }
        }
    }
    if let Some(a) = from {
        v.push((a, end_s));
    }
    v
}

/// `demo.png`: four panels over the trip, the plant's safe states shaded and its supervision
/// trips marked in each: cabin 1's depth against its target (with the stop error zoomed in
/// mm), its speed against the supervision envelope, the wheel tensions against the static
/// tensions and the breaking strength, and the torque the controller commanded beside the
/// torque the drive applied and the safety brake.
fn plot_trip(
    trace_path: &Path,
    png: &Path,
    target_m: f64,
    events: &[LoopEvent],
    cfg: &crate::config::Config,
) -> Result<()> {
    let names = [
        "t_s",
        "cabin1_depth_m",
        "cabin1_velocity_m_s",
        "tension1_drum_n",
        "tension2_drum_n",
        "commanded_torque_nm",
        "drive_torque_nm",
        "brake_torque_nm",
    ];
    let c = trace::read_columns(trace_path, &names)
        .map_err(Error::io(format!("reading {}", trace_path.display())))?;
    let pts = |i: usize, k: f64| {
        c[0].iter()
            .zip(&c[i])
            .map(|(t, v)| (*t, v * k))
            .collect::<Vec<_>>()
    };
    let end = c[0].last().copied().unwrap_or(0.0);
    let trips: Vec<f64> = events
        .iter()
        .filter(|e| matches!(e.kind, LoopEventKind::SupervisionTrip { .. }))
        .map(|e| e.t_s)
        .collect();
    let model = crate::model::build(cfg);
    let sup = &model.hoist.supervision;
    let p = &model.params;
    let envelope: Vec<(f64, f64)> = c[0]
        .iter()
        .zip(&c[1])
        .map(|(t, d)| (*t, sup.speed_limit_m_s(*d)))
        .collect();
    let marks = |hlines: Vec<(f64, &'static str)>| plot::Marks {
        shaded: safe_intervals(events, end),
        shaded_label: "SafeState / Fault",
        hlines,
        vlines: trips.clone(),
        vlines_label: "supervision trip",
    };
    let depth = [plot::Series {
        label: "cabin 1 depth",
        points: pts(1, 1.0),
    }];
    let speed = [
        plot::Series {
            label: "cabin 1 speed (up +)",
            points: pts(2, -1.0),
        },
        plot::Series {
            label: "supervision envelope",
            points: envelope,
        },
    ];
    let tension = [
        plot::Series {
            label: "wheel tension 1",
            points: pts(3, 1e-3),
        },
        plot::Series {
            label: "wheel tension 2",
            points: pts(4, 1e-3),
        },
    ];
    let torque = [
        plot::Series {
            label: "commanded by the controller",
            points: pts(5, 1e-3),
        },
        plot::Series {
            label: "applied by the drive",
            points: pts(6, 1e-3),
        },
        plot::Series {
            label: "safety brake",
            points: pts(7, 1e-3),
        },
    ];
    let m_depth = marks(vec![(target_m, "target")]);
    let m_speed = marks(vec![]);
    let m_tension = marks(vec![
        (
            p.static_tension_drum_n(0, p.l0_m[0]) * 1e-3,
            "static 1 at the start",
        ),
        (p.breaking_strength_n * 1e-3, "breaking strength"),
    ]);
    let m_torque = marks(vec![]);
    let panels = [
        plot::Panel {
            title: "cabin 1 depth against its target",
            y_label: "depth [m]",
            series: &depth,
            marks: &m_depth,
        },
        plot::Panel {
            title: "speed against the supervision envelope",
            y_label: "speed [m/s]",
            series: &speed,
            marks: &m_speed,
        },
        plot::Panel {
            title: "wheel tensions",
            y_label: "tension [kN]",
            series: &tension,
            marks: &m_tension,
        },
        plot::Panel {
            title: "drive torque commanded and applied, safety brake",
            y_label: "torque [kN m]",
            series: &torque,
            marks: &m_torque,
        },
    ];
    // The stop error, zoomed: from when the cabin first came within 0.2 m of its target to
    // the end, in mm.
    let from = c[0]
        .iter()
        .zip(&c[1])
        .find(|(_, d)| (**d - target_m).abs() < 0.2)
        .map_or((end - 10.0).max(0.0), |(t, _)| (*t - 1.0).max(0.0));
    let err: Vec<(f64, f64)> = c[0]
        .iter()
        .zip(&c[1])
        .filter(|(t, _)| **t >= from)
        .map(|(t, d)| (*t, (d - target_m) * 1e3))
        .collect();
    let final_mm = err.last().map_or(f64::NAN, |p| p.1);
    let title = format!("stop error, final {final_mm:+.1} mm");
    let err_series = [plot::Series {
        label: "depth - target",
        points: err,
    }];
    let m_err = plot::Marks {
        hlines: vec![(0.0, "target")],
        ..Default::default()
    };
    let insets = [plot::Inset {
        panel: 0,
        chart: plot::Panel {
            title: &title,
            y_label: "error [mm]",
            series: &err_series,
            marks: &m_err,
        },
        x_label: "t [s]",
    }];
    plot::panels_plot(
        png,
        "HIL demo: the trip closed over CAN (socketcand)",
        "t [s]",
        &panels,
        &[3, 2, 2, 2],
        &insets,
        (1300, 1500),
    )?;
    Ok(())
}
