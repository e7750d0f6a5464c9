//! `hoistsim demo`: the main job on a fresh machine. The plant serves socketcand on
//! 127.0.0.1, the reference controller runs as a second process and closes the loop over CAN
//! frames, a live status line shows the trip, and a summary table and a PNG plot end it.
//! No CAN hardware, no vcan, no root.

use super::run::{run, stop_flag, RunOptions};
use crate::can::any::BusSpec;
use crate::config::Config;
use crate::rt::sched::RtOptions;
use crate::sim::{plot, trace};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

/// Demo options.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Config file.
    pub config: PathBuf,
    /// Lockstep (as fast as the two processes can exchange frames) instead of real time.
    pub lockstep: bool,
    /// TCP port of the socketcand server.
    pub port: u16,
    /// Output directory (recording, statistics, plot).
    pub out: PathBuf,
}

/// Run the demo; returns the summary text.
pub fn demo(o: &DemoOptions) -> anyhow::Result<String> {
    use anyhow::Context;
    let text = std::fs::read_to_string(&o.config)
        .with_context(|| format!("reading {}", o.config.display()))?;
    let mut cfg = Config::from_toml_str(&text)?;
    if !o.lockstep {
        // The controller is an ordinary (not real-time) process talking TCP: give the watchdog
        // 100 ms instead of a few cycles so scheduling hiccups of this VM do not trip it.
        cfg.hil.watchdog_ticks = cfg.hil.watchdog_ticks.max(100);
    }
    let cfg_text = toml::to_string(&cfg)?;
    std::fs::create_dir_all(&o.out)?;
    let cfg_path = o.out.join("demo-config.toml");
    std::fs::write(&cfg_path, &cfg_text)?;
    let addr = format!("127.0.0.1:{}", o.port);
    let rate = 1.0 / cfg.sim.dt_s;
    let opts = RunOptions {
        bus: BusSpec::Socketcand(addr.clone()),
        rate_hz: rate,
        lockstep: o.lockstep,
        record: Some(o.out.join("recording")),
        stats_json: Some(o.out.join("stats.json")),
        duration_s: None,
        exit_on_safe_stop_s: None,
        rt: RtOptions::default(),
        spin_us: 100,
        status_every_s: 1.0,
        scenario: None,
        inject_socket: None,
        stats_log: None,
        stats_every_s: 60.0,
    };
    let plant_cfg = cfg.clone();
    let plant = std::thread::spawn(move || run(&plant_cfg, &cfg_text, &opts));
    let exe = std::env::current_exe()?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("controller")
        .arg(&cfg_path)
        .args(["--bus", &format!("socketcand:{addr}")]);
    if o.lockstep {
        cmd.arg("--lockstep");
    }
    let status = cmd.status().context("starting the controller process")?;
    stop_flag().store(true, Ordering::Relaxed);
    let outcome = plant
        .join()
        .map_err(|_| anyhow::anyhow!("plant thread panicked"))??;
    anyhow::ensure!(status.success(), "controller process failed: {status}");
    let rec = o.out.join("recording");
    let summary = summarize(&cfg, &rec.join(trace_file()), &outcome.report)?;
    plot_trip(&rec.join(trace_file()), &o.out.join("demo.png"))?;
    Ok(summary)
}

fn trace_file() -> &'static str {
    crate::rt::record::TRACE
}

fn summarize(
    cfg: &Config,
    trace_path: &Path,
    report: &crate::rt::stats::Report,
) -> anyhow::Result<String> {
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
    )?;
    let n = c[0].len();
    let (imax, umax) =
        c[2].iter().enumerate().fold(
            (0, f64::MIN),
            |a, (i, v)| if *v > a.1 { (i, *v) } else { a },
        );
    let tmax = c[3].iter().chain(&c[4]).cloned().fold(f64::MIN, f64::max);
    let tmin = c[3].iter().chain(&c[4]).cloned().fold(f64::MAX, f64::min);
    let p = crate::model::Params::from_config(cfg);
    let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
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
    Ok(s)
}

fn plot_trip(trace_path: &Path, png: &Path) -> anyhow::Result<()> {
    let c = trace::read_columns(
        trace_path,
        &["t_s", "elongation1_m", "tension1_drum_n", "cabin1_depth_m"],
    )?;
    let pts = |i: usize, k: f64| {
        c[0].iter()
            .zip(&c[i])
            .map(|(t, v)| (*t, v * k))
            .collect::<Vec<_>>()
    };
    plot::line_plot(
        png,
        "HIL demo: trip closed over CAN (socketcand)",
        "t [s]",
        "u1 [m], T1 [MN], depth [km]",
        &[
            plot::Series {
                label: "elongation branch 1 [m]",
                points: pts(1, 1.0),
            },
            plot::Series {
                label: "wheel tension branch 1 [MN]",
                points: pts(2, 1e-6),
            },
            plot::Series {
                label: "cabin 1 depth [km]",
                points: pts(3, 1e-3),
            },
        ],
    )?;
    Ok(())
}
