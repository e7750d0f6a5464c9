//! `hoistsim simulate`: a whole trip in prescribed mode, faster than real time.

use crate::config::Config;
use crate::plant::Model;
use crate::record::trace;
use crate::sim::{plot, run_trip, RunResult};
use std::io::Write;
use std::path::Path;
use thiserror::Error;

/// Failure writing results.
#[derive(Debug, Error)]
pub enum OutputError {
    /// File system.
    #[error("writing {path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Plot.
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Most trace rows `simulate` writes unless `--allow-large-output` (about 1.4 GB of CSV and as
/// much memory while the run lasts).
pub const MAX_TRACE_ROWS: u64 = 2_000_000;

/// The trace rows a batch run of `cfg` writes (every `sim.trace_every` ticks, plus the ends).
pub fn trace_rows(cfg: &Config) -> u64 {
    let model = crate::model::build(cfg);
    let ticks = ((model.motion.end_time_s() + cfg.sim.settle_s) / cfg.sim.dt_s).ceil();
    (ticks / cfg.sim.trace_every as f64) as u64 + 2
}

/// Refuse a run whose trace would pass [`MAX_TRACE_ROWS`] unless `allow`.
pub fn check_output_size(cfg: &Config, allow: bool) -> Result<(), crate::Error> {
    let rows = trace_rows(cfg);
    if rows > MAX_TRACE_ROWS && !allow {
        return Err(crate::Error::Usage(format!(
            "the trace would have {rows} rows (about {:.1} GB): more than {MAX_TRACE_ROWS}; raise sim.trace_every (now {}), lengthen sim.dt_s, or pass --allow-large-output",
            rows as f64 * 700.0 / 1e9,
            cfg.sim.trace_every
        )));
    }
    Ok(())
}

/// Run the configured trip; `progress` sees (done, total) ticks.
pub fn simulate(cfg: &Config, progress: impl FnMut(u64, u64)) -> (Model, RunResult) {
    let model = crate::model::build(cfg);
    let res = run_trip(&model, cfg.sim.settle_s, cfg.sim.trace_every, progress);
    (model, res)
}

/// Where `simulate` writes without `--out`: a folder of this run's own,
/// `out/simulate/<config file stem>-<model>` (e.g. `out/simulate/paper-case1-lumped-n100`), so
/// two runs never mix their files.
pub fn default_run_dir(config: &Path, cfg: &Config) -> std::path::PathBuf {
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
pub fn write_results(dir: &Path, res: &RunResult, config_text: &str) -> Result<(), OutputError> {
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
pub fn write_plots(dir: &Path, res: &RunResult) -> Result<Vec<String>, OutputError> {
    let tr = &res.trace;
    let pts = |f: &dyn Fn(&crate::plant::Outputs) -> f64| {
        tr.iter().map(|o| (o.t_s, f(o))).collect::<Vec<_>>()
    };
    let label = res.summary.model.as_str();
    let mut written = Vec::new();
    let mut one = |name: &str,
                   title: &str,
                   y: &str,
                   series: Vec<plot::Series<'_>>|
     -> Result<(), OutputError> {
        let p = dir.join(name);
        plot::line_plot(&p, title, "t [s]", y, &series)?;
        written.push(p.display().to_string());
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
    Ok(written)
}
