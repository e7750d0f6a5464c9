//! Bad configurations are refused with the key, the value and the rule.

use crate::common;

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
        msg.contains("cabins.empty_mass_kg") && msg.contains("-1") && msg.contains("[100, 1e6] kg"),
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

#[test]
fn nonsense_that_would_make_a_run_absurd_is_refused_with_the_key() {
    let b = base();
    // Values inside the old ranges that made runs absurd (115 672 slip trips, a cabin of
    // no mass, an overspeed trip at any speed).
    for (from, to, key) in [
        (
            "wrap_angle_rad = 3.141592653589793",
            "wrap_angle_rad = 1e-300",
            "drum.wrap_angle_rad",
        ),
        (
            "gravity_m_s2 = 9.81",
            "gravity_m_s2 = 1e-300",
            "physics.gravity_m_s2",
        ),
        ("diameter_m = 4.5", "diameter_m = 1e-300", "drum.diameter_m"),
        (
            "empty_mass_kg = 39500.0",
            "empty_mass_kg = 1e-300",
            "cabins.empty_mass_kg",
        ),
    ] {
        assert!(b.contains(from), "{from}");
        let (k, _) = invalid_key(&b.replace(from, to));
        assert_eq!(k, key, "{to}");
    }
    for (extra, key) in [
        (
            "[supervision]\noverspeed_factor = 1e-300\n",
            "supervision.overspeed_factor",
        ),
        (
            "[supervision]\noverload_tension_n = 1e-300\n",
            "supervision.overload_tension_n",
        ),
    ] {
        let (k, _) = invalid_key(&format!("{b}\n{extra}"));
        assert_eq!(k, key, "{extra}");
    }
    // Cross-key rules (they need the derived stops and tensions).
    for (extra, key, says) in [
        (
            "[supervision]\noverwind_depth_m = 900.0\nunderwind_depth_m = 100.0\n",
            "supervision",
            "overwind must be at or above the top stop",
        ),
        (
            "[supervision]\noverload_tension_n = 100000.0\n",
            "supervision.overload_tension_n",
            "would trip a healthy hoist at rest",
        ),
        (
            "[supervision]\nslack_tension_n = 2000000.0\n",
            "supervision.slack_tension_n",
            "would trip a healthy hoist at rest",
        ),
    ] {
        match hoistsim::model::parse_config(&format!("{b}\n{extra}")) {
            Err(ConfigError::Invalid { key: k, rule, .. }) => {
                assert_eq!(k, key, "{extra}");
                assert!(rule.contains(says), "{rule}");
            }
            r => panic!("{extra}: expected a refusal, got {r:?}"),
        }
    }
}

#[test]
fn a_scenario_whose_trip_would_run_for_a_day_is_refused_at_load() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("slow.toml");
    std::fs::write(
        &f,
        format!(
            "name = \"slow\"\nconfig = {:?}\n[controller]\nmax_speed_m_s = 0.01\n",
            repo("config/rehearsal-shaft.toml").display().to_string()
        ),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
        .arg("scenario")
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("max_speed_m_s = 0.01") && err.contains("3600 s"),
        "{err}"
    );
}

#[test]
fn a_shaft_whose_step_cannot_fit_the_tick_is_refused_in_real_time_and_warned_in_batch() {
    let dir = tempfile::tempdir().unwrap();
    // The damping sets the sub-step only with the explicit lumped integrator.
    let explicit = "segments = 100\nintegrator = \"explicit\"";
    for (from, to, also) in [
        // EA = 1e11 at n = 1000: about 300 sub-steps of 2000 nodes, whatever the damping.
        (
            "axial_stiffness_n = 1.5246e8",
            "axial_stiffness_n = 1e11",
            ("segments = 100", "segments = 1000"),
        ),
        (
            "damping_time_s = 0.001",
            "damping_time_s = 1.0",
            ("segments = 100", explicit),
        ),
    ] {
        let b = std::fs::read_to_string(repo("config/paper-case2-damped.toml")).unwrap();
        assert!(b.contains(from) && b.contains(also.0), "{from}");
        let f = dir.path().join("stiff.toml");
        let text = b.replace(from, to);
        let text = if also.0.is_empty() {
            text
        } else {
            text.replace(also.0, also.1)
        };
        std::fs::write(&f, text).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
            .arg("run")
            .arg(&f)
            .args(["--bus", "null", "--duration-s", "1", "--no-inject"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{to}: {err}");
        let key = to.split(" =").next().unwrap();
        assert!(
            err.contains("sub-steps per tick") && err.contains(key),
            "{err}"
        );
        let check = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
            .arg("check")
            .arg(&f)
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&check.stdout);
        assert!(said.contains("rope sub-steps per tick"), "{said}");
    }
    // The default lumped integrator (imex) takes the same eta = 1 s in its stride.
    let b = std::fs::read_to_string(repo("config/paper-case2-damped.toml")).unwrap();
    let f = dir.path().join("damped.toml");
    std::fs::write(
        &f,
        b.replace("damping_time_s = 0.001", "damping_time_s = 1.0"),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
        .arg("run")
        .arg(&f)
        .args(["--bus", "null", "--duration-s", "1", "--no-inject"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("sub-steps per tick"), "{err}");
}

/// A head-rope set that cannot be: 0 or more than 8 ropes per side, a per-rope table that
/// does not match the count, a set under a model with one equivalent rope, a groove offset
/// without a lining to cut it in or beyond it, a rope so long it would hang slack at rest,
/// more than 4 tail ropes, a rope-imbalance limit without a set or outside (0, 1]. Each is refused at load with the key, the value and the rule.
#[test]
fn a_rope_set_that_cannot_be_is_refused_with_the_key_value_and_the_rule() {
    let b = base();
    let ea = "axial_stiffness_n = 1.5246e8";
    assert!(b.contains(ea) && b.contains("rope = \"lumped\""));
    let set = |extra: &str| b.replace(ea, &format!("{ea}\n{extra}"));
    let two = "ropes_per_side = 2";
    let groove = |dr: &str| {
        format!(
            "{}\n[[hoist_rope.rope]]\ngroove_radius_offset_m = {dr}\n[[hoist_rope.rope]]\n",
            set(two)
        )
    };
    let cases: Vec<(String, &str, &str, &str)> = vec![
        (
            set("ropes_per_side = 0"),
            "hoist_rope.ropes_per_side",
            "0",
            "[1, 8]",
        ),
        (
            set("ropes_per_side = 9"),
            "hoist_rope.ropes_per_side",
            "9",
            "[1, 8]",
        ),
        (
            format!(
                "{}\n[[hoist_rope.rope]]\nlength_offset_m = 0.001\n",
                set(two)
            ),
            "hoist_rope.rope",
            "1 entries",
            "one entry per rope",
        ),
        (
            set(two).replace("rope = \"lumped\"", "rope = \"galerkin-sc\""),
            "hoist_rope.ropes_per_side",
            "2",
            "lumped chain only",
        ),
        (
            groove("0.0005"),
            "hoist_rope.rope.groove_radius_offset_m",
            "5e-4",
            "needs drum.lining_thickness_m",
        ),
        (
            groove("0.05").replace(
                "wrap_angle_rad",
                "lining_thickness_m = 0.03\nwrap_angle_rad",
            ),
            "hoist_rope.rope.groove_radius_offset_m",
            "0.05",
            "within the tread lining",
        ),
        (
            format!(
                "{}\n[[hoist_rope.rope]]\n[[hoist_rope.rope]]\nlength_offset_m = 1.0\n",
                set(two)
            ),
            "hoist_rope.rope.length_offset_m",
            "1",
            "would hang slack at rest in branch 2",
        ),
        (
            b.replace("[tail_rope]", "[tail_rope]\nropes = 5"),
            "tail_rope.ropes",
            "5",
            "[0, 4]",
        ),
        (
            format!("{b}\n[supervision]\nrope_imbalance_fraction = 0.1\n"),
            "supervision.rope_imbalance_fraction",
            "0.1",
            "needs a head-rope set",
        ),
        (
            format!(
                "{}\n[supervision]\nrope_imbalance_fraction = 0.0\n",
                set(two)
            ),
            "supervision.rope_imbalance_fraction",
            "0",
            "(0, 1]",
        ),
        (
            format!(
                "{}\n[supervision]\nrope_imbalance_fraction = 1.5\n",
                set(two)
            ),
            "supervision.rope_imbalance_fraction",
            "1.5",
            "(0, 1]",
        ),
    ];
    for (text, key, value, says) in cases {
        match hoistsim::model::parse_config(&text) {
            Err(ConfigError::Invalid {
                key: k,
                value: v,
                rule,
            }) => {
                assert_eq!((k, v.as_str()), (key, value), "{rule}");
                assert!(rule.contains(says), "{key}: {rule}");
            }
            r => panic!("{key} = {value}: expected a refusal, got {r:?}"),
        }
    }
    // The same set made possible loads: a lining for the groove, offsets the ropes take up.
    let ok = groove("0.0005").replace(
        "wrap_angle_rad",
        "lining_thickness_m = 0.03\nwrap_angle_rad",
    );
    let cfg = hoistsim::model::parse_config(&ok).expect("a set that can be");
    assert_eq!(cfg.hoist_rope.ropes_per_side, 2);
}
