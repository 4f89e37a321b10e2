//! Re-expressing a point cloud between the world frame and the current end-effector frame:
//!
//! ```text
//!   p_ee = (W T_{E,t})⁻¹ p_world,     p_world = W T_{E,t} p_ee
//! ```
//!
//! Points are stored as `f32` (the episode format) and transformed in `f64`.

use nalgebra::Point3;

use super::se3::Pose;

fn transform(target_from_source: &Pose, points: &[[f32; 3]]) -> Vec<[f32; 3]> {
    points
        .iter()
        .map(|p| {
            let q =
                target_from_source * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            [q.x as f32, q.y as f32, q.z as f32]
        })
        .collect()
}

/// Express world-frame points in the end-effector frame: `points_in_ee = ee_from_world · p`.
///
/// ```
/// use nalgebra::Isometry3;
/// use umr_core::geometry::point_frames::{points_in_ee, points_in_world};
/// let world_from_ee = Isometry3::translation(1.0, 0.0, 0.0);
/// let p = [[1.0_f32, 2.0, 3.0]];
/// assert_eq!(points_in_ee(&world_from_ee, &p), vec![[0.0, 2.0, 3.0]]);
/// assert_eq!(points_in_world(&world_from_ee, &points_in_ee(&world_from_ee, &p)), p.to_vec());
/// ```
#[must_use]
pub fn points_in_ee(world_from_ee: &Pose, points_in_world: &[[f32; 3]]) -> Vec<[f32; 3]> {
    transform(&world_from_ee.inverse(), points_in_world)
}

/// Express end-effector-frame points in the world frame: `points_in_world = world_from_ee · p`.
#[must_use]
pub fn points_in_world(world_from_ee: &Pose, points_in_ee: &[[f32; 3]]) -> Vec<[f32; 3]> {
    transform(world_from_ee, points_in_ee)
}
