//! Physics checks of a config that need derived quantities: a config can be well-formed key by
//! key and still describe a hoist that cannot work. Refused with the key to change and the
//! numbers:
//! * a safety brake (plus the bearings' dry friction) that cannot hold the static unbalance
//!   somewhere in the shaft: the applied brake would let the cabin run away;
//! * a rope whose breaking strength is below the largest static tension it carries;
//! * end switches out of order (limit top < slow-down top < slow-down bottom < limit bottom,
//!   for each cabin, as they take effect with the trip's stops);
//! * supervision limits that trip a healthy hoist at rest or can never trip: overwind not
//!   above the top stop or underwind not below the bottom stop, an overload threshold at or
//!   below the largest static tension, a slack threshold at or above the smallest.

use crate::config::{Config, ConfigError};

/// Check `cfg` (already validated key by key).
pub fn check(cfg: &Config) -> Result<(), ConfigError> {
    let p = super::params(cfg);
    let (lo, hi) = (p.min_branch_m, p.depth_m - p.min_branch_m);
    let hold = p
        .static_holding_torque_nm(lo)
        .abs()
        .max(p.static_holding_torque_nm(hi).abs());
    let cap = cfg.hil.brake_torque_nm + cfg.drum.coulomb_friction_torque_nm;
    if cap <= hold {
        return Err(ConfigError::Invalid {
            key: "hil.brake_torque_nm",
            value: crate::config::validate::readable(cfg.hil.brake_torque_nm),
            rule: format!(
                "the applied brake (plus {} N m dry friction) must hold the static unbalance, up to {hold:.0} N m at the ends of the shaft: the cabin would run away",
                cfg.drum.coulomb_friction_torque_nm
            ),
        });
    }
    let (least, tension) = super::hoist::static_tension_range_n(&p);
    if p.breaking_strength_n <= tension {
        let set = if p.rope_count > 1 {
            format!(" (x {} ropes per side)", p.rope_count)
        } else {
            String::new()
        };
        return Err(ConfigError::Invalid {
            key: "hoist_rope.breaking_strength_n",
            value: crate::config::validate::readable(cfg.hoist_rope.breaking_strength_n),
            rule: format!(
                "must{set} exceed the largest static rope tension, {tension:.0} N (cabin and tail rope at the end of the shaft): the rope would break at rest"
            ),
        });
    }
    for b in 0..2 {
        let loads = p.static_rope_loads_n(b);
        if let Some(i) = loads[..p.rope_count].iter().position(|t| *t <= 0.0) {
            return Err(ConfigError::Invalid {
                key: "hoist_rope.rope.length_offset_m",
                value: crate::config::validate::readable(p.ropes[i].length_offset_m),
                rule: format!(
                    "rope {} would hang slack at rest in branch {} (its share of the conveyance {:.0} N): the offset exceeds what the other ropes stretch",
                    i + 1,
                    b + 1,
                    loads[i]
                ),
            });
        }
    }
    let stops = super::hoist::stop_depths_m(cfg, &p);
    let sup = super::hoist::supervision(cfg, &p, stops);
    for c in 0..2 {
        let ([top, bottom], ow, uw) = (stops[c], sup.overwind_m[c], sup.underwind_m[c]);
        if !(ow <= top && uw >= bottom && ow < uw) {
            return Err(ConfigError::Invalid {
                key: "supervision",
                value: format!(
                    "cabin {}: overwind at {ow:.3} m, stops at {top:.3} and {bottom:.3} m, underwind at {uw:.3} m",
                    c + 1
                ),
                rule: "overwind must be at or above the top stop and underwind at or below the bottom stop (depths: overwind <= top stop < bottom stop <= underwind; check supervision.overwind_depth_m, underwind_depth_m and the margins)".into(),
            });
        }
    }
    if sup.overload_n <= tension {
        return Err(ConfigError::Invalid {
            key: "supervision.overload_tension_n",
            value: crate::config::validate::readable(sup.overload_n),
            rule: format!(
                "must exceed the largest static rope tension, {tension:.0} N: the overload function would trip a healthy hoist at rest"
            ),
        });
    }
    if sup.slack_n >= least {
        return Err(ConfigError::Invalid {
            key: "supervision.slack_tension_n",
            value: crate::config::validate::readable(sup.slack_n),
            rule: format!(
                "must be below the smallest static rope tension, {least:.0} N: the slack-rope function would trip a healthy hoist at rest"
            ),
        });
    }
    let sens = super::hoist::sensors(cfg, stops);
    for c in 0..2 {
        let [st, sb] = sens.slowdown_m[c];
        let [lt, lb] = sens.limit_m[c];
        if !(lt < st && st < sb && sb < lb) {
            return Err(ConfigError::Invalid {
                key: "sensors",
                value: format!(
                    "cabin {}: limit top {lt:.3}, slow-down top {st:.3}, slow-down bottom {sb:.3}, limit bottom {lb:.3} m",
                    c + 1
                ),
                rule: "the switches must lie in the order limit top < slow-down top < slow-down bottom < limit bottom (depths; check sensors.*_depth_m and the distances)".into(),
            });
        }
    }
    Ok(())
}

/// Parse a config text, validate it key by key, then [`check`] its physics.
pub fn parse(text: &str) -> Result<Config, ConfigError> {
    let cfg = Config::from_toml_str(text)?;
    check(&cfg)?;
    Ok(cfg)
}

/// Read ([`crate::config::read_text`]) and [`parse`] a config file.
pub fn load(path: &std::path::Path) -> Result<Config, ConfigError> {
    parse(&crate::config::read_text(path)?)
}
