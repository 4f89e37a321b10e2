//! `umr manifest merge IN... --out MERGED.jsonl`: the shards' manifests of a dataset run as one
//! (see [`crate::batch::manifest::merge_files`]), with the counts a dataset's owner checks: how
//! many inputs, how many done, which failed.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::AppError;
use crate::batch::Status;
use crate::batch::manifest::merge_files;

/// Merge `inputs` into `out`; returns the report.
///
/// # Errors
/// A manifest cannot be read or `out` written.
pub fn merge(out: &Path, inputs: &[PathBuf], json: bool) -> Result<String, AppError> {
    let report = merge_files(out, inputs)?;
    let failed: Vec<_> = report
        .lines
        .iter()
        .filter(|l| l.status == Status::Failed)
        .collect();
    if json {
        return Ok(serde_json::to_string_pretty(&serde_json::json!({
            "out": out.display().to_string(),
            "lines_read": report.read,
            "inputs": report.lines.len(),
            "ok": report.lines.len() - failed.len(),
            "failed": failed.iter().map(|l| &l.relative).collect::<Vec<_>>(),
            "unreadable_lines": report.unreadable,
        }))?);
    }
    let mut text = format!(
        "merged {} line(s) into {} input(s): {} ok, {} failed; wrote {}",
        report.read,
        report.lines.len(),
        report.lines.len() - failed.len(),
        failed.len(),
        out.display()
    );
    if !report.unreadable.is_empty() {
        let _ = write!(
            text,
            "\nskipped {} unreadable line(s) (a killed run's torn line?): {}",
            report.unreadable.len(),
            report.unreadable.join(", ")
        );
    }
    for line in failed {
        let _ = write!(
            text,
            "\nfailed {}: {}",
            line.relative,
            line.error.as_deref().unwrap_or("")
        );
    }
    Ok(text)
}
