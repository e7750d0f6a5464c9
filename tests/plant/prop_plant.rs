//! Property tests of the plant over random shafts inside the validated ranges and random drive
//! torque sequences, through the whole hoist layer (actuators, slip, sensors, supervision):
//! nothing becomes NaN (a fault is an answer), the lumped rope never pushes, the energy balance
//! closes, and the same inputs give the same trace bit for bit.

use crate::common;

use hoistsim::config::{Config, RopeModelKind};
use hoistsim::plant::rope::Resolution;
use hoistsim::plant::{step, Data, Input, Outputs};
use proptest::prelude::*;

#[derive(Debug, Clone)]
struct Shaft {
    depth_m: f64,
    empty_kg: f64,
    payload_kg: f64,
    rho_kg_m: f64,
    tail_ratio: f64,
    ea_n: f64,
    eta_s: f64,
    start_frac: f64,
    model: u8,
    resolution: usize,
    slip: bool,
    /// The lumped chain's integrator: 0 the default (`auto`), 1 `explicit`, 2 `imex`.
    integrator: u8,
}

fn shaft() -> impl Strategy<Value = Shaft> {
    (
        (
            200.0f64..1500.0,
            5_000.0f64..60_000.0,
            0.0f64..30_000.0,
            3.0f64..15.0,
        ),
        (0.5f64..1.5, 5e7f64..3e8, 0.0f64..0.003, 0.1f64..0.9),
        (any::<u8>(), 1usize..4, any::<bool>(), 0u8..3),
    )
        .prop_map(
            |((d, e, p, r), (tr, ea, eta, sf), (m, n, slip, integrator))| Shaft {
                depth_m: d,
                empty_kg: e,
                payload_kg: p,
                rho_kg_m: r,
                tail_ratio: tr,
                ea_n: ea,
                eta_s: eta,
                start_frac: sf,
                model: m,
                resolution: n,
                slip,
                integrator,
            },
        )
}

fn config(s: &Shaft) -> Option<Config> {
    let mut c = common::config("rehearsal-shaft.toml");
    c.shaft.depth_m = s.depth_m;
    c.cabins.empty_mass_kg = s.empty_kg;
    c.cabins.payload1_kg = s.payload_kg;
    c.hoist_rope.mass_per_length_kg_m = s.rho_kg_m;
    c.tail_rope.mass_per_length_kg_m = s.rho_kg_m * s.tail_ratio;
    c.hoist_rope.axial_stiffness_n = s.ea_n;
    c.hoist_rope.damping_time_s = s.eta_s;
    let lo = c.shaft.min_branch_length_m;
    c.trip.start_depth1_m = lo + s.start_frac * (s.depth_m - 2.0 * lo);
    c.trip.target_depth1_m = if c.trip.start_depth1_m > 0.5 * s.depth_m {
        lo
    } else {
        s.depth_m - lo
    };
    c.trip.max_speed_m_s = 5.0;
    c.traction.slip_model = s.slip;
    c.model.integrator = match s.integrator {
        1 => hoistsim::config::LumpedIntegrator::Explicit,
        2 => hoistsim::config::LumpedIntegrator::Imex,
        _ => hoistsim::config::LumpedIntegrator::Auto,
    };
    // Any model of the registry, at a resolution its key accepts.
    let kind = RopeModelKind::ALL[s.model as usize % RopeModelKind::ALL.len()];
    let res = match kind.resolution() {
        Resolution::Segments => 10 + 15 * s.resolution,
        Resolution::Modes => s.resolution,
        Resolution::None => 0,
    };
    c = common::with_model_checked(c, kind, res)?;
    c.validate().ok().map(|_| c)
}

/// Run `torques` (N m, each held `hold` ticks) with the brake released; return every tick's
/// outputs and whether a plant fault ended the run.
fn run(cfg: &Config, torques: &[f64], hold: usize) -> (Vec<Outputs>, bool, f64) {
    let model = hoistsim::model::build(cfg);
    let mut state = Data::new(&model);
    let e0 = state.initial_mechanical_j;
    let mut out = Vec::with_capacity(torques.len() * hold);
    for &t in torques {
        for _ in 0..hold {
            if step(&model, &mut state, &Input::torque(t)).is_err() {
                return (out, true, e0);
            }
            out.push(state.out);
        }
    }
    (out, false, e0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn plant_invariants_hold_over_random_shafts_and_torques(
        s in shaft(),
        torques in prop::collection::vec(-1.0f64..1.0, 4..10),
    ) {
        let Some(cfg) = config(&s) else { return Ok(()) };
        let p = hoistsim::model::params(&cfg);
        // Torques around the static holding torque, up to +-40 % of the drive limit.
        let hold_nm = p.static_holding_torque_nm(p.l0_m[0]);
        let seq: Vec<f64> = torques.iter().map(|x| hold_nm + x * 0.4 * cfg.hil.max_drive_torque_nm).collect();
        let (a, faulted, e0) = run(&cfg, &seq, 250);
        let lumped = cfg.model.rope == RopeModelKind::Lumped;
        let mut scale: f64 = 1e3;
        for o in &a {
            let finite = o.drum_angle_rad.is_finite() && o.drum_speed_rad_s.is_finite()
                && o.branch.iter().all(|b| b.tension_drum_n.is_finite() && b.tension_cabin_n.is_finite() && b.elongation_m.is_finite())
                && o.cabin.iter().all(|c| c.depth_m.is_finite() && c.velocity_m_s.is_finite())
                && o.hoist.sensed.tension_n.iter().flatten().all(|x| x.is_finite());
            prop_assert!(finite, "non-finite output at t = {}", o.t_s);
            if lumped {
                for b in &o.branch {
                    prop_assert!(b.tension_drum_n >= 0.0 && b.tension_cabin_n >= 0.0, "a lumped rope pushed at t = {}", o.t_s);
                }
            }
            let e = &o.energy;
            scale = scale.max(e.kinetic_j + e.drive_work_j.abs() + e.dissipated_j + e.friction_work_j.abs());
        }
        // Energy balance, relative to the energy that moved (the gravitational reference is
        // arbitrary): a whole-run bound for every model and for slip.
        // A rope that rattles slack-taut (tension-only elements snapping taut, often undamped
        // here, under drive-torque steps of up to 1.2 MN m on shafts as light as 5 t cabins) is a
        // non-smooth system the fixed-step integrator resolves to a few per cent: 5 % there.
        if let Some(last) = a.last() {
            let r = last.energy.residual_j(e0).abs();
            // The massless baseline integrates its cabins with semi-implicit Euler at w h <= 1,
            // whose energy oscillates by a fraction of the spring energy: 2 % (slip included).
            let tol = if last.slack_events > 0 {
                5e-2
            } else if cfg.model.rope == RopeModelKind::Massless {
                2e-2
            } else if a.iter().any(|o| o.hoist.slipping) {
                // Slip: two bodies, the lining's friction applied per tick, grip impacts.
                5e-3
            } else {
                2e-3
            };
            // Plus 100 J: a wheel stopping within one sub-step of its zero crossing (the
            // stick-slip clip) is booked to the sub-step's accuracy.
            prop_assert!(r <= tol * scale + 100.0, "energy residual {r} J of {scale} J ({:?}, slack events {}, faulted {faulted})", cfg.model.rope, last.slack_events);
        }
        // Same inputs, same trace, bit for bit.
        let (b, faulted_b, _) = run(&cfg, &seq, 250);
        prop_assert_eq!(faulted, faulted_b);
        prop_assert!(a == b, "the second run differs");
    }
}

/// A case the property test found (CI, stop 31): 16 t cabins without payload on a 200 m shaft,
/// torque steps of up to 0.36 of the drive limit, the rope rattling slack-taut 200-350 times.
/// The implicit damping's sub-step (4 per ms against the explicit scheme's 19) does not
/// resolve a snap's dashpot (rate 1.3e4 /s); booking the damping as the explicit formula's
/// power then over-counted it by half (6.5 % of the energy moved). Booked as what the implicit
/// step takes, the balance closes and both integrators dissipate the same energy.
#[test]
fn a_light_cage_rattling_slack_dissipates_the_same_energy_under_both_integrators() {
    use hoistsim::config::LumpedIntegrator;
    let s = Shaft {
        depth_m: 200.0,
        empty_kg: 15921.797437767345,
        payload_kg: 0.0,
        rho_kg_m: 3.0,
        tail_ratio: 0.5,
        ea_n: 148247105.16848892,
        eta_s: 0.0016135743630408567,
        start_frac: 0.1,
        model: 102,
        resolution: 2,
        slip: false,
        integrator: 0,
    };
    let steps = [
        0.0,
        -0.6602176107554008,
        0.897268357613897,
        -0.3739073180739944,
        0.0,
    ];
    let mut dissipated = Vec::new();
    for integrator in [LumpedIntegrator::Imex, LumpedIntegrator::Explicit] {
        let mut cfg = config(&s).expect("the shaft is valid");
        assert_eq!(cfg.model.rope, RopeModelKind::Lumped);
        cfg.model.integrator = integrator;
        let p = hoistsim::model::params(&cfg);
        let hold_nm = p.static_holding_torque_nm(p.l0_m[0]);
        let seq: Vec<f64> = steps
            .iter()
            .map(|x| hold_nm + x * 0.4 * cfg.hil.max_drive_torque_nm)
            .collect();
        let (a, faulted, e0) = run(&cfg, &seq, 250);
        assert!(!faulted, "{integrator:?} faulted");
        let last = a.last().expect("ticks ran");
        assert!(
            last.slack_events > 100,
            "{integrator:?}: the rope must rattle ({})",
            last.slack_events
        );
        let scale = a.iter().fold(1e3f64, |m, o| {
            let e = &o.energy;
            m.max(e.kinetic_j + e.drive_work_j.abs() + e.dissipated_j + e.friction_work_j.abs())
        });
        let r = last.energy.residual_j(e0).abs();
        assert!(
            r <= 5e-3 * scale,
            "{integrator:?}: energy residual {r} J of {scale} J"
        );
        dissipated.push(last.energy.dissipated_j);
    }
    let (imex, explicit) = (dissipated[0], dissipated[1]);
    assert!(
        (imex - explicit).abs() <= 0.01 * explicit,
        "dissipated: imex {imex} J, explicit {explicit} J"
    );
}
