//! `fit --resume`: every batch a fit evaluates, written as it completes, so that a killed fit
//! continues from its complete batches.
//!
//! The journal of a fit whose evaluations go to `OUT.parquet` is the folder
//! `OUT.parts/fit=<hash8>/` (the store's layout, [`Layout::plan_dir`]'s sibling), locked while a
//! fit writes it ([`ShardLock`]), with one file `batch-NNNNN.json` per batch: the batch's points
//! and their residuals, as the bits of each f64 (exact, NaN included). The hash is taken over
//! the fit file, the base parameters it builds on (a height profile by its contents), the engine
//! and the precision, so that a journal is only ever replayed into the fit that wrote it.
//!
//! The search is deterministic in its seed and its objective's values, so a resumed fit asks
//! for the recorded batches again, in order: each is answered from its file (after checking that
//! the points are the recorded ones, bit for bit) and the engine runs from the first missing
//! batch on. The result is the uninterrupted fit's. The folder is removed once the fit's files
//! are written.

use crate::output::store::{Layout, ShardLock};
use crate::output::OutputError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One recorded batch (the file's shape).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Batch {
    /// The fit's hash (64 hex digits).
    fit: String,
    /// The batch's index in the fit, from 0.
    batch: usize,
    /// Each point's coordinates in the unit box, as f64 bits.
    points: Vec<Vec<u64>>,
    /// Each point's residuals, one per target, as f64 bits.
    residuals: Vec<Vec<u64>>,
}

/// The journal of one fit (see the module doc).
#[derive(Debug)]
pub struct Journal {
    dir: PathBuf,
    hash: String,
    /// The batches recorded by earlier runs, in order (only with `--resume`).
    recorded: Vec<Batch>,
    /// The next batch's index.
    next: usize,
    /// How many batches were answered from the journal.
    replayed: usize,
    _lock: ShardLock,
}

impl Journal {
    /// The journal folder of a fit whose evaluations go to `out`, for the fit of hash `hash`.
    pub fn dir_for(out: &Path, hash: &str) -> PathBuf {
        let root = Layout::for_out(out).parts_root;
        root.join(format!("fit={}", crate::record::hash8(hash)))
    }

    /// Opens (and locks) the journal of the fit `hash` whose evaluations go to `out`. An
    /// existing journal is refused unless `resume`; with `resume`, its batches are read and
    /// checked (each must be this fit's, and they must be batches 0, 1, … with no gap) before
    /// anything runs.
    pub fn open(out: &Path, hash: &str, resume: bool) -> Result<Journal, OutputError> {
        let dir = Self::dir_for(out, hash);
        std::fs::create_dir_all(&dir).map_err(|e| OutputError::Write {
            path: dir.clone(),
            message: format!("cannot create the fit's journal folder: {e}"),
        })?;
        let lock = ShardLock::acquire(&dir)?;
        let files = batch_files(&dir)?;
        if !resume && !files.is_empty() {
            return Err(OutputError::Results {
                path: dir,
                reason: format!(
                    "holds {} batches of an earlier run of this fit: pass --resume to continue \
                     it, or remove the folder",
                    files.len()
                ),
            });
        }
        let mut recorded = Vec::with_capacity(files.len());
        for (k, path) in files.iter().enumerate() {
            let text = std::fs::read_to_string(path).map_err(|source| OutputError::Io {
                path: path.clone(),
                source,
            })?;
            let bad = |reason: String| OutputError::Results {
                path: path.clone(),
                reason: format!("{reason}: remove the journal folder to start the fit again"),
            };
            let batch: Batch = serde_json::from_str(&text)
                .map_err(|e| bad(format!("not a batch of a fit's journal ({e})")))?;
            if batch.fit != hash {
                return Err(bad(format!(
                    "a batch of another fit (hash {}, this fit's is {hash})",
                    batch.fit
                )));
            }
            if batch.batch != k || batch.points.len() != batch.residuals.len() {
                return Err(bad(format!(
                    "batch {} where batch {k} belongs, or its points and residuals differ in \
                     number",
                    batch.batch
                )));
            }
            recorded.push(batch);
        }
        // Temporaries that a killed run left behind.
        if let Ok(entries) = std::fs::read_dir(&dir) {
            for e in entries.flatten() {
                let name = e.file_name();
                if name.to_string_lossy().contains(".tmp") {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        Ok(Journal {
            dir,
            hash: hash.to_string(),
            recorded,
            next: 0,
            replayed: 0,
            _lock: lock,
        })
    }

    /// The residuals of the next batch, `points`, if an earlier run recorded it; an error when
    /// it recorded other points (the search went another way: the build changed its
    /// arithmetic).
    pub fn replay(&mut self, points: &[Vec<f64>]) -> Result<Option<Vec<Vec<f64>>>, OutputError> {
        let Some(batch) = self.recorded.get(self.next) else {
            return Ok(None);
        };
        if batch.points != bits(points) {
            return Err(OutputError::Results {
                path: self.batch_path(self.next),
                reason: "the resumed fit asks for other points than this batch holds (the build \
                         differs from the one that wrote it): remove the journal folder to start \
                         the fit again"
                    .into(),
            });
        }
        let residuals = batch
            .residuals
            .iter()
            .map(|r| r.iter().map(|&b| f64::from_bits(b)).collect())
            .collect();
        self.next += 1;
        self.replayed += 1;
        Ok(Some(residuals))
    }

    /// Records the next batch, `points` and their `residuals`, atomically.
    pub fn record(
        &mut self,
        points: &[Vec<f64>],
        residuals: &[Vec<f64>],
    ) -> Result<(), OutputError> {
        let batch = Batch {
            fit: self.hash.clone(),
            batch: self.next,
            points: bits(points),
            residuals: bits(residuals),
        };
        let path = self.batch_path(self.next);
        let text = serde_json::to_string(&batch).expect("a batch serialises");
        crate::output::write_atomically(&path, |f| std::io::Write::write_all(f, text.as_bytes()))
            .map_err(|e| OutputError::Write {
            path: path.clone(),
            message: e.to_string(),
        })?;
        self.next += 1;
        Ok(())
    }

    /// How many batches were answered from the journal, and how many it held.
    pub fn replayed(&self) -> (usize, usize) {
        (self.replayed, self.recorded.len())
    }

    /// The journal's folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The journals of other fits (`fit=…` folders beside this one) to the same output.
    pub fn others(&self) -> Vec<PathBuf> {
        let Some(root) = self.dir.parent() else {
            return Vec::new();
        };
        let Ok(entries) = std::fs::read_dir(root) else {
            return Vec::new();
        };
        let mut out: Vec<PathBuf> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                *p != self.dir
                    && p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("fit="))
            })
            .collect();
        out.sort();
        out
    }

    /// Removes the journal (the fit's files are written, or it ended in an error that a rerun
    /// would meet again), and the parts folder above it if that is left empty. Its batches are
    /// removed while the lock is held.
    pub fn finish(self) -> Result<(), OutputError> {
        let remove_err = |path: &Path, e: std::io::Error| OutputError::Write {
            path: path.to_path_buf(),
            message: format!("cannot remove the fit's journal: {e}"),
        };
        for path in batch_files(&self.dir)? {
            std::fs::remove_file(&path).map_err(|e| remove_err(&path, e))?;
        }
        let dir = self.dir.clone();
        drop(self);
        std::fs::remove_dir_all(&dir).map_err(|e| remove_err(&dir, e))?;
        if let Some(root) = dir.parent() {
            let _ = std::fs::remove_dir(root); // only if empty
        }
        Ok(())
    }

    fn batch_path(&self, k: usize) -> PathBuf {
        self.dir.join(format!("batch-{k:05}.json"))
    }
}

/// The batch files of a journal folder, by their batch index.
fn batch_files(dir: &Path) -> Result<Vec<PathBuf>, OutputError> {
    let entries = std::fs::read_dir(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files: Vec<(u64, PathBuf)> = entries
        .flatten()
        .map(|e| e.path())
        .filter_map(|p| {
            let name = p.file_name()?.to_string_lossy().into_owned();
            let index = name
                .strip_prefix("batch-")?
                .strip_suffix(".json")?
                .parse()
                .ok()?;
            Some((index, p))
        })
        .collect();
    files.sort();
    Ok(files.into_iter().map(|(_, p)| p).collect())
}

fn bits(values: &[Vec<f64>]) -> Vec<Vec<u64>> {
    values
        .iter()
        .map(|v| v.iter().map(|x| x.to_bits()).collect())
        .collect()
}
