//! The loop's live view for readers off the real-time thread (the operator console, the
//! status line): a sequence lock over atomic words. The loop writes a whole [`LiveView`]
//! without a lock, an allocation or a wait; a reader copies it and retries if the loop wrote
//! meanwhile, so it always gets one tick's consistent view, or nothing after a bounded number
//! of tries (it then reads again later; the loop is never held up by a reader).
//!
//! Every word is an `AtomicU64` (floats as their bit patterns), so the reader's racing copy
//! is data-race free in Rust's memory model and no `unsafe` is needed; the sequence number,
//! odd while a write is in progress, tells a torn copy from a good one.

use std::sync::atomic::{fence, AtomicU64, Ordering};

/// Supervision functions, events and expectations the view carries at most.
pub(crate) const FUNCTIONS: usize = crate::plant::hoist::supervision::FUNCTION_COUNT;
/// Scenario events in the view (later ones are not shown live).
pub(crate) const MAX_EVENTS: usize = 32;
/// Scenario expectations in the view.
pub(crate) const MAX_EXPECTS: usize = 32;
/// Per-rope entries of the view: two branches of [`crate::plant::MAX_ROPES`] ropes.
pub(crate) const ROPE_CELLS: usize = 2 * crate::plant::MAX_ROPES;
/// Operator injections the view names at once (the loop's live slots).
pub(crate) const LIVE_SLOTS: usize = super::action::LIVE_SLOTS;

/// Declares the view's fields once: the struct, its word count and its (de)serialisation to
/// words all follow from this list.
macro_rules! live_view {
    ($($(#[$doc:meta])* $name:ident: $ty:ident $([$n:expr])?,)+) => {
        /// One tick's live view of the loop (plain numbers; `Copy`). Its field names are
        /// the names everywhere downstream: the console's JSON and history rows serialise
        /// these fields under these names (NaN as `null`).
        #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
        pub struct LiveView {
            $($(#[$doc])* pub $name: live_view!(@ty $ty $([$n])?),)+
        }

        impl Default for LiveView {
            fn default() -> Self {
                Self { $($name: live_view!(@zero $ty $([$n])?),)+ }
            }
        }

        /// Words of a [`LiveView`].
        pub(crate) const WORDS: usize = 0 $(+ live_view!(@len $([$n])?))+;

        impl LiveView {
            fn write_words(&self, w: &mut [u64; WORDS]) {
                let mut i = 0;
                $(live_view!(@put self.$name, $ty, w, i $(, $n)?);)+
                debug_assert_eq!(i, WORDS);
            }
            fn from_words(w: &[u64; WORDS]) -> Self {
                let mut v = Self::default();
                let mut i = 0;
                $(live_view!(@get v.$name, $ty, w, i $(, $n)?);)+
                debug_assert_eq!(i, WORDS);
                v
            }
        }
    };
    (@ty f64) => { f64 };
    (@ty u64) => { u64 };
    (@ty f64 [$n:expr]) => { [f64; $n] };
    (@ty u64 [$n:expr]) => { [u64; $n] };
    (@zero f64) => { 0.0 };
    (@zero u64) => { 0 };
    (@zero f64 [$n:expr]) => { [0.0; $n] };
    (@zero u64 [$n:expr]) => { [0; $n] };
    (@len) => { 1 };
    (@len [$n:expr]) => { $n };
    (@put $f:expr, f64, $w:ident, $i:ident) => { $w[$i] = $f.to_bits(); $i += 1; };
    (@put $f:expr, u64, $w:ident, $i:ident) => { $w[$i] = $f; $i += 1; };
    (@put $f:expr, f64, $w:ident, $i:ident, $n:expr) => {
        for x in $f.iter() { $w[$i] = x.to_bits(); $i += 1; }
    };
    (@put $f:expr, u64, $w:ident, $i:ident, $n:expr) => {
        for x in $f.iter() { $w[$i] = *x; $i += 1; }
    };
    (@get $f:expr, f64, $w:ident, $i:ident) => { $f = f64::from_bits($w[$i]); $i += 1; };
    (@get $f:expr, u64, $w:ident, $i:ident) => { $f = $w[$i]; $i += 1; };
    (@get $f:expr, f64, $w:ident, $i:ident, $n:expr) => {
        for x in $f.iter_mut() { *x = f64::from_bits($w[$i]); $i += 1; }
    };
    (@get $f:expr, u64, $w:ident, $i:ident, $n:expr) => {
        for x in $f.iter_mut() { *x = $w[$i]; $i += 1; }
    };
}

live_view! {
    /// Ticks done.
    tick: u64,
    /// Plant time, s.
    t_s: f64,
    /// Cabin depths (truth), m.
    cabin_depth_m: f64[2],
    /// Cabin depths as the shaft position measurement sends them, m.
    sensed_depth_m: f64[2],
    /// Cabin velocities, m/s (positive down).
    cabin_velocity_m_s: f64[2],
    /// Tensions at the wheel, N.
    tension_drum_n: f64[2],
    /// Tensions at the cabins, N.
    tension_cabin_n: f64[2],
    /// A head-rope set: each rope's tension at the wheel, branch-major (`[b * 8 + i]`), N
    /// (0 beyond the set; for one rope, rope 1 is the branch).
    rope_tension_drum_n: f64[ROPE_CELLS],
    /// Each rope's tension at the conveyance, the same order, N.
    rope_tension_cabin_n: f64[ROPE_CELLS],
    /// Each rope's creep in its groove, m (`[i]`; 0 beyond the set).
    rope_creep_m: f64[crate::plant::MAX_ROPES],
    /// Elongation at the cabins, m.
    elongation_m: f64[2],
    /// Wheel speed, rad/s.
    drum_speed_rad_s: f64,
    /// Wheel angle, rad.
    drum_angle_rad: f64,
    /// Rope speed at the wheel, m/s.
    rope_speed_m_s: f64,
    /// Accumulated slip, m.
    slip_m: f64,
    /// The rope slips now (0/1).
    slipping: u64,
    /// Tension ratio across the wheel, -.
    traction_ratio: f64,
    /// Drive torque the controller commanded (before the safety chain), N m.
    commanded_torque_nm: f64,
    /// Drive torque demanded of the drive (after the safety chain), N m.
    drive_demand_nm: f64,
    /// Drive torque applied, N m.
    drive_torque_nm: f64,
    /// Safety-brake torque acting, N m.
    brake_torque_nm: f64,
    /// Supervision bits latched.
    supervision_latched: u64,
    /// Supervision conditions true now.
    supervision_active: u64,
    /// Per function: trips since the start.
    trip_count: u64[FUNCTIONS],
    /// Per function: time of its last trip, s (NaN: never).
    trip_t_s: f64[FUNCTIONS],
    /// Per function: the value that tripped it last.
    trip_value: f64[FUNCTIONS],
    /// Plant mode code (`PlantStatus.Mode`).
    mode: u64,
    /// Loop flags ([`super::flags::LoopFlag`] bits).
    flags: u64,
    /// Plant fault code (0 none, 1 numerical, 2 geometry, 3 bad input).
    plant_fault: u64,
    /// Latched drive enable (0/1).
    drive_enable: u64,
    /// The commanding client's number (0: none now).
    command_source: u64,
    /// The commanding client's connection serial (0: none now).
    command_conn: u64,
    /// Changes of command authority since the start (sessions begun and ended), count.
    commander_changes: u64,
    /// Valid commands applied since the start, count.
    commands_applied: u64,
    /// Command frames rejected since the start, count.
    frames_rejected: u64,
    /// Lateness of this tick, ns (0 in virtual time).
    late_ns: u64,
    /// Stalls since the start, count.
    stalls: u64,
    /// Longest stall, ns.
    max_stall_ns: u64,
    /// Catch-up ticks since the start, count.
    catch_up_ticks: u64,
    /// Faults in force now (plant faults of any origin and bus faults, each once), count.
    faults_active: u64,
    /// A CANopen run: 1 + the drive's CiA 402 state's index in the console info's
    /// `canopen.drive_states` (0: not a CANopen run).
    canopen_drive_state: u64,
    /// A CANopen run: 1 + the drive's NMT state's index in `canopen.nmt_states` (0: none).
    canopen_nmt: u64,
    /// A CANopen run: the drive's statusword 0x6041 as last published.
    canopen_statusword: u64,
    /// A CANopen run: the drive's error code 0x603F (0: no error).
    canopen_error_code: u64,
    /// The operator's injections in force: 1 + the kind's index in `rt::action::KINDS`
    /// (0: a free slot).
    live_kind: u64[LIVE_SLOTS],
    /// Their remaining time, s (NaN: until undone).
    live_left_s: f64[LIVE_SLOTS],
    /// Scenario events that fired: their plant time, s (NaN: not yet).
    event_t_s: f64[MAX_EVENTS],
    /// Scenario expectations: the value measured so far.
    expect_value: f64[MAX_EXPECTS],
    /// Scenario expectations: 0 pending, 1 pass so far, 2 failed.
    expect_state: u64[MAX_EXPECTS],
}

/// The cell the loop writes and readers copy.
pub struct SnapshotCell {
    seq: AtomicU64,
    words: Box<[AtomicU64; WORDS]>,
}

impl std::fmt::Debug for SnapshotCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SnapshotCell")
            .field("seq", &self.seq.load(Ordering::Relaxed))
            .finish()
    }
}

/// Tries of one read before it gives up (the loop wrote during every one).
pub(crate) const READ_TRIES: usize = 64;

impl SnapshotCell {
    /// A cell holding the default view, and its only writer.
    pub fn new() -> (SnapshotWriter, std::sync::Arc<SnapshotCell>) {
        let cell = std::sync::Arc::new(SnapshotCell {
            seq: AtomicU64::new(0),
            words: Box::new(std::array::from_fn(|_| AtomicU64::new(0))),
        });
        (SnapshotWriter { cell: cell.clone() }, cell)
    }

    /// A consistent copy of the latest view, or `None` if the loop wrote during each of
    /// [`READ_TRIES`] tries (read again later).
    pub(crate) fn read(&self) -> Option<LiveView> {
        let mut w = [0u64; WORDS];
        for _ in 0..READ_TRIES {
            let s1 = self.seq.load(Ordering::Acquire);
            if s1 & 1 == 1 {
                std::hint::spin_loop();
                continue;
            }
            for (d, s) in w.iter_mut().zip(self.words.iter()) {
                *d = s.load(Ordering::Relaxed);
            }
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s1 {
                return Some(LiveView::from_words(&w));
            }
        }
        None
    }

    /// Views published so far, count.
    pub(crate) fn published(&self) -> u64 {
        self.seq.load(Ordering::Acquire) / 2
    }
}

/// The loop's handle: the only way to write the cell (not `Clone`: one writer per cell, which
/// is what makes the sequence number meaningful).
#[derive(Debug)]
pub struct SnapshotWriter {
    cell: std::sync::Arc<SnapshotCell>,
}

impl SnapshotWriter {
    /// Publish `v` (wait-free: a fixed number of atomic stores; no allocation).
    pub(crate) fn publish(&mut self, v: &LiveView) {
        let c = &*self.cell;
        let mut w = [0u64; WORDS];
        v.write_words(&mut w);
        let s = c.seq.load(Ordering::Relaxed);
        c.seq.store(s.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        for (d, x) in c.words.iter().zip(w.iter()) {
            d.store(*x, Ordering::Relaxed);
        }
        c.seq.store(s.wrapping_add(2), Ordering::Release);
    }

    /// The cell (for readers).
    pub(crate) fn cell(&self) -> std::sync::Arc<SnapshotCell> {
        self.cell.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_round_trip_every_field() {
        let mut v = LiveView {
            tick: 7,
            t_s: 1.5,
            mode: 2,
            ..LiveView::default()
        };
        v.cabin_depth_m = [480.0, 480.5];
        v.trip_t_s[3] = f64::NAN;
        v.expect_state[31] = 2;
        let mut w = [0; WORDS];
        v.write_words(&mut w);
        let back = LiveView::from_words(&w);
        assert_eq!(back.tick, 7);
        assert_eq!(back.cabin_depth_m, [480.0, 480.5]);
        assert!(back.trip_t_s[3].is_nan());
        assert_eq!(back.expect_state[31], 2);
    }

    /// A reader racing a writer that writes views whose fields all equal the tick never sees
    /// a torn view (fields from two different ticks).
    #[test]
    fn a_reader_never_sees_a_torn_view() {
        let (mut w, cell) = SnapshotCell::new();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let s2 = stop.clone();
        let reader = std::thread::spawn(move || {
            let (mut ok, mut torn) = (0u64, 0u64);
            loop {
                let last = s2.load(Ordering::Acquire);
                if let Some(v) = cell.read() {
                    let t = v.tick as f64;
                    if v.t_s == t && v.cabin_depth_m == [t, t] && v.trip_value[7] == t {
                        ok += 1;
                    } else {
                        torn += 1;
                    }
                }
                if last {
                    break;
                }
            }
            (ok, torn)
        });
        for i in 0..300_000u64 {
            let t = i as f64;
            let mut v = LiveView {
                tick: i,
                t_s: t,
                cabin_depth_m: [t, t],
                ..LiveView::default()
            };
            v.trip_value = [t; FUNCTIONS];
            w.publish(&v);
        }
        stop.store(true, Ordering::Release);
        let (ok, torn) = reader.join().unwrap();
        assert_eq!(torn, 0, "{ok} good reads");
        assert!(ok > 0);
    }
}
