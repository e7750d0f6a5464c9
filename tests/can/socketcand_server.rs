//! The socketcand server with raw TCP clients and with stock python-can.

use crate::common;

use common::repo;
use hoistsim::can::command::CommandChecker;
use hoistsim::can::dbc::PlantCabin1;
use hoistsim::can::socketcand::{self, ServerConfig, SocketcandBus};
use hoistsim::can::{Bus, Frame};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::Command;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

fn server(rt: &tokio::runtime::Runtime) -> SocketcandBus {
    let cfg = ServerConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        ..Default::default()
    };
    socketcand::start(rt.handle(), cfg).unwrap()
}

/// Wait for an event (the timeout only turns a hang into a failure).
fn wait_for(mut cond: impl FnMut() -> bool, what: &str) {
    let t0 = Instant::now();
    while !cond() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

struct Client {
    s: TcpStream,
    pending: Vec<u8>,
}

impl Client {
    fn connect(bus: &SocketcandBus) -> Client {
        let s = TcpStream::connect(bus.local_addr()).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        Client {
            s,
            pending: Vec::new(),
        }
    }
    /// Next `< ... >` message.
    fn next(&mut self) -> String {
        loop {
            if let Some(start) = self.pending.iter().position(|b| *b == b'<') {
                if let Some(end) = self.pending[start..].iter().position(|b| *b == b'>') {
                    let m =
                        String::from_utf8(self.pending[start..start + end + 1].to_vec()).unwrap();
                    self.pending.drain(..start + end + 1);
                    return m;
                }
            }
            let mut buf = [0u8; 4096];
            let n = self.s.read(&mut buf).expect("server answers");
            assert!(n > 0, "server closed the connection");
            self.pending.extend_from_slice(&buf[..n]);
        }
    }
    fn send(&mut self, text: &str) {
        self.s.write_all(text.as_bytes()).unwrap();
    }
    /// Greeted and `open`: in BCM mode.
    fn opened(bus: &SocketcandBus) -> Client {
        let mut c = Client::connect(bus);
        assert_eq!(c.next(), "< hi >");
        c.send("< open hoist0 >");
        assert_eq!(c.next(), "< ok >");
        c
    }
    fn handshake(bus: &SocketcandBus) -> Client {
        let mut c = Client::connect(bus);
        assert_eq!(c.next(), "< hi >");
        c.send("< open hoist0 >");
        assert_eq!(c.next(), "< ok >");
        c.send("< rawmode >");
        assert_eq!(c.next(), "< ok >");
        c
    }
}

fn command_bytes(torque: i32, alive: u8) -> Vec<u8> {
    common::command_frame(torque, true, true, alive)
        .payload()
        .to_vec()
}

fn send_line(b: &[u8]) -> String {
    let bytes: Vec<String> = b.iter().map(|x| format!("{x:x}")).collect();
    format!("< send 200 {:X} {} >", b.len(), bytes.join(" "))
}

#[test]
fn handshake_plant_frames_to_clients_and_client_frames_to_plant_and_peers() {
    let rt = common::runtime();
    let mut bus = server(&rt);
    let mut a = Client::handshake(&bus);
    let mut b = Client::handshake(&bus);
    wait_for(
        || bus.stats.clients_now.load(Ordering::Relaxed) == 2,
        "two clients",
    );
    // plant -> every client, timestamped with simulation time
    let payload = PlantCabin1 {
        cabin1_depth_m: 930.0,
        ..Default::default()
    }
    .encode()
    .unwrap();
    bus.send(&Frame::new(PlantCabin1::ID, false, &payload, 1_234_567))
        .unwrap();
    for c in [&mut a, &mut b] {
        assert_eq!(c.next(), "< frame 100 1.234567 D0300E0000000000 >");
    }
    // client A -> plant and client B, not back to A
    a.send(&send_line(&command_bytes(400_000, 0)));
    let mut got = None;
    wait_for(
        || {
            got = bus.recv().unwrap();
            got.is_some()
        },
        "the command at the plant",
    );
    let f = got.unwrap();
    let mut checker = CommandChecker::new(3e6);
    let cmd = checker.check(&f).expect("a valid command");
    assert_eq!(cmd.torque_command, 400_000);
    assert_eq!(f.t_us, 1_234_567, "client frames carry the simulation time");
    assert!(b.next().starts_with("< frame 200 1.234567 "));
    bus.send(&Frame::new(0x101, false, &[0; 8], 2_000_000))
        .unwrap();
    assert!(
        a.next().starts_with("< frame 101 "),
        "A sees the next plant frame, not its own send"
    );
}

#[test]
fn garbage_partial_lines_disconnects_and_wrong_bus_names_do_not_hurt_the_server() {
    let rt = common::runtime();
    let mut bus = server(&rt);
    let mut good = Client::handshake(&bus);
    // wrong bus name
    let mut w = Client::connect(&bus);
    assert_eq!(w.next(), "< hi >");
    w.send("< open can9 >");
    assert!(w.next().starts_with("< error"));
    // 1 MB of garbage, then a valid frame on the same connection
    let mut g = Client::handshake(&bus);
    let junk: Vec<u8> = (0..1_000_000u32)
        .map(|i| b"x<>< send zz 9 q >\xff"[(i % 19) as usize])
        .collect();
    g.s.write_all(&junk).unwrap();
    g.send(&send_line(&command_bytes(1, 0)));
    // partial line, then disconnect mid-line
    let mut p = Client::handshake(&bus);
    p.send("< send 200 8 1 2 3");
    drop(p);
    drop(w);
    let mut seen = None;
    wait_for(
        || {
            if let Some(f) = bus.recv().unwrap() {
                seen = Some(f)
            }
            seen.is_some()
        },
        "the valid frame after the garbage",
    );
    assert_eq!(seen.unwrap().id, 0x200);
    assert!(bus.stats.protocol_errors.load(Ordering::Relaxed) > 1000);
    // the good client is still served
    bus.send(&Frame::new(0x130, false, &[0; 8], 5)).unwrap();
    loop {
        let m = good.next();
        if m.starts_with("< frame 130") {
            break;
        }
    }
    wait_for(
        || bus.stats.clients_now.load(Ordering::Relaxed) == 2,
        "the two dropped clients to be gone",
    );
}

#[test]
#[ignore = "needs python-can and cantools (requirements.txt): tools/test runs it"]
fn stock_python_can_receives_decodes_and_commands() {
    let py = common::python_with(&["can", "cantools"]);
    let rt = common::runtime();
    let mut bus = server(&rt);
    let port = bus.local_addr().port();
    let child = Command::new(py)
        .arg(repo("tools/socketcand_client.py"))
        .args(["127.0.0.1", &port.to_string()])
        .arg(repo("can-dbc/hoist.dbc"))
        .args(["--frames", "20", "--torque", "-250000", "--count", "3"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Play the plant: publish frames until the client's commands arrive.
    let mut checker = CommandChecker::new(3e6);
    let mut accepted = Vec::new();
    let mut t_us = 0;
    let t0 = Instant::now();
    while accepted.len() < 3 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "python-can never sent its commands"
        );
        if bus.stats.clients_now.load(Ordering::Relaxed) > 0 {
            t_us += 10_000;
            let p = PlantCabin1 {
                cabin1_depth_m: 930.0 - t_us as f64 * 1e-6,
                cabin1_velocity_m_s: -1.0,
                ..Default::default()
            };
            let _ = bus.send(&Frame::new(
                PlantCabin1::ID,
                false,
                &p.encode().unwrap(),
                t_us,
            ));
        }
        while let Some(f) = bus.recv().unwrap() {
            accepted.push(
                checker
                    .check(&f)
                    .expect("python-can's frame passes every check"),
            );
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["received"], 20);
    assert_eq!(report["decoded"]["PlantCabin1"], 20);
    assert!((report["last"]["Cabin1Velocity"].as_f64().unwrap() + 1.0).abs() < 1e-9);
    assert!(accepted
        .iter()
        .all(|c| c.torque_command == -250_000 && c.drive_enable && c.brake_release));
}

fn server_with(rt: &tokio::runtime::Runtime, f: impl FnOnce(&mut ServerConfig)) -> SocketcandBus {
    let mut cfg = ServerConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        ..Default::default()
    };
    f(&mut cfg);
    socketcand::start(rt.handle(), cfg).unwrap()
}

#[test]
fn connections_beyond_the_limit_are_refused_with_a_reply_and_counted() {
    let rt = common::runtime();
    let bus = server_with(&rt, |c| c.max_clients = 3);
    let held: Vec<Client> = (0..3).map(|_| Client::handshake(&bus)).collect();
    let mut extra = Client::connect(&bus);
    assert_eq!(extra.next(), "< error too many clients >");
    let mut rest = Vec::new();
    assert_eq!(extra.s.read_to_end(&mut rest).unwrap(), 0, "then closed");
    assert_eq!(bus.stats.refused.load(Ordering::Relaxed), 1);
    // A place that frees up is taken by the next client.
    drop(held);
    wait_for(
        || bus.stats.clients_now.load(Ordering::Relaxed) == 0,
        "the three to leave",
    );
    let _again = Client::handshake(&bus);
}

#[test]
fn a_connection_that_never_finishes_the_handshake_is_closed_and_sees_no_frames() {
    let rt = common::runtime();
    let mut bus = server_with(&rt, |c| c.handshake_timeout = Duration::from_millis(300));
    let mut lurker = Client::connect(&bus);
    assert_eq!(lurker.next(), "< hi >");
    // Plant frames go out meanwhile; only raw-mode clients get them.
    let mut good = Client::handshake(&bus);
    bus.send(&Frame::new(0x130, false, &[0; 8], 1)).unwrap();
    assert!(good.next().starts_with("< frame 130"));
    let mut rest = Vec::new();
    lurker.s.read_to_end(&mut rest).unwrap();
    assert!(rest.is_empty(), "nothing but the greeting: {rest:?}");
    assert_eq!(bus.stats.handshake_timeouts.load(Ordering::Relaxed), 1);
    assert!(
        good.s.write_all(b"< echo >").is_ok(),
        "the good client stays"
    );
    assert_eq!(good.next(), "< echo >");
}

#[test]
fn a_flood_from_one_client_cannot_crowd_out_another() {
    let rt = common::runtime();
    let mut bus = server_with(&rt, |_| {});
    let mut flood = Client::handshake(&bus);
    let mut good = Client::handshake(&bus);
    wait_for(
        || bus.stats.clients_now.load(Ordering::Relaxed) == 2,
        "two clients",
    );
    // Fill the flooder's ring far beyond one tick's quota, then one frame from the other.
    let line = send_line(&[0u8; 8]).repeat(2000);
    flood.send(&line);
    wait_for(
        || bus.stats.clients[0].rx.load(Ordering::Relaxed) >= 1024,
        "the flood to reach the server",
    );
    good.send(&send_line(&command_bytes(1, 0)));
    wait_for(
        || bus.stats.clients[1].rx.load(Ordering::Relaxed) == 1,
        "the good frame to reach the server",
    );
    // One tick's read: the quota lets the good client's frame through in the same tick.
    bus.begin_read();
    let mut from = [0u32; 3];
    while let Some(f) = bus.recv_until(u64::MAX).unwrap() {
        from[f.client as usize] += 1;
    }
    assert_eq!(from[2], 1, "the other client's frame got through: {from:?}");
    assert_eq!(from[1], 16, "the flooder got its per-tick quota");
    assert!(
        bus.stats.clients[0].over_quota.load(Ordering::Relaxed) > 0,
        "its ring overflowed and that was counted for it"
    );
}

#[test]
fn at_the_file_descriptor_limit_the_server_backs_off_logs_and_recovers() {
    use std::io::BufRead;
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().unwrap();
    let stats = dir.path().join("stats.json");
    let mut cmd = common::socketcand_plant(&repo("config/rehearsal-shaft.toml"));
    cmd.arg("--stats-json")
        .arg(&stats)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    // SAFETY: setrlimit between fork and exec, no allocation.
    unsafe {
        cmd.pre_exec(|| {
            let l = libc::rlimit {
                rlim_cur: 64,
                rlim_max: 64,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &l) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut plant = cmd.spawn().unwrap();
    let mut line = String::new();
    std::io::BufReader::new(plant.stdout.as_mut().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port: u16 = line
        .split("127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let err = plant.stderr.take().unwrap();
    std::thread::spawn(move || {
        for l in std::io::BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    // More connections than the plant has descriptors (the kernel still queues them).
    let conns: Vec<TcpStream> = (0..80)
        .map(|_| TcpStream::connect(("127.0.0.1", port)).unwrap())
        .collect();
    loop {
        let l = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("the plant never logged the accept failure");
        if l.contains("accept failed; backing off") {
            break;
        }
    }
    drop(conns);
    // Descriptors free again: a new client is greeted.
    let mut greeted = false;
    for _ in 0..100 {
        let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let mut b = [0u8; 16];
        if matches!(s.read(&mut b), Ok(n) if &b[..n] == b"< hi >") {
            greeted = true;
            break;
        }
    }
    assert!(
        greeted,
        "no client was greeted after the descriptors were freed"
    );
    // SAFETY: SIGINT to our own child.
    unsafe { libc::kill(plant.id() as i32, libc::SIGINT) };
    plant.wait().unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let errors = v["counters"]["server_accept_errors"].as_u64().unwrap();
    assert!(errors > 0);
    assert!(
        errors < 1000,
        "{errors} accept errors: it spun instead of backing off"
    );
}

#[test]
fn unknown_and_malformed_commands_get_an_error_reply() {
    let rt = common::runtime();
    let bus = server(&rt);
    let mut c = Client::handshake(&bus);
    for (send, reply) in [
        ("< frobnicate >", "< error unknown command >"),
        (
            "< statistics 1000 >",
            "< error command not supported by this server (raw mode, echo, subscribe, unsubscribe and bcmmode are) >",
        ),
        ("< send +200 1 1 >", "< error malformed send >"),
        (
            "< send 200 9 0 0 0 0 0 0 0 0 0 >",
            "< error malformed send >",
        ),
    ] {
        c.send(send);
        assert_eq!(c.next(), reply, "{send}");
    }
}

/// BCM mode as the daemon speaks it (doc/protocol.md, src/state_bcm.c): after `open` a
/// client gets only the ids it subscribed to, each byte followed by a space; `subscribe` and
/// `unsubscribe` get no reply (nor does a malformed one: counted); `rawmode` gives every id,
/// `bcmmode` starts again with no subscription; commands the daemon has and this server does
/// not serve get an error that says so, and the connection stays usable.
#[test]
fn bcm_subscribe_filters_by_id_and_unsupported_commands_are_answered() {
    let rt = common::runtime();
    let mut bus = server(&rt);
    let mut c = Client::opened(&bus);
    c.send("< statistics 1000 >");
    assert!(c.next().starts_with("< error command not supported"));
    c.send("< bcmmode >");
    assert_eq!(c.next(), "< error command not allowed now >");
    // Silent, as the daemon: the next reply is the echo's.
    c.send("< subscribe 0 0 130 >< subscribe 0 0 131 >< subscribe 0 x 132 >< echo >");
    assert_eq!(c.next(), "< echo >");
    wait_for(
        || bus.stats.clients_now.load(Ordering::Relaxed) == 1,
        "the client",
    );
    // `statistics`, the early `bcmmode` and the malformed subscribe.
    assert_eq!(bus.stats.protocol_errors.load(Ordering::Relaxed), 3);
    // Two ids subscribed; 0x100 and 0x132 (the malformed subscribe) are not.
    for (id, t) in [(0x100, 1), (0x130, 2), (0x132, 3), (0x131, 4)] {
        bus.send(&Frame::new(id, false, &[0x1A, 0, 3, 0x44], t))
            .unwrap();
    }
    assert_eq!(c.next(), "< frame 130 0.000002 1A 00 03 44  >");
    assert_eq!(c.next(), "< frame 131 0.000004 1A 00 03 44  >");
    c.send("< unsubscribe 130 >< unsubscribe 130 >< echo >");
    assert_eq!(c.next(), "< echo >");
    bus.send(&Frame::new(0x130, false, &[], 5)).unwrap();
    bus.send(&Frame::new(0x131, false, &[], 6)).unwrap();
    assert_eq!(c.next(), "< frame 131 0.000006  >");
    // Raw mode: every id, contiguous hex; back to BCM: no subscription left.
    c.send("< rawmode >");
    assert_eq!(c.next(), "< ok >");
    bus.send(&Frame::new(0x100, false, &[0xAB, 0xCD], 7))
        .unwrap();
    assert_eq!(c.next(), "< frame 100 0.000007 ABCD >");
    c.send("< bcmmode >");
    assert_eq!(c.next(), "< ok >");
    c.send("< subscribe 0 0 100 >< echo >");
    assert_eq!(c.next(), "< echo >");
    bus.send(&Frame::new(0x131, false, &[1], 8)).unwrap();
    bus.send(&Frame::new(0x100, false, &[2], 9)).unwrap();
    // 0x131 was subscribed before raw mode: it would have come first.
    assert_eq!(c.next(), "< frame 100 0.000009 02  >");
}

/// `send` in BCM mode reaches the bus, as the daemon's does (BCM-mode senders such as Kayak
/// use it), with no reply.
#[test]
fn bcm_mode_sends_frames_like_raw_mode() {
    let rt = common::runtime();
    let mut bus = server(&rt);
    let mut c = Client::opened(&bus);
    c.send("< send 200 2 11 22 >< echo >");
    assert_eq!(c.next(), "< echo >");
    let mut got = None;
    wait_for(
        || {
            got = bus.recv().unwrap();
            got.is_some()
        },
        "the frame at the plant",
    );
    let f = got.unwrap();
    assert_eq!((f.id, f.payload()), (0x200, &[0x11, 0x22][..]));
}

/// A subscription's interval throttles its id: the first frame goes out at once, the
/// following ones within the interval are held back and only the latest is sent when it
/// ends (the kernel BCM's `ival2`); the replaced ones are counted.
#[test]
fn a_bcm_subscription_interval_sends_the_latest_frame_once_per_interval() {
    let rt = common::runtime();
    let mut bus = server(&rt);
    let mut c = Client::opened(&bus);
    // 1 s: far longer than the five sends below take, even on a stalled host.
    c.send("< subscribe 1 0 130 >< subscribe 0 0 131 >< echo >");
    assert_eq!(c.next(), "< echo >");
    wait_for(
        || bus.stats.clients_now.load(Ordering::Relaxed) == 1,
        "the client",
    );
    for t in 1..=5 {
        bus.send(&Frame::new(0x130, false, &[t as u8], t)).unwrap();
    }
    bus.send(&Frame::new(0x131, false, &[9], 6)).unwrap();
    assert_eq!(c.next(), "< frame 130 0.000001 01  >");
    // Unthrottled 0x131 is not held behind 0x130's interval.
    assert_eq!(c.next(), "< frame 131 0.000006 09  >");
    assert_eq!(c.next(), "< frame 130 0.000005 05  >");
    assert_eq!(bus.stats.bcm_throttled.load(Ordering::Relaxed), 3);
}

/// The handshake guard ends at `open`: a BCM client that has not subscribed yet, or removed
/// its last subscription, stays connected past the timeout (the daemon keeps it); a
/// connection that never opens the bus is still closed.
#[test]
fn an_idle_bcm_client_is_kept_and_a_connection_that_never_opens_is_closed() {
    let rt = common::runtime();
    let cfg = ServerConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        handshake_timeout: Duration::from_millis(100),
        ..Default::default()
    };
    let bus = socketcand::start(rt.handle(), cfg).unwrap();
    let mut idle = Client::opened(&bus);
    idle.send("< subscribe 0 0 130 >< unsubscribe 130 >");
    let mut never = Client::connect(&bus);
    assert_eq!(never.next(), "< hi >");
    wait_for(
        || bus.stats.handshake_timeouts.load(Ordering::Relaxed) == 1,
        "the connection that never opened to be closed",
    );
    // Three timeouts later the opened client is still served.
    std::thread::sleep(Duration::from_millis(300)); // the time that must pass, not a sync
    idle.send("< echo >");
    assert_eq!(idle.next(), "< echo >");
    assert_eq!(bus.stats.handshake_timeouts.load(Ordering::Relaxed), 1);
}

/// One `read` of at most 256 bytes, as python-can's socketcand interface reads each handshake
/// reply.
fn read_once(s: &mut TcpStream) -> String {
    let mut buf = [0u8; 256];
    let n = s.read(&mut buf).expect("server answers");
    String::from_utf8_lossy(&buf[..n]).into_owned()
}

#[test]
fn the_rawmode_ok_is_read_alone_while_frames_flow_and_the_frames_held_back_are_not_lost() {
    // python-can reads the `< ok >` of rawmode with one recv of 256 bytes and fails if plant
    // frames follow it in that read. The client here reads 20 ms late, as a descheduled one
    // does, while the plant sends a frame every millisecond: without the server's hold its
    // read would always hold frames. An attempt whose reader (or plant) the host stalled past
    // the hold says nothing and is made again.
    let rt = common::runtime();
    let mut bus = server(&rt);
    let addr = bus.local_addr();
    let hold = socketcand::server::RAW_START_HOLD;
    let epoch = Instant::now();
    let us = move || epoch.elapsed().as_micros() as u64;
    for attempt in 1..=5 {
        let client = std::thread::spawn(move || {
            let mut s = TcpStream::connect(addr).unwrap();
            s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
            assert_eq!(read_once(&mut s), "< hi >");
            s.write_all(b"< open hoist0 >").unwrap();
            assert_eq!(read_once(&mut s), "< ok >");
            let t_raw = us();
            s.write_all(b"< rawmode >").unwrap();
            std::thread::sleep(Duration::from_millis(20)); // the late reader, not a wait
            let first = read_once(&mut s);
            let t_read = us();
            // Then 50 frames: (sequence number, when the plant sent it, us).
            let mut c = Client {
                s,
                pending: Vec::new(),
            };
            let frames: Vec<(u32, u32)> = (0..50)
                .map(|_| {
                    let m = c.next();
                    let hex = m
                        .trim_end_matches(" >")
                        .rsplit(' ')
                        .next()
                        .unwrap()
                        .to_string();
                    let b: Vec<u8> = (0..8)
                        .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
                        .collect();
                    (
                        u32::from_le_bytes(b[0..4].try_into().unwrap()),
                        u32::from_le_bytes(b[4..8].try_into().unwrap()),
                    )
                })
                .collect();
            (t_raw, t_read, first, frames)
        });
        // The plant: a frame every millisecond (pacing it, not waiting for anything).
        let mut sent = Vec::new();
        let mut seq = 0u32;
        while !client.is_finished() {
            let t = us() as u32;
            let mut p = [0u8; 8];
            p[..4].copy_from_slice(&seq.to_le_bytes());
            p[4..].copy_from_slice(&t.to_le_bytes());
            bus.send(&Frame::new(0x101, false, &p, 0)).unwrap();
            sent.push(t as u64);
            seq += 1;
            std::thread::sleep(Duration::from_millis(1));
        }
        let (t_raw, t_read, first, frames) = client.join().unwrap();
        let hold_end = t_raw + hold.as_micros() as u64;
        let sent_in_hold = sent.iter().any(|&t| t > t_read && t + 5_000 < hold_end);
        if t_read + 5_000 >= hold_end || !sent_in_hold {
            eprintln!(
                "attempt {attempt}: read {} us after rawmode, plant frames in the hold: {sent_in_hold} (host stalls): nothing checked",
                t_read - t_raw
            );
            continue;
        }
        assert_eq!(first, "< ok >", "the rawmode reply alone in its read");
        for w in frames.windows(2) {
            assert_eq!(
                w[1].0,
                w[0].0 + 1,
                "no frame lost after the hold: {frames:?}"
            );
        }
        assert!(
            (frames[0].1 as u64) < hold_end,
            "the frames sent during the hold were queued, not dropped: the first came from {} us, the hold ended at {hold_end} us",
            frames[0].1
        );
        return;
    }
    eprintln!("NOT CHECKED: the host stalled every attempt past the hold");
}
