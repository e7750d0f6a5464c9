//! `hoistsim scenario FILE`: run a commissioning rehearsal against the reference controller
//! and print its pass/fail report. Virtual time by default (deterministic, as fast as the
//! machine goes); `--realtime` runs the plant's real-time loop on socketcand with the
//! reference controller as a second process, as a controller under test would be connected.

use super::bus::{open_bus, pass_stream, Access, CommanderSocket};
use super::child::ChildGuard;
use super::run::{run, RunOptions};
use super::verdict::Verdict;
use super::{Error, Result};
use crate::can::any::BusSpec;
use crate::config::Config;
use crate::rt::sched::RtOptions;
use crate::scenario::report::ScenarioReport;
use crate::scenario::runner;
use crate::scenario::sweep::{self, Case};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// `hoistsim scenario FILE... | DIR`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file(s) (TOML), e.g. config/scenarios/estop-full-speed-up.toml, or
    /// directories of them: several run as a campaign, in parallel on the cores.
    #[arg(required = true, num_args = 1..)]
    pub(crate) files: Vec<PathBuf>,
    /// Write JUnit XML here (one test case per expectation, one per verdict).
    #[arg(long)]
    pub(crate) junit: Option<PathBuf>,
    /// Shaft config (default: the scenario's `config`).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Real time over socketcand with the controller as a second process (default:
    /// virtual time, deterministic).
    #[arg(long)]
    pub(crate) realtime: bool,
    /// socketcand port for --realtime.
    #[arg(long, default_value_t = 29537)]
    pub(crate) port: u16,
    /// The codec on the bus with --realtime: dbc, or canopen (the controller process is then
    /// the CANopen master). In virtual time there is no bus (the in-process controller talks
    /// DBC frames to the loop). Default: the config's hil.profile.
    #[arg(long, value_enum)]
    pub(crate) profile: Option<crate::config::Profile>,
    /// Record frames, trace, inputs and faults (replayable).
    #[arg(long)]
    pub(crate) record: Option<PathBuf>,
    /// Overwrite an existing recording in --record DIR.
    #[arg(long)]
    pub(crate) force: bool,
    /// Also write the report as JSON (with --list: the case list; `-` for standard output).
    #[arg(long)]
    pub(crate) json: Option<PathBuf>,
    /// Print the campaign's cases (this shard's with --shard) and run nothing.
    #[arg(long)]
    pub(crate) list: bool,
    /// Run a stable share of the campaign: K/N (1-based), or `auto` from the CI system's
    /// variables (GitLab CI_NODE_INDEX/CI_NODE_TOTAL, Kubernetes JOB_COMPLETION_INDEX with
    /// JOB_COMPLETIONS, Slurm SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT; GitHub Actions
    /// passes `--shard ${{ matrix.shard }}/N`).
    #[arg(long)]
    pub(crate) shard: Option<String>,
    /// Write the campaign's summary.json, junit.xml, index.html and each case's report into
    /// this directory (created if missing); `hoistsim campaign merge` joins shards' outputs.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Run a case whose timing the plant declared invalid (INCONCLUSIVE) again, up to N
    /// times; every attempt is reported.
    #[arg(long, default_value_t = 0)]
    pub(crate) retries: u32,
    /// The operator console (in virtual time the run is then paced to the wall clock and
    /// the trip waits for the console's Start button).
    #[command(flatten)]
    pub(crate) console: super::ConsoleOnlyFlags,
}

/// Run one rehearsal, or a campaign of several in parallel; print each report, the verdict
/// and (with `--junit`) write JUnit XML.
pub fn exec(a: Args) -> Result<super::Ended> {
    let console = a.console.options()?;
    for p in [&a.junit, &a.json].into_iter().flatten() {
        super::run::check_output_path("the output file", p)?;
    }
    if a.retries > super::campaign::MAX_RETRIES {
        return Err(Error::Usage(format!(
            "--retries {}: at most {}",
            a.retries,
            super::campaign::MAX_RETRIES
        )));
    }
    let (name, cases) = cases(&a.files, a.config.as_deref())?;
    let single = cases.len() == 1
        && cases[0].text.is_none()
        && a.shard.is_none()
        && !a.list
        && a.out.is_none()
        && a.retries == 0;
    if !single {
        return run_campaign(&a, console.is_some(), &name, &cases);
    }
    let file = cases[0].file.clone();
    let signals = if a.realtime || console.is_some() {
        super::run::install_signals().map_err(Error::io("installing the signal handlers"))?
    } else {
        super::run::Signals::default()
    };
    let file_name = file.display().to_string();
    let t0 = std::time::Instant::now();
    let o = scenario(&ScenarioOptions {
        file,
        text: None,
        config: a.config,
        realtime: a.realtime,
        port: a.port,
        profile: a.profile,
        record: a.record.clone(),
        force: a.force,
        signals,
        console,
    })?;
    print!("{}", o.report.text());
    let mut v = o.verdict;
    if let Some(p) = &a.json {
        super::report::keep_json(p, &o.report, "the scenario report", &mut v);
    }
    if let Some(dir) = &a.record {
        super::report::keep_stats(dir, &o.stats, &mut v);
        super::report::keep_verdict(dir, &mut v);
    }
    if let Some(p) = &a.junit {
        let x = crate::scenario::junit::xml(
            "hoistsim rehearsals",
            &[crate::scenario::junit::Suite {
                id: &cases[0].id,
                file: &file_name,
                time_s: t0.elapsed().as_secs_f64(),
                attempts: 1,
                outcome: v.outcome().name(),
                ran: crate::scenario::junit::Ran::Report {
                    report: &o.report,
                    reasons: &v.reasons,
                    timing: &v.timing,
                },
            }],
        );
        super::write_file(p, &x)?;
    }
    if let Some(c) = &o.console {
        c.end(&v);
    }
    Ok(v.print())
}

/// Options.
#[derive(Debug, Clone)]
pub(crate) struct ScenarioOptions {
    /// Scenario file.
    pub(crate) file: PathBuf,
    /// The scenario document instead of the file's text (a sweep's case; relative paths
    /// still resolve against the file's directory).
    pub(crate) text: Option<String>,
    /// Shaft config (overrides the scenario's `config`).
    pub(crate) config: Option<PathBuf>,
    /// Real time over socketcand instead of virtual time.
    pub(crate) realtime: bool,
    /// socketcand port for `--realtime`.
    pub(crate) port: u16,
    /// The codec, when not the config's (`--realtime` only).
    pub(crate) profile: Option<crate::config::Profile>,
    /// Record into this directory.
    pub(crate) record: Option<PathBuf>,
    /// Overwrite an existing recording there.
    pub(crate) force: bool,
    /// Signals (they stop the rehearsal: INTERRUPTED).
    pub(crate) signals: super::run::Signals,
    /// Serve the operator console (virtual time is then paced to the wall clock).
    pub(crate) console: Option<crate::console::ConsoleOptions>,
}

/// Load the scenario and the shaft config it names.
pub fn load(file: &Path, config: Option<&Path>) -> Result<(Scenario, Config, String)> {
    load_source(file, None, config)
}

/// Load a scenario from `text` (or its file when None) and the shaft config it names.
pub(crate) fn load_source(
    file: &Path,
    text: Option<&str>,
    config: Option<&Path>,
) -> Result<(Scenario, Config, String)> {
    let s = match text {
        None => Scenario::load(file)?,
        Some(t) => Scenario::from_toml_str(t, file.parent().unwrap_or(Path::new(".")))?,
    };
    let cfg_path = config
        .map(Path::to_path_buf)
        .or_else(|| s.config.clone())
        .ok_or_else(|| {
            Error::Usage(format!(
                "{}: no `config` in the scenario and no --config given",
                file.display()
            ))
        })?;
    let config_err = |source| Error::Config {
        path: format!("{} (with the scenario's [plant] keys)", cfg_path.display()),
        source,
    };
    let text = super::read_config_text(&cfg_path).map_err(config_err)?;
    let cfg = s.shaft_config(&text).map_err(config_err)?;
    s.check_against(&cfg)?;
    Ok((s, cfg, text))
}

/// A scenario's outcome: its report, the verdict (the loop's own record and the
/// expectations, one rule with `run` and `demo`) and the loop's statistics.
pub(crate) struct ScenarioOutcome {
    /// The report.
    pub(crate) report: ScenarioReport,
    /// The verdict.
    pub(crate) verdict: Verdict,
    /// The loop's statistics.
    pub(crate) stats: crate::rt::stats::Report,
    /// The console, if one served the rehearsal (it shows the verdict when told).
    pub(crate) console: Option<crate::console::Console>,
}

/// Run one scenario.
pub(crate) fn scenario(o: &ScenarioOptions) -> Result<ScenarioOutcome> {
    let (s, mut cfg, _text) = load_source(&o.file, o.text.as_deref(), o.config.as_deref())?;
    if let Some(p) = o.profile {
        cfg.hil.profile = p;
    }
    let limits = super::verdict::Limits::of(&cfg);
    if !o.realtime {
        let (report, lp, console) = match &o.console {
            None => {
                let (r, lp) = runner::run(&s, &cfg, o.record.as_deref(), o.force)?;
                (r, lp, None)
            }
            Some(co) => watched(&s, &cfg, co, o)?,
        };
        let stats = crate::rt::stats::Report::new(
            if o.console.is_some() {
                "virtual-paced"
            } else {
                "virtual"
            },
            1.0 / cfg.sim.dt_s,
            &crate::rt::stats::PhaseHists::new(),
            lp.counters(),
            crate::rt::sched::RtSetup::default(),
        );
        let events: Vec<_> = lp.log().iter().copied().collect();
        let mut verdict = super::verdict::of_loop(&events, &stats, &limits, true);
        verdict.merge(super::verdict::of_scenario(&report));
        if let Some(sig) = o.signals.received() {
            verdict.interrupt(super::outcome::Interruption::of(sig, &lp).text());
        }
        return Ok(ScenarioOutcome {
            report,
            verdict,
            stats,
            console,
        });
    }
    let ctrl_cfg = crate::scenario::file::controller_config(&cfg, &s.controller)?;
    // The controller's connection is bound first and pinned as the only commander; then the
    // plant's port is bound: a taken port fails here, before the controller starts.
    let commander =
        CommanderSocket::bind().map_err(Error::io("binding the controller's socket"))?;
    let addr = format!("127.0.0.1:{}", o.port);
    let open = open_bus(
        &BusSpec::Socketcand(addr.clone()),
        &RtOptions::default(),
        &Access {
            commander: Some(commander.local()),
            ..Access::default()
        },
    )?;
    let plant_addr = open
        .socketcand_addr()
        .ok_or_else(|| Error::Thread("the plant serves no socketcand address".into()))?;
    // The controller's config goes through its stdin: no file anyone could pre-create,
    // link or find left behind.
    let ctrl_text = toml::to_string(&ctrl_cfg).expect("a validated config serialises");
    let settle = s.controller.settle_s.unwrap_or(3.0);
    let duration = s
        .duration_s
        .unwrap_or_else(|| crate::scenario::file::default_duration_s(&ctrl_cfg, settle));
    let opts = RunOptions {
        rate_hz: 1.0 / cfg.sim.dt_s,
        lockstep: false,
        record: o.record.clone(),
        force: o.force,
        stats_json: None,
        duration_s: Some(duration),
        exit_on_safe_stop_s: Some(5.0),
        rt: RtOptions::default(),
        spin_us: 100,
        status_every_s: 1.0,
        scenario: Some(s.clone()),
        inject_socket: None,
        stats_log: None,
        stats_every_s: 60.0,
        signals: o.signals.clone(),
        console: o.console.clone(),
    };
    let plant_cfg = cfg.clone();
    let cfg_text = toml::to_string(&cfg).expect("a validated config serialises");
    let plant = std::thread::spawn(move || run(&plant_cfg, &cfg_text, open, &opts));
    let stream = commander.connect(plant_addr).map_err(Error::io(format!(
        "connecting the controller's socket to {plant_addr}"
    )))?;
    let exe = std::env::current_exe().map_err(Error::io("finding this executable"))?;
    let mut cmd = std::process::Command::new(exe);
    let fd = pass_stream(&mut cmd, &stream);
    cmd.arg("controller")
        .arg("-")
        .args(["--bus", &format!("socketcand-fd:{fd}")])
        .stdout(std::process::Stdio::null());
    let mut child = ChildGuard::spawn_with_stdin(&mut cmd, ctrl_text.into_bytes())
        .map_err(Error::io("starting the controller process"))?;
    drop(stream);
    let outcome = plant
        .join()
        .map_err(|_| Error::Thread("the plant thread panicked".into()))?;
    child.kill();
    let outcome = outcome?;
    let mut verdict = super::verdict::of_run(&outcome, &limits, true);
    let report = outcome
        .scenario
        .ok_or_else(|| Error::Thread("the run did not return a scenario report".into()))?;
    verdict.merge(super::verdict::of_scenario(&report));
    Ok(ScenarioOutcome {
        report,
        verdict,
        stats: outcome.report,
        console: outcome.console,
    })
}

/// A virtual-time rehearsal paced to the wall clock with the console serving it; the trip
/// waits for the console's Start.
fn watched(
    s: &Scenario,
    cfg: &Config,
    co: &crate::console::ConsoleOptions,
    o: &ScenarioOptions,
) -> Result<(
    ScenarioReport,
    crate::rt::HilLoop<crate::can::memory::MemoryBus, crate::scenario::EventEngine>,
    Option<crate::console::Console>,
)> {
    use crate::rt::hooks::{TripControl, TripRequest};
    if !co.addr.ip().is_loopback() && !co.allow_remote {
        return Err(Error::Usage(
            crate::console::ConsoleError::NotPermitted(co.addr).to_string(),
        ));
    }
    let (injector, injections) = crate::scenario::live::channel(cfg);
    let trip = Arc::new(TripControl::new(TripRequest::Hold));
    let mut console = None;
    let info = crate::console::info::Info::new(cfg, Some(s));
    let mut started = |cell, counters| {
        let c = super::run::start_console(
            co,
            crate::console::ConsoleSources {
                cell,
                counters,
                info: info.clone(),
                injector: Some(injector.clone()),
                trip: Some(trip.clone()),
            },
        )
        .map_err(|e| crate::scenario::ScenarioError::Io {
            path: co.addr.to_string(),
            message: e.to_string(),
        })?;
        tracing::info!("the trip waits for Start on the console");
        console = Some(c);
        Ok(())
    };
    let r = runner::run_with(
        s,
        cfg,
        o.record.as_deref(),
        o.force,
        Some(runner::Watched {
            injections,
            trip: trip.clone(),
            stop: o.signals.clone(),
            started: &mut started,
        }),
    )?;
    Ok((r.0, r.1, console))
}

/// Scenario files from the command line: files as given, directories as their `*.toml`
/// files in name order.
pub(crate) fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(Error::io(format!("reading {}", p.display())))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "toml"))
                .collect();
            v.sort();
            if v.is_empty() {
                return Err(Error::Usage(format!(
                    "{}: no *.toml scenarios",
                    p.display()
                )));
            }
            out.extend(v);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// The campaign's name and cases: a campaign file's sweep, or one case per scenario file
/// (directories as their `*.toml` files in name order). `--config` replaces every case's
/// shaft.
pub(crate) fn cases(paths: &[PathBuf], config: Option<&Path>) -> Result<(String, Vec<Case>)> {
    let read = |p: &Path| {
        super::read_config_text(p).map_err(|source| Error::Config {
            path: p.display().to_string(),
            source,
        })
    };
    let sweep_err = |p: &Path, e: crate::scenario::sweep::SweepError| {
        Error::Usage(format!("{}: {e}", p.display()))
    };
    let (name, mut cases) = if paths.len() == 1 && paths[0].is_file() {
        let text = read(&paths[0])?;
        if sweep::is_campaign(&text) {
            let dir = paths[0].parent().unwrap_or(Path::new("."));
            let files =
                expand(&sweep::scenario_paths(&text, dir).map_err(|e| sweep_err(&paths[0], e))?)?;
            let sources = files
                .iter()
                .map(|f| {
                    Ok(sweep::ScenarioSource {
                        path: f.clone(),
                        text: read(f)?,
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            let c = sweep::expand(&text, dir, &sources).map_err(|e| sweep_err(&paths[0], e))?;
            (c.name, c.cases)
        } else {
            let c = sweep::of_files(&expand(paths)?).map_err(|e| sweep_err(&paths[0], e))?;
            (c.name, c.cases)
        }
    } else {
        let c = sweep::of_files(&expand(paths)?).map_err(|e| sweep_err(&paths[0], e))?;
        (c.name, c.cases)
    };
    if let Some(cfg) = config {
        // A campaign's [[shaft]] rows name each case's shaft in its id: replacing them would
        // run `.../shaft-B/...` on another shaft under its name.
        if cases.iter().any(|c| c.config.is_some()) {
            return Err(Error::Usage(format!(
                "--config {}: the campaign names its shafts ([[shaft]]); give the shaft there, not on the command line",
                cfg.display()
            )));
        }
        for c in &mut cases {
            c.config = Some(cfg.to_path_buf());
        }
    }
    Ok((name, cases))
}

/// A campaign: list, or validate every case and run this runner's share.
fn run_campaign(a: &Args, console: bool, name: &str, all: &[Case]) -> Result<super::Ended> {
    if console || a.record.is_some() {
        return Err(Error::Usage(
            "--console and --record take one scenario; a campaign writes its reports with --out DIR".into(),
        ));
    }
    let shard = match &a.shard {
        Some(s) => Some(
            crate::scenario::shard::parse(s, &|k| std::env::var(k).ok()).map_err(Error::Usage)?,
        ),
        None => None,
    };
    let mine: Vec<Case> = all
        .iter()
        .filter(|c| shard.as_ref().is_none_or(|s| s.holds(&c.id)))
        .cloned()
        .collect();
    if a.list {
        let rows: Vec<serde_json::Value> = mine
            .iter()
            .map(|c| {
                serde_json::json!({
                    "id": c.id,
                    "file": c.file.display().to_string(),
                    "shard_of_4": crate::scenario::shard::of(&c.id, 4),
                })
            })
            .collect();
        match &a.json {
            Some(p) if p.as_os_str() == "-" => {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&rows).expect("serialises")
                )
            }
            Some(p) => {
                super::write_file(p, &serde_json::to_string_pretty(&rows).expect("serialises"))?
            }
            None => {
                for c in &mine {
                    println!("{}", c.id);
                }
                let of = shard
                    .as_ref()
                    .map(|s| format!(" (shard {}/{} of {})", s.k, s.n, all.len()))
                    .unwrap_or_default();
                eprintln!("{} case(s){of}", mine.len());
            }
        }
        return Ok(super::Ended::Pass);
    }
    if a.json.is_some() {
        return Err(Error::Usage(
            "--json takes one scenario (or --list); a campaign writes summary.json with --out DIR"
                .into(),
        ));
    }
    // Every case is checked before any runs: a typo in a sweep fails now, not after hours.
    for c in &mine {
        let bad = |e: &(dyn std::error::Error + 'static)| {
            Error::Usage(format!("case {}: {}", c.id, super::error_chain(e)))
        };
        let (s, cfg, _) =
            load_source(&c.file, c.text.as_deref(), c.config.as_deref()).map_err(|e| bad(&e))?;
        crate::scenario::file::controller_config(&cfg, &s.controller).map_err(|e| bad(&e))?;
    }
    let signals = if a.realtime {
        super::run::install_signals().map_err(Error::io("installing the signal handlers"))?
    } else {
        super::run::Signals::default()
    };
    let s = super::campaign::run(
        name,
        all,
        &mine,
        shard,
        &super::campaign::RunSpec {
            realtime: a.realtime,
            port: a.port,
            profile: a.profile,
            retries: a.retries,
            signals,
        },
    );
    print!("{}", s.text());
    if let Some(d) = &a.out {
        s.write(d)?;
        println!("wrote {}/summary.json, junit.xml, index.html", d.display());
    }
    if let Some(p) = &a.junit {
        super::write_file(p, &s.junit())?;
    }
    Ok(s.ended())
}
