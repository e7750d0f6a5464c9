//! In-memory bus for tests: two endpoints joined by bounded, preallocated queues (std's
//! array-flavoured `sync_channel`, no allocation per frame).

use super::bus::{queue_recv, queue_send, queue_wait, Bus, BusError};
use super::frame::Frame;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

/// One end of an in-memory bus.
#[derive(Debug)]
pub struct MemoryBus {
    tx: SyncSender<Frame>,
    rx: Receiver<Frame>,
    name: &'static str,
    /// Frames dropped because the peer's queue was full.
    pub(crate) dropped: u64,
}

impl MemoryBus {
    /// Two connected endpoints, each queue holding `capacity` frames.
    pub fn pair(capacity: usize) -> (MemoryBus, MemoryBus) {
        let (ta, ra) = sync_channel(capacity);
        let (tb, rb) = sync_channel(capacity);
        (
            MemoryBus {
                tx: ta,
                rx: rb,
                name: "a",
                dropped: 0,
            },
            MemoryBus {
                tx: tb,
                rx: ra,
                name: "b",
                dropped: 0,
            },
        )
    }
}

impl Bus for MemoryBus {
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        queue_send(self.tx.try_send(*frame), &mut self.dropped)
    }
    fn recv(&mut self) -> Result<Option<Frame>, BusError> {
        queue_recv(self.rx.try_recv())
    }
    fn describe(&self) -> String {
        format!("memory:{}", self.name)
    }
    fn recv_timeout(&mut self, timeout: std::time::Duration) -> Result<Option<Frame>, BusError> {
        queue_wait(self.rx.recv_timeout(timeout))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_cross_in_order_and_a_full_queue_is_counted() {
        let (mut a, mut b) = MemoryBus::pair(2);
        for i in 0..3u32 {
            let r = a.send(&Frame::new(i, false, &[i as u8], 0));
            assert_eq!(r.is_ok(), i < 2);
        }
        assert_eq!(a.dropped, 1);
        assert_eq!(b.recv().unwrap().unwrap().id, 0);
        assert_eq!(b.recv().unwrap().unwrap().id, 1);
        assert_eq!(b.recv().unwrap(), None);
        drop(a);
        assert_eq!(b.recv(), Err(BusError::Closed));
    }
}
