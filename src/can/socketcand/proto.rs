//! The socketcand ASCII protocol, pure (no sockets): splitting a byte stream into `< ... >`
//! messages, parsing client commands, formatting frames.

use crate::can::frame::Frame;

/// Data bytes of a classic CAN frame, the most a `send` may carry.
pub(crate) const CLASSIC_MAX_DATA: usize = 8;
use std::fmt::Write as _;

/// Longest message accepted, bytes (a `send` of 64 bytes is ~220).
pub(crate) const MAX_MESSAGE: usize = 256;

/// A client command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// `< open BUS >`.
    Open(String),
    /// `< rawmode >`.
    Rawmode,
    /// `< send ID LEN b0 ... >`.
    Send(Frame),
    /// `< echo >`.
    Echo,
    /// `< subscribe SECS USECS ID >` (BCM mode): deliver frames with this id, at most one per
    /// interval (the daemon's BCM throttle, `ival2`: the latest frame held back is sent when
    /// the interval ends; 0 = every frame).
    Subscribe {
        /// CAN id.
        id: u32,
        /// Throttle interval, us.
        interval_us: u64,
    },
    /// `< unsubscribe ID >`.
    Unsubscribe(u32),
    /// `< bcmmode >`: back from raw mode to BCM mode (only subscribed ids).
    Bcmmode,
    /// A command of the daemon's protocol this server does not serve (`add`, `update`,
    /// `delete`, `filter`, `controlmode`, `statistics`, `isotpmode`, ...): answered with an
    /// error that names it.
    Unsupported(&'static str),
}

/// The daemon's commands this server knows of and does not serve.
pub(crate) const UNSUPPORTED: &[&str] = &[
    "add",
    "update",
    "delete",
    "filter",
    "muxfilter",
    "controlmode",
    "statistics",
    "isotpmode",
    "isotpconf",
    "sendpdu",
];

/// Why a message was not understood.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProtoError {
    /// Not a known command.
    Unknown,
    /// A `send` with a bad id, length or byte.
    BadSend,
    /// Message longer than [`MAX_MESSAGE`].
    TooLong,
    /// Bytes outside `< >` or not ASCII.
    Garbage,
    /// A `subscribe` or `unsubscribe` with a bad interval or id (the daemon answers these
    /// with nothing: counted, logged, not replied to).
    BadSubscribe,
}

/// The longest `subscribe` interval, us (one day: longer would be a typo, and an instant
/// that far ahead is near the clock's range).
pub(crate) const MAX_SUBSCRIBE_INTERVAL_US: u64 = 86_400 * 1_000_000;

/// Hex digits only (`from_str_radix` also takes a leading `+`, which `send +200` exploited).
fn hex<T: TryFrom<u64>>(s: &str, max_len: usize) -> Result<T, ProtoError> {
    if s.is_empty() || s.len() > max_len || !s.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(ProtoError::BadSend);
    }
    let v = u64::from_str_radix(s, 16).map_err(|_| ProtoError::BadSend)?;
    T::try_from(v).map_err(|_| ProtoError::BadSend)
}

/// A decimal field (at most 10 digits).
fn dec(s: Option<&str>) -> Result<u64, ProtoError> {
    let s = s.ok_or(ProtoError::BadSend)?;
    if s.is_empty() || s.len() > 10 || !s.bytes().all(|b| b.is_ascii_digit()) {
        return Err(ProtoError::BadSend);
    }
    s.parse().map_err(|_| ProtoError::BadSend)
}

/// Parse the text between `<` and `>`.
pub fn parse_command(msg: &str) -> Result<Command, ProtoError> {
    let mut it = msg.split_ascii_whitespace();
    match it.next() {
        Some("open") => it
            .next()
            .map(|n| Command::Open(n.to_string()))
            .ok_or(ProtoError::Unknown),
        Some("rawmode") => Ok(Command::Rawmode),
        Some("echo") => Ok(Command::Echo),
        Some("bcmmode") => Ok(Command::Bcmmode),
        Some("subscribe") => {
            // SECS USECS ID (the daemon's order); the id is hex like `send`'s.
            let bad = |_| ProtoError::BadSubscribe;
            let secs: u64 = dec(it.next()).map_err(bad)?;
            let usecs: u64 = dec(it.next()).map_err(bad)?;
            let raw: u32 = hex(it.next().ok_or(ProtoError::BadSubscribe)?, 8).map_err(bad)?;
            if it.next().is_some() {
                return Err(ProtoError::BadSubscribe);
            }
            let interval_us = secs
                .checked_mul(1_000_000)
                .and_then(|s| s.checked_add(usecs))
                .filter(|&us| us <= MAX_SUBSCRIBE_INTERVAL_US)
                .ok_or(ProtoError::BadSubscribe)?;
            Ok(Command::Subscribe {
                id: raw & 0x1FFF_FFFF,
                interval_us,
            })
        }
        Some("unsubscribe") => {
            let raw: u32 = hex(it.next().ok_or(ProtoError::BadSubscribe)?, 8)
                .map_err(|_| ProtoError::BadSubscribe)?;
            if it.next().is_some() {
                return Err(ProtoError::BadSubscribe);
            }
            Ok(Command::Unsubscribe(raw & 0x1FFF_FFFF))
        }
        Some(c) if UNSUPPORTED.contains(&c) => Ok(Command::Unsupported(
            UNSUPPORTED
                .iter()
                .find(|u| **u == c)
                .copied()
                .unwrap_or("?"),
        )),
        Some("send") => {
            let id_s = it.next().ok_or(ProtoError::BadSend)?;
            // SavvyCAN sets bit 31 on extended ids: mask to 29 bits.
            let raw: u32 = hex(id_s, 8)?;
            let id = raw & 0x1FFF_FFFF;
            let extended = id_s.len() > 3 || id > 0x7FF || raw & 0x8000_0000 != 0;
            let len: usize = hex(it.next().ok_or(ProtoError::BadSend)?, 2)?;
            // `send` carries a classic CAN frame: at most 8 data bytes (found by fuzzing: 64
            // was accepted, the frame buffer's size, and forwarded to the other clients).
            if len > CLASSIC_MAX_DATA {
                return Err(ProtoError::BadSend);
            }
            let mut f = Frame {
                id,
                extended,
                len: len as u8,
                ..Default::default()
            };
            for i in 0..len {
                f.data[i] = hex(it.next().ok_or(ProtoError::BadSend)?, 2)?;
            }
            if it.next().is_some() {
                return Err(ProtoError::BadSend);
            }
            Ok(Command::Send(f))
        }
        _ => Err(ProtoError::Unknown),
    }
}

/// Splits a byte stream (arbitrary chunks) into messages.
#[derive(Debug, Default)]
pub struct Splitter {
    buf: Vec<u8>,
    inside: bool,
    overflow: bool,
}

impl Splitter {
    /// Feed bytes; `on` gets each complete message's inner text or an error.
    pub fn push(&mut self, bytes: &[u8], mut on: impl FnMut(Result<&str, ProtoError>)) {
        for &b in bytes {
            match (self.inside, b) {
                (_, b'<') => {
                    if self.inside && !self.overflow {
                        on(Err(ProtoError::Garbage)); // unterminated message
                    }
                    self.inside = true;
                    self.overflow = false;
                    self.buf.clear();
                }
                (true, b'>') => {
                    self.inside = false;
                    if self.overflow {
                        continue;
                    }
                    match std::str::from_utf8(&self.buf) {
                        Ok(s) if s.is_ascii() => on(Ok(s.trim())),
                        _ => on(Err(ProtoError::Garbage)),
                    }
                    self.buf.clear();
                }
                (true, _) => {
                    if self.buf.len() >= MAX_MESSAGE {
                        if !self.overflow {
                            on(Err(ProtoError::TooLong));
                        }
                        self.overflow = true;
                    } else {
                        self.buf.push(b);
                    }
                }
                (false, b' ' | b'\n' | b'\r' | b'\t') => {}
                (false, _) => on(Err(ProtoError::Garbage)),
            }
        }
    }
}

/// A frame in BCM mode as the daemon writes it: `< frame ID SECS.USECS B0 B1 ... >`, each
/// byte as two upper-case hex digits followed by a space, then ` >` (so `< frame 123
/// 1.000000 1A 22  >`; with no data `< frame 123 1.000000  >`).
pub fn format_frame_bcm(out: &mut String, f: &Frame) {
    frame_line(out, f, true);
}

/// `< frame ID SECS.USECS HEXDATA >` (raw mode; 3 hex digits for a standard id, 8 for
/// extended).
pub fn format_frame(out: &mut String, f: &Frame) {
    frame_line(out, f, false);
}

/// The daemon's `< frame ... >` line: bytes contiguous (raw mode) or each followed by a
/// space (BCM mode).
fn frame_line(out: &mut String, f: &Frame, spaced: bool) {
    out.clear();
    if f.extended {
        let _ = write!(out, "< frame {:08X} ", f.id & 0x1FFF_FFFF);
    } else {
        let _ = write!(out, "< frame {:03X} ", f.id & 0x7FF);
    }
    let _ = write!(out, "{}.{:06} ", f.t_us / 1_000_000, f.t_us % 1_000_000);
    for b in f.payload() {
        let _ = write!(out, "{b:02X}");
        if spaced {
            out.push(' ');
        }
    }
    out.push_str(" >");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bcm_frames_are_spaced_bytes_as_the_daemon_writes_them() {
        let mut out = String::new();
        format_frame_bcm(
            &mut out,
            &Frame::new(0x123, false, &[0x1A, 0x22], 1_000_000),
        );
        assert_eq!(out, "< frame 123 1.000000 1A 22  >");
        format_frame_bcm(&mut out, &Frame::new(0x123, false, &[], 5));
        assert_eq!(out, "< frame 123 0.000005  >");
        format_frame(&mut out, &Frame::new(0x123, false, &[0x1A, 0x22], 5));
        assert_eq!(out, "< frame 123 0.000005 1A22 >");
    }

    #[test]
    fn send_carries_at_most_eight_data_bytes() {
        assert!(parse_command("send 200 8 0 1 2 3 4 5 6 7").is_ok());
        assert_eq!(
            parse_command("send 200 9 0 1 2 3 4 5 6 7 8"),
            Err(ProtoError::BadSend)
        );
        assert_eq!(parse_command("send 200 40"), Err(ProtoError::BadSend));
    }

    #[test]
    fn parses_what_python_can_and_savvycan_send() {
        let c = parse_command("send 200 8 0 1 a ff 10 20 30 4").unwrap();
        let Command::Send(f) = c else { panic!() };
        assert_eq!((f.id, f.extended, f.len), (0x200, false, 8));
        assert_eq!(f.payload(), &[0, 1, 0xA, 0xFF, 0x10, 0x20, 0x30, 4]);
        let Command::Send(e) = parse_command("send 98FF0001 1 7").unwrap() else {
            panic!()
        };
        assert_eq!((e.id, e.extended), (0x18FF_0001, true));
        assert_eq!(
            parse_command("open hoist0"),
            Ok(Command::Open("hoist0".into()))
        );
        assert_eq!(parse_command("rawmode"), Ok(Command::Rawmode));
        assert_eq!(
            parse_command("subscribe 0 0 130"),
            Ok(Command::Subscribe {
                id: 0x130,
                interval_us: 0
            })
        );
        assert_eq!(
            parse_command("subscribe 1 500000 131"),
            Ok(Command::Subscribe {
                id: 0x131,
                interval_us: 1_500_000
            })
        );
        assert_eq!(
            parse_command("unsubscribe 130"),
            Ok(Command::Unsubscribe(0x130))
        );
        assert_eq!(parse_command("bcmmode"), Ok(Command::Bcmmode));
        assert_eq!(
            parse_command("statistics 1000"),
            Ok(Command::Unsupported("statistics"))
        );
        for bad in [
            "subscribe 0 0",
            "subscribe x 0 130",
            "subscribe 0 0 130 9",
            "subscribe 86401 0 130",
            "subscribe 9999999999 999999 130",
            "unsubscribe",
        ] {
            assert_eq!(parse_command(bad), Err(ProtoError::BadSubscribe), "{bad}");
        }
        for bad in [
            "send 200 8 0 1",
            "send 200 2 0 1 2",
            "send xyz 0",
            "send 200 41",
            "send 200 1 100",
            "send +200 1 1",
            "send 200 +1 1",
            "send 200 1 +1",
            "send -1 1 1",
            "bogus",
            "",
        ] {
            assert!(parse_command(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn splitter_handles_any_chunking_and_garbage() {
        let stream = b"junk< open hoist0 >< rawmode ><send 200 1 5>< unterminated <echo>";
        for chunk in 1..stream.len() {
            let mut s = Splitter::default();
            let mut got = Vec::new();
            for c in stream.chunks(chunk) {
                s.push(c, |m| got.push(m.map(str::to_string)));
            }
            let ok: Vec<_> = got
                .iter()
                .filter_map(|m| m.as_ref().ok().cloned())
                .collect();
            assert_eq!(
                ok,
                ["open hoist0", "rawmode", "send 200 1 5", "echo"],
                "chunk {chunk}"
            );
            assert!(got.iter().filter(|m| m.is_err()).count() >= 2);
        }
        let mut s = Splitter::default();
        let mut errs = 0;
        let long = [b'<']
            .into_iter()
            .chain(std::iter::repeat_n(b'a', 10_000))
            .chain([b'>'])
            .collect::<Vec<_>>();
        s.push(&long, |m| errs += m.is_err() as u32);
        assert_eq!(errs, 1, "one TooLong, not thousands");
    }

    #[test]
    fn frame_format_matches_the_socketcand_wire_format() {
        let mut s = String::new();
        format_frame(&mut s, &Frame::new(0x100, false, &[1, 0xAB], 3_000_042));
        assert_eq!(s, "< frame 100 3.000042 01AB >");
        format_frame(&mut s, &Frame::new(0x123456, true, &[], 0));
        assert_eq!(s, "< frame 00123456 0.000000  >");
    }
}
