//! Sweeps: a campaign file names scenarios, alternative shafts, a parameter matrix (paths
//! into the scenario document x values) and alternative faults, and expands them, in a fixed
//! order, into cases with stable, readable ids (`estop-full-speed-up/shaft-B/actuators.brake_mode=two-stage`).
//!
//! Pure: the files are read by the caller; nothing here runs a case.

use std::path::{Path, PathBuf};

/// The most cases one campaign may expand to (each is a run; the bound keeps a typo in a
/// matrix from allocating without end).
pub(crate) const MAX_CASES: usize = 10_000;
/// The id segment of a sweep's case without an added fault.
const NO_FAULT: &str = "no-fault";
/// The most values of one axis, and the most axes.
const MAX_AXIS_VALUES: usize = 1000;
const MAX_AXES: usize = 16;

/// Why a campaign file was refused.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub(crate) enum SweepError {
    /// TOML or schema.
    #[error("campaign file does not parse: {0}")]
    Parse(String),
    /// A rule broken, with where.
    #[error("campaign {row}: {message}")]
    Invalid {
        /// e.g. `axis 2 ("plant.actuators.brake_mode")`.
        row: String,
        /// What is wrong.
        message: String,
    },
}

fn invalid(row: impl Into<String>, message: impl Into<String>) -> SweepError {
    SweepError::Invalid {
        row: row.into(),
        message: message.into(),
    }
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCampaign {
    campaign: RawHead,
    #[serde(default, rename = "shaft")]
    shafts: Vec<RawShaft>,
    #[serde(default, rename = "axis")]
    axes: Vec<RawAxis>,
    #[serde(default, rename = "fault")]
    faults: Vec<RawFault>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHead {
    name: String,
    #[serde(default)]
    description: String,
    scenarios: Vec<String>,
    /// With `[[fault]]` rows: also run every case without an added fault (default true).
    #[serde(default = "yes")]
    baseline: bool,
}

fn yes() -> bool {
    true
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawShaft {
    id: String,
    config: String,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    key: String,
    values: Vec<toml::Value>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFault {
    id: Option<String>,
    /// The `[[event]]` row it adds (as a scenario file writes it).
    event: toml::Table,
    /// Event parameters swept: key -> values.
    #[serde(default)]
    vary: toml::Table,
}

/// One scenario of the campaign, read by the caller.
#[derive(Debug, Clone)]
pub(crate) struct ScenarioSource {
    /// Its file.
    pub(crate) path: PathBuf,
    /// Its text.
    pub(crate) text: String,
}

/// One case: which scenario, as what document, on which shaft.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Case {
    /// Stable id: `<scenario>[/<shaft>][/<key>=<value>...][/<fault>]`.
    pub(crate) id: String,
    /// The scenario file it came from (relative paths in it resolve against its directory).
    pub(crate) file: PathBuf,
    /// The scenario document with the case's values set (None: the file as it is).
    pub(crate) text: Option<String>,
    /// The shaft config replacing the scenario's own (None: the scenario's `config`).
    pub(crate) config: Option<PathBuf>,
}

/// An expanded campaign.
#[derive(Debug, Clone)]
pub(crate) struct Campaign {
    /// Its name.
    pub(crate) name: String,
    /// Every case, in expansion order.
    pub(crate) cases: Vec<Case>,
}

/// Whether `text` is a campaign file (a top-level `[campaign]` table) rather than a scenario.
pub(crate) fn is_campaign(text: &str) -> bool {
    toml::from_str::<toml::Table>(text).is_ok_and(|t| t.contains_key("campaign"))
}

/// The scenario files a campaign file names, resolved against its directory (`dir/` entries
/// stay directories: the caller expands them).
pub(crate) fn scenario_paths(text: &str, dir: &Path) -> Result<Vec<PathBuf>, SweepError> {
    let raw: RawCampaign = toml::from_str(text).map_err(|e| SweepError::Parse(e.to_string()))?;
    if raw.campaign.scenarios.is_empty() {
        return Err(invalid("[campaign]", "`scenarios` names no scenario"));
    }
    Ok(raw.campaign.scenarios.iter().map(|s| dir.join(s)).collect())
}

/// A case id segment: printable, no `/` (the separator), not empty.
fn segment(row: &str, s: &str) -> Result<String, SweepError> {
    if s.is_empty() || s.len() > 200 || s.chars().any(|c| c == '/' || c.is_control()) {
        return Err(invalid(
            row,
            format!(
                "{s:?} cannot be part of a case id: 1-200 characters, no `/` or control characters"
            ),
        ));
    }
    Ok(s.to_string())
}

/// A value as it appears in an id (`two-stage`, `480.0`, `true`).
fn show(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        v => v.to_string(),
    }
}

/// Set `key` (a dotted path into the scenario document; `event.<name>.<field>` addresses the
/// event of that name) to `v` in `doc`.
fn set(doc: &mut toml::Table, key: &str, v: &toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("`{key}` is not a dotted key"));
    }
    match parts[0] {
        "plant" | "controller" if parts.len() >= 2 => {
            let mut t = doc;
            for p in &parts[..parts.len() - 1] {
                let e = t
                    .entry(p.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                t = e
                    .as_table_mut()
                    .ok_or_else(|| format!("`{p}` in `{key}` is not a table in the scenario"))?;
            }
            t.insert(parts[parts.len() - 1].to_string(), v.clone());
            Ok(())
        }
        "duration_s" if parts.len() == 1 => {
            doc.insert("duration_s".into(), v.clone());
            Ok(())
        }
        "event" if parts.len() == 3 => {
            let events = doc
                .get_mut("event")
                .and_then(|e| e.as_array_mut())
                .ok_or_else(|| "the scenario has no [[event]]".to_string())?;
            let e = events
                .iter_mut()
                .filter_map(|e| e.as_table_mut())
                .find(|e| e.get("name").and_then(|n| n.as_str()) == Some(parts[1]))
                .ok_or_else(|| format!("the scenario has no event named {:?}", parts[1]))?;
            e.insert(parts[2].to_string(), v.clone());
            Ok(())
        }
        _ => Err(format!(
            "`{key}`: a key starts with `plant.` (the shaft config), `controller.`, `event.<name>.<field>` or is `duration_s`"
        )),
    }
}

/// One axis as expanded: its key, its row (for errors), and each value with its id segment.
type Axis = (String, String, Vec<(String, toml::Value)>);

/// One fault variant: its id segment and the event row it adds.
fn fault_variants(faults: &[RawFault]) -> Result<Vec<(String, toml::Table)>, SweepError> {
    let mut out = Vec::new();
    for (i, f) in faults.iter().enumerate() {
        let row = format!("fault {}", i + 1);
        let base_id = match (&f.id, f.event.get("name").and_then(|n| n.as_str())) {
            (Some(id), _) => id.clone(),
            (None, Some(n)) => n.to_string(),
            (None, None) => return Err(invalid(&row, "needs an `id` or an `event.name`")),
        };
        let base_id = segment(&row, &base_id)?;
        let mut variants = vec![(base_id, f.event.clone())];
        for (k, vals) in &f.vary {
            let vals = vals
                .as_array()
                .ok_or_else(|| invalid(&row, format!("`vary.{k}` must be an array of values")))?;
            if vals.is_empty() || vals.len() > MAX_AXIS_VALUES {
                return Err(invalid(
                    &row,
                    format!("`vary.{k}` needs 1-{MAX_AXIS_VALUES} values"),
                ));
            }
            let mut next = Vec::new();
            for (id, ev) in &variants {
                for v in vals {
                    let mut e = ev.clone();
                    e.insert(k.clone(), v.clone());
                    next.push((segment(&row, &format!("{id}:{k}={}", show(v)))?, e));
                }
            }
            if next.len() > MAX_CASES {
                return Err(invalid(&row, format!("more than {MAX_CASES} variants")));
            }
            variants = next;
        }
        out.extend(variants);
    }
    Ok(out)
}

/// Expand a campaign file. `scenarios` are its scenario files as read by the caller (its
/// directories already expanded, in name order); `dir` resolves the shafts' configs.
pub(crate) fn expand(
    text: &str,
    dir: &Path,
    scenarios: &[ScenarioSource],
) -> Result<Campaign, SweepError> {
    let raw: RawCampaign = toml::from_str(text).map_err(|e| SweepError::Parse(e.to_string()))?;
    crate::config::validate::check_text(&raw.campaign.name)
        .map_err(|rule| invalid("[campaign] name", rule))?;
    crate::config::validate::check_text(&raw.campaign.description)
        .map_err(|rule| invalid("[campaign] description", rule))?;
    if raw.axes.len() > MAX_AXES {
        return Err(invalid("[[axis]]", format!("at most {MAX_AXES} axes")));
    }
    let mut shafts: Vec<(Option<String>, Option<PathBuf>)> = Vec::new();
    for (i, s) in raw.shafts.iter().enumerate() {
        let id = segment(&format!("shaft {}", i + 1), &s.id)?;
        if shafts.iter().any(|(x, _)| x.as_deref() == Some(&id)) {
            return Err(invalid(
                format!("shaft {}", i + 1),
                format!("id {id:?} twice"),
            ));
        }
        shafts.push((Some(id), Some(dir.join(&s.config))));
    }
    if shafts.is_empty() {
        shafts.push((None, None));
    }
    let mut axes: Vec<Axis> = Vec::new();
    for (i, a) in raw.axes.iter().enumerate() {
        let row = format!("axis {} ({:?})", i + 1, a.key);
        if a.values.is_empty() || a.values.len() > MAX_AXIS_VALUES {
            return Err(invalid(&row, format!("needs 1-{MAX_AXIS_VALUES} values")));
        }
        let short = a.key.strip_prefix("plant.").unwrap_or(&a.key);
        let mut vals = Vec::new();
        for v in &a.values {
            let seg = segment(&row, &format!("{short}={}", show(v)))?;
            if vals.iter().any(|(s, _)| *s == seg) {
                return Err(invalid(&row, format!("value {} twice", show(v))));
            }
            vals.push((seg, v.clone()));
        }
        axes.push((a.key.clone(), row, vals));
    }
    // With faults, the run without one is the `no-fault` variant (every id then ends in its
    // fault: the report's matrix puts the faults across).
    let mut faults: Vec<(Option<String>, Option<toml::Table>)> = Vec::new();
    if raw.faults.is_empty() {
        faults.push((None, None));
    } else if raw.campaign.baseline {
        faults.push((Some(NO_FAULT.into()), None));
    }
    for (id, ev) in fault_variants(&raw.faults)? {
        if faults.iter().any(|(x, _)| x.as_deref() == Some(&id)) {
            return Err(invalid("[[fault]]", format!("variant {id:?} twice")));
        }
        faults.push((Some(id), Some(ev)));
    }
    let combos = axes
        .iter()
        .map(|a| a.2.len())
        .try_fold(1usize, |n, k| n.checked_mul(k).filter(|&n| n <= MAX_CASES));
    let total = combos
        .and_then(|c| c.checked_mul(shafts.len()))
        .and_then(|c| c.checked_mul(faults.len()))
        .and_then(|c| c.checked_mul(scenarios.len()))
        .filter(|&n| n <= MAX_CASES)
        .ok_or_else(|| {
            invalid(
                "[campaign]",
                format!("expands to more than {MAX_CASES} cases"),
            )
        })?;
    let combos = combos.unwrap_or(1);
    let mut cases = Vec::with_capacity(total);
    let mut ids = std::collections::BTreeSet::new();
    for sc in scenarios {
        let stem = sc
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stem = segment(&format!("scenario {}", sc.path.display()), &stem)?;
        let doc: toml::Table = toml::from_str(&sc.text).map_err(|e| {
            invalid(
                format!("scenario {}", sc.path.display()),
                format!("does not parse: {e}"),
            )
        })?;
        for (shaft_id, shaft_cfg) in &shafts {
            for c in 0..combos {
                let mut id = stem.clone();
                if let Some(s) = shaft_id {
                    id = format!("{id}/{s}");
                }
                let mut d = doc.clone();
                // Odometer: the first axis varies slowest.
                let mut rest = c;
                let mut picks = vec![0; axes.len()];
                for (j, a) in axes.iter().enumerate().rev() {
                    picks[j] = rest % a.2.len();
                    rest /= a.2.len();
                }
                for (a, &p) in axes.iter().zip(&picks) {
                    let (seg, v) = &a.2[p];
                    set(&mut d, &a.0, v)
                        .map_err(|m| invalid(&a.1, format!("in {}: {m}", sc.path.display())))?;
                    id = format!("{id}/{seg}");
                }
                for (fault_id, ev) in &faults {
                    let mut d = d.clone();
                    let mut id = id.clone();
                    if let Some(f) = fault_id {
                        id = format!("{id}/{f}");
                    }
                    if let Some(ev) = ev {
                        let events = d
                            .entry("event")
                            .or_insert_with(|| toml::Value::Array(Vec::new()));
                        let Some(events) = events.as_array_mut() else {
                            return Err(invalid(
                                format!("scenario {}", sc.path.display()),
                                "`event` is not an array of tables",
                            ));
                        };
                        events.push(toml::Value::Table(ev.clone()));
                    }
                    if !ids.insert(id.clone()) {
                        return Err(invalid(
                            "[campaign] scenarios",
                            format!("case id {id:?} twice (two scenarios with one file name?)"),
                        ));
                    }
                    let changed = shaft_cfg.is_some() || !axes.is_empty() || ev.is_some();
                    cases.push(Case {
                        id,
                        file: sc.path.clone(),
                        text: changed
                            .then(|| toml::to_string(&d).expect("a TOML table serialises")),
                        config: shaft_cfg.clone(),
                    });
                }
            }
        }
    }
    Ok(Campaign {
        name: raw.campaign.name,
        cases,
    })
}

/// The plain campaign of scenario files as given: one case each, its id the file's stem.
pub(crate) fn of_files(files: &[PathBuf]) -> Result<Campaign, SweepError> {
    let mut ids = std::collections::BTreeSet::new();
    let mut cases = Vec::new();
    for f in files {
        let stem = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let id = segment(&format!("scenario {}", f.display()), &stem)?;
        if !ids.insert(id.clone()) {
            return Err(invalid(
                "scenarios",
                format!("case id {id:?} twice (two scenarios with one file name)"),
            ));
        }
        cases.push(Case {
            id,
            file: f.clone(),
            text: None,
            config: None,
        });
    }
    Ok(Campaign {
        name: "hoistsim rehearsals".into(),
        cases,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SC: &str = r#"
name = "s"
config = "../shaft.toml"
[[event]]
name = "estop"
kind = "emergency-stop"
at_depth_m = 480.0
cabin = 1
"#;

    fn src(name: &str) -> ScenarioSource {
        ScenarioSource {
            path: PathBuf::from(format!("/c/scenarios/{name}.toml")),
            text: SC.into(),
        }
    }

    #[test]
    fn the_matrix_expands_in_a_fixed_order_with_readable_ids() {
        let c = expand(
            r#"
[campaign]
name = "brakes"
scenarios = ["scenarios/"]
[[shaft]]
id = "A"
config = "a.toml"
[[shaft]]
id = "B"
config = "b.toml"
[[axis]]
key = "plant.actuators.brake_mode"
values = ["two-stage", "single-stage"]
[[axis]]
key = "event.estop.at_depth_m"
values = [300.0, 480.0]
[[fault]]
event = { name = "enc", kind = "encoder-failure", at_s = 5.0, cabin = 1 }
vary = { at_s = [5.0, 9.0] }
"#,
            Path::new("/c"),
            &[src("up"), src("down")],
        )
        .unwrap();
        assert_eq!(c.cases.len(), 2 * 2 * 2 * 2 * 3);
        assert_eq!(
            c.cases[0].id,
            "up/A/actuators.brake_mode=two-stage/event.estop.at_depth_m=300.0/no-fault"
        );
        assert_eq!(
            c.cases[1].id,
            "up/A/actuators.brake_mode=two-stage/event.estop.at_depth_m=300.0/enc:at_s=5.0"
        );
        assert_eq!(
            c.cases[3].id,
            "up/A/actuators.brake_mode=two-stage/event.estop.at_depth_m=480.0/no-fault"
        );
        assert_eq!(
            c.cases[24].id,
            "down/A/actuators.brake_mode=two-stage/event.estop.at_depth_m=300.0/no-fault"
        );
        assert_eq!(c.cases[0].config.as_deref(), Some(Path::new("/c/a.toml")));
        let t: toml::Table = toml::from_str(c.cases[2].text.as_deref().unwrap()).unwrap();
        assert_eq!(
            t["plant"]["actuators"]["brake_mode"].as_str(),
            Some("two-stage")
        );
        let ev = t["event"].as_array().unwrap();
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[0]["at_depth_m"].as_float(), Some(300.0));
        assert_eq!(ev[1]["at_s"].as_float(), Some(9.0));
    }

    #[test]
    fn a_key_that_addresses_nothing_or_too_many_cases_is_refused() {
        let bad_event = expand(
            "[campaign]\nname = \"x\"\nscenarios = [\"s\"]\n[[axis]]\nkey = \"event.nope.at_s\"\nvalues = [1.0]\n",
            Path::new("/c"),
            &[src("up")],
        );
        assert!(
            matches!(&bad_event, Err(SweepError::Invalid { message, .. }) if message.contains("no event named \"nope\"")),
            "{bad_event:?}"
        );
        let bad_root = expand(
            "[campaign]\nname = \"x\"\nscenarios = [\"s\"]\n[[axis]]\nkey = \"expect.x\"\nvalues = [1.0]\n",
            Path::new("/c"),
            &[src("up")],
        );
        assert!(bad_root.is_err());
        let vals: Vec<String> = (0..101).map(|i| i.to_string()).collect();
        let big = format!(
            "[campaign]\nname = \"x\"\nscenarios = [\"s\"]\n[[axis]]\nkey = \"duration_s\"\nvalues = [{v}]\n[[axis]]\nkey = \"plant.a.b\"\nvalues = [{v}]\n",
            v = vals.join(",")
        );
        let r = expand(&big, Path::new("/c"), &[src("up")]);
        assert!(
            matches!(&r, Err(SweepError::Invalid { message, .. }) if message.contains("more than 10000")),
            "{r:?}"
        );
        let slash = expand(
            "[campaign]\nname = \"x\"\nscenarios = [\"s\"]\n[[axis]]\nkey = \"plant.a.b\"\nvalues = [\"x/y\"]\n",
            Path::new("/c"),
            &[src("up")],
        );
        assert!(slash.is_err());
    }

    #[test]
    fn two_scenarios_with_one_stem_are_refused() {
        assert!(of_files(&[PathBuf::from("a/x.toml"), PathBuf::from("b/x.toml")]).is_err());
        let c = of_files(&[PathBuf::from("a/x.toml"), PathBuf::from("b/y.toml")]).unwrap();
        assert_eq!(
            c.cases.iter().map(|c| c.id.as_str()).collect::<Vec<_>>(),
            ["x", "y"]
        );
    }
}
