//! The transport interface: frames in, frames out, never blocking the caller. Signals are
//! unknown here.

use super::frame::Frame;
use std::time::Duration;
use thiserror::Error;

/// A bus failure. Kept `Copy` (no strings) so the real-time path can handle it without
/// allocating; details go to the log from the non-real-time side.
#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum BusError {
    /// The transmit queue is full (SocketCAN ENOBUFS, a full client queue): frame dropped.
    #[error("transmit queue full: frame dropped")]
    TxFull,
    /// The interface is down or gone (errno in `.0`, 0 if none).
    #[error("bus down (errno {0})")]
    Down(i32),
    /// The other side of an in-process bus is gone.
    #[error("bus closed")]
    Closed,
    /// Any other OS error (errno).
    #[error("bus I/O error (errno {0})")]
    Io(i32),
}

/// A CAN bus endpoint.
pub trait Bus: Send {
    /// Queue one frame; never blocks.
    fn send(&mut self, frame: &Frame) -> Result<(), BusError>;
    /// Take one received frame if there is one; never blocks.
    fn recv(&mut self) -> Result<Option<Frame>, BusError>;
    /// A short description for logs (`socketcan:vcan0`, `socketcand:127.0.0.1:29536`, ...).
    fn describe(&self) -> String;

    /// Take one received frame that arrived no later than `not_after_ns` (CLOCK_MONOTONIC,
    /// [`super::frame::monotonic_ns`]); a later one stays queued for a later call. Never
    /// blocks. A bus that does not stamp arrivals treats every frame as on time.
    fn recv_until(&mut self, not_after_ns: u64) -> Result<Option<Frame>, BusError> {
        let _ = not_after_ns;
        self.recv()
    }

    /// Start a new read window (one plant tick): a bus with per-client read quotas resets
    /// them here.
    fn begin_read(&mut self) {}

    /// Whether connection `conn` of client `client` is still connected (a bus without
    /// clients: always). Called each tick for the commander: no allocation, no lock.
    fn peer_connected(&self, client: u16, conn: u32) -> bool {
        let _ = (client, conn);
        true
    }

    /// The loop's commander now (client number, connection serial), so a multi-client
    /// transport never evicts it to make room for another connection.
    fn set_commander(&mut self, who: Option<(u16, u32)>) {
        let _ = who;
    }

    /// Wait up to `timeout` for a frame (not for the real-time path: lockstep and
    /// controllers). The default polls every 50 us.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        let end = super::frame::monotonic_ns().saturating_add(timeout.as_nanos() as u64);
        loop {
            if let Some(f) = self.recv()? {
                return Ok(Some(f));
            }
            if super::frame::monotonic_ns() >= end {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_micros(50));
        }
    }
}

/// `try_send` on a bounded in-process queue as a bus send (a full queue is counted in `dropped`).
pub(crate) fn queue_send<T>(
    r: Result<(), std::sync::mpsc::TrySendError<T>>,
    dropped: &mut u64,
) -> Result<(), BusError> {
    match r {
        Ok(()) => Ok(()),
        Err(std::sync::mpsc::TrySendError::Full(_)) => {
            *dropped += 1;
            Err(BusError::TxFull)
        }
        Err(std::sync::mpsc::TrySendError::Disconnected(_)) => Err(BusError::Closed),
    }
}

/// `try_recv` on an in-process queue as a bus receive.
pub(crate) fn queue_recv(
    r: Result<Frame, std::sync::mpsc::TryRecvError>,
) -> Result<Option<Frame>, BusError> {
    match r {
        Ok(f) => Ok(Some(f)),
        Err(std::sync::mpsc::TryRecvError::Empty) => Ok(None),
        Err(std::sync::mpsc::TryRecvError::Disconnected) => Err(BusError::Closed),
    }
}

/// `recv_timeout` on an in-process queue as a waiting bus receive.
pub(crate) fn queue_wait(
    r: Result<Frame, std::sync::mpsc::RecvTimeoutError>,
) -> Result<Option<Frame>, BusError> {
    match r {
        Ok(f) => Ok(Some(f)),
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Ok(None),
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => Err(BusError::Closed),
    }
}
