//! The library's error type: one enum whose variants carry their source, so a caller (the
//! binary) can print the whole chain and pick the exit code (README "Exit codes"): 2 when the
//! input is wrong (config, scenario, command line), 3 when running failed (I/O, threads, the
//! bus).

use thiserror::Error;

/// What went wrong.
#[derive(Debug, Error)]
pub enum Error {
    /// A config file.
    #[error("loading {path}")]
    Config {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: crate::config::ConfigError,
    },
    /// A scenario.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// A run (bus, recording, threads).
    #[error(transparent)]
    Run(#[from] crate::app::run::RunError),
    /// The controller process's own work.
    #[error(transparent)]
    Controller(#[from] crate::app::controller::ControllerError),
    /// A replay.
    #[error(transparent)]
    Replay(#[from] crate::app::replay::ReplayError),
    /// Writing results or plots.
    #[error(transparent)]
    Output(#[from] crate::app::simulate::OutputError),
    /// A plot.
    #[error(transparent)]
    Plot(#[from] crate::sim::plot::PlotError),
    /// The paper's case studies.
    #[error(transparent)]
    Paper(#[from] crate::app::paper::PaperError),
    /// The command line asks for something impossible.
    #[error("{0}")]
    Usage(String),
    /// An input file given on the command line is missing or unreadable (the input is
    /// wrong: exit 2).
    #[error("{what}")]
    Input {
        /// What was being read.
        what: String,
        /// Why it failed.
        #[source]
        source: std::io::Error,
    },
    /// A file or process operation while running.
    #[error("{what}")]
    Io {
        /// What was being done.
        what: String,
        /// Why it failed.
        #[source]
        source: std::io::Error,
    },
    /// A thread of the run died.
    #[error("{0}")]
    Thread(String),
}

impl Error {
    /// An I/O error with what was being done.
    pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> Error {
        let what = what.into();
        move |source| Error::Io { what, source }
    }

    /// A missing or unreadable input with what was being read.
    pub fn input(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> Error {
        let what = what.into();
        move |source| Error::Input { what, source }
    }

    /// The exit code: 2 when the input is wrong (usage, config, scenario, a missing or
    /// unreadable input, a recording that is not one), 3 when running failed.
    pub fn exit_code(&self) -> u8 {
        use crate::scenario::ScenarioError as S;
        match self {
            Error::Config { .. } | Error::Usage(_) | Error::Input { .. } => 2,
            Error::Paper(crate::app::paper::PaperError::Config(_)) => 2,
            // The recording given is missing, not a recording, or inconsistent.
            Error::Replay(crate::app::replay::ReplayError::File { .. })
            | Error::Replay(crate::app::replay::ReplayError::Config(_)) => 2,
            Error::Scenario(S::Io { .. }) => 3,
            Error::Scenario(_) => 2,
            Error::Run(crate::app::run::RunError::Scenario(_))
            | Error::Run(crate::app::run::RunError::NotPermitted(_))
            | Error::Run(crate::app::run::RunError::BadBus(_))
            | Error::Run(crate::app::run::RunError::Console(
                crate::console::ConsoleError::NotPermitted(_),
            )) => 2,
            _ => 3,
        }
    }
}

/// The library's result.
pub type Result<T, E = Error> = std::result::Result<T, E>;
