//! The plant's injection socket: `hoistsim inject` reaches one running plant over a unix
//! socket (local to the host, never on the network) and gets one answer line, JSON, per
//! request line (requests: [`super::live`]).
//!
//! Which plant: each plant serves its own socket, `inject-PID.sock`, in a private directory
//! (0700, owned by the user): `$XDG_RUNTIME_DIR/hoistsim/`, else `/tmp/hoistsim-UID/`. The
//! client picks the only live one, or asks which (`--pid`, `--socket`) when there are
//! several; every answer names the plant that gave it (pid, config, start time).
//!
//! Who may: only the plant's own user (or root). The socket is 0600; each connection's peer
//! is checked (`SO_PEERCRED`); a path that exists and is not a socket, or belongs to another
//! user, is refused, never removed; the client refuses a socket served by another user (a
//! squatter cannot forge an answer).
//!
//! Bounds: at most [`MAX_CONNECTIONS`] connections; one more evicts the oldest connection
//! that is waiting for its request (so trickling clients cannot block an e-stop), or is told
//! "busy" when every connection has a request in progress. A connection lives at most
//! [`CONNECTION_DEADLINE`] in all, however it trickles; a request line is at most
//! [`super::live::MAX_LINE`] bytes; a line that is not UTF-8 gets an error answer.

use super::live::{parse_request, Answer, Injector, Parsed, MAX_LINE};
use crate::rt::action::Origin;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::{DirBuilderExt, FileTypeExt, MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Connections served at once.
pub const MAX_CONNECTIONS: usize = 8;
/// A connection is closed this long after it was accepted, whatever it sends.
pub const CONNECTION_DEADLINE: Duration = Duration::from_secs(15);

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// The private directory the default sockets live in.
pub(crate) fn default_dir() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => Path::new(&d).join("hoistsim"),
        _ => PathBuf::from(format!("/tmp/hoistsim-{}", euid())),
    }
}

/// This process's default socket: `inject-PID.sock` in [`default_dir`].
pub(crate) fn default_socket() -> PathBuf {
    socket_of(std::process::id())
}

/// The default socket of plant `pid`.
pub(crate) fn socket_of(pid: u32) -> PathBuf {
    default_dir().join(format!("inject-{pid}.sock"))
}

fn refuse(path: &Path, why: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::PermissionDenied,
        format!("{}: {why}", path.display()),
    )
}

/// Make sure `dir` is a directory of ours that nobody else can enter: create it 0700, or
/// accept an existing one only if it is ours (its mode is then set to 0700). Created first
/// and checked after: two plants starting at once both succeed (one creates it, the other
/// finds it), where a check before the create let the second fail with "File exists".
fn private_dir(dir: &Path) -> std::io::Result<()> {
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => return Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e),
    }
    match std::fs::symlink_metadata(dir) {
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
                    format!(
                        "{} is served by another running plant (give this one another --inject-socket, or --no-inject)",
                        path.display()
                    ),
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

/// Which plant answers.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PlantId {
    /// Its process id.
    pub pid: u32,
    /// The config it runs (path as given, and its description).
    pub config: String,
    /// When it started, UTC.
    pub(crate) started_utc: String,
}

impl PlantId {
    /// This process, running `config`.
    pub fn this(config: impl Into<String>) -> Self {
        Self {
            pid: std::process::id(),
            config: config.into(),
            started_utc: crate::provenance::utc_now(),
        }
    }
}

/// One answer line as it goes over the socket.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Reply {
    /// Done.
    pub ok: bool,
    /// What was asked.
    pub request: String,
    /// What happened.
    pub message: String,
    /// Who answered.
    pub plant: PlantId,
}

/// A served socket: removed when dropped (the plant's every exit path that unwinds).
#[derive(Debug)]
pub struct Served {
    path: PathBuf,
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Bind `path` (0600; the default directory 0700) and serve it on a thread, feeding
/// `injector`, answering as `plant`.
pub fn listen(path: &Path, injector: Injector, plant: PlantId) -> std::io::Result<Served> {
    if path.parent() == Some(default_dir().as_path()) {
        private_dir(&default_dir())?;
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
        plant,
        conns: Mutex::new(Vec::new()),
        next: AtomicU64::new(1),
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
    Ok(Served {
        path: path.to_path_buf(),
    })
}

struct Conn {
    id: u64,
    /// A request is being carried out.
    busy: Arc<AtomicBool>,
    /// To close it from outside (eviction).
    handle: UnixStream,
    since: Instant,
}

struct Serve {
    injector: Injector,
    plant: PlantId,
    conns: Mutex<Vec<Conn>>,
    next: AtomicU64,
}

impl Serve {
    fn reply(&self, a: Answer) -> String {
        let r = Reply {
            ok: a.ok,
            request: a.request,
            message: a.message,
            plant: self.plant.clone(),
        };
        serde_json::to_string(&r).unwrap_or_else(|_| "{\"ok\":false}".into())
    }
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
        let a = Answer::error(
            "",
            format!("permission denied: uid {uid} is not the plant's user"),
        );
        let _ = writeln!(s, "{}", sh.reply(a));
        return;
    }
    let Ok(handle) = s.try_clone() else { return };
    let busy = Arc::new(AtomicBool::new(false));
    let id = sh.next.fetch_add(1, Ordering::Relaxed);
    {
        let Ok(mut conns) = sh.conns.lock() else {
            return;
        };
        if conns.len() >= MAX_CONNECTIONS {
            // Make room: close the oldest connection still waiting for its request.
            match conns
                .iter()
                .filter(|c| !c.busy.load(Ordering::Acquire))
                .min_by_key(|c| c.since)
                .map(|c| c.id)
            {
                Some(old) => {
                    if let Some(i) = conns.iter().position(|c| c.id == old) {
                        let c = conns.swap_remove(i);
                        let _ = c.handle.shutdown(std::net::Shutdown::Both);
                        tracing::warn!(
                            "inject socket: {MAX_CONNECTIONS} connections open; closed the oldest idle one"
                        );
                    }
                }
                None => {
                    drop(conns);
                    let a = Answer::error(
                        "",
                        format!("busy: {MAX_CONNECTIONS} requests are being carried out; retry"),
                    );
                    let _ = writeln!(s, "{}", sh.reply(a));
                    return;
                }
            }
        }
        conns.push(Conn {
            id,
            busy: busy.clone(),
            handle,
            since: Instant::now(),
        });
    }
    let sh = sh.clone();
    let spawned = std::thread::Builder::new()
        .name("inject-conn".into())
        .spawn(move || {
            serve(s, &sh, pid, &busy);
            if let Ok(mut c) = sh.conns.lock() {
                c.retain(|c| c.id != id);
            }
        });
    if let Err(e) = spawned {
        tracing::warn!(error = %e, "inject socket: cannot serve a connection");
    }
}

/// Read one line of at most [`MAX_LINE`] bytes before `deadline`: Ok(None) at the end of
/// the stream or the deadline.
fn read_line(
    r: &mut BufReader<UnixStream>,
    deadline: Instant,
    buf: &mut Vec<u8>,
) -> std::io::Result<Option<bool>> {
    buf.clear();
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(None);
        }
        r.get_ref().set_read_timeout(Some(left))?;
        let avail = match r.fill_buf() {
            Ok([]) => return Ok(None),
            Ok(b) => b,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Ok(None)
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        match avail.iter().position(|b| *b == b'\n') {
            Some(i) => {
                let fits = buf.len() + i <= MAX_LINE;
                if fits {
                    buf.extend_from_slice(&avail[..i]);
                }
                r.consume(i + 1);
                return Ok(Some(fits));
            }
            None => {
                let n = avail.len();
                if buf.len() + n > MAX_LINE {
                    // Too long: the rest of the line is skipped, the answer says so.
                    r.consume(n);
                    buf.truncate(MAX_LINE + 1);
                    continue;
                }
                buf.extend_from_slice(avail);
                r.consume(n);
            }
        }
    }
}

fn serve(s: UnixStream, sh: &Serve, pid: i32, busy: &AtomicBool) {
    let deadline = Instant::now() + CONNECTION_DEADLINE;
    let _ = s.set_write_timeout(Some(Duration::from_secs(2)));
    let Ok(mut w) = s.try_clone() else { return };
    let mut r = BufReader::with_capacity(MAX_LINE, s);
    let mut buf = Vec::with_capacity(MAX_LINE);
    loop {
        let fits = match read_line(&mut r, deadline, &mut buf) {
            Ok(Some(f)) => f && buf.len() <= MAX_LINE,
            Ok(None) | Err(_) => return,
        };
        busy.store(true, Ordering::Release);
        let a = if !fits {
            Answer::error("", format!("request longer than {MAX_LINE} bytes"))
        } else {
            match std::str::from_utf8(&buf) {
                Err(_) => Answer::error("", "the request is not UTF-8 text"),
                Ok(line) if line.trim().is_empty() => {
                    busy.store(false, Ordering::Release);
                    continue;
                }
                Ok(line) => answer(sh, line, pid),
            }
        };
        let sent = writeln!(w, "{}", sh.reply(a)).is_ok();
        busy.store(false, Ordering::Release);
        if !sent {
            return;
        }
    }
}

fn answer(sh: &Serve, line: &str, pid: i32) -> Answer {
    match parse_request(line, sh.injector.config()) {
        Err(e) => Answer::error("", e),
        Ok(Parsed::Info) => Answer {
            ok: true,
            request: "info".into(),
            message: "this plant".into(),
        },
        Ok(Parsed::Loop(req)) => {
            let a = sh.injector.submit(req, Origin::Socket);
            if a.ok {
                tracing::warn!(
                    request = line.trim_end(),
                    pid,
                    "operator request applied (inject socket)"
                );
            }
            a
        }
    }
}

/// Client side: send one request line to the plant at `path`; its reply. Refuses a socket
/// that another user serves (it could answer anything).
pub fn send(path: &Path, line: &str) -> std::io::Result<Reply> {
    let mut s = UnixStream::connect(path).map_err(|e| {
        std::io::Error::new(
            e.kind(),
            format!("cannot reach a running plant at {}: {e}", path.display()),
        )
    })?;
    let (pid, uid) = peer(&s)?;
    if uid != euid() && uid != 0 {
        return Err(refuse(
            path,
            format!("served by uid {uid} (pid {pid}), not by this user: not sending to it"),
        ));
    }
    s.set_read_timeout(Some(super::live::APPLY_TIMEOUT + Duration::from_secs(2)))?;
    writeln!(s, "{}", line.replace(['\n', '\r'], " "))?;
    let mut answer = String::new();
    BufReader::new(s.take(64 * 1024)).read_line(&mut answer)?;
    serde_json::from_str(answer.trim_end()).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("{}: not a plant's answer ({e})", path.display()),
        )
    })
}

/// The live plants' default sockets of this user: (pid, path), by pid. Stale sockets (no
/// one listening) are left out.
pub(crate) fn live_sockets() -> Vec<(u32, PathBuf)> {
    live_sockets_in(&default_dir())
}

/// [`live_sockets`] in `dir`.
pub fn live_sockets_in(dir: &Path) -> Vec<(u32, PathBuf)> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<(u32, PathBuf)> = rd
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let pid: u32 = name
                .strip_prefix("inject-")?
                .strip_suffix(".sock")?
                .parse()
                .ok()?;
            let p = e.path();
            let m = std::fs::symlink_metadata(&p).ok()?;
            (m.file_type().is_socket() && m.uid() == euid() && UnixStream::connect(&p).is_ok())
                .then_some((pid, p))
        })
        .collect();
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plants starting at once all get the private directory (one makes it, the others find
    /// it theirs); a file in its place is still refused.
    #[test]
    fn plants_starting_at_once_all_get_the_private_directory() {
        let base = tempfile::tempdir().unwrap();
        let dir = base.path().join("hoistsim");
        let results: Vec<std::io::Result<()>> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..8).map(|_| s.spawn(|| private_dir(&dir))).collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for r in results {
            r.unwrap();
        }
        let mode = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        private_dir(&dir).unwrap();
        let file = base.path().join("not-a-dir");
        std::fs::write(&file, "x").unwrap();
        assert!(private_dir(&file).is_err());
    }
}
