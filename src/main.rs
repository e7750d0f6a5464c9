//! The `hoistsim` binary: CLI parsing, tracing setup, config load, then a library call.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use hoistsim::app::{self, ModelOverride};
use hoistsim::can::any::BusSpec;
use hoistsim::config::{Config, RopeModelKind};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "hoistsim",
    version = hoistsim::provenance::VERSION_TEXT,
    about = "HIL plant simulator of a deep-mine friction (Koepe) hoist"
)]
struct Cli {
    /// Log format on stderr: text (colour only on a terminal and without NO_COLOR) or json
    /// (one object per line, for log collectors).
    #[arg(long, global = true, value_enum, default_value = "text")]
    log_format: LogFormat,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LogFormat {
    Text,
    Json,
}

/// Logs to stderr: ANSI colour only when stderr is a terminal and `NO_COLOR` is unset
/// (<https://no-color.org>); `json` for machines.
fn init_logs(f: LogFormat) {
    use std::io::IsTerminal;
    let filter =
        tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into());
    let b = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    match f {
        LogFormat::Json => b.json().flatten_event(true).init(),
        LogFormat::Text => b
            .with_ansi(std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none())
            .init(),
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum ModelArg {
    Galerkin,
    GalerkinSc,
    Lumped,
    Massless,
}

impl From<ModelArg> for RopeModelKind {
    fn from(m: ModelArg) -> Self {
        match m {
            ModelArg::Galerkin => RopeModelKind::Galerkin,
            ModelArg::GalerkinSc => RopeModelKind::GalerkinSc,
            ModelArg::Lumped => RopeModelKind::Lumped,
            ModelArg::Massless => RopeModelKind::Massless,
        }
    }
}

#[derive(clap::Args, Clone)]
struct ModelFlags {
    /// Rope model (overrides model.rope).
    #[arg(long, value_enum)]
    model: Option<ModelArg>,
    /// Galerkin modes per branch (overrides model.modes).
    #[arg(long)]
    modes: Option<usize>,
    /// Lumped segments over the shaft depth (overrides model.segments).
    #[arg(long)]
    segments: Option<usize>,
    /// Plant tick in seconds (overrides sim.dt_s).
    #[arg(long)]
    dt_s: Option<f64>,
}

impl ModelFlags {
    fn to_override(&self) -> ModelOverride {
        ModelOverride {
            rope: self.model.map(Into::into),
            modes: self.modes,
            segments: self.segments,
            dt_s: self.dt_s,
        }
    }
}

#[derive(Subcommand)]
// Parsed once per process; the `Run` variant's flags make it the large one.
#[allow(clippy::large_enum_variant)]
enum Cmd {
    /// Validate a config and print its derived quantities.
    Check {
        /// Config file (TOML).
        config: PathBuf,
    },
    /// Run a whole prescribed trip faster than real time; write trace.csv, summary.json, PNGs.
    Simulate {
        /// Config file (TOML).
        config: PathBuf,
        #[command(flatten)]
        flags: ModelFlags,
        /// Output directory (default: a run folder of its own, out/simulate/CONFIG-MODEL).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Skip the PNG plots.
        #[arg(long)]
        no_plots: bool,
        /// Write a trace of more than 2 000 000 rows (see README "Reliability").
        #[arg(long)]
        allow_large_output: bool,
    },
    /// The main job: plant on socketcand + the reference controller as a second process, a
    /// full trip closed over CAN, live status, summary table and plot.
    Demo {
        /// Config file.
        #[arg(default_value = "config/paper-case2-damped.toml")]
        config: PathBuf,
        /// Lockstep (as fast as the processes exchange frames) instead of real time.
        #[arg(long)]
        lockstep: bool,
        /// socketcand TCP port on 127.0.0.1.
        #[arg(long, default_value_t = 29536)]
        port: u16,
        /// Output directory.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Do not ask for real-time scheduling (SCHED_FIFO, mlockall, CPU pinning).
        #[arg(long)]
        no_rt: bool,
        /// Serve the operator console here (e.g. 127.0.0.1:8080; port 0 picks one); the URL
        /// with its control token is printed at start.
        #[arg(long, value_name = "ADDR")]
        console: Option<std::net::SocketAddr>,
        /// Let the console listen on an address other than loopback (controls still need
        /// the token).
        #[arg(long)]
        allow_remote: bool,
    },
    /// Run the plant on a bus: real time at --rate-hz, or lockstep (one tick per command).
    Run {
        /// Config file.
        config: PathBuf,
        /// socketcand:HOST:PORT (serve), socketcan:IFACE, or null.
        #[arg(long, default_value = "socketcand:127.0.0.1:29536")]
        bus: BusSpec,
        /// Tick rate; sets sim.dt_s = 1/rate (default: from the config).
        #[arg(long)]
        rate_hz: Option<f64>,
        /// Lockstep (virtual time): one tick per valid command frame.
        #[arg(long)]
        lockstep: bool,
        /// As fast as possible with the built-in reference controller in this process (no bus).
        #[arg(long, conflicts_with = "lockstep")]
        fast: bool,
        /// Record frames, trace and inputs into this directory (replayable).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Overwrite an existing recording in --record DIR.
        #[arg(long)]
        force: bool,
        /// Write loop statistics (JSON) here at exit.
        #[arg(long)]
        stats_json: Option<PathBuf>,
        /// Stop after this much simulated time, s.
        #[arg(long)]
        duration_s: Option<f64>,
        /// Exit once in the safe state with the drum held this long (simulated s).
        #[arg(long)]
        exit_on_safe_stop_s: Option<f64>,
        /// SCHED_FIFO priority for the loop thread (warns and continues if refused).
        #[arg(long)]
        fifo: Option<i32>,
        /// mlockall (warns and continues if refused).
        #[arg(long)]
        mlockall: bool,
        /// Pin the loop thread to this CPU.
        #[arg(long)]
        cpu: Option<usize>,
        /// Spin this long before each deadline, us.
        #[arg(long, default_value_t = 100)]
        spin_us: u64,
        /// Live status line period, s (0 = off).
        #[arg(long, default_value_t = 1.0)]
        status_every_s: f64,
        /// Run this scenario's events and expectations inside the loop (against whatever
        /// controller is on the bus); the report is printed at the end.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Serve `hoistsim inject` on this unix socket (host-local).
        #[arg(long, default_value_os_t = hoistsim::scenario::live::default_socket())]
        inject_socket: PathBuf,
        /// Do not serve live injections.
        #[arg(long)]
        no_inject: bool,
        /// Append a JSON line of interval statistics (lateness percentiles, overruns, frames,
        /// RSS) to this file every --stats-every-s (soak runs).
        #[arg(long)]
        stats_log: Option<PathBuf>,
        /// Interval of --stats-log, s.
        #[arg(long, default_value_t = 60.0)]
        stats_every_s: f64,
        /// Let socketcand listen on an address other than loopback (other hosts can then
        /// reach the plant: see README "Security").
        #[arg(long)]
        allow_remote: bool,
        /// Only this peer address may connect to socketcand (repeatable).
        #[arg(long, value_name = "IP")]
        allow_client: Vec<std::net::IpAddr>,
        /// Only this peer may command (IP, or IP:PORT); every other client's commands are
        /// rejected and counted.
        #[arg(long, value_name = "IP[:PORT]")]
        command_client: Option<PeerArg>,
        /// Serve the operator console here (e.g. 127.0.0.1:8080; port 0 picks one); the URL
        /// with its control token is printed at start. A non-loopback address needs
        /// --allow-remote.
        #[arg(long, value_name = "ADDR")]
        console: Option<std::net::SocketAddr>,
    },
    /// Run a commissioning rehearsal (scenario file) against the reference controller and
    /// print its pass/fail report (exit code 1 on a failed expectation).
    Scenario {
        /// Scenario file(s) (TOML), e.g. config/scenarios/estop-full-speed-up.toml, or
        /// directories of them: several run as a campaign, in parallel on the cores.
        #[arg(required = true, num_args = 1..)]
        files: Vec<PathBuf>,
        /// Write JUnit XML here (one test case per expectation, one per verdict).
        #[arg(long)]
        junit: Option<PathBuf>,
        /// Shaft config (default: the scenario's `config`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Real time over socketcand with the controller as a second process (default:
        /// virtual time, deterministic).
        #[arg(long)]
        realtime: bool,
        /// socketcand port for --realtime.
        #[arg(long, default_value_t = 29537)]
        port: u16,
        /// Record frames, trace, inputs and faults (replayable).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Overwrite an existing recording in --record DIR.
        #[arg(long)]
        force: bool,
        /// Also write the report as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Serve the operator console here (e.g. 127.0.0.1:8080; port 0 picks one). In
        /// virtual time the run is then paced to the wall clock and the trip waits for the
        /// console's Start button.
        #[arg(long, value_name = "ADDR")]
        console: Option<std::net::SocketAddr>,
        /// Let the console listen on an address other than loopback (controls still need
        /// the token).
        #[arg(long)]
        allow_remote: bool,
    },
    /// Inject a fault into a running plant: KIND then key=value pairs, e.g.
    /// `hoistsim inject encoder-freeze duration_s=2` or `hoistsim inject payload cabin=1 mass_kg=15000`.
    Inject {
        /// Event kind (payload, rope-stiffness, rope-damping, brake-fade, encoder-freeze,
        /// encoder-drift, load-cell-stuck, load-cell-offset, command-drop, command-delay,
        /// command-corrupt, plant-frame-drop, bus-off, controller-silence, emergency-stop).
        kind: String,
        /// Parameters as key=value (e.g. duration_s=2, cabin=1, end=wheel).
        params: Vec<String>,
        /// The plant's socket.
        #[arg(long, default_value_os_t = hoistsim::scenario::live::default_socket())]
        socket: PathBuf,
    },
    /// The reference drive controller as its own process, over a bus.
    Controller {
        /// Config file (the same shaft and trip the plant uses).
        config: PathBuf,
        /// socketcand:HOST:PORT (connect) or socketcan:IFACE.
        #[arg(long, default_value = "socketcand:127.0.0.1:29536")]
        bus: BusSpec,
        /// Lockstep: send one command, wait for the plant's status frame of that tick.
        #[arg(long)]
        lockstep: bool,
        /// Command rate in real-time mode, Hz (default: from the config).
        #[arg(long)]
        rate_hz: Option<f64>,
        /// Keep commanding (brake applied, drive disabled) this many ticks after the trip.
        #[arg(long, default_value_t = 200)]
        linger_ticks: u64,
        /// Fault injection: stop dead after this many commands (exit code 3).
        #[arg(long)]
        die_after_commands: Option<u64>,
        /// Shuttle: after each trip (and --linger-ticks) drive back, forever (soak runs).
        #[arg(long)]
        shuttle: bool,
        /// SCHED_FIFO priority for the controller (with mlockall; warns and continues if
        /// refused).
        #[arg(long)]
        fifo: Option<i32>,
        /// Pin the controller to this CPU.
        #[arg(long)]
        cpu: Option<usize>,
    },
    /// Write one self-contained HTML page of a recorded run (verdict, charts over the whole
    /// run, trips, operator actions, loop statistics) for a commissioning record.
    Report {
        /// Recording directory (from `--record`, or a demo's out/demo/recording).
        dir: PathBuf,
        /// Output file (default DIR/report.html).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Build an FMI 2.0 co-simulation FMU (x86_64 Linux) of the shaft in CONFIG, for
    /// Simulink, dSPACE, OpenModelica, FMPy and other FMI importers.
    Fmu {
        /// Config file (packed into the FMU as resources/shaft.toml).
        config: PathBuf,
        /// Output file.
        #[arg(long, default_value = "hoist.fmu")]
        out: PathBuf,
        /// The hoistsim-fmu shared library (default: $HOISTSIM_FMU_LIBRARY, else
        /// libhoistsim_fmu.so beside this binary).
        #[arg(long)]
        library: Option<PathBuf>,
    },
    /// Export a recording (or a trace.csv) as ASAM MDF 4 (.mf4): the trace with units and
    /// every CAN message decoded with the DBC, for asammdf, CANape and other measurement tools.
    Export {
        /// Recording directory or trace.csv.
        input: PathBuf,
        /// Output file (default DIR/trace.mf4 or TRACE.mf4).
        #[arg(long)]
        mf4: Option<PathBuf>,
    },
    /// Write the configuration reference (docs/config.md) and its JSON Schema
    /// (docs/config.schema.json) from the validator's key table.
    ConfigReference {
        /// Output directory.
        #[arg(long, default_value = "docs")]
        out: PathBuf,
    },
    /// Re-run a recording offline and compare its trace bit for bit.
    Replay {
        /// Recording directory (from `run --record`).
        dir: PathBuf,
        /// Output trace (default DIR/replay-trace.csv).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run the paper's case studies 1-3 with every model: validation table and figures.
    Paper {
        /// Directory holding the paper-case*.toml configs.
        #[arg(long, default_value = "config")]
        config_dir: PathBuf,
        /// Output directory for validation-table.md and the figures.
        #[arg(long, default_value = "out/paper")]
        out: PathBuf,
    },
}

/// `IP` or `IP:PORT`.
#[derive(Clone, Copy, Debug)]
struct PeerArg(std::net::SocketAddr);

impl std::str::FromStr for PeerArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        s.parse::<std::net::SocketAddr>()
            .or_else(|_| {
                s.parse::<std::net::IpAddr>()
                    .map(|ip| std::net::SocketAddr::new(ip, 0))
            })
            .map(PeerArg)
            .map_err(|_| format!("{s:?}: give an IP address or IP:PORT"))
    }
}

fn load(path: &std::path::Path, flags: Option<&ModelFlags>) -> Result<Config> {
    let mut cfg = hoistsim::model::load_config(path)
        .with_context(|| format!("loading {}", path.display()))?;
    if let Some(f) = flags {
        f.to_override()
            .apply(&mut cfg)
            .context("applying command-line overrides")?;
    }
    Ok(cfg)
}

/// How a command ended (the exit code follows: 0 pass, 1 failed).
enum Ended {
    Pass,
    Failed,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            // --help and --version are not errors; everything else is usage (2).
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    init_logs(cli.log_format);
    match dispatch(cli) {
        Ok(Ended::Pass) => ExitCode::SUCCESS,
        Ok(Ended::Failed) => ExitCode::from(1),
        Err(e) => {
            // The chain of causes, never a backtrace (panics still print theirs).
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code_of(&e))
        }
    }
}

/// The exit code of a failed command: 2 for a usage or config error (the input is wrong: fix
/// it and run again), 3 for a runtime or I/O error (README "Exit codes").
fn exit_code_of(e: &anyhow::Error) -> u8 {
    for c in e.chain() {
        if let Some(h) = c.downcast_ref::<hoistsim::Error>() {
            return h.exit_code();
        }
        if c.is::<hoistsim::config::ConfigError>() || c.is::<hoistsim::can::any::BusSpecError>() {
            return 2;
        }
        if let Some(s) = c.downcast_ref::<hoistsim::scenario::ScenarioError>() {
            return hoistsim::Error::Scenario(s.clone()).exit_code();
        }
        if let Some(
            app::run::RunError::Scenario(_)
            | app::run::RunError::NotPermitted(_)
            | app::run::RunError::Console(hoistsim::console::ConsoleError::NotPermitted(_)),
        ) = c.downcast_ref()
        {
            return 2;
        }
    }
    3
}

fn verdict_end(v: &app::verdict::Verdict) -> Ended {
    print!("{}", v.text());
    if v.passed() {
        Ended::Pass
    } else {
        Ended::Failed
    }
}

fn dispatch(cli: Cli) -> Result<Ended> {
    match cli.cmd {
        Cmd::Check { config } => {
            let cfg = load(&config, None)?;
            print!("{}", app::check::report(&cfg));
        }
        Cmd::Simulate {
            config,
            flags,
            out,
            no_plots,
            allow_large_output,
        } => {
            let cfg = load(&config, Some(&flags))?;
            app::simulate::check_output_size(&cfg, allow_large_output)?;
            let out = out.unwrap_or_else(|| app::simulate::default_run_dir(&config, &cfg));
            let bar = indicatif::ProgressBar::new(0);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg} [{bar:40}] {percent}% ({elapsed} elapsed, ~{eta} left)",
                )
                .expect("static template")
                .progress_chars("=> "),
            );
            bar.set_message("simulating");
            let (model, res) = app::simulate::simulate(&cfg, |done, total| {
                bar.set_length(total);
                bar.set_position(done);
            });
            bar.finish_and_clear();
            let cfg_text = toml::to_string(&cfg)?;
            app::simulate::write_results(&out, &res, &cfg_text)?;
            if !no_plots {
                app::simulate::write_plots(&out, &res)?;
            }
            let s = &res.summary;
            println!(
                "{}: {:.1} s simulated in {:.2} s (real-time factor {:.0})",
                model.label(),
                s.duration_s,
                s.wall_time_s,
                s.real_time_factor
            );
            for (b, br) in s.branch.iter().enumerate() {
                println!(
                    "  branch {}: static {:.4} m (closed form {:.4} m), max {:.4} m at {:.3} s, dynamic swing {:.4} m ({:.2}-{:.2} s), raw swing {:.4} m, wheel tension {:.1}..{:.1} kN",
                    b + 1,
                    br.static_elongation_m,
                    br.static_elongation_closed_form_m,
                    br.max_elongation_m,
                    br.max_elongation_t_s,
                    br.dynamic_swing.amplitude_m,
                    br.dynamic_swing.from_s,
                    br.dynamic_swing.to_s,
                    br.raw_elongation_swing.amplitude_m,
                    br.min_tension_drum_n / 1e3,
                    br.peak_tension_drum_n / 1e3
                );
            }
            println!(
                "  peak drive torque {:.1} kN m, slack events {}, energy residual {:.2e}",
                s.peak_drive_torque_nm / 1e3,
                s.slack_events,
                s.max_energy_residual_rel
            );
            println!("  wrote {}", out.display());
            if let Some(f) = &s.fault {
                println!("verdict: FAILED\n  - the run ended early: {f}");
                return Ok(Ended::Failed);
            }
        }
        Cmd::Demo {
            config,
            lockstep,
            port,
            out,
            no_rt,
            console,
            allow_remote,
        } => {
            let stop = Arc::new(AtomicBool::new(false));
            app::run::stop_on_signals(&stop)?;
            let d = app::demo::demo(&app::demo::DemoOptions {
                config,
                lockstep,
                port,
                out: out.clone(),
                stop,
                realtime_scheduling: !no_rt,
                console: console
                    .map(|addr| hoistsim::console::ConsoleOptions { addr, allow_remote }),
            })?;
            println!("{}", d.summary);
            let rec = out.join("recording");
            if rec.join("meta.json").exists() {
                app::report::save_verdict(&rec, &d.verdict)?;
                let _ = std::fs::copy(out.join("stats.json"), rec.join(app::report::STATS_FILE));
            }
            println!("wrote {} (recording/, stats.json, demo.png; `hoistsim report {}` makes the run's HTML page)", out.display(), rec.display());
            return Ok(verdict_end(&d.verdict));
        }
        Cmd::Run {
            config,
            bus,
            rate_hz,
            lockstep,
            fast,
            record,
            force,
            stats_json,
            duration_s,
            exit_on_safe_stop_s,
            fifo,
            mlockall,
            cpu,
            spin_us,
            status_every_s,
            scenario,
            inject_socket,
            no_inject,
            stats_log,
            stats_every_s,
            allow_remote,
            allow_client,
            command_client,
            console,
        } => {
            let text = app::read_config_text(&config)
                .with_context(|| format!("reading {}", config.display()))?;
            let mut cfg = load(&config, None)?;
            if let Some(r) = rate_hz {
                if !(r.is_finite() && (10.0..=100_000.0).contains(&r)) {
                    return Err(hoistsim::Error::Usage(format!(
                        "--rate-hz {r}: must be in [10, 100000] Hz"
                    ))
                    .into());
                }
                cfg.sim.dt_s = 1.0 / r;
                cfg.validate()?;
            }
            if let Some(d) = duration_s {
                if !(d.is_finite() && d > 0.0 && d <= 1.0e6) {
                    return Err(hoistsim::Error::Usage(format!(
                        "--duration-s {d}: must be in (0, 1e6] s"
                    ))
                    .into());
                }
            }
            let text = if rate_hz.is_some() {
                toml::to_string(&cfg)?
            } else {
                text
            };
            if fast {
                let o = app::run::run_fast(&cfg, &text, record.as_deref(), force, 1000)?;
                let c = &o.final_out.cabin[0];
                println!(
                    "fast run: {} ticks, cabin 1 at {:.3} m, {:+.3} m/s, drum held: {}",
                    o.report.counters["ticks"], c.depth_m, c.velocity_m_s, o.final_out.drum_stuck
                );
                println!("{}", o.report.table());
                if let Some(p) = &stats_json {
                    std::fs::write(p, serde_json::to_string_pretty(&o.report)? + "\n")
                        .with_context(|| format!("writing {}", p.display()))?;
                }
                let v = app::verdict::of_run(&o, cfg.hil.max_stall_ms, true);
                if let Some(dir) = &record {
                    app::report::save_verdict(dir, &v)?;
                    app::report::save_stats(dir, &o.report)?;
                }
                return Ok(verdict_end(&v));
            }
            let stop = Arc::new(AtomicBool::new(false));
            app::run::stop_on_signals(&stop)?;
            let rt = hoistsim::rt::sched::RtOptions {
                fifo_priority: fifo,
                mlockall,
                cpu,
            };
            let access = app::run::Access {
                allow_remote,
                allow: (!allow_client.is_empty()).then_some(allow_client),
                commander: command_client.map(|c| c.0),
            };
            let open = app::run::open_bus(&bus, &app::run::io_thread_options(&rt), &access)?;
            let opts = app::run::RunOptions {
                rate_hz: 1.0 / cfg.sim.dt_s,
                lockstep,
                record,
                force,
                stats_json,
                duration_s,
                exit_on_safe_stop_s,
                rt,
                spin_us,
                status_every_s,
                scenario: scenario
                    .as_deref()
                    .map(hoistsim::scenario::Scenario::load)
                    .transpose()?,
                inject_socket: (!no_inject).then_some(inject_socket),
                stats_log,
                stats_every_s,
                stop,
                console: console
                    .map(|addr| hoistsim::console::ConsoleOptions { addr, allow_remote }),
            };
            let o = app::run::run(&cfg, &text, open, &opts)?;
            println!("{}", o.report.table());
            let mut v = app::verdict::of_run(&o, cfg.hil.max_stall_ms, false);
            if let Some(r) = &o.scenario {
                print!("{}", r.text());
                v.merge(app::scenario::verdict_of(r));
            }
            if let Some(dir) = &opts.record {
                app::report::save_verdict(dir, &v)?;
                app::report::save_stats(dir, &o.report)?;
            }
            return Ok(verdict_end(&v));
        }
        Cmd::Controller {
            config,
            bus,
            lockstep,
            rate_hz,
            linger_ticks,
            die_after_commands,
            shuttle,
            fifo,
            cpu,
        } => {
            let cfg = load(&config, None)?;
            let rate = rate_hz.unwrap_or(1.0 / cfg.sim.dt_s);
            if !(rate.is_finite() && (1.0..=100_000.0).contains(&rate)) {
                return Err(hoistsim::Error::Usage(format!(
                    "--rate-hz {rate}: must be in [1, 100000] Hz"
                ))
                .into());
            }
            let r = app::controller::run(
                &cfg,
                &app::controller::ControllerOptions {
                    bus,
                    lockstep,
                    rate_hz: rate,
                    linger_ticks,
                    die_after: die_after_commands,
                    shuttle,
                    rt: hoistsim::rt::sched::RtOptions {
                        fifo_priority: fifo,
                        mlockall: fifo.is_some(),
                        cpu,
                    },
                },
            )?;
            let v = r.verdict();
            eprint!("{}", v.text());
            // The last stdout line is the machine-readable report (the demo reads it).
            println!("{}", serde_json::to_string(&r)?);
            return Ok(if v.passed() {
                Ended::Pass
            } else {
                Ended::Failed
            });
        }
        Cmd::Scenario {
            files,
            junit,
            config,
            realtime,
            port,
            record,
            force,
            json,
            console,
            allow_remote,
        } => {
            let files = app::scenario::expand(&files)?;
            if files.len() > 1 {
                if realtime || console.is_some() || record.is_some() || json.is_some() {
                    return Err(hoistsim::Error::Usage(
                        "--realtime, --console, --record and --json take one scenario; a campaign of several runs in virtual time (use --junit for its results)".into(),
                    )
                    .into());
                }
                let c = app::scenario::campaign(&files, config.as_deref());
                for (f, r) in &c {
                    match r {
                        Ok(o) => print!("{}{}", o.report.text(), o.verdict.text()),
                        Err(e) => println!("{}: error: {e:#}", f.display()),
                    }
                }
                let (pass, fail, err) = app::scenario::tally(&c);
                println!(
                    "campaign: {} scenario(s): {pass} passed, {fail} failed, {err} could not run",
                    c.len()
                );
                if let Some(p) = &junit {
                    std::fs::write(p, app::scenario::junit(&c))
                        .with_context(|| format!("writing {}", p.display()))?;
                }
                return Ok(match (fail, err) {
                    (0, 0) => Ended::Pass,
                    (_, 0) => Ended::Failed,
                    // A scenario that could not run is a tool or input error, not a failed
                    // expectation: report the first as the command's error (exit 2 or 3).
                    _ => {
                        let first = c.into_iter().find_map(|(_, r)| r.err());
                        return Err(first.expect("an error was counted").into());
                    }
                });
            }
            let file = files.into_iter().next().expect("clap requires one");
            let stop = Arc::new(AtomicBool::new(false));
            if realtime || console.is_some() {
                app::run::stop_on_signals(&stop)?;
            }
            let record_dir = record.clone();
            let file_name = file.display().to_string();
            let o = app::scenario::scenario(&app::scenario::ScenarioOptions {
                file,
                config,
                realtime,
                port,
                record,
                force,
                stop,
                console: console
                    .map(|addr| hoistsim::console::ConsoleOptions { addr, allow_remote }),
            })?;
            print!("{}", o.report.text());
            if let Some(dir) = &record_dir {
                app::report::save_verdict(dir, &o.verdict)?;
            }
            if let Some(p) = json {
                std::fs::write(&p, serde_json::to_string_pretty(&o.report)? + "\n")
                    .with_context(|| format!("writing {}", p.display()))?;
            }
            if let Some(p) = &junit {
                let x = hoistsim::scenario::junit::xml(&[hoistsim::scenario::junit::Case {
                    file: &file_name,
                    report: &o.report,
                    reasons: &o.verdict.reasons,
                }]);
                std::fs::write(p, x).with_context(|| format!("writing {}", p.display()))?;
            }
            return Ok(verdict_end(&o.verdict));
        }
        Cmd::Inject {
            kind,
            params,
            socket,
        } => {
            let line = app::inject_line(&kind, &params).map_err(hoistsim::Error::Usage)?;
            let answer = hoistsim::scenario::live::send(&socket, &line)?;
            println!("{answer}");
            if !answer.starts_with("ok") {
                eprintln!("the plant refused the injection");
                return Ok(Ended::Failed);
            }
        }
        Cmd::Fmu {
            config,
            out,
            library,
        } => {
            let lib = app::fmu::find_library(library.as_deref())?;
            let b = app::fmu::build(&config, &lib, &out)?;
            println!(
                "wrote {} (FMI 2.0 co-simulation, x86_64 Linux, {} bytes, GUID {}, {} variables)",
                out.display(),
                b.bytes,
                b.guid,
                hoistsim::fmu::VARIABLES.len()
            );
        }
        Cmd::Export { input, mf4 } => {
            let out = mf4.unwrap_or_else(|| app::export::default_out(&input));
            let e = app::export::mf4(&input, &out)?;
            println!(
                "wrote {} (MDF 4.10): trace {} records x {} channels; CAN {} messages, {} frames decoded with the DBC",
                out.display(),
                e.rows,
                e.channels,
                e.can_messages,
                e.can_frames
            );
            if e.frames_not_in_dbc + e.lines_unparsed > 0 {
                println!(
                    "left out: {} frames the DBC does not define (id or length), {} lines that are not candump records",
                    e.frames_not_in_dbc, e.lines_unparsed
                );
            }
        }
        Cmd::ConfigReference { out } => {
            let text = hoistsim::config::read_text(std::path::Path::new(
                hoistsim::config::reference::REFERENCE_CONFIG,
            ))?;
            let (md, schema) = hoistsim::config::reference::generate(&text)?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            for (name, body) in [("config.md", md), ("config.schema.json", schema)] {
                let p = out.join(name);
                std::fs::write(&p, body).with_context(|| format!("writing {}", p.display()))?;
                println!("wrote {}", p.display());
            }
        }
        Cmd::Report { dir, out } => {
            let p = app::report::write(&dir, out.as_deref())?;
            println!("wrote {}", p.display());
            return Ok(Ended::Pass);
        }
        Cmd::Replay { dir, out } => {
            let r = app::replay::replay(&dir, out.as_deref())?;
            if let Some(t) = r.truncated_at {
                println!(
                    "the recording is truncated at tick {t} (it did not end normally{}): replaying its complete prefix",
                    r.failure
                        .as_deref()
                        .map(|f| format!(": {f}"))
                        .unwrap_or_default()
                );
            }
            if r.identical {
                println!(
                    "replay of {} ticks: trace identical to the live run",
                    r.ticks
                );
            } else {
                println!(
                    "replay of {} ticks differs from the live trace at line {}",
                    r.ticks,
                    r.first_difference.map_or("?".into(), |l| l.to_string())
                );
            }
            match r.frame_difference {
                None => println!(
                    "{} logged plant frames identical to the replay's",
                    r.frames_checked
                ),
                Some((tick, id)) => println!(
                    "logged plant frame {id:03X} at tick {tick} differs from the replay's ({} compared)",
                    r.frames_checked
                ),
            }
            if !r.passed() {
                return Ok(Ended::Failed);
            }
        }
        Cmd::Paper { config_dir, out } => {
            let bar = indicatif::ProgressBar::new(app::paper::RUNS as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "paper [{bar:30}] {pos}/{len} runs ({elapsed}, ~{eta} left) {msg}",
                )
                .expect("static template")
                .progress_chars("=> "),
            );
            // A bar on a terminal; elsewhere (CI logs, pipes) one plain line per run, since
            // indicatif draws nothing when stderr is not a terminal.
            let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
            let mut n = 0usize;
            let text = app::paper::write_all(&config_dir, &out, &mut |done| {
                n += 1;
                if tty {
                    bar.inc(1);
                    bar.set_message(done.to_string());
                } else {
                    eprintln!("paper: run {n}/{}: {done}", app::paper::RUNS);
                }
            })?;
            bar.finish_and_clear();
            print!("{text}");
            println!("wrote {}", out.display());
        }
    }
    Ok(Ended::Pass)
}
