//! An object's points gathered over the frames where it stands still, so that what belongs to
//! it is decided by its geometry, not by one frame's sample: the camera samples other points of
//! an object in every frame, and the reference frame alone misses some of its faces' edges.
//!
//! The frames are up to [`MODEL_FRAMES`] spread over those in which the object is not carried
//! (its tracked pose is static there, before its grasp and after its release). In each, with
//! labels, the points carrying the object's label join; without, a point joins when, in the
//! object's frame `H_t⁻¹ x`, it lies within the joining distance of the clusters the objects
//! were found as ([`super::objects`]) of the object's points so far, stands in the object's
//! column (over the footprint of its reference-frame points, grown
//! by the matching distance, and no higher than that above their top: from a camera above the
//! table, what one frame misses of an object lies under what it shows, not over it) and at
//! least [`DesConfig::min_height_m`] above the table (the table under an object is not the
//! object), lies nearer to this object's points than to any other object's, and is
//! not the gripper's (within [`DesConfig::gripper_match_m`] of its points in the end-effector
//! frame); [`GROWTH_PASSES`] passes let it grow from the reference frame's points over its
//! whole surface. The union is thinned to one point per half sampling spacing.

use super::config::DesConfig;
use super::objects::SceneObject;
use super::scene::AnalysisInputs;
use nalgebra::Vector3;

use super::footprint::Footprint;
use crate::cloud::voxel::downsample;
use crate::cloud::{CloudTree, TablePlane, bounding_box};
use crate::geometry::point_frames::{transform_point, vector_f64};

/// Frames an object's points are gathered from.
pub const MODEL_FRAMES: usize = 16;
/// Without labels, passes over those frames: each grows the object by what lies within the
/// joining distance of its points so far, so that a face seen only at a grazing angle in the
/// reference frame is reached from the faces next to it.
pub const GROWTH_PASSES: usize = 3;

/// Replace every object's reference points by the points gathered over its static frames (see
/// the module docs), and its box by theirs.
pub fn gather(inputs: &AnalysisInputs<'_>, objects: &mut [SceneObject], config: &DesConfig) {
    let reference: Vec<SceneObject> = objects.to_vec();
    let passes = if inputs.foreground.labels.is_some() {
        1
    } else {
        GROWTH_PASSES
    };
    for _ in 0..passes {
        let before: Vec<usize> = objects.iter().map(|o| o.obj_points.len()).collect();
        gather_once(inputs, &reference, objects, config);
        if objects
            .iter()
            .zip(&before)
            .all(|(o, &b)| o.obj_points.len() <= b)
        {
            break;
        }
    }
}

/// Whether `p` (world) stands in the column of `footprint`: over its box in table coordinates
/// grown by `margin_m`, no higher than `margin_m` above its top.
fn in_column(table: &TablePlane, footprint: &Footprint, p: &Vector3<f64>, margin_m: f64) -> bool {
    footprint.covers(&table.plane_coordinates(p), margin_m)
        && table.height_m(p) <= footprint.top_m + margin_m
}

/// One pass of [`gather`]: every object grows by the points within reach of its points so far.
fn gather_once(
    inputs: &AnalysisInputs<'_>,
    reference: &[SceneObject],
    objects: &mut [SceneObject],
    config: &DesConfig,
) {
    let episode = inputs.episode;
    let table = inputs.table;
    let n = episode.points_per_frame();
    let margin_m = f64::from(inputs.match_m);
    let join_m = (config.cluster_spacings * inputs.spacing_m).max(config.min_cluster_m);
    let trees: Vec<CloudTree> = objects
        .iter()
        .map(|o| CloudTree::new(&o.obj_points))
        .collect();
    let gripper = CloudTree::new(&inputs.gripper.points_in_ee);
    let labels = inputs.foreground.labels.as_deref();
    let mut models: Vec<Vec<[f32; 3]>> = objects.iter().map(|o| o.obj_points.clone()).collect();
    for (j, object) in objects.iter().enumerate() {
        let still: Vec<usize> = (0..episode.frames())
            .filter(|&t| {
                !inputs
                    .carries
                    .iter()
                    .any(|c| c.object == Some(j) && (c.close..c.open).contains(&t))
            })
            .collect();
        let step = still.len().div_ceil(MODEL_FRAMES).max(1);
        for &t in still.iter().step_by(step) {
            let obj_from_world = object.source_poses[t].inverse();
            let ee_from_world = episode.world_from_ee()[t].inverse();
            let others: Vec<_> = objects
                .iter()
                .map(|o| o.source_poses[t].inverse())
                .collect();
            let columns: Vec<Footprint> = reference
                .iter()
                .map(|o| Footprint::of(o, &o.source_poses[t], table))
                .collect();
            for (i, &p) in episode.frame_points(t).iter().enumerate() {
                let local = transform_point(&obj_from_world, p);
                let joins = if let (Some(labels), Some(label)) = (labels, object.label) {
                    labels[t * n + i] == label
                } else {
                    let world = vector_f64(p);
                    if !in_column(table, &columns[j], &world, margin_m)
                        || table.height_m(&world) < config.min_height_m
                    {
                        continue;
                    }
                    let d = trees[j].nearest_distance_m(local);
                    d <= join_m
                        && gripper.nearest_distance_m(transform_point(&ee_from_world, p))
                            > config.gripper_match_m
                        && others.iter().enumerate().all(|(k, other_from_world)| {
                            k == j
                                || trees[k].nearest_distance_m(transform_point(other_from_world, p))
                                    > d
                        })
                };
                if joins {
                    models[j].push(local);
                }
            }
        }
    }
    for (object, model) in objects.iter_mut().zip(models) {
        let model = downsample(&model, 0.5 * inputs.spacing_m);
        if !model.is_empty() {
            object.obj_box = bounding_box(&model);
            object.obj_points = model;
        }
    }
}
