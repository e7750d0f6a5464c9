//! A socketcand-compatible TCP server built into hoistsim, so stock python-can
//! (`interface="socketcand"`), `cantools monitor` and SavvyCAN connect without kernel CAN.
//!
//! Threads: the plant side holds a [`SocketcandBus`]; a forwarder thread moves plant frames
//! into a tokio broadcast; one task per client does the handshake (`< hi >`, `< open BUS >`/
//! `< ok >`, `< rawmode >`/`< ok >`, each reply its own write) and then streams frames.
//!
//! A raw-mode client's plant frames start [`RAW_START_HOLD`] after the `< ok >` of rawmode,
//! queued meanwhile, none lost: stock python-can (4.6) reads that `< ok >` with one `recv` and
//! gives up if frames already follow it in the same read (SavvyCAN had the same fault against
//! the daemon itself, fixed in its parser), which a client descheduled for a few
//! milliseconds on a busy bus always met.
//!
//! Fairness and bounds, so that no client can crowd out another or the plant:
//! * each client has its own bounded ring into the plant (wait-free, [`rtrb`]); the plant reads
//!   the rings round-robin with a per-client quota per tick ([`ServerConfig::read_quota`]); a
//!   frame that finds its client's ring full is dropped and counted for that client;
//! * a client's input is read at most at [`ServerConfig::ingress_bytes_per_s`] (token bucket;
//!   about 13 000 `send` messages a second): beyond it the server stops reading that socket
//!   for a while, so TCP flow control slows the sender instead of the server burning a core
//!   parsing a flood (counted: `throttled`);
//! * a client's frames reach the other clients at most at [`ServerConfig::forward_fps`], about
//!   the spare capacity of a 500 kbit/s bus (counted: `forward_dropped`);
//! * at most [`ServerConfig::max_clients`] connections; one more evicts the connection that
//!   has sent nothing longest (at least [`EVICT_IDLE`]), never the plant's commander nor the
//!   slot kept for a pinned commander, so idle connections cannot lock a controller out;
//!   with every connection busy it is told so and closed; a connection that has not finished
//!   the handshake (`open`) in [`ServerConfig::handshake_timeout`] is closed; plant frames go
//!   only to clients in raw mode and to BCM subscriptions (throttled to their interval); at the file-descriptor limit the accept loop backs off (100 ms) and
//!   logs, instead of spinning;
//! * every connection gets a serial that is never given again: frames carry it, so the plant
//!   knows a new connection in a freed slot for what it is, a new client
//!   ([`crate::rt::source`]);
//! * a client that stops reading is dropped (counted), never waited for.

use super::proto::{format_frame, format_frame_bcm, parse_command, Command, ProtoError, Splitter};
use crate::can::bus::{queue_send, Bus, BusError};
use crate::can::frame::{monotonic_ns, Frame};
use serde::Serialize;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::broadcast;

/// How long a client's plant frames are held back after the `< ok >` of rawmode (the module's
/// text): queued in its subscription, never dropped; sent early if the queue reaches half its
/// capacity ([`ServerConfig::client_buffer`]), so a fast bus never overflows a new client.
pub const RAW_START_HOLD: Duration = Duration::from_millis(100);

/// How often a hold checks its queue.
const RAW_HOLD_POLL: Duration = Duration::from_millis(2);

/// Most clients a server can ever hold (the slot table's size; one bit each in a mask).
pub const MAX_CLIENTS: usize = 64;

/// Error replies a client gets per second at most (the rest of its errors are only counted).
pub(crate) const ERROR_REPLIES_PER_S: f64 = 10.0;

/// A client whose socket accepts no data for this long is dropped (it stopped reading).
pub(crate) const STALL_TIMEOUT: Duration = Duration::from_secs(2);

/// A connection is evicted for a newcomer only if it has sent nothing for this long.
pub(crate) const EVICT_IDLE: Duration = Duration::from_secs(1);

/// Per-client counters (one per slot; they accumulate over the connections a slot serves).
#[derive(Debug, Default)]
pub struct ClientCounters {
    /// Frames received from the client.
    pub rx: AtomicU64,
    /// Frames sent to the client.
    pub(crate) tx: AtomicU64,
    /// Frames dropped because the client's ring into the plant was full (over its quota).
    pub over_quota: AtomicU64,
    /// Times the server paused reading the client's socket (ingress rate budget spent).
    pub(crate) throttled: AtomicU64,
    /// Frames not forwarded to the other clients (forward rate budget spent, or a plant id).
    pub(crate) forward_dropped: AtomicU64,
    /// Frames with one of the plant's own ids (never forwarded).
    pub(crate) reserved_ids: AtomicU64,
}

/// Server counters (read by the statistics side).
#[derive(Debug)]
pub struct ServerStats {
    /// Clients connected now.
    pub clients_now: AtomicU64,
    /// Clients accepted since start.
    pub clients_total: AtomicU64,
    /// Connections refused at the client limit (every connection busy).
    pub refused: AtomicU64,
    /// Idle connections closed to make room for a new one at the client limit.
    pub evicted: AtomicU64,
    /// Connections refused by the allow-list.
    pub not_allowed: AtomicU64,
    /// Client frames with the plant's own ids (never forwarded).
    pub reserved_id_frames: AtomicU64,
    /// Connections closed because the handshake did not finish in time.
    pub handshake_timeouts: AtomicU64,
    /// `accept` failures (e.g. EMFILE at the file-descriptor limit).
    pub(crate) accept_errors: AtomicU64,
    /// Frames received from clients.
    pub(crate) frames_from_clients: AtomicU64,
    /// Client frames dropped because their client's ring into the plant was full.
    pub to_plant_dropped: AtomicU64,
    /// Frames a slow client missed before it was dropped.
    pub to_clients_dropped: AtomicU64,
    /// Clients disconnected for falling behind.
    pub slow_clients_dropped: AtomicU64,
    /// Malformed or unknown protocol messages.
    pub protocol_errors: AtomicU64,
    /// Client frames not forwarded to the other clients (per-client forward rate limit).
    pub flood_dropped: AtomicU64,
    /// Frames a BCM subscription's interval held back and a later frame of its id replaced
    /// (the client asked for at most one per interval).
    pub bcm_throttled: AtomicU64,
    /// Per slot.
    pub clients: [ClientCounters; MAX_CLIENTS],
}

impl Default for ServerStats {
    fn default() -> Self {
        let z = || AtomicU64::new(0);
        Self {
            clients_now: z(),
            clients_total: z(),
            refused: z(),
            evicted: z(),
            not_allowed: z(),
            reserved_id_frames: z(),
            handshake_timeouts: z(),
            accept_errors: z(),
            frames_from_clients: z(),
            to_plant_dropped: z(),
            to_clients_dropped: z(),
            slow_clients_dropped: z(),
            protocol_errors: z(),
            flood_dropped: z(),
            bcm_throttled: z(),
            clients: std::array::from_fn(|_| ClientCounters::default()),
        }
    }
}

impl ServerStats {
    /// A flat map for reports (`--stats-json`, the exit table).
    pub(crate) fn totals(&self) -> Vec<(&'static str, u64)> {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        vec![
            ("server_clients_now", g(&self.clients_now)),
            ("server_clients_total", g(&self.clients_total)),
            ("server_refused", g(&self.refused)),
            ("server_evicted", g(&self.evicted)),
            ("server_not_allowed", g(&self.not_allowed)),
            (
                "server_plant_id_frames_from_clients",
                g(&self.reserved_id_frames),
            ),
            ("server_handshake_timeouts", g(&self.handshake_timeouts)),
            ("server_accept_errors", g(&self.accept_errors)),
            ("server_frames_from_clients", g(&self.frames_from_clients)),
            ("server_to_plant_dropped", g(&self.to_plant_dropped)),
            ("server_to_clients_dropped", g(&self.to_clients_dropped)),
            ("server_slow_clients_dropped", g(&self.slow_clients_dropped)),
            ("server_protocol_errors", g(&self.protocol_errors)),
            ("server_forward_dropped", g(&self.flood_dropped)),
            ("server_bcm_throttled", g(&self.bcm_throttled)),
        ]
    }
}

/// One connection as the report lists it.
#[derive(Debug, Clone, Serialize)]
pub struct ClientSummary {
    /// Slot (frames from it carry `client = slot + 1`).
    pub slot: usize,
    /// The connection's serial (frames from it carry it as `conn`).
    pub conn: u32,
    /// Peer address.
    pub(crate) peer: String,
    /// Still connected at the time of the report.
    pub connected: bool,
    /// Why it ended ("" while connected).
    pub(crate) ended: String,
    /// Counters of the slot while this connection held it.
    pub(crate) rx: u64,
    /// See `rx`.
    pub(crate) tx: u64,
    /// See `rx`.
    pub(crate) over_quota: u64,
    /// See `rx`.
    pub(crate) throttled: u64,
    /// See `rx`.
    pub(crate) forward_dropped: u64,
}

/// Something to run at the start of each of the server's own threads (e.g. real-time
/// scheduling for the I/O path; the transport does not know what it does).
#[derive(Clone)]
pub struct ThreadSetup(pub Arc<dyn Fn() + Send + Sync>);

impl std::fmt::Debug for ThreadSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ThreadSetup")
    }
}

/// Server settings.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Listen address (127.0.0.1 by default: not exposed beyond the host).
    pub bind: SocketAddr,
    /// Bus name clients must `open`.
    pub channel: String,
    /// Frames buffered towards clients before a lagging client is dropped.
    pub client_buffer: usize,
    /// Frames buffered from the plant to the server.
    pub plant_queue: usize,
    /// Frames buffered from one client to the plant (its ring).
    pub client_queue: usize,
    /// Frames the plant takes from one client per tick (the rest wait in its ring).
    pub read_quota: u32,
    /// Bytes per second read from one client's socket (a 1 kHz controller sends ~40 kB/s).
    pub ingress_bytes_per_s: f64,
    /// Burst of the ingress budget, bytes.
    pub ingress_burst_bytes: f64,
    /// Frames per second of one client forwarded to the other clients.
    pub forward_fps: f64,
    /// Burst of the forward budget, frames.
    pub forward_burst: f64,
    /// Most connections at once (at most [`MAX_CLIENTS`]).
    pub max_clients: usize,
    /// Time a new connection has to reach raw mode.
    pub handshake_timeout: Duration,
    /// Kernel send buffer per client socket, bytes: bounds how much a client that stops
    /// reading can hide in the kernel before the server notices it falling behind.
    pub send_buffer_bytes: usize,
    /// Run at the start of the server's forwarder thread.
    pub thread_setup: Option<ThreadSetup>,
    /// Only these peer addresses may connect (None: any that reaches the bind address).
    pub allow: Option<Vec<std::net::IpAddr>>,
    /// This peer (an address, and a port if non-zero) gets client number 1, which no one
    /// else is ever given: the one commander when the app names it.
    pub commander: Option<SocketAddr>,
    /// Frame ids (standard) that only the plant sends: a client's frame with one of these
    /// reaches the plant (which rejects it) but never the other clients.
    pub reserved_ids: Vec<u32>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 29536)),
            channel: "hoist0".into(),
            client_buffer: 4096,
            plant_queue: 4096,
            client_queue: 1024,
            read_quota: 16,
            ingress_bytes_per_s: 512.0 * 1024.0,
            ingress_burst_bytes: 64.0 * 1024.0,
            forward_fps: 2000.0,
            forward_burst: 200.0,
            max_clients: MAX_CLIENTS,
            handshake_timeout: Duration::from_secs(5),
            send_buffer_bytes: 64 * 1024,
            thread_setup: None,
            allow: None,
            commander: None,
            reserved_ids: Vec::new(),
        }
    }
}

/// State shared by the plant's end and the I/O tasks.
struct Shared {
    stats: Arc<ServerStats>,
    /// Bit per slot held by a connection.
    live: AtomicU64,
    /// The plant thread is waiting in `recv_timeout` (lockstep): wake it after a push.
    waiting: AtomicBool,
    waiter: Mutex<Option<std::thread::Thread>>,
    /// Producers of free slots (`None` while a connection holds it).
    free: Mutex<Vec<Option<rtrb::Producer<Frame>>>>,
    /// Connections that ended, and the peers of the live ones.
    history: Mutex<Vec<ClientSummary>>,
    peers: Mutex<Vec<String>>,
    /// Each slot's counters when its live connection began (a live row counts from there).
    bases: Mutex<Vec<[u64; 5]>>,
    /// Simulation time of the last plant frame, us (timestamps of client frames).
    sim_time_us: AtomicU64,
    /// Per slot: the serial of the connection holding it (0: free).
    conn_of: [AtomicU32; MAX_CLIENTS],
    /// The last serial given.
    next_conn: AtomicU32,
    /// The plant's commander: (slot + 1) << 32 | serial (0: none).
    commander: AtomicU64,
    /// Per slot: when its connection last sent a frame (or connected), ms since `epoch`.
    last_rx_ms: [AtomicU64; MAX_CLIENTS],
    /// Per slot: told to end (evicted for a newer connection).
    evict: [tokio::sync::Notify; MAX_CLIENTS],
    /// When a refusal was last logged, ms since `epoch` (at most one line a second).
    last_refusal_log_ms: AtomicU64,
    epoch: Instant,
}

impl Shared {
    fn now_ms(&self) -> u64 {
        self.epoch.elapsed().as_millis() as u64
    }
    /// The slot of the plant's commander, if any.
    fn commander_slot(&self) -> Option<usize> {
        match self.commander.load(Ordering::Acquire) {
            0 => None,
            v => Some(((v >> 32) as usize).saturating_sub(1)),
        }
    }
    fn wake_plant(&self) {
        if self.waiting.load(Ordering::Acquire) {
            if let Ok(g) = self.waiter.lock() {
                if let Some(t) = g.as_ref() {
                    t.unpark();
                }
            }
        }
    }
}

/// The plant's end of the socketcand server.
pub struct SocketcandBus {
    to_clients: SyncSender<Frame>,
    rings: Vec<rtrb::Consumer<Frame>>,
    taken: [u32; MAX_CLIENTS],
    quota: u32,
    next: usize,
    seen: u64,
    leftover: u64,
    shared: Arc<Shared>,
    addr: SocketAddr,
    /// Counters.
    pub stats: Arc<ServerStats>,
    /// Plant frames dropped because the server queue was full.
    pub(crate) tx_dropped: u64,
}

impl std::fmt::Debug for SocketcandBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SocketcandBus")
            .field("addr", &self.addr)
            .field(
                "clients",
                &self.shared.live.load(Ordering::Relaxed).count_ones(),
            )
            .field("tx_dropped", &self.tx_dropped)
            .finish_non_exhaustive()
    }
}

impl Bus for SocketcandBus {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.shared.sim_time_us.store(frame.t_us, Ordering::Relaxed);
        queue_send(self.to_clients.try_send(*frame), &mut self.tx_dropped)
    }
    fn recv(&mut self) -> Result<Option<Frame>, BusError> {
        self.recv_until(u64::MAX)
    }
    fn recv_until(&mut self, not_after_ns: u64) -> Result<Option<Frame>, BusError> {
        let live = self.shared.live.load(Ordering::Acquire);
        // A slot whose client left may still hold its last frames: drain them too.
        self.leftover |= self.seen & !live;
        self.seen = live;
        let mut scan = live | self.leftover;
        if scan == 0 {
            return Ok(None);
        }
        // Round-robin from the slot after the last one served.
        scan = scan.rotate_right(self.next as u32);
        while scan != 0 {
            let k = scan.trailing_zeros() as usize;
            scan &= scan - 1;
            let i = (k + self.next) % MAX_CLIENTS;
            if self.taken[i] >= self.quota {
                continue;
            }
            let ring = &mut self.rings[i];
            match ring.peek() {
                Ok(f) if f.rx_ns <= not_after_ns => {
                    let f = ring.pop().expect("peeked");
                    self.taken[i] += 1;
                    self.next = (i + 1) % MAX_CLIENTS;
                    return Ok(Some(f));
                }
                Ok(_) => {}
                Err(_) => self.leftover &= !(1u64 << i),
            }
        }
        Ok(None)
    }
    fn begin_read(&mut self) {
        self.taken = [0; MAX_CLIENTS];
    }
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        let end = Instant::now() + timeout;
        {
            let mut w = self.shared.waiter.lock().map_err(|_| BusError::Closed)?;
            if w.is_none() {
                *w = Some(std::thread::current());
            }
        }
        loop {
            self.shared.waiting.store(true, Ordering::Release);
            self.taken = [0; MAX_CLIENTS];
            if let Some(f) = self.recv_until(u64::MAX)? {
                self.shared.waiting.store(false, Ordering::Release);
                return Ok(Some(f));
            }
            let now = Instant::now();
            if now >= end {
                self.shared.waiting.store(false, Ordering::Release);
                return Ok(None);
            }
            // A push after the check above unparks us (a token unpark before the park
            // makes it return at once).
            std::thread::park_timeout((end - now).min(Duration::from_millis(50)));
        }
    }
    fn describe(&self) -> String {
        format!("socketcand:{}", self.addr)
    }
    fn peer_connected(&self, client: u16, conn: u32) -> bool {
        let slot = (client as usize).wrapping_sub(1);
        slot < MAX_CLIENTS && conn != 0 && self.shared.conn_of[slot].load(Ordering::Acquire) == conn
    }
    fn set_commander(&mut self, who: Option<(u16, u32)>) {
        let v = who.map_or(0, |(c, conn)| (c as u64) << 32 | conn as u64);
        self.shared.commander.store(v, Ordering::Release);
    }
}

impl SocketcandBus {
    /// The address the server listens on (useful with port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Every connection so far (ended ones with their counters, then the live ones).
    pub fn clients(&self) -> Vec<ClientSummary> {
        let mut v = self
            .shared
            .history
            .lock()
            .map(|h| h.clone())
            .unwrap_or_default();
        let live = self.shared.live.load(Ordering::Acquire);
        let peers = self
            .shared
            .peers
            .lock()
            .map(|p| p.clone())
            .unwrap_or_default();
        let bases = self
            .shared
            .bases
            .lock()
            .map(|b| b.clone())
            .unwrap_or_default();
        for slot in 0..MAX_CLIENTS {
            if live & (1u64 << slot) != 0 {
                // This connection's share: the slot's counters less those of its earlier
                // connections.
                let now = snapshot_counters(&self.stats.clients[slot]);
                let base = bases.get(slot).copied().unwrap_or([0; 5]);
                let d = |i: usize| now[i].saturating_sub(base[i]);
                v.push(ClientSummary {
                    slot,
                    conn: self.shared.conn_of[slot].load(Ordering::Acquire),
                    peer: peers.get(slot).cloned().unwrap_or_default(),
                    connected: true,
                    ended: String::new(),
                    rx: d(0),
                    tx: d(1),
                    over_quota: d(2),
                    throttled: d(3),
                    forward_dropped: d(4),
                });
            }
        }
        v
    }
}

/// A bound but not yet serving listener: bind first (a taken port fails here, before anything
/// else starts), serve later with [`serve`].
pub(crate) struct Bound {
    listener: std::net::TcpListener,
    cfg: ServerConfig,
}

/// Bind `cfg.bind`.
pub(crate) fn bind(cfg: ServerConfig) -> std::io::Result<Bound> {
    let listener = std::net::TcpListener::bind(cfg.bind)?;
    listener.set_nonblocking(true)?;
    Ok(Bound { listener, cfg })
}

/// Bind and serve on `rt` (binding errors are returned synchronously).
pub fn start(rt: &tokio::runtime::Handle, cfg: ServerConfig) -> std::io::Result<SocketcandBus> {
    serve(rt, bind(cfg)?)
}

/// Serve a bound listener on `rt`.
pub(crate) fn serve(rt: &tokio::runtime::Handle, b: Bound) -> std::io::Result<SocketcandBus> {
    let Bound {
        listener: std_listener,
        mut cfg,
    } = b;
    cfg.max_clients = cfg.max_clients.clamp(1, MAX_CLIENTS);
    cfg.client_queue = cfg.client_queue.max(1);
    cfg.read_quota = cfg.read_quota.max(1);
    let addr = std_listener.local_addr()?;
    let (to_clients, plant_rx) = sync_channel::<Frame>(cfg.plant_queue.max(1));
    let (bcast, _) = broadcast::channel::<(usize, Frame)>(cfg.client_buffer.max(1));
    let stats = Arc::new(ServerStats::default());
    let mut rings = Vec::with_capacity(MAX_CLIENTS);
    let mut producers = Vec::with_capacity(MAX_CLIENTS);
    for _ in 0..MAX_CLIENTS {
        let (p, c) = rtrb::RingBuffer::new(cfg.client_queue);
        producers.push(Some(p));
        rings.push(c);
    }
    let shared = Arc::new(Shared {
        stats: stats.clone(),
        live: AtomicU64::new(0),
        waiting: AtomicBool::new(false),
        waiter: Mutex::new(None),
        free: Mutex::new(producers),
        history: Mutex::new(Vec::new()),
        peers: Mutex::new(vec![String::new(); MAX_CLIENTS]),
        bases: Mutex::new(vec![[0; 5]; MAX_CLIENTS]),
        sim_time_us: AtomicU64::new(0),
        conn_of: std::array::from_fn(|_| AtomicU32::new(0)),
        next_conn: AtomicU32::new(0),
        commander: AtomicU64::new(0),
        last_rx_ms: std::array::from_fn(|_| AtomicU64::new(0)),
        evict: std::array::from_fn(|_| tokio::sync::Notify::new()),
        last_refusal_log_ms: AtomicU64::new(0),
        epoch: Instant::now(),
    });

    // Plant -> broadcast. Ends when the plant drops its bus.
    let fwd = bcast.clone();
    let setup = cfg.thread_setup.clone();
    std::thread::Builder::new()
        .name("socketcand-fwd".into())
        .spawn(move || {
            if let Some(s) = setup {
                (s.0)();
            }
            while let Ok(f) = plant_rx.recv() {
                let _ = fwd.send((usize::MAX, f)); // no subscriber yet is fine
            }
        })?;

    let _guard = rt.enter();
    let listener = tokio::net::TcpListener::from_std(std_listener)?;
    let sh = shared.clone();
    let quota = cfg.read_quota;
    let cfg = Arc::new(cfg);
    rt.spawn(async move {
        let mut last_accept_log: Option<Instant> = None;
        loop {
            let (sock, peer) = match listener.accept().await {
                Ok(x) => x,
                Err(e) => {
                    sh.stats.accept_errors.fetch_add(1, Ordering::Relaxed);
                    if last_accept_log.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
                        tracing::warn!(error = %e, total = sh.stats.accept_errors.load(Ordering::Relaxed), "socketcand: accept failed; backing off 100 ms (at the file-descriptor limit? raise `ulimit -n`)");
                        last_accept_log = Some(Instant::now());
                    }
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            };
            if cfg.allow.as_ref().is_some_and(|a| !a.contains(&peer.ip())) {
                sh.stats.not_allowed.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(%peer, "socketcand: connection refused: not on the allow-list");
                tokio::spawn(async move {
                    let mut sock = sock;
                    let msg = b"< error not allowed >";
                    let _ = tokio::time::timeout(Duration::from_secs(1), sock.write_all(msg)).await;
                });
                continue;
            }
            let is_commander = cfg.commander.is_some_and(|c| {
                c.ip() == peer.ip() && (c.port() == 0 || c.port() == peer.port())
            });
            let (sh2, b2, cfg2) = (sh.clone(), bcast.clone(), cfg.clone());
            tokio::spawn(async move {
                let Some((slot, producer)) = admit(&sh2, &cfg2, is_commander).await else {
                    let refused = sh2.stats.refused.fetch_add(1, Ordering::Relaxed) + 1;
                    let now = sh2.now_ms();
                    let last = sh2.last_refusal_log_ms.load(Ordering::Relaxed);
                    if last == 0 || now.saturating_sub(last) >= 1000 {
                        sh2.last_refusal_log_ms.store(now.max(1), Ordering::Relaxed);
                        tracing::warn!(%peer, refused_total = refused, limit = cfg2.max_clients, "socketcand: client limit reached and no connection idle: connection refused");
                    }
                    let mut sock = sock;
                    let msg = b"< error too many clients >";
                    let _ = tokio::time::timeout(Duration::from_secs(1), sock.write_all(msg)).await;
                    return;
                };
                session(sock, peer, slot, producer, &cfg2, &b2, &sh2).await;
            });
        }
    });
    Ok(SocketcandBus {
        to_clients,
        rings,
        taken: [0; MAX_CLIENTS],
        quota,
        next: 0,
        seen: 0,
        leftover: 0,
        shared,
        addr,
        stats,
        tx_dropped: 0,
    })
}

/// A slot for a new connection: a free one, or one freed by evicting the connection that has
/// sent nothing longest (never the commander, nor the slot kept for a pinned commander).
async fn admit(
    sh: &Arc<Shared>,
    cfg: &ServerConfig,
    is_commander: bool,
) -> Option<(usize, rtrb::Producer<Frame>)> {
    let reserve_first = cfg.commander.is_some();
    if let Some(s) = take_slot(sh, cfg.max_clients, is_commander, reserve_first) {
        return Some(s);
    }
    let now = sh.now_ms();
    let commander = sh.commander_slot();
    let victim = (0..cfg.max_clients)
        .filter(|i| sh.conn_of[*i].load(Ordering::Acquire) != 0)
        .filter(|i| Some(*i) != commander && !(reserve_first && *i == 0))
        .map(|i| {
            (
                i,
                now.saturating_sub(sh.last_rx_ms[i].load(Ordering::Relaxed)),
            )
        })
        .filter(|(_, idle)| *idle >= EVICT_IDLE.as_millis() as u64)
        .max_by_key(|(_, idle)| *idle)?;
    sh.stats.evicted.fetch_add(1, Ordering::Relaxed);
    tracing::warn!(
        client = victim.0 + 1,
        idle_ms = victim.1,
        "socketcand: client limit reached: evicting the connection idle longest for a new one"
    );
    sh.evict[victim.0].notify_one();
    // Its slot frees once its task has ended and the plant has drained its ring.
    for _ in 0..200 {
        tokio::time::sleep(Duration::from_millis(5)).await;
        if let Some(s) = take_slot(sh, cfg.max_clients, is_commander, reserve_first) {
            return Some(s);
        }
    }
    None
}

/// One connection from handshake to close, in `slot`.
async fn session(
    sock: tokio::net::TcpStream,
    peer: SocketAddr,
    slot: usize,
    mut producer: rtrb::Producer<Frame>,
    cfg: &ServerConfig,
    bcast: &broadcast::Sender<(usize, Frame)>,
    sh: &Arc<Shared>,
) {
    let _ = sock.set_nodelay(true);
    limit_send_buffer(&sock, cfg.send_buffer_bytes);
    let conn = sh
        .next_conn
        .fetch_add(1, Ordering::AcqRel)
        .wrapping_add(1)
        .max(1);
    sh.stats.clients_total.fetch_add(1, Ordering::Relaxed);
    sh.stats.clients_now.fetch_add(1, Ordering::Relaxed);
    let base = snapshot_counters(&sh.stats.clients[slot]);
    if let Ok(mut p) = sh.peers.lock() {
        p[slot] = peer.to_string();
    }
    if let Ok(mut b) = sh.bases.lock() {
        b[slot] = base;
    }
    sh.last_rx_ms[slot].store(sh.now_ms(), Ordering::Relaxed);
    sh.conn_of[slot].store(conn, Ordering::Release);
    sh.live.fetch_or(1u64 << slot, Ordering::AcqRel);
    tracing::info!(%peer, client = slot + 1, connection = conn, "socketcand client connected");
    let reason = tokio::select! {
        r = client(sock, slot, conn, cfg, bcast, &mut producer, sh) => r,
        _ = sh.evict[slot].notified() => "evicted: idle while the client limit was reached",
    };
    sh.conn_of[slot].store(0, Ordering::Release);
    sh.live.fetch_and(!(1u64 << slot), Ordering::AcqRel);
    sh.stats.clients_now.fetch_sub(1, Ordering::Relaxed);
    let now = snapshot_counters(&sh.stats.clients[slot]);
    if let Ok(mut h) = sh.history.lock() {
        h.push(ClientSummary {
            slot,
            conn,
            peer: peer.to_string(),
            connected: false,
            ended: reason.into(),
            rx: now[0] - base[0],
            tx: now[1] - base[1],
            over_quota: now[2] - base[2],
            throttled: now[3] - base[3],
            forward_dropped: now[4] - base[4],
        });
        // Bounded: the oldest go first past 1024 connections.
        if h.len() > 1024 {
            h.remove(0);
        }
    }
    if let Ok(mut f) = sh.free.lock() {
        f[slot] = Some(producer);
    }
    tracing::info!(%peer, client = slot + 1, connection = conn, reason, "socketcand client disconnected");
}

fn snapshot_counters(c: &ClientCounters) -> [u64; 5] {
    let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
    [
        g(&c.rx),
        g(&c.tx),
        g(&c.over_quota),
        g(&c.throttled),
        g(&c.forward_dropped),
    ]
}

/// A free slot whose ring the plant has emptied (frames of an earlier client never reach the
/// plant under a new client's number). With a named commander, slot 0 (client 1) is its
/// alone.
fn take_slot(
    sh: &Shared,
    max: usize,
    commander: bool,
    reserve_first: bool,
) -> Option<(usize, rtrb::Producer<Frame>)> {
    let mut free = sh.free.lock().ok()?;
    let held = free.iter().filter(|p| p.is_none()).count();
    if held >= max {
        return None;
    }
    let empty = |p: &Option<rtrb::Producer<Frame>>| {
        p.as_ref()
            .is_some_and(|p| p.slots() == p.buffer().capacity())
    };
    let first = if reserve_first && !commander { 1 } else { 0 };
    let i = if commander && empty(&free[0]) {
        0
    } else {
        first + free[first..].iter().position(empty)?
    };
    free[i].take().map(|p| (i, p))
}

/// Acknowledge at once what was read (Linux `TCP_QUICKACK`, which the kernel clears again
/// after a while, so it is set after every read). A client that leaves Nagle's algorithm on
/// (python-can without `tcp_tune`) then sends its next small frame without waiting for our
/// delayed ACK, instead of batching 1 kHz commands into bursts.
#[cfg(target_os = "linux")]
fn quick_ack(fd: SockFd) {
    let one: libc::c_int = 1;
    // SAFETY: setsockopt on a valid, open socket fd with a correctly sized int option.
    unsafe {
        libc::setsockopt(
            fd,
            libc::IPPROTO_TCP,
            libc::TCP_QUICKACK,
            &one as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

/// The socket's descriptor for the options above (nothing elsewhere than Linux, where they
/// are not set: the FMU's targets never serve socketcand).
#[cfg(target_os = "linux")]
type SockFd = std::os::fd::RawFd;
#[cfg(not(target_os = "linux"))]
type SockFd = ();
#[cfg(target_os = "linux")]
fn sock_fd(sock: &tokio::net::TcpStream) -> SockFd {
    use std::os::fd::AsRawFd;
    sock.as_raw_fd()
}
#[cfg(not(target_os = "linux"))]
fn sock_fd(_: &tokio::net::TcpStream) -> SockFd {}
#[cfg(not(target_os = "linux"))]
fn quick_ack(_: SockFd) {}
#[cfg(not(target_os = "linux"))]
fn limit_send_buffer(_: &tokio::net::TcpStream, _: usize) {}

/// Cap the kernel's send buffer of a client's socket (`SO_SNDBUF`).
#[cfg(target_os = "linux")]
fn limit_send_buffer(sock: &tokio::net::TcpStream, bytes: usize) {
    use std::os::fd::AsRawFd;
    let v = bytes as libc::c_int;
    // SAFETY: setsockopt on a valid, open socket fd with a correctly sized int option.
    unsafe {
        libc::setsockopt(
            sock.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            &v as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

/// BCM subscriptions one client may hold.
pub(crate) const MAX_SUBSCRIPTIONS: usize = 64;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Greeted,
    Open,
    Raw,
}

/// One BCM subscription: its id, its throttle interval, when the next frame may go out, and
/// the latest frame held back until then.
struct Subscription {
    id: u32,
    interval: Duration,
    next_ok: tokio::time::Instant,
    held: Option<Frame>,
}

/// A token bucket, frames.
struct Budget {
    tokens: f64,
    rate: f64,
    burst: f64,
    at: Instant,
}

impl Budget {
    fn new(rate: f64, burst: f64) -> Self {
        Self {
            tokens: burst,
            rate,
            burst,
            at: Instant::now(),
        }
    }
    fn refill(&mut self) {
        let now = Instant::now();
        self.tokens =
            (self.tokens + now.duration_since(self.at).as_secs_f64() * self.rate).min(self.burst);
        self.at = now;
    }
    /// Time until one token is there.
    fn wait(&self) -> Duration {
        Duration::from_secs_f64(((1.0 - self.tokens) / self.rate).clamp(0.0, 1.0))
    }
}

async fn client(
    sock: tokio::net::TcpStream,
    slot: usize,
    conn: u32,
    cfg: &ServerConfig,
    bcast: &broadcast::Sender<(usize, Frame)>,
    to_plant: &mut rtrb::Producer<Frame>,
    sh: &Shared,
) -> &'static str {
    let st = &sh.stats;
    let me = &st.clients[slot];
    let fd = sock_fd(&sock);
    let (mut rd, mut wr) = sock.into_split();
    if wr.write_all(b"< hi >").await.is_err() {
        return "write failed";
    }
    let handshake_end = tokio::time::Instant::now() + cfg.handshake_timeout;
    // Subscribed to the plant's frames once in raw mode or with a BCM subscription.
    let mut sub: Option<broadcast::Receiver<(usize, Frame)>> = None;
    let mut subs: Vec<Subscription> = Vec::new();
    let mut phase = Phase::Greeted;
    // Until then, a new raw-mode client's frames wait in its subscription (RAW_START_HOLD).
    let mut raw_hold: Option<tokio::time::Instant> = None;
    let hold_cap = (cfg.client_buffer / 2).max(1);
    let mut split = Splitter::default();
    let mut buf = [0u8; 4096];
    let mut line = String::with_capacity(64);
    let mut last_error_log: Option<Instant> = None;
    let mut ingress = Budget::new(cfg.ingress_bytes_per_s, cfg.ingress_burst_bytes);
    let mut forward = Budget::new(cfg.forward_fps, cfg.forward_burst);
    let mut error_budget = Budget::new(ERROR_REPLIES_PER_S, ERROR_REPLIES_PER_S);
    let client_no = (slot + 1) as u16;
    loop {
        ingress.refill();
        let can_read = ingress.tokens >= 1.0;
        // The earliest end of a BCM throttle interval with a frame held back.
        let flush_at = subs
            .iter()
            .filter(|s| s.held.is_some())
            .map(|s| s.next_ok)
            .min();
        tokio::select! {
            // Until `open`: a connection that never opens the bus is closed. After it an idle
            // BCM client is a client (the daemon keeps it), evictable when the slots run out.
            _ = tokio::time::sleep_until(handshake_end), if phase == Phase::Greeted => {
                st.handshake_timeouts.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(client = slot + 1, timeout_s = cfg.handshake_timeout.as_secs_f64(), "socketcand client did not finish the handshake in time: closing it");
                return "handshake timeout";
            }
            _ = tokio::time::sleep(ingress.wait()), if !can_read => {
                me.throttled.fetch_add(1, Ordering::Relaxed);
            }
            _ = tokio::time::sleep_until(flush_at.unwrap_or(handshake_end)), if flush_at.is_some() => {
                let now = tokio::time::Instant::now();
                for s in subs.iter_mut().filter(|s| s.next_ok <= now) {
                    if let Some(f) = s.held.take() {
                        s.next_ok = now + s.interval;
                        format_frame_bcm(&mut line, &f);
                        match tokio::time::timeout(STALL_TIMEOUT, wr.write_all(line.as_bytes())).await {
                            Ok(Ok(())) => { me.tx.fetch_add(1, Ordering::Relaxed); }
                            Ok(Err(_)) => return "write failed",
                            Err(_) => {
                                st.slow_clients_dropped.fetch_add(1, Ordering::Relaxed);
                                return "stalled: dropped";
                            }
                        }
                    }
                }
            }
            r = rd.read(&mut buf), if can_read => {
                let n = match r { Ok(0) | Err(_) => return "closed by client", Ok(n) => n };
                quick_ack(fd);
                let mut replies: Vec<&'static [u8]> = Vec::new();
                let mut errors = 0u64;
                error_budget.refill();
                let mut error_reply = |replies: &mut Vec<&'static [u8]>, r: &'static [u8]| {
                    if error_budget.tokens >= 1.0 {
                        error_budget.tokens -= 1.0;
                        replies.push(r);
                    }
                };
                let mut frames = Vec::new();
                let was_raw = phase == Phase::Raw;
                split.push(&buf[..n], |m| match m.and_then(parse_command) {
                    Ok(Command::Open(name)) if phase == Phase::Greeted => {
                        if name == cfg.channel { phase = Phase::Open; replies.push(b"< ok >"); }
                        else { replies.push(b"< error could not open bus >"); }
                    }
                    Ok(Command::Rawmode) if phase == Phase::Open => { phase = Phase::Raw; replies.push(b"< ok >"); }
                    // The daemon closes its BCM socket on a mode change and opens a new one on
                    // `bcmmode`: the subscriptions are gone.
                    Ok(Command::Bcmmode) if phase == Phase::Raw => { phase = Phase::Open; subs.clear(); replies.push(b"< ok >"); }
                    // BCM mode: frames of the subscribed ids, at most one per interval (the
                    // latest held back goes out when it ends). No reply, as the daemon's.
                    Ok(Command::Subscribe { id, interval_us }) if phase == Phase::Open => {
                        let interval = Duration::from_micros(interval_us);
                        if let Some(s) = subs.iter_mut().find(|s| s.id == id) {
                            s.interval = interval;
                        } else if subs.len() < MAX_SUBSCRIPTIONS {
                            subs.push(Subscription { id, interval, next_ok: tokio::time::Instant::now(), held: None });
                        } else {
                            errors += 1;
                            replies.push(b"< error too many subscriptions >");
                        }
                    }
                    // Removing a subscription that is not there is no error to the daemon.
                    Ok(Command::Unsubscribe(id)) if phase == Phase::Open => {
                        if let Some(i) = subs.iter().position(|s| s.id == id) { subs.swap_remove(i); }
                    }
                    Ok(Command::Unsupported(_)) => { errors += 1; error_reply(&mut replies, b"< error command not supported by this server (raw mode, echo, subscribe, unsubscribe and bcmmode are) >"); }
                    Ok(Command::Echo) => replies.push(b"< echo >"),
                    // `send` works in BCM mode as in raw mode (the daemon's, and Kayak's use).
                    Ok(Command::Send(f)) if phase != Phase::Greeted => frames.push(f),
                    Ok(_) => { errors += 1; replies.push(b"< error command not allowed now >"); }
                    // As the socketcand daemon does: an error reply for what it cannot do
                    // (bytes outside `< >` cannot be answered: there is no message).
                    // At most ERROR_REPLIES_PER_S a second (a flood of junk gets no flood back).
                    Err(ProtoError::Unknown) => { errors += 1; error_reply(&mut replies, b"< error unknown command >"); }
                    Err(ProtoError::BadSend) => { errors += 1; error_reply(&mut replies, b"< error malformed send >"); }
                    Err(ProtoError::TooLong) => { errors += 1; error_reply(&mut replies, b"< error message too long >"); }
                    Err(ProtoError::Garbage) => errors += 1,
                    // The daemon answers a malformed subscribe with nothing (its log only).
                    Err(ProtoError::BadSubscribe) => errors += 1,
                });
                // Subscribe before the `< ok >` of rawmode goes out: a client may expect the
                // very next plant frame.
                if (phase == Phase::Raw || !subs.is_empty()) && sub.is_none() {
                    sub = Some(bcast.subscribe());
                }
                // Counted before the replies go out: a client that has its answer sees the
                // error in the statistics too (counted after, a fast reader raced the count).
                if errors > 0 {
                    st.protocol_errors.fetch_add(errors, Ordering::Relaxed);
                    if last_error_log.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
                        tracing::warn!(client = slot + 1, errors, "socketcand: malformed or unexpected messages ignored");
                        last_error_log = Some(Instant::now());
                    }
                }
                for r in replies {
                    match tokio::time::timeout(STALL_TIMEOUT, wr.write_all(r)).await {
                        Ok(Ok(())) => {}
                        Ok(Err(_)) => return "write failed",
                        Err(_) => {
                            st.slow_clients_dropped.fetch_add(1, Ordering::Relaxed);
                            return "stalled: dropped";
                        }
                    }
                }
                if phase == Phase::Raw && !was_raw {
                    // The `< ok >` of rawmode is out: let the client read it alone.
                    raw_hold = Some(tokio::time::Instant::now() + RAW_START_HOLD);
                }
                // Every byte read is paid for, garbage too: a flood of junk is slowed as well.
                ingress.tokens -= n as f64;
                forward.refill();
                let t_us = sh.sim_time_us.load(Ordering::Relaxed);
                let mut pushed = false;
                for mut f in frames {
                    f.t_us = t_us;
                    f.rx_ns = monotonic_ns();
                    f.client = client_no;
                    f.conn = conn;
                    st.frames_from_clients.fetch_add(1, Ordering::Relaxed);
                    me.rx.fetch_add(1, Ordering::Relaxed);
                    if to_plant.push(f).is_err() {
                        me.over_quota.fetch_add(1, Ordering::Relaxed);
                        st.to_plant_dropped.fetch_add(1, Ordering::Relaxed);
                    } else {
                        pushed = true;
                    }
                    if cfg.reserved_ids.contains(&f.id) && !f.extended {
                        // The plant's own id from a client: the plant rejects it; the other
                        // clients must never take it for the plant's.
                        me.reserved_ids.fetch_add(1, Ordering::Relaxed);
                        me.forward_dropped.fetch_add(1, Ordering::Relaxed);
                        st.reserved_id_frames.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    if forward.tokens < 1.0 {
                        me.forward_dropped.fetch_add(1, Ordering::Relaxed);
                        st.flood_dropped.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    forward.tokens -= 1.0;
                    let _ = bcast.send((slot, f));
                }
                if pushed {
                    sh.last_rx_ms[slot].store(sh.now_ms(), Ordering::Relaxed);
                    sh.wake_plant();
                }
            }
            m = async {
                match sub.as_mut() {
                    Some(s) => {
                        if let Some(until) = raw_hold {
                            while tokio::time::Instant::now() < until && s.len() < hold_cap {
                                tokio::time::sleep(RAW_HOLD_POLL).await;
                            }
                        }
                        s.recv().await
                    }
                    None => std::future::pending().await,
                }
            } => match m {
                Ok((origin, f)) => {
                    raw_hold = None;
                    if origin == slot { continue; }
                    if phase == Phase::Raw {
                        format_frame(&mut line, &f);
                    } else {
                        // BCM mode: subscribed standard ids only, throttled per interval.
                        let Some(s) = subs.iter_mut().find(|s| !f.extended && s.id == f.id) else { continue };
                        let now = tokio::time::Instant::now();
                        if now < s.next_ok {
                            if s.held.replace(f).is_some() {
                                st.bcm_throttled.fetch_add(1, Ordering::Relaxed);
                            }
                            continue;
                        }
                        s.next_ok = now + s.interval;
                        // A frame still held back is older than this one: this one goes.
                        if s.held.take().is_some() {
                            st.bcm_throttled.fetch_add(1, Ordering::Relaxed);
                        }
                        format_frame_bcm(&mut line, &f);
                    }
                    // A client that stops reading blocks this write once the socket buffers
                    // are full; it would then never see its own lag. Bound the write instead.
                    match tokio::time::timeout(STALL_TIMEOUT, wr.write_all(line.as_bytes())).await {
                        Ok(Ok(())) => { me.tx.fetch_add(1, Ordering::Relaxed); }
                        Ok(Err(_)) => return "write failed",
                        Err(_) => {
                            st.slow_clients_dropped.fetch_add(1, Ordering::Relaxed);
                            tracing::warn!(client = slot + 1, "socketcand client stopped reading for {STALL_TIMEOUT:?}: dropping it");
                            return "stalled: dropped";
                        }
                    }
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    tracing::warn!(client = slot + 1, missed = n, "socketcand client fell behind the bus: dropping it");
                    st.to_clients_dropped.fetch_add(n, Ordering::Relaxed);
                    st.slow_clients_dropped.fetch_add(1, Ordering::Relaxed);
                    return "too slow: dropped";
                }
                Err(broadcast::error::RecvError::Closed) => return "server closed",
            }
        }
    }
}
