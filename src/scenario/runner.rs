//! Run a scenario against the reference controller in virtual time: plant and controller
//! in one process over an in-memory bus, one command per plant tick, the plant publishing at
//! its configured rate. Deterministic: the same scenario gives the same report, whatever the
//! machine's load.

use super::file::{ControllerOverrides, Scenario, ScenarioError};
use super::report::{EventLine, ExpectLine, ScenarioReport, TripLine};
use super::EventEngine;
use crate::can::memory::MemoryBus;
use crate::can::Bus;
use crate::config::Config;
use crate::controller::RefController;
use crate::plant::hoist::supervision::FUNCTIONS;
use crate::rt::hooks::TickHooks;
use crate::rt::settings::{LoopSettings, Transport};
use crate::rt::stats::{stats_channel, Counters, SharedCounters};
use crate::rt::HilLoop;

/// The controller's configuration: the plant's with the scenario's `[controller]` overrides.
pub fn controller_config(cfg: &Config, o: &ControllerOverrides) -> Result<Config, ScenarioError> {
    let mut c = cfg.clone();
    if let Some(a) = o.acceleration_m_s2 {
        c.trip.acceleration_m_s2 = a;
    }
    if let Some(v) = o.max_speed_m_s {
        c.trip.max_speed_m_s = v;
    }
    if let Some(t) = o.target_depth1_m {
        c.trip.target_depth1_m = t;
    }
    c.validate().map_err(|e| ScenarioError::Invalid {
        row: "[controller]".into(),
        message: format!("the overridden trip is not valid: {e}"),
    })?;
    Ok(c)
}

/// Default run length: the controller's trip, its settle and brake phases, and 10 s, s.
pub fn default_duration_s(ctrl_cfg: &Config, settle_s: f64) -> f64 {
    let mut trip = ctrl_cfg.trip.clone();
    trip.start_delay_s = 0.0;
    crate::model::motion_law(&trip).end_time_s() + 0.2 + settle_s + 1.5 + 10.0
}

/// Run `s` on the shaft `cfg`; `record` writes a recording (frames, trace, inputs, faults).
pub fn run(
    s: &Scenario,
    cfg: &Config,
    record: Option<&std::path::Path>,
    force: bool,
) -> Result<(ScenarioReport, HilLoop<MemoryBus, EventEngine>), ScenarioError> {
    run_with(s, cfg, record, force, None)
}

/// What a watched rehearsal adds to [`run`] (`hoistsim scenario --console`): the operators'
/// injections, the trip's start/stop, and pacing to the wall clock so people can follow it.
/// Virtual time stays virtual: the plant's time advances one tick per step and a late step
/// is only late on the screen, never in the physics.
pub struct Watched<'a> {
    /// The operators' injections (the console and any other injector).
    pub injections: crate::scenario::live::LiveInjections,
    /// The trip's start/stop; the trip waits while it says `Hold` (ticks spent holding do
    /// not count against the scenario's duration).
    pub trip: std::sync::Arc<crate::rt::hooks::TripControl>,
    /// Set to end the run early (signals).
    pub stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// Called once the loop exists, with its live view and counters (starts the console).
    pub started: &'a mut dyn FnMut(
        std::sync::Arc<crate::rt::snapshot::SnapshotCell>,
        SharedCounters,
    ) -> Result<(), ScenarioError>,
}

/// [`run`], optionally [`Watched`].
pub fn run_with(
    s: &Scenario,
    cfg: &Config,
    record: Option<&std::path::Path>,
    force: bool,
    mut watched: Option<Watched<'_>>,
) -> Result<(ScenarioReport, HilLoop<MemoryBus, EventEngine>), ScenarioError> {
    s.check_against(cfg)?;
    let ctrl_cfg = controller_config(cfg, &s.controller)?;
    let mut ctrl = RefController::new(&ctrl_cfg);
    if let Some(w) = &watched {
        ctrl = ctrl.with_control(w.trip.clone());
    }
    if let Some(st) = s.controller.settle_s {
        ctrl.settle_s = st;
    }
    let duration = s
        .duration_s
        .unwrap_or_else(|| default_duration_s(&ctrl_cfg, ctrl.settle_s));
    let (plant_bus, mut ctrl_bus) = MemoryBus::pair(4096);
    let counters: SharedCounters = Default::default();
    let (pipe, _sink) = stats_channel();
    let mut rec_handle = None;
    let recorder = match record {
        Some(dir) => {
            let text = toml::to_string(cfg).map_err(|e| ScenarioError::Parse(e.to_string()))?;
            let spec = crate::rt::record::RecordingSpec {
                dir,
                config_text: &text,
                iface: "vcan0",
                initial_mechanical_j: crate::plant::Data::new(&crate::model::build(cfg))
                    .initial_mechanical_j,
                dt_s: cfg.sim.dt_s,
                trace_every: cfg.sim.trace_every as u64,
                capacity: 1 << 16,
                force,
            };
            let (r, h) = crate::rt::record::start(&spec, counters.clone()).map_err(|e| {
                ScenarioError::Io {
                    path: dir.display().to_string(),
                    message: e.to_string(),
                }
            })?;
            rec_handle = Some(h);
            Some(r.lossless())
        }
        None => None,
    };
    let settings = LoopSettings::from_config(cfg, Transport::InProcess, false);
    let mut lp = HilLoop::new(
        cfg,
        settings,
        plant_bus,
        EventEngine::from_scenario(s),
        counters.clone(),
        pipe,
        recorder,
    );
    let mut max_ticks = (duration / cfg.sim.dt_s).round() as u64;
    let mut done_at = None;
    let mut held_since: Option<f64> = None;
    let clock = crate::rt::clock::MonotonicClock;
    let wall0 = std::time::Instant::now();
    if let Some(w) = watched.as_mut() {
        let inj = std::mem::replace(&mut w.injections, crate::scenario::live::channel(cfg).1);
        lp.set_injections(inj.rx, inj.acks);
        (w.started)(lp.snapshot(), counters.clone())?;
    }
    while lp.ticks() < max_ticks {
        crate::rt::virtual_time::tick_virtual(&mut lp, &mut ctrl_bus, &mut ctrl, &clock, false);
        if let Some(w) = &watched {
            use std::sync::atomic::Ordering;
            if w.stop.load(Ordering::Relaxed) {
                tracing::warn!(
                    t_s = lp.t_s(),
                    "stopped by a signal: the report covers the run so far"
                );
                break;
            }
            if w.trip.get() == crate::rt::hooks::TripRequest::Hold {
                max_ticks += 1;
            }
            // Pace to the wall clock (in 5 ms steps: a watcher sees 200 updates a second
            // at most anyway).
            let ahead = lp.ticks() as f64 * cfg.sim.dt_s - wall0.elapsed().as_secs_f64();
            if ahead > 0.005 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
            }
        }
        let o = lp.outputs();
        let new = lp.hoist_state().sup.new_trips;
        if new != 0 {
            for f in FUNCTIONS {
                if new & f.bit() != 0 {
                    let v = lp
                        .hoist_state()
                        .sup
                        .last
                        .map(|t| t.value)
                        .unwrap_or(f64::NAN);
                    tracing::warn!(
                        t_s = o.t_s,
                        function = f.name(),
                        value = v,
                        unit = f.unit(),
                        "supervision trip"
                    );
                }
            }
        }
        // Stop early once the rehearsal is over: the controller finished, or the plant is in
        // its safe state with the wheel held, for 5 s.
        if ctrl.done() {
            let d = *done_at.get_or_insert(lp.t_s());
            if lp.t_s() - d >= 5.0 && s.duration_s.is_none() {
                break;
            }
        }
        if lp.is_safe() && lp.outputs().drum_stuck && s.duration_s.is_none() {
            let h0 = *held_since.get_or_insert(lp.t_s());
            if lp.t_s() - h0 >= 5.0 {
                break;
            }
        } else {
            held_since = None;
        }
    }
    lp.finish();
    lp.close_recorder();
    if let Some(h) = rec_handle {
        let r = h.join().map_err(|_| ScenarioError::Io {
            path: "recording".into(),
            message: "recorder thread panicked".into(),
        })?;
        r.map_err(|e| ScenarioError::Io {
            path: "recording".into(),
            message: e.to_string(),
        })?;
    }
    let report = report_of(s, cfg, &lp);
    Ok((report, lp))
}

/// The event engine of a loop's hooks.
pub trait HasEngine {
    /// The engine, if the loop runs one.
    fn engine(&self) -> Option<&EventEngine>;
}
impl HasEngine for EventEngine {
    fn engine(&self) -> Option<&EventEngine> {
        Some(self)
    }
}
impl HasEngine for Option<EventEngine> {
    fn engine(&self) -> Option<&EventEngine> {
        self.as_ref()
    }
}

/// The report of a loop that ran scenario `s` (any bus, any mode).
pub fn report_of<B: Bus, H: TickHooks + HasEngine>(
    s: &Scenario,
    cfg: &Config,
    lp: &HilLoop<B, H>,
) -> ScenarioReport {
    let empty = EventEngine::default();
    let ev = lp.hooks().engine().unwrap_or(&empty);
    let events = ev
        .events
        .iter()
        .zip(&ev.runs)
        .map(|(e, r)| EventLine {
            name: e.name.clone(),
            kind: e.action.name().into(),
            fired_s: r.fired_s,
            depth1_m: r.fired_s.map(|_| r.fired_depth1_m),
        })
        .collect();
    let sup = &lp.hoist_state().sup;
    let trips = FUNCTIONS
        .iter()
        .filter_map(|f| {
            let i = *f as usize;
            sup.first[i].map(|t| TripLine {
                function: f.name().into(),
                first_s: t.t_s,
                value: t.value,
                unit: f.unit().into(),
                count: sup.counts[i],
                action: lp.hoist().supervision.actions[i].name().into(),
            })
        })
        .collect();
    let expects: Vec<ExpectLine> = ev
        .expects
        .iter()
        .zip(&ev.states)
        .map(|(x, st)| {
            let (pass, measured) = st.judge(x);
            ExpectLine {
                label: x.label.clone(),
                pass,
                measured,
            }
        })
        .collect();
    let c = lp.counters();
    let g = Counters::get;
    let mut counters = std::collections::BTreeMap::new();
    for (k, v) in [
        ("ticks", g(&c.ticks)),
        ("commands_applied", g(&c.commands)),
        ("frames_rejected", g(&c.rejected)),
        ("watchdog_trips", g(&c.watchdog_trips)),
        ("supervision_trips", g(&c.supervision_trips)),
        ("safety_circuit_trips", g(&c.safety_circuit_trips)),
        ("events_applied", g(&c.events_applied)),
        ("injected_rx_dropped", g(&c.injected_rx_dropped)),
        ("injected_tx_dropped", g(&c.injected_tx_dropped)),
        ("injected_corrupted", g(&c.injected_corrupted)),
        ("saturated_signals", g(&c.saturated_signals)),
        (
            "drive_limited_ticks",
            lp.hoist_state().act.drive_limited_ticks,
        ),
        ("slip_episodes", lp.hoist_state().wheel.slip_events),
        ("stalls", g(&c.stalls)),
    ] {
        counters.insert(k.to_string(), v);
    }
    let mode = lp.mode().name();
    let model = crate::model::build(cfg).label();
    ScenarioReport {
        name: s.name.clone(),
        description: s.description.clone(),
        model,
        run_s: lp.t_s(),
        passed: expects.iter().all(|x| x.pass),
        events,
        trips,
        expects,
        peak_tension_n: ev.peak_tension_n,
        min_tension_n: ev.min_tension_n,
        peak_speed_m_s: ev.peak_speed_m_s,
        max_slip_m: ev.max_slip_m,
        final_depth1_m: lp.outputs().cabin[0].depth_m,
        final_mode: mode.into(),
        last_brake_stop_decel_m_s2: lp.hoist_state().sup.last_stop_decel_m_s2,
        counters,
    }
}
