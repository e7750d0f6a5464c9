//! The scenario library passes, scenario runs are deterministic and replayable, and an
//! emergency stop at full speed matches a rigid-body hand calculation.

use crate::common;

use common::repo;
use hoistsim::app::scenario::load;
use hoistsim::plant::hoist::supervision::Function;
use hoistsim::scenario::runner;
use hoistsim::scenario::Scenario;

fn run_file(name: &str) -> hoistsim::scenario::report::ScenarioReport {
    let (s, cfg, _) = load(&repo(&format!("config/scenarios/{name}")), None).expect("loads");
    runner::run(&s, &cfg, None, false).expect("runs").0
}

#[test]
fn every_scenario_of_the_library_passes() {
    let dir = repo("config/scenarios");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    for required in [
        "normal-trip.toml",
        "normal-trip-down.toml",
        "estop-full-speed-up.toml",
        "estop-full-speed-down.toml",
        "overwind-at-top.toml",
        "slack-rope-fast-start.toml",
        "slip-under-overload.toml",
        "encoder-failure.toml",
        "controller-silence.toml",
        "feedback-gap.toml",
        "quebec-load-monitoring.toml",
        "broken-strand.toml",
        "stretched-rope.toml",
        "strand-break-imbalance.toml",
        "tread-wear.toml",
    ] {
        assert!(
            names.iter().any(|n| n == required),
            "{required} is in the library"
        );
    }
    for n in &names {
        let r = run_file(n);
        assert!(r.passed, "{n}:\n{}", r.text());
        assert!(!r.expects.is_empty(), "{n} has expectations");
    }
}

#[test]
fn a_normal_trip_trips_nothing_in_either_direction() {
    for n in ["normal-trip.toml", "normal-trip-down.toml"] {
        let r = run_file(n);
        assert!(r.trips.is_empty(), "{n}: {:?}", r.trips);
        assert!(r.max_slip_m < 1e-9, "{n}: the rope grips on a normal trip");
    }
}

#[test]
fn each_supervision_function_trips_in_its_rehearsal() {
    let cases = [
        ("overwind-at-top.toml", Function::Overwind),
        ("overwind-at-top.toml", Function::Underwind),
        ("overwind-at-top.toml", Function::Overspeed),
        ("slack-rope-fast-start.toml", Function::SlackRope),
        ("slip-under-overload.toml", Function::RopeSlip),
        ("slip-under-overload.toml", Function::Overload),
        ("estop-full-speed-down.toml", Function::BrakeDecelLow),
        ("stretched-rope.toml", Function::RopeImbalance),
        ("strand-break-imbalance.toml", Function::RopeImbalance),
        ("tread-wear.toml", Function::RopeImbalance),
        ("tread-wear.toml", Function::Overload),
    ];
    for (file, f) in cases {
        let r = run_file(file);
        assert!(
            r.trips.iter().any(|t| t.function == f.name()),
            "{file}: {} did not trip:\n{}",
            f.name(),
            r.text()
        );
    }
}

fn scenario(text: &str) -> (Scenario, hoistsim::config::Config) {
    let s = Scenario::from_toml_str(text, &repo("config/scenarios")).expect("scenario parses");
    let base = std::fs::read_to_string(s.config.as_ref().unwrap()).unwrap();
    let cfg = s.shaft_config(&base).expect("config");
    (s, cfg)
}

#[test]
fn brake_deceleration_too_high_trips_with_a_tight_limit() {
    let (s, cfg) = scenario(
        r#"
        config = "../rehearsal-shaft.toml"
        [plant.supervision]
        brake_decel_max_m_s2 = 2.0
        brake_decel_min_m_s2 = 0.5
        [[event]]
        name = "estop"
        kind = "emergency-stop"
        at_depth_m = 480.0
        [[expect]]
        kind = "trip"
        function = "brake-decel-high"
        after = "estop"
        within_s = 2.0
        "#,
    );
    let (r, _) = runner::run(&s, &cfg, None, false).unwrap();
    assert!(r.passed, "{}", r.text());
    assert!(r.last_brake_stop_decel_m_s2 > 2.0);
}

/// Rigid-body stop of the whole hoist (all masses reduced to the rope radius) with the
/// drive torque decaying with the drive's time constant and the brake's dead time and linear
/// rise: the textbook calculation a commissioning engineer does by hand.
fn hand_stop(
    m_eq_kg: f64,
    unbalance_n: f64,
    brake_n: f64,
    v0: f64,
    tau: f64,
    delay: f64,
    rise: f64,
) -> (f64, f64) {
    let h = 1e-5;
    let (mut t, mut v, mut s) = (0.0f64, v0, 0.0f64);
    while v > 0.0 {
        let drive = unbalance_n * (-t / tau).exp(); // the holding torque decays
        let b = brake_n * ((t - delay) / rise).clamp(0.0, 1.0);
        let a = (unbalance_n - drive + b) / m_eq_kg;
        v -= a * h;
        s += v.max(0.0) * h;
        t += h;
    }
    (s, t)
}

#[test]
fn emergency_stop_at_full_speed_matches_the_hand_calculation() {
    // A brake that stops the loaded cabin rising without slipping the rope (0.6 MN m, 0.4 s
    // rise), so that the rigid-body calculation applies.
    let (s, cfg) = scenario(
        r#"
        config = "../rehearsal-shaft.toml"
        [plant.hil]
        brake_torque_nm = 600000.0
        [plant.actuators]
        brake_rise_time_s = 0.4
        [[event]]
        name = "estop"
        kind = "emergency-stop"
        at_depth_m = 480.0
        [[expect]]
        kind = "stop-distance"
        after = "estop"
        below_m = 20.0
        "#,
    );
    let (r, lp) = runner::run(&s, &cfg, None, false).unwrap();
    let p = &lp.model().params;
    assert!(
        r.max_slip_m < 1e-3,
        "precondition: no slip ({} m)",
        r.max_slip_m
    );
    let g = p.g_m_s2;
    let rr = p.radius_m;
    let l1 = 480.0 - p.static_elongation_m(0, 480.0);
    let l2 = p.depth_m - l1;
    let end1 = p.end_mass_kg(0, l1) + p.rho_c_kg_m * l1;
    let end2 = p.end_mass_kg(1, l2) + p.rho_c_kg_m * l2;
    let m_eq = end1 + end2 + p.wheel_and_rope_inertia_kg_m2() / (rr * rr);
    let unbalance = g * (end1 - end2);
    let brake = cfg.hil.brake_torque_nm / rr;
    let v0 = cfg.trip.max_speed_m_s;
    let (s_hand, t_hand) = hand_stop(
        m_eq,
        unbalance,
        brake,
        v0,
        cfg.actuators.drive_time_constant_s,
        cfg.actuators.brake_apply_delay_s,
        cfg.actuators.brake_rise_time_s,
    );
    // Quasi-static wheel tension of branch 2 (cabin 2 descending, decelerated upwards).
    let a_full = (unbalance + brake) / m_eq;
    let t2_static = g * end2;
    let t2_braking = end2 * (g + a_full);
    let fired = lp.hooks().runs[0].fired_s.expect("the e-stop fired");
    // Stopping distance: cabin 1's largest travel after the e-stop (it then rests on, and
    // bounces back a little on, its rope).
    let d_stop = lp.hooks().states[0].value;
    println!(
        "e-stop at {v0} m/s, cabin 1 at 480 m rising: hand {s_hand:.2} m in {t_hand:.2} s (a = {a_full:.2} m/s^2), simulated {d_stop:.2} m; \
         wheel tension branch 2: static {:.1} kN, braking {:.1} kN, simulated peak {:.1} kN; fired at {fired:.3} s",
        t2_static / 1e3,
        t2_braking / 1e3,
        r.peak_tension_n / 1e3
    );
    // The elastic rope lets the cabin run on while its rope contracts (about M a l / EA =
    // 0.9 m here, part of it recovered): allow 5 %.
    assert!(
        (d_stop - s_hand).abs() < 0.05 * s_hand,
        "stopping distance {d_stop:.2} m vs hand {s_hand:.2} m"
    );
    // Peak tension: at least the quasi-static braking tension, at most twice its increment
    // over the static tension (a suddenly applied load), with 10 % margin.
    let inc = t2_braking - t2_static;
    assert!(
        r.peak_tension_n > t2_static + 0.9 * inc,
        "peak {:.1} kN below the braking tension {:.1} kN",
        r.peak_tension_n / 1e3,
        t2_braking / 1e3
    );
    assert!(
        r.peak_tension_n < t2_static + 2.2 * inc,
        "peak {:.1} kN above the step-load bound",
        r.peak_tension_n / 1e3
    );
    // The supervision's own measurement of the deceleration agrees with the hand value.
    let dec = r.last_brake_stop_decel_m_s2;
    assert!(
        (dec - a_full).abs() < 0.2 * a_full,
        "measured {dec} vs {a_full} m/s^2"
    );
}

#[test]
fn scenario_runs_are_deterministic_and_replay_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    let (s, cfg) = scenario(
        r#"
        config = "../rehearsal-shaft.toml"
        duration_s = 20.0
        [[event]]
        name = "heavier"
        kind = "payload"
        cabin = 1
        mass_kg = 3000.0
        at_s = 5.0
        duration_s = 4.0
        [[event]]
        name = "stiff"
        kind = "rope-stiffness"
        factor = 1.2
        at_s = 6.0
        [[event]]
        name = "drift"
        kind = "encoder-drift"
        counts_per_s = 50.0
        at_s = 7.0
        [[event]]
        name = "offset"
        kind = "load-cell-offset"
        branch = 1
        end = "cabin"
        offset_n = 5000.0
        at_s = 8.0
        "#,
    );
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let (ra, _) = runner::run(&s, &cfg, Some(&a), false).unwrap();
    let (rb, _) = runner::run(&s, &cfg, Some(&b), false).unwrap();
    let ta = std::fs::read(a.join("trace.csv")).unwrap();
    let tb = std::fs::read(b.join("trace.csv")).unwrap();
    assert!(ta.len() > 10_000);
    assert_eq!(ta, tb, "same scenario, same trace, byte for byte");
    assert_eq!(ra.text(), rb.text());
    let faults = std::fs::read_to_string(a.join("faults.csv")).unwrap();
    assert_eq!(
        faults.lines().count(),
        1 + 5,
        "four starts and one end:\n{faults}"
    );
    let out = hoistsim::app::replay::replay(&a, None).unwrap();
    assert!(
        out.identical,
        "replay with the recorded faults differs at line {:?}",
        out.first_difference
    );
}

#[test]
fn scenario_files_are_refused_with_the_row_and_the_key() {
    let bad = [
        (
            r#"[[event]]
kind = "payload"
at_s = 1.0
mass_kg = 1.0"#,
            "needs `cabin`",
        ),
        (
            r#"[[event]]
kind = "levitate"
at_s = 1.0"#,
            "unknown kind",
        ),
        (
            r#"[[event]]
kind = "bus-off"
"#,
            "exactly one trigger",
        ),
        (
            r#"[[event]]
kind = "bus-off"
when = "cabin9_depth_m > 3""#,
            "unknown signal",
        ),
        (
            r#"[[expect]]
kind = "trip"
function = "overwind"
after = "nothing""#,
            "names no event",
        ),
        (
            r#"[[expect]]
kind = "stop-distance"
below_m = 3.0"#,
            "needs `after`",
        ),
        (r#"colour = "red""#, "unknown field"),
        (
            r#"[[event]]
kind = "emergency-stop"
at_s = 1.0
duration_s = 2.0"#,
            "latches",
        ),
        (
            r#"[[event]]
kind = "rope-stiffness"
factor = 0.5
rope = 0
at_s = 1.0"#,
            "`rope` = 0 must be 1 to 8",
        ),
        (
            r#"[[event]]
kind = "rope-damping"
factor = 0.5
rope = 1
at_s = 1.0"#,
            "`rope` does not apply",
        ),
        (
            r#"[[expect]]
kind = "max"
signal = "cabin1_depth_m"
below = 3.0
within_s = 2.0"#,
            "`within_s` does not apply to kind \"max\"",
        ),
    ];
    for (text, want) in bad {
        let e = Scenario::from_toml_str(text, std::path::Path::new(".")).unwrap_err();
        assert!(e.to_string().contains(want), "{text}\n -> {e}");
    }
}

#[test]
fn a_payload_that_would_empty_a_cabin_is_refused_against_the_shaft() {
    let (s, cfg) = scenario(
        r#"
        config = "../rehearsal-shaft.toml"
        [[event]]
        name = "unload"
        kind = "payload"
        cabin = 2
        mass_kg = -40000.0
        at_s = 1.0
        "#,
    );
    let Err(e) = runner::run(&s, &cfg, None, false) else {
        panic!("a payload emptying cabin 2 was accepted")
    };
    let e = e.to_string();
    assert!(
        e.contains("event \"unload\"") && e.contains("would leave cabin 2"),
        "{e}"
    );
}

/// One rope of a set losing strands mid-run (`kind = "rope-stiffness"`, `rope = 2`): refused
/// against a one-rope shaft (the rope does not exist there); on a four-rope set it softens
/// that rope alone and the set's sum follows, so the rope sheds load to the others (the same
/// run without the fault, 1 s in: rope 2's tension at the conveyance falls, rope 1's rises);
/// the recording's row round-trips with the rope, and an old row reads as every rope.
#[test]
fn one_rope_of_a_set_losing_strands_softens_that_rope_alone() {
    use hoistsim::plant::hoist::faults::PlantFaultEvent;
    let event = r#"
        [[event]]
        name = "strands"
        kind = "rope-stiffness"
        rope = 2
        factor = 0.6
        at_s = 0.2
        "#;
    let (s, cfg) = scenario(&format!("config = \"../rehearsal-shaft.toml\"\n{event}"));
    let Err(e) = runner::run(&s, &cfg, None, false) else {
        panic!("rope 2 of a one-rope shaft was accepted")
    };
    assert!(
        e.to_string()
            .contains("names a rope the shaft does not have"),
        "{e}"
    );
    let set = r#"
        config = "../rehearsal-shaft.toml"
        duration_s = 1.0
        [plant.hoist_rope]
        ropes_per_side = 4
        mass_per_length_kg_m = 1.965
        axial_stiffness_n = 3.8115e7
        breaking_strength_n = 225000.0
        "#;
    let (s0, cfg0) = scenario(set);
    let (_, before) = runner::run(&s0, &cfg0, None, false).expect("runs");
    let (s, cfg) = scenario(&format!("{set}\n{event}"));
    let (_, after) = runner::run(&s, &cfg, None, false).expect("runs");
    let ea = |lp: &hoistsim::rt::HilLoop<_, _>, i: usize| lp.hoist_state().live.ropes[i].ea_n;
    assert_eq!(ea(&after, 1), 0.6 * ea(&before, 1), "rope 2 softened");
    for i in [0, 2, 3] {
        assert_eq!(ea(&after, i), ea(&before, i), "rope {} untouched", i + 1);
    }
    assert_eq!(
        after.hoist_state().live.ea_n,
        ea(&after, 0) * 3.0 + ea(&after, 1),
        "the set's sum follows"
    );
    let t = |lp: &hoistsim::rt::HilLoop<_, _>, i: usize| lp.outputs().rope_tension_n[0][i][1];
    assert!(
        t(&after, 1) < 0.9 * t(&before, 1),
        "rope 2 sheds load: {} -> {}",
        t(&before, 1),
        t(&after, 1)
    );
    assert!(
        t(&after, 0) > t(&before, 0),
        "rope 1 takes it: {} -> {}",
        t(&before, 0),
        t(&after, 0)
    );
    // The recording's row: the rope 1-based in the second parameter, 0 for every rope.
    let one = PlantFaultEvent::RopeStiffness {
        factor: 0.6,
        rope: Some(1),
    };
    let row = one.csv_row(500, true);
    assert_eq!(row, "500,1,rope-stiffness,0.6,2.0,0.0");
    assert_eq!(PlantFaultEvent::parse_csv_row(&row), Some((500, true, one)));
    let all = PlantFaultEvent::parse_csv_row("7,0,rope-stiffness,0.5,0.0,0.0");
    assert_eq!(
        all,
        Some((
            7,
            false,
            PlantFaultEvent::RopeStiffness {
                factor: 0.5,
                rope: None
            }
        ))
    );
    assert_eq!(
        PlantFaultEvent::parse_csv_row("7,0,rope-stiffness,0.5,9.0,0.0"),
        None
    );
}

/// A rope of a set past its own capstan limit while the set grips: the rehearsal shaft on four
/// ropes, rope 4 5 cm longer, at rest. On the 30 m branch 2 it carries about 74 kN at the
/// wheel against about 180 kN in branch 1: a ratio of about 2.4 across the wheel, past
/// `e^(0.25 pi)` = 2.19, while the set's ratio is 1.36. That rope would slip in its groove;
/// the model keeps it gripping, so the loop logs a `rope-capstan` event (rope 4, its ratio,
/// the limit), the report counts it and the verdict says so. With a 2 cm offset nothing is
/// logged.
#[test]
fn a_rope_past_its_own_capstan_limit_is_logged_counted_and_in_the_verdict() {
    let set = |offset: f64| {
        format!(
            r#"
        config = "../rehearsal-shaft.toml"
        duration_s = 2.0
        [plant.hoist_rope]
        ropes_per_side = 4
        mass_per_length_kg_m = 1.965
        axial_stiffness_n = 3.8115e7
        breaking_strength_n = 225000.0
        [[plant.hoist_rope.rope]]
        [[plant.hoist_rope.rope]]
        [[plant.hoist_rope.rope]]
        [[plant.hoist_rope.rope]]
        length_offset_m = {offset}
        "#
        )
    };
    for (offset, logged) in [(0.05, true), (0.02, false)] {
        let (s, cfg) = scenario(&set(offset));
        let (r, lp) = runner::run(&s, &cfg, None, false).expect("runs");
        let events: Vec<_> = lp
            .log()
            .iter()
            .filter_map(|e| match e.kind {
                hoistsim::rt::log::LoopEventKind::RopeCapstan { rope, ratio, limit } => {
                    Some((rope, ratio, limit))
                }
                _ => None,
            })
            .collect();
        assert_eq!(!events.is_empty(), logged, "offset {offset}: {events:?}");
        assert_eq!(
            r.counters
                .get("rope_capstan_episodes")
                .copied()
                .unwrap_or(0)
                > 0,
            logged,
            "{:?}",
            r.counters
        );
        if logged {
            let (rope, ratio, limit) = events[0];
            assert_eq!(rope, 4);
            assert!((limit - (0.25 * std::f64::consts::PI).exp()).abs() < 1e-9);
            assert!((2.2..2.7).contains(&ratio), "{ratio}");
            assert!(!lp.outputs().hoist.slipping, "the set grips");
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("capstan.toml");
    std::fs::write(
        &f,
        set(0.05).replace(
            "../rehearsal-shaft.toml",
            &repo("config/rehearsal-shaft.toml").display().to_string(),
        ) + "\n[[expect]]\nkind = \"no-trip\"\nfunction = \"any\"\n",
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
        .arg("scenario")
        .arg(&f)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("passed its own capstan limit") && text.contains("rope 4"),
        "{text}"
    );
}
