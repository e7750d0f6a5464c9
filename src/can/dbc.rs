//! The codec generated at build time from `can-dbc/hoist.dbc` (see `build.rs`): one typed
//! struct per message, no name lookups and no allocation in `encode`/`decode`. Pure: it never
//! sees a socket.
#![allow(clippy::all)]

use thiserror::Error;

/// A value that cannot be encoded (strict encoding).
#[derive(Debug, Error, Clone, Copy, PartialEq)]
#[error("{message}.{signal} = {value} is outside its DBC range [{min}, {max}] or not finite")]
pub struct EncodeError {
    /// Message name.
    pub message: &'static str,
    /// Signal name.
    pub signal: &'static str,
    /// Offending physical value.
    pub(crate) value: f64,
    /// DBC minimum.
    pub(crate) min: f64,
    /// DBC maximum.
    pub(crate) max: f64,
}

/// A frame that cannot be decoded.
#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// Payload length differs from the DBC's.
    #[error("{message}: payload of {got} bytes, the DBC says {expected}")]
    Length {
        /// Message name.
        message: &'static str,
        /// DBC length.
        expected: usize,
        /// Received length.
        got: usize,
    },
    /// No message of the DBC has this identifier (and id type).
    #[error("unknown CAN id 0x{id:X} (extended: {extended})")]
    UnknownId {
        /// Identifier.
        id: u32,
        /// Extended id.
        extended: bool,
    },
}

/// Static description of one signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalInfo {
    /// Message name.
    pub message: &'static str,
    /// Signal name.
    pub signal: &'static str,
    /// Message identifier.
    pub id: u32,
    /// Start bit (Intel).
    pub(crate) start_bit: u64,
    /// Size, bits.
    pub size: u64,
    /// Two's complement.
    pub(crate) signed: bool,
    /// Scale.
    pub factor: f64,
    /// Offset.
    pub offset: f64,
    /// Physical minimum.
    pub min: f64,
    /// Physical maximum.
    pub max: f64,
    /// Unit.
    pub(crate) unit: &'static str,
    /// The signal's value table (`VAL_`): (raw value, text), empty when it has none.
    pub(crate) choices: &'static [(i64, &'static str)],
}

include!(concat!(env!("OUT_DIR"), "/hoist_dbc.rs"));

#[cfg(test)]
mod tests {
    /// The generator's output, as this build compiled it.
    const GENERATED: &str = include_str!(concat!(env!("OUT_DIR"), "/hoist_dbc.rs"));

    /// The generated codec is committed as a snapshot, so a change of the DBC or of the
    /// generator shows in review as a diff of the code it produces. After such a change:
    /// `HOISTSIM_BLESS=1 cargo test --release --lib generated_codec` and review the diff.
    #[test]
    fn generated_codec_matches_the_committed_snapshot() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/can-dbc/hoist.dbc.rs.snapshot");
        if std::env::var_os("HOISTSIM_BLESS").is_some() {
            std::fs::write(path, GENERATED).expect("write the snapshot");
            return;
        }
        let want = std::fs::read_to_string(path).expect("can-dbc/hoist.dbc.rs.snapshot");
        if want != GENERATED {
            let line = want
                .lines()
                .zip(GENERATED.lines())
                .position(|(a, b)| a != b)
                .map_or(want.lines().count().min(GENERATED.lines().count()), |i| i);
            panic!(
                "the generated codec differs from can-dbc/hoist.dbc.rs.snapshot from line {} on; review and bless (HOISTSIM_BLESS=1 cargo test --release --lib generated_codec)",
                line + 1
            );
        }
    }
}
