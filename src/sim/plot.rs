//! PNG line plots (plotters, bitmap backend). Text uses the built-in DejaVu Sans, registered
//! once: nothing depends on the fonts installed on the machine.

use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;
use thiserror::Error;

/// Plotting failure.
#[derive(Debug, Error)]
pub enum PlotError {
    /// No usable font file was found.
    #[error("the plot font could not be registered ({0})")]
    NoFont(String),
    /// The drawing backend failed.
    #[error("plot {path}: {message}")]
    Draw {
        /// Output file.
        path: String,
        /// Backend message.
        message: String,
    },
}

/// DejaVu Sans, built in (`assets/fonts/`, Bitstream Vera / DejaVu licence beside it), so
/// plot text renders the same on every machine whatever fonts it has.
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    if *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    }) {
        Ok(())
    } else {
        Err(PlotError::NoFont("the built-in DejaVu Sans".into()))
    }
}

/// One named line.
pub(crate) struct Series<'a> {
    /// Legend label.
    pub(crate) label: &'a str,
    /// (x, y) points.
    pub(crate) points: Vec<(f64, f64)>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

/// What a plot marks besides its lines.
#[derive(Debug, Clone, Default)]
pub(crate) struct Marks<'a> {
    /// Shaded x intervals, e.g. the plant in its safe state: (from, to).
    pub(crate) shaded: Vec<(f64, f64)>,
    /// Legend label of the shaded intervals.
    pub(crate) shaded_label: &'a str,
    /// Horizontal lines: (y, label).
    pub(crate) hlines: Vec<(f64, &'a str)>,
    /// Vertical lines, e.g. supervision trips: x.
    pub(crate) vlines: Vec<f64>,
    /// Legend label of the vertical lines.
    pub(crate) vlines_label: &'a str,
}

/// Draw `series` as lines into a 1000x600 PNG.
pub(crate) fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(), PlotError> {
    line_plot_marked(path, title, x_label, y_label, series, &Marks::default())
}

/// [`line_plot`] with shaded intervals and horizontal and vertical marker lines.
pub(crate) fn line_plot_marked(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    marks: &Marks<'_>,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let panel = Panel {
        title,
        y_label,
        series,
        marks,
    };
    let x = x_range(std::slice::from_ref(&panel));
    draw_panel(&root, &panel, x, x_label, 24, &err)?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// One panel of a stacked figure: a title, the y axis, its lines and marks.
pub(crate) struct Panel<'a> {
    /// Panel title.
    pub(crate) title: &'a str,
    /// y-axis label with its unit.
    pub(crate) y_label: &'a str,
    /// The lines.
    pub(crate) series: &'a [Series<'a>],
    /// Shaded intervals and marker lines.
    pub(crate) marks: &'a Marks<'a>,
}

/// A small chart drawn in the upper right corner of a panel (e.g. the stop error, zoomed).
pub(crate) struct Inset<'a> {
    /// Which panel (index) it sits in.
    pub(crate) panel: usize,
    /// The inset itself (its own x and y ranges).
    pub(crate) chart: Panel<'a>,
    /// Its x-axis label.
    pub(crate) x_label: &'a str,
}

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.display().to_string(),
        message: e,
    }
}

fn x_range(panels: &[Panel<'_>]) -> (f64, f64) {
    let (mut x0, mut x1) = (f64::MAX, f64::MIN);
    for p in panels {
        for s in p.series {
            for &(x, y) in &s.points {
                if x.is_finite() && y.is_finite() {
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                }
            }
        }
    }
    if x0 >= x1 {
        x1 = x0 + 1.0;
    }
    (x0, x1)
}

/// Panels stacked top to bottom over one time axis (heights in proportion to `weights`),
/// with optional insets, into a `w` x `h` PNG.
pub(crate) fn panels_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel<'_>],
    weights: &[u32],
    insets: &[Inset<'_>],
    size: (u32, u32),
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 26))
        .map_err(|e| err(e.to_string()))?;
    let x = x_range(panels);
    let total: u32 = weights.iter().sum::<u32>().max(1);
    let mut rest = root;
    let (_, h) = rest.dim_in_pixel();
    for (k, p) in panels.iter().enumerate() {
        let last = k + 1 == panels.len();
        let ph = h * weights.get(k).copied().unwrap_or(1) / total;
        let (area, below) = if last {
            (rest.clone(), rest.clone())
        } else {
            rest.split_vertically(ph)
        };
        draw_panel(&area, p, x, if last { x_label } else { "" }, 18, &err)?;
        for inset in insets.iter().filter(|i| i.panel == k) {
            let (aw, ah) = area.dim_in_pixel();
            let sub = area
                .clone()
                .shrink((aw * 52 / 100, 30), (aw * 44 / 100, ah * 55 / 100));
            sub.fill(&WHITE.mix(0.92)).map_err(|e| err(e.to_string()))?;
            let ix = x_range(std::slice::from_ref(&inset.chart));
            draw_panel(&sub, &inset.chart, ix, inset.x_label, 14, &err)?;
        }
        rest = below;
    }
    rest.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel<'_>,
    (x0, x1): (f64, f64),
    x_label: &str,
    title_px: u32,
    err: &impl Fn(String) -> PlotError,
) -> Result<(), PlotError> {
    let (series, marks) = (panel.series, panel.marks);
    let (mut y0, mut y1) = (f64::MAX, f64::MIN);
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() && x >= x0 && x <= x1 {
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    for &(y, _) in &marks.hlines {
        if y.is_finite() {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if y0 > y1 {
        (y0, y1) = (0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.08).max(1e-9);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title, ("sans-serif", title_px))
        .margin(10)
        .x_label_area_size(if x_label.is_empty() { 25 } else { 45 })
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(panel.y_label)
        .x_labels(8)
        .y_labels(6)
        .y_label_formatter(&|v| round_label(*v))
        .x_label_formatter(&|v| round_label(*v))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let shade = RGBColor(255, 160, 160).mix(0.35);
    for (k, &(a, b)) in marks.shaded.iter().enumerate() {
        let r = chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a.max(x0), y0), (b.min(x1), y1)],
                shade.filled(),
            )))
            .map_err(|e| err(e.to_string()))?;
        if k == 0 && !marks.shaded_label.is_empty() {
            r.label(marks.shaded_label).legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], shade.filled())
            });
        }
    }
    let trip = RGBColor(255, 127, 14);
    for (k, &x) in marks.vlines.iter().enumerate() {
        let r = chart
            .draw_series(LineSeries::new(
                vec![(x, y0), (x, y1)],
                trip.stroke_width(1),
            ))
            .map_err(|e| err(e.to_string()))?;
        if k == 0 && !marks.vlines_label.is_empty() {
            r.label(marks.vlines_label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], trip.stroke_width(1))
            });
        }
    }
    for (k, &(y, label)) in marks.hlines.iter().enumerate() {
        let c = if k % 2 == 0 {
            BLACK
        } else {
            RGBColor(120, 120, 120)
        };
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0, y), (x1, y)],
                8,
                6,
                c.stroke_width(1),
            ))
            .map_err(|e| err(e.to_string()))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(1)));
    }
    for (i, s) in series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                s.points
                    .iter()
                    .cloned()
                    .filter(|&(x, _)| x >= x0 && x <= x1),
                color.stroke_width(2),
            ))
            .map_err(|e| err(e.to_string()))?
            .label(s.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    if series.len() > 1 || !marks.hlines.is_empty() || !marks.shaded.is_empty() {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    Ok(())
}

/// An axis tick as a person reads it: at most four significant digits, no float noise.
pub(crate) fn round_label(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.2e}");
    }
    let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn tick_labels_are_rounded() {
        for (v, want) in [
            (0.30000000000000004, "0.3"),
            (930.0, "930"),
            (12.3456, "12.35"),
            (-0.25, "-0.25"),
            (1234.6, "1235"),
            (2.5e6, "2.50e6"),
        ] {
            assert_eq!(super::round_label(v), want);
        }
    }
}
