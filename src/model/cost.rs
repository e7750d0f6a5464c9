//! What a shaft costs to run, derived at load time, so that accepted extremes stay practical:
//! the integrator's sub-steps per tick follow from the rope's stiffness and resolution (and,
//! with the explicit lumped integrator or the Galerkin models, its damping), not from anything
//! a user asked to see, and a stiff rope can make one tick cost milliseconds. Batch commands warn with the estimate and the keys that
//! cause it; a real-time run refuses a tick that cannot fit its period.

use crate::config::Config;
use crate::plant::{Data, Input};

/// Cost of one plant update of one rope node in one sub-step, ns (measured 8 ns on this
/// project's reference machine; rounded up).
pub(crate) const NS_PER_NODE_SUBSTEP: f64 = 10.0;

/// A batch run estimated to take longer than this gets a warning, s.
pub(crate) const BATCH_WARN_S: f64 = 60.0;

/// A real-time tick may spend at most this share of its period in the plant step.
pub(crate) const REALTIME_STEP_SHARE: f64 = 0.5;

/// The estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cost {
    /// Sub-steps of the rope integrator in the first tick (for the lumped chain the same in
    /// every tick; for the Galerkin models it grows as a branch shortens).
    pub(crate) substeps_per_tick: u32,
    /// Rope nodes (or modes) updated per sub-step (every rope of a set: each is its own chain).
    pub(crate) nodes: usize,
    /// Estimated plant step, us.
    pub(crate) step_us: f64,
    /// Ticks of the configured batch trip (trip and settling).
    pub(crate) batch_ticks: f64,
}

impl Cost {
    /// Estimated wall time of the batch trip, s.
    pub(crate) fn batch_s(&self) -> f64 {
        self.step_us * 1e-6 * self.batch_ticks
    }
    /// The keys that set the cost, with their values, for messages.
    pub(crate) fn keys(cfg: &Config) -> String {
        use crate::plant::rope::Resolution;
        let res = match cfg.model.rope.resolution() {
            Resolution::Segments => format!("model.segments = {}", cfg.model.segments),
            Resolution::Modes => format!("model.modes = {}", cfg.model.modes),
            Resolution::None => format!("model.rope = {}", cfg.model.rope.name()),
        };
        let integrator = match cfg.model.rope.resolution() {
            Resolution::Segments => {
                use crate::plant::rope::lumped::LumpedModel;
                let chosen = match cfg.model.integrator {
                    crate::config::LumpedIntegrator::Auto => {
                        let ds = cfg.shaft.depth_m / cfg.model.segments.max(1) as f64;
                        let prm = super::params(cfg);
                        let (scheme, _) =
                            LumpedModel::scheme_for(ds, &prm, cfg.sim.dt_s, cfg.model.integrator);
                        format!(" (chose {})", scheme.name())
                    }
                    _ => String::new(),
                };
                format!(
                    ", model.integrator = {}{chosen}",
                    cfg.model.integrator.name()
                )
            }
            _ => String::new(),
        };
        let ropes = match cfg.hoist_rope.ropes_per_side {
            1 => String::new(),
            k => format!(", hoist_rope.ropes_per_side = {k}"),
        };
        format!(
            "hoist_rope.axial_stiffness_n = {:e}, hoist_rope.damping_time_s = {}, {res}{integrator}{ropes}, sim.dt_s = {}",
            cfg.hoist_rope.axial_stiffness_n, cfg.hoist_rope.damping_time_s, cfg.sim.dt_s
        )
    }
}

/// Probe one prescribed tick of the shaft at rest and read the integrator's sub-steps.
pub(crate) fn estimate(cfg: &Config) -> Cost {
    let model = super::build(cfg);
    let mut data = Data::new(&model);
    let _ = crate::plant::rope::step(&model, &model.params, &mut data, &Input::prescribed());
    let substeps = data.out.substeps.max(1);
    let nodes = model.resolution.max(1) * model.params.rope_count.max(1);
    let step_us = substeps as f64 * nodes as f64 * NS_PER_NODE_SUBSTEP * 1e-3;
    let batch_ticks = (model.motion.end_time_s() + cfg.sim.settle_s) / cfg.sim.dt_s;
    Cost {
        substeps_per_tick: substeps,
        nodes,
        step_us,
        batch_ticks,
    }
}

/// A warning for a batch run of `cfg` that would take long, or `None`.
pub(crate) fn batch_warning(cfg: &Config) -> Option<String> {
    let c = estimate(cfg);
    (c.batch_s() > BATCH_WARN_S).then(|| {
        format!(
            "this shaft needs {} rope sub-steps per tick ({}): the batch trip will take about {:.0} s (a step of ~{:.0} us, {:.0} ticks)",
            c.substeps_per_tick,
            Cost::keys(cfg),
            c.batch_s(),
            c.step_us,
            c.batch_ticks
        )
    })
}

/// Refuse a real-time run whose plant step cannot fit the tick.
pub(crate) fn check_realtime(cfg: &Config) -> Result<Cost, String> {
    let c = estimate(cfg);
    let period_us = cfg.sim.dt_s * 1e6;
    if c.step_us > REALTIME_STEP_SHARE * period_us {
        return Err(format!(
            "this shaft needs {} rope sub-steps per tick ({}): a plant step of about {:.0} us does not fit the real-time tick of {:.0} us (at most {:.0} % of it); use fewer segments or a lower stiffness (with model.integrator = explicit also a shorter damping time; imex does not depend on it), or run --lockstep / --fast",
            c.substeps_per_tick,
            Cost::keys(cfg),
            c.step_us,
            period_us,
            REALTIME_STEP_SHARE * 100.0
        ));
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(path: &str) -> Config {
        crate::model::load_config(std::path::Path::new(path)).unwrap()
    }

    #[test]
    fn the_damping_sets_the_substeps_and_extremes_are_refused_in_real_time() {
        let mut c = cfg("config/paper-case2-damped.toml");
        // The implicit damping: eta = 1 s costs 15 sub-steps (the top elements' damping on the
        // explicit drum), not thousands, and runs in real time.
        let imex = estimate(&c);
        assert_eq!(imex.substeps_per_tick, 2);
        c.hoist_rope.damping_time_s = 1.0;
        assert_eq!(estimate(&c).substeps_per_tick, 15);
        assert!(check_realtime(&c).is_ok());
        // The explicit scheme: the damping sets the sub-step, and the extreme is refused.
        c.hoist_rope.damping_time_s = 0.001;
        c.model.integrator = crate::config::LumpedIntegrator::Explicit;
        let base = estimate(&c);
        assert!(check_realtime(&c).is_ok(), "{base:?}");
        c.hoist_rope.damping_time_s = 1.0;
        let heavy = estimate(&c);
        assert!(
            heavy.substeps_per_tick > 50 * base.substeps_per_tick,
            "{base:?} {heavy:?}"
        );
        let e = check_realtime(&c).unwrap_err();
        assert!(e.contains("hoist_rope.damping_time_s = 1"), "{e}");
        assert!(batch_warning(&c).is_some());
        let mut s = cfg("config/paper-case2-damped.toml");
        s.hoist_rope.axial_stiffness_n = 1e11;
        s.model.segments = 1000;
        assert!(check_realtime(&s).is_err());
    }

    /// Every rope of a set is its own chain: the estimate counts each, and the message names
    /// the count.
    #[test]
    fn a_set_of_ropes_costs_each_rope() {
        let one = estimate(&cfg("config/paper-case2-damped.toml"));
        let set = cfg("config/paper-case2-4ropes.toml");
        let four = estimate(&set);
        assert_eq!(four.nodes, 4 * one.nodes);
        assert_eq!(four.step_us, 4.0 * one.step_us);
        assert!(Cost::keys(&set).contains("hoist_rope.ropes_per_side = 4"));
    }
}
