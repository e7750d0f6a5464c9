//! `hoistsim simulate`: a whole trip in prescribed mode, faster than real time.

use super::error::OutputError;
use crate::config::Config;
use crate::plant::Model;
use crate::record::trace;
use crate::sim::{plot, run_trip, RunResult};
use std::io::Write;
use std::path::Path;

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// `hoistsim simulate CONFIG`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Config file (TOML).
    pub(crate) config: std::path::PathBuf,
    /// Model overrides.
    #[command(flatten)]
    pub(crate) flags: super::ModelFlags,
    /// Output directory (default: a run folder of its own, out/simulate/CONFIG-MODEL).
    #[arg(long)]
    pub(crate) out: Option<std::path::PathBuf>,
    /// Skip the PNG plots.
    #[arg(long)]
    pub(crate) no_plots: bool,
    /// Write a trace of more than 2 000 000 rows (see README "Reliability").
    #[arg(long)]
    pub(crate) allow_large_output: bool,
}

/// Run a whole prescribed trip faster than real time; write trace.csv, summary.json, PNGs;
/// print the summary and a verdict.
pub fn exec(a: Args) -> super::Result<super::Ended> {
    let cfg = super::load(&a.config, Some(&a.flags))?;
    check_output_size(&cfg, a.allow_large_output)?;
    if let Some(w) = crate::model::cost::batch_warning(&cfg) {
        tracing::warn!("{w}");
    }
    let out = a.out.unwrap_or_else(|| default_run_dir(&a.config, &cfg));
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {percent}% ({elapsed} elapsed, ~{eta} left)",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    bar.set_message("simulating");
    let (model, res) = simulate(&cfg, |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    });
    bar.finish_and_clear();
    let cfg_text = toml::to_string(&cfg).map_err(|e| super::Error::Usage(e.to_string()))?;
    // The trace and summary are written while the figures render (off each other's path).
    std::fs::create_dir_all(&out).map_err(io_err(&out))?;
    let (written, plotted) = std::thread::scope(|sc| {
        let plots = (!a.no_plots).then(|| sc.spawn(|| write_plots(&out, &res)));
        let written = write_results(&out, &res, &cfg_text);
        (written, plots.map(|h| h.join()))
    });
    written?;
    match plotted {
        Some(Ok(r)) => {
            r?;
        }
        Some(Err(_)) => {
            return Err(OutputError::Io {
                path: out.display().to_string(),
                source: std::io::Error::other("the plotting thread panicked"),
            }
            .into())
        }
        None => {}
    }
    print!("{}", summary_text(&model.label(), &res));
    println!("  wrote {}", out.display());
    let mut v = super::verdict::Verdict::default();
    if let Some(f) = &res.summary.fault {
        v.fail(format!("the run ended early: {f}"));
    }
    Ok(v.print())
}

/// The lines `simulate` prints about a run.
pub(crate) fn summary_text(label: &str, res: &RunResult) -> String {
    use std::fmt::Write as _;
    let s = &res.summary;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{label}: {:.1} s simulated in {:.2} s (real-time factor {:.0})",
        s.duration_s, s.wall_time_s, s.real_time_factor
    );
    for (b, br) in s.branch.iter().enumerate() {
        let _ = writeln!(
            t,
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
    if let Some(set) = &s.rope_set {
        for (i, r) in set.rope.iter().enumerate() {
            let _ = writeln!(
                t,
                "  rope {}: at the conveyances {:.1}..{:.1} kN (branch 1), {:.1}..{:.1} kN (branch 2); peak at the wheel {:.1} / {:.1} kN; crept {:+.1} mm in its groove (fastest {:.2} mm/s)",
                i + 1,
                r.min_tension_cabin_n[0] / 1e3,
                r.peak_tension_cabin_n[0] / 1e3,
                r.min_tension_cabin_n[1] / 1e3,
                r.peak_tension_cabin_n[1] / 1e3,
                r.peak_tension_drum_n[0] / 1e3,
                r.peak_tension_drum_n[1] / 1e3,
                r.final_creep_m * 1e3,
                r.max_creep_speed_m_s * 1e3
            );
        }
        let _ = writeln!(
            t,
            "  {} ropes per side: largest spread at the conveyances {:.1} kN at {:.2} s (branch 1), {:.1} kN at {:.2} s (branch 2); largest imbalance {:.2} % / {:.2} % of the mean",
            set.ropes,
            set.max_spread_cabin_n[0] / 1e3,
            set.max_spread_t_s[0],
            set.max_spread_cabin_n[1] / 1e3,
            set.max_spread_t_s[1],
            set.max_imbalance_percent[0],
            set.max_imbalance_percent[1]
        );
    }
    let _ = writeln!(
        t,
        "  peak drive torque {:.1} kN m, slack events {}, energy residual {:.2e}",
        s.peak_drive_torque_nm / 1e3,
        s.slack_events,
        s.max_energy_residual_rel
    );
    t
}

/// Most trace rows `simulate` writes unless `--allow-large-output` (about 1.4 GB of CSV and as
/// much memory while the run lasts).
pub(crate) const MAX_TRACE_ROWS: u64 = 2_000_000;

/// The trace rows a batch run of `cfg` writes (every `sim.trace_every` ticks, plus the ends).
pub(crate) fn trace_rows(cfg: &Config) -> u64 {
    let model = crate::model::build(cfg);
    let ticks = ((model.motion.end_time_s() + cfg.sim.settle_s) / cfg.sim.dt_s).ceil();
    (ticks / cfg.sim.trace_every as f64) as u64 + 2
}

/// Refuse a run whose trace would pass [`MAX_TRACE_ROWS`] unless `allow`.
pub(crate) fn check_output_size(cfg: &Config, allow: bool) -> Result<(), super::Error> {
    let rows = trace_rows(cfg);
    if rows > MAX_TRACE_ROWS && !allow {
        return Err(super::Error::Usage(format!(
            "the trace would have {rows} rows (about {:.1} GB): more than {MAX_TRACE_ROWS}; raise sim.trace_every (now {}), lengthen sim.dt_s, or pass --allow-large-output",
            rows as f64 * 700.0 / 1e9,
            cfg.sim.trace_every
        )));
    }
    Ok(())
}

/// Run the configured trip; `progress` sees (done, total) ticks.
pub(crate) fn simulate(cfg: &Config, progress: impl FnMut(u64, u64)) -> (Model, RunResult) {
    let model = crate::model::build(cfg);
    let res = run_trip(&model, cfg.sim.settle_s, cfg.sim.trace_every, progress);
    (model, res)
}

/// Where `simulate` writes without `--out`: a folder of this run's own,
/// `out/simulate/<config file stem>-<model>` (e.g. `out/simulate/paper-case1-lumped-n100`), so
/// two runs never mix their files.
pub(crate) fn default_run_dir(config: &Path, cfg: &Config) -> std::path::PathBuf {
    let stem = config
        .file_stem()
        .map_or_else(|| "config".into(), |s| s.to_string_lossy().into_owned());
    let model: String = crate::model::build(cfg)
        .label()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let model = model
        .split('-')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("-");
    std::path::Path::new("out")
        .join("simulate")
        .join(format!("{stem}-{model}"))
}

/// Write `trace.csv` and `summary.json` into `dir`; the summary carries the run's
/// provenance (tool version, commit, DBC and config hashes, start time) like a recording's
/// `meta.json`.
pub(crate) fn write_results(
    dir: &Path,
    res: &RunResult,
    config_text: &str,
) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let p = dir.join("trace.csv");
    let f = std::fs::File::create(&p).map_err(io_err(&p))?;
    let mut w = std::io::BufWriter::new(f);
    trace::write_trace(&mut w, &res.trace, res.initial_mechanical_j).map_err(io_err(&p))?;
    w.flush().map_err(io_err(&p))?;
    let p = dir.join("summary.json");
    let mut v = serde_json::to_value(&res.summary).expect("summary serialises");
    if let Some(m) = v.as_object_mut() {
        m.insert(
            "provenance".into(),
            serde_json::to_value(crate::provenance::Provenance::now(config_text))
                .expect("provenance serialises"),
        );
    }
    let text = serde_json::to_string_pretty(&v).expect("summary serialises");
    std::fs::write(&p, text + "\n").map_err(io_err(&p))?;
    Ok(())
}

/// Write the per-run figures (like the paper's Figs. 4-8) into `dir`.
pub(crate) fn write_plots<'r>(dir: &Path, res: &'r RunResult) -> Result<Vec<String>, OutputError> {
    let tr = &res.trace;
    let pts = |f: &dyn Fn(&crate::plant::Outputs) -> f64| {
        tr.iter().map(|o| (o.t_s, f(o))).collect::<Vec<_>>()
    };
    let label = res.summary.model.as_str();
    // The figures are gathered, then rendered on every core.
    let mut figs: Vec<(String, String, String, Vec<plot::Series<'r>>)> = Vec::new();
    let mut one = |name: &str,
                   title: &str,
                   y: &str,
                   series: Vec<plot::Series<'r>>|
     -> Result<(), OutputError> {
        figs.push((name.into(), title.into(), y.into(), series));
        Ok(())
    };
    for b in 0..2 {
        let n = b + 1;
        one(
            &format!("elongation{n}.png"),
            &format!("Elongation of branch {n} at the cabin ({label})"),
            "u [m]",
            vec![plot::Series {
                label,
                points: pts(&|o| o.branch[b].elongation_m),
            }],
        )?;
        one(
            &format!("elongation_rate{n}.png"),
            &format!("Deformation velocity of branch {n} ({label})"),
            "du/dt [m/s]",
            vec![plot::Series {
                label,
                points: pts(&|o| o.branch[b].elongation_rate_m_s),
            }],
        )?;
    }
    one(
        "tension.png",
        &format!("Rope tension ({label})"),
        "T [kN]",
        vec![
            plot::Series {
                label: "branch 1 at wheel",
                points: pts(&|o| o.branch[0].tension_drum_n / 1e3),
            },
            plot::Series {
                label: "branch 1 at cabin",
                points: pts(&|o| o.branch[0].tension_cabin_n / 1e3),
            },
            plot::Series {
                label: "branch 2 at wheel",
                points: pts(&|o| o.branch[1].tension_drum_n / 1e3),
            },
            plot::Series {
                label: "branch 2 at cabin",
                points: pts(&|o| o.branch[1].tension_cabin_n / 1e3),
            },
        ],
    )?;
    one(
        "motion.png",
        &format!("Cabin 1 depth and hoisting speed ({label})"),
        "depth [100 m], speed [m/s]",
        vec![
            plot::Series {
                label: "cabin 1 depth / 100",
                points: pts(&|o| o.cabin[0].depth_m / 100.0),
            },
            plot::Series {
                label: "cabin 1 hoisting speed",
                points: pts(&|o| -o.cabin[0].velocity_m_s),
            },
        ],
    )?;
    one(
        "drive_torque.png",
        &format!("Drive torque the motion needs ({label})"),
        "M [kN m]",
        vec![plot::Series {
            label,
            points: pts(&|o| o.drive_torque_nm / 1e3),
        }],
    )?;
    let done = crate::sim::parallel::map_ordered(
        &figs,
        |(name, title, y, series)| plot::line_plot(&dir.join(name), title, "t [s]", y, series),
        |_, _| {},
    );
    let mut written = Vec::new();
    for ((name, ..), r) in figs.iter().zip(done) {
        let p = dir.join(name);
        r.unwrap_or_else(|| {
            Err(plot::PlotError::Draw {
                path: p.display().to_string(),
                message: "the plotting worker panicked".into(),
            })
        })?;
        written.push(p.display().to_string());
    }
    Ok(written)
}
