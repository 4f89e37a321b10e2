//! Files: reading a file whole, writing one atomically, and telling whether two paths are the
//! same file. Every write of the project (episodes, reports, the recent-files list) goes
//! through [`write_atomic`]: the bytes go to a temporary file beside the target, which is
//! synced and then renamed over it, so a crash or Ctrl-C never leaves a half-written file and a
//! reader sees the old file or the new one, never a mix.
//!
//! In the browser there is no file system; these functions then return their I/O error.

use std::io::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// A file operation that failed, naming the file and what was being done.
#[derive(Debug, thiserror::Error)]
// The operating-system error is part of the message, not a `#[source]`: a chain printer
// (anyhow's `{:#}`) would print it twice.
#[error("{file}: {action}: {error}")]
pub struct FileError {
    /// The file.
    pub file: String,
    /// What was being done (`cannot read the file`, `cannot rename ...`).
    pub action: &'static str,
    /// The operating-system error.
    pub error: std::io::Error,
}

impl FileError {
    /// A mapper from an I/O error at `path` while doing `action` to a [`FileError`].
    pub fn at(path: &Path, action: &'static str) -> impl FnOnce(std::io::Error) -> Self {
        let file = path.display().to_string();
        move |error| Self {
            file,
            action,
            error,
        }
    }
}

/// The bytes of a file, with an error that names it.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).map_err(FileError::at(path, "cannot read the file"))
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write `bytes` to `path` atomically: a temporary file in the same directory, synced, then
/// renamed over the target. The temporary file is removed when anything fails.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("a.txt");
/// umr_core::fs::write_atomic(&path, b"one").unwrap();
/// umr_core::fs::write_atomic(&path, b"two").unwrap();
/// assert_eq!(std::fs::read(&path).unwrap(), b"two");
/// assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
/// ```
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let file_name = path
        .file_name()
        .map_or_else(|| "file".into(), |f| f.to_string_lossy().into_owned());
    // No process ids in the browser (where files are not written anyway).
    #[cfg(target_arch = "wasm32")]
    let pid = 0;
    #[cfg(not(target_arch = "wasm32"))]
    let pid = std::process::id();
    let temp = dir.join(format!(
        ".{file_name}.tmp-{pid}-{}",
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        {
            let mut file = std::fs::File::create(&temp)
                .map_err(FileError::at(path, "cannot create a temporary file"))?;
            file.write_all(bytes)
                .map_err(FileError::at(path, "cannot write"))?;
            file.sync_all()
                .map_err(FileError::at(path, "cannot sync"))?;
        }
        std::fs::rename(&temp, path).map_err(FileError::at(
            path,
            "cannot rename the temporary file into place",
        ))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    result
}

/// Whether `a` and `b` name the same existing file (after resolving links and `..`).
#[must_use]
pub fn is_same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
