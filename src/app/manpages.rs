//! `hoistsim man --out DIR`: the manual pages, `hoistsim.1` and one `hoistsim-COMMAND.1` per
//! command (nested commands too), from the same flag definitions the command line parses, so
//! they cannot go stale.

use super::{Ended, Error, Result};
use std::path::PathBuf;

/// `hoistsim man --out DIR`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Directory for the pages (created if missing).
    #[arg(long)]
    out: PathBuf,
}

/// Render every page of `cli` into `--out`.
pub fn exec(a: Args, cli: clap::Command) -> Result<Ended> {
    let dir = super::out_dir(&a.out)?;
    clap_mangen::generate_to(cli, &dir).map_err(Error::io(format!(
        "writing the manual pages into {}",
        dir.display()
    )))?;
    let n = std::fs::read_dir(&dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| e.path().extension().is_some_and(|x| x == "1"))
                .count()
        })
        .unwrap_or(0);
    println!("{n} manual pages in {}", dir.display());
    Ok(Ended::Pass)
}
