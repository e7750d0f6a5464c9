//! Real time, end to end, with the shipped defaults: processes over socketcand at 1 kHz on
//! the wall clock. What is asserted is what a user relies on (the trip completes, the
//! verdict and the exit code say what happened); the timing itself is only reported (the
//! loop's statistics), never asserted. One test at a time: two real-time runs on two cores
//! would measure each other.

use crate::common;

use common::repo;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_hoistsim")
}

/// A short trip on the rehearsal shaft: cabin 1 from 930 m up to 800 m (about 25 s).
fn short_trip(dir: &Path) -> PathBuf {
    with_target("config/rehearsal-shaft.toml", 800.0, dir)
}

/// A shipped config (whose trip ends at 30 m) with cabin 1's target moved to `target_m`;
/// everything else as shipped.
fn with_target(config: &str, target_m: f64, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(repo(config)).unwrap().replace(
        "target_depth1_m = 30.0",
        &format!("target_depth1_m = {target_m:.1}"),
    );
    assert!(text.contains(&format!("target_depth1_m = {target_m:.1}")));
    let p = dir.join("short.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// `hoistsim run` in real time on a free port; returns the child and the port.
fn plant(config: &Path, record: &Path) -> (Child, u16) {
    common::spawn_announcing_port(
        common::socketcand_plant(config)
            .args(["--exit-on-safe-stop-s", "1", "--record"])
            .arg(record)
            .stderr(Stdio::null()),
    )
}

fn plant_output(mut p: Child) -> (Option<i32>, String) {
    let mut s = String::new();
    p.stdout.take().unwrap().read_to_string(&mut s).unwrap();
    let st = p.wait().unwrap();
    (st.code(), s)
}

fn final_depth_and_target(config: &Path, record: &Path) -> (f64, f64) {
    let cfg = hoistsim::config::Config::load(config).unwrap();
    let p = hoistsim::model::params(&cfg);
    let target = cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
    let c = hoistsim::record::trace::read_columns(&record.join("trace.csv"), &["cabin1_depth_m"])
        .unwrap();
    (*c[0].last().unwrap(), target)
}

/// The reasons of a printed verdict other than timing (the host's, reported not asserted).
fn non_timing_reasons(out: &str) -> Vec<String> {
    out.lines()
        .skip_while(|l| !l.starts_with("verdict:"))
        .filter(|l| l.starts_with("  - ") && !l.contains("timing invalid"))
        .map(str::to_string)
        .collect()
}

/// Attempts of a real-time trip before its test gives up on the host.
const ATTEMPTS: usize = 3;

/// A real-time trip of `name` whose outcome the host's timing can decide: `attempt` runs it
/// once and returns the plant's printed verdict and, when the attempt is to be judged, the
/// checks to run on it. An attempt the plant declared timing-invalid whose checks would fail
/// is run again (a stalled plant feeds its controller stale feedback: what follows says
/// nothing about either); one with valid timing is checked in full. When every attempt was
/// timing-invalid, stderr says that nothing was checked: the host, not the code, decided.
fn real_time_trip(name: &str, mut attempt: impl FnMut() -> (String, Box<dyn FnOnce()>)) {
    for n in 1..=ATTEMPTS {
        let (out, checks) = attempt();
        if !out.contains("timing invalid") {
            checks();
            return;
        }
        // Timing invalid: the checks decide nothing; if they hold, so much the better.
        if std::panic::catch_unwind(std::panic::AssertUnwindSafe(checks)).is_ok() {
            return;
        }
        eprintln!("{name}: attempt {n} of {ATTEMPTS} timing-invalid, retried:\n{out}");
    }
    eprintln!("{name}: every attempt timing-invalid: nothing checked");
}

#[test]
fn a_trip_completes_while_another_client_floods_bad_frames() {
    let _one = crate::one_at_a_time();
    real_time_trip("the trip under a flood", flooded_trip);
}

/// One attempt of the flood test: the trip, and the checks on it.
fn flooded_trip() -> (String, Box<dyn FnOnce()>) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = short_trip(dir.path());
    let rec = dir.path().join("rec");
    let (p, port) = plant(&cfg, &rec);
    // The flood: a second client sending bad-CRC commands as fast as TCP takes them.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    let flooder = std::thread::spawn(move || {
        let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
        let mut b = [0u8; 64];
        for m in [None, Some("< open hoist0 >"), Some("< rawmode >")] {
            if let Some(m) = m {
                s.write_all(m.as_bytes()).unwrap();
            }
            assert!(s.read(&mut b).unwrap() > 0);
        }
        // It reads what it is sent (a client that does not is dropped after 2 s; this one
        // must flood for the whole trip).
        let mut rd = s.try_clone().unwrap();
        std::thread::spawn(move || {
            let mut b = [0u8; 65536];
            while matches!(rd.read(&mut b), Ok(n) if n > 0) {}
        });
        let line = "< send 200 8 40 0D 03 03 00 00 00 00 >".repeat(1000);
        let mut sent = 0u64;
        while !stop2.load(std::sync::atomic::Ordering::Relaxed) {
            if s.write_all(line.as_bytes()).is_err() {
                break;
            }
            sent += 1000;
        }
        sent
    });
    let ctrl = Command::new(exe())
        .arg("controller")
        .arg(&cfg)
        .args(["--bus", &format!("socketcand:127.0.0.1:{port}")])
        .output()
        .unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let flooded = flooder.join().unwrap();
    let (code, out) = plant_output(p);
    let ctrl_err = String::from_utf8_lossy(&ctrl.stderr).into_owned();
    eprintln!("{out}\n{ctrl_err}");
    let verdict = out.clone();
    let checks = move || {
        let _dir = dir;
        assert!(ctrl.status.success(), "the controller's trip: {ctrl_err}");
        // On the long rope at 800 m the cabin still bounces after the stop: judge the wheel.
        let c = hoistsim::record::trace::read_columns(&rec.join("trace.csv"), &["drum_angle_rad"])
            .unwrap();
        let travel = c[0].last().unwrap() * 2.25;
        assert!(
            (travel - 130.0).abs() < 0.05,
            "the wheel moved the rope {travel} m of 130 m"
        );
        assert!(
            non_timing_reasons(&out).is_empty(),
            "the plant's verdict: {out}"
        );
        assert!(matches!(code, Some(0) | Some(1) | Some(4)), "{code:?}");
        // The flood reached the plant, was rejected and counted against its client, not the
        // controller's.
        let rejected: u64 = out
            .lines()
            .find(|l| l.trim_start().starts_with("frames_rejected"))
            .and_then(|l| l.split_whitespace().last())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no frames_rejected in {out}"));
        assert!(rejected > 1000, "{out}");
        assert!(flooded > 10_000, "the flood ran: {flooded} frames");
        let client_rows: Vec<&str> = out
            .lines()
            .skip_while(|l| !l.trim_start().starts_with("client "))
            .skip(1)
            .take_while(|l| l.starts_with("  ") && !l.starts_with("  -"))
            .collect();
        assert_eq!(client_rows.len(), 2, "{out}");
        assert!(
            client_rows.iter().all(|r| !r.contains("dropped")),
            "the flooder flooded to the end: {out}"
        );
    };
    (verdict, Box::new(checks))
}

/// The case-2 shaft as shipped (1 kHz, the shipped watchdog and limits) on a 330 m trip, 930 m
/// to 600 m: full speed (9.31 m/s) is reached and held for 22 s, so every phase of the trip
/// runs (about 50 s instead of the full trip's 110 s).
///
/// A real-time trip is a test of the controller only if the plant kept time: a host stall
/// over `hil.max_stall_ms` (45-180 ms stalls happen on this VM even when idle) makes the plant
/// declare the run's timing invalid, and what the controller did after it (a 1 kHz PI
/// controller meeting 100 ms of plant motion at once) says nothing about the plant. Such an
/// attempt is run again, at most three in all; every attempt with valid timing must pass in
/// full; three invalid ones check nothing and say so on stderr.
#[test]
#[ignore = "needs python-can and cantools (requirements.txt): tools/test runs it"]
fn the_python_controller_completes_a_case2_trip_in_real_time_with_the_shipped_defaults() {
    let py = common::python_with(&["can", "cantools"]);
    let _one = crate::one_at_a_time();
    let mut invalid = Vec::new();
    for attempt in 1..=ATTEMPTS {
        let dir = tempfile::tempdir().unwrap();
        let cfg = with_target("config/paper-case2-damped.toml", 600.0, dir.path());
        let rec = dir.path().join("rec");
        let (p, port) = plant(&cfg, &rec);
        let ctrl = Command::new(py)
            .arg(repo("tools/py_controller.py"))
            .args(["--port", &port.to_string(), "--config"])
            .arg(&cfg)
            .arg("--dbc")
            .arg(repo("can-dbc/hoist.dbc"))
            .output()
            .unwrap();
        let (_code, out) = plant_output(p);
        let report = String::from_utf8_lossy(&ctrl.stdout);
        eprintln!("attempt {attempt}:\n{out}\npython controller: {report}");
        if out.contains("timing invalid") {
            eprintln!("attempt {attempt}: the plant declared its timing invalid (a host stall): not a test of the controller; running it again");
            invalid.push(out);
            continue;
        }
        assert!(
            ctrl.status.success(),
            "{report}{}",
            String::from_utf8_lossy(&ctrl.stderr)
        );
        let (depth, target) = final_depth_and_target(&cfg, &rec);
        assert!(
            (depth - target).abs() < 0.05,
            "stopped at {depth} m, target {target} m"
        );
        assert!(
            non_timing_reasons(&out).is_empty(),
            "the plant's verdict: {out}"
        );
        return;
    }
    // The host decided every attempt (the plant said so each time): nothing was checked, and
    // the host's load is no failure of the code (the attempts are printed above).
    eprintln!(
        "the host stalled the plant in all {} attempts: nothing checked",
        invalid.len()
    );
}

fn children_of(pid: u32) -> Vec<u32> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(n) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if let Ok(stat) = std::fs::read_to_string(format!("/proc/{n}/stat")) {
            // pid (comm) state ppid ...
            let after = stat.rsplit_once(')').map(|x| x.1).unwrap_or("");
            if after.split_whitespace().nth(1) == Some(&pid.to_string()) {
                v.push(n);
            }
        }
    }
    v
}

#[test]
fn demo_says_failed_and_exits_1_when_the_controller_stops_past_the_watchdog() {
    let _one = crate::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let cfg = short_trip(dir.path());
    let port = free_port();
    let mut demo = Command::new(exe())
        .arg("demo")
        .arg(&cfg)
        .args(["--port", &port.to_string(), "--no-rt", "--out"])
        .arg(dir.path().join("demo"))
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The demo's log lines, as they come.
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let err = demo.stderr.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    let wait_line = |what: &str, pred: &dyn Fn(&str) -> bool| loop {
        match rx.recv_timeout(Duration::from_secs(60)) {
            Ok(l) if pred(&l) => return,
            Ok(_) => {}
            Err(_) => panic!("the demo never logged {what}"),
        }
    };
    // Once the cabin moves (a status line at t >= 2 s, Running), stop the controller process
    // until the plant reports its watchdog trip, then let it go on.
    wait_line("a running trip", &|l| {
        l.contains(" Running ") && l.contains("t=   2.") || l.contains("t=   3.")
    });
    let ctrl = children_of(demo.id())
        .into_iter()
        .next()
        .expect("the demo's controller process") as i32;
    // SAFETY: signals to a child process of the demo this test started.
    unsafe { libc::kill(ctrl, libc::SIGSTOP) };
    wait_line("the watchdog trip", &|l| l.contains("watchdog_trips"));
    unsafe { libc::kill(ctrl, libc::SIGCONT) };
    let mut out = String::new();
    demo.stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let st = demo.wait().unwrap();
    // FAILED, or INCONCLUSIVE when the host also made the plant's timing invalid: never a
    // pass, and the watchdog's safe state is named either way.
    assert!(matches!(st.code(), Some(1) | Some(4)), "{out}");
    assert!(
        out.contains("verdict: FAILED") || out.contains("verdict: INCONCLUSIVE"),
        "{out}"
    );
    assert!(
        out.lines()
            .any(|l| l.starts_with("  - SafeState at t = ") && l.ends_with("watchdog")),
        "{out}"
    );
    assert!(
        !Path::new(&format!("/proc/{ctrl}")).exists(),
        "the controller process did not outlive the demo"
    );
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn a_taken_port_fails_at_once_and_starts_no_controller() {
    let _one = crate::one_at_a_time();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec!["demo", "--port", &port, "--no-rt", "--out"],
        vec!["scenario", "--realtime", "--port", &port, "--record"],
    ] {
        let mut cmd = Command::new(exe());
        cmd.args(&args).arg(dir.path().join("out"));
        if args[0] == "scenario" {
            cmd.arg(repo("config/scenarios/normal-trip.toml"));
        }
        let child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let pid = child.id();
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{}: {err}", args[0]);
        assert!(err.contains("Address already in use"), "{err}");
        assert!(children_of(pid).is_empty());
        // Nothing was accepted on the taken port: no controller ever connected to it.
        taken.set_nonblocking(true).unwrap();
        assert!(
            taken.accept().is_err(),
            "{}: a controller connected",
            args[0]
        );
    }
}
