//! Why a configuration was refused: the one error type of the config layer.

use thiserror::Error;

/// Why a configuration was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {message}")]
    Io {
        /// Path as given.
        path: String,
        /// OS error text.
        message: String,
    },
    /// The TOML did not parse or did not match the schema (unknown key, wrong type, missing key).
    #[error("config does not parse: {message}")]
    Parse {
        /// Parser message, with line and column.
        message: String,
    },
    /// A value breaks a rule.
    #[error("config key `{key}` = {value} is invalid: {rule}")]
    Invalid {
        /// Dotted key path, e.g. `hoist_rope.axial_stiffness_n`.
        key: &'static str,
        /// The offending value as written.
        value: String,
        /// The rule it breaks.
        rule: String,
    },
}
