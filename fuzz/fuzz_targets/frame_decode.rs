//! Any CAN frame (any id, id type, DLC 0..8 and 0..64 bytes, flags) through every path a
//! received frame takes: the generated codec, the command checks, the candump formatter and
//! parser (round trip) and the socketcand formatter.
#![no_main]

use hoistsim::can::command::CommandChecker;
use hoistsim::can::dbc::Message;
use hoistsim::can::frame::{Frame, MAX_DATA};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() < 6 {
        return;
    }
    let flags = data[4];
    // A frame as a bus can deliver it: 29-bit ids only when extended, 11-bit otherwise.
    let raw = u32::from_le_bytes([data[0], data[1], data[2], data[3]]);
    let id = if flags & 1 != 0 {
        raw & 0x1FFF_FFFF
    } else {
        raw & 0x7FF
    };
    let len = (data[5] as usize) % 65;
    let payload = &data[6..];
    // The codec takes any slice (a CAN FD length included) and must refuse, not panic.
    let _ = Message::decode(raw, flags & 1 != 0, &payload[..payload.len().min(len)]);
    let n = payload.len().min(len).min(MAX_DATA);
    let mut f = Frame::new(id, flags & 1 != 0, &payload[..n], u64::from(flags));
    f.rtr = flags & 2 != 0;
    f.error = flags & 4 != 0;
    let mut checker = CommandChecker::new(3.0e6);
    for _ in 0..3 {
        let _ = checker.check(&f);
    }
    let mut line = String::new();
    hoistsim::can::candump::format_line(&mut line, "vcan0", &f);
    if !f.rtr && !f.error {
        let (iface, back) =
            hoistsim::can::candump::parse_line(&line).expect("own candump line parses");
        assert_eq!(iface, "vcan0");
        assert_eq!(
            (back.id, back.extended, back.payload()),
            (f.id, f.extended, f.payload())
        );
    }
    let mut s = String::new();
    hoistsim::can::socketcand::proto::format_frame(&mut s, &f);
    // Arbitrary text as a candump line must never panic either.
    if let Ok(text) = std::str::from_utf8(payload) {
        let _ = hoistsim::can::candump::parse_line(text);
    }
});
