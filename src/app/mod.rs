//! Command implementations behind the thin binary (one file per command).

pub mod check;
pub mod child;
pub mod controller;
pub mod demo;
pub mod export;
pub mod fmu;
pub mod paper;
pub mod replay;
pub mod report;
pub mod run;
pub mod scenario;
pub mod simulate;
pub mod verdict;

use crate::config::{Config, RopeModelKind};

/// Read a config or scenario file: a regular file of at most [`crate::config::MAX_FILE_BYTES`]
/// (a device, a FIFO or a huge file is refused, never read until memory runs out).
pub fn read_config_text(path: &std::path::Path) -> Result<String, crate::config::ConfigError> {
    crate::config::read_text(path)
}

/// Model overrides from the command line (flags win over the config file).
#[derive(Debug, Clone, Default)]
pub struct ModelOverride {
    /// `--model`.
    pub rope: Option<RopeModelKind>,
    /// `--modes`.
    pub modes: Option<usize>,
    /// `--segments`.
    pub segments: Option<usize>,
    /// `--dt-s`.
    pub dt_s: Option<f64>,
}

impl ModelOverride {
    /// Apply to a config and re-validate it.
    pub fn apply(&self, cfg: &mut Config) -> Result<(), crate::config::ConfigError> {
        if let Some(r) = self.rope {
            cfg.model.rope = r;
        }
        if let Some(n) = self.modes {
            cfg.model.modes = n;
        }
        if let Some(n) = self.segments {
            cfg.model.segments = n;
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
