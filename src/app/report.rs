//! `hoistsim report RECORDING_DIR`: one self-contained HTML page of a recorded run for a
//! commissioning record: the verdict the command printed, charts over the whole run (inline
//! SVG drawn here, no script, nothing fetched), the loop's events (trips, mode changes,
//! operator actions), the injected faults and the loop statistics.
//!
//! The run leaves `verdict.json` and `stats.json` in its recording when it ends; a recording
//! without them (cut off by a crash or power loss) is reported as such, never as a pass.

use super::{Error, Result};
use crate::record::events::EventRow;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The verdict file a run leaves in its recording.
pub(crate) const VERDICT_FILE: &str = "verdict.json";
/// The statistics file a run leaves in its recording.
pub(crate) const STATS_FILE: &str = "stats.json";
/// Points per chart line at most (the trace is decimated by min/max pairs to keep peaks).
pub(crate) const MAX_POINTS: usize = 2000;
/// Largest trace a report reads, bytes (a 4-hour run at 100 Hz is about 1 GB; beyond this
/// the report refuses rather than exhaust memory).
pub(crate) const MAX_TRACE_BYTES: u64 = 2 << 30;

/// `hoistsim report DIR`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recording directory (from `--record`, or a demo's out/demo/recording).
    pub(crate) dir: PathBuf,
    /// Output file (default DIR/report.html).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
}

/// Write one self-contained HTML page of a recorded run.
pub fn exec(a: Args) -> Result<super::Ended> {
    let p = write(&a.dir, a.out.as_deref())?;
    println!("wrote {}", p.display());
    Ok(super::Ended::Pass)
}

/// Save the verdict into a recording (the command that made it, before printing it). A
/// failed write (a full disk) does not hide the verdict: it becomes one of its reasons (the
/// recording is incomplete), and the command still prints it and exits with its code.
pub(crate) fn keep_verdict(dir: &Path, v: &mut super::verdict::Verdict) {
    v.verdict = v.outcome();
    let p = dir.join(VERDICT_FILE);
    let text = serde_json::to_string_pretty(&*v).unwrap_or_default() + "\n";
    if let Err(e) = crate::record::write_atomic(&p, text.as_bytes()) {
        tracing::error!(file = %p.display(), error = %e, "recording: the verdict could not be saved");
        v.fail(format!(
            "recording incomplete: {} could not be written ({e})",
            p.display()
        ));
    }
}

/// Save the loop statistics into a recording; a failed write is a reason of `v` (as
/// [`keep_verdict`]).
pub(crate) fn keep_stats(
    dir: &Path,
    r: &crate::rt::stats::Report,
    v: &mut super::verdict::Verdict,
) {
    keep_json(&dir.join(STATS_FILE), r, "the statistics", v)
}

/// Write `value` as JSON to `path` (e.g. `--stats-json`); a failed write is a reason of `v`.
pub(crate) fn keep_json<T: serde::Serialize>(
    path: &Path,
    value: &T,
    what: &str,
    v: &mut super::verdict::Verdict,
) {
    let text = serde_json::to_string_pretty(value).unwrap_or_default() + "\n";
    if let Err(e) = crate::record::write_atomic(path, text.as_bytes()) {
        tracing::error!(file = %path.display(), error = %e, "{what} could not be saved");
        v.fail(format!(
            "{what} could not be written to {} ({e})",
            path.display()
        ));
    }
}

/// The first screen for the commissioning record: how the trip stopped (final depth against
/// the target), the emergency stop (distance and mean deceleration from the safe state to
/// rest), the peak rope tension against the breaking strength, and the loop's timing in a
/// few figures.
fn result_section(
    trace: &Path,
    config_text: &str,
    events: &[EventRow],
    stats: Option<&serde_json::Value>,
) -> String {
    let mut h = String::from("<h2>Result</h2><table>");
    let row = |h: &mut String, k: &str, v: String| {
        let _ = write!(h, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(&v));
    };
    let cfg = crate::model::parse_config(config_text).ok();
    let cols = crate::record::trace::read_columns(
        trace,
        &[
            "t_s",
            "cabin1_depth_m",
            "cabin1_velocity_m_s",
            "tension1_drum_n",
            "tension2_drum_n",
        ],
    )
    .ok();
    match (&cfg, &cols) {
        (Some(cfg), Some(c)) if !c[0].is_empty() => {
            let p = crate::model::params(cfg);
            let n = c[0].len();
            let target =
                cfg.trip.target_depth1_m + p.static_elongation_m(0, cfg.trip.target_depth1_m);
            let last = c[1][n - 1];
            row(
                &mut h,
                "stop",
                format!(
                    "cabin 1 at {last:.3} m, target {target:.3} m (incl. static elongation): error {}",
                    super::verdict::distance(last - target)
                ),
            );
            // The first safe state: the stop from there to rest.
            let safe_t = events
                .iter()
                .find(|e| e.kind == "mode" && e.detail.starts_with("SafeState"))
                .map(|e| e.t_s);
            match safe_t.and_then(|t| c[0].iter().position(|x| *x >= t)) {
                Some(k) => {
                    let v0 = c[2][k].abs();
                    let rest = (k..n).find(|&i| c[2][i].abs() < 0.01).unwrap_or(n - 1);
                    let dist = (c[1][rest] - c[1][k]).abs();
                    let dt = c[0][rest] - c[0][k];
                    let decel = if dt > 0.0 { v0 / dt } else { f64::NAN };
                    let cause = events
                        .iter()
                        .find(|e| e.kind == "mode" && e.detail.starts_with("SafeState"))
                        .map(|e| e.detail.clone())
                        .unwrap_or_default();
                    row(
                        &mut h,
                        "emergency stop",
                        format!(
                            "{cause} at t = {:.3} s from {v0:.2} m/s: {dist:.2} m to rest in {dt:.2} s, mean deceleration {decel:.2} m/s^2",
                            c[0][k]
                        ),
                    );
                }
                None => row(
                    &mut h,
                    "emergency stop",
                    "none: the plant never entered its safe state".into(),
                ),
            }
            let peak = c[3].iter().chain(&c[4]).cloned().fold(f64::MIN, f64::max);
            let b = p.breaking_strength_n;
            row(
                &mut h,
                "peak rope tension",
                format!(
                    "{:.1} kN at the wheel: {:.1} % of the breaking strength ({:.1} kN), dynamic safety factor {:.2}",
                    peak / 1e3,
                    100.0 * peak / b,
                    b / 1e3,
                    b / peak
                ),
            );
        }
        _ => row(
            &mut h,
            "stop",
            "unknown: the trace or the config could not be read".into(),
        ),
    }
    if let Some(s) = stats {
        let c = |k: &str| s["counters"][k].as_u64().unwrap_or(0);
        let late = &s["lateness"];
        row(
            &mut h,
            "timing",
            format!(
                "{} mode at {} Hz: {} ticks, lateness p99 {} us (max {} us), {} overruns, {} stall(s) (longest {:.1} ms)",
                s["mode"].as_str().unwrap_or("?"),
                s["rate_hz"].as_f64().unwrap_or(0.0),
                c("ticks"),
                late["p99_us"].as_f64().map_or("-".into(), |v| format!("{v:.0}")),
                late["max_us"].as_f64().map_or("-".into(), |v| format!("{v:.0}")),
                c("overruns"),
                c("stalls"),
                c("max_stall_us") as f64 / 1e3
            ),
        );
        row(
            &mut h,
            "commands",
            format!(
                "{} applied, {} rejected, {} watchdog trip(s), {} supervision trip(s)",
                c("commands_applied"),
                c("frames_rejected"),
                c("watchdog_trips"),
                c("supervision_trips")
            ),
        );
    }
    h.push_str("</table>");
    h
}

/// One chart: a title, a unit, and named series over the trace's time.
struct Chart {
    title: &'static str,
    unit: &'static str,
    scale: f64,
    series: &'static [(&'static str, &'static str)],
}

const CHARTS: &[Chart] = &[
    Chart {
        title: "Cabin depths",
        unit: "m",
        scale: 1.0,
        series: &[("cabin1_depth_m", "cabin 1"), ("cabin2_depth_m", "cabin 2")],
    },
    Chart {
        title: "Rope speed at the wheel and cabin 1 speed",
        unit: "m/s",
        scale: 1.0,
        series: &[
            ("rope_speed_m_s", "rope at the wheel"),
            ("cabin1_velocity_m_s", "cabin 1 (down +)"),
        ],
    },
    Chart {
        title: "Rope tensions",
        unit: "kN",
        scale: 1e-3,
        series: &[
            ("tension1_drum_n", "branch 1 at the wheel"),
            ("tension2_drum_n", "branch 2 at the wheel"),
            ("tension1_cabin_n", "branch 1 at the cabin"),
            ("tension2_cabin_n", "branch 2 at the cabin"),
        ],
    },
    Chart {
        title: "Drive and brake torque",
        unit: "kN m",
        scale: 1e-3,
        series: &[
            ("commanded_torque_nm", "commanded by the controller"),
            ("drive_demand_nm", "drive demanded (after the safety chain)"),
            ("drive_torque_nm", "drive applied"),
            ("brake_torque_nm", "safety brake"),
        ],
    },
    Chart {
        title: "Rope elongation",
        unit: "m",
        scale: 1.0,
        series: &[("elongation1_m", "branch 1"), ("elongation2_m", "branch 2")],
    },
    Chart {
        title: "Rope slip on the wheel",
        unit: "m",
        scale: 1.0,
        series: &[("slip_m", "accumulated slip")],
    },
];

const COLOURS: &[&str] = &["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];

use crate::xml::escape as esc;

/// Keep at most [`MAX_POINTS`] points: the min and the max of each bucket, in time order.
fn decimate(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n <= MAX_POINTS {
        return (0..n).map(|i| (t[i], y[i])).collect();
    }
    let buckets = MAX_POINTS / 2;
    let mut out = Vec::with_capacity(MAX_POINTS);
    for b in 0..buckets {
        let (lo, hi) = (
            b * n / buckets,
            ((b + 1) * n / buckets).max(b * n / buckets + 1),
        );
        let (mut imin, mut imax) = (lo, lo);
        for i in lo..hi.min(n) {
            if y[i] < y[imin] {
                imin = i;
            }
            if y[i] > y[imax] {
                imax = i;
            }
        }
        let (a, c) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push((t[a], y[a]));
        if c != a {
            out.push((t[c], y[c]));
        }
    }
    out
}

/// A round step for about `n` ticks over `span`.
fn nice_step(span: f64, n: f64) -> f64 {
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / n;
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    p * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}

fn svg_chart(c: &Chart, t: &[f64], cols: &[Vec<f64>], marks: &[(f64, String)]) -> String {
    let (w, h, l, r, top, bot) = (960.0, 260.0, 70.0, 16.0, 14.0, 34.0);
    let (pw, ph) = (w - l - r, h - top - bot);
    let lines: Vec<Vec<(f64, f64)>> = cols
        .iter()
        .map(|y| {
            let y: Vec<f64> = y.iter().map(|v| v * c.scale).collect();
            decimate(t, &y)
                .into_iter()
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .collect()
        })
        .collect();
    let (t0, t1) = (
        t.first().copied().unwrap_or(0.0),
        t.last()
            .copied()
            .unwrap_or(1.0)
            .max(t.first().copied().unwrap_or(0.0) + 1e-9),
    );
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in lines.iter().flatten() {
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (0.0, 1.0);
    }
    if y1 - y0 < 1e-9 {
        (y0, y1) = (y0 - 1.0, y1 + 1.0);
    }
    let pad = 0.05 * (y1 - y0);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let x = |v: f64| l + (v - t0) / (t1 - t0) * pw;
    let y = |v: f64| top + (y1 - v) / (y1 - y0) * ph;
    let mut s = String::new();
    let _ = write!(
        s,
        r##"<svg viewBox="0 0 {w} {h}" width="100%" role="img" aria-label="{}"><rect x="{l}" y="{top}" width="{pw}" height="{ph}" fill="#fff" stroke="#999"/>"##,
        esc(c.title)
    );
    let ys = nice_step(y1 - y0, 5.0);
    let mut v = (y0 / ys).ceil() * ys;
    while v <= y1 {
        let _ = write!(
            s,
            r##"<line x1="{l}" x2="{x2}" y1="{yv:.1}" y2="{yv:.1}" stroke="#eee"/><text x="{xt}" y="{yt:.1}" text-anchor="end" font-size="11">{label}</text>"##,
            x2 = l + pw,
            yv = y(v),
            xt = l - 4.0,
            yt = y(v) + 4.0,
            label = trim(v)
        );
        v += ys;
    }
    let xs = nice_step(t1 - t0, 10.0);
    let mut v = (t0 / xs).ceil() * xs;
    while v <= t1 {
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{}" text-anchor="middle" font-size="11">{}</text>"##,
            x(v),
            top + ph + 14.0,
            trim(v)
        );
        v += xs;
    }
    let _ = write!(
        s,
        r##"<text x="{}" y="{}" text-anchor="middle" font-size="11">time, s</text><text x="12" y="{}" font-size="11" transform="rotate(-90 12 {})" text-anchor="middle">{}</text>"##,
        l + pw / 2.0,
        h - 4.0,
        top + ph / 2.0,
        top + ph / 2.0,
        esc(c.unit)
    );
    for (mt, label) in marks {
        if (t0..=t1).contains(mt) {
            let _ = write!(
                s,
                r##"<line x1="{0:.1}" x2="{0:.1}" y1="{top}" y2="{1}" stroke="#e69500" stroke-dasharray="3 3"><title>{2}</title></line>"##,
                x(*mt),
                top + ph,
                esc(label)
            );
        }
    }
    for (i, pts) in lines.iter().enumerate() {
        let mut d = String::new();
        for (a, b) in pts {
            let _ = write!(d, "{:.1},{:.1} ", x(*a), y(*b));
        }
        let _ = write!(
            s,
            r##"<polyline fill="none" stroke="{}" stroke-width="1.3" points="{}"/>"##,
            COLOURS[i % COLOURS.len()],
            d.trim_end()
        );
    }
    for (i, (_, name)) in c.series.iter().enumerate() {
        let lx = l + 10.0 + 190.0 * i as f64;
        let _ = write!(
            s,
            r##"<rect x="{lx}" y="{}" width="12" height="3" fill="{}"/><text x="{}" y="{}" font-size="11">{}</text>"##,
            top + 8.0,
            COLOURS[i % COLOURS.len()],
            lx + 16.0,
            top + 12.0,
            esc(name)
        );
    }
    s.push_str("</svg>");
    s
}

fn trim(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

fn read(dir: &Path, name: &str) -> Option<String> {
    std::fs::read_to_string(dir.join(name)).ok()
}

/// Write the report of the recording in `dir` to `out` (default `DIR/report.html`).
pub(crate) fn write(dir: &Path, out: Option<&Path>) -> Result<PathBuf> {
    let meta = crate::record::meta::Meta::read(dir)
        .map_err(|e| Error::Usage(format!("{}: not a recording: {e}", dir.display())))?;
    let trace = dir.join("trace.csv");
    let size = std::fs::metadata(&trace)
        .map_err(Error::io(format!("reading {}", trace.display())))?
        .len();
    if size > MAX_TRACE_BYTES {
        return Err(Error::Usage(format!(
            "{}: {size} bytes is more than the report reads ({MAX_TRACE_BYTES})",
            trace.display()
        )));
    }
    let config = read(dir, "config.toml").unwrap_or_default();
    let title = config
        .lines()
        .find_map(|l| l.strip_prefix("description = "))
        .map(|d| d.trim_matches('"').to_string())
        .unwrap_or_else(|| dir.display().to_string());
    let verdict: Option<super::verdict::Verdict> =
        read(dir, VERDICT_FILE).and_then(|t| serde_json::from_str(&t).ok());
    let stats: Option<serde_json::Value> =
        read(dir, STATS_FILE).and_then(|t| serde_json::from_str(&t).ok());
    let events: Vec<EventRow> = read(dir, "events.csv")
        .map(|t| crate::record::events::parse(&t))
        .transpose()
        .map_err(|e| Error::Usage(format!("{}/events.csv: {e}", dir.display())))?
        .unwrap_or_default();
    let faults = read(dir, "faults.csv").unwrap_or_default();

    let mut names: Vec<&str> = vec!["t_s"];
    for c in CHARTS {
        names.extend(c.series.iter().map(|(n, _)| *n));
    }
    let cols = crate::record::trace::read_columns(&trace, &names)
        .map_err(Error::io(format!("reading {}", trace.display())))?;
    let t = &cols[0];
    let marks: Vec<(f64, String)> = events
        .iter()
        .filter(|e| {
            e.kind != "mode" || e.detail.starts_with("SafeState") || e.detail.starts_with("Fault")
        })
        .map(|e| (e.t_s, format!("{} at {:.3} s: {}", e.kind, e.t_s, e.detail)))
        .collect();

    let mut h = String::new();
    let _ = write!(
        h,
        r#"<!doctype html><html lang="en"><head><meta charset="utf-8"><title>hoistsim report: {t}</title><style>
body{{font:14px/1.45 system-ui,sans-serif;margin:24px auto;max-width:1000px;color:#222}}
h1{{font-size:22px}} h2{{font-size:17px;margin-top:28px;border-bottom:1px solid #ccc}}
table{{border-collapse:collapse;font-size:13px}} td,th{{border:1px solid #ccc;padding:3px 8px;text-align:left}}
.pass{{color:#fff;background:#2a7d2a;padding:4px 12px;border-radius:4px}} .fail{{color:#fff;background:#b00020;padding:4px 12px;border-radius:4px}}
.unknown{{color:#000;background:#f0c000;padding:4px 12px;border-radius:4px}} code,pre{{font-size:12px;background:#f6f6f6}}
</style></head><body><h1>hoistsim run report: {t}</h1>"#,
        t = esc(&title)
    );
    let p = &meta.provenance;
    let _ = write!(
        h,
        "<table><tr><th>recording</th><td>{}</td></tr><tr><th>tool</th><td>hoistsim {} (commit {})</td></tr><tr><th>DBC fingerprint</th><td>{}</td></tr><tr><th>config fingerprint</th><td>{}</td></tr><tr><th>started / ended (UTC)</th><td>{} / {}</td></tr><tr><th>ticks</th><td>{} at dt = {} s ({:.3} s)</td></tr><tr><th>recording complete</th><td>{}</td></tr></table>",
        esc(&dir.display().to_string()),
        esc(&p.tool_version),
        esc(&p.commit),
        esc(&p.dbc_fnv64),
        esc(&p.config_fnv64),
        esc(&p.started_utc),
        esc(meta.ended_utc.as_deref().unwrap_or("(did not end normally)")),
        meta.ticks.map_or("(unknown)".to_string(), |t| t.to_string()),
        meta.dt_s,
        meta.ticks.unwrap_or(0) as f64 * meta.dt_s,
        if meta.complete { "yes".to_string() } else { format!("no: {}", esc(meta.failure.as_deref().unwrap_or("cut off"))) },
    );
    h.push_str("<h2>Verdict</h2>");
    match &verdict {
        Some(v) => {
            let _ = write!(
                h,
                "<p><span class=\"{}\">{}</span></p><ul>",
                if v.passed() { "pass" } else { "fail" },
                v.outcome().name()
            );
            for r in v.against() {
                let _ = write!(h, "<li>{}</li>", esc(&r));
            }
            for n in &v.notes {
                let _ = write!(h, "<li>(note) {}</li>", esc(n));
            }
            h.push_str("</ul>");
        }
        None => h.push_str("<p><span class=\"unknown\">NO VERDICT</span></p><p>The run did not leave its verdict in the recording (it was cut off, or an older version made it): nothing here says it passed.</p>"),
    }
    h.push_str(&result_section(&trace, &config, &events, stats.as_ref()));
    h.push_str("<h2>Charts over the whole run</h2><p>Dashed lines: the loop's events below (hover for the detail).</p>");
    let mut k = 1;
    for c in CHARTS {
        let series = &cols[k..k + c.series.len()];
        k += c.series.len();
        let _ = write!(
            h,
            "<h3>{}</h3>{}",
            esc(c.title),
            svg_chart(c, t, series, &marks)
        );
    }
    let section = |h: &mut String, title: &str, rows: Vec<&EventRow>| {
        let _ = write!(h, "<h2>{}</h2>", esc(title));
        if rows.is_empty() {
            h.push_str("<p>none</p>");
            return;
        }
        h.push_str("<table><tr><th>t, s</th><th>tick</th><th>kind</th><th>detail</th></tr>");
        for e in rows {
            let _ = write!(
                h,
                "<tr><td>{:.3}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                e.t_s,
                e.tick,
                esc(&e.kind),
                esc(&e.detail)
            );
        }
        h.push_str("</table>");
    };
    section(
        &mut h,
        "Supervision trips",
        events
            .iter()
            .filter(|e| e.kind == "supervision-trip")
            .collect(),
    );
    section(
        &mut h,
        "Operator actions",
        events.iter().filter(|e| e.kind == "operator").collect(),
    );
    section(&mut h, "All loop events", events.iter().collect());
    h.push_str("<h2>Injected plant faults (faults.csv)</h2>");
    if faults.lines().count() <= 1 {
        h.push_str("<p>none</p>");
    } else {
        let _ = write!(h, "<pre>{}</pre>", esc(&faults));
    }
    h.push_str("<h2>Loop statistics</h2>");
    match &stats {
        Some(s) => {
            h.push_str("<details><summary>every counter and histogram (raw)</summary><table><tr><th>counter</th><th>value</th></tr>");
            if let Some(m) = s["counters"].as_object() {
                for (k, v) in m {
                    let _ = write!(h, "<tr><td>{}</td><td>{}</td></tr>", esc(k), esc(&v.to_string()));
                }
            }
            h.push_str("</table>");
            if let Some(m) = s.as_object() {
                for (k, v) in m.iter().filter(|(k, _)| *k != "counters") {
                    let _ = write!(h, "<h3>{}</h3><pre>{}</pre>", esc(k), esc(&serde_json::to_string_pretty(v).unwrap_or_default()));
                }
            }
            h.push_str("</details>");
        }
        None => h.push_str("<p>No loop statistics in the recording: the run did not end normally, or it was a virtual-time rehearsal (whose counters are in its report).</p>"),
    }
    let _ = writeln!(
        h,
        "<h2>Configuration</h2><pre>{}</pre></body></html>",
        esc(&config)
    );
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| dir.join("report.html"));
    std::fs::write(&out, h).map_err(Error::io(format!("writing {}", out.display())))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_every_peak_and_at_most_the_budget() {
        let t: Vec<f64> = (0..100_000).map(|i| i as f64 * 1e-3).collect();
        let mut y = vec![0.0; t.len()];
        y[12_345] = 7.0;
        y[77_777] = -3.0;
        let d = decimate(&t, &y);
        assert!(d.len() <= MAX_POINTS);
        assert!(d.iter().any(|p| p.1 == 7.0) && d.iter().any(|p| p.1 == -3.0));
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn nice_steps_are_round() {
        assert_eq!(nice_step(100.0, 10.0), 10.0);
        assert_eq!(nice_step(0.37, 5.0), 0.05);
        assert_eq!(nice_step(f64::NAN, 5.0), 1.0);
    }
}
