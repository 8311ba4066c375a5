//! Time series of one run: t (s), x (m), z_H (m), z_F (m), F_c (N), the rail's uplift (m), and
//! where the run has them the filtered force (N), the rails' shares over an overlap (N), a
//! chain's masses (m) and a train's trailing collectors' F_c (N) and uplift (m); Parquet or
//! CSV, streamed.
//!
//! [`SeriesWriter`] takes the samples as the run makes them (`engine::cpu::run_single_into`):
//! CSV line by line, Parquet in row groups of [`ROWS_PER_GROUP`] samples, so memory stays
//! bounded however long the run. It writes to a temporary file beside the target and renames
//! it into place in [`SeriesWriter::finish`]; a run that fails leaves nothing visible. A Parquet
//! series carries the run's provenance as key-value metadata (`simulate` gives the version, the
//! source revision, the speed, the model, Δt and the whole parameter set: `output::parquet::meta`).

use super::temporary_path;
use crate::record::Sample;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Samples per Parquet row group (and the most held in memory).
pub const ROWS_PER_GROUP: usize = 65_536;

enum Sink {
    Csv(BufWriter<File>),
    Parquet {
        /// Boxed: the batched writer is large beside the CSV writer.
        writer: Box<polars::io::parquet::write::BatchedWriter<File>>,
        buffer: Vec<Sample>,
    },
}

/// A time series being written (see the module doc).
pub struct SeriesWriter {
    path: PathBuf,
    tmp: PathBuf,
    sink: Option<Sink>,
    /// The columns written, in order.
    columns: Vec<SeriesColumn>,
    /// The first write error: later samples are dropped, [`SeriesWriter::finish`] reports it.
    fault: Option<String>,
}

/// Which columns a series holds beyond `t_s, x_m, z_head_m, z_frame_m, contact_force_n,
/// rail_uplift_m`, which every series has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeriesLayout {
    /// `z_mass_1_m` … `z_mass_n_m`: every mass of a chain collector (0: none).
    pub masses: usize,
    /// `contact_force_filtered_n`: F_c through the run's low-pass.
    pub filtered: bool,
    /// `contact_force_rail_a_n`, `contact_force_rail_b_n`: what the 1st, 3rd … and the 2nd,
    /// 4th … rail of a line of several sections carry.
    pub sections: bool,
    /// `contact_force_collector_k_n` and `rail_uplift_collector_k_m`, k = 1 … this: a train's
    /// collectors behind the leading one (0: one collector).
    pub trailing: usize,
}

/// A column of a series: its name and a sample's value.
type SeriesColumn = (String, Box<dyn Fn(&Sample) -> f64>);

impl SeriesLayout {
    /// The layout of a run of `p`: the chain collector's masses, the filtered force where a
    /// low-pass is set, the rails' shares on a line of sections, a train's trailing collectors.
    pub fn of(p: &crate::params::Params) -> SeriesLayout {
        let chain = p.pantograph.model == crate::params::CollectorModel::Chain;
        SeriesLayout {
            masses: if chain {
                crate::model::chain::ChainSpec::of(&p.pantograph)
                    .len()
                    .min(crate::record::SAMPLE_MASSES)
            } else {
                0
            },
            filtered: p.simulation.lowpass_hz > 0.0,
            sections: p.catenary.sections > 1,
            trailing: (p.train.collectors() - 1).min(crate::record::SAMPLE_TRAILING),
        }
    }

    /// The columns, in the order a file holds them (docs/reliability.md lists them with units).
    fn columns(&self) -> Vec<SeriesColumn> {
        let mut c: Vec<SeriesColumn> = vec![
            ("t_s".into(), Box::new(|s: &Sample| s.t)),
            ("x_m".into(), Box::new(|s: &Sample| s.x)),
            ("z_head_m".into(), Box::new(|s: &Sample| s.z_head)),
            ("z_frame_m".into(), Box::new(|s: &Sample| s.z_frame)),
            (
                "contact_force_n".into(),
                Box::new(|s: &Sample| s.contact_force),
            ),
        ];
        if self.filtered {
            c.push((
                "contact_force_filtered_n".into(),
                Box::new(|s: &Sample| s.filtered_force),
            ));
        }
        c.push(("rail_uplift_m".into(), Box::new(|s: &Sample| s.rail_uplift)));
        if self.sections {
            c.push((
                "contact_force_rail_a_n".into(),
                Box::new(|s: &Sample| s.rail_forces[0]),
            ));
            c.push((
                "contact_force_rail_b_n".into(),
                Box::new(|s: &Sample| s.rail_forces[1]),
            ));
        }
        for i in 0..self.masses {
            c.push((
                format!("z_mass_{}_m", i + 1),
                Box::new(move |s: &Sample| s.masses[i]),
            ));
        }
        for k in 0..self.trailing {
            c.push((
                format!("contact_force_collector_{}_n", k + 1),
                Box::new(move |s: &Sample| s.trailing_forces[k]),
            ));
            c.push((
                format!("rail_uplift_collector_{}_m", k + 1),
                Box::new(move |s: &Sample| s.trailing_uplifts[k]),
            ));
        }
        c
    }
}

fn frame(columns: &[SeriesColumn], samples: &[Sample]) -> PolarsResult<DataFrame> {
    DataFrame::new_infer_height(
        columns
            .iter()
            .map(|(name, value)| {
                Column::new(
                    name.as_str().into(),
                    samples.iter().map(value).collect::<Vec<f64>>(),
                )
            })
            .collect(),
    )
}

impl SeriesWriter {
    /// Starts the series `path` with the columns of `layout`: Parquet for `.parquet`, CSV for
    /// `.csv`.
    pub fn create(path: &Path, layout: SeriesLayout) -> Result<SeriesWriter, String> {
        Self::create_with_metadata(path, layout, &BTreeMap::new())
    }

    /// [`SeriesWriter::create`], the Parquet file carrying `metadata` as its key-value metadata
    /// (a CSV file carries none: it stays plain columns for any reader).
    pub fn create_with_metadata(
        path: &Path,
        layout: SeriesLayout,
        metadata: &BTreeMap<String, String>,
    ) -> Result<SeriesWriter, String> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !matches!(ext, "parquet" | "csv") {
            return Err(format!(
                "unknown time-series format `.{ext}`: use .parquet or .csv"
            ));
        }
        let tmp = temporary_path(path);
        let file = File::create(&tmp).map_err(|e| e.to_string())?;
        let columns = layout.columns();
        let sink = if ext == "csv" {
            let mut w = BufWriter::new(file);
            let names: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
            writeln!(w, "{}", names.join(",")).map_err(|e| e.to_string())?;
            Sink::Csv(w)
        } else {
            let schema = frame(&columns, &[])
                .map_err(|e| e.to_string())?
                .schema()
                .as_ref()
                .clone();
            let kv: Vec<(String, String)> = metadata
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            let writer = ParquetWriter::new(file)
                .with_key_value_metadata(Some(KeyValueMetadata::from_static(kv)))
                .batched(&schema)
                .map_err(|e| e.to_string())?;
            Sink::Parquet {
                writer: Box::new(writer),
                buffer: Vec::with_capacity(ROWS_PER_GROUP),
            }
        };
        Ok(SeriesWriter {
            path: path.to_path_buf(),
            tmp,
            columns,
            sink: Some(sink),
            fault: None,
        })
    }

    /// Adds one sample.
    pub fn push(&mut self, s: Sample) {
        if self.fault.is_some() {
            return;
        }
        let result = match self.sink.as_mut() {
            Some(Sink::Csv(w)) => {
                let line: Vec<String> = self
                    .columns
                    .iter()
                    .map(|(_, v)| v(&s).to_string())
                    .collect();
                writeln!(w, "{}", line.join(",")).map_err(|e| e.to_string())
            }
            Some(Sink::Parquet { writer, buffer }) => {
                buffer.push(s);
                if buffer.len() == ROWS_PER_GROUP {
                    let r = frame(&self.columns, buffer).and_then(|df| writer.write_batch(&df));
                    buffer.clear();
                    r.map_err(|e| e.to_string())
                } else {
                    Ok(())
                }
            }
            None => Ok(()),
        };
        if let Err(e) = result {
            self.fault = Some(e);
        }
    }

    /// Writes what is left and puts the file in place; the first write error, if any, instead.
    pub fn finish(mut self) -> Result<(), String> {
        if let Some(e) = self.fault.take() {
            return Err(e);
        }
        let file = match self.sink.take() {
            Some(Sink::Csv(w)) => w.into_inner().map_err(|e| e.to_string())?,
            Some(Sink::Parquet { mut writer, buffer }) => {
                if !buffer.is_empty() {
                    let df = frame(&self.columns, &buffer).map_err(|e| e.to_string())?;
                    writer.write_batch(&df).map_err(|e| e.to_string())?;
                }
                writer.finish().map_err(|e| e.to_string())?;
                File::open(&self.tmp).map_err(|e| e.to_string())?
            }
            None => return Err("the series was already finished".into()),
        };
        file.sync_all().map_err(|e| e.to_string())?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| e.to_string())
    }
}

impl Drop for SeriesWriter {
    /// A series that was not finished leaves no file behind.
    fn drop(&mut self) {
        if self.sink.is_some() || self.fault.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `samples` to `path` at once, with the columns of `layout` (a [`SeriesWriter`] fed
/// from a slice).
pub fn write(path: &Path, layout: SeriesLayout, samples: &[Sample]) -> Result<(), String> {
    let mut w = SeriesWriter::create(path, layout)?;
    for s in samples {
        w.push(*s);
    }
    w.finish()
}
