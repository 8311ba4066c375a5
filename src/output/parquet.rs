//! The Parquet codec of a [`ResultTable`]: the row → DataFrame writer and the reader that the
//! store ([`super::store`]: parts, `merge`), `report` and the tests use.
//!
//! One row per instance and model. Columns, in order:
//!
//! | column | type | meaning |
//! | --- | --- | --- |
//! | `instance_id` | UInt64 | index in the plan's canonical expansion |
//! | `model` | String | `linear` or `nonlinear` |
//! | one per swept key, named by it (`simulation.speed_kmh`, …) | Float64 (Boolean for flags, String for options) | the instance's value |
//! | the other columns of [`SUMMARY_COLUMNS`](super::summary::SUMMARY_COLUMNS), from `speed_kmh` on | as listed there | a run's statistics, with units |
//!
//! The statistics have the names of `simulate --json` ([`RunSummary`]). File key-value metadata
//! (keys in [`meta`]) records the crate version, git revision, plan hash, engine, adapter,
//! precision, dt, the axes, models and the full base parameters as TOML.

use super::summary::RunSummary;
use super::{write_atomically, OutputError};
use crate::record::SweptValue;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Keys of the file metadata.
pub mod meta {
    /// Crate version that wrote the file.
    pub const VERSION: &str = "pantosweep.version";
    /// The source revision the binary was built from (`build.rs`: `git rev-parse HEAD`, `+dirty`
    /// for uncommitted changes), or `unknown`.
    pub const GIT_REVISION: &str = "pantosweep.git_revision";
    /// SHA-256 of the plan's canonical text (format 2: `sweep::plan`), 64 hex digits.
    pub const PLAN_HASH: &str = "pantosweep.plan_hash";
    /// The sweep file.
    pub const SWEEP_FILE: &str = "pantosweep.sweep_file";
    /// `cpu` or `gpu` (comma-separated when merged shards ran on different engines).
    pub const ENGINE: &str = "pantosweep.engine";
    /// The GPU adapter's name, or `none`.
    pub const ADAPTER: &str = "pantosweep.adapter";
    /// `f32` or `f64`.
    pub const PRECISION: &str = "pantosweep.precision";
    /// Base time step, s (`swept` when an axis sweeps it).
    pub const DT: &str = "pantosweep.dt";
    /// The swept keys, a JSON array of strings, in axis order.
    pub const AXES: &str = "pantosweep.axes";
    /// The models, a JSON array of strings.
    pub const MODELS: &str = "pantosweep.models";
    /// `product`, `zip` or `lhs`.
    pub const COMBINE: &str = "pantosweep.combine";
    /// Instances in the whole plan.
    pub const INSTANCES: &str = "pantosweep.instances";
    /// The base parameters (no axes applied) as TOML.
    pub const BASE_PARAMS: &str = "pantosweep.base_params";
    /// `I/N` for a part file, `merged` for a merged file.
    pub const SHARD: &str = "pantosweep.shard";
    /// The part's chunk index within its shard (part files only).
    pub const CHUNK: &str = "pantosweep.chunk";
    /// Instances per chunk (part files only).
    pub const CHUNK_SIZE: &str = "pantosweep.chunk_size";
    /// A time series' running speed, km/h.
    pub const SPEED_KMH: &str = "pantosweep.speed_kmh";
    /// A time series' model: `linear` or `nonlinear`.
    pub const MODEL: &str = "pantosweep.model";
    /// A time series' whole parameter set, as built (defaults and derived values in place), TOML.
    pub const PARAMS: &str = "pantosweep.params";
}

/// One result row.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultRow {
    pub instance_id: u64,
    /// The swept values, in the order of [`ResultTable::axes`].
    pub values: Vec<SweptValue>,
    /// Statistics, model and status.
    pub summary: RunSummary,
}

/// Rows with their swept keys and the file metadata.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ResultTable {
    pub axes: Vec<String>,
    pub rows: Vec<ResultRow>,
    pub metadata: BTreeMap<String, String>,
}

impl ResultTable {
    /// A metadata value, or `""`.
    pub fn meta(&self, key: &str) -> &str {
        self.metadata.get(key).map(String::as_str).unwrap_or("")
    }

    /// The column index of a swept key.
    pub fn axis_index(&self, key: &str) -> Option<usize> {
        self.axes.iter().position(|a| a == key)
    }

    /// The table as a polars DataFrame (columns as in the module docs).
    pub fn to_dataframe(&self) -> PolarsResult<DataFrame> {
        let rows = &self.rows;
        let summaries: Vec<&RunSummary> = rows.iter().map(|r| &r.summary).collect();
        // `model` (the first summary column) goes before the swept keys, the rest after them.
        let mut after = RunSummary::columns(&summaries);
        let model = after.remove(0);
        let mut columns = vec![
            Column::new(
                "instance_id".into(),
                rows.iter().map(|r| r.instance_id).collect::<Vec<u64>>(),
            ),
            model,
        ];
        for (j, key) in self.axes.iter().enumerate() {
            let name: PlSmallStr = key.as_str().into();
            columns.push(match rows.first().map(|r| &r.values[j]) {
                Some(SweptValue::Bool(_)) => Column::new(
                    name,
                    rows.iter()
                        .map(|r| r.values[j].as_f64() != 0.0)
                        .collect::<Vec<bool>>(),
                ),
                Some(SweptValue::Str(_)) => Column::new(
                    name,
                    rows.iter()
                        .map(|r| r.values[j].to_string())
                        .collect::<Vec<String>>(),
                ),
                _ => Column::new(
                    name,
                    rows.iter()
                        .map(|r| r.values[j].as_f64())
                        .collect::<Vec<f64>>(),
                ),
            });
        }
        columns.extend(after);
        DataFrame::new(rows.len(), columns)
    }

    /// Writes the table with its metadata to `path`, atomically.
    pub fn write(&self, path: &Path) -> Result<(), OutputError> {
        let mut df = self
            .to_dataframe()
            .map_err(|e| write_error(path, e.to_string()))?;
        write_frame(path, &mut df, &self.metadata)
    }
}

fn write_error(path: &Path, message: String) -> OutputError {
    OutputError::Write {
        path: path.to_path_buf(),
        message,
    }
}

/// Writes `df` with the file metadata `metadata` to `path`, atomically (every Parquet file of
/// results but the merged one goes through here: parts, hunts, single tables).
pub fn write_frame(
    path: &Path,
    df: &mut DataFrame,
    metadata: &BTreeMap<String, String>,
) -> Result<(), OutputError> {
    let kv: Vec<(String, String)> = metadata
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    // Encoded in memory, then written with `write_all`, which reports every short write: written
    // straight to the file, a part whose writing filled a tmpfs was renamed into place
    // unreadable (tests/it/hardening.rs, the full disk).
    let mut bytes = Vec::new();
    ParquetWriter::new(&mut bytes)
        .with_key_value_metadata(Some(KeyValueMetadata::from_static(kv)))
        .finish(df)
        .map_err(|e| write_error(path, e.to_string()))?;
    write_atomically(path, |file| std::io::Write::write_all(file, &bytes))
        .map_err(|e| write_error(path, e.to_string()))
}

/// The file metadata of a Parquet file, without reading its data.
pub fn read_metadata(path: &Path) -> Result<BTreeMap<String, String>, OutputError> {
    let file = std::fs::File::open(path).map_err(|source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = ParquetReader::new(file);
    let md = reader
        .get_metadata()
        .map_err(|e| not_results(path, &e.to_string()))?;
    Ok(key_values(md))
}

/// The number of rows of a Parquet file, from its footer, without reading its data.
pub fn read_num_rows(path: &Path) -> Result<usize, OutputError> {
    let file = std::fs::File::open(path).map_err(|source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    ParquetReader::new(file)
        .num_rows()
        .map_err(|e| not_results(path, &e.to_string()))
}

fn key_values(md: &FileMetadataRef) -> BTreeMap<String, String> {
    md.key_value_metadata()
        .iter()
        .flatten()
        .filter_map(|kv| kv.value.as_ref().map(|v| (kv.key.clone(), v.clone())))
        .collect()
}

fn not_results(path: &Path, why: &str) -> OutputError {
    OutputError::Results {
        path: path.to_path_buf(),
        reason: format!("not a pantosweep result file: {why}"),
    }
}

/// Reads a result file written by [`ResultTable::write`].
pub fn read_file(path: &Path) -> Result<ResultTable, OutputError> {
    let (reader, metadata) = open_results(path)?;
    let axes: Vec<String> =
        serde_json::from_str(metadata.get(meta::AXES).map(String::as_str).unwrap_or("[]"))
            .map_err(|e| not_results(path, &format!("metadata {}: {e}", meta::AXES)))?;
    let df = reader
        .finish()
        .map_err(|e| not_results(path, &e.to_string()))?;
    let rows = rows_of(&df, &axes).map_err(|e| not_results(path, &e.to_string()))?;
    Ok(ResultTable {
        axes,
        rows,
        metadata,
    })
}

/// A result file opened for reading, with its metadata; a file without a plan hash is not one.
fn open_results(
    path: &Path,
) -> Result<(ParquetReader<std::fs::File>, BTreeMap<String, String>), OutputError> {
    let file = std::fs::File::open(path).map_err(|source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = ParquetReader::new(file);
    let metadata = key_values(
        reader
            .get_metadata()
            .map_err(|e| not_results(path, &e.to_string()))?,
    );
    if !metadata.contains_key(meta::PLAN_HASH) {
        return Err(not_results(path, "its metadata has no plan hash"));
    }
    Ok((reader, metadata))
}

fn rows_of(df: &DataFrame, axes: &[String]) -> PolarsResult<Vec<ResultRow>> {
    let col = |name: &str| df.column(name).map(|c| c.as_materialized_series().clone());
    let u64s = |name: &str| -> PolarsResult<Vec<u64>> {
        Ok(col(name)?.u64()?.into_no_null_iter().collect())
    };
    let ids = u64s("instance_id")?;
    let mut swept: Vec<Vec<SweptValue>> = Vec::new();
    for key in axes {
        let s = col(key)?;
        swept.push(match s.dtype() {
            DataType::Boolean => s
                .bool()?
                .into_no_null_iter()
                .map(SweptValue::Bool)
                .collect(),
            DataType::String => s
                .str()?
                .into_no_null_iter()
                .map(|v| SweptValue::Str(v.to_string()))
                .collect(),
            _ => s
                .cast(&DataType::Float64)?
                .f64()?
                .into_no_null_iter()
                .map(SweptValue::Float)
                .collect(),
        });
    }
    let summaries = RunSummary::read_columns(df)?;
    // Each value moved out of its column, not cloned: one allocation per string and list.
    let placeholder = || SweptValue::Bool(false);
    Ok(summaries
        .into_iter()
        .enumerate()
        .map(|(i, summary)| ResultRow {
            instance_id: ids[i],
            values: swept
                .iter_mut()
                .map(|c| std::mem::replace(&mut c[i], placeholder()))
                .collect(),
            summary,
        })
        .collect())
}

/// A result file's metadata and the (instance id, model) of each row, without the statistics:
/// what `merge` checks before it reads the rows themselves.
#[derive(Debug, Clone, PartialEq)]
pub struct RowKeys {
    pub metadata: BTreeMap<String, String>,
    pub instance_ids: Vec<u64>,
    pub models: Vec<String>,
}

/// Reads a result file's [`RowKeys`] (two columns of it).
pub fn read_row_keys(path: &Path) -> Result<RowKeys, OutputError> {
    let (reader, metadata) = open_results(path)?;
    let df = reader
        .with_columns(Some(vec!["instance_id".into(), "model".into()]))
        .finish()
        .map_err(|e| not_results(path, &e.to_string()))?;
    let keys = || -> PolarsResult<(Vec<u64>, Vec<String>)> {
        let ids = df
            .column("instance_id")?
            .u64()?
            .into_no_null_iter()
            .collect();
        let models = df
            .column("model")?
            .str()?
            .into_no_null_iter()
            .map(str::to_string)
            .collect();
        Ok((ids, models))
    };
    let (instance_ids, models) = keys().map_err(|e| not_results(path, &e.to_string()))?;
    Ok(RowKeys {
        metadata,
        instance_ids,
        models,
    })
}
