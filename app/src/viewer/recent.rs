//! Recently opened files, remembered across sessions in
//! `$XDG_CONFIG_HOME/umr-studio/recent.json` (else `~/.config/umr-studio/recent.json`), written
//! atomically. Native only: in the browser there is nothing to remember by path.

use std::path::PathBuf;

use umr_core::fs::{FileError, write_atomic};

/// Why the list could not be saved.
#[derive(Debug, thiserror::Error)]
pub enum RecentError {
    /// The config folder could not be created.
    #[error("{}: cannot create the folder: {source}", folder.display())]
    Folder {
        /// The folder.
        folder: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The list could not be serialised.
    #[error("cannot serialise the recent files: {0}")]
    Json(#[from] serde_json::Error),
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] FileError),
}

/// Where the list is kept (`None` when no home or config directory is known, or in the browser).
#[must_use]
pub fn recent_path() -> Option<PathBuf> {
    if cfg!(target_arch = "wasm32") {
        return None;
    }
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("umr-studio").join("recent.json"))
}

/// The remembered list (empty when there is none or it cannot be read).
#[must_use]
pub fn load() -> Vec<String> {
    recent_path()
        .and_then(|p| std::fs::read(p).ok())
        .and_then(|bytes| serde_json::from_slice::<Vec<String>>(&bytes).ok())
        .unwrap_or_default()
}

/// Remember `list` (temporary file, then rename).
pub fn save(list: &[String]) -> Result<(), RecentError> {
    let Some(path) = recent_path() else {
        return Ok(());
    };
    let folder = path.parent().map(PathBuf::from).unwrap_or_default();
    std::fs::create_dir_all(&folder).map_err(|source| RecentError::Folder {
        folder: folder.clone(),
        source,
    })?;
    let json = serde_json::to_vec_pretty(list)?;
    Ok(write_atomic(&path, &json)?)
}
