//! Bit-identical traces across refactors of the plant: every shipped config through the batch
//! path with every rope model, through the hoist layer in closed loop with the reference
//! controller, and every rehearsal of the library, fingerprinted (FNV-1a 64 of the trace
//! text) and compared with `tests/golden/plant_traces.txt`. A change that alters physics on
//! purpose regenerates the file (`HOISTSIM_BLESS=1 cargo test --release --test plant plant_golden`)
//! and says why in its commit.

use crate::common;

use common::repo;
use hoistsim::config::{Config, RopeModelKind};
use hoistsim::provenance::fnv64;
use hoistsim::record::trace;
use std::collections::BTreeMap;

const GOLDEN: &str = "tests/golden/plant_traces.txt";

fn configs() -> Vec<(String, Config)> {
    let mut v: Vec<(String, Config)> = std::fs::read_dir(repo("config"))
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension().is_some_and(|x| x == "toml")).then(|| {
                (
                    p.file_name().unwrap().to_string_lossy().to_string(),
                    Config::load(&p).unwrap(),
                )
            })
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

fn batch_trace(cfg: &Config) -> String {
    let model = hoistsim::model::build(cfg);
    let r = hoistsim::sim::run_trip(&model, cfg.sim.settle_s, cfg.sim.trace_every, |_, _| {});
    let mut w = Vec::new();
    trace::write_trace(&mut w, &r.trace, r.initial_mechanical_j).unwrap();
    String::from_utf8(w).unwrap()
}

fn fingerprints() -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let dir = tempfile::tempdir().unwrap();
    for (name, cfg) in configs() {
        // Every model of the registry, at its reference resolution.
        for &kind in RopeModelKind::ALL {
            let res = kind.reference_resolution();
            let mut c = cfg.clone();
            c.sim.settle_s = 1.0;
            // A shaft on a set of head ropes is the lumped chain's alone (the others refuse it).
            let Some(c) = common::with_model_checked(c, kind, res) else {
                assert!(
                    cfg.hoist_rope.ropes_per_side > 1,
                    "{name} refuses {}",
                    kind.name()
                );
                continue;
            };
            m.insert(
                format!("batch {name} {}", kind.name()),
                format!("{:016x}", fnv64(batch_trace(&c).as_bytes())),
            );
        }
        // The hoist layer in closed loop (actuators, traction, sensors, supervision).
        let rec = dir.path().join(format!("fast-{name}"));
        let text = toml::to_string(&cfg).unwrap();
        hoistsim::app::run::run_fast(&cfg, &text, Some(&rec), false, 500).unwrap();
        let t = std::fs::read_to_string(rec.join("trace.csv")).unwrap();
        m.insert(
            format!("hoist {name}"),
            format!("{:016x}", fnv64(t.as_bytes())),
        );
    }
    let mut names: Vec<_> = std::fs::read_dir(repo("config/scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    names.sort();
    for p in names {
        let (s, cfg, _) = hoistsim::app::scenario::load(&p, None).unwrap();
        let rec = dir
            .path()
            .join(p.file_stem().unwrap().to_string_lossy().to_string());
        hoistsim::scenario::runner::run(&s, &cfg, Some(&rec), false).unwrap();
        let t = std::fs::read_to_string(rec.join("trace.csv")).unwrap();
        m.insert(
            format!("scenario {}", p.file_name().unwrap().to_string_lossy()),
            format!("{:016x}", fnv64(t.as_bytes())),
        );
    }
    m
}

#[test]
fn every_shipped_config_and_rehearsal_gives_the_golden_trace() {
    let got = fingerprints();
    let text: String = got.iter().map(|(k, v)| format!("{v} {k}\n")).collect();
    if std::env::var_os("HOISTSIM_BLESS").is_some() {
        std::fs::create_dir_all(repo("tests/golden")).unwrap();
        std::fs::write(repo(GOLDEN), &text).unwrap();
        return;
    }
    let want = std::fs::read_to_string(repo(GOLDEN)).expect("tests/golden/plant_traces.txt");
    let want: BTreeMap<String, String> = want
        .lines()
        .filter_map(|l| {
            l.split_once(' ')
                .map(|(h, k)| (k.to_string(), h.to_string()))
        })
        .collect();
    let new: Vec<&String> = got.keys().filter(|k| !want.contains_key(*k)).collect();
    assert!(
        new.is_empty(),
        "runs without a golden fingerprint (a new model or config): {new:?}; check them, then bless (HOISTSIM_BLESS=1 cargo test --release --test plant plant_golden) and commit the file"
    );
    let differ: Vec<&String> = got.keys().filter(|k| want.get(*k) != got.get(*k)).collect();
    assert!(
        differ.is_empty() && want.len() == got.len(),
        "traces differ from the golden fingerprints: {differ:?}"
    );
}
