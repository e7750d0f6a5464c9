//! Bad configurations are refused with the key, the value and the rule.

mod common;

use common::repo;
use hoistsim::config::{Config, ConfigError};

fn base() -> String {
    std::fs::read_to_string(repo("config/paper-case1.toml")).unwrap()
}

fn refused(text: &str) -> ConfigError {
    Config::from_toml_str(text).expect_err("must be refused")
}

fn invalid_key(text: &str) -> (&'static str, String) {
    match refused(text) {
        ConfigError::Invalid { key, value, rule } => {
            assert!(!rule.is_empty());
            (key, value)
        }
        e => panic!("expected Invalid, got {e}"),
    }
}

#[test]
fn every_shipped_config_is_valid() {
    for f in std::fs::read_dir(repo("config")).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            Config::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        }
    }
}

#[test]
fn bad_values_name_their_key() {
    let b = base();
    let cases = [
        (
            "empty_mass_kg = 39500.0",
            "empty_mass_kg = -1.0",
            "cabins.empty_mass_kg",
        ),
        (
            "axial_stiffness_n = 1.5246e8",
            "axial_stiffness_n = 0.0",
            "hoist_rope.axial_stiffness_n",
        ),
        (
            "axial_stiffness_n = 1.5246e8",
            "axial_stiffness_n = nan",
            "hoist_rope.axial_stiffness_n",
        ),
        (
            "start_depth1_m = 930.0",
            "start_depth1_m = 955.0",
            "trip.start_depth1_m",
        ),
        (
            "target_depth1_m = 30.0",
            "target_depth1_m = -5.0",
            "trip.target_depth1_m",
        ),
        (
            "min_branch_length_m = 10.0",
            "min_branch_length_m = 480.0",
            "shaft.min_branch_length_m",
        ),
        ("diameter_m = 4.5", "diameter_m = inf", "drum.diameter_m"),
        (
            "max_speed_m_s = 9.31",
            "max_speed_m_s = 26.0",
            "trip.target_depth1_m",
        ),
        (
            "max_speed_m_s = 9.31",
            "max_speed_m_s = 1e-300",
            "trip.max_speed_m_s",
        ),
        ("settle_s = 5.0", "settle_s = 1e9", "sim.settle_s"),
        (
            "start_delay_s = 0.0",
            "start_delay_s = 1e308",
            "trip.start_delay_s",
        ),
        ("dt_s = 0.001", "dt_s = 1e-300", "sim.dt_s"),
        ("depth_m = 960.0", "depth_m = 1e308", "shaft.depth_m"),
        ("modes = 1", "modes = 11", "model.modes"),
        ("dt_s = 0.001", "dt_s = 0.0", "sim.dt_s"),
    ];
    for (from, to, key) in cases {
        assert!(b.contains(from), "{from}");
        let (k, v) = invalid_key(&b.replace(from, to));
        assert_eq!(k, key, "{to}");
        assert!(!v.is_empty());
    }
    // the message reads well
    let msg = refused(&b.replace("empty_mass_kg = 39500.0", "empty_mass_kg = -1.0")).to_string();
    assert!(
        msg.contains("cabins.empty_mass_kg") && msg.contains("-1") && msg.contains("(0, 1e6] kg"),
        "{msg}"
    );
}

#[test]
fn unknown_keys_and_missing_sections_are_parse_errors() {
    let b = base();
    match refused(&b.replace("mass_kg = 4345.0", "mass_kg = 4345.0\nmas_kg = 1.0")) {
        ConfigError::Parse { message } => assert!(message.contains("mas_kg"), "{message}"),
        e => panic!("{e}"),
    }
    let without_drum = b.replace("[drum]", "[drumm]");
    assert!(matches!(refused(&without_drum), ConfigError::Parse { .. }));
    let s_curve_without_jerk = b.replace("law = \"trapezoid\"", "law = \"s-curve\"");
    assert_eq!(invalid_key(&s_curve_without_jerk).0, "trip.jerk_m_s3");
}

/// docs/config.md and docs/config.schema.json are what the key table generates (run
/// `hoistsim config-reference --out docs` after changing a key).
#[test]
fn the_config_reference_and_schema_in_docs_are_up_to_date() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text =
        std::fs::read_to_string(root.join(hoistsim::config::reference::REFERENCE_CONFIG)).unwrap();
    let (md, schema) = hoistsim::config::reference::generate(&text).unwrap();
    let stale = "is out of date: run `cargo run --release -- config-reference --out docs`";
    assert_eq!(
        std::fs::read_to_string(root.join("docs/config.md")).unwrap_or_default(),
        md,
        "docs/config.md {stale}"
    );
    assert_eq!(
        std::fs::read_to_string(root.join("docs/config.schema.json")).unwrap_or_default(),
        schema,
        "docs/config.schema.json {stale}"
    );
    // The schema says what the validator says: a key's range in both.
    let v: serde_json::Value = serde_json::from_str(&schema).unwrap();
    let speed = &v["properties"]["trip"]["properties"]["max_speed_m_s"];
    assert_eq!(speed["maximum"], 30.0);
    assert!(speed["description"].as_str().unwrap().contains("m/s"));
}
