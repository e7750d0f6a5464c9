//! The operator console: a live web view of the running plant and its control panel, served
//! by the plant process itself (`--console ADDR` on `run`, `demo` and `scenario`).
//!
//! The loop publishes a [`LiveView`](crate::rt::snapshot::LiveView) into a lock-free cell at
//! its publish rate; the console's own thread (a single-threaded tokio runtime at normal
//! priority) samples it at 25 Hz, keeps the history and serves:
//!
//! * `GET /` the page (HTML, JavaScript and CSS embedded in the binary; nothing is fetched
//!   from anywhere at run time);
//! * `GET /api/info` the shaft, its limits, the fault catalogue and the scenario (static);
//! * `GET /api/live` the latest view; `GET /api/stream` the same as server-sent events at
//!   25 Hz; `GET /api/history` the whole run at 5 Hz;
//! * `POST /api/action` the operator's actions: e-stop, a fault with its parameters and
//!   duration, undo, start and stop of the scenario's trip. They take the same path as
//!   `hoistsim inject` (validated by the scenario parser, numbered, acknowledged by the loop,
//!   logged with the tick, recorded, reproduced by `replay`).
//!
//! Security: the console binds loopback unless `--allow-remote`; controls always need the
//! token printed at start (header `x-hoistsim-token`, constant-time compare; in the URL it is
//! the fragment `#token=...`, which a browser never sends to a server, and the page moves it
//! out of the address bar into the tab's session storage); without it the page is
//! view-only. The page sets every piece of data as text, never as markup, under a strict
//! Content-Security-Policy; `Host` and `Origin` are checked ([`guard`]); connections, header
//! and idle times and stream writes are bounded (`conn.rs`); bodies are at most 4 KiB;
//! [`MAX_STREAMS`] live streams, the last kept for a page with the token.

pub(crate) mod assets;
pub(crate) mod conn;
pub mod guard;
pub mod info;
pub mod server;

use crate::rt::hooks::TripControl;
use crate::rt::snapshot::SnapshotCell;
use crate::rt::stats::SharedCounters;
use crate::scenario::live::Injector;
use std::net::SocketAddr;
use std::sync::Arc;
use thiserror::Error;

/// Live streams served at once (one more is answered 503).
pub(crate) const MAX_STREAMS: usize = 32;
/// Largest request body, bytes.
pub(crate) const MAX_BODY_BYTES: usize = 4096;
/// Samples of the live view per second.
pub(crate) const SAMPLE_HZ: u64 = 25;
/// Samples of the whole-run history per second.
pub(crate) const HISTORY_HZ: u64 = 5;
/// Longest whole-run history kept, s (4 h; older samples are dropped and counted).
pub(crate) const HISTORY_S: u64 = 4 * 3600;

/// How the console is offered.
#[derive(Debug, Clone)]
pub(crate) struct ConsoleOptions {
    /// Address to bind (`127.0.0.1:8080`).
    pub(crate) addr: SocketAddr,
    /// A non-loopback address is allowed.
    pub(crate) allow_remote: bool,
    /// Host names the console also answers under (`--console-host`; its bound address and,
    /// on loopback, `localhost` always).
    pub(crate) hosts: Vec<String>,
}

impl ConsoleOptions {
    /// Refuse a non-loopback address without `--allow-remote` (before anything starts).
    pub(crate) fn check(&self) -> Result<(), ConsoleError> {
        if !self.addr.ip().is_loopback() && !self.allow_remote {
            return Err(ConsoleError::NotPermitted(self.addr));
        }
        Ok(())
    }
}

/// What the console reads and where its controls go.
#[derive(Debug)]
pub struct ConsoleSources {
    /// The loop's live view.
    pub cell: Arc<SnapshotCell>,
    /// The loop's counters (overruns, stalls).
    pub counters: SharedCounters,
    /// Static information for the page.
    pub info: info::Info,
    /// Where operator actions go (`None`: view only, e.g. a replay).
    pub injector: Option<Injector>,
    /// The in-process controller's start/stop (`scenario` with the reference controller).
    pub trip: Option<Arc<TripControl>>,
}

/// Why the console did not start.
#[derive(Debug, Error)]
pub enum ConsoleError {
    /// A non-loopback address without `--allow-remote`.
    #[error("the console would listen on {0}, which is not a loopback address: pass --allow-remote to serve it to the network (controls still need the token printed at start)")]
    NotPermitted(SocketAddr),
    /// Binding failed.
    #[error("binding the console to {addr}: {source}")]
    Bind {
        /// Address.
        addr: SocketAddr,
        /// Cause.
        source: std::io::Error,
    },
    /// The console's thread or runtime.
    #[error("starting the console: {0}")]
    Start(String),
}

/// A running console.
pub(crate) struct Console {
    /// Where it listens.
    pub(crate) addr: SocketAddr,
    /// The control token.
    pub(crate) token: String,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
    state: std::sync::Arc<server::State>,
}

impl std::fmt::Debug for Console {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Console")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

impl Console {
    /// The URL to open, with the token as its fragment (controls enabled).
    pub(crate) fn url(&self) -> String {
        format!("http://{}/#token={}", self.addr, self.token)
    }
    /// The URL without the token (view only).
    pub(crate) fn view_url(&self) -> String {
        format!("http://{}/", self.addr)
    }
    /// The run ended: every open page gets the verdict and keeps showing the final state.
    /// Waits (at most 2 s) until every page's stream has taken it.
    pub(crate) fn end(&self, verdict: &impl serde::Serialize) {
        let json = serde_json::to_string(verdict).unwrap_or_else(|_| "{}".into());
        self.state.end(&json);
        let t0 = std::time::Instant::now();
        while self.state.open_streams() > 0 && t0.elapsed() < std::time::Duration::from_secs(2) {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }

    /// Stop serving (also on drop).
    pub(crate) fn stop(&mut self) {
        if let Some(s) = self.shutdown.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        self.stop();
    }
}

/// A fresh random token (128 bits from the kernel's generator), hex.
pub(crate) fn new_token() -> Result<String, ConsoleError> {
    use std::io::Read;
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .map_err(|e| ConsoleError::Start(format!("reading /dev/urandom for the token: {e}")))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// Bind (now, so a taken port fails before anything runs) and serve on a thread of its own.
pub(crate) fn start(o: &ConsoleOptions, src: ConsoleSources) -> Result<Console, ConsoleError> {
    o.check()?;
    let listener = std::net::TcpListener::bind(o.addr).map_err(|source| ConsoleError::Bind {
        addr: o.addr,
        source,
    })?;
    let addr = listener.local_addr().map_err(|source| ConsoleError::Bind {
        addr: o.addr,
        source,
    })?;
    listener
        .set_nonblocking(true)
        .map_err(|e| ConsoleError::Start(e.to_string()))?;
    let token = new_token()?;
    let (tx, rx) = tokio::sync::oneshot::channel();
    let state = server::State::new(src, token.clone(), guard::Allowed::new(addr, &o.hosts));
    let kept = state.clone();
    let thread = std::thread::Builder::new()
        .name("console".into())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    tracing::error!(error = %e, "console: cannot start its runtime");
                    return;
                }
            };
            rt.block_on(server::serve(listener, state, rx));
        })
        .map_err(|e| ConsoleError::Start(e.to_string()))?;
    Ok(Console {
        addr,
        token,
        shutdown: Some(tx),
        thread: Some(thread),
        state: kept,
    })
}
