//! Streaming analysis of a run, fed every tick (not only the traced ones), so extrema and
//! oscillation amplitudes are found at full time resolution.

use crate::plant::Outputs;
use crate::plant::Params;
use serde::Serialize;

/// Hysteresis of the extremum detector, m: a peak counts once the signal has dropped this
/// far below it (keeps high-mode ripple from splitting one swing into many).
pub(crate) const EXTREMUM_HYSTERESIS_M: f64 = 1e-3;

/// Largest trough-to-peak swing of a signal between consecutive extrema (a trough and the
/// next peak, or a peak and the next trough: half an oscillation period apart).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Swing {
    /// Peak minus trough, m.
    pub amplitude_m: f64,
    /// Time of the first extremum of the swing, s.
    pub(crate) from_s: f64,
    /// Time of the second extremum, s.
    pub(crate) to_s: f64,
}

/// Per-branch figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct BranchSummary {
    /// Elongation at the cabin at the start (static equilibrium of the model), m.
    pub static_elongation_m: f64,
    /// Closed-form static elongation (P L + q L^2/2) / EA at the start, m.
    pub(crate) static_elongation_closed_form_m: f64,
    /// Largest elongation, m.
    pub max_elongation_m: f64,
    /// When it occurred, s.
    pub max_elongation_t_s: f64,
    /// Largest trough-to-peak step of the raw elongation between consecutive extrema of its
    /// dynamic part. On a branch whose length changes this includes the quasi-static growth
    /// between the two extrema, so it is not the oscillation amplitude (earlier versions
    /// reported it as `max_swing`).
    pub(crate) raw_elongation_swing: Swing,
    /// Largest dynamic elongation: the elongation minus the quasi-static elongation for the
    /// current length, acceleration and speed ([`Params::quasi_static_elongation_m`]), m.
    pub(crate) max_dynamic_elongation_m: f64,
    /// When, s.
    pub(crate) max_dynamic_elongation_t_s: f64,
    /// Smallest (most negative) dynamic elongation, m.
    pub(crate) min_dynamic_elongation_m: f64,
    /// Largest trough-to-peak swing of the dynamic elongation between consecutive extrema:
    /// the oscillation's peak-to-peak amplitude, with its window.
    pub dynamic_swing: Swing,
    /// Highest rope tension at the wheel, N.
    pub(crate) peak_tension_drum_n: f64,
    /// When, s.
    pub(crate) peak_tension_drum_t_s: f64,
    /// Lowest rope tension at the wheel, N.
    pub(crate) min_tension_drum_n: f64,
    /// Highest tension at the cabin, N.
    pub(crate) peak_tension_cabin_n: f64,
    /// Lowest tension at the cabin, N.
    pub(crate) min_tension_cabin_n: f64,
}

/// One rope of a set: its tension extremes, N (`[branch]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct RopeSummary {
    /// Highest tension where it leaves the wheel, per branch, N.
    pub peak_tension_drum_n: [f64; 2],
    /// Highest tension at the conveyance, per branch, N.
    pub peak_tension_cabin_n: [f64; 2],
    /// Lowest tension at the conveyance, per branch, N.
    pub min_tension_cabin_n: [f64; 2],
    /// Its creep in its groove at the end of the run (`Outputs::rope_creep_m`), m.
    pub final_creep_m: f64,
    /// Its fastest creep relative to its groove, m/s (magnitude).
    pub max_creep_speed_m_s: f64,
}

/// How the ropes of a set shared the load over the run (only for more than one rope per side).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct RopeSetSummary {
    /// Head ropes per side.
    pub ropes: usize,
    /// Each rope, in groove order.
    pub rope: Vec<RopeSummary>,
    /// Largest spread of the ropes' tensions at a conveyance (highest minus lowest rope),
    /// per branch, N.
    pub max_spread_cabin_n: [f64; 2],
    /// When, per branch, s.
    pub max_spread_t_s: [f64; 2],
    /// Largest deviation of one rope from the set's mean at a conveyance, relative to the
    /// mean, per branch, % (while the mean is positive).
    pub max_imbalance_percent: [f64; 2],
}

/// Whole-run summary (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Summary {
    /// Model label.
    pub model: String,
    /// Tail-rope formulation (`tail_rope.formulation`).
    pub(crate) tail_formulation: String,
    /// Simulated time, s.
    pub(crate) duration_s: f64,
    /// Ticks run.
    pub(crate) ticks: u64,
    /// Branches 1 and 2.
    pub branch: [BranchSummary; 2],
    /// Peak drive torque magnitude, N m.
    pub(crate) peak_drive_torque_nm: f64,
    /// Final depth of cabin 1, m.
    pub(crate) final_depth1_m: f64,
    /// Slack events over the run.
    pub(crate) slack_events: u64,
    /// Largest |energy residual| relative to the largest energy moved, dimensionless.
    pub max_energy_residual_rel: f64,
    /// Static safety factor at the start: breaking strength / static wheel-side tension.
    pub(crate) static_safety_factor: f64,
    /// Lowest dynamic safety factor over the run: breaking strength / peak tension.
    pub(crate) min_dynamic_safety_factor: f64,
    /// Wall-clock seconds the run took (not part of the deterministic trace).
    pub(crate) wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub(crate) real_time_factor: f64,
    /// Plant fault that ended the run early, if any.
    pub fault: Option<String>,
    /// A set of head ropes: how its ropes shared the load (absent for one rope per side).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rope_set: Option<RopeSetSummary>,
}

/// Extremum detector: extrema are located on a detection signal (the elongation minus its
/// quasi-static part, so a slow trend is not a swing) and measured on a reported signal (the
/// dynamic elongation itself, or the raw elongation).
#[derive(Debug, Clone, Copy, Default)]
struct Extrema {
    looking_for_peak: bool,
    cand: f64,
    cand_t: f64,
    cand_x: f64,
    last: Option<(f64, f64)>,
    best: Swing,
    started: bool,
}

impl Extrema {
    fn feed(&mut self, t: f64, x: f64, report: f64) {
        if !self.started {
            *self = Extrema {
                looking_for_peak: true,
                cand: x,
                cand_t: t,
                cand_x: report,
                last: Some((t, report)),
                best: Swing::default(),
                started: true,
            };
            return;
        }
        let confirmed = if self.looking_for_peak {
            if x > self.cand {
                self.cand = x;
                self.cand_t = t;
                self.cand_x = report;
            }
            x < self.cand - EXTREMUM_HYSTERESIS_M
        } else {
            if x < self.cand {
                self.cand = x;
                self.cand_t = t;
                self.cand_x = report;
            }
            x > self.cand + EXTREMUM_HYSTERESIS_M
        };
        if confirmed {
            if let Some((tl, xl)) = self.last {
                let a = (self.cand_x - xl).abs();
                if a > self.best.amplitude_m {
                    self.best = Swing {
                        amplitude_m: a,
                        from_s: tl,
                        to_s: self.cand_t,
                    };
                }
            }
            self.last = Some((self.cand_t, self.cand_x));
            self.looking_for_peak = !self.looking_for_peak;
            self.cand = x;
            self.cand_t = t;
            self.cand_x = report;
        }
    }
}

/// Accumulates a [`Summary`] tick by tick.
#[derive(Debug, Clone)]
pub(crate) struct Analyzer {
    s: Summary,
    /// Raw-elongation swings (extrema of the dynamic part, measured on the raw elongation).
    ext_raw: [Extrema; 2],
    /// Dynamic-elongation swings.
    ext_dyn: [Extrema; 2],
    e0: f64,
    max_moved: f64,
    max_resid: f64,
    breaking_n: f64,
    params: Params,
}

impl Analyzer {
    /// Start from the initial outputs.
    pub(crate) fn new(
        model: String,
        params: &Params,
        initial: &Outputs,
        initial_mechanical_j: f64,
    ) -> Self {
        let closed_form = [
            params.static_elongation_m(0, params.l0_m[0]),
            params.static_elongation_m(1, params.l0_m[1]),
        ];
        let breaking_n = params.breaking_strength_n;
        let mut a = Analyzer {
            e0: initial_mechanical_j,
            breaking_n,
            params: *params,
            s: Summary::default(),
            ext_raw: Default::default(),
            ext_dyn: Default::default(),
            max_moved: 0.0,
            max_resid: 0.0,
        };
        a.s.model = model;
        a.s.tail_formulation = params.tail.name().to_string();
        for b in 0..2 {
            let br = &mut a.s.branch[b];
            br.static_elongation_m = initial.branch[b].elongation_m;
            br.static_elongation_closed_form_m = closed_form[b];
            br.max_elongation_m = f64::MIN;
            br.max_dynamic_elongation_m = f64::MIN;
            br.min_dynamic_elongation_m = f64::MAX;
            br.peak_tension_drum_n = f64::MIN;
            br.min_tension_drum_n = f64::MAX;
            br.peak_tension_cabin_n = f64::MIN;
            br.min_tension_cabin_n = f64::MAX;
        }
        let t_static = initial.branch[0]
            .tension_drum_n
            .max(initial.branch[1].tension_drum_n);
        a.s.static_safety_factor = breaking_n / t_static;
        let k = params.rope_count;
        if k > 1 {
            a.s.rope_set = Some(RopeSetSummary {
                ropes: k,
                rope: vec![
                    RopeSummary {
                        peak_tension_drum_n: [f64::MIN; 2],
                        peak_tension_cabin_n: [f64::MIN; 2],
                        min_tension_cabin_n: [f64::MAX; 2],
                        final_creep_m: 0.0,
                        max_creep_speed_m_s: 0.0,
                    };
                    k
                ],
                ..RopeSetSummary::default()
            });
        }
        a.feed(initial);
        a
    }

    /// Elongation the branch would have moving rigidly with the wheel at its current length,
    /// acceleration and speed (the drum's: the prescribed law in a batch run).
    fn quasi_static_m(&self, b: usize, o: &Outputs) -> f64 {
        let p = &self.params;
        let sig = crate::plant::BRANCH_SIGN[b] * p.radius_m;
        p.quasi_static_elongation_m(
            b,
            o.branch[b].length_m,
            sig * o.drum_accel_rad_s2,
            sig * o.drum_speed_rad_s,
        )
    }

    /// Feed one tick's outputs.
    pub(crate) fn feed(&mut self, o: &Outputs) {
        for b in 0..2 {
            let dynamic = o.branch[b].elongation_m - self.quasi_static_m(b, o);
            let br = &mut self.s.branch[b];
            let x = &o.branch[b];
            if x.elongation_m > br.max_elongation_m {
                br.max_elongation_m = x.elongation_m;
                br.max_elongation_t_s = o.t_s;
            }
            if x.tension_drum_n > br.peak_tension_drum_n {
                br.peak_tension_drum_n = x.tension_drum_n;
                br.peak_tension_drum_t_s = o.t_s;
            }
            br.min_tension_drum_n = br.min_tension_drum_n.min(x.tension_drum_n);
            br.peak_tension_cabin_n = br.peak_tension_cabin_n.max(x.tension_cabin_n);
            br.min_tension_cabin_n = br.min_tension_cabin_n.min(x.tension_cabin_n);
            if dynamic > br.max_dynamic_elongation_m {
                br.max_dynamic_elongation_m = dynamic;
                br.max_dynamic_elongation_t_s = o.t_s;
            }
            br.min_dynamic_elongation_m = br.min_dynamic_elongation_m.min(dynamic);
            self.ext_raw[b].feed(o.t_s, dynamic, x.elongation_m);
            self.ext_dyn[b].feed(o.t_s, dynamic, dynamic);
        }
        if let Some(set) = &mut self.s.rope_set {
            for b in 0..2 {
                let (mut lo, mut hi, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
                for (i, r) in set.rope.iter_mut().enumerate() {
                    if b == 0 {
                        r.final_creep_m = o.rope_creep_m[i];
                        r.max_creep_speed_m_s =
                            r.max_creep_speed_m_s.max(o.rope_creep_speed_m_s[i].abs());
                    }
                    let [w, c] = o.rope_tension_n[b][i];
                    r.peak_tension_drum_n[b] = r.peak_tension_drum_n[b].max(w);
                    r.peak_tension_cabin_n[b] = r.peak_tension_cabin_n[b].max(c);
                    r.min_tension_cabin_n[b] = r.min_tension_cabin_n[b].min(c);
                    lo = lo.min(c);
                    hi = hi.max(c);
                    sum += c;
                }
                if hi - lo > set.max_spread_cabin_n[b] {
                    set.max_spread_cabin_n[b] = hi - lo;
                    set.max_spread_t_s[b] = o.t_s;
                }
                let mean = sum / set.ropes as f64;
                if mean > 0.0 {
                    let dev = (hi - mean).max(mean - lo) / mean * 100.0;
                    set.max_imbalance_percent[b] = set.max_imbalance_percent[b].max(dev);
                }
            }
        }
        self.s.peak_drive_torque_nm = self.s.peak_drive_torque_nm.max(o.drive_torque_nm.abs());
        self.s.final_depth1_m = o.cabin[0].depth_m;
        self.s.slack_events = o.slack_events;
        self.s.duration_s = o.t_s;
        let e = &o.energy;
        let moved = e.drive_work_j.abs()
            + e.dissipated_j
            + e.friction_work_j
            + (e.mechanical_j() - self.e0).abs();
        self.max_moved = self.max_moved.max(moved);
        self.max_resid = self.max_resid.max(e.residual_j(self.e0).abs());
    }

    /// Finish.
    pub(crate) fn finish(mut self, ticks: u64, wall_time_s: f64, fault: Option<String>) -> Summary {
        for b in 0..2 {
            self.s.branch[b].raw_elongation_swing = self.ext_raw[b].best;
            self.s.branch[b].dynamic_swing = self.ext_dyn[b].best;
        }
        self.s.ticks = ticks;
        self.s.max_energy_residual_rel = if self.max_moved > 0.0 {
            self.max_resid / self.max_moved
        } else {
            0.0
        };
        let peak = self.s.branch[0]
            .peak_tension_drum_n
            .max(self.s.branch[1].peak_tension_drum_n);
        self.s.min_dynamic_safety_factor = self.breaking_n / peak;
        self.s.wall_time_s = wall_time_s;
        self.s.real_time_factor = if wall_time_s > 0.0 {
            self.s.duration_s / wall_time_s
        } else {
            f64::INFINITY
        };
        self.s.fault = fault;
        self.s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extremum_detector_finds_the_largest_swing_of_a_sine() {
        let mut e = Extrema::default();
        for i in 0..10000 {
            let t = i as f64 * 1e-3;
            let amp = if t < 5.0 { 0.1 } else { 0.4 };
            let x = 3.0 + amp * (2.0 * std::f64::consts::PI * t).sin();
            e.feed(t, x, x);
        }
        // largest swing: from a trough of the small wave to a peak of the big one, or big to big
        assert!((e.best.amplitude_m - 0.8).abs() < 1e-3, "{:?}", e.best);
        assert!(e.best.to_s > 5.0);
    }

    fn params() -> Params {
        Params {
            g_m_s2: 9.81,
            radius_m: 2.25,
            wheel_inertia_kg_m2: 2e4,
            rope_on_wheel_m: 7.0,
            coulomb_friction_nm: 0.0,
            viscous_friction_nm_per_rad_s: 0.0,
            rho_c_kg_m: 7.86,
            ea_n: 1.5246e8,
            eta_s: 0.0,
            breaking_strength_n: 9e5,
            rho_b_kg_m: 10.48,
            cabin_mass_kg: [59_500.0, 40_000.0],
            depth_m: 960.0,
            min_branch_m: 10.0,
            l0_m: [930.0, 30.0],
            tail: crate::plant::TailFormulation::MomentumFlux,
            rope_count: 1,
            ropes: [crate::plant::params::equivalent_rope(1.5246e8, 7.86, 2.25, 7.0);
                crate::plant::MAX_ROPES],
            ropes_on_wheel_kg_m2: 7.86 * 7.0 * 2.25 * 2.25,
        }
    }

    /// A branch shortening at constant speed (its quasi-static elongation falls by metres)
    /// with a small oscillation on top: the dynamic swing is the oscillation's peak to peak,
    /// the raw swing is not.
    #[test]
    fn dynamic_swing_is_the_oscillation_not_the_quasi_static_trend() {
        let p = params();
        // At rest the quasi-static elongation is the closed-form static one; an upward
        // acceleration of g/10 stretches the branch by a tenth more (no flux at rest).
        let st = p.static_elongation_m(0, 930.0);
        assert!((p.quasi_static_elongation_m(0, 930.0, 0.0, 0.0) - st).abs() < 1e-12 * st);
        let up = p.quasi_static_elongation_m(0, 930.0, -0.981, 0.0);
        assert!((up / st - 1.1).abs() < 1e-12);
        let (amp, v, w) = (0.03, 9.0, 2.0 * std::f64::consts::PI / 3.9);
        let out = |t: f64| {
            let mut o = Outputs {
                t_s: t,
                drum_speed_rad_s: v / p.radius_m,
                ..Outputs::default()
            };
            for b in 0..2 {
                let l = p.l0_m[b] + crate::plant::BRANCH_SIGN[b] * v * t;
                let c = crate::plant::BRANCH_SIGN[b] * v;
                o.branch[b].length_m = l;
                o.branch[b].elongation_m =
                    p.quasi_static_elongation_m(b, l, 0.0, c) + amp * (w * t).sin();
                o.branch[b].tension_drum_n = 1.0;
                o.branch[b].tension_cabin_n = 1.0;
            }
            o
        };
        let mut a = Analyzer::new("synthetic".into(), &p, &out(0.0), 0.0);
        for i in 1..60_000 {
            a.feed(&out(i as f64 * 1e-3));
        }
        let s = a.finish(60_000, 1.0, None);
        let b = &s.branch[0];
        assert!(
            (b.dynamic_swing.amplitude_m - 2.0 * amp).abs() < 1e-4,
            "{:?}",
            b.dynamic_swing
        );
        // One half period between the two extrema.
        let half = b.dynamic_swing.to_s - b.dynamic_swing.from_s;
        assert!((half - 1.95).abs() < 0.01, "window {half} s");
        assert!((b.max_dynamic_elongation_m - amp).abs() < 1e-6);
        assert!((b.min_dynamic_elongation_m + amp).abs() < 1e-6);
        // The quasi-static part falls by about 6 mm per half period on the shortening branch:
        // the raw swing between the same extrema is larger than the oscillation.
        assert!(
            b.raw_elongation_swing.amplitude_m > 2.0 * amp + 1e-3,
            "{:?}",
            b.raw_elongation_swing
        );
    }
}
