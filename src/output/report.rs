//! `pantosweep report RESULT`: what a sweep found, as text.
//!
//! - the contact force per model and speed, in the columns of the seed's Table 1; where the plan
//!   varies other axes, one table per group of their values (or, for many groups, σ aggregated
//!   over the groups at each speed);
//! - the resonance: per model and group of the other axes, the speed of maximal σ, with the
//!   excitation frequencies at that speed (beam joints V/L_b and catenary spans V/L, L_b and L
//!   read from their columns where swept, else from the base parameters in the file metadata)
//!   beside the modal frequencies and the spectral peaks;
//! - the designs that fail the EN 50367-style checks (σ ≤ 0.3 F_m, F_m − 3σ > 0), contact
//!   losses and diverged runs: counts and a few examples.
//!
//! A sampled plan (`lhs`, `saltelli`, `morris`) has no values in common to group by: its report
//! gives σ and F_max against each axis instead (rank correlations and σ binned over the axis),
//! then the checks.

use super::parquet::{meta, ResultRow, ResultTable};
use crate::params::Params;
use crate::record::SweptValue;
use std::fmt::Write;

mod groups;
pub mod sampled;

use groups::{cmp_values, distinct_count};
pub use groups::{groups, Group, Groups};

/// The swept key of the running speed.
pub const SPEED_KEY: &str = "simulation.speed_kmh";
/// Up to this many groups get a table each; more are aggregated.
pub const MAX_GROUP_TABLES: usize = 6;
/// Resonance lines shown (the groups with the largest σ first when there are more).
pub const MAX_RESONANCE_LINES: usize = 20;
/// Failing designs listed.
pub const MAX_FAILURES_LISTED: usize = 10;
/// Speeds shown per table; a finer scan is thinned evenly (keeping the speed of largest σ).
pub const MAX_SPEEDS_SHOWN: usize = 21;

/// The base parameters stored in a result file's metadata.
pub fn base_params(table: &ResultTable) -> Option<Params> {
    toml::from_str(table.meta(meta::BASE_PARAMS)).ok()
}

/// The models in the order the plan lists them (else in order of appearance), each collector
/// of a train behind the leading one as a model of its own ([`RunSummary::label`], after them):
/// the report's and the plots' series.
///
/// [`RunSummary::label`]: crate::output::summary::RunSummary::label
pub fn models(table: &ResultTable) -> Vec<String> {
    let mut models: Vec<String> =
        serde_json::from_str(table.meta(meta::MODELS)).unwrap_or_default();
    for r in &table.rows {
        let label = r.summary.label();
        if !models.contains(&label) {
            models.push(label);
        }
    }
    models
}

/// The swept keys other than the speed.
pub fn other_axes(table: &ResultTable) -> Vec<usize> {
    (0..table.axes.len())
        .filter(|&j| table.axes[j] != SPEED_KEY)
        .collect()
}

/// The value of `key` in `row`: its column where swept, else the base parameters.
pub fn param_value(
    table: &ResultTable,
    base: Option<&Params>,
    row: &ResultRow,
    key: &str,
) -> Option<f64> {
    if let Some(j) = table.axis_index(key) {
        return Some(row.values[j].as_f64());
    }
    let base = base?;
    let v = serde_json::to_value(base).ok()?;
    let (section, k) = key.split_once('.')?;
    v.get(section)?.get(k)?.as_f64()
}

fn fmt_list(v: &[f64], digits: usize) -> String {
    v.iter()
        .map(|f| format!("{f:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The whole report; a hunt file ([`super::hunt`]) gets `hunt_summary` instead of the
/// by-speed tables.
pub fn render(table: &ResultTable, source: &str) -> String {
    let mut s = String::new();
    header(&mut s, table, source);
    if is_hunt(table) {
        hunt_summary(&mut s, table);
        return s;
    }
    // A hypercube's or a sensitivity design's instances share no values to group by.
    if sampled::is_sampled(table) {
        sampled::sampled_summary(&mut s, table);
        checks(&mut s, table);
        return s;
    }
    // Grouped once: the tables and the resonance read the same groups.
    let by_model: Vec<(String, Groups)> = models(table)
        .into_iter()
        .map(|m| {
            let g = groups(table, &m);
            (m, g)
        })
        .collect();
    summary_tables(&mut s, table, &by_model);
    design_table(&mut s, table);
    resonance(&mut s, table, &by_model);
    checks(&mut s, table);
    s
}

/// The plan's (instance, model) pairs (from the metadata) and how many of them the file holds,
/// counted by their leading collector's row (a train has one row per collector), when it holds
/// fewer: a parts folder of an interrupted run, or one shard of several. `None` for a complete
/// file, or one whose metadata does not say.
pub fn incomplete(table: &ResultTable) -> Option<(usize, u64)> {
    let instances: u64 = table.meta(meta::INSTANCES).parse().ok()?;
    let models: Vec<String> = serde_json::from_str(table.meta(meta::MODELS)).ok()?;
    let planned = instances * models.len() as u64;
    let held = table
        .rows
        .iter()
        .filter(|r| r.summary.collector == 0)
        .count();
    ((held as u64) < planned).then_some((held, planned))
}

/// "incomplete: N of M runs", the words the report puts wherever a verdict reads the rows.
fn incomplete_note(table: &ResultTable) -> Option<String> {
    incomplete(table).map(|(n, m)| format!("incomplete: {n} of {m} runs"))
}

/// Whether `table` was read from a hunt file (its metadata has the search's settings).
pub fn is_hunt(table: &ResultTable) -> bool {
    !table.meta(super::hunt::HUNT_META).is_empty()
}

/// A hunt file's report: the search's settings, the spread of the critical speeds, and one line
/// per design (thinned to [`MAX_HUNT_LINES`]: evenly spaced, with the lowest and highest).
fn hunt_summary(s: &mut String, table: &ResultTable) {
    let _ = writeln!(s, "Hunt: {}", table.meta(super::hunt::HUNT_META));
    let speeds: Vec<f64> = table.rows.iter().map(|r| r.summary.speed_kmh).collect();
    if speeds.is_empty() {
        let _ = writeln!(s, "no designs");
        return;
    }
    let lo = speeds.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = speeds.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let _ = writeln!(
        s,
        "critical speed over {} designs: min {lo:.3}, median {:.3}, max {hi:.3} km/h\n",
        speeds.len(),
        median(speeds.clone())
    );
    let names: Vec<&str> = table.axes.iter().map(String::as_str).collect();
    // Each axis column as wide as its name or its widest value.
    let widths: Vec<usize> = names
        .iter()
        .enumerate()
        .map(|(j, n)| {
            table
                .rows
                .iter()
                .map(|r| r.values[j].to_string().chars().count())
                .fold(n.chars().count(), usize::max)
        })
        .collect();
    let header: Vec<String> = names
        .iter()
        .zip(&widths)
        .map(|(n, &w)| format!("{n:>w$}"))
        .collect();
    let _ = writeln!(
        s,
        "{}  V* km/h     σ N   mean N    min N F_m−3σ N  loss % w max mm  verdict",
        header.join("  ")
    );
    let mut order: Vec<usize> = (0..table.rows.len()).collect();
    order.sort_by(|&a, &b| speeds[a].total_cmp(&speeds[b]));
    let keep: Vec<usize> = if order.len() <= MAX_HUNT_LINES {
        order.clone()
    } else {
        (0..MAX_HUNT_LINES)
            .map(|k| order[k * (order.len() - 1) / (MAX_HUNT_LINES - 1)])
            .collect()
    };
    for i in keep.iter().copied() {
        let r = &table.rows[i];
        let values: Vec<String> = r
            .values
            .iter()
            .zip(&widths)
            .map(|(v, &w)| format!("{:>w$}", v.to_string()))
            .collect();
        let m = &r.summary;
        let _ = writeln!(
            s,
            "{} {:8.3} {:7.3} {:8.3} {:8.3} {:8.3} {:7.3} {:8.3}  {}",
            values.join("  "),
            m.speed_kmh,
            m.std_n,
            m.mean_n,
            m.min_n,
            m.lower_extreme_n,
            m.contact_loss_pct,
            m.rail_uplift_max_m * 1e3,
            if fails(r) { "fail" } else { "pass" }
        );
    }
    if keep.len() < table.rows.len() {
        let _ = writeln!(
            s,
            "       ({} of {} designs shown, by critical speed; all are in the Parquet)",
            keep.len(),
            table.rows.len()
        );
    }
}

/// Designs listed by a hunt report.
pub const MAX_HUNT_LINES: usize = 25;

fn header(s: &mut String, table: &ResultTable, source: &str) {
    let hash = table.meta(meta::PLAN_HASH);
    let models = models(table);
    let mut instances: Vec<u64> = table.rows.iter().map(|r| r.instance_id).collect();
    rayon::slice::ParallelSliceMut::par_sort_unstable(&mut instances[..]);
    instances.dedup();
    let _ = writeln!(
        s,
        "{source}: plan {} — {} ({} × {})",
        crate::record::hash8(hash),
        super::count_of(table.rows.len() as u64, "row"),
        super::count_of(instances.len() as u64, "instance"),
        models.join(", ")
    );
    if let Some(note) = incomplete_note(table) {
        let _ = writeln!(
            s,
            "{note} of the plan: an interrupted run (finish it with --resume) or one shard of              several (merge them); every figure below is of these rows only"
        );
    }
    let _ = writeln!(
        s,
        "engine {} (adapter {}), precision {}, dt {} s; pantosweep {} (git {})",
        table.meta(meta::ENGINE),
        table.meta(meta::ADAPTER),
        table.meta(meta::PRECISION),
        table.meta(meta::DT),
        table.meta(meta::VERSION),
        table.meta(meta::GIT_REVISION),
    );
    if table.axes.is_empty() {
        let _ = writeln!(s, "no swept axes");
    } else {
        let axes: Vec<String> = table
            .axes
            .iter()
            .enumerate()
            .map(|(j, a)| {
                let values = || table.rows.iter().map(|r| &r.values[j]);
                let shown = |v: Option<&SweptValue>| v.map(|v| v.to_string()).unwrap_or_default();
                let lo = shown(values().min_by(|a, b| cmp_values(a, b)));
                let hi = shown(values().max_by(|a, b| cmp_values(a, b)));
                match distinct_count(values()) {
                    1 => format!("{a} = {lo}"),
                    n => format!("{a} ({n} values, {lo} … {hi})"),
                }
            })
            .collect();
        let _ = writeln!(
            s,
            "swept ({}): {}",
            table.meta(meta::COMBINE),
            axes.join("; ")
        );
    }
    s.push('\n');
}

fn row_line(s: &mut String, r: &ResultRow) {
    let _ = writeln!(s, "{}", r.summary.table_line());
}

/// The by-speed tables; `by_model`: each model's [`groups`].
fn summary_tables(s: &mut String, table: &ResultTable, by_model: &[(String, Groups)]) {
    let models: Vec<&String> = by_model.iter().map(|(m, _)| m).collect();
    let n_groups = by_model.iter().map(|(_, g)| g.len()).max().unwrap_or(0);
    let head = crate::output::summary::RunSummary::table_header();
    if n_groups <= MAX_GROUP_TABLES {
        // The columns of the seed's Table 1, whatever the line: not "Table 1" unless it is.
        let _ = writeln!(s, "Contact force by model and speed");
        for g in 0..n_groups {
            if n_groups > 1
                || !by_model
                    .iter()
                    .all(|(_, gs)| gs.get(0).is_none_or(|g| !g.is_labelled()))
            {
                let label = by_model
                    .iter()
                    .find_map(|(_, gs)| gs.get(g))
                    .map(|g| g.describe())
                    .unwrap_or_default();
                let _ = writeln!(s, "\n  {label}");
            }
            let _ = writeln!(s, "{head}");
            for (_, gs) in by_model {
                if let Some(group) = gs.get(g) {
                    let peak = argmax(group.rows.iter().map(|r| r.summary.std_n));
                    let shown = thin(group.rows.len(), peak, MAX_SPEEDS_SHOWN);
                    for &i in &shown {
                        row_line(s, group.rows[i]);
                    }
                    thinned_note(s, shown.len(), group.rows.len());
                }
            }
        }
    } else {
        let _ = writeln!(
            s,
            "Contact force by model and speed, over {n_groups} groups of the other axes (σ: min / median / max over the groups; the rail's and the brackets' largest uplift)"
        );
        let _ = writeln!(
            s,
            "{:>10} {:>8} {:>7} {:>9} {:>8} {:>8} {:>8} {:>9} {:>8} {:>9} {:>9}",
            "model",
            "V km/h",
            "designs",
            "mean N",
            "σ min",
            "σ med",
            "σ max",
            "max loss%",
            "failing",
            "w max mm",
            "w_b max mm"
        );
        for m in &models {
            let mut rows: Vec<&ResultRow> = table
                .rows
                .iter()
                .filter(|r| r.summary.label() == **m)
                .collect();
            rayon::slice::ParallelSliceMut::par_sort_unstable_by(&mut rows[..], |a, b| {
                a.summary.speed_kmh.total_cmp(&b.summary.speed_kmh)
            });
            let speeds: Vec<(f64, &[&ResultRow])> = rows
                .chunk_by(|a, b| a.summary.speed_kmh.total_cmp(&b.summary.speed_kmh).is_eq())
                .map(|run| (run[0].summary.speed_kmh, run))
                .collect();
            let peak = argmax(
                speeds
                    .iter()
                    .map(|(_, rows)| median(rows.iter().map(|r| r.summary.std_n).collect())),
            );
            let shown = thin(speeds.len(), peak, MAX_SPEEDS_SHOWN);
            for (v, rows) in shown.iter().map(|&i| (&speeds[i].0, &speeds[i].1)) {
                let stds: Vec<f64> = rows.iter().map(|r| r.summary.std_n).collect();
                let _ = writeln!(
                    s,
                    "{:>10} {:>8.2} {:>7} {:>9.3} {:>8.3} {:>8.3} {:>8.3} {:>9.3} {:>8} {:>9.3} {:>10}",
                    m,
                    v,
                    rows.len(),
                    median(rows.iter().map(|r| r.summary.mean_n).collect()),
                    stds.iter().cloned().fold(f64::INFINITY, f64::min),
                    median(stds.clone()),
                    stds.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
                    rows.iter()
                        .map(|r| r.summary.contact_loss_pct)
                        .fold(0.0, f64::max),
                    rows.iter().filter(|r| fails(r)).count(),
                    1e3 * rows
                        .iter()
                        .map(|r| r.summary.rail_uplift_max_m)
                        .fold(f64::NEG_INFINITY, f64::max),
                    rows.iter()
                        .filter_map(|r| r.summary.support_uplift_max_m)
                        .reduce(f64::max)
                        .map_or("–".to_string(), |m| format!("{:.3}", 1e3 * m)),
                );
            }
            thinned_note(s, shown.len(), speeds.len());
        }
    }
    s.push('\n');
}

/// Designs a report of a design sweep at one speed lists: those with the largest σ.
pub const MAX_DESIGN_LINES: usize = 30;

/// At one speed (a design sweep), one line per design (row), the largest σ first: its swept
/// values, σ, F_m, F_max, F_m − 3σ, the loss of contact and the pass/fail verdict. Nothing
/// where the speed varies (the tables by speed say it) or where no axis but the speed is swept.
fn design_table(s: &mut String, table: &ResultTable) {
    let others = other_axes(table);
    let first = table.rows.first().map(|r| r.summary.speed_kmh);
    let one_speed = table
        .rows
        .iter()
        .all(|r| Some(r.summary.speed_kmh) == first);
    let Some(v) = first.filter(|_| one_speed && !others.is_empty()) else {
        return;
    };
    let mut rows: Vec<&ResultRow> = table.rows.iter().collect();
    rows.sort_by(|a, b| b.summary.std_n.total_cmp(&a.summary.std_n));
    let names: Vec<&str> = others.iter().map(|&j| table.axes[j].as_str()).collect();
    let _ = writeln!(
        s,
        "Designs at {v} km/h, the largest σ first{}",
        incomplete_note(table)
            .map(|n| format!(" ({n})"))
            .unwrap_or_default()
    );
    let widths: Vec<usize> = names.iter().map(|n| n.chars().count()).collect();
    let _ = writeln!(
        s,
        "{:>10}  {}     σ N   mean N    max N     at m F_m−3σ N  loss %  verdict",
        "model",
        names.join("  ")
    );
    for r in rows.iter().take(MAX_DESIGN_LINES) {
        let values: Vec<String> = others
            .iter()
            .zip(&widths)
            .map(|(&j, &w)| format!("{:>w$}", r.values[j].to_string()))
            .collect();
        let m = &r.summary;
        let _ = writeln!(
            s,
            "{:>10}  {}  {:7.3} {:8.3} {:8.3} {:8.1} {:8.3} {:7.3}  {}",
            m.label(),
            values.join("  "),
            m.std_n,
            m.mean_n,
            m.max_n,
            m.max_at_m,
            m.lower_extreme_n,
            m.contact_loss_pct,
            if fails(r) { "fail" } else { "pass" }
        );
    }
    if rows.len() > MAX_DESIGN_LINES {
        let _ = writeln!(
            s,
            "       ({} of {} designs shown; all are in the Parquet)",
            MAX_DESIGN_LINES,
            rows.len()
        );
    }
    s.push('\n');
}

/// The index of the largest finite value.
fn argmax(values: impl Iterator<Item = f64>) -> Option<usize> {
    values
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// Indices of `n` sorted rows to print: all of them up to `max`, else every k-th (first and
/// last included) and `keep`.
fn thin(n: usize, keep: Option<usize>, max: usize) -> Vec<usize> {
    if n <= max {
        return (0..n).collect();
    }
    let step = n.div_ceil(max - 1).max(1);
    let mut out: Vec<usize> = (0..n).step_by(step).collect();
    out.push(n - 1);
    out.extend(keep);
    out.sort();
    out.dedup();
    out
}

fn thinned_note(s: &mut String, shown: usize, total: usize) {
    if shown < total {
        let _ = writeln!(
            s,
            "{:>10} ({shown} of {total} speeds shown: evenly spaced, and the one of largest σ; all are in the Parquet)",
            ""
        );
    }
}

/// Whether row `r` fails the standard's checks (σ ≤ 0.3 F_m, F_m − 3σ > 0) or did not run to
/// its end.
pub(super) fn fails(r: &ResultRow) -> bool {
    !r.summary.std_check_ok || !r.summary.min_check_ok || r.summary.status != "ok"
}

/// The resonance lines; `by_model`: each model's [`groups`].
fn resonance(s: &mut String, table: &ResultTable, by_model: &[(String, Groups)]) {
    let base = base_params(table);
    let _ = writeln!(s, "Resonance: the speed of maximal σ per model and group, with the excitation frequencies there{}",
        incomplete_note(table).map(|n| format!(" ({n})")).unwrap_or_default());
    let mut lines: Vec<(f64, String)> = Vec::new();
    let mut v_res_all: Vec<f64> = Vec::new();
    let mut total_groups = 0;
    for (m, gs) in by_model {
        for g in gs.iter() {
            // The group's rows are sorted by speed: one speed if the first and last agree.
            let speeds = g.rows.first().zip(g.rows.last());
            if speeds
                .is_none_or(|(a, b)| a.summary.speed_kmh.total_cmp(&b.summary.speed_kmh).is_eq())
            {
                continue;
            }
            total_groups += 1;
            let Some(best) = g
                .rows
                .iter()
                .filter(|r| r.summary.std_n.is_finite())
                .max_by(|a, b| a.summary.std_n.total_cmp(&b.summary.std_n))
            else {
                continue;
            };
            // At the lowest or highest speed swept: σ may still rise beyond the range.
            let edge = match speeds {
                Some((lo, _)) if best.summary.speed_kmh == lo.summary.speed_kmh => {
                    "  (at the lowest speed swept: the maximum may lie below)"
                }
                Some((_, hi)) if best.summary.speed_kmh == hi.summary.speed_kmh => {
                    "  (at the highest speed swept: the maximum may lie above)"
                }
                _ => "",
            };
            let v = best.summary.speed_kmh / 3.6;
            let beam = param_value(table, base.as_ref(), best, "track.beam_length");
            let span = param_value(table, base.as_ref(), best, "catenary.span");
            let f = |l: Option<f64>| {
                l.map(|l| format!("{:.3}", v / l))
                    .unwrap_or_else(|| "?".into())
            };
            v_res_all.push(best.summary.speed_kmh);
            lines.push((
                best.summary.std_n,
                format!(
                    "{:>10} {:>8.2} {:>8.3} {:>8.3} {:>9} {:>9}  {:<18} {:<26} {}{edge}",
                    m,
                    best.summary.speed_kmh,
                    best.summary.std_n,
                    best.summary.mean_n,
                    f(beam),
                    f(span),
                    fmt_list(&best.summary.modes_hz, 2),
                    fmt_list(&best.summary.peaks_hz, 2),
                    g.describe()
                ),
            ));
        }
    }
    if lines.is_empty() {
        let _ = writeln!(
            s,
            "  (the speed does not vary within any group: no resonance to find)\n"
        );
        return;
    }
    let dynamic = base
        .as_ref()
        .is_some_and(|b| b.catenary.model == crate::params::RailModel::Dynamic)
        || table.axes.iter().any(|a| a == "catenary.model");
    if dynamic {
        let _ = writeln!(
            s,
            "  (modes Hz: the collector's own modes against the rail's mean point stiffness; on \
             the dynamic rail the rail's modes are not among them, and a peak below them is the \
             rail's: `pantosweep modes` lists the coupled system's)"
        );
    }
    let _ = writeln!(
        s,
        "{:>10} {:>8} {:>8} {:>8} {:>9} {:>9}  {:<18} {:<26} group",
        "model", "V km/h", "σ max N", "mean N", "V/L_b Hz", "V/L Hz", "modes Hz", "peaks Hz"
    );
    if lines.len() > MAX_RESONANCE_LINES {
        lines.sort_by(|a, b| b.0.total_cmp(&a.0));
        let _ = writeln!(
            s,
            "  ({} groups; the {} with the largest σ; resonance speeds range over {:.2} … {:.2} km/h, median {:.2})",
            total_groups,
            MAX_RESONANCE_LINES,
            v_res_all.iter().cloned().fold(f64::INFINITY, f64::min),
            v_res_all.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            median(v_res_all.clone())
        );
        lines.truncate(MAX_RESONANCE_LINES);
    }
    for (_, l) in lines {
        let _ = writeln!(s, "{l}");
    }
    s.push('\n');
}

fn checks(s: &mut String, table: &ResultTable) {
    let n = table.rows.len();
    let std_fail = table
        .rows
        .iter()
        .filter(|r| !r.summary.std_check_ok)
        .count();
    let min_fail = table
        .rows
        .iter()
        .filter(|r| !r.summary.min_check_ok)
        .count();
    // A diverged row's statistics say nothing about contact.
    let loss = table
        .rows
        .iter()
        .filter(|r| r.summary.status == "ok" && r.summary.contact_losses > 0)
        .count();
    let diverged = table
        .rows
        .iter()
        .filter(|r| r.summary.status != "ok")
        .count();
    let failing: Vec<&ResultRow> = table.rows.iter().filter(|r| fails(r)).collect();
    let _ = writeln!(
        s,
        "EN 50367-style checks (σ ≤ 0.3 F_m; F_m − 3σ > 0){}",
        incomplete_note(table)
            .map(|n| format!(" ({n}: the rows not yet run are not judged)"))
            .unwrap_or_default()
    );
    let _ = writeln!(
        s,
        "  {} of {n} rows fail: {std_fail} σ > 0.3 F_m, {min_fail} F_m − 3σ ≤ 0, {diverged} diverged; {loss} rows lose contact",
        failing.len()
    );
    for r in failing.iter().take(MAX_FAILURES_LISTED) {
        let values: Vec<String> = table
            .axes
            .iter()
            .zip(&r.values)
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        let _ = writeln!(
            s,
            "  instance {:>6} {:>9}: σ {:.3} N, F_m {:.3} N, F_m − 3σ {:.3} N, loss {:.3} %, rail uplift {:.3} mm{}  [{}]",
            r.instance_id,
            r.summary.label(),
            r.summary.std_n,
            r.summary.mean_n,
            r.summary.lower_extreme_n,
            r.summary.contact_loss_pct,
            r.summary.rail_uplift_max_m * 1e3,
            if r.summary.status == "ok" { String::new() } else { format!(" ({})", r.summary.status) },
            values.join(", ")
        );
    }
    if failing.len() > MAX_FAILURES_LISTED {
        let _ = writeln!(
            s,
            "  … {} more (filter the Parquet on std_check_ok / min_check_ok)",
            failing.len() - MAX_FAILURES_LISTED
        );
    }
}
