//! Energy balance: conservation without damping, exact bookkeeping of what damping dissipates.

use crate::common;

use common::*;
use hoistsim::config::RopeModelKind::{self, *};
use hoistsim::plant::Input;

/// Constant-length free vibration (drum held) from the equilibrium of a heavier payload.
fn free_vibration(
    rope: RopeModelKind,
    res: usize,
    eta_s: f64,
    seconds: f64,
) -> (f64, Vec<hoistsim::plant::Outputs>) {
    let mut heavy = case1(rope, res);
    heavy.trip.start_delay_s = 1e6;
    heavy.hoist_rope.damping_time_s = eta_s;
    heavy.cabins.payload1_kg += 5000.0;
    let mut light = heavy.clone();
    light.cabins.payload1_kg -= 5000.0;
    let ml = hoistsim::model::build(&light);
    let mut st = hoistsim::plant::Data::rope_at_rest(&hoistsim::model::build(&heavy));
    let out = run(
        &ml,
        &mut st,
        &Input::prescribed(),
        (seconds / ml.dt_s) as usize,
    );
    // Reference: the first tick's energy plus what that tick dissipated.
    let e0 = out[0].energy.mechanical_j() + out[0].energy.dissipated_j;
    (e0, out)
}

#[test]
fn undamped_constant_length_vibration_conserves_energy() {
    for (rope, res, tol) in [
        (Galerkin, 3, 1e-9),
        (GalerkinSc, 3, 1e-9),
        (Lumped, 100, 2e-5),
        (Massless, 0, 2e-5),
    ] {
        let (e0, out) = free_vibration(rope, res, 0.0, 30.0);
        let swing = out
            .iter()
            .map(|o| o.energy.elastic_j)
            .fold(f64::MIN, f64::max)
            - out
                .iter()
                .map(|o| o.energy.elastic_j)
                .fold(f64::MAX, f64::min);
        assert!(
            swing > 1e3,
            "{rope:?}: the cabin must really oscillate (elastic swing {swing} J)"
        );
        let drift = out
            .iter()
            .map(|o| (o.energy.mechanical_j() - e0).abs())
            .fold(0.0, f64::max);
        assert!(
            drift < tol * swing,
            "{rope:?}: energy drift {drift} J vs oscillation {swing} J"
        );
    }
}

#[test]
fn damped_vibration_dissipates_exactly_what_the_dissipation_function_says() {
    for (rope, res, tol) in [
        (Galerkin, 3, 1e-6),
        (GalerkinSc, 3, 1e-6),
        (Lumped, 100, 2e-3),
        (Massless, 0, 2e-3),
    ] {
        let (e0, out) = free_vibration(rope, res, 0.005, 30.0);
        let last = out.last().unwrap();
        let lost = e0 - last.energy.mechanical_j();
        let diss = last.energy.dissipated_j;
        assert!(diss > 0.0 && lost > 0.0, "{rope:?}");
        assert!(
            (lost - diss).abs() < tol * diss,
            "{rope:?}: energy lost {lost} J, dissipated {diss} J"
        );
    }
}

#[test]
fn whole_trip_energy_balance_closes() {
    // Prescribed case-1 trip: E(t) - E(0) = drive work - dissipated - friction.
    for (rope, res, tol) in [
        (Galerkin, 3, 1e-6),
        (GalerkinSc, 3, 1e-6),
        (Lumped, 100, 5e-5),
        (Massless, 0, 5e-5),
    ] {
        let mut c = case1(rope, res);
        c.hoist_rope.damping_time_s = 0.001;
        c.drum.viscous_friction_nm_per_rad_s = 2000.0;
        c.drum.coulomb_friction_torque_nm = 5000.0;
        let m = hoistsim::model::build(&c);
        let r = hoistsim::sim::run_trip(&m, 2.0, 100, |_, _| {});
        assert!(r.summary.fault.is_none());
        assert!(
            r.summary.max_energy_residual_rel < tol,
            "{rope:?}: residual {} of the energy moved",
            r.summary.max_energy_residual_rel
        );
        let last = r.trace.last().unwrap();
        assert!(last.energy.friction_work_j > 0.0 && last.energy.dissipated_j > 0.0);
    }
}

#[test]
fn free_drum_released_from_rest_conserves_energy_while_the_lengths_change() {
    // No brake, no drive, no friction: the heavier side runs away; T + U stays constant.
    for (rope, res, tol) in [
        (Galerkin, 3, 1e-8),
        (GalerkinSc, 2, 1e-8),
        (Lumped, 100, 2e-4),
        (Massless, 0, 2e-4),
    ] {
        let mut c = case1(rope, res);
        c.trip.start_depth1_m = 480.0; // mid-shaft: room to run away for 8 s
        let m = hoistsim::model::build(&c);
        let mut st = hoistsim::plant::Data::rope_at_rest(&m);
        let e0 = st.initial_mechanical_j;
        let out = run(&m, &mut st, &Input::torque(0.0), 8000);
        let last = out.last().unwrap();
        assert!(
            last.drum_speed_rad_s < -0.5,
            "{rope:?}: cabin 1 (heavier) must run down"
        );
        let moved = last.energy.kinetic_j;
        let drift = (last.energy.mechanical_j() - e0).abs();
        assert!(
            drift < tol * moved,
            "{rope:?}: drift {drift} J vs kinetic {moved} J"
        );
    }
}

/// The paper's eq. 7 read as a tail mass moving rigidly with its cabin (`tail_rope.formulation
/// = "rigid"`): M dV/dt = F is not a Lagrangian system, the changing mass does work
/// 1/2 dM/dt V^2, and with that work booked the balance closes as tightly as the default's.
/// In the momentum-flux default the same term is exactly zero.
#[test]
fn both_tail_formulations_close_the_energy_balance() {
    use hoistsim::config::TailFormulationKind::{MomentumFlux, Rigid};
    for (rope, res, trip_tol, free_tol) in [
        (Galerkin, 3, 1e-6, 1e-8),
        (GalerkinSc, 3, 1e-6, 1e-8),
        (Lumped, 100, 5e-5, 2e-4),
        (Massless, 0, 5e-5, 2e-4),
    ] {
        let mut elongations = Vec::new();
        for form in [MomentumFlux, Rigid] {
            // A whole prescribed trip with damping and friction.
            let mut c = case1(rope, res);
            c.tail_rope.formulation = form;
            c.hoist_rope.damping_time_s = 0.001;
            c.drum.coulomb_friction_torque_nm = 5000.0;
            let r = hoistsim::sim::run_trip(&hoistsim::model::build(&c), 2.0, 100, |_, _| {});
            assert!(r.summary.fault.is_none());
            assert!(
                r.summary.max_energy_residual_rel < trip_tol,
                "{rope:?} {form:?}: residual {} of the energy moved",
                r.summary.max_energy_residual_rel
            );
            let mc = r.trace.last().unwrap().energy.mass_change_work_j;
            match form {
                MomentumFlux => assert_eq!(mc, 0.0, "{rope:?}: no mass-change work"),
                Rigid => assert!(mc.abs() > 100.0, "{rope:?}: mass-change work {mc} J"),
            }
            elongations.push(r.summary.branch[0].dynamic_swing.amplitude_m);
            // A free drum running away mid-shaft: T + U changes only by the mass-change work.
            let mut c = case1(rope, res);
            c.tail_rope.formulation = form;
            c.trip.start_depth1_m = 480.0;
            let m = hoistsim::model::build(&c);
            let mut st = hoistsim::plant::Data::rope_at_rest(&m);
            let e0 = st.initial_mechanical_j;
            let out = run(&m, &mut st, &Input::torque(0.0), 8000);
            let last = out.last().unwrap();
            let drift = (last.energy.mechanical_j() - e0 - last.energy.mass_change_work_j).abs();
            assert!(
                drift < free_tol * last.energy.kinetic_j,
                "{rope:?} {form:?}: drift {drift} J vs kinetic {} J",
                last.energy.kinetic_j
            );
        }
        assert_ne!(
            elongations[0], elongations[1],
            "{rope:?}: the two formulations must differ"
        );
    }
}
