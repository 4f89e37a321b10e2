//! The reference frame in which DES finds the objects: the first of the first frames whose
//! scene has settled, where every group of points standing on the table out of the
//! end-effector's reach (Euclidean clusters of the points above the table, as
//! [`super::objects`] joins them, whose lowest point is within the support gap of the table)
//! stays put to the next frame: the median of its points' nearest distances to the next frame's
//! cloud is at most [`SAMPLE_GAP_SPACINGS`] times the larger of the cloud's spacing and the
//! group's own (an object's faces seen at a grazing angle are sampled more sparsely than the
//! table, and two samples of a still surface lie that far apart); frame 0 when none of the
//! first 10 has. Simulators drop objects into place at the
//! start, and a sensor's first frames can be unsteady: one object still falling is enough to
//! make a frame unsettled, however many others stand still.

use super::config::DesConfig;
use crate::cloud::{CloudTree, TablePlane, euclidean_clusters, median_spacing_m};
use crate::episode::Episode;
use crate::geometry::point_frames::vector_f64;

/// Frames examined for a settled scene.
pub const SETTLE_FRAMES: usize = 10;
/// How far (in spacings) two independent samples of one still surface lie apart: the nearest
/// point of the next frame's sample is up to about one and a half spacings away.
pub const SAMPLE_GAP_SPACINGS: f32 = 1.5;

/// The settled reference frame of `episode` (see the module docs).
#[must_use]
pub fn settled_frame(
    episode: &Episode,
    table: &TablePlane,
    spacing_m: f32,
    config: &DesConfig,
) -> usize {
    let world_from_ee = episode.world_from_ee();
    let join_m = (config.cluster_spacings * spacing_m).max(config.min_cluster_m);
    let examined = episode.frames().saturating_sub(1).min(SETTLE_FRAMES);
    for (t, pose) in world_from_ee.iter().enumerate().take(examined) {
        let grip = pose.translation.vector;
        let standing: Vec<([f32; 3], f64)> = episode
            .frame_points(t)
            .iter()
            .map(|p| (*p, table.height_m(&vector_f64(*p))))
            .filter(|&(p, h)| {
                h >= config.min_height_m && (vector_f64(p) - grip).norm() > config.grasp_reach_m
            })
            .collect();
        let points: Vec<[f32; 3]> = standing.iter().map(|&(p, _)| p).collect();
        let next = CloudTree::new(episode.frame_points(t + 1));
        let settled = euclidean_clusters(&points, join_m)
            .into_iter()
            .filter(|members| {
                members.len() >= config.min_object_points
                    && members
                        .iter()
                        .map(|&k| standing[k].1)
                        .fold(f64::INFINITY, f64::min)
                        <= config.min_height_m + config.support_gap_m
            })
            .all(|members| {
                let group: Vec<[f32; 3]> = members.iter().map(|&k| points[k]).collect();
                let own_m = median_spacing_m(&group, group.len()).unwrap_or(spacing_m);
                let mut distances: Vec<f32> =
                    group.iter().map(|&p| next.nearest_distance_m(p)).collect();
                let mid = distances.len() / 2;
                let (_, median, _) = distances.select_nth_unstable_by(mid, f32::total_cmp);
                *median <= SAMPLE_GAP_SPACINGS * spacing_m.max(own_m)
            });
        if settled {
            return t;
        }
    }
    0
}
