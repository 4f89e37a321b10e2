//! Human hand demonstrations: 21 hand keypoints per frame (NPZ key `hand_keypoints`,
//! (T, 21, 3), world frame) stand in for the robot's end-effector. The paper learns mostly from
//! human videos; here a hand becomes a virtual parallel gripper written as `ee_pose` and
//! `gripper`, so World Flow, the Ego Trajectory (eqs. 1–4), segmentation, DES and the policy
//! run on it unchanged.
//!
//! [`joints`] names the keypoints in the two orders hand estimators use, [`virtual_gripper`]
//! turns them into a pose and a command per frame, and [`hand_points`] drops the hand's own
//! points from the clouds when they are labelled, so the policy and DES see the scene, not
//! the demonstrator.

pub mod hand_points;
pub mod joints;
pub mod virtual_gripper;

pub use joints::{HAND_KEYPOINTS, HandJoints, HandOrder};
pub use virtual_gripper::{VirtualGripper, VirtualGripperConfig, virtual_gripper};

/// NPZ key of the keypoints.
pub const HAND_KEYPOINTS_KEY: &str = "hand_keypoints";
/// NPZ key of their joint order (a 0-d string, `openpose` or `mano`; `openpose` when absent).
pub const HAND_ORDER_KEY: &str = "hand_order";
/// NPZ key of the hand's instance id in `labels` (a 0-d integer); its points are dropped.
pub const HAND_LABEL_KEY: &str = "hand_label";

/// How a hand demonstration is read; `None` fields take the file's own keys.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HandOptions {
    /// Joint order; the file's `hand_order`, else `openpose`.
    pub order: Option<HandOrder>,
    /// The hand's instance id in `labels`; the file's `hand_label`, else no points dropped.
    pub hand_label: Option<i64>,
    /// Open width, dead band, shortest axis.
    pub gripper: VirtualGripperConfig,
}
