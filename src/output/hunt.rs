//! The hunt file (`pantosweep hunt`): one row per design, the result table's columns at the
//! design's critical speed ([`super::parquet::ResultTable`]: its swept values, statistics,
//! peaks and modes, `speed_kmh` the critical speed) and four more:
//!
//! - `objective`: what was hunted (`std`, `lower-extreme`, `loss`);
//! - `critical_speed_kmh`: the speed found, km/h;
//! - `excitation`: the excitation frequency that meets a coupled mode there;
//! - `runs`: the runs the search spent on this design.
//!
//! The metadata is the sweep's (`run`'s provenance keys) plus `pantosweep.hunt`, the search's
//! range, tolerance and objective as JSON. Written atomically.

use super::parquet::{write_frame, ResultRow, ResultTable};
use super::OutputError;
use polars::prelude::*;
use std::path::Path;

/// The metadata key of the search's settings.
pub const HUNT_META: &str = "pantosweep.hunt";

/// One design's row: its result row at the critical speed and the hunt's own columns.
#[derive(Debug, Clone, PartialEq)]
pub struct HuntRecord {
    pub row: ResultRow,
    pub objective: String,
    pub critical_speed_kmh: f64,
    pub excitation: String,
    pub runs: u64,
}

/// Writes `records` with `table`'s axes and metadata (its rows are ignored) to `path`.
pub fn write(path: &Path, table: &ResultTable, records: &[HuntRecord]) -> Result<(), OutputError> {
    let out_err = |message: String| OutputError::Write {
        path: path.to_path_buf(),
        message,
    };
    let rows = ResultTable {
        axes: table.axes.clone(),
        rows: records.iter().map(|r| r.row.clone()).collect(),
        metadata: table.metadata.clone(),
    };
    let mut df = rows.to_dataframe().map_err(|e| out_err(e.to_string()))?;
    let extra = [
        Column::new(
            "objective".into(),
            records
                .iter()
                .map(|r| r.objective.as_str())
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "critical_speed_kmh".into(),
            records
                .iter()
                .map(|r| r.critical_speed_kmh)
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "excitation".into(),
            records
                .iter()
                .map(|r| r.excitation.as_str())
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "runs".into(),
            records.iter().map(|r| r.runs).collect::<Vec<_>>(),
        ),
    ];
    for c in extra {
        df.with_column(c).map_err(|e| out_err(e.to_string()))?;
    }
    write_frame(path, &mut df, &table.metadata)
}

/// The metadata key that ties a part file to one hunt (plan, search settings and batching).
pub const HUNT_KEY_META: &str = "pantosweep.hunt_key";

/// Whether the part file `path` belongs to the hunt of key `key` and is complete (a part is
/// written atomically, so one that exists and has the key is whole).
pub fn part_is_complete(path: &Path, key: &str) -> bool {
    super::parquet::read_metadata(path)
        .map(|m| m.get(HUNT_KEY_META).map(String::as_str) == Some(key))
        .unwrap_or(false)
}

/// Joins the part files `parts` (in order) into `out`, atomically, with `metadata`.
pub fn merge_parts(
    parts: &[std::path::PathBuf],
    out: &Path,
    metadata: &std::collections::BTreeMap<String, String>,
) -> Result<(), OutputError> {
    let out_err = |message: String| OutputError::Write {
        path: out.to_path_buf(),
        message,
    };
    let mut joined: Option<DataFrame> = None;
    for part in parts {
        let file = std::fs::File::open(part).map_err(|source| OutputError::Io {
            path: part.clone(),
            source,
        })?;
        let df = ParquetReader::new(file)
            .finish()
            .map_err(|e| out_err(format!("{}: {e}", part.display())))?;
        joined = Some(match joined {
            None => df,
            Some(mut acc) => {
                acc.vstack_mut(&df).map_err(|e| out_err(e.to_string()))?;
                acc
            }
        });
    }
    let mut df = joined.ok_or_else(|| out_err("no part files to join".into()))?;
    let mut metadata = metadata.clone();
    metadata.remove(HUNT_KEY_META);
    write_frame(out, &mut df, &metadata)
}
