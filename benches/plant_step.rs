//! Cost of one plant tick (1 ms of simulated time) per rope model, and the real-time factor
//! of a whole case-1 trip. Measured mid-trip (cruise, branch lengths ~ 480 m) and at the
//! short-branch end where the Galerkin model needs its most sub-steps.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use hoistsim::config::{Config, RopeModelKind};
use hoistsim::plant::{step, Input, Model, State};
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

/// A state `seconds` into the prescribed trip.
fn state_at(m: &Model, seconds: f64) -> State {
    let mut st = m.initial_state();
    for _ in 0..(seconds / m.dt_s) as usize {
        step(m, &mut st, &Input::prescribed()).expect("steps");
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
        let m = Model::new(&config(rope, res));
        for (phase, t) in [("mid-trip", 55.0), ("short-branch", 108.0)] {
            let base = state_at(&m, t);
            g.bench_with_input(BenchmarkId::new(name, phase), &base, |b, base| {
                let mut st = base.clone();
                let input = Input::torque(base.out.drive_torque_nm);
                b.iter(|| {
                    // torque mode as in the HIL loop; restart if a run-away hits the limits
                    if step(&m, &mut st, black_box(&input)).is_err() {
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
        let m = Model::new(&config(rope, res));
        g.bench_function(name, |b| {
            b.iter(|| hoistsim::sim::run_trip(&m, 0.0, 1000, |_, _| {}))
        });
    }
    g.finish();
}

/// The whole hoist layer around the rope model (actuators, slip check, sensors with seeded
/// noise, supervision) on the same mid-trip state: what a HIL tick costs beyond the rope.
fn hoist_tick(c: &mut Criterion) {
    use hoistsim::plant::hoist::{self, Hoist, HoistState};
    let mut g = c.benchmark_group("hoist_tick_1ms");
    for &(rope, res, name) in &[
        (RopeModelKind::Galerkin, 3, "galerkin N=3"),
        (RopeModelKind::Lumped, 100, "lumped n=100"),
    ] {
        let cfg = config(rope, res);
        let m = Model::new(&cfg);
        let h = Hoist::new(&cfg, &m);
        let mut base = state_at(&m, 55.0);
        let mut hs0 = HoistState::new(&h, &m, &mut base);
        // Running: brake released, the drive at the torque the trip needs here.
        hs0.act.brake_apply = false;
        hs0.act.brake_level = 0.0;
        hs0.act.drive_nm = base.out.drive_torque_nm;
        hs0.wheel.stuck = false;
        let input = Input::torque(base.out.drive_torque_nm);
        g.bench_function(name, |b| {
            let (mut st, mut hs) = (base.clone(), hs0.clone());
            b.iter(|| {
                if hoist::step(&h, &m, &mut st, &mut hs, black_box(&input)).is_err() {
                    st = base.clone();
                    hs = hs0.clone();
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, plant_tick, whole_trip, hoist_tick);
criterion_main!(benches);
