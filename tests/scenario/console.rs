//! The operator console over HTTP, against a real `hoistsim scenario --console` process:
//! what it serves, that controls need the token, that its actions reach the loop (start, a
//! fault, the e-stop), are bounded, end in the report and are reproduced by `replay`.
//! Conditions are polled with a bound, never waited for by a fixed sleep.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// One HTTP/1.1 request (Connection: close); (status, body).
fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: &str,
) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let tok = token
        .map(|t| format!("x-hoistsim-token: {t}\r\n"))
        .unwrap_or_default();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n{tok}Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let text = String::from_utf8_lossy(&raw).to_string();
    let status: u16 = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    (status, body)
}

/// A tokened POST to the console's action endpoint: (status, body).
fn action(p: &Plant, body: &str) -> (u16, String) {
    http(p.addr, "POST", "/api/action", Some(&p.token), body)
}

fn json(body: &str) -> serde_json::Value {
    serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {body}"))
}

struct Plant {
    child: Child,
    out: BufReader<std::process::ChildStdout>,
    addr: SocketAddr,
    token: String,
}

/// A test that fails part-way must not leave its plant running.
impl Drop for Plant {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Start a watched rehearsal and read the console's URL from its stdout.
fn start(scenario: &str, extra: &[&str]) -> Plant {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_hoistsim"));
    cmd.arg("scenario")
        .arg(repo(scenario))
        .args(["--console", "127.0.0.1:0"])
        .args(extra);
    spawn(cmd)
}

/// Spawn `cmd` (which serves a console on 127.0.0.1:0) and read the console's URL from
/// its stdout.
// The child is waited for by `Plant`'s drop once returned, and killed here before a panic.
#[allow(clippy::zombie_processes)]
fn spawn(mut cmd: Command) -> Plant {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    loop {
        line.clear();
        if out.read_line(&mut line).unwrap_or(0) == 0 {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the plant ended without printing its console line");
        }
        if let Some(url) = line.trim().strip_prefix("console: ") {
            let rest = url.strip_prefix("http://").unwrap();
            let (hostport, q) = rest.split_once("/#token=").unwrap();
            return Plant {
                child,
                out,
                addr: hostport.parse().unwrap(),
                token: q.to_string(),
            };
        }
    }
}

/// Poll `/api/live` until `ok` holds (at most 60 s of wall time).
fn until(p: &Plant, what: &str, ok: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        let (st, b) = http(p.addr, "GET", "/api/live", None, "");
        assert_eq!(st, 200);
        let v = json(&b);
        if ok(&v) {
            return v;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "never: {what}; last {v}"
        );
        std::thread::sleep(Duration::from_millis(40)); // one console sample
    }
}

fn stop(mut p: Plant) -> (Option<i32>, String) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(p.child.id() as i32, libc::SIGINT) };
    let mut rest = String::new();
    p.out.read_to_string(&mut rest).unwrap();
    (p.child.wait().unwrap().code(), rest)
}

#[test]
fn the_page_and_its_data_come_from_the_binary_and_the_controls_need_the_token() {
    let p = start("config/scenarios/normal-trip.toml", &[]);
    let (st, page) = http(p.addr, "GET", "/", None, "");
    assert_eq!(st, 200);
    assert!(page.contains("<html"), "{page}");
    for asset in ["/app.js", "/app.css"] {
        let (st, body) = http(p.addr, "GET", asset, None, "");
        assert_eq!(st, 200, "{asset}");
        // nothing is fetched from anywhere else at run time
        assert!(
            !body.contains("https://") && !body.contains("http://"),
            "{asset}"
        );
    }
    assert!(!page.contains("https://") && !page.contains("http://"));
    let (st, info) = http(p.addr, "GET", "/api/info", None, "");
    assert_eq!(st, 200);
    let info = json(&info);
    assert_eq!(info["controls"], true);
    assert_eq!(info["trip_control"], true);
    let kinds: Vec<&str> = info["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["kind"].as_str().unwrap())
        .collect();
    assert!(
        kinds.contains(&"encoder-freeze") && kinds.contains(&"payload"),
        "{kinds:?}"
    );
    // Without the token, or with a wrong one: view only.
    for tok in [None, Some("0123"), Some(&p.token[..p.token.len() - 1])] {
        let (st, b) = http(p.addr, "POST", "/api/action", tok, r#"{"op":"estop"}"#);
        assert_eq!(st, 403, "{b}");
    }
    // Bounded and validated.
    let big = format!(r#"{{"op":"inject","line":"{}"}}"#, "x".repeat(5000));
    assert_eq!(
        http(p.addr, "POST", "/api/action", Some(&p.token), &big).0,
        413
    );
    for (bad, code) in [
        (r#"{"op":"reboot"}"#, 400),
        (r#"{"op":"inject"}"#, 400),
        (r#"{"op":"inject","line":"kind = \"no-such-fault\""}"#, 400),
        (
            r#"{"op":"inject","line":"kind = \"payload\", cabin = 9, mass_kg = 1"}"#,
            400,
        ),
        (r#"{"op":"estop","extra":1}"#, 422),
        ("not json", 400),
    ] {
        let (st, b) = http(p.addr, "POST", "/api/action", Some(&p.token), bad);
        assert_eq!(st, code, "{bad}: {b}");
    }
    // Nothing above reached the plant: the trip still waits at the start.
    let v = until(&p, "a published view", |v| v["tick"].as_u64() > Some(0));
    assert_eq!(v["faults_active"], 0);
    // A page's live stream stays open: the run must still end on the signal (it once waited
    // for every browser tab to close).
    let mut tab = TcpStream::connect(p.addr).unwrap();
    write!(tab, "GET /api/stream HTTP/1.1\r\nHost: {}\r\n\r\n", p.addr).unwrap();
    let mut first = [0u8; 64];
    let n = tab.read(&mut first).unwrap();
    assert!(String::from_utf8_lossy(&first[..n]).starts_with("HTTP/1.1 200"));
    let (code, _) = stop(p);
    assert!(code.is_some(), "ended by the signal, not killed");
    drop(tab);
}

#[test]
fn start_a_fault_and_the_emergency_stop_reach_the_plant_and_replay_reproduces_them() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let p = start(
        "config/scenarios/normal-trip.toml",
        &["--record", rec.to_str().unwrap()],
    );
    let (_, info) = http(p.addr, "GET", "/api/info", None, "");
    let info = json(&info);
    let safe = info["modes"]
        .as_array()
        .unwrap()
        .iter()
        .position(|m| m == "SafeState")
        .unwrap() as u64;
    // Holding at the start: time runs, the cabin does not move.
    let v0 = until(&p, "ticks", |v| v["tick"].as_u64() > Some(100));
    let d0 = v0["cabin_depth_m"][0].as_f64().unwrap();
    let (st, b) = action(&p, r#"{"op":"trip-start"}"#);
    assert_eq!(st, 200, "{b}");
    let moving = until(&p, "the cabin moves", |v| {
        (v["cabin_depth_m"][0].as_f64().unwrap() - d0).abs() > 0.5
    });
    // One name per quantity: a history row holds live-view fields under the live view's
    // names, and the page reads exactly those (its HISTORY_FIELDS).
    let t0 = Instant::now();
    let rows = loop {
        let (_, h) = http(p.addr, "GET", "/api/history", None, "");
        let h = json(&h);
        if h["rows"].as_array().is_some_and(|r| !r.is_empty()) {
            break h["rows"].as_array().unwrap().clone();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no history row: {h}"
        );
        std::thread::sleep(Duration::from_millis(200)); // one history sample
    };
    let row = rows.last().unwrap().as_object().unwrap();
    for (k, x) in row {
        let live = &moving[k.as_str()];
        assert!(
            !live.is_null(),
            "history field {k} is not a live-view field: {moving}"
        );
        assert_eq!(
            x.as_array().map(Vec::len),
            live.as_array().map(Vec::len),
            "{k}: the history row and the live view disagree on its shape"
        );
    }
    let js = std::fs::read_to_string(repo("src/console/assets/app.js")).unwrap();
    let list = js
        .split("const HISTORY_FIELDS = [")
        .nth(1)
        .and_then(|s| s.split(']').next())
        .expect("app.js declares HISTORY_FIELDS");
    let page: Vec<&str> = list
        .split(',')
        .map(|s| s.trim().trim_matches('"'))
        .filter(|s| !s.is_empty())
        .collect();
    let server: Vec<&str> = row.keys().map(String::as_str).collect();
    let (mut a, mut b) = (page.clone(), server.clone());
    a.sort_unstable();
    b.sort_unstable();
    assert_eq!(
        a, b,
        "the page's HISTORY_FIELDS and the server's history row differ"
    );
    let (st, b) = action(
        &p,
        r#"{"op":"inject","line":"kind = \"encoder-freeze\", duration_s = 30"}"#,
    );
    assert_eq!(st, 200, "{b}");
    assert!(json(&b)["ok"] == true, "{b}");
    until(&p, "the fault is active", |v| {
        v["faults_active"].as_u64() >= Some(1)
    });
    // Undo names only the kind: the loop ends the fault with its own parameters.
    let (st, b) = action(&p, r#"{"op":"undo","kind":"encoder-freeze"}"#);
    assert_eq!(st, 200, "{b}");
    assert_eq!(json(&b)["message"], "encoder-freeze undone", "{b}");
    until(&p, "the fault is undone", |v| {
        v["faults_active"].as_u64() == Some(0)
    });
    let (st, b) = action(&p, r#"{"op":"undo","kind":"encoder-freeze"}"#);
    assert_eq!(st, 409, "nothing left to undo: {b}");
    let (st, b) = action(&p, r#"{"op":"estop"}"#);
    assert_eq!(st, 200, "{b}");
    let v = until(&p, "SafeState", |v| v["mode"].as_u64() == Some(safe));
    assert!(v["drive_enable"] == 0, "{v}");
    let (code, report) = stop(p);
    // Ctrl-C ended the rehearsal before it ended by itself: INTERRUPTED, never a pass.
    assert_eq!(code, Some(130), "{report}");
    assert!(report.contains("verdict: INTERRUPTED"), "{report}");
    assert!(report.contains("interrupted by SIGINT at t = "), "{report}");
    let r = Command::new(env!("CARGO_BIN_EXE_hoistsim"))
        .arg("replay")
        .arg(&rec)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "replay: {out}");
}

/// The console on a CANopen run (`demo --lockstep --profile canopen --console`, the
/// reference controller as the CANopen master): the info names the drive's states, the live
/// view shows the CiA 402 drive operation enabled and NMT operational while the cabin moves;
/// the console's e-stop reaches the plant and faults the drive the CANopen way (statusword
/// fault bit, error code 0xFF20 in 0x603F, the same code its EMCY carries).
#[test]
fn the_console_on_a_canopen_run_shows_the_drive_and_its_estop_faults_the_drive() {
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_hoistsim"));
    cmd.arg("demo")
        .arg(repo("config/paper-case2-damped.toml"))
        .args([
            "--lockstep",
            "--no-rt",
            "--port",
            "0",
            "--profile",
            "canopen",
            "--console",
            "127.0.0.1:0",
            "--out",
        ])
        .arg(dir.path().join("demo"))
        // Its own process group: the end is Ctrl-C to the demo and its controller.
        .process_group(0);
    let p = spawn(cmd);
    let (_, info) = http(p.addr, "GET", "/api/info", None, "");
    let info = json(&info);
    let co = &info["canopen"];
    assert_eq!(co["drive_node_id"], 1, "{info}");
    let states: Vec<&str> = co["drive_states"]
        .as_array()
        .unwrap_or_else(|| panic!("no CANopen drive states in the info: {info}"))
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    let nmts: Vec<&str> = co["nmt_states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    let state = |v: &serde_json::Value| {
        let i = v["canopen_drive_state"].as_u64().unwrap() as usize;
        assert!(i >= 1, "a CANopen run names its drive's state: {v}");
        states[i - 1]
    };
    let d0 = until(&p, "the live view", |v| v["tick"].as_u64() > Some(0))["cabin_depth_m"][0]
        .as_f64()
        .unwrap();
    let moving = until(&p, "the cabin moves under the enabled drive", |v| {
        (v["cabin_depth_m"][0].as_f64().unwrap() - d0).abs() > 1.0
    });
    assert_eq!(state(&moving), "operation enabled", "{moving}");
    let nmt = moving["canopen_nmt"].as_u64().unwrap() as usize;
    assert_eq!(nmts[nmt - 1], "operational", "{moving}");
    assert_eq!(moving["canopen_statusword"].as_u64().unwrap() & 0x6F, 0x27);
    assert_eq!(moving["canopen_error_code"], 0, "{moving}");
    let (st, b) = action(&p, r#"{"op":"estop"}"#);
    assert_eq!(st, 200, "{b}");
    let v = until(&p, "the drive in fault", |v| state(v) == "fault");
    assert_eq!(
        v["canopen_statusword"].as_u64().unwrap() & 0x4F,
        0x08,
        "{v}"
    );
    assert_eq!(v["canopen_error_code"], 0xFF20, "{v}");
    assert_eq!(v["drive_enable"], 0, "{v}");
    // SAFETY: kill(2) on the process group this test made.
    unsafe { libc::kill(-(p.child.id() as i32), libc::SIGINT) };
    let mut p = p;
    let mut rest = String::new();
    p.out.read_to_string(&mut rest).unwrap();
    let code = p.child.wait().unwrap().code();
    // The operator's e-stop mid-trip, then Ctrl-C or the controller's own end: never a PASS.
    assert!(rest.contains("verdict: "), "{rest}");
    assert!(!rest.contains("verdict: PASS"), "{rest}");
    assert_ne!(code, Some(0), "{rest}");
}

/// One request with the given headers (no Host unless given); (status, headers, body).
fn raw(addr: SocketAddr, request: &str) -> (u16, String, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    let text = String::from_utf8_lossy(&raw).to_string();
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    (status, head.to_ascii_lowercase(), body.to_string())
}

#[test]
fn only_requests_for_this_console_are_answered_with_security_headers_and_no_foreign_origin() {
    let p = start("config/scenarios/normal-trip.toml", &[]);
    let a = p.addr;
    // DNS rebinding: a page of another name that resolves here gets nothing, not even data.
    for host in ["evil.example:80", &format!("evil.example:{}", a.port()), ""] {
        let h = if host.is_empty() {
            String::new()
        } else {
            format!("Host: {host}\r\n")
        };
        let (st, _, _) = raw(
            a,
            &format!("GET /api/live HTTP/1.1\r\n{h}Connection: close\r\n\r\n"),
        );
        assert_eq!(st, 403, "Host {host:?}");
    }
    for host in [a.to_string(), format!("localhost:{}", a.port())] {
        let (st, head, _) = raw(
            a,
            &format!("GET / HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
        );
        assert_eq!(st, 200, "{host}");
        for h in [
            "content-security-policy: default-src 'none'; script-src 'self'",
            "x-frame-options: deny",
            "x-content-type-options: nosniff",
            "referrer-policy: no-referrer",
        ] {
            assert!(head.contains(h), "{h} missing: {head}");
        }
    }
    // A state-changing request from another site is refused even with the token.
    let body = r#"{"op":"estop"}"#;
    for origin in ["http://evil.example", "null"] {
        let (st, _, b) = raw(
            a,
            &format!(
                "POST /api/action HTTP/1.1\r\nHost: {a}\r\nOrigin: {origin}\r\nx-hoistsim-token: {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                p.token,
                body.len()
            ),
        );
        assert_eq!(st, 403, "{origin}: {b}");
    }
    let v = until(&p, "a view", |v| v["tick"].as_u64() > Some(0));
    assert_ne!(v["mode"], 3, "no e-stop reached the plant: {v}");
    // The page never builds markup from data.
    let (_, js) = http(a, "GET", "/app.js", None, "");
    assert!(!js.contains("innerHTML") && !js.contains("eval("), "app.js");
    let (_, page) = http(a, "GET", "/", None, "");
    assert!(
        !page.contains(" on") || !page.contains("=\"return"),
        "no inline handlers"
    );
    stop(p);
}

/// Raise this process's open-file limit to its hard limit (the flood below needs >1024).
fn more_files() -> u64 {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit/setrlimit on this process with a valid struct.
    unsafe {
        libc::getrlimit(libc::RLIMIT_NOFILE, &mut r);
        r.rlim_cur = r.rlim_max;
        libc::setrlimit(libc::RLIMIT_NOFILE, &r);
    }
    r.rlim_cur
}

#[test]
fn a_flood_of_idle_connections_and_streams_that_never_read_cannot_take_the_estop_or_the_view() {
    assert!(
        more_files() > 2400,
        "the flood needs more than 2400 open files"
    );
    let p = start(
        "config/scenarios/normal-trip.toml",
        &[
            "--record",
            tempfile::tempdir()
                .unwrap()
                .path()
                .join("r")
                .to_str()
                .unwrap(),
        ],
    );
    let a = p.addr;
    // 32 live streams that never read a byte (view only: they may take all but one slot).
    let mut streams: Vec<TcpStream> = (0..32)
        .map(|_| {
            let mut s = TcpStream::connect(a).unwrap();
            write!(s, "GET /api/stream HTTP/1.1\r\nHost: {a}\r\n\r\n").unwrap();
            s
        })
        .collect();
    // The operator's own view still gets its stream: the last slot is kept for the token.
    let mut mine = TcpStream::connect(a).unwrap();
    mine.set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    write!(
        mine,
        "GET /api/stream HTTP/1.1\r\nHost: {a}\r\nx-hoistsim-token: {}\r\n\r\n",
        p.token
    )
    .unwrap();
    let mut first = [0u8; 32];
    let n = mine.read(&mut first).unwrap();
    assert!(
        String::from_utf8_lossy(&first[..n]).starts_with("HTTP/1.1 200"),
        "{:?}",
        String::from_utf8_lossy(&first[..n])
    );
    // 1100 idle connections that never send a request (more than a 1024-file limit).
    let idle: Vec<TcpStream> = (0..1100)
        .filter_map(|_| TcpStream::connect(a).ok())
        .collect();
    // The E-STOP gets through.
    let (st, b) = http(
        a,
        "POST",
        "/api/action",
        Some(&p.token),
        r#"{"op":"estop"}"#,
    );
    assert_eq!(st, 200, "{b}");
    let v = until(&p, "SafeState", |v| v["mode"] == 3);
    assert_eq!(v["mode"], 3);
    // Streams that do not read are dropped (their writes cannot proceed): a view-only page
    // gets a stream again.
    let t0 = Instant::now();
    loop {
        let mut s = TcpStream::connect(a).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        write!(s, "GET /api/stream HTTP/1.1\r\nHost: {a}\r\n\r\n").unwrap();
        let mut b = [0u8; 32];
        let n = s.read(&mut b).unwrap_or(0);
        if String::from_utf8_lossy(&b[..n]).starts_with("HTTP/1.1 200") {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "non-reading streams were never dropped"
        );
        std::thread::sleep(Duration::from_millis(200)); // poll a condition, bounded above
    }
    drop(idle);
    streams.clear();
    let (code, report) = stop(p);
    assert_eq!(code, Some(130), "{report}");
}

/// A head-rope set in the console: on the tread-wear rehearsal (four ropes) the info says 4
/// ropes, the live view carries each rope's wheel and conveyance tensions (the four add up
/// to the branch's, the entries beyond the set are 0) and its creep, and the page has the
/// per-rope table its script fills and the shaft drawing's one line per rope.
#[test]
fn the_console_shows_each_rope_of_a_set_and_its_tension() {
    let p = start("config/scenarios/tread-wear.toml", &[]);
    let (_, info) = http(p.addr, "GET", "/api/info", None, "");
    assert_eq!(json(&info)["ropes"], 4);
    let v = until(&p, "a published view", |v| v["tick"].as_u64() > Some(0));
    for (key, sum_key) in [
        ("rope_tension_drum_n", "tension_drum_n"),
        ("rope_tension_cabin_n", "tension_cabin_n"),
    ] {
        let r: Vec<f64> = v[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(r.len(), 16, "{v}");
        for b in 0..2 {
            let set = &r[b * 8..b * 8 + 4];
            assert!(
                set.iter().all(|t| *t > 5e4),
                "{key} branch {}: {r:?}",
                b + 1
            );
            assert!(r[b * 8 + 4..b * 8 + 8].iter().all(|t| *t == 0.0), "{r:?}");
            let branch = v[sum_key][b].as_f64().unwrap();
            let sum: f64 = set.iter().sum();
            assert!(
                (sum - branch).abs() < 1e-6 * branch,
                "{sum} against {branch}"
            );
        }
    }
    assert_eq!(v["rope_creep_m"].as_array().unwrap().len(), 8, "{v}");
    let (_, page) = http(p.addr, "GET", "/", None, "");
    assert!(page.contains("id=\"ropes-body\""), "{page}");
    let (_, js) = http(p.addr, "GET", "/app.js", None, "");
    assert!(
        js.contains("function updateRopes")
            && js.contains("rope_tension_drum_n[cab * MAX_ROPES + i]"),
        "the script draws and lists each rope"
    );
    let (code, _) = stop(p);
    assert!(code.is_some());
}
