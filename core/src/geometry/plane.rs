//! Planes and rays: where a ray meets a plane, and angles measured in a plane. The viewer
//! drags objects on the table plane and turns them about its normal with these.
//!
//! A ray `o + s·d` (s ≥ 0) meets the plane through `c` with normal `n` at
//!
//! ```text
//!   s = n·(c − o) / n·d,      defined where n·d ≠ 0; in front of the ray where s > 0.
//! ```
//!
//! The angle of a point `p` about `c` in the plane spanned by the orthonormal axes `(u, v)` is
//! `atan2((p − c)·v, (p − c)·u)`; a turn between two such angles is wrapped into `[−π, π)`.

use nalgebra::Vector3;

/// `n·d` below this is a ray parallel to the plane.
const PARALLEL_EPSILON: f64 = 1e-9;

/// Where the ray from `origin` along `direction` meets the plane through `point` with normal
/// `normal`; `None` when it runs parallel to it or the plane lies behind the ray.
///
/// ```
/// use nalgebra::Vector3;
/// use umr_core::geometry::plane::ray_plane_intersection;
/// let hit = ray_plane_intersection(&Vector3::new(0.0, 0.0, 2.0), &Vector3::new(0.0, 1.0, -1.0),
///     &Vector3::zeros(), &Vector3::z()).unwrap();
/// assert!((hit - Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-12);
/// assert!(ray_plane_intersection(&Vector3::new(0.0, 0.0, 2.0), &Vector3::z(),
///     &Vector3::zeros(), &Vector3::z()).is_none());
/// ```
#[must_use]
pub fn ray_plane_intersection(
    origin: &Vector3<f64>,
    direction: &Vector3<f64>,
    point: &Vector3<f64>,
    normal: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let denominator = normal.dot(direction);
    if denominator.abs() < PARALLEL_EPSILON {
        return None;
    }
    let s = normal.dot(&(point - origin)) / denominator;
    (s > 0.0).then(|| origin + direction * s)
}

/// An angle wrapped into `[−π, π)`.
///
/// ```
/// use std::f64::consts::PI;
/// use umr_core::geometry::plane::wrap_angle_rad;
/// assert!((wrap_angle_rad(1.5 * PI) + 0.5 * PI).abs() < 1e-12);
/// assert!((wrap_angle_rad(-0.25) + 0.25).abs() < 1e-12);
/// ```
#[must_use]
pub fn wrap_angle_rad(angle_rad: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (angle_rad + PI).rem_euclid(TAU) - PI
}

/// The angle (rad) of `p` about `centre` in the plane of the axes `[u, v]`.
#[must_use]
pub fn angle_in_plane_rad(
    p: &Vector3<f64>,
    centre: &Vector3<f64>,
    axes: &[Vector3<f64>; 2],
) -> f64 {
    let d = p - centre;
    d.dot(&axes[1]).atan2(d.dot(&axes[0]))
}

/// The turn (rad, in `[−π, π)`) about `centre` in the plane of `axes` that carries `from`
/// onto the direction of `to`.
///
/// ```
/// use nalgebra::Vector3;
/// use umr_core::geometry::plane::turn_in_plane_rad;
/// let axes = [Vector3::x(), Vector3::y()];
/// let turn = turn_in_plane_rad(&Vector3::new(-1.0, 0.1, 0.0), &Vector3::new(-1.0, -0.1, 0.0),
///     &Vector3::zeros(), &axes);
/// assert!((turn - 2.0 * 0.1f64.atan2(1.0)).abs() < 1e-12); // across ±π, the short way
/// ```
#[must_use]
pub fn turn_in_plane_rad(
    from: &Vector3<f64>,
    to: &Vector3<f64>,
    centre: &Vector3<f64>,
    axes: &[Vector3<f64>; 2],
) -> f64 {
    wrap_angle_rad(angle_in_plane_rad(to, centre, axes) - angle_in_plane_rad(from, centre, axes))
}
