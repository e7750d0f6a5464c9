//! `hoistsim fmu CONFIG --out FILE.fmu`: the FMU archive. `modelDescription.xml` from the
//! variable table, `binaries/linux64/hoistsim.so` (the `hoistsim-fmu` library, built beside
//! the `hoistsim` binary), `resources/shaft.toml` (the config text, byte for byte) and a
//! short `documentation/index.html`. Equal inputs give an equal file.

use super::{Error, Result};
use crate::fmu::{description, MODEL_IDENTIFIER, SHAFT_RESOURCE};
use std::path::{Path, PathBuf};

/// `hoistsim fmu CONFIG`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Config file (packed into the FMU as resources/shaft.toml).
    pub(crate) config: PathBuf,
    /// Output file.
    #[arg(long, default_value = "hoist.fmu")]
    pub(crate) out: PathBuf,
    /// The hoistsim-fmu shared library (default: $HOISTSIM_FMU_LIBRARY, else
    /// libhoistsim_fmu.so beside this binary, else ../lib/hoistsim/ as the Debian package
    /// installs it).
    #[arg(long)]
    pub(crate) library: Option<PathBuf>,
    /// The hoistsim-fmu library built for 64-bit Windows (`hoistsim_fmu.dll`, e.g. by
    /// tools/fmu-portable), packed beside the Linux one as binaries/win64/hoistsim.dll.
    #[arg(long)]
    pub(crate) win64_library: Option<PathBuf>,
    /// FMI version of the FMU: 2 (2.0 co-simulation) or 3 (3.0 co-simulation); the same
    /// library serves both.
    #[arg(long, default_value = "2", value_parser = clap::builder::PossibleValuesParser::new(["2", "3"]))]
    pub(crate) fmi_version: String,
}

/// The FMI version of an FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Fmi {
    /// FMI 2.0 co-simulation.
    V2,
    /// FMI 3.0 co-simulation.
    V3,
}

/// Build an FMI 2.0 co-simulation FMU of the shaft in CONFIG.
pub fn exec(a: Args) -> Result<super::Ended> {
    let lib = find_library(a.library.as_deref())?;
    let fmi = if a.fmi_version == "3" {
        Fmi::V3
    } else {
        Fmi::V2
    };
    let b = build(&a.config, &lib, a.win64_library.as_deref(), fmi, &a.out)?;
    println!(
        "wrote {} (FMI {} co-simulation, x86_64 Linux{}, {} bytes, GUID {}, {} variables)",
        a.out.display(),
        if fmi == Fmi::V3 { "3.0" } else { "2.0" },
        if a.win64_library.is_some() {
            " and 64-bit Windows"
        } else {
            ""
        },
        b.bytes,
        b.guid,
        crate::fmu::VARIABLES.len()
    );
    Ok(super::Ended::Pass)
}

/// The library's file name as cargo builds it.
pub(crate) const LIBRARY_FILE: &str = "libhoistsim_fmu.so";

/// Environment variable naming the library when it is not beside the binary.
pub(crate) const LIBRARY_ENV: &str = "HOISTSIM_FMU_LIBRARY";

/// Where the FMU's library is: `explicit`, else `$HOISTSIM_FMU_LIBRARY`, else beside the
/// running binary (where `cargo build` puts both) or in its `deps/` (after `cargo test`).
pub(crate) fn find_library(explicit: Option<&Path>) -> Result<PathBuf> {
    if let Some(p) = explicit {
        return Ok(p.to_path_buf());
    }
    if let Some(p) = std::env::var_os(LIBRARY_ENV) {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().map_err(Error::io("locating the hoistsim binary"))?;
    // `cargo build` puts the library beside the binary; `cargo test` leaves it in `deps/`
    // only (it does not copy cdylibs up). The newer one is this build's.
    // The Debian package puts it in /usr/lib/hoistsim beside /usr/bin.
    let packaged = exe
        .parent()
        .and_then(|bin| bin.parent())
        .map(|usr| usr.join("lib/hoistsim").join(LIBRARY_FILE));
    let candidates: Vec<PathBuf> = [
        Some(exe.with_file_name(LIBRARY_FILE)),
        Some(exe.with_file_name("deps").join(LIBRARY_FILE)),
        packaged,
    ]
    .into_iter()
    .flatten()
    .collect();
    let newest = candidates
        .iter()
        .filter_map(|p| Some((std::fs::metadata(p).ok()?.modified().ok()?, p)))
        .max_by_key(|(t, _)| *t);
    if let Some((_, p)) = newest {
        return Ok(p.clone());
    }
    Err(Error::Usage(format!(
        "the FMU's library {LIBRARY_FILE} is not beside {} (build it with `cargo build --release`, which builds the hoistsim-fmu workspace member too), and neither --library nor {LIBRARY_ENV} names one",
        exe.display()
    )))
}

/// What `build` wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Built {
    /// The FMU's GUID.
    pub(crate) guid: String,
    /// Bytes written.
    pub(crate) bytes: usize,
}

/// Build the FMU of the config at `config` into `out` with the Linux library at `library`
/// and, if given, the Windows one at `win64`.
pub(crate) fn build(
    config: &Path,
    library: &Path,
    win64: Option<&Path>,
    fmi: Fmi,
    out: &Path,
) -> Result<Built> {
    let text = crate::config::read_text(config).map_err(|source| Error::Config {
        path: config.display().to_string(),
        source,
    })?;
    let cfg = crate::model::parse_config(&text).map_err(|source| Error::Config {
        path: config.display().to_string(),
        source,
    })?;
    let lib =
        std::fs::read(library).map_err(Error::io(format!("reading {}", library.display())))?;
    let exports = |sym: &[u8]| lib.windows(sym.len()).any(|w| w == sym);
    if !lib.starts_with(b"\x7fELF") || !exports(b"fmi2DoStep") || !exports(b"fmi2Instantiate") {
        return Err(Error::Usage(format!(
            "{} is not the FMU's shared library (no ELF header or no fmi2 functions)",
            library.display()
        )));
    }
    let dll = match win64 {
        Some(p) => {
            let d = std::fs::read(p).map_err(Error::io(format!("reading {}", p.display())))?;
            let has = |sym: &[u8]| d.windows(sym.len()).any(|w| w == sym);
            // A PE image ("MZ") for x86-64 (machine 0x8664 after the "PE\0\0" signature).
            let pe_at = d
                .get(0x3C..0x40)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
            let amd64 = pe_at
                .and_then(|at| d.get(at..at + 6))
                .is_some_and(|h| h == b"PE\0\0\x64\x86");
            if !d.starts_with(b"MZ") || !amd64 || !has(b"fmi2DoStep") || !has(b"fmi2Instantiate") {
                return Err(Error::Usage(format!(
                    "{} is not the FMU's 64-bit Windows library (no x86-64 PE image or no fmi2 functions)",
                    p.display()
                )));
            }
            Some(d)
        }
        None => None,
    };
    let guid = crate::fmu::guid(&text);
    let xml = match fmi {
        Fmi::V2 => description::model_description(&cfg, &guid),
        Fmi::V3 => description::model_description3(&cfg, &guid),
    };
    // FMI 3.0 names the platform directories by tuple.
    let (linux_dir, win_dir) = match fmi {
        Fmi::V2 => ("linux64", "win64"),
        Fmi::V3 => ("x86_64-linux", "x86_64-windows"),
    };
    let doc = format!(
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>hoistsim FMU</title></head><body><h1>hoistsim: {}</h1><p>FMI {} co-simulation FMU of a Koepe hoist, built by hoistsim {} from <code>resources/{SHAFT_RESOURCE}</code>. The plant runs whole ticks of {} s: a communication step of any size runs the ticks that end inside it. See the hoistsim README for the variables.</p></body></html>\n",
        description::escape(&cfg.description),
        if fmi == Fmi::V3 { "3.0" } else { "2.0" },
        crate::provenance::VERSION,
        cfg.sim.dt_s
    );
    let so = format!("binaries/{linux_dir}/{MODEL_IDENTIFIER}.so");
    let res = format!("resources/{SHAFT_RESOURCE}");
    let win = format!("binaries/{win_dir}/{MODEL_IDENTIFIER}.dll");
    let mut files: Vec<(&str, &[u8])> = vec![("modelDescription.xml", xml.as_bytes()), (&so, &lib)];
    if let Some(d) = dll.as_deref() {
        files.push((&win, d));
    }
    files.push((&res, text.as_bytes()));
    files.push(("documentation/index.html", doc.as_bytes()));
    let zip = crate::fmu::zip::archive(&files).map_err(Error::Usage)?;
    std::fs::write(out, &zip).map_err(Error::io(format!("writing {}", out.display())))?;
    Ok(Built {
        guid,
        bytes: zip.len(),
    })
}
