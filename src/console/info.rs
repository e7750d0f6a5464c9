//! What the console page needs once: the shaft to draw to scale, its limits and zones, the
//! names of every lamp, the fault catalogue and the scenario's events and expectations.

use crate::config::Config;
use crate::plant::hoist::supervision::FUNCTIONS;
use crate::rt::flags::LOOP_FLAGS;
use serde::Serialize;

/// One supervision function.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct FunctionInfo {
    /// Name.
    pub(crate) name: &'static str,
    /// Unit of its trip value.
    pub(crate) unit: &'static str,
    /// Its action: `trip` or `report`.
    pub(crate) action: &'static str,
}

/// One loop flag.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct FlagInfo {
    /// Name.
    pub(crate) name: &'static str,
    /// Bit in [`crate::rt::snapshot::LiveView::flags`].
    pub(crate) bit: u16,
}

/// One fault kind of the catalogue.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct FaultInfo {
    /// Kind (as in `hoistsim inject KIND`).
    pub(crate) kind: &'static str,
    /// Its parameters (besides `duration_s`).
    pub(crate) params: &'static [&'static str],
}

/// The scenario, if one runs.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct ScenarioInfo {
    /// Name.
    pub(crate) name: String,
    /// Events: (name, kind).
    pub(crate) events: Vec<(String, String)>,
    /// Expectation labels.
    pub(crate) expects: Vec<String>,
}

/// A CANopen run: what the page needs to name the drive's state.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct CanOpenInfo {
    /// The drive's node id.
    pub(crate) drive_node_id: u8,
    /// CiA 402 state names; the live view's `canopen_drive_state` is 1 + an index here.
    pub(crate) drive_states: Vec<&'static str>,
    /// NMT state names; the live view's `canopen_nmt` is 1 + an index here.
    pub(crate) nmt_states: Vec<&'static str>,
}

/// Everything static.
#[derive(Debug, Clone, Serialize)]
pub struct Info {
    /// The config's description.
    pub(crate) title: String,
    /// Rope model label.
    pub(crate) model: String,
    /// Tail-loop depth, m.
    pub(crate) depth_m: f64,
    /// Rope radius on the wheel, m.
    pub(crate) radius_m: f64,
    /// Each cabin's normal stops `[top, bottom]`, m.
    pub(crate) stops_m: [[f64; 2]; 2],
    /// Slow-down switch depths per cabin `[top, bottom]`, m.
    pub(crate) slowdown_m: [[f64; 2]; 2],
    /// Limit switch depths per cabin, m.
    pub(crate) limit_m: [[f64; 2]; 2],
    /// Overwind limit per cabin, m.
    pub(crate) overwind_m: [f64; 2],
    /// Underwind limit per cabin, m.
    pub(crate) underwind_m: [f64; 2],
    /// Speed envelope: mid-shaft limit, m/s.
    pub(crate) speed_mid_m_s: f64,
    /// Speed envelope: creep speed at a stop, m/s.
    pub(crate) speed_creep_m_s: f64,
    /// Speed envelope: deceleration near the ends, m/s^2.
    pub(crate) speed_decel_m_s2: f64,
    /// Static wheel tension of each branch at the start, N.
    pub(crate) static_tension_n: [f64; 2],
    /// Breaking strength, N (of the set, for a head-rope set).
    pub(crate) breaking_n: f64,
    /// Head ropes per side (the view's `rope_*` entries beyond it are 0).
    pub(crate) ropes: usize,
    /// Overload threshold, N.
    pub(crate) overload_n: f64,
    /// Slack threshold, N.
    pub(crate) slack_n: f64,
    /// Drive torque limit, N m.
    pub(crate) drive_limit_nm: f64,
    /// Full safety-brake torque, N m.
    pub(crate) brake_full_nm: f64,
    /// Mode names by code.
    pub(crate) modes: [&'static str; 5],
    /// Supervision functions in bit order.
    pub(crate) functions: Vec<FunctionInfo>,
    /// Loop flags.
    pub(crate) flags: Vec<FlagInfo>,
    /// Fault catalogue.
    pub(crate) faults: Vec<FaultInfo>,
    /// The scenario, if one runs.
    pub(crate) scenario: Option<ScenarioInfo>,
    /// The CANopen profile's drive, when the run speaks CANopen (None: the DBC).
    pub(crate) canopen: Option<CanOpenInfo>,
    /// Controls are wired (an injection channel exists).
    pub(crate) controls: bool,
    /// The trip can be started and stopped from the console.
    pub(crate) trip_control: bool,
}

impl Info {
    /// From the shaft's config and the scenario that runs on it, if any.
    pub fn new(cfg: &Config, scenario: Option<&crate::scenario::Scenario>) -> Self {
        let model = crate::model::build(cfg);
        let p = &model.params;
        let h = &model.hoist;
        let sup = &h.supervision;
        let kinds: Vec<FaultInfo> = crate::scenario::event::KINDS
            .iter()
            .map(|k| FaultInfo {
                kind: k,
                params: crate::scenario::file::KIND_PARAMS
                    .iter()
                    .find(|(n, _)| n == k)
                    .map_or(&[], |(_, ps)| ps),
            })
            .collect();
        Self {
            title: cfg.description.clone(),
            model: model.label(),
            depth_m: p.depth_m,
            radius_m: p.radius_m,
            stops_m: sup.stops_m,
            slowdown_m: h.sensors.slowdown_m,
            limit_m: h.sensors.limit_m,
            overwind_m: sup.overwind_m,
            underwind_m: sup.underwind_m,
            speed_mid_m_s: sup.speed_mid_m_s,
            speed_creep_m_s: sup.speed_creep_m_s,
            speed_decel_m_s2: sup.speed_decel_m_s2,
            static_tension_n: [
                p.static_tension_drum_n(0, p.l0_m[0]),
                p.static_tension_drum_n(1, p.l0_m[1]),
            ],
            breaking_n: p.breaking_strength_n,
            ropes: p.rope_count,
            overload_n: sup.overload_n,
            slack_n: sup.slack_n,
            drive_limit_nm: h.actuators.drive_limit_nm,
            brake_full_nm: h.actuators.brake_full_nm,
            modes: ["?", "Ready", "Running", "SafeState", "Fault"],
            functions: FUNCTIONS
                .iter()
                .map(|f| FunctionInfo {
                    name: f.name(),
                    unit: f.unit(),
                    action: sup.actions[*f as usize].name(),
                })
                .collect(),
            flags: LOOP_FLAGS
                .iter()
                .map(|(f, n)| FlagInfo {
                    name: n,
                    bit: f.bit(),
                })
                .collect(),
            faults: kinds,
            scenario: scenario.map(|s| ScenarioInfo {
                name: s.name.clone(),
                events: s
                    .events
                    .iter()
                    .map(|e| (e.name.clone(), e.action.name().to_string()))
                    .collect(),
                expects: s.expects.iter().map(|x| x.label.clone()).collect(),
            }),
            canopen: (cfg.hil.profile == crate::config::Profile::Canopen).then(|| CanOpenInfo {
                drive_node_id: cfg.canopen.drive_node_id,
                drive_states: crate::can::canopen::cia402::DriveState::ALL
                    .iter()
                    .map(|s| s.name())
                    .collect(),
                nmt_states: crate::can::canopen::node::Nmt::ALL
                    .iter()
                    .map(|s| s.name())
                    .collect(),
            }),
            controls: false,
            trip_control: false,
        }
    }
}
