//! Packages: `cargo install` from the repository gives a working binary; the Debian package
//! (tools/package, cargo-deb) installs, with dpkg, the binary, the FMU library, the DBC and
//! EDS files, the shipped configs, the manual pages and the completions, and the installed
//! binary runs the installed rehearsals and builds an FMU with the installed library.

use crate::common::{repo, succeeds};
use std::path::{Path, PathBuf};
use std::process::Command;

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo("target"))
}

#[test]
#[ignore = "builds and installs a Debian package (cargo-deb, dpkg): tools/test runs it"]
fn the_debian_package_installs_and_its_binary_runs_the_installed_rehearsals() {
    let out = succeeds(
        Command::new("bash").arg(repo("tools/package")),
        "tools/package (cargo-deb)",
    );
    let deb = PathBuf::from(out.lines().last().unwrap().trim());
    assert!(deb.is_file(), "{out}");
    // Installed by dpkg into a private root (an empty package database), as apt would on /.
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    std::fs::create_dir_all(r.join("var/lib/dpkg/updates")).unwrap();
    std::fs::create_dir_all(r.join("var/lib/dpkg/info")).unwrap();
    std::fs::write(r.join("var/lib/dpkg/status"), "").unwrap();
    succeeds(
        Command::new("dpkg")
            .arg(format!("--root={}", r.display()))
            .args([
                "--force-depends",
                "--force-not-root",
                "--force-script-chrootless",
            ])
            .args(["--log=/dev/null", "-i"])
            .arg(&deb),
        "dpkg -i",
    );
    let listed = succeeds(
        Command::new("dpkg")
            .arg(format!("--root={}", r.display()))
            .args(["-L", "hoistsim"]),
        "dpkg -L",
    );
    for f in [
        "/usr/bin/hoistsim",
        "/usr/lib/hoistsim/libhoistsim_fmu.so",
        "/usr/share/hoistsim/can-dbc/hoist.dbc",
        "/usr/share/hoistsim/config/rehearsal-shaft.toml",
        "/usr/share/hoistsim/config/scenarios/normal-trip.toml",
        "/usr/share/hoistsim/config/campaigns/estop-sweep.toml",
        "/usr/share/man/man1/hoistsim.1",
        "/usr/share/man/man1/hoistsim-scenario.1",
        "/usr/share/bash-completion/completions/hoistsim",
        "/usr/share/zsh/vendor-completions/_hoistsim",
        "/usr/share/fish/vendor_completions.d/hoistsim.fish",
    ] {
        assert!(
            listed.lines().any(|l| l == f),
            "{f} not in the package:\n{listed}"
        );
        assert!(r.join(&f[1..]).is_file(), "{f} not installed");
    }
    assert!(
        listed
            .lines()
            .any(|l| l.starts_with("/usr/share/hoistsim/can-dbc/eds/") && l.ends_with(".eds")),
        "no EDS file:\n{listed}"
    );
    let bin = r.join("usr/bin/hoistsim");
    let v = succeeds(
        Command::new(&bin).arg("--version"),
        "the installed --version",
    );
    assert!(v.contains("(commit "), "{v}");
    // The installed shafts and rehearsals, through their relative paths.
    let share = r.join("usr/share/hoistsim/config");
    succeeds(
        Command::new(&bin)
            .arg("check")
            .arg(share.join("paper-case1.toml")),
        "the installed check",
    );
    let s = succeeds(
        Command::new(&bin)
            .arg("scenario")
            .arg(share.join("scenarios/normal-trip.toml")),
        "the installed rehearsal",
    );
    assert!(s.contains("verdict: PASS"), "{s}");
    // The FMU from the installed library (found in ../lib/hoistsim).
    let fmu = root.path().join("shaft.fmu");
    succeeds(
        Command::new(&bin)
            .arg("fmu")
            .arg(share.join("rehearsal-shaft.toml"))
            .arg("--out")
            .arg(&fmu)
            .env_remove("HOISTSIM_FMU_LIBRARY"),
        "the installed fmu",
    );
    assert!(fmu.is_file());
    // The manual page renders; the bash completion knows the commands.
    let man =
        std::fs::read_to_string(r.join("usr/share/man/man1/hoistsim-campaign-merge.1")).unwrap();
    assert!(man.contains(".TH") && man.contains("merge"), "{man}");
    let comp =
        std::fs::read_to_string(r.join("usr/share/bash-completion/completions/hoistsim")).unwrap();
    assert!(
        comp.contains("complete") && comp.contains("scenario"),
        "bash completion"
    );
    if Path::new("/usr/bin/bash").exists() {
        succeeds(
            Command::new("bash").arg("-c").arg(format!(
                "source {} && complete -p hoistsim",
                r.join("usr/share/bash-completion/completions/hoistsim")
                    .display()
            )),
            "sourcing the bash completion",
        );
    }
}

#[test]
#[ignore = "cargo install into a temporary root (reuses this build's artifacts): tools/test runs it"]
fn cargo_install_from_the_repository_gives_a_working_binary() {
    let root = tempfile::tempdir().unwrap();
    succeeds(
        Command::new(env!("CARGO"))
            .args(["install", "--locked", "--offline", "--path"])
            .arg(repo("."))
            .arg("--root")
            .arg(root.path())
            .arg("--target-dir")
            .arg(target_dir()),
        "cargo install --path .",
    );
    let v = succeeds(
        Command::new(root.path().join("bin/hoistsim")).arg("--version"),
        "the installed binary",
    );
    assert!(v.contains("DBC fnv64"), "{v}");
    let c = succeeds(
        Command::new(root.path().join("bin/hoistsim")).args(["completions", "zsh"]),
        "completions zsh",
    );
    assert!(c.contains("#compdef hoistsim"), "{c}");
}
