//! Ground truth beside an episode: a `.truth.npz` with per-point instance `labels` (T, N) and,
//! optionally, the manipulated object's pose `obj_pose` (T, 4, 4) (`docs/episode-format.md`).
//! It is not part of the episode: scores compare against it, and `umr convert --truth` reduces
//! it with the same point subset as the episode.

use nalgebra::Matrix4;

use super::layer_names::LABELS;
use super::model::Layer;
use super::npy::NpyArray;
use crate::error::{EpisodeError, EpisodeErrorKind};

/// The key of the object poses in a truth file.
pub const OBJ_POSE: &str = "obj_pose";

/// The ground truth of an episode of T frames and N points.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Instance label per point, frame-major (T·N).
    pub labels: Vec<i64>,
    /// `world_from_obj` per frame, when the file has it.
    pub obj_pose: Option<Vec<Matrix4<f64>>>,
}

impl Truth {
    /// The truth in the arrays of a truth file (`name` is used in errors), checked against an
    /// episode of `frames` frames of `points` points: `labels` must be an integer (T, N)
    /// array, `obj_pose`, when present, (T, 4, 4) floats.
    pub fn from_arrays(
        name: &str,
        arrays: Vec<(String, NpyArray)>,
        frames: usize,
        points: usize,
    ) -> Result<Self, EpisodeError> {
        let error = |kind| EpisodeError::new(name, kind);
        let mut labels = None;
        let mut obj_pose = None;
        for (key, array) in arrays {
            if key == LABELS {
                labels = Some(Layer { name: key, array });
            } else if key == OBJ_POSE {
                obj_pose = Some(array);
            }
        }
        let layer = labels.ok_or_else(|| error(EpisodeErrorKind::MissingKey(LABELS)))?;
        layer.validate(frames, points).map_err(error)?;
        let labels = layer
            .integer_values()
            .filter(|v| v.len() == frames * points)
            .ok_or_else(|| {
                error(EpisodeErrorKind::BadArray {
                    key: LABELS.into(),
                    message: format!("expected integers of shape ({frames}, {points})"),
                })
            })?;
        let obj_pose = obj_pose
            .map(|array| {
                let values = array
                    .data
                    .to_f64_vec()
                    .filter(|_| array.shape == [frames, 4, 4])
                    .ok_or_else(|| {
                        error(EpisodeErrorKind::BadArray {
                            key: OBJ_POSE.into(),
                            message: format!(
                                "expected numbers of shape ({frames}, 4, 4), found {:?}",
                                array.shape
                            ),
                        })
                    })?;
                Ok::<_, EpisodeError>(
                    values
                        .chunks_exact(16)
                        .map(Matrix4::from_row_slice)
                        .collect(),
                )
            })
            .transpose()?;
        Ok(Self { labels, obj_pose })
    }

    /// Read the truth file at `path` for an episode of `frames` × `points`.
    pub fn read_file(
        path: &std::path::Path,
        frames: usize,
        points: usize,
    ) -> Result<Self, EpisodeError> {
        let arrays = super::npz::read_npz_arrays_file(path)?;
        Self::from_arrays(&path.display().to_string(), arrays, frames, points)
    }
}

/// The arrays of a truth file reduced to the points `indices` of each frame (what
/// [`super::Episode::select_points`] does to the episode): arrays of shape `(T, N, ...)` are
/// reduced, the others (per-frame poses, names) kept as they are.
#[must_use]
pub fn select_truth_points(
    arrays: Vec<(String, NpyArray)>,
    frames: usize,
    points: usize,
    indices: &[usize],
) -> Vec<(String, NpyArray)> {
    arrays
        .into_iter()
        .map(|(key, array)| {
            let per_point = array.shape.len() >= 2 && array.shape[..2] == [frames, points];
            match array.select_points(indices).filter(|_| per_point) {
                Some(selected) => (key, selected),
                None => (key, array),
            }
        })
        .collect()
}
