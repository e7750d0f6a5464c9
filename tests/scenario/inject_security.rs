//! Who may drive the plant through its injection socket: only the plant's own user. A path
//! that is not a socket is never removed; the default socket is private; another user can
//! neither inject nor squat the path and forge an answer; a slow client cannot block an
//! e-stop; `ok` means applied.

use crate::common;

use common::{config, repo};
use hoistsim::scenario::live;
use hoistsim::scenario::socket;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_hoistsim")
}

const NOBODY: u32 = 65534;

/// Root is needed to act as another user (these tests are `#[ignore]`d in a plain `cargo
/// test`; `tools/test` runs them as root, as CI does); without root they fail and say why.
fn as_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    assert!(
        unsafe { libc::geteuid() } == 0,
        "NOT RUN: this test acts as another user and needs root (tools/test as root)"
    );
    true
}

/// Run `cmd` as user `nobody`.
fn as_nobody(cmd: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    cmd.uid(NOBODY).gid(NOBODY)
}

/// A plant in real time on the null bus, serving injections; killed on drop. Its stderr
/// goes to a file kept with it, for a test that waits on it in vain to say why.
struct Plant(std::process::Child, tempfile::NamedTempFile);
impl Plant {
    /// Wait (a hang guard) until `sock` exists; fails at once with the plant's exit status
    /// and log if it exits first.
    fn wait_for_socket(&mut self, sock: &Path) {
        common::wait_for("the plant's own socket", Duration::from_secs(20), || {
            if let Ok(Some(st)) = self.0.try_wait() {
                panic!(
                    "the plant exited ({st}) before its socket {} appeared: {}",
                    sock.display(),
                    std::fs::read_to_string(self.1.path()).unwrap_or_default()
                );
            }
            sock.exists()
        });
    }
}
impl Drop for Plant {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn plant(env_runtime_dir: Option<&Path>, socket: Option<&Path>) -> Plant {
    let mut c = Command::new(exe());
    c.arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args([
            "--bus",
            "null",
            "--duration-s",
            "60",
            "--status-every-s",
            "0",
        ])
        .stdout(Stdio::null());
    let log = tempfile::NamedTempFile::new().unwrap();
    c.stderr(log.reopen().unwrap());
    if let Some(s) = socket {
        c.arg("--inject-socket").arg(s);
    }
    match env_runtime_dir {
        Some(d) => c.env("XDG_RUNTIME_DIR", d),
        None => c.env_remove("XDG_RUNTIME_DIR"),
    };
    Plant(c.spawn().unwrap(), log)
}

#[test]
fn a_regular_file_at_the_socket_path_is_refused_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let victim = dir.path().join("victim.toml");
    std::fs::write(&victim, "precious = true\n").unwrap();
    let out = Command::new(exe())
        .arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args(["--bus", "null", "--duration-s", "0.1", "--inject-socket"])
        .arg(&victim)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("is not a socket"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&victim).unwrap(),
        "precious = true\n"
    );
}

#[test]
#[ignore = "needs root (acts as another user): tools/test runs it as root"]
fn the_default_socket_is_private_and_other_users_cannot_inject() {
    let rt = tempfile::tempdir().unwrap();
    std::fs::set_permissions(rt.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    let mut p = plant(Some(rt.path()), None);
    let sock = rt.path().join(format!("hoistsim/inject-{}.sock", p.0.id()));
    p.wait_for_socket(&sock);
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&rt.path().join("hoistsim")), 0o700);
    assert_eq!(mode(&sock), 0o600);
    let ok = Command::new(exe())
        .args(["inject", "emergency-stop"])
        .env("XDG_RUNTIME_DIR", rt.path())
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&ok.stdout);
    assert!(
        said.starts_with("ok: emergency-stop applied (pid ")
            && said.contains(&p.0.id().to_string()),
        "{said}"
    );
    if !as_root() {
        return;
    }
    let other = as_nobody(
        Command::new(exe())
            .args(["inject", "emergency-stop", "--socket"])
            .arg(&sock),
    )
    .output()
    .unwrap();
    assert!(!other.status.success());
    let err = String::from_utf8_lossy(&other.stderr);
    assert!(err.contains("Permission denied"), "{err}");
}

#[test]
#[ignore = "needs root (acts as another user): tools/test runs it as root"]
fn a_squatter_can_neither_block_the_plant_quietly_nor_forge_an_ok() {
    if !as_root() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o777)).unwrap();
    let sock = dir.path().join("inject.sock");
    // Another user serves the path and answers `ok` to anything.
    let py = format!(
        "import socket,os\ns=socket.socket(socket.AF_UNIX)\ns.bind({:?})\nos.chmod({:?},0o777)\ns.listen()\nprint('up',flush=True)\nwhile True:\n    c,_=s.accept()\n    c.recv(4096)\n    c.sendall(b'ok emergency-stop\\n')\n    c.close()\n",
        sock.display().to_string(),
        sock.display().to_string()
    );
    let mut squat = as_nobody(Command::new("python3").args(["-c", &py]))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut up = String::new();
    use std::io::BufRead;
    std::io::BufReader::new(squat.stdout.as_mut().unwrap())
        .read_line(&mut up)
        .unwrap();
    assert_eq!(up.trim(), "up");
    let client = Command::new(exe())
        .args(["inject", "emergency-stop", "--socket"])
        .arg(&sock)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&client.stderr);
    assert!(!client.status.success());
    assert!(!String::from_utf8_lossy(&client.stdout).contains("ok"));
    assert!(err.contains(&format!("served by uid {NOBODY}")), "{err}");
    let p = Command::new(exe())
        .arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args(["--bus", "null", "--duration-s", "0.1", "--inject-socket"])
        .arg(&sock)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&p.stderr);
    assert_eq!(p.status.code(), Some(3), "{err}");
    assert!(err.contains(&format!("a socket of uid {NOBODY}")), "{err}");
    let _ = squat.kill();
    let _ = squat.wait();
}

/// A loop that takes injections on its own thread (virtual time), as the real-time thread
/// does.
fn serving_loop(
    sock: &Path,
) -> (
    std::sync::Arc<std::sync::atomic::AtomicBool>,
    socket::Served,
) {
    let cfg = config("rehearsal-shaft.toml");
    let (injector, live) = live::channel(&cfg);
    let served = socket::listen(sock, injector, socket::PlantId::this("t")).unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s = stop.clone();
    std::thread::spawn(move || {
        let (mut lp, _ctrl, _) = common::memory_loop(&cfg);
        lp.set_injections(live.rx, live.acks);
        while !s.load(std::sync::atomic::Ordering::Relaxed) {
            common::vtick(&mut lp);
            std::thread::sleep(Duration::from_micros(200)); // pace the virtual loop
        }
    });
    (stop, served)
}

#[test]
fn trickling_clients_cannot_block_an_emergency_stop() {
    use std::io::{Read, Write};
    use std::os::unix::net::UnixStream;
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("i.sock");
    let (stop, _served) = serving_loop(&sock);
    // Every connection slot held by a client that sent half a request.
    let mut slow: Vec<UnixStream> = (0..socket::MAX_CONNECTIONS)
        .map(|_| {
            let mut s = UnixStream::connect(&sock).unwrap();
            s.write_all(b"kind = \"bus").unwrap();
            s
        })
        .collect();
    // The e-stop gets through: the oldest idle connection makes room.
    let r = socket::send(&sock, "kind = \"emergency-stop\"").unwrap();
    assert!(r.ok, "{r:?}");
    // ... and that connection was closed (it reads the end of the stream).
    let mut buf = Vec::new();
    slow[0]
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    assert_eq!(slow[0].read_to_end(&mut buf).unwrap(), 0);
    slow.clear();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
}

#[test]
fn a_connection_ends_at_its_total_deadline_however_it_trickles() {
    use std::io::{Read, Write};
    use std::os::unix::net::UnixStream;
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("i.sock");
    let (stop, _served) = serving_loop(&sock);
    let mut s = UnixStream::connect(&sock).unwrap();
    s.set_read_timeout(Some(Duration::from_millis(900)))
        .unwrap();
    let t0 = std::time::Instant::now();
    // One byte a little more often than any per-read time-out would allow, for longer than
    // the deadline: the plant closes the connection (read gives the end of the stream).
    let closed = loop {
        let _ = s.write_all(b" ");
        let mut b = [0u8; 1];
        match s.read(&mut b) {
            Ok(0) => break true,
            Ok(_) => {}
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(_) => break true,
        }
        if t0.elapsed() > socket::CONNECTION_DEADLINE * 3 {
            break false;
        }
    };
    assert!(closed, "still open after three deadlines");
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
}

#[test]
fn ok_is_only_sent_once_the_loop_has_applied_it() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("i.sock");
    let cfg = config("rehearsal-shaft.toml");
    // Listening, but no loop takes anything.
    let (injector, _live) = live::channel(&cfg);
    let _served = socket::listen(&sock, injector, socket::PlantId::this("t")).unwrap();
    let a = socket::send(&sock, "kind = \"emergency-stop\"").unwrap();
    assert!(
        !a.ok && a.message.starts_with("the loop did not take it"),
        "{a:?}"
    );
}

#[test]
fn each_plant_has_its_own_socket_and_inject_asks_which_when_several_run() {
    let rt = tempfile::tempdir().unwrap();
    std::fs::set_permissions(rt.path(), std::fs::Permissions::from_mode(0o700)).unwrap();
    let mut a = plant(Some(rt.path()), None);
    let mut b = plant(Some(rt.path()), None);
    for p in [&mut a, &mut b] {
        let sock = rt.path().join(format!("hoistsim/inject-{}.sock", p.0.id()));
        p.wait_for_socket(&sock);
    }
    let inject = |args: &[&str]| {
        Command::new(exe())
            .arg("inject")
            .args(args)
            .env("XDG_RUNTIME_DIR", rt.path())
            .output()
            .unwrap()
    };
    // Two plants: `inject` does not guess, it names both and asks.
    let o = inject(&["emergency-stop"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("2 plants are running")
            && err.contains(&format!("pid {}", a.0.id()))
            && err.contains(&format!("pid {}", b.0.id())),
        "{err}"
    );
    let list = String::from_utf8_lossy(&inject(&["list"]).stdout).to_string();
    assert_eq!(list.lines().count(), 2, "{list}");
    // --pid picks one, and the answer names the plant that gave it.
    let o = inject(&["emergency-stop", "--pid", &b.0.id().to_string()]);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{said}");
    assert!(
        said.contains(&format!("pid {} running", b.0.id())),
        "{said}"
    );
    let o = inject(&["encoder-freeze", "--pid", &a.0.id().to_string(), "--json"]);
    let r: socket::Reply = serde_json::from_slice(&o.stdout).unwrap();
    assert!(r.ok && r.plant.pid == a.0.id(), "{r:?}");
    // A plant that ends removes its socket: one plant left, `inject` finds it alone.
    drop(b);
    common::wait_for("one live plant", Duration::from_secs(20), || {
        socket::live_sockets_in(&rt.path().join("hoistsim")).len() == 1
    });
    let o = inject(&["undo", "encoder-freeze"]);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && said.contains(&format!("pid {}", a.0.id())),
        "{said}"
    );
}
