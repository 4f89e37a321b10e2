//! `umr info FILE [--json]`: what an episode holds.

use std::fmt::Write as _;
use std::path::Path;

use umr_core::episode::{EpisodeSummary, read_npz_file};

use crate::AppError;

/// Summarise the episode at `path`, as JSON (`json`) or as text.
pub fn info(path: &Path, json: bool) -> Result<String, AppError> {
    let episode = read_npz_file(path)?;
    let summary = EpisodeSummary::of(&episode);
    if json {
        return Ok(serde_json::to_string_pretty(&summary)?);
    }
    let mut out = String::new();
    let events: Vec<String> = summary
        .gripper_events
        .iter()
        .map(|e| format!("{} at frame {}", e.kind.name(), e.frame))
        .collect();
    let _ = writeln!(out, "file              {}", path.display());
    let _ = writeln!(out, "frames            {}", summary.frames);
    let _ = writeln!(out, "points per frame  {}", summary.points_per_frame);
    let _ = writeln!(out, "duration          {:.3} s", summary.duration_s);
    let _ = writeln!(
        out,
        "gripper events    {}",
        if events.is_empty() {
            "none".to_string()
        } else {
            events.join(", ")
        }
    );
    let _ = writeln!(out, "ee path length    {:.4} m", summary.ee_path_length_m);
    let _ = writeln!(out, "bbox min          {:?} m", summary.bbox_min);
    let _ = writeln!(out, "bbox max          {:?} m", summary.bbox_max);
    let _ = writeln!(
        out,
        "colors            {}",
        if summary.has_colors { "yes" } else { "no" }
    );
    let _ = writeln!(
        out,
        "layers            {}",
        if summary.layers.is_empty() {
            "none".to_string()
        } else {
            summary.layers.join(", ")
        }
    );
    if let Some(text) = &summary.instruction {
        let _ = writeln!(out, "instruction       {text}");
    }
    Ok(out)
}
