//! World Flow (paper eqs. 2–3): the rigid motion, expressed in the world frame, that carries
//! the current end-effector pose to the future one,
//!
//! ```text
//!   Δ^W T_{E,t→t+k} = W T_{E,t+k} · (W T_{E,t})⁻¹,   k = 1..H
//! ```
//!
//! so that `Δ^W T · W T_{E,t} = W T_{E,t+k}`. It is the motion an object rigidly held by
//! the gripper would undergo in the world (eq. 3).

use super::horizon::{check_chunk, pose_ahead};
use super::se3::Pose;
use crate::error::GeometryError;

/// The World Flow of length `horizon` at `frame` (eqs. 2–3), past-the-end poses repeated.
///
/// ```
/// use nalgebra::Isometry3;
/// use umr_core::geometry::world_flow::world_flow;
/// let poses = [Isometry3::translation(1.0, 0.0, 0.0), Isometry3::translation(1.0, 0.5, 0.0)];
/// let flow = world_flow(&poses, 0, 1).unwrap();
/// assert!(((flow[0] * poses[0]).translation.vector - poses[1].translation.vector).norm() < 1e-15);
/// ```
pub fn world_flow(
    world_from_ee: &[Pose],
    frame: usize,
    horizon: usize,
) -> Result<Vec<Pose>, GeometryError> {
    check_chunk(world_from_ee.len(), frame, horizon)?;
    let ee_t_from_world = world_from_ee[frame].inverse();
    Ok((1..=horizon)
        .map(|k| pose_ahead(world_from_ee, frame, k) * ee_t_from_world)
        .collect())
}
