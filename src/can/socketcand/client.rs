//! A socketcand client (what the reference controller uses to reach the plant's server, or any
//! socketcand daemon). A reader thread parses `< frame ... >` messages into a bounded queue;
//! sends are written straight to the socket.

use super::proto::{Splitter, MAX_MESSAGE};
use crate::can::bus::{queue_recv, queue_wait, Bus, BusError};
use crate::can::frame::Frame;
use std::fmt::Write as _;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::mpsc::{sync_channel, Receiver};
use std::time::Duration;
use thiserror::Error;

/// Connecting failed.
#[derive(Debug, Error)]
pub(crate) enum ConnectError {
    /// TCP.
    #[error("connecting to socketcand at {addr}: {source}")]
    Io {
        /// Address.
        addr: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The handshake got an unexpected answer.
    #[error("socketcand handshake with {addr}: expected {expected:?}, got {got:?}")]
    Handshake {
        /// Address.
        addr: String,
        /// Expected reply.
        expected: &'static str,
        /// Received text.
        got: String,
    },
}

/// A connected client in raw mode.
#[derive(Debug)]
pub struct SocketcandClient {
    sock: TcpStream,
    rx: Receiver<Frame>,
    addr: String,
    line: String,
}

fn read_reply(s: &mut TcpStream, addr: &str, expected: &'static str) -> Result<(), ConnectError> {
    let mut buf = [0u8; 256];
    let n = s.read(&mut buf).map_err(|source| ConnectError::Io {
        addr: addr.into(),
        source,
    })?;
    let got = String::from_utf8_lossy(&buf[..n]).to_string();
    if got.trim() != expected {
        return Err(ConnectError::Handshake {
            addr: addr.into(),
            expected,
            got,
        });
    }
    Ok(())
}

impl SocketcandClient {
    /// Connect to `addr` (`host:port`) and open `channel` in raw mode.
    pub(crate) fn connect(addr: &str, channel: &str) -> Result<Self, ConnectError> {
        let sock = TcpStream::connect(addr).map_err(|source| ConnectError::Io {
            addr: addr.into(),
            source,
        })?;
        Self::over(sock, addr, channel)
    }

    /// Open `channel` in raw mode over a stream already connected to a socketcand server
    /// (e.g. one a launcher connected and handed to this process, `socketcand-fd:N`);
    /// `addr` names it in messages.
    pub(crate) fn over(
        mut sock: TcpStream,
        addr: &str,
        channel: &str,
    ) -> Result<Self, ConnectError> {
        let io = |source| ConnectError::Io {
            addr: addr.into(),
            source,
        };
        sock.set_nodelay(true).map_err(io)?;
        sock.set_read_timeout(Some(Duration::from_secs(10)))
            .map_err(io)?;
        read_reply(&mut sock, addr, "< hi >")?;
        sock.write_all(format!("< open {channel} >").as_bytes())
            .map_err(io)?;
        read_reply(&mut sock, addr, "< ok >")?;
        sock.write_all(b"< rawmode >").map_err(io)?;
        read_reply(&mut sock, addr, "< ok >")?;
        sock.set_read_timeout(None).map_err(io)?;
        let (tx, rx) = sync_channel(8192);
        let mut rd = sock.try_clone().map_err(io)?;
        std::thread::Builder::new()
            .name("socketcand-rx".into())
            .spawn(move || {
                let mut split = Splitter::default();
                let mut buf = [0u8; 8192];
                loop {
                    let n = match rd.read(&mut buf) {
                        Ok(0) | Err(_) => return,
                        Ok(n) => n,
                    };
                    let mut frames = Vec::new();
                    split.push(&buf[..n], |m| {
                        if let Ok(Some(f)) = m.map(parse_frame) {
                            frames.push(f);
                        }
                    });
                    for f in frames {
                        if tx.send(f).is_err() {
                            return;
                        }
                    }
                }
            })
            .map_err(io)?;
        Ok(Self {
            sock,
            rx,
            addr: addr.into(),
            line: String::with_capacity(MAX_MESSAGE),
        })
    }
}

/// `frame ID SECS.USECS HEX` -> Frame (None for other messages).
pub fn parse_frame(msg: &str) -> Option<Frame> {
    let mut it = msg.split_ascii_whitespace();
    if it.next()? != "frame" {
        return None;
    }
    let id_s = it.next()?;
    let id = u32::from_str_radix(id_s, 16).ok()? & 0x1FFF_FFFF;
    let ts = it.next()?;
    let (s, us) = ts.split_once('.')?;
    let t_us = s
        .parse::<u64>()
        .ok()?
        .checked_mul(1_000_000)?
        .checked_add(us.parse::<u64>().ok()?)?;
    let hex = it.next().unwrap_or("");
    if !hex.len().is_multiple_of(2) || hex.len() > 128 {
        return None;
    }
    let mut f = Frame {
        id,
        extended: id_s.len() != 3,
        t_us,
        ..Default::default()
    };
    for i in 0..hex.len() / 2 {
        f.data[i] = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).ok()?;
    }
    f.len = (hex.len() / 2) as u8;
    Some(f)
}

impl Bus for SocketcandClient {
    fn send(&mut self, f: &Frame) -> Result<(), BusError> {
        self.line.clear();
        if f.extended {
            let _ = write!(self.line, "< send {:08X} {:X}", f.id, f.len);
        } else {
            let _ = write!(self.line, "< send {:03X} {:X}", f.id, f.len);
        }
        for b in f.payload() {
            let _ = write!(self.line, " {b:02X}");
        }
        self.line.push_str(" >");
        self.sock
            .write_all(self.line.as_bytes())
            .map_err(|e| BusError::Io(e.raw_os_error().unwrap_or(0)))
    }
    fn recv(&mut self) -> Result<Option<Frame>, BusError> {
        queue_recv(self.rx.try_recv())
    }
    fn describe(&self) -> String {
        format!("socketcand-client:{}", self.addr)
    }
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        queue_wait(self.rx.recv_timeout(timeout))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn parses_server_frames() {
        let f = super::parse_frame("frame 100 3.000042 01AB").unwrap();
        assert_eq!(
            (f.id, f.extended, f.t_us, f.payload()),
            (0x100, false, 3_000_042, &[1u8, 0xAB][..])
        );
        assert!(super::parse_frame("ok").is_none());
        assert!(super::parse_frame("frame 100 x 00").is_none());
    }
}
