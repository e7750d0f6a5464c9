//! Cost of one plant tick (1 ms of simulated time) per rope model, and the real-time factor
//! of a whole case-1 trip. Measured mid-trip (cruise, branch lengths ~ 480 m) and at the
//! short-branch end where the Galerkin model needs its most sub-steps.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use hoistsim::config::{Config, LumpedIntegrator, RopeModelKind};
use hoistsim::plant::{rope, step, Data, Input, Model};
use std::hint::black_box;
use std::path::PathBuf;

fn config(rope: RopeModelKind, res: usize) -> Config {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/paper-case1.toml");
    let mut c = Config::load(&p).expect("config");
    c.model.rope = rope;
    c.model.modes = res.max(1);
    c.model.segments = res.max(2);
    c
}

/// A rope-layer state `seconds` into the prescribed trip.
fn state_at(m: &Model, seconds: f64) -> Data {
    let mut st = Data::rope_at_rest(m);
    for _ in 0..(seconds / m.dt_s) as usize {
        rope::step(m, &m.params, &mut st, &Input::prescribed()).expect("steps");
    }
    st
}

const MODELS: &[(RopeModelKind, usize, &str)] = &[
    (RopeModelKind::Galerkin, 1, "galerkin N=1"),
    (RopeModelKind::Galerkin, 3, "galerkin N=3"),
    (RopeModelKind::Galerkin, 5, "galerkin N=5"),
    (RopeModelKind::GalerkinSc, 3, "galerkin-sc N=3"),
    (RopeModelKind::Lumped, 50, "lumped n=50"),
    (RopeModelKind::Lumped, 100, "lumped n=100"),
    (RopeModelKind::Lumped, 200, "lumped n=200"),
    (RopeModelKind::Massless, 0, "massless"),
];

fn plant_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant_tick_1ms");
    for &(rope, res, name) in MODELS {
        let m = hoistsim::model::build(&config(rope, res));
        for (phase, t) in [("mid-trip", 55.0), ("short-branch", 108.0)] {
            let base = state_at(&m, t);
            g.bench_with_input(BenchmarkId::new(name, phase), &base, |b, base| {
                let mut st = base.clone();
                let input = Input::torque(base.out.drive_torque_nm);
                b.iter(|| {
                    // torque mode as in the HIL loop; restart if a run-away hits the limits
                    if rope::step(&m, &m.params, &mut st, black_box(&input)).is_err() {
                        st = base.clone();
                    }
                })
            });
        }
    }
    g.finish();
}

fn whole_trip(c: &mut Criterion) {
    let mut g = c.benchmark_group("case1_trip");
    g.sample_size(10);
    for &(rope, res, name) in &[
        (RopeModelKind::Galerkin, 3, "galerkin N=3"),
        (RopeModelKind::Lumped, 100, "lumped n=100"),
    ] {
        let m = hoistsim::model::build(&config(rope, res));
        g.bench_function(name, |b| {
            b.iter(|| hoistsim::sim::run_trip(&m, 0.0, 1000, |_, _| {}))
        });
    }
    g.finish();
}

/// The whole hoist layer around the rope model (actuators, slip check, sensors with seeded
/// noise, supervision) on the same mid-trip state: what a HIL tick costs beyond the rope.
fn hoist_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("hoist_tick_1ms");
    for &(rope, res, name) in &[
        (RopeModelKind::Galerkin, 3, "galerkin N=3"),
        (RopeModelKind::Lumped, 100, "lumped n=100"),
    ] {
        let cfg = config(rope, res);
        let m = hoistsim::model::build(&cfg);
        let mut base = state_at(&m, 55.0);
        hoistsim::plant::hoist::start(&m, &mut base);
        // Running: brake released, the drive at the torque the trip needs here.
        let drive_nm = base.out.drive_torque_nm;
        let h = &mut base.hoist;
        h.act.brake_apply = false;
        h.act.brake_level = 0.0;
        h.act.drive_nm = drive_nm;
        h.wheel.body.stuck = false;
        let input = Input::torque(drive_nm);
        g.bench_function(name, |b| {
            let mut st = base.clone();
            b.iter(|| {
                if step(&m, &mut st, black_box(&input)).is_err() {
                    st = base.clone();
                }
            })
        });
    }
    g.finish();
}

/// The fidelity chain as the speed work measures it: lumped n = 100, 400, 800 at eta = 1 ms
/// and 5 ms (case 2's shaft), each integrator (`model.integrator`), and galerkin-sc N = 3,
/// one 1 ms tick at cruise (t = 15 s).
fn fidelity_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("fidelity_tick_1ms");
    let case2 = |eta: f64| {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/paper-case2-damped.toml");
        let mut c = Config::load(&p).expect("config");
        c.hoist_rope.damping_time_s = eta;
        c
    };
    let mut runs = Vec::new();
    for eta in [1e-3, 5e-3] {
        for n in [100, 400, 800] {
            for integ in [
                LumpedIntegrator::Explicit,
                LumpedIntegrator::Imex,
                LumpedIntegrator::Auto,
            ] {
                let mut c = case2(eta);
                c.model.rope = RopeModelKind::Lumped;
                c.model.segments = n;
                c.model.integrator = integ;
                runs.push((
                    format!("lumped n={n} eta={}ms {}", eta * 1e3, integ.name()),
                    c,
                ));
            }
        }
        let mut c = case2(eta);
        c.model.rope = RopeModelKind::GalerkinSc;
        c.model.modes = 3;
        runs.push((format!("galerkin-sc N=3 eta={}ms", eta * 1e3), c));
    }
    for (name, cfg) in runs {
        let m = hoistsim::model::build(&cfg);
        let base = state_at(&m, 15.0);
        g.bench_function(&name, |b| {
            let mut st = base.clone();
            let input = Input::torque(base.out.drive_torque_nm);
            b.iter(|| {
                if rope::step(&m, &m.params, &mut st, black_box(&input)).is_err() {
                    st = base.clone();
                }
            })
        });
    }
    g.finish();
}

/// A set of head ropes (`hoist_rope.ropes_per_side`): case 2's shaft (eta = 1 ms, lumped
/// n = 100) as 1, 2, 4 and 8 identical ropes per side, one 1 ms tick at cruise (t = 55 s). The
/// step's cost should grow linearly with the ropes (issue 26: 4 ropes at most 4.5x one).
fn rope_set_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("rope_set_tick_1ms");
    for k in [1usize, 2, 4, 8] {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/paper-case2-damped.toml");
        let mut cfg = Config::load(&p).expect("config");
        let r = &mut cfg.hoist_rope;
        r.ropes_per_side = k;
        r.axial_stiffness_n /= k as f64;
        r.mass_per_length_kg_m /= k as f64;
        r.breaking_strength_n /= k as f64;
        let m = hoistsim::model::build(&cfg);
        let base = state_at(&m, 55.0);
        g.bench_function(format!("lumped n=100 ropes={k}"), |b| {
            let mut st = base.clone();
            let input = Input::torque(base.out.drive_torque_nm);
            b.iter(|| {
                if rope::step(&m, &m.params, &mut st, black_box(&input)).is_err() {
                    st = base.clone();
                }
            })
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    plant_tick,
    whole_trip,
    hoist_tick,
    fidelity_tick,
    rope_set_tick
);
criterion_main!(benches);
