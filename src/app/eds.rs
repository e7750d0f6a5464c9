//! `hoistsim eds CONFIG`: the CANopen EDS files (CiA 306) of one shaft's nodes, written from
//! the same object tables the plant's SDO servers serve. The shipped `can-dbc/eds/` are the
//! default settings' (one rope per side); a shaft with its own node ids, encoder or a head-rope
//! set (whose load-cell node carries each rope's cells) needs its own.

use std::path::PathBuf;

/// `hoistsim eds CONFIG [--out DIR]`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Shaft config (TOML).
    pub(crate) config: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, default_value = "eds")]
    pub(crate) out: PathBuf,
}

/// Write the five EDS files of the shaft in the config.
pub fn exec(a: Args) -> super::Result<super::Ended> {
    let cfg = super::load(&a.config, None)?;
    let s = crate::model::settings::canopen_settings(&cfg);
    super::out_dir(&a.out)?;
    for kind in crate::can::canopen::devices::Kind::ALL {
        let p = a.out.join(format!("{}.eds", kind.stem()));
        super::write_file(&p, &crate::can::canopen::eds::eds(kind, &s))?;
        println!("wrote {}", p.display());
    }
    if cfg.hoist_rope.ropes_per_side > 1 {
        println!(
            "rope-load-cells: 0x6130:1-4 the branches' sums, 0x6130:5-{} each of the {} ropes' cells (rope-major: branch 1 wheel, cabin 1, branch 2 wheel, cabin 2)",
            4 + 4 * cfg.hoist_rope.ropes_per_side,
            cfg.hoist_rope.ropes_per_side
        );
    }
    Ok(super::Ended::Pass)
}
