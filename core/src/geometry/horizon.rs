//! Horizon indexing shared by the Ego Trajectory and the World Flow: frames are 0-based, a
//! chunk at frame `t` covers `t + k` for `k = 1..=H` (H ≥ 1, default [`DEFAULT_HORIZON`]),
//! and past the last frame the last pose repeats.

use super::se3::Pose;
use crate::error::GeometryError;

/// The chunk length used when none is given (paper: H = 32).
pub const DEFAULT_HORIZON: usize = 32;

/// Check `frame` and `horizon` against a trajectory of `frames` poses.
pub fn check_chunk(frames: usize, frame: usize, horizon: usize) -> Result<(), GeometryError> {
    if frames == 0 {
        return Err(GeometryError::EmptyTrajectory);
    }
    if horizon == 0 {
        return Err(GeometryError::ZeroHorizon);
    }
    if frame >= frames {
        return Err(GeometryError::FrameOutOfRange { frame, frames });
    }
    Ok(())
}

/// Index of frame `t + k`, clamped to the last frame.
#[must_use]
pub fn clamped_index(frames: usize, frame: usize, k: usize) -> usize {
    frame.saturating_add(k).min(frames.saturating_sub(1))
}

/// `world_from_ee` at `t + k`, the last pose repeated past the end. Call after [`check_chunk`].
#[must_use]
pub fn pose_ahead(world_from_ee: &[Pose], frame: usize, k: usize) -> Pose {
    world_from_ee[clamped_index(world_from_ee.len(), frame, k)]
}
