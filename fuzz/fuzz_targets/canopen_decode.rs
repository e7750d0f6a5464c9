//! Any sequence of classic CAN frames into the CANopen profile's five nodes (NMT, SYNC, SDO
//! requests of every command specifier and segment state, RPDOs of any length, heartbeats,
//! foreign ids): never a panic, and what the nodes send is always well formed: at most 8
//! bytes, an SDO answer always 8 bytes on 0x580 + node, nothing on an id the nodes do not own.
#![no_main]

use hoistsim::can::canopen::{CanOpen, CanOpenSettings};
use hoistsim::can::Frame;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut co = CanOpen::new(CanOpenSettings::default());
    let mut out = [Frame::default(); 64];
    let mut rest = data;
    let mut now_us = 0u64;
    // Each frame: two bytes of id (11 bits; the top bit of the second byte picks "extended"),
    // one byte of length (0..=15, longer than 8 allowed: a CAN FD frame to refuse), payload.
    while rest.len() >= 3 {
        let id = u16::from_le_bytes([rest[0], rest[1] & 0x07]) as u32;
        let extended = rest[1] & 0x80 != 0;
        let len = (rest[2] & 0x0F) as usize;
        rest = &rest[3..];
        let take = len.min(rest.len());
        let f = Frame::new(id, extended, &rest[..take], now_us);
        rest = &rest[take..];
        now_us += 1000;
        let (n, _, _, _) = co.feed(&f, now_us, &mut out);
        for g in &out[..n] {
            assert!(g.len <= 8, "{g:?}");
            assert!(!g.extended);
            let node = (g.id & 0x7F) as u8;
            assert!(node != 0 && node <= 5, "a frame on another node's id: {g:?}");
            if g.id & 0x780 == 0x580 {
                assert_eq!(g.len, 8, "an SDO answer is 8 bytes: {g:?}");
            }
        }
    }
});
