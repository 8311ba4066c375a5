//! Sensitivity indices from a sweep's results over a sensitivity design
//! ([`crate::sweep::plan::Saltelli`], [`crate::sweep::plan::Morris`]): which factors drive an
//! output, and how much of its variance each explains.
//!
//! - **Sobol indices** from Saltelli's design: the first-order index S1_i (the share of the
//!   output's variance that factor i explains alone) by Saltelli et al. 2010,
//!   V_i = (1/N) Σ_j (f(B)_j − m) (f(A_B^(i))_j − f(A)_j), m the mean over A and B; the total
//!   index ST_i (its share with all its interactions) by Jansen 1999, E_i = (1/2N) Σ_j (f(A)_j − f(A_B^(i))_j)²; both over the
//!   variance of f over A and B together. S1 ≤ ST for every factor up to sampling error;
//!   Σ S1 = 1 for an additive model.
//! - **Morris's elementary effects**: EE_i = ±(f(x + Δe_i) − f(x))/Δ along each trajectory, in
//!   units of the output per factor range (Δ as a share of the range); μ* = mean |EE_i| ranks
//!   the factors, σ (sample standard deviation) is large where a factor acts non-linearly or
//!   through interactions, μ the signed mean.
//!
//! Confidence intervals are the half-widths of 95 % normal intervals, 1.96 times the standard
//! deviation of the index over bootstrap resamples of the base samples (or trajectories), as
//! SALib gives them (a resample without variance, possible for a near-constant output at small
//! N, is left out). The resamples are drawn from a seeded [`SplitMix64`] stream, so a result is
//! the same on every run.

use crate::output::parquet::ResultTable;
use crate::output::plot::{BarPanel, Bars};
use crate::output::summary::SUMMARY_COLUMNS;
use crate::sweep::plan::{Model, Morris, Saltelli, SaltelliMatrix, SplitMix64, SweepPlan};
use crate::sweep::SweepError;
use serde::Serialize;
use std::fmt::Write;

/// Bootstrap resamples behind each confidence interval.
pub const RESAMPLES: usize = 1000;

/// The normal quantile of a 95 % two-sided interval.
const Z95: f64 = 1.959_963_984_540_054;

/// The Sobol indices of one factor for one output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SobolIndex {
    /// First-order index.
    #[serde(rename = "S1")]
    pub s1: f64,
    /// Half-width of S1's 95 % bootstrap interval.
    #[serde(rename = "S1_conf")]
    pub s1_conf: f64,
    /// Total index.
    #[serde(rename = "ST")]
    pub st: f64,
    /// Half-width of ST's 95 % bootstrap interval.
    #[serde(rename = "ST_conf")]
    pub st_conf: f64,
}

/// Morris's statistics of one factor's elementary effects for one output, in the output's unit
/// per the factor's whole range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MorrisIndex {
    /// μ*, the mean absolute effect: the ranking.
    pub mu_star: f64,
    /// Half-width of μ*'s 95 % bootstrap interval.
    pub mu_star_conf: f64,
    /// μ, the mean effect (effects of both signs cancel in it).
    pub mu: f64,
    /// σ, the sample standard deviation of the effects (0 for a factor that acts linearly and
    /// alone).
    pub sigma: f64,
}

/// The Sobol indices of every factor of `design` for the output `y`, indexed by instance id
/// (`y.len()` = `design.len()`). A constant output has no variance to share: its indices are
/// NaN.
pub fn sobol_indices(design: &Saltelli, y: &[f64], seed: u64) -> Vec<SobolIndex> {
    assert_eq!(
        y.len() as u64,
        design.len(),
        "one output per run of the design"
    );
    let n = design.samples();
    let column =
        |m: SaltelliMatrix| -> Vec<f64> { (0..n).map(|j| y[design.id(m, j) as usize]).collect() };
    let a = column(SaltelliMatrix::A);
    let b = column(SaltelliMatrix::B);
    let all: Vec<usize> = (0..n as usize).collect();
    let mut rows = Vec::with_capacity(n as usize);
    (0..design.factors())
        .map(|i| {
            let ab = column(SaltelliMatrix::AB(i));
            let (s1, st) = sobol_pair(&a, &b, &ab, &all);
            let boot: Vec<(f64, f64)> = (0..RESAMPLES)
                .map(|k| {
                    resample(seed, n, k, &mut rows);
                    sobol_pair(&a, &b, &ab, &rows)
                })
                .collect();
            SobolIndex {
                s1,
                s1_conf: Z95 * std_dev(boot.iter().map(|p| p.0).filter(|v| v.is_finite())),
                st,
                st_conf: Z95 * std_dev(boot.iter().map(|p| p.1).filter(|v| v.is_finite())),
            }
        })
        .collect()
}

/// S1 (Saltelli 2010) and ST (Jansen) of one factor over the base samples `rows`.
///
/// f_B enters S1 less the mean m over A and B: Σ f_B (f_ABi − f_A) and Σ (f_B − m)(f_ABi − f_A)
/// have the same expectation (f_ABi and f_A share their distribution), but the second does not
/// carry the output's mean into the estimator's variance: a force of 130 ± 5 N otherwise costs
/// its S1 a 26 times wider interval. (SALib standardises the output for the same reason.)
fn sobol_pair(a: &[f64], b: &[f64], ab: &[f64], rows: &[usize]) -> (f64, f64) {
    let n = rows.len() as f64;
    let both = rows.iter().flat_map(|&j| [a[j], b[j]]);
    let mean = both.clone().sum::<f64>() / (2.0 * n);
    let variance = both.map(|v| (v - mean) * (v - mean)).sum::<f64>() / (2.0 * n);
    let first: f64 = rows
        .iter()
        .map(|&j| (b[j] - mean) * (ab[j] - a[j]))
        .sum::<f64>()
        / n;
    let total: f64 = rows
        .iter()
        .map(|&j| (a[j] - ab[j]) * (a[j] - ab[j]))
        .sum::<f64>()
        / (2.0 * n);
    (first / variance, total / variance)
}

/// The elementary effects of every factor of `design` for the output `y`, indexed by instance
/// id (`y.len()` = `design.len()`): `effects[i][t]` is factor i's effect on trajectory t.
pub fn elementary_effects(design: &Morris, y: &[f64]) -> Vec<Vec<f64>> {
    assert_eq!(
        y.len() as u64,
        design.len(),
        "one output per run of the design"
    );
    let mut effects = vec![Vec::with_capacity(design.trajectories() as usize); design.factors()];
    for t in 0..design.trajectories() {
        let path = design.trajectory(t);
        for (k, &f) in path.order.iter().enumerate() {
            let step = y[design.id(t, k + 1) as usize] - y[design.id(t, k) as usize];
            let sign = if path.moves_up(f) { 1.0 } else { -1.0 };
            effects[f].push(sign * step / Morris::DELTA);
        }
    }
    effects
}

/// Morris's statistics of every factor of `design` for the output `y` (indexed by instance id).
pub fn morris_indices(design: &Morris, y: &[f64], seed: u64) -> Vec<MorrisIndex> {
    let r = design.trajectories();
    let mut rows = Vec::with_capacity(r as usize);
    elementary_effects(design, y)
        .into_iter()
        .map(|ee| {
            let mean_abs = |rows: &mut dyn Iterator<Item = f64>| {
                let (sum, count) = rows.fold((0.0, 0usize), |(s, c), e| (s + e.abs(), c + 1));
                sum / count as f64
            };
            let boot: Vec<f64> = (0..RESAMPLES)
                .map(|k| {
                    resample(seed, r, k, &mut rows);
                    mean_abs(&mut rows.iter().map(|&t| ee[t]))
                })
                .collect();
            MorrisIndex {
                mu_star: mean_abs(&mut ee.iter().copied()),
                mu_star_conf: Z95 * std_dev(boot.iter().copied()),
                mu: ee.iter().sum::<f64>() / ee.len() as f64,
                sigma: std_dev(ee.iter().copied()),
            }
        })
        .collect()
}

/// Bootstrap resample `k` of `n` rows (drawn with replacement) into `rows`: the k-th block of
/// n draws of the stream seeded with `seed`, made when it is needed rather than all 1000 held
/// (8 kB per base sample).
fn resample(seed: u64, n: u64, k: usize, rows: &mut Vec<usize>) {
    let mut rng = SplitMix64::at(seed, k as u64 * n);
    rows.clear();
    rows.extend((0..n).map(|_| rng.below(n) as usize));
}

/// The sample standard deviation (n − 1 in the denominator); 0 for fewer than two values.
fn std_dev(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = values.clone().count();
    if n < 2 {
        return 0.0;
    }
    let mean = values.clone().sum::<f64>() / n as f64;
    let ss: f64 = values.map(|v| (v - mean) * (v - mean)).sum();
    (ss / (n - 1) as f64).sqrt()
}

/// The method of a sensitivity analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Sobol indices (S1, ST) from Saltelli's design: N·(D + 2) runs.
    Sobol,
    /// Morris's elementary effects (μ*, μ, σ): R·(D + 1) runs, for screening many factors.
    Morris,
}

impl Method {
    /// `sobol` or `morris`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Sobol => "sobol",
            Method::Morris => "morris",
        }
    }

    /// The sweep combination that plans this method's design.
    pub fn combine(self) -> crate::sweep::spec::Combine {
        match self {
            Method::Sobol => crate::sweep::spec::Combine::Saltelli,
            Method::Morris => crate::sweep::spec::Combine::Morris,
        }
    }
}

/// The seed of the bootstrap resamples (fixed: the same results give the same intervals).
pub const BOOTSTRAP_SEED: u64 = 0x5EED_B007;

/// One output's indices, factor by factor in axis order.
#[derive(Debug, Clone, PartialEq)]
pub enum Indices {
    Sobol(Vec<SobolIndex>),
    Morris(Vec<MorrisIndex>),
}

/// The indices of one output, or why there are none.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputIndices {
    /// The result column.
    pub output: String,
    /// Its unit (`-` for none).
    pub unit: &'static str,
    /// The output's mean and variance over the runs (Sobol: over A and B).
    pub mean: f64,
    pub variance: f64,
    /// `None` where some run's value is not a number (a diverged run) or the output does not
    /// vary: [`OutputIndices::note`] says which.
    pub indices: Option<Indices>,
    pub note: Option<String>,
}

/// A sensitivity analysis of one model's results over a design's factors.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    pub method: Method,
    pub model: Model,
    /// The factors: the plan's range axes, in order.
    pub factors: Vec<String>,
    /// Base samples (Sobol) or trajectories (Morris).
    pub samples: u64,
    /// Runs of the design.
    pub runs: u64,
    pub outputs: Vec<OutputIndices>,
}

/// The analysis of `table`, the results of `plan` (a `saltelli` or `morris` plan of one model),
/// for each result column of `outputs` (numbers: [`crate::output::summary::RunSummary::number`]).
/// The leading collector's row of each instance is the run's output. A table that lacks an
/// instance of the plan, or holds another plan's rows, is an error naming `source`.
pub fn analyse(
    plan: &SweepPlan,
    table: &ResultTable,
    outputs: &[String],
    source: &std::path::Path,
) -> Result<Analysis, SweepError> {
    let model = plan.models[0];
    let incomplete = |why: String| SweepError::Parse {
        file: source.to_path_buf(),
        line: None,
        message: why,
    };

    let (method, samples, runs) = match (plan.saltelli(), plan.morris()) {
        (Some(d), _) => (Method::Sobol, d.samples(), d.len()),
        (_, Some(d)) => (Method::Morris, d.trajectories(), d.len()),
        _ => unreachable!("a sensitivity plan has a saltelli or morris design"),
    };
    if table.meta(crate::output::parquet::meta::PLAN_HASH) != plan.hash() {
        return Err(incomplete(format!(
            "holds the results of plan {:?}, not of this analysis' plan {}",
            table.meta(crate::output::parquet::meta::PLAN_HASH),
            plan.hash8()
        )));
    }
    let mut by_id: Vec<Option<&crate::output::summary::RunSummary>> = vec![None; runs as usize];
    for row in &table.rows {
        if row.summary.collector != 0 || row.summary.model != model.name() {
            continue;
        }
        match by_id.get_mut(row.instance_id as usize) {
            Some(slot @ None) => *slot = Some(&row.summary),
            Some(Some(_)) => return Err(incomplete(format!("instance {} twice", row.instance_id))),
            None => {
                return Err(incomplete(format!(
                    "instance {} of {runs}",
                    row.instance_id
                )))
            }
        }
    }
    let missing = by_id.iter().filter(|r| r.is_none()).count();
    if missing > 0 {
        return Err(incomplete(format!(
            "lacks {missing} of the design's {runs} runs of the {} model",
            model.name()
        )));
    }
    let summaries: Vec<_> = by_id.into_iter().map(|r| r.expect("checked")).collect();
    let outputs = outputs
        .iter()
        .map(|name| {
            // A diverged run's statistics are not the model's: they count as no value.
            let y: Vec<f64> = summaries
                .iter()
                .map(|s| match s.status.as_str() {
                    "ok" => s.number(name).expect("outputs are numeric columns"),
                    _ => f64::NAN,
                })
                .collect();
            let unit = SUMMARY_COLUMNS
                .iter()
                .find(|c| c.name == name)
                .map_or("-", |c| c.unit);
            output_indices(plan, name, unit, &y)
        })
        .collect();
    Ok(Analysis {
        method,
        model,
        factors: plan.axes.clone(),
        samples,
        runs,
        outputs,
    })
}

fn output_indices(plan: &SweepPlan, name: &str, unit: &'static str, y: &[f64]) -> OutputIndices {
    let used: Vec<f64> = match plan.saltelli() {
        Some(d) => (0..2 * d.samples()).map(|id| y[id as usize]).collect(),
        None => y.to_vec(),
    };
    let n = used.len() as f64;
    let mean = used.iter().sum::<f64>() / n;
    let variance = used.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    let bad = y.iter().filter(|v| !v.is_finite()).count();
    let mut out = OutputIndices {
        output: name.to_string(),
        unit,
        mean,
        variance,
        indices: None,
        note: None,
    };
    if bad > 0 {
        out.note = Some(format!(
            "{bad} of {} runs have no value (diverged, or a null of this column): no indices",
            y.len()
        ));
    } else if plan.saltelli().is_some() && variance == 0.0 {
        out.note = Some("the same value in every run: no variance to share".into());
    } else {
        out.indices = Some(match (plan.saltelli(), plan.morris()) {
            (Some(d), _) => Indices::Sobol(sobol_indices(d, y, BOOTSTRAP_SEED)),
            (_, Some(d)) => Indices::Morris(morris_indices(d, y, BOOTSTRAP_SEED)),
            _ => unreachable!("a sensitivity plan"),
        });
    }
    out
}

impl Analysis {
    /// The report as text: a heading, then per output its factors ranked (by ST, or μ*), each
    /// index with its interval's half-width.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let width = self
            .factors
            .iter()
            .map(|f| f.len())
            .max()
            .unwrap_or(6)
            .max(6);
        match self.method {
            Method::Sobol => writeln!(
                s,
                "Sobol indices of the {} model over {} (S1 by Saltelli 2010, ST by Jansen): {} \
                 base samples, {} runs; ± the half-width of the 95 % bootstrap interval",
                self.model.name(),
                crate::output::count_of(self.factors.len() as u64, "factor"),
                self.samples,
                self.runs
            ),
            Method::Morris => writeln!(
                s,
                "Morris elementary effects of the {} model over {}: {}, {} runs; effects in the \
                 output's unit per factor range; μ* ± the half-width of the 95 % bootstrap interval",
                self.model.name(),
                crate::output::count_of(self.factors.len() as u64, "factor"),
                match self.samples {
                    1 => "1 trajectory".to_string(),
                    n => format!("{n} trajectories"),
                },
                self.runs
            ),
        }
        .expect("writing to a String");
        for o in &self.outputs {
            let unit = if o.unit == "-" {
                String::new()
            } else {
                format!(", {}", o.unit)
            };
            let _ = writeln!(
                s,
                "\n{}{unit}: mean {:.6}, standard deviation {:.6}",
                o.output,
                o.mean,
                o.variance.sqrt()
            );
            let Some(indices) = &o.indices else {
                let _ = writeln!(s, "  {}", o.note.as_deref().unwrap_or("no indices"));
                continue;
            };
            match indices {
                Indices::Sobol(ix) => {
                    let _ = writeln!(s, "  {:<width$}  {:>17}  {:>17}", "factor", "S1", "ST");
                    for i in ranked(ix.iter().map(|x| x.st)) {
                        let x = ix[i];
                        let _ = writeln!(
                            s,
                            "  {:<width$}  {:>7.4} ± {:<7.4}  {:>7.4} ± {:<7.4}",
                            self.factors[i], x.s1, x.s1_conf, x.st, x.st_conf
                        );
                    }
                    let sum: f64 = ix.iter().map(|x| x.s1).sum();
                    let _ = writeln!(
                        s,
                        "  ΣS1 = {sum:.4} (1 for an additive model; the rest is interactions)"
                    );
                }
                Indices::Morris(ix) => {
                    let _ = writeln!(
                        s,
                        "  {:<width$}  {:>21}  {:>11}  {:>11}",
                        "factor", "μ*", "μ", "σ"
                    );
                    for i in ranked(ix.iter().map(|x| x.mu_star)) {
                        let x = ix[i];
                        let _ = writeln!(
                            s,
                            "  {:<width$}  {:>9.4e} ± {:<9.2e}  {:>11.4e}  {:>11.4e}",
                            self.factors[i], x.mu_star, x.mu_star_conf, x.mu, x.sigma
                        );
                    }
                }
            }
        }
        // The last column's padding is not kept.
        s.lines().map(|l| format!("{}\n", l.trim_end())).collect()
    }

    /// `{output: {factor: {"S1", "S1_conf", "ST", "ST_conf"} (or "mu_star", "mu_star_conf",
    /// "mu", "sigma")}}`; an output without indices maps to null.
    pub fn to_json(&self) -> serde_json::Value {
        let mut outputs = serde_json::Map::new();
        for o in &self.outputs {
            let value = match &o.indices {
                None => serde_json::Value::Null,
                Some(indices) => {
                    let mut factors = serde_json::Map::new();
                    for (i, f) in self.factors.iter().enumerate() {
                        let v = match indices {
                            Indices::Sobol(ix) => serde_json::to_value(ix[i]),
                            Indices::Morris(ix) => serde_json::to_value(ix[i]),
                        };
                        factors.insert(f.clone(), v.expect("indices serialise"));
                    }
                    factors.into()
                }
            };
            outputs.insert(o.output.clone(), value);
        }
        outputs.into()
    }

    /// The bar chart's panels: per output with indices, S1 and ST (or μ* and σ) per factor.
    pub fn panels(&self) -> Vec<BarPanel> {
        self.outputs
            .iter()
            .filter_map(|o| {
                let (series, value_desc) = match o.indices.as_ref()? {
                    Indices::Sobol(ix) => (
                        vec![
                            Bars {
                                label: "S1, first order".into(),
                                values: ix.iter().map(|x| (x.s1, x.s1_conf)).collect(),
                            },
                            Bars {
                                label: "ST, total".into(),
                                values: ix.iter().map(|x| (x.st, x.st_conf)).collect(),
                            },
                        ],
                        "Sobol index (share of the variance)".to_string(),
                    ),
                    Indices::Morris(ix) => (
                        vec![
                            Bars {
                                label: "μ*".into(),
                                values: ix.iter().map(|x| (x.mu_star, x.mu_star_conf)).collect(),
                            },
                            Bars {
                                label: "σ".into(),
                                values: ix.iter().map(|x| (x.sigma, 0.0)).collect(),
                            },
                        ],
                        match o.unit {
                            "-" => "elementary effect per factor range".to_string(),
                            u => format!("elementary effect per factor range, {u}"),
                        },
                    ),
                };
                Some(BarPanel {
                    title: format!("{} of the {} model", o.output, self.model.name()),
                    value_desc,
                    factors: self.factors.clone(),
                    series,
                })
            })
            .collect()
    }
}

/// The indices of `keys` ordered by key, largest first (NaN last).
fn ranked(keys: impl Iterator<Item = f64>) -> Vec<usize> {
    let keys: Vec<f64> = keys.collect();
    let mut order: Vec<usize> = (0..keys.len()).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (keys[a], keys[b]);
        y.partial_cmp(&x)
            .unwrap_or_else(|| x.is_nan().cmp(&y.is_nan()))
    });
    order
}
