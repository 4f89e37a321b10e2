//! The place target in the policy's foreground from the first frame on. The teacher marks the
//! object a carry is put on as foreground only from the start of the place (eq. 8's sweep cue,
//! [`crate::segmentation::targets`]): before that it is static and nothing in the frame says it
//! matters. That is the right answer for segmentation, but a policy that must carry an object
//! *to* that target needs to see it while it reaches, grasps and carries — with the teacher's q
//! as its label, `PriorSeg` learns to leave the target in the background, and the fine tokens
//! never cover it (coarse tokens, a few for the whole table, are all the policy gets).
//!
//! So training may widen the label, from the demonstration's own future (which training has and
//! inference does not; `PriorSeg` then learns to recognise the target from one frame): for every
//! closed run that opens, with its place window starting at frame `p`
//! ([`crate::episode::place_window`]) and `F_p` the points of frame p with `q ≥ ½`,
//!
//! ```text
//! q'_t(x) = max(q_t(x), 1[ min_{y ∈ F_p} ‖x − y‖ < 2 s ])   for t < p,    q'_t = q_t otherwise
//! ```
//!
//! with s the episode's sampling spacing ([`crate::cloud::spacing::frames_spacing_m`]). Frame
//! p's foreground is the held object over the target, the gripper and the target; before p
//! only the target is where it will be (the gripper and the carried object are foreground
//! where they are anyway), so what this adds is the target, with the strip of table along its
//! base within the radius and whatever the teacher itself marked at p. An episode without a
//! release (a lift) is unchanged. Inference is unchanged: it reads `PriorSeg`, as always.

use crate::cloud::nearest::CloudTree;
use crate::cloud::spacing::frames_spacing_m;
use crate::episode::Episode;
use crate::episode::gripper::closed_runs;
use crate::episode::place_window::place_window;

/// The radius, in sampling spacings, within which a point counts as lying where frame p's
/// foreground lies: one spacing is the gap between neighbouring samples of the same surface,
/// two allow for the resampling of a static surface between frames.
pub const SPACINGS: f32 = 2.0;

/// `foreground` (q per point and frame, frame-major T·N, as `episode` has them) with every
/// place target marked from frame 0 (see the module docs); `place_radius_m` is the place
/// window's radius (the teacher's `place_radius_m`). Returns `foreground` unchanged when its
/// length is not T·N (the caller's length check reports that).
#[must_use]
pub fn with_place_targets(episode: &Episode, foreground: &[f32], place_radius_m: f64) -> Vec<f32> {
    let mut out = foreground.to_vec();
    let n = episode.points_per_frame();
    if n == 0 || foreground.len() != episode.frames() * n {
        return out;
    }
    let starts: Vec<usize> = closed_runs(episode.gripper())
        .iter()
        .filter_map(|run| place_window(episode.world_from_ee(), run, place_radius_m, run.close))
        .map(|window| window.start)
        .collect();
    if starts.is_empty() {
        return out;
    }
    let frames: Vec<&[[f32; 3]]> = (0..episode.frames())
        .map(|t| episode.frame_points(t))
        .collect();
    let radius_m = SPACINGS * frames_spacing_m(&frames);
    for p in starts {
        let marked: Vec<[f32; 3]> = frames[p]
            .iter()
            .zip(&foreground[p * n..(p + 1) * n])
            .filter(|&(_, &q)| q >= 0.5)
            .map(|(x, _)| *x)
            .collect();
        let tree = CloudTree::new(&marked);
        if tree.is_empty() {
            continue;
        }
        for (t, cloud) in frames.iter().enumerate().take(p) {
            for (x, q) in cloud.iter().zip(&mut out[t * n..(t + 1) * n]) {
                if *q < 1.0 && tree.nearest_within_m(*x, radius_m).is_some() {
                    *q = 1.0;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::model::EpisodeParts;
    use nalgebra::Matrix4;

    /// A 1 cm grid of 10 × 10 table points at z = 0, a 2 × 2 target at (0.5, 0.5, 0.01) and a
    /// 2 × 2 carried object: at (0.1, 0.1, 0.01) while it rests, then 2 cm above the target.
    /// The end-effector moves from the object to the target: closed from frame 2, open at 5.
    fn scene() -> (Episode, Vec<f32>) {
        let mut points = Vec::new();
        let mut foreground = Vec::new();
        let mut poses = Vec::new();
        let mut gripper = Vec::new();
        for t in 0u8..7 {
            let carried = if t < 3 {
                [0.1, 0.1, 0.01]
            } else {
                [0.5, 0.5, 0.03]
            };
            for i in 0u8..100 {
                points.push([
                    0.3 + 0.01 * f32::from(i % 10),
                    0.3 + 0.01 * f32::from(i / 10),
                    0.0,
                ]);
                foreground.push(0.0);
            }
            for i in 0u8..4 {
                let d = [0.01 * f32::from(i % 2), 0.01 * f32::from(i / 2)];
                points.push([0.5 + d[0], 0.5 + d[1], 0.01]);
                // The teacher: the target is foreground from the place's start (frame 3) on.
                foreground.push(if t >= 3 { 0.9 } else { 0.0 });
            }
            for i in 0u8..4 {
                let d = [0.01 * f32::from(i % 2), 0.01 * f32::from(i / 2)];
                points.push([carried[0] + d[0], carried[1] + d[1], carried[2]]);
                foreground.push(0.8);
            }
            let at = if t < 3 {
                [0.1, 0.1, 0.05]
            } else {
                [0.5, 0.5, 0.07]
            };
            let mut pose = Matrix4::identity();
            pose[(0, 3)] = at[0];
            pose[(1, 3)] = at[1];
            pose[(2, 3)] = at[2];
            poses.push(pose);
            gripper.push(if (2..5).contains(&t) { 1.0 } else { 0.0 });
        }
        let episode = Episode::new(EpisodeParts {
            points,
            points_per_frame: 108,
            ee_pose: poses,
            gripper,
            timestamps_s: Some((0u8..7).map(|t| f64::from(t) * 0.1).collect()),
            ..EpisodeParts::default()
        })
        .unwrap();
        (episode, foreground)
    }

    #[test]
    fn the_target_is_foreground_from_the_first_frame_and_nothing_else_changes() {
        let (episode, foreground) = scene();
        let widened = with_place_targets(&episode, &foreground, 0.05);
        let n = 108;
        for t in 0..7 {
            let frame = &widened[t * n..(t + 1) * n];
            // The target: marked in every frame, the teacher's own values kept from p = 3 on.
            let target = &frame[100..104];
            if t < 3 {
                assert!(target.iter().all(|&q| q >= 1.0), "frame {t}: {target:?}");
            } else {
                assert_eq!(target, &foreground[t * n + 100..t * n + 104], "frame {t}");
            }
            // The carried object keeps its q; the table, away from both, is untouched.
            assert_eq!(&frame[104..], &foreground[t * n + 104..(t + 1) * n]);
            assert!(
                frame[..100].iter().all(|&q| q == 0.0),
                "frame {t}: the table changed"
            );
        }
    }

    #[test]
    fn without_a_release_or_with_a_wrong_length_nothing_changes() {
        let (episode, foreground) = scene();
        let mut parts = episode.into_parts();
        parts.gripper = vec![0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        let lift = Episode::new(parts).unwrap();
        assert_eq!(with_place_targets(&lift, &foreground, 0.05), foreground);
        assert_eq!(
            with_place_targets(&lift, &foreground[1..], 0.05),
            &foreground[1..]
        );
    }
}
