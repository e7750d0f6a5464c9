//! The scenario file (TOML): which shaft, how the reference controller drives, what happens
//! when (`[[event]]`), and what must follow (`[[expect]]`). Parsed strictly: unknown keys,
//! unknown kinds, missing or contradictory parameters are errors naming the row and the key.

use super::event::{Action, Trigger, KINDS};
use super::expect::{Expect, ExpectKind, Flag, FunctionSel, Reference};
use super::signal::Signal;
use crate::plant::hoist::faults::PlantFaultEvent;
use crate::plant::hoist::supervision::Function;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a scenario was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    /// The scenario file cannot be read (missing, not a file, too large).
    #[error("cannot read scenario {path}: {message}")]
    Read {
        /// Path.
        path: String,
        /// OS error.
        message: String,
    },
    /// Running the scenario failed (its recording, its console).
    #[error("{path}: {message}")]
    Io {
        /// Path.
        path: String,
        /// OS error.
        message: String,
    },
    /// TOML or schema.
    #[error("scenario does not parse: {0}")]
    Parse(String),
    /// A row breaks a rule.
    #[error("scenario {row}: {message}")]
    Invalid {
        /// e.g. `event 2 ("estop")`.
        row: String,
        /// What is wrong.
        message: String,
    },
}

/// Controller overrides (`[controller]`): how the reference controller drives this rehearsal.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ControllerOverrides {
    /// Trip acceleration, m/s^2.
    pub(crate) acceleration_m_s2: Option<f64>,
    /// Trip speed, m/s.
    pub(crate) max_speed_m_s: Option<f64>,
    /// Target (nominal) depth of cabin 1, m.
    pub(crate) target_depth1_m: Option<f64>,
    /// Hold the target this long before braking, s.
    pub(crate) settle_s: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    name: Option<String>,
    #[serde(default)]
    description: String,
    config: Option<String>,
    duration_s: Option<f64>,
    #[serde(default)]
    controller: ControllerOverrides,
    /// Keys merged over the shaft config for this rehearsal (e.g. `[plant.hil]`
    /// `brake_torque_nm = ...`); validated like the config itself.
    plant: Option<toml::Table>,
    #[serde(default, rename = "event")]
    events: Vec<RawEvent>,
    #[serde(default, rename = "expect")]
    expects: Vec<RawExpect>,
}

/// One event row as written (also the line format of `hoistsim inject`).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEvent {
    name: Option<String>,
    kind: String,
    at_s: Option<f64>,
    at_depth_m: Option<f64>,
    when: Option<String>,
    duration_s: Option<f64>,
    cabin: Option<u8>,
    branch: Option<u8>,
    end: Option<String>,
    mass_kg: Option<f64>,
    factor: Option<f64>,
    rope: Option<u8>,
    remaining: Option<f64>,
    counts_per_s: Option<f64>,
    offset_n: Option<f64>,
    probability: Option<f64>,
    delay_s: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExpect {
    kind: String,
    function: Option<String>,
    within_s: Option<f64>,
    after: Option<String>,
    after_depth_m: Option<f64>,
    cabin: Option<u8>,
    signal: Option<String>,
    below: Option<f64>,
    above: Option<f64>,
    flag: Option<String>,
    below_m: Option<f64>,
    above_m: Option<f64>,
}

/// One validated event.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Name (for `after = ...` and the report).
    pub name: String,
    /// What it does.
    pub(crate) action: Action,
    /// When.
    pub(crate) trigger: Trigger,
    /// Undone after this long, s (None = stays).
    pub(crate) duration_s: Option<f64>,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Description.
    pub(crate) description: String,
    /// Shaft config (resolved against the scenario's directory), if given.
    pub config: Option<PathBuf>,
    /// Longest run, plant s (None: the trip's duration + 10 s).
    pub(crate) duration_s: Option<f64>,
    /// Reference controller overrides.
    pub(crate) controller: ControllerOverrides,
    /// Config keys merged over the shaft config (`[plant]`).
    pub(crate) plant: Option<toml::Table>,
    /// Events.
    pub(crate) events: Vec<Event>,
    /// Expectations.
    pub(crate) expects: Vec<Expect>,
}

fn invalid(row: String, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        row,
        message: message.into(),
    }
}

fn finite(row: &str, key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(
            row.into(),
            format!("`{key}` = {v} must be a finite number"),
        ))
    }
}

fn need(row: &str, key: &str, v: Option<f64>) -> Result<f64, ScenarioError> {
    match v {
        Some(x) => finite(row, key, x),
        None => Err(invalid(row.into(), format!("needs `{key}`"))),
    }
}

fn index(row: &str, key: &str, v: Option<u8>) -> Result<usize, ScenarioError> {
    match v {
        Some(1) => Ok(0),
        Some(2) => Ok(1),
        Some(x) => Err(invalid(row.into(), format!("`{key}` = {x} must be 1 or 2"))),
        None => Err(invalid(row.into(), format!("needs `{key}` (1 or 2)"))),
    }
}

fn probability(row: &str, v: Option<f64>) -> Result<f64, ScenarioError> {
    let p = finite(row, "probability", v.unwrap_or(1.0))?;
    if !(0.0..=1.0).contains(&p) {
        return Err(invalid(
            row.into(),
            format!("`probability` = {p} must be in [0, 1]"),
        ));
    }
    Ok(p)
}

/// Parse `"signal > value"` or `"signal < value"`.
fn parse_when(row: &str, s: &str) -> Result<Trigger, ScenarioError> {
    let (op, above) = if s.contains('>') {
        ('>', true)
    } else if s.contains('<') {
        ('<', false)
    } else {
        return Err(invalid(
            row.into(),
            format!("`when` = {s:?} must read \"signal > value\" or \"signal < value\""),
        ));
    };
    let mut it = s.splitn(2, op);
    let name = it.next().unwrap_or("").trim();
    let val = it.next().unwrap_or("").trim();
    let signal = Signal::parse(name).ok_or_else(|| {
        invalid(
            row.into(),
            format!(
                "`when`: unknown signal {name:?}; known: {}",
                Signal::all_names()
            ),
        )
    })?;
    let value: f64 = val
        .parse()
        .map_err(|_| invalid(row.into(), format!("`when`: {val:?} is not a number")))?;
    Ok(Trigger::When {
        signal,
        above,
        value: finite(row, "when", value)?,
    })
}

/// Validate one event row. `live`: no trigger allowed (it fires now).
pub(crate) fn event_from_raw(r: &RawEvent, row: &str, live: bool) -> Result<Event, ScenarioError> {
    let triggers = [r.at_s.is_some(), r.at_depth_m.is_some(), r.when.is_some()]
        .iter()
        .filter(|x| **x)
        .count();
    let trigger = if live {
        if triggers > 0 {
            return Err(invalid(
                row.into(),
                "a live injection fires now: no at_s, at_depth_m or when",
            ));
        }
        Trigger::Now
    } else {
        if triggers != 1 {
            return Err(invalid(
                row.into(),
                "needs exactly one trigger: at_s, at_depth_m (with cabin) or when",
            ));
        }
        if let Some(t) = r.at_s {
            let t = bounded(row, "at_s", t, 0.0, MAX_TIME_S)?;
            Trigger::AtTime(t)
        } else if let Some(d) = r.at_depth_m {
            Trigger::AtDepth {
                cabin: index(row, "cabin", Some(r.cabin.unwrap_or(1)))?,
                depth_m: finite(row, "at_depth_m", d)?,
            }
        } else {
            parse_when(row, r.when.as_deref().unwrap_or(""))?
        }
    };
    let end = |r: &RawEvent| -> Result<usize, ScenarioError> {
        match r.end.as_deref() {
            Some("wheel") => Ok(0),
            Some("cabin") => Ok(1),
            Some(x) => Err(invalid(
                row.into(),
                format!("`end` = {x:?} must be \"wheel\" or \"cabin\""),
            )),
            None => Err(invalid(row.into(), "needs `end` (\"wheel\" or \"cabin\")")),
        }
    };
    fields_belong(r, row)?;
    let action = match r.kind.as_str() {
        "payload" => Action::Plant(PlantFaultEvent::Payload {
            cabin: index(row, "cabin", r.cabin)?,
            delta_kg: bounded(row, "mass_kg", need(row, "mass_kg", r.mass_kg)?, -1e6, 1e6)?,
        }),
        "rope-stiffness" | "rope-damping" => {
            let f = need(row, "factor", r.factor)?;
            if !(f > 0.0 && f <= 1e12) {
                return Err(invalid(
                    row.into(),
                    format!("`factor` = {f} must be in (0, 1e12]"),
                ));
            }
            if r.kind == "rope-stiffness" {
                let rope = match r.rope {
                    None => None,
                    Some(n) if (1..=crate::plant::MAX_ROPES as u8).contains(&n) => Some(n - 1),
                    Some(n) => {
                        return Err(invalid(
                            row.into(),
                            format!(
                                "`rope` = {n} must be 1 to {} (a rope of the set; leave it out for every rope)",
                                crate::plant::MAX_ROPES
                            ),
                        ))
                    }
                };
                Action::Plant(PlantFaultEvent::RopeStiffness { factor: f, rope })
            } else {
                Action::Plant(PlantFaultEvent::RopeDamping { factor: f })
            }
        }
        "brake-fade" => {
            let x = need(row, "remaining", r.remaining)?;
            if !(0.0..=1.0).contains(&x) {
                return Err(invalid(
                    row.into(),
                    format!("`remaining` = {x} must be in [0, 1]"),
                ));
            }
            Action::Plant(PlantFaultEvent::BrakeFade { remaining: x })
        }
        "encoder-freeze" => Action::Plant(PlantFaultEvent::EncoderFreeze),
        "encoder-drift" => Action::Plant(PlantFaultEvent::EncoderDrift {
            counts_per_s: bounded(
                row,
                "counts_per_s",
                need(row, "counts_per_s", r.counts_per_s)?,
                -1e9,
                1e9,
            )?,
        }),
        "load-cell-stuck" => Action::Plant(PlantFaultEvent::LoadCellStuck {
            branch: index(row, "branch", r.branch)?,
            end: end(r)?,
        }),
        "load-cell-offset" => Action::Plant(PlantFaultEvent::LoadCellOffset {
            branch: index(row, "branch", r.branch)?,
            end: end(r)?,
            offset_n: bounded(
                row,
                "offset_n",
                need(row, "offset_n", r.offset_n)?,
                -1e9,
                1e9,
            )?,
        }),
        "command-drop" => Action::CommandDrop {
            probability: probability(row, r.probability)?,
        },
        "command-delay" => {
            let d = need(row, "delay_s", r.delay_s)?;
            if !(0.0..=10.0).contains(&d) {
                return Err(invalid(
                    row.into(),
                    format!("`delay_s` = {d} must be in [0, 10] s"),
                ));
            }
            Action::CommandDelay { delay_s: d }
        }
        "command-corrupt" => Action::CommandCorrupt,
        "plant-frame-drop" => Action::PlantFrameDrop {
            probability: probability(row, r.probability)?,
        },
        "bus-off" => Action::BusOff,
        "controller-silence" => Action::ControllerSilence,
        "emergency-stop" => Action::EmergencyStop,
        k => {
            return Err(invalid(
                row.into(),
                format!("unknown kind {k:?}; known: {}", KINDS.join(", ")),
            ))
        }
    };
    let duration_s = match r.duration_s {
        Some(d) => {
            let d = finite(row, "duration_s", d)?;
            if !(d > 0.0 && d <= MAX_TIME_S) {
                return Err(invalid(
                    row.into(),
                    format!("`duration_s` = {d} must be in (0, {MAX_TIME_S:e}] s"),
                ));
            }
            if matches!(action, Action::EmergencyStop) {
                return Err(invalid(
                    row.into(),
                    "an emergency stop latches: no duration_s",
                ));
            }
            Some(d)
        }
        None => None,
    };
    Ok(Event {
        name: r.name.clone().unwrap_or_else(|| r.kind.clone()),
        action,
        trigger,
        duration_s,
    })
}

/// Longest time a scenario, an event or an expectation may name, s (about 11.6 days).
pub(crate) const MAX_TIME_S: f64 = 1e6;

fn bounded(row: &str, key: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ScenarioError> {
    let v = finite(row, key, v)?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(invalid(
            row.into(),
            format!("`{key}` = {v} must be in [{lo}, {hi}]"),
        ))
    }
}

/// The parameters each event kind takes (kinds not listed take none beyond the common
/// `duration_s`, `at_s`, triggers and name). The console's fault buttons show these fields.
pub(crate) const KIND_PARAMS: &[(&str, &[&str])] = &[
    ("payload", &["cabin", "mass_kg"]),
    ("rope-stiffness", &["factor", "rope"]),
    ("rope-damping", &["factor"]),
    ("brake-fade", &["remaining"]),
    ("encoder-drift", &["counts_per_s"]),
    ("load-cell-stuck", &["branch", "end"]),
    ("load-cell-offset", &["branch", "end", "offset_n"]),
    ("command-drop", &["probability"]),
    ("plant-frame-drop", &["probability"]),
    ("command-delay", &["delay_s"]),
];

/// Refuse parameters that belong to another kind of event (they would be ignored silently).
fn fields_belong(r: &RawEvent, row: &str) -> Result<(), ScenarioError> {
    let own: &[&str] = KIND_PARAMS
        .iter()
        .find(|(k, _)| *k == r.kind)
        .map_or(&[], |(_, ps)| ps);
    let given = [
        ("cabin", r.cabin.is_some() && r.at_depth_m.is_none()),
        ("branch", r.branch.is_some()),
        ("end", r.end.is_some()),
        ("mass_kg", r.mass_kg.is_some()),
        ("factor", r.factor.is_some()),
        ("rope", r.rope.is_some()),
        ("remaining", r.remaining.is_some()),
        ("counts_per_s", r.counts_per_s.is_some()),
        ("offset_n", r.offset_n.is_some()),
        ("probability", r.probability.is_some()),
        ("delay_s", r.delay_s.is_some()),
    ];
    for (name, present) in given {
        if present && !own.contains(&name) {
            return Err(invalid(
                row.into(),
                format!("`{name}` does not apply to kind {:?}", r.kind),
            ));
        }
    }
    Ok(())
}

/// Parse one live-injection line (`hoistsim inject`): the keys of an event row without a
/// trigger, e.g. `kind = "encoder-freeze"` and `duration_s = 2`, one per line or
/// comma-separated inside braces.
pub fn parse_live(text: &str) -> Result<Event, ScenarioError> {
    let t = text.trim();
    let doc = if t.starts_with('{') {
        format!("e = {t}")
    } else {
        format!("e = {{ {t} }}")
    };
    #[derive(Deserialize)]
    struct W {
        e: RawEvent,
    }
    let w: W = toml::from_str(&doc).map_err(|e| ScenarioError::Parse(e.message().to_string()))?;
    event_from_raw(&w.e, "injection", true)
}

fn expect_from_raw(r: &RawExpect, row: &str, events: &[Event]) -> Result<Expect, ScenarioError> {
    let reference = if let Some(name) = &r.after {
        if !events.iter().any(|e| &e.name == name) {
            return Err(invalid(
                row.into(),
                format!("`after` = {name:?} names no event"),
            ));
        }
        Reference::Event(name.clone())
    } else if let Some(d) = r.after_depth_m {
        Reference::Depth {
            cabin: index(row, "cabin", Some(r.cabin.unwrap_or(1)))?,
            depth_m: finite(row, "after_depth_m", d)?,
        }
    } else {
        Reference::Start
    };
    let function = |r: &RawExpect| -> Result<FunctionSel, ScenarioError> {
        match r.function.as_deref() {
            Some("any") => Ok(FunctionSel::Any),
            Some(n) => Function::parse(n).map(FunctionSel::One).ok_or_else(|| {
                invalid(row.into(), format!(
                    "unknown function {n:?}; known: any, overwind, underwind, overspeed, slack-rope, overload, rope-slip, brake-decel-high, brake-decel-low, rope-imbalance"
                ))
            }),
            None => Err(invalid(row.into(), "needs `function`")),
        }
    };
    let signal = |r: &RawExpect| -> Result<Signal, ScenarioError> {
        let n = r
            .signal
            .as_deref()
            .ok_or_else(|| invalid(row.into(), "needs `signal`"))?;
        Signal::parse(n).ok_or_else(|| {
            invalid(
                row.into(),
                format!("unknown signal {n:?}; known: {}", Signal::all_names()),
            )
        })
    };
    let within = match r.within_s {
        Some(w) => Some(bounded(row, "within_s", w, 0.0, MAX_TIME_S)?),
        None => None,
    };
    if within.is_some() && !matches!(r.kind.as_str(), "trip" | "flag") {
        return Err(invalid(
            row.into(),
            format!(
                "`within_s` does not apply to kind {:?} (only to trip and flag: a max, min, final, no-trip or stop-distance holds over the whole run)",
                r.kind
            ),
        ));
    }
    let kind = match r.kind.as_str() {
        "trip" => ExpectKind::Trip {
            function: function(r)?,
            within_s: within,
        },
        "no-trip" => ExpectKind::NoTrip {
            function: function(r)?,
        },
        "max" => ExpectKind::Max {
            signal: signal(r)?,
            below: need(row, "below", r.below)?,
        },
        "min" => ExpectKind::Min {
            signal: signal(r)?,
            above: need(row, "above", r.above)?,
        },
        "final" => {
            if r.below.is_none() && r.above.is_none() {
                return Err(invalid(row.into(), "needs `below`, `above` or both"));
            }
            ExpectKind::Final {
                signal: signal(r)?,
                above: r.above.map(|x| finite(row, "above", x)).transpose()?,
                below: r.below.map(|x| finite(row, "below", x)).transpose()?,
            }
        }
        "stop-distance" => {
            if matches!(reference, Reference::Start) {
                return Err(invalid(
                    row.into(),
                    "needs `after` (the event the stop starts from) or `after_depth_m`",
                ));
            }
            ExpectKind::StopDistance {
                below_m: need(row, "below_m", r.below_m)?,
                above_m: r.above_m.map(|x| finite(row, "above_m", x)).transpose()?,
            }
        }
        "flag" => {
            let n = r
                .flag
                .as_deref()
                .ok_or_else(|| invalid(row.into(), "needs `flag`"))?;
            ExpectKind::Flag {
                flag: Flag::parse(n).ok_or_else(|| {
                    invalid(
                        row.into(),
                        format!(
                            "unknown flag {n:?}; known: {}",
                            crate::rt::flags::LOOP_FLAGS.map(|(_, n)| n).join(", ")
                        ),
                    )
                })?,
                within_s: within,
            }
        }
        k => {
            return Err(invalid(
                row.into(),
                format!(
                "unknown kind {k:?}; known: trip, no-trip, max, min, final, stop-distance, flag"
            ),
            ))
        }
    };
    Ok(Expect {
        label: row.to_string(),
        kind,
        reference,
    })
}

impl Scenario {
    /// Parse and validate `text`; `dir` resolves a relative `config`.
    pub fn from_toml_str(text: &str, dir: &Path) -> Result<Self, ScenarioError> {
        let raw: RawFile = toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        let mut events = Vec::with_capacity(raw.events.len());
        for (i, e) in raw.events.iter().enumerate() {
            let row = format!(
                "event {} ({:?})",
                i + 1,
                e.name.as_deref().unwrap_or(&e.kind)
            );
            let ev = event_from_raw(e, &row, false)?;
            if events.iter().any(|x: &Event| x.name == ev.name) {
                return Err(invalid(
                    row,
                    format!("duplicate event name {:?}: give each a `name`", ev.name),
                ));
            }
            events.push(ev);
        }
        let mut expects = Vec::with_capacity(raw.expects.len());
        for (i, x) in raw.expects.iter().enumerate() {
            let row = format!("expect {} ({})", i + 1, x.kind);
            expects.push(expect_from_raw(x, &row, &events)?);
        }
        let text = |row: &str, s: &str| {
            crate::config::validate::check_text(s).map_err(|rule| invalid(row.into(), rule))
        };
        text("name", raw.name.as_deref().unwrap_or(""))?;
        text("description", &raw.description)?;
        for e in &events {
            text(&format!("event {:?}", e.name), &e.name)?;
        }
        if let Some(d) = raw.duration_s {
            if !(d.is_finite() && d > 0.0 && d <= MAX_SCENARIO_S) {
                return Err(invalid(
                    "duration_s".into(),
                    format!("{d} must be in (0, 3600] s"),
                ));
            }
        }
        let c = &raw.controller;
        for (k, v, hi) in [
            ("controller.acceleration_m_s2", c.acceleration_m_s2, 10.0),
            ("controller.max_speed_m_s", c.max_speed_m_s, 30.0),
            ("controller.settle_s", c.settle_s, 600.0),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0 && v <= hi) {
                    return Err(invalid(k.into(), format!("{v} must be in (0, {hi}]")));
                }
            }
        }
        Ok(Self {
            name: raw.name.unwrap_or_else(|| "unnamed".into()),
            description: raw.description,
            config: raw.config.map(|c| dir.join(c)),
            duration_s: raw.duration_s,
            controller: raw.controller,
            plant: raw.plant,
            events,
            expects,
        })
    }

    /// Load a scenario file.
    pub(crate) fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = crate::config::read_text(path).map_err(|e| ScenarioError::Read {
            path: path.display().to_string(),
            message: match e {
                crate::config::ConfigError::Io { message, .. } => message,
                e => e.to_string(),
            },
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::from_toml_str(&text, dir)
    }
}

fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

impl Scenario {
    /// The shaft config for this rehearsal: `config_text` with the scenario's `[plant]` keys
    /// merged over it, parsed and validated (an unknown key is an error, as in any config).
    pub fn shaft_config(
        &self,
        config_text: &str,
    ) -> Result<crate::config::Config, crate::config::ConfigError> {
        let Some(over) = &self.plant else {
            return crate::model::parse_config(config_text);
        };
        let mut base: toml::Table =
            toml::from_str(config_text).map_err(|e| crate::config::ConfigError::Parse {
                message: e.to_string(),
            })?;
        merge(&mut base, over);
        let text = toml::to_string(&base).map_err(|e| crate::config::ConfigError::Parse {
            message: e.to_string(),
        })?;
        crate::model::parse_config(&text)
    }
}

impl Scenario {
    /// Checks that need the shaft: a payload event may not take a cabin's mass to zero or
    /// below; a depth trigger or reference must lie inside the shaft (one outside never fires,
    /// and an expectation after it would check nothing).
    pub fn check_against(&self, cfg: &crate::config::Config) -> Result<(), ScenarioError> {
        let depth = cfg.shaft.depth_m;
        let inside = |row: &str, d: f64| {
            if (0.0..=depth).contains(&d) {
                Ok(())
            } else {
                Err(invalid(
                    row.into(),
                    format!(
                        "depth {d} m lies outside the shaft [0, {depth}] m: it can never be passed"
                    ),
                ))
            }
        };
        for e in &self.events {
            let row = format!("event {:?}", e.name);
            check_payload(&e.action, cfg, &row)?;
            if let Trigger::AtDepth { depth_m, .. } = e.trigger {
                inside(&row, depth_m)?;
            }
        }
        for x in &self.expects {
            if let Reference::Depth { depth_m, .. } = x.reference {
                inside(&x.label, depth_m)?;
            }
        }
        if self.duration_s.is_none() {
            // The default length follows from the controller's trip: it obeys the same cap
            // as an explicit `duration_s`.
            let ctrl = controller_config(cfg, &self.controller)?;
            let d = default_duration_s(&ctrl, self.controller.settle_s.unwrap_or(3.0));
            if d > MAX_SCENARIO_S {
                return Err(invalid(
                    "[controller]".into(),
                    format!(
                        "the trip (trip.max_speed_m_s = {}, acceleration_m_s2 = {}) would make the rehearsal {d:.0} s long, more than the {MAX_SCENARIO_S} s a scenario may run: give a faster trip or a `duration_s`",
                        ctrl.trip.max_speed_m_s, ctrl.trip.acceleration_m_s2
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Longest a scenario may run, s (its `duration_s`, or the length its trip gives).
pub(crate) const MAX_SCENARIO_S: f64 = 3600.0;

/// Refuse a payload change that would leave cabin `cabin` with no mass.
pub(crate) fn check_payload(
    a: &Action,
    cfg: &crate::config::Config,
    row: &str,
) -> Result<(), ScenarioError> {
    if let Action::Plant(PlantFaultEvent::RopeStiffness { rope: Some(i), .. }) = *a {
        let n = cfg.hoist_rope.ropes_per_side;
        if usize::from(i) >= n {
            return Err(invalid(
                row.into(),
                format!(
                    "`rope` = {} names a rope the shaft does not have (hoist_rope.ropes_per_side = {n})",
                    i + 1
                ),
            ));
        }
    }
    if let Action::Plant(PlantFaultEvent::Payload { cabin, delta_kg }) = *a {
        let c = &cfg.cabins;
        let m = c.empty_mass_kg
            + if cabin == 0 {
                c.payload1_kg
            } else {
                c.payload2_kg
            };
        if m + delta_kg <= 0.0 {
            return Err(invalid(
                row.into(),
                format!(
                    "`mass_kg` = {delta_kg} would leave cabin {} with {} kg",
                    cabin + 1,
                    m + delta_kg
                ),
            ));
        }
    }
    Ok(())
}

/// The controller's configuration: the plant's with the scenario's `[controller]` overrides.
pub(crate) fn controller_config(
    cfg: &crate::config::Config,
    o: &ControllerOverrides,
) -> Result<crate::config::Config, ScenarioError> {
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
pub(crate) fn default_duration_s(ctrl_cfg: &crate::config::Config, settle_s: f64) -> f64 {
    let mut trip = ctrl_cfg.trip.clone();
    trip.start_delay_s = 0.0;
    crate::model::motion_law(&trip).end_time_s() + 0.2 + settle_s + 1.5 + 10.0
}
