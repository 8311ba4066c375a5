//! `pantosweep report RESULT`: what a sweep found, as text.
//!
//! - a Table-1-style summary (the seed's Table 1) per model and speed; where the plan varies
//!   other axes, one table per group of their values (or, for many groups, σ aggregated over
//!   the groups at each speed);
//! - the resonance: per model and group of the other axes, the speed of maximal σ, with the
//!   excitation frequencies at that speed (beam joints V/L_b and catenary spans V/L, L_b and L
//!   read from their columns where swept, else from the base parameters in the file metadata)
//!   beside the modal frequencies and the spectral peaks;
//! - the designs that fail the EN 50367-style checks (σ ≤ 0.3 F_m, F_m − 3σ > 0), contact
//!   losses and diverged runs: counts and a few examples.

use super::parquet::{meta, ResultRow, ResultTable};
use crate::params::Params;
use crate::record::SweptValue;
use std::collections::BTreeMap;
use std::fmt::Write;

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

/// The models in the order the plan lists them (else in order of appearance).
pub fn models(table: &ResultTable) -> Vec<String> {
    let mut models: Vec<String> =
        serde_json::from_str(table.meta(meta::MODELS)).unwrap_or_default();
    for r in &table.rows {
        if !models.contains(&r.summary.model) {
            models.push(r.summary.model.clone());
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

/// A group of rows sharing the values of the other axes.
#[derive(Debug, Clone)]
pub struct Group<'a> {
    /// (key, value) of the other axes.
    pub label: Vec<(String, SweptValue)>,
    pub rows: Vec<&'a ResultRow>,
}

impl Group<'_> {
    pub fn describe(&self) -> String {
        if self.label.is_empty() {
            return "(all rows)".into();
        }
        self.label
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Rows of `model` grouped by the values of the other axes (groups sorted by those values,
/// rows within a group by speed).
pub fn groups<'a>(table: &'a ResultTable, model: &str) -> Vec<Group<'a>> {
    let others = other_axes(table);
    let mut map: BTreeMap<Vec<ValueKey>, Group<'a>> = BTreeMap::new();
    for r in table.rows.iter().filter(|r| r.summary.model == model) {
        let key: Vec<ValueKey> = others.iter().map(|&j| ValueKey::of(&r.values[j])).collect();
        map.entry(key)
            .or_insert_with(|| Group {
                label: others
                    .iter()
                    .map(|&j| (table.axes[j].clone(), r.values[j].clone()))
                    .collect(),
                rows: Vec::new(),
            })
            .rows
            .push(r);
    }
    let mut out: Vec<Group<'a>> = map.into_values().collect();
    for g in &mut out {
        g.rows.sort_by(|a, b| {
            a.summary
                .speed_kmh
                .total_cmp(&b.summary.speed_kmh)
                .then(a.instance_id.cmp(&b.instance_id))
        });
    }
    out
}

/// A swept value as an ordered key: numbers by value, then strings.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct ValueKey(u8, OrdF64, String);

impl ValueKey {
    fn of(v: &SweptValue) -> ValueKey {
        match v {
            SweptValue::Str(s) => ValueKey(1, OrdF64(0.0), s.clone()),
            other => ValueKey(0, OrdF64(other.as_f64()), String::new()),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct OrdF64(f64);
impl Eq for OrdF64 {}
impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OrdF64 {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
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

/// The whole report; a hunt file ([`super::hunt`]) gets [`hunt_summary`] instead of the
/// by-speed tables.
pub fn render(table: &ResultTable, source: &str) -> String {
    let mut s = String::new();
    header(&mut s, table, source);
    if is_hunt(table) {
        hunt_summary(&mut s, table);
        return s;
    }
    summary_tables(&mut s, table);
    resonance(&mut s, table);
    checks(&mut s, table);
    s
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
    let _ = writeln!(
        s,
        "{}  V* km/h    σ N   mean N    min N  loss %",
        names.join("  ")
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
        let values: Vec<String> = r.values.iter().map(|v| v.to_string()).collect();
        let m = &r.summary;
        let _ = writeln!(
            s,
            "{}  {:8.3} {:7.3} {:8.3} {:8.3} {:7.3}",
            values.join("  "),
            m.speed_kmh,
            m.std_n,
            m.mean_n,
            m.min_n,
            m.contact_loss_pct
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
    let instances: std::collections::BTreeSet<u64> =
        table.rows.iter().map(|r| r.instance_id).collect();
    let _ = writeln!(
        s,
        "{source}: plan {} — {} rows ({} instances × {})",
        crate::record::hash8(hash),
        table.rows.len(),
        instances.len(),
        models.join(", ")
    );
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
                let distinct: BTreeMap<ValueKey, &SweptValue> = table
                    .rows
                    .iter()
                    .map(|r| (ValueKey::of(&r.values[j]), &r.values[j]))
                    .collect();
                let lo = distinct
                    .values()
                    .next()
                    .map(|v| v.to_string())
                    .unwrap_or_default();
                let hi = distinct
                    .values()
                    .next_back()
                    .map(|v| v.to_string())
                    .unwrap_or_default();
                if distinct.len() == 1 {
                    format!("{a} = {lo}")
                } else {
                    format!("{a} ({} values, {lo} … {hi})", distinct.len())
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

fn summary_tables(s: &mut String, table: &ResultTable) {
    let models = models(table);
    let by_model: Vec<(String, Vec<Group>)> = models
        .iter()
        .map(|m| (m.clone(), groups(table, m)))
        .collect();
    let n_groups = by_model.iter().map(|(_, g)| g.len()).max().unwrap_or(0);
    let head = crate::output::summary::RunSummary::table_header();
    if n_groups <= MAX_GROUP_TABLES {
        let _ = writeln!(s, "Contact force by model and speed (the seed's Table 1)");
        for g in 0..n_groups {
            if n_groups > 1
                || !by_model
                    .iter()
                    .all(|(_, gs)| gs.first().is_none_or(|g| g.label.is_empty()))
            {
                let label = by_model
                    .iter()
                    .find_map(|(_, gs)| gs.get(g))
                    .map(|g| g.describe())
                    .unwrap_or_default();
                let _ = writeln!(s, "\n  {label}");
            }
            let _ = writeln!(s, "{head}");
            for (_, gs) in &by_model {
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
            "Contact force by model and speed, over {n_groups} groups of the other axes (σ: min / median / max over the groups)"
        );
        let _ = writeln!(
            s,
            "{:>10} {:>8} {:>7} {:>9} {:>8} {:>8} {:>8} {:>9} {:>8}",
            "model",
            "V km/h",
            "designs",
            "mean N",
            "σ min",
            "σ med",
            "σ max",
            "max loss%",
            "failing"
        );
        for m in &models {
            let mut speeds: BTreeMap<OrdF64, Vec<&ResultRow>> = BTreeMap::new();
            for r in table.rows.iter().filter(|r| &r.summary.model == m) {
                speeds
                    .entry(OrdF64(r.summary.speed_kmh))
                    .or_default()
                    .push(r);
            }
            let speeds: Vec<(OrdF64, Vec<&ResultRow>)> = speeds.into_iter().collect();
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
                    "{:>10} {:>8.2} {:>7} {:>9.3} {:>8.3} {:>8.3} {:>8.3} {:>9.3} {:>8}",
                    m,
                    v.0,
                    rows.len(),
                    median(rows.iter().map(|r| r.summary.mean_n).collect()),
                    stds.iter().cloned().fold(f64::INFINITY, f64::min),
                    median(stds.clone()),
                    stds.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
                    rows.iter()
                        .map(|r| r.summary.contact_loss_pct)
                        .fold(0.0, f64::max),
                    rows.iter().filter(|r| fails(r)).count(),
                );
            }
            thinned_note(s, shown.len(), speeds.len());
        }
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

fn fails(r: &ResultRow) -> bool {
    !r.summary.std_check_ok || !r.summary.min_check_ok || r.summary.status != "ok"
}

fn resonance(s: &mut String, table: &ResultTable) {
    let base = base_params(table);
    let models = models(table);
    let _ = writeln!(s, "Resonance: the speed of maximal σ per model and group, with the excitation frequencies there");
    let mut lines: Vec<(f64, String)> = Vec::new();
    let mut v_res_all: Vec<f64> = Vec::new();
    let mut total_groups = 0;
    for m in &models {
        for g in groups(table, m) {
            let speeds: std::collections::BTreeSet<OrdF64> =
                g.rows.iter().map(|r| OrdF64(r.summary.speed_kmh)).collect();
            if speeds.len() < 2 {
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
                    "{:>10} {:>8.2} {:>8.3} {:>8.3} {:>9} {:>9}  {:<18} {:<26} {}",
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
    let _ = writeln!(s, "EN 50367-style checks (σ ≤ 0.3 F_m; F_m − 3σ > 0)");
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
            "  instance {:>6} {:>9}: σ {:.3} N, F_m {:.3} N, F_m − 3σ {:.3} N, loss {:.3} %{}  [{}]",
            r.instance_id,
            r.summary.model,
            r.summary.std_n,
            r.summary.mean_n,
            r.summary.lower_extreme_n,
            r.summary.contact_loss_pct,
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
