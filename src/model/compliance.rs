//! A configuration against its supervision profile's rules (`supervision.profile`): each rule
//! of the profile, with its section, what it requires of this shaft, what the configuration
//! has, and whether that meets it. Only rules whose text was read are listed; a value the
//! text read did not show is marked unverified, with what was assumed (docs/supervision.md
//! gives each rule's source). The rules are this tool's reading: a commissioning engineer
//! checks them against the regulation in force.

use crate::config::{Config, SupervisionProfile, TripAction};
use crate::plant::Params;

/// How a configuration stands against one rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Standing {
    /// The configuration does what the rule asks.
    Met,
    /// It does not.
    NotMet,
    /// The rule is for another kind of hoist (a drum hoist); listed so that its absence is
    /// not mistaken for an oversight.
    NotApplicable,
}

impl Standing {
    /// The word the report prints.
    pub(crate) fn label(self) -> &'static str {
        match self {
            Standing::Met => "met",
            Standing::NotMet => "NOT MET",
            Standing::NotApplicable => "n/a",
        }
    }
}

/// One rule of a profile, evaluated on a configuration.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Finding {
    /// Section and paragraph of the rule.
    pub(crate) section: &'static str,
    /// What the rule asks, in this tool's words.
    pub(crate) rule: &'static str,
    /// What it asks of this shaft.
    pub(crate) required: String,
    /// What the configuration has.
    pub(crate) actual: String,
    /// The config keys that set the actual value.
    pub(crate) keys: &'static str,
    /// The verdict.
    pub(crate) standing: Standing,
    /// What of the rule could not be verified in its own text, and what was assumed.
    pub(crate) unverified: Option<&'static str>,
}

/// Where a profile's rules come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Source {
    /// The regulation's title.
    pub(crate) title: &'static str,
    /// Where its text was read.
    pub(crate) url: &'static str,
    /// Whom the rules apply to, where that narrows them.
    pub(crate) scope: &'static str,
}

/// The source of `profile`'s rules (`None` for the paper's case values).
pub(crate) fn source(profile: SupervisionProfile) -> Option<Source> {
    match profile {
        SupervisionProfile::Paper => None,
        SupervisionProfile::Quebec => Some(Source {
            title: "Quebec, Regulation respecting occupational health and safety in mines (chapter S-2.1, r. 14)",
            url: "https://legisquebec.gouv.qc.ca/en/version/cr/S-2.1,%20r.%2014?code=se%3A253_2&history=20241030",
            scope: "s. 253.2 applies to automated hoists installed as of 26 November 2015",
        }),
        SupervisionProfile::NewBrunswick => Some(Source {
            title: "New Brunswick, General Regulation 96-105 - Underground Mine (Occupational Health and Safety Act)",
            url: "https://laws.gnb.ca/en/version/cr/96-105?code=se:192&history=20230609",
            scope: "s. 200 is for electrically powered friction hoists; s. 192 for drum hoists transporting persons",
        }),
        SupervisionProfile::California => Some(Source {
            title: "California Code of Regulations, Title 8, Subchapter 17 Mine Safety Orders, s. 7135 Hoisting Ropes - Safety Factor and Inspections",
            url: "https://www.dir.ca.gov/Title8/7135.html",
            scope: "every hoisting rope on a mechanically driven hoist; (d) for ropes hoisting or lowering persons",
        }),
        SupervisionProfile::WestVirginia => Some(Source {
            title: "West Virginia, 36 CSR 1 (Board of Coal Mine Health and Safety: construction of shaft and slope operations), s. 36-1-35 Wire Ropes",
            url: "https://casetext.com/regulation/west-virginia-administrative-code/agency-36-coal-mine-health-and-safety/title-36-legislative-exempt-rule-board-of-coal-mine-health-and-safety/series-36-01-rules-and-regulations-governing-approvals-and-permits-explosives-and-ventilation-for-the-construction-of-shaft-andor-slope-operations-in-the-state-of-west-virginia/section-36-1-35-wire-ropes",
            scope: "wire ropes hoisting persons, materials and equipment in shafts and slopes under construction; the same formulas as 30 CFR 57.19021, whose own text was not read",
        }),
    }
}

/// The quantities of a configuration the rules are about.
struct Shaft {
    /// Weight of an empty conveyance, N.
    empty_weight_n: f64,
    /// The largest static rope tension at the wheel over the travel (the static load), N.
    static_load_n: f64,
    /// The rope's breaking strength, N.
    breaking_n: f64,
    /// The longest suspended hoisting-rope length, m.
    max_suspended_m: f64,
    /// Slack and overload thresholds in force (set, or the profile's defaults), N.
    slack_n: f64,
    overload_n: f64,
}

/// Metres per foot (the US and California rules give lengths in feet).
const M_PER_FT: f64 = 0.3048;

/// Every rule of `cfg`'s profile, evaluated (empty for the paper profile).
pub(crate) fn findings(cfg: &Config, p: &Params) -> Vec<Finding> {
    let sup = super::hoist::supervision(cfg, p, super::hoist::stop_depths_m(cfg, p));
    let shaft = Shaft {
        empty_weight_n: cfg.cabins.empty_mass_kg * p.g_m_s2,
        static_load_n: super::hoist::static_tension_range_n(p).1,
        breaking_n: p.breaking_strength_n,
        max_suspended_m: p.depth_m - p.min_branch_m,
        slack_n: sup.slack_n,
        overload_n: sup.overload_n,
    };
    let s = &cfg.supervision;
    match s.profile {
        SupervisionProfile::Paper => Vec::new(),
        SupervisionProfile::Quebec => quebec(cfg, &shaft),
        SupervisionProfile::NewBrunswick => new_brunswick(cfg),
        SupervisionProfile::California => california(cfg, &shaft),
        SupervisionProfile::WestVirginia => west_virginia(&shaft),
    }
}

fn kn(n: f64) -> String {
    format!("{:.1} kN", n / 1e3)
}

fn act(a: TripAction) -> &'static str {
    match a {
        TripAction::Trip => "trip",
        TripAction::Report => "report",
    }
}

fn met(ok: bool) -> Standing {
    if ok {
        Standing::Met
    } else {
        Standing::NotMet
    }
}

/// A rule that asks a supervision function to open the safety circuit.
fn trips(
    section: &'static str,
    rule: &'static str,
    keys: &'static str,
    actions: &[(&str, TripAction)],
) -> Finding {
    let actual = actions
        .iter()
        .map(|(f, a)| format!("{f} {}", act(*a)))
        .collect::<Vec<_>>()
        .join(", ");
    Finding {
        section,
        rule,
        required: "trip (open the safety circuit)".into(),
        actual,
        keys,
        standing: met(actions.iter().all(|(_, a)| *a == TripAction::Trip)),
        unverified: None,
    }
}

fn quebec(cfg: &Config, sh: &Shaft) -> Vec<Finding> {
    let s = &cfg.supervision;
    let slack_min = 0.6 * sh.empty_weight_n;
    let overload_max = sh.static_load_n + 0.1 * sh.breaking_n;
    vec![
        Finding {
            section: "s. 253.2 para. 2 (1)",
            rule: "the load monitoring opens the safety circuit when the load on the rope is less than 60 % of the empty conveyance's weight (slack rope)",
            required: format!("trip at or above {}", kn(slack_min)),
            actual: format!("{} at {}", act(s.slack_action), kn(sh.slack_n)),
            keys: "supervision.slack_tension_n, slack_action",
            standing: met(sh.slack_n >= slack_min * (1.0 - 1e-12) && s.slack_action == TripAction::Trip),
            unverified: None,
        },
        Finding {
            section: "s. 253.2 para. 2 (2)",
            rule: "it opens the safety circuit when the load exceeds the maximum static load on the rope plus 10 % of the rope's initial breaking strength (tensed rope)",
            required: format!(
                "trip at or below {} ({} static load + {} breaking strength / 10)",
                kn(overload_max),
                kn(sh.static_load_n),
                kn(sh.breaking_n)
            ),
            actual: format!("{} at {}", act(s.overload_action), kn(sh.overload_n)),
            keys: "supervision.overload_tension_n, overload_action",
            standing: met(
                sh.overload_n <= overload_max * (1.0 + 1e-12) && s.overload_action == TripAction::Trip,
            ),
            unverified: None,
        },
        trips(
            "s. 233 (2)",
            "power off and the brakes applied when a conveyance travels beyond an overwind or a limit-of-travel switch",
            "supervision.overwind_action, underwind_action",
            &[("overwind", s.overwind_action), ("underwind", s.underwind_action)],
        ),
        trips(
            "s. 233 (4)",
            "power off and the brakes applied when the automatic overspeed protection acts",
            "supervision.overspeed_action",
            &[("overspeed", s.overspeed_action)],
        ),
    ]
}

fn new_brunswick(cfg: &Config) -> Vec<Finding> {
    let s = &cfg.supervision;
    vec![
        trips(
            "s. 199 (2)(a), (b), (3)(a)",
            "devices protect the conveyance against an overwind and an underwind and interrupt the safety circuit",
            "supervision.overwind_action, underwind_action",
            &[("overwind", s.overwind_action), ("underwind", s.underwind_action)],
        ),
        trips(
            "s. 199 (2)(c), (d), (3)(a)",
            "devices protect against approaching the limits of travel at excessive speed and against a speed above the design speed, and interrupt the safety circuit",
            "supervision.overspeed_action (the envelope near the ends and at mid-shaft)",
            &[("overspeed", s.overspeed_action)],
        ),
        trips(
            "s. 200 (1)(a)",
            "an electrically powered friction hoist interrupts the safety circuit on abnormal slip between the wheel and the ropes",
            "supervision.slip_action",
            &[("rope-slip", s.slip_action)],
        ),
        Finding {
            section: "s. 192 (1)",
            rule: "a drum hoist transporting persons brakes on an interrupted safety circuit at more than 1.5 and less than 3.7 m/s^2 in the full-speed zone",
            required: "(drum hoists only)".into(),
            actual: format!(
                "brake deceleration band here {}-{} m/s^2, {}",
                s.brake_decel_min_m_s2,
                s.brake_decel_max_m_s2,
                act(s.brake_decel_action)
            ),
            keys: "supervision.brake_decel_min_m_s2, brake_decel_max_m_s2",
            standing: Standing::NotApplicable,
            unverified: None,
        },
        Finding {
            section: "s. 199 (2)(e)",
            rule: "a slack-rope device on a drum hoist",
            required: "(drum hoists only)".into(),
            actual: format!("slack-rope {}", act(s.slack_action)),
            keys: "supervision.slack_action",
            standing: Standing::NotApplicable,
            unverified: None,
        },
    ]
}

/// California s. 7135 (b): safety factors of a new rope and at discard, by rope length.
pub(crate) fn california_factors(length_m: f64) -> (f64, f64) {
    let ft = length_m / M_PER_FT;
    if ft <= 500.0 {
        (8.0, 6.4)
    } else if ft <= 1000.0 {
        (7.0, 5.8)
    } else if ft <= 2000.0 {
        (6.0, 5.0)
    } else {
        (5.0, 4.3)
    }
}

fn california(cfg: &Config, sh: &Shaft) -> Vec<Finding> {
    let (new, discard) = california_factors(sh.max_suspended_m);
    let sf = sh.breaking_n / sh.static_load_n;
    let ft = sh.max_suspended_m / M_PER_FT;
    let min_sf = cfg.supervision.min_static_safety_factor;
    vec![
        Finding {
            section: "s. 7135 (b), (c)",
            rule: "a new hoisting rope's safety factor (rated breaking strength over the maximum load plus the rope fully let out) is at least the table's for its length",
            required: format!("at least {new} (rope {ft:.0} ft)"),
            actual: format!(
                "{sf:.2} ({} over {} static load at the wheel)",
                kn(sh.breaking_n),
                kn(sh.static_load_n)
            ),
            keys: "hoist_rope.breaking_strength_n",
            standing: met(sf >= new),
            unverified: None,
        },
        Finding {
            section: "s. 7135 (b), (d)(5)",
            rule: "no rope hoists or lowers persons once its safety factor falls below the table's discard value: the static safety-factor supervision trips there",
            required: format!("supervision trips below at least {discard}"),
            actual: format!(
                "trips below {min_sf} ({})",
                act(cfg.supervision.overload_action)
            ),
            keys: "supervision.min_static_safety_factor, overload_action",
            standing: met(min_sf >= discard && cfg.supervision.overload_action == TripAction::Trip),
            unverified: None,
        },
    ]
}

/// West Virginia 36 CSR 1 s. 35.3.1.b: the factor on the static load a friction-drum rope's
/// nominal strength must reach at installation, for the longest suspended length; and
/// whether that value was read in the rule's text (below 4000 ft) or assumed (5.0 from
/// 4000 ft: the text read breaks off there; 7.0 - 0.0005 L reaches 5.0 at 4000 ft).
pub(crate) fn west_virginia_factor(length_m: f64) -> (f64, bool) {
    let ft = length_m / M_PER_FT;
    if ft < 4000.0 {
        (7.0 - 0.0005 * ft, true)
    } else {
        (5.0, false)
    }
}

fn west_virginia(sh: &Shaft) -> Vec<Finding> {
    let (factor, read) = west_virginia_factor(sh.max_suspended_m);
    let ft = sh.max_suspended_m / M_PER_FT;
    let need = factor * sh.static_load_n;
    vec![Finding {
        section: if read {
            "s. 35.3.1.b.1"
        } else {
            "s. 35.3.1.b.2"
        },
        rule: "at installation a friction-drum rope's nominal strength is at least the static load times 7.0 - 0.0005 L (L the longest suspended length in feet, below 4000 ft)",
        required: format!(
            "at least {} ({factor:.3} x {} static load, L = {ft:.0} ft)",
            kn(need),
            kn(sh.static_load_n)
        ),
        actual: kn(sh.breaking_n),
        keys: "hoist_rope.breaking_strength_n",
        standing: met(sh.breaking_n >= need),
        unverified: (!read).then_some(
            "the factor from 4000 ft (5.0 assumed: the text read breaks off there)",
        ),
    }]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shaft(profile: &str, extra: &str) -> (Config, Params) {
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/paper-case2-damped.toml"),
        )
        .unwrap();
        let text = if text.contains("[supervision]") {
            text.replace(
                "[supervision]\n",
                &format!("[supervision]\nprofile = \"{profile}\"\n{extra}"),
            )
        } else {
            format!("{text}\n[supervision]\nprofile = \"{profile}\"\n{extra}")
        };
        let cfg = crate::model::parse_config(&text).unwrap();
        let p = crate::model::params(&cfg);
        (cfg, p)
    }

    #[test]
    fn the_paper_profile_has_no_rules_and_keeps_the_paper_defaults() {
        let (cfg, p) = shaft("paper", "");
        assert!(findings(&cfg, &p).is_empty());
        let w = cfg.cabins.empty_mass_kg * p.g_m_s2;
        assert_eq!(super::super::hoist::default_slack_n(&cfg, &p), 0.05 * w);
        assert_eq!(
            super::super::hoist::default_overload_n(&cfg, &p),
            0.9 * p.breaking_strength_n
        );
    }

    /// Quebec's thresholds are its defaults, so a shaft that sets nothing meets s. 253.2; a
    /// laxer threshold or a report-only action does not.
    #[test]
    fn quebec_defaults_meet_its_load_monitoring_and_laxer_settings_do_not() {
        let (cfg, p) = shaft("quebec", "");
        let f = findings(&cfg, &p);
        assert_eq!(f.len(), 4);
        assert!(f.iter().all(|x| x.standing == Standing::Met), "{f:#?}");
        let m = super::super::hoist::supervision(
            &cfg,
            &p,
            super::super::hoist::stop_depths_m(&cfg, &p),
        );
        let w = cfg.cabins.empty_mass_kg * p.g_m_s2;
        assert_eq!(m.slack_n, 0.6 * w);
        let (_, top) = super::super::hoist::static_tension_range_n(&p);
        assert_eq!(m.overload_n, top + 0.1 * p.breaking_strength_n);
        let lax = format!("slack_tension_n = {}\n", 0.59 * w);
        let (cfg, p) = shaft("quebec", &lax);
        let f = findings(&cfg, &p);
        assert_eq!(f[0].standing, Standing::NotMet, "{:#?}", f[0]);
        assert!(f[1..].iter().all(|x| x.standing == Standing::Met));
        let (cfg, p) = shaft("quebec", "overload_action = \"report\"\n");
        assert_eq!(findings(&cfg, &p)[1].standing, Standing::NotMet);
        let over = format!(
            "overload_tension_n = {}\n",
            top + 0.11 * p.breaking_strength_n
        );
        let (cfg, p) = shaft("quebec", &over);
        assert_eq!(findings(&cfg, &p)[1].standing, Standing::NotMet);
    }

    #[test]
    fn new_brunswick_asks_for_trips_and_lists_its_drum_hoist_rules_as_not_applicable() {
        let (cfg, p) = shaft("new-brunswick", "");
        let f = findings(&cfg, &p);
        let standings: Vec<Standing> = f.iter().map(|x| x.standing).collect();
        use Standing::*;
        assert_eq!(standings, [Met, Met, Met, NotApplicable, NotApplicable]);
        let (cfg, p) = shaft("new-brunswick", "slip_action = \"report\"\n");
        assert_eq!(findings(&cfg, &p)[2].standing, NotMet);
    }

    /// The paper's rope (900 kN against 658 kN, safety factor 1.37) is far from any code's
    /// factor: California asks 5 of a 930 m (3051 ft) rope, West Virginia 5.47.
    #[test]
    fn the_papers_rope_fails_the_rope_strength_rules_and_a_strong_rope_passes() {
        let (cfg, p) = shaft("california", "");
        let f = findings(&cfg, &p);
        assert_eq!(f[0].standing, Standing::NotMet);
        assert!(f[0].required.contains("at least 5 "), "{}", f[0].required);
        assert_eq!(
            f[1].standing,
            Standing::NotMet,
            "1.25 is below the 4.3 discard"
        );
        let (cfg, p) = shaft("west-virginia", "");
        let f = findings(&cfg, &p);
        assert_eq!(f.len(), 1);
        assert_eq!((f[0].standing, f[0].unverified), (Standing::NotMet, None));
        let ft = (p.depth_m - p.min_branch_m) / M_PER_FT;
        assert!(
            (west_virginia_factor(p.depth_m - p.min_branch_m).0 - (7.0 - 0.0005 * ft)).abs()
                < 1e-12
        );
        // Ten times the breaking strength: both rope rules met.
        let (_, top) = super::super::hoist::static_tension_range_n(&p);
        let strong = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/paper-case2-damped.toml"),
        )
        .unwrap();
        let b = p.breaking_strength_n;
        let strong = strong.replace(
            &format!("breaking_strength_n = {b:.1}"),
            &format!("breaking_strength_n = {:.1}", 6.0 * top),
        );
        assert!(
            strong.contains(&format!("{:.1}", 6.0 * top)),
            "the test edits the rope"
        );
        let mut cfg = crate::model::parse_config(&strong).unwrap();
        cfg.supervision.profile = SupervisionProfile::WestVirginia;
        let p = crate::model::params(&cfg);
        assert_eq!(findings(&cfg, &p)[0].standing, Standing::Met);
        cfg.supervision.profile = SupervisionProfile::California;
        assert_eq!(findings(&cfg, &p)[0].standing, Standing::Met);
    }

    #[test]
    fn the_length_tables_have_their_rows_where_the_rules_put_them() {
        let m = |ft: f64| ft * M_PER_FT;
        assert_eq!(california_factors(m(500.0)), (8.0, 6.4));
        assert_eq!(california_factors(m(500.5)), (7.0, 5.8));
        assert_eq!(california_factors(m(1500.0)), (6.0, 5.0));
        assert_eq!(california_factors(m(2000.5)), (5.0, 4.3));
        assert_eq!(west_virginia_factor(m(0.0)), (7.0, true));
        let (f, read) = west_virginia_factor(m(3999.0));
        assert!((f - 5.0005).abs() < 1e-9 && read);
        assert_eq!(west_virginia_factor(m(4000.0)), (5.0, false));
    }

    #[test]
    fn every_profile_but_the_papers_names_its_source() {
        for p in SupervisionProfile::ALL {
            assert_eq!(source(p).is_none(), p == SupervisionProfile::Paper, "{p:?}");
            assert_eq!(SupervisionProfile::from_name(p.name()), Some(p));
        }
        assert_eq!(SupervisionProfile::from_name("ontario"), None);
    }
}
