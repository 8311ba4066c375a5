//! Horizontal bar charts with error bars: one panel per output, one row per factor, one bar per
//! series (`pantosweep sensitivity --plot`: S1 and ST, or μ* and σ).

use super::{err, padded, PALETTE};
use crate::output::OutputError;
use plotters::prelude::*;
use std::path::Path;

/// One series of bars: its legend label and, per factor, (value, error-bar half-width; 0 for
/// none).
#[derive(Debug, Clone)]
pub struct Bars {
    pub label: String,
    pub values: Vec<(f64, f64)>,
}

/// One panel: a title, the value axis' description, the factors (top to bottom) and the series.
#[derive(Debug, Clone)]
pub struct BarPanel {
    pub title: String,
    pub value_desc: String,
    pub factors: Vec<String>,
    pub series: Vec<Bars>,
}

/// Draws `panels` one under the other into the PNG `path`; without `text` no titles, labels or
/// legend. A value that is not finite draws no bar.
pub fn bar_chart(path: &Path, panels: &[BarPanel], text: bool) -> Result<(), OutputError> {
    let rows: usize = panels.iter().map(|p| p.factors.len().max(1)).sum();
    let height = (panels.len() * 110 + rows * 60).clamp(300, 4000) as u32;
    let root = BitMapBackend::new(path, (960, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let weights: Vec<usize> = panels
        .iter()
        .map(|p| p.factors.len().max(1) * 60 + 110)
        .collect();
    let mut rest = root.clone();
    for (panel, weight) in panels.iter().zip(&weights) {
        let share = *weight as f64 / weights.iter().sum::<usize>() as f64;
        let (area, below) = rest.split_vertically((share * height as f64).round() as u32);
        draw_panel(&area, path, panel, text)?;
        rest = below;
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    path: &Path,
    panel: &BarPanel,
    text: bool,
) -> Result<(), OutputError> {
    let n = panel.factors.len();
    let ends = panel
        .series
        .iter()
        .flat_map(|s| s.values.iter())
        .filter(|(v, _)| v.is_finite())
        .flat_map(|&(v, c)| [v - c.max(0.0), v + c.max(0.0)]);
    let (lo, hi) = ends.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let hi = if hi - lo < 1e-12 { lo + 1.0 } else { hi };
    // Room on the right for the legend, clear of the longest bar.
    let hi = if text { hi + 0.3 * (hi - lo) } else { hi };
    let label_width = panel
        .factors
        .iter()
        .map(|f| f.chars().count())
        .max()
        .unwrap_or(0) as u32
        * 9
        + 20;
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(15)
        .x_label_area_size(if text { 45 } else { 8 })
        .y_label_area_size(if text { label_width.min(420) } else { 8 });
    if text {
        builder.caption(&panel.title, ("sans-serif", 22));
    }
    let mut chart = builder
        .build_cartesian_2d(padded(lo, hi), -0.5..(n as f64 - 0.5))
        .map_err(|e| err(path, e))?;
    {
        let factors = panel.factors.clone();
        let label = move |y: &f64| {
            let i = y.round();
            match (y - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < factors.len() {
                // The first factor at the top.
                true => factors[factors.len() - 1 - i as usize].clone(),
                false => String::new(),
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.disable_y_mesh().y_labels(n.max(1) * 2 + 1);
        if text {
            mesh.x_desc(panel.value_desc.as_str())
                .y_label_formatter(&label)
                .label_style(("sans-serif", 15));
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw().map_err(|e| err(path, e))?;
    }
    let k = panel.series.len().max(1) as f64;
    let thickness = 0.8 / k;
    for (s, series) in panel.series.iter().enumerate() {
        let color = PALETTE[s % PALETTE.len()];
        // Row i (factor i) at y = n − 1 − i; the series side by side within it, the first on top.
        let centre = |i: usize| (n - 1 - i) as f64 + 0.4 - thickness * (s as f64 + 0.5);
        let drawn = chart
            .draw_series(
                series
                    .values
                    .iter()
                    .enumerate()
                    .filter(|(_, (v, _))| v.is_finite())
                    .map(|(i, &(v, _))| {
                        let y = centre(i);
                        Rectangle::new(
                            [(0.0, y - 0.45 * thickness), (v, y + 0.45 * thickness)],
                            color.mix(0.8).filled(),
                        )
                    }),
            )
            .map_err(|e| err(path, e))?;
        if text {
            drawn.label(series.label.clone()).legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 16, y + 5)], color.mix(0.8).filled())
            });
        }
        chart
            .draw_series(
                series
                    .values
                    .iter()
                    .enumerate()
                    .filter(|(_, (v, c))| v.is_finite() && c.is_finite() && *c > 0.0)
                    .map(|(i, &(v, c))| {
                        let y = centre(i);
                        PathElement::new(vec![(v - c, y), (v + c, y)], BLACK.stroke_width(2))
                    }),
            )
            .map_err(|e| err(path, e))?;
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| err(path, e))?;
    }
    Ok(())
}
