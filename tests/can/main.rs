//! CAN: the DBC codec against cantools, its properties, the socketcand server and hostile clients, SocketCAN opening.
//!
//! One test binary per layer (docs/architecture.md); run one module with
//! `cargo test --release --test can MODULE::`.

#[path = "../common/mod.rs"]
mod common;

mod can_codec;
mod canopen_profile;
mod hostile_clients;
mod prop_codec;
mod socketcan_open;
mod socketcand_server;
