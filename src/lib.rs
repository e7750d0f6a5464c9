//! hoistsim: a hardware-in-the-loop plant simulator of a deep-mine friction (Koepe) hoist.
//!
//! The layers, top down: [`app`] (one module per command; the binary's table of commands
//! calls them), [`console`], [`scenario`], [`controller`], [`fmu`], [`rt`] (the staged tick,
//! its drivers and the session that assembles every run), [`record`], [`sim`], [`model`]
//! (the one reader of the schema), [`plant`] (physics only), [`can`] and [`config`];
//! `docs/architecture.md` has the rules between them and the recipes for extending them.
//!
//! What is `pub` here is the public face: what the binary, the integration tests, the fuzz
//! targets, the benchmarks and the FMU crate use. Everything else is `pub(crate)`.
#![deny(missing_docs)]
// The public face is what tests, fuzz targets and the FMU crate use; everything else is
// `pub(crate)`, so the compiler tells dead code from API.
#![deny(unreachable_pub, missing_debug_implementations, unsafe_op_in_unsafe_fn)]
// Elsewhere than Linux only the FMU's library is built (the front end is Linux's, see `app`
// below): what only the front end uses is unused there, and that is not a finding.
#![cfg_attr(
    not(target_os = "linux"),
    allow(dead_code, unreachable_pub, unused_imports, unused_variables)
)]
// The documentation is for the people who work on hoistsim (`cargo doc
// --document-private-items`): a public item's doc may point at the private one that does the
// work.
#![allow(rustdoc::private_intra_doc_links)]
// Numerical kernels index several same-length arrays in one loop; iterator chains would
// obscure the equations they transcribe.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
// The command-line front end, the injection socket and the real-time set-up are Linux's
// (SocketCAN, SO_PEERCRED, prctl, SCHED_FIFO); the plant, the codecs and the FMU build for
// any target (the FMU's win64 library).
#[cfg(target_os = "linux")]
pub mod app;
pub mod can;
pub mod config;
pub mod console;
pub mod controller;
pub mod fmu;
pub mod model;
pub mod plant;
pub mod provenance;
pub mod record;
pub mod rt;
pub mod scenario;
pub mod sim;
pub mod xml;
