//! The validated plan: the base parameters, the axes and how they combine, the models to run,
//! and a hash that identifies the plan. Instances are not stored: instance i's swept values and
//! full [`Params`] are computed from i on demand ([`SweepPlan::instance`]), so a plan of 10⁷
//! instances costs O(axes × values) memory, and a shard works on its own slice only.
//!
//! [`SweepPlan::from_file`] finds every fault of the sweep file itself before any simulation
//! starts: unknown keys and wrong types (through [`ParamsBuilder`](crate::params::ParamsBuilder), so the message names the key
//! and value), empty axes, zip axes of unequal length, bad ranges, unknown or unavailable models.
//! Whether each instance is a valid parameter set (each key, and what the model derives from
//! them: [`crate::model::build()`]) is checked by [`SweepPlan::check`] over the ids a run will
//! write, in parallel and before anything is written; `run` and `plan` call it. Which check runs
//! where:
//!
//! - at planning, per axis: the key exists, every listed value has its type (each value set on
//!   the base builder), counts, ranges and list lengths;
//! - per instance, in [`SweepPlan::check`]: every per-key range ([`Params::check_keys`]) and every
//!   relation between keys (K_max ≥ K_min, skip < duration, the stability limit, the rail and
//!   frame models, the nonlinear model's needs), exactly as building that one instance would.
//!   A fault names the instance id, its swept values, the key and the value.
//!
//! Canonical expansion (the instance id is the index in it, a `u64`):
//! - `product`: row-major, the first axis varies slowest (nested loops in file order);
//! - `zip`: instance i takes value i of every axis;
//! - `lhs`: instance i is sample i of the Latin hypercube (see [`latin_hypercube`]);
//! - `saltelli`: Saltelli's design for Sobol indices ([`Saltelli`]: A, B, then each A_B^(i));
//! - `morris`: Morris's trajectories for elementary effects ([`Morris`]), one after another.
//!
//! The plan hash (format 2) is SHA-256 over a canonical text of the resolved spec
//! ([`SweepPlan::canonical`]): a format line, the models, the precision, the combination, the
//! base parameters as JSON, and each axis with its values (LHS, Saltelli and Morris: its range,
//! after a line with the design's name, sample count and seed). The same sweep file gives the same hash on any machine; any change to what would
//! be computed changes it. Engine choice, chunk size and output paths do not enter it. Format 1
//! (builds up to git revision 6cfdc1d: one line per expanded instance, so hashing cost the whole
//! expansion) hashed the same sweeps differently: parts written by such a build are another
//! plan's to `--resume` (and to `merge` beside new parts); its result files are still read by
//! `report` and `merge`.

mod design;
mod generate;
mod planner;
mod sampling;
mod space;

pub use design::{Morris, Saltelli, SaltelliMatrix, Trajectory};
pub use sampling::{latin_hypercube, SplitMix64};

use super::spec::Combine;
use super::SweepError;
use crate::engine::{EngineChoice, Precision};
use crate::model::{BuiltModel, RailBank};
use crate::params::Params;
/// Re-exported from [`crate::record`], where the output layer reads it too.
pub use crate::record::SweptValue;
use generate::Generator;
use rayon::prelude::*;
use serde::Serialize;
use sha2::{Digest, Sha256};
use space::Space;
use std::path::{Path, PathBuf};

/// The most instances one plan may have.
pub const MAX_INSTANCES: u64 = 50_000_000;

/// A pantograph model a sweep can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// The lumped, linearised 2-DOF pantograph (paper Eq. 1 and 6), on the selected
    /// [`crate::engine::Engine`].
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
    /// Its model, built and checked.
    pub model: BuiltModel,
}

/// The key whose axis changes how many rows an instance has (one per collector).
const TRAIN_AXIS: &str = "train.pantograph_offsets";

/// A validated sweep: its instances are computed from their ids.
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
    /// The engine the sweep file asks for (`--engine` overrides).
    pub engine: EngineChoice,
    /// Working precision; it is part of the plan hash.
    pub precision: Precision,
    /// Instances per part file.
    pub chunk_size: usize,
    /// `check_convergence = true`: the run checks its extreme instances' convergence. Not part
    /// of the hash (the results do not depend on it).
    pub check_convergence: bool,
    space: Space,
    generator: Generator,
    hash: String,
}

impl SweepPlan {
    /// Reads, validates and plans a sweep file.
    pub fn from_file(path: &Path) -> Result<SweepPlan, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|source| SweepError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_text(&text, path)
    }

    /// Validates and plans the text of a sweep file; `path` names it in messages and anchors a
    /// relative `base`.
    pub fn from_text(text: &str, path: &Path) -> Result<SweepPlan, SweepError> {
        planner::plan(text, path)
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

    /// The number of instances.
    pub fn len(&self) -> u64 {
        self.space.len()
    }

    /// Whether the plan has no instances (never: every plan has at least one).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Rows of results: instances × models × collectors (one row per collector of a train).
    pub fn rows(&self) -> u64 {
        self.rows_of(0..self.len())
    }

    /// Rows of results of the instances `ids`: models × collectors each.
    pub fn rows_of(&self, ids: impl Iterator<Item = u64>) -> u64 {
        let models = self.models.len() as u64;
        if !self.axes.iter().any(|a| a == TRAIN_AXIS) {
            return ids.count() as u64 * models * self.base.train.collectors() as u64;
        }
        ids.map(|id| models * self.collectors(id) as u64).sum()
    }

    /// The collectors of instance `id` (1 for one whose parameters fail: [`SweepPlan::check`]
    /// reports it before anything runs).
    pub fn collectors(&self, id: u64) -> usize {
        if !self.axes.iter().any(|a| a == TRAIN_AXIS) {
            return self.base.train.collectors();
        }
        self.instance(id).map_or(1, |i| i.model.train.collectors())
    }

    /// The rails built for the plan's instances ([`RailBank`]): whoever builds variants of
    /// them (a hunt's speeds) builds through it to share them.
    pub fn rails(&self) -> &RailBank {
        &self.generator.rails
    }

    /// Whether instances are made by writing the swept values straight into the parameters
    /// ([`crate::params::fields`], well under a microsecond each) rather than through the
    /// builder (tens of microseconds). Both give the same parameters; the typed route is taken
    /// where every axis is a key [`crate::params::ParamsBuilder::is_plain_key`] accepts.
    pub fn is_typed(&self) -> bool {
        self.generator.is_typed()
    }

    /// Instance `id`: its swept values and full, validated parameters. An id outside the plan
    /// is a bug of the caller (it panics).
    pub fn instance(&self, id: u64) -> Result<Instance, SweepError> {
        self.make(id, false)
    }

    /// Instance `id` made through the builder's route whatever [`SweepPlan::is_typed`] says:
    /// the reference the typed route is tested against (`tests/it/plan_lazy.rs`).
    pub fn instance_by_builder(&self, id: u64) -> Result<Instance, SweepError> {
        self.make(id, true)
    }

    fn make(&self, id: u64, by_builder: bool) -> Result<Instance, SweepError> {
        assert!(id < self.len(), "instance {id} of a plan of {}", self.len());
        let raw = self.space.values(id);
        let model = if by_builder {
            self.generator.model_by_builder(id, &raw)?
        } else {
            self.generator.model(id, &raw)?
        };
        Ok(Instance {
            id,
            values: raw
                .iter()
                .map(|v| SweptValue::of(v).expect("axis values are checked scalars"))
                .collect(),
            model,
        })
    }

    /// The instances `ids` (e.g. [`ids`] of a range, or a shard's), in that order, computed in
    /// parallel.
    pub fn instances(
        &self,
        ids: impl IndexedParallelIterator<Item = u64>,
    ) -> Result<Vec<Instance>, SweepError> {
        ids.map(|id| self.instance(id)).collect()
    }

    /// Every instance, in id order: for small plans and tests (it holds them all).
    pub fn all_instances(&self) -> Result<Vec<Instance>, SweepError> {
        self.instances(ids(0..self.len()))
    }

    /// [`SweepPlan::check`] of every instance.
    pub fn check_all(&self) -> Result<(), SweepError> {
        self.check(ids(0..self.len()), |_| Ok(()))
    }

    /// Checks instances `ids` before a run writes anything: each is built as
    /// [`SweepPlan::instance`] builds it, and `also` checks it further (e.g. against the
    /// engine). In parallel, holding one instance per thread; the fault of the lowest failing
    /// id is returned, so the message does not depend on the thread count.
    pub fn check(
        &self,
        ids: impl IndexedParallelIterator<Item = u64>,
        also: impl Fn(&Instance) -> Result<(), SweepError> + Sync,
    ) -> Result<(), SweepError> {
        ids.map(|id| self.instance(id).and_then(|i| also(&i)))
            .find_first(Result::is_err)
            .unwrap_or(Ok(()))
    }

    /// The ids of the plan's extreme instances, ascending: a product's corners (each axis at its
    /// first or last value; the first six axes' corners at most, the others at their first
    /// value), a zip's first and last instance, and for a hypercube the samples in the lowest
    /// and the highest stratum of each axis.
    pub fn extreme_ids(&self) -> Vec<u64> {
        self.space.extreme_ids()
    }

    /// The canonical text the hash is taken over (format 2: the module doc).
    pub fn canonical(&self) -> String {
        let models: Vec<&str> = self.models.iter().map(|m| m.name()).collect();
        let mut s = String::from("pantosweep plan v2\n");
        s.push_str(&format!("models={}\n", models.join(",")));
        s.push_str(&format!("precision={}\n", self.precision.name()));
        s.push_str(&format!("combine={}\n", self.combine.name()));
        s.push_str("base=");
        s.push_str(&canonical_params(&self.base));
        s.push('\n');
        self.space.canonical(&self.axes, &mut s);
        s
    }

    /// Saltelli's design of a `combine = "saltelli"` plan.
    pub fn saltelli(&self) -> Option<&Saltelli> {
        match &self.space {
            Space::Saltelli(d) => Some(d),
            _ => None,
        }
    }

    /// Morris's design of a `combine = "morris"` plan.
    pub fn morris(&self) -> Option<&Morris> {
        match &self.space {
            Space::Morris(d) => Some(d),
            _ => None,
        }
    }

    /// The plan with its range axes sampled by `combine` (`lhs`, `saltelli` or `morris`) with
    /// `samples` (base samples, or Morris trajectories) and the plan's own seed; the hash
    /// follows. A plan of listed values has no ranges to sample: the error says so, naming the
    /// sweep file's `combine`.
    pub fn resampled(&self, combine: Combine, samples: u64) -> Result<SweepPlan, SweepError> {
        let invalid = |value: String, reason: String| SweepError::Invalid {
            file: self.source.clone(),
            line: None,
            key: "combine".into(),
            value,
            reason,
        };
        let Some((_, ranges, _, seed)) = self.space.sampled() else {
            return Err(invalid(
                format!("{:?}", self.combine.name()),
                format!(
                    "{} needs the factors as `range = {{ min, max }}` axes (with combine = \"lhs\", \"saltelli\" or \"morris\"), not listed values",
                    combine.name()
                ),
            ));
        };
        let ranges = ranges.to_vec();
        let per_sample = match combine {
            Combine::Saltelli => ranges.len() as u64 + 2,
            Combine::Morris => ranges.len() as u64 + 1,
            _ => 1,
        };
        if samples
            .checked_mul(per_sample)
            .is_none_or(|n| n > MAX_INSTANCES)
        {
            return Err(SweepError::Invalid {
                file: self.source.clone(),
                line: None,
                key: "samples".into(),
                value: samples.to_string(),
                reason: format!(
                    "{} over {} factors would make more than {MAX_INSTANCES} runs",
                    combine.name(),
                    ranges.len()
                ),
            });
        }
        let space = match combine {
            Combine::Lhs => {
                Space::Lhs(sampling::LatinHypercube::new(ranges.clone(), samples, seed))
            }
            Combine::Saltelli => Space::Saltelli(Saltelli::new(&ranges, samples, seed)),
            Combine::Morris => Space::Morris(Morris::new(&ranges, samples, seed)),
            Combine::Product | Combine::Zip => unreachable!("a sampled combination"),
        };
        let mut plan = self.clone();
        plan.space = space;
        plan.combine = combine;
        plan.hash = hash_hex(&plan.canonical());
        Ok(plan)
    }

    /// Runs `model` only (it must be one of the plan's); the hash follows.
    pub fn with_model(&self, model: Model) -> SweepPlan {
        let mut plan = self.clone();
        plan.models = vec![model];
        plan.hash = hash_hex(&plan.canonical());
        plan
    }

    /// The full TOML text of the base parameters.
    pub fn base_toml(&self) -> String {
        toml::to_string(&self.base).expect("parameters serialise to TOML")
    }
}

/// The ids `range`, as a parallel iterator for [`SweepPlan::instances`] and [`SweepPlan::check`].
pub fn ids(range: std::ops::Range<u64>) -> impl IndexedParallelIterator<Item = u64> {
    (range.start as usize..range.end as usize)
        .into_par_iter()
        .map(|k| k as u64)
}

/// The ids in `list`, as a parallel iterator for [`SweepPlan::instances`].
pub fn ids_of(list: &[u64]) -> impl IndexedParallelIterator<Item = u64> + '_ {
    list.par_iter().copied()
}

fn hash_hex(text: &str) -> String {
    let digest = Sha256::digest(text.as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// `p` as the text a hash is taken over: its JSON, with a height profile named by its contents
/// (`sha256:…`), not by the path it was reached by (which depends on the working directory), so
/// that the same line hashes alike from anywhere.
pub fn canonical_params(p: &Params) -> String {
    let mut json = serde_json::to_value(p).expect("parameters serialise");
    if let Some(profile) = &p.catenary.profile_data {
        json["catenary"]["profile_file"] = format!("sha256:{}", profile.digest).into();
    }
    serde_json::to_string(&json).expect("parameters serialise")
}
