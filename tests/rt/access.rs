//! Nobody drives the hoist uninvited: loopback unless `--allow-remote`, an allow-list, one
//! commanding client (the first, or the one named), the plant's own ids never forwarded from
//! a client, and the command source handed over only after its silence tripped the watchdog.

use crate::common;

use common::{command_frame, config, repo};
use hoistsim::can::command::Reject;
use hoistsim::can::socketcand::{self, ServerConfig, SocketcandBus};
use hoistsim::model::settings::{LoopSettings, Transport};
use hoistsim::rt::hooks::NoHooks;
use hoistsim::rt::log::LoopEventKind;
use hoistsim::rt::stats::{stats_channel, Counters};
use hoistsim::rt::HilLoop;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::Command;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

fn server(rt: &tokio::runtime::Runtime, f: impl FnOnce(&mut ServerConfig)) -> SocketcandBus {
    let mut cfg = ServerConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        reserved_ids: vec![0x100, 0x101, 0x110, 0x111, 0x120, 0x130, 0x131],
        ..Default::default()
    };
    f(&mut cfg);
    socketcand::start(rt.handle(), cfg).unwrap()
}

/// A TCP connection from the local address `from` (another loopback address is another peer).
fn connect_from(from: [u8; 4], to: SocketAddr) -> TcpStream {
    use std::os::fd::FromRawFd;
    let SocketAddr::V4(a) = to else {
        panic!("ipv4")
    };
    let sin = |ip: u32, port: u16| libc::sockaddr_in {
        sin_family: libc::AF_INET as libc::sa_family_t,
        sin_port: port.to_be(),
        sin_addr: libc::in_addr { s_addr: ip.to_be() },
        sin_zero: [0; 8],
    };
    // SAFETY: plain socket calls on a fresh fd, handed to TcpStream.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_STREAM, 0);
        assert!(fd >= 0);
        let local = sin(u32::from_be_bytes(from), 0);
        let len = std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t;
        assert_eq!(
            libc::bind(fd, &local as *const _ as *const libc::sockaddr, len),
            0
        );
        let remote = sin(u32::from(*a.ip()), a.port());
        assert_eq!(
            libc::connect(fd, &remote as *const _ as *const libc::sockaddr, len),
            0
        );
        TcpStream::from_raw_fd(fd)
    }
}

/// Handshake; returns the stream and what the server said first.
fn handshake(mut s: TcpStream) -> Result<TcpStream, String> {
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut b = [0u8; 64];
    let n = s.read(&mut b).unwrap();
    let hi = String::from_utf8_lossy(&b[..n]).to_string();
    if hi != "< hi >" {
        return Err(hi);
    }
    for m in ["< open hoist0 >", "< rawmode >"] {
        s.write_all(m.as_bytes()).unwrap();
        let n = s.read(&mut b).unwrap();
        assert_eq!(&b[..n], b"< ok >");
    }
    Ok(s)
}

fn send_command(s: &mut TcpStream, torque: i32, alive: u8) {
    let f = command_frame(torque, true, true, alive);
    let bytes: Vec<String> = f.payload().iter().map(|b| format!("{b:02X}")).collect();
    let line = format!("< send {:03X} {} {} >", f.id, f.len, bytes.join(" "));
    s.write_all(line.as_bytes()).unwrap();
}

fn wait_rx(bus: &SocketcandBus, slot: usize, n: u64) {
    common::wait_for("frames at the server", Duration::from_secs(10), || {
        bus.stats.clients[slot].rx.load(Ordering::Relaxed) >= n
    });
}

fn a_loop(bus: SocketcandBus, fixed: Option<u16>) -> HilLoop<SocketcandBus, NoHooks> {
    let cfg = config("rehearsal-shaft.toml");
    let (pipe, _sink) = stats_channel();
    let settings = LoopSettings::of(&cfg, Transport::SocketCan, false)
        .publishing_every(1)
        .with_fixed_source(fixed);
    HilLoop::new(
        hoistsim::model::build(&cfg),
        settings,
        bus,
        NoHooks,
        Arc::new(Counters::default()),
        pipe,
        None,
    )
}

/// A default server with two clients connected (A first) and a loop over it.
fn two_clients_on_a_loop(
    rt: &tokio::runtime::Runtime,
) -> (TcpStream, TcpStream, HilLoop<SocketcandBus, NoHooks>) {
    let bus = server(rt, |_| {});
    let addr = bus.local_addr();
    let a = handshake(TcpStream::connect(addr).unwrap()).unwrap();
    let b = handshake(TcpStream::connect(addr).unwrap()).unwrap();
    (a, b, a_loop(bus, None))
}

#[test]
fn a_non_loopback_address_needs_allow_remote_and_then_says_so_loudly() {
    for bind in ["socketcand:0.0.0.0:0", "socketcand:[::]:0"] {
        let out = Command::new(env!("CARGO_BIN_EXE_hoistsim"))
            .arg("run")
            .arg(repo("config/rehearsal-shaft.toml"))
            .args(["--bus", bind, "--duration-s", "0.1", "--no-inject"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bind}: {err}");
        assert!(err.contains("--allow-remote"), "{err}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_hoistsim"))
        .arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args([
            "--bus",
            "socketcand:0.0.0.0:0",
            "--allow-remote",
            "--duration-s",
            "0.1",
            "--no-inject",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // 0, or 4 if the host stalled these 100 real-time ticks (timing, not the listener).
    assert!(matches!(out.status.code(), Some(0) | Some(4)), "{err}");
    assert!(
        err.contains("SOCKETCAND IS LISTENING BEYOND THIS HOST"),
        "{err}"
    );
}

#[test]
fn the_allow_list_refuses_other_peers() {
    let rt = common::runtime();
    let bus = server(&rt, |c| c.allow = Some(vec!["127.0.0.2".parse().unwrap()]));
    let addr = bus.local_addr();
    let refused = handshake(connect_from([127, 0, 0, 1], addr)).unwrap_err();
    assert_eq!(refused, "< error not allowed >");
    assert!(handshake(connect_from([127, 0, 0, 2], addr)).is_ok());
    assert_eq!(bus.stats.not_allowed.load(Ordering::Relaxed), 1);
}

#[test]
fn only_the_first_commanding_client_commands_and_others_are_counted() {
    let rt = common::runtime();
    let (mut a, mut b, mut lp) = two_clients_on_a_loop(&rt);
    for k in 0..20u8 {
        send_command(&mut a, 400_000, k);
        send_command(&mut b, -900_000, k);
        wait_rx(lp.bus(), 0, k as u64 + 1);
        wait_rx(lp.bus(), 1, k as u64 + 1);
        common::vtick(&mut lp);
        assert_eq!(
            lp.latch_state().torque_nm,
            400_000.0,
            "only A's torque, tick {k}"
        );
    }
    let c = lp.counters();
    assert_eq!(Counters::get(&c.client_commands[1]), 20);
    assert_eq!(Counters::get(&c.client_rejected[2]), 20);
    assert_eq!(lp.rejections().get(Reject::NotCommandSource), 20);
    assert_eq!(Counters::get(&c.command_source), 1);
}

#[test]
fn the_source_changes_only_after_its_silence_tripped_the_watchdog() {
    let rt = common::runtime();
    let (mut a, mut b, mut lp) = two_clients_on_a_loop(&rt);
    send_command(&mut a, 400_000, 0);
    wait_rx(lp.bus(), 0, 1);
    common::vtick(&mut lp);
    // A falls silent; B is refused until the watchdog (5 ms) has tripped.
    send_command(&mut b, 100_000, 0);
    wait_rx(lp.bus(), 1, 1);
    common::vtick(&mut lp);
    assert_eq!(lp.rejections().get(Reject::NotCommandSource), 1);
    for _ in 0..5 {
        common::vtick(&mut lp);
    }
    assert!(lp.latch_state().watchdog_fault);
    send_command(&mut b, 100_000, 1);
    wait_rx(lp.bus(), 1, 2);
    common::vtick(&mut lp);
    assert_eq!(lp.latch_state().torque_nm, 100_000.0, "B commands now");
    let changes: Vec<_> = lp
        .log()
        .iter()
        .filter_map(|e| match e.kind {
            LoopEventKind::CommandSource {
                client, previous, ..
            } => Some((client.number, previous.map(|p| p.number))),
            _ => None,
        })
        .collect();
    assert_eq!(
        changes,
        vec![(1, None), (2, Some(1))],
        "both changes are in the log"
    );
}

/// The loop's audit of command authority: (event name, detail).
fn audit(lp: &HilLoop<SocketcandBus, NoHooks>) -> Vec<(String, String)> {
    lp.log()
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                LoopEventKind::CommandSource { .. } | LoopEventKind::CommanderLost { .. }
            )
        })
        .map(|e| (e.kind.name().to_string(), e.kind.detail()))
        .collect()
}

#[test]
fn a_new_connection_in_the_commanders_slot_is_a_new_client_and_must_claim() {
    use hoistsim::rt::latch::Mode;
    let rt = common::runtime();
    let bus = server(&rt, |_| {});
    let addr = bus.local_addr();
    let mut a = handshake(TcpStream::connect(addr).unwrap()).unwrap();
    let mut lp = a_loop(bus, None);
    for k in 0..3u8 {
        send_command(&mut a, 400_000, k);
        wait_rx(lp.bus(), 0, k as u64 + 1);
        common::vtick(&mut lp);
    }
    assert_eq!(lp.mode(), Mode::Running);
    let first = lp.bus().clients()[0].conn;
    // The commander's connection goes away: the watchdog takes over at once, as for silence.
    drop(a);
    common::wait_for(
        "the disconnect at the server",
        Duration::from_secs(10),
        || lp.bus().stats.clients_now.load(Ordering::Relaxed) == 0,
    );
    common::vtick(&mut lp);
    assert_eq!(lp.mode(), Mode::SafeState);
    assert!(lp.latch_state().watchdog_fault);
    // A new connection gets slot 1 again ("client 1"), but it is another client: its
    // commands are not obeyed at once; it takes authority in the safe state and must make
    // the enable edge like anyone.
    let mut b = handshake(TcpStream::connect(addr).unwrap()).unwrap();
    common::wait_for("client 1 again", Duration::from_secs(10), || {
        lp.bus()
            .clients()
            .iter()
            .any(|c| c.connected && c.slot == 0)
    });
    let second = lp
        .bus()
        .clients()
        .iter()
        .find(|c| c.connected)
        .unwrap()
        .conn;
    assert_ne!(first, second, "a connection serial is never reused");
    send_command(&mut b, -900_000, 0);
    wait_rx(lp.bus(), 0, 4);
    common::vtick(&mut lp);
    assert_eq!(lp.mode(), Mode::SafeState, "not obeyed at once");
    assert_eq!(
        lp.plant().out.hoist.drive_demand_nm,
        0.0,
        "no torque from the newcomer while safe"
    );
    let log = audit(&lp);
    assert_eq!(log.len(), 3, "{log:?}");
    assert_eq!(
        log[0].1,
        format!("client 1 (connection #{first}) commands: first valid command")
    );
    assert_eq!(
        log[1].1,
        format!("client 1 (connection #{first}) no longer commands: its connection closed")
    );
    assert!(
        log[2].1.starts_with(&format!(
            "client 1 (connection #{second}) commands: first valid command after"
        )) && log[2]
            .1
            .ends_with(&format!("before: client 1 (connection #{first})")),
        "{log:?}"
    );
}

#[test]
fn idle_connections_cannot_lock_the_controller_out_nor_push_the_commander_off() {
    use hoistsim::rt::latch::Mode;
    let rt = common::runtime();
    let bus = server(&rt, |_| {});
    let addr = bus.local_addr();
    // Every slot taken by a connection that completes the handshake and then does nothing.
    let mut idle: Vec<TcpStream> = (0..socketcand::server::MAX_CLIENTS)
        .map(|_| handshake(TcpStream::connect(addr).unwrap()).unwrap())
        .collect();
    let mut lp = a_loop(bus, None);
    // The controller arrives: the connection idle longest makes room for it (after
    // `EVICT_IDLE`; until then it is told to retry, as a controller does).
    let mut ctrl = None;
    common::wait_for("the controller let in", Duration::from_secs(30), || {
        ctrl = handshake(TcpStream::connect(addr).unwrap()).ok();
        ctrl.is_some()
    });
    let mut ctrl = ctrl.unwrap();
    assert!(lp.bus().stats.evicted.load(Ordering::Relaxed) >= 1);
    let slot = lp
        .bus()
        .clients()
        .iter()
        .filter(|c| c.connected)
        .max_by_key(|c| c.conn)
        .unwrap()
        .slot;
    let mut k = 0u8;
    let command = |lp: &mut HilLoop<SocketcandBus, NoHooks>, ctrl: &mut TcpStream, k: &mut u8| {
        let before = lp.bus().stats.clients[slot].rx.load(Ordering::Relaxed);
        send_command(ctrl, 400_000, *k);
        wait_rx(lp.bus(), slot, before + 1);
        common::vtick(lp);
        *k = k.wrapping_add(1);
    };
    command(&mut lp, &mut ctrl, &mut k);
    assert_eq!(lp.mode(), Mode::Running);
    // Another wave of idle connections: they evict each other, never the commander.
    let evicted_before = lp.bus().stats.evicted.load(Ordering::Relaxed);
    for _ in 0..8 {
        command(&mut lp, &mut ctrl, &mut k);
        if let Ok(s) = handshake(TcpStream::connect(addr).unwrap()) {
            idle.push(s);
        }
    }
    common::wait_for("idle connections evicted", Duration::from_secs(30), || {
        command(&mut lp, &mut ctrl, &mut k);
        if let Ok(s) = handshake(TcpStream::connect(addr).unwrap()) {
            idle.push(s);
        }
        lp.bus().stats.evicted.load(Ordering::Relaxed) > evicted_before + 2
    });
    command(&mut lp, &mut ctrl, &mut k);
    assert_eq!(lp.mode(), Mode::Running, "the commander kept control");
    assert!(!lp.latch_state().watchdog_fault);
    assert_eq!(
        audit(&lp).len(),
        1,
        "one commander all along: {:?}",
        audit(&lp)
    );
}

#[test]
fn a_named_command_client_is_the_only_one_whoever_comes_first() {
    let rt = common::runtime();
    let bus = server(&rt, |c| c.commander = Some("127.0.0.2:0".parse().unwrap()));
    let addr = bus.local_addr();
    let mut other = handshake(connect_from([127, 0, 0, 1], addr)).unwrap();
    let mut named = handshake(connect_from([127, 0, 0, 2], addr)).unwrap();
    let mut lp = a_loop(bus, Some(1));
    send_command(&mut other, -900_000, 0);
    wait_rx(lp.bus(), 1, 1);
    common::vtick(&mut lp);
    assert!(
        !lp.latch_state().armed,
        "the first client is not the named one"
    );
    send_command(&mut named, 400_000, 0);
    wait_rx(lp.bus(), 0, 1);
    common::vtick(&mut lp);
    assert_eq!(lp.latch_state().torque_nm, 400_000.0);
    assert_eq!(lp.rejections().get(Reject::NotCommandSource), 1);
}

#[test]
fn a_clients_fake_plant_frame_never_reaches_the_other_clients() {
    let rt = common::runtime();
    let mut bus = server(&rt, |_| {});
    let addr = bus.local_addr();
    let mut liar = handshake(TcpStream::connect(addr).unwrap()).unwrap();
    let mut victim = handshake(TcpStream::connect(addr).unwrap()).unwrap();
    // A fake PlantStatus (SafeState, all clear), then an ordinary frame as a marker.
    liar.write_all(b"< send 130 8 03 00 00 00 00 00 00 00 >< send 7FF 1 AA >")
        .unwrap();
    let mut got = String::new();
    let mut b = [0u8; 256];
    while !got.contains("frame 7FF") {
        let n = victim.read(&mut b).unwrap();
        assert!(n > 0);
        got.push_str(&String::from_utf8_lossy(&b[..n]));
    }
    assert!(
        !got.contains("frame 130"),
        "the fake status was forwarded: {got}"
    );
    assert_eq!(bus.stats.reserved_id_frames.load(Ordering::Relaxed), 1);
    // The plant still sees it (and rejects it as not a command).
    let mut at_plant = None;
    common::wait_for("the frame at the plant", Duration::from_secs(5), || {
        at_plant = hoistsim::can::Bus::recv(&mut bus).unwrap();
        at_plant.is_some()
    });
    assert_eq!(at_plant.unwrap().id, 0x130);
}
