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
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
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
pub struct Marks<'a> {
    /// Shaded x intervals, e.g. the plant in its safe state: (from, to).
    pub shaded: Vec<(f64, f64)>,
    /// Legend label of the shaded intervals.
    pub shaded_label: &'a str,
    /// Horizontal lines: (y, label).
    pub hlines: Vec<(f64, &'a str)>,
    /// Vertical lines, e.g. supervision trips: x.
    pub vlines: Vec<f64>,
    /// Legend label of the vertical lines.
    pub vlines_label: &'a str,
}

/// Draw `series` as lines into a 1000x600 PNG.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(), PlotError> {
    line_plot_marked(path, title, x_label, y_label, series, &Marks::default())
}

/// [`line_plot`] with shaded intervals and horizontal and vertical marker lines.
pub fn line_plot_marked(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    marks: &Marks<'_>,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = |e: String| PlotError::Draw {
        path: path.display().to_string(),
        message: e,
    };
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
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
    if x0 >= x1 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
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
                s.points.iter().cloned(),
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
            .label_font(("sans-serif", 15))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
