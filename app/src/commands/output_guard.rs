//! The one check every writing command makes before it reads anything: an output is never one
//! of the command's inputs, and an existing output is replaced only with `--force`.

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
