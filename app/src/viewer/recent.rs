//! Recently opened files, remembered across sessions in
//! `$XDG_CONFIG_HOME/umr-studio/recent.json` (else `~/.config/umr-studio/recent.json`), written
//! atomically. Native only: in the browser there is nothing to remember by path.

use std::path::PathBuf;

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
pub fn save(list: &[String]) -> Result<(), String> {
    let Some(path) = recent_path() else {
        return Ok(());
    };
    let dir = path.parent().map(PathBuf::from).unwrap_or_default();
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let json = serde_json::to_vec_pretty(list).map_err(|e| e.to_string())?;
    umr_core::episode::npz::write_file_atomic(&path, &json).map_err(|e| e.to_string())
}
