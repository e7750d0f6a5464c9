//! One verdict rule for every command that runs a trip: an interrupted run is INTERRUPTED
//! (130), never a pass; a run whose timing the plant declared invalid is INCONCLUSIVE (4);
//! the same rehearsal gives the same verdict through `scenario` and `run --lockstep
//! --scenario`; a lockstep run ends by itself once its controller has left.

use crate::common;

use common::repo;
use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn hoistsim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hoistsim"))
}

/// `child`'s stderr, line by line.
fn logs(child: &mut Child) -> std::sync::mpsc::Receiver<String> {
    let err = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                return;
            }
        }
    });
    rx
}

/// Read log lines until one satisfies `pred`; the lines so far.
fn until_logged(
    rx: &std::sync::mpsc::Receiver<String>,
    pred: impl Fn(&str) -> bool,
) -> Vec<String> {
    let mut seen = Vec::new();
    loop {
        match rx.recv_timeout(Duration::from_secs(120)) {
            Ok(l) => {
                let hit = pred(&l);
                seen.push(l);
                if hit {
                    return seen;
                }
            }
            Err(_) => panic!("never logged what was awaited: {seen:?}"),
        }
    }
}

fn stdout_of(mut child: Child) -> (Option<i32>, String) {
    let mut s = String::new();
    child.stdout.take().unwrap().read_to_string(&mut s).unwrap();
    (child.wait().unwrap().code(), s)
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, sig) };
}

#[test]
fn an_interrupted_real_time_run_is_interrupted_never_a_pass_and_its_recording_replays() {
    let _one = crate::one_at_a_time();
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    let mut p = common::null_bus_plant(&["--duration-s", "60", "--record"])
        .arg(&rec)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let log = logs(&mut p); // kept: a dropped reader closes the plant's stderr
    until_logged(&log, |l| l.contains("t=   2."));
    signal(&p, libc::SIGINT);
    let (code, out) = stdout_of(p);
    assert_eq!(code, Some(130), "{out}");
    assert!(out.contains("verdict: INTERRUPTED"), "{out}");
    assert!(out.contains("interrupted by SIGINT at t = "), "{out}");
    let events = std::fs::read_to_string(rec.join("events.csv")).unwrap();
    assert!(
        events.contains("interrupted") && events.contains("SIGINT"),
        "{events}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rec.join("verdict.json")).unwrap()).unwrap();
    assert_eq!(v["verdict"], "INTERRUPTED", "{v}");
    let r = hoistsim().arg("replay").arg(&rec).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stdout));
}

/// A real-time run of `duration_s` on the null bus, stopped by the test as a host would stop
/// it (SIGSTOP for longer than hil.max_stall_ms) once its clock passes 1 s, then let go on:
/// the plant must notice the stall itself. Returns the child and its log.
fn a_run_stalled_at_1_s(duration_s: &str) -> (Child, std::sync::mpsc::Receiver<String>) {
    let mut p = common::null_bus_plant(&["--duration-s", duration_s])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let log = logs(&mut p);
    // The once-a-second status line at or past t = 1 s (on a loaded host the line can come
    // at 0.99 s and next at 2.03 s: a match on "t=   1." would miss it).
    until_logged(&log, |l| status_time_s(l).is_some_and(|t| t >= 1.0));
    signal(&p, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(300)); // the stall being made, not a wait
    signal(&p, libc::SIGCONT);
    (p, log)
}

/// The plant time of a status line (`t=   2.03s ...`), if it is one.
fn status_time_s(line: &str) -> Option<f64> {
    let rest = line.split(" t=").nth(1)?;
    rest.trim_start().split('s').next()?.trim().parse().ok()
}

/// The stalls the verdict counts ("timing invalid: N stall(s)"); 0 when it names none. At
/// least the one the test made: the host may add its own (see README "Timing").
fn stalls_reported(out: &str) -> u64 {
    out.split("timing invalid: ")
        .nth(1)
        .and_then(|r| r.split(" stall(s)").next())
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or(0)
}

#[test]
fn sigterm_is_an_interruption_too_and_a_host_stall_makes_a_run_inconclusive() {
    let _one = crate::one_at_a_time();
    let (p, log) = a_run_stalled_at_1_s("60");
    until_logged(&log, |l| l.contains("the loop stalled"));
    signal(&p, libc::SIGTERM);
    let (code, out) = stdout_of(p);
    assert_eq!(code, Some(130), "SIGTERM ends it as INTERRUPTED: {out}");
    assert!(out.contains("interrupted by SIGTERM"), "{out}");
    assert!(stalls_reported(&out) >= 1, "{out}");

    // Long enough that the stall comes before the end even when the host delays the status
    // line by a second.
    let (p, _log) = a_run_stalled_at_1_s("6");
    let (code, out) = stdout_of(p);
    assert_eq!(code, Some(4), "{out}");
    assert!(out.contains("verdict: INCONCLUSIVE"), "{out}");
    assert!(stalls_reported(&out) >= 1, "{out}");
}

#[test]
fn ctrl_c_on_the_whole_demo_is_interrupted_and_blames_no_one() {
    let _one = crate::one_at_a_time();
    use std::os::unix::process::CommandExt;
    let d = tempfile::tempdir().unwrap();
    let mut p = hoistsim()
        .args(["demo", "--lockstep", "--port", "0", "--out"])
        .arg(d.path().join("demo"))
        .process_group(0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let log = logs(&mut p); // kept: a dropped reader closes the demo's stderr
    until_logged(&log, |l| l.contains("now holds command authority"));
    // The terminal's Ctrl-C: SIGINT to the whole process group (demo and controller).
    // SAFETY: kill(2) on the process group this test made.
    unsafe { libc::kill(-(p.id() as i32), libc::SIGINT) };
    let (code, out) = stdout_of(p);
    assert_eq!(code, Some(130), "{out}");
    assert!(out.contains("verdict: INTERRUPTED"), "{out}");
    assert!(!out.contains("controller process failed"), "{out}");
    assert!(!out.contains("target missed"), "{out}");
}

/// The e-stop rehearsal (its expected e-stop is no failure) through both doors: the same
/// expectations pass, the same verdict (PASS), the same exit code; the lockstep plant ends
/// by itself once its controller has left.
#[test]
fn one_rehearsal_gives_one_verdict_through_scenario_and_run_lockstep_scenario() {
    let _one = crate::one_at_a_time();
    let f = repo("config/scenarios/estop-full-speed-up.toml");
    let s = hoistsim().arg("scenario").arg(&f).output().unwrap();
    let s_out = String::from_utf8_lossy(&s.stdout);
    assert_eq!(s.status.code(), Some(0), "{s_out}");
    assert!(s_out.contains("verdict: PASS"), "{s_out}");

    // No signal, no duration: the plant ends by itself after its controller left.
    let rest = common::lockstep_rehearsal(&f, &[]);
    assert_eq!(
        common::expectation_rows(&s_out),
        common::expectation_rows(&rest),
        "{s_out}\n---\n{rest}"
    );
}

/// After the e-stop the reference controller behaves like a drive controller: no torque, the
/// drive disabled, the brake applied, and never a saturated command while the plant is safe
/// (it once sent the 3 MN m limit for 80 s); the trace shows what it commanded.
#[test]
fn the_reference_controller_stops_driving_once_the_plant_is_safe() {
    let _one = crate::one_at_a_time();
    use hoistsim::can::dbc::{DriveCommand, Message};
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    let o = hoistsim()
        .arg("scenario")
        .arg(repo("config/scenarios/estop-full-speed-up.toml"))
        .arg("--record")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let events =
        hoistsim::record::events::parse(&std::fs::read_to_string(rec.join("events.csv")).unwrap())
            .unwrap();
    let safe_t = events
        .iter()
        .find(|e| e.kind == "mode" && e.detail.starts_with("SafeState"))
        .expect("the e-stop put the plant in SafeState")
        .t_s;
    let cfg = hoistsim::config::Config::load(&repo("config/rehearsal-shaft.toml")).unwrap();
    let limit = cfg.hil.max_drive_torque_nm as i32;
    let log = std::fs::read_to_string(rec.join("frames.log")).unwrap();
    // frames.log's times are the recording's wall-clock epoch plus the run's time.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rec.join("meta.json")).unwrap()).unwrap();
    let epoch_us = meta["frames_epoch_us"].as_u64().expect("frames_epoch_us");
    let (mut after, mut driving) = (0, 0);
    for line in log.lines() {
        let Ok((_, f)) = hoistsim::can::candump::parse_line(line) else {
            continue;
        };
        if f.id != DriveCommand::ID {
            continue;
        }
        let Ok(Message::DriveCommand(c)) = Message::decode(f.id, f.extended, f.payload()) else {
            continue;
        };
        let t = (f.t_us - epoch_us) as f64 / 1e6;
        // One publish period for the controller to see the status frame.
        if t > safe_t + 0.05 {
            after += 1;
            assert!(
                c.torque_command.abs() < limit,
                "saturated at t = {t}: {c:?}"
            );
            if c.torque_command != 0 || c.drive_enable || c.brake_release {
                driving += 1;
            }
        }
    }
    assert!(after > 1000, "commands after the e-stop: {after}");
    assert_eq!(driving, 0, "commands that still drive after the e-stop");
    let c = hoistsim::record::trace::read_columns(
        &rec.join("trace.csv"),
        &["t_s", "commanded_torque_nm", "drive_torque_nm"],
    )
    .unwrap();
    let k = c[0].iter().position(|t| *t > safe_t + 0.1).unwrap();
    assert!(
        c[1][k..].iter().all(|v| *v == 0.0),
        "the trace shows the zero command"
    );
    assert!(
        c[1][..k].iter().any(|v| *v > 1e5),
        "and the command before it"
    );
}

/// The lockstep tests' retry: a timing-invalid verdict alone is retried and, on the last
/// attempt, handed to the checks; a PASS ends the attempts; anything else (a timing-invalid
/// verdict with another reason, a FAILED) fails at once. Where FAILED is wanted, a timing-
/// invalid verdict beside the failure is retried.
#[test]
fn a_lockstep_trip_retries_timing_alone_and_fails_on_anything_else() {
    use std::os::unix::process::ExitStatusExt;
    let st = |code: i32| std::process::ExitStatus::from_raw(code << 8);
    let timing = "verdict: INCONCLUSIVE\n  - timing invalid: 1 stall(s)\n  (note) x\n";
    let mut n = 0;
    let (text, last) = common::lockstep_trip("t", || {
        n += 1;
        (st(4), timing.to_string(), n)
    });
    assert_eq!((text.as_str(), last), (timing, common::LOCKSTEP_ATTEMPTS));
    let mut n = 0;
    let (text, at) = common::lockstep_trip("t", || {
        n += 1;
        match n {
            1 => (st(4), timing.to_string(), n),
            _ => (st(0), "verdict: PASS\n".to_string(), n),
        }
    });
    assert_eq!((text.as_str(), at), ("verdict: PASS\n", 2));
    for (code, text) in [
        (
            4,
            "verdict: INCONCLUSIVE\n  - timing invalid: x\n  - target missed\n",
        ),
        (1, "verdict: FAILED\n  - timing invalid: x\n"),
        (0, "verdict: INCONCLUSIVE\n  - timing invalid: x\n"),
    ] {
        let r = std::panic::catch_unwind(|| {
            common::lockstep_trip("t", || (st(code), text.to_string(), ()))
        });
        assert!(r.is_err(), "{code} {text:?} accepted");
    }
    // FAILED wanted: the failure beside the timing is retried (INCONCLUSIVE outranks it);
    // a FAILED ends the attempts; a PASS is no FAILED.
    let both =
        "verdict: INCONCLUSIVE\n  - timing invalid: x\n  - SafeState at t = 40.0 s: watchdog\n";
    let mut n = 0;
    let (text, at) = common::lockstep_run("t", 1, || {
        n += 1;
        match n {
            1 => (st(4), both.to_string(), n),
            _ => (st(1), "verdict: FAILED\n  - SafeState\n".to_string(), n),
        }
    });
    assert_eq!((text.as_str(), at), ("verdict: FAILED\n  - SafeState\n", 2));
    let r = std::panic::catch_unwind(|| {
        common::lockstep_run("t", 1, || (st(0), "verdict: PASS\n".to_string(), ()))
    });
    assert!(r.is_err(), "a PASS accepted where FAILED is wanted");
}
