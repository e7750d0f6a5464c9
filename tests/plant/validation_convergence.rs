//! Convergence in segments, time step and modes; cross-model agreement; determinism.

use crate::common;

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
        b.dynamic_swing.amplitude_m,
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

/// Tensions from every model at rest: the Galerkin models recover the wheel tension from the
/// equilibrium of the whole branch, so even one mode gives the closed form (the modal strain
/// at the wheel gave the mean tension, 622.6 kN instead of 658.5 kN, at N = 1).
#[test]
fn every_model_gives_the_static_tension_at_rest() {
    let c = config("paper-case1.toml");
    let p = hoistsim::model::params(&c);
    for (rope, res) in [
        (Lumped, 200),
        (Galerkin, 1),
        (Galerkin, 3),
        (GalerkinSc, 1),
        (GalerkinSc, 3),
        (Massless, 0),
    ] {
        let m = hoistsim::model::build(&with_model(c.clone(), rope, res));
        let o = hoistsim::plant::Data::rope_at_rest(&m).out;
        for b in 0..2 {
            let l = p.l0_m[b];
            let wheel = p.static_tension_drum_n(b, l);
            let cabin = p.g_m_s2 * p.end_mass_kg(b, l);
            let (tw, tc) = (o.branch[b].tension_drum_n, o.branch[b].tension_cabin_n);
            // The lumped chain's top element carries all but half its own weight (0.06 %).
            let tol = if rope == Lumped { 1e-3 } else { 1e-9 };
            assert!(
                ((tw - wheel) / wheel).abs() < tol,
                "{rope:?} {res} branch {b}: wheel {tw} N, closed form {wheel} N"
            );
            assert!(
                ((tc - cabin) / cabin).abs() < tol,
                "{rope:?} {res} branch {b}: cabin {tc} N, closed form {cabin} N"
            );
        }
    }
}

/// Through the trips, on 20 ms means (see `app::paper::tension_deviation`), the converged
/// Galerkin model's tensions at both ends of both branches stay within 1 % of the static
/// tension of lumped n = 200's. Case 1 is undamped: its start-up oscillation never decays,
/// and N = 3 and n = 200 drift apart in phase late in the trip (2.8 % at 90 s; converged
/// runs, galerkin-sc N = 10 against lumped n = 800, stay within 0.5 % up to the first slack
/// rope at 101 s, see docs/validation.md), so case 1 is compared over its first 60 s.
#[test]
fn converged_models_agree_on_tension_through_the_trips() {
    use hoistsim::app::paper::tension_deviation;
    for (case, until) in [
        ("paper-case1.toml", 60.0),
        ("paper-case2-damped.toml", f64::INFINITY),
        ("paper-case2-damped-5ms.toml", f64::INFINITY),
        ("paper-case3-sine.toml", f64::INFINITY),
    ] {
        let c = config(case);
        let end = hoistsim::model::motion_law(&c.trip).end_time_s();
        let run = |rope, res| {
            let m = hoistsim::model::build(&with_model(c.clone(), rope, res));
            run_trip(&m, 0.0, 5, |_, _| {})
        };
        let reference = run(Lumped, 200);
        let galerkin = run(GalerkinSc, 3);
        for b in 0..2 {
            for (end_name, f) in [
                (
                    "wheel",
                    (|o: &hoistsim::plant::Outputs, b: usize| o.branch[b].tension_drum_n)
                        as fn(&_, usize) -> f64,
                ),
                ("cabin", |o: &hoistsim::plant::Outputs, b: usize| {
                    o.branch[b].tension_cabin_n
                }),
            ] {
                let (d, t) = tension_deviation(&galerkin, &reference, until.min(end), |o| f(o, b));
                assert!(
                    d < 0.01,
                    "{case} branch {} {end_name}: galerkin-sc N=3 differs from lumped n=200 by {:.2} % of the static tension at t = {t:.2} s",
                    b + 1,
                    100.0 * d
                );
            }
        }
    }
}
