//! The commands behind the thin binary: one file per command, each with its own
//! `#[derive(clap::Args)] Args`, an `exec(Args) -> Result<Ended>` and its own printing;
//! `main.rs` is only the table of them. Shared here: how a command ended (the exit code),
//! the model flags, the console flags and config loading.

pub(crate) mod bus;
pub mod campaign;
pub(crate) mod campaign_html;
pub mod check;
pub mod child;
pub mod completions;
pub mod config_reference;
pub mod controller;
pub mod demo;
pub mod eds;
pub mod error;
pub mod export;
pub mod fmu;
pub mod inject;
pub mod manpages;
pub mod monitor;
pub(crate) mod outcome;
pub mod paper;
pub mod replay;
pub mod report;
pub mod run;
pub mod scenario;
pub mod simulate;
pub mod terminal;
pub mod verdict;

pub(crate) use error::{Error, Result};

use crate::config::{Config, RopeModelKind};
use std::path::{Path, PathBuf};

/// How a command ended; each outcome has one exit code (README "Verdicts and exit codes").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// PASS (or a command that did its job): 0.
    Pass,
    /// FAILED verdict, failed expectation, differing replay, refused request: 1.
    Failed,
    /// INCONCLUSIVE: the plant declared the run's timing invalid (a host stall), so it says
    /// nothing about the controller; run it again: 4.
    Inconclusive,
    /// INTERRUPTED by SIGINT or SIGTERM before the run ended: 130.
    Interrupted,
}

impl Ended {
    /// The process exit code.
    pub fn exit_code(self) -> u8 {
        match self {
            Ended::Pass => 0,
            Ended::Failed => 1,
            Ended::Inconclusive => 4,
            Ended::Interrupted => 130,
        }
    }
}

/// The chain of an error's causes as one line, each cause once (a message that already
/// quotes its cause is not followed by it again).
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut parts: Vec<String> = vec![e.to_string()];
    let mut src = e.source();
    while let Some(s) = src {
        let t = s.to_string();
        if !parts.iter().any(|p| p.contains(&t)) {
            parts.push(t);
        }
        src = s.source();
    }
    parts.join(": ")
}

/// `--model NAME`: the rope models of the plant's registry, by their names, each with its
/// one line of help.
impl clap::ValueEnum for RopeModelKind {
    fn value_variants<'a>() -> &'a [Self] {
        RopeModelKind::ALL
    }
    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()).help(self.what()))
    }
}

/// `--integrator NAME`: the lumped chain's integration schemes.
impl clap::ValueEnum for crate::config::LumpedIntegrator {
    fn value_variants<'a>() -> &'a [Self] {
        &[Self::Auto, Self::Imex, Self::Explicit]
    }
    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        let help = match self {
            Self::Auto => "the cheaper of the two each tick (explicit unless the damping makes it 6x imex's sub-steps)",
            Self::Imex => {
                "implicit Kelvin-Voigt damping; the sub-step from the elastic waves alone"
            }
            Self::Explicit => "every force explicit; the sub-step also bounded by the damping",
        };
        Some(clap::builder::PossibleValue::new(self.name()).help(help))
    }
}

/// Flags that override the config's `[model]` and `sim.dt_s`.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct ModelFlags {
    /// Rope model (overrides model.rope).
    #[arg(long, value_enum)]
    pub(crate) model: Option<RopeModelKind>,
    /// Galerkin modes per branch (overrides model.modes).
    #[arg(long)]
    pub(crate) modes: Option<usize>,
    /// Lumped segments over the shaft depth (overrides model.segments).
    #[arg(long)]
    pub(crate) segments: Option<usize>,
    /// Lumped chain's integrator (overrides model.integrator).
    #[arg(long, value_enum)]
    pub(crate) integrator: Option<crate::config::LumpedIntegrator>,
    /// Plant tick in seconds (overrides sim.dt_s).
    #[arg(long)]
    pub(crate) dt_s: Option<f64>,
}

impl ModelFlags {
    /// As an override.
    pub(crate) fn to_override(&self) -> ModelOverride {
        ModelOverride {
            rope: self.model,
            modes: self.modes,
            segments: self.segments,
            integrator: self.integrator,
            dt_s: self.dt_s,
        }
    }
}

/// The console flags of a command whose only listener is the console (`demo`,
/// `scenario`): there `--allow-remote` opens the console alone (`run`'s also opens
/// socketcand, so `run` keeps its own).
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct ConsoleOnlyFlags {
    #[command(flatten)]
    pub(crate) console: ConsoleFlags,
    /// Let the console listen on an address other than loopback (controls still need
    /// the token).
    #[arg(long)]
    pub(crate) allow_remote: bool,
}

impl ConsoleOnlyFlags {
    /// The console's options, checked now (see [`ConsoleFlags::options`]).
    pub(crate) fn options(&self) -> Result<Option<crate::console::ConsoleOptions>> {
        self.console.options(self.allow_remote)
    }
}

/// `--console ADDR` and the names it answers under.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct ConsoleFlags {
    /// Serve the operator console here (e.g. 127.0.0.1:8080; port 0 picks one); the URL
    /// with its control token is printed at start. A non-loopback address needs
    /// --allow-remote.
    #[arg(long, value_name = "ADDR")]
    pub(crate) console: Option<std::net::SocketAddr>,
    /// A host name the console also answers under (repeatable; its bound address and, on
    /// loopback, `localhost` always): requests naming any other host are refused (DNS
    /// rebinding).
    #[arg(long, value_name = "NAME")]
    pub(crate) console_host: Vec<String>,
}

impl ConsoleFlags {
    /// The console's options, checked now (a non-loopback address without `allow_remote`
    /// is a usage error before anything starts).
    pub(crate) fn options(
        &self,
        allow_remote: bool,
    ) -> Result<Option<crate::console::ConsoleOptions>> {
        let Some(addr) = self.console else {
            return Ok(None);
        };
        let o = crate::console::ConsoleOptions {
            addr,
            allow_remote,
            hosts: self.console_host.clone(),
        };
        o.check().map_err(|e| Error::Usage(e.to_string()))?;
        Ok(Some(o))
    }
}

/// Load a config file (validated), with the model flags applied.
pub(crate) fn load(path: &Path, flags: Option<&ModelFlags>) -> Result<Config> {
    let config_err = |source| Error::Config {
        path: path.display().to_string(),
        source,
    };
    let mut cfg = crate::model::load_config(path).map_err(config_err)?;
    if let Some(f) = flags {
        f.to_override()
            .apply(&mut cfg)
            .map_err(|source| Error::Config {
                path: format!("{} with the command-line overrides", path.display()),
                source,
            })?;
    }
    Ok(cfg)
}

/// The text of a config file, for a recording.
pub(crate) fn load_text(path: &Path) -> Result<String> {
    read_config_text(path).map_err(|source| Error::Config {
        path: path.display().to_string(),
        source,
    })
}

/// Write `text` to `path` (a command's output file); the error names the file.
pub(crate) fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(Error::io(format!("writing {}", path.display())))
}

/// Write `bytes` to standard output; a closed pipe (`| head`) is not an error.
pub(crate) fn write_stdout(bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(bytes) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.map_err(Error::io("writing to standard output")),
    }
}

/// A directory given on the command line, created if missing.
pub(crate) fn out_dir(dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(Error::io(format!("creating {}", dir.display())))?;
    Ok(dir.to_path_buf())
}

/// Read a config or scenario file: a regular file of at most [`crate::config::MAX_FILE_BYTES`]
/// (a device, a FIFO or a huge file is refused, never read until memory runs out).
pub(crate) fn read_config_text(
    path: &std::path::Path,
) -> Result<String, crate::config::ConfigError> {
    crate::config::read_text(path)
}

/// Model overrides from the command line (flags win over the config file).
#[derive(Debug, Clone, Default)]
pub(crate) struct ModelOverride {
    /// `--model`.
    pub(crate) rope: Option<RopeModelKind>,
    /// `--modes`.
    pub(crate) modes: Option<usize>,
    /// `--segments`.
    pub(crate) segments: Option<usize>,
    /// `--integrator`.
    pub(crate) integrator: Option<crate::config::LumpedIntegrator>,
    /// `--dt-s`.
    pub(crate) dt_s: Option<f64>,
}

impl ModelOverride {
    /// Apply to a config and re-validate it.
    pub(crate) fn apply(&self, cfg: &mut Config) -> Result<(), crate::config::ConfigError> {
        if let Some(r) = self.rope {
            cfg.model.rope = r;
        }
        if let Some(n) = self.modes {
            cfg.model.modes = n;
        }
        if let Some(n) = self.segments {
            cfg.model.segments = n;
        }
        if let Some(i) = self.integrator {
            cfg.model.integrator = i;
        }
        if let Some(dt) = self.dt_s {
            cfg.sim.dt_s = dt;
        }
        cfg.validate()
    }
}

/// The request line of `hoistsim inject KIND key=value...`: an inline TOML table body.
/// Values that parse as numbers stay numbers; anything else is quoted as a string.
pub fn inject_line(kind: &str, params: &[String]) -> Result<String, String> {
    let mut parts = vec![format!("kind = {kind:?}")];
    for p in params {
        let (k, v) = p
            .split_once('=')
            .ok_or_else(|| format!("{p:?}: parameters are key=value"))?;
        let (k, v) = (k.trim(), v.trim());
        if k.is_empty() || !k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(format!("{k:?} is not a parameter name"));
        }
        if v.parse::<f64>().is_ok() {
            parts.push(format!("{k} = {v}"));
        } else {
            parts.push(format!("{k} = {v:?}"));
        }
    }
    Ok(parts.join(", "))
}
