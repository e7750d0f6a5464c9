//! The lumped chain's two integrators (`model.integrator`): the implicit Kelvin-Voigt damping
//! (`imex`) against the all-explicit scheme it replaces where the damping is stiff. Same
//! physics (the trips' figures within 0.1 %), the same energy bookkeeping, the sub-step set
//! by the elastic waves alone, and bit for bit the explicit scheme when there is no damping.

use crate::common;

use common::*;
use hoistsim::config::LumpedIntegrator::{self, Explicit, Imex};
use hoistsim::config::RopeModelKind::Lumped;
use hoistsim::plant::Input;
use hoistsim::sim::{run_trip, Summary};

fn cfg(case: &str, n: usize, integrator: LumpedIntegrator) -> hoistsim::config::Config {
    let mut c = with_model(config(case), Lumped, n);
    c.model.integrator = integrator;
    c
}

fn trip(case: &str, n: usize, integrator: LumpedIntegrator) -> Summary {
    let r = run_trip(
        &hoistsim::model::build(&cfg(case, n, integrator)),
        2.0,
        1000,
        |_, _| {},
    );
    assert!(r.summary.fault.is_none(), "{case} {integrator:?}");
    r.summary
}

/// Sub-steps of the first tick of a shaft at rest.
fn substeps(c: &hoistsim::config::Config) -> u32 {
    let m = hoistsim::model::build(c);
    let mut d = hoistsim::plant::Data::rope_at_rest(&m);
    run(&m, &mut d, &Input::prescribed(), 1)[0].substeps
}

#[test]
fn imex_gives_the_explicit_schemes_trip_within_a_thousandth() {
    for case in ["paper-case2-damped.toml", "paper-case2-damped-5ms.toml"] {
        let (e, i) = (trip(case, 100, Explicit), trip(case, 100, Imex));
        let (je, ji) = (
            serde_json::to_value(&e).unwrap(),
            serde_json::to_value(&i).unwrap(),
        );
        let mut figures = Vec::new();
        for key in ["final_depth1_m", "peak_drive_torque_nm"] {
            figures.push((
                key.to_string(),
                je[key].as_f64().unwrap(),
                ji[key].as_f64().unwrap(),
            ));
        }
        for b in 0..2 {
            for key in [
                "peak_tension_drum_n",
                "min_tension_drum_n",
                "peak_tension_cabin_n",
                "min_tension_cabin_n",
                "max_elongation_m",
            ] {
                let (x, y) = (&je["branch"][b][key], &ji["branch"][b][key]);
                figures.push((
                    format!("branch {b} {key}"),
                    x.as_f64().unwrap(),
                    y.as_f64().unwrap(),
                ));
            }
            figures.push((
                format!("branch {b} dynamic swing"),
                e.branch[b].dynamic_swing.amplitude_m,
                i.branch[b].dynamic_swing.amplitude_m,
            ));
        }
        for (what, x, y) in figures {
            assert!(
                (x - y).abs() <= 1e-3 * x.abs(),
                "{case}: {what} explicit {x}, imex {y}"
            );
        }
        // The same energy bookkeeping: the residual no worse than the explicit scheme's.
        assert!(
            i.max_energy_residual_rel <= 2.0 * e.max_energy_residual_rel.max(1e-6),
            "{case}: residual imex {} vs explicit {}",
            i.max_energy_residual_rel,
            e.max_energy_residual_rel
        );
    }
}

#[test]
fn imex_sub_steps_follow_the_elastic_waves_whatever_the_damping() {
    let at = |eta: f64, integrator| {
        let mut c = cfg("paper-case2-damped.toml", 800, integrator);
        c.hoist_rope.damping_time_s = eta;
        substeps(&c)
    };
    let undamped = at(0.0, Explicit);
    for eta in [0.0, 1e-3, 5e-3, 0.05] {
        assert_eq!(at(eta, Imex), undamped, "eta = {eta} s");
    }
    // At extreme damping the top elements' pull on the explicit drum sets the step
    // (h <= ds m_drum / (4 EA eta)): eta = 1 s takes 116 at n = 800, where the explicit
    // scheme takes tens of thousands.
    assert_eq!(at(1.0, Imex), 116);
    assert!(at(1.0, Explicit) > 10_000, "{}", at(1.0, Explicit));
    // The case: case 2 with eta = 5 ms at n = 800 took 372 sub-steps a tick.
    assert!(at(5e-3, Imex) <= 10, "{}", at(5e-3, Imex));
    assert!(at(5e-3, Explicit) > 300, "{}", at(5e-3, Explicit));
}

#[test]
fn without_damping_imex_is_the_explicit_scheme_bit_for_bit() {
    let trace = |integrator| {
        let m = hoistsim::model::build(&cfg("paper-case1.toml", 50, integrator));
        let r = run_trip(&m, 0.5, 1, |_, _| {});
        r.trace
    };
    let (e, i) = (trace(Explicit), trace(Imex));
    assert_eq!(e.len(), i.len());
    for (a, b) in e.iter().zip(&i) {
        assert_eq!(a, b, "t = {} s", a.t_s);
    }
}

#[test]
fn imex_dissipates_what_the_dissipation_function_says_and_holds_energy_over_a_trip() {
    // Free vibration at constant length from a heavier payload's equilibrium, eta = 5 ms.
    let mut heavy = cfg("paper-case1.toml", 100, Imex);
    heavy.trip.start_delay_s = 1e6;
    heavy.hoist_rope.damping_time_s = 0.005;
    heavy.cabins.payload1_kg += 5000.0;
    let mut light = heavy.clone();
    light.cabins.payload1_kg -= 5000.0;
    let ml = hoistsim::model::build(&light);
    let mut st = hoistsim::plant::Data::rope_at_rest(&hoistsim::model::build(&heavy));
    let out = run(&ml, &mut st, &Input::prescribed(), 30_000);
    let e0 = out[0].energy.mechanical_j() + out[0].energy.dissipated_j;
    let last = out.last().unwrap();
    let lost = e0 - last.energy.mechanical_j();
    let diss = last.energy.dissipated_j;
    assert!(diss > 1e3, "the vibration must really be damped: {diss} J");
    assert!(
        (lost - diss).abs() < 2e-3 * diss,
        "energy lost {lost} J, dissipated {diss} J"
    );
    // A whole trip with friction and damping: the balance closes as the explicit scheme's.
    let mut c = cfg("paper-case1.toml", 100, Imex);
    c.hoist_rope.damping_time_s = 0.001;
    c.drum.viscous_friction_nm_per_rad_s = 2000.0;
    c.drum.coulomb_friction_torque_nm = 5000.0;
    let r = run_trip(&hoistsim::model::build(&c), 2.0, 100, |_, _| {});
    assert!(r.summary.fault.is_none());
    assert!(
        r.summary.max_energy_residual_rel < 5e-5,
        "residual {}",
        r.summary.max_energy_residual_rel
    );
}
