//! Recordings survive what happens to runs: a kill -9 leaves a prefix `replay` uses and says
//! so; a full disk stops the recording loudly while the run goes on and its statistics are
//! still written; an existing recording is not overwritten unless asked; a corrupt tick count
//! cannot make `replay` run without end; `replay` checks the logged plant frames too.

use crate::common;

use common::repo;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn hoistsim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hoistsim"))
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn trace_rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("trace.csv"))
        .map(|t| t.matches('\n').count())
        .unwrap_or(0)
}

fn fast_recording(dir: &Path) {
    let o = hoistsim()
        .arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .arg("--fast")
        .arg("--record")
        .arg(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_killed_run_leaves_a_prefix_that_replays_and_says_it_is_truncated() {
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    let mut plant = common::null_bus_plant(&["--status-every-s", "0", "--record"])
        .arg(&rec)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The files are flushed at least once a second: wait for some rows, then kill -9.
    common::wait_for("flushed trace rows", Duration::from_secs(30), || {
        trace_rows(&rec) > 150
    });
    plant.kill().unwrap();
    plant.wait().unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rec.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["complete"], false);
    assert!(meta["provenance"]["commit"].is_string());
    let o = hoistsim().arg("replay").arg(&rec).output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("truncated at tick"), "{t}");
    assert!(t.contains("trace identical"), "{t}");
}

#[test]
fn a_full_disk_stops_the_recording_loudly_and_the_run_and_its_statistics_go_on() {
    use std::os::unix::process::CommandExt;
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    let stats = d.path().join("stats.json");
    let mut cmd = hoistsim();
    cmd.arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args(["--bus", "null", "--no-inject", "--status-every-s", "0"])
        .args(["--duration-s", "4", "--record"])
        .arg(&rec)
        .arg("--stats-json")
        .arg(&stats);
    // No file may grow past 64 kB (trace.csv does within a second or two): writes then fail
    // as on a full disk. SIGXFSZ ignored so the write returns the error.
    // SAFETY: async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let l = libc::rlimit {
                rlim_cur: 64 * 1024,
                rlim_max: 64 * 1024,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &l) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let o = cmd.output().unwrap();
    let t = text(&o);
    // FAILED for the lost recording; INCONCLUSIVE outranks it if the host also stalled these
    // 4 real-time seconds, and then the timing must be why.
    match o.status.code() {
        Some(1) => {}
        Some(4) => assert!(t.contains("timing invalid"), "{t}"),
        c => panic!("exit {c:?}: {t}"),
    }
    assert!(t.contains("RECORDING STOPPED"), "{t}");
    assert!(t.contains("recording failed and is truncated"), "{t}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["counters"]["ticks"], 4000, "the loop ran on to the end");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rec.join("meta.json")).unwrap()).unwrap();
    assert!(meta["failure"].is_string(), "{meta}");
    let o = hoistsim().arg("replay").arg(&rec).output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("truncated at tick") && t.contains("File too large"),
        "{t}"
    );
}

#[test]
fn an_existing_recording_is_kept_unless_forced() {
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    fast_recording(&rec);
    let o = hoistsim()
        .arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args(["--fast", "--record"])
        .arg(&rec)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("already holds a recording"),
        "{}",
        text(&o)
    );
    let o = hoistsim()
        .arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args(["--fast", "--force", "--record"])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_corrupt_tick_count_is_refused_instead_of_replayed_without_end() {
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    fast_recording(&rec);
    let p = rec.join("meta.json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    meta["ticks"] = serde_json::json!(1_000_000_000_000u64);
    std::fs::write(&p, meta.to_string()).unwrap();
    let o = hoistsim().arg("replay").arg(&rec).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("inconsistent"), "{}", text(&o));
}

#[test]
fn replay_checks_the_logged_plant_frames_as_well() {
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    fast_recording(&rec);
    let o = hoistsim().arg("replay").arg(&rec).output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let n: u64 = t
        .split(" logged plant frames identical")
        .next()
        .and_then(|s| s.split_whitespace().last())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{t}"));
    assert!(n > 10_000, "{t}");
    // Change one cabin-1 frame's data in the log: replay must notice.
    let p = rec.join("frames.log");
    let log = std::fs::read_to_string(&p).unwrap();
    let i = log.find(" 100#").unwrap() + 5;
    let mut b = log.into_bytes();
    b[i] = if b[i] == b'0' { b'1' } else { b'0' };
    std::fs::write(&p, b).unwrap();
    let o = hoistsim().arg("replay").arg(&rec).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("logged plant frame 100 at tick"),
        "{}",
        text(&o)
    );
}

/// A pseudo-random sequence (fixed seed: the same kill points on every run of the test).
fn kill_points(n: usize) -> Vec<usize> {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            200 + (x % 2800) as usize
        })
        .collect()
}

#[test]
fn a_lockstep_run_killed_at_any_tick_replays_its_prefix_bit_for_bit_ten_times() {
    for (k, rows) in kill_points(10).into_iter().enumerate() {
        let d = tempfile::tempdir().unwrap();
        let rec = d.path().join("rec");
        let (mut plant, port) = common::spawn_announcing_port(
            common::socketcand_plant(&repo("config/paper-case2-damped.toml"))
                .args(["--lockstep", "--record"])
                .arg(&rec)
                .stderr(Stdio::null()),
        );
        let mut ctrl = hoistsim()
            .arg("controller")
            .arg(repo("config/paper-case2-damped.toml"))
            .args([
                "--bus",
                &format!("socketcand:127.0.0.1:{port}"),
                "--lockstep",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        common::wait_for("trace rows on disk", Duration::from_secs(120), || {
            trace_rows(&rec) > rows
        });
        plant.kill().unwrap();
        plant.wait().unwrap();
        let _ = ctrl.kill();
        let _ = ctrl.wait();
        let o = hoistsim().arg("replay").arg(&rec).output().unwrap();
        let t = text(&o);
        assert!(o.status.success(), "kill {k} after {rows} rows: {t}");
        assert!(
            t.contains("truncated at tick") && t.contains("trace identical"),
            "{t}"
        );
    }
}

/// Run `script` in a private mount namespace with a 3 MB tmpfs mounted at `dir` (real ENOSPC,
/// not a file-size limit); its stdout and stderr.
fn on_a_full_disk(dir: &Path, out: &Path, script: &str) -> Output {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let mut c = Command::new("unshare");
    if root {
        c.arg("--mount");
    } else {
        c.args(["--mount", "--map-root-user"]);
    }
    let o = c
        .args(["sh", "-c"])
        .arg(format!(
            "mount -t tmpfs -o size=3m tmpfs {d} && cd {d} && {script}",
            d = dir.display()
        ))
        .env("HOISTSIM", env!("CARGO_BIN_EXE_hoistsim"))
        .env("OUT", out)
        .env("CONFIG", repo("config/rehearsal-shaft.toml"))
        .output()
        .expect("unshare (util-linux) is needed for the full-disk test");
    o
}

#[test]
#[ignore = "needs a mount namespace (unshare, root or user namespaces): tools/test runs it"]
fn on_a_full_disk_the_verdict_and_statistics_still_print_and_the_exit_code_says_failed() {
    let d = tempfile::tempdir().unwrap();
    let outside = tempfile::tempdir().unwrap();
    let o = on_a_full_disk(
        d.path(),
        outside.path(),
        "\"$HOISTSIM\" run \"$CONFIG\" --fast --record rec --stats-json stats.json; echo \"exit=$?\"; \
         echo \"verdict.json: $(wc -c < rec/verdict.json 2>/dev/null || echo absent)\"; \
         echo \"meta: $(cat rec/meta.json)\"; \"$HOISTSIM\" replay rec --out \"$OUT/replay.csv\"; echo \"replay-exit=$?\"",
    );
    let t = text(&o);
    assert!(
        !t.contains("Operation not permitted") || o.status.success(),
        "unshare: {t}"
    );
    assert!(t.contains("exit=1"), "failed, not an I/O error (3): {t}");
    assert!(t.contains("verdict: FAILED"), "{t}");
    assert!(t.contains("recording failed and is truncated"), "{t}");
    assert!(t.contains("No space left on device"), "{t}");
    assert!(t.contains("loop statistics"), "the table still prints: {t}");
    assert!(
        t.contains("\"complete\": false"),
        "the recording is marked truncated: {t}"
    );
    assert!(
        !t.contains("verdict.json: 0\n"),
        "never a 0-byte verdict.json: {t}"
    );
    assert!(
        t.contains("replay-exit=0") && t.contains("trace identical"),
        "{t}"
    );
}

#[test]
fn replay_refuses_a_complete_recording_whose_frame_log_is_missing_empty_or_cut() {
    let d = tempfile::tempdir().unwrap();
    let rec = d.path().join("rec");
    fast_recording(&rec);
    let log = std::fs::read_to_string(rec.join("frames.log")).unwrap();
    let cut = &log[..log.len() / 2];
    for (what, body) in [("empty", Some("")), ("cut", Some(cut)), ("missing", None)] {
        match body {
            Some(b) => std::fs::write(rec.join("frames.log"), b).unwrap(),
            None => std::fs::remove_file(rec.join("frames.log")).unwrap(),
        }
        let o = hoistsim().arg("replay").arg(&rec).output().unwrap();
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{what}: {t}");
        assert!(
            t.contains("the frame log is missing, cut or replaced"),
            "{what}: {t}"
        );
    }
    std::fs::write(rec.join("frames.log"), &log).unwrap();
    let o = hoistsim().arg("replay").arg(&rec).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_stats_json_path_in_a_missing_directory_is_refused_before_the_run() {
    let o = hoistsim()
        .arg("run")
        .arg(repo("config/rehearsal-shaft.toml"))
        .args(["--fast", "--stats-json", "/nonexistent-dir/stats.json"])
        .output()
        .unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("/nonexistent-dir") && !t.contains("fast run:"),
        "{t}"
    );
}
