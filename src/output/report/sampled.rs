//! The report of a sampled plan (`combine = "lhs"`, `"saltelli"`, `"morris"`): its instances
//! share no values, so instead of one group per distinct speed, σ and F_max against each axis:
//! Spearman's rank correlation, and σ binned over the axis' range.

use super::super::parquet::{ResultRow, ResultTable};
use std::fmt::Write;

/// Equal-width bins of an axis' range in the binned σ.
pub const BINS: usize = 5;

/// Whether `table` holds a sampled plan's results (its metadata's `combine`).
pub fn is_sampled(table: &ResultTable) -> bool {
    matches!(
        table.meta(super::meta::COMBINE),
        "lhs" | "saltelli" | "morris"
    )
}

/// Per model (the leading collector's rows), one line per axis: ρ(σ), ρ(F_max), and the mean σ
/// in each of [`BINS`] equal bins of the axis' sampled range. Diverged rows are left out, and
/// counted.
pub fn sampled_summary(s: &mut String, table: &ResultTable) {
    let _ = writeln!(
        s,
        "A sampled plan ({}): σ and F_max against each axis, as Spearman's rank correlation ρ \
         and σ's mean in {BINS} equal bins of the axis' range",
        table.meta(super::meta::COMBINE)
    );
    let width = table.axes.iter().map(|a| a.len()).max().unwrap_or(4).max(4);
    for model in super::models(table) {
        let rows: Vec<&ResultRow> = table
            .rows
            .iter()
            .filter(|r| r.summary.model == model && r.summary.collector == 0)
            .collect();
        let ok: Vec<&ResultRow> = rows
            .iter()
            .copied()
            .filter(|r| r.summary.status == "ok")
            .collect();
        let left_out = rows.len() - ok.len();
        let _ = writeln!(
            s,
            "\n{model} model, {}{}",
            crate::output::count_of(ok.len() as u64, "run"),
            match left_out {
                0 => String::new(),
                n => format!(" ({n} diverged, left out)"),
            }
        );
        let _ = writeln!(
            s,
            "  {:<width$}  {:>7}  {:>8}  σ by bin from the axis' lowest to highest value, N",
            "axis", "ρ(σ)", "ρ(F_max)"
        );
        let std: Vec<f64> = ok.iter().map(|r| r.summary.std_n).collect();
        let max: Vec<f64> = ok.iter().map(|r| r.summary.max_n).collect();
        for (j, axis) in table.axes.iter().enumerate() {
            let x: Vec<f64> = ok.iter().map(|r| r.values[j].as_f64()).collect();
            let bins = binned_means(&x, &std)
                .iter()
                .map(|m| match m {
                    Some(m) => format!("{m:>8.3}"),
                    None => format!("{:>8}", "–"),
                })
                .collect::<String>();
            let _ = writeln!(
                s,
                "  {axis:<width$}  {:>7.3}  {:>8.3}  {bins}",
                spearman(&x, &std),
                spearman(&x, &max)
            );
        }
    }
    s.push('\n');
}

/// The mean of `y` in each of [`BINS`] equal bins of `x`'s range (the last bin closed); `None`
/// for an empty bin.
pub fn binned_means(x: &[f64], y: &[f64]) -> [Option<f64>; BINS] {
    let (lo, hi) = x
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let mut sums = [(0.0, 0usize); BINS];
    for (&xi, &yi) in x.iter().zip(y) {
        if !xi.is_finite() {
            continue;
        }
        let t = if hi > lo { (xi - lo) / (hi - lo) } else { 0.0 };
        let b = ((t * BINS as f64) as usize).min(BINS - 1);
        sums[b].0 += yi;
        sums[b].1 += 1;
    }
    sums.map(|(sum, n)| (n > 0).then(|| sum / n as f64))
}

/// Spearman's rank correlation of `x` and `y` (ties share their mean rank): Pearson's
/// correlation of the ranks; NaN where either does not vary.
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let (rx, ry) = (ranks(x), ranks(y));
    let n = rx.len() as f64;
    let mean = (n + 1.0) / 2.0;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mean) * (b - mean);
        sxx += (a - mean) * (a - mean);
        syy += (b - mean) * (b - mean);
    }
    sxy / (sxx * syy).sqrt()
}

/// The ranks 1 … n of `v`, ties at their mean rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut ranks = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = rank;
        }
        i = j + 1;
    }
    ranks
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_is_one_for_any_increasing_relation_and_takes_ties_at_their_mean_rank() {
        let x = [0.3, 1.0, 2.5, 7.0, 11.0];
        let cubed: Vec<f64> = x.iter().map(|v| v * v * v).collect();
        assert_eq!(spearman(&x, &cubed), 1.0);
        let falling: Vec<f64> = x.iter().map(|v| -v.exp()).collect();
        assert_eq!(spearman(&x, &falling), -1.0);
        assert_eq!(ranks(&[2.0, 1.0, 2.0, 5.0]), vec![2.5, 1.0, 2.5, 4.0]);
        // x = 1…4, y = 1, 3, 2, 4: ranks differ by 0, 1, 1, 0, so ρ = 1 − 6·2/(4·15) = 0.8.
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]) - 0.8).abs() < 1e-15);
        assert!(spearman(&x, &[1.0; 5]).is_nan());
    }

    #[test]
    fn bins_split_the_range_evenly_with_the_top_value_in_the_last() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0, 10.0];
        let y = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        // Bins of width 2: [0, 2) holds 0 and 1, [2, 4) 2 and 3, [4, 6) 4, [8, 10] 10.
        assert_eq!(
            binned_means(&x, &y),
            [Some(1.5), Some(3.5), Some(5.0), None, Some(6.0)]
        );
    }
}
