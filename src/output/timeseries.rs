//! Time series of one run: t (s), z_H (m), z_F (m), F_c (N), as Parquet or CSV.

use super::write_atomically;
use crate::record::Sample;
use polars::prelude::*;
use std::io::Write;
use std::path::Path;

/// Writes `samples` to `path`: Parquet for `.parquet`, CSV for `.csv`.
pub fn write(path: &Path, samples: &[Sample]) -> Result<(), String> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    match ext {
        "parquet" => {
            let mut df = DataFrame::new_infer_height(vec![
                Column::new(
                    "t_s".into(),
                    samples.iter().map(|s| s.t).collect::<Vec<_>>(),
                ),
                Column::new(
                    "z_head_m".into(),
                    samples.iter().map(|s| s.z_head).collect::<Vec<_>>(),
                ),
                Column::new(
                    "z_frame_m".into(),
                    samples.iter().map(|s| s.z_frame).collect::<Vec<_>>(),
                ),
                Column::new(
                    "contact_force_n".into(),
                    samples.iter().map(|s| s.contact_force).collect::<Vec<_>>(),
                ),
            ])
            .map_err(|e| e.to_string())?;
            write_atomically(path, |f| {
                ParquetWriter::new(f)
                    .finish(&mut df)
                    .map(|_| ())
                    .map_err(std::io::Error::other)
            })
            .map_err(|e| e.to_string())
        }
        "csv" => write_atomically(path, |f| {
            let mut w = std::io::BufWriter::new(f);
            writeln!(w, "t_s,z_head_m,z_frame_m,contact_force_n")?;
            for s in samples {
                writeln!(w, "{},{},{},{}", s.t, s.z_head, s.z_frame, s.contact_force)?;
            }
            w.flush()
        })
        .map_err(|e| e.to_string()),
        other => Err(format!(
            "unknown time-series format `.{other}`: use .parquet or .csv"
        )),
    }
}
