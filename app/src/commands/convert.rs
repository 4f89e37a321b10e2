//! `umr convert IN OUT`: read, validate and rewrite an episode (stored ↔ compressed; a hand
//! demonstration gets the `ee_pose` and `gripper` of its virtual gripper), optionally
//! keeping a seeded subset of points (and the same subset of its ground truth, written beside
//! the output) or importing layers from another NPZ (such as ground-truth labels). Outputs are
//! written atomically and never over an input.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use umr_core::episode::hand::HandOptions;
use umr_core::episode::layer_names::LABELS;
use umr_core::episode::npz::read_npz_file_with;
use umr_core::episode::npz::{read_npz_arrays_file, write_npz_arrays_file};
use umr_core::episode::subsample::random_indices;
use umr_core::episode::truth::select_truth_points;
use umr_core::episode::{Compression, EpisodeSummary, write_npz_file};
use umr_core::{EpisodeError, EpisodeErrorKind};

use super::output_guard::check_outputs;
use crate::AppError;

/// What `convert` does.
#[derive(Debug, Clone, Default)]
pub struct ConvertOptions {
    /// The episode read.
    pub input: PathBuf,
    /// The episode written.
    pub output: PathBuf,
    /// Stored or Deflate.
    pub compression: Compression,
    /// Keep at most this many points per frame (the same seeded subset in every frame).
    pub max_points: Option<usize>,
    /// Seed of the subset.
    pub seed: u64,
    /// Import every (T, N) or (T,) numeric array of this NPZ as a layer.
    pub layers_from: Option<PathBuf>,
    /// The input's ground truth, reduced alike and written as [`truth_output`].
    pub truth: Option<PathBuf>,
    /// How a hand demonstration becomes a gripper.
    pub hand: HandOptions,
    /// Replace existing outputs (never an input).
    pub force: bool,
}

/// Where the reduced ground truth of `output` goes: `<output stem>.truth.npz` beside it.
#[must_use]
pub fn truth_output(output: &Path) -> PathBuf {
    output.with_extension("truth.npz")
}

/// Convert as `options` say; returns a report.
pub fn convert(options: &ConvertOptions) -> Result<String, AppError> {
    let (input, output) = (&options.input, &options.output);
    let mut inputs = vec![input.clone()];
    inputs.extend(options.layers_from.iter().cloned());
    inputs.extend(options.truth.iter().cloned());
    let mut outputs = vec![output.clone()];
    outputs.extend(options.truth.as_ref().map(|_| truth_output(output)));
    check_outputs(&inputs, &outputs, options.force)?;
    let mut episode = read_npz_file_with(input, &options.hand)?;
    let (t, n) = (episode.frames(), episode.points_per_frame());
    if let Some(path) = &options.layers_from {
        let arrays = read_npz_arrays_file(path)?;
        episode
            .import_layers(arrays)
            .map_err(|kind| EpisodeError::new(path.display().to_string(), kind))?;
    }
    let keep = options
        .max_points
        .map(|max| random_indices(n, max, options.seed));
    if let Some(keep) = &keep {
        episode = episode
            .select_points(keep)
            .map_err(|kind| EpisodeError::new(input.display().to_string(), kind))?;
    }
    let truth = options
        .truth
        .as_ref()
        .map(|path| -> Result<_, AppError> {
            let arrays = read_npz_arrays_file(path)?;
            if !arrays
                .iter()
                .any(|(_, a)| a.shape.len() >= 2 && a.shape[..2] == [t, n])
            {
                return Err(EpisodeError::new(
                    path.display().to_string(),
                    EpisodeErrorKind::BadArray {
                        key: LABELS.into(),
                        message: format!(
                            "no per-point array of shape ({t}, {n}) like the episode's"
                        ),
                    },
                )
                .into());
            }
            let all: Vec<usize> = (0..n).collect();
            Ok(select_truth_points(
                arrays,
                t,
                n,
                keep.as_deref().unwrap_or(&all),
            ))
        })
        .transpose()?;
    write_npz_file(output, &episode, options.compression)?;
    let mut report = {
        let summary = EpisodeSummary::of(&episode);
        format!(
            "wrote {} ({} frames, {} points per frame, layers: [{}])",
            output.display(),
            summary.frames,
            summary.points_per_frame,
            summary.layers.join(", ")
        )
    };
    if let Some(arrays) = truth {
        let path = truth_output(output);
        write_npz_arrays_file(&path, &arrays, options.compression)?;
        let _ = write!(report, "; wrote {}", path.display());
    }
    Ok(report)
}
