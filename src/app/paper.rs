//! `hoistsim paper`: the paper's case studies 1-3 with every model, as a markdown table
//! and figures in the style of the paper's Figs. 4-13.

use super::simulate::OutputError;
use crate::config::{Config, RopeModelKind};
use crate::plant::Outputs;
use crate::sim::{plot, run_trip, RunResult};
use std::fmt::Write;
use std::path::Path;

/// One run of the table.
pub struct Row {
    /// Case label.
    pub case: &'static str,
    /// The run.
    pub result: RunResult,
    /// Wheel radius, m (to plot drum-surface kinematics).
    pub radius_m: f64,
}

const CASES: &[(&str, &str)] = &[
    ("1 (const. accel., undamped)", "paper-case1.toml"),
    ("2 (eta = 1 ms)", "paper-case2-damped.toml"),
    ("2 (eta = 5 ms)", "paper-case2-damped-5ms.toml"),
    ("3 (sine law, undamped)", "paper-case3-sine.toml"),
];

const MODELS: &[(RopeModelKind, usize)] = &[
    (RopeModelKind::Lumped, 200),
    (RopeModelKind::GalerkinSc, 3),
    (RopeModelKind::Galerkin, 1),
    (RopeModelKind::Galerkin, 3),
    (RopeModelKind::Galerkin, 5),
    (RopeModelKind::Massless, 0),
];

fn run(cfg: &Config, rope: RopeModelKind, res: usize) -> RunResult {
    let mut c = cfg.clone();
    c.model.rope = rope;
    c.model.modes = res.max(1);
    c.model.segments = res.max(2);
    run_trip(&crate::model::build(&c), c.sim.settle_s, 5, |_, _| {})
}

/// Run every case with every model (configs are read from `config_dir`).
pub fn run_all(config_dir: &Path) -> Result<Vec<Row>, crate::config::ConfigError> {
    let mut rows = Vec::new();
    for &(case, file) in CASES {
        let cfg = crate::model::load_config(&config_dir.join(file))?;
        for &(rope, res) in MODELS {
            rows.push(Row {
                case,
                result: run(&cfg, rope, res),
                radius_m: 0.5 * cfg.drum.diameter_m,
            });
        }
    }
    Ok(rows)
}

/// The markdown table.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| case | model | static u1 [m] | max u1 [m] | at t [s] | max trough-to-peak [m] | window [s] | peak wheel tension [kN] | min wheel tension [kN] | slack events | energy residual |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let m = &r.result.summary;
        let b = &m.branch[0];
        let tmax = m.branch[0]
            .peak_tension_drum_n
            .max(m.branch[1].peak_tension_drum_n);
        let tmin = m.branch[0]
            .min_tension_drum_n
            .min(m.branch[1].min_tension_drum_n);
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} | {:.3} | {:.2} | {:.3} | {:.2}-{:.2} | {:.0} | {:.0} | {} | {:.1e} |",
            r.case,
            m.model,
            b.static_elongation_m,
            b.max_elongation_m,
            b.max_elongation_t_s,
            b.max_swing.amplitude_m,
            b.max_swing.from_s,
            b.max_swing.to_s,
            tmax / 1e3,
            tmin / 1e3,
            m.slack_events,
            m.max_energy_residual_rel
        );
    }
    s
}

fn series<'a>(
    label: &'a str,
    r: &RunResult,
    t_max: f64,
    f: impl Fn(&Outputs) -> f64,
) -> plot::Series<'a> {
    plot::Series {
        label,
        points: r
            .trace
            .iter()
            .filter(|o| o.t_s <= t_max)
            .map(|o| (o.t_s, f(o)))
            .collect(),
    }
}

/// Write the comparison figures into `dir`.
pub fn figures(dir: &Path, rows: &[Row]) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let find = |case_prefix: &str, model: &str| {
        rows.iter()
            .find(|r| r.case.starts_with(case_prefix) && r.result.summary.model == model)
            .map(|r| &r.result)
            .expect("run exists")
    };
    let c1 = |m: &str| find("1 ", m);
    let full = 120.0;
    let u1 = |o: &Outputs| o.branch[0].elongation_m;
    let r1 = |o: &Outputs| o.branch[0].elongation_rate_m_s;
    let u2 = |o: &Outputs| o.branch[1].elongation_m;
    let r2 = |o: &Outputs| o.branch[1].elongation_rate_m_s;
    let lumped = "lumped n=200";
    let radius = rows.first().map(|r| r.radius_m).unwrap_or(1.0);
    let figs: Vec<(&str, &str, &str, Vec<plot::Series<'_>>)> = vec![
        (
            "fig04_cabin1_depth.png",
            "Case 1: depth of cabin 1",
            "depth [m]",
            vec![series(lumped, c1(lumped), full, |o| o.cabin[0].depth_m)],
        ),
        (
            "fig05_elongation_branch1.png",
            "Case 1: elongation of branch 1",
            "u1 [m]",
            vec![
                series(lumped, c1(lumped), full, u1),
                series("galerkin N=1 (paper)", c1("galerkin N=1"), full, u1),
                series("galerkin-sc N=3", c1("galerkin-sc N=3"), full, u1),
            ],
        ),
        (
            "fig06_rate_branch1.png",
            "Case 1: deformation velocity of branch 1",
            "du1/dt [m/s]",
            vec![series(lumped, c1(lumped), full, r1)],
        ),
        (
            "fig07_elongation_branch2.png",
            "Case 1: elongation of branch 2",
            "u2 [m]",
            vec![series(lumped, c1(lumped), full, u2)],
        ),
        (
            "fig08_rate_branch2.png",
            "Case 1: deformation velocity of branch 2",
            "du2/dt [m/s]",
            vec![series(lumped, c1(lumped), full, r2)],
        ),
        (
            "fig09_with_without_rope_mass.png",
            "Case 1: branch 1 with and without rope mass (first 30 s)",
            "u1 [m]",
            vec![
                series("distributed mass (lumped n=200)", c1(lumped), 30.0, u1),
                series("massless rope", c1("massless"), 30.0, u1),
            ],
        ),
        (
            "fig10_damping.png",
            "Case 1/2: branch 1 undamped and damped",
            "u1 [m]",
            vec![
                series("undamped", c1(lumped), full, u1),
                series("eta = 1 ms", find("2 (eta = 1", lumped), full, u1),
                series("eta = 5 ms", find("2 (eta = 5", lumped), full, u1),
            ],
        ),
        (
            "fig11_damping_rate.png",
            "Case 1/2: deformation velocity of branch 1",
            "du1/dt [m/s]",
            vec![
                series("undamped", c1(lumped), full, r1),
                series("eta = 5 ms", find("2 (eta = 5", lumped), full, r1),
            ],
        ),
        (
            "fig12_sine_law.png",
            "Case 3: sine law speed [m/s] and acceleration [m/s^2]",
            "",
            vec![
                series("speed", find("3 ", lumped), full, |o| {
                    -o.cabin[0].velocity_m_s
                }),
                series(
                    "drum surface acceleration",
                    find("3 ", lumped),
                    full,
                    move |o| o.drum_accel_rad_s2 * radius,
                ),
            ],
        ),
        (
            "fig13_sine_vs_constant.png",
            "Case 1 vs 3: branch 1, constant vs sine acceleration (first 30 s)",
            "u1 [m]",
            vec![
                series("constant acceleration", c1(lumped), 30.0, u1),
                series("sine acceleration", find("3 ", lumped), 30.0, u1),
            ],
        ),
        (
            "tension_case1.png",
            "Case 1: wheel-side tension of branch 1, undamped vs damped",
            "T [kN]",
            vec![
                series("undamped", c1(lumped), full, |o| {
                    o.branch[0].tension_drum_n / 1e3
                }),
                series("eta = 1 ms", find("2 (eta = 1", lumped), full, |o| {
                    o.branch[0].tension_drum_n / 1e3
                }),
            ],
        ),
    ];
    for (name, title, y, s) in figs {
        plot::line_plot(&dir.join(name), title, "t [s]", y, &s)?;
    }
    Ok(())
}
