//! The one check every writing command makes before it reads anything: an output is never one
//! of the command's inputs, and an existing output is replaced only with `--force`; and
//! [`is_inside`], for outputs that must not land in an input directory.

use std::path::Path;

use umr_core::fs::is_same_file;

use crate::AppError;

/// Check `outputs` against `inputs` (see the module docs).
pub fn check_outputs<I, O>(inputs: &[I], outputs: &[O], force: bool) -> Result<(), AppError>
where
    I: AsRef<Path>,
    O: AsRef<Path>,
{
    for output in outputs {
        let output = output.as_ref();
        if let Some(input) = inputs.iter().find(|i| is_same_file(i.as_ref(), output)) {
            return Err(AppError::WouldOverwriteSource {
                output: output.display().to_string(),
                input: input.as_ref().display().to_string(),
            });
        }
        if output.exists() && !force {
            return Err(AppError::OutputExists(output.display().to_string()));
        }
    }
    Ok(())
}

/// Whether `path` (which may not exist yet) is `dir` or lies inside it.
#[must_use]
pub fn is_inside(path: &Path, dir: &Path) -> bool {
    let Ok(dir) = std::fs::canonicalize(dir) else {
        return false;
    };
    // Resolve the deepest part of `path` that exists, then append the rest.
    let mut existing = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut rest = Vec::new();
    while !existing.exists() {
        match (
            existing.file_name().map(ToOwned::to_owned),
            existing.parent(),
        ) {
            (Some(name), Some(parent)) => {
                rest.push(name);
                existing = parent.to_path_buf();
            }
            _ => return false,
        }
    }
    let Ok(mut resolved) = std::fs::canonicalize(&existing) else {
        return false;
    };
    for name in rest.into_iter().rev() {
        resolved.push(name);
    }
    resolved.starts_with(dir)
}
