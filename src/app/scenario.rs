//! `hoistsim scenario FILE`: run a commissioning rehearsal against the reference controller
//! and print its pass/fail report. Virtual time by default (deterministic, as fast as the
//! machine goes); `--realtime` runs the plant's real-time loop on socketcand with the
//! reference controller as a second process, as a controller under test would be connected.

use super::run::{run, stop_flag, RunOptions};
use crate::can::any::BusSpec;
use crate::config::Config;
use crate::rt::sched::RtOptions;
use crate::scenario::report::ScenarioReport;
use crate::scenario::runner;
use crate::scenario::Scenario;
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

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
}

/// Load the scenario and the shaft config it names.
pub fn load(file: &Path, config: Option<&Path>) -> anyhow::Result<(Scenario, Config, String)> {
    let s = Scenario::load(file)?;
    let cfg_path = config
        .map(Path::to_path_buf)
        .or_else(|| s.config.clone())
        .with_context(|| {
            format!(
                "{}: no `config` in the scenario and no --config given",
                file.display()
            )
        })?;
    let text = std::fs::read_to_string(&cfg_path)
        .with_context(|| format!("reading {}", cfg_path.display()))?;
    let cfg = s.shaft_config(&text).with_context(|| {
        format!(
            "loading {} with the scenario's [plant] keys",
            cfg_path.display()
        )
    })?;
    s.check_against(&cfg)?;
    Ok((s, cfg, text))
}

/// Run one scenario; returns its report.
pub fn scenario(o: &ScenarioOptions) -> anyhow::Result<ScenarioReport> {
    let (s, mut cfg, text) = load(&o.file, o.config.as_deref())?;
    if !o.realtime {
        let (report, _) = runner::run(&s, &cfg, o.record.as_deref())?;
        return Ok(report);
    }
    // Real time: the controller is an ordinary process on TCP; give the watchdog 100 ms.
    cfg.hil.watchdog_ticks = cfg.hil.watchdog_ticks.max(100);
    let ctrl_cfg = runner::controller_config(&cfg, &s.controller)?;
    let dir = o.record.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("hoistsim-scenario-{}", std::process::id()))
    });
    std::fs::create_dir_all(&dir)?;
    let ctrl_path = dir.join("controller-config.toml");
    std::fs::write(&ctrl_path, toml::to_string(&ctrl_cfg)?)?;
    let addr = format!("127.0.0.1:{}", o.port);
    let settle = s.controller.settle_s.unwrap_or(3.0);
    let duration = s
        .duration_s
        .unwrap_or_else(|| runner::default_duration_s(&ctrl_cfg, settle));
    let opts = RunOptions {
        bus: BusSpec::Socketcand(addr.clone()),
        rate_hz: 1.0 / cfg.sim.dt_s,
        lockstep: false,
        record: o.record.clone(),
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
    };
    let plant_cfg = cfg.clone();
    let _ = text;
    let cfg_text = toml::to_string(&cfg)?;
    let plant = std::thread::spawn(move || run(&plant_cfg, &cfg_text, &opts));
    let exe = std::env::current_exe()?;
    let mut child = std::process::Command::new(exe)
        .arg("controller")
        .arg(&ctrl_path)
        .args(["--bus", &format!("socketcand:{addr}")])
        .spawn()
        .context("starting the controller process")?;
    let outcome = plant
        .join()
        .map_err(|_| anyhow::anyhow!("plant thread panicked"))??;
    stop_flag().store(true, Ordering::Relaxed);
    let _ = child.kill();
    let _ = child.wait();
    outcome
        .scenario
        .context("the run did not return a scenario report")
}
