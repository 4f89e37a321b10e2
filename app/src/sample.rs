//! The bundled sample demonstration that the viewer and `umr info` open by default, found at
//! run time (never a path of the machine that built the binary): `$UMR_SAMPLE` when set, else
//! `assets/sample_lift.npz` next to the executable (an installed copy), else the workspace's
//! `assets/` in the current directory or one above it (`cargo run` from anywhere in the
//! checkout).

use std::path::{Path, PathBuf};

/// File name of the bundled sample in `assets/`.
pub const SAMPLE_FILE_NAME: &str = "sample_lift.npz";
/// The environment variable that names another sample.
pub const SAMPLE_ENV: &str = "UMR_SAMPLE";

/// The sample was found nowhere.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "the bundled sample {SAMPLE_FILE_NAME} is not in any of {}; set {SAMPLE_ENV} to an episode",
    .looked_in.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
)]
pub struct SampleNotFound {
    /// The places looked in, in order.
    pub looked_in: Vec<PathBuf>,
}

/// The candidates, in order (see the module docs); `$UMR_SAMPLE` is taken as given.
fn candidates(executable: Option<&Path>, current_dir: Option<&Path>) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Some(dir) = executable.and_then(Path::parent) {
        out.push(dir.join("assets").join(SAMPLE_FILE_NAME));
    }
    if let Some(dir) = current_dir {
        out.extend(
            dir.ancestors()
                .map(|d| d.join("assets").join(SAMPLE_FILE_NAME)),
        );
    }
    out
}

/// Path of the bundled sample (see the module docs).
pub fn sample_path() -> Result<PathBuf, SampleNotFound> {
    if let Some(path) = std::env::var_os(SAMPLE_ENV) {
        return Ok(PathBuf::from(path));
    }
    let executable = std::env::current_exe().ok();
    let current_dir = std::env::current_dir().ok();
    let looked_in = candidates(executable.as_deref(), current_dir.as_deref());
    looked_in
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or(SampleNotFound { looked_in })
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::candidates;

    #[test]
    fn next_to_the_executable_first_then_up_from_the_current_directory() {
        let found = candidates(Some(Path::new("/opt/umr/umr")), Some(Path::new("/w/x/app")));
        let found: Vec<String> = found.iter().map(|p| p.display().to_string()).collect();
        assert_eq!(
            found,
            [
                "/opt/umr/assets/sample_lift.npz",
                "/w/x/app/assets/sample_lift.npz",
                "/w/x/assets/sample_lift.npz",
                "/w/assets/sample_lift.npz",
                "/assets/sample_lift.npz",
            ]
        );
    }
}
