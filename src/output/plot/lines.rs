//! Line plots: lines of points with a legend in the emptiest corner, the standard's limits
//! drawn grey and dashed.

use super::{err, PALETTE};
use crate::output::OutputError;
use plotters::prelude::*;
use std::path::Path;

/// One line of a line plot.
pub(crate) struct Line {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// A limit of the standard's checks (σ ≤ 0.3 F_m, F_m − 3σ > 0): drawn grey and long-dashed,
    /// without points, apart from the palette.
    limit: bool,
}

impl Line {
    pub(crate) fn new(label: String, points: Vec<(f64, f64)>) -> Self {
        Line {
            label,
            points,
            limit: false,
        }
    }

    pub(super) fn limit(label: String, points: Vec<(f64, f64)>) -> Self {
        Line {
            label,
            points,
            limit: true,
        }
    }
}

/// The colour of limit lines.
pub(super) const LIMIT_GREY: RGBColor = RGBColor(90, 90, 90);

/// How a line is stroked: series beyond the palette's colours, and the nonlinear model beside
/// the linear one (equal on the stiffness rail, where one would hide the other), are told apart
/// by their dashes as well as their colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dash {
    Solid,
    Dashed,
    Dotted,
}

impl Dash {
    /// The dash of line `i`, labelled `label`.
    fn of(i: usize, label: &str) -> Dash {
        let k = i / PALETTE.len() + usize::from(label.contains("nonlinear"));
        [Dash::Solid, Dash::Dashed, Dash::Dotted][k % 3]
    }

    /// (dash, gap) lengths in pixels; `None` for a solid line.
    fn pattern(self) -> Option<(i32, i32)> {
        match self {
            Dash::Solid => None,
            Dash::Dashed => Some((10, 6)),
            Dash::Dotted => Some((3, 5)),
        }
    }

    /// The legend's two strokes, relative to its anchor (one line where solid).
    fn legend(self) -> [[(i32, i32); 2]; 2] {
        match self.pattern() {
            None => [[(0, 0), (20, 0)], [(0, 0), (20, 0)]],
            Some((dash, gap)) => [[(0, 0), (dash, 0)], [(dash + gap, 0), (2 * dash + gap, 0)]],
        }
    }
}

pub(super) fn padded(lo: f64, hi: f64) -> std::ops::Range<f64> {
    if !(lo.is_finite() && hi.is_finite()) {
        return 0.0..1.0;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.05 * lo.abs().max(1.0)
    };
    (lo - pad)..(hi + pad)
}

pub(crate) fn line_plot(
    path: &Path,
    title: &str,
    descs: (&str, &str),
    lines: &[Line],
    text: bool,
) -> Result<(), OutputError> {
    line_plot_spanning(path, title, descs, lines, text, 0.0)
}

/// [`line_plot`] whose y axis spans at least `min_y_span` (in the values' unit) about the data,
/// so that a nearly constant value (a mean force that moves by milli-newtons) is drawn flat
/// rather than magnified.
pub(super) fn line_plot_spanning(
    path: &Path,
    title: &str,
    descs: (&str, &str),
    lines: &[Line],
    text: bool,
    min_y_span: f64,
) -> Result<(), OutputError> {
    let root = BitMapBackend::new(path, (960, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    draw_lines(&root, path, title, descs, lines, text, min_y_span)?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// Draws `lines` on `area` (of the figure `path`, named in errors), the legend at the upper
/// right; without `text` no caption, labels or legend.
pub(super) fn draw_lines(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    lines: &[Line],
    text: bool,
    min_y_span: f64,
) -> Result<(), OutputError> {
    let xs = lines.iter().flat_map(|l| l.points.iter().map(|p| p.0));
    let ys = lines.iter().flat_map(|l| l.points.iter().map(|p| p.1));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let (mut y0, mut y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    if y1 - y0 < min_y_span {
        let mid = 0.5 * (y0 + y1);
        (y0, y1) = (mid - 0.5 * min_y_span, mid + 0.5 * min_y_span);
    }
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(20)
        .x_label_area_size(if text { 45 } else { 8 })
        .y_label_area_size(if text { 70 } else { 8 });
    if text && !title.is_empty() {
        builder.caption(title, ("sans-serif", 24));
    }
    let mut chart = builder
        .build_cartesian_2d(padded(x0, x1), padded(y0, y1))
        .map_err(|e| err(path, e))?;
    {
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc(x_desc)
                .y_desc(y_desc)
                .label_style(("sans-serif", 16));
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw().map_err(|e| err(path, e))?;
    }
    for (i, l) in lines.iter().filter(|l| !l.limit).enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let dash = Dash::of(i, &l.label);
        let points = l.points.iter().cloned();
        let series = match dash.pattern() {
            None => chart.draw_series(LineSeries::new(points, color.stroke_width(2))),
            Some((size, spacing)) => chart.draw_series(DashedLineSeries::new(
                points,
                size,
                spacing,
                color.stroke_width(2),
            )),
        }
        .map_err(|e| err(path, e))?;
        if text {
            series.label(l.label.clone()).legend(move |(x, y)| {
                let [a, b] = dash.legend();
                EmptyElement::at((x, y))
                    + PathElement::new(a.to_vec(), color.stroke_width(2))
                    + PathElement::new(b.to_vec(), color.stroke_width(2))
            });
        }
        if l.points.len() <= 60 {
            chart
                .draw_series(l.points.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| err(path, e))?;
        }
    }
    for l in lines.iter().filter(|l| l.limit) {
        let style = LIMIT_GREY.stroke_width(2);
        let series = chart
            .draw_series(DashedLineSeries::new(
                l.points.iter().cloned(),
                14,
                5,
                style,
            ))
            .map_err(|e| err(path, e))?;
        if text {
            series.label(l.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], LIMIT_GREY.stroke_width(2))
            });
        }
    }
    if text {
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(emptiest_corner(lines, padded(x0, x1), padded(y0, y1)))
            .draw()
            .map_err(|e| err(path, e))?;
    }
    Ok(())
}

/// The corner of the plot where the legend covers the fewest points: the one whose box (40 % of
/// the width, 35 % of the height) holds the fewest data points, upper corners first on a tie.
fn emptiest_corner(
    lines: &[Line],
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> SeriesLabelPosition {
    let (w, h) = (x.end - x.start, y.end - y.start);
    let count = |left: bool, upper: bool| {
        let xs = if left {
            x.start..x.start + 0.4 * w
        } else {
            x.end - 0.4 * w..x.end
        };
        let ys = if upper {
            y.end - 0.35 * h..y.end
        } else {
            y.start..y.start + 0.35 * h
        };
        // The lines between the points cross the box too: sample each segment.
        lines
            .iter()
            .flat_map(|l| l.points.windows(2))
            .flat_map(|s| {
                (0..=8).map(move |k| {
                    let t = k as f64 / 8.0;
                    (
                        s[0].0 + t * (s[1].0 - s[0].0),
                        s[0].1 + t * (s[1].1 - s[0].1),
                    )
                })
            })
            .chain(lines.iter().flat_map(|l| l.points.iter().copied()))
            .filter(|(px, py)| xs.contains(px) && ys.contains(py))
            .count()
    };
    [
        (SeriesLabelPosition::UpperRight, false, true),
        (SeriesLabelPosition::UpperLeft, true, true),
        (SeriesLabelPosition::LowerRight, false, false),
        (SeriesLabelPosition::LowerLeft, true, false),
    ]
    .into_iter()
    .min_by_key(|&(_, left, upper)| count(left, upper))
    .map(|(p, ..)| p)
    .unwrap_or(SeriesLabelPosition::UpperRight)
}
