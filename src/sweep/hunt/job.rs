//! A hunt written to a hunt file ([`crate::output::hunt`]): the designs in batches, each
//! finished batch kept as a part file under `OUT.parts/hunt=<key>/` until the whole hunt is
//! merged into OUT, atomically, and the parts removed. The key ties the parts to the plan, the
//! search settings, the batching, the precision, the engine and the build, so that `resume`
//! keeps only parts this very hunt would write; the parts folder is held by the store's lock
//! ([`ShardLock`]) while the hunt runs, so two hunts cannot interleave their parts.

use super::{hunt_designs, HuntSpec};
use crate::engine::Engine;
use crate::output::hunt::{self, HuntRecord, HUNT_KEY_META, HUNT_META};
use crate::output::parquet::{ResultRow, ResultTable};
use crate::output::parts::write_err;
use crate::output::store::ShardLock;
use crate::output::summary::RunSummary;
use crate::output::OutputError;
use crate::sweep::plan::{ids, SweepPlan};
use crate::sweep::run::{git_revision, plan_metadata};
use crate::sweep::SweepError;
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};

/// One hunt to run into a file.
pub struct HuntJob<'a> {
    pub plan: &'a SweepPlan,
    pub engine: &'a Engine,
    pub spec: HuntSpec,
    /// The hunt file; it must not exist (a hunt file is written whole).
    pub out: PathBuf,
    /// Designs hunted together; each batch is one part file.
    pub batch: NonZeroUsize,
    /// Keep the complete part files of this hunt and hunt only the rest.
    pub resume: bool,
    /// When set (by a signal), the hunt stops before its next batch with
    /// [`SweepError::Interrupted`]; its complete parts stay for `resume`.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What a finished hunt did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HuntOutcome {
    pub designs: usize,
    /// Runs spent by the batches hunted now (not those resumed).
    pub runs: u64,
    pub batches: usize,
    /// Batches kept from an earlier run.
    pub resumed: usize,
}

/// A batch finished: its index, the batches in all, its designs, runs spent so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchDone {
    pub batch: usize,
    pub batches: usize,
    pub designs: usize,
    pub runs: u64,
}

impl HuntJob<'_> {
    /// The search settings as the hunt file's metadata records them (JSON).
    pub fn settings(&self) -> String {
        let mut settings = serde_json::json!({
            "speed_kmh": [self.spec.min_kmh, self.spec.max_kmh],
            "tolerance_kmh": self.spec.tolerance_kmh,
            "objective": self.spec.objective.name(),
        });
        // Left out for the default (the worst collector), so that earlier hunts' keys hold.
        if let Some(c) = self.spec.collector {
            settings["collector"] = c.into();
        }
        settings.to_string()
    }

    /// The hunt's key (8 hex digits): plan, settings, batching, precision, engine and build.
    pub fn key(&self) -> String {
        use sha2::{Digest, Sha256};
        let text = format!(
            "{}|{}|batch={}|precision={}|engine={}|adapter={}|version={}|git={}",
            self.plan.hash(),
            self.settings(),
            self.batch,
            self.plan.precision.name(),
            self.engine.name(),
            self.engine.adapter().unwrap_or_default(),
            env!("CARGO_PKG_VERSION"),
            git_revision()
        );
        let digest = Sha256::digest(text.as_bytes());
        digest.iter().take(4).map(|b| format!("{b:02x}")).collect()
    }

    /// `OUT.parts`, the folder of every hunt's parts for this OUT.
    pub fn parts_root(&self) -> PathBuf {
        PathBuf::from(format!("{}.parts", self.out.display()))
    }

    /// `OUT.parts/hunt=<key>`, this hunt's parts.
    pub fn parts_dir(&self) -> PathBuf {
        self.parts_dir_of(&self.key())
    }

    fn parts_dir_of(&self, key: &str) -> PathBuf {
        self.parts_root().join(format!("hunt={key}"))
    }

    /// Runs the hunt: every batch not kept from an earlier run, then the merge into OUT.
    /// `done` is told of each finished batch.
    pub fn run(&self, done: &dyn Fn(BatchDone)) -> Result<HuntOutcome, SweepError> {
        refuse_existing(&self.out)?;
        let key = self.key();
        let parts_dir = self.parts_dir_of(&key);
        if parts_dir.exists() && !self.resume {
            return Err(OutputError::Results {
                path: parts_dir,
                reason: "parts of an earlier run of this hunt: give --resume to keep them, or \
                         remove the folder"
                    .into(),
            }
            .into());
        }
        std::fs::create_dir_all(&parts_dir).map_err(|e| write_err(&parts_dir, e))?;
        let lock = ShardLock::acquire(&parts_dir)?;
        let mut metadata = plan_metadata(self.plan, self.engine);
        metadata.insert(HUNT_META.to_string(), self.settings());
        let n = self.plan.len() as usize;
        let batch = self.batch.get();
        let batches: Vec<std::ops::Range<usize>> = (0..n)
            .step_by(batch)
            .map(|a| a..(a + batch).min(n))
            .collect();
        let (mut runs, mut resumed) = (0u64, 0usize);
        let mut parts = Vec::with_capacity(batches.len());
        for (k, designs) in batches.iter().enumerate() {
            let part = parts_dir.join(format!("part-{k:05}.parquet"));
            parts.push(part.clone());
            if self.resume && hunt::part_is_complete(&part, &key) {
                resumed += 1;
                continue;
            }
            let stopping = self
                .stop
                .as_ref()
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst));
            if stopping {
                return Err(SweepError::Interrupted {
                    shard_dir: parts_dir,
                    parts_left: batches.len() - k,
                });
            }
            let records = self.hunt_batch(designs.clone())?;
            runs += records.iter().map(|r| r.runs).sum::<u64>();
            let mut part_meta = metadata.clone();
            part_meta.insert(HUNT_KEY_META.to_string(), key.clone());
            let table = ResultTable {
                axes: self.plan.axes.clone(),
                rows: Vec::new(),
                metadata: part_meta,
            };
            hunt::write(&part, &table, &records)?;
            done(BatchDone {
                batch: k,
                batches: batches.len(),
                designs: records.len(),
                runs,
            });
        }
        refuse_existing(&self.out)?; // again: another process may have written it meanwhile
        hunt::merge_parts(&parts, &self.out, &metadata)?;
        drop(lock);
        std::fs::remove_dir_all(&parts_dir).map_err(|e| write_err(&parts_dir, e))?;
        let _ = std::fs::remove_dir(self.parts_root()); // only when no other hunt's parts are there
        Ok(HuntOutcome {
            designs: n,
            runs,
            batches: batches.len(),
            resumed,
        })
    }

    /// The hunt file's records of the designs `designs` (ids of the plan).
    fn hunt_batch(&self, designs: std::ops::Range<usize>) -> Result<Vec<HuntRecord>, SweepError> {
        let instances = self
            .plan
            .instances(ids(designs.start as u64..designs.end as u64))?;
        let rows = hunt_designs(self.plan, &instances, self.engine, &self.spec, &|_| {})?;
        Ok(rows
            .iter()
            .zip(&instances)
            .map(|(h, inst)| {
                HuntRecord {
                    row: ResultRow {
                        instance_id: inst.id,
                        values: inst.values.clone(),
                        // The collector the hunt scored: the worst of a train, or the one asked.
                        summary: RunSummary::per_collector(
                            "linear",
                            h.found.speed_kmh,
                            &h.result,
                            // The collector's modes do not depend on the speed.
                            &inst.model.modes_hz(),
                        )
                        .swap_remove(self.spec.scored(&h.result).0),
                    },
                    objective: self.spec.objective.name().to_string(),
                    critical_speed_kmh: h.found.speed_kmh,
                    excitation: h.excitation.clone(),
                    runs: h.found.runs,
                }
            })
            .collect())
    }
}

fn refuse_existing(out: &Path) -> Result<(), SweepError> {
    if out.exists() {
        return Err(OutputError::Results {
            path: out.to_path_buf(),
            reason: "exists; remove it first (a hunt file is written whole)".into(),
        }
        .into());
    }
    Ok(())
}
