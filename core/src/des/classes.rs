//! What every point of every frame belongs to, so that the edit moves it with the right thing:
//! a point within the matching distance of an object's points at the object's tracked pose
//! belongs to that object; else a foreground point that the gripper's labels claim, or (without
//! labels) one within [`DesConfig::gripper_match_m`] of the gripper's own points in the
//! end-effector frame, moves with the gripper; everything else is background and stays.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::config::DesConfig;
use super::foreground::PointForeground;
use super::objects::{GripperPoints, SceneObject};
use crate::episode::Episode;
use crate::geometry::Pose;
use crate::geometry::point_frames::{point_f32, point_f64};

/// What a point of a frame belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointClass {
    /// Stays where it is.
    Background,
    /// Moves with the end-effector.
    Gripper,
    /// Moves with object `j`.
    Object(usize),
}

/// What every point of every frame belongs to.
#[must_use]
pub fn classify(
    episode: &Episode,
    objects: &[SceneObject],
    gripper: &GripperPoints,
    foreground: &PointForeground,
    match_m: f32,
    config: &DesConfig,
) -> Vec<PointClass> {
    let (gripper_ee, gripper_labels) = (&gripper.points_in_ee, &gripper.labels);
    let (labels, is_foreground) = (foreground.labels.as_deref(), &foreground.is_foreground);
    let n = episode.points_per_frame();
    let object_trees: Vec<Option<ImmutableKdTree<f32, 3>>> = objects
        .iter()
        .map(|o| ImmutableKdTree::new_from_slice(&o.obj_points).ok())
        .collect();
    let gripper_tree = ImmutableKdTree::<f32, 3>::new_from_slice(gripper_ee).ok();
    let world_from_ee = episode.world_from_ee();
    let mut classes = vec![PointClass::Background; episode.frames() * n];
    for t in 0..episode.frames() {
        let points = episode.frame_points(t);
        let to_obj: Vec<Pose> = objects
            .iter()
            .map(|o| o.source_poses[t].inverse())
            .collect();
        let ee_from_world = world_from_ee[t].inverse();
        for (i, p) in points.iter().enumerate() {
            let world = point_f64(*p);
            let mut class = PointClass::Background;
            for (j, object) in objects.iter().enumerate() {
                let local = point_f32(&(to_obj[j] * world));
                let (lo, hi) = object.obj_box;
                if (0..3).any(|a| local[a] < lo[a] - match_m || local[a] > hi[a] + match_m) {
                    continue;
                }
                if let Some(tree) = &object_trees[j]
                    && tree
                        .query(&local)
                        .nearest_one::<SquaredEuclidean<f32>>()
                        .execute()
                        .distance
                        <= match_m * match_m
                {
                    class = PointClass::Object(j);
                    break;
                }
            }
            if class == PointClass::Background && is_foreground[t * n + i] {
                // With labels, the gripper's own labels decide; else proximity does.
                let gripper = match labels {
                    Some(labels) => gripper_labels.contains(&labels[t * n + i]),
                    None => gripper_tree.as_ref().is_some_and(|tree| {
                        let local = point_f32(&(ee_from_world * world));
                        tree.query(&local)
                            .nearest_one::<SquaredEuclidean<f32>>()
                            .execute()
                            .distance
                            <= config.gripper_match_m * config.gripper_match_m
                    }),
                };
                if gripper {
                    class = PointClass::Gripper;
                }
            }
            classes[t * n + i] = class;
        }
    }
    classes
}
