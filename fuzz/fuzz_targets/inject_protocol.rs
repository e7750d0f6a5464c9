//! Any line as an operator request (the inject socket's and the console's path), and any
//! words as `hoistsim inject`'s command line: refused with a one-line reason or parsed into
//! one request, never a panic; an accepted line always names a request the loop knows.
#![no_main]

use hoistsim::scenario::live::{parse_request, Parsed};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn cfg() -> &'static hoistsim::config::Config {
    static C: OnceLock<hoistsim::config::Config> = OnceLock::new();
    C.get_or_init(|| {
        let text = hoistsim::config::read_text(std::path::Path::new("config/rehearsal-shaft.toml"))
            .expect("built-in config");
        hoistsim::model::parse_config(&text).expect("valid")
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match parse_request(text, cfg()) {
        Ok(Parsed::Loop(r)) => assert!(!r.name().is_empty()),
        Ok(Parsed::Info) => {}
        Err(e) => assert!(!e.contains('\n'), "a multi-line answer: {e:?}"),
    }
    // The command line: the first word a kind (or undo/claim), the rest key=value words.
    let mut words = text.split(' ');
    let kind = words.next().unwrap_or("");
    let params: Vec<String> = words.map(str::to_string).collect();
    if let Ok(line) = hoistsim::app::inject::request_line(kind, &params) {
        let _ = parse_request(&line, cfg());
    }
});
