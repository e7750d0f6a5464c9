//! Convergence in segments, time step and modes; cross-model agreement; determinism.

mod common;

use common::*;
use hoistsim::config::RopeModelKind::{self, *};
use hoistsim::record::trace;
use hoistsim::sim::{run_trip, Summary};

fn trip(rope: RopeModelKind, res: usize, dt: f64, case: &str) -> Summary {
    let mut c = with_model(config(case), rope, res);
    c.sim.dt_s = dt;
    let r = run_trip(&hoistsim::model::build(&c), 2.0, 1000, |_, _| {});
    assert!(
        r.summary.fault.is_none(),
        "{rope:?} {res}: {:?}",
        r.summary.fault
    );
    r.summary
}

fn key(s: &Summary) -> [f64; 3] {
    let b = &s.branch[0];
    [
        b.max_elongation_m,
        b.max_swing.amplitude_m,
        b.max_elongation_t_s,
    ]
}

#[test]
fn lumped_converges_in_segments_and_time_step() {
    // Damped case 2 (eta = 1 ms): the physically meaningful configuration.
    let runs: Vec<[f64; 3]> = [25, 50, 100, 200]
        .iter()
        .map(|&n| key(&trip(Lumped, n, 1e-3, "paper-case2-damped.toml")))
        .collect();
    let d = |a: &[f64; 3], b: &[f64; 3]| (a[0] - b[0]).abs().max((a[1] - b[1]).abs());
    let diffs: Vec<f64> = runs.windows(2).map(|w| d(&w[0], &w[1])).collect();
    assert!(
        diffs.iter().all(|x| *x < 2e-3),
        "segment refinement changes max elongation/swing by {diffs:?} m"
    );
    assert!(
        diffs[2] <= diffs[0] + 1e-6,
        "differences shrink with n: {diffs:?}"
    );
    let half = key(&trip(Lumped, 100, 5e-4, "paper-case2-damped.toml"));
    assert!(
        d(&runs[2], &half) < 1e-3,
        "dt halving: {:?} vs {half:?}",
        runs[2]
    );
    assert!((runs[2][2] - half[2]).abs() < 2e-3);
}

#[test]
fn galerkin_approaches_lumped_as_modes_grow() {
    let reference = key(&trip(Lumped, 200, 1e-3, "paper-case1.toml"));
    let err = |rope, n| {
        let k = key(&trip(rope, n, 1e-3, "paper-case1.toml"));
        (k[0] - reference[0]).abs()
    };
    let sine: Vec<f64> = [1, 3, 5].iter().map(|&n| err(Galerkin, n)).collect();
    assert!(
        sine[0] > sine[1] && sine[1] > sine[2],
        "sine basis errors {sine:?}"
    );
    assert!(
        sine[0] > 0.5,
        "the paper's N = 1 misses the max elongation by {} m",
        sine[0]
    );
    // the static-corrected basis agrees with the lumped model within a millimetre from N = 1
    for n in [1, 2, 3] {
        let e = err(GalerkinSc, n);
        assert!(e < 1e-3, "galerkin-sc N={n}: {e} m");
    }
}

#[test]
fn same_config_gives_a_bit_identical_trace() {
    for (rope, res) in [(Lumped, 50), (Galerkin, 3), (GalerkinSc, 2), (Massless, 0)] {
        let c = with_model(config("paper-case2-damped.toml"), rope, res);
        let m = hoistsim::model::build(&c);
        let a = run_trip(&m, 1.0, 7, |_, _| {});
        let b = run_trip(&hoistsim::model::build(&c), 1.0, 7, |_, _| {});
        assert_eq!(a.trace.len(), b.trace.len());
        let (mut ta, mut tb) = (Vec::new(), Vec::new());
        trace::write_trace(&mut ta, &a.trace, a.initial_mechanical_j).unwrap();
        trace::write_trace(&mut tb, &b.trace, b.initial_mechanical_j).unwrap();
        assert!(ta == tb, "{rope:?}: traces differ");
        // bitwise, not only as printed
        for (x, y) in a.trace.iter().zip(&b.trace) {
            assert_eq!(
                x.branch[0].elongation_m.to_bits(),
                y.branch[0].elongation_m.to_bits()
            );
            assert_eq!(x.drive_torque_nm.to_bits(), y.drive_torque_nm.to_bits());
        }
    }
}
