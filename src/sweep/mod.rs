//! Sweep files, plans and shards: what the user wrote ([`spec::SweepSpec`]), what will run
//! ([`plan::SweepPlan`]: the base, the axes and a hash, each instance's full, validated
//! parameters computed from its stable id on demand), which slice of it this process runs
//! ([`shard::Shard`], whose ids are computed too) and the run itself ([`run`]), streamed to the
//! results store ([`crate::output::store`]).
//!
//! The layers keep the ripgrep habit of raw input vs a validated plan: every fault of a sweep
//! file is found by [`plan::SweepPlan::from_file`], and every fault of an instance by
//! [`plan::SweepPlan::check`] before a run writes anything; each names the file, the line or
//! key, and the value.

pub mod converge;
pub mod fit;
pub mod hunt;
pub mod plan;
pub mod run;
pub mod sensitivity;
pub mod shard;
pub mod spec;

use crate::error::ParamError;
use crate::output::OutputError;
use std::path::PathBuf;

/// A sweep that cannot be planned, sharded, run or merged.
///
/// [`SweepError::is_input`] tells the user's faults (exit status 2) from failures of the
/// machine (exit status 1).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file (or a result file given as input) cannot be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The sweep file is not valid TOML or does not have the sweep file's shape.
    #[error("{}{}: {message}", file.display(), at_line(*line))]
    Parse {
        file: PathBuf,
        line: Option<usize>,
        message: String,
    },
    /// A key of the sweep file has a value the planner rejects.
    #[error("{}{}: `{key}` = {value}: {reason}", file.display(), at_line(*line))]
    Invalid {
        file: PathBuf,
        line: Option<usize>,
        key: String,
        value: String,
        reason: String,
    },
    /// A parameter key or value rejected by [`crate::params::ParamsBuilder`] (its origin names
    /// the sweep file and the line of the axis or `[set]`).
    #[error(transparent)]
    Params(#[from] ParamError),
    /// One expanded instance is not a valid parameter set.
    #[error("{}: instance {id} ({values}): {source}", file.display())]
    Instance {
        file: PathBuf,
        id: u64,
        values: String,
        source: Box<ParamError>,
    },
    /// `--shard I/N` or the environment variables it defaults from.
    #[error("{origin} = {value}: {reason}")]
    Shard {
        origin: String,
        value: String,
        reason: String,
    },
    /// The results store: result files that do not fit the request (another plan's results,
    /// mixed plan hashes, missing parts, results that exist without `--resume`), or writing
    /// them failed (see [`OutputError::is_input`]).
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The engine failed.
    #[error(transparent)]
    Engine(#[from] crate::error::SimError),
    /// Stopped on request (the stop flag: a signal) after a complete part; `--resume` finishes
    /// the run.
    #[error("{}: stopped with {parts_left} part(s) left: run it again with --resume to finish", shard_dir.display())]
    Interrupted {
        shard_dir: PathBuf,
        parts_left: usize,
    },
}

impl SweepError {
    /// Whether the fault is in the user's input (exit status 2) rather than the machine's.
    pub fn is_input(&self) -> bool {
        match self {
            SweepError::Output(e) => e.is_input(),
            SweepError::Engine(e) => e.is_input(),
            SweepError::Interrupted { .. } => false,
            _ => true,
        }
    }
}

fn at_line(line: Option<usize>) -> String {
    line.map(|l| format!(":{l}")).unwrap_or_default()
}

/// The 1-based line of byte `offset` in `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}
