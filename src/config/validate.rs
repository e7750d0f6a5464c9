//! Validation of a parsed [`Config`]: every rule names the key, the value and the rule.

use super::{Config, MotionLawKind};

use super::error::ConfigError;

/// Longest free text (a description, a scenario's or event's name), characters.
pub(crate) const MAX_TEXT_CHARS: usize = 500;

/// A free-text field a person reads on a terminal, a page or a report: at most
/// [`MAX_TEXT_CHARS`] characters and no control characters (C0, DEL, C1: they would move
/// the cursor, recolour or clear a terminal) nor bidirectional overrides (they would make
/// the text read otherwise than it is). Markup characters are fine: every output escapes.
pub(crate) fn check_text(s: &str) -> Result<(), String> {
    if s.chars().count() > MAX_TEXT_CHARS {
        return Err(format!("longer than {MAX_TEXT_CHARS} characters"));
    }
    if let Some(c) = s.chars().find(|c| {
        c.is_control() || matches!(*c as u32, 0x202A..=0x202E | 0x2066..=0x2069 | 0x200E | 0x200F)
    }) {
        return Err(format!(
            "holds the control character U+{:04X}: free text may not move a terminal's cursor, recolour it or reorder what it shows",
            c as u32
        ));
    }
    Ok(())
}

/// Most ticks a batch run (`simulate`, `paper`, `run --fast`, a scenario) may take.
pub(crate) const MAX_BATCH_TICKS: f64 = 1e8;

pub(crate) use super::keys::readable;

fn bad(key: &'static str, value: f64, rule: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key,
        value: readable(value),
        rule: rule.into(),
    }
}

fn finite(key: &'static str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(key, v, "must be a finite number"))
    }
}

fn positive(key: &'static str, v: f64) -> Result<f64, ConfigError> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(bad(key, v, "must be > 0"))
    }
}

/// A finite value in `[lo, hi]` (`unit` names the unit in the message).
pub(crate) fn in_range(
    key: &'static str,
    v: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<f64, ConfigError> {
    finite(key, v)?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(bad(key, v, format!("must be in [{lo}, {hi}] {unit}")))
    }
}

fn non_negative(key: &'static str, v: f64) -> Result<f64, ConfigError> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(key, v, "must be >= 0"))
    }
}

impl Config {
    /// The head-rope set: 1-8 ropes per side, a per-rope table for all of them or none, each
    /// rope's values in range, grooves inside the lining, and a model that has ropes of
    /// their own (the lumped chain).
    fn validate_rope_set(&self) -> Result<(), ConfigError> {
        let r = &self.hoist_rope;
        let n = r.ropes_per_side;
        if !(1..=crate::plant::MAX_ROPES).contains(&n) {
            return Err(ConfigError::Invalid {
                key: "hoist_rope.ropes_per_side",
                value: n.to_string(),
                rule: format!(
                    "must be 1 to {} (head ropes per side)",
                    crate::plant::MAX_ROPES
                ),
            });
        }
        if self.tail_rope.ropes > 4 {
            return Err(ConfigError::Invalid {
                key: "tail_rope.ropes",
                value: self.tail_rope.ropes.to_string(),
                rule: "must be 0 to 4 (tail ropes below each conveyance)".into(),
            });
        }
        if !r.rope.is_empty() && r.rope.len() != n {
            return Err(ConfigError::Invalid {
                key: "hoist_rope.rope",
                value: format!("{} entries", r.rope.len()),
                rule: format!(
                    "must have one entry per rope (hoist_rope.ropes_per_side = {n}) or none"
                ),
            });
        }
        if n > 1 && self.model.rope != super::RopeModelKind::Lumped {
            return Err(ConfigError::Invalid {
                key: "hoist_rope.ropes_per_side",
                value: n.to_string(),
                rule: format!(
                    "a set of more than one rope is modelled rope by rope by the lumped chain only (model.rope = \"lumped\"; this config has \"{}\")",
                    self.model.rope.name()
                ),
            });
        }
        let lining = self.drum.lining_thickness_m;
        if let Some(t) = lining {
            positive("drum.lining_thickness_m", t)?;
        }
        for h in &r.rope {
            if let Some(ea) = h.axial_stiffness_n {
                in_range("hoist_rope.rope.axial_stiffness_n", ea, 1e-300, 1e11, "N")?;
            }
            if let Some(m) = h.mass_per_length_kg_m {
                in_range(
                    "hoist_rope.rope.mass_per_length_kg_m",
                    m,
                    1e-300,
                    200.0,
                    "kg/m",
                )?;
            }
            in_range(
                "hoist_rope.rope.length_offset_m",
                h.length_offset_m,
                -10.0,
                10.0,
                "m",
            )?;
            let dr = finite(
                "hoist_rope.rope.groove_radius_offset_m",
                h.groove_radius_offset_m,
            )?;
            if dr != 0.0 {
                let Some(t) = lining else {
                    return Err(bad(
                        "hoist_rope.rope.groove_radius_offset_m",
                        dr,
                        "needs drum.lining_thickness_m: a groove can differ from the nominal radius only within the lining it is cut in",
                    ));
                };
                if dr.abs() >= t {
                    return Err(bad(
                        "hoist_rope.rope.groove_radius_offset_m",
                        dr,
                        format!(
                            "must be within the tread lining, |offset| < drum.lining_thickness_m = {} m",
                            super::keys::readable(t)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Check every rule; the first broken one is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        // Every numeric key inside its declared range first (config::keys).
        let table = toml::Table::try_from(self).map_err(|e| ConfigError::Invalid {
            key: "(config)",
            value: String::new(),
            rule: format!("cannot be represented: {e}"),
        })?;
        super::keys::check(&table)?;
        check_text(&self.description).map_err(|rule| ConfigError::Invalid {
            key: "description",
            value: format!(
                "{:?}",
                self.description.chars().take(60).collect::<String>()
            ),
            rule,
        })?;
        positive("physics.gravity_m_s2", self.physics.gravity_m_s2)?;

        let d = &self.drum;
        positive("drum.diameter_m", d.diameter_m)?;
        non_negative("drum.mass_kg", d.mass_kg)?;
        match d.inertia_kg_m2 {
            Some(j) => {
                positive("drum.inertia_kg_m2", j)?;
            }
            None => {
                positive("drum.mass_kg", d.mass_kg).map_err(|_| {
                    bad(
                        "drum.mass_kg",
                        d.mass_kg,
                        "must be > 0 when drum.inertia_kg_m2 is not given (the inertia is derived from it)",
                    )
                })?;
            }
        }
        non_negative(
            "drum.coulomb_friction_torque_nm",
            d.coulomb_friction_torque_nm,
        )?;
        non_negative(
            "drum.viscous_friction_nm_per_rad_s",
            d.viscous_friction_nm_per_rad_s,
        )?;
        positive("drum.wrap_angle_rad", d.wrap_angle_rad)?;
        if d.wrap_angle_rad > 2.0 * std::f64::consts::PI {
            return Err(bad(
                "drum.wrap_angle_rad",
                d.wrap_angle_rad,
                "must be <= 2 pi (a single wrap)",
            ));
        }

        let r = &self.hoist_rope;
        positive("hoist_rope.mass_per_length_kg_m", r.mass_per_length_kg_m)?;
        positive("hoist_rope.axial_stiffness_n", r.axial_stiffness_n)?;
        non_negative("hoist_rope.damping_time_s", r.damping_time_s)?;
        if r.damping_time_s > 1.0 {
            return Err(bad(
                "hoist_rope.damping_time_s",
                r.damping_time_s,
                "must be <= 1 s (Kelvin-Voigt retardation times of steel ropes are milliseconds)",
            ));
        }
        positive("hoist_rope.breaking_strength_n", r.breaking_strength_n)?;
        self.validate_rope_set()?;
        non_negative(
            "tail_rope.mass_per_length_kg_m",
            self.tail_rope.mass_per_length_kg_m,
        )?;

        let c = &self.cabins;
        positive("cabins.empty_mass_kg", c.empty_mass_kg)?;
        non_negative("cabins.payload1_kg", c.payload1_kg)?;
        non_negative("cabins.payload2_kg", c.payload2_kg)?;

        let s = &self.shaft;
        positive("shaft.depth_m", s.depth_m)?;
        positive("shaft.min_branch_length_m", s.min_branch_length_m)?;
        if s.min_branch_length_m >= 0.5 * s.depth_m {
            return Err(bad(
                "shaft.min_branch_length_m",
                s.min_branch_length_m,
                format!(
                    "must be < half of shaft.depth_m = {} (both branches must fit: l1 + l2 = depth)",
                    s.depth_m
                ),
            ));
        }

        let t = &self.trip;
        let lo = s.min_branch_length_m;
        let hi = s.depth_m - s.min_branch_length_m;
        for (key, v) in [
            ("trip.start_depth1_m", t.start_depth1_m),
            ("trip.target_depth1_m", t.target_depth1_m),
        ] {
            finite(key, v)?;
            if v < lo || v > hi {
                return Err(bad(
                    key,
                    v,
                    format!(
                        "must lie inside the shaft: [{lo}, {hi}] m (shaft.min_branch_length_m .. shaft.depth_m - shaft.min_branch_length_m, so both branches stay >= the minimum)"
                    ),
                ));
            }
        }
        positive("trip.acceleration_m_s2", t.acceleration_m_s2)?;
        positive("trip.max_speed_m_s", t.max_speed_m_s)?;
        non_negative("trip.start_delay_s", t.start_delay_s)?;
        let dist = (t.start_depth1_m - t.target_depth1_m).abs();
        let (a, v) = (t.acceleration_m_s2, t.max_speed_m_s);
        let needed = match t.law {
            MotionLawKind::Trapezoid | MotionLawKind::Sine => v * v / a,
            MotionLawKind::SCurve => {
                let j = match t.jerk_m_s3 {
                    Some(j) => positive("trip.jerk_m_s3", j)?,
                    None => {
                        return Err(ConfigError::Invalid {
                            key: "trip.jerk_m_s3",
                            value: "(missing)".into(),
                            rule: "is required for law = \"s-curve\"".into(),
                        })
                    }
                };
                if v < a * a / j {
                    return Err(bad(
                        "trip.max_speed_m_s",
                        v,
                        format!(
                            "the S-curve cannot reach trip.acceleration_m_s2 before max speed: needs max_speed >= a^2/j = {}",
                            a * a / j
                        ),
                    ));
                }
                v * (v / a + a / j)
            }
        };
        if dist < needed {
            return Err(bad(
                "trip.target_depth1_m",
                t.target_depth1_m,
                format!(
                    "the trip of {dist} m is too short to reach trip.max_speed_m_s with this law (needs >= {needed:.3} m); lower the speed or lengthen the trip"
                ),
            ));
        }
        if dist == 0.0 {
            return Err(bad(
                "trip.target_depth1_m",
                t.target_depth1_m,
                "must differ from trip.start_depth1_m",
            ));
        }

        let m = &self.model;
        if !(1..=10).contains(&m.modes) {
            return Err(ConfigError::Invalid {
                key: "model.modes",
                value: m.modes.to_string(),
                rule: "must be in 1..=10".into(),
            });
        }
        if !(2..=2000).contains(&m.segments) {
            return Err(ConfigError::Invalid {
                key: "model.segments",
                value: m.segments.to_string(),
                rule: "must be in 2..=2000".into(),
            });
        }
        let h = &self.hil;
        positive("hil.brake_torque_nm", h.brake_torque_nm)?;
        positive("hil.max_drive_torque_nm", h.max_drive_torque_nm)?;
        if h.max_drive_torque_nm > 8.388e6 {
            return Err(bad(
                "hil.max_drive_torque_nm",
                h.max_drive_torque_nm,
                "must fit the DBC's TorqueCommand range (<= 8.388e6 N m)",
            ));
        }
        in_range(
            "hil.lockstep_silence_s",
            h.lockstep_silence_s,
            0.01,
            3600.0,
            "s",
        )?;
        if let Some(w) = h.watchdog_ms {
            in_range("hil.watchdog_ms", w, 0.1, 60_000.0, "ms")?;
        }
        in_range(
            "hil.watchdog_socketcan_ms",
            h.watchdog_socketcan_ms,
            0.1,
            60_000.0,
            "ms",
        )?;
        in_range(
            "hil.watchdog_socketcand_ms",
            h.watchdog_socketcand_ms,
            0.1,
            60_000.0,
            "ms",
        )?;
        in_range("hil.max_stall_ms", h.max_stall_ms, 0.1, 60_000.0, "ms")?;
        in_range(
            "hil.max_alive_delta",
            h.max_alive_delta as f64,
            1.0,
            14.0,
            "counts",
        )?;
        in_range(
            "hil.max_catch_up_ticks",
            h.max_catch_up_ticks as f64,
            0.0,
            100_000.0,
            "ticks",
        )?;
        for (key, v) in [
            ("hil.publish_every_ticks", h.publish_every_ticks),
            ("hil.encoder_counts_per_rev", h.encoder_counts_per_rev),
        ] {
            if v == 0 {
                return Err(ConfigError::Invalid {
                    key,
                    value: "0".into(),
                    rule: "must be >= 1".into(),
                });
            }
        }
        let ids = self.canopen.node_ids();
        for (i, a) in ids.iter().enumerate() {
            if ids[..i].contains(a) || *a == self.canopen.master_node_id {
                return Err(ConfigError::Invalid {
                    key: "canopen.*_node_id",
                    value: a.to_string(),
                    rule: "every node id (the plant's five and the master's) must be different"
                        .into(),
                });
            }
        }
        if self.hil.profile == super::Profile::Canopen {
            let per_mille = h.max_drive_torque_nm / self.canopen.motor_rated_torque_nm * 1e3;
            if per_mille > 32_767.0 {
                return Err(bad(
                    "canopen.motor_rated_torque_nm",
                    self.canopen.motor_rated_torque_nm,
                    format!("hil.max_drive_torque_nm is {per_mille:.0} per mille of it; the 16-bit torque objects reach 32767"),
                ));
            }
        }
        let sim = &self.sim;
        positive("sim.dt_s", sim.dt_s)?;
        if sim.dt_s > 0.1 {
            return Err(bad("sim.dt_s", sim.dt_s, "must be <= 0.1 s"));
        }
        non_negative("sim.settle_s", sim.settle_s)?;
        // A batch run stays below MAX_BATCH_TICKS (about ten minutes of computing at a few
        // microseconds a tick): an upper bound of the trip's duration over the tick.
        let trip_s = dist / v + 2.0 * v / a + t.jerk_m_s3.map_or(0.0, |j| a / j);
        let ticks = (trip_s + t.start_delay_s + sim.settle_s) / sim.dt_s;
        if ticks > MAX_BATCH_TICKS {
            return Err(bad(
                "sim.dt_s",
                sim.dt_s,
                format!(
                    "the trip, its delay and the settle time ({:.0} s) are {ticks:.3e} ticks at this dt, more than {MAX_BATCH_TICKS:e}: lengthen sim.dt_s or shorten the run",
                    trip_s + t.start_delay_s + sim.settle_s
                ),
            ));
        }
        self.validate_hoist()?;
        if sim.trace_every == 0 {
            return Err(ConfigError::Invalid {
                key: "sim.trace_every",
                value: "0".into(),
                rule: "must be >= 1".into(),
            });
        }
        Ok(())
    }
}

impl Config {
    /// An optional absolute depth must lie inside the shaft.
    fn in_shaft(&self, key: &'static str, d: Option<f64>) -> Result<(), ConfigError> {
        let Some(d) = d else { return Ok(()) };
        finite(key, d)?;
        if d < 0.0 || d > self.shaft.depth_m {
            return Err(bad(
                key,
                d,
                format!("must lie in [0, shaft.depth_m = {}] m", self.shaft.depth_m),
            ));
        }
        Ok(())
    }

    fn validate_hoist(&self) -> Result<(), ConfigError> {
        let t = &self.traction;
        positive("traction.mu_static", t.mu_static)?;
        positive("traction.mu_kinetic", t.mu_kinetic)?;
        if t.mu_kinetic > t.mu_static {
            return Err(bad(
                "traction.mu_kinetic",
                t.mu_kinetic,
                format!("must be <= traction.mu_static = {}", t.mu_static),
            ));
        }
        if t.mu_static > 1.0 {
            return Err(bad(
                "traction.mu_static",
                t.mu_static,
                "must be <= 1 (rope on a lined wheel is 0.2-0.3)",
            ));
        }
        let a = &self.actuators;
        if let Some(l) = a.drive_torque_limit_nm {
            positive("actuators.drive_torque_limit_nm", l)?;
        }
        for (key, v) in [
            ("actuators.drive_time_constant_s", a.drive_time_constant_s),
            ("actuators.brake_apply_delay_s", a.brake_apply_delay_s),
            ("actuators.brake_rise_time_s", a.brake_rise_time_s),
            ("actuators.brake_release_delay_s", a.brake_release_delay_s),
            ("actuators.brake_release_time_s", a.brake_release_time_s),
        ] {
            non_negative(key, v)?;
            if v > 10.0 {
                return Err(bad(key, v, "must be <= 10 s"));
            }
        }
        let s = &self.sensors;
        non_negative(
            "sensors.shaft_position_resolution_m",
            s.shaft_position_resolution_m,
        )?;
        non_negative("sensors.load_cell_noise_n", s.load_cell_noise_n)?;
        non_negative("sensors.load_cell_filter_time_s", s.load_cell_filter_time_s)?;
        non_negative("sensors.slowdown_distance_m", s.slowdown_distance_m)?;
        non_negative("sensors.limit_overtravel_m", s.limit_overtravel_m)?;
        for (key, d) in [
            ("sensors.slowdown_top_depth_m", s.slowdown_top_depth_m),
            ("sensors.slowdown_bottom_depth_m", s.slowdown_bottom_depth_m),
            ("sensors.limit_top_depth_m", s.limit_top_depth_m),
            ("sensors.limit_bottom_depth_m", s.limit_bottom_depth_m),
        ] {
            self.in_shaft(key, d)?;
        }
        let v = &self.supervision;
        non_negative("supervision.overwind_margin_m", v.overwind_margin_m)?;
        non_negative("supervision.underwind_margin_m", v.underwind_margin_m)?;
        for (key, d) in [
            ("supervision.overwind_depth_m", v.overwind_depth_m),
            ("supervision.underwind_depth_m", v.underwind_depth_m),
        ] {
            self.in_shaft(key, d)?;
        }
        positive("supervision.overspeed_factor", v.overspeed_factor)?;
        non_negative("supervision.overspeed_creep_m_s", v.overspeed_creep_m_s)?;
        if let Some(a) = v.overspeed_decel_m_s2 {
            positive("supervision.overspeed_decel_m_s2", a)?;
        }
        if let Some(x) = v.slack_tension_n {
            non_negative("supervision.slack_tension_n", x)?;
        }
        if let Some(x) = v.overload_tension_n {
            positive("supervision.overload_tension_n", x)?;
        }
        non_negative(
            "supervision.min_static_safety_factor",
            v.min_static_safety_factor,
        )?;
        positive("supervision.brake_decel_max_m_s2", v.brake_decel_max_m_s2)?;
        non_negative("supervision.brake_decel_min_m_s2", v.brake_decel_min_m_s2)?;
        if v.brake_decel_min_m_s2 >= v.brake_decel_max_m_s2 {
            return Err(bad(
                "supervision.brake_decel_min_m_s2",
                v.brake_decel_min_m_s2,
                format!(
                    "must be < supervision.brake_decel_max_m_s2 = {}",
                    v.brake_decel_max_m_s2
                ),
            ));
        }
        positive("supervision.brake_decel_window_s", v.brake_decel_window_s)?;
        if let Some(x) = v.rope_imbalance_fraction {
            positive("supervision.rope_imbalance_fraction", x)?;
            if self.hoist_rope.ropes_per_side < 2 {
                return Err(bad(
                    "supervision.rope_imbalance_fraction",
                    x,
                    "needs a head-rope set (hoist_rope.ropes_per_side > 1): one rope per side has no imbalance to watch".to_string(),
                ));
            }
        }
        Ok(())
    }
}
