//! `hoistsim check`: the derived quantities of a configuration, as a hoist engineer reads them.

use crate::analysis::closed_form::{massless_frequency_rad_s, tip_mass_frequency_rad_s};
use crate::config::{Config, SupervisionProfile};
use crate::model::compliance::{source, Standing};
use std::fmt::Write;

/// `hoistsim check CONFIG`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Config file (TOML).
    pub(crate) config: std::path::PathBuf,
    /// Report compliance with this supervision profile instead of the config's own
    /// `supervision.profile` (its defaults then apply where the config sets nothing):
    /// paper, quebec, new-brunswick, california, west-virginia.
    #[arg(long, value_name = "NAME", value_parser = parse_profile)]
    pub(crate) profile: Option<SupervisionProfile>,
}

fn parse_profile(name: &str) -> Result<SupervisionProfile, String> {
    SupervisionProfile::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = SupervisionProfile::ALL.iter().map(|p| p.name()).collect();
        format!(
            "no supervision profile {name:?}: one of {}",
            names.join(", ")
        )
    })
}

/// Validate a config and print its derived quantities and its compliance with its
/// supervision profile: FAILED (exit 1) when a rule of the profile is not met.
pub fn exec(a: Args) -> super::Result<super::Ended> {
    let mut cfg = super::load(&a.config, None)?;
    if let Some(profile) = a.profile {
        cfg.supervision.profile = profile;
        // The profile's defaults change the thresholds: the physics checks again.
        crate::model::check_config(&cfg).map_err(|source| super::Error::Config {
            path: format!(
                "{} with supervision.profile = {:?}",
                a.config.display(),
                profile.name()
            ),
            source,
        })?;
    }
    print!("{}", report(&cfg));
    let p = crate::model::params(&cfg);
    let (text, not_met) = compliance(&cfg, &p);
    print!("{text}");
    Ok(if not_met > 0 {
        super::Ended::Failed
    } else {
        super::Ended::Pass
    })
}

/// The compliance section: every rule of the profile, line by line (rule, required,
/// actual), and how many are not met.
pub(crate) fn compliance(cfg: &Config, p: &crate::plant::Params) -> (String, usize) {
    let profile = cfg.supervision.profile;
    let mut s = String::new();
    let w = &mut s;
    let Some(src) = source(profile) else {
        let others: Vec<&str> = SupervisionProfile::ALL[1..]
            .iter()
            .map(|p| p.name())
            .collect();
        let _ = writeln!(
            w,
            "\nSupervision profile: paper (the paper's case values, no jurisdiction's rules; \
             supervision.profile or `check --profile` selects one of {})",
            others.join(", ")
        );
        return (s, 0);
    };
    let _ = writeln!(w, "\nSupervision profile: {}", profile.name());
    let _ = writeln!(w, "  {}", src.title);
    let _ = writeln!(w, "  {}", src.url);
    let _ = writeln!(w, "  scope: {}", src.scope);
    let findings = crate::model::compliance::findings(cfg, p);
    for f in &findings {
        let _ = writeln!(w, "  [{}] {}: {}", f.standing.label(), f.section, f.rule);
        let _ = writeln!(
            w,
            "      required {}; actual {} ({})",
            f.required, f.actual, f.keys
        );
        if let Some(u) = f.unverified {
            let _ = writeln!(w, "      UNVERIFIED in the rule's text: {u}");
        }
    }
    let count = |st: Standing| findings.iter().filter(|f| f.standing == st).count();
    let (met, not_met, na) = (
        count(Standing::Met),
        count(Standing::NotMet),
        count(Standing::NotApplicable),
    );
    let _ = writeln!(
        w,
        "  compliance with {}: {} ({met} met, {not_met} not met, {na} not applicable)",
        profile.name(),
        if not_met == 0 { "MET" } else { "NOT MET" },
    );
    (s, not_met)
}

/// Render the report.
pub(crate) fn report(cfg: &Config) -> String {
    let p = crate::model::params(cfg);
    let law = crate::model::motion_law(&cfg.trip);
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "hoistsim check: {}",
        if cfg.description.is_empty() {
            "(no description)"
        } else {
            &cfg.description
        }
    );
    let _ = writeln!(w, "\nDrum");
    let _ = writeln!(w, "  radius R                       {:>12.4} m", p.radius_m);
    let _ = writeln!(
        w,
        "  wheel inertia J ({:?})       {:>12.1} kg m^2",
        cfg.drum.inertia_shape, p.wheel_inertia_kg_m2
    );
    let _ = writeln!(
        w,
        "  + rope on the wheel            {:>12.1} kg m^2 ({:.3} m of rope)",
        p.wheel_and_rope_inertia_kg_m2() - p.wheel_inertia_kg_m2,
        p.rope_on_wheel_m
    );
    let _ = writeln!(w, "\nRope");
    let _ = writeln!(
        w,
        "  wave speed sqrt(EA/rho)        {:>12.1} m/s",
        p.wave_speed_m_s()
    );
    let _ = writeln!(
        w,
        "  hoisting rope length l1+l2+wrap*R {:>9.3} m",
        p.depth_m + p.rope_on_wheel_m
    );
    let _ = writeln!(
        w,
        "  tail rope length l3+l4 (+loop) {:>12.3} m (+ loop)",
        p.depth_m
    );
    let _ = writeln!(
        w,
        "  tail-rope formulation          {:>12} (tail_rope.formulation)",
        cfg.tail_rope.formulation.name()
    );
    let brake = crate::model::hoist::brake_mode(cfg, &p);
    let _ = writeln!(
        w,
        "  safety brake                   {:>12} (actuators.brake_mode), {:.0} kN m full",
        match brake {
            crate::plant::hoist::actuator::BrakeMode::SingleStage => "single-stage".to_string(),
            crate::plant::hoist::actuator::BrakeMode::TwoStage { stage1_level, .. } => format!(
                "two-stage, stage 1 {:.0} kN m",
                stage1_level * cfg.hil.brake_torque_nm / 1e3
            ),
            crate::plant::hoist::actuator::BrakeMode::ConstantDeceleration {
                setpoint_m_s2,
                ..
            } => format!("constant deceleration {setpoint_m_s2} m/s^2"),
        },
        cfg.hil.brake_torque_nm / 1e3
    );
    if p.rope_count > 1 {
        rope_set(w, cfg, &p);
    }
    let _ = writeln!(w, "\nTrip ({:?})", cfg.trip.law);
    let _ = writeln!(
        w,
        "  distance                       {:>12.3} m",
        law.distance_m
    );
    let _ = writeln!(
        w,
        "  peak acceleration              {:>12.4} m/s^2",
        law.a_peak_m_s2
    );
    let _ = writeln!(
        w,
        "  acceleration phase Ton = Toff  {:>12.3} s",
        law.t_acc_s
    );
    let _ = writeln!(
        w,
        "  cruise Ts                      {:>12.3} s",
        law.t_cruise_s
    );
    let _ = writeln!(
        w,
        "  trip ends at                   {:>12.3} s",
        law.end_time_s()
    );
    let l1_end = cfg.trip.target_depth1_m;
    for (name, l1) in [("start", p.l0_m[0]), ("end", l1_end)] {
        let ls = [l1, p.depth_m - l1];
        let _ = writeln!(
            w,
            "\nAt the trip {name}: l1 = {:.3} m, l2 = {:.3} m, l3 = {:.3} m, l4 = {:.3} m",
            ls[0],
            ls[1],
            p.tail_length_m(ls[0]),
            p.tail_length_m(ls[1])
        );
        for b in 0..2 {
            let l = ls[b];
            let me = p.end_mass_kg(b, l);
            let t = p.static_tension_drum_n(b, l);
            let f1 = tip_mass_frequency_rad_s(1, l, p.rho_c_kg_m, p.ea_n, me);
            let f2 = tip_mass_frequency_rad_s(2, l, p.rho_c_kg_m, p.ea_n, me);
            let f0 = massless_frequency_rad_s(l, p.ea_n, me);
            let _ = writeln!(w, "  branch {}: end mass {:.1} kg, static tension at wheel {:.1} kN, static elongation {:.4} m", b + 1, me, t / 1e3, p.static_elongation_m(b, l));
            let _ = writeln!(w, "            safety factor {:.3}, f1 = {:.4} Hz ({:.4} rad/s), f2 = {:.3} Hz, weightless-spring f = {:.4} Hz", p.breaking_strength_n / t, f1 / std::f64::consts::TAU, f1, f2 / std::f64::consts::TAU, f0 / std::f64::consts::TAU);
        }
        let _ = writeln!(
            w,
            "  static holding torque          {:>12.1} kN m",
            p.static_holding_torque_nm(ls[0]) / 1e3
        );
    }
    let sf = p.breaking_strength_n
        / p.static_tension_drum_n(0, p.l0_m[0])
            .max(p.static_tension_drum_n(1, p.l0_m[1]));
    if sf < 4.0 {
        let _ = writeln!(w, "\nNOTE: static safety factor {sf:.2} is below the 5-8 that mine-hoist codes require of new hoisting ropes \
             (`check --profile california` or `west-virginia` reports the rule); the breaking strength may be per rope of a multi-rope hoist.");
    }
    let c = crate::model::cost::estimate(cfg);
    let _ = writeln!(w, "\nCost");
    let _ = writeln!(
        w,
        "  rope sub-steps per tick        {:>12} (from {})",
        c.substeps_per_tick,
        crate::model::cost::Cost::keys(cfg)
    );
    let _ = writeln!(
        w,
        "  plant step (estimate)          {:>12.1} us of a {:.0} us tick; batch trip about {:.1} s",
        c.step_us,
        cfg.sim.dt_s * 1e6,
        c.batch_s()
    );
    if let Err(e) = crate::model::cost::check_realtime(cfg) {
        let _ = writeln!(w, "\nNOTE: real time refuses this shaft: {e}");
    }
    if let Some(warn) = crate::model::cost::batch_warning(cfg) {
        let _ = writeln!(w, "NOTE: {warn}");
    }
    s
}

/// A head-rope set at the trip start (closed form, [`crate::plant::Params::static_rope_loads_n`]):
/// each rope's share of its conveyance, its deviation from the set's mean, its own static
/// safety factor, and whether the rope-imbalance function would already trip at rest.
fn rope_set(w: &mut String, cfg: &Config, p: &crate::plant::Params) {
    let k = p.rope_count;
    let rope_breaking_n = p.breaking_strength_n / k as f64;
    let _ = writeln!(
        w,
        "\nHead-rope set: {k} ropes per side, each {:.0} kN breaking strength; at the trip start, at the conveyance:",
        rope_breaking_n / 1e3
    );
    let mut worst = 0.0_f64;
    for b in 0..2 {
        let loads = p.static_rope_loads_n(b);
        let mean = loads[..k].iter().sum::<f64>() / k as f64;
        for (i, t) in loads[..k].iter().enumerate() {
            let dev = (t - mean) / mean;
            worst = worst.max(dev.abs());
            let _ = writeln!(
                w,
                "  branch {} rope {}: {:>8.1} kN ({:+.1} % of the mean), safety factor {:.2}",
                b + 1,
                i + 1,
                t / 1e3,
                100.0 * dev,
                rope_breaking_n / t
            );
        }
    }
    // Each rope against its own capstan limit at rest (the wheel-end tensions: the share at
    // the conveyance plus the rope below the wheel).
    let tp = crate::model::hoist::traction(cfg);
    if tp.enabled {
        let (s1, s2) = (p.static_rope_loads_n(0), p.static_rope_loads_n(1));
        for i in 0..k {
            let h = &p.ropes[i];
            let wheel = |share: f64, b: usize| {
                share + h.rho_kg_m * p.g_m_s2 * (p.l0_m[b] + h.length_offset_m)
            };
            let (t1, t2) = (wheel(s1[i], 0), wheel(s2[i], 1));
            let ratio = t1.max(t2) / t1.min(t2);
            if ratio > tp.e_static {
                let _ = writeln!(
                    w,
                    "  NOTE: rope {} is past its own capstan limit at rest: {:.1} / {:.1} kN at the wheel, ratio {ratio:.3} > e^(mu theta) = {:.3}; on a real wheel it slips in its groove (the model keeps it gripping and logs a rope-capstan event)",
                    i + 1,
                    t1 / 1e3,
                    t2 / 1e3,
                    tp.e_static
                );
            }
        }
    }
    // A groove of another radius: the creep-limited difference it builds over this trip
    // (docs/model.md, "Creep"): `EA_i (dr/R) ln(L/l)` against a rope of the mean groove,
    // L and l the entering branch's length at the start and the end.
    let mean_r = p.ropes[..k].iter().map(|h| h.groove_radius_m).sum::<f64>() / k as f64;
    let l1 = [p.l0_m[0], cfg.trip.target_depth1_m];
    let (from, to) = if l1[1] < l1[0] {
        (l1[0], l1[1])
    } else {
        (p.depth_m - l1[0], p.depth_m - l1[1])
    };
    for (i, h) in p.ropes[..k].iter().enumerate() {
        let dr = h.groove_radius_m - mean_r;
        if dr != 0.0 && to > 0.0 && from > to {
            let steady = h.ea_n * dr / p.radius_m;
            let _ = writeln!(
                w,
                "  rope {}: groove {:+.3} mm from the set's mean: its creep holds its departure from the set's mean tension near EA dr / R = {:+.1} kN on a long entering branch, {:+.1} kN at the end of this trip (x ln(L/l) = {:.2}, the entering branch {:.0} m -> {:.0} m)",
                i + 1,
                dr * 1e3,
                steady / 1e3,
                steady * (from / to).ln() / 1e3,
                (from / to).ln(),
                from,
                to
            );
        }
    }
    match cfg.supervision.rope_imbalance_fraction {
        Some(f) if worst > f => {
            let _ = writeln!(
                w,
                "  NOTE: rope-imbalance trips at rest: the set departs {:.1} % from its mean, above supervision.rope_imbalance_fraction = {f} ({:.1} %); the hoist will not start until the ropes are equalised",
                100.0 * worst,
                100.0 * f
            );
        }
        Some(f) => {
            let _ = writeln!(
                w,
                "  rope-imbalance armed at {:.1} % of the mean; {:.1} % at rest",
                100.0 * f,
                100.0 * worst
            );
        }
        None => {
            let _ = writeln!(
                w,
                "  rope-imbalance not armed ({:.1} % at rest): no public norm gives a limit; a site sets supervision.rope_imbalance_fraction",
                100.0 * worst
            );
        }
    }
}
