//! The sweep file as the user wrote it: [`SweepSpec`], deserialised with serde and nothing
//! else, and the flattening of a `[set]` table that fit files share
//! ([`crate::sweep::fit`]). [`crate::sweep::plan::SweepPlan`] validates and plans it.
//!
//! ```toml
//! base = "collector.toml"        # parameter file, relative to this file; absent: built-in defaults
//! models = ["linear"]            # "linear", "nonlinear" or both; default ["linear"]
//! combine = "product"            # "product" (default), "zip", "lhs", "saltelli" or "morris"
//! engine = "auto"                # optional: auto | gpu | cpu (`--engine` overrides)
//! precision = "f64"              # optional: f32 | f64 (`--precision` overrides)
//! dt = 1e-4                      # optional shortcuts for simulation.dt / duration / skip
//! duration = 10.0
//! skip = 1.0
//! chunk_size = 2048              # optional: instances per part file
//!
//! [set]                          # inline overrides by dotted key
//! "catenary.k_max" = 1.3e5       # (or `catenary.k_max = 1.3e5`, TOML's dotted-key form)
//!
//! [[axis]]                       # axes in order: the first varies slowest in a product
//! key = "simulation.speed_kmh"
//! values = [20, 40, 60, 80]      # or linspace / logspace / range, exactly one of them
//!
//! [[axis]]
//! key = "track.tolerance"
//! linspace = { start = 0.001, stop = 0.005, num = 3 }   # num evenly spaced, both ends included
//!
//! [[axis]]
//! key = "catenary.k_max"
//! logspace = { start = 1e5, stop = 1e6, num = 4 }       # start and stop are VALUES (not
//!                                                       # decades): a geometric progression
//! ```
//!
//! `combine = "lhs"` takes `samples` (≥ 1) and `seed` (default 0) and every axis as a
//! `range = { min, max }`: a Latin hypercube, one sample in each of `samples` equal strata of
//! every axis. `combine = "saltelli"` and `"morris"` take the same keys and give the designs of
//! a sensitivity analysis over the range axes (`pantosweep sensitivity`, which also sets them
//! itself): Saltelli's, `samples` · (axes + 2) runs, and Morris's, `samples` trajectories of
//! axes + 1 runs.
//!
//! An `[axes]` table is a second way to write axes: `"track.tolerance" = [0.001, 0.003]` (a
//! list of values) or `"catenary.k_max" = { logspace = { … } }`; its axes follow the `[[axis]]`
//! ones, in the order of their keys (TOML tables are unordered: use `[[axis]]` to choose).
//!
//! Every table denies unknown fields; errors name the file and the line.

use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

/// A sweep file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Parameter file, relative to the sweep file; absent: the built-in default collector.
    pub base: Option<Spanned<String>>,
    /// Inline overrides by dotted key (nested tables are flattened to dotted keys).
    #[serde(default)]
    pub set: BTreeMap<String, Spanned<toml::Value>>,
    /// `[[axis]]` entries, in order.
    #[serde(default)]
    pub axis: Vec<AxisSpec>,
    /// `[axes]` entries: dotted key → a list of values or an axis body.
    #[serde(default)]
    pub axes: BTreeMap<String, Spanned<toml::Value>>,
    /// How axes combine; default `product`.
    #[serde(default)]
    pub combine: Option<Spanned<Combine>>,
    /// Latin hypercube samples (`combine = "lhs"` only).
    pub samples: Option<Spanned<i64>>,
    /// Latin hypercube seed (`combine = "lhs"` only); default 0.
    pub seed: Option<Spanned<i64>>,
    /// Models to run; default `["linear"]`.
    pub models: Option<Spanned<Vec<Spanned<String>>>>,
    /// `auto`, `gpu` or `cpu`; default `auto`.
    pub engine: Option<Spanned<String>>,
    /// `f32` or `f64`; default `f64`.
    pub precision: Option<Spanned<String>>,
    /// Shortcut for `simulation.dt`, s.
    pub dt: Option<Spanned<f64>>,
    /// Shortcut for `simulation.duration`, s.
    pub duration: Option<Spanned<f64>>,
    /// Shortcut for `simulation.skip`, s.
    pub skip: Option<Spanned<f64>>,
    /// Instances per part file; default [`DEFAULT_CHUNK_SIZE`].
    pub chunk_size: Option<Spanned<i64>>,
    /// After the run, check the convergence of the extreme instances (`pantosweep converge` at
    /// 1 %), warning for each one that is not converged; default false.
    pub check_convergence: Option<bool>,
}

/// Instances per part file when the sweep file does not say.
pub const DEFAULT_CHUNK_SIZE: usize = 2048;

/// How axes combine into instances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Combine {
    /// Cartesian product; the first axis varies slowest.
    #[default]
    Product,
    /// Element-wise: all axes the same length, instance i takes value i of each.
    Zip,
    /// Latin hypercube over `range` axes.
    Lhs,
    /// Saltelli's design over `range` axes, for Sobol indices.
    Saltelli,
    /// Morris's trajectories over `range` axes, for elementary effects.
    Morris,
}

impl Combine {
    pub fn name(self) -> &'static str {
        match self {
            Combine::Product => "product",
            Combine::Zip => "zip",
            Combine::Lhs => "lhs",
            Combine::Saltelli => "saltelli",
            Combine::Morris => "morris",
        }
    }

    /// Whether the combination samples `range` axes (`lhs`, `saltelli`, `morris`) rather than
    /// combining listed values.
    pub fn is_sampled(self) -> bool {
        matches!(self, Combine::Lhs | Combine::Saltelli | Combine::Morris)
    }
}

/// One `[[axis]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// Dotted parameter key, e.g. `simulation.speed_kmh`.
    pub key: Spanned<String>,
    /// An explicit list.
    pub values: Option<Vec<toml::Value>>,
    /// `num` evenly spaced values from `start` to `stop`, both included.
    pub linspace: Option<Spaced>,
    /// `num` values in geometric progression from `start` to `stop` (both values > 0).
    pub logspace: Option<Spaced>,
    /// A range for a Latin hypercube.
    pub range: Option<Range>,
}

/// The body of an `[axes]` entry written as a table: exactly one field must be given.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisBody {
    /// An explicit list.
    pub values: Option<Vec<toml::Value>>,
    /// `num` evenly spaced values from `start` to `stop`, both included.
    pub linspace: Option<Spaced>,
    /// `num` values in geometric progression from `start` to `stop` (both values > 0).
    pub logspace: Option<Spaced>,
    /// A range for a Latin hypercube.
    pub range: Option<Range>,
}

/// `{ start, stop, num }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spaced {
    pub start: f64,
    pub stop: f64,
    pub num: i64,
}

/// `{ min, max }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl SweepSpec {
    /// Parses the text of a sweep file; errors as (line, message).
    pub fn parse(text: &str) -> Result<SweepSpec, (Option<usize>, String)> {
        toml::from_str::<SweepSpec>(text).map_err(|e| {
            let line = e.span().map(|s| super::line_of(text, s.start));
            (line, one_line(e.message()))
        })
    }
}

pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Flattens a `[set]` table (of a sweep or a fit file): nested tables become dotted keys, each
/// with the line it came from.
pub(crate) fn flatten_set(
    prefix: &str,
    v: &toml::Value,
    line: Option<usize>,
    out: &mut Vec<(String, toml::Value, Option<usize>)>,
) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                flatten_set(&format!("{prefix}.{k}"), v, line, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone(), line)),
    }
}
