//! Output: files written atomically, time series, run summaries (the names that `simulate
//! --json`, the sweep Parquet and the report share).

pub mod parquet;
pub mod plot;
pub mod report;
pub mod summary;
pub mod timeseries;

use std::io::Write;
use std::path::{Path, PathBuf};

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
