//! `pantosweep merge`: the part files of one plan into one result file, streamed.
//!
//! Two passes over the parts:
//!
//! 1. every part's metadata and its `instance_id` and `model` columns only: one plan hash, one
//!    build (unless mixed builds are allowed), the same columns, and no row that the plan (its
//!    instance count and models, from the metadata) does not have;
//! 2. the merged file, window by window: window k holds the ids [kW, (k + 1)W), W the shard
//!    count times the chunk size, so that every part of one shard layout lies in exactly one
//!    window. Its rows, read from the parts whose ids reach into it, are sorted by instance id
//!    then model, checked to hold each of the window's (id, model) pairs exactly once, and
//!    appended to the file (gathered into row groups of at least [`ROW_GROUP_ROWS`] rows).
//!
//! Memory is one window of rows (for 100 shards of 2 048-instance chunks, about 2 × 10⁵ rows)
//! and one row group of columns, whatever the number of rows in all. The file is written to a temporary name and renamed
//! when complete; a check that fails in either pass removes the temporary, so a refused merge
//! leaves no file.

use super::parquet::{self, meta, ResultRow, ResultTable};
use super::parts::{check_one_plan, check_same_build, joined_metadata, part_files, write_err};
use super::OutputError;
use polars::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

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
pub fn merge(dir: &Path, out: &Path) -> Result<MergeOutcome, OutputError> {
    merge_builds(dir, out, false)
}

/// One part, as the first pass saw it.
#[derive(Debug)]
struct Part {
    path: PathBuf,
    metadata: BTreeMap<String, String>,
    rows: usize,
    /// The smallest and largest instance id in the part.
    first: u64,
    last: u64,
}

/// The plan the parts belong to, as their metadata describe it.
#[derive(Debug)]
struct PlanShape {
    instances: u64,
    models: Vec<String>,
    axes: Vec<String>,
}

impl PlanShape {
    fn of(md: &BTreeMap<String, String>) -> PlanShape {
        let get = |k: &str| md.get(k).map(String::as_str).unwrap_or("");
        PlanShape {
            instances: get(meta::INSTANCES).parse().unwrap_or(0),
            models: serde_json::from_str(get(meta::MODELS)).unwrap_or_default(),
            axes: serde_json::from_str(get(meta::AXES)).unwrap_or_default(),
        }
    }

    fn model_order(&self, m: &str) -> usize {
        self.models
            .iter()
            .position(|x| x == m)
            .unwrap_or(usize::MAX)
    }
}

/// [`merge`], keeping parts of different builds when `allow_mixed_builds` (otherwise refused,
/// naming a part and both builds); the merged file records every build.
pub fn merge_builds(
    dir: &Path,
    out: &Path,
    allow_mixed_builds: bool,
) -> Result<MergeOutcome, OutputError> {
    let refuse = |reason: String| OutputError::Results {
        path: dir.to_path_buf(),
        reason,
    };
    if !dir.is_dir() {
        return Err(refuse("is not a folder of part files".into()));
    }
    let out_abs = std::fs::canonicalize(out).ok();
    let files: Vec<PathBuf> = part_files(dir)?
        .into_iter()
        .filter(|f| out_abs.is_none() || std::fs::canonicalize(f).ok() != out_abs)
        .collect();
    if files.is_empty() {
        return Err(refuse("holds no part files (*.parquet)".into()));
    }
    let (parts, shape) = index_parts(dir, &files, allow_mixed_builds)?;
    let metadata = merged_metadata(&parts);
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| write_err(parent, e))?;
    }
    let mut refusal: Option<OutputError> = None;
    let written = super::write_atomically(out, |file| {
        write_windows(dir, out, file, &parts, &shape, &metadata).map_err(|e| {
            let message = e.to_string();
            refusal = Some(e);
            std::io::Error::other(message)
        })
    });
    if let Some(e) = refusal {
        return Err(e);
    }
    written.map_err(|e| write_err(out, e))?;
    Ok(MergeOutcome {
        parts: parts.len(),
        rows: parts.iter().map(|p| p.rows).sum(),
        plan_hash: metadata.get(meta::PLAN_HASH).cloned().unwrap_or_default(),
    })
}

/// The first pass: every part's keys read and checked (the module doc).
fn index_parts(
    dir: &Path,
    files: &[PathBuf],
    allow_mixed_builds: bool,
) -> Result<(Vec<Part>, PlanShape), OutputError> {
    let mut parts: Vec<Part> = Vec::with_capacity(files.len());
    let mut shape: Option<PlanShape> = None;
    let mut foreign: Option<(u64, String)> = None;
    for f in files {
        let keys = parquet::read_row_keys(f)?;
        let plan = shape.get_or_insert_with(|| PlanShape::of(&keys.metadata));
        if foreign.is_none() {
            foreign = keys
                .instance_ids
                .iter()
                .zip(&keys.models)
                .find(|(&id, m)| id >= plan.instances || !plan.models.contains(m))
                .map(|(&id, m)| (id, m.clone()));
        }
        parts.push(Part {
            path: f.clone(),
            rows: keys.instance_ids.len(),
            first: keys.instance_ids.iter().copied().min().unwrap_or(u64::MAX),
            last: keys.instance_ids.iter().copied().max().unwrap_or(0),
            metadata: keys.metadata,
        });
    }
    let shape = shape.expect("at least one part");
    let tables: Vec<(&Path, &BTreeMap<String, String>)> = parts
        .iter()
        .map(|p| (p.path.as_path(), &p.metadata))
        .collect();
    check_one_plan(dir, &tables)?;
    if !allow_mixed_builds {
        for p in &parts[1..] {
            check_same_build(&p.path, &p.metadata, &parts[0].metadata)?;
        }
    }
    for p in &parts {
        let axes = PlanShape::of(&p.metadata).axes;
        if axes != shape.axes {
            return Err(OutputError::Results {
                path: p.path.clone(),
                reason: format!("has columns {:?}, other parts {:?}", axes, shape.axes),
            });
        }
    }
    if let Some((id, model)) = foreign {
        return Err(OutputError::Results {
            path: dir.to_path_buf(),
            reason: format!(
                "holds a row of instance {id} ({model}), which the plan (instances 0 to {}, models {:?}) does not have",
                shape.instances.saturating_sub(1),
                shape.models
            ),
        });
    }
    Ok((parts, shape))
}

/// The merged file's metadata: the parts' joined ([`joined_metadata`]), and
/// `shard = merged`.
fn merged_metadata(parts: &[Part]) -> BTreeMap<String, String> {
    let mut md = joined_metadata(parts.iter().map(|p| &p.metadata));
    md.insert(meta::SHARD.into(), "merged".into());
    md.remove(meta::CHUNK);
    md.remove(meta::CHUNK_SIZE);
    md
}

/// The shard counts of the parts (`N` of their `I/N`), named when rows appear twice.
fn layouts(parts: &[Part]) -> BTreeSet<String> {
    parts
        .iter()
        .filter_map(|p| p.metadata.get(meta::SHARD)?.split_once('/'))
        .map(|(_, n)| n.to_string())
        .collect()
}

/// The window width W in instance ids: shards × chunk size where every part says the same,
/// else the widest part's span of ids.
fn window_width(parts: &[Part]) -> u64 {
    let layout = |p: &Part| -> Option<(u64, u64)> {
        let (_, n) = p.metadata.get(meta::SHARD)?.split_once('/')?;
        Some((
            n.parse().ok()?,
            p.metadata.get(meta::CHUNK_SIZE)?.parse().ok()?,
        ))
    };
    let first = layout(&parts[0]);
    match first {
        Some((n, c)) if parts.iter().all(|p| layout(p) == first) => (n * c).max(1),
        _ => parts
            .iter()
            .filter(|p| p.rows > 0)
            .map(|p| p.last - p.first + 1)
            .max()
            .unwrap_or(1),
    }
}

/// The second pass: window by window, read, checked and appended (the module doc).
fn write_windows(
    dir: &Path,
    out: &Path,
    file: &mut std::fs::File,
    parts: &[Part],
    shape: &PlanShape,
    metadata: &BTreeMap<String, String>,
) -> Result<(), OutputError> {
    let width = window_width(parts);
    let total_rows: usize = parts.iter().map(|p| p.rows).sum();
    let mut sink = Sink::new(file, metadata, out);
    let mut start = 0;
    while start < shape.instances {
        let end = (start + width).min(shape.instances);
        let mut rows: Vec<ResultRow> = Vec::new();
        for p in parts.iter().filter(|p| p.first < end && p.last >= start) {
            let table = parquet::read_file(&p.path)?;
            rows.extend(
                table
                    .rows
                    .into_iter()
                    .filter(|r| (start..end).contains(&r.instance_id)),
            );
        }
        rows.sort_by(|a, b| {
            let key = |r: &ResultRow| {
                (
                    r.instance_id,
                    shape.model_order(&r.summary.model),
                    r.summary.collector,
                )
            };
            key(a).cmp(&key(b))
        });
        check_window(dir, &rows, start..end, shape, parts, total_rows)?;
        sink.append(ResultTable {
            axes: shape.axes.clone(),
            rows,
            metadata: BTreeMap::new(),
        })?;
        start = end;
    }
    sink.finish(dir)
}

/// Checks that `rows` (sorted) hold every (id, model) pair of the window `ids` exactly once.
fn check_window(
    dir: &Path,
    rows: &[ResultRow],
    ids: std::ops::Range<u64>,
    shape: &PlanShape,
    parts: &[Part],
    total_rows: usize,
) -> Result<(), OutputError> {
    let refuse = |reason: String| OutputError::Results {
        path: dir.to_path_buf(),
        reason,
    };
    if let Some(w) = rows.windows(2).find(|w| {
        w[0].instance_id == w[1].instance_id
            && w[0].summary.model == w[1].summary.model
            && w[0].summary.collector == w[1].summary.collector
    }) {
        let layouts = layouts(parts);
        return Err(refuse(format!(
            "instance {} ({}) appears more than once{}: merge one shard layout at a time",
            w[0].instance_id,
            w[0].summary.model,
            if layouts.len() > 1 {
                format!(" (parts of {} shard counts: {:?})", layouts.len(), layouts)
            } else {
                String::new()
            }
        )));
    }
    // A train's collectors follow their leading one, numbered on without a gap.
    if let Some(w) = rows.windows(2).find(|w| {
        let c = w[1].summary.collector;
        let follows = w[0].instance_id == w[1].instance_id
            && w[0].summary.model == w[1].summary.model
            && w[0].summary.collector + 1 == c;
        c > 0 && !follows
    }) {
        return Err(refuse(format!(
            "instance {} ({}) has collector {} without collector {} before it: a part was \
             written by another build or edited",
            w[1].instance_id,
            w[1].summary.model,
            w[1].summary.collector,
            w[1].summary.collector - 1
        )));
    }
    // No duplicates, every row one of the plan's pairs (the first pass): as many leading
    // collectors' rows as the window's pairs means exactly those pairs (a train's other
    // collectors come with its leading one, in the same part).
    let expected = (ids.end - ids.start) as usize * shape.models.len();
    let leading = rows.iter().filter(|r| r.summary.collector == 0).count();
    if leading != expected {
        let have: BTreeSet<u64> = rows.iter().map(|r| r.instance_id).collect();
        let missing: Vec<String> = ids
            .filter(|i| !have.contains(i))
            .take(5)
            .map(|i| i.to_string())
            .collect();
        let all = shape.instances as usize * shape.models.len();
        return Err(refuse(format!(
            "holds {total_rows} rows, fewer than the plan's {all} runs ({} instances × {} models, a row per collector of each); missing instances include {}: are shards still running, or did some fail? (rerun them with --resume)",
            shape.instances,
            shape.models.len(),
            if missing.is_empty() { "(some models only)".to_string() } else { missing.join(", ") }
        )));
    }
    Ok(())
}

/// The least rows per row group of the merged file (but the last): whole windows are gathered
/// until there are this many. The Parquet writer keeps some tens of kilobytes per row group
/// until the footer is written, so one row group per window of 2 048 rows would cost a
/// 10⁷-row merge a quarter of a gigabyte; gathered, the row groups hold about 15 MB of columns.
pub const ROW_GROUP_ROWS: usize = 1 << 16;

/// The merged file being written: windows gathered into row groups of at least
/// [`ROW_GROUP_ROWS`] rows, the Parquet writer opened on the first one's schema.
struct Sink<'f> {
    file: Option<&'f mut std::fs::File>,
    writer: Option<polars::io::parquet::write::BatchedWriter<&'f mut std::fs::File>>,
    metadata: Vec<(String, String)>,
    path: PathBuf,
    pending: Option<DataFrame>,
}

impl<'f> Sink<'f> {
    fn new(file: &'f mut std::fs::File, metadata: &BTreeMap<String, String>, path: &Path) -> Self {
        Sink {
            file: Some(file),
            writer: None,
            metadata: metadata
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect(),
            path: path.to_path_buf(),
            pending: None,
        }
    }

    fn fail(&self, e: PolarsError) -> OutputError {
        OutputError::Write {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    /// Adds a window's rows; writes a row group once [`ROW_GROUP_ROWS`] are gathered.
    fn append(&mut self, rows: ResultTable) -> Result<(), OutputError> {
        let df = rows.to_dataframe().map_err(|e| self.fail(e))?;
        match self.pending.as_mut() {
            None => self.pending = Some(df),
            Some(p) => {
                if let Err(e) = p.vstack_mut(&df) {
                    return Err(self.fail(e));
                }
            }
        }
        if self
            .pending
            .as_ref()
            .is_some_and(|p| p.height() >= ROW_GROUP_ROWS)
        {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes the gathered rows as one row group.
    fn flush(&mut self) -> Result<(), OutputError> {
        let Some(mut df) = self.pending.take() else {
            return Ok(());
        };
        df.rechunk_mut();
        if self.writer.is_none() {
            let file = self.file.take().expect("the file until the writer opens");
            let kv = KeyValueMetadata::from_static(std::mem::take(&mut self.metadata));
            let writer = ParquetWriter::new(file)
                .with_key_value_metadata(Some(kv))
                .batched(df.schema())
                .map_err(|e| self.fail(e))?;
            self.writer = Some(writer);
        }
        let written = self.writer.as_mut().expect("opened above").write_batch(&df);
        written.map_err(|e| self.fail(e))
    }

    /// Writes the last row group and the footer; `dir` is named if there was no row to write.
    fn finish(mut self, dir: &Path) -> Result<(), OutputError> {
        self.flush()?;
        let Some(writer) = self.writer.as_ref() else {
            return Err(OutputError::Results {
                path: dir.to_path_buf(),
                reason: "its parts name a plan of no instances".into(),
            });
        };
        writer.finish().map(|_| ()).map_err(|e| self.fail(e))
    }
}
