//! The SE(3) conjugation that links World Flow and Ego Trajectory, and the maps built on it.
//!
//! With the current pose `C = W T_{E,t}`:
//!
//! ```text
//!   eq. 5    Δ^{E_t} T = C⁻¹ · Δ^W T · C          (world flow → ego frame)
//!            Δ^W T     = C · Δ^{E_t} T · C⁻¹       (its inverse)
//!   eq. 9    Φ_C(a) = (C · T_a, g_a)               (10-D action: pose left-composed, gripper kept)
//!   eq. 11   G^E = C · B · C⁻¹                     (bridge from an ego pose B)
//!            G^W = W · C⁻¹                         (bridge from an absolute pose W)
//! ```
//!
//! For a ground-truth chunk, `C⁻¹ Δ^W T_{t→t+k} C = E_t T_{E,t+k}`: the conjugated World Flow is
//! the Ego Trajectory. `Φ_C` of the ego action k is the **absolute** pose `W T_{E,t+k}`, not the
//! World Flow; the bridges `G^E(E_t T_{E,t+k})` and `G^W(Φ_C(·))` both give the World Flow back.

use super::action10::Action;
use super::se3::Pose;

/// Eq. 5: express a world-frame motion `Δ^W T` in the current end-effector frame.
///
/// ```
/// use nalgebra::{Isometry3, Vector3};
/// use umr_core::geometry::conjugation::{ego_from_world_motion, world_from_ego_motion};
/// let c = Isometry3::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.0, 0.4, 0.0));
/// let dw = Isometry3::new(Vector3::new(0.0, 0.0, 0.05), Vector3::new(0.1, 0.0, 0.0));
/// let de = ego_from_world_motion(&c, &dw);
/// let back = world_from_ego_motion(&c, &de);
/// assert!((back.to_homogeneous() - dw.to_homogeneous()).norm() < 1e-12);
/// ```
#[must_use]
pub fn ego_from_world_motion(world_from_ee_t: &Pose, world_motion: &Pose) -> Pose {
    world_from_ee_t.inverse() * world_motion * world_from_ee_t
}

/// Inverse of eq. 5: `Δ^W T = C · Δ^{E_t} T · C⁻¹`.
#[must_use]
pub fn world_from_ego_motion(world_from_ee_t: &Pose, ego_motion: &Pose) -> Pose {
    world_from_ee_t * ego_motion * world_from_ee_t.inverse()
}

/// Eq. 9: `Φ_C` maps an ego action to a world-frame action; pose left-composed with `C`,
/// gripper kept.
#[must_use]
pub fn phi(world_from_ee_t: &Pose, ego_action: &Action) -> Action {
    Action {
        pose: world_from_ee_t * ego_action.pose,
        gripper: ego_action.gripper,
    }
}

/// `Φ_C⁻¹`: a world-frame action back to the ego frame.
#[must_use]
pub fn phi_inverse(world_from_ee_t: &Pose, world_action: &Action) -> Action {
    Action {
        pose: world_from_ee_t.inverse() * world_action.pose,
        gripper: world_action.gripper,
    }
}

/// Eq. 11, ego branch: `G^E = C · B · C⁻¹` for an ego pose `B = E_t T_{E,t+k}`.
#[must_use]
pub fn bridge_from_ego(world_from_ee_t: &Pose, ego_pose: &Pose) -> Pose {
    world_from_ego_motion(world_from_ee_t, ego_pose)
}

/// Eq. 11, world branch: `G^W = W · C⁻¹` for an absolute pose `W = W T_{E,t+k}`.
#[must_use]
pub fn bridge_from_world(world_from_ee_t: &Pose, world_pose: &Pose) -> Pose {
    world_pose * world_from_ee_t.inverse()
}
