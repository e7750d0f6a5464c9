//! `hoistsim completions SHELL`: the shell completion script for bash, zsh, fish, elvish or
//! PowerShell on standard output (the Debian package installs bash's, zsh's and fish's).

use super::{Ended, Result};

/// `hoistsim completions SHELL`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The shell: bash, zsh, fish, elvish or powershell.
    #[arg(value_enum)]
    shell: clap_complete::Shell,
}

/// Write the script for `cli` (the whole command tree) to standard output.
pub fn exec(a: Args, mut cli: clap::Command) -> Result<Ended> {
    let mut out = Vec::new();
    clap_complete::generate(a.shell, &mut cli, "hoistsim", &mut out);
    super::write_stdout(&out)?;
    Ok(Ended::Pass)
}
