//! `hoistsim config-reference`: write docs/config.md and docs/config.schema.json from the
//! validator's key table.

use std::path::PathBuf;

/// `hoistsim config-reference [--out DIR]`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "docs")]
    pub(crate) out: PathBuf,
}

/// Write the configuration reference and its JSON Schema.
pub fn exec(a: Args) -> super::Result<super::Ended> {
    let path = std::path::Path::new(crate::config::reference::REFERENCE_CONFIG);
    let config_err = |source| super::Error::Config {
        path: path.display().to_string(),
        source,
    };
    let text = crate::config::read_text(path).map_err(config_err)?;
    let (md, schema) = crate::config::reference::generate(&text).map_err(config_err)?;
    super::out_dir(&a.out)?;
    for (name, body) in [("config.md", md), ("config.schema.json", schema)] {
        let p = a.out.join(name);
        super::write_file(&p, &body)?;
        println!("wrote {}", p.display());
    }
    Ok(super::Ended::Pass)
}
