//! Scene analysis for DES: the table, the objects, the gripper, and what every point of every
//! frame belongs to.
//!
//! - Foreground: the `labels` layer when the file has one (the most frequent label of the
//!   reference frame is the background), else the teacher's `foreground` layer above a
//!   threshold.
//! - Objects: the foreground of the reference frame (frame 0) above the table, grouped by label
//!   or by Euclidean clustering (points closer than a few sampling spacings, found with kiddo
//!   radius queries, joined transitively). Each object has the pose
//!   `H_obj = (centroid, identity rotation)`.
//! - Attachment: a group that follows the end-effector, `x_t ≈ W T_{E,t} · W T_{E,0}⁻¹ · x_0`,
//!   better than it stays put, in most frames where the end-effector has moved away (before the
//!   first grasp when there are enough of those), is part of the gripper or arm, not an object.
//! - Tracking: an object is static until a carry grasps it (the object nearest the grip site at
//!   the closing), then rides with the end-effector, `H_t = W T_{E,t} · W T_{E,c}⁻¹ · H_c`, and
//!   stays where it was at the last held frame after the opening.
//! - Classes: in every frame a point within the matching distance of an object's points at its
//!   tracked pose belongs to that object; else a point within [`DesConfig::gripper_match_m`]
//!   of the gripper's points in the end-effector frame moves with the gripper; else it is
//!   background.

use std::collections::BTreeMap;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};

use super::DesError;
use super::config::DesConfig;
use super::table::TablePlane;
use crate::episode::Episode;
use crate::geometry::Pose;
use crate::segmentation::cues::carries;
use crate::segmentation::nearest::{bounding_box, median_spacing_m};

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

/// A closed-gripper run `[close, open)` and what it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Carry {
    /// First closed frame.
    pub close: usize,
    /// First open frame after it (the frame count if it never opens).
    pub open: usize,
    /// The object grasped, if one was within reach.
    pub object: Option<usize>,
}

/// Everything DES needs to know about a source demonstration.
pub struct Scene {
    /// The frame the objects were found in.
    pub reference_frame: usize,
    /// The support plane.
    pub table: TablePlane,
    /// The clouds' sampling spacing (m).
    pub spacing_m: f32,
    /// The objects.
    pub objects: Vec<SceneObject>,
    /// The carries, in order.
    pub carries: Vec<Carry>,
    /// Per point and frame (frame-major), what it belongs to.
    pub classes: Vec<PointClass>,
    /// Points of the gripper (in the end-effector frame of the reference frame).
    pub gripper_points: usize,
}

fn to_vector(p: [f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

fn to_array(v: &Point3<f64>) -> [f32; 3] {
    // Narrowing to the clouds' own precision.
    #[allow(clippy::cast_possible_truncation)]
    [v.x as f32, v.y as f32, v.z as f32]
}

/// The `total` values of a per-point layer, as numbers.
fn layer_values(episode: &Episode, name: &str, total: usize) -> Option<Result<Vec<f64>, DesError>> {
    let layer = episode.layer(name)?;
    Some(
        layer
            .array
            .data
            .to_f64_vec()
            .filter(|v| v.len() == total)
            .ok_or_else(|| DesError::BadLayer {
                layer: name.into(),
                message: format!("expected {total} numeric values (T, N)"),
            }),
    )
}

/// Foreground per point and frame, and labels where the file has them.
fn foreground(
    episode: &Episode,
    config: &DesConfig,
) -> Result<(Vec<bool>, Option<Vec<i64>>), DesError> {
    let total = episode.frames() * episode.points_per_frame();
    if let Some(values) = layer_values(episode, "labels", total) {
        let values = values?;
        #[allow(clippy::cast_possible_truncation)]
        let labels: Vec<i64> = values.iter().map(|&v| v.round() as i64).collect();
        let mut counts: BTreeMap<i64, usize> = BTreeMap::new();
        for &l in &labels[..episode.points_per_frame()] {
            *counts.entry(l).or_default() += 1;
        }
        let background = counts
            .iter()
            .max_by_key(|&(_, &c)| c)
            .map_or(0, |(&l, _)| l);
        return Ok((
            labels.iter().map(|&l| l != background).collect(),
            Some(labels),
        ));
    }
    if let Some(values) = layer_values(
        episode,
        crate::segmentation::teacher::FOREGROUND_LAYER,
        total,
    ) {
        let values = values?;
        let threshold = f64::from(config.foreground_threshold);
        return Ok((values.iter().map(|&q| q > threshold).collect(), None));
    }
    Err(DesError::NoForeground)
}

/// Euclidean clusters of `points` (indices into it), joining points closer than `radius_m`.
#[must_use]
pub fn euclidean_clusters(points: &[[f32; 3]], radius_m: f32) -> Vec<Vec<usize>> {
    let Ok(tree) = ImmutableKdTree::<f32, 3>::new_from_slice(points) else {
        return Vec::new();
    };
    let mut cluster_of = vec![usize::MAX; points.len()];
    let mut clusters = Vec::new();
    for seed in 0..points.len() {
        if cluster_of[seed] != usize::MAX {
            continue;
        }
        let id = clusters.len();
        cluster_of[seed] = id;
        let mut members = vec![seed];
        let mut next = 0;
        while next < members.len() {
            let p = points[members[next]];
            next += 1;
            let hits = tree
                .query(&p)
                .within::<SquaredEuclidean<f32>>(radius_m * radius_m)
                .unsorted()
                .execute();
            for hit in hits {
                let j = usize::try_from(hit.item).unwrap_or(usize::MAX);
                if j < points.len() && cluster_of[j] == usize::MAX {
                    cluster_of[j] = id;
                    members.push(j);
                }
            }
        }
        clusters.push(members);
    }
    clusters
}

impl Scene {
    /// Analyse `episode` (which needs a `labels` or `foreground` layer).
    ///
    /// # Errors
    /// [`DesError::NoForeground`] without either layer, [`DesError::BadLayer`] for a layer of
    /// the wrong shape, [`DesError::NoTable`] when no support plane is found.
    // The steps of the module docs, in order, sharing the reference frame's data.
    #[allow(clippy::too_many_lines)]
    pub fn analyse(episode: &Episode, config: &DesConfig) -> Result<Self, DesError> {
        let (t_count, n) = (episode.frames(), episode.points_per_frame());
        if t_count == 0 || n == 0 {
            return Err(DesError::Empty);
        }
        let (is_foreground, labels) = foreground(episode, config)?;
        let first = episode.frame_points(0);
        let spacing_m = median_spacing_m(first, 2048).unwrap_or(0.01).max(1e-4);
        let background: Vec<[f32; 3]> = (0..n)
            .filter(|&i| !is_foreground[i])
            .map(|i| first[i])
            .collect();
        let table = TablePlane::fit(&background, f64::from(spacing_m).max(0.005), 7)
            .ok_or(DesError::NoTable)?;
        let reference_frame = settled_frame(episode, &is_foreground, &table, spacing_m, config);
        let reference = episode.frame_points(reference_frame);
        let is_foreground_ref = &is_foreground[reference_frame * n..(reference_frame + 1) * n];
        // Candidate groups in the reference frame: foreground above the table.
        // With labels, the labelled instances; else every point above the table, so that an
        // object keeps the points the teacher scored low and one never touched is an obstacle.
        let above: Vec<usize> = (0..n)
            .filter(|&i| {
                (labels.is_none() || is_foreground_ref[i])
                    && table.height_m(&to_vector(reference[i])) >= config.min_height_m
            })
            .collect();
        let groups: Vec<(Option<i64>, Vec<usize>)> = if let Some(labels) = &labels {
            let mut by_label: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
            for &i in &above {
                by_label
                    .entry(labels[reference_frame * n + i])
                    .or_default()
                    .push(i);
            }
            by_label.into_iter().map(|(l, m)| (Some(l), m)).collect()
        } else {
            let points: Vec<[f32; 3]> = above.iter().map(|&i| reference[i]).collect();
            euclidean_clusters(
                &points,
                (config.cluster_spacings * spacing_m).max(config.min_cluster_m),
            )
            .into_iter()
            .map(|members| (None, members.into_iter().map(|k| above[k]).collect()))
            .collect()
        };
        let groups: Vec<_> = groups
            .into_iter()
            .filter(|(_, m)| m.len() >= config.min_object_points)
            .collect();
        let world_from_ee = episode.world_from_ee();
        let match_m = (config.match_spacings * spacing_m).max(config.min_match_m);
        let attached = attachment(episode, &table, reference_frame, &groups, match_m, config);
        let mut objects = Vec::new();
        let mut gripper_ee: Vec<[f32; 3]> = Vec::new();
        let mut gripper_labels: Vec<i64> = Vec::new();
        let ee_from_world = world_from_ee[reference_frame].inverse();
        let mut candidates = Vec::new();
        for ((label, members), motion) in groups.iter().zip(attached) {
            if motion == Motion::Other {
                continue;
            }
            if motion == Motion::Attached {
                gripper_labels.extend(*label);
                gripper_ee.extend(
                    members.iter().map(|&i| {
                        to_array(&(ee_from_world * Point3::from(to_vector(reference[i]))))
                    }),
                );
                continue;
            }
            #[allow(clippy::cast_precision_loss)]
            let centroid = members
                .iter()
                .map(|&i| to_vector(reference[i]))
                .sum::<Vector3<f64>>()
                / members.len() as f64;
            // Objects stand on the table; static things beside it (a robot's base) are not.
            if !table.covers(&centroid) {
                continue;
            }
            let lowest = members
                .iter()
                .map(|&i| table.height_m(&to_vector(reference[i])))
                .fold(f64::INFINITY, f64::min);
            // Perturbed only if the teacher (or a label) marks it as taking part.
            let foreground = members.iter().filter(|&&i| is_foreground_ref[i]).count();
            let movable = labels.is_some() || foreground * 4 >= members.len();
            candidates.push((lowest, *label, members, centroid, movable));
        }
        // A static object is supported: by the table, or by an object already accepted (the
        // lowest first). What floats (a cluster of the gripper that did not follow it clearly
        // enough) is not an object.
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (lowest, label, members, centroid, movable) in candidates {
            let supported = lowest <= config.min_height_m + config.support_gap_m
                || members.iter().any(|&i| {
                    let p = to_vector(reference[i]);
                    objects.iter().any(|o: &SceneObject| {
                        distance_to_object(o, &o.world_from_obj, &p) <= config.support_gap_m
                    })
                });
            if !supported {
                continue;
            }
            let world_from_obj =
                Pose::from_parts(Translation3::from(centroid), UnitQuaternion::identity());
            let obj_from_world = world_from_obj.inverse();
            let obj_points: Vec<[f32; 3]> = members
                .iter()
                .map(|&i| to_array(&(obj_from_world * Point3::from(to_vector(reference[i])))))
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
        let carries = track(episode, &mut objects, config);
        let classes = classify(
            episode,
            &objects,
            &gripper_ee,
            &gripper_labels,
            labels.as_deref(),
            &is_foreground,
            match_m,
            config,
        );
        Ok(Self {
            reference_frame,
            table,
            spacing_m,
            objects,
            carries,
            classes,
            gripper_points: gripper_ee.len(),
        })
    }
}

/// The first of the first frames whose scene has settled: where the foreground above the table
/// and out of the end-effector's reach moves less than one sampling spacing (median nearest
/// distance) to the next frame; frame 0 when none of the first 10 has. Simulators drop objects
/// into place at the start, and a sensor's first frames can be unsteady.
fn settled_frame(
    episode: &Episode,
    is_foreground: &[bool],
    table: &TablePlane,
    spacing_m: f32,
    config: &DesConfig,
) -> usize {
    let n = episode.points_per_frame();
    let world_from_ee = episode.world_from_ee();
    for t in 0..episode.frames().saturating_sub(1).min(10) {
        let grip = world_from_ee[t].translation.vector;
        let points = episode.frame_points(t);
        let candidates: Vec<[f32; 3]> = (0..n)
            .filter(|&i| is_foreground[t * n + i])
            .map(|i| points[i])
            .filter(|p| {
                let v = to_vector(*p);
                table.height_m(&v) >= config.min_height_m
                    && (v - grip).norm() > config.grasp_reach_m
            })
            .collect();
        if candidates.is_empty() {
            return t;
        }
        let Ok(next) = ImmutableKdTree::<f32, 3>::new_from_slice(episode.frame_points(t + 1))
        else {
            return t;
        };
        let mut distances: Vec<f32> = candidates
            .iter()
            .map(|p| {
                next.query(p)
                    .nearest_one::<SquaredEuclidean<f32>>()
                    .execute()
                    .distance
            })
            .collect();
        let mid = distances.len() / 2;
        let (_, median, _) = distances.select_nth_unstable_by(mid, f32::total_cmp);
        if median.sqrt() <= spacing_m {
            return t;
        }
    }
    0
}

/// How a group of reference points moves while the end-effector moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Motion {
    /// Follows the end-effector: gripper.
    Attached,
    /// Stays put: an object.
    Static,
    /// Neither (an arm link, or something that moves on its own): left alone.
    Other,
}

/// How each group moves (see the module docs).
fn attachment(
    episode: &Episode,
    table: &TablePlane,
    reference_frame: usize,
    groups: &[(Option<i64>, Vec<usize>)],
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
    let first_close = carries(episode.gripper())
        .first()
        .map_or(usize::MAX, |c| c.0);
    let before: Vec<usize> = moved.iter().copied().filter(|&t| t < first_close).collect();
    let frames = if before.len() >= 3 { before } else { moved };
    if frames.is_empty() {
        // Nothing moves: nothing can be told to follow the end-effector.
        return vec![Motion::Static; groups.len()];
    }
    let step = frames.len().div_ceil(12);
    let test: Vec<usize> = frames.into_iter().step_by(step).collect();
    let reference = episode.frame_points(reference_frame);
    let mut follows = vec![0usize; groups.len()];
    let mut stays = vec![0usize; groups.len()];
    for &t in &test {
        // Against what stands above the table only: the table would match anything moved
        // onto it.
        let frame: Vec<[f32; 3]> = episode
            .frame_points(t)
            .iter()
            .filter(|p| table.height_m(&to_vector(**p)) >= config.min_height_m)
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
        for (g, (_, members)) in groups.iter().enumerate() {
            let (mut with_ee, mut still) = (0usize, 0usize);
            for &i in members {
                let p = reference[i];
                with_ee += usize::from(matched(to_array(&(carry * Point3::from(to_vector(p))))));
                still += usize::from(matched(p));
            }
            follows[g] += usize::from(with_ee > still);
            stays[g] += usize::from(still >= with_ee && 2 * still >= members.len());
        }
    }
    #[allow(clippy::cast_precision_loss)]
    let most = |count: usize| count as f64 >= config.attached_fraction * test.len() as f64;
    follows
        .iter()
        .zip(&stays)
        .map(|(&f, &s)| {
            if most(f) {
                Motion::Attached
            } else if most(s) {
                Motion::Static
            } else {
                Motion::Other
            }
        })
        .collect()
}

/// Where an object's points lie relative to the table at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Low corner of their box in table coordinates `(u, v)`.
    pub lo: [f64; 2],
    /// High corner.
    pub hi: [f64; 2],
    /// Height (m) of the lowest point above the table.
    pub low_m: f64,
    /// Height (m) of the highest point.
    pub top_m: f64,
    /// Points outside the table's extent.
    pub outside: usize,
}

impl Footprint {
    /// The footprint of `object`'s points at `world_from_obj` on `table`.
    #[must_use]
    pub fn of(object: &SceneObject, world_from_obj: &Pose, table: &TablePlane) -> Self {
        let mut out = Self {
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
            low_m: f64::INFINITY,
            top_m: f64::NEG_INFINITY,
            outside: 0,
        };
        for q in &object.obj_points {
            let w = world_from_obj * Point3::from(to_vector(*q));
            let c = table.plane_coordinates(&w.coords);
            for a in 0..2 {
                out.lo[a] = out.lo[a].min(c[a]);
                out.hi[a] = out.hi[a].max(c[a]);
            }
            let h = table.height_m(&w.coords);
            out.low_m = out.low_m.min(h);
            out.top_m = out.top_m.max(h);
            out.outside += usize::from(!table.covers(&w.coords));
        }
        out
    }

    /// Whether table coordinates `uv` lie within the box grown by `margin_m` (strictly).
    #[must_use]
    pub fn covers(&self, uv: &nalgebra::Vector2<f64>, margin_m: f64) -> bool {
        (0..2).all(|a| uv[a] > self.lo[a] - margin_m && uv[a] < self.hi[a] + margin_m)
    }

    /// Whether two boxes come closer than `gap_m`.
    #[must_use]
    pub fn overlaps(&self, other: &Self, gap_m: f64) -> bool {
        (0..2).all(|k| self.lo[k] - gap_m < other.hi[k] && other.lo[k] - gap_m < self.hi[k])
    }
}

/// Distance (m) from `p` to the nearest point of `object` at pose `world_from_obj`.
#[must_use]
pub fn distance_to_object(object: &SceneObject, world_from_obj: &Pose, p: &Vector3<f64>) -> f64 {
    let local = world_from_obj.inverse() * Point3::from(*p);
    object
        .obj_points
        .iter()
        .map(|q| (to_vector(*q) - local.coords).norm())
        .fold(f64::INFINITY, f64::min)
}

/// Assign each carry its object and fill the objects' source poses.
fn track(episode: &Episode, objects: &mut [SceneObject], config: &DesConfig) -> Vec<Carry> {
    let world_from_ee = episode.world_from_ee();
    let t_count = episode.frames();
    let mut out = Vec::new();
    for (close, open) in carries(episode.gripper()) {
        let grip = world_from_ee[close].translation.vector;
        let object = objects
            .iter()
            .map(|o| (o.id, distance_to_object(o, &o.source_poses[close], &grip)))
            .filter(|&(_, d)| d <= config.grasp_reach_m)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id);
        if let Some(j) = object {
            let at_close = objects[j].source_poses[close];
            let ee_from_obj = world_from_ee[close].inverse() * at_close;
            for (pose, ee) in objects[j].source_poses[close..open]
                .iter_mut()
                .zip(&world_from_ee[close..open])
            {
                *pose = ee * ee_from_obj;
            }
            if open > close && open < t_count {
                let released = objects[j].source_poses[open - 1];
                for pose in &mut objects[j].source_poses[open..] {
                    *pose = released;
                }
            }
        }
        out.push(Carry {
            close,
            open,
            object,
        });
    }
    out
}

/// What every point of every frame belongs to.
// The scene's parts as `analyse` computed them; a struct for one call would add nothing.
#[allow(clippy::too_many_arguments)]
fn classify(
    episode: &Episode,
    objects: &[SceneObject],
    gripper_ee: &[[f32; 3]],
    gripper_labels: &[i64],
    labels: Option<&[i64]>,
    is_foreground: &[bool],
    match_m: f32,
    config: &DesConfig,
) -> Vec<PointClass> {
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
            let world = Point3::from(to_vector(*p));
            let mut class = PointClass::Background;
            for (j, object) in objects.iter().enumerate() {
                let local = to_array(&(to_obj[j] * world));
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
                        let local = to_array(&(ee_from_world * world));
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
