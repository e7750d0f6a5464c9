//! The `hoistsim` binary: CLI parsing, tracing setup, config load, then a library call.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use hoistsim::app::{self, ModelOverride};
use hoistsim::config::{Config, RopeModelKind};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "hoistsim",
    version,
    about = "HIL plant simulator of a deep-mine friction (Koepe) hoist"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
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
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Skip the PNG plots.
        #[arg(long)]
        no_plots: bool,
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

fn load(path: &std::path::Path, flags: Option<&ModelFlags>) -> Result<Config> {
    let mut cfg = Config::load(path).with_context(|| format!("loading {}", path.display()))?;
    if let Some(f) = flags {
        f.to_override()
            .apply(&mut cfg)
            .context("applying command-line overrides")?;
    }
    Ok(cfg)
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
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
        } => {
            let cfg = load(&config, Some(&flags))?;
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
            app::simulate::write_results(&out, &res)?;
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
                    "  branch {}: static {:.4} m (closed form {:.4} m), max {:.4} m at {:.3} s, max swing {:.4} m ({:.2}-{:.2} s), wheel tension {:.1}..{:.1} kN",
                    b + 1,
                    br.static_elongation_m,
                    br.static_elongation_closed_form_m,
                    br.max_elongation_m,
                    br.max_elongation_t_s,
                    br.max_swing.amplitude_m,
                    br.max_swing.from_s,
                    br.max_swing.to_s,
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
            if let Some(f) = &s.fault {
                anyhow::bail!("run ended early: {f}");
            }
            println!("  wrote {}", out.display());
        }
        Cmd::Paper { config_dir, out } => {
            let rows = app::paper::run_all(&config_dir).context("running the paper cases")?;
            let table = app::paper::table(&rows);
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            std::fs::write(out.join("validation-table.md"), &table).context("writing the table")?;
            app::paper::figures(&out, &rows)?;
            print!("{table}");
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}
