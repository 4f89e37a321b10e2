//! One UMR chunk at frame `t`: the current pose `C = W T_{E,t}`, the Ego Trajectory (eq. 4),
//! the World Flow (eqs. 2–3), both as 10-D actions (ego, and `Φ_C` of ego per eq. 9), and the
//! conjugation residual `max_k dist(C⁻¹ Δ^W T_k C, E_t T_{E,t+k})` that checks eq. 5.

use super::action10::Action;
use super::conjugation::{ego_from_world_motion, phi};
use super::ego_trajectory::ego_trajectory;
use super::horizon::{check_chunk, clamped_index};
use super::se3::{Pose, PoseDistance};
use super::world_flow::world_flow;
use crate::error::GeometryError;

/// Everything the paper defines for one frame and horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct UmrChunk {
    /// The frame `t` (0-based).
    pub frame: usize,
    /// The horizon `H`.
    pub horizon: usize,
    /// `C = W T_{E,t}`.
    pub world_from_ee: Pose,
    /// `E_t T_{E,t+k}` for k = 1..H.
    pub ego_trajectory: Vec<Pose>,
    /// `Δ^W T_{E,t→t+k}` for k = 1..H.
    pub world_flow: Vec<Pose>,
    /// Ego actions: pose `E_t T_{E,t+k}`, gripper of frame `t+k`.
    pub ego_actions: Vec<Action>,
    /// `Φ_C` of the ego actions: pose `W T_{E,t+k}`, gripper of frame `t+k`.
    pub world_actions: Vec<Action>,
    /// Largest disagreement over k between `C⁻¹ Δ^W T C` and the Ego Trajectory.
    pub conjugation_residual: PoseDistance,
}

impl UmrChunk {
    /// Build the chunk at `frame` from per-frame poses and gripper values (same length).
    pub fn new(
        world_from_ee: &[Pose],
        gripper: &[f64],
        frame: usize,
        horizon: usize,
    ) -> Result<Self, GeometryError> {
        check_chunk(world_from_ee.len(), frame, horizon)?;
        if gripper.len() != world_from_ee.len() {
            return Err(GeometryError::LengthMismatch {
                poses: world_from_ee.len(),
                gripper: gripper.len(),
            });
        }
        let c = world_from_ee[frame];
        let ego = ego_trajectory(world_from_ee, frame, horizon)?;
        let flow = world_flow(world_from_ee, frame, horizon)?;
        let ego_actions: Vec<Action> = ego
            .iter()
            .enumerate()
            .map(|(i, pose)| Action {
                pose: *pose,
                gripper: gripper[clamped_index(gripper.len(), frame, i + 1)],
            })
            .collect();
        let world_actions = ego_actions.iter().map(|a| phi(&c, a)).collect();
        let conjugation_residual = flow
            .iter()
            .zip(&ego)
            .map(|(dw, e)| PoseDistance::between(&ego_from_world_motion(&c, dw), e))
            .fold(PoseDistance::default(), PoseDistance::max);
        Ok(Self {
            frame,
            horizon,
            world_from_ee: c,
            ego_trajectory: ego,
            world_flow: flow,
            ego_actions,
            world_actions,
            conjugation_residual,
        })
    }
}
