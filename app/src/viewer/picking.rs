//! Picking in the 3D view: the point or triad under the pointer, and where the pointer's ray
//! meets a plane (the table, for dragging an object). Positions are physical pixels of the
//! view's target, `[column, row]` from its top-left corner.

use nalgebra::{Isometry3, Vector3};
use umr_core::geometry::plane::ray_plane_intersection;
use umr_core::geometry::point_frames::point_f64;

use super::state::ViewerState;
use super::view3d::view_clip_from_world;
use crate::render::camera::{pixel_ray, project_to_pixel};

/// The point of the current frame nearest to `pointer_px` (within `radius_px`) in a view of
/// `size` pixels: its index and world position.
#[must_use]
pub fn pick_point(
    state: &ViewerState,
    size: [u32; 2],
    pointer_px: [f64; 2],
    radius_px: f64,
) -> Option<(usize, [f32; 3])> {
    let episode = state.episode()?;
    let clip = view_clip_from_world(state, size);
    let mut best: Option<(f64, usize)> = None;
    for (i, &p) in episode.frame_points(state.frame()).iter().enumerate() {
        if let Some((c, r)) = project_to_pixel(&clip, &point_f64(p), size[0], size[1]) {
            let d = (c - pointer_px[0]).hypot(r - pointer_px[1]);
            if d <= radius_px && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, i));
            }
        }
    }
    best.map(|(_, i)| (i, episode.frame_points(state.frame())[i]))
}

/// Where the ray through `pointer_px` meets the plane through `point` with normal `normal`;
/// `None` when it runs parallel to it or the plane is behind the camera.
#[must_use]
pub fn pointer_on_plane(
    state: &ViewerState,
    size: [u32; 2],
    pointer_px: [f64; 2],
    point: &Vector3<f64>,
    normal: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let clip = view_clip_from_world(state, size);
    let (origin, direction) = pixel_ray(&clip, (pointer_px[0], pointer_px[1]), size[0], size[1])?;
    ray_plane_intersection(&origin.coords, &direction, point, normal)
}

/// The triad nearest to `pointer_px` (within `radius_px`): `k = 0` is the current pose `C`,
/// `k ≥ 1` the Ego Trajectory pose `C · E_t T_{E,t+k}`; returns `k` and the world pose.
#[must_use]
pub fn pick_triad(
    state: &ViewerState,
    size: [u32; 2],
    pointer_px: [f64; 2],
    radius_px: f64,
) -> Option<(usize, Isometry3<f64>)> {
    let chunk = state.chunk()?;
    let clip = view_clip_from_world(state, size);
    let c = chunk.world_from_ee;
    let poses = std::iter::once(c).chain(chunk.ego_trajectory.iter().map(|e| c * e));
    let mut best: Option<(f64, usize, Isometry3<f64>)> = None;
    for (k, pose) in poses.enumerate() {
        let origin = pose * nalgebra::Point3::origin();
        if let Some((col, row)) = project_to_pixel(&clip, &origin, size[0], size[1]) {
            let d = (col - pointer_px[0]).hypot(row - pointer_px[1]);
            if d <= radius_px && best.as_ref().is_none_or(|(bd, ..)| d < *bd) {
                best = Some((d, k, pose));
            }
        }
    }
    best.map(|(_, k, pose)| (k, pose))
}
