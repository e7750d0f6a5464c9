//! The rehearsal report: what fired, what tripped and when, every expectation with its
//! measured value, and the peaks a commissioning engineer asks for first.

use serde::{Deserialize, Serialize};

/// A number that JSON may have written as null (NaN or infinite when it was written).
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One event as it happened.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct EventLine {
    /// Name.
    pub(crate) name: String,
    /// Kind.
    pub(crate) kind: String,
    /// Fire time, s (None: never fired).
    pub(crate) fired_s: Option<f64>,
    /// Cabin 1 depth when it fired, m.
    pub(crate) depth1_m: Option<f64>,
}

/// One supervision trip (the first of its function) and how often it tripped.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TripLine {
    /// Function.
    pub function: String,
    /// First trip, s.
    #[serde(deserialize_with = "nan_if_null")]
    pub(crate) first_s: f64,
    /// Its value.
    #[serde(deserialize_with = "nan_if_null")]
    pub(crate) value: f64,
    /// Unit of the value.
    pub(crate) unit: String,
    /// Trips, count.
    pub(crate) count: u64,
    /// Configured action.
    pub(crate) action: String,
}

/// One expectation judged.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ExpectLine {
    /// Row label.
    pub label: String,
    /// Passed.
    pub pass: bool,
    /// What was measured.
    pub measured: String,
    /// The bound it was judged against.
    pub bound: String,
    /// When the measured value was taken (peak, low, end, hit), plant s; None: never.
    pub at_s: Option<f64>,
}

/// The report.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ScenarioReport {
    /// Scenario name.
    pub name: String,
    /// Its description.
    pub(crate) description: String,
    /// Rope model.
    pub(crate) model: String,
    /// Plant time run, s.
    #[serde(deserialize_with = "nan_if_null")]
    pub(crate) run_s: f64,
    /// Every expectation passed.
    pub passed: bool,
    /// Events.
    pub(crate) events: Vec<EventLine>,
    /// Trips.
    pub trips: Vec<TripLine>,
    /// Expectations.
    pub expects: Vec<ExpectLine>,
    /// Highest rope tension, N.
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_tension_n: f64,
    /// Lowest rope tension, N.
    #[serde(deserialize_with = "nan_if_null")]
    pub(crate) min_tension_n: f64,
    /// Highest wheel surface speed, m/s.
    #[serde(deserialize_with = "nan_if_null")]
    pub(crate) peak_speed_m_s: f64,
    /// Largest accumulated slip, m.
    #[serde(deserialize_with = "nan_if_null")]
    pub max_slip_m: f64,
    /// Cabin 1 depth at the end, m.
    #[serde(deserialize_with = "nan_if_null")]
    pub(crate) final_depth1_m: f64,
    /// Plant mode at the end.
    pub(crate) final_mode: String,
    /// Deceleration of the last safety-brake stop, m/s^2 (0 if none).
    #[serde(deserialize_with = "nan_if_null")]
    pub last_brake_stop_decel_m_s2: f64,
    /// Notable counters (frames dropped by injected faults, rejections, watchdog trips).
    pub counters: std::collections::BTreeMap<String, u64>,
}

impl ScenarioReport {
    /// Plain-text report.
    pub fn text(&self) -> String {
        let mut s = format!("scenario: {}  [{}]\n", self.name, self.model);
        if !self.description.is_empty() {
            s += &format!("  {}\n", self.description);
        }
        s += &format!(
            "  ran {:.3} s of plant time; final mode {}; cabin 1 at {:.3} m\n",
            self.run_s, self.final_mode, self.final_depth1_m
        );
        s += "events:\n";
        if self.events.is_empty() {
            s += "  (none)\n";
        }
        for e in &self.events {
            match e.fired_s {
                Some(t) => {
                    s += &format!(
                        "  {:<24} {:<20} fired at {:>9.3} s, cabin 1 at {:.3} m\n",
                        e.name,
                        e.kind,
                        t,
                        e.depth1_m.unwrap_or(f64::NAN)
                    )
                }
                None => s += &format!("  {:<24} {:<20} never fired\n", e.name, e.kind),
            }
        }
        s += "supervision trips:\n";
        if self.trips.is_empty() {
            s += "  (none)\n";
        }
        for t in &self.trips {
            s += &format!(
                "  {:<18} first at {:>9.3} s, value {:.4} {} ({}x, action {})\n",
                t.function, t.first_s, t.value, t.unit, t.count, t.action
            );
        }
        s += &format!(
            "peaks: tension {:.1} kN (lowest {:.1} kN), wheel speed {:.3} m/s, slip {:.4} m, last brake-stop deceleration {:.3} m/s^2\n",
            self.peak_tension_n / 1e3,
            self.min_tension_n / 1e3,
            self.peak_speed_m_s,
            self.max_slip_m,
            self.last_brake_stop_decel_m_s2
        );
        let nz: Vec<String> = self
            .counters
            .iter()
            .filter(|(_, v)| **v > 0)
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        if !nz.is_empty() {
            s += &format!("counters: {}\n", nz.join(" "));
        }
        s += "expectations:\n";
        if self.expects.is_empty() {
            s += "  (none)\n";
        }
        for x in &self.expects {
            s += &format!(
                "  [{}] {}: {} (bound: {}{})\n",
                if x.pass { "PASS" } else { "FAIL" },
                x.label,
                x.measured,
                x.bound,
                x.at_s
                    .map(|t| format!("; at t = {t:.3} s"))
                    .unwrap_or_default()
            );
        }
        s += &format!("result: {}\n", if self.passed { "PASS" } else { "FAIL" });
        s
    }
}
