//! `umr export-ply FILE --frame T --out x.ply`: one frame's cloud as a binary PLY, its colours
//! and per-point layers as vertex properties ([`umr_core::episode::ply`]), written atomically
//! and never over an input.

use std::path::PathBuf;

use umr_core::EpisodeError;
use umr_core::episode::ply::frame_ply;
use umr_core::episode::read_npz_file;
use umr_core::fs::write_atomic;

use super::output_guard::check_outputs;
use crate::AppError;

/// What `export-ply` does.
#[derive(Debug, Clone)]
pub struct ExportPlyOptions {
    /// The episode.
    pub input: PathBuf,
    /// The frame written.
    pub frame: usize,
    /// The PLY file.
    pub output: PathBuf,
    /// Replace an existing output (never the input).
    pub force: bool,
}

/// Export.
///
/// # Errors
/// [`AppError`] for a bad episode or frame, or an output that exists or is the input.
pub fn run(options: &ExportPlyOptions) -> Result<String, AppError> {
    check_outputs(
        std::slice::from_ref(&options.input),
        std::slice::from_ref(&options.output),
        options.force,
    )?;
    let episode = read_npz_file(&options.input)?;
    let bytes = frame_ply(&episode, options.frame)
        .map_err(|kind| EpisodeError::new(options.input.display().to_string(), kind))?;
    write_atomic(&options.output, &bytes)?;
    let layers: Vec<&str> = episode
        .layers()
        .iter()
        .filter(|l| l.kind() == umr_core::episode::LayerKind::Point)
        .map(|l| l.name.as_str())
        .collect();
    Ok(format!(
        "wrote {} (frame {}, {} points, properties: x y z{}{}{})",
        options.output.display(),
        options.frame,
        episode.points_per_frame(),
        if episode.colors().is_some() {
            " red green blue"
        } else {
            ""
        },
        if layers.is_empty() { "" } else { " " },
        layers.join(" ")
    ))
}
