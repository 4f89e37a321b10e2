//! The reference frame in which DES finds the objects: the first of the first frames whose
//! scene has settled, where the foreground above the table and out of the end-effector's
//! reach moves less than one sampling spacing (median nearest distance) to the next frame;
//! frame 0 when none of the first 10 has. Simulators drop objects into place at the start, and
//! a sensor's first frames can be unsteady.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::config::DesConfig;
use super::table::TablePlane;
use crate::episode::Episode;
use crate::geometry::point_frames::vector_f64;

/// Frames examined for a settled scene.
pub const SETTLE_FRAMES: usize = 10;

/// The settled reference frame of `episode` (see the module docs).
#[must_use]
pub fn settled_frame(
    episode: &Episode,
    is_foreground: &[bool],
    table: &TablePlane,
    spacing_m: f32,
    config: &DesConfig,
) -> usize {
    let n = episode.points_per_frame();
    let world_from_ee = episode.world_from_ee();
    for t in 0..episode.frames().saturating_sub(1).min(SETTLE_FRAMES) {
        let grip = world_from_ee[t].translation.vector;
        let points = episode.frame_points(t);
        let candidates: Vec<[f32; 3]> = (0..n)
            .filter(|&i| is_foreground[t * n + i])
            .map(|i| points[i])
            .filter(|p| {
                let v = vector_f64(*p);
                table.height_m(&v) >= config.min_height_m
                    && (v - grip).norm() > config.grasp_reach_m
            })
            .collect();
        if candidates.is_empty() {
            return t;
        }
        let Ok(next) = ImmutableKdTree::<f32, 3>::new_from_slice(episode.frame_points(t + 1))
        else {
            return t;
        };
        let mut distances: Vec<f32> = candidates
            .iter()
            .map(|p| {
                next.query(p)
                    .nearest_one::<SquaredEuclidean<f32>>()
                    .execute()
                    .distance
            })
            .collect();
        let mid = distances.len() / 2;
        let (_, median, _) = distances.select_nth_unstable_by(mid, f32::total_cmp);
        if median.sqrt() <= spacing_m {
            return t;
        }
    }
    0
}
