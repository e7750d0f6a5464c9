//! The HIL loop: the one place where the phases of a tick meet.
//!
//! read bus -> decode/check -> latch inputs -> step plant -> outputs -> encode due frames ->
//! write bus -> record -> stats. Physics always uses the fixed `dt`, never the measured period.

use super::busfault::BusFaults;
use super::io::{plant_frames, StatusFlags, Supervisor, PLANT_FRAMES};
use super::record::{Record, Recorder};
use super::sched::{now_ns, period_ns, wait_until};
use super::stats::{Counters, PhaseHists, SharedCounters, StatsPipe};
use crate::can::command::{CommandChecker, Reject};
use crate::can::{Bus, BusError, Frame};
use crate::config::{Config, HilConfig};
use crate::plant::faults::PlantFaultEvent;
use crate::plant::hoist::{self, Hoist, HoistState};
use crate::plant::{Input, Model, Outputs, PlantFault, State};
use crate::scenario::event::Action;
use crate::scenario::expect::Flag;
use crate::scenario::EventEngine;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Most frames read in one tick (the rest wait for the next tick).
pub const MAX_RX_PER_TICK: usize = 256;

/// A snapshot for the live status line (updated with `try_lock`, never waited on).
#[derive(Debug, Clone, Copy, Default)]
pub struct Snapshot {
    /// Latest outputs.
    pub out: Outputs,
    /// Plant mode code.
    pub mode: u8,
    /// Watchdog tripped.
    pub watchdog: bool,
    /// Latest supervision trip.
    pub last_trip: Option<crate::plant::supervision::Trip>,
}

/// Everything one tick touches.
pub struct HilLoop<B: Bus> {
    /// The plant model.
    pub model: Model,
    /// The plant state.
    pub state: State,
    /// Actuators, traction, sensors and supervision around the rope model.
    pub hoist: Hoist,
    /// Their state.
    pub hs: HoistState,
    /// Injected bus-side faults.
    pub faults: BusFaults,
    /// Scenario events, live injections and expectations.
    pub events: EventEngine,
    /// Live injections from `hoistsim inject` (see [`super::inject`]).
    pub inject_rx: Option<std::sync::mpsc::Receiver<super::inject::Injection>>,
    /// The bus.
    pub bus: B,
    /// Command checks.
    pub checker: CommandChecker,
    /// Latched command, watchdog, safe state.
    pub sup: Supervisor,
    /// HIL settings.
    pub hil: HilConfig,
    /// Counters.
    pub counters: SharedCounters,
    /// Histogram swap.
    pub pipe: StatsPipe,
    /// Recorder, if recording.
    pub recorder: Option<Recorder>,
    /// Publish every this many ticks.
    pub publish_every: u64,
    /// Trace every this many ticks.
    pub trace_every: u64,
    /// Live snapshot.
    pub snapshot: Arc<Mutex<Snapshot>>,
    flags: StatusFlags,
    frames: [Frame; PLANT_FRAMES],
    last_input: Option<Input>,
    last_rejected: [u64; 10],
}

impl<B: Bus> HilLoop<B> {
    /// Build the loop around `bus`.
    pub fn new(
        cfg: &Config,
        bus: B,
        counters: SharedCounters,
        pipe: StatsPipe,
        recorder: Option<Recorder>,
        publish_every: u64,
    ) -> Self {
        let model = Model::new(cfg);
        let mut state = model.initial_state();
        let hoist = Hoist::new(cfg, &model);
        let hs = HoistState::new(&hoist, &model, &mut state);
        let mut s = Self {
            hoist,
            hs,
            faults: BusFaults::new(cfg.sensors.seed),
            events: EventEngine::default(),
            inject_rx: None,
            checker: CommandChecker::new(cfg.hil.max_drive_torque_nm),
            model,
            state,
            bus,
            sup: Supervisor::default(),
            hil: cfg.hil.clone(),
            counters,
            pipe,
            recorder,
            publish_every: publish_every.max(1),
            trace_every: cfg.sim.trace_every as u64,
            snapshot: Arc::new(Mutex::new(Snapshot::default())),
            flags: StatusFlags::default(),
            frames: [Frame::default(); PLANT_FRAMES],
            last_input: None,
            last_rejected: [0; 10],
        };
        if let Some(r) = s.recorder.as_mut() {
            r.push(Record::Trace(s.state.out));
        }
        s
    }

    /// Handle one received frame (recorded as it arrived, then through the injected bus
    /// faults); true if it was a valid command.
    pub fn on_frame(&mut self, f: Frame) -> bool {
        Counters::add(&self.counters.frames_rx, 1);
        if let Some(r) = self.recorder.as_mut() {
            r.push(Record::Rx(f));
        }
        let (d0, c0) = (self.faults.dropped_rx, self.faults.corrupted);
        let seen = self.faults.on_rx(f, self.state.tick);
        Counters::add(
            &self.counters.injected_rx_dropped,
            self.faults.dropped_rx - d0,
        );
        Counters::add(
            &self.counters.injected_corrupted,
            self.faults.corrupted - c0,
        );
        match seen {
            Some(f) => self.accept(f),
            None => false,
        }
    }

    /// Check and apply a frame that got past the bus faults.
    fn accept(&mut self, f: Frame) -> bool {
        match self.checker.check(&f) {
            Ok(c) => {
                self.sup.command(&c);
                Counters::add(&self.counters.commands, 1);
                true
            }
            Err(r) => {
                self.reject(r);
                false
            }
        }
    }

    fn reject(&mut self, r: Reject) {
        Counters::add(&self.counters.rejected, 1);
        Counters::add(&self.counters.rejected_by_kind[r as usize], 1);
        self.flags.bad_input = true;
    }

    fn bus_error(&mut self, e: BusError) {
        match e {
            BusError::TxFull => {
                Counters::add(&self.counters.tx_dropped, 1);
                self.flags.tx_overflow = true;
            }
            _ => {
                Counters::add(&self.counters.bus_errors, 1);
                self.flags.bus_error = true;
            }
        }
    }

    /// Start of a tick: apply live injections, scenario events due now, and delayed frames
    /// now due. Returns true if a delayed valid command was released.
    pub fn pre_tick(&mut self) -> bool {
        let tick = self.state.tick;
        if let Some(rx) = self.inject_rx.as_ref() {
            while let Ok(inj) = rx.try_recv() {
                let d = inj.duration_s.map(|d| (d / self.model.dt_s).round() as u64);
                if !self.events.inject(inj.action, d, tick) {
                    Counters::add(&self.counters.injections_refused, 1);
                }
            }
        }
        let radius = self.hs.live.radius_m;
        let dt = self.model.dt_s;
        let t = self.state.t_s;
        let n = self.events.poll(tick, t, &self.state.out, dt, radius).len();
        for i in 0..n {
            let (a, on) = self.events.action_at(i);
            self.apply(a, on);
        }
        let mut got = false;
        while let Some(f) = self.faults.due(tick) {
            got |= self.accept(f);
        }
        got
    }

    /// Apply (or undo) one event action.
    pub fn apply(&mut self, a: Action, on: bool) {
        Counters::add(&self.counters.events_applied, 1);
        match a {
            Action::Plant(p) => {
                p.apply(&self.hoist, &self.model, &mut self.hs, on);
                if let Some(r) = self.recorder.as_mut() {
                    r.push(Record::Fault {
                        tick: self.state.tick + 1,
                        fault: p,
                        on,
                    });
                }
            }
            Action::CommandDrop { probability } => {
                self.faults.command_drop = if on { probability } else { 0.0 }
            }
            Action::CommandDelay { delay_s } => {
                self.faults.command_delay_ticks = if on {
                    ((delay_s / self.model.dt_s).round() as u32).max(1)
                } else {
                    0
                }
            }
            Action::CommandCorrupt => self.faults.command_corrupt = on,
            Action::PlantFrameDrop { probability } => {
                self.faults.plant_drop = if on { probability } else { 0.0 }
            }
            Action::BusOff => {
                self.faults.bus_off = on;
                self.flags.bus_error = true;
            }
            Action::ControllerSilence => self.faults.controller_silence = on,
            Action::EmergencyStop => {
                if on {
                    self.sup.emergency_stop();
                }
            }
        }
    }

    /// Flags an expectation can watch, now.
    pub fn flag_set(&self) -> u8 {
        let mut f = 0u8;
        let mut set = |x: Flag, on: bool| {
            if on {
                f |= x.bit();
            }
        };
        set(Flag::Watchdog, self.sup.watchdog_fault);
        set(Flag::EmergencyStop, self.sup.estop);
        set(Flag::SafeState, self.sup.safe);
        set(Flag::SafetyCircuit, self.sup.supervision_trip);
        set(
            Flag::NumericalFault,
            self.sup.fault == Some(PlantFault::Numerical),
        );
        set(Flag::PlantFault, self.sup.fault.is_some());
        set(Flag::BadInput, self.flags.bad_input);
        set(Flag::DrumHeld, self.state.out.drum_stuck);
        f
    }

    /// Read phase (real-time mode): take what has arrived, non-blocking.
    pub fn read_all(&mut self) {
        for _ in 0..MAX_RX_PER_TICK {
            match self.bus.recv() {
                Ok(Some(f)) => {
                    self.on_frame(f);
                }
                Ok(None) => break,
                Err(e) => {
                    self.bus_error(e);
                    break;
                }
            }
        }
    }

    /// Step and write phases; returns (step ns, write ns).
    pub fn step_and_publish(&mut self, force_publish: bool) -> (u64, u64) {
        let t1 = now_ns();
        if self.sup.tick(self.hil.watchdog_ticks) {
            Counters::add(&self.counters.watchdog_trips, 1);
        }
        if self.sup.recovered {
            self.sup.recovered = false;
            self.hs.sup.reset();
            if let Some(r) = self.recorder.as_mut() {
                r.push(Record::Reset {
                    tick: self.state.tick + 1,
                });
            }
        }
        let input = self.sup.input(&self.hil);
        if self.last_input != Some(input) {
            if let Some(r) = self.recorder.as_mut() {
                r.push(Record::Input {
                    tick: self.state.tick + 1,
                    input,
                });
            }
            self.last_input = Some(input);
        }
        advance_plant(
            &self.hoist,
            &self.model,
            &mut self.state,
            &mut self.hs,
            &input,
            &mut self.sup.fault,
        );
        Counters::add(&self.counters.ticks, 1);
        let new_trips = self.hs.sup.new_trips;
        if new_trips != 0 {
            Counters::add(
                &self.counters.supervision_trips,
                new_trips.count_ones() as u64,
            );
            if self.hs.sup.trip_request && !self.sup.supervision_trip {
                self.sup.trip_supervision();
                Counters::add(&self.counters.safety_circuit_trips, 1);
            }
        }
        let flags = self.flag_set();
        self.events
            .observe(&self.state.out, self.hs.live.radius_m, new_trips, flags);
        let t2 = now_ns();
        let tick = self.state.tick;
        if force_publish || tick % self.publish_every == 0 {
            let sat = plant_frames(
                &mut self.frames,
                &self.state.out,
                &self.sup,
                self.flags,
                tick,
                self.checker.rejected.total(),
                &input,
                &self.hs.sup,
                self.hs.faults_active > 0 || self.faults.any() || self.events.any_active(),
                self.hs.live.radius_m,
            );
            if sat > 0 {
                Counters::add(&self.counters.saturated_signals, sat as u64);
            }
            self.flags = StatusFlags {
                saturated: false,
                ..StatusFlags::default()
            };
            for i in 0..self.frames.len() {
                let f = self.frames[i];
                if !self.faults.on_tx() {
                    Counters::add(&self.counters.injected_tx_dropped, 1);
                    continue;
                }
                match self.bus.send(&f) {
                    Ok(()) => {
                        Counters::add(&self.counters.frames_tx, 1);
                        if let Some(r) = self.recorder.as_mut() {
                            r.push(Record::Tx(f));
                        }
                    }
                    Err(e) => self.bus_error(e),
                }
            }
            if let Ok(mut s) = self.snapshot.try_lock() {
                *s = Snapshot {
                    out: self.state.out,
                    mode: self.sup.mode() as u8,
                    watchdog: self.sup.watchdog_fault,
                    last_trip: self.hs.sup.last,
                };
            }
        }
        if tick % self.trace_every == 0 {
            if let Some(r) = self.recorder.as_mut() {
                r.push(Record::Trace(self.state.out));
            }
        }
        let t3 = now_ns();
        (t2 - t1, t3 - t2)
    }

    /// Publish only the status frame of the current state, without ticking (the lockstep
    /// presence beacon before the first command: a controller waits for it, so no command is
    /// sent before the plant listens; on SocketCAN such a frame would simply be lost).
    pub fn publish_status_only(&mut self) {
        let input = self.sup.input(&self.hil);
        plant_frames(
            &mut self.frames,
            &self.state.out,
            &self.sup,
            self.flags,
            self.state.tick,
            self.checker.rejected.total(),
            &input,
            &self.hs.sup,
            false,
            self.hs.live.radius_m,
        );
        let f = self.frames[PLANT_FRAMES - 1];
        match self.bus.send(&f) {
            Ok(()) => Counters::add(&self.counters.frames_tx, 1),
            Err(e) => self.bus_error(e),
        }
    }

    /// Rejection kinds that grew since the last call (for rate-limited logs off the RT thread).
    pub fn new_rejections(&mut self) -> [u64; 10] {
        let mut d = [0; 10];
        for (i, v) in self.checker.rejected.by_kind.iter().enumerate() {
            d[i] = v - self.last_rejected[i];
        }
        self.last_rejected = self.checker.rejected.by_kind;
        d
    }

    /// Finish: the last trace row and the end marker.
    pub fn finish(&mut self) {
        let tick = self.state.tick;
        if let Some(r) = self.recorder.as_mut() {
            if tick % self.trace_every != 0 {
                r.push(Record::Trace(self.state.out));
            }
            r.push(Record::End { ticks: tick });
        }
    }
}

/// One plant tick as the loop does it (shared with `replay`, so both take the same path): a
/// plant fault latches and freezes the state while the tick count goes on.
#[inline]
pub fn advance_plant(
    hoist: &Hoist,
    model: &Model,
    state: &mut State,
    hs: &mut HoistState,
    input: &Input,
    fault: &mut Option<PlantFault>,
) {
    if fault.is_none() {
        if let Err(f) = hoist::step(hoist, model, state, hs, input) {
            *fault = Some(f);
        }
    } else {
        state.tick += 1;
        state.t_s = model.dt_s * state.tick as f64;
        state.out.t_s = state.t_s;
    }
}

/// Apply a recorded plant fault (replay).
pub fn replay_fault(
    hoist: &Hoist,
    model: &Model,
    hs: &mut HoistState,
    f: &PlantFaultEvent,
    on: bool,
) {
    f.apply(hoist, model, hs, on);
}

/// When a run stops.
#[derive(Debug, Clone, Copy, Default)]
pub struct StopWhen {
    /// After this many ticks.
    pub max_ticks: Option<u64>,
    /// Once in the safe state with the drum held for this long (simulated s).
    pub safe_and_held_s: Option<f64>,
}

fn should_stop<B: Bus>(
    lp: &HilLoop<B>,
    stop: &AtomicBool,
    w: &StopWhen,
    held_since: &mut Option<f64>,
) -> bool {
    if stop.load(Ordering::Relaxed) {
        return true;
    }
    if w.max_ticks.is_some_and(|m| lp.state.tick >= m) {
        return true;
    }
    if let Some(h) = w.safe_and_held_s {
        let safe = lp.sup.safe || lp.sup.fault.is_some();
        if safe && lp.state.out.drum_stuck {
            let t0 = *held_since.get_or_insert(lp.state.t_s);
            return lp.state.t_s - t0 >= h;
        }
        *held_since = None;
    }
    false
}

/// Most missed deadlines the real-time loop catches up back to back after a stall (0.5 s at
/// 1 kHz, a burst of about 2 ms of computing); beyond that (a debugger, SIGSTOP) it skips ahead.
/// The host here stalls the VM for up to 150 ms now and then; with a 50-tick limit the
/// plant fell behind the controller's clock at those stalls, and the reference controller's
/// position loop answered with a torque step that slipped the rope (the 1-hour soak).
pub const MAX_CATCH_UP_TICKS: u64 = 500;

/// Real-time mode: absolute deadlines at `rate_hz`. Overrun policy: count the overrun, run the
/// missed ticks back to back (up to [`MAX_CATCH_UP_TICKS`]) so plant time keeps up with the
/// wall clock, and skip (and count) any further missed cycles.
pub fn run_realtime<B: Bus>(
    lp: &mut HilLoop<B>,
    rate_hz: f64,
    spin_ns: u64,
    stop: &AtomicBool,
    when: StopWhen,
) {
    let period = period_ns(rate_hz);
    // Spin at most a quarter period: a SCHED_FIFO thread that never sleeps (spin >= period,
    // e.g. 100 us at 10 kHz) is stopped by RT throttling for ~50 ms each second (measured).
    let spin_ns = spin_ns.min(period / 4);
    let mut next = now_ns() + period;
    let mut held = None;
    let publish_ticks = (rate_hz as u64).max(1); // swap histograms once per second
    loop {
        let late = wait_until(next, spin_ns);
        let t0 = now_ns();
        lp.pre_tick();
        lp.read_all();
        let read = now_ns() - t0;
        let (st, wr) = lp.step_and_publish(false);
        let h: &mut PhaseHists = &mut lp.pipe.cur;
        PhaseHists::record(&mut h.lateness, late);
        PhaseHists::record(&mut h.read, read);
        PhaseHists::record(&mut h.step, st);
        PhaseHists::record(&mut h.write, wr);
        if lp.state.tick % publish_ticks == 0 {
            lp.pipe.publish();
        }
        let end = now_ns();
        next += period;
        if end > next {
            // Deadlines already passed: run them back to back (a tick costs microseconds), so
            // the plant's time stays locked to the wall clock the controller lives on; a stall
            // longer than MAX_CATCH_UP_TICKS skips the rest (counted).
            let behind = (end - next) / period + 1;
            Counters::add(&lp.counters.overruns, 1);
            if behind > MAX_CATCH_UP_TICKS {
                let skip = behind - MAX_CATCH_UP_TICKS;
                Counters::add(&lp.counters.missed_cycles, skip);
                next += skip * period;
            }
            Counters::add(&lp.counters.catch_up_ticks, behind.min(MAX_CATCH_UP_TICKS));
        }
        if should_stop(lp, stop, &when, &mut held) {
            break;
        }
    }
    lp.pipe.publish();
}

/// How a lockstep run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockstepEnd {
    /// A stop condition was met.
    Stopped,
    /// The controller went silent: the watchdog tripped; continue in real time.
    Silence,
}

/// Lockstep (virtual-time) mode: one tick per valid command frame, every frame published each
/// tick with `PlantStatus` last. A result does not depend on machine load.
pub fn run_lockstep<B: Bus + RecvTimeout>(
    lp: &mut HilLoop<B>,
    stop: &AtomicBool,
    when: StopWhen,
) -> LockstepEnd {
    let silence = Duration::from_secs_f64(lp.hil.lockstep_silence_s);
    let mut held = None;
    loop {
        // Wait for one valid command; invalid frames are counted and skipped.
        let t0 = now_ns();
        let released = lp.pre_tick();
        let wait = if lp.sup.armed {
            silence
        } else {
            Duration::from_millis(100)
        };
        let got = released
            || loop {
                match lp.bus.recv_timeout(wait) {
                    Ok(Some(f)) => {
                        if lp.on_frame(f) {
                            break true;
                        }
                    }
                    Ok(None) => break false,
                    Err(e) => {
                        lp.bus_error(e);
                        if stop.load(Ordering::Relaxed) {
                            return LockstepEnd::Stopped;
                        }
                        std::thread::sleep(Duration::from_millis(1));
                    }
                }
                if stop.load(Ordering::Relaxed) {
                    return LockstepEnd::Stopped;
                }
            };
        if !got {
            if stop.load(Ordering::Relaxed) {
                return LockstepEnd::Stopped;
            }
            if lp.sup.armed {
                lp.sup.trip_watchdog();
                Counters::add(&lp.counters.watchdog_trips, 1);
                return LockstepEnd::Silence;
            }
            lp.publish_status_only(); // presence beacon while waiting for the first command
            continue;
        }
        let read = now_ns() - t0;
        // In lockstep the watchdog is wall-clock silence, not ticks.
        lp.sup.ticks_since_valid = 0;
        let (st, wr) = lp.step_and_publish(true);
        let h = &mut lp.pipe.cur;
        PhaseHists::record(&mut h.read, read);
        PhaseHists::record(&mut h.step, st);
        PhaseHists::record(&mut h.write, wr);
        if lp.state.tick % 1000 == 0 {
            lp.pipe.publish();
        }
        if should_stop(lp, stop, &when, &mut held) {
            lp.pipe.publish();
            return LockstepEnd::Stopped;
        }
    }
}

/// A bus that can wait for a frame.
pub trait RecvTimeout {
    /// Wait up to `timeout` for a frame.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError>;
}

impl RecvTimeout for crate::can::memory::MemoryBus {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        self.recv_wait(timeout)
    }
}

impl RecvTimeout for crate::can::socketcand::SocketcandBus {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        self.recv_wait(timeout)
    }
}

/// Poll-based waiting for buses without a blocking receive (SocketCAN here).
pub fn poll_recv_timeout<B: Bus>(
    bus: &mut B,
    timeout: Duration,
) -> Result<Option<Frame>, BusError> {
    let end = now_ns() + timeout.as_nanos() as u64;
    loop {
        if let Some(f) = bus.recv()? {
            return Ok(Some(f));
        }
        if now_ns() >= end {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_micros(50));
    }
}

/// Build the loop's `Config`-derived publish period: every tick in lockstep.
pub fn publish_every(cfg: &Config, lockstep: bool) -> u64 {
    if lockstep {
        1
    } else {
        cfg.hil.publish_every_ticks as u64
    }
}

/// Run the plant in lockstep with the reference controller in this process over an in-memory
/// bus, as fast as possible ("fast" mode for batch tests). Stops `after_done_ticks` ticks after
/// the controller finished its trip, or at `max_ticks`.
pub fn run_with_controller(
    lp: &mut HilLoop<crate::can::memory::MemoryBus>,
    ctrl_bus: &mut crate::can::memory::MemoryBus,
    ctrl: &mut crate::controller::RefController,
    after_done_ticks: u64,
    max_ticks: u64,
) {
    let mut done_at = None;
    while lp.state.tick < max_ticks {
        while let Ok(Some(f)) = ctrl_bus.recv() {
            ctrl.on_frame(&f);
        }
        if ctrl.done() {
            let d = *done_at.get_or_insert(lp.state.tick);
            if lp.state.tick >= d + after_done_ticks {
                break;
            }
        }
        tick_with_controller(lp, ctrl_bus, ctrl, true);
    }
    lp.pipe.publish();
}

/// One virtual-time tick with the in-process reference controller: it sends its command for
/// this tick (unless an injected `controller-silence` mutes it), then the plant ticks. The
/// controller reads the plant's frames before its next command (the caller's loop).
pub fn tick_with_controller(
    lp: &mut HilLoop<crate::can::memory::MemoryBus>,
    ctrl_bus: &mut crate::can::memory::MemoryBus,
    ctrl: &mut crate::controller::RefController,
    force_publish: bool,
) {
    let t_us = (lp.state.t_s * 1e6).round() as u64;
    let cmd = ctrl.command(t_us);
    if !lp.faults.controller_silence {
        let _ = ctrl_bus.send(&cmd);
    }
    lp.pre_tick();
    lp.read_all();
    lp.step_and_publish(force_publish);
}

impl RecvTimeout for crate::can::socketcand::client::SocketcandClient {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        self.recv_wait(timeout)
    }
}
