//! `fit`: the free parameters that make the model reproduce measured statistics (a line test),
//! found by a seeded global stage and CMA-ES ([`search`]) whose every batch is one engine call.
//!
//! A fit file names the base parameters, the free keys with their boxes, and the targets:
//!
//! ```toml
//! base = "metro-case.toml"        # a parameter file (relative to this file) or "builtin"
//! models = ["linear"]             # default ["linear"]
//! budget = 300                    # at most this many parameter sets evaluated
//! seed = 1                        # default 0
//! [set]                           # overrides, as in sweep files
//! "catenary.modes" = 40
//! [[free]]
//! key = "catenary.k_support"
//! min = 2.0e4
//! max = 2.0e5
//! scale = "log"                   # or "linear" (default)
//! [[target]]
//! speed_kmh = 120.0
//! statistic = "std_n"             # any result column that holds a number
//! value = 12.85
//! weight = 1.0                    # optional: the residual is weight·(model − value)/value
//! # collector = 0                 # where a train runs several collectors
//! # model = "nonlinear"           # where `models` names several
//! ```
//!
//! The objective is the sum of the squared weighted relative residuals. A parameter set that
//! does not build (a relation between keys broken) scores +∞ and is recorded as such. At the
//! best point the residuals' Jacobian in the box's coordinates (central differences, one
//! more batch) gives each free value's standard deviation per 1 % of uncertainty in every
//! target, 10⁻⁴ (JᵀJ)⁻¹ (JᵀW²J) (JᵀJ)⁻¹ (W the weights; σ = 0.01·√diag((JᵀJ)⁻¹) when every
//! weight is 1) mapped to the key's unit; where JᵀJ is singular or nearly
//! so (fewer targets than free keys, or targets blind to a key), the fit is not identifiable
//! and says which key is least determined.

pub mod journal;
mod report;
pub mod search;
mod uncertainty;

use crate::engine::{cpu, Engine, Precision, RunResult};
use crate::model::BuiltModel;
use crate::output::summary::RunSummary;
use crate::params::ParamsBuilder;
use crate::sweep::plan::Model;
use crate::sweep::SweepError;
use search::{Evaluation, Stage};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use uncertainty::uncertainty;

/// The most evaluations a fit may ask for.
pub const MAX_BUDGET: u64 = 1_000_000;

/// The fit file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FitSpec {
    base: Option<String>,
    models: Option<Vec<String>>,
    budget: u64,
    seed: Option<u64>,
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
    #[serde(default)]
    free: Vec<FreeSpec>,
    #[serde(default)]
    target: Vec<TargetSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FreeSpec {
    key: String,
    min: f64,
    max: f64,
    #[serde(default)]
    scale: Scale,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetSpec {
    speed_kmh: f64,
    statistic: String,
    value: f64,
    weight: Option<f64>,
    collector: Option<usize>,
    model: Option<String>,
}

/// How a free key's box maps to [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    #[default]
    Linear,
    /// Uniform in the logarithm (a box over decades).
    Log,
}

/// One free key and its box.
#[derive(Debug, Clone, PartialEq)]
pub struct Free {
    pub key: String,
    pub min: f64,
    pub max: f64,
    pub scale: Scale,
}

impl Free {
    /// The key's value at `u` in [0, 1].
    pub fn value(&self, u: f64) -> f64 {
        match self.scale {
            Scale::Linear => self.min + (self.max - self.min) * u,
            Scale::Log => (self.min.ln() + (self.max / self.min).ln() * u).exp(),
        }
    }

    /// d value / d u at `u`.
    fn slope(&self, u: f64) -> f64 {
        match self.scale {
            Scale::Linear => self.max - self.min,
            Scale::Log => self.value(u) * (self.max / self.min).ln(),
        }
    }
}

/// One measured statistic to reproduce.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    pub speed_kmh: f64,
    pub statistic: String,
    pub value: f64,
    pub weight: f64,
    pub collector: usize,
    pub model: Model,
}

impl Target {
    /// The target's column name in the evaluations file: `std_n@120` (`…#1` for collector 1,
    /// `…/nonlinear` for the nonlinear model).
    pub fn label(&self) -> String {
        let mut s = format!("{}@{}", self.statistic, self.speed_kmh);
        if self.collector > 0 {
            s.push_str(&format!("#{}", self.collector));
        }
        if self.model != Model::Linear {
            s.push_str(&format!("/{}", self.model.name()));
        }
        s
    }
}

/// A validated fit: the base, the free keys, the targets and the search's settings.
#[derive(Debug, Clone)]
pub struct FitProblem {
    pub source: PathBuf,
    /// The base parameter file (`None`: the built-in collector), as the best file names it.
    pub base_file: Option<PathBuf>,
    /// The `[set]` overrides, dotted keys.
    pub set: Vec<(String, toml::Value)>,
    base: ParamsBuilder,
    pub free: Vec<Free>,
    pub targets: Vec<Target>,
    pub budget: usize,
    pub seed: u64,
    /// The rails the evaluations are built on, shared by key.
    rails: std::sync::Arc<crate::model::RailBank>,
    /// The fit file's text.
    text: String,
    /// Wall time spent in engine calls by [`FitProblem::residuals`] so far, ns.
    engine_ns: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl FitProblem {
    /// Reads and checks a fit file: every key, box and target, before anything runs.
    pub fn from_file(path: &Path) -> Result<FitProblem, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|source| SweepError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let invalid = |key: &str, value: String, reason: String| SweepError::Invalid {
            file: path.to_path_buf(),
            line: None,
            key: key.to_string(),
            value,
            reason,
        };
        let spec: FitSpec = toml::from_str(&text).map_err(|e| SweepError::Parse {
            file: path.to_path_buf(),
            line: e.span().map(|s| text[..s.start].lines().count().max(1)),
            message: format!("not a fit file: {}", e.message()),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let base_file = match spec.base.as_deref() {
            None | Some("builtin") => None,
            Some(p) => Some(dir.join(p)),
        };
        let mut base = match &base_file {
            None => ParamsBuilder::defaults(),
            Some(p) => ParamsBuilder::from_file(p)?,
        };
        let origin = format!("{} [set]", path.display());
        let mut lines = Vec::new();
        for (k, v) in &spec.set {
            crate::sweep::spec::flatten_set(k, v, None, &mut lines);
        }
        let mut set: Vec<(String, toml::Value)> =
            lines.into_iter().map(|(k, v, _)| (k, v)).collect();
        for (key, value) in &mut set {
            *value = crate::params::relative_to(dir, key, value.clone());
            base.set(key, value.clone(), &origin)?;
        }
        let models: Vec<Model> = match &spec.models {
            None => vec![Model::Linear],
            Some(names) => names
                .iter()
                .map(|n| {
                    Model::parse(n).ok_or_else(|| {
                        invalid(
                            "models",
                            format!("{n:?}"),
                            "use \"linear\" or \"nonlinear\"".into(),
                        )
                    })
                })
                .collect::<Result<_, _>>()?,
        };
        if spec.free.is_empty() {
            return Err(invalid(
                "free",
                "(none)".into(),
                "a fit needs at least one [[free]] key".into(),
            ));
        }
        let mut free = Vec::new();
        for f in &spec.free {
            let key = format!("free {}", f.key);
            if !(f.min.is_finite() && f.max.is_finite() && f.min < f.max) {
                return Err(invalid(
                    &key,
                    format!("min = {}, max = {}", f.min, f.max),
                    "needs finite min < max".into(),
                ));
            }
            if f.scale == Scale::Log && f.min <= 0.0 {
                return Err(invalid(
                    &key,
                    format!("min = {}", f.min),
                    "scale = \"log\" needs min > 0".into(),
                ));
            }
            if free.iter().any(|g: &Free| g.key == f.key) {
                return Err(invalid(&key, String::new(), "is free twice".into()));
            }
            // The key exists and takes a number (the builder names it otherwise).
            base.clone().set(
                &f.key,
                toml::Value::Float(f.min),
                &format!("{} [[free]]", path.display()),
            )?;
            free.push(Free {
                key: f.key.clone(),
                min: f.min,
                max: f.max,
                scale: f.scale,
            });
        }
        if spec.target.is_empty() {
            return Err(invalid(
                "target",
                "(none)".into(),
                "a fit needs at least one [[target]]".into(),
            ));
        }
        let numeric = RunSummary::numeric_columns();
        let mut targets = Vec::new();
        for (i, t) in spec.target.iter().enumerate() {
            let key = format!("target {}", i + 1);
            if !numeric.contains(&t.statistic.as_str()) {
                return Err(invalid(
                    &format!("{key} statistic"),
                    format!("{:?}", t.statistic),
                    format!(
                        "not a result column that holds a number; use one of {}",
                        numeric.join(", ")
                    ),
                ));
            }
            if !(t.value.is_finite() && t.value != 0.0) {
                return Err(invalid(
                    &format!("{key} value"),
                    t.value.to_string(),
                    "the residual is relative: give a finite value ≠ 0".into(),
                ));
            }
            if !(t.speed_kmh.is_finite() && t.speed_kmh > 0.0) {
                return Err(invalid(
                    &format!("{key} speed_kmh"),
                    t.speed_kmh.to_string(),
                    "must be > 0".into(),
                ));
            }
            let weight = t.weight.unwrap_or(1.0);
            if !(weight.is_finite() && weight > 0.0) {
                return Err(invalid(
                    &format!("{key} weight"),
                    weight.to_string(),
                    "must be > 0".into(),
                ));
            }
            let model = match &t.model {
                None => models[0],
                Some(n) => match Model::parse(n) {
                    Some(m) if models.contains(&m) => m,
                    _ => {
                        return Err(invalid(
                            &format!("{key} model"),
                            format!("{n:?}"),
                            "must be one of the fit's `models`".into(),
                        ))
                    }
                },
            };
            targets.push(Target {
                speed_kmh: t.speed_kmh,
                statistic: t.statistic.clone(),
                value: t.value,
                weight,
                collector: t.collector.unwrap_or(0),
                model,
            });
        }
        let d = free.len() as u64;
        let least = 10 * (d + 1);
        if spec.budget > MAX_BUDGET {
            return Err(invalid(
                "budget",
                spec.budget.to_string(),
                format!("must be at most {MAX_BUDGET}"),
            ));
        }
        if spec.budget < least {
            return Err(invalid(
                "budget",
                spec.budget.to_string(),
                format!("{d} free keys need a budget of at least {least} evaluations"),
            ));
        }
        let problem = FitProblem {
            source: path.to_path_buf(),
            base_file,
            set,
            base,
            free,
            targets,
            budget: spec.budget as usize,
            seed: spec.seed.unwrap_or(0),
            rails: Default::default(),
            text: text.clone(),
            engine_ns: Default::default(),
        };
        // The box's centre must build at every target's speed, or nothing would.
        let centre = vec![0.5; problem.free.len()];
        for t in &problem.targets {
            let p = problem.model(&centre, t.speed_kmh)?;
            if t.collector >= p.train.collectors() {
                return Err(invalid(
                    "target collector",
                    t.collector.to_string(),
                    format!("the base runs {} collector(s)", p.train.collectors()),
                ));
            }
        }
        Ok(problem)
    }

    /// The hash a fit's [`journal`] is kept under: SHA-256 (hex) over the fit file's text, the
    /// base parameters it builds on (with its `[set]`; a height profile by its contents), the
    /// engine, its adapter and the precision that evaluate it, and the build (version and git
    /// revision): a journal is replayed only into the very fit, and arithmetic, that wrote it.
    pub fn hash(&self, engine: &Engine, precision: Precision) -> String {
        use sha2::{Digest, Sha256};
        let base = self
            .base
            .assemble()
            .map(|p| crate::sweep::plan::canonical_params(&p))
            .unwrap_or_else(|e| format!("unassembled: {e}"));
        let text = format!(
            "pantosweep fit v1\nengine={}\nadapter={}\nprecision={}\nversion={}\ngit={}\n\
             base={base}\nfile=\n{}",
            engine.name(),
            engine.adapter().unwrap_or_default(),
            precision.name(),
            env!("CARGO_PKG_VERSION"),
            crate::sweep::run::git_revision(),
            self.text
        );
        format!("{:x}", Sha256::digest(text.as_bytes()))
    }

    /// The model at box point `u` and `speed_kmh`, built and checked.
    pub fn model(&self, u: &[f64], speed_kmh: f64) -> Result<BuiltModel, SweepError> {
        let mut b = self.base.clone();
        for (f, &x) in self.free.iter().zip(u) {
            b.set(&f.key, toml::Value::Float(f.value(x)), "fit")?;
        }
        b.set(
            "simulation.speed_kmh",
            toml::Value::Float(speed_kmh),
            "fit target",
        )?;
        Ok(crate::model::validated_in(&b, &self.rails)?)
    }

    /// Each point's weighted relative residuals (one per target; NaN where a run failed or a
    /// point does not build), all points' runs in one engine call per model.
    pub fn residuals(
        &self,
        points: &[Vec<f64>],
        engine: &Engine,
        precision: Precision,
    ) -> Result<Vec<Vec<f64>>, crate::error::SimError> {
        let cases: Vec<(Model, f64)> = {
            let mut c: Vec<(Model, f64)> = self
                .targets
                .iter()
                .map(|t| (t.model, t.speed_kmh))
                .collect();
            c.sort_by(|a, b| {
                (a.0, a.1)
                    .partial_cmp(&(b.0, b.1))
                    .expect("speeds are finite")
            });
            c.dedup();
            c
        };
        // runs[model] = (point, case) → params; results back in the same order.
        let mut results: BTreeMap<(usize, usize), RunResult> = BTreeMap::new();
        for model in [Model::Linear, Model::Nonlinear] {
            // Every (point, case) of this model built in parallel (a dynamic rail's reduction is
            // most of a build), in order; those that do not build are left out.
            let jobs: Vec<(usize, usize)> = (0..points.len())
                .flat_map(|pi| (0..cases.len()).map(move |ci| (pi, ci)))
                .filter(|&(_, ci)| cases[ci].0 == model)
                .collect();
            use rayon::prelude::*;
            let built: Vec<Option<BuiltModel>> = jobs
                .par_iter()
                .map(|&(pi, ci)| {
                    let p = self.model(&points[pi], cases[ci].1).ok()?;
                    let runs_nonlinear = model != Model::Nonlinear
                        || crate::model::build::check_nonlinear(&p).is_ok();
                    runs_nonlinear.then_some(p)
                })
                .collect();
            let (keys, runs): (Vec<(usize, usize)>, Vec<BuiltModel>) = jobs
                .into_iter()
                .zip(built)
                .filter_map(|(key, p)| Some((key, p?)))
                .unzip();
            if runs.is_empty() {
                continue;
            }
            let started = std::time::Instant::now();
            let out = match model {
                Model::Linear => engine.run_linear(&runs, precision, &|_| {})?,
                Model::Nonlinear => cpu::run_nonlinear(&runs, &|_| {}),
            };
            let ns = started.elapsed().as_nanos() as u64;
            self.engine_ns
                .fetch_add(ns, std::sync::atomic::Ordering::Relaxed);
            results.extend(keys.into_iter().zip(out));
        }
        Ok(points
            .iter()
            .enumerate()
            .map(|(pi, _)| {
                self.targets
                    .iter()
                    .map(|t| {
                        let ci = cases
                            .iter()
                            .position(|&c| c == (t.model, t.speed_kmh))
                            .expect("every target's case");
                        let Some(r) = results.get(&(pi, ci)) else {
                            return f64::NAN;
                        };
                        let rows = RunSummary::per_collector(t.model.name(), t.speed_kmh, r, &[]);
                        // A diverged run's statistics are not the model's: no value.
                        let y = rows
                            .get(t.collector)
                            .filter(|s| s.status == "ok")
                            .and_then(|s| s.number(&t.statistic))
                            .unwrap_or(f64::NAN);
                        t.weight * (y - t.value) / t.value
                    })
                    .collect()
            })
            .collect())
    }

    /// Wall time spent in engine calls by [`FitProblem::residuals`] so far (this problem and
    /// its clones), s: what a fit spends outside it is the search's and the building's.
    pub fn engine_seconds(&self) -> f64 {
        self.engine_ns.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9
    }

    /// The model's values of the targets from their residuals.
    pub fn model_values(&self, residuals: &[f64]) -> Vec<f64> {
        self.targets
            .iter()
            .zip(residuals)
            .map(|(t, r)| t.value * (1.0 + r / t.weight))
            .collect()
    }

    /// A parameter file that `simulate --params` runs at the fitted values: the base, the fit's
    /// `[set]` and the free keys, in sections.
    pub fn best_file(&self, best: &[f64], objective: f64) -> String {
        let mut root = toml::Table::new();
        let base = match &self.base_file {
            None => "builtin".to_string(),
            Some(p) => std::fs::canonicalize(p)
                .unwrap_or(p.clone())
                .display()
                .to_string(),
        };
        root.insert("base".into(), toml::Value::String(base));
        let values = self.set.iter().cloned().chain(
            self.free
                .iter()
                .zip(best)
                .map(|(f, &u)| (f.key.clone(), toml::Value::Float(f.value(u)))),
        );
        for (key, value) in values {
            let mut table = &mut root;
            let parts: Vec<&str> = key.split('.').collect();
            for part in &parts[..parts.len() - 1] {
                table = table
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                    .as_table_mut()
                    .expect("a section");
            }
            table.insert(parts[parts.len() - 1].to_string(), value);
        }
        format!(
            "# The parameters `pantosweep fit {}` found (objective {objective:.6e}).\n{}",
            self.source.display(),
            toml::to_string(&root).expect("parameters serialise")
        )
    }
}

/// One evaluation of the fit, with each target's model value.
#[derive(Debug, Clone)]
pub struct FitEvaluation {
    pub search: Evaluation,
    pub model_values: Vec<f64>,
}

/// The outcome of a fit.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    /// Every evaluation in order (the Jacobian's last, as stage `jacobian`).
    pub evaluations: Vec<FitEvaluation>,
    /// The best point in the box, its values and objective.
    pub best_point: Vec<f64>,
    pub best: Vec<f64>,
    pub objective: f64,
    /// Each target's model value at the best point.
    pub model_values: Vec<f64>,
    pub residuals: Vec<f64>,
    /// Each free value's standard deviation per 1 % of uncertainty in the targets; `None`
    /// where the fit is not identifiable.
    pub uncertainty: Option<Vec<f64>>,
    /// Why the fit is not identifiable, naming the least determined key.
    pub warning: Option<String>,
    /// Whether CMA-ES converged before the budget.
    pub converged: bool,
}

/// A journal's fault as the fit's error.
fn output_error(e: crate::output::OutputError) -> crate::error::SimError {
    use crate::output::OutputError as E;
    let (path, message) = match e {
        E::Io { path, source } => (path, format!("cannot read: {source}")),
        E::Results { path, reason } => (path, reason),
        E::Write { path, message } => (path, message),
    };
    crate::error::SimError::Output { path, message }
}

/// Runs the fit of `problem` on `engine`: the global stage (a third of the budget, at least
/// 4 points per free key), CMA-ES, then the Jacobian at the best point. `progress` is told the
/// evaluations so far and the best objective. With a `journal`, each search batch is answered
/// from it where an earlier run recorded it, and recorded there once evaluated
/// ([`journal`]: `fit --resume`).
pub fn fit(
    problem: &FitProblem,
    engine: &Engine,
    precision: Precision,
    mut journal: Option<&mut journal::Journal>,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<FitOutcome, crate::error::SimError> {
    let d = problem.free.len();
    let mut error = None;
    let mut values: Vec<Vec<f64>> = Vec::new();
    let mut best_so_far = f64::INFINITY;
    let mut objective = |points: &[Vec<f64>], _: Stage, _: u64| -> Vec<f64> {
        if error.is_some() {
            // The engine failed: spend the rest of the budget without it; the error is returned.
            values.extend(points.iter().map(|_| vec![f64::NAN; problem.targets.len()]));
            return vec![f64::NAN; points.len()];
        }
        let failed = |error: &mut Option<crate::error::SimError>, e| {
            error.get_or_insert(e);
            vec![vec![f64::NAN; problem.targets.len()]; points.len()]
        };
        let replayed = match journal.as_deref_mut().map(|j| j.replay(points)) {
            Some(Ok(r)) => r,
            Some(Err(e)) => Some(failed(&mut error, output_error(e))),
            None => None,
        };
        let residuals = match replayed {
            Some(r) => r,
            None => match problem.residuals(points, engine, precision) {
                Ok(r) => match journal.as_deref_mut().map(|j| j.record(points, &r)) {
                    Some(Err(e)) => failed(&mut error, output_error(e)),
                    _ => r,
                },
                Err(e) => failed(&mut error, e),
            },
        };
        let out: Vec<f64> = residuals
            .iter()
            .map(|r| r.iter().map(|x| x * x).sum())
            .collect();
        for (r, &o) in residuals.iter().zip(&out) {
            values.push(problem.model_values(r));
            if o < best_so_far {
                best_so_far = o;
            }
        }
        progress(values.len(), best_so_far);
        out
    };
    let global = (problem.budget / 3).max(4 * d).min(problem.budget);
    let searched = search::minimise(d, problem.budget, global, problem.seed, &mut objective);
    if let Some(e) = error {
        return Err(e);
    }
    let mut evaluations: Vec<FitEvaluation> = searched
        .evaluations
        .iter()
        .cloned()
        .zip(values)
        .map(|(search, model_values)| FitEvaluation {
            search,
            model_values,
        })
        .collect();
    let best = searched.best().clone();
    let best_residuals = problem
        .residuals(std::slice::from_ref(&best.point), engine, precision)?
        .remove(0);
    let (uncertainty, warning, jacobian_points) =
        uncertainty(problem, &best.point, engine, precision)?;
    for (point, r) in jacobian_points {
        let objective = r.iter().map(|x| x * x).sum::<f64>();
        evaluations.push(FitEvaluation {
            search: Evaluation {
                point,
                objective: if objective.is_nan() {
                    f64::INFINITY
                } else {
                    objective
                },
                stage: Stage::Jacobian,
                generation: 0,
            },
            model_values: problem.model_values(&r),
        });
    }
    Ok(FitOutcome {
        best: problem
            .free
            .iter()
            .zip(&best.point)
            .map(|(f, &u)| f.value(u))
            .collect(),
        best_point: best.point.clone(),
        objective: best.objective,
        model_values: problem.model_values(&best_residuals),
        residuals: best_residuals,
        uncertainty,
        warning,
        converged: searched.converged,
        evaluations,
    })
}
