//! Bus selection from a command-line spec, as one enum (no boxing in the loop).

use super::bus::{Bus, BusError};
use super::frame::Frame;
use super::memory::MemoryBus;
use super::socketcand::client::SocketcandClient;
use super::socketcand::SocketcandBus;
use std::time::Duration;
use thiserror::Error;

/// A parsed `--bus` value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum BusSpec {
    /// `socketcand:HOST:PORT`: serve (plant) or connect (controller).
    Socketcand(String),
    /// `socketcan:IFACE`.
    SocketCan(String),
    /// `socketcand-fd:N` (controller only): a TCP stream to a socketcand server, already
    /// connected and inherited as file descriptor N (`demo` and `scenario --realtime` hand
    /// their controller the connection the plant pinned as its only commander).
    SocketcandFd(i32),
    /// `null`: sends vanish, nothing arrives (loop timing benchmarks).
    Null,
}

/// A `--bus` value that does not parse.
#[derive(Debug, Error)]
#[error("bad --bus {0:?}: expected socketcand:HOST:PORT (e.g. socketcand:127.0.0.1:29536), socketcan:IFACE or null")]
pub(crate) struct BusSpecError(pub String);

impl std::fmt::Display for BusSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BusSpec::Socketcand(a) => write!(f, "socketcand:{a}"),
            BusSpec::SocketCan(i) => write!(f, "socketcan:{i}"),
            BusSpec::SocketcandFd(n) => write!(f, "socketcand-fd:{n}"),
            BusSpec::Null => f.write_str("null"),
        }
    }
}

impl std::str::FromStr for BusSpec {
    type Err = BusSpecError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "null" {
            return Ok(BusSpec::Null);
        }
        match s.split_once(':') {
            Some(("socketcand", a))
                if a.rsplit_once(':')
                    .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok()) =>
            {
                Ok(BusSpec::Socketcand(a.to_string()))
            }
            Some(("socketcan", i)) if !i.is_empty() => Ok(BusSpec::SocketCan(i.to_string())),
            Some(("socketcand-fd", n)) if n.parse::<i32>().is_ok_and(|n| n > 2) => {
                Ok(BusSpec::SocketcandFd(n.parse().unwrap_or(-1)))
            }
            _ => Err(BusSpecError(s.to_string())),
        }
    }
}

/// Any bus. Built once per run and never moved in the loop: the variants keep their size
/// (boxing the server would add a pointer chase to every frame read).
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum AnyBus {
    /// The plant's socketcand server.
    Server(SocketcandBus),
    /// A socketcand client.
    Client(SocketcandClient),
    /// SocketCAN.
    #[cfg(all(target_os = "linux", feature = "socketcan"))]
    SocketCan(super::socketcan_bus::SocketCanBus),
    /// In memory.
    Memory(MemoryBus),
    /// Null.
    Null,
}

impl Bus for AnyBus {
    fn send(&mut self, f: &Frame) -> Result<(), BusError> {
        match self {
            AnyBus::Server(b) => b.send(f),
            AnyBus::Client(b) => b.send(f),
            #[cfg(all(target_os = "linux", feature = "socketcan"))]
            AnyBus::SocketCan(b) => b.send(f),
            AnyBus::Memory(b) => b.send(f),
            AnyBus::Null => Ok(()),
        }
    }
    fn recv(&mut self) -> Result<Option<Frame>, BusError> {
        match self {
            AnyBus::Server(b) => b.recv(),
            AnyBus::Client(b) => b.recv(),
            #[cfg(all(target_os = "linux", feature = "socketcan"))]
            AnyBus::SocketCan(b) => b.recv(),
            AnyBus::Memory(b) => b.recv(),
            AnyBus::Null => Ok(None),
        }
    }
    fn recv_until(&mut self, not_after_ns: u64) -> Result<Option<Frame>, BusError> {
        match self {
            AnyBus::Server(b) => b.recv_until(not_after_ns),
            AnyBus::Client(b) => b.recv_until(not_after_ns),
            #[cfg(all(target_os = "linux", feature = "socketcan"))]
            AnyBus::SocketCan(b) => b.recv_until(not_after_ns),
            AnyBus::Memory(b) => b.recv_until(not_after_ns),
            AnyBus::Null => Ok(None),
        }
    }
    fn begin_read(&mut self) {
        if let AnyBus::Server(b) = self {
            b.begin_read()
        }
    }
    fn peer_connected(&self, client: u16, conn: u32) -> bool {
        match self {
            AnyBus::Server(b) => b.peer_connected(client, conn),
            _ => true,
        }
    }
    fn set_commander(&mut self, who: Option<(u16, u32)>) {
        if let AnyBus::Server(b) = self {
            b.set_commander(who)
        }
    }
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        match self {
            AnyBus::Server(b) => b.recv_timeout(timeout),
            AnyBus::Client(b) => b.recv_timeout(timeout),
            AnyBus::Memory(b) => b.recv_timeout(timeout),
            AnyBus::Null => {
                std::thread::sleep(timeout);
                Ok(None)
            }
            #[cfg(all(target_os = "linux", feature = "socketcan"))]
            AnyBus::SocketCan(b) => b.recv_timeout(timeout),
        }
    }
    fn describe(&self) -> String {
        match self {
            AnyBus::Server(b) => b.describe(),
            AnyBus::Client(b) => b.describe(),
            #[cfg(all(target_os = "linux", feature = "socketcan"))]
            AnyBus::SocketCan(b) => b.describe(),
            AnyBus::Memory(b) => b.describe(),
            AnyBus::Null => "null".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bus_specs_parse_or_explain() {
        assert_eq!(
            "socketcand:127.0.0.1:29536".parse::<BusSpec>().unwrap(),
            BusSpec::Socketcand("127.0.0.1:29536".into())
        );
        assert_eq!(
            "socketcan:vcan0".parse::<BusSpec>().unwrap(),
            BusSpec::SocketCan("vcan0".into())
        );
        assert_eq!("null".parse::<BusSpec>().unwrap(), BusSpec::Null);
        for bad in [
            "socketcand:127.0.0.1",
            "socketcan:",
            "can0",
            "socketcand::99999",
        ] {
            assert!(bad.parse::<BusSpec>().is_err(), "{bad}");
        }
    }
}
