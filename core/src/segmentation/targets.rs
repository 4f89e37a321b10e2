//! The static targets a carry interacts with, the support of the sweep cue `e_sweep` (eq. 8's
//! "static targets involved in tool interaction"). The tool is what the gripper holds (a
//! grasped object, or a grasped tool such as a brush); a static point is a target only through
//! contact with it, never because it lies in the same region of space:
//!
//! * **touches**: a world-static point (`e_mov < ½`) at least `min_height_m` above the support
//!   plane that the held object `H`, carried at `C_t`, comes within the proximity scale of,
//!   `‖C_t⁻¹ x − h‖ ≤ 1.5 κ s` for some `h ∈ H`, once the end-effector has left its grasp pose
//!   by `sweep_rest_m`. It is a target from that frame t on, not before;
//! * **the place target**: the static object a release leaves the held object on. Its contact
//!   points are the static points above the plane, seen while the object is carried, within
//!   `2κs` of the released object `C_{o−1} H`; the target is every static point above the plane
//!   connected to them (Euclidean clusters at `max(cluster_spacings·s, min_cluster_m)`), over
//!   [`TARGET_FRAMES`] frames of the carry and after the release, so that one frame's occlusion
//!   or sample does not decide. It is a
//!   target from the start of the place window ([`crate::episode::place_window`]) on.
//!
//! The support plane is the RANSAC plane of frame 0's static points ([`TablePlane`]). The table
//! touches everything placed on it and is never a target; without a plane there is no target.

use super::comotion::{EgoClouds, PointTransform};
use super::config::TeacherConfig;
use crate::cloud::{CloudTree, TablePlane, euclidean_clusters};
use crate::episode::gripper::ClosedRun;
use crate::episode::place_window::place_window;
use crate::geometry::point_frames::vector_f64;
use crate::geometry::se3::translation_distance_m;

/// Frames of the carry the place target is gathered from.
pub const TARGET_FRAMES: usize = 16;

/// The support plane of frame 0's world-static points (`mov` is frame-major `e_mov`).
#[must_use]
pub fn support_plane(clouds: &EgoClouds, mov: &[f32], spacing_m: f32) -> Option<TablePlane> {
    let first = clouds.clouds.first()?;
    let world_from_ee = PointTransform::new(clouds.world_from_ee.first()?);
    let still: Vec<[f32; 3]> = first
        .iter()
        .zip(mov)
        .filter(|&(_, &m)| m < 0.5)
        .map(|(p, _)| world_from_ee.apply(*p))
        .collect();
    TablePlane::fit(&still, f64::from(spacing_m).max(0.005), 7)
}

/// What one carry holds and how near counts, shared by its targets.
pub struct Carried<'a> {
    /// The episode's clouds in their end-effector frames.
    pub clouds: &'a EgoClouds,
    /// `e_mov`, frame-major.
    pub mov: &'a [f32],
    /// The closed run.
    pub run: ClosedRun,
    /// The held object in end-effector coordinates, and its tree.
    pub held: &'a [[f32; 3]],
    /// The tree of [`Self::held`].
    pub held_tree: &'a CloudTree,
    /// The proximity scale κ·s (m).
    pub scale_m: f32,
    /// The support plane.
    pub table: &'a TablePlane,
}

impl Carried<'_> {
    fn points_per_frame(&self) -> usize {
        self.clouds.clouds.first().map_or(0, Vec::len)
    }

    /// Point i of frame t in W (`world_from_ee` is frame t's) when it is static and above the
    /// plane.
    fn static_above(
        &self,
        t: usize,
        i: usize,
        world_from_ee: &PointTransform,
        config: &TeacherConfig,
    ) -> Option<[f32; 3]> {
        let n = self.points_per_frame();
        if self.mov[t * n + i] >= 0.5 {
            return None;
        }
        let world = world_from_ee.apply(self.clouds.clouds[t][i]);
        (self.table.height_m(&vector_f64(world)) >= config.min_height_m).then_some(world)
    }
}

/// The touched positions of a carry, each a target from its frame on.
#[derive(Default)]
pub struct Touches {
    /// Frames with new touches, ascending.
    times: Vec<usize>,
    /// `trees[k]`: every position touched up to `times[k]`.
    trees: Vec<CloudTree>,
}

impl Touches {
    /// The touches of `carried` (see the module docs).
    #[must_use]
    pub fn find(carried: &Carried<'_>, config: &TeacherConfig) -> Self {
        let clouds = carried.clouds;
        let poses = &clouds.world_from_ee;
        let ClosedRun { close, open } = carried.run;
        let mut touched: Vec<[f32; 3]> = Vec::new();
        let mut out = Self::default();
        for t in close..open.min(poses.len()) {
            if translation_distance_m(&poses[t], &poses[close]) <= config.sweep_rest_m {
                continue;
            }
            let before = touched.len();
            let world_from_ee = PointTransform::new(&poses[t]);
            for (i, p) in clouds.clouds[t].iter().enumerate() {
                let Some(world) = carried.static_above(t, i, &world_from_ee, config) else {
                    continue;
                };
                if carried
                    .held_tree
                    .nearest_within_m(*p, 1.5 * carried.scale_m)
                    .is_some()
                {
                    touched.push(world);
                }
            }
            if touched.len() > before {
                out.times.push(t);
                out.trees.push(CloudTree::new(&touched));
            }
        }
        out
    }

    /// The positions touched up to frame `t`, if any.
    #[must_use]
    pub fn up_to(&self, t: usize) -> Option<&CloudTree> {
        let k = self.times.partition_point(|&time| time <= t);
        k.checked_sub(1).map(|k| &self.trees[k])
    }
}

/// The place target of a carry, in W, and the frame it is a target from: `None` when the run
/// never opens or the release rests on nothing but the table (see the module docs).
#[must_use]
pub fn place_target(
    carried: &Carried<'_>,
    config: &TeacherConfig,
    spacing_m: f32,
) -> Option<(Vec<[f32; 3]>, usize)> {
    let clouds = carried.clouds;
    let poses = &clouds.world_from_ee;
    let run = carried.run;
    let window = place_window(poses, &run, config.place_radius_m, run.close)?;
    let released_from_ee = PointTransform::new(&poses[run.open - 1]);
    let released: Vec<[f32; 3]> = carried
        .held
        .iter()
        .map(|p| released_from_ee.apply(*p))
        .collect();
    let released = CloudTree::new(&released);
    // Frames of the carry before the place (else the frames before the grasp), and the frames
    // after the release.
    let before = if window.start > run.close {
        run.close..window.start
    } else {
        0..run.close
    };
    let frames: Vec<usize> = before.chain(run.open..poses.len()).collect();
    let step = frames.len().div_ceil(TARGET_FRAMES).max(1);
    #[allow(clippy::cast_possible_truncation)]
    let join_m = (config.cluster_spacings as f32 * spacing_m).max(config.min_cluster_m as f32);
    let contact_m = 2.0 * carried.scale_m;
    let n = carried.points_per_frame();
    let mut target = Vec::new();
    for &t in frames.iter().step_by(step) {
        // The static points above the plane, without the held object itself.
        let world_from_ee = PointTransform::new(&poses[t]);
        let candidates: Vec<[f32; 3]> = (0..n)
            .filter_map(|i| {
                let world = carried.static_above(t, i, &world_from_ee, config)?;
                carried
                    .held_tree
                    .nearest_within_m(clouds.clouds[t][i], contact_m)
                    .is_none()
                    .then_some(world)
            })
            .collect();
        for cluster in euclidean_clusters(&candidates, join_m) {
            if cluster.iter().any(|&k| {
                released
                    .nearest_within_m(candidates[k], contact_m)
                    .is_some()
            }) {
                target.extend(cluster.into_iter().map(|k| candidates[k]));
            }
        }
    }
    (!target.is_empty()).then_some((target, window.start))
}
