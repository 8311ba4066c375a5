//! Output: the results store ([`store`]: the on-disk layout of a sweep's part files, resume
//! checks, merge), the Parquet codec of a result table ([`parquet`]), files written atomically,
//! time series and their figure ([`series_plot`]), run summaries (the names that `simulate --json`, the sweep Parquet and the
//! report share), the report and its plots.
//!
//! Output knows nothing of sweep plans: what the store must know of a run comes to it as plain
//! data ([`store::StoreSpec`]).

pub mod hunt;
pub mod merge;
pub mod parquet;
pub mod parts;
pub mod plot;
pub mod report;
pub mod series_plot;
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

/// The temporary name used while writing `path`, in the same folder:
/// `.NAME.tmp-HOST-PID-TAG`, HOST this machine's name, PID this process's id and TAG a random
/// number drawn once per process, so that writers on different nodes of a shared file system
/// (or a PID reused after a reboot) never share a name. [`Writer::of_temporary`] reads it back.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let me = Writer::this_process();
    path.with_file_name(format!(
        ".{name}.tmp-{}-{}-{:016x}",
        me.host, me.pid, me.tag
    ))
}

/// Who writes a temporary file: the fields of its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Writer {
    pub host: String,
    pub pid: u32,
    pub tag: u64,
}

impl Writer {
    /// This process.
    pub fn this_process() -> Writer {
        use std::hash::{BuildHasher, Hasher};
        use std::sync::OnceLock;
        static TAG: OnceLock<u64> = OnceLock::new();
        let tag = *TAG.get_or_init(|| {
            let mut h = std::collections::hash_map::RandomState::new().build_hasher();
            h.write_u32(std::process::id());
            h.finish()
        });
        Writer {
            host: host_name(),
            pid: std::process::id(),
            tag,
        }
    }

    /// The writer of a temporary file named by [`temporary_path`], or `None` for any other name
    /// (an older build's `.NAME.tmp-PID`, say).
    pub fn of_temporary(file_name: &str) -> Option<Writer> {
        let (_, rest) = file_name.rsplit_once(".tmp-")?;
        let mut fields = rest.rsplitn(3, '-');
        let tag = u64::from_str_radix(fields.next()?, 16).ok()?;
        let pid = fields.next()?.parse().ok()?;
        let host = fields.next()?.to_string();
        Some(Writer { host, pid, tag })
    }

    /// Whether this writer is certainly gone: a process of this host that no longer runs (from
    /// `/proc`, on Linux). A writer on another host, or where that cannot be told, may be alive.
    pub fn is_gone(&self) -> bool {
        let here = Writer::this_process();
        if self.host != here.host {
            return false;
        }
        if self.pid == here.pid {
            return self.tag != here.tag;
        }
        let proc = Path::new("/proc");
        proc.is_dir() && !proc.join(self.pid.to_string()).exists()
    }
}

/// This machine's host name (Linux's `/proc/sys/kernel/hostname`, else `HOSTNAME`, else
/// `localhost`), with `-` and `/` replaced so that it stays one field of a file name.
fn host_name() -> String {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|n| n.trim().to_string())
        .filter(|n| !n.is_empty())
        .unwrap_or_else(|| "localhost".into());
    name.replace(['-', '/', '.'], "_")
}

/// `n` and `noun`, the noun in the plural unless n = 1: "1 part", "3 parts", "2 batches"
/// (regular English plurals only).
pub fn count_of(n: u64, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else if ["s", "x", "ch", "sh"].iter().any(|e| noun.ends_with(e)) {
        format!("{n} {noun}es")
    } else {
        format!("{n} {noun}s")
    }
}
