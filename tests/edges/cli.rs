//! The binary end to end: `check`, `simulate` (trace, summary, plots) and error exits.

use crate::common;

use common::{repo, succeeds};
use std::process::Command;

fn hoistsim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hoistsim"))
}

#[test]
fn check_prints_the_derived_quantities() {
    let out = hoistsim()
        .arg("check")
        .arg(repo("config/paper-case1.toml"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "21996.6 kg m^2",
        "static elongation 3.7980 m",
        "safety factor 1.367",
        "f1 = 0.2582 Hz",
        "At the trip end",
    ] {
        assert!(s.contains(needle), "missing {needle:?} in\n{s}");
    }
}

/// `check --profile` reports each rule of a jurisdiction's profile with its section, what it
/// requires and what the config has; a rule not met makes the check FAILED (exit 1), a
/// profile that does not exist is a usage error (2), and a profile set in the config is the
/// one reported.
#[test]
fn check_reports_compliance_with_a_supervision_profile_rule_by_rule() {
    let cfg = repo("config/paper-case2-damped.toml");
    let run = |extra: &[&str]| {
        let out = hoistsim()
            .arg("check")
            .arg(&cfg)
            .args(extra)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, out, _) = run(&[]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("Supervision profile: paper"), "{out}");
    let (code, out, _) = run(&["--profile", "quebec"]);
    assert_eq!(code, Some(0), "the profile's own defaults meet it:\n{out}");
    for needle in [
        "[met] s. 253.2 para. 2 (1)",
        "required trip at or above 232.5 kN; actual trip at 232.5 kN",
        "[met] s. 253.2 para. 2 (2)",
        "compliance with quebec: MET (4 met, 0 not met, 0 not applicable)",
    ] {
        assert!(out.contains(needle), "missing {needle:?} in\n{out}");
    }
    // The paper's rope (safety factor 1.32 at the wheel) against California's table.
    let (code, out, _) = run(&["--profile", "california"]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("[NOT MET] s. 7135 (b), (c)"), "{out}");
    assert!(out.contains("compliance with california: NOT MET"), "{out}");
    let (code, _, err) = run(&["--profile", "ontario"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("no supervision profile \"ontario\""), "{err}");
    // Set in the config: reported without the flag; a laxer threshold is NOT MET.
    let dir = tempfile::tempdir().unwrap();
    let lax = dir.path().join("lax.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(
        &lax,
        format!("{text}\n[supervision]\nprofile = \"quebec\"\nslack_tension_n = 100000.0\n"),
    )
    .unwrap();
    let out = hoistsim().arg("check").arg(&lax).output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{s}");
    assert!(
        s.contains("[NOT MET] s. 253.2 para. 2 (1)") && s.contains("actual trip at 100.0 kN"),
        "{s}"
    );
    // A name that is no profile, in the config: refused at load with the key.
    std::fs::write(
        &lax,
        format!("{text}\n[supervision]\nprofile = \"ontario\"\n"),
    )
    .unwrap();
    let out = hoistsim().arg("check").arg(&lax).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("profile") && e.contains("ontario"), "{e}");
}

#[test]
fn simulate_writes_trace_summary_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    common::succeeds(
        hoistsim()
            .args(["simulate"])
            .arg(repo("config/paper-case2-damped.toml"))
            .args(["--model", "galerkin-sc", "--modes", "2", "--out"])
            .arg(dir.path()),
        "simulate",
    );
    let trace = std::fs::read_to_string(dir.path().join("trace.csv")).unwrap();
    let header: Vec<&str> = trace.lines().next().unwrap().split(',').collect();
    for col in [
        "t_s",
        "cabin1_depth_m",
        "elongation1_m",
        "elongation_rate1_m_s",
        "tension1_drum_n",
        "drum_speed_rad_s",
        "drive_torque_nm",
    ] {
        assert!(header.contains(&col), "trace lacks {col}");
    }
    let rows = trace.lines().count();
    assert!(rows > 1000, "{rows} rows");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let b1 = &summary["branch"][0];
    assert!((b1["static_elongation_m"].as_f64().unwrap() - 3.798).abs() < 1e-3);
    assert!(b1["max_elongation_m"].as_f64().unwrap() > 4.3);
    assert!(b1["dynamic_swing"]["amplitude_m"].as_f64().unwrap() > 1.0);
    assert!(b1["raw_elongation_swing"]["amplitude_m"].as_f64().unwrap() > 1.0);
    assert!(summary["slack_events"].as_u64().is_some());
    // The same provenance as a recording's meta.json.
    let pv = &summary["provenance"];
    assert_eq!(pv["tool_version"], env!("CARGO_PKG_VERSION"));
    assert!(pv["commit"].is_string() && pv["dbc_fnv64"].as_str().map(str::len) == Some(16));
    // The plot font is built in: the PNGs are written on any machine.
    for f in [
        "elongation1.png",
        "elongation_rate1.png",
        "elongation2.png",
        "tension.png",
    ] {
        let m = std::fs::metadata(dir.path().join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(m.len() > 10_000, "{f} is {} bytes", m.len());
    }
}

#[test]
fn bad_config_and_bad_flags_exit_non_zero_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(repo("config/paper-case1.toml"))
        .unwrap()
        .replace("axial_stiffness_n = 1.5246e8", "axial_stiffness_n = -3.0");
    std::fs::write(&bad, text).unwrap();
    let out = hoistsim().arg("check").arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("hoist_rope.axial_stiffness_n") && err.contains("-3"),
        "{err}"
    );
    let out = hoistsim()
        .arg("simulate")
        .arg(repo("config/paper-case1.toml"))
        .args([
            "--model",
            "lumped",
            "--segments",
            "1",
            "--no-plots",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("model.segments"));
}

#[test]
fn scenario_prints_a_report_and_its_exit_code_says_pass_or_fail() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("report.json");
    let out = hoistsim()
        .arg("scenario")
        .arg(repo("config/scenarios/overwind-at-top.toml"))
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(out.status.success(), "{s}");
    for needle in ["supervision trips:", "overwind", "[PASS]", "result: PASS"] {
        assert!(s.contains(needle), "missing {needle:?} in\n{s}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["passed"], true);
    // The same rehearsal with an expectation it cannot meet fails with exit code 1.
    let failing = dir.path().join("failing.toml");
    let text = std::fs::read_to_string(repo("config/scenarios/overwind-at-top.toml"))
        .unwrap()
        .replace(
            "config = \"../",
            &format!("config = \"{}/", repo("config").display()),
        )
        + "\n[[expect]]\nkind = \"no-trip\"\nfunction = \"overwind\"\n";
    std::fs::write(&failing, text).unwrap();
    let out = hoistsim().arg("scenario").arg(&failing).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8(out.stdout).unwrap().contains("[FAIL]"));
}

#[test]
fn inject_without_a_running_plant_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let out = hoistsim()
        .args(["inject", "encoder-freeze", "--socket"])
        .arg(dir.path().join("none.sock"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8(out.stderr).unwrap();
    assert!(e.contains("cannot reach a running plant"), "{e}");
}

/// The exit-code contract (README "Verdicts and exit codes"): 0 pass, 1 failed verdict,
/// failed expectation or differing replay, 2 the input is wrong (usage, config, a missing or
/// unreadable input, a recording that is not one), 3 running failed, 4 inconclusive, 130
/// interrupted; user errors print the chain of causes once, never a backtrace (even with
/// RUST_BACKTRACE set) and never Rust's Debug text.
#[test]
fn exit_codes_follow_the_contract_for_every_kind_of_ending() {
    let dir = tempfile::tempdir().unwrap();
    let code = |args: &[&str]| {
        let out = hoistsim()
            .args(args)
            .env("RUST_BACKTRACE", "1")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!err.contains("stack backtrace"), "{args:?}: {err}");
        for debug in ["Socketcand(", "Some(", "Os {", "kind: "] {
            assert!(
                !err.contains(debug),
                "{args:?}: Debug text {debug:?} in {err}"
            );
        }
        if let Some(line) = err.lines().find(|l| l.starts_with("error: ")) {
            // The cause once: no part of the chain repeats.
            let parts: Vec<&str> = line.trim_start_matches("error: ").split(": ").collect();
            for (i, a) in parts.iter().enumerate() {
                assert!(
                    parts[i + 1..].iter().all(|b| b != a || a.len() < 8),
                    "{args:?}: the cause twice in {line}"
                );
            }
        }
        (out.status.code(), err)
    };
    let p = |s: &str| repo(s).display().to_string();
    let bad_cfg = dir.path().join("bad.toml");
    std::fs::write(
        &bad_cfg,
        std::fs::read_to_string(repo("config/paper-case1.toml"))
            .unwrap()
            .replace("axial_stiffness_n = 1.5246e8", "axial_stiffness_n = -3.0"),
    )
    .unwrap();
    let bad = bad_cfg.display().to_string();
    // 0: a good check; --help and --version.
    assert_eq!(code(&["check", &p("config/paper-case1.toml")]).0, Some(0));
    assert_eq!(code(&["--version"]).0, Some(0));
    // 2: usage and config errors.
    assert_eq!(code(&["no-such-command"]).0, Some(2));
    let (c, e) = code(&["check", &bad]);
    assert_eq!(c, Some(2));
    assert!(e.contains("hoist_rope.axial_stiffness_n"), "{e}");
    assert_eq!(code(&["check", "/nonexistent.toml"]).0, Some(2));
    assert_eq!(
        code(&["check", "/dev/zero"]).0,
        Some(2),
        "not a regular file"
    );
    assert_eq!(
        code(&[
            "run",
            &p("config/paper-case1.toml"),
            "--rate-hz",
            "1",
            "--bus",
            "null"
        ])
        .0,
        Some(2)
    );
    assert_eq!(
        code(&["run", &p("config/paper-case1.toml"), "--bus", "bogus"]).0,
        Some(2)
    );
    // 2 as well: a missing input, whichever command reads it.
    for args in [
        &["replay", "/nonexistent-recording"][..],
        &["export", "/nonexistent-trace.csv"],
        &["report", "/nonexistent-recording"],
        &["scenario", "/nonexistent-scenario.toml"],
        &["simulate", "/nonexistent.toml"],
        &["run", "/nonexistent.toml", "--bus", "null"],
        &["demo", "/nonexistent.toml"],
        &["controller", "/nonexistent.toml"],
    ] {
        let (c, e) = code(args);
        assert_eq!(c, Some(2), "{args:?}: {e}");
        assert!(e.contains("/nonexistent"), "{args:?}: {e}");
    }
    // A console that would serve the network without --allow-remote: refused before
    // anything starts (no port bound, no controller).
    let (c, e) = code(&[
        "demo",
        "--console",
        "0.0.0.0:0",
        "--lockstep",
        "--port",
        "0",
    ]);
    assert_eq!(c, Some(2), "{e}");
    assert!(
        e.contains("--allow-remote") && !e.contains("RECORDING"),
        "{e}"
    );
    // A number too large for the range is written readably, not as 309 digits.
    let (c, e) = code(&[
        "run",
        &p("config/paper-case1.toml"),
        "--duration-s",
        "1e308",
        "--bus",
        "null",
    ]);
    assert_eq!(c, Some(2), "{e}");
    assert!(e.contains("1e308") && !e.contains("0000000000"), "{e}");
    // 3: running failed (a taken port, with a hint; an unreachable bus).
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let (c, e) = code(&[
        "run",
        &p("config/paper-case1.toml"),
        "--bus",
        &format!("socketcand:127.0.0.1:{port}"),
        "--no-inject",
    ]);
    assert_eq!(c, Some(3), "{e}");
    assert!(
        e.contains("give another one") && e.contains("--port"),
        "{e}"
    );
    let (c, e) = code(&["demo", "--port", &port, "--lockstep"]);
    assert_eq!(c, Some(3), "{e}");
    assert!(e.contains("give another one"), "{e}");
    // A host name that resolves is an address (no Debug text, no usage error).
    let (c, e) = code(&[
        "run",
        &p("config/paper-case1.toml"),
        "--bus",
        "socketcand:localhost:0",
        "--duration-s",
        "0.05",
        "--no-inject",
        "--status-every-s",
        "0",
    ]);
    // 0, or 4 if the host stalled these 50 real-time ticks (timing, not the address).
    assert!(matches!(c, Some(0) | Some(4)), "{c:?}: {e}");
    assert_eq!(
        code(&["paper", "--config-dir", "/nonexistent-dir"]).0,
        Some(2)
    );
    assert_eq!(code(&["fmu", "/nonexistent.toml"]).0, Some(2));
    // report and export: a directory that is not a recording, a file that is not a trace.
    assert_eq!(code(&["report", dir.path().to_str().unwrap()]).0, Some(2));
    assert_eq!(code(&["export", &bad]).0, Some(2));
    let (c, e) = code(&[
        "controller",
        &p("config/paper-case1.toml"),
        "--bus",
        "socketcan:nosuchcan0",
    ]);
    assert_eq!(c, Some(3), "{e}");
    // 1: a differing replay.
    let rec = dir.path().join("rec");
    assert_eq!(
        code(&[
            "run",
            &p("config/paper-case2-damped.toml"),
            "--fast",
            "--record",
            rec.to_str().unwrap()
        ])
        .0,
        Some(0)
    );
    assert_eq!(code(&["replay", rec.to_str().unwrap()]).0, Some(0));
    let inputs = rec.join("inputs.csv");
    let t = std::fs::read_to_string(&inputs).unwrap();
    let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
    let last = lines.len() - 1;
    lines[last] = lines[last].replacen(',', ",1", 1); // a different torque
    std::fs::write(&inputs, lines.join("\n") + "\n").unwrap();
    let (c, _) = code(&["replay", rec.to_str().unwrap()]);
    assert_eq!(c, Some(1), "a replay that differs");
}

/// A campaign of rehearsals (a directory and a file) in one JUnit file that a JUnit parser
/// reads: one case per expectation and one per verdict, the failing one with its measured
/// value; exit 1 for a failed expectation, 2 for a scenario that does not parse.
#[test]
#[ignore = "needs junitparser (requirements.txt): tools/test runs it"]
fn a_campaign_writes_junit_that_a_junit_parser_reads_and_exits_by_the_contract() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = dir.path().join("c");
    std::fs::create_dir(&campaign).unwrap();
    let fix = |name: &str| {
        std::fs::read_to_string(repo(&format!("config/scenarios/{name}")))
            .unwrap()
            .replace(
                "config = \"../",
                &format!("config = \"{}/", repo("config").display()),
            )
    };
    std::fs::write(
        campaign.join("a-overwind.toml"),
        fix("overwind-at-top.toml"),
    )
    .unwrap();
    std::fs::write(
        campaign.join("b-failing.toml"),
        fix("overwind-at-top.toml") + "\n[[expect]]\nkind = \"no-trip\"\nfunction = \"overwind\"\n",
    )
    .unwrap();
    let junit = dir.path().join("junit.xml");
    let out = hoistsim()
        .arg("scenario")
        .arg(&campaign)
        .arg(repo("config/scenarios/normal-trip.toml"))
        .arg("--junit")
        .arg(&junit)
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{s}");
    assert!(
        s.contains("campaign: \"hoistsim rehearsals\": 3 case(s): 2 passed, 1 failed, 0 inconclusive, 0 could not run"),
        "{s}"
    );
    // Logs into a pipe carry no colour codes.
    assert!(!out.stderr.contains(&0x1b), "ANSI escape in piped logs");
    let check = r#"
import sys
from junitparser import JUnitXml, Failure
x = JUnitXml.fromfile(sys.argv[1])
suites = list(x)
assert len(suites) == 3, len(suites)
failed = [(s.name, c.name, r.message) for s in suites for c in s for r in c.result if isinstance(r, Failure)]
assert len(failed) == 2, failed
assert any("no-trip" in c and "overwind" in (m or "") for _, c, m in failed), failed
assert any(c == "verdict" for _, c, _ in failed), failed
total = sum(s.tests for s in suites)
assert total == sum(len(list(s)) for s in suites), total
print("junit ok", total, "cases")
"#;
    succeeds(
        Command::new("python3").args(["-c", check]).arg(&junit),
        "the junitparser check (pip install junitparser)",
    );
    // A scenario that does not parse: a usage/config error (2), not a failed expectation.
    std::fs::write(campaign.join("c-broken.toml"), "name = 3\n").unwrap();
    let out = hoistsim().arg("scenario").arg(&campaign).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn version_names_the_commit_and_the_dbc_and_logs_can_be_json() {
    let out = hoistsim().arg("--version").output().unwrap();
    let v = String::from_utf8_lossy(&out.stdout);
    assert!(v.contains("(commit ") && v.contains("DBC fnv64 "), "{v}");
    let out = hoistsim()
        .args(["--log-format", "json", "check"])
        .arg(repo("config/no-such.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = hoistsim()
        .args(["--log-format", "json", "run"])
        .arg(repo("config/paper-case2-damped.toml"))
        .args([
            "--bus",
            "null",
            "--duration-s",
            "0.05",
            "--no-inject",
            "--status-every-s",
            "0",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!lines.is_empty(), "no log lines");
    for l in lines {
        let j: serde_json::Value =
            serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"));
        assert!(j["level"].is_string() && j["message"].is_string(), "{l}");
    }
}

/// The shipped configs and scenarios are built in: `check`, `scenario` and the demo's default
/// config work from any directory; a path that is not a shipped one still fails.
#[test]
fn shipped_configs_and_scenarios_work_from_any_directory() {
    let elsewhere = tempfile::tempdir().unwrap();
    let out = succeeds(
        hoistsim()
            .current_dir(elsewhere.path())
            .args(["check", "config/paper-case1.toml"]),
        "check from elsewhere",
    );
    assert!(out.contains("static elongation 3.7980 m"));
    succeeds(
        hoistsim()
            .current_dir(elsewhere.path())
            .args(["scenario", "config/scenarios/overwind-at-top.toml"]),
        "scenario from elsewhere",
    );
    // simulate without --out writes a run folder of its own.
    common::succeeds(
        hoistsim().current_dir(elsewhere.path()).args([
            "simulate",
            "config/paper-case1.toml",
            "--no-plots",
            "--model",
            "massless",
        ]),
        "simulate from elsewhere without --out",
    );
    let runs: Vec<_> = std::fs::read_dir(elsewhere.path().join("out/simulate"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    assert!(runs[0].starts_with("paper-case1-massless"), "{runs:?}");
    assert!(elsewhere
        .path()
        .join("out/simulate")
        .join(&runs[0])
        .join("summary.json")
        .exists());
    for missing in [
        "config/no-such.toml",
        "other/paper-case1.toml",
        "../config/paper-case1.toml",
    ] {
        let out = hoistsim()
            .current_dir(elsewhere.path())
            .args(["check", missing])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{missing}");
    }
}

#[test]
fn paper_reports_its_progress_run_by_run_when_stderr_is_not_a_terminal() {
    // The paper's cases with a short, brisk trip (30 m at 2 m/s^2 to 4 m/s): every run of the
    // real command in about a quarter of the time.
    let cfg_dir = tempfile::tempdir().unwrap();
    for f in [
        "paper-case1.toml",
        "paper-case2-damped.toml",
        "paper-case2-damped-5ms.toml",
        "paper-case3-sine.toml",
    ] {
        let mut text = std::fs::read_to_string(repo(&format!("config/{f}"))).unwrap();
        for (from, to) in [
            ("target_depth1_m = 30.0", "target_depth1_m = 900.0"),
            ("settle_s = 5.0", "settle_s = 0.5"),
            ("acceleration_m_s2 = 0.7", "acceleration_m_s2 = 2.0"),
            ("max_speed_m_s = 9.31", "max_speed_m_s = 4.0"),
        ] {
            assert!(text.contains(from), "{f} no longer has {from:?}");
            text = text.replace(from, to);
        }
        std::fs::write(cfg_dir.path().join(f), text).unwrap();
    }
    let out_dir = tempfile::tempdir().unwrap();
    let out = hoistsim()
        .args(["paper", "--config-dir"])
        .arg(cfg_dir.path())
        .arg("--out")
        .arg(out_dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // One line per run, numbered 1..=N of the same N, each naming its case and model.
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("paper: run "))
        .collect();
    assert!(!lines.is_empty(), "no progress lines in\n{err}");
    let total = lines.len();
    for (i, l) in lines.iter().enumerate() {
        let want = format!("paper: run {}/{total}: case ", i + 1);
        assert!(l.starts_with(&want), "line {i}: {l:?}, expected {want:?}");
    }
    assert!(
        !err.contains('\r') && !err.contains('\u{1b}'),
        "a bar drawn into a pipe"
    );
    assert!(out_dir.path().join("validation-table.md").exists());
}

/// Every rope model of the plant's registry is selectable by its name from a config file
/// (`model.rope`) and from the command line (`--model`), and listed in the help: a new model
/// needs no edit here.
#[test]
fn every_registered_rope_model_is_selectable_from_config_and_command_line() {
    use hoistsim::config::RopeModelKind;
    let base = std::fs::read_to_string(repo("config/rehearsal-shaft.toml")).unwrap();
    let help = hoistsim().args(["simulate", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout).to_string();
    for &kind in RopeModelKind::ALL {
        let name = kind.name();
        assert!(
            help.contains(name),
            "simulate --help does not list {name}:\n{help}"
        );
        // From the config file: [model] rope = "NAME".
        let mut t: toml::Table = toml::from_str(&base).unwrap();
        let model = t
            .entry("model")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        model
            .as_table_mut()
            .unwrap()
            .insert("rope".into(), toml::Value::String(name.into()));
        let text = toml::to_string(&t).unwrap();
        let cfg = hoistsim::config::Config::from_toml_str(&text)
            .unwrap_or_else(|e| panic!("model.rope = {name:?}: {e}"));
        assert_eq!(cfg.model.rope, kind);
        assert_eq!(hoistsim::model::build(&cfg).kind, kind);
        // From the command line: a whole batch trip with --model NAME.
        let dir = tempfile::tempdir().unwrap();
        succeeds(
            hoistsim()
                .args(["simulate"])
                .arg(repo("config/rehearsal-shaft.toml"))
                .args(["--model", name, "--no-plots", "--out"])
                .arg(dir.path()),
            &format!("simulate --model {name}"),
        );
        let summary = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
        let summary: serde_json::Value = serde_json::from_str(&summary).unwrap();
        let label = summary["model"].as_str().unwrap_or_default();
        assert!(
            label == name || label.starts_with(&format!("{name} ")),
            "--model {name} ran {label:?}"
        );
    }
}

/// A closed stderr (`2>&1 | head`, a parent that stopped reading the logs) never ends a run:
/// its log lines are lost, its verdict and exit code are what happened. (tracing's report of
/// a failed write was an eprintln!, which panics on EPIPE: the demo exited 101.)
#[test]
fn a_closed_stderr_loses_the_logs_but_never_the_run() {
    let mut p = common::null_bus_plant(&["--duration-s", "0.5", "--status-every-s", "0"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(p.stderr.take()); // the read end closed before the first log line
    let out = p.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    // PASS, or INCONCLUSIVE (exit 4) when the host stalled this short real-time run.
    assert!(
        matches!(out.status.code(), Some(0) | Some(4)) && text.contains("verdict: "),
        "exit {:?}: {text}",
        out.status.code()
    );
    let mut q = hoistsim()
        .args(["check", "no-such-config.toml"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(q.stderr.take());
    assert_eq!(
        q.wait().unwrap().code(),
        Some(2),
        "a usage error stays a usage error"
    );
}

/// `tools/integrator-compare` runs both lumped integrators on a shaft and tabulates them:
/// on the eta = 5 ms shaft the figures agree within its 0.1 % (exit 0), and the table names
/// each integrator's sub-steps (7 explicit, 2 imex at n = 100).
#[test]
fn the_integrator_comparison_tool_tabulates_both_schemes() {
    let out = std::process::Command::new("python3")
        .arg(repo("tools/integrator-compare"))
        .args(["--hoistsim", env!("CARGO_BIN_EXE_hoistsim")])
        .arg(repo("config/paper-case2-damped-5ms.toml"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("| sub-steps per tick, wall time | 7, ") && text.contains("| 2, "),
        "{text}"
    );
    assert!(text.contains("peak wheel tension 1"), "{text}");
}

/// `tools/speed-vs-python` times hoistsim against an independent numpy implementation of the
/// lumped chain, and first checks it is the same chain: on a 130 m trip of case 1 the two
/// elongation traces agree to 1e-6 m while the rope is taut (they agree to ~1e-11 m), and the
/// largest elongation and its time agree. The timing table is printed, not asserted.
#[test]
#[ignore = "needs numpy (requirements.txt): tools/test runs it"]
fn the_python_reference_is_the_same_chain_before_its_speed_is_compared() {
    let py = common::python_with(&["numpy"]);
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo("config/paper-case1.toml")).unwrap();
    let short = text
        .replace("target_depth1_m = 30.0", "target_depth1_m = 800.0")
        .replace("settle_s = 5.0", "settle_s = 1.0");
    assert_ne!(short, text, "the trip was cut");
    let cfg = dir.path().join("short.toml");
    std::fs::write(&cfg, short).unwrap();
    let out = std::process::Command::new(py)
        .arg(repo("tools/speed-vs-python"))
        .args([
            "--hoistsim",
            env!("CARGO_BIN_EXE_hoistsim"),
            "--repeat",
            "1",
            "--config",
        ])
        .arg(&cfg)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("| largest elongation difference while taut [m] |"),
        "{text}"
    );
    assert!(
        text.contains("| numpy reference (its loop alone) |"),
        "{text}"
    );
}

/// `check` on a head-rope set says what the set will do: each rope's share at rest and its
/// safety factor, whether the imbalance limit trips at rest, a rope past its own capstan
/// limit at rest, and what a groove of another radius builds over the trip. Case 2 on four
/// quarter ropes: rope 1's groove 0.5 mm larger (0.375 mm above the set's mean) settles near
/// `EA dr / R` = 6.4 kN above the mean and reaches 21.8 kN at the end of the trip up
/// (x ln(930/30)); the simulated trip gives 3/4 of the 29.2 kN spread, 21.9 kN
/// (tests/plant/rope_set.rs). Rope 4 5 cm longer is past its own capstan limit at rest, and a
/// 10 % imbalance limit trips there.
#[test]
fn check_on_a_rope_set_foresees_the_creep_the_capstan_and_the_imbalance() {
    let base = std::fs::read_to_string(repo("config/paper-case2-damped-5ms.toml")).unwrap();
    let set = base
        .replace(
            "mass_per_length_kg_m = 7.86",
            "ropes_per_side = 4\nmass_per_length_kg_m = 1.965",
        )
        .replace("axial_stiffness_n = 1.5246e8", "axial_stiffness_n = 3.8115e7")
        .replace(
            "breaking_strength_n = 900000.0",
            "breaking_strength_n = 225000.0\n[[hoist_rope.rope]]\ngroove_radius_offset_m = 0.0005\n[[hoist_rope.rope]]\n[[hoist_rope.rope]]\n[[hoist_rope.rope]]\nlength_offset_m = 0.05",
        )
        .replace(
            "wrap_angle_rad = 3.141592653589793",
            "wrap_angle_rad = 3.141592653589793\nlining_thickness_m = 0.03",
        )
        + "\n[supervision]\nrope_imbalance_fraction = 0.1\n";
    assert!(set.contains("ropes_per_side = 4") && set.contains("lining_thickness_m"));
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("set.toml");
    std::fs::write(&f, set).unwrap();
    let s = succeeds(hoistsim().arg("check").arg(&f), "check on a set");
    for needle in [
        "Head-rope set: 4 ropes per side",
        "rope 1: groove +0.375 mm from the set's mean",
        "EA dr / R = +6.4 kN",
        "+21.8 kN at the end of this trip",
        "rope 4 is past its own capstan limit at rest",
        "NOTE: rope-imbalance trips at rest",
    ] {
        assert!(s.contains(needle), "missing {needle:?} in\n{s}");
    }
}
