//! Streaming analysis of a run, fed every tick (not only the traced ones), so extrema and
//! oscillation amplitudes are found at full time resolution.

use crate::plant::Outputs;
use crate::plant::Params;
use serde::Serialize;

/// Hysteresis of the extremum detector, m: a peak counts once the signal has dropped this
/// far below it (keeps high-mode ripple from splitting one swing into many).
pub const EXTREMUM_HYSTERESIS_M: f64 = 1e-3;

/// Largest trough-to-peak swing of a signal between consecutive extrema.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Swing {
    /// Peak minus trough, m.
    pub amplitude_m: f64,
    /// Time of the first extremum of the swing, s.
    pub from_s: f64,
    /// Time of the second extremum, s.
    pub to_s: f64,
}

/// Per-branch figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct BranchSummary {
    /// Elongation at the cabin at the start (static equilibrium of the model), m.
    pub static_elongation_m: f64,
    /// Closed-form static elongation (P L + q L^2/2) / EA at the start, m.
    pub static_elongation_closed_form_m: f64,
    /// Largest elongation, m.
    pub max_elongation_m: f64,
    /// When it occurred, s.
    pub max_elongation_t_s: f64,
    /// Largest trough-to-peak oscillation of the elongation.
    pub max_swing: Swing,
    /// Highest rope tension at the wheel, N.
    pub peak_tension_drum_n: f64,
    /// When, s.
    pub peak_tension_drum_t_s: f64,
    /// Lowest rope tension at the wheel, N.
    pub min_tension_drum_n: f64,
    /// Highest tension at the cabin, N.
    pub peak_tension_cabin_n: f64,
    /// Lowest tension at the cabin, N.
    pub min_tension_cabin_n: f64,
}

/// Whole-run summary (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Summary {
    /// Model label.
    pub model: String,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Ticks run.
    pub ticks: u64,
    /// Branches 1 and 2.
    pub branch: [BranchSummary; 2],
    /// Peak drive torque magnitude, N m.
    pub peak_drive_torque_nm: f64,
    /// Final depth of cabin 1, m.
    pub final_depth1_m: f64,
    /// Slack events over the run.
    pub slack_events: u64,
    /// Largest |energy residual| relative to the largest energy moved, dimensionless.
    pub max_energy_residual_rel: f64,
    /// Static safety factor at the start: breaking strength / static wheel-side tension.
    pub static_safety_factor: f64,
    /// Lowest dynamic safety factor over the run: breaking strength / peak tension.
    pub min_dynamic_safety_factor: f64,
    /// Wall-clock seconds the run took (not part of the deterministic trace).
    pub wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Plant fault that ended the run early, if any.
    pub fault: Option<String>,
}

/// Extremum detector: extrema are located on a detection signal (the elongation minus its
/// quasi-static part, so a slow trend is not a swing) and measured on the reported signal
/// (the total elongation, the paper's definition).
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
pub struct Analyzer {
    s: Summary,
    ext: [Extrema; 2],
    e0: f64,
    max_moved: f64,
    max_resid: f64,
    breaking_n: f64,
    params: Params,
}

impl Analyzer {
    /// Start from the initial outputs.
    pub fn new(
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
            ext: Default::default(),
            max_moved: 0.0,
            max_resid: 0.0,
        };
        a.s.model = model;
        for b in 0..2 {
            let br = &mut a.s.branch[b];
            br.static_elongation_m = initial.branch[b].elongation_m;
            br.static_elongation_closed_form_m = closed_form[b];
            br.max_elongation_m = f64::MIN;
            br.peak_tension_drum_n = f64::MIN;
            br.min_tension_drum_n = f64::MAX;
            br.peak_tension_cabin_n = f64::MIN;
            br.min_tension_cabin_n = f64::MAX;
        }
        let t_static = initial.branch[0]
            .tension_drum_n
            .max(initial.branch[1].tension_drum_n);
        a.s.static_safety_factor = breaking_n / t_static;
        a.feed(initial);
        a
    }

    /// Elongation the branch would have moving rigidly with the wheel at its current length
    /// and acceleration: g_eff (M l + rho l^2 / 2) / EA with g_eff = g - branch acceleration.
    fn quasi_static_m(&self, b: usize, o: &Outputs) -> f64 {
        let p = &self.params;
        let l = o.branch[b].length_m;
        let a_branch = crate::plant::BRANCH_SIGN[b] * p.radius_m * o.drum_accel_rad_s2;
        (p.g_m_s2 - a_branch) * (p.end_mass_kg(b, l) * l + 0.5 * p.rho_c_kg_m * l * l) / p.ea_n
    }

    /// Feed one tick's outputs.
    pub fn feed(&mut self, o: &Outputs) {
        for b in 0..2 {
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
            let dynamic = x.elongation_m - self.quasi_static_m(b, o);
            self.ext[b].feed(o.t_s, dynamic, x.elongation_m);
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
    pub fn finish(mut self, ticks: u64, wall_time_s: f64, fault: Option<String>) -> Summary {
        for b in 0..2 {
            self.s.branch[b].max_swing = self.ext[b].best;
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
}
