//! The validated plan: every instance's full [`Params`], its stable id and swept values, the
//! models to run, and a hash that identifies the plan.
//!
//! [`SweepPlan::from_file`] finds every fault of a sweep file before any simulation starts:
//! unknown keys and wrong types (through [`ParamsBuilder`], so the message names the key and
//! value), empty axes, zip axes of unequal length, bad ranges, unknown or unavailable models,
//! and instances that are not valid parameter sets (each key, and what the model derives from
//! them: [`crate::model::validated`]).
//!
//! Canonical expansion (the instance id is the index in it, a `u64`):
//! - `product`: row-major, the first axis varies slowest (nested loops in file order);
//! - `zip`: instance i takes value i of every axis;
//! - `lhs`: instance i is sample i of the Latin hypercube (see [`latin_hypercube`]).
//!
//! The plan hash is SHA-256 over a canonical text of the expanded plan ([`SweepPlan::canonical`]:
//! a format line, the models, the precision, the axis keys, then one line per instance with its
//! id and its full parameter set as JSON). The same sweep file gives the same hash on any
//! machine; any change to what would be computed changes it. Engine choice, chunk size and
//! output paths do not enter it.

use super::spec::{AxisBody, Combine, Range, Spaced, SweepSpec, DEFAULT_CHUNK_SIZE};
use super::{line_of, SweepError};
use crate::engine::{EngineChoice, Precision};
use crate::params::{Params, ParamsBuilder};
/// Re-exported from [`crate::record`], where the output layer reads it too.
pub use crate::record::SweptValue;
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// The most instances one plan may have.
pub const MAX_INSTANCES: u64 = 50_000_000;

/// A pantograph model a sweep can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// The lumped, linearised 2-DOF pantograph (paper Eq. 1 and 6), on the selected
    /// [`crate::engine::LinearEngine`].
    Linear,
    /// The multibody frame in the lift angle α (paper Eq. 2–11), on the rayon engine.
    Nonlinear,
}

impl Model {
    /// Every model, in the order the plan lists them by default.
    pub const ALL: [Model; 2] = [Model::Linear, Model::Nonlinear];

    pub fn name(self) -> &'static str {
        match self {
            Model::Linear => "linear",
            Model::Nonlinear => "nonlinear",
        }
    }

    pub fn parse(name: &str) -> Option<Model> {
        Model::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// One point of the plan: all of its models run on these parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// Index in the canonical expansion.
    pub id: u64,
    /// The swept values, in the order of [`SweepPlan::axes`].
    pub values: Vec<SweptValue>,
    /// The full, validated parameter set.
    pub params: Params,
}

/// A validated sweep: it cannot be wrong.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The sweep file.
    pub source: PathBuf,
    /// The base parameters (base file, `[set]` and shortcuts, no axes). Where they are not a
    /// valid set on their own (an axis makes them so), those of instance 0.
    pub base: Params,
    /// The swept dotted keys, in axis order.
    pub axes: Vec<String>,
    pub combine: Combine,
    /// The models to run on every instance, in the order given.
    pub models: Vec<Model>,
    pub instances: Vec<Instance>,
    /// The engine the sweep file asks for (`--engine` overrides).
    pub engine: EngineChoice,
    /// Working precision; it is part of the plan hash.
    pub precision: Precision,
    /// Instances per part file.
    pub chunk_size: usize,
    hash: String,
}

/// An axis before expansion.
struct RawAxis {
    key: String,
    line: Option<usize>,
    origin: String,
    kind: AxisKind,
}

enum AxisKind {
    List(Vec<toml::Value>),
    Range(Range),
}

impl SweepPlan {
    /// Reads, validates and expands a sweep file.
    pub fn from_file(path: &Path) -> Result<SweepPlan, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|source| SweepError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_text(&text, path)
    }

    /// Validates and expands the text of a sweep file; `path` names it in messages and
    /// anchors a relative `base`.
    pub fn from_text(text: &str, path: &Path) -> Result<SweepPlan, SweepError> {
        let file = path.to_path_buf();
        let spec = SweepSpec::parse(text).map_err(|(line, message)| SweepError::Parse {
            file: file.clone(),
            line,
            message,
        })?;
        Planner { text, file }.plan(spec)
    }

    /// The plan hash: 64 hex digits.
    pub fn hash(&self) -> &str {
        &self.hash
    }

    /// The first 8 hex digits of the hash, used in folder names.
    pub fn hash8(&self) -> &str {
        &self.hash[..8]
    }

    /// Sets the working precision (e.g. from `--precision`); the hash follows.
    pub fn set_precision(&mut self, precision: Precision) {
        self.precision = precision;
        self.hash = hash_hex(&self.canonical());
    }

    /// Rows of results: instances × models.
    pub fn rows(&self) -> u64 {
        self.instances.len() as u64 * self.models.len() as u64
    }

    /// The canonical text the hash is taken over.
    pub fn canonical(&self) -> String {
        let mut s = String::with_capacity(64 + self.instances.len() * 900);
        s.push_str("pantosweep plan v1\n");
        let models: Vec<&str> = self.models.iter().map(|m| m.name()).collect();
        s.push_str(&format!("models={}\n", models.join(",")));
        s.push_str(&format!("precision={}\n", self.precision.name()));
        s.push_str(&format!("axes={}\n", self.axes.join(",")));
        for inst in &self.instances {
            s.push_str(&inst.id.to_string());
            s.push(' ');
            s.push_str(&serde_json::to_string(&inst.params).expect("parameters serialise"));
            s.push('\n');
        }
        s
    }

    /// The full TOML text of the base parameters.
    pub fn base_toml(&self) -> String {
        toml::to_string(&self.base).expect("parameters serialise to TOML")
    }
}

fn hash_hex(text: &str) -> String {
    let digest = Sha256::digest(text.as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

struct Planner<'a> {
    text: &'a str,
    file: PathBuf,
}

impl Planner<'_> {
    fn line<T>(&self, s: &Spanned<T>) -> Option<usize> {
        Some(line_of(self.text, s.span().start))
    }

    fn origin(&self, line: Option<usize>, what: &str) -> String {
        match line {
            Some(l) => format!("{}:{l} {what}", self.file.display()),
            None => format!("{} {what}", self.file.display()),
        }
    }

    fn invalid(
        &self,
        line: Option<usize>,
        key: &str,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> SweepError {
        SweepError::Invalid {
            file: self.file.clone(),
            line,
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn plan(&self, spec: SweepSpec) -> Result<SweepPlan, SweepError> {
        // Models first: an unavailable model fails before anything else is built.
        let models = self.models(&spec)?;
        let engine = match &spec.engine {
            None => EngineChoice::Auto,
            Some(e) => e.get_ref().parse::<EngineChoice>().map_err(|_| {
                self.invalid(
                    self.line(e),
                    "engine",
                    format!("\"{}\"", e.get_ref()),
                    "expected \"auto\", \"gpu\" or \"cpu\"",
                )
            })?,
        };
        let precision = match &spec.precision {
            None => Precision::F64,
            Some(p) => p.get_ref().parse::<Precision>().map_err(|_| {
                self.invalid(
                    self.line(p),
                    "precision",
                    format!("\"{}\"", p.get_ref()),
                    "expected \"f32\" or \"f64\"",
                )
            })?,
        };
        let chunk_size = match &spec.chunk_size {
            None => DEFAULT_CHUNK_SIZE,
            Some(c) if *c.get_ref() >= 1 => *c.get_ref() as usize,
            Some(c) => {
                return Err(self.invalid(self.line(c), "chunk_size", c.get_ref(), "must be ≥ 1"))
            }
        };
        let combine = spec
            .combine
            .as_ref()
            .map(|c| *c.get_ref())
            .unwrap_or_default();
        if combine != Combine::Lhs {
            for (name, v) in [("samples", &spec.samples), ("seed", &spec.seed)] {
                if let Some(v) = v {
                    return Err(self.invalid(
                        self.line(v),
                        name,
                        v.get_ref(),
                        "is only for combine = \"lhs\"",
                    ));
                }
            }
        }

        // The base: file, shortcuts, [set].
        let mut base = self.base_builder(&spec)?;
        let mut fixed: BTreeSet<String> = BTreeSet::new();
        for (name, key, v) in [
            ("dt", "simulation.dt", &spec.dt),
            ("duration", "simulation.duration", &spec.duration),
            ("skip", "simulation.skip", &spec.skip),
        ] {
            if let Some(v) = v {
                base.set(
                    key,
                    toml::Value::Float(*v.get_ref()),
                    &self.origin(self.line(v), &format!("(`{name}`)")),
                )?;
                fixed.insert(key.to_string());
            }
        }
        let mut sets = Vec::new();
        for (k, v) in &spec.set {
            flatten(k, v.get_ref(), self.line(v), &mut sets);
        }
        for (key, value, line) in sets {
            if !fixed.insert(key.clone()) {
                return Err(self.invalid(
                    line,
                    &key,
                    &value,
                    "is set twice (in [set] and by its shortcut `dt`, `duration` or `skip`)",
                ));
            }
            base.set(&key, value, &self.origin(line, "[set]"))?;
        }

        // Axes.
        let axes = self.axes(&spec, &base, &fixed)?;
        let raw: Vec<Vec<toml::Value>> = match combine {
            Combine::Product => self.product(&axes)?,
            Combine::Zip => self.zip(&axes)?,
            Combine::Lhs => self.lhs(&spec, &axes)?,
        };

        let mut instances = Vec::with_capacity(raw.len());
        for (id, values) in raw.into_iter().enumerate() {
            let mut b = base.clone();
            for (axis, v) in axes.iter().zip(&values) {
                b.set(&axis.key, v.clone(), &axis.origin)?;
            }
            let params = crate::model::validated(&b).map_err(|source| SweepError::Instance {
                file: self.file.clone(),
                id: id as u64,
                values: axes
                    .iter()
                    .zip(&values)
                    .map(|(a, v)| format!("{} = {v}", a.key))
                    .collect::<Vec<_>>()
                    .join(", "),
                source: Box::new(source),
            })?;
            if models.contains(&Model::Nonlinear) {
                crate::model::build::check_nonlinear(&params).map_err(|e| {
                    self.invalid(
                        spec.models.as_ref().and_then(|m| self.line(m)),
                        "models",
                        "\"nonlinear\"",
                        format!("instance {id}: {e}"),
                    )
                })?;
            }
            instances.push(Instance {
                id: id as u64,
                values: values
                    .iter()
                    .map(|v| SweptValue::of(v).expect("axis values are checked scalars"))
                    .collect(),
                params,
            });
        }
        let base_params = match crate::model::validated(&base) {
            Ok(p) => p,
            Err(_) => instances[0].params.clone(),
        };
        let mut plan = SweepPlan {
            source: self.file.clone(),
            base: base_params,
            axes: axes.iter().map(|a| a.key.clone()).collect(),
            combine,
            models,
            instances,
            engine,
            precision,
            chunk_size,
            hash: String::new(),
        };
        plan.hash = hash_hex(&plan.canonical());
        Ok(plan)
    }

    fn models(&self, spec: &SweepSpec) -> Result<Vec<Model>, SweepError> {
        let Some(list) = &spec.models else {
            return Ok(vec![Model::Linear]);
        };
        if list.get_ref().is_empty() {
            return Err(self.invalid(
                self.line(list),
                "models",
                "[]",
                "name at least one model: \"linear\", \"nonlinear\"",
            ));
        }
        let mut models = Vec::new();
        for m in list.get_ref() {
            let line = self.line(m);
            let model = Model::parse(m.get_ref()).ok_or_else(|| {
                self.invalid(
                    line,
                    "models",
                    format!("\"{}\"", m.get_ref()),
                    "unknown model: known models are \"linear\" and \"nonlinear\"",
                )
            })?;
            if models.contains(&model) {
                return Err(self.invalid(
                    line,
                    "models",
                    format!("\"{}\"", m.get_ref()),
                    "is listed twice",
                ));
            }
            models.push(model);
        }
        Ok(models)
    }

    fn base_builder(&self, spec: &SweepSpec) -> Result<ParamsBuilder, SweepError> {
        let Some(base) = &spec.base else {
            return Ok(ParamsBuilder::defaults());
        };
        let dir = self.file.parent().unwrap_or(Path::new(""));
        let path = dir.join(base.get_ref());
        ParamsBuilder::from_file(&path).map_err(|e| match e {
            crate::error::ParamError::Io { source, .. } => self.invalid(
                self.line(base),
                "base",
                format!("\"{}\"", base.get_ref()),
                format!("cannot read {}: {source}", path.display()),
            ),
            other => SweepError::Params(other),
        })
    }

    fn axes(
        &self,
        spec: &SweepSpec,
        base: &ParamsBuilder,
        fixed: &BTreeSet<String>,
    ) -> Result<Vec<RawAxis>, SweepError> {
        let mut entries: Vec<(String, Option<usize>, AxisBody, &str)> = Vec::new();
        for a in &spec.axis {
            let body = AxisBody {
                values: a.values.clone(),
                linspace: a.linspace,
                logspace: a.logspace,
                range: a.range,
            };
            entries.push((a.key.get_ref().clone(), self.line(&a.key), body, "[[axis]]"));
        }
        let mut table_entries = Vec::new();
        for (k, v) in &spec.axes {
            flatten_axes(k, v.get_ref(), self.line(v), &mut table_entries);
        }
        for (key, value, line) in table_entries {
            let body = match value {
                toml::Value::Array(values) => AxisBody {
                    values: Some(values),
                    ..AxisBody::default()
                },
                other => other
                    .try_into::<AxisBody>()
                    .map_err(|e| SweepError::Parse {
                        file: self.file.clone(),
                        line,
                        message: format!("[axes] `{key}`: {}", super::spec::one_line(e.message())),
                    })?,
            };
            entries.push((key, line, body, "[axes]"));
        }

        let mut axes: Vec<RawAxis> = Vec::new();
        for (key, line, body, section) in entries {
            if axes.iter().any(|a| a.key == key) {
                return Err(self.invalid(line, &key, "(axis)", "is swept by two axes"));
            }
            if fixed.contains(&key) {
                return Err(self.invalid(
                    line,
                    &key,
                    "(axis)",
                    "is both an axis and set in [set] or by a shortcut: remove one",
                ));
            }
            let origin = self.origin(line, &format!("{section} `{key}`"));
            let given = [
                body.values.is_some(),
                body.linspace.is_some(),
                body.logspace.is_some(),
                body.range.is_some(),
            ];
            if given.iter().filter(|&&g| g).count() != 1 {
                return Err(self.invalid(
                    line,
                    &key,
                    "(axis)",
                    "an axis needs exactly one of `values`, `linspace`, `logspace`, `range`",
                ));
            }
            let kind = if let Some(values) = body.values {
                AxisKind::List(values)
            } else if let Some(s) = body.linspace {
                AxisKind::List(self.linspace(&key, line, s)?)
            } else if let Some(s) = body.logspace {
                AxisKind::List(self.logspace(&key, line, s)?)
            } else {
                let r = body.range.expect("one field is given");
                if !(r.min.is_finite() && r.max.is_finite()) || r.min > r.max {
                    return Err(self.invalid(
                        line,
                        &key,
                        format!("range = {{ min = {}, max = {} }}", r.min, r.max),
                        "needs finite min ≤ max",
                    ));
                }
                AxisKind::Range(r)
            };
            // Every value through ParamsBuilder: unknown keys and wrong types name key and value.
            let mut probe = base.clone();
            match &kind {
                AxisKind::List(values) => {
                    if values.is_empty() {
                        return Err(self.invalid(
                            line,
                            &key,
                            "[]",
                            "an axis needs at least one value",
                        ));
                    }
                    for v in values {
                        if SweptValue::of(v).is_none() {
                            return Err(self.invalid(
                                line,
                                &key,
                                v,
                                "an axis sweeps numbers, booleans or strings, not arrays or tables",
                            ));
                        }
                        probe.set(&key, v.clone(), &origin)?;
                    }
                }
                AxisKind::Range(r) => {
                    probe.set(&key, toml::Value::Float(r.min), &origin)?;
                }
            }
            axes.push(RawAxis {
                key,
                line,
                origin,
                kind,
            });
        }
        Ok(axes)
    }

    fn linspace(
        &self,
        key: &str,
        line: Option<usize>,
        s: Spaced,
    ) -> Result<Vec<toml::Value>, SweepError> {
        let shown = format!(
            "linspace = {{ start = {}, stop = {}, num = {} }}",
            s.start, s.stop, s.num
        );
        if s.num < 1 {
            return Err(self.invalid(line, key, shown, "num must be ≥ 1"));
        }
        if !(s.start.is_finite() && s.stop.is_finite()) {
            return Err(self.invalid(line, key, shown, "start and stop must be finite"));
        }
        self.check_count(key, line, s.num as u64)?;
        Ok(spaced(s.start, s.stop, s.num as usize)
            .into_iter()
            .map(toml::Value::Float)
            .collect())
    }

    fn logspace(
        &self,
        key: &str,
        line: Option<usize>,
        s: Spaced,
    ) -> Result<Vec<toml::Value>, SweepError> {
        let shown = format!(
            "logspace = {{ start = {}, stop = {}, num = {} }}",
            s.start, s.stop, s.num
        );
        if s.num < 1 {
            return Err(self.invalid(line, key, shown, "num must be ≥ 1"));
        }
        if !(s.start.is_finite() && s.stop.is_finite() && s.start > 0.0 && s.stop > 0.0) {
            return Err(self.invalid(
                line,
                key,
                shown,
                "start and stop are values (not decades) and must be finite and > 0",
            ));
        }
        self.check_count(key, line, s.num as u64)?;
        let logs = spaced(s.start.ln(), s.stop.ln(), s.num as usize);
        let n = logs.len();
        Ok(logs
            .into_iter()
            .enumerate()
            // The ends exactly as written, not exp(ln(x)).
            .map(|(i, l)| match i {
                0 => s.start,
                _ if i == n - 1 => s.stop,
                _ => tidy(l.exp()),
            })
            .map(toml::Value::Float)
            .collect())
    }

    fn check_count(&self, key: &str, line: Option<usize>, n: u64) -> Result<(), SweepError> {
        if n > MAX_INSTANCES {
            return Err(self.invalid(line, key, n, format!("more than {MAX_INSTANCES} values")));
        }
        Ok(())
    }

    fn lists<'b>(
        &self,
        axes: &'b [RawAxis],
        combine: Combine,
    ) -> Result<Vec<&'b [toml::Value]>, SweepError> {
        axes.iter()
            .map(|a| match &a.kind {
                AxisKind::List(v) => Ok(v.as_slice()),
                AxisKind::Range(r) => Err(self.invalid(
                    a.line,
                    &a.key,
                    format!("range = {{ min = {}, max = {} }}", r.min, r.max),
                    format!("a range axis needs combine = \"lhs\" (this sweep combines by \"{}\"): give values, linspace or logspace", combine.name()),
                )),
            })
            .collect()
    }

    fn product(&self, axes: &[RawAxis]) -> Result<Vec<Vec<toml::Value>>, SweepError> {
        let lists = self.lists(axes, Combine::Product)?;
        let mut total: u64 = 1;
        for l in &lists {
            total = total.saturating_mul(l.len() as u64);
        }
        if total > MAX_INSTANCES {
            return Err(self.invalid(
                None,
                "axis",
                total,
                format!("the product has more than {MAX_INSTANCES} instances"),
            ));
        }
        let mut out = Vec::with_capacity(total as usize);
        for i in 0..total {
            // Row-major: the last axis varies fastest.
            let mut rest = i;
            let mut values = vec![toml::Value::Boolean(false); lists.len()];
            for (j, l) in lists.iter().enumerate().rev() {
                let n = l.len() as u64;
                values[j] = l[(rest % n) as usize].clone();
                rest /= n;
            }
            out.push(values);
        }
        Ok(out)
    }

    fn zip(&self, axes: &[RawAxis]) -> Result<Vec<Vec<toml::Value>>, SweepError> {
        let lists = self.lists(axes, Combine::Zip)?;
        let Some(first) = lists.first() else {
            return Ok(vec![Vec::new()]);
        };
        for (a, l) in axes.iter().zip(&lists).skip(1) {
            if l.len() != first.len() {
                return Err(self.invalid(
                    a.line,
                    &a.key,
                    format!("({} values)", l.len()),
                    format!(
                        "zip axes must have equal lengths: `{}` has {} values",
                        axes[0].key,
                        first.len()
                    ),
                ));
            }
        }
        Ok((0..first.len())
            .map(|i| lists.iter().map(|l| l[i].clone()).collect())
            .collect())
    }

    fn lhs(&self, spec: &SweepSpec, axes: &[RawAxis]) -> Result<Vec<Vec<toml::Value>>, SweepError> {
        let samples = match &spec.samples {
            None => {
                return Err(self.invalid(
                    None,
                    "samples",
                    "(missing)",
                    "combine = \"lhs\" needs `samples` (≥ 1)",
                ))
            }
            Some(s) if *s.get_ref() < 1 || *s.get_ref() as u64 > MAX_INSTANCES => {
                return Err(self.invalid(
                    self.line(s),
                    "samples",
                    s.get_ref(),
                    format!("must be from 1 to {MAX_INSTANCES}"),
                ))
            }
            Some(s) => *s.get_ref() as usize,
        };
        let seed = spec.seed.as_ref().map(|s| *s.get_ref()).unwrap_or(0) as u64;
        let mut ranges = Vec::new();
        for a in axes {
            match &a.kind {
                AxisKind::Range(r) => ranges.push(*r),
                AxisKind::List(_) => {
                    return Err(self.invalid(
                        a.line,
                        &a.key,
                        "(list)",
                        "combine = \"lhs\" needs every axis as a `range = { min, max }`",
                    ))
                }
            }
        }
        let columns = latin_hypercube(&ranges, samples, seed);
        Ok((0..samples)
            .map(|i| columns.iter().map(|c| toml::Value::Float(c[i])).collect())
            .collect())
    }
}

/// `n` evenly spaced values from `start` to `stop`, both included (`[start]` for n = 1). The
/// interior values are rounded to 12 significant digits, so that 0.001 … 0.010 in 10 steps
/// gives 0.006 rather than 0.006000000000000001 (a difference far below any parameter's
/// meaning, and it makes the values the user reads in the table the values that ran).
fn spaced(start: f64, stop: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![start];
    }
    (0..n)
        .map(|i| match i {
            0 => start,
            _ if i == n - 1 => stop,
            _ => tidy(start + (stop - start) * i as f64 / (n - 1) as f64),
        })
        .collect()
}

/// `x` rounded to 12 significant digits.
fn tidy(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// Flattens `[set]`: nested tables become dotted keys.
fn flatten(
    prefix: &str,
    v: &toml::Value,
    line: Option<usize>,
    out: &mut Vec<(String, toml::Value, Option<usize>)>,
) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                flatten(&format!("{prefix}.{k}"), v, line, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone(), line)),
    }
}

/// Flattens `[axes]`: a table whose keys are axis fields is an axis body; other tables are
/// sections of dotted keys.
fn flatten_axes(
    prefix: &str,
    v: &toml::Value,
    line: Option<usize>,
    out: &mut Vec<(String, toml::Value, Option<usize>)>,
) {
    const FIELDS: [&str; 4] = ["values", "linspace", "logspace", "range"];
    match v {
        toml::Value::Table(t)
            if !t.keys().any(|k| FIELDS.contains(&k.as_str())) && !t.is_empty() =>
        {
            for (k, v) in t {
                flatten_axes(&format!("{prefix}.{k}"), v, line, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone(), line)),
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014; the seeding generator of `java.util.SplittableRandom`
/// and xoshiro): a 64-bit state advanced by the golden-ratio increment and mixed. Small,
/// reproducible on every platform, and good enough for stratified sampling.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in 0..n (multiply-high; the bias is below n / 2⁶⁴).
    pub fn below(&mut self, n: u64) -> u64 {
        ((self.next_u64() as u128 * n as u128) >> 64) as u64
    }
}

/// A Latin hypercube of `samples` points over `ranges`: column j holds axis j's samples.
///
/// For each axis in turn (one SplitMix64 stream seeded with `seed`): a Fisher–Yates
/// permutation π of the strata 0..samples, then sample i = min + (max − min)·(π(i) + u)/samples
/// with u uniform in [0, 1). Every axis has exactly one sample in each of its `samples` equal
/// strata.
pub fn latin_hypercube(ranges: &[Range], samples: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = SplitMix64(seed);
    ranges
        .iter()
        .map(|r| {
            let mut strata: Vec<usize> = (0..samples).collect();
            for i in (1..samples).rev() {
                let j = rng.below(i as u64 + 1) as usize;
                strata.swap(i, j);
            }
            strata
                .into_iter()
                .map(|s| {
                    let u = rng.next_f64();
                    let x = r.min + (r.max - r.min) * (s as f64 + u) / samples as f64;
                    x.min(r.max)
                })
                .collect()
        })
        .collect()
}
