//! The objects of a scene and the gripper's own points, found in the reference frame.
//!
//! Candidate groups are the points above the table (at least [`DesConfig::min_height_m`]):
//! with labels, the labelled foreground instances; without, Euclidean clusters of every point
//! above the table (so that an object keeps the points the teacher scored low, and one never
//! touched is an obstacle) joined within [`DesConfig::cluster_spacings`] sampling spacings, at
//! least [`DesConfig::min_cluster_m`]. Groups of fewer than [`DesConfig::min_object_points`]
//! are noise. By [`super::attachment`], a group that follows the end-effector is the gripper;
//! one standing over the table that was seen to stay put, or that was never seen while the
//! end-effector moved but is supported (by the table, or by an object already accepted, lowest
//! first), is an object with the pose `H_obj = (centroid, identity rotation)`.
//! Whether sampling perturbs it follows from its role ([`super::roles`]), not from how much of
//! it one frame's foreground covers: the object a place lands on is not foreground before the
//! place, and an untouched object never is.

use std::collections::BTreeMap;

use nalgebra::{Translation3, UnitQuaternion, Vector3};

use super::attachment::Motion;
use super::config::DesConfig;
use super::footprint::distance_to_object;
use super::foreground::PointForeground;
use super::reference_frame::SAMPLE_GAP_SPACINGS;
use crate::cloud::TablePlane;
use crate::cloud::{CloudTree, bounding_box, euclidean_clusters};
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
    /// `H_obj` in the reference frame: the centroid, identity rotation.
    pub world_from_obj: Pose,
    /// Its points in its own frame.
    pub obj_points: Vec<[f32; 3]>,
    /// Per frame, its pose in the source demonstration.
    pub source_poses: Vec<Pose>,
    /// The `[lo, hi]` box of `obj_points`.
    pub obj_box: ([f32; 3], [f32; 3]),
}

/// A candidate group of points, where they stand in the reference frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// The label it came from, when the file has labels.
    pub label: Option<i64>,
    /// Its points (world, m).
    pub points: Vec<[f32; 3]>,
}

/// Without labels, the frames after the reference frame whose still points join its own before
/// the clustering.
pub const STILL_FRAMES: usize = 4;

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
        let mut by_label: BTreeMap<i64, Vec<[f32; 3]>> = BTreeMap::new();
        for &i in &above {
            by_label
                .entry(labels[reference_frame * n + i])
                .or_default()
                .push(reference[i]);
        }
        by_label
            .into_iter()
            .map(|(l, points)| Group {
                label: Some(l),
                points,
            })
            .collect()
    } else {
        let mut points: Vec<[f32; 3]> = above.iter().map(|&i| reference[i]).collect();
        points.extend(still_points(
            episode,
            table,
            reference_frame,
            spacing_m,
            config,
        ));
        euclidean_clusters(
            &points,
            (config.cluster_spacings * spacing_m).max(config.min_cluster_m),
        )
        .into_iter()
        .map(|members| Group {
            label: None,
            points: members.into_iter().map(|k| points[k]).collect(),
        })
        .collect()
    };
    groups
        .into_iter()
        .filter(|g| g.points.len() >= config.min_object_points)
        .collect()
}

/// The points above the table of the [`STILL_FRAMES`] frames after the reference frame that
/// stand still (within one and a half spacings of a point of the reference frame, as two
/// samples of a still surface do) and out of the end-effector's reach in both frames: a sparse
/// cloud samples a small object with a few points a frame, too few to hold together alone.
fn still_points(
    episode: &Episode,
    table: &TablePlane,
    reference_frame: usize,
    spacing_m: f32,
    config: &DesConfig,
) -> Vec<[f32; 3]> {
    let world_from_ee = episode.world_from_ee();
    let reference = CloudTree::new(episode.frame_points(reference_frame));
    let grip_ref = world_from_ee[reference_frame].translation.vector;
    let last = (reference_frame + STILL_FRAMES).min(episode.frames().saturating_sub(1));
    let mut out = Vec::new();
    for (t, pose) in world_from_ee
        .iter()
        .enumerate()
        .take(last + 1)
        .skip(reference_frame + 1)
    {
        let grip = pose.translation.vector;
        out.extend(episode.frame_points(t).iter().copied().filter(|&p| {
            let v = vector_f64(p);
            table.height_m(&v) >= config.min_height_m
                && (v - grip).norm() > config.grasp_reach_m
                && (v - grip_ref).norm() > config.grasp_reach_m
                && reference.nearest_distance_m(p) <= SAMPLE_GAP_SPACINGS * spacing_m
        }));
    }
    out
}

/// The objects and the gripper's points from the groups and how they move (see the module
/// docs); each object's `source_poses` start static at its reference pose.
#[must_use]
pub fn objects_and_gripper(
    episode: &Episode,
    table: &TablePlane,
    reference_frame: usize,
    groups: &[Group],
    motions: &[Motion],
    config: &DesConfig,
) -> (Vec<SceneObject>, GripperPoints) {
    let t_count = episode.frames();
    let ee_from_world = episode.world_from_ee()[reference_frame].inverse();
    let mut gripper = GripperPoints::default();
    let mut candidates = Vec::new();
    for (group, &motion) in groups.iter().zip(motions) {
        let members = &group.points;
        if motion == Motion::Other {
            continue;
        }
        if motion == Motion::Attached {
            gripper.labels.extend(group.label);
            gripper
                .points_in_ee
                .extend(members.iter().map(|&p| transform_point(&ee_from_world, p)));
            continue;
        }
        #[allow(clippy::cast_precision_loss)]
        let centroid =
            members.iter().map(|&p| vector_f64(p)).sum::<Vector3<f64>>() / members.len() as f64;
        // Objects stand on the table; static things beside it (a robot's base) are not.
        if !table.covers(&centroid) {
            continue;
        }
        let lowest = members
            .iter()
            .map(|&p| table.height_m(&vector_f64(p)))
            .fold(f64::INFINITY, f64::min);
        candidates.push((
            lowest,
            group.label,
            members,
            centroid,
            motion == Motion::Static,
        ));
    }
    // An object seen to stay put while the end-effector moved is one, wherever its lowest
    // sampled point lies (a sparse cloud may hold only its top face). One never seen then must
    // be supported: by the table, or by an object already accepted (the lowest first). What
    // floats unseen (a cluster of the gripper hidden whenever it moved) is not an object.
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut objects: Vec<SceneObject> = Vec::new();
    for (lowest, label, members, centroid, seen_static) in candidates {
        let supported = seen_static
            || lowest <= config.min_height_m + config.support_gap_m
            || members.iter().any(|&q| {
                let p = vector_f64(q);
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
            .map(|&p| transform_point(&obj_from_world, p))
            .collect();
        objects.push(SceneObject {
            id: objects.len(),
            label,
            world_from_obj,
            obj_box: bounding_box(&obj_points),
            obj_points,
            source_poses: vec![world_from_obj; t_count],
        });
    }
    (objects, gripper)
}
