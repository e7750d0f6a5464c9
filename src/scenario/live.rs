//! Live fault injection: `hoistsim inject EVENT` talks to a running plant over a unix socket
//! (local to the host, never on the network); the loop takes [`Injection`]s. One line per
//! request, the keys of a scenario event row without a trigger (`kind = "encoder-freeze",
//! duration_s = 2`); the answer is one line, `ok <kind>` once the loop has applied it, or
//! `error <why>`.
//!
//! Who may inject: only the plant's own user (or root). The default socket lives in a
//! private directory (0700, owned by the user): `$XDG_RUNTIME_DIR/hoistsim/inject.sock`, else
//! `/tmp/hoistsim-UID/inject.sock`; the socket itself is 0600. Each connection's peer is
//! checked (`SO_PEERCRED`); a path that exists and is not a socket, or belongs to another user,
//! is refused, never removed; the client refuses a socket served by another user (a squatter
//! cannot forge an `ok`). Up to [`MAX_CONNECTIONS`] connections are served at once, each with
//! an idle time-out, so a slow client cannot block an e-stop.

use crate::rt::action::{Injection, InjectionAcks, Origin};
use crate::scenario::file::{check_payload, parse_live};
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::{DirBuilderExt, FileTypeExt, MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Queue depth between the listener and the loop.
pub const QUEUE: usize = 16;
/// Connections served at once (one more is told so and closed).
pub const MAX_CONNECTIONS: usize = 8;
/// A connection idle this long is closed.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(5);
/// How long the listener waits for the loop to take an injection before it says so.
pub const APPLY_TIMEOUT: Duration = Duration::from_secs(5);

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// The default socket path (see the module documentation).
pub fn default_socket() -> PathBuf {
    let dir = match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => Path::new(&d).join("hoistsim"),
        _ => PathBuf::from(format!("/tmp/hoistsim-{}", euid())),
    };
    dir.join("inject.sock")
}

fn refuse(path: &Path, why: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::PermissionDenied,
        format!("{}: {why}", path.display()),
    )
}

/// Make sure `dir` is a directory of ours that nobody else can enter: create it 0700, or
/// accept an existing one only if it is ours (its mode is then set to 0700).
fn private_dir(dir: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::DirBuilder::new().mode(0o700).create(dir)
        }
        Err(e) => Err(e),
        Ok(m) => {
            if !m.is_dir() {
                return Err(refuse(dir, "exists and is not a directory"));
            }
            if m.uid() != euid() {
                return Err(refuse(
                    dir,
                    format!("owned by uid {}, not by this user ({})", m.uid(), euid()),
                ));
            }
            if m.mode() & 0o077 != 0 {
                std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))?;
            }
            Ok(())
        }
    }
}

/// Check the socket path: absent, or a stale socket of ours (removed). Anything else (a file,
/// another user's socket, a live plant's socket) is refused and left alone.
fn free_socket_path(path: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
        Ok(m) => {
            if !m.file_type().is_socket() {
                return Err(refuse(
                    path,
                    "exists and is not a socket: refusing to replace it (give another --inject-socket)",
                ));
            }
            if m.uid() != euid() {
                return Err(refuse(
                    path,
                    format!("a socket of uid {}, not of this user ({})", m.uid(), euid()),
                ));
            }
            if UnixStream::connect(path).is_ok() {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::AddrInUse,
                    format!("{} is served by a running plant", path.display()),
                ));
            }
            std::fs::remove_file(path)
        }
    }
}

/// The peer's (pid, uid) of a unix stream.
fn peer(s: &UnixStream) -> std::io::Result<(i32, u32)> {
    use std::os::fd::AsRawFd;
    let mut c = libc::ucred {
        pid: 0,
        uid: 0,
        gid: 0,
    };
    let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
    // SAFETY: getsockopt(SO_PEERCRED) into a correctly sized ucred on a valid socket.
    let r = unsafe {
        libc::getsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_PEERCRED,
            &mut c as *mut libc::ucred as *mut libc::c_void,
            &mut len,
        )
    };
    if r != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok((c.pid, c.uid))
}

/// What the loop needs: the injections and where to acknowledge them.
pub struct LiveInjections {
    /// Injections, in order.
    pub rx: Receiver<Injection>,
    /// Where the loop acknowledges them.
    pub acks: Arc<InjectionAcks>,
}

/// The sending side, shared by every way an operator injects (the unix socket, the
/// console): it validates a request, numbers it, queues it for the loop and waits for the
/// loop's acknowledgement. `Clone`: every clone feeds the same loop.
#[derive(Clone)]
pub struct Injector {
    tx: SyncSender<Injection>,
    acks: Arc<InjectionAcks>,
    seq: Arc<AtomicU64>,
    cfg: Arc<crate::config::Config>,
}

/// The channel between the operators and the loop for `cfg`'s shaft.
pub fn channel(cfg: &crate::config::Config) -> (Injector, LiveInjections) {
    let (tx, rx) = sync_channel(QUEUE);
    let acks = Arc::new(InjectionAcks::default());
    (
        Injector {
            tx,
            acks: acks.clone(),
            seq: Arc::new(AtomicU64::new(0)),
            cfg: Arc::new(cfg.clone()),
        },
        LiveInjections { rx, acks },
    )
}

impl Injector {
    /// Validate one request line (the keys of a scenario event row without a trigger) and
    /// queue it; returns its number. `undo`: end an injection of that kind now instead.
    pub fn queue(
        &self,
        line: &str,
        undo: bool,
        origin: Origin,
    ) -> Result<(u64, &'static str), String> {
        let ev = parse_live(line)
            .and_then(|ev| check_payload(&ev.action, &self.cfg, "injection").map(|_| ev))
            .map_err(|e| e.to_string())?;
        let seq = self.seq.fetch_add(1, Ordering::Relaxed);
        let inj = Injection {
            action: ev.action,
            duration_s: if undo { None } else { ev.duration_s },
            seq,
            undo,
            origin,
        };
        match self.tx.try_send(inj) {
            Ok(()) => Ok((seq, ev.action.name())),
            Err(TrySendError::Full(_)) => Err("the plant's injection queue is full; retry".into()),
            Err(TrySendError::Disconnected(_)) => Err("the plant has stopped".into()),
        }
    }

    /// What the loop did with injection `seq`: `Some(true)` applied, `Some(false)` refused
    /// (every timed-injection slot busy), `None` not taken yet.
    pub fn ack(&self, seq: u64) -> Option<bool> {
        self.acks.get(seq)
    }

    /// [`Self::queue`] and wait (blocking, at most [`APPLY_TIMEOUT`]) for the loop: the answer
    /// line the socket sends.
    pub fn submit(&self, line: &str, undo: bool, origin: Origin) -> String {
        let (seq, name) = match self.queue(line, undo, origin) {
            Ok(x) => x,
            Err(e) => return format!("error {e}"),
        };
        let t0 = Instant::now();
        loop {
            match self.ack(seq) {
                Some(true) => return format!("ok {name}"),
                Some(false) => {
                    return "error refused: every timed-injection slot is busy".into();
                }
                None if t0.elapsed() > APPLY_TIMEOUT => {
                    return format!(
                        "error the loop did not take it within {} s (is it running?)",
                        APPLY_TIMEOUT.as_secs()
                    )
                }
                None => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    }
}

/// Bind `path` (0600; the default path's directory 0700) and serve it on a thread, feeding
/// `injector`.
pub fn listen(path: &Path, injector: Injector) -> std::io::Result<()> {
    if path == default_socket() {
        if let Some(d) = path.parent() {
            private_dir(d)?;
        }
    }
    free_socket_path(path)?;
    // SAFETY: umask has no preconditions; restored right after the bind.
    let old = unsafe { libc::umask(0o177) };
    let bound = UnixListener::bind(path);
    unsafe { libc::umask(old) };
    let listener = bound?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))?;
    let shared = Arc::new(Serve {
        injector,
        open: AtomicUsize::new(0),
    });
    std::thread::Builder::new()
        .name("inject".into())
        .spawn(move || {
            for conn in listener.incoming() {
                match conn {
                    Ok(s) => accept(s, &shared),
                    Err(e) => {
                        tracing::warn!(error = %e, "inject socket: accept failed");
                        std::thread::sleep(Duration::from_millis(100));
                    }
                }
            }
        })?;
    Ok(())
}

struct Serve {
    injector: Injector,
    open: AtomicUsize,
}

fn accept(mut s: UnixStream, sh: &Arc<Serve>) {
    let (pid, uid) = match peer(&s) {
        Ok(p) => p,
        Err(e) => {
            tracing::warn!(error = %e, "inject socket: cannot identify the peer; closing");
            return;
        }
    };
    if uid != euid() && uid != 0 {
        tracing::warn!(
            pid,
            uid,
            "inject socket: refused a connection from another user"
        );
        let _ = writeln!(
            s,
            "error permission denied: uid {uid} is not the plant's user"
        );
        return;
    }
    if sh.open.fetch_add(1, Ordering::AcqRel) >= MAX_CONNECTIONS {
        sh.open.fetch_sub(1, Ordering::AcqRel);
        let _ = writeln!(
            s,
            "error busy: {MAX_CONNECTIONS} injection connections are open"
        );
        return;
    }
    let sh = sh.clone();
    let spawned = std::thread::Builder::new()
        .name("inject-conn".into())
        .spawn(move || {
            serve(s, &sh, pid);
            sh.open.fetch_sub(1, Ordering::AcqRel);
        });
    if let Err(e) = spawned {
        tracing::warn!(error = %e, "inject socket: cannot serve a connection");
    }
}

fn serve(s: UnixStream, sh: &Serve, pid: i32) {
    let _ = s.set_read_timeout(Some(IDLE_TIMEOUT));
    let _ = s.set_write_timeout(Some(IDLE_TIMEOUT));
    let Ok(mut w) = s.try_clone() else { return };
    let mut r = BufReader::new(s).take(64 * 4096);
    let mut line = String::new();
    loop {
        line.clear();
        match r.read_line(&mut line) {
            Ok(0) | Err(_) => return,
            Ok(_) => {}
        }
        if line.len() > 4096 {
            let _ = writeln!(w, "error request longer than 4096 bytes");
            return;
        }
        if line.trim().is_empty() {
            continue;
        }
        let answer = sh.injector.submit(line.trim_end(), false, Origin::Socket);
        if answer.starts_with("ok") {
            tracing::warn!(request = line.trim_end(), pid, "live fault injected");
        }
        if writeln!(w, "{answer}").is_err() {
            return;
        }
    }
}

/// Client side: send one request line to the plant at `path`; returns its answer. Refuses a
/// socket that another user serves (it could answer anything).
pub fn send(path: &Path, line: &str) -> std::io::Result<String> {
    let mut s = UnixStream::connect(path).map_err(|e| {
        std::io::Error::new(
            e.kind(),
            format!("cannot reach a running plant at {}: {e} (is `hoistsim run` running with this --inject-socket?)", path.display()),
        )
    })?;
    let (pid, uid) = peer(&s)?;
    if uid != euid() && uid != 0 {
        return Err(refuse(
            path,
            format!("served by uid {uid} (pid {pid}), not by this user: not sending to it"),
        ));
    }
    s.set_read_timeout(Some(APPLY_TIMEOUT + Duration::from_secs(2)))?;
    writeln!(s, "{}", line.replace('\n', " "))?;
    let mut answer = String::new();
    BufReader::new(s).read_line(&mut answer)?;
    Ok(answer.trim_end().to_string())
}
