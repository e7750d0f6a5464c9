//! The plant as an FMI 2.0 co-simulation FMU: everything but the C boundary. The C layer
//! (`fmu/`, the `hoistsim-fmu` cdylib) turns each `fmi2*` call into a call on an
//! [`Instance`] and each [`FmuError`] into an FMI status with a logged message; `hoistsim fmu`
//! (`app::fmu`) zips that library with a [`description`] generated from the same
//! [`variables`] table and the shaft's config as a resource.
//!
//! An instance wraps one plant [`crate::plant::Model`]/[`crate::plant::Data`] pair and steps
//! it exactly as the HIL loop's tick does (`rt::tick::advance_plant`, the safe state on an
//! emergency stop or a supervision trip, the brake capacity of the config), so a recorded
//! input sequence gives the recording's trace bit for bit.

pub(crate) mod description;
pub mod instance;
pub mod variables;
pub mod zip;

pub use instance::{FmuError, Instance, Mode};
pub use variables::{Causality, Kind, Var, VARIABLES};

/// The model identifier: the shared library's name inside the FMU (`binaries/linux64/`).
pub(crate) const MODEL_IDENTIFIER: &str = "hoistsim";

/// The FMU's resource file holding the shaft's config.
pub const SHAFT_RESOURCE: &str = "shaft.toml";

/// The GUID of an FMU of this config text built by this version of the tool: the model
/// description and the library agree on it, so a library meets only the resources it was
/// packed with.
pub fn guid(config_text: &str) -> String {
    let a = crate::provenance::fnv64(config_text.as_bytes());
    // The tool's version and the variable table: a library and a packer that disagree on
    // either never meet (instantiation refuses the GUID).
    let mut table = format!(
        "{}|{}",
        crate::provenance::VERSION,
        crate::provenance::DBC_FNV64
    );
    for v in variables::VARIABLES.iter() {
        table.push_str(&format!(
            "|{}:{}:{:?}:{:?}",
            v.vr, v.name, v.kind, v.causality
        ));
    }
    let b = crate::provenance::fnv64(table.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}
