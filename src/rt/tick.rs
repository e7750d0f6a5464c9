//! The HIL loop's one tick: the only place where its stages meet.
//!
//! `actions -> read -> latch -> step -> supervise -> publish -> record -> stats`, each a
//! named function over the loop's private state. Physics always uses the fixed `dt`, never
//! the measured period. The drivers ([`super::realtime`], [`super::lockstep`],
//! [`super::virtual_time`]) differ only in how they wait and what they tell the tick in its
//! [`TickTime`]. After warm-up a tick allocates nothing, formats nothing and never blocks
//! (`tests/alloc/hil_alloc.rs`).

use super::action::{Action, ActionQueue, LiveActions, LIVE_SLOTS};
use super::action::{Injection, Outcome, Request};
use super::busfault::BusFaults;
use super::clock::Clock;
use super::flags::LoopFlag;
use super::frames::{frame_count, plant_frames, StatusFlags, StatusView, MAX_PLANT_FRAMES};
use super::hooks::{TickHooks, TickView};
use super::latch::{CommandLatch, Mode, SafeCause};
use super::log::{LoopEvent, LoopEventKind, LoopLog};
use super::pacer::{Stall, StallPolicy};
use super::record::{Record, Recorder};
use super::snapshot::{LiveView, SnapshotCell, SnapshotWriter};
use super::source::{Admit, Client, SessionEnd};
use super::stats::{Counters, PhaseHists, SharedCounters, StatsPipe};
use crate::can::canopen::profile::{PlantView, Trouble};
use crate::can::canopen::CanOpen;
use crate::can::command::{CommandChecker, Reject, RejectCounters};
use crate::can::{Bus, BusError, Frame};
use crate::model::settings::LoopSettings;
use crate::plant::hoist::{HoistData, HoistParams};
use crate::plant::{Data, Input, Model, Outputs, PlantFault};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::Duration;

/// How a tick reads its frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Read {
    /// Real time: every frame that arrived by this monotonic time (ns), up to the per-tick cap.
    UpTo(u64),
    /// Virtual time: everything queued now.
    All,
    /// Lockstep: wait up to this long for one valid command (invalid frames are counted and
    /// skipped); without one the tick ends after reading ([`TickOutcome::NoCommand`]).
    OneCommand(Duration),
}

/// What the driver tells the tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickTime {
    /// How to read.
    pub read: Read,
    /// Listening time the watchdog credits if no valid command arrives, ns.
    pub listened_ns: u64,
    /// Wake-up lateness (real time only), ns.
    pub late_ns: Option<u64>,
    /// A catch-up tick.
    pub catch_up: bool,
    /// Deadlines skipped before it.
    pub skipped: u64,
    /// The loop just woke from this stall.
    pub stall: Option<Stall>,
    /// Publish every plant frame this tick (lockstep), whatever the publish period.
    pub force_publish: bool,
}

impl TickTime {
    /// A virtual-time tick of `period_ns` (the watchdog credits the period).
    pub fn virtual_time(period_ns: u64, force_publish: bool) -> Self {
        Self {
            read: Read::All,
            listened_ns: period_ns,
            late_ns: None,
            catch_up: false,
            skipped: 0,
            stall: None,
            force_publish,
        }
    }
}

/// How a tick ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickOutcome {
    /// The plant stepped.
    Stepped,
    /// Lockstep: no valid command came in time; nothing stepped.
    NoCommand,
}

/// Most frames read in one tick (the rest wait for the next tick).
pub(crate) const MAX_RX_PER_TICK: usize = 256;

/// Everything one tick touches (private: callers read accessors or reports).
pub struct HilLoop<B: Bus, H: TickHooks> {
    model: Model,
    data: Data,
    faults: BusFaults,
    hooks: H,
    live: LiveActions,
    actions: ActionQueue,
    inject_rx: Option<(
        std::sync::mpsc::Receiver<Injection>,
        Arc<super::action::InjectionAcks>,
    )>,
    bus: B,
    checker: CommandChecker,
    source: super::source::CommandArbiter,
    latch: CommandLatch,
    settings: LoopSettings,
    counters: SharedCounters,
    pipe: StatsPipe,
    recorder: Option<Recorder>,
    snapshot: SnapshotWriter,
    /// Lateness of the last tick, ns (for the live view).
    last_late_ns: u64,
    log: LoopLog,
    flags: StatusFlags,
    frames: [Frame; MAX_PLANT_FRAMES],
    last_input: Option<Input>,
    last_mode: Mode,
    /// Ticks the TimingDegraded bit stays up after a stall.
    degraded_until: u64,
    /// In the untimed rest after a lockstep controller left: the inputs seen when it began
    /// ([`Self::inputs_seen`]; any input since makes the rest timed; `lockstep`'s module text).
    untimed_rest_rx: Option<u64>,
    /// Arrival of the last valid command, ns (its stamp, or the tick's time when unstamped).
    last_command_ns: Option<u64>,
    got_command: bool,
    phase_t0: u64,
    /// The CANopen profile, when it is the codec (the DBC's checker and frames otherwise).
    canopen: Option<Box<CanOpen>>,
    /// CANopen frames drained for sending.
    co_out: [Frame; CO_OUT],
}

/// Most CANopen frames sent in one drain (the rest wait in the nodes' queues).
const CO_OUT: usize = 48;

impl<B: Bus, H: TickHooks> std::fmt::Debug for HilLoop<B, H> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HilLoop")
            .field("bus", &self.bus.describe())
            .field("model", &self.model.label())
            .field("tick", &self.data.tick)
            .field("mode", &self.last_mode)
            .finish_non_exhaustive()
    }
}

impl<B: Bus, H: TickHooks> HilLoop<B, H> {
    /// Build the loop around `bus` (the only allocations of the loop's life).
    pub fn new(
        model: Model,
        settings: LoopSettings,
        bus: B,
        hooks: H,
        counters: SharedCounters,
        pipe: StatsPipe,
        recorder: Option<Recorder>,
    ) -> Self {
        let data = Data::new(&model);
        let actions = ActionQueue::new(hooks.max_actions_per_tick() + 2 * LIVE_SLOTS + 16);
        let mut s = Self {
            faults: BusFaults::new(settings.fault_seed),
            hooks,
            live: LiveActions::default(),
            actions,
            inject_rx: None,
            checker: CommandChecker::with_alive_delta(
                settings.max_drive_torque_nm,
                settings.max_alive_delta,
            ),
            source: super::source::CommandArbiter::new(settings.fixed_source),
            model,
            data,
            bus,
            latch: CommandLatch::default(),
            settings,
            counters,
            pipe,
            recorder,
            snapshot: SnapshotCell::new().0,
            last_late_ns: 0,
            log: LoopLog::default(),
            flags: StatusFlags::default(),
            frames: [Frame::default(); MAX_PLANT_FRAMES],
            last_input: None,
            last_mode: Mode::Ready,
            degraded_until: 0,
            untimed_rest_rx: None,
            last_command_ns: None,
            got_command: false,
            phase_t0: 0,
            canopen: settings.canopen.map(|c| Box::new(CanOpen::new(c))),
            co_out: [Frame::default(); CO_OUT],
        };
        if let Some(r) = s.recorder.as_mut() {
            r.push(Record::Trace(s.data.out));
        }
        s
    }

    /// Record from now on (before the first tick): the initial trace row goes first.
    pub(crate) fn record_into(&mut self, mut r: Recorder) {
        r.push(Record::Trace(self.data.out));
        self.recorder = Some(r);
    }

    /// Take live injections from this channel and acknowledge each (applied or refused).
    pub fn set_injections(
        &mut self,
        rx: std::sync::mpsc::Receiver<Injection>,
        acks: Arc<super::action::InjectionAcks>,
    ) {
        self.inject_rx = Some((rx, acks));
    }

    /// One tick. See the module documentation for the stages.
    pub fn tick(&mut self, t: &TickTime, clock: &impl Clock) -> TickOutcome {
        self.phase_t0 = clock.now_ns();
        let released = self.actions();
        if !self.read(t, released, clock) {
            return TickOutcome::NoCommand;
        }
        let t1 = clock.now_ns();
        self.latch(t);
        self.step();
        self.supervise();
        let t2 = clock.now_ns();
        self.publish(t.force_publish);
        self.record();
        let t3 = clock.now_ns();
        self.stats(t, [t1 - self.phase_t0, t2 - t1, t3 - t2]);
        TickOutcome::Stepped
    }

    // ---- stages ---------------------------------------------------------------------

    /// Live injections, hook actions due now, undos, and delayed frames now due. Returns
    /// true if a delayed valid command was released.
    fn actions(&mut self) -> bool {
        let tick = self.data.tick;
        self.actions.clear();
        if let Some((rx, acks)) = self.inject_rx.take() {
            while let Ok(inj) = rx.try_recv() {
                let (outcome, undone) = self.operator(&inj, tick);
                if !outcome.applied() {
                    Counters::add(&self.counters.injections_refused, 1);
                }
                acks.record(inj.seq, outcome);
                self.event(LoopEventKind::Operator {
                    request: inj.request,
                    outcome,
                    origin: inj.origin,
                    undone,
                });
            }
            self.inject_rx = Some((rx, acks));
        }
        self.live.due(&mut self.actions, tick);
        let view = TickView {
            tick,
            t_s: self.data.t_s,
            dt_s: self.model.dt_s,
            out: &self.data.out,
            radius_m: self.data.hoist.live.radius_m,
        };
        self.hooks.due(&view, &mut self.actions);
        for i in 0..self.actions.as_slice().len() {
            let (a, on) = self.actions.as_slice()[i];
            self.apply(a, on);
        }
        let mut got = false;
        while let Some(f) = self.faults.due(tick) {
            got |= self.accept(f);
        }
        got
    }

    /// One operator request: queued for this tick's actions, or (a claim) applied to the
    /// arbiter now. Returns what was done and, for an undo, how many injections it ended.
    fn operator(&mut self, inj: &Injection, tick: u64) -> (Outcome, u16) {
        match inj.request {
            Request::Start { action, .. } => {
                let d = inj.duration_ticks(self.model.dt_s);
                (self.live.inject(&mut self.actions, action, d, tick), 0)
            }
            Request::Undo { kind } => match self.live.undo(&mut self.actions, kind) {
                0 => (Outcome::NothingToUndo, 0),
                n => (Outcome::Applied, n.min(u16::MAX as usize) as u16),
            },
            Request::Claim { client } => match self.source.claim(client) {
                Err(_) => (Outcome::ClaimRefused, 0),
                Ok(ended) => {
                    if let Some(c) = ended {
                        self.session_ended(c, SessionEnd::Claimed);
                        if !self.is_safe() && self.latch.armed {
                            self.latch.handover();
                        }
                    }
                    (Outcome::Applied, 0)
                }
            },
        }
    }

    /// The commander's session ended: audited, and the transport told.
    fn session_ended(&mut self, c: Client, why: SessionEnd) {
        Counters::add(&self.counters.command_source_changes, 1);
        self.counters
            .command_source
            .store(0, std::sync::atomic::Ordering::Relaxed);
        self.bus.set_commander(None);
        self.event(LoopEventKind::CommanderLost { client: c, why });
    }

    /// Frames in, through the injected bus faults, checked and counted. False only for a
    /// lockstep tick that got no valid command.
    fn read(&mut self, t: &TickTime, released: bool, clock: &impl Clock) -> bool {
        self.got_command = released;
        self.bus.begin_read();
        match t.read {
            Read::UpTo(limit) => self.read_available(limit),
            Read::All => self.read_available(u64::MAX),
            Read::OneCommand(wait) => {
                if released {
                    return true;
                }
                loop {
                    match self.bus.recv_timeout(wait) {
                        Ok(Some(f)) => {
                            if self.on_frame(f, clock.now_ns()) {
                                return true;
                            }
                        }
                        Ok(None) => return false,
                        Err(e) => {
                            self.bus_error(e);
                            return false;
                        }
                    }
                }
            }
        }
        true
    }

    fn read_available(&mut self, not_after_ns: u64) {
        for _ in 0..MAX_RX_PER_TICK {
            match self.bus.recv_until(not_after_ns) {
                Ok(Some(f)) => {
                    let at = if not_after_ns == u64::MAX {
                        0
                    } else {
                        not_after_ns
                    };
                    self.on_frame(f, at);
                }
                Ok(None) => break,
                Err(e) => {
                    self.bus_error(e);
                    break;
                }
            }
        }
    }

    /// Commands latched; the watchdog credited with this tick's listening time; recovery;
    /// a stall flagged (and, under policy `trip`, the safety circuit opened).
    fn latch(&mut self, t: &TickTime) {
        if self
            .untimed_rest_rx
            .is_some_and(|seen| self.inputs_seen() != seen)
        {
            self.time_the_rest();
        }
        if let Some(s) = t.stall {
            let c = &self.counters;
            let (stalls, longest) = if self.untimed_rest_rx.is_some() {
                (&c.tail_stalls, &c.tail_max_stall_ns)
            } else {
                (&c.stalls, &c.max_stall_ns)
            };
            Counters::add(stalls, 1);
            Counters::max(longest, s.ns);
            Counters::add(&self.counters.paused_ns, s.paused_ns);
            self.degraded_until = self.data.tick + 1 + self.settings.timing_hold_ticks;
            self.event(LoopEventKind::Stall { ns: s.ns });
            if self.settings.stall_policy == StallPolicy::Trip && !self.latch.stall_trip {
                self.latch.trip_stall();
            }
        }
        if let Some(c) = self.source.current() {
            if !self.bus.peer_connected(c.number, c.conn) {
                // The commander's connection is gone: the watchdog takes over at once, as
                // for silence; a new commander must claim authority.
                self.source.end_session();
                self.session_ended(c, SessionEnd::Disconnected);
                if !self.latch.watchdog_fault && self.latch.armed {
                    self.latch.trip_watchdog();
                    Counters::add(&self.counters.watchdog_trips, 1);
                }
            }
        }
        if let Some(co) = self.canopen.as_mut() {
            let now_us = (self.data.tick + 1) * self.settings.period_ns / 1000;
            if co.advance(now_us) {
                // The master's heartbeat is lost: the drive faulted (EMCY 0x8130) and the
                // watchdog policy applies, as for silence.
                self.trip_watchdog();
            }
            self.flush_canopen();
        }
        if !self.got_command && self.latch.listen(t.listened_ns, self.settings.watchdog_ns) {
            Counters::add(&self.counters.watchdog_trips, 1);
            if let Some(c) = self.source.end_session() {
                self.session_ended(c, SessionEnd::Silent);
            }
        }
        if self.latch.recovered {
            self.latch.recovered = false;
            self.data.hoist.sup.reset();
            if let Some(r) = self.recorder.as_mut() {
                r.push(Record::Reset {
                    tick: self.data.tick + 1,
                });
            }
        }
    }

    /// `plant::step` with the latched input (recorded when it changes).
    fn step(&mut self) {
        let input = self.input();
        if self.last_input != Some(input) {
            if let Some(r) = self.recorder.as_mut() {
                r.push(Record::Input {
                    tick: self.data.tick + 1,
                    input,
                });
            }
            self.last_input = Some(input);
        }
        advance_plant(&self.model, &mut self.data, &input);
        Counters::add(&self.counters.ticks, 1);
    }

    /// Supervision trips routed to the safe state; mode changes logged; the hooks observe.
    fn supervise(&mut self) {
        let new_trips = self.data.hoist.sup.new_trips;
        if new_trips != 0 {
            Counters::add(
                &self.counters.supervision_trips,
                new_trips.count_ones() as u64,
            );
            if let Some(tr) = self.data.hoist.sup.last {
                self.event(LoopEventKind::SupervisionTrip {
                    function: tr.function,
                    value: tr.value,
                });
            }
            if self.data.hoist.sup.trip_request && !self.latch.supervision_trip {
                self.latch.trip_supervision();
                Counters::add(&self.counters.safety_circuit_trips, 1);
            }
        }
        let w = &self.data.hoist.wheel;
        if w.rope_over_new {
            let (i, ratio) = w.rope_worst;
            self.event(LoopEventKind::RopeCapstan {
                rope: i + 1,
                ratio,
                limit: self.model.hoist.traction.e_static,
            });
        }
        self.mode_event();
        let flags = self.flag_set();
        let view = TickView {
            tick: self.data.tick,
            t_s: self.data.t_s,
            dt_s: self.model.dt_s,
            out: &self.data.out,
            radius_m: self.data.hoist.live.radius_m,
        };
        self.hooks.observe(&view, new_trips, flags);
    }

    /// A change of the plant mode, logged with its cause.
    fn mode_event(&mut self) {
        let mode = self.mode();
        if mode != self.last_mode {
            self.last_mode = mode;
            self.event(LoopEventKind::Mode {
                mode,
                cause: self.latch.cause,
                fault: self.data.fault,
                parked: !self.latch.enable && !self.latch.brake_release,
            });
        }
    }

    /// Encode the due plant frames and write them; the live snapshot.
    fn publish(&mut self, force: bool) {
        let tick = self.data.tick;
        if self.canopen.is_some() {
            // CANopen: every tick (TPDOs follow the SYNCs, heartbeats and event timers
            // plant time); the live view at the publish rate.
            self.publish_canopen();
            if force || tick.is_multiple_of(self.settings.publish_every) {
                self.publish_view();
            }
            return;
        }
        if !(force || tick.is_multiple_of(self.settings.publish_every)) {
            return;
        }
        self.flags.timing_degraded = tick < self.degraded_until;
        let input = self.last_input.unwrap_or_else(|| self.input());
        let injected = self.data.hoist.faults_active > 0
            || self.faults.any()
            || self.live.any_active()
            || self.hooks.any_active();
        let sat = self.encode_frames(&input, injected);
        if sat > 0 {
            Counters::add(&self.counters.saturated_signals, sat as u64);
        }
        self.flags = StatusFlags::default();
        for i in 0..frame_count(self.model.params.rope_count) {
            let f = self.frames[i];
            self.send_frame(f);
        }
        self.publish_view();
    }

    /// The CANopen nodes see this tick's plant: process objects, a new trouble's EMCY, the
    /// TPDOs of a SYNC, heartbeats; then their frames go out.
    fn publish_canopen(&mut self) {
        let o = &self.data.out;
        let s = &o.hoist.sensed;
        let trouble = match self.data.fault {
            Some(PlantFault::Numerical) | Some(PlantFault::BadInput) => Some(Trouble::Numerical),
            Some(PlantFault::GeometryLimit) => Some(Trouble::Geometry),
            None if self.latch.safe => match self.latch.cause {
                Some(SafeCause::Watchdog) => Some(Trouble::Watchdog),
                Some(SafeCause::Supervision) => Some(Trouble::Supervision(
                    self.data.hoist.sup.last.map_or(0, |t| t.function as u8 + 1),
                )),
                Some(SafeCause::ShaftEmergencyStop) => Some(Trouble::ShaftEmergencyStop),
                Some(SafeCause::Stall) => Some(Trouble::Stall),
                Some(SafeCause::Handover) => Some(Trouble::Handover),
                Some(SafeCause::CommandedEmergencyStop) | None => None,
            },
            None => None,
        };
        let view = PlantView {
            now_us: self.data.tick * self.settings.period_ns / 1000,
            drum_count: s.encoder_count,
            drum_speed_rad_s: o.drum_speed_rad_s,
            torque_nm: o.drive_torque_nm,
            cabin_depth_m: s.cabin_depth_m,
            cabin_speed_m_s: [o.cabin[0].velocity_m_s, o.cabin[1].velocity_m_s],
            tension_n: s.tension_n,
            rope_tension_n: s.rope_tension_n,
            trouble,
            fault_clearable: self.data.fault.is_none(),
        };
        if let Some(co) = self.canopen.as_mut() {
            let sat = co.publish(&view);
            if sat > 0 {
                Counters::add(&self.counters.saturated_signals, sat as u64);
            }
        }
        self.flush_canopen();
    }

    /// Send every frame the CANopen nodes queued (SDO answers at once, in any driver).
    fn flush_canopen(&mut self) {
        let t_us = self.data.tick * self.settings.period_ns / 1000;
        loop {
            let n = match self.canopen.as_mut() {
                Some(co) => co.drain(&mut self.co_out, t_us),
                None => 0,
            };
            for i in 0..n {
                let f = self.co_out[i];
                self.send_frame(f);
            }
            if n < CO_OUT {
                break;
            }
        }
    }

    /// One plant frame through the injected bus faults onto the bus, counted and recorded.
    fn send_frame(&mut self, f: Frame) {
        if !self.faults.on_tx() {
            Counters::add(&self.counters.injected_tx_dropped, 1);
            return;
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

    /// Every plant frame of the current state into `self.frames`; returns the signals sent
    /// at a DBC limit.
    fn encode_frames(&mut self, input: &Input, injected: bool) -> u32 {
        plant_frames(
            &mut self.frames,
            self.model.params.rope_count,
            &self.data.out,
            StatusView {
                latch: &self.latch,
                fault: self.data.fault,
                flags: self.flags,
            },
            self.data.tick,
            self.checker.rejected.total(),
            input,
            &self.data.hoist.sup,
            injected,
            self.data.hoist.live.radius_m,
        )
    }

    /// The live view for readers off the thread (console, status line): lock-free, no
    /// allocation ([`super::snapshot`]).
    fn publish_view(&mut self) {
        let o = &self.data.out;
        let h = &self.data.hoist;
        let mut v = LiveView {
            tick: self.data.tick,
            t_s: self.data.t_s,
            cabin_depth_m: [o.cabin[0].depth_m, o.cabin[1].depth_m],
            sensed_depth_m: o.hoist.sensed.cabin_depth_m,
            cabin_velocity_m_s: [o.cabin[0].velocity_m_s, o.cabin[1].velocity_m_s],
            tension_drum_n: [o.branch[0].tension_drum_n, o.branch[1].tension_drum_n],
            tension_cabin_n: [o.branch[0].tension_cabin_n, o.branch[1].tension_cabin_n],
            rope_tension_drum_n: std::array::from_fn(|j| {
                o.rope_tension_n[j / crate::plant::MAX_ROPES][j % crate::plant::MAX_ROPES][0]
            }),
            rope_tension_cabin_n: std::array::from_fn(|j| {
                o.rope_tension_n[j / crate::plant::MAX_ROPES][j % crate::plant::MAX_ROPES][1]
            }),
            rope_creep_m: o.rope_creep_m,
            elongation_m: [o.branch[0].elongation_m, o.branch[1].elongation_m],
            drum_speed_rad_s: o.drum_speed_rad_s,
            drum_angle_rad: o.drum_angle_rad,
            rope_speed_m_s: o.hoist.rope_speed_m_s,
            slip_m: o.hoist.slip_m,
            slipping: o.hoist.slipping as u64,
            traction_ratio: o.hoist.traction_ratio,
            commanded_torque_nm: o.hoist.commanded_torque_nm,
            drive_demand_nm: o.hoist.drive_demand_nm,
            drive_torque_nm: o.drive_torque_nm,
            brake_torque_nm: o.hoist.brake_torque_nm,
            supervision_latched: h.sup.latched as u64,
            supervision_active: h.sup.active as u64,
            mode: self.mode() as u64,
            flags: self.flag_set() as u64,
            plant_fault: match self.data.fault {
                None => 0,
                Some(PlantFault::Numerical) => 1,
                Some(PlantFault::GeometryLimit) => 2,
                Some(PlantFault::BadInput) => 3,
            },
            drive_enable: super::frames::drive_enabled(
                &self.last_input.unwrap_or_else(|| self.input()),
                &self.latch,
                self.mode(),
            ) as u64,
            command_source: self.source.current().map_or(0, |c| c.number as u64),
            command_conn: self.source.current().map_or(0, |c| c.conn as u64),
            commander_changes: Counters::get(&self.counters.command_source_changes),
            commands_applied: Counters::get(&self.counters.commands),
            frames_rejected: self.checker.rejected.total(),
            late_ns: self.last_late_ns,
            stalls: Counters::get(&self.counters.stalls),
            max_stall_ns: Counters::get(&self.counters.max_stall_ns),
            catch_up_ticks: Counters::get(&self.counters.catch_up_ticks),
            faults_active: h.faults_active as u64 + self.faults.active_count(),
            ..LiveView::default()
        };
        if let Some(co) = &self.canopen {
            let d = co.drive_live();
            v.canopen_drive_state = 1 + d.state as u64;
            v.canopen_nmt = 1 + d.nmt as u64;
            v.canopen_statusword = d.statusword as u64;
            v.canopen_error_code = d.error_code as u64;
        }
        for f in 0..crate::rt::snapshot::FUNCTIONS {
            v.trip_count[f] = h.sup.counts[f];
            let last = h.sup.last_of[f];
            v.trip_t_s[f] = last.map_or(f64::NAN, |t| t.t_s);
            v.trip_value[f] = last.map_or(f64::NAN, |t| t.value);
        }
        v.event_t_s = [f64::NAN; crate::rt::snapshot::MAX_EVENTS];
        v.live_left_s = [f64::NAN; crate::rt::snapshot::LIVE_SLOTS];
        for (i, l) in self
            .live
            .active()
            .enumerate()
            .take(crate::rt::snapshot::LIVE_SLOTS)
        {
            v.live_kind[i] = 1 + l.action.kind_index() as u64;
            if l.end_tick != u64::MAX {
                v.live_left_s[i] =
                    l.end_tick.saturating_sub(self.data.tick) as f64 * self.model.dt_s;
            }
        }
        self.hooks.live(&mut v);
        self.snapshot.publish(&v);
    }

    /// The trace row of this tick, if traced.
    fn record(&mut self) {
        if self.data.tick.is_multiple_of(self.settings.trace_every) {
            if let Some(r) = self.recorder.as_mut() {
                r.push(Record::Trace(self.data.out));
            }
        }
    }

    /// Phase and lateness histograms and pacing counters; the histograms are handed off the
    /// thread once a second of ticks.
    fn stats(&mut self, t: &TickTime, phases_ns: [u64; 3]) {
        let h: &mut PhaseHists = &mut self.pipe.cur;
        if let Some(l) = t.late_ns {
            PhaseHists::record(&mut h.lateness, l);
        }
        self.last_late_ns = t.late_ns.unwrap_or(0);
        PhaseHists::record(&mut h.read, phases_ns[0]);
        PhaseHists::record(&mut h.step, phases_ns[1]);
        PhaseHists::record(&mut h.write, phases_ns[2]);
        PhaseHists::record(&mut h.tick, phases_ns[0] + phases_ns[1] + phases_ns[2]);
        if t.catch_up {
            Counters::add(&self.counters.catch_up_ticks, 1);
        }
        if t.skipped > 0 {
            let missed = if self.untimed_rest_rx.is_some() {
                &self.counters.tail_missed_cycles
            } else {
                &self.counters.missed_cycles
            };
            Counters::add(missed, t.skipped);
        }
        if self.data.tick.is_multiple_of(self.settings.swap_every) {
            self.pipe.publish();
        }
    }

    // ---- frames -----------------------------------------------------------------------

    /// Handle one received frame (recorded as it arrived, then through the injected bus
    /// faults); true if it was a valid command. `tick_ns`: the tick's time, for frames
    /// without an arrival stamp (0 = unknown: no command-gap statistics).
    fn on_frame(&mut self, f: Frame, tick_ns: u64) -> bool {
        Counters::add(&self.counters.frames_rx, 1);
        if let Some(r) = self.recorder.as_mut() {
            r.push(Record::Rx(f));
        }
        let (d0, c0) = (self.faults.dropped_rx, self.faults.corrupted);
        let seen = self.faults.on_rx(f, self.data.tick);
        Counters::add(
            &self.counters.injected_rx_dropped,
            self.faults.dropped_rx - d0,
        );
        Counters::add(
            &self.counters.injected_corrupted,
            self.faults.corrupted - c0,
        );
        match seen {
            Some(f) => {
                let ok = self.accept(f);
                if ok {
                    let at = if f.rx_ns != 0 { f.rx_ns } else { tick_ns };
                    if at != 0 {
                        if let Some(prev) = self.last_command_ns {
                            PhaseHists::record(
                                &mut self.pipe.cur.command_gap,
                                at.saturating_sub(prev),
                            );
                        }
                        self.last_command_ns = Some(at);
                    }
                }
                ok
            }
            None => false,
        }
    }

    /// Check and apply a frame that got past the bus faults: the frame's own checks, then
    /// whether its client is the command source, then the sequence (alive counter, range).
    fn accept(&mut self, f: Frame) -> bool {
        if self.canopen.is_some() {
            return self.accept_canopen(f);
        }
        let client = (f.client as usize).min(Counters::CLIENT_SLOTS - 1);
        let who = Client {
            number: f.client,
            conn: f.conn,
        };
        let plant_safe = self.mode() != Mode::Running;
        let checked = self.checker.check_frame(&f).and_then(|c| {
            match self.source.admit(who, plant_safe) {
                Admit::Source => {}
                Admit::NewSource { previous, how } => {
                    self.checker.resync();
                    self.source_changed(who, client, previous, how);
                }
                Admit::Reject => return Err(self.checker.reject_source()),
            }
            self.checker.check_sequence(&c)
        });
        match checked {
            Ok(c) => {
                self.latch.command(&c);
                self.got_command = true;
                Counters::add(&self.counters.commands, 1);
                Counters::add(&self.counters.client_commands[client], 1);
                true
            }
            Err(r) => {
                self.count_reject(r, client);
                false
            }
        }
    }

    /// A frame under the CANopen profile: command authority for everything addressed to
    /// the plant's nodes, then the nodes; a changed drive command is latched. True for a
    /// SYNC (the lockstep tick).
    fn accept_canopen(&mut self, f: Frame) -> bool {
        let client = (f.client as usize).min(Counters::CLIENT_SLOTS - 1);
        let who = Client {
            number: f.client,
            conn: f.conn,
        };
        let plant_safe = self.mode() != Mode::Running;
        let addressed = self.canopen.as_ref().is_some_and(|co| co.addressed(&f));
        if addressed {
            match self.source.admit(who, plant_safe) {
                Admit::Source => {}
                Admit::NewSource { previous, how } => {
                    self.source_changed(who, client, previous, how)
                }
                Admit::Reject => {
                    let r = self.checker.reject_source();
                    self.count_reject(r, client);
                    return false;
                }
            }
        }
        let Some(co) = self.canopen.as_mut() else {
            return false;
        };
        let r = co.on_frame(&f);
        let cmd = r.command.then(|| co.command());
        self.flush_canopen();
        if r.lost_master {
            self.trip_watchdog();
        }
        if let Some(c) = cmd {
            self.latch
                .apply(c.torque_nm, c.enable, c.brake_release, c.emergency_stop);
            self.got_command = true;
            Counters::add(&self.counters.commands, 1);
            Counters::add(&self.counters.client_commands[client], 1);
        }
        if let Some(rej) = r.reject {
            self.checker.rejected.by_kind[rej as usize] += 1;
            self.count_reject(rej, client);
        }
        r.sync
    }

    /// `who` now holds command authority (counted, told to the bus, an audit event).
    fn source_changed(
        &mut self,
        who: Client,
        client: usize,
        previous: Option<Client>,
        how: super::source::Handover,
    ) {
        Counters::add(&self.counters.command_source_changes, 1);
        self.counters
            .command_source
            .store(client as u64, std::sync::atomic::Ordering::Relaxed);
        self.bus.set_commander(Some((who.number, who.conn)));
        self.event(LoopEventKind::CommandSource {
            client: who,
            previous,
            how,
        });
    }

    fn count_reject(&mut self, r: Reject, client: usize) {
        Counters::add(&self.counters.rejected, 1);
        Counters::add(&self.counters.rejected_by_kind[r as usize], 1);
        Counters::add(&self.counters.client_rejected[client], 1);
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

    fn event(&mut self, kind: LoopEventKind) {
        let e = LoopEvent {
            tick: self.data.tick,
            t_s: self.data.t_s,
            kind,
        };
        self.log.push(e);
        if let Some(r) = self.recorder.as_mut() {
            r.push(Record::Event(e));
        }
    }

    fn input(&self) -> Input {
        self.latch
            .input(self.data.fault.is_some(), self.settings.brake_torque_nm)
    }

    // ---- actions ----------------------------------------------------------------------

    /// Apply (or undo) one action now (scenario events, injections, tests).
    pub fn apply(&mut self, a: Action, on: bool) {
        Counters::add(&self.counters.events_applied, 1);
        match a {
            Action::Plant(p) => {
                p.apply(&self.model, &mut self.data.hoist, on);
                if let Some(r) = self.recorder.as_mut() {
                    r.push(Record::Fault {
                        tick: self.data.tick + 1,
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
                    self.latch.emergency_stop();
                }
            }
        }
    }

    /// Flags an expectation can watch, now ([`LoopFlag`] bits).
    pub(crate) fn flag_set(&self) -> u16 {
        let mut f = 0u16;
        let mut set = |x: LoopFlag, on: bool| {
            if on {
                f |= x.bit();
            }
        };
        let l = &self.latch;
        set(LoopFlag::Watchdog, l.watchdog_fault);
        set(LoopFlag::EmergencyStop, l.estop);
        set(LoopFlag::SafeState, l.safe);
        set(LoopFlag::SafetyCircuit, l.supervision_trip || l.stall_trip);
        set(
            LoopFlag::NumericalFault,
            self.data.fault == Some(PlantFault::Numerical),
        );
        set(LoopFlag::PlantFault, self.data.fault.is_some());
        set(LoopFlag::BadInput, self.flags.bad_input);
        set(LoopFlag::DrumHeld, self.data.out.drum_stuck);
        set(
            LoopFlag::TimingDegraded,
            self.data.tick < self.degraded_until,
        );
        f
    }

    /// Publish only the status frame of the current state, without ticking (the lockstep
    /// presence beacon before the first command: a controller waits for it, so no command is
    /// sent before the plant listens; on SocketCAN such a frame would simply be lost).
    pub(crate) fn publish_status_only(&mut self) {
        if let Some(co) = self.canopen.as_mut() {
            co.heartbeats_now();
            self.flush_canopen();
            return;
        }
        let input = self.input();
        self.encode_frames(&input, false);
        let f = self.frames[frame_count(self.model.params.rope_count) - 1];
        match self.bus.send(&f) {
            Ok(()) => Counters::add(&self.counters.frames_tx, 1),
            Err(e) => self.bus_error(e),
        }
    }

    /// The lockstep controller left and the watchdog tripped: the real-time rest that follows
    /// is untimed until a frame or an action arrives (its stalls and skipped deadlines counted apart, as
    /// `tail_*`), unless a stall opens the safety circuit (`hil.stall_policy = "trip"`).
    pub(crate) fn begin_untimed_rest(&mut self) {
        if self.settings.stall_policy != StallPolicy::Trip {
            self.untimed_rest_rx = Some(self.inputs_seen());
        }
    }

    /// Inputs whose tick the timing decides: frames received, and actions applied (live
    /// injections and console actions; scenario events too, which only errs towards counting
    /// a stall).
    fn inputs_seen(&self) -> u64 {
        Counters::get(&self.counters.frames_rx)
            .wrapping_add(Counters::get(&self.counters.events_applied))
    }

    /// End the untimed rest (the driver's rest is over). Its stalls so far stay counted apart:
    /// had an input arrived, the tick's latch would already have made them the run's.
    pub(crate) fn end_untimed_rest(&mut self) {
        self.untimed_rest_rx = None;
    }

    /// A frame or an action arrived in the untimed rest: from here on the tick it lands on
    /// depends on the timing, so the rest's stalls and skipped deadlines so far move to the run's counters.
    fn time_the_rest(&mut self) {
        self.untimed_rest_rx = None;
        let c = &self.counters;
        let take = |a: &AtomicU64| a.swap(0, std::sync::atomic::Ordering::Relaxed);
        Counters::add(&c.stalls, take(&c.tail_stalls));
        Counters::max(&c.max_stall_ns, take(&c.tail_max_stall_ns));
        Counters::add(&c.missed_cycles, take(&c.tail_missed_cycles));
    }

    /// Trip the watchdog from the driver (lockstep wall-clock silence): the commander's
    /// session ends and the mode change is logged now.
    pub(crate) fn trip_watchdog(&mut self) {
        if !self.latch.watchdog_fault {
            self.latch.trip_watchdog();
            Counters::add(&self.counters.watchdog_trips, 1);
        }
        if let Some(c) = self.source.end_session() {
            let why = if self.bus.peer_connected(c.number, c.conn) {
                SessionEnd::Silent
            } else {
                SessionEnd::Disconnected
            };
            self.session_ended(c, why);
        }
        self.mode_event();
    }

    /// The CANopen profile's nodes, when it is the codec (tests, the final statistics).
    pub fn canopen(&self) -> Option<&CanOpen> {
        self.canopen.as_deref()
    }

    /// Hand the histograms gathered so far to the statistics side.
    pub(crate) fn publish_stats(&mut self) {
        self.pipe.publish();
    }

    /// A signal stopped the run: logged and recorded (`events.csv`) before [`Self::finish`].
    pub(crate) fn interrupted(&mut self, signal: i32) {
        self.event(LoopEventKind::Interrupted { signal });
    }

    /// Finish: the last trace row and the end marker.
    pub fn finish(&mut self) {
        let tick = self.data.tick;
        if let Some(r) = self.recorder.as_mut() {
            if !tick.is_multiple_of(self.settings.trace_every) {
                r.push(Record::Trace(self.data.out));
            }
            r.push(Record::End { ticks: tick });
        }
        self.pipe.publish();
    }

    /// Close the recording (the writer thread then finishes its files).
    pub fn close_recorder(&mut self) {
        self.recorder = None;
    }

    // ---- read-only views --------------------------------------------------------------

    /// Outputs after the last tick.
    pub fn outputs(&self) -> &Outputs {
        &self.data.out
    }
    /// Ticks done.
    pub fn ticks(&self) -> u64 {
        self.data.tick
    }
    /// Plant time, s.
    pub fn t_s(&self) -> f64 {
        self.data.t_s
    }
    /// Plant mode now.
    pub fn mode(&self) -> Mode {
        self.latch.mode(self.data.fault.is_some())
    }
    /// The plant's latched fault.
    pub fn fault(&self) -> Option<PlantFault> {
        self.data.fault
    }
    /// In the safe state or faulted.
    pub(crate) fn is_safe(&self) -> bool {
        self.latch.safe || self.data.fault.is_some()
    }
    /// The latched command and safe-state causes.
    pub fn latch_state(&self) -> &CommandLatch {
        &self.latch
    }
    /// Cause of the safe state in force.
    pub fn safe_cause(&self) -> Option<SafeCause> {
        self.latch.cause
    }
    /// The plant model.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The hoist-layer parameters.
    pub(crate) fn hoist(&self) -> &HoistParams {
        &self.model.hoist
    }
    /// The hoist-layer state (supervision, actuators, sensors, wheel, live parameters).
    pub fn hoist_state(&self) -> &HoistData {
        &self.data.hoist
    }
    /// The whole plant state.
    pub fn plant(&self) -> &Data {
        &self.data
    }
    /// The hooks (e.g. a scenario's event engine with its expectations).
    pub fn hooks(&self) -> &H {
        &self.hooks
    }
    /// The bus (e.g. the socketcand server's per-client counters).
    pub fn bus(&self) -> &B {
        &self.bus
    }
    /// Command rejections by kind.
    pub fn rejections(&self) -> &RejectCounters {
        &self.checker.rejected
    }
    /// The counters.
    pub fn counters(&self) -> &SharedCounters {
        &self.counters
    }
    /// The live view's cell (for readers off the real-time thread).
    pub(crate) fn snapshot(&self) -> Arc<SnapshotCell> {
        self.snapshot.cell()
    }
    /// Loop events so far (mode changes with their causes, stalls, supervision trips).
    pub fn log(&self) -> &LoopLog {
        &self.log
    }
    /// The settings in force.
    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }
    /// The injected controller-silence fault is in force (the in-process controller stops
    /// sending).
    pub(crate) fn controller_silenced(&self) -> bool {
        self.faults.controller_silence
    }
    /// Any bus-side fault in force.
    pub fn bus_faults_active(&self) -> bool {
        self.faults.any()
    }
}

/// One plant tick as the loop does it (shared with `replay`, so both take the same path): a
/// plant fault latches in the plant state and freezes it while the tick count goes on.
#[inline]
pub(crate) fn advance_plant(model: &Model, data: &mut Data, input: &Input) {
    if data.fault.is_none() {
        let _ = crate::plant::step(model, data, input);
    } else {
        data.tick += 1;
        data.t_s = model.dt_s * data.tick as f64;
        data.out.t_s = data.t_s;
    }
}
