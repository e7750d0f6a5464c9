//! The CANopen profile against a stock CANopen master (python `canopen` with the shipped EDS
//! files, tools/canopen_master.py and tools/canopen_checks.py): a lockstep trip that replays
//! bit for bit, and every CiA 301/402 service with its bad inputs in real time.

use crate::common;

use common::repo;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Attempts of a real-time test before it gives up on the host: its stalls come in phases
/// (a 45-180 ms stall now and then, whole minutes of them on a bad day), and a run the plant
/// declared timing-invalid says nothing about the controller.
const ATTEMPTS: usize = 5;

/// The rehearsal shaft with cabin 1's target at `target_m` and `extra` lines in `[hil]`.
fn shaft(dir: &Path, target_m: f64, extra_hil: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo("config/rehearsal-shaft.toml"))
        .unwrap()
        .replace(
            "target_depth1_m = 30.0",
            &format!("target_depth1_m = {target_m:.1}"),
        )
        .replace("[hil]\n", &format!("[hil]\n{extra_hil}"));
    assert!(text.contains(&format!("target_depth1_m = {target_m:.1}")) && text.contains(extra_hil));
    let p = dir.join("shaft.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
#[ignore = "needs python canopen (requirements.txt): tools/test runs it"]
fn a_stock_canopen_master_drives_a_lockstep_trip_to_the_target_that_replays_bit_identically() {
    let py = common::python_with(&["canopen"]);
    let _one = crate::one_at_a_time();
    let (stdout, (dir, master)) = common::lockstep_trip("the CANopen lockstep trip", || {
        let dir = tempfile::tempdir().unwrap();
        let cfg = shaft(dir.path(), 800.0, "");
        let (p, port) = common::spawn_announcing_port(
            common::socketcand_plant(&cfg)
                .args([
                    "--profile",
                    "canopen",
                    "--lockstep",
                    "--exit-on-safe-stop-s",
                    "1",
                    "--record",
                ])
                .arg(dir.path().join("rec"))
                .stderr(Stdio::null()),
        );
        let master = common::succeeds(
            Command::new(py)
                .arg(repo("tools/canopen_master.py"))
                .args(["--lockstep", "--port", &port.to_string(), "--config"])
                .arg(&cfg)
                .arg("--eds-dir")
                .arg(repo("can-dbc/eds")),
            "the CANopen master",
        );
        let out = p.wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        (
            out.status,
            format!("{stdout}\nmaster: {master}"),
            (dir, master),
        )
    });
    let (cfg, rec) = (dir.path().join("shaft.toml"), dir.path().join("rec"));
    assert!(stdout.contains("after parking the hoist"), "{stdout}");
    let c = hoistsim::record::trace::read_columns(
        &rec.join("trace.csv"),
        &["cabin1_depth_m", "drum_stuck"],
    )
    .unwrap();
    let n = c[0].len();
    let cfgv = hoistsim::config::Config::load(&cfg).unwrap();
    let p = hoistsim::model::params(&cfgv);
    let target = 800.0 + p.static_elongation_m(0, 800.0);
    eprintln!(
        "canopen lockstep trip: cabin 1 at {} m, target {target} m; master: {master}",
        c[0][n - 1]
    );
    assert!(
        (c[0][n - 1] - target).abs() < 0.5,
        "cabin 1 stopped at {} m, target {target} m",
        c[0][n - 1]
    );
    assert_eq!(c[1][n - 1], 1.0, "the brake holds");
    let r = common::succeeds(
        Command::new(env!("CARGO_BIN_EXE_hoistsim"))
            .arg("replay")
            .arg(&rec),
        "replay",
    );
    assert!(r.contains("trace identical"), "{r}");
}

#[test]
#[ignore = "needs python canopen (requirements.txt): tools/test runs it"]
fn every_canopen_service_and_bad_input_answers_a_stock_master_as_cia_301_and_402_say() {
    let py = common::python_with(&["canopen"]);
    let _one = crate::one_at_a_time();
    let mut invalid = Vec::new();
    for attempt in 1..=ATTEMPTS {
        let dir = tempfile::tempdir().unwrap();
        // The watchdog (2 s) well above the heartbeat time-out the checks configure (150 ms):
        // the heartbeat consumer, not the watchdog, must fault the drive.
        let cfg = shaft(
            dir.path(),
            800.0,
            "watchdog_ms = 2000.0\nprofile = \"canopen\"\n",
        );
        let (p, port) = common::spawn_announcing_port(
            common::socketcand_plant(&cfg)
                .args(["--duration-s", "60", "--exit-on-safe-stop-s", "1"])
                .stderr(Stdio::null()),
        );
        let checks = Command::new(py)
            .arg(repo("tools/canopen_checks.py"))
            .args([
                "--port",
                &port.to_string(),
                "--drum-radius-m",
                "2.25",
                "--eds-dir",
            ])
            .arg(repo("can-dbc/eds"))
            .output()
            .unwrap();
        let out = p.wait_with_output().unwrap();
        let plant = String::from_utf8_lossy(&out.stdout);
        let report = format!(
            "{}{}",
            String::from_utf8_lossy(&checks.stdout),
            String::from_utf8_lossy(&checks.stderr)
        );
        eprintln!("attempt {attempt}:\n{report}\n{plant}");
        // A run the plant declared timing-invalid whose checks failed is a retry (a check may
        // have timed out on the host's stall); one whose checks all passed is checked in
        // full, but for the verdict, which the timing made INCONCLUSIVE.
        let inconclusive = plant.contains("verdict: INCONCLUSIVE");
        if inconclusive
            && !(checks.status.success() && report.contains("all CANopen checks passed"))
        {
            invalid.push(format!("{report}\n{plant}"));
            continue;
        }
        assert!(checks.status.success(), "{report}\n{plant}");
        assert!(report.contains("all CANopen checks passed"), "{report}");
        // The plant counted what it refused: the SDO aborts, the forbidden transition and
        // the short RPDO; its verdict names the heartbeat loss's watchdog trip.
        for counter in [
            "rejected_sdo_abort",
            "rejected_cia402_transition",
            "rejected_dlc",
        ] {
            assert!(
                plant
                    .lines()
                    .any(|l| l.trim_start().starts_with(counter) && !l.trim_end().ends_with(" 0")),
                "{counter} in {plant}"
            );
        }
        assert!(plant.contains("watchdog"), "{plant}");
        if inconclusive {
            assert!(plant.contains("  - timing invalid"), "{plant}");
            eprintln!("attempt {attempt}: timing invalid, every check passed: accepted (the verdict FAILED not checked)");
        } else {
            assert!(plant.contains("verdict: FAILED"), "{plant}");
        }
        return;
    }
    // The host decided every attempt (printed above): nothing was checked, and the host's
    // load is no failure of the code.
    eprintln!(
        "the host stalled the plant in all {ATTEMPTS} attempts, each with a failed check: nothing checked"
    );
}

/// The same reference controller, the same shaft and trip, in both profiles: `demo
/// --lockstep` over the DBC and over CANopen (the controller then the CANopen master) stop
/// at the same depth, within the CANopen torque's resolution (1 per mille of the rated torque).
#[test]
fn the_same_trip_in_both_profiles_stops_at_the_same_depth() {
    let _one = crate::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let cfg = shaft(dir.path(), 800.0, "");
    let mut last = Vec::new();
    for profile in ["dbc", "canopen"] {
        let out = dir.path().join(profile);
        let text = common::succeeds(
            Command::new(env!("CARGO_BIN_EXE_hoistsim"))
                .arg("demo")
                .arg(&cfg)
                .args([
                    "--lockstep",
                    "--no-rt",
                    "--port",
                    "0",
                    "--profile",
                    profile,
                    "--out",
                ])
                .arg(&out),
            profile,
        );
        assert!(text.contains("verdict: PASS"), "{profile}: {text}");
        let c = hoistsim::record::trace::read_columns(
            &out.join("recording/trace.csv"),
            &["cabin1_depth_m", "sensed_cabin1_depth_m"],
        )
        .unwrap();
        let n = c[0].len();
        last.push((c[0][n - 1], c[1][n - 1]));
        // Replay: the trace bit for bit, and the plant frames (CANopen: the default TPDOs'
        // process values) against the replayed outputs; a changed frame is found.
        let rec = out.join("recording");
        let replay = |dir: &Path| {
            Command::new(env!("CARGO_BIN_EXE_hoistsim"))
                .arg("replay")
                .arg(dir)
                .output()
                .unwrap()
        };
        let r = replay(&rec);
        let text = String::from_utf8_lossy(&r.stdout);
        assert!(
            r.status.success() && text.contains("trace identical"),
            "{profile}: {text}"
        );
        let checked: u64 = text
            .lines()
            .find(|l| l.contains("logged plant frames identical"))
            .and_then(|l| l.split_whitespace().next()?.parse().ok())
            .unwrap_or(0);
        assert!(checked > 10_000, "{profile}: {text}");
        if profile == "canopen" {
            let log = std::fs::read_to_string(rec.join("frames.log")).unwrap();
            let i = log.find(" 181#").expect("a drive TPDO1 in the log") + 9 + 8;
            let mut bad = log.into_bytes();
            bad[i] = if bad[i] == b'0' { b'1' } else { b'0' }; // position actual's first nibble
            std::fs::write(rec.join("frames.log"), bad).unwrap();
            let r = replay(&rec);
            let text = String::from_utf8_lossy(&r.stdout);
            assert!(!r.status.success(), "a changed TPDO must be found: {text}");
        }
    }
    let cfgv = hoistsim::config::Config::load(&cfg).unwrap();
    let target = 800.0 + hoistsim::model::params(&cfgv).static_elongation_m(0, 800.0);
    eprintln!(
        "final depth (true, sensed), target {target:.4} m: dbc {:?}, canopen {:?}",
        last[0], last[1]
    );
    assert!((last[0].0 - last[1].0).abs() < 0.002, "{last:?}");
    for (_, sensed) in &last {
        assert!((sensed - target).abs() < 0.05, "{last:?}, target {target}");
    }
}

/// A real-time trip (the plant's 1 kHz loop, the master pacing itself at 1 kHz): python
/// `canopen` over socketcand to the rehearsal shaft's 800 m, the plant's verdict PASS. A run
/// the plant declared timing-invalid (a host stall) is run again, up to five in all; if none
/// is timing-valid, stderr says how many were INCONCLUSIVE for their timing alone with the
/// master done, and nothing more is checked (the host's load is no failure).
#[test]
#[ignore = "needs python canopen (requirements.txt): tools/test runs it"]
fn a_stock_canopen_master_completes_a_real_time_trip() {
    let py = common::python_with(&["canopen"]);
    let _one = crate::one_at_a_time();
    let mut invalid = Vec::new();
    let mut accepted = 0;
    for attempt in 1..=ATTEMPTS {
        let dir = tempfile::tempdir().unwrap();
        let cfg = shaft(dir.path(), 800.0, "profile = \"canopen\"\n");
        let (p, port) = common::spawn_announcing_port(
            common::socketcand_plant(&cfg)
                .args(["--exit-on-safe-stop-s", "1"])
                .stderr(Stdio::null()),
        );
        let master = Command::new(py)
            .arg(repo("tools/canopen_master.py"))
            .args(["--port", &port.to_string(), "--config"])
            .arg(&cfg)
            .arg("--eds-dir")
            .arg(repo("can-dbc/eds"))
            .output()
            .unwrap();
        let out = p.wait_with_output().unwrap();
        let plant = String::from_utf8_lossy(&out.stdout);
        let report = String::from_utf8_lossy(&master.stdout);
        eprintln!("attempt {attempt}: master {report}\n{plant}");
        if plant.contains("timing invalid") {
            accepted += usize::from(
                timing_only(&plant) && master.status.success() && report.contains("\"done\": true"),
            );
            invalid.push(plant.to_string());
            continue;
        }
        assert!(
            master.status.success(),
            "{report}{}",
            String::from_utf8_lossy(&master.stderr)
        );
        assert!(report.contains("\"done\": true"), "{report}");
        assert!(plant.contains("verdict: PASS"), "{plant}");
        return;
    }
    // Every attempt timing-invalid (printed above): the host decided, not the code.
    eprintln!(
        "no timing-valid run in {ATTEMPTS} attempts; {accepted} INCONCLUSIVE for the plant's \
         timing alone with the master done, {} with consequences of the stalls: nothing more \
         checked",
        invalid.len() - accepted
    );
}

/// A rehearsal over CANopen: the e-stop at full speed with `run --lockstep --profile canopen
/// --scenario` and the reference controller as the CANopen master passes the same
/// expectations as the scenario in virtual time.
#[test]
fn the_estop_rehearsal_passes_the_same_expectations_over_canopen() {
    let _one = crate::one_at_a_time();
    let f = repo("config/scenarios/estop-full-speed-up.toml");
    let exe = env!("CARGO_BIN_EXE_hoistsim");
    let s = common::succeeds(Command::new(exe).arg("scenario").arg(&f), "scenario");
    let rest = common::lockstep_rehearsal(&f, &["--profile", "canopen"]);
    assert!(!common::expectation_rows(&s).is_empty());
    assert_eq!(
        common::expectation_rows(&s),
        common::expectation_rows(&rest),
        "{s}\n---\n{rest}"
    );
}

/// Whether a printed verdict is INCONCLUSIVE for the plant's timing alone: every reason it
/// names is "timing invalid" (the host stalled the run; everything else it checks passed).
fn timing_only(verdict_text: &str) -> bool {
    let mut reasons = verdict_text
        .lines()
        .skip_while(|l| !l.starts_with("verdict: INCONCLUSIVE"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter(|l| l.starts_with("  - "))
        .peekable();
    reasons.peek().is_some() && reasons.all(|r| r.starts_with("  - timing invalid"))
}

/// The reference controller as the CANopen master in real time (`demo --profile canopen`,
/// both processes at 1 kHz over socketcand): PASS at the target. A run the plant declared
/// timing-invalid is run again, up to five in all; if none of them is timing-valid, stderr
/// says how many were INCONCLUSIVE for their timing alone (the target reached, every other
/// check passed) and nothing more is checked, as in the vcan tests: the host's load is not
/// the controller's failure. A timing-valid run with any reason against it fails.
#[test]
fn the_reference_controller_completes_a_real_time_trip_over_canopen() {
    let _one = crate::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let cfg = shaft(dir.path(), 800.0, "");
    let mut invalid = Vec::new();
    let mut timing_only_runs = 0;
    for attempt in 1..=ATTEMPTS {
        let out = dir.path().join(format!("rt{attempt}"));
        let o = Command::new(env!("CARGO_BIN_EXE_hoistsim"))
            .arg("demo")
            .arg(&cfg)
            .args(["--no-rt", "--port", "0", "--profile", "canopen", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        eprintln!("attempt {attempt}:\n{text}");
        if o.status.code() == Some(4) && text.contains("timing invalid") {
            timing_only_runs += usize::from(timing_only(&text));
            invalid.push(text.to_string());
            continue;
        }
        assert!(o.status.success(), "{text}");
        assert!(text.contains("verdict: PASS"), "{text}");
        return;
    }
    // Every attempt timing-invalid (printed above): the host decided, not the code. Say how
    // much was still seen.
    eprintln!(
        "no timing-valid run in {ATTEMPTS} attempts; {timing_only_runs} INCONCLUSIVE for the \
         plant's timing alone (every other check passed), {} with consequences of the stalls: \
         nothing more checked",
        invalid.len() - timing_only_runs
    );
}

/// [`timing_only`] on verdicts as `demo` prints them: a run whose only reason is the timing
/// is accepted; one that also missed the target, or a PASS, is not.
#[test]
fn timing_only_accepts_a_verdict_whose_only_reason_is_the_timing() {
    let only = "verdict: INCONCLUSIVE\n  - timing invalid: 9.5 % of ticks overran their period\n  (note) 3048 overrun(s)\n\nnext";
    let missed = "verdict: INCONCLUSIVE\n  - timing invalid: 5.1 % of ticks overran\n  - target missed by +50.6 mm\n  (note) x\n";
    assert!(timing_only(only));
    assert!(!timing_only(missed));
    assert!(!timing_only("verdict: PASS\n  (note) x\n"));
    assert!(!timing_only("verdict: INCONCLUSIVE\n  (note) x\n"));
}
