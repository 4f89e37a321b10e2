//! Training samples from demonstrations: every `stride`-th frame of an episode becomes an
//! observation (the cloud subsampled by seeded FPS, the virtual gripper added), the teacher's q
//! of the subsampled points (`foreground`, frame-major T·N), and the frame's Ego and World
//! target chunks.

use super::batch::Observation;
use super::chunk_targets::chunk_targets;
use super::config::PolicyConfig;
use super::train::TrainingSample;
use crate::episode::Episode;
use crate::error::GeometryError;

/// Why an episode gave no samples.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The foreground is not one value per point and frame.
    #[error("the foreground has {found} values, the episode {expected} (frames × points)")]
    ForegroundLength {
        /// Frames × points.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A trajectory-only episode: no cloud to observe.
    #[error(
        "the episode has no points (a trajectory-only episode): the policy observes point clouds"
    )]
    NoPoints,
    /// The poses do not make chunks.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
}

/// The samples of `episode` at frames 0, `stride`, 2·`stride`, …; `foreground` is q per point
/// and frame (T·N). Frame t's cloud is subsampled with seed `seed + t`.
///
/// # Errors
/// [`DatasetError`] when `foreground` has the wrong length (the chunks always exist for a
/// validated episode).
pub fn episode_samples(
    episode: &Episode,
    foreground: &[f32],
    config: &PolicyConfig,
    stride: usize,
    seed: u64,
) -> Result<Vec<TrainingSample>, DatasetError> {
    let n = episode.points_per_frame();
    if n == 0 {
        return Err(DatasetError::NoPoints);
    }
    if foreground.len() != episode.frames() * n {
        return Err(DatasetError::ForegroundLength {
            expected: episode.frames() * n,
            found: foreground.len(),
        });
    }
    (0..episode.frames())
        .step_by(stride.max(1))
        .map(|t| {
            let observation =
                Observation::from_episode(episode, t, config, seed.wrapping_add(t as u64));
            let foreground = observation
                .cloud_indices
                .iter()
                .map(|&i| foreground[t * n + i])
                .collect();
            Ok(TrainingSample {
                targets: chunk_targets(
                    episode.world_from_ee(),
                    episode.gripper(),
                    t,
                    config.horizon,
                )?,
                observation,
                foreground,
            })
        })
        .collect()
}
