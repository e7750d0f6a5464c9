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
