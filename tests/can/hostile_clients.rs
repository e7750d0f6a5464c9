//! Hostile socketcand clients against a running real-time plant: churn, a half line that
//! stalls, a flood, 1 MB of garbage, a client that never reads. The plant keeps ticking, a
//! well-behaved client keeps receiving every status frame in order, and the recording loses
//! nothing. (Timing is reported by the loop's statistics, not asserted here.)

use crate::common;

use common::{config, repo};
use hoistsim::can::any::AnyBus;
use hoistsim::can::dbc::PlantStatus;
use hoistsim::can::socketcand::{self, ServerConfig};
use hoistsim::model::settings::{LoopSettings, Transport};
use hoistsim::rt::clock::MonotonicClock;
use hoistsim::rt::hooks::NoHooks;
use hoistsim::rt::pacer::PacerConfig;
use hoistsim::rt::realtime::run_realtime;
use hoistsim::rt::stats::{stats_channel, Counters};
use hoistsim::rt::stop::StopWhen;
use hoistsim::rt::HilLoop;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

fn handshake(addr: std::net::SocketAddr) -> TcpStream {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut b = [0u8; 64];
    for msg in [None, Some("< open hoist0 >"), Some("< rawmode >")] {
        if let Some(m) = msg {
            s.write_all(m.as_bytes()).unwrap();
        }
        let n = s.read(&mut b).unwrap();
        assert!(n > 0);
    }
    s
}

/// A handshaken client whose 4 KB receive buffer was set before connecting.
fn deaf_client(addr: std::net::SocketAddr) -> TcpStream {
    use std::os::fd::FromRawFd;
    let std::net::SocketAddr::V4(a) = addr else {
        panic!("ipv4 only")
    };
    // SAFETY: plain socket calls on a fresh fd, ownership handed to TcpStream.
    let s = unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_STREAM, 0);
        assert!(fd >= 0);
        let v: libc::c_int = 4096;
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            &v as *const _ as *const libc::c_void,
            4,
        );
        let sa = libc::sockaddr_in {
            sin_family: libc::AF_INET as libc::sa_family_t,
            sin_port: a.port().to_be(),
            sin_addr: libc::in_addr {
                s_addr: u32::from(*a.ip()).to_be(),
            },
            sin_zero: [0; 8],
        };
        assert_eq!(
            libc::connect(
                fd,
                &sa as *const _ as *const libc::sockaddr,
                std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t
            ),
            0
        );
        TcpStream::from_raw_fd(fd)
    };
    let mut s = s;
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut b = [0u8; 64];
    for msg in [None, Some("< open hoist0 >"), Some("< rawmode >")] {
        if let Some(m) = msg {
            s.write_all(m.as_bytes()).unwrap();
        }
        assert!(s.read(&mut b).unwrap() > 0);
    }
    s
}

#[test]
fn the_plant_and_good_clients_survive_hostile_clients() {
    let _ = tracing_subscriber::fmt()
        .with_test_writer()
        .with_ansi(false)
        .with_env_filter("info")
        .try_init();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let cfg_srv = ServerConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        ..Default::default()
    };
    let bus = socketcand::start(rt.handle(), cfg_srv).unwrap();
    let addr = bus.local_addr();
    let stats = bus.stats.clone();
    let cfg = config("paper-case1.toml");
    let counters = Arc::new(Counters::default());
    let dir = tempfile::tempdir().unwrap();
    let e0 = hoistsim::plant::Data::new(&hoistsim::model::build(&cfg)).initial_mechanical_j;
    let text = std::fs::read_to_string(repo("config/paper-case1.toml")).unwrap();
    let _ = (text, e0);
    let (rec, rec_h) = common::recorder(dir.path(), &cfg, &counters);
    let (pipe, _sink) = stats_channel();
    let settings = LoopSettings::of(&cfg, Transport::Socketcand, true);
    let mut lp = HilLoop::new(
        hoistsim::model::build(&cfg),
        settings,
        AnyBus::Server(bus),
        NoHooks,
        counters.clone(),
        pipe,
        Some(rec),
    );
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let pacing = PacerConfig::of(&settings);
    let plant = std::thread::spawn(move || {
        run_realtime(
            &mut lp,
            &MonotonicClock,
            pacing,
            100_000,
            &stop2,
            StopWhen::default(),
        );
        lp.finish();
        lp.ticks()
    });

    // The good client: collects every status frame's tick counter.
    let mut good = handshake(addr);
    let good_ticks = std::thread::spawn(move || {
        let mut ticks = Vec::new();
        let mut buf = Vec::new();
        let mut chunk = [0u8; 65536];
        while ticks.len() < 6000 {
            let n = good.read(&mut chunk).expect("good client keeps receiving");
            assert!(n > 0, "server closed the good client");
            buf.extend_from_slice(&chunk[..n]);
            let mut start = 0;
            while let Some(rel) = buf[start..].iter().position(|b| *b == b'>') {
                let end = start + rel;
                let msg = String::from_utf8_lossy(&buf[start..=end]).to_string();
                start = end + 1;
                if let Some(f) = hoistsim::can::socketcand::client::parse_frame(
                    msg.trim()
                        .trim_start_matches('<')
                        .trim_end_matches('>')
                        .trim(),
                ) {
                    if f.id == PlantStatus::ID {
                        ticks.push(PlantStatus::decode(f.payload()).unwrap().tick_counter);
                    }
                }
            }
            buf.drain(..start);
        }
        ticks
    });

    // 1. churn: 50 clients connecting and disconnecting, 4 rounds
    for _ in 0..4 {
        let v: Vec<TcpStream> = (0..50).map(|_| handshake(addr)).collect();
        drop(v);
    }
    // 2. a partial line, then a stall (kept open)
    let mut stall = handshake(addr);
    stall.write_all(b"< send 200 8 1 2 3").unwrap();
    // 3. 1 MB of garbage
    let mut junk = handshake(addr);
    junk.write_all(&vec![b'#'; 1 << 20]).unwrap();
    // 4. a flood of valid-looking frames, far faster than the plant ticks
    let mut flood = handshake(addr);
    let line = b"< send 7FF 8 0 0 0 0 0 0 0 0 >";
    let mut burst = Vec::with_capacity(line.len() * 20_000);
    for _ in 0..20_000 {
        burst.extend_from_slice(line);
    }
    flood.write_all(&burst).unwrap();
    // 5. a client that never reads: it must be dropped, not slow anyone down. Its receive
    // buffer is fixed small before connecting (autotuning would let it hide ~800k frames in
    // up to tcp_rmem's 32 MB first, delaying, not preventing, the drop).
    let _deaf = deaf_client(addr);
    common::wait_for(
        "the deaf client to be dropped",
        Duration::from_secs(60),
        || stats.slow_clients_dropped.load(Ordering::Relaxed) > 0,
    );

    let ticks = good_ticks.join().unwrap();
    stop.store(true, Ordering::Relaxed);
    let final_tick = plant.join().unwrap();
    drop((stall, junk, flood));
    rec_h.join().unwrap().unwrap();

    // the good client saw every tick, in order, no gaps
    for w in ticks.windows(2) {
        assert_eq!(
            w[1],
            w[0].wrapping_add(1),
            "gap in the good client's status stream"
        );
    }
    assert_eq!(
        Counters::get(&counters.record_dropped),
        0,
        "nothing lost from the recording"
    );
    assert!(stats.clients_total.load(Ordering::Relaxed) >= 205);
    assert!(stats.protocol_errors.load(Ordering::Relaxed) > 0);
    assert!(
        Counters::get(&counters.rejected) > 0,
        "the flood reached the plant and was rejected, not applied"
    );
    // the recording has every tick's status frame the plant sent
    let log = std::fs::read_to_string(dir.path().join(hoistsim::record::FRAMES)).unwrap();
    let status_frames = log.lines().filter(|l| l.contains(" 130#")).count() as u64;
    assert_eq!(
        status_frames, final_tick,
        "one recorded status frame per tick"
    );
    eprintln!(
        "ticks {final_tick}, overruns {}, missed {}, plant-queue drops {}, lagged-client frames {}, flood drops {}",
        Counters::get(&counters.overruns),
        Counters::get(&counters.missed_cycles),
        stats.to_plant_dropped.load(Ordering::Relaxed),
        stats.to_clients_dropped.load(Ordering::Relaxed),
        stats.flood_dropped.load(Ordering::Relaxed)
    );
}
