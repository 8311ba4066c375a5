//! From a sweep file's text to a [`SweepPlan`]: the spec's fields checked one by one, the base
//! builder assembled from the base file, the shortcuts and `[set]`, each axis's values listed
//! and checked against the base, and the instance space and generator of the plan made from
//! them.

use super::design::{Morris, Saltelli};
use super::generate::{AxisKey, Generator};
use super::sampling::LatinHypercube;
use super::space::Space;
use super::{hash_hex, Model, SweepPlan, SweptValue, MAX_INSTANCES};
use crate::engine::{EngineChoice, Precision};
use crate::params::ParamsBuilder;
use crate::sweep::spec::{
    flatten_set, AxisBody, Combine, Range, Spaced, SweepSpec, DEFAULT_CHUNK_SIZE,
};
use crate::sweep::{line_of, SweepError};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Validates and plans the text of a sweep file ([`SweepPlan::from_text`]).
pub(super) fn plan(text: &str, path: &Path) -> Result<SweepPlan, SweepError> {
    let file = path.to_path_buf();
    let spec = SweepSpec::parse(text).map_err(|(line, message)| SweepError::Parse {
        file: file.clone(),
        line,
        message,
    })?;
    Planner { text, file }.plan(spec)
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

struct Planner<'a> {
    text: &'a str,
    file: PathBuf,
}

impl Planner<'_> {
    fn line<T>(&self, s: &Spanned<T>) -> Option<usize> {
        Some(line_of(self.text, s.span().start))
    }

    /// The sweep file's directory: its path values are relative to it.
    fn dir(&self) -> &Path {
        self.file.parent().unwrap_or(Path::new(""))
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
        if !combine.is_sampled() {
            for (name, v) in [("samples", &spec.samples), ("seed", &spec.seed)] {
                if let Some(v) = v {
                    return Err(self.invalid(
                        self.line(v),
                        name,
                        v.get_ref(),
                        "is only for combine = \"lhs\", \"saltelli\" or \"morris\"",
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
            flatten_set(k, v.get_ref(), self.line(v), &mut sets);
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
            let value = crate::params::relative_to(self.dir(), &key, value);
            base.set(&key, value, &self.origin(line, "[set]"))?;
        }

        // Axes.
        let axes = self.axes(&spec, &base, &fixed)?;
        let space = match combine {
            Combine::Product => self.product(&axes)?,
            Combine::Zip => self.zip(&axes)?,
            Combine::Lhs | Combine::Saltelli | Combine::Morris => {
                self.sampled(&spec, &axes, combine)?
            }
        };
        let first = space.values(0);
        let nonlinear = models
            .contains(&Model::Nonlinear)
            .then(|| spec.models.as_ref().and_then(|m| self.line(m)));
        let keys = axes
            .iter()
            .map(|a| AxisKey {
                key: a.key.clone(),
                origin: a.origin.clone(),
            })
            .collect();
        let generator = Generator::new(self.file.clone(), base.clone(), keys, nonlinear, &first);
        // Instance 0 is built now: its faults are the plan's, and it stands in for a base that
        // is not a valid set on its own. The others are checked before a run writes anything.
        let first_model = generator.model(0, &first)?;
        let base_params = crate::model::validated_in(&base, &generator.rails)
            .unwrap_or(first_model)
            .into_params();
        let mut plan = SweepPlan {
            source: self.file.clone(),
            base: base_params,
            axes: axes.iter().map(|a| a.key.clone()).collect(),
            combine,
            models,
            engine,
            precision,
            chunk_size,
            check_convergence: spec.check_convergence.unwrap_or(false),
            space,
            generator,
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
                        message: format!(
                            "[axes] `{key}`: {}",
                            crate::sweep::spec::one_line(e.message())
                        ),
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
                AxisKind::List(
                    values
                        .into_iter()
                        .map(|v| crate::params::relative_to(self.dir(), &key, v))
                        .collect(),
                )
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
                                "an axis sweeps numbers, booleans, strings or arrays of numbers, not tables or other arrays",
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
                    format!("a range axis needs combine = \"lhs\", \"saltelli\" or \"morris\" (this sweep combines by \"{}\"): give values, linspace or logspace", combine.name()),
                )),
            })
            .collect()
    }

    fn product(&self, axes: &[RawAxis]) -> Result<Space, SweepError> {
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
        Ok(Space::Product(
            lists.into_iter().map(<[_]>::to_vec).collect(),
        ))
    }

    fn zip(&self, axes: &[RawAxis]) -> Result<Space, SweepError> {
        let lists = self.lists(axes, Combine::Zip)?;
        let Some(first) = lists.first() else {
            return Ok(Space::Zip(Vec::new()));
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
        Ok(Space::Zip(lists.into_iter().map(<[_]>::to_vec).collect()))
    }

    /// The space of a sampled combination (`lhs`, `saltelli`, `morris`).
    fn sampled(
        &self,
        spec: &SweepSpec,
        axes: &[RawAxis],
        combine: Combine,
    ) -> Result<Space, SweepError> {
        let name = combine.name();
        let samples = match &spec.samples {
            None => {
                return Err(self.invalid(
                    None,
                    "samples",
                    "(missing)",
                    format!("combine = \"{name}\" needs `samples` (≥ 1)"),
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
            Some(s) => *s.get_ref() as u64,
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
                        format!(
                            "combine = \"{name}\" needs every axis as a `range = {{ min, max }}`"
                        ),
                    ))
                }
            }
        }
        let space = match combine {
            Combine::Saltelli => Space::Saltelli(Saltelli::new(&ranges, samples, seed)),
            Combine::Morris => Space::Morris(Morris::new(&ranges, samples, seed)),
            _ => Space::Lhs(LatinHypercube::new(ranges, samples, seed)),
        };
        if space.len() > MAX_INSTANCES {
            return Err(self.invalid(
                spec.samples.as_ref().and_then(|s| self.line(s)),
                "samples",
                samples,
                format!(
                    "combine = \"{name}\" makes {} runs of it, more than {MAX_INSTANCES}",
                    space.len()
                ),
            ));
        }
        Ok(space)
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
