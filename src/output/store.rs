//! The results store: where a sweep's results lie on disk, what is already there, and how parts
//! become one file. The runner (`sweep::run`) opens a [`Store`] once, asks [`Store::is_done`]
//! for each chunk, hands each chunk it runs to [`Store::write_part`] once, and ends with
//! [`Store::finish`]; `pantosweep merge` is [`merge`]. Reading a set of parts, and the checks it
//! shares with the merge, are [`super::parts`].
//!
//! # Layout
//!
//! `--out` names either a result file or a folder:
//!
//! - `--out results/ds.parquet`: part files go under `results/ds.parts/`; an unsharded run
//!   (shard 0/1) then merges them into `results/ds.parquet` and removes them. A sharded run
//!   leaves its parts for `pantosweep merge results/ds.parts --out results/ds.parquet`.
//! - `--out results/ds` (anything not ending in `.parquet`): part files go under
//!   `results/ds/` and stay there, a hive-partitioned dataset; no merged file.
//!
//! Under the parts folder:
//!
//! ```text
//! plan=<first 8 hex digits of the plan hash>/shard=<I>-of-<N>/part-<chunk, 5 digits>.parquet
//! ```
//!
//! Shard I's instances (id % N == I, in id order) are cut into chunks of the plan's
//! `chunk_size` instances; chunk c is `part-c`, holding every model's row for its instances,
//! sorted by instance id then model. A part is written to a hidden temporary name
//! (`.part-00003.parquet.tmp-HOST-PID-TAG`) and renamed when complete, so a visible part is always a
//! whole one. `--resume` keeps the parts that exist (after checking that their metadata names
//! this plan, shard and chunk) and runs the others; without `--resume`, existing results are
//! an error rather than overwritten. polars (`pl.scan_parquet("results/ds.parts/**/*.parquet",
//! hive_partitioning=True)`) and DuckDB (`read_parquet('results/ds.parts/**/*.parquet',
//! hive_partitioning = true)`) read the parts folder directly; `plan` and `shard` then appear as
//! columns.
//!
//! The store knows nothing of sweep plans: the runner tells it what it needs as plain data, a
//! [`StoreSpec`].

pub use super::merge::{merge, merge_builds, MergeOutcome};
use super::parquet::{self, meta, ResultRow, ResultTable};
use super::parts::{check_same_build, write_err};
pub use super::parts::{concat, part_files, read_results};
use super::OutputError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where a run writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// The merged result file, in `.parquet` mode.
    pub merged: Option<PathBuf>,
    /// The folder that holds `plan=…/shard=…/part-….parquet`.
    pub parts_root: PathBuf,
}

impl Layout {
    /// The layout for `--out PATH` (see the module docs).
    pub fn for_out(out: &Path) -> Layout {
        if out.extension().is_some_and(|e| e == "parquet") {
            Layout {
                merged: Some(out.to_path_buf()),
                parts_root: out.with_extension("parts"),
            }
        } else {
            Layout {
                merged: None,
                parts_root: out.to_path_buf(),
            }
        }
    }

    /// `PARTS/plan=<hash8>`, for the plan of hash `plan_hash` (64 hex digits; the folder takes
    /// the first 8).
    pub fn plan_dir(&self, plan_hash: &str) -> PathBuf {
        self.parts_root
            .join(format!("plan={}", crate::record::hash8(plan_hash)))
    }

    /// `PARTS/plan=<hash8>/shard=I-of-N`.
    pub fn shard_dir(&self, plan_hash: &str, shard: ShardId) -> PathBuf {
        self.plan_dir(plan_hash).join(shard.dir_name())
    }

    /// The part file of chunk `chunk`.
    pub fn part_path(&self, plan_hash: &str, shard: ShardId, chunk: usize) -> PathBuf {
        self.shard_dir(plan_hash, shard)
            .join(format!("part-{chunk:05}.parquet"))
    }
}

/// Shard `index` of `count` (0-based), as the store names and labels it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ShardId {
    pub index: u64,
    pub count: u64,
}

impl ShardId {
    /// The hive-style folder name, `shard=I-of-N`.
    pub fn dir_name(self) -> String {
        format!("shard={}-of-{}", self.index, self.count)
    }

    /// `I/N`, the part files' [`meta::SHARD`].
    pub fn label(self) -> String {
        format!("{}/{}", self.index, self.count)
    }
}

/// What the store must know of a run, as plain data.
#[derive(Debug, Clone, PartialEq)]
pub struct StoreSpec {
    /// The plan hash, 64 hex digits.
    pub plan_hash: String,
    /// The shard this run writes.
    pub shard: ShardId,
    /// Instances per chunk (recorded in, and checked against, each part's metadata).
    pub chunk_size: usize,
    /// Rows of each of this shard's chunks, in chunk order: what a complete part holds.
    pub chunk_rows: Vec<usize>,
    /// The swept keys: the value columns of every row, in order.
    pub axes: Vec<String>,
    /// The metadata every file of the plan carries; the store sets [`meta::PLAN_HASH`],
    /// [`meta::AXES`], [`meta::SHARD`], [`meta::CHUNK_SIZE`] from the fields above and, per
    /// part, [`meta::CHUNK`].
    pub metadata: BTreeMap<String, String>,
    /// Keep parts written by another build (crate version or git revision) on `--resume`;
    /// without it they are refused.
    pub allow_mixed_builds: bool,
}

/// What a run stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StoreOutcome {
    pub parts_written: usize,
    /// Parts found complete on `--resume` and kept.
    pub parts_skipped: usize,
    /// The folder of this shard's parts (removed after a merge).
    pub shard_dir: PathBuf,
    /// The merged file, when one was written (or found complete).
    pub merged: Option<PathBuf>,
    /// `--resume` found the merged result already complete.
    pub already_complete: bool,
}

/// One run's results on disk: opened once (every check on existing results happens there),
/// written a part at a time, finished once.
#[derive(Debug)]
pub struct Store {
    layout: Layout,
    spec: StoreSpec,
    /// The merged file this run ends with (unsharded, `.parquet` mode).
    merged: Option<PathBuf>,
    /// Whether chunk c has a complete part.
    done: Vec<bool>,
    written: usize,
    skipped: usize,
    /// `--resume` found the merged file complete: nothing to write.
    complete: bool,
    /// The shard folder's lock, held while the store is open ([`ShardLock`]).
    _lock: Option<ShardLock>,
}

/// The advisory lock of one shard folder (`.lock` in it, an OS file lock that the system drops
/// when its process ends, however it ends): two runs writing one shard, such as a requeued Slurm
/// task overlapping its predecessor, cannot interleave. The file names its holder (host, PID,
/// start time) for the other's error message.
#[derive(Debug)]
pub struct ShardLock {
    _file: std::fs::File,
}

/// The lock file's name in a shard folder.
pub const LOCK_FILE: &str = ".lock";

impl ShardLock {
    /// Takes the lock of `dir` (which must exist), or fails naming the holder.
    pub fn acquire(dir: &Path) -> Result<ShardLock, OutputError> {
        use std::io::{Read, Seek, Write};
        let path = dir.join(LOCK_FILE);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| write_err(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::Error(e)) if lock_unsupported(&e) => {
                // A file system without locks (Lustre mounted without flock): the run goes on
                // unprotected, saying so.
                eprintln!(
                    "pantosweep: warning: {}: this file system has no file locks ({e}); two runs \
                     on one shard folder would not be kept apart",
                    path.display()
                );
                return Ok(ShardLock { _file: file });
            }
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(OutputError::Results {
                    path: dir.to_path_buf(),
                    reason: format!(
                        "another run is writing this shard ({}): wait for it to end, or stop it",
                        if holder.is_empty() {
                            "holder unknown"
                        } else {
                            holder
                        }
                    ),
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(write_err(&path, e)),
        }
        let w = super::Writer::this_process();
        let since = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let note = format!("host {}, pid {}, since unix time {since}", w.host, w.pid);
        let written = file
            .set_len(0)
            .and_then(|_| file.rewind())
            .and_then(|_| file.write_all(note.as_bytes()))
            .and_then(|_| file.flush());
        written.map_err(|e| write_err(&path, e))?;
        // A run that finished and unlinked the file after we opened it leaves us holding an
        // orphan: take the lock again on the file the folder now has.
        use std::os::unix::fs::MetadataExt;
        let same = match (file.metadata(), std::fs::metadata(&path)) {
            (Ok(held), Ok(now)) => held.ino() == now.ino() && held.dev() == now.dev(),
            _ => false,
        };
        if !same {
            std::fs::create_dir_all(dir).map_err(|e| write_err(dir, e))?;
            return ShardLock::acquire(dir);
        }
        Ok(ShardLock { _file: file })
    }
}

/// Whether a lock error says the file system has no locks at all.
fn lock_unsupported(e: &std::io::Error) -> bool {
    // ENOSYS 38, EOPNOTSUPP 95, ENOLCK 37 (Linux).
    matches!(e.raw_os_error(), Some(38) | Some(95) | Some(37))
        || e.kind() == std::io::ErrorKind::Unsupported
}

impl Store {
    /// Opens the store of `spec`'s shard under `layout`.
    ///
    /// Refuses existing results unless `resume`; with `resume`, a merged file must hold this
    /// plan (it then completes the run: every chunk [`is_done`](Store::is_done) and nothing is
    /// written) and every existing part must be this plan's, shard's and chunk's, with the
    /// chunk's rows. All of these checks happen before anything is written; then the shard's
    /// folder is made and temporaries a killed run left in it are removed.
    pub fn open(layout: &Layout, spec: StoreSpec, resume: bool) -> Result<Store, OutputError> {
        let merged = layout.merged.clone().filter(|_| spec.shard.count == 1);
        let mut store = Store {
            layout: layout.clone(),
            done: vec![false; spec.chunk_rows.len()],
            merged,
            written: 0,
            skipped: 0,
            complete: false,
            spec,
            _lock: None,
        };
        store.spec.metadata.extend([
            (meta::PLAN_HASH.to_string(), store.spec.plan_hash.clone()),
            (meta::SHARD.to_string(), store.spec.shard.label()),
            (
                meta::CHUNK_SIZE.to_string(),
                store.spec.chunk_size.to_string(),
            ),
            (
                meta::AXES.to_string(),
                serde_json::to_string(&store.spec.axes).expect("strings serialise"),
            ),
        ]);
        if store.check_merged(resume)? {
            store.complete = true;
            store.done.fill(true);
            return Ok(store);
        }
        let shard_dir = store.shard_dir();
        // Locked before anything in the folder is read or removed.
        std::fs::create_dir_all(&shard_dir).map_err(|e| write_err(&shard_dir, e))?;
        store._lock = Some(ShardLock::acquire(&shard_dir)?);
        // Another run may have completed the plan while we waited for the folder.
        if store.check_merged(resume)? {
            store.complete = true;
            store.done.fill(true);
            return Ok(store);
        }
        if !resume && has_parts(&shard_dir) {
            return Err(OutputError::Results {
                path: shard_dir,
                reason: "holds results of an earlier run of this plan: pass --resume to complete it, or remove the folder".into(),
            });
        }
        for c in 0..store.done.len() {
            let path = store.part_path(c);
            if resume && path.exists() {
                store.check_part(&path, c)?;
                store.done[c] = true;
                store.skipped += 1;
            }
        }
        std::fs::create_dir_all(&shard_dir).map_err(|e| write_err(&shard_dir, e))?;
        remove_stale_temporaries(&shard_dir, ".part-");
        Ok(store)
    }

    /// Whether the merged file exists and (with `resume`) is this plan's: `Ok(true)` completes
    /// the run.
    fn check_merged(&self, resume: bool) -> Result<bool, OutputError> {
        let Some(m) = self.merged.as_ref().filter(|m| m.exists()) else {
            return Ok(false);
        };
        if !resume {
            return Err(OutputError::Results {
                path: m.clone(),
                reason: "exists: pass --resume to keep it (when it is this plan's), or remove it"
                    .into(),
            });
        }
        let md = parquet::read_metadata(m)?;
        let theirs = md
            .get(meta::PLAN_HASH)
            .map(String::as_str)
            .unwrap_or("(none)");
        if theirs != self.spec.plan_hash {
            return Err(OutputError::Results {
                path: m.clone(),
                reason: format!(
                    "holds plan {}, not this plan {}: choose another --out or remove it",
                    crate::record::hash8(theirs),
                    crate::record::hash8(&self.spec.plan_hash)
                ),
            });
        }
        Ok(true)
    }

    /// Checks that an existing part is the one this run would write.
    fn check_part(&self, path: &Path, chunk: usize) -> Result<(), OutputError> {
        let md = parquet::read_metadata(path)?;
        let expect = [
            (meta::PLAN_HASH, self.spec.plan_hash.clone()),
            (meta::SHARD, self.spec.shard.label()),
            (meta::CHUNK, chunk.to_string()),
            (meta::CHUNK_SIZE, self.spec.chunk_size.to_string()),
        ];
        for (key, want) in expect {
            let got = md.get(key).map(String::as_str).unwrap_or("(missing)");
            if got != want {
                return Err(OutputError::Results {
                    path: path.to_path_buf(),
                    reason: format!("metadata {key} is {got}, this run writes {want}: remove the part (or its folder) to rerun it"),
                });
            }
        }
        if !self.spec.allow_mixed_builds {
            check_same_build(path, &md, &self.spec.metadata)?;
        }
        let rows = self.spec.chunk_rows[chunk];
        let n = parquet::read_num_rows(path)?;
        if n != rows {
            return Err(OutputError::Results {
                path: path.to_path_buf(),
                reason: format!("has {n} rows, this chunk has {rows}: remove it to rerun it"),
            });
        }
        Ok(())
    }

    /// The number of chunks of this shard.
    pub fn chunks(&self) -> usize {
        self.done.len()
    }

    /// Whether chunk `chunk` has a complete part (kept on `--resume`, or written by this run),
    /// or the merged file was found complete.
    pub fn is_done(&self, chunk: usize) -> bool {
        self.done[chunk]
    }

    /// The folder of this shard's parts.
    pub fn shard_dir(&self) -> PathBuf {
        self.layout.shard_dir(&self.spec.plan_hash, self.spec.shard)
    }

    /// The part file of chunk `chunk`.
    pub fn part_path(&self, chunk: usize) -> PathBuf {
        self.layout
            .part_path(&self.spec.plan_hash, self.spec.shard, chunk)
    }

    /// Writes chunk `chunk`'s rows (sorted by instance id, then model) as its part, atomically:
    /// a temporary beside it (named with this process's id, so another process's temporary is
    /// left alone) renamed over it when complete.
    ///
    /// # Panics
    /// When `rows` is not the chunk's row count of [`StoreSpec::chunk_rows`], or the chunk
    /// does not exist: the runner's mistake, which would leave a part that `--resume` refuses.
    pub fn write_part(&mut self, chunk: usize, rows: Vec<ResultRow>) -> Result<(), OutputError> {
        assert_eq!(
            rows.len(),
            self.spec.chunk_rows[chunk],
            "chunk {chunk}: rows handed to the store"
        );
        assert!(!self.complete, "the merged result is already complete");
        let mut metadata = self.spec.metadata.clone();
        metadata.insert(meta::CHUNK.into(), chunk.to_string());
        let table = ResultTable {
            axes: self.spec.axes.clone(),
            rows,
            metadata,
        };
        table.write(&self.part_path(chunk))?;
        if !self.done[chunk] {
            self.done[chunk] = true;
            self.written += 1;
        }
        Ok(())
    }

    /// Ends the run: unsharded in `.parquet` mode, merges the parts into the result file and
    /// removes them (the merged file supersedes them); otherwise leaves the parts.
    pub fn finish(self) -> Result<StoreOutcome, OutputError> {
        let shard_dir = self.shard_dir();
        let mut outcome = StoreOutcome {
            parts_written: self.written,
            parts_skipped: self.skipped,
            shard_dir: shard_dir.clone(),
            merged: None,
            already_complete: self.complete,
        };
        let Some(m) = self.merged else {
            return Ok(outcome);
        };
        if !self.complete {
            if let Some(parent) = m.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent).map_err(|e| write_err(parent, e))?;
                let name = m
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                remove_stale_temporaries(parent, &format!(".{name}.tmp-"));
            }
            super::merge::merge_builds(&shard_dir, &m, self.spec.allow_mixed_builds)?;
            for f in part_files(&shard_dir)? {
                let _ = std::fs::remove_file(f);
            }
            // Unlinked while still held: no other run can take the folder in between.
            let _ = std::fs::remove_file(shard_dir.join(LOCK_FILE));
            let _ = std::fs::remove_dir(&shard_dir);
            let _ = std::fs::remove_dir(self.layout.plan_dir(&self.spec.plan_hash));
            let _ = std::fs::remove_dir(&self.layout.parts_root);
        }
        outcome.merged = Some(m);
        Ok(outcome)
    }
}

fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name.contains(".tmp-")
}

/// A temporary file older than this is stale whoever wrote it: no part takes this long to write.
pub const STALE_TEMPORARY_AGE: std::time::Duration = std::time::Duration::from_secs(6 * 3600);

/// Removes the temporary files a killed run left in `dir` (those of [`write_atomically`]):
/// those whose writer is gone ([`super::Writer::is_gone`]: a process of this host that no
/// longer runs) and those older than [`STALE_TEMPORARY_AGE`]. A live writer's temporary, here
/// or on another node of a shared file system, is left alone.
///
/// [`write_atomically`]: super::write_atomically
fn remove_stale_temporaries(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !(is_temporary(&name) && name.starts_with(prefix)) {
            continue;
        }
        let gone = super::Writer::of_temporary(&name).is_some_and(|w| w.is_gone());
        let old = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > STALE_TEMPORARY_AGE);
        if gone || old {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

fn has_parts(dir: &Path) -> bool {
    part_files(dir).map(|f| !f.is_empty()).unwrap_or(false)
}
