//! The policy on a robot's live view, as `umr drive` and the Robot panel run it (the paper's
//! receding horizon): from the latest `/umr/points` and `/umr/ee_state` (one frame, the robot's
//! `C_t = base_from_ee`), an observation is made as in training ([`Observation::from_cloud`]:
//! the cloud FPS-subsampled, the gripper command, the instruction), the flow is integrated
//! (`PriorSeg` picks the foreground: a robot has no future frames, so the teacher never runs),
//! and the first K actions of the Ego chunk become a trajectory re-anchored at the robot's
//! pose, one action every [`ACTION_PERIOD_S`] times the time stretch, the gripper closed where
//! the predicted value reaches ½.

use umr_core::geometry::Action;
use umr_core::policy::batch::{Observation, pose_of};
use umr_core::policy::coupling::Normalization;
use umr_core::policy::infer::{Inference, Prediction};
use umr_core::policy::model::Policy;
use umr_core::robot::trajectory::{Trajectory, TrajectoryError};

use super::RobotState;

/// The policy's training rate: one action every 50 ms.
pub const ACTION_PERIOD_S: f64 = 0.05;

/// The next chunk to send.
#[derive(Debug, Clone)]
pub struct PolicyChunk {
    /// The whole prediction (both streams, `PriorSeg`, the bridge residuals).
    pub prediction: Prediction,
    /// The first K Ego actions, relative to `C_t`.
    pub actions: Vec<Action>,
    /// What would be sent: the actions re-anchored at the robot's pose.
    pub trajectory: Trajectory,
    /// The gripper command at the chunk's end (the next observation's gripper state).
    pub gripper_command: f64,
}

/// Why no chunk was made.
#[derive(Debug, thiserror::Error)]
pub enum PolicyChunkError {
    /// Nothing on `/umr/points` yet.
    #[error("no view from the robot yet (/umr/points)")]
    NoView,
    /// `/umr/points` could not be read.
    #[error("/umr/points: {0}")]
    BadView(String),
    /// An empty cloud.
    #[error("/umr/points has no points")]
    EmptyView,
    /// No `/umr/ee_state` yet.
    #[error("the robot's pose is not known yet")]
    NoPose,
    /// The view and the pose are in different frames.
    #[error(
        "/umr/points is in frame {cloud:?} but the robot reports its pose in {robot:?}: the \
         policy needs both in one frame"
    )]
    Frames {
        /// The cloud's frame.
        cloud: String,
        /// The pose's frame.
        robot: String,
    },
    /// The network failed.
    #[error("the policy: {0}")]
    Policy(String),
    /// The chunk does not make a trajectory.
    #[error("the chunk: {0}")]
    Trajectory(#[from] TrajectoryError),
}

/// What the chunk is asked with.
#[derive(Debug, Clone, Copy)]
pub struct ChunkRequest<'a> {
    /// The instruction.
    pub instruction: &'a str,
    /// The gripper command in force (the observation's gripper state).
    pub gripper_command: f64,
    /// Actions to execute, 1 ..= H.
    pub execute: usize,
    /// Time stretch (1: the policy's 20 Hz).
    pub time_scale: f64,
    /// Seed of the subsampling and the flow's noise.
    pub seed: u64,
}

/// Predict the next chunk from `robot`'s latest view and pose (see the module docs).
///
/// # Errors
/// No view or pose, frames that differ, a failing network, a chunk that is no trajectory.
pub fn next_chunk(
    robot: &RobotState,
    policy: &Policy,
    stats: [Normalization; 2],
    request: &ChunkRequest<'_>,
) -> Result<PolicyChunk, PolicyChunkError> {
    if let Some(why) = &robot.cloud_error {
        return Err(PolicyChunkError::BadView(why.clone()));
    }
    let cloud = robot.cloud.as_ref().ok_or(PolicyChunkError::NoView)?;
    let base_from_ee = robot.base_from_ee.ok_or(PolicyChunkError::NoPose)?;
    if cloud.header.frame_id != robot.frame_id {
        return Err(PolicyChunkError::Frames {
            cloud: cloud.header.frame_id.clone(),
            robot: robot.frame_id.clone(),
        });
    }
    if cloud.points.is_empty() {
        return Err(PolicyChunkError::EmptyView);
    }
    let observation = Observation::from_cloud(
        &cloud.points,
        cloud.colors.as_deref(),
        base_from_ee,
        request.gripper_command,
        request.instruction,
        policy.config(),
        request.seed,
    );
    let prediction = Inference::new(policy, stats, observation, request.seed)
        .and_then(Inference::finish)
        .map_err(|e| PolicyChunkError::Policy(e.to_string()))?;
    let actions: Vec<Action> = prediction
        .ego
        .iter()
        .take(request.execute)
        .map(|v| Action {
            pose: pose_of(v),
            gripper: if v[9] >= 0.5 { 1.0 } else { 0.0 },
        })
        .collect();
    let trajectory = Trajectory::from_ego_chunk(
        &actions,
        ACTION_PERIOD_S * request.time_scale,
        &base_from_ee,
        request.gripper_command,
    )?;
    let gripper_command = actions
        .last()
        .map_or(request.gripper_command, |a| a.gripper);
    Ok(PolicyChunk {
        prediction,
        actions,
        trajectory,
        gripper_command,
    })
}
