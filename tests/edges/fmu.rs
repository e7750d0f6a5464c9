//! `hoistsim fmu`: the FMU checked by two importers that share no code with hoistsim. FMPy
//! validates the model description, holds the static equilibrium `hoistsim check` prints, refuses
//! bad calls with a logged rule, and replays a `demo --lockstep` recording's inputs to the
//! recording's trace bit for bit; libcosim (the Open Simulation Platform, through FMI Library)
//! replays the same recording bit for bit too. The scripts are tools/fmu_check.py and
//! tools/fmu_libcosim.py.

use crate::common;

use common::{python_with, repo, stdout_of, succeeds};
use std::path::Path;
use std::process::{Command, Stdio};

fn hoistsim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hoistsim"))
}

fn build_fmu(config: &Path, out: &Path) -> String {
    succeeds(
        hoistsim().arg("fmu").arg(config).arg("--out").arg(out),
        "hoistsim fmu",
    )
}

fn script(py: &str, tool: &str, args: &[&dyn AsRef<std::ffi::OsStr>]) -> String {
    let mut c = Command::new(py);
    c.arg(repo(tool));
    for a in args {
        c.arg(a);
    }
    succeeds(&mut c, tool)
}

#[test]
#[ignore = "needs FMPy, numpy and fmu-manipulation-toolbox (requirements.txt): tools/test runs it"]
fn fmpy_validates_the_fmu_it_holds_the_static_equilibrium_and_refuses_bad_calls() {
    let py = python_with(&["fmpy", "numpy", "fmu_manipulation_toolbox"]);
    let dir = tempfile::tempdir().unwrap();
    let cfg_path = repo("config/paper-case2-damped.toml");
    let check = dir.path().join("check.txt");
    let printed = succeeds(hoistsim().arg("check").arg(&cfg_path), "check");
    std::fs::write(&check, printed).unwrap();
    let cfg = hoistsim::model::load_config(&cfg_path).unwrap();
    // The lumped chain's top spring carries the rope below it, not the half segment at the
    // wheel's node: its wheel tension is below the closed form by rho g (l1 / n) / 2.
    let half_segment_n =
        cfg.hoist_rope.mass_per_length_kg_m * cfg.physics.gravity_m_s2 * cfg.trip.start_depth1_m
            / (2.0 * cfg.model.segments as f64);
    let lumped = dir.path().join("lumped.fmu");
    let text = build_fmu(&cfg_path, &lumped);
    assert!(text.contains("FMI 2.0 co-simulation"), "{text}");
    let out = script(py, "tools/fmu_check.py", &[&"validate", &lumped]);
    assert!(out.contains("validate ok"), "{out}");
    let out = script(
        py,
        "tools/fmu_check.py",
        &[&"static", &lumped, &check, &format!("{half_segment_n}")],
    );
    assert!(out.contains("static ok"), "{out}");
    // The Galerkin model gives the closed-form wheel tension itself: only print rounding.
    let galerkin_cfg = dir.path().join("galerkin.toml");
    let text = std::fs::read_to_string(&cfg_path).unwrap();
    assert!(text.contains("rope = \"lumped\""));
    std::fs::write(
        &galerkin_cfg,
        text.replace("rope = \"lumped\"", "rope = \"galerkin-sc\""),
    )
    .unwrap();
    let galerkin = dir.path().join("galerkin.fmu");
    build_fmu(&galerkin_cfg, &galerkin);
    let out = script(
        py,
        "tools/fmu_check.py",
        &[&"static", &galerkin, &check, &"0"],
    );
    assert!(out.contains("static ok"), "{out}");
    let out = script(py, "tools/fmu_check.py", &[&"refusals", &lumped]);
    assert!(out.contains("refusals ok"), "{out}");
    // Any start time, steps off the tick grid, a stop time off every grid.
    let out = script(py, "tools/fmu_check.py", &[&"offgrid", &lumped]);
    assert!(out.contains("offgrid ok"), "{out}");
    // The fault inputs, driven by FMPy as inputs.
    let out = script(py, "tools/fmu_check.py", &[&"faults", &lumped]);
    assert!(out.contains("faults ok"), "{out}");
    // FMI 3.0 beside 2.0: the same plant through the other standard.
    let fmu3 = dir.path().join("lumped3.fmu");
    let said = succeeds(
        hoistsim()
            .arg("fmu")
            .arg(&cfg_path)
            .args(["--fmi-version", "3", "--out"])
            .arg(&fmu3),
        "hoistsim fmu --fmi-version 3",
    );
    assert!(said.contains("FMI 3.0 co-simulation"), "{said}");
    let out = script(py, "tools/fmu_check.py", &[&"fmi3", &lumped, &fmu3]);
    assert!(out.contains("fmi3 ok"), "{out}");
    // fmu-manipulation-toolbox's conformity and semantic checks, both versions.
    let fmutool = Path::new(py).with_file_name("fmutool");
    for (f, v) in [(&lumped, "2"), (&fmu3, "3")] {
        let o = Command::new(&fmutool)
            .arg("-input")
            .arg(f)
            .arg("-check")
            .output()
            .expect("fmutool (pip install fmu-manipulation-toolbox, requirements.txt)");
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            o.status.success()
                && text.contains(&format!("No semantic error against the FMI-{v} standard"))
                && !text.contains("ERROR"),
            "fmutool -check, FMI {v}: {text}"
        );
    }
}

/// The portable FMU (tools/fmu-portable): its Linux library asks for no glibc symbol newer
/// than 2.17 and its Windows library imports only Windows' own DLLs (the script refuses
/// otherwise); FMPy validates it and its refusals and off-grid steps hold; and the same C
/// importer (tools/fmu_native_check.c, built with zig cc for both) gets the same outputs, bit
/// for bit, from binaries/linux64/hoistsim.so and from binaries/win64/hoistsim.dll under wine.
#[test]
#[ignore = "needs ziglang and cargo-zigbuild (requirements.txt), rustup's x86_64-pc-windows-gnu, binutils and wine: tools/test runs it"]
fn a_portable_fmu_loads_on_old_glibc_and_on_windows_and_steps_the_same() {
    let py = python_with(&["fmpy", "numpy", "ziglang"]);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fmu = d.join("portable.fmu");
    let said = succeeds(
        Command::new(repo("tools/fmu-portable"))
            .arg(repo("config/paper-case2-damped.toml"))
            .arg(&fmu),
        "tools/fmu-portable",
    );
    assert!(
        said.contains("(target 2.17)") && said.contains("win64 library imports only"),
        "{said}"
    );
    for check in ["validate", "refusals", "offgrid"] {
        let out = script(py, "tools/fmu_check.py", &[&check, &fmu]);
        assert!(out.contains(&format!("{check} ok")), "{out}");
    }
    let x = d.join("x");
    succeeds(
        Command::new(py)
            .args([
                "-c",
                "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])",
            ])
            .arg(&fmu)
            .arg(&x),
        "unzip the FMU",
    );
    let md = std::fs::read_to_string(x.join("modelDescription.xml")).unwrap();
    let guid = md
        .split("guid=\"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .unwrap()
        .to_string();
    let zig = |args: &[&dyn AsRef<std::ffi::OsStr>], what: &str| {
        let mut c = Command::new(py);
        c.args(["-m", "ziglang", "cc", "-O1"]);
        for a in args {
            c.arg(a);
        }
        succeeds(&mut c, what);
    };
    let src = repo("tools/fmu_native_check.c");
    let (linux_exe, win_exe) = (d.join("check-linux"), d.join("check.exe"));
    zig(&[&src, &"-ldl", &"-o", &linux_exe], "zig cc (Linux)");
    zig(
        &[&"-target", &"x86_64-windows-gnu", &src, &"-o", &win_exe],
        "zig cc (Windows)",
    );
    // wine 8 has no bcryptprimitives.dll (Windows 10 does): a shim beside the program.
    zig(
        &[
            &"-shared",
            &"-target",
            &"x86_64-windows-gnu",
            &repo("tools/wine_bcryptprimitives.c"),
            &"-lbcrypt",
            &"-o",
            &d.join("bcryptprimitives.dll"),
        ],
        "zig cc (the wine shim)",
    );
    let uri = |p: &Path| format!("file://{}", p.display());
    let on_linux = succeeds(
        Command::new(&linux_exe)
            .arg(x.join("binaries/linux64/hoistsim.so"))
            .arg(&guid)
            .arg(uri(&x.join("resources"))),
        "the C importer on Linux",
    );
    let win = |p: &Path| format!("Z:{}", p.display()).replace('/', "\\");
    let on_windows = succeeds(
        Command::new("wine")
            .env("WINEDEBUG", "-all")
            .arg(&win_exe)
            .arg(win(&x.join("binaries/win64/hoistsim.dll")))
            .arg(&guid)
            .arg(format!("file:///Z:{}", x.join("resources").display())),
        "the C importer on Windows (wine; apt-get install wine64)",
    );
    let values = |s: &str| -> Vec<f64> {
        s.lines()
            .last()
            .unwrap_or("")
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let (a, b) = (values(&on_linux), values(&on_windows));
    assert_eq!(a.len(), 4, "{on_linux}");
    assert_eq!(a[0], 1.0, "1000 steps of 1 ms: {on_linux}");
    assert!(a[3] != 0.0, "the drive moved the drum: {on_linux}");
    assert_eq!(
        a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        "linux64 {on_linux} vs win64 {on_windows}"
    );
}

/// Where glibc is 2.31 (a Debian 11 root, tools/oldglibc-root; chroot), the portable FMU's
/// Linux library loads and steps, with the same outputs as on this host, and the library of
/// a plain `cargo build` does not (it asks for a newer glibc): the reason the portable build
/// exists, shown on a real older glibc rather than read from symbol versions alone.
#[test]
#[ignore = "needs root (debootstrap, chroot), ziglang and cargo-zigbuild: tools/test runs it as root"]
fn the_portable_fmu_loads_on_glibc_2_31_and_the_default_build_does_not() {
    // SAFETY: geteuid has no preconditions.
    assert!(
        unsafe { libc::geteuid() } == 0,
        "NOT RUN: this test builds and enters a chroot and needs root (tools/test as root)"
    );
    let py = python_with(&["ziglang"]);
    let old_root = std::path::PathBuf::from(
        stdout_of(
            &mut Command::new(repo("tools/oldglibc-root")),
            "tools/oldglibc-root",
        )
        .trim(),
    );
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (portable, plain) = (d.join("portable.fmu"), d.join("plain.fmu"));
    let cfg = repo("config/paper-case2-damped.toml");
    succeeds(
        Command::new(repo("tools/fmu-portable"))
            .arg(&cfg)
            .arg(&portable),
        "tools/fmu-portable",
    );
    build_fmu(&cfg, &plain);
    // Inside the old root: both FMUs unpacked, and the C importer built for glibc 2.17.
    let inside = tempfile::Builder::new()
        .prefix("hoistsim-fmu-")
        .tempdir_in(old_root.join("tmp"))
        .unwrap();
    let rel = |p: &Path| Path::new("/").join(p.strip_prefix(&old_root).unwrap());
    for (fmu, to) in [(&portable, "portable"), (&plain, "plain")] {
        succeeds(
            Command::new(py)
                .args([
                    "-c",
                    "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])",
                ])
                .arg(fmu)
                .arg(inside.path().join(to)),
            "unzip the FMU",
        );
    }
    let exe = inside.path().join("check");
    succeeds(
        Command::new(py)
            .args([
                "-m",
                "ziglang",
                "cc",
                "-O1",
                "-target",
                "x86_64-linux-gnu.2.17",
            ])
            .arg(repo("tools/fmu_native_check.c"))
            .args(["-ldl", "-o"])
            .arg(&exe),
        "zig cc (glibc 2.17)",
    );
    let guid = |to: &str| {
        let md =
            std::fs::read_to_string(inside.path().join(to).join("modelDescription.xml")).unwrap();
        md.split("guid=\"")
            .nth(1)
            .and_then(|r| r.split('"').next())
            .unwrap()
            .to_string()
    };
    let run = |to: &str| {
        Command::new("chroot")
            .arg(&old_root)
            .arg(rel(&exe))
            .arg(rel(&inside
                .path()
                .join(to)
                .join("binaries/linux64/hoistsim.so")))
            .arg(guid(to))
            .arg(format!(
                "file://{}",
                rel(&inside.path().join(to).join("resources")).display()
            ))
            .output()
            .unwrap()
    };
    let libc_version = Command::new("chroot")
        .arg(&old_root)
        .args(["ldd", "--version"])
        .output()
        .unwrap();
    let libc_version = String::from_utf8_lossy(&libc_version.stdout).to_string();
    assert!(libc_version.contains("2.31"), "{libc_version}");
    let ok = run("portable");
    let said = String::from_utf8_lossy(&ok.stdout).to_string();
    assert!(
        ok.status.success(),
        "the portable library on glibc 2.31: {said}"
    );
    let host = succeeds(
        Command::new(&exe)
            .arg(inside.path().join("portable/binaries/linux64/hoistsim.so"))
            .arg(guid("portable"))
            .arg(format!(
                "file://{}",
                inside.path().join("portable/resources").display()
            )),
        "the same importer on this host",
    );
    assert_eq!(
        said.trim(),
        host.trim(),
        "the same outputs on glibc 2.31 and here"
    );
    let refused = run("plain");
    let why = String::from_utf8_lossy(&refused.stdout).to_string();
    assert!(
        !refused.status.success() && why.contains("GLIBC_2.3"),
        "the default build should not load on glibc 2.31: {why}"
    );
}

#[test]
#[ignore = "needs FMPy and libcosimpy (requirements.txt): tools/test runs it"]
fn two_importers_replay_a_lockstep_demo_to_its_trace_bit_for_bit() {
    let py = python_with(&["fmpy", "libcosimpy"]);
    let dir = tempfile::tempdir().unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let demo = dir.path().join("demo");
    succeeds(
        hoistsim()
            .args(["demo", "--lockstep", "--port", &port.to_string(), "--out"])
            .arg(&demo)
            .stdin(Stdio::null()),
        "demo --lockstep",
    );
    let rec = demo.join("recording");
    let fmu = dir.path().join("demo.fmu");
    build_fmu(&rec.join("config.toml"), &fmu);
    let out = script(py, "tools/fmu_check.py", &[&"replay", &fmu, &rec]);
    assert!(out.contains("replay ok"), "{out}");
    let out = script(py, "tools/fmu_libcosim.py", &[&fmu, &rec]);
    assert!(out.contains("libcosim replay ok"), "{out}");
    assert!(out.contains("libcosim static ok"), "{out}");
}

#[test]
fn the_fmu_is_reproducible_and_bad_inputs_to_the_command_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = repo("config/paper-case1.toml");
    let (a, b) = (dir.path().join("a.fmu"), dir.path().join("b.fmu"));
    build_fmu(&cfg, &a);
    build_fmu(&cfg, &b);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // The config travels byte for byte.
    let zip = std::fs::read(&a).unwrap();
    let text = std::fs::read(&cfg).unwrap();
    assert!(zip.windows(text.len()).any(|w| w == text.as_slice()));
    // A config that does not validate, a library that is not one, a library that is missing.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[drum]\ndiameter_m = -1\n").unwrap();
    let out = hoistsim()
        .arg("fmu")
        .arg(&bad)
        .arg("--out")
        .arg(dir.path().join("x.fmu"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = hoistsim()
        .arg("fmu")
        .arg(&cfg)
        .arg("--library")
        .arg(&cfg)
        .arg("--out")
        .arg(dir.path().join("x.fmu"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not the FMU's shared library"));
    let out = hoistsim()
        .arg("fmu")
        .arg(&cfg)
        .env("HOISTSIM_FMU_LIBRARY", dir.path().join("nowhere.so"))
        .arg("--out")
        .arg(dir.path().join("x.fmu"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nowhere.so"));
    assert!(!dir.path().join("x.fmu").exists());
}

mod any_call_sequence {
    //! Whatever an importer calls, in whatever order, with whatever values: no panic, a
    //! refused set leaves the value as it was, the plant's time stays on its tick grid.
    use hoistsim::fmu::{Instance, Kind, VARIABLES};
    use proptest::prelude::*;

    #[derive(Debug, Clone)]
    enum Call {
        SetReal(u32, f64),
        SetBoolean(u32, bool),
        Enter,
        Exit,
        Step(f64, f64),
        Terminate,
        Reset,
        SaveRestore,
        GetAll,
    }

    fn vr() -> impl Strategy<Value = u32> {
        prop_oneof![
            (0..VARIABLES.len()).prop_map(|i| VARIABLES[i].vr),
            any::<u32>(),
        ]
    }

    fn real() -> impl Strategy<Value = f64> {
        prop_oneof![
            -5e6..5e6f64,
            0.0..1e5f64,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(-1.0),
            Just(0.0),
            any::<f64>(),
        ]
    }

    fn call() -> impl Strategy<Value = Call> {
        prop_oneof![
            (vr(), real()).prop_map(|(v, x)| Call::SetReal(v, x)),
            (vr(), any::<bool>()).prop_map(|(v, b)| Call::SetBoolean(v, b)),
            Just(Call::Enter),
            Just(Call::Exit),
            (
                prop_oneof![Just(0.0), -1.0..1.0f64, Just(f64::NAN)],
                prop_oneof![
                    (1u32..50).prop_map(|n| n as f64 * 1e-3),
                    -1.0..1.0f64,
                    Just(1e12),
                    Just(f64::NAN)
                ]
            )
                .prop_map(|(dt, h)| Call::Step(dt, h)),
            Just(Call::Terminate),
            Just(Call::Reset),
            Just(Call::SaveRestore),
            Just(Call::GetAll),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]
        #[test]
        fn no_call_sequence_panics_or_corrupts(calls in proptest::collection::vec(call(), 1..40)) {
            let text = std::fs::read_to_string(super::repo("config/paper-case2-damped.toml")).unwrap();
            let mut i = Instance::new(&text).unwrap();
            let dt = i.dt_s();
            let t_s_vr = 100; // the trace outputs from value reference 100 on, t_s first (README)
            for c in calls {
                match c {
                    Call::SetReal(v, x) => {
                        let before = i.get_real(v).ok();
                        if i.set_real(v, x).is_err() {
                            let after = i.get_real(v).ok();
                            prop_assert_eq!(
                                before.map(f64::to_bits),
                                after.map(f64::to_bits),
                                "a refused set of {} changed it", v
                            );
                        }
                    }
                    Call::SetBoolean(v, b) => {
                        let _ = i.set_boolean(v, b);
                    }
                    Call::Enter => {
                        let _ = i.enter_initialization();
                    }
                    Call::Exit => {
                        let _ = i.exit_initialization();
                    }
                    Call::Step(offset, h) => {
                        let t = i.time_s() + offset;
                        let _ = i.do_step(t, h);
                    }
                    Call::Terminate => {
                        let _ = i.terminate();
                    }
                    Call::Reset => i.reset(),
                    Call::SaveRestore => {
                        if let Ok(s) = i.save() {
                            let _ = i.restore(&s);
                        }
                    }
                    Call::GetAll => {
                        for v in VARIABLES.iter() {
                            let _ = match v.kind {
                                Kind::Real => i.get_real(v.vr).map(|_| ()),
                                Kind::Integer => i.get_integer(v.vr).map(|_| ()),
                                Kind::Boolean => i.get_boolean(v.vr).map(|_| ()),
                            };
                        }
                    }
                }
                // The communication point is where the steps got to; the plant's own time is
                // on the tick grid, at most one tick behind it.
                let t = i.time_s();
                prop_assert!(t.is_finite() && t >= 0.0);
                if let Ok(plant_t) = i.get_real(t_s_vr) {
                    let ticks = plant_t / dt;
                    prop_assert!((ticks - ticks.round()).abs() < 1e-6, "plant t = {} off the tick grid", plant_t);
                    prop_assert!(
                        plant_t <= t + 1e-6 * dt && t - plant_t < dt * (1.0 + 1e-6),
                        "plant t = {} vs communication point {}", plant_t, t
                    );
                }
            }
        }
    }
}
