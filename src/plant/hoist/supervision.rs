//! Hoist supervision: the protections mine-hoist rules require, evaluated on the plant's truth
//! after every tick. Each function trips on the rising edge of its condition: it latches its
//! status bit (until the loop's recovery edge resets it), counts, records the time and the
//! value that tripped it, and, if its action is `trip`, asks the loop to open the safety
//! circuit (drive off, safety brake on).
//!
//! | function | condition | value |
//! |---|---|---|
//! | overwind | a cabin shallower than its overwind limit | cabin depth, m |
//! | underwind | a cabin deeper than its underwind limit | cabin depth, m |
//! | overspeed | a cabin's speed above the speed-versus-depth envelope | speed, m/s |
//! | slack-rope | a rope tension below the slack threshold, or a lumped element slack; in a set of k ropes also any rope below threshold / k | lowest tension (the rope's own in a set), N |
//! | overload | a tension above the overload limit, or the static safety factor too low; in a set also any rope above limit / k, or any rope's own static safety factor (its breaking strength over its tension) too low | tension (the rope's own in a set), N |
//! | rope-slip | the rope slips on the wheel (capstan limit exceeded) | tension ratio, - |
//! | brake-decel-high / -low | a safety-brake stop decelerates cabin 1 faster / slower than allowed | deceleration, m/s^2 |
//! | rope-imbalance | in a set, a rope's tension departs from the mean of its set (same branch, same end) by more than the configured fraction of that mean; armed only when a limit is configured | largest deviation over the mean, - |
//!
//! Speeds are the conveyances' (the shaft position measurement's view), not the wheel's: the
//! wheel surface of a light wheel on an elastic rope overshoots by metres per second for a
//! few hundred milliseconds when the drive torque drops, and slips under a hard brake, while
//! the cabins carry the kinetic energy that matters.

use crate::plant::output::Outputs;

/// What a supervision function does when it trips.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Action {
    /// Open the safety circuit: drive off, safety brake on.
    Trip,
    /// Latch, count and report only.
    Report,
}

impl Action {
    /// Name as in the config and reports.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Action::Trip => "trip",
            Action::Report => "report",
        }
    }
}

/// A supervision function; its discriminant is its bit in `SupervisionBits`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Function {
    /// Cabin beyond its top limit.
    Overwind = 0,
    /// Cabin beyond its bottom limit.
    Underwind = 1,
    /// Speed above the envelope.
    Overspeed = 2,
    /// Slack rope.
    SlackRope = 3,
    /// Rope overload.
    Overload = 4,
    /// Rope slip on the friction wheel.
    RopeSlip = 5,
    /// Safety-brake deceleration too high.
    BrakeDecelHigh = 6,
    /// Safety-brake deceleration too low.
    BrakeDecelLow = 7,
    /// A rope of a set carries a share of the load too far from the set's mean.
    RopeImbalance = 8,
}

/// Number of supervision functions (the length of every per-function array).
pub(crate) const FUNCTION_COUNT: usize = 9;

/// Every function, in bit order.
pub(crate) const FUNCTIONS: [Function; FUNCTION_COUNT] = [
    Function::Overwind,
    Function::Underwind,
    Function::Overspeed,
    Function::SlackRope,
    Function::Overload,
    Function::RopeSlip,
    Function::BrakeDecelHigh,
    Function::BrakeDecelLow,
    Function::RopeImbalance,
];

impl Function {
    /// Name used in config, scenario files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Function::Overwind => "overwind",
            Function::Underwind => "underwind",
            Function::Overspeed => "overspeed",
            Function::SlackRope => "slack-rope",
            Function::Overload => "overload",
            Function::RopeSlip => "rope-slip",
            Function::BrakeDecelHigh => "brake-decel-high",
            Function::BrakeDecelLow => "brake-decel-low",
            Function::RopeImbalance => "rope-imbalance",
        }
    }
    /// Unit of the value that tripped it.
    pub(crate) fn unit(self) -> &'static str {
        match self {
            Function::Overwind | Function::Underwind => "m",
            Function::Overspeed => "m/s",
            Function::SlackRope | Function::Overload => "N",
            Function::RopeSlip | Function::RopeImbalance => "-",
            Function::BrakeDecelHigh | Function::BrakeDecelLow => "m/s^2",
        }
    }
    /// By name.
    pub(crate) fn parse(s: &str) -> Option<Self> {
        FUNCTIONS.iter().copied().find(|f| f.name() == s)
    }
    /// Its status bit.
    pub fn bit(self) -> u16 {
        1 << self as u8
    }
}

/// Per-site limits, derived once from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SupervisionParams {
    /// Normal stop depth of each cabin, `[top, bottom]`, m.
    pub(crate) stops_m: [[f64; 2]; 2],
    /// Overwind limit per cabin, m.
    pub(crate) overwind_m: [f64; 2],
    /// Underwind limit per cabin, m.
    pub(crate) underwind_m: [f64; 2],
    /// Envelope: mid-shaft speed limit, m/s.
    pub(crate) speed_mid_m_s: f64,
    /// Envelope: creep speed at a stop, m/s.
    pub(crate) speed_creep_m_s: f64,
    /// Envelope: deceleration near the ends, m/s^2.
    pub(crate) speed_decel_m_s2: f64,
    /// Slack threshold, N.
    pub(crate) slack_n: f64,
    /// Overload threshold, N.
    pub(crate) overload_n: f64,
    /// Minimum static safety factor, -.
    pub(crate) min_static_sf: f64,
    /// Breaking strength, N.
    pub(crate) breaking_n: f64,
    /// Brake stop deceleration limits (min, max), m/s^2.
    pub(crate) decel_min_max_m_s2: (f64, f64),
    /// Brake stop measuring window, s.
    pub(crate) decel_window_s: f64,
    /// Action of each function, in bit order.
    pub(crate) actions: [Action; FUNCTION_COUNT],
    /// Head ropes per side: with more than one, slack and overload also watch each rope
    /// against its equal share of the thresholds, and the static safety factor each rope
    /// against its own breaking strength (`breaking_n / ropes`).
    pub(crate) ropes: usize,
    /// Rope imbalance: the largest allowed deviation of a rope's tension from its set's
    /// mean, as a fraction of the mean (-); `None` leaves the function unarmed (no public
    /// norm gives a value, so none is assumed).
    pub(crate) imbalance_fraction: Option<f64>,
    /// Rope imbalance is judged only while the set's mean tension is above this, N (below
    /// it a rope is the slack-rope function's concern, and a ratio to a vanishing mean is
    /// noise): the per-rope slack threshold.
    pub(crate) imbalance_floor_n: f64,
}

impl SupervisionParams {
    /// Speed limit of the envelope with cabin 1 at `depth1_m`, m/s.
    pub(crate) fn speed_limit_m_s(&self, depth1_m: f64) -> f64 {
        let [top, bottom] = self.stops_m[0];
        let d = (depth1_m - top).max(0.0).min((bottom - depth1_m).max(0.0));
        let near = (self.speed_creep_m_s.powi(2) + 2.0 * self.speed_decel_m_s2 * d).sqrt();
        near.min(self.speed_mid_m_s)
    }
}

/// One trip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trip {
    /// Which function.
    pub function: Function,
    /// Plant time, s.
    pub t_s: f64,
    /// The value that tripped it (unit: [`Function::unit`]).
    pub value: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct BrakeStop {
    active: bool,
    full: bool,
    evaluated: bool,
    t_full_s: f64,
    v_full_m_s: f64,
}

/// Supervision state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SupervisionState {
    /// Bits latched since the last reset.
    pub latched: u16,
    /// Conditions true now.
    pub(crate) active: u16,
    /// Trips per function since the start, count.
    pub counts: [u64; FUNCTION_COUNT],
    /// First trip of each function since the start.
    pub first: [Option<Trip>; FUNCTION_COUNT],
    /// The latest trip.
    pub(crate) last: Option<Trip>,
    /// The latest trip of each function.
    pub(crate) last_of: [Option<Trip>; FUNCTION_COUNT],
    /// Functions that tripped in the last evaluation.
    pub(crate) new_trips: u16,
    /// A function whose action is `trip` tripped in the last evaluation.
    pub(crate) trip_request: bool,
    /// Safety-brake stops seen, count.
    pub(crate) brake_stops: u64,
    /// Deceleration of the last evaluated safety-brake stop, m/s^2.
    pub(crate) last_stop_decel_m_s2: f64,
    /// Highest rope tension, low-pass filtered (1 s), for the static safety factor, N.
    pub(crate) static_tension_n: f64,
    /// In a set: the highest single-rope tension, low-pass filtered like
    /// `static_tension_n`, for each rope's own safety factor, N.
    pub(crate) static_rope_tension_n: f64,
    /// In a set: the largest deviation of a rope's tension from its set's mean over the
    /// mean, in the last evaluation (0 for one rope or below the floor), -.
    pub(crate) imbalance: f64,
    /// The wheel has been held this long, s.
    pub(crate) held_s: f64,
    last_t_s: f64,
    stop: BrakeStop,
    was_apply: bool,
}

impl SupervisionState {
    /// Clear the latched bits (the loop's recovery edge).
    pub(crate) fn reset(&mut self) {
        self.latched = 0;
    }

    fn trip(&mut self, p: &SupervisionParams, f: Function, t_s: f64, value: f64) {
        let i = f as usize;
        let t = Trip {
            function: f,
            t_s,
            value,
        };
        self.latched |= f.bit();
        self.new_trips |= f.bit();
        self.counts[i] += 1;
        if self.first[i].is_none() {
            self.first[i] = Some(t);
        }
        self.last = Some(t);
        self.last_of[i] = Some(t);
        if p.actions[i] == Action::Trip {
            self.trip_request = true;
        }
    }

    fn edge(&mut self, p: &SupervisionParams, f: Function, cond: bool, t_s: f64, value: f64) {
        let was = self.active & f.bit() != 0;
        if cond {
            self.active |= f.bit();
            if !was {
                self.trip(p, f, t_s, value);
            }
        } else {
            self.active &= !f.bit();
        }
    }

    /// Evaluate every function on the outputs of the tick just done. `brake_apply` is the
    /// brake demand, `brake_full` whether the brake has developed its decelerating torque
    /// ([`super::actuator::ActuatorState::brake_developed`]).
    pub(crate) fn evaluate(
        &mut self,
        p: &SupervisionParams,
        out: &Outputs,
        brake_apply: bool,
        brake_full: bool,
    ) {
        self.new_trips = 0;
        self.trip_request = false;
        let t = out.t_s;
        // Overwind / underwind: the shallowest and the deepest offender.
        let (mut ow, mut owv, mut uw, mut uwv) = (false, f64::INFINITY, false, f64::NEG_INFINITY);
        for c in 0..2 {
            let d = out.cabin[c].depth_m;
            if d < p.overwind_m[c] {
                ow = true;
                owv = owv.min(d);
            }
            if d > p.underwind_m[c] {
                uw = true;
                uwv = uwv.max(d);
            }
        }
        self.edge(p, Function::Overwind, ow, t, owv);
        self.edge(p, Function::Underwind, uw, t, uwv);
        let v = out.cabin[0]
            .velocity_m_s
            .abs()
            .max(out.cabin[1].velocity_m_s.abs());
        let lim = p.speed_limit_m_s(out.cabin[0].depth_m);
        self.edge(p, Function::Overspeed, v > lim, t, v);
        let mut tmin = f64::INFINITY;
        let mut tmax = f64::NEG_INFINITY;
        for b in &out.branch {
            for x in [b.tension_drum_n, b.tension_cabin_n] {
                tmin = tmin.min(x);
                tmax = tmax.max(x);
            }
        }
        // A set of ropes: every rope against its equal share of the set's thresholds (the
        // rope's own tension is the value). One rope is the branch.
        let (mut slack_rope, mut rope_min) = (false, f64::INFINITY);
        let (mut over_rope, mut rope_max) = (false, f64::NEG_INFINITY);
        let mut imbalance = 0.0_f64;
        if p.ropes > 1 {
            let k = p.ropes.min(out.rope_tension_n[0].len());
            let share = 1.0 / k as f64;
            for branch in &out.rope_tension_n {
                for end in 0..2 {
                    let mut sum = 0.0;
                    for rope in &branch[..k] {
                        let x = rope[end];
                        rope_min = rope_min.min(x);
                        rope_max = rope_max.max(x);
                        sum += x;
                    }
                    let mean = sum * share;
                    if mean > p.imbalance_floor_n {
                        for rope in &branch[..k] {
                            imbalance = imbalance.max((rope[end] - mean).abs() / mean);
                        }
                    }
                }
            }
            slack_rope = rope_min < p.slack_n * share;
            over_rope = rope_max > p.overload_n * share;
        }
        self.imbalance = imbalance;
        let slack = tmin < p.slack_n || out.slack_elements > 0 || slack_rope;
        let slack_value = if slack_rope { rope_min } else { tmin };
        self.edge(p, Function::SlackRope, slack, t, slack_value.max(0.0));
        // Static safety factor: on the filtered tension once the wheel has been held for 2 s
        // (the rope's oscillation after a stop is dynamic load, judged by the overload limit).
        let dt = (t - self.last_t_s).max(0.0);
        self.last_t_s = t;
        let k = if self.static_tension_n == 0.0 {
            1.0
        } else {
            1.0 - (-dt / 1.0).exp()
        };
        self.static_tension_n += (tmax - self.static_tension_n) * k;
        let held = out.drum_stuck && !out.hoist.slipping;
        self.held_s = if held { self.held_s + dt } else { 0.0 };
        let ts = self.static_tension_n;
        let static_low = self.held_s >= 2.0 && ts > 0.0 && p.breaking_n / ts < p.min_static_sf;
        let mut rope_static_low = false;
        if p.ropes > 1 {
            // Each rope of a set against its own breaking strength: the most loaded rope of
            // an unequal set reaches the limit before the set's sum does.
            let k = if self.static_rope_tension_n == 0.0 {
                1.0
            } else {
                k
            };
            self.static_rope_tension_n += (rope_max - self.static_rope_tension_n) * k;
            let tr = self.static_rope_tension_n;
            let rope_breaking_n = p.breaking_n / p.ropes as f64;
            rope_static_low =
                self.held_s >= 2.0 && tr > 0.0 && rope_breaking_n / tr < p.min_static_sf;
        }
        let rope_only = (over_rope || rope_static_low) && tmax <= p.overload_n && !static_low;
        let over_value = if rope_only { rope_max } else { tmax };
        self.edge(
            p,
            Function::Overload,
            tmax > p.overload_n || static_low || over_rope || rope_static_low,
            t,
            over_value,
        );
        self.edge(
            p,
            Function::RopeSlip,
            out.hoist.slipping,
            t,
            out.hoist.traction_ratio,
        );
        if let Some(limit) = p.imbalance_fraction {
            self.edge(p, Function::RopeImbalance, imbalance > limit, t, imbalance);
        }
        // Safety-brake stops: the brake demanded while cabin 1 moves.
        let v = out.cabin[0].velocity_m_s.abs();
        if brake_apply && !self.was_apply && v > 0.5 {
            self.stop = BrakeStop {
                active: true,
                ..BrakeStop::default()
            };
            self.brake_stops += 1;
        }
        if !brake_apply {
            self.stop.active = false;
        }
        self.was_apply = brake_apply;
        if self.stop.active && !self.stop.evaluated {
            if brake_full && !self.stop.full {
                self.stop.full = true;
                self.stop.t_full_s = t;
                self.stop.v_full_m_s = v;
                // Stopped (or nearly) before the brake was at full torque: nothing to judge.
                self.stop.evaluated = v < 0.5;
            }
            if self.stop.full && !self.stop.evaluated {
                let dt = t - self.stop.t_full_s;
                let stopped = v < 0.05 || out.drum_stuck;
                if dt >= p.decel_window_s || (stopped && dt >= 0.05) {
                    let decel = (self.stop.v_full_m_s - v) / dt;
                    self.stop.evaluated = true;
                    self.last_stop_decel_m_s2 = decel;
                    let (lo, hi) = p.decel_min_max_m_s2;
                    if decel > hi {
                        self.trip(p, Function::BrakeDecelHigh, t, decel);
                    } else if decel < lo {
                        self.trip(p, Function::BrakeDecelLow, t, decel);
                    }
                }
            }
        }
    }
}
