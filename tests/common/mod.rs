//! Shared helpers for the integration tests.
#![allow(dead_code)]

use hoistsim::config::{Config, RopeModelKind};
use hoistsim::plant::rope::Resolution;
use hoistsim::plant::{rope, Data, Input, Model, Outputs};
use std::path::PathBuf;

/// Path of a file in the repository.
pub fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A shipped config, loaded and validated.
pub fn config(name: &str) -> Config {
    Config::load(&repo(&format!("config/{name}"))).expect("shipped config loads")
}

/// Case 1 with the given model.
pub fn case1(rope: RopeModelKind, resolution: usize) -> Config {
    with_model(config("paper-case1.toml"), rope, resolution)
}

/// Set the rope model and its resolution.
pub fn with_model(mut c: Config, rope: RopeModelKind, resolution: usize) -> Config {
    c.model.rope = rope;
    match rope.resolution() {
        Resolution::Modes => c.model.modes = resolution,
        Resolution::Segments => c.model.segments = resolution,
        Resolution::None => {}
    }
    c.validate().expect("valid");
    c
}

/// Run `ticks` ticks with a fixed input, collecting every tick's outputs.
pub fn run(model: &Model, state: &mut Data, input: &Input, ticks: usize) -> Vec<Outputs> {
    let mut v = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        rope::step(model, &model.params, state, input).expect("plant steps");
        v.push(state.out);
    }
    v
}

/// Mean period of `x(t) - mean` from its upward zero crossings (linear interpolation), s.
pub fn period_s(t: &[f64], x: &[f64]) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let mut ups = Vec::new();
    for i in 1..x.len() {
        let (a, b) = (x[i - 1] - mean, x[i] - mean);
        if a < 0.0 && b >= 0.0 {
            ups.push(t[i - 1] + (t[i] - t[i - 1]) * (-a) / (b - a));
        }
    }
    assert!(ups.len() >= 3, "too few oscillations to measure a period");
    (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
}

/// A sealed (CRC-filled) DriveCommand frame.
pub fn command_frame(
    torque_nm: i32,
    enable: bool,
    brake_release: bool,
    alive: u8,
) -> hoistsim::can::Frame {
    use hoistsim::can::dbc::DriveCommand;
    let mut b = DriveCommand {
        torque_command: torque_nm,
        drive_enable: enable,
        brake_release,
        alive_counter: alive & 0x0F,
        ..Default::default()
    }
    .encode()
    .expect("test commands are in range");
    hoistsim::can::command::seal_command(&mut b);
    hoistsim::can::Frame::new(DriveCommand::ID, false, &b, 0)
}

/// The loop [`memory_loop`] builds.
pub type MemoryLoop =
    hoistsim::rt::HilLoop<hoistsim::can::memory::MemoryBus, hoistsim::rt::hooks::NoHooks>;

/// A HIL loop on an in-memory bus (publishing every tick, no recorder, no hooks) and the
/// controller's end.
pub fn memory_loop(
    cfg: &Config,
) -> (
    hoistsim::rt::HilLoop<hoistsim::can::memory::MemoryBus, hoistsim::rt::hooks::NoHooks>,
    hoistsim::can::memory::MemoryBus,
    std::sync::Arc<hoistsim::rt::stats::Counters>,
) {
    let (plant_bus, ctrl_bus) = hoistsim::can::memory::MemoryBus::pair(64);
    let counters = std::sync::Arc::new(hoistsim::rt::stats::Counters::default());
    let (pipe, _sink) = hoistsim::rt::stats::stats_channel();
    let settings = hoistsim::model::settings::LoopSettings::of(
        cfg,
        hoistsim::model::settings::Transport::InProcess,
        true,
    );
    let lp = hoistsim::rt::HilLoop::new(
        hoistsim::model::build(cfg),
        settings,
        plant_bus,
        hoistsim::rt::hooks::NoHooks,
        counters.clone(),
        pipe,
        None,
    );
    (lp, ctrl_bus, counters)
}

/// One virtual-time tick (1 ms credited to the watchdog), every frame published.
pub fn vtick<B: hoistsim::can::Bus, H: hoistsim::rt::hooks::TickHooks>(
    lp: &mut hoistsim::rt::HilLoop<B, H>,
) {
    let period = (lp.model().dt_s * 1e9).round() as u64;
    lp.tick(
        &hoistsim::rt::TickTime::virtual_time(period, true),
        &hoistsim::rt::clock::MonotonicClock,
    );
}

/// [`with_model`] that reports an invalid result instead of panicking (property tests).
pub fn with_model_checked(mut c: Config, rope: RopeModelKind, resolution: usize) -> Option<Config> {
    c.model.rope = rope;
    match rope.resolution() {
        Resolution::Modes => c.model.modes = resolution,
        Resolution::Segments => c.model.segments = resolution,
        Resolution::None => {}
    }
    c.validate().ok().map(|_| c)
}

/// Wait until `cond` holds, polling every 10 ms; a hang guard, not a timing assertion: past
/// `limit` the test fails saying what never happened.
pub fn wait_for(what: &str, limit: std::time::Duration, mut cond: impl FnMut() -> bool) {
    let deadline = std::time::Instant::now() + limit;
    while !cond() {
        if std::time::Instant::now() > deadline {
            panic!("gave up waiting for {what} after {limit:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// A Python interpreter that imports `modules` (`$HOISTSIM_PYTHON`, the `python3` on the
/// PATH, then /usr/bin/python3). The tests that need one are `#[ignore]`d in a plain `cargo
/// test` (reported as ignored, never as passed) and run by `tools/test`, which installs
/// requirements.txt into .venv; run without the modules, such a test fails and says why.
pub fn python_with(modules: &[&str]) -> &'static str {
    let code = format!("import {}", modules.join(", "));
    let env: Option<&'static str> = std::env::var("HOISTSIM_PYTHON")
        .ok()
        .map(|p| &*Box::leak(p.into_boxed_str()));
    let found = env
        .into_iter()
        .chain(["python3", "/usr/bin/python3"])
        .find(|p| {
            std::process::Command::new(p)
                .args(["-c", &code])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        });
    match found {
        Some(p) => p,
        None => panic!(
            "NOT RUN: needs Python with {} (tools/test installs requirements.txt into .venv)",
            modules.join(", ")
        ),
    }
}

/// A recording of `cfg` into `dir` (a fresh directory).
pub fn recorder(
    dir: &std::path::Path,
    cfg: &Config,
    counters: &std::sync::Arc<hoistsim::rt::stats::Counters>,
) -> (
    hoistsim::rt::record::Recorder,
    std::thread::JoinHandle<std::io::Result<u64>>,
) {
    let text = toml::to_string(cfg).unwrap();
    let spec = hoistsim::rt::record::RecordingSpec {
        dir,
        config_text: &text,
        iface: "hoist0",
        initial_mechanical_j: hoistsim::plant::Data::new(&hoistsim::model::build(cfg))
            .initial_mechanical_j,
        dt_s: cfg.sim.dt_s,
        trace_every: cfg.sim.trace_every as u64,
        capacity: 1 << 20,
        force: false,
    };
    hoistsim::rt::record::start(&spec, counters.clone()).unwrap()
}

/// Run `cmd` and require success; returns its stdout alone (a tool that prints a path there
/// and its progress on stderr, as tools/oldglibc-root does on its first, debootstrapping call).
/// The failure message names `what` and carries both streams.
#[allow(dead_code)]
pub fn stdout_of(cmd: &mut std::process::Command, what: &str) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{stdout}{stderr}",
        out.status
    );
    stdout.into_owned()
}

/// Run `cmd` and require success; returns stdout and stderr together. The failure message
/// names `what` and carries both streams (a verdict or a Python traceback).
#[allow(dead_code)]
pub fn succeeds(cmd: &mut std::process::Command, what: &str) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{text}",
        out.status
    );
    text
}

/// A one-worker tokio runtime for the tests that host a socketcand server in-process.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap()
}

/// `hoistsim run CONFIG` as a socketcand server on a free loopback port, quiet (no status
/// line, no inject socket): the base of every test that starts a plant process for a client.
pub fn socketcand_plant(config: &std::path::Path) -> std::process::Command {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"));
    cmd.arg("run").arg(config).args([
        "--bus",
        "socketcand:127.0.0.1:0",
        "--status-every-s",
        "0",
        "--no-inject",
    ]);
    cmd
}

/// Spawn a plant (stdout piped, stderr dropped unless the command set it) and read the
/// port it announces on its first line; returns the child, its stdout still open.
pub fn spawn_announcing_port(cmd: &mut std::process::Command) -> (std::process::Child, u16) {
    use std::io::BufRead;
    let mut child = cmd.stdout(std::process::Stdio::piped()).spawn().unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.as_mut().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port = line
        .split("127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("plant did not announce its port: {line:?}"));
    (child, port)
}

/// `hoistsim run` of the rehearsal shaft on the null bus (no controller, no inject socket),
/// in real time, with `extra` arguments: the plant alone, as the verdict and recording tests
/// stop, stall and kill it.
pub fn null_bus_plant(extra: &[&str]) -> std::process::Command {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"));
    cmd.arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args(["--bus", "null", "--no-inject"])
        .args(extra);
    cmd
}

/// Attempts of a lockstep trip before its test accepts a timing-invalid verdict.
pub const LOCKSTEP_ATTEMPTS: usize = 3;

/// A lockstep trip whose plant must end PASS: [`lockstep_run`] expecting exit 0.
#[allow(dead_code)]
pub fn lockstep_trip<T>(
    name: &str,
    attempt: impl FnMut() -> (std::process::ExitStatus, String, T),
) -> (String, T) {
    lockstep_run(name, 0, attempt)
}

/// A lockstep run whose plant must end with exit code `want` (0 PASS, 1 FAILED): `attempt`
/// runs it once and returns the plant's exit status, its stdout and whatever the caller
/// checks afterwards. The lockstep part does not depend on load, but the plant goes on in
/// real time once its controller falls silent (`--exit-on-safe-stop-s`), and a host stall
/// there makes its verdict, honestly, INCONCLUSIVE for timing (which outranks FAILED): that
/// attempt is retried. When every attempt was timing-invalid, the last one is returned for
/// the caller's checks with a note on stderr; any other outcome fails the test. Returns the
/// verdict text and the attempt's value.
#[allow(dead_code)]
pub fn lockstep_run<T>(
    name: &str,
    want: i32,
    mut attempt: impl FnMut() -> (std::process::ExitStatus, String, T),
) -> (String, T) {
    let verdict = match want {
        0 => "verdict: PASS",
        1 => "verdict: FAILED",
        _ => panic!("lockstep_run expects exit 0 or 1"),
    };
    for n in 1..=LOCKSTEP_ATTEMPTS {
        let (status, text, value) = attempt();
        if status.code() == Some(want) && text.contains(verdict) {
            return (text, value);
        }
        let timing = status.code() == Some(4)
            && text.contains("verdict: INCONCLUSIVE")
            && text
                .lines()
                .skip_while(|l| !l.starts_with("verdict: "))
                .any(|l| l.starts_with("  - timing invalid"));
        // PASS wanted: timing must be the only reason (anything else fails the trip). FAILED
        // wanted: the reason the test is about stands beside the timing, and is checked by
        // the caller on the verdict text.
        let only_timing = text
            .lines()
            .skip_while(|l| !l.starts_with("verdict: "))
            .filter(|l| l.starts_with("  - "))
            .all(|r| r.starts_with("  - timing invalid"));
        assert!(
            timing && (want != 0 || only_timing),
            "{name}: the plant exited {status}:\n{text}"
        );
        if n == LOCKSTEP_ATTEMPTS {
            eprintln!(
                "{name}: every one of {n} attempts timing-invalid in its real-time tail; \
                 its {verdict} not checked, the lockstep part checked:\n{text}"
            );
            return (text, value);
        }
        eprintln!("{name}: attempt {n} timing-invalid in its real-time tail, retried:\n{text}");
    }
    unreachable!("the last attempt returns")
}

/// `run --lockstep --scenario FILE` of the rehearsal shaft on a socketcand port, driven by the
/// reference controller (`extra` on both, e.g. `--profile canopen`), retried as
/// [`lockstep_trip`] retries: the plant must end PASS by itself once its controller has
/// left (no signal, no duration). Returns the plant's report.
#[allow(dead_code)]
pub fn lockstep_rehearsal(scenario: &std::path::Path, extra: &[&str]) -> String {
    use std::io::{BufRead, Read};
    use std::process::{Command, Stdio};
    let exe = env!("CARGO_BIN_EXE_hoistsim");
    let name = format!("the lockstep rehearsal {} {extra:?}", scenario.display());
    lockstep_trip(&name, || {
        let mut plant = Command::new(exe)
            .arg("run")
            .arg(repo("config/rehearsal-shaft.toml"))
            .args(["--bus", "socketcand:127.0.0.1:0", "--lockstep"])
            .args(extra)
            .args(["--no-inject", "--status-every-s", "0", "--scenario"])
            .arg(scenario)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        let mut out = std::io::BufReader::new(plant.stdout.take().unwrap());
        out.read_line(&mut line).unwrap();
        let addr = line.split_whitespace().nth(3).unwrap().to_string();
        // The controller's own verdict is the plant's to judge (its report below).
        let _ = Command::new(exe)
            .arg("controller")
            .arg(repo("config/rehearsal-shaft.toml"))
            .args(["--bus", &format!("socketcand:{addr}"), "--lockstep"])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        let mut rest = String::new();
        out.read_to_string(&mut rest).unwrap();
        (plant.wait().unwrap(), rest, ())
    })
    .0
}

/// The expectation rows of a rehearsal report (`expect N (kind)`), to compare two reports.
#[allow(dead_code)]
pub fn expectation_rows(report: &str) -> Vec<String> {
    report
        .lines()
        .filter(|l| l.contains("[PASS]") || l.contains("[FAIL]"))
        .map(|l| l.split(':').next().unwrap_or("").trim().to_string())
        .collect()
}
