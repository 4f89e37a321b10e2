//! What every point of every frame belongs to, so that the edit moves it with the right thing:
//! a point within the matching distance of an object's points (gathered over its static
//! frames, [`super::object_model`]) at the object's tracked pose belongs to the nearest such
//! object; a point on the table (lower than [`DesConfig::min_height_m`]) whose table-plane
//! coordinates lie within the matching distance of the base of an object resting on the table
//! (its points within the support gap of its lowest) belongs to it too: the object's
//! silhouette and the foot of its faces, which one frame's sample leaves below the height
//! objects are found at; while an object is held, a point above the table inside its box grown
//! by the matching distance is its own (lifted, it shows the faces it stood on); else a foreground point that the gripper's labels claim, or (without
//! labels) one within [`DesConfig::gripper_match_m`] of the gripper's own points in the
//! end-effector frame, moves with the gripper; everything else is background and stays.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::config::DesConfig;
use super::objects::SceneObject;
use super::scene::AnalysisInputs;
use crate::cloud::{CloudTree, TablePlane};
use crate::geometry::Pose;
use crate::geometry::point_frames::{point_f32, point_f64};
use nalgebra::Point3;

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

/// The footprint of `object` at `world_from_obj` on `table`, as `(u, v, 0)` points: the
/// table-plane coordinates of its points within [`DesConfig::support_gap_m`] of its lowest,
/// when that lowest point rests on the table (at most [`DesConfig::min_height_m`] plus the
/// support gap above it); `None` when it does not (it is lifted, or on another object).
fn base_footprint(
    object: &SceneObject,
    world_from_obj: &Pose,
    table: &TablePlane,
    config: &DesConfig,
) -> Option<CloudTree> {
    let placed: Vec<(f64, nalgebra::Vector2<f64>)> = object
        .obj_points
        .iter()
        .map(|q| {
            let w = (world_from_obj * point_f64(*q)).coords;
            (table.height_m(&w), table.plane_coordinates(&w))
        })
        .collect();
    let lowest = placed.iter().map(|&(h, _)| h).fold(f64::INFINITY, f64::min);
    if lowest > config.min_height_m + config.support_gap_m {
        return None;
    }
    #[allow(clippy::cast_possible_truncation)]
    let base: Vec<[f32; 3]> = placed
        .iter()
        .filter(|&&(h, _)| h <= lowest + config.support_gap_m)
        .map(|(_, uv)| [uv.x as f32, uv.y as f32, 0.0])
        .collect();
    Some(CloudTree::new(&base))
}

/// The objects of one frame: where each is, and its base when it rests on the table.
struct FrameObjects {
    /// `H_t⁻¹` per object.
    to_obj: Vec<Pose>,
    /// Its footprint, when it rests on the table ([`base_footprint`]).
    bases: Vec<Option<CloudTree>>,
}

impl FrameObjects {
    /// The object `world` belongs to, if any: the nearest whose points lie within `match_m`,
    /// or, for a point on the table, whose base lies within `match_m` in the table plane.
    fn owner(
        &self,
        world: &Point3<f64>,
        objects: &[SceneObject],
        trees: &[Option<ImmutableKdTree<f32, 3>>],
        table: &TablePlane,
        match_m: f32,
        config: &DesConfig,
    ) -> Option<usize> {
        let mut owner = None;
        let mut nearest_sq = match_m * match_m;
        if table.height_m(&world.coords) < config.min_height_m {
            let uv = table.plane_coordinates(&world.coords);
            #[allow(clippy::cast_possible_truncation)]
            let flat = [uv.x as f32, uv.y as f32, 0.0];
            for (j, base) in self.bases.iter().enumerate() {
                if let Some(d) = base
                    .as_ref()
                    .and_then(|b| b.nearest_within_m(flat, match_m))
                    && d * d <= nearest_sq
                {
                    nearest_sq = d * d;
                    owner = Some(j);
                }
            }
        }
        for (j, object) in objects.iter().enumerate() {
            let local = point_f32(&(self.to_obj[j] * world));
            let (lo, hi) = object.obj_box;
            if (0..3).any(|a| local[a] < lo[a] - match_m || local[a] > hi[a] + match_m) {
                continue;
            }
            if let Some(tree) = &trees[j] {
                let d_sq = tree
                    .query(&local)
                    .nearest_one::<SquaredEuclidean<f32>>()
                    .execute()
                    .distance;
                if d_sq <= nearest_sq {
                    nearest_sq = d_sq;
                    owner = Some(j);
                }
            }
        }
        owner
    }
}

/// What every point of every frame belongs to.
#[must_use]
pub fn classify(
    inputs: &AnalysisInputs<'_>,
    objects: &[SceneObject],
    config: &DesConfig,
) -> Vec<PointClass> {
    let AnalysisInputs {
        episode,
        foreground,
        gripper,
        carries,
        table,
        match_m,
        ..
    } = *inputs;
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
        let frame = FrameObjects {
            to_obj: objects
                .iter()
                .map(|o| o.source_poses[t].inverse())
                .collect(),
            bases: objects
                .iter()
                .map(|o| base_footprint(o, &o.source_poses[t], table, config))
                .collect(),
        };
        let ee_from_world = world_from_ee[t].inverse();
        let held = carries
            .iter()
            .find(|c| (c.close..c.open).contains(&t))
            .and_then(|c| c.object);
        for (i, p) in points.iter().enumerate() {
            let world = point_f64(*p);
            let mut class = frame
                .owner(&world, objects, &object_trees, table, match_m, config)
                .map_or(PointClass::Background, PointClass::Object);
            // Held in the air, an object shows faces it stood on: what lies in its box (grown
            // by the matching distance) above the table is its own.
            if let Some(j) = held
                && !matches!(class, PointClass::Object(_))
                && table.height_m(&world.coords) >= config.min_height_m
            {
                let local = point_f32(&(frame.to_obj[j] * world));
                let (lo, hi) = objects[j].obj_box;
                if (0..3).all(|a| local[a] >= lo[a] - match_m && local[a] <= hi[a] + match_m) {
                    class = PointClass::Object(j);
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
