//! `hoistsim scenario FILE`: run a commissioning rehearsal against the reference controller
//! and print its pass/fail report. Virtual time by default (deterministic, as fast as the
//! machine goes); `--realtime` runs the plant's real-time loop on socketcand with the
//! reference controller as a second process, as a controller under test would be connected.

use super::child::ChildGuard;
use super::run::{open_bus, run, RunOptions};
use super::verdict::Verdict;
use crate::can::any::BusSpec;
use crate::config::Config;
use crate::rt::sched::RtOptions;
use crate::scenario::report::ScenarioReport;
use crate::scenario::runner;
use crate::scenario::Scenario;
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Options.
#[derive(Debug, Clone)]
pub struct ScenarioOptions {
    /// Scenario file.
    pub file: PathBuf,
    /// Shaft config (overrides the scenario's `config`).
    pub config: Option<PathBuf>,
    /// Real time over socketcand instead of virtual time.
    pub realtime: bool,
    /// socketcand port for `--realtime`.
    pub port: u16,
    /// Record into this directory.
    pub record: Option<PathBuf>,
    /// Overwrite an existing recording there.
    pub force: bool,
    /// Set to stop (signals).
    pub stop: Arc<AtomicBool>,
    /// Serve the operator console (virtual time is then paced to the wall clock).
    pub console: Option<crate::console::ConsoleOptions>,
}

/// Load the scenario and the shaft config it names.
pub fn load(file: &Path, config: Option<&Path>) -> Result<(Scenario, Config, String)> {
    let s = Scenario::load(file)?;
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

/// A scenario's outcome: its report and the verdict (expectations, and in real time the
/// loop's timing).
pub struct ScenarioOutcome {
    /// The report.
    pub report: ScenarioReport,
    /// The verdict.
    pub verdict: Verdict,
}

/// The verdict of a report: every failed expectation is a reason.
pub fn verdict_of(r: &ScenarioReport) -> Verdict {
    let mut v = Verdict::default();
    for x in r.expects.iter().filter(|x| !x.pass) {
        v.fail(format!("expectation failed: {}: {}", x.label, x.measured));
    }
    v
}

/// Run one scenario.
pub fn scenario(o: &ScenarioOptions) -> Result<ScenarioOutcome> {
    let (s, cfg, _text) = load(&o.file, o.config.as_deref())?;
    if !o.realtime {
        let (report, _) = match &o.console {
            None => runner::run(&s, &cfg, o.record.as_deref(), o.force)?,
            Some(co) => watched(&s, &cfg, co, o)?,
        };
        let verdict = verdict_of(&report);
        return Ok(ScenarioOutcome { report, verdict });
    }
    let ctrl_cfg = runner::controller_config(&cfg, &s.controller)?;
    // Bind first: a taken port fails here, before the controller starts.
    let addr = format!("127.0.0.1:{}", o.port);
    let open = open_bus(
        &BusSpec::Socketcand(addr.clone()),
        &RtOptions::default(),
        &super::run::Access::default(),
    )?;
    let tmp = tempdir_for_controller()?;
    let ctrl_path = tmp.join("controller-config.toml");
    std::fs::write(
        &ctrl_path,
        toml::to_string(&ctrl_cfg).expect("a validated config serialises"),
    )
    .map_err(Error::io(format!("writing {}", ctrl_path.display())))?;
    let settle = s.controller.settle_s.unwrap_or(3.0);
    let duration = s
        .duration_s
        .unwrap_or_else(|| runner::default_duration_s(&ctrl_cfg, settle));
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
        stop: o.stop.clone(),
        console: o.console.clone(),
    };
    let plant_cfg = cfg.clone();
    let cfg_text = toml::to_string(&cfg).expect("a validated config serialises");
    let plant = std::thread::spawn(move || run(&plant_cfg, &cfg_text, open, &opts));
    let exe = std::env::current_exe().map_err(Error::io("finding this executable"))?;
    let mut child = ChildGuard::spawn(
        std::process::Command::new(exe)
            .arg("controller")
            .arg(&ctrl_path)
            .args(["--bus", &format!("socketcand:{addr}")])
            .stdout(std::process::Stdio::null()),
    )
    .map_err(Error::io("starting the controller process"))?;
    let outcome = plant
        .join()
        .map_err(|_| Error::Thread("the plant thread panicked".into()))?;
    child.kill();
    let _ = std::fs::remove_dir_all(&tmp);
    let outcome = outcome?;
    let report = outcome
        .scenario
        .ok_or_else(|| Error::Thread("the run did not return a scenario report".into()))?;
    let mut verdict = verdict_of(&report);
    // Real time: the loop's timing decides whether the result counts.
    let lv = super::verdict::of_loop(
        &outcome.events,
        &outcome.report,
        cfg.hil.max_stall_ms,
        false,
    );
    for r in lv
        .reasons
        .into_iter()
        .filter(|r| r.starts_with("timing invalid") || r.starts_with("recording"))
    {
        verdict.fail(r);
    }
    Ok(ScenarioOutcome { report, verdict })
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
            stop: o.stop.clone(),
            started: &mut started,
        }),
    )?;
    drop(console);
    Ok(r)
}

/// A private directory for the controller's config.
fn tempdir_for_controller() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("hoistsim-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&d).map_err(Error::io(format!("creating {}", d.display())))?;
    Ok(d)
}

/// Scenario files from the command line: files as given, directories as their `*.toml`
/// files in name order.
pub fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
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

/// One campaign entry: the file and how it ended.
pub type CampaignResult = (PathBuf, Result<ScenarioOutcome>);

/// Run every file in virtual time, as many at once as there are cores; results in the
/// files' order.
pub fn campaign(files: &[PathBuf], config: Option<&Path>) -> Vec<CampaignResult> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(files.len())
        .max(1);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: std::sync::Mutex<Vec<Option<Result<ScenarioOutcome>>>> =
        std::sync::Mutex::new((0..files.len()).map(|_| None).collect());
    std::thread::scope(|sc| {
        for _ in 0..workers {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(f) = files.get(i) else { break };
                let r = scenario(&ScenarioOptions {
                    file: f.clone(),
                    config: config.map(Path::to_path_buf),
                    realtime: false,
                    port: 0,
                    record: None,
                    force: false,
                    stop: Arc::new(AtomicBool::new(false)),
                    console: None,
                });
                if let Ok(mut v) = results.lock() {
                    v[i] = Some(r);
                }
            });
        }
    });
    let results = results.into_inner().unwrap_or_default();
    files
        .iter()
        .cloned()
        .zip(results)
        .map(|(f, r)| {
            (
                f,
                r.unwrap_or_else(|| Err(Error::Thread("a campaign worker panicked".into()))),
            )
        })
        .collect()
}

/// (passed, failed, could not run).
pub fn tally(c: &[CampaignResult]) -> (usize, usize, usize) {
    c.iter().fold((0, 0, 0), |(p, f, e), (_, r)| match r {
        Ok(o) if o.verdict.passed() => (p + 1, f, e),
        Ok(_) => (p, f + 1, e),
        Err(_) => (p, f, e + 1),
    })
}

/// The campaign as JUnit XML (scenarios that could not run are a failed `verdict` case).
pub fn junit(c: &[CampaignResult]) -> String {
    let names: Vec<String> = c.iter().map(|(f, _)| f.display().to_string()).collect();
    let errors: Vec<(ScenarioReport, Vec<String>)> = c
        .iter()
        .filter_map(|(f, r)| {
            r.as_ref().err().map(|e| {
                let mut rep = ScenarioReport::empty(&f.display().to_string());
                rep.passed = false;
                (rep, vec![format!("could not run: {e}")])
            })
        })
        .collect();
    let mut errs = errors.iter();
    let cases: Vec<crate::scenario::junit::Case<'_>> = c
        .iter()
        .zip(&names)
        .map(|((_, r), name)| match r {
            Ok(o) => crate::scenario::junit::Case {
                file: name,
                report: &o.report,
                reasons: &o.verdict.reasons,
            },
            Err(_) => {
                let (rep, reasons) = errs.next().expect("one per error");
                crate::scenario::junit::Case {
                    file: name,
                    report: rep,
                    reasons,
                }
            }
        })
        .collect();
    crate::scenario::junit::xml(&cases)
}
