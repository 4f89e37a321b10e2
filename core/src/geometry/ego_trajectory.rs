//! Ego Trajectory (paper eq. 4): the future end-effector poses expressed in the current
//! end-effector frame `E_t`,
//!
//! ```text
//!   E_t T_{E,t+k} = (W T_{E,t})⁻¹ · W T_{E,t+k},   k = 1..H
//! ```
//!
//! i.e. `ee_t_from_ee_tk = ee_t_from_world · world_from_ee_tk`. It is invariant to where the
//! scene sits in the world: moving the whole demonstration by `G` leaves it unchanged.

use super::horizon::{check_chunk, pose_ahead};
use super::se3::Pose;
use crate::error::GeometryError;

/// The Ego Trajectory of length `horizon` at `frame` (eq. 4), past-the-end poses repeated.
///
/// ```
/// use nalgebra::Isometry3;
/// use umr_core::geometry::ego_trajectory::ego_trajectory;
/// let poses = [Isometry3::translation(1.0, 0.0, 0.0), Isometry3::translation(1.0, 0.5, 0.0)];
/// let ego = ego_trajectory(&poses, 0, 3).unwrap();
/// assert_eq!(ego.len(), 3);
/// assert!((ego[2].translation.vector.y - 0.5).abs() < 1e-15);
/// ```
pub fn ego_trajectory(
    world_from_ee: &[Pose],
    frame: usize,
    horizon: usize,
) -> Result<Vec<Pose>, GeometryError> {
    check_chunk(world_from_ee.len(), frame, horizon)?;
    let ee_t_from_world = world_from_ee[frame].inverse();
    Ok((1..=horizon)
        .map(|k| ee_t_from_world * pose_ahead(world_from_ee, frame, k))
        .collect())
}

/// Recover absolute poses from an Ego Trajectory: `W T_{E,t+k} = C · E_t T_{E,t+k}`.
#[must_use]
pub fn absolute_from_ego(world_from_ee_t: &Pose, ego: &[Pose]) -> Vec<Pose> {
    ego.iter().map(|e| world_from_ee_t * e).collect()
}
