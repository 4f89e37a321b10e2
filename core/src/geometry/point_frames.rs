//! Re-expressing a point cloud between the world frame and the current end-effector frame:
//!
//! ```text
//!   p_ee = (W T_{E,t})⁻¹ p_world,     p_world = W T_{E,t} p_ee
//! ```
//!
//! Points are stored as `f32` (the episode format) and transformed in `f64`.

use nalgebra::{Point3, Vector3};

use super::se3::Pose;

/// A stored point in double precision.
#[must_use]
pub fn point_f64(p: [f32; 3]) -> Point3<f64> {
    Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

/// A stored point as a vector from the origin, in double precision.
#[must_use]
pub fn vector_f64(p: [f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

/// A point back in the clouds' own precision.
#[must_use]
pub fn point_f32(p: &Point3<f64>) -> [f32; 3] {
    // Narrowing to the clouds' own precision.
    #[allow(clippy::cast_possible_truncation)]
    [p.x as f32, p.y as f32, p.z as f32]
}

/// `target_from_source · p` for one stored point, computed in `f64`.
///
/// ```
/// use nalgebra::Isometry3;
/// use umr_core::geometry::point_frames::transform_point;
/// let shift = Isometry3::translation(0.5, 0.0, 0.0);
/// assert_eq!(transform_point(&shift, [1.0, 2.0, 3.0]), [1.5, 2.0, 3.0]);
/// ```
#[must_use]
pub fn transform_point(target_from_source: &Pose, p: [f32; 3]) -> [f32; 3] {
    point_f32(&(target_from_source * point_f64(p)))
}

fn transform(target_from_source: &Pose, points: &[[f32; 3]]) -> Vec<[f32; 3]> {
    points
        .iter()
        .map(|&p| transform_point(target_from_source, p))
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
