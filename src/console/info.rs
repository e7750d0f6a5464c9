//! What the console page needs once: the shaft to draw to scale, its limits and zones, the
//! names of every lamp, the fault catalogue and the scenario's events and expectations.

use crate::config::Config;
use crate::plant::hoist::supervision::FUNCTIONS;
use crate::rt::flags::LOOP_FLAGS;
use serde::Serialize;

/// One supervision function.
#[derive(Debug, Clone, Serialize)]
pub struct FunctionInfo {
    /// Name.
    pub name: &'static str,
    /// Unit of its trip value.
    pub unit: &'static str,
    /// Its action: `trip` or `report`.
    pub action: &'static str,
}

/// One loop flag.
#[derive(Debug, Clone, Serialize)]
pub struct FlagInfo {
    /// Name.
    pub name: &'static str,
    /// Bit in [`crate::rt::snapshot::LiveView::flags`].
    pub bit: u16,
}

/// One fault kind of the catalogue.
#[derive(Debug, Clone, Serialize)]
pub struct FaultInfo {
    /// Kind (as in `hoistsim inject KIND`).
    pub kind: &'static str,
    /// Its parameters (besides `duration_s`).
    pub params: &'static [&'static str],
}

/// The scenario, if one runs.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioInfo {
    /// Name.
    pub name: String,
    /// Events: (name, kind).
    pub events: Vec<(String, String)>,
    /// Expectation labels.
    pub expects: Vec<String>,
}

/// Everything static.
#[derive(Debug, Clone, Serialize)]
pub struct Info {
    /// The config's description.
    pub title: String,
    /// Rope model label.
    pub model: String,
    /// Tail-loop depth, m.
    pub depth_m: f64,
    /// Rope radius on the wheel, m.
    pub radius_m: f64,
    /// Each cabin's normal stops `[top, bottom]`, m.
    pub stops_m: [[f64; 2]; 2],
    /// Slow-down switch depths per cabin `[top, bottom]`, m.
    pub slowdown_m: [[f64; 2]; 2],
    /// Limit switch depths per cabin, m.
    pub limit_m: [[f64; 2]; 2],
    /// Overwind limit per cabin, m.
    pub overwind_m: [f64; 2],
    /// Underwind limit per cabin, m.
    pub underwind_m: [f64; 2],
    /// Speed envelope: mid-shaft limit, m/s.
    pub speed_mid_m_s: f64,
    /// Speed envelope: creep speed at a stop, m/s.
    pub speed_creep_m_s: f64,
    /// Speed envelope: deceleration near the ends, m/s^2.
    pub speed_decel_m_s2: f64,
    /// Static wheel tension of each branch at the start, N.
    pub static_tension_n: [f64; 2],
    /// Breaking strength, N.
    pub breaking_n: f64,
    /// Overload threshold, N.
    pub overload_n: f64,
    /// Slack threshold, N.
    pub slack_n: f64,
    /// Drive torque limit, N m.
    pub drive_limit_nm: f64,
    /// Full safety-brake torque, N m.
    pub brake_full_nm: f64,
    /// Mode names by code.
    pub modes: [&'static str; 5],
    /// Supervision functions in bit order.
    pub functions: Vec<FunctionInfo>,
    /// Loop flags.
    pub flags: Vec<FlagInfo>,
    /// Fault catalogue.
    pub faults: Vec<FaultInfo>,
    /// The scenario, if one runs.
    pub scenario: Option<ScenarioInfo>,
    /// Controls are wired (an injection channel exists).
    pub controls: bool,
    /// The trip can be started and stopped from the console.
    pub trip_control: bool,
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
            controls: false,
            trip_control: false,
        }
    }
}
