//! The console's connections: accepted by one loop, each served by hyper's HTTP/1 with a
//! header time-out, and bounded so that no client (or thousand clients) can take the
//! operator's E-STOP away:
//!
//! * at most [`MAX_CONNECTIONS`] connections; a new one beyond that evicts the connection
//!   that has been quiet longest among those with no request in progress (an idle keep-alive
//!   or a connection that never sent a request), or is closed at once when every connection
//!   is busy; so the file descriptors in use stay bounded and a fresh E-STOP always gets in;
//! * the request headers must arrive within [`HEADER_TIMEOUT`];
//! * a connection with no byte read or written for [`IDLE_TIMEOUT`] is closed;
//! * a write (a live stream to a page that does not read) that cannot proceed for
//!   [`WRITE_DEADLINE`] closes the connection, which frees its stream slot;
//! * at the file-descriptor limit the accept loop backs off 100 ms and logs once a second.

use std::pin::Pin;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::sync::Notify;
use tokio::time::{Instant, Sleep};

/// Connections served at once.
pub(crate) const MAX_CONNECTIONS: usize = 64;
/// Time a client has to send a request's headers.
pub(crate) const HEADER_TIMEOUT: Duration = Duration::from_secs(5);
/// A connection with no traffic either way for this long is closed.
pub(crate) const IDLE_TIMEOUT: Duration = Duration::from_secs(15);
/// A write that cannot proceed for this long closes the connection.
pub(crate) const WRITE_DEADLINE: Duration = Duration::from_secs(2);

/// One connection's book-keeping, shared by its IO wrapper, its service and the table.
#[derive(Debug)]
pub(crate) struct Track {
    id: u64,
    /// Milliseconds since the table's epoch at the last byte read or written.
    last_ms: AtomicU64,
    /// Requests whose response head has not gone out yet.
    in_flight: AtomicU32,
    evict: Notify,
    epoch: Instant,
}

impl Track {
    fn touch(&self) {
        let ms = self.epoch.elapsed().as_millis() as u64;
        self.last_ms.store(ms, Ordering::Relaxed);
    }
    fn quiet_for(&self) -> Duration {
        let now = self.epoch.elapsed().as_millis() as u64;
        Duration::from_millis(now.saturating_sub(self.last_ms.load(Ordering::Relaxed)))
    }
    /// A request started on this connection (until the guard drops).
    pub(crate) fn request(self: &Arc<Self>) -> InFlight {
        self.in_flight.fetch_add(1, Ordering::AcqRel);
        InFlight(self.clone())
    }
}

/// A request in progress: its connection is not evicted meanwhile.
pub(crate) struct InFlight(Arc<Track>);

impl Drop for InFlight {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The open connections.
#[derive(Debug)]
pub(crate) struct Table {
    open: Mutex<Vec<Arc<Track>>>,
    next_id: AtomicU64,
    epoch: Instant,
    max: usize,
    idle: Duration,
    /// Connections evicted to make room, and connections refused with every one busy.
    pub(crate) evicted: AtomicU64,
    pub(crate) refused: AtomicU64,
}

impl Table {
    /// At most `max` connections; each closed after `idle` without traffic.
    pub(crate) fn new(max: usize, idle: Duration) -> Arc<Self> {
        Arc::new(Self {
            open: Mutex::new(Vec::with_capacity(max)),
            next_id: AtomicU64::new(1),
            epoch: Instant::now(),
            max: max.max(1),
            idle,
            evicted: AtomicU64::new(0),
            refused: AtomicU64::new(0),
        })
    }

    /// Room for one more connection: its track, or `None` (every connection is busy).
    pub(crate) fn admit(self: &Arc<Self>) -> Option<Slot> {
        let mut open = self.open.lock().ok()?;
        if open.len() >= self.max {
            let victim = open
                .iter()
                .filter(|t| t.in_flight.load(Ordering::Acquire) == 0)
                .max_by_key(|t| t.quiet_for())
                .cloned();
            match victim {
                Some(v) => {
                    open.retain(|t| t.id != v.id);
                    v.evict.notify_one();
                    self.evicted.fetch_add(1, Ordering::Relaxed);
                }
                None => {
                    self.refused.fetch_add(1, Ordering::Relaxed);
                    return None;
                }
            }
        }
        let t = Arc::new(Track {
            id: self.next_id.fetch_add(1, Ordering::Relaxed),
            last_ms: AtomicU64::new(0),
            in_flight: AtomicU32::new(0),
            evict: Notify::new(),
            epoch: self.epoch,
        });
        t.touch();
        open.push(t.clone());
        Some(Slot {
            table: self.clone(),
            track: t,
        })
    }

    /// Connections open now.
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.open.lock().map_or(0, |o| o.len())
    }
}

/// A connection's place in the table (released on drop).
pub(crate) struct Slot {
    table: Arc<Table>,
    pub(crate) track: Arc<Track>,
}

impl Drop for Slot {
    fn drop(&mut self) {
        if let Ok(mut o) = self.table.open.lock() {
            let id = self.track.id;
            o.retain(|t| t.id != id);
        }
    }
}

impl Slot {
    /// Resolves when the connection should end: evicted for a newer one, or idle too long.
    pub(crate) async fn ended(&self) {
        let t = &self.track;
        loop {
            let left = self.table.idle.saturating_sub(t.quiet_for());
            if left.is_zero() && t.in_flight.load(Ordering::Acquire) == 0 {
                return;
            }
            tokio::select! {
                _ = t.evict.notified() => return,
                _ = tokio::time::sleep(left.max(Duration::from_millis(5))) => {}
            }
        }
    }
}

/// A socket that records its traffic and gives up on a write that cannot proceed.
pub(crate) struct Deadlined<T> {
    inner: T,
    track: Arc<Track>,
    write_timer: Pin<Box<Sleep>>,
    write_waiting: bool,
}

impl<T> Deadlined<T> {
    pub(crate) fn new(inner: T, track: Arc<Track>) -> Self {
        Self {
            inner,
            track,
            write_timer: Box::pin(tokio::time::sleep(WRITE_DEADLINE)),
            write_waiting: false,
        }
    }
}

impl<T: AsyncRead + Unpin> AsyncRead for Deadlined<T> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        let r = Pin::new(&mut self.inner).poll_read(cx, buf);
        if matches!(r, Poll::Ready(Ok(()))) && buf.filled().len() > before {
            self.track.touch();
        }
        r
    }
}

impl<T: AsyncWrite + Unpin> Deadlined<T> {
    fn wrote<R>(
        &mut self,
        cx: &mut Context<'_>,
        r: Poll<std::io::Result<R>>,
    ) -> Poll<std::io::Result<R>> {
        match r {
            Poll::Ready(x) => {
                self.write_waiting = false;
                self.track.touch();
                Poll::Ready(x)
            }
            Poll::Pending => {
                if !self.write_waiting {
                    self.write_waiting = true;
                    self.write_timer
                        .as_mut()
                        .reset(Instant::now() + WRITE_DEADLINE);
                }
                match self.write_timer.as_mut().poll(cx) {
                    Poll::Ready(()) => Poll::Ready(Err(std::io::Error::new(
                        std::io::ErrorKind::TimedOut,
                        "the client stopped reading",
                    ))),
                    Poll::Pending => Poll::Pending,
                }
            }
        }
    }
}

use std::future::Future as _;

impl<T: AsyncWrite + Unpin> AsyncWrite for Deadlined<T> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write(cx, buf);
        self.wrote(cx, r)
    }
    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write_vectored(cx, bufs);
        self.wrote(cx, r)
    }
    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        let r = Pin::new(&mut self.inner).poll_flush(cx);
        self.wrote(cx, r)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// Accept and serve `app` until `shutdown` resolves.
pub(crate) async fn accept_loop(
    listener: tokio::net::TcpListener,
    app: axum::Router,
    table: Arc<Table>,
    shutdown: impl std::future::Future<Output = ()>,
) {
    tokio::pin!(shutdown);
    let mut last_error_log: Option<std::time::Instant> = None;
    loop {
        let (sock, peer) = tokio::select! {
            r = listener.accept() => match r {
                Ok(x) => x,
                Err(e) => {
                    if last_error_log.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
                        tracing::warn!(error = %e, "console: accept failed; backing off 100 ms (at the file-descriptor limit?)");
                        last_error_log = Some(std::time::Instant::now());
                    }
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            },
            _ = &mut shutdown => return,
        };
        let Some(slot) = table.admit() else {
            // Every connection has a request in progress: this one is closed at once.
            drop(sock);
            continue;
        };
        let _ = sock.set_nodelay(true);
        let app = app.clone();
        tokio::spawn(async move {
            serve_one(sock, peer, app, slot).await;
        });
    }
}

async fn serve_one(
    sock: tokio::net::TcpStream,
    peer: std::net::SocketAddr,
    app: axum::Router,
    slot: Slot,
) {
    use tower::ServiceExt as _;
    let track = slot.track.clone();
    let io = hyper_util::rt::TokioIo::new(Deadlined::new(sock, track.clone()));
    let svc = hyper::service::service_fn(move |mut req: hyper::Request<hyper::body::Incoming>| {
        let busy = track.request();
        req.extensions_mut().insert(Peer(peer));
        let app = app.clone();
        async move {
            let r = app.oneshot(req.map(axum::body::Body::new)).await;
            drop(busy);
            r
        }
    });
    let mut b = hyper::server::conn::http1::Builder::new();
    b.timer(hyper_util::rt::TokioTimer::new())
        .header_read_timeout(HEADER_TIMEOUT)
        .max_buf_size(64 * 1024)
        .keep_alive(true);
    let conn = b.serve_connection(io, svc);
    tokio::pin!(conn);
    tokio::select! {
        r = conn.as_mut() => {
            if let Err(e) = r {
                tracing::debug!(%peer, error = %e, "console: connection ended");
            }
        }
        _ = slot.ended() => {
            tracing::debug!(%peer, "console: connection closed (idle, or evicted for a newer one)");
        }
    }
}

/// The peer of the connection a request came on (a request extension).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Peer(pub(crate) std::net::SocketAddr);

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet(s: &Slot, ms: u64) {
        s.track.last_ms.store(0, Ordering::Relaxed);
        let now = s.track.epoch.elapsed().as_millis() as u64;
        s.track
            .last_ms
            .store(now.saturating_sub(ms), Ordering::Relaxed);
    }

    #[tokio::test(flavor = "current_thread")]
    async fn a_full_table_evicts_the_quietest_idle_connection_and_never_a_busy_one() {
        let t = Table::new(2, IDLE_TIMEOUT);
        let a = t.admit().expect("room");
        let b = t.admit().expect("room");
        quiet(&a, 900);
        quiet(&b, 2000);
        let busy = b.track.request();
        let c = t.admit().expect("a is evicted: b is quieter but busy");
        assert_eq!(t.evicted.load(Ordering::Relaxed), 1);
        assert_eq!(t.len(), 2);
        tokio::time::timeout(Duration::from_secs(10), a.ended())
            .await
            .expect("a is told to end");
        let _c_busy = c.track.request();
        assert!(t.admit().is_none(), "every connection is busy: refused");
        assert_eq!(t.refused.load(Ordering::Relaxed), 1);
        drop(busy);
        let d = t.admit();
        assert!(d.is_some(), "b is idle again and evicted");
        assert_eq!(t.len(), 2);
    }

    #[tokio::test(flavor = "current_thread")]
    async fn a_quiet_connection_ends_after_the_idle_timeout_but_not_while_busy() {
        let t = Table::new(4, Duration::from_millis(20));
        let a = t.admit().expect("room");
        let busy = a.track.request();
        quiet(&a, 1000);
        let r = tokio::time::timeout(Duration::from_millis(200), a.ended()).await;
        assert!(r.is_err(), "a request in progress keeps it open");
        drop(busy);
        tokio::time::timeout(Duration::from_secs(10), a.ended())
            .await
            .expect("idle: ended");
    }
}
