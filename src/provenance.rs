//! Where a result came from: the tool's version, the commit it was built from, the DBC it
//! speaks (a hash of `can-dbc/hoist.dbc` at build time), the config's hash and the time.
//! Written into every recording (`meta.json`) and summary, and printed by `--version`.

use serde::{Deserialize, Serialize};

/// FNV-1a, 64 bit: a stable fingerprint of a text (not a cryptographic hash).
pub fn fnv64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The tool's version.
pub(crate) const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The git commit of the build (`-dirty` with uncommitted changes; `unknown` outside git).
pub(crate) const COMMIT: &str = env!("HOISTSIM_GIT_COMMIT");
/// FNV-1a 64 of the DBC the codec was generated from, hex.
pub(crate) const DBC_FNV64: &str = env!("HOISTSIM_DBC_FNV64");

/// The `--version` text: version, commit and DBC hash (composed at build time so clap can
/// print it as a static string).
pub const VERSION_TEXT: &str = env!("HOISTSIM_VERSION_TEXT");

/// Provenance of one run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct Provenance {
    /// hoistsim version.
    pub(crate) tool_version: String,
    /// Build commit.
    pub(crate) commit: String,
    /// DBC hash (FNV-1a 64, hex).
    pub(crate) dbc_fnv64: String,
    /// Config hash (FNV-1a 64 of the config text stored with the run, hex).
    pub(crate) config_fnv64: String,
    /// Start, UTC, ISO 8601.
    pub(crate) started_utc: String,
}

impl Provenance {
    /// For a run of the config `config_text`, starting now.
    pub(crate) fn now(config_text: &str) -> Self {
        Self {
            tool_version: VERSION.into(),
            commit: COMMIT.into(),
            dbc_fnv64: DBC_FNV64.into(),
            config_fnv64: format!("{:016x}", fnv64(config_text.as_bytes())),
            started_utc: utc_now(),
        }
    }
}

/// Now as `YYYY-MM-DDTHH:MM:SSZ`.
pub(crate) fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    utc(secs)
}

/// Unix seconds as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian, Howard Hinnant's algorithm).
pub(crate) fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_and_fnv_are_right() {
        assert_eq!(utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc(1_797_292_800), "2026-12-15T00:00:00Z");
        assert_eq!(fnv64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv64(b"a"), 0xaf63_dc4c_8601_ec8c);
        let dbc = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("can-dbc/hoist.dbc"),
        )
        .unwrap();
        assert_eq!(format!("{:016x}", fnv64(dbc.as_bytes())), DBC_FNV64);
    }
}
