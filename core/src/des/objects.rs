//! The objects of a scene and the gripper's own points, found in the reference frame.
//!
//! Candidate groups are the points above the table (at least [`DesConfig::min_height_m`]):
//! with labels, the labelled foreground instances; without, Euclidean clusters of every point
//! above the table (so that an object keeps the points the teacher scored low, and one never
//! touched is an obstacle) joined within [`DesConfig::cluster_spacings`] sampling spacings, at
//! least [`DesConfig::min_cluster_m`]. Groups of fewer than [`DesConfig::min_object_points`]
//! are noise. By [`super::attachment`], a group that follows the end-effector is the gripper;
//! a static one standing over the table and supported (by the table, or by an object already
//! accepted, lowest first) is an object with the pose `H_obj = (centroid, identity rotation)`.
//! An object is movable (sampling perturbs it) when it is labelled, or when the foreground
//! covers at least a quarter of its points; the others are obstacles that stay put.

use std::collections::BTreeMap;

use nalgebra::{Translation3, UnitQuaternion, Vector3};

use super::attachment::Motion;
use super::config::DesConfig;
use super::footprint::distance_to_object;
use super::foreground::PointForeground;
use super::table::TablePlane;
use crate::cloud::{bounding_box, euclidean_clusters};
use crate::episode::Episode;
use crate::geometry::Pose;
use crate::geometry::point_frames::{transform_point, vector_f64};

/// An object found in the reference frame.
#[derive(Debug, Clone)]
pub struct SceneObject {
    /// Index in [`Scene::objects`].
    pub id: usize,
    /// The label it came from, when the file has labels.
    pub label: Option<i64>,
    /// Whether sampling perturbs it: a labelled instance, or a cluster the foreground covers
    /// for at least a quarter; the others are obstacles that stay put.
    pub movable: bool,
    /// `H_obj` in the reference frame: the centroid, identity rotation.
    pub world_from_obj: Pose,
    /// Its points in its own frame.
    pub obj_points: Vec<[f32; 3]>,
    /// Per frame, its pose in the source demonstration.
    pub source_poses: Vec<Pose>,
    /// The `[lo, hi]` box of `obj_points`.
    pub obj_box: ([f32; 3], [f32; 3]),
}

/// A candidate group of points of the reference frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Group {
    /// The label it came from, when the file has labels.
    pub label: Option<i64>,
    /// Indices of its points in the reference frame.
    pub members: Vec<usize>,
}

/// The gripper's own points, found as the groups that follow the end-effector.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GripperPoints {
    /// Its points in the end-effector frame of the reference frame.
    pub points_in_ee: Vec<[f32; 3]>,
    /// The labels of its groups (with labels).
    pub labels: Vec<i64>,
}

/// The candidate groups of the reference frame (see the module docs).
#[must_use]
pub fn reference_groups(
    episode: &Episode,
    foreground: &PointForeground,
    table: &TablePlane,
    reference_frame: usize,
    spacing_m: f32,
    config: &DesConfig,
) -> Vec<Group> {
    let n = episode.points_per_frame();
    let reference = episode.frame_points(reference_frame);
    let is_foreground_ref =
        &foreground.is_foreground[reference_frame * n..(reference_frame + 1) * n];
    let labels = foreground.labels.as_deref();
    let above: Vec<usize> = (0..n)
        .filter(|&i| {
            (labels.is_none() || is_foreground_ref[i])
                && table.height_m(&vector_f64(reference[i])) >= config.min_height_m
        })
        .collect();
    let groups: Vec<Group> = if let Some(labels) = labels {
        let mut by_label: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
        for &i in &above {
            by_label
                .entry(labels[reference_frame * n + i])
                .or_default()
                .push(i);
        }
        by_label
            .into_iter()
            .map(|(l, members)| Group {
                label: Some(l),
                members,
            })
            .collect()
    } else {
        let points: Vec<[f32; 3]> = above.iter().map(|&i| reference[i]).collect();
        euclidean_clusters(
            &points,
            (config.cluster_spacings * spacing_m).max(config.min_cluster_m),
        )
        .into_iter()
        .map(|members| Group {
            label: None,
            members: members.into_iter().map(|k| above[k]).collect(),
        })
        .collect()
    };
    groups
        .into_iter()
        .filter(|g| g.members.len() >= config.min_object_points)
        .collect()
}

/// The objects and the gripper's points from the groups and how they move (see the module
/// docs); each object's `source_poses` start static at its reference pose.
#[must_use]
pub fn objects_and_gripper(
    episode: &Episode,
    foreground: &PointForeground,
    table: &TablePlane,
    reference_frame: usize,
    groups: &[Group],
    motions: &[Motion],
    config: &DesConfig,
) -> (Vec<SceneObject>, GripperPoints) {
    let n = episode.points_per_frame();
    let t_count = episode.frames();
    let reference = episode.frame_points(reference_frame);
    let is_foreground_ref =
        &foreground.is_foreground[reference_frame * n..(reference_frame + 1) * n];
    let labelled = foreground.labels.is_some();
    let ee_from_world = episode.world_from_ee()[reference_frame].inverse();
    let mut gripper = GripperPoints::default();
    let mut candidates = Vec::new();
    for (group, &motion) in groups.iter().zip(motions) {
        let members = &group.members;
        if motion == Motion::Other {
            continue;
        }
        if motion == Motion::Attached {
            gripper.labels.extend(group.label);
            gripper.points_in_ee.extend(
                members
                    .iter()
                    .map(|&i| transform_point(&ee_from_world, reference[i])),
            );
            continue;
        }
        #[allow(clippy::cast_precision_loss)]
        let centroid = members
            .iter()
            .map(|&i| vector_f64(reference[i]))
            .sum::<Vector3<f64>>()
            / members.len() as f64;
        // Objects stand on the table; static things beside it (a robot's base) are not.
        if !table.covers(&centroid) {
            continue;
        }
        let lowest = members
            .iter()
            .map(|&i| table.height_m(&vector_f64(reference[i])))
            .fold(f64::INFINITY, f64::min);
        // Perturbed only if the teacher (or a label) marks it as taking part.
        let covered = members.iter().filter(|&&i| is_foreground_ref[i]).count();
        let movable = labelled || covered * 4 >= members.len();
        candidates.push((lowest, group.label, members, centroid, movable));
    }
    // A static object is supported: by the table, or by an object already accepted (the
    // lowest first). What floats (a cluster of the gripper that did not follow it clearly
    // enough) is not an object.
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut objects: Vec<SceneObject> = Vec::new();
    for (lowest, label, members, centroid, movable) in candidates {
        let supported = lowest <= config.min_height_m + config.support_gap_m
            || members.iter().any(|&i| {
                let p = vector_f64(reference[i]);
                objects
                    .iter()
                    .any(|o| distance_to_object(o, &o.world_from_obj, &p) <= config.support_gap_m)
            });
        if !supported {
            continue;
        }
        let world_from_obj =
            Pose::from_parts(Translation3::from(centroid), UnitQuaternion::identity());
        let obj_from_world = world_from_obj.inverse();
        let obj_points: Vec<[f32; 3]> = members
            .iter()
            .map(|&i| transform_point(&obj_from_world, reference[i]))
            .collect();
        objects.push(SceneObject {
            id: objects.len(),
            label,
            movable,
            world_from_obj,
            obj_box: bounding_box(&obj_points),
            obj_points,
            source_poses: vec![world_from_obj; t_count],
        });
    }
    (objects, gripper)
}
