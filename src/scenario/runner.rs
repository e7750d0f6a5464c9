//! Run a scenario against the reference controller in virtual time: plant and controller
//! in one process over an in-memory bus, one command per plant tick, the plant publishing at
//! its configured rate. Deterministic: the same scenario gives the same report, whatever the
//! machine's load.

use super::file::{controller_config, default_duration_s, Scenario, ScenarioError};
use super::report::{EventLine, ExpectLine, ScenarioReport, TripLine};
use super::EventEngine;
use crate::can::memory::MemoryBus;
use crate::can::Bus;
use crate::config::Config;
use crate::controller::RefController;
use crate::model::settings::{LoopSettings, Transport};
use crate::plant::hoist::supervision::FUNCTIONS;
use crate::rt::hooks::TickHooks;
use crate::rt::session::{Driver, Session, Virtual};
use crate::rt::stats::{Counters, SharedCounters};
use crate::rt::stop::{Shutdown, StopWhen};
use crate::rt::HilLoop;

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
pub(crate) struct Watched<'a> {
    /// The operators' injections (the console and any other injector).
    pub(crate) injections: crate::scenario::live::LiveInjections,
    /// The trip's start/stop; the trip waits while it says `Hold` (ticks spent holding do
    /// not count against the scenario's duration).
    pub(crate) trip: std::sync::Arc<crate::rt::hooks::TripControl>,
    /// Ends the run early (signals); a signal is recorded as the run's interruption.
    pub(crate) stop: Shutdown,
    /// Called once the loop exists, with its live view and counters (starts the console).
    pub(crate) started: &'a mut dyn FnMut(
        std::sync::Arc<crate::rt::snapshot::SnapshotCell>,
        SharedCounters,
    ) -> Result<(), ScenarioError>,
}

/// [`run`], optionally [`Watched`]: one [`Session`] in virtual time with the reference
/// controller in this process. Without a fixed duration it ends 5 s after the controller's
/// trip is done, or once the plant has rested in its safe state, wheel held, for 5 s.
pub(crate) fn run_with(
    s: &Scenario,
    cfg: &Config,
    record: Option<&std::path::Path>,
    force: bool,
    watched: Option<Watched<'_>>,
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
    let settings = LoopSettings::of(cfg, Transport::InProcess, false).with_in_process_controller();
    let model = crate::model::build(cfg);
    let mut session = Session::new(model, settings, plant_bus, EventEngine::from_scenario(s));
    if let Some(dir) = record {
        let text = toml::to_string(cfg).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        session
            .record(dir, &text, "vcan0", force, true)
            .map_err(|e| ScenarioError::Io {
                path: dir.display().to_string(),
                message: e.to_string(),
            })?;
    }
    let (stop, hold, pace) = match watched {
        Some(w) => {
            session.injections(w.injections.rx, w.injections.acks);
            (w.started)(session.snapshot(), session.counters())?;
            (w.stop, Some(w.trip), true)
        }
        None => (Shutdown::default(), None, false),
    };
    let open_ended = s.duration_s.is_none();
    let ended = session.run(
        Driver::Virtual(Virtual {
            controller: &mut ctrl,
            bus: &mut ctrl_bus,
            force_publish: false,
            pace,
            hold,
            after_done_ticks: open_ended.then(|| (5.0 / cfg.sim.dt_s).round() as u64),
        }),
        StopWhen {
            max_ticks: Some((duration / cfg.sim.dt_s).round() as u64),
            safe_and_held_s: open_ended.then_some(5.0),
        },
        &stop,
    );
    if let Some(sig) = ended.interrupted_by {
        tracing::warn!(
            t_s = ended.lp.t_s(),
            signal = sig,
            "stopped by a signal: the report covers the run so far"
        );
    }
    log_trips(&ended.lp);
    if let Some(e) = ended.recording_error {
        return Err(ScenarioError::Io {
            path: "recording".into(),
            message: e,
        });
    }
    let report = report_of(s, &ended.lp);
    Ok((report, ended.lp))
}

/// Every supervision trip of the run, logged once it is over (the loop never formats).
fn log_trips<B: Bus, H: TickHooks>(lp: &HilLoop<B, H>) {
    for e in lp.log().iter() {
        if let crate::rt::log::LoopEventKind::SupervisionTrip { function, value } = e.kind {
            tracing::warn!(
                t_s = e.t_s,
                function = function.name(),
                value,
                unit = function.unit(),
                "supervision trip"
            );
        }
    }
}

/// The event engine of a loop's hooks.
pub(crate) trait HasEngine {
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
pub(crate) fn report_of<B: Bus, H: TickHooks + HasEngine>(
    s: &Scenario,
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
                bound: x.bound(),
                at_s: st.t_value_s.is_finite().then_some(st.t_value_s),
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
        (
            "rope_capstan_episodes",
            lp.hoist_state().wheel.rope_over_events,
        ),
        ("rope_capstan_ticks", lp.hoist_state().wheel.rope_over_ticks),
        ("stalls", g(&c.stalls)),
    ] {
        counters.insert(k.to_string(), v);
    }
    let mode = lp.mode().name();
    let model = lp.model().label();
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
