//! The heat maps of `report --plot`: a statistic over two swept axes, one cell per design, with
//! the designs that fail the standard's checks framed.

use super::{err, key_label, padded, viridis};
use crate::output::parquet::ResultTable;
use crate::output::OutputError;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::BTreeSet;
use std::path::Path;

/// What a heat map shows: the value of a row and the caption (its name and unit).
pub(super) struct Shown<'a> {
    pub value: &'a dyn Fn(&crate::output::summary::RunSummary) -> f64,
    pub caption: &'a str,
}

/// σ, the default heat map.
pub(super) const STD: Shown<'static> = Shown {
    value: &|s| s.std_n,
    caption: "σ (N)",
};

pub(super) fn heatmap(
    path: &Path,
    table: &ResultTable,
    model: &str,
    ax: usize,
    ay: usize,
    text: bool,
    shown: &Shown,
) -> Result<Result<(), String>, OutputError> {
    let distinct = |j: usize| -> Vec<f64> {
        let set: BTreeSet<u64> = table
            .rows
            .iter()
            .map(|r| r.values[j].as_f64().to_bits())
            .collect();
        let mut v: Vec<f64> = set.into_iter().map(f64::from_bits).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let numeric = |j: usize| {
        table
            .rows
            .iter()
            .all(|r| !matches!(r.values[j], crate::record::SweptValue::Str(_)))
    };
    let (x_name, y_name) = (&table.axes[ax], &table.axes[ay]);
    if let Some(j) = [ax, ay].into_iter().find(|&j| !numeric(j)) {
        return Ok(Err(format!(
            "{x_name} × {y_name}: {} takes names, not numbers",
            table.axes[j]
        )));
    }
    let (xv, yv) = (distinct(ax), distinct(ay));
    if xv.len() < 2 || yv.len() < 2 {
        return Ok(Err(format!("{x_name} × {y_name}: an axis with one value")));
    }
    if xv.len() > 2000 || yv.len() > 2000 {
        return Ok(Err(format!(
            "{x_name} × {y_name}: more than 2000 values on an axis"
        )));
    }
    let mut grid = vec![f64::NAN; xv.len() * yv.len()];
    // A cell fails where any of its rows fails the standard's checks (or diverged).
    let mut failed = vec![false; grid.len()];
    for r in table.rows.iter().filter(|r| r.summary.label() == model) {
        let i = xv.partition_point(|&x| x < r.values[ax].as_f64());
        let k = yv.partition_point(|&y| y < r.values[ay].as_f64());
        let cell = &mut grid[k * xv.len() + i];
        let v = (shown.value)(&r.summary);
        if cell.is_nan() || v > *cell {
            *cell = v;
        }
        failed[k * xv.len() + i] |= crate::output::report::fails(r);
    }
    let filled = grid.iter().filter(|v| v.is_finite()).count();
    // A Latin hypercube is not a grid: most cells would be empty.
    if filled * 2 < grid.len() {
        return Ok(Err(format!(
            "{x_name} × {y_name} is not a filled grid ({filled} of {} cells hold a run)",
            grid.len()
        )));
    }
    let lo = grid
        .iter()
        .cloned()
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    let hi = grid
        .iter()
        .cloned()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let scale = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };

    let root = BitMapBackend::new(path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (main, bar) = root.split_horizontally(if text { 860 } else { 930 });
    let mut builder = ChartBuilder::on(&main);
    builder
        .margin(20)
        .x_label_area_size(if text { 45 } else { 8 })
        .y_label_area_size(if text { 80 } else { 8 });
    if text {
        let over = if table.axes.len() > 2 {
            ", max over the other axes"
        } else {
            ""
        };
        let marked = if failed.iter().any(|&f| f) {
            "; red frame: a design there fails the checks"
        } else {
            ""
        };
        builder.caption(
            format!("{}, {model}{over}{marked}", shown.caption),
            ("sans-serif", 20),
        );
    }
    let (nx, ny) = (xv.len(), yv.len());
    let mut chart = builder
        .build_cartesian_2d((0..nx - 1).into_segmented(), (0..ny - 1).into_segmented())
        .map_err(|e| err(path, e))?;
    // Without text the mesh has nothing to draw (and plotters' usize key points overflow
    // when asked for none).
    if text {
        let label = |values: &[f64], v: &SegmentValue<usize>| match v {
            SegmentValue::CenterOf(i) | SegmentValue::Exact(i) => {
                values.get(*i).map(|x| format!("{x}")).unwrap_or_default()
            }
            SegmentValue::Last => String::new(),
        };
        let fx = |v: &SegmentValue<usize>| label(&xv, v);
        let fy = |v: &SegmentValue<usize>| label(&yv, v);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(key_label(&table.axes[ax]))
            .y_desc(key_label(&table.axes[ay]))
            .x_labels(nx.min(12))
            .y_labels(ny.min(12))
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| err(path, e))?;
    }
    // The cells (i, k), row by row, and the corners of cell (i, k).
    let cells = || (0..ny).flat_map(move |k| (0..nx).map(move |i| (i, k)));
    let corners = |i: usize, k: usize| {
        [
            (SegmentValue::Exact(i), SegmentValue::Exact(k)),
            (SegmentValue::Exact(i + 1), SegmentValue::Exact(k + 1)),
        ]
    };
    chart
        .draw_series(cells().filter_map(|(i, k)| {
            let v = grid[k * nx + i];
            v.is_finite()
                .then(|| Rectangle::new(corners(i, k), viridis(scale(v)).filled()))
        }))
        .map_err(|e| err(path, e))?;
    chart
        .draw_series(
            cells()
                .filter(|&(i, k)| failed[k * nx + i])
                .map(|(i, k)| Rectangle::new(corners(i, k), RED.stroke_width(3))),
        )
        .map_err(|e| err(path, e))?;
    // The values, where a cell holds one legibly (at least 46 × 18 pixels).
    let (width, height) = chart.plotting_area().dim_in_pixel();
    if text && width as usize >= 46 * nx && height as usize >= 18 * ny {
        chart
            .draw_series(cells().filter_map(|(i, k)| {
                let v = grid[k * nx + i];
                // Dark text on viridis' light (yellow-green) end, light text elsewhere.
                let ink = if scale(v) > 0.6 { BLACK } else { WHITE };
                v.is_finite().then(|| {
                    Text::new(
                        three_digits(v),
                        (SegmentValue::CenterOf(i), SegmentValue::CenterOf(k)),
                        ("sans-serif", 12)
                            .into_font()
                            .color(&ink)
                            .pos(Pos::new(HPos::Center, VPos::Center)),
                    )
                })
            }))
            .map_err(|e| err(path, e))?;
    }

    // Colour bar.
    let mut cb = ChartBuilder::on(&bar);
    cb.margin_top(60)
        .margin_bottom(65)
        .margin_right(if text { 50 } else { 10 })
        .y_label_area_size(0);
    if text {
        cb.right_y_label_area_size(50);
    }
    let mut cbar = cb
        .build_cartesian_2d(
            0.0..1.0,
            padded(lo, hi).start.max(lo)..if hi > lo { hi } else { lo + 1.0 },
        )
        .map_err(|e| err(path, e))?;
    if text {
        cbar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(6)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| err(path, e))?;
    }
    let steps = 100;
    let top = if hi > lo { hi } else { lo + 1.0 };
    cbar.draw_series((0..steps).map(|s| {
        let a = lo + (top - lo) * s as f64 / steps as f64;
        let b = lo + (top - lo) * (s + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis(s as f64 / (steps - 1) as f64).filled(),
        )
    }))
    .map_err(|e| err(path, e))?;
    if text {
        // The bar's label, its name and unit, upright along its right edge.
        let (bw, bh) = bar.dim_in_pixel();
        bar.draw(&Text::new(
            shown.caption.to_string(),
            (bw as i32 - 22, bh as i32 / 2),
            TextStyle::from(
                ("sans-serif", 15)
                    .into_font()
                    .transform(FontTransform::Rotate270),
            )
            .pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(Ok(()))
}

/// `v` to three significant digits (a heat-map cell's label).
fn three_digits(v: f64) -> String {
    let a = v.abs();
    if a >= 100.0 || a == 0.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}
