//! `umr convert IN OUT`: read, validate and rewrite an episode (stored ↔ compressed; a hand
//! demonstration gets the `ee_pose` and `gripper` of its virtual gripper; a dataset of another
//! format — a DP3 zarr — is imported through [`umr_core::import`], one episode with
//! `--episode K`, else all of them into the directory OUT as `episode_000.npz` …), optionally
//! keeping a seeded subset of points (and the same subset of its ground truth, written beside
//! the output) or importing layers from another NPZ (such as ground-truth labels). Outputs are
//! written atomically and never over an input.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use umr_core::episode::hand::HandOptions;
use umr_core::episode::layer_names::LABELS;
use umr_core::episode::npz::{read_npz_arrays_file, write_npz_arrays_file};
use umr_core::episode::subsample::random_indices;
use umr_core::episode::truth::select_truth_points;
use umr_core::episode::{Compression, EpisodeSummary, write_npz_file};
use umr_core::import::depth_cloud::CameraSpec;
use umr_core::import::{ImportOptions, Imported, StateLayout, read_episodes};
use umr_core::{EpisodeError, EpisodeErrorKind};

use super::output_guard::{check_outputs, is_inside};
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
    /// Only this episode of a dataset; `None` converts all (into the directory `output` when
    /// there are several).
    pub episode: Option<usize>,
    /// The declared layout of a dataset's state rows.
    pub state_layout: Option<StateLayout>,
    /// The declared layout of a dataset's action rows.
    pub action_layout: Option<StateLayout>,
    /// The camera of a dataset's depth images, to make clouds of them.
    pub camera: Option<CameraSpec>,
    /// Replace existing outputs (never an input).
    pub force: bool,
    /// Write a dataset's episodes into the directory `output` even when it holds one (a batch
    /// run's outputs are alike for every dataset).
    pub into_dir: bool,
}

/// Where the reduced ground truth of `output` goes: `<output stem>.truth.npz` beside it.
#[must_use]
pub fn truth_output(output: &Path) -> PathBuf {
    output.with_extension("truth.npz")
}

/// The file name of episode `index` when a dataset is converted into a directory.
#[must_use]
pub fn episode_file_name(index: usize) -> String {
    format!("episode_{index:03}.npz")
}

/// Convert as `options` say; returns a report.
pub fn convert(options: &ConvertOptions) -> Result<String, AppError> {
    let (input, output) = (&options.input, &options.output);
    let mut inputs = vec![input.clone()];
    inputs.extend(options.layers_from.iter().cloned());
    inputs.extend(options.truth.iter().cloned());
    let mut outputs = vec![output.clone()];
    outputs.extend(options.truth.as_ref().map(|_| truth_output(output)));
    if output.is_dir() {
        // A dataset into a directory: each file is checked when its name is known.
        outputs.remove(0);
    }
    check_outputs(&inputs, &outputs, options.force)?;
    if input.is_dir() && is_inside(output, input) {
        return Err(AppError::WouldOverwriteSource {
            output: output.display().to_string(),
            input: input.display().to_string(),
        });
    }
    let import = ImportOptions {
        episode: options.episode,
        state_layout: options.state_layout.clone(),
        action_layout: options.action_layout.clone(),
        hand: options.hand,
        camera: options.camera.clone(),
    };
    let mut imported = read_episodes(input, &import)?;
    if imported.len() > 1 || options.into_dir {
        return convert_all(options, imported);
    }
    if output.is_dir() {
        return Err(AppError::InvalidArgument(format!(
            "{} is a directory; the output of one episode is a file",
            output.display()
        )));
    }
    let Imported { mut episode, .. } = imported.remove(0);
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

/// Every episode of a dataset into the directory `options.output`.
fn convert_all(options: &ConvertOptions, imported: Vec<Imported>) -> Result<String, AppError> {
    if options.layers_from.is_some() || options.truth.is_some() {
        return Err(AppError::InvalidArgument(
            "--layers-from and --truth belong to one episode: give --episode K".into(),
        ));
    }
    let dir = &options.output;
    if dir.exists() && !dir.is_dir() {
        return Err(AppError::InvalidArgument(format!(
            "{} holds {} episodes: the output must be a directory (or --episode K)",
            options.input.display(),
            imported.len()
        )));
    }
    let paths: Vec<PathBuf> = imported
        .iter()
        .map(|i| dir.join(episode_file_name(i.index)))
        .collect();
    check_outputs(&[&options.input], &paths, options.force)?;
    std::fs::create_dir_all(dir).map_err(|error| {
        EpisodeError::new(
            dir.display().to_string(),
            EpisodeErrorKind::Io {
                action: "cannot create the output directory",
                error,
            },
        )
    })?;
    let count = imported.len();
    let mut frames = 0;
    for (Imported { episode, .. }, path) in imported.into_iter().zip(&paths) {
        let episode = match options.max_points {
            Some(max) => {
                let keep = random_indices(episode.points_per_frame(), max, options.seed);
                episode
                    .select_points(&keep)
                    .map_err(|kind| EpisodeError::new(options.input.display().to_string(), kind))?
            }
            None => episode,
        };
        frames += episode.frames();
        write_npz_file(path, &episode, options.compression)?;
    }
    Ok(format!(
        "wrote {count} episodes ({frames} frames) into {} as {} …",
        dir.display(),
        episode_file_name(0)
    ))
}
