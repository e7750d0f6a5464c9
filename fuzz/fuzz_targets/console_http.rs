//! Any request to the operator console's routes (behind its Host/Origin guard): an answer with
//! the security headers, never a panic or a hang; only a request for this console's host,
//! from its own origin and with the token ever reaches the plant.
#![no_main]

use hoistsim::console::server::{router, State};
use libfuzzer_sys::fuzz_target;
use std::sync::{Arc, OnceLock};
use tower::ServiceExt;

struct Fixture {
    rt: tokio::runtime::Runtime,
    state: Arc<State>,
    applied: Arc<std::sync::atomic::AtomicU64>,
}

const TOKEN: &str = "0123456789abcdef0123456789abcdef";

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let text = hoistsim::config::read_text(std::path::Path::new("config/rehearsal-shaft.toml"))
            .expect("built-in config");
        let cfg = hoistsim::model::parse_config(&text).expect("valid");
        let (injector, live) = hoistsim::scenario::live::channel(&cfg);
        // The loop's side: every request is acknowledged at once (applied), and counted.
        let applied = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let a = applied.clone();
        std::thread::spawn(move || {
            while let Ok(inj) = live.rx.recv() {
                live.acks.record(inj.seq, hoistsim::rt::action::Outcome::Applied);
                a.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        });
        let (_w, cell) = hoistsim::rt::snapshot::SnapshotCell::new();
        let state = State::new(
            hoistsim::console::ConsoleSources {
                cell,
                counters: Default::default(),
                info: hoistsim::console::info::Info::new(&cfg, None),
                injector: Some(injector),
                trip: Some(Arc::new(hoistsim::rt::hooks::TripControl::new(
                    hoistsim::rt::hooks::TripRequest::Hold,
                ))),
            },
            TOKEN.into(),
            hoistsim::console::guard::Allowed::new("127.0.0.1:8080".parse().unwrap(), &[]),
        );
        Fixture {
            rt: tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .unwrap(),
            state,
            applied,
        }
    })
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 4 {
        return;
    }
    let f = fixture();
    let method = ["GET", "POST", "PUT", "HEAD", "OPTIONS", "DELETE"][data[0] as usize % 6];
    let paths = ["/", "/app.js", "/app.css", "/api/info", "/api/live", "/api/history", "/api/action", "/api/stream"];
    let path = paths[data[1] as usize % paths.len()];
    let flags = data[2];
    let body = data[3..].to_vec();
    let mut b = axum::http::Request::builder().method(method).uri(path);
    // Host: right, wrong, or missing; Origin: none, own, foreign; token: right, wrong, none.
    match flags & 3 {
        0 => b = b.header("host", "127.0.0.1:8080"),
        1 => b = b.header("host", "evil.example:8080"),
        2 => b = b.header("host", String::from_utf8_lossy(&body[..body.len().min(40)]).trim().to_string()),
        _ => {}
    }
    match (flags >> 2) & 3 {
        1 => b = b.header("origin", "http://127.0.0.1:8080"),
        2 => b = b.header("origin", "http://evil.example"),
        3 => b = b.header("origin", "null"),
        _ => {}
    }
    match (flags >> 4) & 3 {
        1 => b = b.header("x-hoistsim-token", TOKEN),
        2 => b = b.header("x-hoistsim-token", "nope"),
        _ => {}
    }
    b = b.header("content-type", "application/json");
    let Ok(req) = b.body(axum::body::Body::from(body)) else {
        return;
    };
    let before = f.applied.load(std::sync::atomic::Ordering::Relaxed);
    let resp = f.rt.block_on(async {
        tokio::time::timeout(std::time::Duration::from_secs(10), router(f.state.clone()).oneshot(req))
            .await
            .expect("the console answers in bounded time")
            .expect("infallible")
    });
    assert!(resp.headers().contains_key("content-security-policy"));
    let after = f.applied.load(std::sync::atomic::Ordering::Relaxed);
    if after > before {
        assert!(
            flags & 3 == 0 && matches!((flags >> 2) & 3, 0 | 1) && (flags >> 4) & 3 == 1 && method == "POST" && path == "/api/action",
            "an action reached the plant without host, origin and token"
        );
    }
    // A stream's body never ends: do not read it (dropping it frees its slot).
    drop(resp);
});
