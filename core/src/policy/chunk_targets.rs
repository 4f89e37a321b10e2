//! The training targets of one frame (paper eqs. 4 and 9): the Ego chunk
//! `a^E_k = [E_t T_{E,t+k} as t + rot6d, g_{t+k}]`, k = 1..H, and the World chunk
//! `a^W_k = Φ_C(a^E_k)` (the absolute pose `W T_{E,t+k}`). Past the episode's end the last pose
//! and gripper repeat, and the mask marks those steps so that the loss leaves them out.

use super::coupling::{Action10, phi};
use crate::error::GeometryError;
use crate::geometry::action10::Action;
use crate::geometry::ego_trajectory::ego_trajectory;
use crate::geometry::horizon::clamped_index;
use crate::geometry::se3::Pose;

/// The targets of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkTargets {
    /// `a^E`, H actions.
    pub ego: Vec<Action10>,
    /// `a^W = Φ_C(a^E)`, H actions.
    pub world: Vec<Action10>,
    /// Whether step k is inside the episode (`t + k ≤ T − 1`).
    pub mask: Vec<bool>,
}

/// The targets at `frame` with `horizon` steps, from the end-effector poses and the gripper
/// (one per frame each).
///
/// # Errors
/// [`GeometryError`] for an empty trajectory, a zero horizon, a frame out of range, or a
/// gripper series of another length.
#[allow(clippy::cast_possible_truncation)] // f32 actions by design
pub fn chunk_targets(
    world_from_ee: &[Pose],
    gripper: &[f64],
    frame: usize,
    horizon: usize,
) -> Result<ChunkTargets, GeometryError> {
    if gripper.len() != world_from_ee.len() {
        return Err(GeometryError::LengthMismatch {
            poses: world_from_ee.len(),
            gripper: gripper.len(),
        });
    }
    let ego_poses = ego_trajectory(world_from_ee, frame, horizon)?;
    let frames = world_from_ee.len();
    let world_from_ee_t = &world_from_ee[frame];
    let ego: Vec<Action10> = ego_poses
        .iter()
        .enumerate()
        .map(|(i, pose)| {
            let action = Action {
                pose: *pose,
                gripper: gripper[clamped_index(frames, frame, i + 1)],
            };
            action.to_vector().map(|v| v as f32)
        })
        .collect();
    let world = ego.iter().map(|a| phi(world_from_ee_t, a)).collect();
    let mask = (1..=horizon).map(|k| frame + k < frames).collect();
    Ok(ChunkTargets { ego, world, mask })
}

#[cfg(test)]
// Exact values are the point of these checks (the arithmetic is exact in f32), and counts
// become f64 for the statistics.
#[allow(clippy::float_cmp, clippy::cast_precision_loss)]
mod tests {
    use nalgebra::{Isometry3, Vector3};

    use super::chunk_targets;
    use crate::error::GeometryError;

    #[test]
    fn targets_are_the_ego_trajectory_and_the_absolute_poses_padded_and_masked() {
        let poses: Vec<_> = (0..6)
            .map(|i| {
                let s = f64::from(i);
                Isometry3::new(
                    Vector3::new(0.5 + 0.01 * s, 0.0, 1.0),
                    Vector3::new(0.0, 0.0, 0.1 * s),
                )
            })
            .collect();
        let gripper = [0.0, 0.0, 0.2, 0.6, 1.0, 1.0];
        let targets = chunk_targets(&poses, &gripper, 3, 4).unwrap();
        assert_eq!(targets.mask, vec![true, true, false, false]);
        // Step 1 (frame 4): the World action is the absolute pose of frame 4.
        let w = targets.world[0];
        assert!((f64::from(w[0]) - poses[4].translation.x).abs() < 1e-6);
        let rotation = poses[4].rotation.to_rotation_matrix();
        assert!((f64::from(w[3]) - rotation[(0, 0)]).abs() < 1e-6);
        assert!((f64::from(w[4]) - rotation[(1, 0)]).abs() < 1e-6);
        assert_eq!(w[9], 1.0);
        // The Ego action is the motion from frame 3 to 4 in E_3: 0.1 rad about z.
        let e = targets.ego[0];
        assert!((f64::from(e[3]) - 0.1f64.cos()).abs() < 1e-6);
        assert!((f64::from(e[4]) - 0.1f64.sin()).abs() < 1e-6);
        // Past the end the last pose and gripper repeat.
        assert_eq!(targets.ego[2], targets.ego[3]);
        assert_eq!(targets.ego[1], targets.ego[3]);
        assert!(matches!(
            chunk_targets(&poses, &gripper[..5], 0, 4),
            Err(GeometryError::LengthMismatch { .. })
        ));
        assert!(matches!(
            chunk_targets(&poses, &gripper, 6, 4),
            Err(GeometryError::FrameOutOfRange { .. })
        ));
    }
}
