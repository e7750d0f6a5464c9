//! The `hoistsim` binary: the table of commands. Each command's flags, work and printing live
//! in `app/<command>.rs`; here the command line is parsed, logging set up, the command run
//! and its outcome turned into the exit code (README "Verdicts and exit codes").

use clap::{CommandFactory, Parser, Subcommand, ValueEnum};
use hoistsim::app;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hoistsim",
    version = hoistsim::provenance::VERSION_TEXT,
    about = "HIL plant simulator of a deep-mine friction (Koepe) hoist"
)]
struct Cli {
    /// Log format on stderr: text (colour only on a terminal and without NO_COLOR) or json
    /// (one object per line, for log collectors).
    #[arg(long, global = true, value_enum, default_value = "text")]
    log_format: LogFormat,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LogFormat {
    Text,
    Json,
}

#[derive(Subcommand)]
// Parsed once per process; `run`'s flags make its variant the large one.
#[allow(clippy::large_enum_variant)]
enum Cmd {
    /// Validate a config and print its derived quantities.
    Check(app::check::Args),
    /// Run a whole prescribed trip faster than real time; write trace.csv, summary.json, PNGs.
    Simulate(app::simulate::Args),
    /// The main job: plant on socketcand + the reference controller as a second process, a
    /// full trip closed over CAN, live status, summary table and plot.
    Demo(app::demo::Args),
    /// Run the plant on a bus: real time at --rate-hz, or lockstep (one tick per command).
    Run(app::run::Args),
    /// Run a commissioning rehearsal (scenario file) against the reference controller and
    /// print its pass/fail report (exit code 1 on a failed expectation); several files, a
    /// directory or a campaign file (a sweep) run as a campaign (--shard, --list, --out).
    Scenario(app::scenario::Args),
    /// Campaign tools: `campaign merge --out DIR SHARD_DIR...` joins the outputs of a
    /// campaign's shards (`scenario CAMPAIGN --shard K/N --out DIR`) into one report.
    Campaign(app::campaign::Args),
    /// Send one request to a running plant: a fault (`hoistsim inject encoder-freeze
    /// duration_s=2`), `undo KIND`, `claim CLIENT`, or `list` the plants.
    Inject(app::inject::Args),
    /// The reference drive controller as its own process, over a bus.
    Controller(app::controller::Args),
    /// Write one self-contained HTML page of a recorded run (verdict, charts over the whole
    /// run, trips, operator actions, loop statistics) for a commissioning record.
    Report(app::report::Args),
    /// Build an FMI 2.0 co-simulation FMU (x86_64 Linux) of the shaft in CONFIG, for
    /// Simulink, dSPACE, OpenModelica, FMPy and other FMI importers.
    Fmu(app::fmu::Args),
    /// Export a recording (or a trace.csv) as ASAM MDF 4 (.mf4): the trace with units and
    /// every CAN message decoded with the DBC, for asammdf, CANape and other measurement tools.
    Export(app::export::Args),
    /// Write the CANopen EDS files (CiA 306) of the shaft in CONFIG: its node ids, encoder and,
    /// for a head-rope set, each rope's load cells on the load-cell node.
    Eds(app::eds::Args),
    /// Write the configuration reference (docs/config.md) and its JSON Schema
    /// (docs/config.schema.json) from the validator's key table.
    ConfigReference(app::config_reference::Args),
    /// Re-run a recording offline and compare its trace bit for bit.
    Replay(app::replay::Args),
    /// Run the paper's case studies 1-3 with every model: validation table and figures.
    Paper(app::paper::Args),
    /// Print the shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(app::completions::Args),
    /// Write the manual pages (hoistsim.1, hoistsim-COMMAND.1) into a directory.
    Man(app::manpages::Args),
}

/// Logs to stderr: ANSI colour only when stderr is a terminal and `NO_COLOR` is unset
/// (<https://no-color.org>); `json` for machines.
fn init_logs(f: LogFormat) {
    let filter =
        tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into());
    // A closed stderr (`2>&1 | head`, a parent that stopped reading) must not end the run:
    // tracing's own report of a failed write is an eprintln!, which panics on EPIPE.
    let b = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .log_internal_errors(false);
    match f {
        LogFormat::Json => b
            .with_writer(std::io::stderr)
            .json()
            .flatten_event(true)
            .init(),
        // On a terminal every record is written above the live status line.
        LogFormat::Text if app::terminal::interactive() => b
            .with_writer(app::terminal::LogWriter)
            .with_ansi(std::env::var_os("NO_COLOR").is_none())
            .init(),
        LogFormat::Text => b.with_writer(std::io::stderr).with_ansi(false).init(),
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            // --help and --version are not errors; everything else is usage (2).
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    init_logs(cli.log_format);
    let ended = match cli.cmd {
        Cmd::Check(a) => app::check::exec(a),
        Cmd::Simulate(a) => app::simulate::exec(a),
        Cmd::Demo(a) => app::demo::exec(a),
        Cmd::Run(a) => app::run::exec(a),
        Cmd::Scenario(a) => app::scenario::exec(a),
        Cmd::Campaign(a) => app::campaign::exec(a),
        Cmd::Inject(a) => app::inject::exec(a),
        Cmd::Controller(a) => app::controller::exec(a),
        Cmd::Report(a) => app::report::exec(a),
        Cmd::Fmu(a) => app::fmu::exec(a),
        Cmd::Export(a) => app::export::exec(a),
        Cmd::Eds(a) => app::eds::exec(a),
        Cmd::ConfigReference(a) => app::config_reference::exec(a),
        Cmd::Replay(a) => app::replay::exec(a),
        Cmd::Paper(a) => app::paper::exec(a),
        Cmd::Completions(a) => app::completions::exec(a, Cli::command()),
        Cmd::Man(a) => app::manpages::exec(a, Cli::command()),
    };
    match ended {
        Ok(e) => ExitCode::from(e.exit_code()),
        Err(e) => {
            // The chain of causes, each once, never a backtrace (panics still print theirs).
            let msg = format!("error: {}\n", hoistsim::app::error_chain(&e));
            // Not eprintln!: it panics when stderr is closed.
            let _ = std::io::Write::write_all(&mut std::io::stderr(), msg.as_bytes());
            ExitCode::from(e.exit_code())
        }
    }
}
