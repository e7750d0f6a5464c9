//! Validation against closed forms: static elongation, natural frequency, wave speed.

use crate::common;

use common::*;
use hoistsim::analysis::closed_form::tip_mass_frequency_rad_s;
use hoistsim::config::RopeModelKind::{self, *};
use hoistsim::plant::Input;

fn static_elongation(rope: RopeModelKind, res: usize) -> (f64, f64, f64) {
    let m = hoistsim::model::build(&case1(rope, res));
    let s = hoistsim::plant::Data::rope_at_rest(&m);
    let p = &m.params;
    (
        s.out.branch[0].elongation_m,
        p.static_elongation_m(0, p.l0_m[0]),
        s.out.branch[1].elongation_m,
    )
}

#[test]
fn lumped_static_elongation_matches_the_closed_form_within_0_1_percent() {
    for n in [25, 50, 100, 200, 400] {
        let (u, exact, _) = static_elongation(Lumped, n);
        assert!((u / exact - 1.0).abs() < 1e-3, "n={n}: {u} vs {exact}");
    }
    // and the value itself: (P L + q L^2 / 2) / EA with P = m1 g + g rb l3, L = 930 m
    let (_, exact, _) = static_elongation(Lumped, 100);
    let p = 59500.0 * 9.81 + 9.81 * 10.48 * 30.0;
    let q = 9.81 * 7.86;
    assert!((exact - (p * 930.0 + 0.5 * q * 930.0f64.powi(2)) / 1.5246e8).abs() < 1e-12);
    assert!((exact - 3.79802).abs() < 1e-4, "{exact}");
}

#[test]
fn galerkin_sine_basis_underestimates_static_elongation_and_converges_slowly() {
    let (u1, exact, _) = static_elongation(Galerkin, 1);
    let (u3, _, _) = static_elongation(Galerkin, 3);
    let (u5, _, _) = static_elongation(Galerkin, 5);
    // Sine modes have zero strain at the cabin: N = 1 gives ~8/pi^2 of the tip-load part.
    assert!(
        (u1 / exact - 0.8233).abs() < 2e-3,
        "N=1 ratio {}",
        u1 / exact
    );
    let e = |u: f64| (u / exact - 1.0).abs();
    assert!(e(u1) > e(u3) && e(u3) > e(u5), "{u1} {u3} {u5} vs {exact}");
    // tip-load part: 8/pi^2 * sum_{k<=N} 1/(2k-1)^2 -> 0.960 at N = 5: a 4 % shortfall
    assert!(e(u5) > 0.03 && e(u5) < 0.045, "N=5 error {}", e(u5));
    // The static-corrected basis is exact in the tip elongation with one function.
    let (usc, _, _) = static_elongation(GalerkinSc, 1);
    assert!((usc / exact - 1.0).abs() < 1e-9);
}

#[test]
fn massless_baseline_misses_the_rope_self_weight() {
    let (u, exact, _) = static_elongation(Massless, 0);
    let m = hoistsim::model::build(&case1(Massless, 0));
    let p = &m.params;
    let tip_only = p.g_m_s2 * p.end_mass_kg(0, 930.0) * 930.0 / p.ea_n;
    assert!((u - tip_only).abs() < 1e-9);
    assert!(exact - u > 0.2, "rope weight adds {} m", exact - u);
}

/// Free vibration about the static state of a lighter payload: start from the equilibrium
/// with 1 t more payload (drum held), measure the period, compare with
/// beta L tan(beta L) = rho L / M.
fn measured_frequency(rope: RopeModelKind, res: usize, l1: f64) -> (f64, f64) {
    let mut heavy = case1(rope, res);
    heavy.trip.start_depth1_m = l1;
    heavy.trip.target_depth1_m = if l1 > 480.0 { 30.0 } else { 930.0 };
    heavy.trip.start_delay_s = 1e6; // drum stays at rest
    heavy.cabins.payload1_kg += 1000.0;
    let mut light = heavy.clone();
    light.cabins.payload1_kg -= 1000.0;
    let mh = hoistsim::model::build(&heavy);
    let ml = hoistsim::model::build(&light);
    let mut st = hoistsim::plant::Data::rope_at_rest(&mh);
    let p = &ml.params;
    let me = p.end_mass_kg(0, l1);
    let w = tip_mass_frequency_rad_s(1, l1, p.rho_c_kg_m, p.ea_n, me);
    let periods = 12.0;
    let ticks = (periods * std::f64::consts::TAU / w / ml.dt_s) as usize;
    let out = run(&ml, &mut st, &Input::prescribed(), ticks);
    let t: Vec<f64> = out.iter().map(|o| o.t_s).collect();
    let u: Vec<f64> = out.iter().map(|o| o.branch[0].elongation_m).collect();
    (std::f64::consts::TAU / period_s(&t, &u), w)
}

#[test]
fn fundamental_frequency_matches_the_tip_mass_equation_at_930_m_and_30_m() {
    for l1 in [930.0, 30.0] {
        let (w, exact) = measured_frequency(Lumped, 200, l1);
        assert!(
            (w / exact - 1.0).abs() < 2e-3,
            "lumped L={l1}: {w} vs {exact}"
        );
        let (w, exact) = measured_frequency(GalerkinSc, 3, l1);
        assert!(
            (w / exact - 1.0).abs() < 2e-3,
            "galerkin-sc L={l1}: {w} vs {exact}"
        );
    }
    // The paper's single sine mode is stiffer: its frequency is several percent high at 930 m.
    let (w, exact) = measured_frequency(Galerkin, 1, 930.0);
    assert!(w / exact > 1.05, "sine N=1: {w} vs {exact}");
}

#[test]
fn a_start_up_wave_reaches_the_cabin_after_l_over_c() {
    // Prescribed start at t = 0.1 s: the step in acceleration at the wheel travels down
    // the 930 m branch at c = sqrt(EA / rho) = 4404 m/s.
    let mut c = case1(Lumped, 400);
    c.trip.start_delay_s = 0.1;
    c.sim.dt_s = 2e-4;
    let m = hoistsim::model::build(&c);
    let mut st = hoistsim::plant::Data::rope_at_rest(&m);
    let out = run(&m, &mut st, &Input::prescribed(), 2500);
    let arrival = out
        .iter()
        // the heavy cabin picks the wave up gradually (2 rho c a0 / M ~ 0.8 m/s^3): detect the
        // first millimetre per second squared
        .find(|o| o.cabin[0].acceleration_m_s2 < -1e-3)
        .map(|o| o.t_s)
        .expect("the wave arrives");
    let expected = 0.1 + 930.0 / m.params.wave_speed_m_s();
    assert!(
        (arrival - expected).abs() < 0.01,
        "arrival {arrival} s, expected {expected} s"
    );
}
