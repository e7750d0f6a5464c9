//! Head-rope sets (`hoist_rope.ropes_per_side`): each rope its own lumped chain, all of a
//! side ending at one conveyance and running over the one wheel in its own groove. The
//! single equivalent rope is the special case (a set of four identical ropes of a quarter of
//! its stiffness and mass each carries exactly a quarter of its tension, tick for tick); a
//! mixed set shares the conveyance as the closed form says; a groove of another radius
//! pays the rope out at another rate, and the tension difference grows as the hand
//! calculation says; the energy balance closes.

use crate::common;

use common::*;
use hoistsim::config::{Config, HeadRopeConfig, LumpedIntegrator};
use hoistsim::plant::{rope, Data, Input, Model};

/// `c` as a set of `k` identical ropes that together are the equivalent rope.
fn as_set(mut c: Config, k: usize) -> Config {
    let r = &mut c.hoist_rope;
    r.ropes_per_side = k;
    r.axial_stiffness_n /= k as f64;
    r.mass_per_length_kg_m /= k as f64;
    r.breaking_strength_n /= k as f64;
    c.validate().expect("a valid set");
    c
}

fn build(c: &Config) -> Model {
    hoistsim::model::build(c)
}

/// Everything a tick reports about motion and tension must be the same bits; the energy
/// terms are summed rope by rope and agree to rounding.
fn same_tick(name: &str, k: usize, one: &hoistsim::plant::Outputs, set: &hoistsim::plant::Outputs) {
    let at = one.t_s;
    assert_eq!(
        one.drum_angle_rad.to_bits(),
        set.drum_angle_rad.to_bits(),
        "{name} t = {at}: drum angle"
    );
    assert_eq!(
        one.drum_speed_rad_s.to_bits(),
        set.drum_speed_rad_s.to_bits(),
        "{name} t = {at}: drum speed"
    );
    assert_eq!(
        one.drive_torque_nm.to_bits(),
        set.drive_torque_nm.to_bits(),
        "{name} t = {at}: drive torque"
    );
    for b in 0..2 {
        let (c1, cs) = (&one.cabin[b], &set.cabin[b]);
        assert_eq!(
            c1.depth_m.to_bits(),
            cs.depth_m.to_bits(),
            "{name} t = {at}: cabin {b} depth"
        );
        assert_eq!(
            c1.velocity_m_s.to_bits(),
            cs.velocity_m_s.to_bits(),
            "{name} t = {at}: cabin {b} velocity"
        );
        assert_eq!(
            c1.acceleration_m_s2.to_bits(),
            cs.acceleration_m_s2.to_bits(),
            "{name} t = {at}: cabin {b} acceleration"
        );
        let br = &one.branch[b];
        assert_eq!(
            br.tension_drum_n.to_bits(),
            set.branch[b].tension_drum_n.to_bits(),
            "{name} t = {at}: branch {b}"
        );
        for i in 0..k {
            let [w, c] = set.rope_tension_n[b][i];
            assert_eq!(
                w,
                br.tension_drum_n / k as f64,
                "{name} t = {at}: rope {i} of branch {b} at the wheel"
            );
            assert_eq!(
                c,
                br.tension_cabin_n / k as f64,
                "{name} t = {at}: rope {i} of branch {b} at the conveyance"
            );
        }
    }
    let (e1, es) = (&one.energy, &set.energy);
    // Relative to the energy moved: the implicit step books its dissipation as a difference
    // of kinetic energies, which a sum over four ropes rounds otherwise.
    let moved = e1.kinetic_j.abs() + e1.elastic_j.abs() + e1.drive_work_j.abs() + 1.0;
    for (what, a, b) in [
        ("kinetic", e1.kinetic_j, es.kinetic_j),
        ("elastic", e1.elastic_j, es.elastic_j),
        ("dissipated", e1.dissipated_j, es.dissipated_j),
        ("drive work", e1.drive_work_j, es.drive_work_j),
    ] {
        assert!(
            (a - b).abs() <= 1e-12 * moved,
            "{name} t = {at}: {what} {a} against {b}"
        );
    }
    assert_eq!(
        one.slack_events * k as u64,
        set.slack_events,
        "{name} t = {at}: slack events"
    );
}

/// Four identical ropes of a quarter each against today's one rope, tick for tick: the
/// undamped trip that rattles slack at its end (case 1), a damped one under the implicit
/// damping (case 2 at eta = 5 ms, imex), each prescribed and then under a constant torque,
/// and two ropes (a set that halves) on case 2. This is the whole set machinery (the shared
/// conveyance, the star-shaped implicit solve, the sums at the wheel) reducing to the single
/// rope exactly.
#[test]
fn a_set_of_identical_ropes_carries_exactly_its_share_each_tick_for_tick() {
    let cases: [(&str, Option<LumpedIntegrator>, usize); 4] = [
        ("paper-case1.toml", None, 4),
        (
            "paper-case2-damped-5ms.toml",
            Some(LumpedIntegrator::Imex),
            4,
        ),
        (
            "paper-case2-damped-5ms.toml",
            Some(LumpedIntegrator::Explicit),
            4,
        ),
        ("paper-case2-damped.toml", None, 2),
    ];
    for (name, integrator, k) in cases {
        let mut c = config(name);
        if let Some(i) = integrator {
            c.model.integrator = i;
        }
        let c_trip = c.trip.clone();
        let (one, set) = (build(&c), build(&as_set(c, k)));
        let (mut d1, mut ds) = (Data::rope_at_rest(&one), Data::rope_at_rest(&set));
        same_tick(name, k, &d1.out, &ds.out);
        let ticks = ((hoistsim::model::motion_law(&c_trip).end_time_s() + 2.0) / one.dt_s) as usize;
        let mut slack = 0;
        for t in 0..ticks + 3000 {
            let input = if t < ticks {
                Input::prescribed()
            } else {
                Input::torque(0.5 * d1.out.drive_torque_nm)
            };
            let r1 = rope::step(&one, &one.params, &mut d1, &input);
            let rs = rope::step(&set, &set.params, &mut ds, &input);
            assert_eq!(r1.is_ok(), rs.is_ok(), "{name}: tick {t}");
            same_tick(name, k, &d1.out, &ds.out);
            slack = d1.out.slack_events;
        }
        if name == "paper-case1.toml" {
            assert!(
                slack > 100,
                "case 1 rattles slack ({slack} events): the test covers it"
            );
        }
    }
}

/// The ropes of a mixed set share the conveyance at rest as the closed form for continuous
/// ropes says (`Params::static_rope_loads_n`): stiffer ropes take more, longer ropes less.
/// Four ropes of EA x 1.0, 0.9, 1.1, 1.0 with length offsets 0, +5, -3 and +10 mm on case 1's
/// shaft at n = 400. The chain's bottom element also carries the half element of rope lumped
/// at the conveyance node (`rho_i ds g / 2` each), which is added; the rest of the lumping
/// (the rope's own weight at nodes) changes nothing at rest: the
/// half-node lumping is exact for a tension that grows linearly (measured 2e-12).
#[test]
fn a_mixed_set_shares_the_conveyance_at_rest_as_the_closed_form_says() {
    let mut c = as_set(
        with_model(
            config("paper-case1.toml"),
            hoistsim::config::RopeModelKind::Lumped,
            400,
        ),
        4,
    );
    let ea = c.hoist_rope.axial_stiffness_n;
    let spec = [(1.0, 0.0), (0.9, 0.005), (1.1, -0.003), (1.0, 0.010)];
    c.hoist_rope.rope = spec
        .iter()
        .map(|(f, off)| HeadRopeConfig {
            axial_stiffness_n: Some(ea * f),
            length_offset_m: *off,
            ..HeadRopeConfig::default()
        })
        .collect();
    c.validate().expect("valid");
    let m = build(&c);
    let d = Data::rope_at_rest(&m);
    for b in 0..2 {
        let ds = m.params.depth_m / 400.0;
        let mut want = m.params.static_rope_loads_n(b);
        for (i, w) in want.iter_mut().enumerate().take(4) {
            *w += 0.5 * m.params.ropes[i].rho_kg_m * ds * m.params.g_m_s2;
        }
        let total: f64 = want[..4].iter().sum();
        assert!(
            (total - d.out.branch[b].tension_cabin_n).abs() < 1e-6 * total,
            "branch {b}: the shares carry the conveyance ({total} N against {} N)",
            d.out.branch[b].tension_cabin_n
        );
        for (i, want) in want.iter().enumerate().take(4) {
            let got = d.out.rope_tension_n[b][i][1];
            assert!(
                (got - want).abs() < 1e-9 * want,
                "branch {b} rope {i}: {got} N at the conveyance against the closed form's {want} N"
            );
        }
        // The sense of it: the stiff rope 3 carries more than rope 1, the long rope 4 less.
        let t = |i: usize| d.out.rope_tension_n[b][i][1];
        assert!(
            t(2) > t(0) && t(0) > t(3) && t(1) < t(0),
            "branch {b}: {:?}",
            &d.out.rope_tension_n[b][..4]
        );
    }
}

/// A groove `dr` larger than its neighbours' creeps its rope as the hand calculation says.
/// Rope 1 would pay out `dr phi` more than the others (rigid grip), but a rope creeps in its
/// groove: it delivers the unstretched rope it ran onto the wheel with, `r omega / (1 +
/// eps_in)`, so the more it is pulled onto the wheel the less it delivers. With `x` rope 1's
/// extra payout (shorter in the entering branch 1 by `x`, longer in branch 2), its tension in
/// branch 1 exceeds rope 2's by `EA x / l_1` and `dx/ds = dr/R - x/l_1` over the travel s.
/// With `l_1 = L - s` (the trip up shortens branch 1 from L) this integrates to
/// `x = (dr/R) l_1 ln(L/l_1)`: the difference in branch 1 is `EA (dr/R) ln(L/l_1)`, the
/// steady creep value `EA dr / R` times a factor that grows as the entering branch
/// shortens; in branch 2 it is `-EA x / l_2`. Four identical ropes on damped case 2 (n =
/// 100), rope 1's groove 0.02 mm and 0.5 mm larger: at the end of the trip (930 m -> 30 m)
/// and after it settles, both branches' differences at the conveyance and rope 1's creep
/// against the hand calculation, and the rigid-grip value it replaces (ten times more).
/// Measured: 1168.8 N in branch 1 for 0.02 mm (hand 1164 N), 29.2 kN for 0.5 mm.
#[test]
fn a_larger_groove_creeps_its_rope_as_the_hand_calculation_says() {
    for dr in [2e-5, 5e-4] {
        let mut c = as_set(config("paper-case2-damped-5ms.toml"), 4);
        c.drum.lining_thickness_m = Some(0.03);
        c.hoist_rope.rope = vec![HeadRopeConfig::default(); 4];
        c.hoist_rope.rope[0].groove_radius_offset_m = dr;
        c.sim.settle_s = 20.0;
        c.validate().expect("valid");
        let m = build(&c);
        let mut d = Data::rope_at_rest(&m);
        let ticks = ((hoistsim::model::motion_law(&c.trip).end_time_s() + 20.0) / m.dt_s) as usize;
        let out = run(&m, &mut d, &Input::prescribed(), ticks);
        // The last 10 s, averaged (the rope's remaining swing is the same in every rope and
        // cancels in the difference).
        let tail = &out[out.len() - 10_000..];
        let mean = |b: usize, i: usize| {
            tail.iter().map(|o| o.rope_tension_n[b][i][1]).sum::<f64>() / tail.len() as f64
        };
        let p = &m.params;
        let (ea, r) = (p.ropes[1].ea_n, p.radius_m);
        let (l_start, l_end) = (p.l0_m[0], d.out.branch[0].length_m);
        let l2 = d.out.branch[1].length_m;
        let x = dr / r * l_end * (l_start / l_end).ln();
        let hand = [ea * x / l_end, -ea * x / l2];
        for (b, (want, tol)) in hand.iter().zip([0.01, 0.05]).enumerate() {
            let got = mean(b, 0) - mean(b, 1);
            assert!(
                (got - want).abs() < tol * want.abs(),
                "dr {dr}, branch {}: rope 1 - rope 2 = {got:.1} N, hand {want:.1} N",
                b + 1
            );
        }
        let phi = d.out.drum_angle_rad;
        let rigid = ea / l_end * dr * phi;
        assert!(
            rigid > 8.0 * hand[0],
            "rigid grip {rigid} N against {} N",
            hand[0]
        );
        // Rope 1's payout beyond rope 2's is dr phi plus their creeps' difference.
        let creep = d.out.rope_creep_m[0] - d.out.rope_creep_m[1];
        assert!(
            (dr * phi + creep - x).abs() < 0.01 * x,
            "dr {dr}: payout difference {} m, hand {x} m",
            dr * phi + creep
        );
    }
}

/// A mixed set closes the energy balance through a damped trip and a torque-driven stop under
/// either integrator, as the single rope does (relative to the energy moved; measured
/// 3.8e-5 under either integrator against 7.7e-6 for the identical set: the ropes'
/// remeshing at staggered instants gives 2.1e-5 of it, the creep the rest, 1.7e-5 at n =
/// 100 and 5.0e-6 at n = 200, second order in the sub-step; with the creep's kinematics
/// the wheel feels each rope at the radius it pays out at, so the constraint does no work).
#[test]
fn a_mixed_set_closes_the_energy_balance() {
    for integrator in [LumpedIntegrator::Explicit, LumpedIntegrator::Imex] {
        let mut c = as_set(config("paper-case2-damped.toml"), 4);
        c.model.integrator = integrator;
        let ea = c.hoist_rope.axial_stiffness_n;
        let rho = c.hoist_rope.mass_per_length_kg_m;
        c.drum.lining_thickness_m = Some(0.03);
        c.hoist_rope.rope = [
            (1.0, 1.0, 0.0, 0.0),
            (0.8, 1.05, 1e-5, 0.004),
            (1.2, 0.95, -1e-5, -0.002),
            (1.0, 1.0, 0.0, 0.001),
        ]
        .iter()
        .map(|(f, g, dr, off)| HeadRopeConfig {
            axial_stiffness_n: Some(ea * f),
            mass_per_length_kg_m: Some(rho * g),
            groove_radius_offset_m: *dr,
            length_offset_m: *off,
        })
        .collect();
        c.validate().expect("valid");
        let m = build(&c);
        let mut d = Data::rope_at_rest(&m);
        let e0 = d.initial_mechanical_j;
        let ticks = ((hoistsim::model::motion_law(&c.trip).end_time_s() + 2.0) / m.dt_s) as usize;
        let mut worst: f64 = 0.0;
        for t in 0..ticks + 3000 {
            let input = if t < ticks {
                Input::prescribed()
            } else {
                Input::torque(0.5 * d.out.drive_torque_nm)
            };
            rope::step(&m, &m.params, &mut d, &input).expect("every tick steps");
            let e = &d.out.energy;
            let scale = e.kinetic_j + e.drive_work_j.abs() + e.dissipated_j;
            worst = worst.max(e.residual_j(e0).abs() / scale.max(1e3));
        }
        assert!(
            worst < 1e-4,
            "{integrator:?}: energy residual {worst} of the energy moved"
        );
    }
}

/// Supervision watches every rope of a set against its equal share of the thresholds: four
/// ropes on case 2's shaft under a set slack threshold of 400 kN (the branches carry 483 kN
/// and more at rest, so the set as a whole is fine), rope 4 of branch 2 5 cm longer. It hangs
/// at about 73 kN against a share of 100 kN: slack-rope trips with that rope's tension as the
/// value. The same set without the offset does not trip.
#[test]
fn supervision_trips_on_one_rope_of_a_set_below_its_share() {
    use hoistsim::plant::hoist::supervision::Function;
    use hoistsim::plant::Drive;
    let text = std::fs::read_to_string(repo("config/paper-case2-damped.toml")).unwrap();
    let held = Input {
        drive: Drive::Torque { torque_nm: 0.0 },
        brake_torque_nm: 8e5,
        commanded_torque_nm: 0.0,
    };
    for offset in [0.0, 0.05] {
        let mut c = hoistsim::model::parse_config(&format!(
            "{text}\n[supervision]\nslack_tension_n = 400000.0\n"
        ))
        .expect("valid");
        c = as_set(c, 4);
        c.hoist_rope.rope = vec![HeadRopeConfig::default(); 4];
        c.hoist_rope.rope[3].length_offset_m = offset;
        hoistsim::model::check_config(&c).expect("a set that can be");
        let m = build(&c);
        let mut d = Data::new(&m);
        for _ in 0..20 {
            hoistsim::plant::step(&m, &mut d, &held).expect("steps");
        }
        let slack = d.hoist.sup.latched & Function::SlackRope.bit() != 0;
        let rope4 = d.out.rope_tension_n[1][3][1];
        if offset == 0.0 {
            assert!(!slack, "an even set stays clear ({:?})", d.hoist.sup.first);
        } else {
            assert!(
                slack,
                "rope 4 at {rope4:.0} N against a share of 100 kN must trip slack-rope"
            );
            let trip = d.hoist.sup.first[Function::SlackRope as usize].expect("a trip");
            assert!(
                (60e3..90e3).contains(&trip.value),
                "the value is the rope's own tension: {}",
                trip.value
            );
            assert!(
                d.out.branch[1].tension_cabin_n > 400e3,
                "the set as a whole is above the set threshold"
            );
        }
    }
}

/// The shipped four-rope shaft (`config/paper-case2-4ropes.toml`, rope 4 stretched by 10 mm):
/// at rest the stretched rope carries `EA_i / l * 10 mm` less than each of the others at the
/// conveyance (12.7 kN on the 30 m branch, 0.4 kN on the 930 m one), the trip's summary
/// reports every rope, its creep (the stretched rope forward, 7.3 mm, the others back) and
/// the set's spread, and the one-rope shaft's summary has no set.
#[test]
fn the_shipped_four_rope_shaft_reports_each_rope_and_the_spread_the_hand_calculation_gives() {
    let c = config("paper-case2-4ropes.toml");
    let m = build(&c);
    let d = Data::rope_at_rest(&m);
    for b in 0..2 {
        let l = m.params.l0_m[b];
        let hand = m.params.ropes[0].ea_n / l * 0.010;
        let got = d.out.rope_tension_n[b][0][1] - d.out.rope_tension_n[b][3][1];
        assert!(
            (got - hand).abs() < 0.01 * hand,
            "branch {b}: {got:.1} N against the hand calculation's {hand:.1} N"
        );
    }
    let r = hoistsim::sim::run_trip(&m, 2.0, 1000, |_, _| {});
    let set = r
        .summary
        .rope_set
        .as_ref()
        .expect("a set reports its ropes");
    assert_eq!((set.ropes, set.rope.len()), (4, 4));
    assert!(
        set.rope[3].peak_tension_cabin_n[0] < set.rope[0].peak_tension_cabin_n[0],
        "{set:?}"
    );
    assert!(
        (set.max_spread_cabin_n[1] - 12.7e3).abs() < 0.3e3,
        "{set:?}"
    );
    // The stretched rope runs onto the wheel with less strain, so it delivers more rope and
    // creeps forward; the others creep back; to first order the creeps cancel.
    let creep: Vec<f64> = set.rope.iter().map(|r| r.final_creep_m).collect();
    assert!(
        creep[3] > 1e-3 && creep[..3].iter().all(|c| *c < 0.0),
        "{creep:?}"
    );
    assert!(
        creep.iter().sum::<f64>().abs() < 0.05 * creep[3],
        "{creep:?}"
    );
    let json = serde_json::to_value(&r.summary).unwrap();
    assert!(
        json["rope_set"]["rope"][3]["final_creep_m"]
            .as_f64()
            .unwrap()
            > 1e-3
    );
    assert!(
        json["rope_set"]["max_imbalance_percent"][1]
            .as_f64()
            .unwrap()
            > 5.0
    );
    let one = hoistsim::sim::run_trip(
        &build(&config("paper-case2-damped.toml")),
        0.0,
        1000,
        |_, _| {},
    );
    assert!(
        one.summary.rope_set.is_none()
            && serde_json::to_value(&one.summary)
                .unwrap()
                .get("rope_set")
                .is_none()
    );
}

/// Held at rest for `ticks` with the brake on.
fn held(m: &Model, ticks: usize) -> Data {
    use hoistsim::plant::Drive;
    let input = Input {
        drive: Drive::Torque { torque_nm: 0.0 },
        brake_torque_nm: 8e5,
        commanded_torque_nm: 0.0,
    };
    let mut d = Data::new(m);
    for _ in 0..ticks {
        hoistsim::plant::step(m, &mut d, &input).expect("steps");
    }
    d
}

/// Rope imbalance (`supervision.rope_imbalance_fraction`): case 2's shaft on four ropes, rope
/// 4 2 cm longer. At rest it carries less than the others at cabin 2's conveyance (the 30 m
/// branch) by `EA_i / l x 2 cm`; the closed form of the set's shares
/// (`Params::static_rope_loads_n`) gives its deviation from the mean, and the function trips
/// with that deviation as its value (within 2 %: the chain's lumped half element) when its
/// limit is below it, not when the limit is above it, and never when no limit is configured
/// (no public norm gives one). The one-rope shaft refuses a limit at load.
#[test]
fn rope_imbalance_trips_on_the_closed_form_deviation_only_where_armed() {
    use hoistsim::plant::hoist::supervision::Function;
    let mut c = as_set(config("paper-case2-damped.toml"), 4);
    c.hoist_rope.rope = vec![HeadRopeConfig::default(); 4];
    c.hoist_rope.rope[3].length_offset_m = 0.02;
    let m = build(&c);
    let mut want = 0.0_f64;
    for b in 0..2 {
        let s = m.params.static_rope_loads_n(b);
        let mean = s[..4].iter().sum::<f64>() / 4.0;
        for x in &s[..4] {
            want = want.max((x - mean).abs() / mean);
        }
    }
    assert!(
        want > 0.05,
        "a 2 cm offset on a 30 m branch is felt: {want}"
    );
    for (limit, trips) in [
        (None, false),
        (Some(0.8 * want), true),
        (Some(1.2 * want), false),
    ] {
        let mut c = c.clone();
        c.supervision.rope_imbalance_fraction = limit;
        hoistsim::model::check_config(&c).expect("a set that can be");
        let d = held(&build(&c), 50);
        let bit = d.hoist.sup.latched & Function::RopeImbalance.bit() != 0;
        assert_eq!(bit, trips, "limit {limit:?} against {want:.4}");
        if trips {
            let t = d.hoist.sup.first[Function::RopeImbalance as usize].expect("a trip");
            assert!(
                (t.value - want).abs() < 0.02 * want,
                "value {} against the closed form {want}",
                t.value
            );
        }
        assert_eq!(
            d.hoist.sup.latched & !Function::RopeImbalance.bit(),
            0,
            "nothing else trips at rest"
        );
    }
    let mut one = config("paper-case2-damped.toml");
    one.supervision.rope_imbalance_fraction = Some(0.1);
    assert!(one.validate().is_err(), "a limit without a set is refused");
}

/// The static safety factor of each rope of a set: rope 1 20 % stiffer takes more than its
/// quarter, so its own safety factor (its breaking strength over its tension, once the wheel
/// has been held 2 s) is lower than the set's. With the minimum between the two, overload
/// trips on the rope, with the rope's tension as the value, while the set as a whole passes;
/// with the minimum below both nothing trips.
#[test]
fn each_rope_of_a_set_is_held_to_its_own_static_safety_factor() {
    use hoistsim::plant::hoist::supervision::Function;
    let mut c = as_set(config("paper-case2-damped.toml"), 4);
    let ea = c.hoist_rope.axial_stiffness_n;
    c.hoist_rope.rope = vec![HeadRopeConfig::default(); 4];
    c.hoist_rope.rope[0].axial_stiffness_n = Some(1.2 * ea);
    c.supervision.min_static_safety_factor = 0.0;
    let d = held(&build(&c), 10);
    let branch_max = d
        .out
        .branch
        .iter()
        .map(|b| b.tension_drum_n.max(b.tension_cabin_n))
        .fold(0.0, f64::max);
    let rope_max = d
        .out
        .rope_tension_n
        .iter()
        .flat_map(|b| b[..4].iter().flatten())
        .fold(0.0_f64, |a, x| a.max(*x));
    let rope_breaking_n = c.hoist_rope.breaking_strength_n;
    let set_sf = 4.0 * rope_breaking_n / branch_max;
    let rope_sf = rope_breaking_n / rope_max;
    assert!(rope_sf < 0.97 * set_sf, "rope {rope_sf} vs set {set_sf}");
    for (min_sf, trips) in [(0.5 * (rope_sf + set_sf), true), (0.9 * rope_sf, false)] {
        let mut c = c.clone();
        c.supervision.min_static_safety_factor = min_sf;
        let d = held(&build(&c), 2500);
        let bit = d.hoist.sup.latched & Function::Overload.bit() != 0;
        assert_eq!(
            bit, trips,
            "minimum {min_sf} (rope {rope_sf}, set {set_sf})"
        );
        if trips {
            let t = d.hoist.sup.first[Function::Overload as usize].expect("a trip");
            assert!(t.t_s >= 2.0, "only once held 2 s: {}", t.t_s);
            assert!(
                (t.value - rope_max).abs() < 0.01 * rope_max,
                "the rope's own tension {} ({rope_max})",
                t.value
            );
        }
    }
}
