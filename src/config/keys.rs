//! Every numeric config key with its unit and its accepted range, declared once. The
//! validator checks each value of a parsed config against this table (walking the config as
//! TOML, so a new key without an entry fails the tests); `docs/config.md` and the JSON
//! Schema are generated from it. The ranges are generous around real hoists and tight enough
//! that no accepted value can make a run panic, allocate without bound or run for days.

use super::error::ConfigError;

/// How a range treats its lower end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Lower {
    /// `lo <= v`.
    Inclusive,
    /// `lo < v`.
    Exclusive,
}

/// One key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Key {
    /// Dotted path, e.g. `trip.max_speed_m_s`.
    pub(crate) key: &'static str,
    /// Unit (as in the key's name).
    pub(crate) unit: &'static str,
    /// Lower end.
    pub(crate) lo: f64,
    /// Whether the lower end is allowed.
    pub(crate) lower: Lower,
    /// Upper end (allowed).
    pub(crate) hi: f64,
    /// What it is.
    pub(crate) what: &'static str,
}

const fn k(key: &'static str, unit: &'static str, lo: f64, hi: f64, what: &'static str) -> Key {
    Key {
        key,
        unit,
        lo,
        lower: Lower::Inclusive,
        hi,
        what,
    }
}

const fn kx(key: &'static str, unit: &'static str, lo: f64, hi: f64, what: &'static str) -> Key {
    Key {
        key,
        unit,
        lo,
        lower: Lower::Exclusive,
        hi,
        what,
    }
}

/// The table.
pub(crate) const KEYS: &[Key] = &[
    k(
        "physics.gravity_m_s2",
        "m/s^2",
        1.0,
        30.0,
        "gravitational acceleration",
    ),
    k(
        "drum.diameter_m",
        "m",
        0.5,
        20.0,
        "rope-centre diameter of the friction wheel",
    ),
    k(
        "drum.mass_kg",
        "kg",
        0.0,
        1e7,
        "mass of the rotating hoist (gives the inertia with inertia_shape)",
    ),
    kx(
        "drum.inertia_kg_m2",
        "kg m^2",
        0.0,
        1e10,
        "explicit moment of inertia (overrides mass_kg and inertia_shape)",
    ),
    k(
        "drum.coulomb_friction_torque_nm",
        "N m",
        0.0,
        1e7,
        "dry friction of bearings and gearbox",
    ),
    k(
        "drum.viscous_friction_nm_per_rad_s",
        "N m s/rad",
        0.0,
        1e8,
        "viscous friction",
    ),
    k(
        "drum.wrap_angle_rad",
        "rad",
        std::f64::consts::FRAC_PI_2,
        std::f64::consts::TAU,
        "rope wrap on the wheel (a quarter to one turn; Koepe wheels wrap about half a turn)",
    ),
    kx(
        "drum.lining_thickness_m",
        "m",
        0.0,
        0.5,
        "thickness of the tread lining: the most a groove radius may differ from nominal",
    ),
    kx(
        "hoist_rope.mass_per_length_kg_m",
        "kg/m",
        0.0,
        200.0,
        "hoisting rope mass per length",
    ),
    kx(
        "hoist_rope.axial_stiffness_n",
        "N",
        0.0,
        1e11,
        "axial stiffness EA",
    ),
    k(
        "hoist_rope.damping_time_s",
        "s",
        0.0,
        1.0,
        "Kelvin-Voigt retardation time eta",
    ),
    kx(
        "hoist_rope.breaking_strength_n",
        "N",
        0.0,
        1e9,
        "minimum breaking force",
    ),
    k(
        "hoist_rope.ropes_per_side",
        "ropes",
        1.0,
        8.0,
        "head ropes per side sharing the wheel and both conveyances",
    ),
    k(
        "tail_rope.mass_per_length_kg_m",
        "kg/m",
        0.0,
        200.0,
        "tail (balance) rope mass per length",
    ),
    k(
        "tail_rope.ropes",
        "ropes",
        0.0,
        4.0,
        "tail ropes below each conveyance",
    ),
    k(
        "cabins.empty_mass_kg",
        "kg",
        100.0,
        1e6,
        "mass of each empty conveyance",
    ),
    k("cabins.payload1_kg", "kg", 0.0, 1e6, "payload of cabin 1"),
    k("cabins.payload2_kg", "kg", 0.0, 1e6, "payload of cabin 2"),
    kx(
        "shaft.depth_m",
        "m",
        0.0,
        5000.0,
        "tail-loop depth H: l1 + l2 = H",
    ),
    kx(
        "shaft.min_branch_length_m",
        "m",
        0.0,
        2500.0,
        "shortest branch allowed (headframe and sump clearance)",
    ),
    k(
        "trip.start_depth1_m",
        "m",
        0.0,
        5000.0,
        "start depth of cabin 1 (nominal rope length)",
    ),
    k(
        "trip.target_depth1_m",
        "m",
        0.0,
        5000.0,
        "target depth of cabin 1",
    ),
    k(
        "trip.acceleration_m_s2",
        "m/s^2",
        0.01,
        10.0,
        "trip acceleration",
    ),
    k("trip.max_speed_m_s", "m/s", 0.01, 30.0, "trip speed"),
    k(
        "trip.jerk_m_s3",
        "m/s^3",
        0.01,
        100.0,
        "jerk of the S-curve law",
    ),
    k(
        "trip.start_delay_s",
        "s",
        0.0,
        3600.0,
        "wait before the trip starts",
    ),
    k("model.modes", "-", 1.0, 10.0, "Galerkin modes per branch"),
    k(
        "model.segments",
        "-",
        2.0,
        2000.0,
        "lumped elements over the shaft depth",
    ),
    k("sim.dt_s", "s", 1e-5, 0.1, "plant tick"),
    k(
        "sim.settle_s",
        "s",
        0.0,
        3600.0,
        "batch run time after the trip",
    ),
    k(
        "sim.trace_every",
        "ticks",
        1.0,
        1e6,
        "one trace row every this many ticks",
    ),
    kx(
        "hil.brake_torque_nm",
        "N m",
        0.0,
        1e8,
        "safety brake torque when applied",
    ),
    kx(
        "hil.max_drive_torque_nm",
        "N m",
        0.0,
        8.388e6,
        "largest drive torque command accepted (fits the DBC)",
    ),
    k(
        "hil.watchdog_ms",
        "ms",
        0.1,
        60_000.0,
        "watchdog for every transport (overrides the two below)",
    ),
    k(
        "hil.watchdog_socketcan_ms",
        "ms",
        0.1,
        60_000.0,
        "watchdog on SocketCAN and in virtual time",
    ),
    k(
        "hil.watchdog_socketcand_ms",
        "ms",
        0.1,
        60_000.0,
        "watchdog on socketcand (TCP)",
    ),
    k(
        "hil.lockstep_silence_s",
        "s",
        0.01,
        3600.0,
        "lockstep: wall-clock silence before the watchdog trips",
    ),
    k(
        "hil.max_stall_ms",
        "ms",
        0.1,
        60_000.0,
        "a longer gap between tick starts is a stall (timing invalid)",
    ),
    k(
        "hil.max_overrun_percent",
        "%",
        0.0,
        100.0,
        "more ticks than this overrunning their period make a real-time run timing-invalid",
    ),
    k(
        "hil.max_catch_up_ticks",
        "ticks",
        0.0,
        100_000.0,
        "most missed deadlines run back to back",
    ),
    k(
        "hil.max_alive_delta",
        "counts",
        1.0,
        14.0,
        "largest alive-counter step accepted",
    ),
    k(
        "hil.publish_every_ticks",
        "ticks",
        1.0,
        1e6,
        "plant frames every this many ticks (real time)",
    ),
    k(
        "hil.encoder_counts_per_rev",
        "counts",
        1.0,
        1e8,
        "drum encoder resolution",
    ),
    k(
        "canopen.drive_node_id",
        "-",
        1.0,
        127.0,
        "CANopen node id of the hoist drive",
    ),
    k(
        "canopen.shaft_encoder1_node_id",
        "-",
        1.0,
        127.0,
        "CANopen node id of cabin 1's shaft encoder",
    ),
    k(
        "canopen.shaft_encoder2_node_id",
        "-",
        1.0,
        127.0,
        "CANopen node id of cabin 2's shaft encoder",
    ),
    k(
        "canopen.drum_encoder_node_id",
        "-",
        1.0,
        127.0,
        "CANopen node id of the drum encoder",
    ),
    k(
        "canopen.load_cells_node_id",
        "-",
        1.0,
        127.0,
        "CANopen node id of the rope load cells",
    ),
    k(
        "canopen.master_node_id",
        "-",
        1.0,
        127.0,
        "CANopen node id of the master (heartbeat consumed)",
    ),
    kx(
        "canopen.motor_rated_torque_nm",
        "N m",
        1e3,
        4.0e6,
        "motor rated torque 0x6076 (per mille base of the torque objects)",
    ),
    k(
        "canopen.heartbeat_producer_ms",
        "ms",
        0.0,
        10_000.0,
        "every node's heartbeat period (0 = off)",
    ),
    k(
        "canopen.heartbeat_consumer_ms",
        "ms",
        0.0,
        10_000.0,
        "the master's heartbeat time-out at the drive (0 = off)",
    ),
    kx(
        "traction.mu_static",
        "-",
        0.0,
        1.0,
        "static friction coefficient rope on lining",
    ),
    kx(
        "traction.mu_kinetic",
        "-",
        0.0,
        1.0,
        "kinetic friction coefficient (<= mu_static)",
    ),
    kx(
        "actuators.drive_torque_limit_nm",
        "N m",
        0.0,
        1e8,
        "drive torque limit (default: hil.max_drive_torque_nm)",
    ),
    k(
        "actuators.drive_time_constant_s",
        "s",
        0.0,
        10.0,
        "first-order lag of the drive torque",
    ),
    k(
        "actuators.brake_apply_delay_s",
        "s",
        0.0,
        10.0,
        "safety brake dead time",
    ),
    k(
        "actuators.brake_rise_time_s",
        "s",
        0.0,
        10.0,
        "safety brake rise to full torque",
    ),
    k(
        "actuators.brake_release_delay_s",
        "s",
        0.0,
        10.0,
        "brake release dead time",
    ),
    k(
        "actuators.brake_release_time_s",
        "s",
        0.0,
        10.0,
        "brake release ramp",
    ),
    kx(
        "actuators.brake_target_decel_m_s2",
        "m/s^2",
        0.0,
        20.0,
        "two-stage sizing / constant-deceleration set-point",
    ),
    kx(
        "actuators.brake_stage1_torque_nm",
        "N m",
        0.0,
        1e8,
        "two-stage: first-stage torque (default: sized for the target)",
    ),
    k(
        "actuators.brake_stage2_delay_s",
        "s",
        0.0,
        60.0,
        "two-stage: apply demand to second stage",
    ),
    kx(
        "actuators.brake_control_bandwidth_hz",
        "Hz",
        0.0,
        10.0,
        "constant deceleration: speed-loop bandwidth",
    ),
    k(
        "actuators.brake_pressure_time_constant_s",
        "s",
        0.0,
        2.0,
        "constant deceleration: brake pressure lag",
    ),
    k(
        "actuators.brake_hold_speed_m_s",
        "m/s",
        0.0,
        2.0,
        "constant deceleration: full torque below this wheel speed",
    ),
    k(
        "sensors.seed",
        "-",
        0.0,
        u64::MAX as f64,
        "seed of the load-cell noise",
    ),
    k(
        "sensors.shaft_position_resolution_m",
        "m",
        0.0,
        1.0,
        "shaft position measurement resolution",
    ),
    k(
        "sensors.load_cell_noise_n",
        "N",
        0.0,
        1e7,
        "load cell noise (standard deviation)",
    ),
    k(
        "sensors.load_cell_filter_time_s",
        "s",
        0.0,
        10.0,
        "load cell filter time constant",
    ),
    k(
        "sensors.slowdown_distance_m",
        "m",
        0.0,
        1000.0,
        "slow-down switches this far before the end stops",
    ),
    k(
        "sensors.limit_overtravel_m",
        "m",
        0.0,
        100.0,
        "limit switches this far past the end stops",
    ),
    k(
        "sensors.slowdown_top_depth_m",
        "m",
        0.0,
        5000.0,
        "top slow-down switch depth (overrides the distance)",
    ),
    k(
        "sensors.slowdown_bottom_depth_m",
        "m",
        0.0,
        5000.0,
        "bottom slow-down switch depth",
    ),
    k(
        "sensors.limit_top_depth_m",
        "m",
        0.0,
        5000.0,
        "top limit switch depth",
    ),
    k(
        "sensors.limit_bottom_depth_m",
        "m",
        0.0,
        5000.0,
        "bottom limit switch depth",
    ),
    k(
        "supervision.overwind_margin_m",
        "m",
        0.0,
        100.0,
        "overwind this far past the top stop",
    ),
    k(
        "supervision.overwind_depth_m",
        "m",
        0.0,
        5000.0,
        "overwind depth (overrides the margin)",
    ),
    k(
        "supervision.underwind_margin_m",
        "m",
        0.0,
        100.0,
        "underwind this far past the bottom stop",
    ),
    k(
        "supervision.underwind_depth_m",
        "m",
        0.0,
        5000.0,
        "underwind depth (overrides the margin)",
    ),
    k(
        "supervision.overspeed_factor",
        "-",
        1.0,
        2.0,
        "overspeed above this times the envelope (below 1 the normal trip would trip)",
    ),
    k(
        "supervision.overspeed_creep_m_s",
        "m/s",
        0.0,
        30.0,
        "the envelope's creep speed at the ends",
    ),
    kx(
        "supervision.overspeed_decel_m_s2",
        "m/s^2",
        0.0,
        20.0,
        "the envelope's deceleration (default: the trip's)",
    ),
    k(
        "supervision.slack_tension_n",
        "N",
        0.0,
        1e8,
        "slack rope below this tension",
    ),
    k(
        "supervision.overload_tension_n",
        "N",
        1e3,
        1e9,
        "overload above this tension (must exceed the largest static tension)",
    ),
    k(
        "supervision.min_static_safety_factor",
        "-",
        0.0,
        100.0,
        "overload when the static safety factor falls below",
    ),
    kx(
        "supervision.brake_decel_max_m_s2",
        "m/s^2",
        0.0,
        50.0,
        "a brake stop may decelerate at most this",
    ),
    k(
        "supervision.brake_decel_min_m_s2",
        "m/s^2",
        0.0,
        50.0,
        "and at least this",
    ),
    kx(
        "supervision.brake_decel_window_s",
        "s",
        0.0,
        10.0,
        "deceleration averaged over this window",
    ),
    kx(
        "supervision.rope_imbalance_fraction",
        "-",
        0.0,
        1.0,
        "rope-imbalance when a rope of a set departs from the set's mean by more than this fraction of it (unset: not armed)",
    ),
];

/// The entry of `key`.
pub(crate) fn find(key: &str) -> Option<&'static Key> {
    KEYS.iter().find(|k| k.key == key)
}

impl Key {
    /// Is `v` accepted?
    pub(crate) fn accepts(&self, v: f64) -> bool {
        let lo_ok = match self.lower {
            Lower::Inclusive => v >= self.lo,
            Lower::Exclusive => v > self.lo,
        };
        v.is_finite() && lo_ok && v <= self.hi
    }
    /// The range as text, e.g. `(0, 30] m/s^2`.
    pub(crate) fn range_text(&self) -> String {
        let open = match self.lower {
            Lower::Inclusive => "[",
            Lower::Exclusive => "(",
        };
        format!(
            "{open}{}, {}] {}",
            readable(self.lo),
            readable(self.hi),
            self.unit
        )
    }
}

/// A number as a person reads it (messages, the reference): plain when moderate, in
/// scientific notation when very large or very small (never 309 digits for 1e308).
pub(crate) fn readable(v: f64) -> String {
    if v.is_finite() && v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Check every numeric value of `table` (a config as TOML) against [`KEYS`].
pub(crate) fn check(table: &toml::Table) -> Result<(), ConfigError> {
    fn walk(prefix: &str, t: &toml::Table) -> Result<(), ConfigError> {
        for (name, v) in t {
            let key = if prefix.is_empty() {
                name.clone()
            } else {
                format!("{prefix}.{name}")
            };
            let x = match v {
                toml::Value::Table(sub) => {
                    walk(&key, sub)?;
                    continue;
                }
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                _ => continue,
            };
            let Some(k) = find(&key) else {
                return Err(ConfigError::Invalid {
                    key: "(config)",
                    value: key,
                    rule: "has no declared range (a bug: add it to config::keys::KEYS)".into(),
                });
            };
            if !k.accepts(x) {
                return Err(ConfigError::Invalid {
                    key: k.key,
                    value: readable(x),
                    rule: format!("must be in {}: {}", k.range_text(), k.what),
                });
            }
        }
        Ok(())
    }
    walk("", table)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numeric_keys(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
        for (n, v) in t {
            let key = if prefix.is_empty() {
                n.clone()
            } else {
                format!("{prefix}.{n}")
            };
            match v {
                toml::Value::Table(s) => numeric_keys(&key, s, out),
                toml::Value::Float(_) | toml::Value::Integer(_) => out.push(key),
                _ => {}
            }
        }
    }

    /// Every numeric key of the schema (every optional one set) has exactly one entry.
    #[test]
    fn the_table_covers_every_numeric_key_of_the_schema_and_nothing_else() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/paper-case1.toml");
        let mut c = crate::config::Config::load(&p).unwrap();
        c.drum.inertia_kg_m2 = Some(1.0);
        c.drum.lining_thickness_m = Some(0.01);
        c.hoist_rope.ropes_per_side = 2;
        c.tail_rope.ropes = 2;
        c.trip.jerk_m_s3 = Some(1.0);
        c.hil.watchdog_ms = Some(1.0);
        c.actuators.drive_torque_limit_nm = Some(1.0);
        c.actuators.brake_stage1_torque_nm = Some(1.0);
        c.actuators.brake_stage2_delay_s = Some(1.0);
        c.sensors.slowdown_top_depth_m = Some(1.0);
        c.sensors.slowdown_bottom_depth_m = Some(1.0);
        c.sensors.limit_top_depth_m = Some(1.0);
        c.sensors.limit_bottom_depth_m = Some(1.0);
        c.supervision.overwind_depth_m = Some(1.0);
        c.supervision.underwind_depth_m = Some(1.0);
        c.supervision.overspeed_decel_m_s2 = Some(1.0);
        c.supervision.slack_tension_n = Some(1.0);
        c.supervision.overload_tension_n = Some(1.0);
        c.supervision.rope_imbalance_fraction = Some(0.1);
        let t = toml::Table::try_from(&c).unwrap();
        let mut keys = Vec::new();
        numeric_keys("", &t, &mut keys);
        keys.sort();
        let mut table: Vec<String> = KEYS.iter().map(|k| k.key.to_string()).collect();
        table.sort();
        assert_eq!(keys, table);
    }

    #[test]
    fn ranges_accept_their_ends_as_declared() {
        let k = find("trip.max_speed_m_s").unwrap();
        assert!(k.accepts(0.01) && k.accepts(30.0) && !k.accepts(30.01) && !k.accepts(f64::NAN));
        let g = find("physics.gravity_m_s2").unwrap();
        assert!(!g.accepts(1e-300) && g.accepts(1.0));
        assert_eq!(g.range_text(), "[1, 30] m/s^2");
        let e = find("hoist_rope.axial_stiffness_n").unwrap();
        assert!(!e.accepts(0.0) && e.accepts(1e-9));
        assert_eq!(e.range_text(), "(0, 1e11] N");
    }
}
