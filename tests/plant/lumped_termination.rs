//! The lumped step always terminates: remeshing decides insert or absorb once per node
//! boundary, from one number (the top node index for the branch length), so a length where
//! `l - k ds` rounds across both interval ends (the old two-test rule looped there forever)
//! ends like any other. Every step returns (maybe a fault) with finite outputs.

use crate::common;

use hoistsim::config::{Config, RopeModelKind};
use hoistsim::plant::{Input, PlantFault};
use proptest::prelude::*;
use std::sync::mpsc;
use std::time::Duration;

/// Run `f` on a worker thread; a hang becomes a test failure instead of a CI timeout.
fn terminates<F: FnOnce() -> R + Send + 'static, R: Send + 'static>(what: &str, f: F) -> R {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs(300)) {
        Ok(r) => r,
        Err(_) => panic!("{what}: the plant step did not terminate"),
    }
}

/// Step `ticks` ticks with `input`; every tick must return, and finite outputs when it is Ok.
fn step_all(cfg: &Config, input: Input, ticks: usize) -> Result<usize, String> {
    let model = hoistsim::model::build(cfg);
    let mut st = hoistsim::plant::Data::rope_at_rest(&model);
    for k in 0..ticks {
        match hoistsim::plant::rope::step(&model, &model.params, &mut st, &input) {
            Ok(()) => {
                let o = &st.out;
                let finite = o.drum_angle_rad.is_finite()
                    && o.branch.iter().all(|b| {
                        b.elongation_m.is_finite()
                            && b.tension_drum_n.is_finite()
                            && b.tension_cabin_n.is_finite()
                    })
                    && o.cabin.iter().all(|c| c.depth_m.is_finite());
                if !finite {
                    return Err(format!("non-finite outputs at tick {k}"));
                }
            }
            Err(PlantFault::Numerical) | Err(PlantFault::GeometryLimit) => return Ok(k),
            Err(e) => return Err(format!("unexpected fault {e} at tick {k}")),
        }
    }
    Ok(ticks)
}

/// Case 2 with 800 segments (ds = 1.2 m), the cabin-1 branch at 783 m so branch 2 starts at
/// exactly 177.0 m = 147.5 ds: 177 - 146 * 1.2 >= 1.5 * 1.2 and 177 - 147 * 1.2 < 0.5 * 1.2
/// both hold in floating point. `hoistsim simulate config/paper-case2-damped.toml
/// --segments 800` reached this length mid-trip and never returned.
#[test]
fn case2_800_segments_at_the_ambiguous_length_terminates() {
    let ds = 960.0 / 800.0;
    let l: f64 = 177.0;
    // The premise: the old rule's two tests are both true here.
    assert!(l - 146.0 * ds >= 1.5 * ds && l - 147.0 * ds < 0.5 * ds);
    let mut cfg = common::config("paper-case2-damped.toml");
    cfg.model.segments = 800;
    cfg.trip.start_depth1_m = 960.0 - l;
    cfg.validate().expect("valid");
    // Held by the brake (the length stays exactly 177.0 m), then a prescribed trip from there.
    let held = Input {
        brake_torque_nm: 2.0e6,
        ..Input::torque(0.0)
    };
    let c1 = cfg.clone();
    let n = terminates("held at 177.0 m", move || step_all(&c1, held, 20)).unwrap();
    assert_eq!(n, 20);
    let n = terminates("trip from 177.0 m", move || {
        step_all(&cfg, Input::prescribed(), 3000)
    })
    .unwrap();
    assert_eq!(n, 3000);
}

/// A length at a node boundary (`k + 0.5` or `k + 1.5` element lengths), nudged by a few ulps.
fn boundary(k: usize, upper: bool, ulps: i64, ds: f64) -> f64 {
    let l = (k as f64 + if upper { 1.5 } else { 0.5 }) * ds;
    f64::from_bits((l.to_bits() as i64 + ulps) as u64)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Random shafts, segment counts 10..1000, ticks 0.2..5 ms, a branch starting at a node
    /// boundary (to the ulp): held, then driven by the prescribed trip; every step returns.
    #[test]
    fn every_lumped_step_terminates(
        depth_m in 300.0f64..1500.0,
        segments in 10usize..1000,
        dt_s in 2e-4f64..5e-3,
        frac in 0.05f64..0.95,
        upper in any::<bool>(),
        ulps in -4i64..=4,
        branch2 in any::<bool>(),
        eta_s in 0.0f64..0.003,
    ) {
        let mut cfg = common::config("paper-case2-damped.toml");
        cfg.shaft.depth_m = depth_m;
        cfg.model.rope = RopeModelKind::Lumped;
        cfg.model.segments = segments;
        cfg.sim.dt_s = dt_s;
        cfg.hoist_rope.damping_time_s = eta_s;
        let ds = depth_m / segments as f64;
        let lo = cfg.shaft.min_branch_length_m;
        let k = ((frac * depth_m / ds) as usize).max(1);
        let l = boundary(k, upper, ulps, ds);
        let l1 = if branch2 { depth_m - l } else { l };
        prop_assume!(l1 > lo + 1.0 && l1 < depth_m - lo - 1.0);
        cfg.trip.start_depth1_m = l1;
        cfg.trip.target_depth1_m = if l1 > 0.5 * depth_m { lo + 0.5 } else { depth_m - lo - 0.5 };
        prop_assume!(cfg.validate().is_ok());
        let held = Input { brake_torque_nm: 5.0e6, ..Input::torque(0.0) };
        let c1 = cfg.clone();
        let r = terminates("held", move || step_all(&c1, held, 5));
        prop_assert!(r.is_ok(), "{:?}", r);
        let r = terminates("prescribed", move || step_all(&cfg, Input::prescribed(), 100));
        prop_assert!(r.is_ok(), "{:?}", r);
    }
}
