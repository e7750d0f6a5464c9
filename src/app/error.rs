//! The commands' error type: one enum whose variants carry their source, so the binary can
//! print the whole chain and pick the exit code (README "Exit codes"): 2 when the input is
//! wrong (config, scenario, command line), 3 when running failed (I/O, threads, the bus). It
//! lives with the commands because it wraps theirs; the layers below have their own.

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
    Run(#[from] RunError),
    /// The controller process's own work.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// A replay.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// Writing results or plots.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A plot.
    #[error(transparent)]
    Plot(#[from] crate::sim::plot::PlotError),
    /// The paper's case studies.
    #[error(transparent)]
    Paper(#[from] PaperError),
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
    pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> Error {
        let what = what.into();
        move |source| Error::Io { what, source }
    }

    /// A missing or unreadable input with what was being read.
    pub(crate) fn input(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> Error {
        let what = what.into();
        move |source| Error::Input { what, source }
    }

    /// The exit code: 2 when the input is wrong (usage, config, scenario, a missing or
    /// unreadable input, a recording that is not one), 3 when running failed.
    pub fn exit_code(&self) -> u8 {
        use crate::scenario::ScenarioError as S;
        match self {
            Error::Config { .. } | Error::Usage(_) | Error::Input { .. } => 2,
            Error::Paper(PaperError::Config(_)) => 2,
            // The recording given is missing, not a recording, or inconsistent.
            Error::Replay(ReplayError::File { .. }) | Error::Replay(ReplayError::Config(_)) => 2,
            Error::Scenario(S::Io { .. }) => 3,
            Error::Scenario(_) => 2,
            Error::Run(RunError::Scenario(_))
            | Error::Run(RunError::NotPermitted(_))
            | Error::Run(RunError::BadBus(_))
            | Error::Run(RunError::Console(crate::console::ConsoleError::NotPermitted(_))) => 2,
            _ => 3,
        }
    }
}

/// Controller failure.
#[derive(Debug, Error)]
pub enum ControllerError {
    /// Could not reach the bus.
    #[error("controller bus: {0}")]
    Bus(String),
    /// The plant stopped answering in lockstep (seconds waited, the tick awaited).
    #[error("the plant was silent for {0:.1} s while the controller waited for tick {1}")]
    PlantSilent(f64, u64),
    /// `--die-after-commands`: it stopped sending on purpose (fault injection for tests).
    #[error("stopped on purpose after {0} commands (--die-after-commands)")]
    DiedOnPurpose(u64),
}

/// Replay failure (the recording cannot be replayed at all).
#[derive(Debug, Error)]
pub enum ReplayError {
    /// A file of the recording is missing, unreadable or inconsistent (the input is wrong).
    #[error("{path}: {message}")]
    File {
        /// File.
        path: String,
        /// Problem.
        message: String,
    },
    /// Writing the replayed trace failed.
    #[error("writing {path}: {message}")]
    Output {
        /// File.
        path: String,
        /// Problem.
        message: String,
    },
    /// Config.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
}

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
    Plot(#[from] crate::sim::plot::PlotError),
}

/// What `hoistsim paper` can fail on.
#[derive(Debug, Error)]
pub enum PaperError {
    /// A case's config.
    #[error("reading the paper cases")]
    Config(#[from] crate::config::ConfigError),
    /// Writing the table or figures.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A run panicked (a bug: its worker's panic message is on stderr).
    #[error("the run of case {case} with {model} did not finish (its worker panicked)")]
    RunPanicked {
        /// The case.
        case: &'static str,
        /// The model and its resolution.
        model: String,
    },
}

/// A run that could not start or went wrong at run time.
#[derive(Debug, Error)]
pub enum RunError {
    /// The bus could not be opened.
    #[error("bus {spec}: {message}")]
    Bus {
        /// The spec.
        spec: String,
        /// What went wrong.
        message: String,
    },
    /// The scenario does not fit the shaft.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The operator console could not start.
    #[error(transparent)]
    Console(#[from] crate::console::ConsoleError),
    /// The live-injection socket.
    #[error("inject socket {path}: {source}")]
    Inject {
        /// Its path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The recording directory or its files.
    #[error("recording {path}: {source}")]
    Recording {
        /// The directory.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A statistics file (`--stats-json`, `--stats-log`).
    #[error("statistics file {path}: {source}")]
    Stats {
        /// The file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A thread of the run.
    #[error("{0}")]
    Thread(String),
    /// Asked for something the safe defaults refuse (e.g. a non-loopback address without
    /// `--allow-remote`).
    #[error("{0}")]
    NotPermitted(String),
    /// A `--bus` that cannot be used here (a usage error).
    #[error("{0}")]
    BadBus(String),
}

/// The commands' result.
pub(crate) type Result<T, E = Error> = std::result::Result<T, E>;
