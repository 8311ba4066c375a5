//! `pantosweep report RESULT --plot DIR`: PNG figures with plotters.
//!
//! - `std_vs_speed.png`, `mean_vs_speed.png`: σ and F_m against speed, one line per model (and
//!   per group of the other axes when there are at most [`MAX_LINES_PER_MODEL`] groups; else
//!   the median over the groups);
//! - at one speed, `stats_vs_<axis>_<model>.png`: σ, F_max and the loss of contact against the
//!   first numeric design axis, averaged over the axes beyond the second;
//! - `std_heatmap_<model>.png`: σ over the first two swept axes (the largest σ over any further
//!   axes), when the plan sweeps at least two axes on a grid.
//!
//! A sampled plan (`lhs`, `saltelli`, `morris`) has no values in common: `std_by_<axis>.png`,
//! σ's mean in the report's bins of each axis, takes the place of all these.
//!
//! A train's collectors behind the leading one are series of their own, as models are
//! (`linear #1`; `<model>` is then `linear-1` in a file name).
//!
//! Text needs a TrueType font, registered from its bytes (plotters' `ab_glyph` backend has no
//! system font lookup): `PANTOSWEEP_FONT` (a path, or `none`) or the first of [`FONT_CANDIDATES`]
//! that exists (Debian's `fonts-dejavu-core` gives the first). Without one the figures are drawn
//! without any text and [`PlotOutcome::font`] is `None`; nothing panics.

use super::parquet::ResultTable;
use super::report::{groups, models, other_axes, SPEED_KEY};
use super::OutputError;
use plotters::prelude::*;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

mod bars;
mod heatmap;
mod lines;

pub use bars::{bar_chart, BarPanel, Bars};

use heatmap::{heatmap, Shown, STD};
use lines::{draw_lines, line_plot_spanning, padded};
pub(crate) use lines::{line_plot, Line};

/// Fonts looked for, in order.
pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Groups drawn as separate lines; beyond this, the median over groups.
pub const MAX_LINES_PER_MODEL: usize = 8;

/// What `plot` wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotOutcome {
    pub files: Vec<PathBuf>,
    /// The font used for text, or `None` when none was found (figures without text).
    pub font: Option<PathBuf>,
    /// Figures not drawn, with why.
    pub skipped: Vec<String>,
}

/// Finds and registers a font once; `None` when there is none.
pub fn font() -> Option<PathBuf> {
    use std::sync::OnceLock;
    static FONT: OnceLock<Option<PathBuf>> = OnceLock::new();
    FONT.get_or_init(|| {
        let candidates: Vec<PathBuf> = match std::env::var("PANTOSWEEP_FONT") {
            Ok(v) if v == "none" => Vec::new(),
            Ok(v) if !v.is_empty() => vec![PathBuf::from(v)],
            _ => FONT_CANDIDATES.iter().map(PathBuf::from).collect(),
        };
        for path in candidates {
            let Ok(bytes) = std::fs::read(&path) else {
                continue;
            };
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                return Some(path);
            }
        }
        None
    })
    .clone()
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Viridis, interpolated between five anchors; `t` in [0, 1].
fn viridis(t: f64) -> RGBColor {
    const A: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (A[i], A[i + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn err(path: &Path, e: impl std::fmt::Display) -> OutputError {
    OutputError::Write {
        path: path.to_path_buf(),
        message: format!("plot: {e}"),
    }
}

/// The label of swept key `key` on an axis: the key and its unit from the key table.
fn key_label(key: &str) -> String {
    match crate::params::keys::key(key).map(|k| k.unit) {
        Some(unit) if unit != "-" => format!("{key}, {unit}"),
        _ => key.to_string(),
    }
}

/// The statistics drawn against a design axis: name (with unit) and value of a row.
type Panel = (&'static str, fn(&super::summary::RunSummary) -> f64);

const DESIGN_PANELS: [Panel; 3] = [
    ("σ, N", |s| s.std_n),
    ("F_max, N", |s| s.max_n),
    ("loss of contact, %", |s| s.contact_loss_pct),
];

/// A sampled plan's figures: for each axis, `std_by_<axis>.png`, σ's mean in each of the
/// report's equal bins of the axis' range against the bin's centre, one line per model (the
/// leading collector's rows that ran). Its instances share no values, so the figures against
/// speed and the heat maps are left out, and said so.
fn plot_sampled(
    table: &ResultTable,
    dir: &Path,
    mut out: PlotOutcome,
) -> Result<PlotOutcome, OutputError> {
    use super::report::sampled::{binned_means, BINS};
    let text = out.font.is_some();
    for (j, axis) in table.axes.iter().enumerate() {
        let mut lines = Vec::new();
        for model in models(table) {
            let rows: Vec<_> = table
                .rows
                .iter()
                .filter(|r| r.summary.model == model && r.summary.collector == 0)
                .filter(|r| r.summary.status == "ok")
                .collect();
            let x: Vec<f64> = rows.iter().map(|r| r.values[j].as_f64()).collect();
            let y: Vec<f64> = rows.iter().map(|r| r.summary.std_n).collect();
            let (lo, hi) = x
                .iter()
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let width = (hi - lo) / BINS as f64;
            let points = binned_means(&x, &y)
                .iter()
                .enumerate()
                .filter_map(|(k, m)| m.map(|m| (lo + (k as f64 + 0.5) * width, m)))
                .collect();
            lines.push(Line::new(format!("{model}: mean σ in the bin"), points));
        }
        let p = dir.join(format!("std_by_{}.png", axis.replace('.', "_")));
        line_plot(
            &p,
            &format!("σ by bin of {axis}"),
            (&key_label(axis), "σ, N (mean over the bin's runs)"),
            &lines,
            text,
        )?;
        out.files.push(p);
    }
    out.skipped.push(
        "the figures against speed and the heat maps: a sampled plan's instances share no \
         values (σ by bin of each axis instead)"
            .into(),
    );
    Ok(out)
}

/// `stats_vs_<axis>_<model>.png`, at one speed: σ, F_max and the loss of contact against the
/// first numeric design axis, one line per value of the next design axis with 2 to
/// [`MAX_LINES_PER_MODEL`] values, each point the mean over the rows sharing its two values
/// (the further axes, e.g. the seeds of a Monte-Carlo study). Returns the files written, or why
/// none.
fn plot_design_axis(
    table: &ResultTable,
    dir: &Path,
    text: bool,
) -> Result<Result<Vec<PathBuf>, String>, OutputError> {
    let others = other_axes(table);
    let distinct = |j: usize| -> Vec<&crate::record::SweptValue> {
        let mut v: Vec<&crate::record::SweptValue> = Vec::new();
        for r in &table.rows {
            if !v.contains(&&r.values[j]) {
                v.push(&r.values[j]);
            }
        }
        v
    };
    let numeric = |j: usize| {
        table
            .rows
            .iter()
            .all(|r| matches!(r.values[j], crate::record::SweptValue::Float(_)))
    };
    let Some(&ax) = others
        .iter()
        .find(|&&j| numeric(j) && distinct(j).len() >= 2)
    else {
        return Ok(Err(
            "statistics against a design axis: no numeric axis with two or more values".into(),
        ));
    };
    let series = others
        .iter()
        .copied()
        .find(|&j| j != ax && (2..=MAX_LINES_PER_MODEL).contains(&distinct(j).len()));
    let x_of = |r: &crate::output::parquet::ResultRow| match r.values[ax] {
        crate::record::SweptValue::Float(x) => x,
        _ => f64::NAN,
    };
    let mut files = Vec::new();
    for m in models(table) {
        let rows: Vec<&crate::output::parquet::ResultRow> = table
            .rows
            .iter()
            .filter(|r| r.summary.label() == m)
            .collect();
        let series_values: Vec<Option<&crate::record::SweptValue>> = match series {
            Some(j) => distinct(j).into_iter().map(Some).collect(),
            None => vec![None],
        };
        let averaged = rows.len() > distinct(ax).len() * series_values.len();
        let path = dir.join(format!(
            "stats_vs_{}_{}.png",
            table.axes[ax].replace('.', "_"),
            file_part(&m)
        ));
        let root = BitMapBackend::new(&path, (960, 1200)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&path, e))?;
        let panels = root.split_evenly((DESIGN_PANELS.len(), 1));
        for (k, ((name, value), area)) in DESIGN_PANELS.iter().zip(&panels).enumerate() {
            let lines: Vec<Line> = series_values
                .iter()
                .map(|sv| {
                    let mut by_x: std::collections::BTreeMap<u64, (f64, f64, usize)> =
                        Default::default();
                    for r in rows.iter().filter(|r| match (series, sv) {
                        (Some(j), Some(v)) => r.values[j] == **v,
                        _ => true,
                    }) {
                        let e = by_x.entry(x_of(r).to_bits()).or_insert((x_of(r), 0.0, 0));
                        e.1 += value(&r.summary);
                        e.2 += 1;
                    }
                    let mut points: Vec<(f64, f64)> = by_x
                        .into_values()
                        .map(|(x, sum, n)| (x, sum / n as f64))
                        .collect();
                    points.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let label = match (series, sv) {
                        (Some(j), Some(v)) => {
                            let unit = crate::params::keys::key(&table.axes[j])
                                .map(|k| k.unit)
                                .filter(|u| *u != "-")
                                .map(|u| format!(" {u}"))
                                .unwrap_or_default();
                            format!("{} = {v}{unit}", table.axes[j])
                        }
                        _ => m.clone(),
                    };
                    Line::new(label, points)
                })
                .collect();
            let title = if k == 0 {
                format!(
                    "{m}: against {}{}",
                    table.axes[ax],
                    if averaged {
                        " (mean over the other axes)"
                    } else {
                        ""
                    }
                )
            } else {
                String::new()
            };
            draw_lines(
                area,
                &path,
                &title,
                (&key_label(&table.axes[ax]), name),
                &lines,
                text,
                0.0,
            )?;
        }
        root.present().map_err(|e| err(&path, e))?;
        drop(panels);
        drop(root);
        files.push(path);
    }
    Ok(Ok(files))
}

/// `checks_vs_speed.png`: the statistics the standard's checks read, with their limits. Above,
/// σ / F_m and the limit 0.3; below, F_max, F_min and F_m − 3σ (per model, the median over its
/// groups where it has several), with the limit 0 N (the contact must not be lost: F_m − 3σ > 0).
fn checks_plot(path: &Path, table: &ResultTable, text: bool) -> Result<(), OutputError> {
    let (v0, v1) = table
        .rows
        .iter()
        .map(|r| r.summary.speed_kmh)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let mut ratio = lines_of(table, |s| s.std_n / s.mean_n);
    ratio.push(Line::limit(
        "limit σ ≤ 0.3 F_m".into(),
        vec![(v0, 0.3), (v1, 0.3)],
    ));
    let mut forces = Vec::new();
    type Statistic = fn(&crate::output::summary::RunSummary) -> f64;
    let statistics: [(&str, Statistic); 3] = [
        ("F_max", |s| s.max_n),
        ("F_min", |s| s.min_n),
        ("F_m − 3σ", |s| s.mean_n - 3.0 * s.std_n),
    ];
    // One line per statistic and model (the median over groups): three per model already.
    for (name, value) in statistics {
        for l in lines_of_at_most(table, value, 1) {
            forces.push(Line::new(format!("{name}, {}", l.label), l.points));
        }
    }
    forces.push(Line::limit(
        "limit F_m − 3σ > 0".into(),
        vec![(v0, 0.0), (v1, 0.0)],
    ));
    let root = BitMapBackend::new(path, (960, 1100)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (upper, lower) = root.split_vertically(500);
    draw_lines(
        &upper,
        path,
        "The standard's checks against speed",
        ("speed V, km/h", "σ / F_m"),
        &ratio,
        text,
        0.0,
    )?;
    draw_lines(
        &lower,
        path,
        "",
        ("speed V, km/h", "force, N"),
        &forces,
        text,
        0.0,
    )?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// Lines of `value` against speed, per model (and group).
fn lines_of(
    table: &ResultTable,
    value: fn(&crate::output::summary::RunSummary) -> f64,
) -> Vec<Line> {
    lines_of_at_most(table, value, MAX_LINES_PER_MODEL)
}

/// [`lines_of`] with at most `max_groups` lines per model: beyond, one line of the median over
/// the groups at each speed.
fn lines_of_at_most(
    table: &ResultTable,
    value: fn(&crate::output::summary::RunSummary) -> f64,
    max_groups: usize,
) -> Vec<Line> {
    let mut out = Vec::new();
    for m in models(table) {
        let gs = groups(table, &m);
        if gs.len() <= max_groups {
            for g in gs.iter() {
                let label = if !g.is_labelled() {
                    m.clone()
                } else {
                    format!("{m}: {}", g.describe())
                };
                out.push(Line::new(
                    label,
                    g.rows
                        .iter()
                        .map(|r| (r.summary.speed_kmh, value(&r.summary)))
                        .collect(),
                ));
            }
        } else {
            let mut by_speed: std::collections::BTreeMap<u64, (f64, Vec<f64>)> = Default::default();
            for r in table.rows.iter().filter(|r| r.summary.label() == m) {
                by_speed
                    .entry(r.summary.speed_kmh.to_bits())
                    .or_insert((r.summary.speed_kmh, Vec::new()))
                    .1
                    .push(value(&r.summary));
            }
            let mut points: Vec<(f64, f64)> = by_speed
                .into_values()
                .map(|(v, mut ys)| {
                    ys.sort_by(f64::total_cmp);
                    (v, ys[ys.len() / 2])
                })
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            out.push(Line::new(
                format!("{m}: median over {} groups", gs.len()),
                points,
            ));
        }
    }
    out
}

/// A hunt file's figure: `critical_speed_heatmap.png`, the critical speed over its first two
/// axes (the largest over any further axes).
fn plot_hunt(
    table: &ResultTable,
    dir: &Path,
    mut out: PlotOutcome,
) -> Result<PlotOutcome, OutputError> {
    let numeric = |j: usize| {
        table
            .rows
            .iter()
            .all(|r| !matches!(r.values[j], crate::record::SweptValue::Str(_)))
    };
    if table.axes.len() == 1 && numeric(0) {
        let p = dir.join("critical_speed.png");
        let mut points: Vec<(f64, f64)> = table
            .rows
            .iter()
            .map(|r| (r.values[0].as_f64(), r.summary.speed_kmh))
            .collect();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let line = Line::new("critical speed".into(), points);
        line_plot(
            &p,
            &format!("Critical speed against {}", table.axes[0]),
            (table.axes[0].as_str(), "critical speed V*, km/h"),
            &[line],
            out.font.is_some(),
        )?;
        out.files.push(p);
        return Ok(out);
    }
    if table.axes.len() < 2 {
        out.skipped
            .push("critical speed: needs one numeric swept axis, or two".into());
        return Ok(out);
    }
    let p = dir.join("critical_speed_heatmap.png");
    let shown = Shown {
        value: &|s| s.speed_kmh,
        caption: "critical speed (km/h)",
    };
    match heatmap(&p, table, "linear", 0, 1, out.font.is_some(), &shown)? {
        Ok(()) => out.files.push(p),
        Err(why) => out.skipped.push(format!("critical-speed map: {why}")),
    }
    Ok(out)
}

/// Draws the figures of `table` into `dir` (created if needed).
pub fn plot(table: &ResultTable, dir: &Path) -> Result<PlotOutcome, OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| err(dir, e))?;
    let font = font();
    let text = font.is_some();
    let mut out = PlotOutcome {
        files: Vec::new(),
        font,
        skipped: Vec::new(),
    };
    if super::report::is_hunt(table) {
        return plot_hunt(table, dir, out);
    }
    if super::report::sampled::is_sampled(table) {
        return plot_sampled(table, dir, out);
    }
    let speeds: BTreeSet<u64> = table
        .rows
        .iter()
        .map(|r| r.summary.speed_kmh.to_bits())
        .collect();
    if speeds.len() >= 2 {
        let p = dir.join("std_vs_speed.png");
        line_plot(
            &p,
            "Contact force σ against speed",
            ("speed V, km/h", "σ, N"),
            &lines_of(table, |s| s.std_n),
            text,
        )?;
        out.files.push(p);
        let p = dir.join("mean_vs_speed.png");
        let means = lines_of(table, |s| s.mean_n);
        let largest = means
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.1.abs()))
            .filter(|m| m.is_finite())
            .fold(0.0, f64::max);
        line_plot_spanning(
            &p,
            "Mean contact force F_m against speed",
            ("speed V, km/h", "F_m, N"),
            &means,
            text,
            0.1 * largest,
        )?;
        out.files.push(p);
        let p = dir.join("checks_vs_speed.png");
        checks_plot(&p, table, text)?;
        out.files.push(p);
    } else {
        out.skipped
            .push("σ and F_m against speed: the speed does not vary".into());
        match plot_design_axis(table, dir, text)? {
            Ok(files) => out.files.extend(files),
            Err(why) => out.skipped.push(why),
        }
    }
    if table.axes.len() >= 2 {
        // Speed on x where it is swept, then the first other axis on y.
        let others = other_axes(table);
        let (ax, ay) = match table.axis_index(SPEED_KEY) {
            Some(s) => (s, others[0]),
            None => (others[0], others[1]),
        };
        for m in models(table) {
            let p = dir.join(format!("std_heatmap_{}.png", file_part(&m)));
            match heatmap(&p, table, &m, ax, ay, text, &STD)? {
                Ok(()) => out.files.push(p),
                Err(why) => out.skipped.push(format!("heat map ({m}): {why}")),
            }
        }
    } else {
        out.skipped.push("heat map: needs two swept axes".into());
    }
    Ok(out)
}

/// A series label ([`models`]) as part of a file name: `linear`, or `linear-1` for collector 1
/// of a train (`linear #1`).
fn file_part(label: &str) -> String {
    label.replace(" #", "-")
}
