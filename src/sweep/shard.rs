//! Shards: a stable slice of a plan for one process of a cluster job.
//!
//! `--shard I/N` is **0-based**: I runs from 0 to N − 1, as `SLURM_ARRAY_TASK_ID` does for
//! `#SBATCH --array=0-(N-1)` and Kubernetes' `JOB_COMPLETION_INDEX` does for an Indexed Job.
//! Shard I owns the instances whose id satisfies `id % N == I` (strided: every shard gets a
//! share of every part of the expansion, so shards take about the same time even where the cost
//! varies along an axis), with all of their models.
//!
//! Without `--shard`, the shard comes from the environment, first match wins:
//! 1. Slurm job arrays: `SLURM_ARRAY_TASK_ID` and `SLURM_ARRAY_TASK_COUNT`, made 0-based with
//!    `SLURM_ARRAY_TASK_MIN` and `SLURM_ARRAY_TASK_STEP` when set, so `--array=1-4` and
//!    `--array=0-30:10` work too;
//! 2. Kubernetes Indexed Jobs: `JOB_COMPLETION_INDEX` with the count in
//!    `PANTOSWEEP_SHARD_COUNT` (set it to the Job's `completions`; Kubernetes has no variable
//!    for it);
//! 3. otherwise the whole plan, `0/1`.

use super::SweepError;
use crate::output::store::ShardId;

/// One slice of a plan: shard `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shard {
    /// 0-based.
    pub index: u64,
    pub count: u64,
}

impl Shard {
    /// The whole plan.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` (0-based I < N); `origin` names where the text came from.
    pub fn parse(text: &str, origin: &str) -> Result<Shard, SweepError> {
        let err = |reason: &str| SweepError::Shard {
            origin: origin.to_string(),
            value: text.to_string(),
            reason: reason.to_string(),
        };
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| err("expected I/N, e.g. 0/4 (0-based: I from 0 to N − 1)"))?;
        let index: u64 = i
            .trim()
            .parse()
            .map_err(|_| err("I must be an integer ≥ 0"))?;
        let count: u64 = n
            .trim()
            .parse()
            .map_err(|_| err("N must be an integer ≥ 1"))?;
        Shard::new(index, count).map_err(|reason| err(&reason))
    }

    /// Checks 0 ≤ index < count.
    pub fn new(index: u64, count: u64) -> Result<Shard, String> {
        if count == 0 {
            return Err("N must be ≥ 1".into());
        }
        if index >= count {
            return Err(format!(
                "shard index {index} is out of range: shards are 0-based, from 0 to {}",
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }

    /// `--shard` if given, else the environment (see the module docs), else the whole plan.
    pub fn resolve(cli: Option<&str>) -> Result<Shard, SweepError> {
        match cli {
            Some(text) => Shard::parse(text, "--shard"),
            None => Ok(Shard::from_env(|k| std::env::var(k).ok())?.unwrap_or(Shard::ALL)),
        }
    }

    /// The shard the environment gives, through `var` (a lookup of environment variables).
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, SweepError> {
        let int = |name: &str| -> Result<Option<u64>, SweepError> {
            match var(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse::<u64>()
                    .map(Some)
                    .map_err(|_| SweepError::Shard {
                        origin: name.to_string(),
                        value: v.clone(),
                        reason: "expected an integer ≥ 0".into(),
                    }),
            }
        };
        if let Some(id) = int("SLURM_ARRAY_TASK_ID")? {
            let count = int("SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| SweepError::Shard {
                origin: "SLURM_ARRAY_TASK_ID".into(),
                value: id.to_string(),
                reason: "SLURM_ARRAY_TASK_COUNT is not set: pass --shard I/N".into(),
            })?;
            let min = int("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = int("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            let index = id.checked_sub(min).map(|d| d / step).unwrap_or(u64::MAX);
            return Shard::new(index, count)
                .map(Some)
                .map_err(|reason| SweepError::Shard {
                    origin: "SLURM_ARRAY_TASK_ID".into(),
                    value: format!(
                        "{id} (SLURM_ARRAY_TASK_COUNT = {count}, MIN = {min}, STEP = {step})"
                    ),
                    reason,
                });
        }
        if let Some(index) = int("JOB_COMPLETION_INDEX")? {
            let count = int("PANTOSWEEP_SHARD_COUNT")?.ok_or_else(|| SweepError::Shard {
                origin: "JOB_COMPLETION_INDEX".into(),
                value: index.to_string(),
                reason: "set PANTOSWEEP_SHARD_COUNT to the Job's completions, or pass --shard I/N"
                    .into(),
            })?;
            return Shard::new(index, count)
                .map(Some)
                .map_err(|reason| SweepError::Shard {
                    origin: "JOB_COMPLETION_INDEX".into(),
                    value: format!("{index} (PANTOSWEEP_SHARD_COUNT = {count})"),
                    reason,
                });
        }
        Ok(None)
    }

    /// Whether this shard runs instance `id`.
    pub fn owns(&self, id: u64) -> bool {
        id % self.count == self.index
    }

    /// This shard's instance ids in a plan of `instances` instances, in id order: computed,
    /// not listed, so a shard of a plan of 10⁷ costs nothing to find.
    pub fn ids(&self, instances: u64) -> ShardIds {
        ShardIds {
            first: self.index,
            step: self.count,
            len: instances.saturating_sub(self.index).div_ceil(self.count),
        }
    }

    /// The shard as the results store names it.
    pub fn id(&self) -> ShardId {
        ShardId {
            index: self.index,
            count: self.count,
        }
    }

    /// The hive-style folder name, `shard=I-of-N` (the store's [`ShardId::dir_name`]).
    pub fn dir_name(&self) -> String {
        self.id().dir_name()
    }

    /// `I/N` (the store's [`ShardId::label`]).
    pub fn label(&self) -> String {
        self.id().label()
    }
}

/// The ids one shard runs: `first`, `first + step`, … (`len` of them), in id order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardIds {
    first: u64,
    step: u64,
    len: u64,
}

impl ShardIds {
    /// How many ids the shard runs.
    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The shard's `k`-th id (k < len).
    pub fn get(&self, k: u64) -> u64 {
        self.first + k * self.step
    }

    /// The ids, in order, as a parallel iterator ([`crate::sweep::plan::SweepPlan::check`]).
    pub fn par_iter(&self) -> impl rayon::iter::IndexedParallelIterator<Item = u64> {
        use rayon::prelude::*;
        let ids = *self;
        (0..self.len as usize)
            .into_par_iter()
            .map(move |k| ids.get(k as u64))
    }

    /// The ids of chunk `c` when the shard is cut into chunks of `size` ids.
    pub fn chunk(&self, c: usize, size: usize) -> ShardIds {
        let start = (c as u64 * size as u64).min(self.len);
        ShardIds {
            first: self.get(start),
            step: self.step,
            len: (self.len - start).min(size as u64),
        }
    }

    /// The number of chunks of `size` ids.
    pub fn chunks(&self, size: usize) -> usize {
        self.len.div_ceil(size as u64) as usize
    }

    /// The ids, in order.
    pub fn iter(&self) -> impl Iterator<Item = u64> {
        let ids = *self;
        (0..self.len).map(move |k| ids.get(k))
    }
}
