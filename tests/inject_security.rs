//! Who may drive the plant through its injection socket: only the plant's own user. A path
//! that is not a socket is never removed; the default socket is private; another user can
//! neither inject nor squat the path and forge an answer; a slow client cannot block an
//! e-stop; `ok` means applied.

mod common;

use common::{config, repo};
use hoistsim::scenario::live;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_hoistsim")
}

const NOBODY: u32 = 65534;

/// Root is needed to act as another user; without it the test says SKIPPED (CI: fails).
fn as_root() -> bool {
    use std::io::Write;
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        return true;
    }
    if std::env::var_os("CI").is_some() {
        panic!("this test acts as another user and needs root in CI");
    }
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {}: needs root to act as another user",
        std::thread::current().name().unwrap_or("?")
    );
    false
}

/// Run `cmd` as user `nobody`.
fn as_nobody(cmd: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    cmd.uid(NOBODY).gid(NOBODY)
}

/// A plant in real time on the null bus, serving injections; killed on drop.
struct Plant(std::process::Child);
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
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    if let Some(s) = socket {
        c.arg("--inject-socket").arg(s);
    }
    match env_runtime_dir {
        Some(d) => c.env("XDG_RUNTIME_DIR", d),
        None => c.env_remove("XDG_RUNTIME_DIR"),
    };
    Plant(c.spawn().unwrap())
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
fn the_default_socket_is_private_and_other_users_cannot_inject() {
    let rt = tempfile::tempdir().unwrap();
    std::fs::set_permissions(rt.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    let _p = plant(Some(rt.path()), None);
    let sock = rt.path().join("hoistsim/inject.sock");
    common::wait_for("the injection socket", Duration::from_secs(20), || {
        sock.exists()
    });
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&rt.path().join("hoistsim")), 0o700);
    assert_eq!(mode(&sock), 0o600);
    let ok = Command::new(exe())
        .args(["inject", "emergency-stop"])
        .env("XDG_RUNTIME_DIR", rt.path())
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&ok.stdout).trim(),
        "ok emergency-stop"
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
fn serving_loop(sock: &Path) -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    let cfg = config("rehearsal-shaft.toml");
    let (injector, live) = live::channel(&cfg);
    live::listen(sock, injector).unwrap();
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
    stop
}

#[test]
fn a_slow_client_does_not_block_an_emergency_stop_and_the_connections_are_bounded() {
    use std::io::{Read, Write};
    use std::os::unix::net::UnixStream;
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("i.sock");
    let stop = serving_loop(&sock);
    // A client that keeps its connection busy with half a request.
    let mut slow = UnixStream::connect(&sock).unwrap();
    slow.write_all(b"kind = \"bus").unwrap();
    assert_eq!(
        live::send(&sock, "kind = \"emergency-stop\"").unwrap(),
        "ok emergency-stop"
    );
    // Up to 8 at once: the 9th is told so.
    let held: Vec<UnixStream> = (0..7)
        .map(|_| UnixStream::connect(&sock).unwrap())
        .collect();
    let mut ninth = UnixStream::connect(&sock).unwrap();
    let mut a = String::new();
    ninth.read_to_string(&mut a).unwrap();
    assert!(a.starts_with("error busy"), "{a}");
    drop(held);
    drop(slow);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
}

#[test]
fn ok_is_only_sent_once_the_loop_has_applied_it() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("i.sock");
    let cfg = config("rehearsal-shaft.toml");
    // Listening, but no loop takes anything.
    let (injector, _live) = live::channel(&cfg);
    live::listen(&sock, injector).unwrap();
    let a = live::send(&sock, "kind = \"emergency-stop\"").unwrap();
    assert!(a.starts_with("error the loop did not take it"), "{a}");
}
