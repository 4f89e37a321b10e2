//! The 10-D UMR action `[tx, ty, tz, r6, gripper]` (paper Section III-B.3): a pose as
//! translation plus the 6-D rotation of [`super::rot6d`], and the gripper command in [0, 1].

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::rot6d;
use super::se3::Pose;
use crate::error::GeometryError;

/// Number of entries of an encoded action.
pub const ACTION_DIM: usize = 10;

/// A pose-plus-gripper action. In an ego chunk the pose is `E_t T_{E,t+k}`; after
/// [`super::conjugation::phi`] it is the absolute pose `W T_{E,t+k}`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action {
    /// The pose part.
    pub pose: Pose,
    /// Gripper command, 0 open … 1 closed.
    pub gripper: f64,
}

impl Action {
    /// Encode as `[tx, ty, tz, r00, r10, r20, r01, r11, r21, gripper]`.
    ///
    /// ```
    /// use nalgebra::Isometry3;
    /// use umr_core::geometry::action10::Action;
    /// let a = Action { pose: Isometry3::translation(1.0, 2.0, 3.0), gripper: 1.0 };
    /// let v = a.to_vector();
    /// assert_eq!(v, [1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0]);
    /// assert!((Action::from_vector(&v).unwrap().pose.translation.vector - a.pose.translation.vector).norm() < 1e-15);
    /// ```
    #[must_use]
    pub fn to_vector(&self) -> [f64; ACTION_DIM] {
        let t = self.pose.translation.vector;
        let r6 = rot6d::encode(&self.pose.rotation.to_rotation_matrix());
        [
            t.x,
            t.y,
            t.z,
            r6[0],
            r6[1],
            r6[2],
            r6[3],
            r6[4],
            r6[5],
            self.gripper,
        ]
    }

    /// Decode from the 10-vector; a degenerate rotation part or non-finite value is an error.
    pub fn from_vector(v: &[f64; ACTION_DIM]) -> Result<Self, GeometryError> {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(GeometryError::NonFiniteAction {
                index: i,
                value: v[i],
            });
        }
        let rotation = rot6d::decode(&[v[3], v[4], v[5], v[6], v[7], v[8]])?;
        Ok(Self {
            pose: Isometry3::from_parts(
                Translation3::from(Vector3::new(v[0], v[1], v[2])),
                UnitQuaternion::from_rotation_matrix(&rotation),
            ),
            gripper: v[9],
        })
    }
}
