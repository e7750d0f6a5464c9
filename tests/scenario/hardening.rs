//! Inputs that were accepted and then did the wrong thing quietly: each is now refused with
//! its key, or does what it says.

use crate::common;

use common::{config, repo};
use hoistsim::scenario::{runner, Scenario};

fn scenario(text: &str) -> Result<Scenario, hoistsim::scenario::ScenarioError> {
    Scenario::from_toml_str(text, &repo("config/scenarios"))
}

fn run(text: &str) -> hoistsim::scenario::report::ScenarioReport {
    let s = scenario(text).unwrap();
    let cfg = config("rehearsal-shaft.toml");
    runner::run(&s, &cfg, None, false).unwrap().0
}

const HEAD: &str = "name = \"t\"\nconfig = \"../rehearsal-shaft.toml\"\nduration_s = 20.0\n";

#[test]
fn an_expectation_whose_reference_never_happens_fails_instead_of_passing() {
    // A depth the cabin never passes in 20 s: max, min and no-trip after it checked nothing.
    let text = format!(
        "{HEAD}[[expect]]\nkind = \"max\"\nsignal = \"max_tension_n\"\nbelow = 1.0\nafter_depth_m = 100.0\n\
         [[expect]]\nkind = \"min\"\nsignal = \"max_tension_n\"\nabove = 1e12\nafter_depth_m = 100.0\n\
         [[expect]]\nkind = \"no-trip\"\nfunction = \"any\"\nafter_depth_m = 100.0\n"
    );
    let r = run(&text);
    assert!(!r.passed);
    for x in &r.expects {
        assert!(!x.pass, "{}: {}", x.label, x.measured);
        assert!(x.measured.contains("never happened"), "{}", x.measured);
    }
}

#[test]
fn a_depth_outside_the_shaft_is_refused_at_load() {
    let cfg = config("rehearsal-shaft.toml");
    for row in [
        "[[event]]\nkind = \"bus-off\"\nat_depth_m = 2000.0\n",
        "[[expect]]\nkind = \"no-trip\"\nfunction = \"any\"\nafter_depth_m = -5.0\n",
    ] {
        let s = scenario(&format!("{HEAD}{row}")).unwrap();
        let e = s.check_against(&cfg).unwrap_err().to_string();
        assert!(e.contains("outside the shaft"), "{e}");
    }
}

#[test]
fn forty_actions_in_one_tick_are_all_applied_and_all_undone() {
    let mut text = HEAD.to_string();
    for i in 0..40 {
        text += &format!(
            "[[event]]\nname = \"e{i}\"\nkind = \"load-cell-offset\"\nbranch = {}\nend = \"{}\"\noffset_n = 1000.0\nat_s = 1.0\nduration_s = 2.0\n",
            1 + i % 2,
            if i % 4 < 2 { "wheel" } else { "cabin" }
        );
    }
    let s = scenario(&text).unwrap();
    let cfg = config("rehearsal-shaft.toml");
    let (r, lp) = runner::run(&s, &cfg, None, false).unwrap();
    assert_eq!(r.counters["events_applied"], 80, "40 starts and 40 undos");
    assert_eq!(lp.hoist_state().faults_active, 0, "every offset undone");
    assert!(lp
        .hoist_state()
        .sens
        .load_offset_n
        .iter()
        .flatten()
        .all(|o| *o == 0.0));
}

#[test]
fn parameters_of_another_kind_and_absurd_durations_are_refused() {
    for (row, why) in [
        (
            "kind = \"encoder-freeze\"\nmass_kg = 5.0\nat_s = 1.0",
            "`mass_kg` does not apply",
        ),
        (
            "kind = \"bus-off\"\nfactor = 2.0\nat_s = 1.0",
            "`factor` does not apply",
        ),
        (
            "kind = \"bus-off\"\nat_s = 1.0\nduration_s = 1.8e16",
            "duration_s",
        ),
        ("kind = \"bus-off\"\nat_s = 1e300", "at_s"),
    ] {
        let e = scenario(&format!("{HEAD}[[event]]\n{row}\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(why), "{row}: {e}");
    }
    let e = scenario(&format!("{HEAD}[controller]\nsettle_s = 1e9\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("controller.settle_s"), "{e}");
    // The same rules for a live injection.
    let e = hoistsim::scenario::file::parse_live("kind = \"bus-off\", duration_s = 1.8e16")
        .unwrap_err()
        .to_string();
    assert!(e.contains("duration_s"), "{e}");
}

fn physics_error(edit: impl Fn(&str) -> String) -> String {
    let base = std::fs::read_to_string(repo("config/rehearsal-shaft.toml")).unwrap();
    let text = edit(&base);
    assert_ne!(text, base, "the edit applied");
    hoistsim::model::parse_config(&text)
        .unwrap_err()
        .to_string()
}

#[test]
fn a_hoist_that_cannot_work_is_refused_with_the_key_to_change() {
    let e =
        physics_error(|b| b.replace("brake_torque_nm = 800000.0", "brake_torque_nm = 300000.0"));
    assert!(
        e.contains("hil.brake_torque_nm") && e.contains("run away"),
        "{e}"
    );
    let e = physics_error(|b| {
        b.replace(
            "breaking_strength_n = 900000.0",
            "breaking_strength_n = 500000.0",
        )
    });
    assert!(e.contains("hoist_rope.breaking_strength_n"), "{e}");
    let e = physics_error(|b| format!("{b}\n[sensors]\nlimit_top_depth_m = 100.0\n"));
    assert!(e.contains("limit top") && e.contains("order"), "{e}");
}

#[test]
fn configs_that_would_panic_abort_or_run_for_days_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(repo("config/paper-case1.toml")).unwrap();
    for (from, to) in [
        ("settle_s = 5.0", "settle_s = 1e9"),
        ("start_delay_s = 0.0", "start_delay_s = 1e308"),
        ("max_speed_m_s = 9.31", "max_speed_m_s = 1e-300"),
        ("dt_s = 0.001", "dt_s = 1e-300"),
        ("acceleration_m_s2 = 0.7", "acceleration_m_s2 = 1e-6"),
    ] {
        let p = dir.path().join("c.toml");
        assert!(base.contains(from), "{from}");
        std::fs::write(&p, base.replace(from, to)).unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
            .arg("simulate")
            .arg(&p)
            .args(["--no-plots", "--out"])
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{to}: {err}");
        assert!(err.contains("is invalid"), "{to}: {err}");
    }
    // A run within the ranges but with a huge trace is refused unless asked.
    let p = dir.path().join("big.toml");
    std::fs::write(&p, base.replace("trace_every = 10", "trace_every = 1")).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
        .arg("simulate")
        .arg(&p)
        .args(["--dt-s", "2e-5", "--no-plots", "--out"])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--allow-large-output"), "{err}");
}

#[test]
fn names_that_would_drive_a_terminal_are_refused_markup_is_kept_as_text() {
    for (field, value) in [
        ("name", "\u{1b}[2J\u{1b}[31mPASS"),
        ("description", "line\u{7}bell"),
        ("name", "abc\u{202E}gnp.exe"),
        ("name", "\u{9b}31m"),
    ] {
        let quoted = toml::Value::String(value.to_string()).to_string();
        let text = format!("{field} = {quoted}\nconfig = \"../rehearsal-shaft.toml\"\n");
        let e = scenario(&text).expect_err(value).to_string();
        assert!(e.contains("control character"), "{e}");
    }
    let ev = format!("{HEAD}[[event]]\nname = \"x\\u001b[0m\"\nkind = \"bus-off\"\nat_s = 1.0\n");
    assert!(scenario(&ev)
        .unwrap_err()
        .to_string()
        .contains("control character"));
    let ok = "name = \"<img src=x onerror=alert(1)> & 'quotes'\"\nconfig = \"../rehearsal-shaft.toml\"\n";
    assert_eq!(
        scenario(ok).unwrap().name,
        "<img src=x onerror=alert(1)> & 'quotes'"
    );
    let cfg = std::fs::read_to_string(repo("config/rehearsal-shaft.toml")).unwrap();
    let bad = cfg.replacen(
        "description = \"",
        "description = \"\\u001b]0;pwned\\u0007",
        1,
    );
    assert!(bad != cfg, "the shaft has a description");
    let e = hoistsim::model::parse_config(&bad).unwrap_err().to_string();
    assert!(
        e.contains("`description`") && e.contains("control character"),
        "{e}"
    );
}

/// `scenario --realtime` writes nothing under the temp directory on any exit path: the
/// controller's config goes through its stdin, so no predictable path exists to pre-create
/// as a link, and a kill -9 leaves nothing behind.
#[test]
fn a_realtime_rehearsal_writes_nothing_under_the_temp_directory_even_when_killed() {
    use std::io::BufRead;
    let tmp = tempfile::tempdir().unwrap();
    // The old attack: another user pre-creates the predictable per-pid directory with
    // `controller-config.toml` in it a symlink to a file of root's. Plant such a trap for
    // each of the next pids.
    let victim_dir = tempfile::tempdir().unwrap();
    let victim = victim_dir.path().join("victim");
    std::fs::write(&victim, "root's file\n").unwrap();
    let last: u32 = std::fs::read_to_string("/proc/sys/kernel/ns_last_pid")
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let trapped = last + 1..last + 5000;
    let mut traps: Vec<String> = trapped
        .clone()
        .map(|pid| format!("hoistsim-scenario-{pid}"))
        .collect();
    for t in &traps {
        std::fs::create_dir(tmp.path().join(t)).unwrap();
        std::os::unix::fs::symlink(&victim, tmp.path().join(t).join("controller-config.toml"))
            .unwrap();
    }
    traps.sort();
    let mut p = std::process::Command::new(env!("CARGO_BIN_EXE_hoistsim"))
        .arg("scenario")
        .arg(repo("config/scenarios/normal-trip.toml"))
        .args(["--realtime", "--port", "0"])
        .env("TMPDIR", tmp.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the controller is driving the trip (the plant's log says the commander
    // took authority), then kill -9.
    let err = std::io::BufReader::new(p.stderr.take().unwrap());
    let mut seen = Vec::new();
    for line in err.lines() {
        let line = line.unwrap();
        let commanding = line.contains("now holds command authority");
        seen.push(line);
        if commanding {
            break;
        }
    }
    assert!(
        seen.iter()
            .any(|l| l.contains("now holds command authority")),
        "{seen:?}"
    );
    assert!(trapped.contains(&p.id()), "the trap missed pid {}", p.id());
    let untouched = |when: &str| {
        let mut names: Vec<String> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert!(
            names == traps,
            "{when}: something was written under the temp dir"
        );
        for t in &traps {
            let inside = std::fs::read_dir(tmp.path().join(t)).unwrap().count();
            let l = tmp.path().join(t).join("controller-config.toml");
            assert!(
                inside == 1 && l.symlink_metadata().unwrap().file_type().is_symlink(),
                "{when}: {t}"
            );
        }
        assert_eq!(
            std::fs::read_to_string(&victim).unwrap(),
            "root's file\n",
            "{when}: written through a planted link"
        );
    };
    untouched("while running");
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(p.id() as i32, libc::SIGKILL) };
    let _ = p.wait();
    untouched("after kill -9");
}
