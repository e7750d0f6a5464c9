//! socketcand-compatible TCP transport: protocol ([`proto`], pure) and server ([`server`]).

pub mod client;
pub mod proto;
pub mod server;

pub use server::{start, ServerConfig, ServerStats, SocketcandBus};
