//! `hoistsim paper`: the paper's case studies 1-3 with every model, as a markdown table
//! and figures in the style of the paper's Figs. 4-13.

use super::error::OutputError;
use super::error::PaperError;
use crate::config::{Config, RopeModelKind};
use crate::plant::Outputs;
use crate::sim::{plot, run_trip, RunResult};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// `hoistsim paper`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Directory holding the paper-case*.toml configs.
    #[arg(long, default_value = "config")]
    pub(crate) config_dir: PathBuf,
    /// Output directory for validation-table.md and the figures.
    #[arg(long, default_value = "out/paper")]
    pub(crate) out: PathBuf,
}

/// Run the paper's case studies 1-3 with every model: validation table and figures. A bar
/// on a terminal; elsewhere (CI logs, pipes) one plain line per run, since indicatif draws
/// nothing when stderr is not a terminal.
pub fn exec(a: Args) -> super::Result<super::Ended> {
    let bar = indicatif::ProgressBar::new(RUNS as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "paper [{bar:30}] {pos}/{len} runs ({elapsed}, ~{eta} left) {msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let mut n = 0usize;
    let text = write_all(&a.config_dir, &a.out, &mut |done| {
        n += 1;
        if tty {
            bar.inc(1);
            bar.set_message(done.to_string());
        } else {
            let line = format!("paper: run {n}/{RUNS}: {done}\n");
            let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
        }
    })?;
    bar.finish_and_clear();
    print!("{text}");
    println!("wrote {}", a.out.display());
    Ok(super::Ended::Pass)
}

/// One run of the table.
pub(crate) struct Row {
    /// Case label.
    pub(crate) case: &'static str,
    /// The run.
    pub(crate) result: RunResult,
    /// Wheel radius, m (to plot drum-surface kinematics).
    pub(crate) radius_m: f64,
    /// End of the trip (the drum at rest at the target), s.
    pub(crate) trip_end_s: f64,
}

const CASES: &[(&str, &str)] = &[
    ("1 (const. accel., undamped)", "paper-case1.toml"),
    ("2 (eta = 1 ms)", "paper-case2-damped.toml"),
    ("2 (eta = 5 ms)", "paper-case2-damped-5ms.toml"),
    ("3 (sine law, undamped)", "paper-case3-sine.toml"),
];

const MODELS: &[(RopeModelKind, usize)] = &[
    (RopeModelKind::Lumped, 200),
    (RopeModelKind::Lumped, 800),
    (RopeModelKind::GalerkinSc, 1),
    (RopeModelKind::GalerkinSc, 3),
    (RopeModelKind::GalerkinSc, 10),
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

/// One case under the other tail-rope formulation (`tail_rope.formulation = "rigid"`).
pub(crate) struct TailRow {
    /// Case label.
    pub(crate) case: &'static str,
    /// Model label.
    pub(crate) model: String,
    /// The momentum-flux run (the default).
    pub(crate) flux: RunResult,
    /// The rigid run.
    pub(crate) rigid: RunResult,
}

/// One run of `paper`: a case's config with a rope model at a resolution.
struct Job {
    case: &'static str,
    cfg: Config,
    rope: RopeModelKind,
    res: usize,
}

/// Run `jobs` on every core (results in the jobs' order: the tables and figures are the
/// same as one thread's); `progress` is told each run as it finishes.
fn run_jobs(jobs: &[Job], progress: &mut dyn FnMut(&str)) -> Result<Vec<RunResult>, PaperError> {
    let results = crate::sim::parallel::map_ordered(
        jobs,
        |j| run(&j.cfg, j.rope, j.res),
        |i, r| {
            let tail = match jobs[i].cfg.tail_rope.formulation {
                crate::config::TailFormulationKind::MomentumFlux => "",
                crate::config::TailFormulationKind::Rigid => ", rigid tail",
            };
            progress(&format!("case {}, {}{tail}", jobs[i].case, r.summary.model));
        },
    );
    jobs.iter()
        .zip(results)
        .map(|(j, r)| {
            r.ok_or_else(|| PaperError::RunPanicked {
                case: j.case,
                model: format!("{} {}", j.rope.name(), j.res),
            })
        })
        .collect()
}

/// The runs of the case table: every case with every model.
fn case_jobs(config_dir: &Path) -> Result<Vec<Job>, crate::config::ConfigError> {
    let mut jobs = Vec::new();
    for &(case, file) in CASES {
        let cfg = crate::model::load_config(&config_dir.join(file))?;
        for &(rope, res) in MODELS {
            jobs.push(Job {
                case,
                cfg: cfg.clone(),
                rope,
                res,
            });
        }
    }
    Ok(jobs)
}

/// The runs of the tail table: every case with lumped n = 200 and galerkin-sc N = 3, each
/// with the momentum-flux tail, then the rigid one.
fn tail_jobs(config_dir: &Path) -> Result<Vec<Job>, crate::config::ConfigError> {
    use crate::config::TailFormulationKind;
    let mut jobs = Vec::new();
    for &(case, file) in CASES {
        let cfg = crate::model::load_config(&config_dir.join(file))?;
        for (rope, res) in [(RopeModelKind::Lumped, 200), (RopeModelKind::GalerkinSc, 3)] {
            for f in [
                TailFormulationKind::MomentumFlux,
                TailFormulationKind::Rigid,
            ] {
                let mut c = cfg.clone();
                c.tail_rope.formulation = f;
                jobs.push(Job {
                    case,
                    cfg: c,
                    rope,
                    res,
                });
            }
        }
    }
    Ok(jobs)
}

/// The case table's rows of its runs.
fn rows_of(jobs: &[Job], results: Vec<RunResult>) -> Vec<Row> {
    jobs.iter()
        .zip(results)
        .map(|(j, result)| Row {
            case: j.case,
            result,
            radius_m: 0.5 * j.cfg.drum.diameter_m,
            trip_end_s: crate::model::motion_law(&j.cfg.trip).end_time_s(),
        })
        .collect()
}

/// The tail table's rows of its runs (pairs: momentum flux, rigid).
fn tails_of(jobs: &[Job], results: Vec<RunResult>) -> Vec<TailRow> {
    let mut rows = Vec::new();
    let mut it = jobs.iter().zip(results);
    while let (Some((j, flux)), Some((_, rigid))) = (it.next(), it.next()) {
        rows.push(TailRow {
            case: j.case,
            model: flux.summary.model.clone(),
            flux,
            rigid,
        });
    }
    rows
}

/// The two tail formulations side by side.
pub(crate) fn tail_table(rows: &[TailRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| case | model | max u1 [m] flux / rigid | dynamic swing u1 [m] flux / rigid | largest difference of u1 [mm] | at t [s] | energy residual flux / rigid | mass-change work, rigid [kJ] |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for r in rows {
        let (f, g) = (&r.flux.summary, &r.rigid.summary);
        let (mut d, mut at) = (0.0f64, 0.0);
        for (a, b) in r.flux.trace.iter().zip(&r.rigid.trace) {
            let x = (a.branch[0].elongation_m - b.branch[0].elongation_m).abs();
            if x > d {
                d = x;
                at = a.t_s;
            }
        }
        let mc = r
            .rigid
            .trace
            .last()
            .map(|o| o.energy.mass_change_work_j)
            .unwrap_or(0.0);
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} / {:.3} | {:.3} / {:.3} | {:.1} | {:.2} | {:.1e} / {:.1e} | {:.1} |",
            r.case,
            r.model,
            f.branch[0].max_elongation_m,
            g.branch[0].max_elongation_m,
            f.branch[0].dynamic_swing.amplitude_m,
            g.branch[0].dynamic_swing.amplitude_m,
            1e3 * d,
            at,
            f.max_energy_residual_rel,
            g.max_energy_residual_rel,
            mc / 1e3
        );
    }
    s
}

/// Runs [`write_all`] makes: every case with every model, and the tail comparison.
pub(crate) const RUNS: usize = CASES.len() * MODELS.len() + CASES.len() * 4;

/// Run everything and write `validation-table.md` (the three tables) and the figures into
/// `out`; returns the tables' text. `progress` is told each finished run (of [`RUNS`]).
pub(crate) fn write_all(
    config_dir: &Path,
    out: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<String, PaperError> {
    // One batch of every run, so the cores stay busy to the end.
    let cases = case_jobs(config_dir)?;
    let n_cases = cases.len();
    let mut jobs = cases;
    jobs.extend(tail_jobs(config_dir)?);
    let mut results = run_jobs(&jobs, progress)?;
    let tail_results = results.split_off(n_cases);
    let rows = rows_of(&jobs[..n_cases], results);
    let tails = tails_of(&jobs[n_cases..], tail_results);
    let text = format!(
        "## Case studies\n\n{}\n## Tensions against lumped n = 200\n\n{}\n## Tail-rope formulations\n\n{}",
        table(&rows),
        tension_table(&rows),
        tail_table(&tails)
    );
    std::fs::create_dir_all(out).map_err(|source| OutputError::Io {
        path: out.display().to_string(),
        source,
    })?;
    let p = out.join("validation-table.md");
    std::fs::write(&p, &text).map_err(|source| OutputError::Io {
        path: p.display().to_string(),
        source,
    })?;
    figures(out, &rows)?;
    Ok(text)
}

/// The markdown table.
pub(crate) fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| case | model | static u1 [m] | max u1 [m] | at t [s] | dynamic swing u1 [m] | window [s] | raw swing u1 [m] | wheel tension at t = 0 [kN] | peak wheel tension [kN] | min wheel tension [kN] | slack events | energy residual |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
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
            "| {} | {} | {:.3} | {:.3} | {:.2} | {:.3} | {:.2}-{:.2} | {:.3} | {:.1} | {:.0} | {:.0} | {} | {:.1e} |",
            r.case,
            m.model,
            b.static_elongation_m,
            b.max_elongation_m,
            b.max_elongation_t_s,
            b.dynamic_swing.amplitude_m,
            b.dynamic_swing.from_s,
            b.dynamic_swing.to_s,
            b.raw_elongation_swing.amplitude_m,
            r.result.trace[0].branch[0].tension_drum_n / 1e3,
            tmax / 1e3,
            tmin / 1e3,
            m.slack_events,
            m.max_energy_residual_rel
        );
    }
    s
}

/// Mean of `f` over the `n` trace rows ending at row `i`.
fn mean_at(r: &RunResult, i: usize, n: usize, f: &impl Fn(&Outputs) -> f64) -> f64 {
    let lo = (i + 1).saturating_sub(n);
    r.trace[lo..=i].iter().map(f).sum::<f64>() / (i + 1 - lo) as f64
}

/// Largest deviation of a model's tension from a reference run's, as a fraction of the
/// reference's tension at t = 0 (the static tension), on 20 ms means (the lumped model's top
/// node rings at a few hundred hertz whenever a node leaves or joins the wheel; a mean over
/// 20 ms removes that ring and nothing of the rope's own dynamics, whose fastest mode here is
/// below 10 Hz). Counted up to `until_s`. Returns (deviation, time).
pub fn tension_deviation(
    r: &RunResult,
    reference: &RunResult,
    until_s: f64,
    f: impl Fn(&Outputs) -> f64,
) -> (f64, f64) {
    let step_s = match r.trace.get(1) {
        Some(o) => o.t_s - r.trace[0].t_s,
        None => return (0.0, 0.0),
    };
    let n = ((0.02 / step_s).round() as usize).max(1);
    let scale = f(&reference.trace[0]).abs();
    let mut worst = (0.0, 0.0);
    for i in 0..r.trace.len().min(reference.trace.len()) {
        let t = r.trace[i].t_s;
        if t > until_s {
            break;
        }
        let d = (mean_at(r, i, n, &f) - mean_at(reference, i, n, &f)).abs() / scale;
        if d > worst.0 {
            worst = (d, t);
        }
    }
    worst
}

/// Time up to which tensions are compared: the end of the trip, or the first slack element
/// of the reference (after it, slack ropes and snap loads are compared in the main table).
fn compare_until(reference: &Row) -> f64 {
    reference
        .result
        .trace
        .iter()
        .find(|o| o.slack_events > 0)
        .map(|o| o.t_s)
        .unwrap_or(f64::INFINITY)
        .min(reference.trip_end_s)
}

/// The tension of every model against lumped n = 200: at t = 0 and the largest deviation of
/// 20 ms means over the trip (see [`tension_deviation`]), both branches, at the wheel and at
/// the cabin; last, galerkin-sc N = 10 against lumped n = 800 (the two finest runs).
pub(crate) fn tension_table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| case | model | compared until [s] | wheel, t = 0 | wheel, worst over the trip | at t [s] | cabin, t = 0 | cabin, worst over the trip | at t [s] |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    // Every model against lumped n = 200, then the two finest runs against each other (how
    // far the converged answer itself is known).
    let pairs = rows.iter().filter_map(|r| {
        let reference = rows
            .iter()
            .find(|x| x.case == r.case && x.result.summary.model == "lumped n=200")?;
        (!std::ptr::eq(r, reference)).then_some((r, reference, String::new()))
    });
    let finest = rows.iter().filter_map(|r| {
        (r.result.summary.model == "galerkin-sc N=10").then_some(())?;
        let reference = rows
            .iter()
            .find(|x| x.case == r.case && x.result.summary.model == "lumped n=800")?;
        Some((r, reference, " vs lumped n=800".to_string()))
    });
    let pairs: Vec<_> = pairs.chain(finest).collect();
    for (r, reference, against) in pairs {
        let until = compare_until(reference);
        let (rr, rf) = (&r.result, &reference.result);
        let mut cells = Vec::new();
        for end in 0..2 {
            let tension = move |o: &Outputs, b: usize| {
                if end == 0 {
                    o.branch[b].tension_drum_n
                } else {
                    o.branch[b].tension_cabin_n
                }
            };
            let at0 = (0..2)
                .map(|b| {
                    let x = tension(&rf.trace[0], b);
                    ((tension(&rr.trace[0], b) - x) / x).abs()
                })
                .fold(0.0, f64::max);
            let mut worst = (0.0f64, 0.0);
            for b in 0..2 {
                let w = tension_deviation(rr, rf, until, |o| tension(o, b));
                if w.0 > worst.0 {
                    worst = w;
                }
            }
            cells.push(format!(
                "{:.2} % | {:.2} % | {:.1}",
                100.0 * at0,
                100.0 * worst.0,
                worst.1
            ));
        }
        let _ = writeln!(
            s,
            "| {} | {}{} | {:.1} | {} | {} |",
            r.case, rr.summary.model, against, until, cells[0], cells[1]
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
pub(crate) fn figures(dir: &Path, rows: &[Row]) -> Result<(), OutputError> {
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
    // Rendered on every core too (each figure is independent; the first error is reported).
    let done = crate::sim::parallel::map_ordered(
        &figs,
        |(name, title, y, s)| plot::line_plot(&dir.join(name), title, "t [s]", y, s),
        |_, _| {},
    );
    for ((name, ..), r) in figs.iter().zip(done) {
        r.unwrap_or_else(|| {
            Err(plot::PlotError::Draw {
                path: dir.join(name).display().to_string(),
                message: "the plotting worker panicked".into(),
            })
        })?;
    }
    Ok(())
}
