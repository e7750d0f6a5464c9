//! End to end: the plant and the reference controller as separate processes over socketcand,
//! in lockstep (results do not depend on machine load).

use crate::common;

use common::repo;
use std::path::Path;
use std::process::{Child, Command, Stdio};

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_hoistsim")
}

/// Start the plant on a free port; returns the child and the port.
fn plant(config: &str, record: &Path, safe_stop_s: f64) -> (Child, u16) {
    common::spawn_announcing_port(
        common::socketcand_plant(&repo(config))
            .args(["--lockstep", "--record"])
            .arg(record)
            .args(["--exit-on-safe-stop-s", &safe_stop_s.to_string()])
            .stderr(Stdio::null()),
    )
}

fn controller(config: &str, port: u16, extra: &[&str]) -> std::process::ExitStatus {
    Command::new(exe())
        .arg("controller")
        .arg(repo(config))
        .args([
            "--bus",
            &format!("socketcand:127.0.0.1:{port}"),
            "--lockstep",
        ])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap()
}

fn columns(dir: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    hoistsim::record::trace::read_columns(&dir.join("trace.csv"), names).unwrap()
}

#[test]
fn lockstep_trip_between_two_processes_stops_at_the_target_and_replays_bit_identically() {
    let _one = crate::one_at_a_time();
    let (stdout, dir) = common::lockstep_trip("the lockstep trip", || {
        let dir = tempfile::tempdir().unwrap();
        let (p, port) = plant(
            "config/paper-case2-damped.toml",
            &dir.path().join("rec"),
            1.0,
        );
        assert!(controller("config/paper-case2-damped.toml", port, &[]).success());
        let out = p.wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        (out.status, stdout, dir)
    });
    let rec = dir.path().join("rec");
    assert!(stdout.contains("after parking the hoist"), "{stdout}");
    let c = columns(&rec, &["cabin1_depth_m", "drum_stuck", "slack_events"]);
    let n = c[0].len();
    let cfg = hoistsim::config::Config::load(&repo("config/paper-case2-damped.toml")).unwrap();
    let p = hoistsim::model::params(&cfg);
    let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
    assert!(
        (c[0][n - 1] - target).abs() < 0.05,
        "cabin 1 stopped at {} m, target {target} m",
        c[0][n - 1]
    );
    assert_eq!(c[1][n - 1], 1.0, "brake holds");
    assert_eq!(c[2][n - 1], 0.0, "no slack rope");
    // The batch simulator (replay) fed the applied command sequence gives the same trace.
    let r = Command::new(exe())
        .arg("replay")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stdout).contains("identical"));
}

#[test]
fn controller_silence_trips_the_watchdog_and_the_safety_brake_stops_the_cabin_without_slack() {
    let _one = crate::one_at_a_time();
    // A watchdog trip at full speed is a failed run: exit code 1 and the reason (the stop
    // after it runs in real time: a host stall there makes the run INCONCLUSIVE, retried).
    let (table, dir) = common::lockstep_run("the controller's silence", 1, || {
        let dir = tempfile::tempdir().unwrap();
        let (p, port) = plant(
            "config/paper-case2-damped.toml",
            &dir.path().join("rec"),
            3.0,
        );
        // Full speed (cruise) at 40 s, then the controller dies without a word.
        let st = controller(
            "config/paper-case2-damped.toml",
            port,
            &["--die-after-commands", "40000"],
        );
        assert_eq!(st.code(), Some(3));
        let out = p.wait_with_output().unwrap();
        let table = String::from_utf8_lossy(&out.stdout).into_owned();
        (out.status, table, dir)
    });
    let rec = dir.path().join("rec");
    assert!(
        table
            .lines()
            .any(|l| l.contains("- SafeState at t = 40.") && l.contains("watchdog")),
        "{table}"
    );
    assert!(
        table
            .lines()
            .any(|l| l.trim_start().starts_with("watchdog_trips") && l.trim_end().ends_with(" 1")),
        "{table}"
    );
    let c = columns(
        &rec,
        &[
            "t_s",
            "cabin1_depth_m",
            "cabin1_velocity_m_s",
            "tension1_drum_n",
            "drum_stuck",
            "slack_events",
        ],
    );
    let n = c[0].len();
    let k = c[0].iter().position(|t| *t >= 40.0).unwrap();
    let v0 = -c[2][k];
    assert!(v0 > 9.0, "was at full speed: {v0} m/s");
    assert_eq!(c[4][n - 1], 1.0, "drum held by the safety brake");
    assert_eq!(c[5][n - 1], 0.0, "no slack rope during the stop");
    let peak = c[3][k..].iter().cloned().fold(f64::MIN, f64::max);
    assert!(
        peak < 900e3,
        "peak tension {peak} N stays below the breaking strength"
    );
    // Stopping distance against a rigid-rope hand calculation: brake + static unbalance
    // decelerate all moving mass referred to the rope.
    let cfg = hoistsim::config::Config::load(&repo("config/paper-case2-damped.toml")).unwrap();
    let p = hoistsim::model::params(&cfg);
    let m = p.wheel_and_rope_inertia_kg_m2() / p.radius_m.powi(2)
        + p.cabin_mass_kg[0]
        + p.cabin_mass_kg[1]
        + (p.rho_b_kg_m + p.rho_c_kg_m) * p.depth_m;
    let a = (cfg.hil.brake_torque_nm + p.static_holding_torque_nm(c[1][k] - 3.0)) / p.radius_m / m;
    let hand = v0 * v0 / (2.0 * a);
    let dist = c[1][k] - c[1][k..].iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        (dist / hand - 1.0).abs() < 0.25,
        "stopped in {dist} m, hand calculation {hand} m"
    );
}
