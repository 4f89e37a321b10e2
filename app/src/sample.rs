//! The bundled sample demonstration that the viewer and the web page open by default.

use std::path::PathBuf;

/// File name of the bundled sample in `assets/`.
pub const SAMPLE_FILE_NAME: &str = "sample_lift.npz";

/// Path of the bundled sample: `$UMR_SAMPLE` if set, else `<workspace>/assets/sample_lift.npz`.
#[must_use]
pub fn sample_path() -> PathBuf {
    if let Some(path) = std::env::var_os("UMR_SAMPLE") {
        return PathBuf::from(path);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("assets")
        .join(SAMPLE_FILE_NAME)
}
