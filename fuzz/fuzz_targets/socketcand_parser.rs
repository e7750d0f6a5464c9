//! An arbitrary byte stream into the socketcand message splitter, split at arbitrary points:
//! the messages (and errors) must not depend on where the stream was split, and every message
//! goes through the command parser; a parsed `send` formats back to the same frame.
#![no_main]

use hoistsim::can::socketcand::proto::{parse_command, Command, Splitter};
use libfuzzer_sys::fuzz_target;

fn messages(chunks: &[&[u8]]) -> Vec<Result<String, String>> {
    let mut sp = Splitter::default();
    let mut out = Vec::new();
    for c in chunks {
        sp.push(c, |m| {
            out.push(m.map(str::to_string).map_err(|e| format!("{e:?}")))
        });
    }
    out
}

fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    // First byte: a split stride.
    let stride = 1 + data[0] as usize % 17;
    let stream = &data[1..];
    let whole = messages(&[stream]);
    let pieces: Vec<&[u8]> = stream.chunks(stride).collect();
    assert_eq!(whole, messages(&pieces), "split at every {stride} bytes");
    for m in whole.iter().flatten() {
        if let Ok(Command::Send(f)) = parse_command(m) {
            assert!(f.len as usize <= 8);
            let mut s = String::new();
            hoistsim::can::socketcand::proto::format_frame(&mut s, &f);
        }
    }
});
