//! Running a plan: chunks of instances on the selected engine, streamed to Parquet part files
//! that are each written atomically, so a killed run can be resumed; and `merge`.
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
//! (`.part-00003.parquet.tmp-PID`) and renamed when complete, so a visible part is always a
//! whole one. `--resume` keeps the parts that exist (after checking that their metadata names
//! this plan, shard and chunk) and runs the others; without `--resume`, existing results are
//! an error rather than overwritten. polars (`pl.scan_parquet("results/ds.parts/**/*.parquet",
//! hive_partitioning=True)`) and DuckDB (`read_parquet('results/ds.parts/**/*.parquet',
//! hive_partitioning = true)`) read the parts folder directly; `plan` and `shard` then appear as
//! columns.

use super::plan::{Instance, Model, SweepPlan};
use super::shard::Shard;
use super::SweepError;
use crate::engine::LinearEngine;
use crate::model::catenary::Catenary;
use crate::model::pantograph::LinearPantograph;
use crate::output::parquet::{self, meta, ResultRow, ResultTable};
use crate::output::summary::RunSummary;
use crate::params::Params;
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

    /// `PARTS/plan=<hash8>`.
    pub fn plan_dir(&self, plan: &SweepPlan) -> PathBuf {
        self.parts_root.join(format!("plan={}", plan.hash8()))
    }

    /// `PARTS/plan=<hash8>/shard=I-of-N`.
    pub fn shard_dir(&self, plan: &SweepPlan, shard: Shard) -> PathBuf {
        self.plan_dir(plan).join(shard.dir_name())
    }

    /// The part file of chunk `chunk`.
    pub fn part_path(&self, plan: &SweepPlan, shard: Shard, chunk: usize) -> PathBuf {
        self.shard_dir(plan, shard)
            .join(format!("part-{chunk:05}.parquet"))
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// `--out`: a `.parquet` file or a folder.
    pub out: PathBuf,
    pub shard: Shard,
    /// Keep complete parts of this plan and run the rest.
    pub resume: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunOutcome {
    /// Rows (instances × models) of this shard.
    pub rows: u64,
    pub parts_written: usize,
    pub parts_skipped: usize,
    /// The folder of this shard's parts (removed after a merge).
    pub shard_dir: PathBuf,
    /// The merged file, when one was written (or found complete).
    pub merged: Option<PathBuf>,
    /// `--resume` found the merged result already complete.
    pub already_complete: bool,
}

/// `git rev-parse HEAD` of the source tree this binary was built from, at run time, with
/// `+dirty` when tracked files differ from it; `PANTOSWEEP_GIT_REVISION` overrides (for
/// containers); `unknown` when neither is known (e.g. the binary runs where its source is not).
pub fn git_revision() -> String {
    use std::sync::OnceLock;
    static REV: OnceLock<String> = OnceLock::new();
    REV.get_or_init(|| {
        if let Ok(rev) = std::env::var("PANTOSWEEP_GIT_REVISION") {
            if !rev.trim().is_empty() {
                return rev.trim().to_string();
            }
        }
        let git = |args: &[&str]| {
            std::process::Command::new("git")
                .args(["-C", env!("CARGO_MANIFEST_DIR")])
                .args(args)
                .stderr(std::process::Stdio::null())
                .output()
                .ok()
                .filter(|o| o.status.success())
                .and_then(|o| String::from_utf8(o.stdout).ok())
        };
        match git(&["rev-parse", "HEAD"]).map(|s| s.trim().to_string()) {
            Some(rev) if !rev.is_empty() => {
                // Tracked files changed since that commit: say so.
                let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                    .is_some_and(|s| !s.trim().is_empty());
                if dirty {
                    format!("{rev}+dirty")
                } else {
                    rev
                }
            }
            _ => "unknown".into(),
        }
    })
    .clone()
}

/// The metadata every file of this plan carries.
pub fn plan_metadata(plan: &SweepPlan, engine: &LinearEngine) -> BTreeMap<String, String> {
    let models: Vec<&str> = plan.models.iter().map(|m| m.name()).collect();
    let dt = if plan.axes.iter().any(|a| a == "simulation.dt") {
        "swept".to_string()
    } else {
        plan.base.simulation.dt.to_string()
    };
    BTreeMap::from([
        (
            meta::VERSION.to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        (meta::GIT_REVISION.to_string(), git_revision()),
        (meta::PLAN_HASH.to_string(), plan.hash().to_string()),
        (
            meta::SWEEP_FILE.to_string(),
            plan.source.display().to_string(),
        ),
        (meta::ENGINE.to_string(), engine.name().to_string()),
        (
            meta::ADAPTER.to_string(),
            engine.adapter().unwrap_or_else(|| "none".into()),
        ),
        (
            meta::PRECISION.to_string(),
            plan.precision.name().to_string(),
        ),
        (meta::DT.to_string(), dt),
        (
            meta::AXES.to_string(),
            serde_json::to_string(&plan.axes).expect("strings serialise"),
        ),
        (
            meta::MODELS.to_string(),
            serde_json::to_string(&models).expect("strings serialise"),
        ),
        (meta::COMBINE.to_string(), plan.combine.name().to_string()),
        (
            meta::INSTANCES.to_string(),
            plan.instances.len().to_string(),
        ),
        (meta::BASE_PARAMS.to_string(), plan.base_toml()),
    ])
}

/// Modal frequencies of the linear system in contact with K0, Hz.
pub fn modes_hz(p: &Params) -> Vec<f64> {
    let catenary = Catenary::new(&p.catenary);
    LinearPantograph::new(&p.pantograph)
        .modes_hz(catenary.k0)
        .to_vec()
}

/// Runs `instances` with every model of the plan: rows sorted by instance, then model.
/// `progress` receives the number of rows finished in this call.
pub fn run_instances(
    plan: &SweepPlan,
    engine: &LinearEngine,
    instances: &[&Instance],
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<ResultRow>, SweepError> {
    let params: Vec<Params> = instances.iter().map(|i| i.params.clone()).collect();
    let mut per_model = Vec::with_capacity(plan.models.len());
    for (m, model) in plan.models.iter().enumerate() {
        let offset = m * instances.len();
        let results = match model {
            Model::Linear => {
                engine.run_linear(&params, plan.precision, &|n| progress(offset + n))?
            }
            // The multibody frame runs on the rayon CPU engine whatever the linear engine is.
            Model::Nonlinear => {
                crate::engine::cpu::run_nonlinear(&params, &|n| progress(offset + n))
            }
        };
        per_model.push(results);
    }
    let mut rows = Vec::with_capacity(instances.len() * plan.models.len());
    for (k, inst) in instances.iter().enumerate() {
        let modes = modes_hz(&inst.params);
        for (m, model) in plan.models.iter().enumerate() {
            rows.push(ResultRow {
                instance_id: inst.id,
                values: inst.values.clone(),
                summary: RunSummary::new(
                    model.name(),
                    inst.params.simulation.speed_kmh,
                    &per_model[m][k],
                    &modes,
                ),
            });
        }
    }
    Ok(rows)
}

fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name.contains(".tmp-")
}

/// Removes the temporary files a killed run left in `dir` (those of [`write_atomically`]).
///
/// [`write_atomically`]: crate::output::write_atomically
fn remove_stale_temporaries(dir: &Path, prefix: &str) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if is_temporary(&name) && name.starts_with(prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

fn has_parts(dir: &Path) -> bool {
    parquet::part_files(dir)
        .map(|f| !f.is_empty())
        .unwrap_or(false)
}

fn io_err(path: &Path, e: std::io::Error) -> SweepError {
    SweepError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Runs this shard of `plan` on `engine`, writing part files (and, unsharded in `.parquet`
/// mode, the merged file). All checks on existing output happen before anything is written.
pub fn run(
    plan: &SweepPlan,
    engine: &LinearEngine,
    opts: &RunOptions,
) -> Result<RunOutcome, SweepError> {
    let layout = Layout::for_out(&opts.out);
    let shard = opts.shard;
    let shard_dir = layout.shard_dir(plan, shard);
    let mine = shard.select(plan);
    let rows = mine.len() as u64 * plan.models.len() as u64;
    let merged = layout.merged.clone().filter(|_| shard.count == 1);

    // Existing output: refuse to overwrite; with --resume, check it is this plan's.
    if let Some(m) = &merged {
        if m.exists() {
            if !opts.resume {
                return Err(SweepError::Results {
                    path: m.clone(),
                    reason:
                        "exists: pass --resume to keep it (when it is this plan's), or remove it"
                            .into(),
                });
            }
            let md = parquet::read_metadata(m)?;
            let theirs = md
                .get(meta::PLAN_HASH)
                .map(String::as_str)
                .unwrap_or("(none)");
            if theirs != plan.hash() {
                return Err(SweepError::Results {
                    path: m.clone(),
                    reason: format!(
                        "holds plan {} , not this plan {}: choose another --out or remove it",
                        &theirs[..theirs.len().min(8)],
                        plan.hash8()
                    ),
                });
            }
            return Ok(RunOutcome {
                rows,
                parts_written: 0,
                parts_skipped: 0,
                shard_dir,
                merged: Some(m.clone()),
                already_complete: true,
            });
        }
    }
    if !opts.resume && has_parts(&shard_dir) {
        return Err(SweepError::Results {
            path: shard_dir,
            reason: "holds results of an earlier run of this plan: pass --resume to complete it, or remove the folder".into(),
        });
    }

    let chunks: Vec<&[&Instance]> = mine.chunks(plan.chunk_size).collect();
    let mut todo = Vec::new();
    let mut skipped = 0;
    for (c, chunk) in chunks.iter().enumerate() {
        let path = layout.part_path(plan, shard, c);
        if opts.resume && path.exists() {
            check_part(&path, plan, shard, c, chunk.len() * plan.models.len())?;
            skipped += 1;
        } else {
            todo.push(c);
        }
    }

    std::fs::create_dir_all(&shard_dir).map_err(|e| io_err(&shard_dir, e))?;
    remove_stale_temporaries(&shard_dir, ".part-");

    let bar = if opts.progress {
        let bar = indicatif::ProgressBar::new(rows);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} rows (eta {eta})",
        ) {
            bar.set_style(style);
        }
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let done_rows = |c: usize| (chunks[c].len() * plan.models.len()) as u64;
    bar.set_position(
        (0..chunks.len())
            .filter(|c| !todo.contains(c))
            .map(done_rows)
            .sum(),
    );

    let mut base_meta = plan_metadata(plan, engine);
    base_meta.insert(meta::SHARD.into(), shard.label());
    base_meta.insert(meta::CHUNK_SIZE.into(), plan.chunk_size.to_string());
    for &c in &todo {
        let start = bar.position();
        let rows_c = run_instances(plan, engine, chunks[c], &|n| {
            bar.set_position(start + n as u64)
        })?;
        let mut metadata = base_meta.clone();
        metadata.insert(meta::CHUNK.into(), c.to_string());
        let table = ResultTable {
            axes: plan.axes.clone(),
            rows: rows_c,
            metadata,
        };
        table.write(&layout.part_path(plan, shard, c))?;
        bar.set_position(start + done_rows(c));
    }
    bar.finish_and_clear();

    let mut outcome = RunOutcome {
        rows,
        parts_written: todo.len(),
        parts_skipped: skipped,
        shard_dir: shard_dir.clone(),
        merged: None,
        already_complete: false,
    };
    if let Some(m) = merged {
        if let Some(parent) = m.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
            let name = m
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            remove_stale_temporaries(parent, &format!(".{name}.tmp-"));
        }
        merge(&shard_dir, &m)?;
        // The merged file supersedes the parts.
        for f in parquet::part_files(&shard_dir)? {
            let _ = std::fs::remove_file(f);
        }
        let _ = std::fs::remove_dir(&shard_dir);
        let _ = std::fs::remove_dir(layout.plan_dir(plan));
        let _ = std::fs::remove_dir(&layout.parts_root);
        outcome.merged = Some(m);
    }
    Ok(outcome)
}

/// Checks that an existing part is the one this run would write.
fn check_part(
    path: &Path,
    plan: &SweepPlan,
    shard: Shard,
    chunk: usize,
    rows: usize,
) -> Result<(), SweepError> {
    let md = parquet::read_metadata(path)?;
    let expect = [
        (meta::PLAN_HASH, plan.hash().to_string()),
        (meta::SHARD, shard.label()),
        (meta::CHUNK, chunk.to_string()),
        (meta::CHUNK_SIZE, plan.chunk_size.to_string()),
    ];
    for (key, want) in expect {
        let got = md.get(key).map(String::as_str).unwrap_or("(missing)");
        if got != want {
            return Err(SweepError::Results {
                path: path.to_path_buf(),
                reason: format!("metadata {key} is {got}, this run writes {want}: remove the part (or its folder) to rerun it"),
            });
        }
    }
    let file = std::fs::File::open(path).map_err(|source| SweepError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    use polars::prelude::SerReader;
    let n = polars::prelude::ParquetReader::new(file)
        .num_rows()
        .unwrap_or(usize::MAX);
    if n != rows {
        return Err(SweepError::Results {
            path: path.to_path_buf(),
            reason: format!("has {n} rows, this chunk has {rows}: remove it to rerun it"),
        });
    }
    Ok(())
}

/// What a merge did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MergeOutcome {
    pub parts: usize,
    pub rows: usize,
    pub plan_hash: String,
}

/// Joins the part files under `dir` (one plan: mixed hashes are refused) into `out`, sorted
/// by instance id then model, written atomically. Every row of the plan must be present
/// exactly once.
pub fn merge(dir: &Path, out: &Path) -> Result<MergeOutcome, SweepError> {
    if !dir.is_dir() {
        return Err(SweepError::Results {
            path: dir.to_path_buf(),
            reason: "is not a folder of part files".into(),
        });
    }
    let out_abs = std::fs::canonicalize(out).ok();
    let files: Vec<PathBuf> = parquet::part_files(dir)?
        .into_iter()
        .filter(|f| out_abs.is_none() || std::fs::canonicalize(f).ok() != out_abs)
        .collect();
    if files.is_empty() {
        return Err(SweepError::Results {
            path: dir.to_path_buf(),
            reason: "holds no part files (*.parquet)".into(),
        });
    }
    let mut tables = Vec::with_capacity(files.len());
    let mut layouts = std::collections::BTreeSet::new();
    for f in &files {
        let t = parquet::read_file(f)?;
        if let Some((_, n)) = t.meta(meta::SHARD).split_once('/') {
            layouts.insert(n.to_string());
        }
        tables.push((f.clone(), t));
    }
    let parts = tables.len();
    let mut table = parquet::concat(dir, tables)?;
    let models: Vec<String> = serde_json::from_str(table.meta(meta::MODELS)).unwrap_or_default();
    let instances: u64 = table.meta(meta::INSTANCES).parse().unwrap_or(0);
    let order = |m: &str| models.iter().position(|x| x == m).unwrap_or(usize::MAX);
    table.rows.sort_by(|a, b| {
        (a.instance_id, order(&a.summary.model)).cmp(&(b.instance_id, order(&b.summary.model)))
    });
    if let Some(w) = table
        .rows
        .windows(2)
        .find(|w| w[0].instance_id == w[1].instance_id && w[0].summary.model == w[1].summary.model)
    {
        return Err(SweepError::Results {
            path: dir.to_path_buf(),
            reason: format!(
                "instance {} ({}) appears more than once{}: merge one shard layout at a time",
                w[0].instance_id,
                w[0].summary.model,
                if layouts.len() > 1 {
                    format!(" (parts of {} shard counts: {:?})", layouts.len(), layouts)
                } else {
                    String::new()
                }
            ),
        });
    }
    let expected = instances as usize * models.len();
    if table.rows.len() != expected {
        let have: std::collections::BTreeSet<u64> =
            table.rows.iter().map(|r| r.instance_id).collect();
        let missing: Vec<String> = (0..instances)
            .filter(|i| !have.contains(i))
            .take(5)
            .map(|i| i.to_string())
            .collect();
        return Err(SweepError::Results {
            path: dir.to_path_buf(),
            reason: format!(
                "holds {} of the plan's {expected} rows ({instances} instances × {} models); missing instances include {}: are shards still running, or did some fail? (rerun them with --resume)",
                table.rows.len(),
                models.len(),
                if missing.is_empty() { "(some models only)".to_string() } else { missing.join(", ") }
            ),
        });
    }
    table.metadata.insert(meta::SHARD.into(), "merged".into());
    table.metadata.remove(meta::CHUNK);
    table.metadata.remove(meta::CHUNK_SIZE);
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
    }
    table.write(out)?;
    Ok(MergeOutcome {
        parts,
        rows: table.rows.len(),
        plan_hash: table.meta(meta::PLAN_HASH).to_string(),
    })
}
