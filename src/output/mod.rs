//! Output: the results store ([`store`]: the on-disk layout of a sweep's part files, resume
//! checks, merge), the Parquet codec of a result table ([`parquet`]), files written atomically,
//! time series, run summaries (the names that `simulate --json`, the sweep Parquet and the
//! report share), the report and its plots.
//!
//! Output knows nothing of sweep plans: what the store must know of a run comes to it as plain
//! data ([`store::StoreSpec`]).

pub mod hunt;
pub mod parquet;
pub mod plot;
pub mod report;
pub mod store;
pub mod summary;
pub mod timeseries;

use std::io::Write;
use std::path::{Path, PathBuf};

/// Result files that cannot be read, do not fit the request, or cannot be written.
///
/// [`OutputError::is_input`] tells the user's faults (exit status 2) from failures of the
/// machine (exit status 1).
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A result file or folder (given as input, or found where a run writes) cannot be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Result files that do not fit the request (another plan's results, mixed plan hashes,
    /// missing parts, results that exist without `--resume`, not a result file at all).
    #[error("{}: {reason}", path.display())]
    Results { path: PathBuf, reason: String },
    /// Writing failed (disk full, permissions): not the user's input.
    #[error("{}: {message}", path.display())]
    Write { path: PathBuf, message: String },
}

impl OutputError {
    /// Whether the fault is in the user's input (exit status 2) rather than the machine's.
    pub fn is_input(&self) -> bool {
        !matches!(self, OutputError::Write { .. })
    }
}

/// Writes `path` atomically: the content goes to a temporary file beside it, which is renamed
/// over `path` only when complete, so a failed or killed run leaves no half-written file.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let tmp = temporary_path(path);
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        write(&mut file)?;
        file.flush()?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// The temporary name used while writing `path`: `.NAME.tmp-PID` in the same folder.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}
