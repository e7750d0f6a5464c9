//! A socketcand-compatible TCP server built into hoistsim, so stock python-can
//! (`interface="socketcand"`), `cantools monitor` and SavvyCAN connect without kernel CAN.
//!
//! Threads: the plant side holds a [`SocketcandBus`] (bounded std queues, never blocks); a
//! forwarder thread moves plant frames into a tokio broadcast; one task per client does the
//! handshake (`< hi >`, `< open BUS >`/`< ok >`, `< rawmode >`/`< ok >`, each reply its own
//! write) and then streams frames. A frame sent by one client reaches the plant and every
//! other client, as on a bus. A client that falls behind the broadcast buffer is dropped
//! and counted; the plant is never blocked by a client.

use super::proto::{format_frame, parse_command, Command, ProtoError, Splitter};
use crate::can::bus::{queue_recv, queue_send, queue_wait, Bus, BusError};
use crate::can::frame::Frame;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::broadcast;

/// Server counters (read by the statistics side).
#[derive(Debug, Default)]
pub struct ServerStats {
    /// Clients connected now.
    pub clients_now: AtomicU64,
    /// Clients accepted since start.
    pub clients_total: AtomicU64,
    /// Frames received from clients.
    pub frames_from_clients: AtomicU64,
    /// Client frames dropped because the plant's receive queue was full.
    pub to_plant_dropped: AtomicU64,
    /// Frames a slow client missed before it was dropped.
    pub to_clients_dropped: AtomicU64,
    /// Clients disconnected for falling behind.
    pub slow_clients_dropped: AtomicU64,
    /// Malformed or unknown protocol messages.
    pub protocol_errors: AtomicU64,
    /// Client frames not forwarded to the other clients by the per-client rate limit (a flood
    /// faster than a CAN bus); the plant still receives them through its bounded queue.
    pub flood_dropped: AtomicU64,
}

/// Frames per second of one client forwarded to the other clients: about what a 1 Mbit/s CAN
/// bus carries (~8000/s), with margin. Beyond it frames are counted and not forwarded to peers
/// (the plant still gets them, through its own bounded queue).
pub const CLIENT_RATE_FPS: f64 = 10_000.0;
/// A client whose socket accepts no data for this long is dropped (it stopped reading).
pub const STALL_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// Burst a client may send at once before the rate limit applies.
pub const CLIENT_BURST: f64 = 1000.0;

/// Server settings.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Listen address (127.0.0.1 by default: not exposed beyond the host).
    pub bind: SocketAddr,
    /// Bus name clients must `open`.
    pub channel: String,
    /// Frames buffered towards clients before a lagging client is dropped.
    pub client_buffer: usize,
    /// Frames buffered between the plant and the server, each way.
    pub plant_queue: usize,
    /// Kernel send buffer per client socket, bytes: bounds how much a client that stops
    /// reading can hide in the kernel before the server notices it falling behind.
    pub send_buffer_bytes: usize,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 29536)),
            channel: "hoist0".into(),
            client_buffer: 4096,
            plant_queue: 4096,
            send_buffer_bytes: 64 * 1024,
        }
    }
}

/// The plant's end of the socketcand server.
pub struct SocketcandBus {
    to_clients: SyncSender<Frame>,
    from_clients: Receiver<Frame>,
    sim_time_us: Arc<AtomicU64>,
    addr: SocketAddr,
    /// Counters.
    pub stats: Arc<ServerStats>,
    /// Plant frames dropped because the server queue was full.
    pub tx_dropped: u64,
}

impl Bus for SocketcandBus {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.sim_time_us.store(frame.t_us, Ordering::Relaxed);
        queue_send(self.to_clients.try_send(*frame), &mut self.tx_dropped)
    }
    fn recv(&mut self) -> Result<Option<Frame>, BusError> {
        queue_recv(self.from_clients.try_recv())
    }
    fn describe(&self) -> String {
        format!("socketcand:{}", self.addr)
    }
}

impl SocketcandBus {
    /// Wait up to `timeout` for a frame from the clients.
    pub fn recv_wait(&mut self, timeout: std::time::Duration) -> Result<Option<Frame>, BusError> {
        queue_wait(self.from_clients.recv_timeout(timeout))
    }

    /// The address the server listens on (useful with port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
}

/// Start the server on `rt`. Binding errors are returned synchronously.
pub fn start(rt: &tokio::runtime::Handle, cfg: ServerConfig) -> std::io::Result<SocketcandBus> {
    let std_listener = std::net::TcpListener::bind(cfg.bind)?;
    std_listener.set_nonblocking(true)?;
    let addr = std_listener.local_addr()?;
    let (to_clients, plant_rx) = sync_channel::<Frame>(cfg.plant_queue);
    let (plant_tx, from_clients) = sync_channel::<Frame>(cfg.plant_queue);
    let (bcast, _) = broadcast::channel::<(u64, Frame)>(cfg.client_buffer);
    let stats = Arc::new(ServerStats::default());
    let sim_time_us = Arc::new(AtomicU64::new(0));

    // Plant -> broadcast. Ends when the plant drops its bus.
    let fwd = bcast.clone();
    std::thread::Builder::new()
        .name("socketcand-fwd".into())
        .spawn(move || {
            while let Ok(f) = plant_rx.recv() {
                let _ = fwd.send((0, f)); // no subscriber yet is fine
            }
        })?;

    let _guard = rt.enter();
    let listener = tokio::net::TcpListener::from_std(std_listener)?;
    let st = stats.clone();
    let clock = sim_time_us.clone();
    rt.spawn(async move {
        let mut next_id = 1u64;
        loop {
            let Ok((sock, peer)) = listener.accept().await else {
                continue;
            };
            let _ = sock.set_nodelay(true);
            limit_send_buffer(&sock, cfg.send_buffer_bytes);
            let id = next_id;
            next_id += 1;
            st.clients_total.fetch_add(1, Ordering::Relaxed);
            st.clients_now.fetch_add(1, Ordering::Relaxed);
            tracing::info!(%peer, client = id, "socketcand client connected");
            let (st2, b2, p2, c2, ch) = (
                st.clone(),
                bcast.clone(),
                plant_tx.clone(),
                clock.clone(),
                cfg.channel.clone(),
            );
            tokio::spawn(async move {
                let reason = client(sock, id, ch, b2, p2, c2, st2.clone()).await;
                st2.clients_now.fetch_sub(1, Ordering::Relaxed);
                tracing::info!(%peer, client = id, reason, "socketcand client disconnected");
            });
        }
    });
    Ok(SocketcandBus {
        to_clients,
        from_clients,
        sim_time_us,
        addr,
        stats,
        tx_dropped: 0,
    })
}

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

#[derive(PartialEq)]
enum Phase {
    Greeted,
    Open,
    Raw,
}

async fn client(
    sock: tokio::net::TcpStream,
    me: u64,
    channel: String,
    bcast: broadcast::Sender<(u64, Frame)>,
    to_plant: SyncSender<Frame>,
    clock: Arc<AtomicU64>,
    st: Arc<ServerStats>,
) -> &'static str {
    let (mut rd, mut wr) = sock.into_split();
    if wr.write_all(b"< hi >").await.is_err() {
        return "write failed";
    }
    let mut sub = bcast.subscribe();
    let mut phase = Phase::Greeted;
    let mut split = Splitter::default();
    let mut buf = [0u8; 4096];
    let mut line = String::with_capacity(64);
    let mut last_error_log = std::time::Instant::now() - std::time::Duration::from_secs(2);
    let mut tokens = CLIENT_BURST;
    let mut refill = std::time::Instant::now();
    loop {
        tokio::select! {
            r = rd.read(&mut buf) => {
                let n = match r { Ok(0) | Err(_) => return "closed by client", Ok(n) => n };
                let mut replies: Vec<&'static [u8]> = Vec::new();
                let mut errors = 0u64;
                let mut frames = Vec::new();
                split.push(&buf[..n], |m| match m.and_then(parse_command) {
                    Ok(Command::Open(name)) if phase == Phase::Greeted => {
                        if name == channel { phase = Phase::Open; replies.push(b"< ok >"); }
                        else { replies.push(b"< error could not open bus >"); }
                    }
                    Ok(Command::Rawmode) if phase == Phase::Open => { phase = Phase::Raw; replies.push(b"< ok >"); }
                    Ok(Command::Echo) => replies.push(b"< echo >"),
                    Ok(Command::Send(f)) if phase == Phase::Raw => frames.push(f),
                    Ok(_) => { errors += 1; replies.push(b"< error command not allowed now >"); }
                    Err(ProtoError::Garbage) | Err(ProtoError::TooLong) | Err(ProtoError::Unknown) | Err(ProtoError::BadSend) => errors += 1,
                });
                for r in replies {
                    if wr.write_all(r).await.is_err() { return "write failed"; }
                }
                if errors > 0 {
                    st.protocol_errors.fetch_add(errors, Ordering::Relaxed);
                    if last_error_log.elapsed().as_secs() >= 1 {
                        tracing::warn!(client = me, errors, "socketcand: malformed or unexpected messages ignored");
                        last_error_log = std::time::Instant::now();
                    }
                }
                let now = std::time::Instant::now();
                tokens = (tokens + now.duration_since(refill).as_secs_f64() * CLIENT_RATE_FPS).min(CLIENT_BURST);
                refill = now;
                for mut f in frames {
                    f.t_us = clock.load(Ordering::Relaxed);
                    st.frames_from_clients.fetch_add(1, Ordering::Relaxed);
                    // To the plant: its own bounded queue and per-tick read cap protect it.
                    if to_plant.try_send(f).is_err() {
                        st.to_plant_dropped.fetch_add(1, Ordering::Relaxed);
                    }
                    // To the other clients: at most a CAN bus's rate, so a flood cannot push
                    // well-behaved clients off the bus.
                    if tokens < 1.0 {
                        st.flood_dropped.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    tokens -= 1.0;
                    let _ = bcast.send((me, f));
                }
            }
            m = sub.recv() => match m {
                Ok((origin, f)) => {
                    if origin == me || phase != Phase::Raw { continue; }
                    format_frame(&mut line, &f);
                    // A client that stops reading blocks this write once the socket buffers
                    // are full; it would then never see its own lag. Bound the write instead.
                    match tokio::time::timeout(STALL_TIMEOUT, wr.write_all(line.as_bytes())).await {
                        Ok(Ok(())) => {}
                        Ok(Err(_)) => return "write failed",
                        Err(_) => {
                            st.slow_clients_dropped.fetch_add(1, Ordering::Relaxed);
                            tracing::warn!(client = me, "socketcand client stopped reading for {STALL_TIMEOUT:?}: dropping it");
                            return "stalled: dropped";
                        }
                    }
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    tracing::warn!(client = me, missed = n, from_clients = st.frames_from_clients.load(Ordering::Relaxed), flood_dropped = st.flood_dropped.load(Ordering::Relaxed), "socketcand client fell behind the bus: dropping it");
                    st.to_clients_dropped.fetch_add(n, Ordering::Relaxed);
                    st.slow_clients_dropped.fetch_add(1, Ordering::Relaxed);
                    return "too slow: dropped";
                }
                Err(broadcast::error::RecvError::Closed) => return "server closed",
            }
        }
    }
}
