//! Faults injected on the bus side of the loop (never inside a transport, which knows no
//! faults): command frames dropped, delayed or corrupted, plant frames dropped, bus-off,
//! controller silence. Every frame a fault eats is counted; nothing vanishes silently.

use crate::can::Frame;
use crate::plant::hoist::sensors::SplitMix64;

/// Capacity of the delay line, frames (a longer backlog is dropped and counted).
pub(crate) const DELAY_SLOTS: usize = 256;

/// Bus-side faults in force and their counters.
#[derive(Debug, Clone)]
pub(crate) struct BusFaults {
    /// Probability that a received command frame is dropped (1 = all), -.
    pub(crate) command_drop: f64,
    /// Command frames are held this many ticks before the loop sees them.
    pub(crate) command_delay_ticks: u32,
    /// Received command frames get one bit flipped (their CRC then fails).
    pub(crate) command_corrupt: bool,
    /// Probability that a plant frame is not sent, -.
    pub(crate) plant_drop: f64,
    /// Bus-off: nothing is received or sent.
    pub(crate) bus_off: bool,
    /// The controller is silent (the in-process reference controller stops sending; on a
    /// real bus every received frame is dropped).
    pub(crate) controller_silence: bool,
    /// Frames dropped by these faults: received, sent.
    pub(crate) dropped_rx: u64,
    /// See `dropped_rx`.
    pub(crate) dropped_tx: u64,
    /// Frames corrupted.
    pub(crate) corrupted: u64,
    /// Frames delayed.
    pub(crate) delayed: u64,
    /// Delay-line overflows.
    pub(crate) delay_overflow: u64,
    rng: SplitMix64,
    line: [(u64, Frame); DELAY_SLOTS],
    line_len: usize,
}

impl BusFaults {
    /// No faults; `seed` drives the probabilistic drops.
    pub(crate) fn new(seed: u64) -> Self {
        Self {
            command_drop: 0.0,
            command_delay_ticks: 0,
            command_corrupt: false,
            plant_drop: 0.0,
            bus_off: false,
            controller_silence: false,
            dropped_rx: 0,
            dropped_tx: 0,
            corrupted: 0,
            delayed: 0,
            delay_overflow: 0,
            rng: SplitMix64::new(seed ^ 0xB05F_A017),
            line: [(0, Frame::default()); DELAY_SLOTS],
            line_len: 0,
        }
    }

    /// How many kinds of bus fault are in force.
    pub(crate) fn active_count(&self) -> u64 {
        [
            self.command_drop > 0.0,
            self.command_delay_ticks > 0,
            self.command_corrupt,
            self.plant_drop > 0.0,
            self.bus_off,
            self.controller_silence,
        ]
        .iter()
        .filter(|x| **x)
        .count() as u64
    }

    /// Any fault in force.
    pub(crate) fn any(&self) -> bool {
        self.command_drop > 0.0
            || self.command_delay_ticks > 0
            || self.command_corrupt
            || self.plant_drop > 0.0
            || self.bus_off
            || self.controller_silence
    }

    fn hit(&mut self, p: f64) -> bool {
        p >= 1.0 || (p > 0.0 && self.rng.uniform() <= p)
    }

    /// A received frame at `tick`: `Some` if the loop sees it now (maybe corrupted), `None`
    /// if dropped or delayed.
    pub(crate) fn on_rx(&mut self, mut f: Frame, tick: u64) -> Option<Frame> {
        if self.bus_off || self.controller_silence {
            self.dropped_rx += 1;
            return None;
        }
        let p = self.command_drop;
        if self.hit(p) {
            self.dropped_rx += 1;
            return None;
        }
        if self.command_corrupt && f.len > 0 {
            f.data[0] ^= 0x10;
            self.corrupted += 1;
        }
        if self.command_delay_ticks > 0 {
            if self.line_len < DELAY_SLOTS {
                self.line[self.line_len] = (tick + self.command_delay_ticks as u64, f);
                self.line_len += 1;
                self.delayed += 1;
            } else {
                self.delay_overflow += 1;
                self.dropped_rx += 1;
            }
            return None;
        }
        Some(f)
    }

    /// The next delayed frame due at `tick`, if any (in arrival order).
    pub(crate) fn due(&mut self, tick: u64) -> Option<Frame> {
        if self.line_len > 0 && self.line[0].0 <= tick {
            let f = self.line[0].1;
            self.line.copy_within(1..self.line_len, 0);
            self.line_len -= 1;
            return Some(f);
        }
        None
    }

    /// Should this plant frame be sent?
    pub(crate) fn on_tx(&mut self) -> bool {
        if self.bus_off {
            self.dropped_tx += 1;
            return false;
        }
        let p = self.plant_drop;
        if self.hit(p) {
            self.dropped_tx += 1;
            return false;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_line_releases_in_order_after_the_delay() {
        let mut b = BusFaults::new(1);
        b.command_delay_ticks = 3;
        let f = |i: u8| Frame::new(0x200, false, &[i], 0);
        assert!(b.on_rx(f(1), 10).is_none());
        assert!(b.on_rx(f(2), 11).is_none());
        assert!(b.due(12).is_none());
        assert_eq!(b.due(13).unwrap().data[0], 1);
        assert!(b.due(13).is_none());
        assert_eq!(b.due(14).unwrap().data[0], 2);
        assert_eq!(b.delayed, 2);
    }

    #[test]
    fn drops_and_corruption_are_counted() {
        let mut b = BusFaults::new(1);
        b.command_drop = 0.5;
        let mut seen = 0;
        for _ in 0..1000 {
            if b.on_rx(Frame::new(0x200, false, &[0; 8], 0), 0).is_some() {
                seen += 1;
            }
        }
        assert_eq!(seen + b.dropped_rx, 1000);
        assert!((400..600).contains(&seen), "{seen}");
        b.command_drop = 0.0;
        b.command_corrupt = true;
        assert_eq!(
            b.on_rx(Frame::new(0x200, false, &[0; 8], 0), 0)
                .unwrap()
                .data[0],
            0x10
        );
        b.bus_off = true;
        assert!(!b.on_tx());
        assert_eq!(b.dropped_tx, 1);
    }
}
