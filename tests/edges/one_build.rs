//! The README's two commands share one build: `cargo build --release` and then `cargo test
//! --release` compile no dependency twice. Cargo compiles a crate again when the test build
//! resolves it with other features (dev-dependencies unify theirs into the crates they share
//! with the binary), so the check is that every crate of the normal build has the same
//! feature set in the test build.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

fn features(edges: &str) -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "tree",
            "--workspace",
            "--offline",
            "--locked",
            "--prefix",
            "none",
        ])
        .args(["-e", edges, "-f", "{p} {f}"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut m: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let line = line.replace(" (*)", "");
        let mut it = line.split(' ');
        let (Some(name), Some(version)) = (it.next(), it.next()) else {
            continue;
        };
        let rest: Vec<&str> = it.filter(|w| !w.starts_with('(')).collect();
        let f = m.entry(format!("{name} {version}")).or_default();
        if let Some(list) = rest.last() {
            f.extend(
                list.split(',')
                    .filter(|x| !x.is_empty())
                    .map(str::to_string),
            );
        }
    }
    m
}

#[test]
fn the_test_build_resolves_every_dependency_of_the_binary_with_the_same_features() {
    let normal = features("normal,build");
    let test = features("normal,build,dev");
    let differ: Vec<String> = normal
        .iter()
        .filter_map(|(k, f)| {
            let g = test.get(k)?;
            (f != g).then(|| {
                format!(
                    "{k}: the test build adds {:?}",
                    g.difference(f).collect::<Vec<_>>()
                )
            })
        })
        .collect();
    assert!(
        differ.is_empty(),
        "these dependencies would be compiled twice (once for `cargo build`, once for `cargo test`); request the features in [dependencies]:\n{}",
        differ.join("\n")
    );
    assert!(
        normal.len() > 100,
        "{} crates: cargo tree did not list the build",
        normal.len()
    );
}

/// The build script's own record of what it watches (`target/<profile>/build/hoistsim-*/output`
/// of this very build): never `.git/index`, which every `git status` rewrites, so that a
/// `git status` or an IDE refresh does not rebuild the library and every test binary.
#[test]
fn the_build_script_does_not_watch_the_git_index() {
    // This test binary is target/<profile>/deps/one_build-HASH.
    let exe = std::env::current_exe().expect("the test's own path");
    let profile = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>");
    let mut outputs: Vec<(std::time::SystemTime, std::path::PathBuf)> = Vec::new();
    for e in std::fs::read_dir(profile.join("build")).expect("target/<profile>/build") {
        let p = e.expect("entry").path();
        let name = p
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let out = p.join("output");
        if name.starts_with("hoistsim-") && !name.starts_with("hoistsim-fmu") && out.exists() {
            let t = std::fs::metadata(&out)
                .and_then(|m| m.modified())
                .expect("mtime");
            outputs.push((t, out));
        }
    }
    outputs.sort();
    let (_, newest) = outputs.last().expect("the hoistsim build script's output");
    let text = std::fs::read_to_string(newest).expect("readable");
    let watched: Vec<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix("cargo:rerun-if-changed="))
        .collect();
    assert!(
        watched.contains(&"src"),
        "the build script must watch src (the dirty mark), it watches {watched:?}"
    );
    let in_git = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(".git")
        .exists();
    assert!(
        !in_git || watched.iter().any(|w| w.ends_with("HEAD")),
        "the build script must watch HEAD (the commit), it watches {watched:?}"
    );
    let index: Vec<&&str> = watched.iter().filter(|w| w.ends_with("index")).collect();
    assert!(index.is_empty(), "the build script watches {index:?}");
}
