//! The CANopen profile (CiA 301 with the CiA 402 drive, CiA 406 encoders and CiA 404 load
//! cells): one object table per device ([`devices`]) that the SDO server serves, the PDOs map
//! and the EDS files are written from. Like the DBC codec it is pure: it never sees a socket,
//! and the transport never knows which profile runs. `docs/canopen.md` is the PLC engineer's
//! side of it.

pub(crate) mod cia402;
pub(crate) mod devices;
pub mod eds;
pub(crate) mod node;
pub(crate) mod od;
pub(crate) mod profile;
pub(crate) mod sdo;

pub use devices::Kind;
pub use profile::{CanOpen, CanOpenCounters, CanOpenSettings};
