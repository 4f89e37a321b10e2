//! `umr convert IN OUT`: read, validate and rewrite an episode (stored ↔ compressed), optionally
//! keeping a seeded subset of points or importing layers from another NPZ (such as ground-truth
//! labels). The output is written atomically and never over the input.

use std::path::{Path, PathBuf};

use umr_core::EpisodeError;
use umr_core::episode::npz::{check_not_source, read_file_bytes, read_npz_arrays};
use umr_core::episode::subsample::random_indices;
use umr_core::episode::{Compression, EpisodeSummary, Layer, read_npz_file, write_npz_file};

use crate::AppError;

/// What `convert` does besides rewriting.
#[derive(Debug, Clone, Default)]
pub struct ConvertOptions {
    /// Stored or Deflate.
    pub compression: Compression,
    /// Keep at most this many points per frame (the same seeded subset in every frame).
    pub max_points: Option<usize>,
    /// Seed of the subset.
    pub seed: u64,
    /// Import every (T, N) or (T,) numeric array of this NPZ as a layer.
    pub layers_from: Option<PathBuf>,
    /// Replace an existing output file (never the input).
    pub force: bool,
}

/// Convert `input` to `output`; returns a one-line report.
pub fn convert(input: &Path, output: &Path, options: &ConvertOptions) -> Result<String, AppError> {
    check_not_source(input, output)?;
    if let Some(layers) = &options.layers_from {
        check_not_source(layers, output)?;
    }
    if output.exists() && !options.force {
        return Err(AppError::OutputExists(output.display().to_string()));
    }
    let mut episode = read_npz_file(input)?;
    if let Some(path) = &options.layers_from {
        let name = path.display().to_string();
        let bytes = read_file_bytes(path)?;
        let arrays = read_npz_arrays(&bytes).map_err(|kind| EpisodeError::new(&name, kind))?;
        let (t, n) = (episode.frames(), episode.points_per_frame());
        for (key, array) in arrays {
            let fits = array.data.is_numeric() && (array.shape == [t, n] || array.shape == [t]);
            if fits && !umr_core::episode::model::RESERVED_KEYS.contains(&key.as_str()) {
                episode
                    .set_layer(Layer { name: key, array })
                    .map_err(|kind| EpisodeError::new(&name, kind))?;
            }
        }
    }
    if let Some(max) = options.max_points {
        if max == 0 {
            return Err(AppError::InvalidArgument(
                "--max-points must be at least 1".into(),
            ));
        }
        let keep = random_indices(episode.points_per_frame(), max, options.seed);
        episode = episode
            .select_points(&keep)
            .map_err(|kind| EpisodeError::new(input.display().to_string(), kind))?;
    }
    write_npz_file(output, &episode, options.compression)?;
    let summary = EpisodeSummary::of(&episode);
    Ok(format!(
        "wrote {} ({} frames, {} points per frame, layers: [{}])",
        output.display(),
        summary.frames,
        summary.points_per_frame,
        summary.layers.join(", ")
    ))
}
