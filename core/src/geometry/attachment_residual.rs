//! The attachment residual: how well World Flow's rigid-attachment assumption holds on real
//! data. World Flow (eqs. 2–3) says the foreground moves with the end-effector,
//! `p_{t+k} = ΔW_k p_t` with `ΔW_k = W T_{E,t+k} (W T_{E,t})⁻¹`. The conjugation identity
//! (eq. 4) holds exactly by construction, so it cannot show where that assumption fails; this
//! residual can. For offset k and frame t it is the median, over the foreground points `p` of
//! frame t, of the distance from `ΔW_k p` to the nearest foreground point of frame t + k:
//! a few millimetres (the sensor's noise and sampling) while an object is carried, large where
//! the object slips, is not yet grasped, or the foreground is wrong.
//!
//! Which points are foreground is the caller's choice (the viewer passes the same selection it
//! draws World Flow ghosts for, [`crate::episode::foreground::flow_points`]).

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use crate::episode::Episode;
use crate::geometry::point_frames::transform_point;

/// The attachment residual (m) of every frame for offset `k`: `None` where t + k is past the
/// last frame, or frame t or t + k has no foreground point.
pub fn attachment_residuals(
    episode: &Episode,
    k: usize,
    foreground: &dyn Fn(usize) -> Vec<usize>,
) -> Vec<Option<f64>> {
    let frames = episode.frames();
    let poses = episode.world_from_ee();
    let selected: Vec<Vec<[f32; 3]>> = (0..frames)
        .map(|t| {
            let points = episode.frame_points(t);
            foreground(t)
                .into_iter()
                .filter_map(|i| points.get(i).copied())
                .collect()
        })
        .collect();
    let trees: Vec<Option<ImmutableKdTree<f32, 3>>> = selected
        .iter()
        .map(|points| ImmutableKdTree::new_from_slice(points).ok())
        .collect();
    (0..frames)
        .map(|t| {
            let later = t.checked_add(k).filter(|&u| u < frames)?;
            let tree = trees[later]
                .as_ref()
                .filter(|_| !selected[later].is_empty())?;
            if selected[t].is_empty() {
                return None;
            }
            let flow = poses[later] * poses[t].inverse();
            let mut distances: Vec<f64> = selected[t]
                .iter()
                .map(|&p| {
                    let moved = transform_point(&flow, p);
                    f64::from(
                        tree.query(&moved)
                            .nearest_one::<SquaredEuclidean<f32>>()
                            .execute()
                            .distance,
                    )
                    .sqrt()
                })
                .collect();
            distances.sort_by(f64::total_cmp);
            Some(distances[distances.len() / 2])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Vector3};

    use super::attachment_residuals;
    use crate::episode::{Episode, EpisodeParts};

    /// Four frames; the end-effector moves +x 1 cm per frame; a 27-point cube rides with it in
    /// frames 0–2 and stays put in frame 3 (it slipped).
    fn episode() -> Episode {
        let poses: Vec<Isometry3<f64>> = (0..4)
            .map(|t| {
                Isometry3::new(
                    Vector3::new(0.01 * f64::from(t), 0.0, 0.5),
                    Vector3::zeros(),
                )
            })
            .collect();
        let cube = |offset: f32| -> Vec<[f32; 3]> {
            (0..27u8)
                .map(|i| {
                    let c = |v: u8| f32::from(v) * 0.004;
                    [offset + c(i % 3), c((i / 3) % 3), 0.45 + c(i / 9)]
                })
                .collect()
        };
        let mut points = Vec::new();
        for offset in [0.0, 0.01, 0.02, 0.02] {
            points.extend(cube(offset));
        }
        Episode::new(EpisodeParts {
            points_per_frame: 27,
            points,
            ee_pose: poses.iter().map(Isometry3::to_homogeneous).collect(),
            gripper: vec![1.0; 4],
            ..EpisodeParts::default()
        })
        .unwrap()
    }

    #[test]
    fn small_while_carried_large_where_the_object_stays_and_none_past_the_end() {
        let episode = episode();
        let all = |_: usize| (0..27).collect::<Vec<usize>>();
        let one = attachment_residuals(&episode, 1, &all);
        assert_eq!(one.len(), 4);
        assert!(one[0].unwrap() < 1e-6, "{one:?}");
        assert!(one[1].unwrap() < 1e-6, "{one:?}");
        // Frame 2 → 3: the flow moves the cube 1 cm on, but it stayed: on its 4 mm grid the
        // moved points lie 2, 6 and 10 mm from the recorded ones, the median 6 mm.
        assert!((one[2].unwrap() - 0.006).abs() < 1e-4, "{one:?}");
        assert_eq!(one[3], None);
        let two = attachment_residuals(&episode, 2, &all);
        assert!(two[0].unwrap() < 1e-6);
        assert!((two[1].unwrap() - 0.006).abs() < 1e-4, "{two:?}");
        assert_eq!(two[2..], [None, None]);
        // No foreground, no residual.
        let none = attachment_residuals(&episode, 1, &|_| Vec::new());
        assert!(none.iter().all(Option::is_none));
    }
}
