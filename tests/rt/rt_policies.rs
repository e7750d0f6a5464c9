//! The real-time driver's stall, catch-up and watchdog policies on a fake clock: a scripted
//! controller sends a command every millisecond of the fake time line, host stalls are
//! scripted on the clock, and the counters and loop events are checked exactly. Nothing
//! here depends on the machine's timing.

use crate::common;

use hoistsim::can::{Bus, BusError, Frame};
use hoistsim::config::{Config, StallPolicy};
use hoistsim::model::settings::{LoopSettings, Transport};
use hoistsim::rt::clock::{Clock, FakeClock};
use hoistsim::rt::hooks::NoHooks;
use hoistsim::rt::latch::{Mode, SafeCause};
use hoistsim::rt::log::LoopEventKind;
use hoistsim::rt::pacer::PacerConfig;
use hoistsim::rt::realtime::run_realtime;
use hoistsim::rt::stats::{stats_channel, Counters};
use hoistsim::rt::stop::StopWhen;
use hoistsim::rt::HilLoop;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

const MS: u64 = 1_000_000;
/// The fake time line starts here (t = 0 of the run).
const T0: u64 = 1_000 * MS;

/// A controller on the fake time line: one command every millisecond, from `T0 + 1 ms`.
/// During `silent` it sends nothing; during `io_stalled` its frames are only taken off the
/// wire (stamped) when the window ends, as when the whole plant process is stopped.
struct ScriptedController {
    now: Arc<AtomicU64>,
    next_ns: u64,
    alive: u8,
    silent: Option<(u64, u64)>,
    io_stalled: Option<(u64, u64)>,
    sent: u64,
    /// PlantStatus frames seen: (plant tick counter, TimingDegraded).
    status: Vec<(u16, bool)>,
}

impl ScriptedController {
    fn new(clock: &FakeClock) -> Self {
        Self {
            now: clock.handle(),
            next_ns: T0 + MS,
            alive: 0,
            silent: None,
            io_stalled: None,
            sent: 0,
            status: Vec::new(),
        }
    }
}

impl Bus for ScriptedController {
    fn send(&mut self, f: &Frame) -> Result<(), BusError> {
        use hoistsim::can::dbc::PlantStatus;
        if f.id == PlantStatus::ID {
            let s = PlantStatus::decode(f.payload()).unwrap();
            self.status.push((s.tick_counter, s.timing_degraded));
        }
        Ok(())
    }
    fn recv(&mut self) -> Result<Option<Frame>, BusError> {
        self.recv_until(u64::MAX)
    }
    fn recv_until(&mut self, not_after_ns: u64) -> Result<Option<Frame>, BusError> {
        let now = self.now.load(Ordering::SeqCst);
        loop {
            let t = self.next_ns;
            if t > now {
                return Ok(None);
            }
            if self.silent.is_some_and(|(a, b)| (a..b).contains(&t)) {
                self.next_ns += MS;
                continue;
            }
            // Taken off the wire at `t`, or when the stopped process resumes.
            let stamp = match self.io_stalled {
                Some((a, b)) if (a..b).contains(&t) => b,
                _ => t,
            };
            if stamp > not_after_ns || stamp > now {
                return Ok(None);
            }
            self.next_ns += MS;
            let mut f = common::command_frame(400_000, true, false, self.alive);
            self.alive = (self.alive + 1) & 0x0F;
            f.rx_ns = stamp;
            f.client = 1;
            self.sent += 1;
            return Ok(Some(f));
        }
    }
    fn describe(&self) -> String {
        "scripted".into()
    }
}

struct Run {
    lp: HilLoop<ScriptedController, NoHooks>,
    counters: Arc<Counters>,
}

/// A loop over `bus` for `cfg` (publishing every tick, no hooks, no recorder), its counters
/// and its pacing.
fn fake_loop<B: Bus>(cfg: &Config, bus: B) -> (HilLoop<B, NoHooks>, Arc<Counters>, PacerConfig) {
    let counters = Arc::new(Counters::default());
    let (pipe, _sink) = stats_channel();
    let settings = LoopSettings::of(cfg, Transport::SocketCan, false).publishing_every(1);
    let lp = HilLoop::new(
        hoistsim::model::build(cfg),
        settings,
        bus,
        NoHooks,
        counters.clone(),
        pipe,
        None,
    );
    (lp, counters, PacerConfig::of(&settings))
}

fn run(cfg: &Config, clock: &FakeClock, ctrl: ScriptedController, ticks: u64) -> Run {
    let (mut lp, counters, pacing) = fake_loop(cfg, ctrl);
    let stop = AtomicBool::new(false);
    run_realtime(
        &mut lp,
        clock,
        pacing,
        0,
        &stop,
        StopWhen {
            max_ticks: Some(ticks),
            safe_and_held_s: None,
        },
    );
    Run { lp, counters }
}

fn shaft(policy: StallPolicy) -> Config {
    let mut c = common::config("rehearsal-shaft.toml");
    c.hil.stall_policy = policy;
    c.validate().unwrap();
    c
}

fn g(c: &AtomicU64) -> u64 {
    Counters::get(c)
}

/// The loop's first entry into the safe state, if any.
fn first_safe_state(r: &Run) -> Option<&hoistsim::rt::log::LoopEvent> {
    r.lp.log().iter().find(|e| {
        matches!(
            e.kind,
            LoopEventKind::Mode {
                mode: Mode::SafeState,
                ..
            }
        )
    })
}

#[test]
fn on_time_ticks_apply_one_command_each_and_never_trip() {
    let cfg = shaft(StallPolicy::CatchUp);
    let clock = FakeClock::new(T0);
    let ctrl = ScriptedController::new(&clock);
    let r = run(&cfg, &clock, ctrl, 2000);
    let c = &r.counters;
    assert_eq!(g(&c.ticks), 2000);
    assert_eq!(
        g(&c.commands),
        2000,
        "one command per tick, read at its deadline"
    );
    assert_eq!(g(&c.watchdog_trips), 0);
    assert_eq!(
        (g(&c.stalls), g(&c.catch_up_ticks), g(&c.overruns)),
        (0, 0, 0)
    );
    assert_eq!(r.lp.mode(), Mode::Running);
}

#[test]
fn a_300_ms_stall_of_the_plant_alone_is_caught_up_tick_for_tick_without_blaming_the_controller() {
    let cfg = shaft(StallPolicy::CatchUp);
    let clock = FakeClock::new(T0);
    clock.stall_at(T0 + 1000 * MS, 300 * MS);
    let ctrl = ScriptedController::new(&clock);
    let r = run(&cfg, &clock, ctrl, 3000);
    let c = &r.counters;
    assert_eq!(g(&c.watchdog_trips), 0, "the controller kept sending");
    assert_eq!(g(&c.stalls), 1);
    assert_eq!(g(&c.max_stall_ns), 300 * MS);
    assert_eq!(
        g(&c.catch_up_ticks),
        300,
        "one per missed deadline, counted once"
    );
    assert_eq!(g(&c.missed_cycles), 0);
    assert_eq!(
        g(&c.commands),
        3000,
        "every command applied at its own tick"
    );
    assert_eq!(g(&c.rejected), 0, "in order: no alive-counter jumps");
    // The stall is in the log and flagged to the controller for a second of plant time.
    let stall: Vec<_> =
        r.lp.log()
            .iter()
            .filter(|e| matches!(e.kind, LoopEventKind::Stall { .. }))
            .collect();
    assert_eq!(stall.len(), 1);
    let at = stall[0].tick as u16;
    let st = &r.lp.bus().status;
    let flagged = |k: u16| st.iter().find(|(t, _)| *t == k).map(|s| s.1);
    assert_eq!(flagged(at), Some(false));
    assert_eq!(flagged(at + 1), Some(true));
    assert_eq!(flagged(at + 1000), Some(true));
    assert_eq!(flagged(at + 1001), Some(false), "cleared a second later");
    assert_eq!(r.lp.mode(), Mode::Running);
}

#[test]
fn a_stall_of_the_whole_process_does_not_trip_the_watchdog_either() {
    let cfg = shaft(StallPolicy::CatchUp);
    let clock = FakeClock::new(T0);
    clock.stall_at(T0 + 1000 * MS, 300 * MS);
    let mut ctrl = ScriptedController::new(&clock);
    // The I/O thread was stopped too: the frames sent meanwhile are stamped at the wake-up.
    ctrl.io_stalled = Some((T0 + 1000 * MS, T0 + 1300 * MS));
    let r = run(&cfg, &clock, ctrl, 3000);
    let c = &r.counters;
    assert_eq!(
        g(&c.watchdog_trips),
        0,
        "a plant stall is not controller silence"
    );
    assert_eq!(g(&c.stalls), 1);
    assert_eq!(g(&c.rejected), 0);
    assert_eq!(
        g(&c.commands),
        r.lp.bus().sent,
        "every frame that arrived was applied"
    );
}

#[test]
fn controller_silence_trips_after_the_watchdog_time_of_listening() {
    let cfg = shaft(StallPolicy::CatchUp);
    let clock = FakeClock::new(T0);
    let mut ctrl = ScriptedController::new(&clock);
    // The last command arrives at 500 ms; silence from then on.
    ctrl.silent = Some((T0 + 501 * MS, u64::MAX));
    let r = run(&cfg, &clock, ctrl, 1000);
    let trip = first_safe_state(&r).expect("the watchdog tripped");
    // 5 ms of listening (the SocketCAN default) after tick 500's command.
    assert_eq!(trip.tick, 505);
    assert_eq!(r.lp.safe_cause(), Some(SafeCause::Watchdog));
    assert_eq!(g(&r.counters.watchdog_trips), 1);
}

#[test]
fn silence_during_a_plant_stall_is_judged_by_listening_time_after_it() {
    let cfg = shaft(StallPolicy::CatchUp);
    let clock = FakeClock::new(T0);
    clock.stall_at(T0 + 1003 * MS, 300 * MS);
    let mut ctrl = ScriptedController::new(&clock);
    ctrl.silent = Some((T0 + 1001 * MS, u64::MAX));
    let r = run(&cfg, &clock, ctrl, 2000);
    let trip = first_safe_state(&r).expect("the watchdog tripped");
    // Not in the catch-up (ticks 1003..1302), which took no wall time: 5 ms after the last
    // command, counting the stall's wake-up as at most two periods.
    assert!(
        (1302..=1306).contains(&trip.tick),
        "tripped at tick {}",
        trip.tick
    );
    assert_eq!(g(&r.counters.watchdog_trips), 1);
}

#[test]
fn a_stall_beyond_the_catch_up_limit_skips_the_rest_and_says_so() {
    let cfg = shaft(StallPolicy::CatchUp);
    let clock = FakeClock::new(T0);
    clock.stall_at(T0 + 1000 * MS, 2000 * MS);
    let ctrl = ScriptedController::new(&clock);
    let r = run(&cfg, &clock, ctrl, 3000);
    let c = &r.counters;
    assert_eq!(g(&c.stalls), 1);
    assert_eq!(g(&c.catch_up_ticks), cfg.hil.max_catch_up_ticks as u64);
    assert_eq!(
        g(&c.missed_cycles),
        2000 - cfg.hil.max_catch_up_ticks as u64
    );
    assert_eq!(g(&c.watchdog_trips), 0);
}

#[test]
fn pause_stops_plant_time_for_the_stall() {
    let cfg = shaft(StallPolicy::Pause);
    let clock = FakeClock::new(T0);
    clock.stall_at(T0 + 1000 * MS, 300 * MS);
    let ctrl = ScriptedController::new(&clock);
    let r = run(&cfg, &clock, ctrl, 3000);
    let c = &r.counters;
    assert_eq!(g(&c.stalls), 1);
    assert_eq!(g(&c.catch_up_ticks), 0, "nothing caught up");
    assert_eq!(g(&c.paused_ns), 300 * MS);
    assert_eq!(g(&c.missed_cycles), 0);
    assert_eq!(
        clock.now_ns() - T0,
        3300 * MS,
        "3000 ticks took 3.3 s of wall time"
    );
    assert_eq!(g(&c.watchdog_trips), 0);
}

#[test]
fn the_trip_policy_opens_the_safety_circuit_on_a_stall() {
    let cfg = shaft(StallPolicy::Trip);
    let clock = FakeClock::new(T0);
    clock.stall_at(T0 + 1000 * MS, 60 * MS);
    let ctrl = ScriptedController::new(&clock);
    let r = run(&cfg, &clock, ctrl, 2000);
    assert_eq!(r.lp.mode(), Mode::SafeState);
    assert_eq!(r.lp.safe_cause(), Some(SafeCause::Stall));
    assert!(r.lp.latch_state().stall_trip);
    assert_eq!(g(&r.counters.watchdog_trips), 0);
}

#[test]
fn a_short_delay_is_caught_up_without_a_stall() {
    let cfg = shaft(StallPolicy::Trip);
    let clock = FakeClock::new(T0);
    clock.stall_at(T0 + 1000 * MS, 20 * MS); // below hil.max_stall_ms
    let ctrl = ScriptedController::new(&clock);
    let r = run(&cfg, &clock, ctrl, 2000);
    assert_eq!(g(&r.counters.stalls), 0);
    assert_eq!(g(&r.counters.catch_up_ticks), 20);
    assert_eq!(r.lp.mode(), Mode::Running, "no trip below the limit");
}

/// A lockstep controller on the fake time line: `commands` parking commands (drive off, brake
/// applied), one whenever the plant asks, then silence: each wait for a frame moves the fake
/// time on by its timeout. `late_frame_ns`: one more command arrives then, in the rest.
struct LockstepController {
    now: Arc<AtomicU64>,
    commands: u64,
    alive: u8,
    late_frame_ns: Option<u64>,
}

impl LockstepController {
    fn command(&mut self, at_ns: u64) -> Frame {
        let mut f = common::command_frame(0, false, false, self.alive);
        self.alive = (self.alive + 1) & 0x0F;
        f.rx_ns = at_ns;
        f.client = 1;
        f
    }
}

impl Bus for LockstepController {
    fn send(&mut self, _f: &Frame) -> Result<(), BusError> {
        Ok(())
    }
    fn recv(&mut self) -> Result<Option<Frame>, BusError> {
        self.recv_until(u64::MAX)
    }
    fn recv_until(&mut self, not_after_ns: u64) -> Result<Option<Frame>, BusError> {
        let now = self.now.load(Ordering::SeqCst);
        match self.late_frame_ns {
            Some(t) if t <= now && t <= not_after_ns => {
                self.late_frame_ns = None;
                Ok(Some(self.command(t)))
            }
            _ => Ok(None),
        }
    }
    fn recv_timeout(&mut self, timeout: std::time::Duration) -> Result<Option<Frame>, BusError> {
        let now = self.now.load(Ordering::SeqCst);
        if self.commands > 0 {
            self.commands -= 1;
            return Ok(Some(self.command(now)));
        }
        self.now
            .fetch_add(timeout.as_nanos() as u64, Ordering::SeqCst);
        Ok(None)
    }
    fn describe(&self) -> String {
        "lockstep scripted".into()
    }
}

/// 200 lockstep ticks, then the controller's silence (0.5 s of fake time: the watchdog) and
/// the real-time rest until the hoist has been held a second, with a 300 ms host stall in
/// that rest (fake time T0 + 800 ms) and, if `late_frame_ns`, one frame arriving in it.
fn lockstep_with_a_stall_in_the_rest(
    policy: StallPolicy,
    late_frame_ns: Option<u64>,
) -> (hoistsim::rt::lockstep::LockstepEnd, Arc<Counters>) {
    let cfg = shaft(policy);
    let clock = FakeClock::new(T0);
    clock.stall_at(T0 + 800 * MS, 300 * MS);
    let ctrl = LockstepController {
        now: clock.handle(),
        commands: 200,
        alive: 0,
        late_frame_ns,
    };
    let (mut lp, counters, pacing) = fake_loop(&cfg, ctrl);
    let stop = AtomicBool::new(false);
    let end = hoistsim::rt::lockstep::run_lockstep_with_rest(
        &mut lp,
        &clock,
        pacing,
        0,
        &stop,
        StopWhen {
            max_ticks: Some(100_000),
            safe_and_held_s: None,
        },
    );
    (end, counters)
}

#[test]
fn a_stall_in_the_untimed_rest_after_a_lockstep_controller_left_leaves_the_run_timing_valid() {
    use hoistsim::rt::lockstep::LockstepEnd;
    let (end, c) = lockstep_with_a_stall_in_the_rest(StallPolicy::CatchUp, None);
    assert_eq!(end, LockstepEnd::Silence);
    assert_eq!(g(&c.watchdog_trips), 1, "the silence tripped the watchdog");
    assert_eq!(g(&c.commands), 200);
    assert!(
        g(&c.ticks) >= 1200,
        "the rest ran until the hoist was held a second: {} ticks",
        g(&c.ticks)
    );
    assert_eq!(
        (g(&c.stalls), g(&c.max_stall_ns), g(&c.missed_cycles)),
        (0, 0, 0),
        "no input was timed in the rest: its stall is not the run's"
    );
    assert_eq!(
        (g(&c.tail_stalls), g(&c.tail_max_stall_ns)),
        (1, 300 * MS),
        "counted apart, not dropped"
    );
}

#[test]
fn a_frame_arriving_in_the_rest_makes_its_stalls_count_and_so_does_the_trip_policy() {
    // The frame lands on a tick the stall decided: the stall is the run's again.
    let (_, c) = lockstep_with_a_stall_in_the_rest(StallPolicy::CatchUp, Some(T0 + 1200 * MS));
    assert_eq!(g(&c.commands), 201, "the late frame was received");
    assert_eq!(
        (g(&c.stalls), g(&c.max_stall_ns), g(&c.tail_stalls)),
        (1, 300 * MS, 0)
    );
    // A frame before the stall: the stall itself is timed.
    let (_, c) = lockstep_with_a_stall_in_the_rest(StallPolicy::CatchUp, Some(T0 + 700 * MS));
    assert_eq!((g(&c.stalls), g(&c.tail_stalls)), (1, 0));
    // Under the trip policy a stall opens the safety circuit: it changes the physics.
    let (_, c) = lockstep_with_a_stall_in_the_rest(StallPolicy::Trip, None);
    assert_eq!((g(&c.stalls), g(&c.tail_stalls)), (1, 0));
}
