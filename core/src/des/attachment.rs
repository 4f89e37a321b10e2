//! Which candidate groups of the reference frame follow the end-effector. A group whose points
//! follow the end-effector, `x_t ≈ W T_{E,t} · W T_{E,r}⁻¹ · x_r`, better than they stay put, in
//! most frames where the end-effector has moved away from the reference pose (before the first
//! grasp when there are at least three such frames) and the group is seen, is part of the
//! gripper or arm, not an object; one that stays put in most of them is static; anything else is
//! left alone. A group is seen in a frame when at least a quarter of its points match under one
//! of the two hypotheses: the arm passing between the camera and an object hides it, and a
//! hidden object has not moved. A group seen in no tested frame is unseen: nothing says it
//! moved, nor that it stayed.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::config::DesConfig;
use super::objects::Group;
use crate::cloud::TablePlane;
use crate::episode::Episode;
use crate::episode::gripper::closed_runs;
use crate::geometry::point_frames::{transform_point, vector_f64};

/// At most this many frames are tested.
const TESTED_FRAMES: usize = 12;

/// How a group of reference points moves while the end-effector moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Follows the end-effector: gripper.
    Attached,
    /// Seen to stay put while the end-effector moved: an object.
    Static,
    /// Never seen while the end-effector moved: an object if something supports it.
    Unseen,
    /// Neither (an arm link, or something that moves on its own): left alone.
    Other,
}

/// How each group moves (see the module docs); `match_m` is the scene's matching distance.
#[must_use]
pub fn attachment(
    episode: &Episode,
    table: &TablePlane,
    reference_frame: usize,
    groups: &[Group],
    match_m: f32,
    config: &DesConfig,
) -> Vec<Motion> {
    let world_from_ee = episode.world_from_ee();
    // A loose tolerance, so that an object still settling counts as staying; the frames
    // tested are those where the end-effector moved well beyond it, so that the two
    // hypotheses land apart.
    let tolerance_m = 2.0 * match_m;
    let motion_m = config.attached_motion_m.max(2.0 * f64::from(tolerance_m));
    let moved: Vec<usize> = (0..episode.frames())
        .filter(|&t| {
            (world_from_ee[t].translation.vector
                - world_from_ee[reference_frame].translation.vector)
                .norm()
                >= motion_m
        })
        .collect();
    let first_close = closed_runs(episode.gripper())
        .first()
        .map_or(usize::MAX, |c| c.close);
    let before: Vec<usize> = moved.iter().copied().filter(|&t| t < first_close).collect();
    let frames = if before.len() >= 3 { before } else { moved };
    if frames.is_empty() {
        // Nothing moves: nothing can be told to follow the end-effector.
        return vec![Motion::Static; groups.len()];
    }
    let step = frames.len().div_ceil(TESTED_FRAMES);
    let test: Vec<usize> = frames.into_iter().step_by(step).collect();
    let mut follows = vec![0usize; groups.len()];
    let mut stays = vec![0usize; groups.len()];
    let mut seen = vec![0usize; groups.len()];
    for &t in &test {
        // Against what stands above the table only: the table would match anything moved
        // onto it.
        let frame: Vec<[f32; 3]> = episode
            .frame_points(t)
            .iter()
            .filter(|p| table.height_m(&vector_f64(**p)) >= config.min_height_m)
            .copied()
            .collect();
        let Ok(tree) = ImmutableKdTree::<f32, 3>::new_from_slice(&frame) else {
            continue;
        };
        let carry = world_from_ee[t] * world_from_ee[reference_frame].inverse();
        let matched = |p: [f32; 3]| {
            tree.query(&p)
                .nearest_one::<SquaredEuclidean<f32>>()
                .execute()
                .distance
                <= tolerance_m * tolerance_m
        };
        for (g, group) in groups.iter().enumerate() {
            let (mut with_ee, mut still) = (0usize, 0usize);
            for &p in &group.points {
                with_ee += usize::from(matched(transform_point(&carry, p)));
                still += usize::from(matched(p));
            }
            if 4 * with_ee.max(still) < group.points.len() {
                continue;
            }
            seen[g] += 1;
            follows[g] += usize::from(with_ee > still);
            stays[g] += usize::from(still >= with_ee);
        }
    }
    (0..groups.len())
        .map(|g| {
            #[allow(clippy::cast_precision_loss)]
            let most = |count: usize| count as f64 >= config.attached_fraction * seen[g] as f64;
            let (f, s) = (follows[g], stays[g]);
            if seen[g] == 0 {
                Motion::Unseen
            } else if most(f) {
                Motion::Attached
            } else if most(s) {
                Motion::Static
            } else {
                Motion::Other
            }
        })
        .collect()
}
