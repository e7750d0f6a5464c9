//! Live fault injection: `hoistsim inject EVENT` talks to a running plant over a unix socket
//! (local to the host, never on the network); the loop takes [`crate::rt::action::Injection`]s. One line per request, the keys of a scenario
//! event row without a trigger (`kind = "encoder-freeze", duration_s = 2`); the answer is one
//! line, `ok <kind>` or `error <why>`. The listener thread parses and validates; the real-time
//! thread only receives `Copy` values from a bounded channel at its next tick.

use crate::rt::action::Injection;
use crate::scenario::file::{check_payload, parse_live};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};

/// Queue depth between the listener and the loop.
pub const QUEUE: usize = 16;

/// The default socket path: `$XDG_RUNTIME_DIR/hoistsim.sock`, else `/tmp/hoistsim-$USER.sock`.
pub fn default_socket() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) => Path::new(&d).join("hoistsim.sock"),
        None => {
            let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
            PathBuf::from(format!("/tmp/hoistsim-{user}.sock"))
        }
    }
}

/// Bind `path` (a stale socket of a dead plant is removed; a live one is an error) and serve
/// it on a thread. Returns the loop's receiving end.
pub fn listen(path: &Path, cfg: &crate::config::Config) -> std::io::Result<Receiver<Injection>> {
    let cfg = cfg.clone();
    if path.exists() {
        if UnixStream::connect(path).is_ok() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::AddrInUse,
                format!("{} is served by a running plant", path.display()),
            ));
        }
        std::fs::remove_file(path)?;
    }
    let listener = UnixListener::bind(path)?;
    let (tx, rx) = sync_channel(QUEUE);
    std::thread::Builder::new()
        .name("inject".into())
        .spawn(move || {
            for conn in listener.incoming() {
                match conn {
                    Ok(s) => serve(s, &tx, &cfg),
                    Err(e) => tracing::warn!(error = %e, "inject socket: accept failed"),
                }
            }
        })?;
    Ok(rx)
}

fn serve(s: UnixStream, tx: &SyncSender<Injection>, cfg: &crate::config::Config) {
    let _ = s.set_read_timeout(Some(std::time::Duration::from_secs(5)));
    let Ok(mut w) = s.try_clone() else { return };
    let r = BufReader::new(s);
    for line in r.lines() {
        let Ok(line) = line else { return };
        if line.len() > 4096 {
            let _ = writeln!(w, "error request longer than 4096 bytes");
            return;
        }
        if line.trim().is_empty() {
            continue;
        }
        let parsed = parse_live(&line)
            .and_then(|ev| check_payload(&ev.action, cfg, "injection").map(|_| ev));
        let answer = match parsed {
            Ok(ev) => {
                let inj = Injection {
                    action: ev.action,
                    duration_s: ev.duration_s,
                };
                match tx.try_send(inj) {
                    Ok(()) => {
                        tracing::warn!(kind = ev.action.name(), duration_s = ?ev.duration_s, "live fault injected");
                        format!("ok {}", ev.action.name())
                    }
                    Err(TrySendError::Full(_)) => {
                        "error the plant's injection queue is full; retry".into()
                    }
                    Err(TrySendError::Disconnected(_)) => "error the plant has stopped".into(),
                }
            }
            Err(e) => format!("error {e}"),
        };
        if writeln!(w, "{answer}").is_err() {
            return;
        }
    }
}

/// Client side: send one request line to the plant at `path`; returns its answer.
pub fn send(path: &Path, line: &str) -> std::io::Result<String> {
    let mut s = UnixStream::connect(path).map_err(|e| {
        std::io::Error::new(
            e.kind(),
            format!("cannot reach a running plant at {}: {e} (is `hoistsim run` running with this --inject-socket?)", path.display()),
        )
    })?;
    s.set_read_timeout(Some(std::time::Duration::from_secs(5)))?;
    writeln!(s, "{}", line.replace('\n', " "))?;
    let mut answer = String::new();
    BufReader::new(s).read_line(&mut answer)?;
    Ok(answer.trim_end().to_string())
}
