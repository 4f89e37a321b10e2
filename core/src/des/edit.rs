//! Editing a demonstration with object perturbations (paper eq. 13).
//!
//! Every frame gets a world left-correction `C_t` of the end-effector, `T'_t = C_t · T_t`:
//! - inside an interaction segment, the perturbation of the segment's object,
//!   `C_t = H'_obj H_obj⁻¹` (identity for the table), so the demonstrated contact is kept;
//! - in free space (motion and carry), `C_t` moves from the correction at the end of the
//!   previous interaction (identity at the start of the episode) to the one at the start of the
//!   next (constant after the last): translation linearly, rotation by slerp, along a
//!   minimum-jerk `s = 10u³ − 15u⁴ + 6u⁵`. Then `T'_t` is raised along the table normal only
//!   where it would pass lower than the clearance over the table or over an obstacle that the
//!   source cleared (the raise is spread over ±5 frames so that it stays smooth).
//!
//! The checks reject an edit that puts an object off the table or onto another's footprint
//! (first and last frame), makes one object reach more than [`DesConfig::penetration_m`] into
//! another's box in any frame beyond what the source does (`Scene::source_penetration_m`),
//! steps the end-effector farther than the limits, or takes it below the table.
//!
//! The identity perturbation gives `C_t = I` everywhere and returns the source exactly.
//! Points move with what they belong to: an object's points by `P_j` while it has not been
//! grasped, by `C_t` while held, by the last held `C` after the release; gripper points by
//! `C_t`; background points not at all. Point i of an edited frame is point i of the source
//! frame moved, so per-point layers carry over.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::classes::PointClass;
use super::config::DesConfig;
use super::footprint::Footprint;
use super::objects::SceneObject;
use super::scene::Scene;
use super::stages::Stage;
use crate::geometry::Pose;
use crate::geometry::point_frames::transform_point;
use crate::geometry::se3::{rotation_distance_rad, translation_distance_m};

/// Why a perturbation was rejected (the keys of `rejections` in `des.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Rejection {
    /// An object would leave the table's extent.
    OffTable,
    /// Two objects would overlap.
    Collision,
    /// The end-effector would step farther per frame than the limits allow.
    StepLimit,
    /// The end-effector would go below the table.
    BelowTable,
    /// An object would reach into another (in any frame).
    Penetration,
    /// The end-effector would move faster than [`DesConfig::motion_limits`] allow.
    RobotLimits,
}

impl Rejection {
    /// The name used in `des.json`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::OffTable => "off_table",
            Self::Collision => "collision",
            Self::StepLimit => "step_limit",
            Self::BelowTable => "below_table",
            Self::Penetration => "penetration",
            Self::RobotLimits => "robot_limits",
        }
    }
}

/// The edited trajectory and the per-frame corrections of everything that moves.
#[derive(Debug, Clone)]
pub struct Edit {
    /// `T'_t`.
    pub world_from_ee: Vec<Pose>,
    /// `C_t = T'_t · T_t⁻¹`.
    pub corrections: Vec<Pose>,
    /// Per object and frame, the correction of its points.
    pub object_corrections: Vec<Vec<Pose>>,
}

fn is_identity(pose: &Pose) -> bool {
    pose.translation.vector == Vector3::zeros() && pose.rotation == UnitQuaternion::identity()
}

/// `C(s)`: translation linearly, rotation by slerp.
fn blend(a: &Pose, b: &Pose, s: f64) -> Pose {
    let translation = a.translation.vector * (1.0 - s) + b.translation.vector * s;
    let rotation = a
        .rotation
        .try_slerp(&b.rotation, s, 1e-12)
        .unwrap_or(a.rotation);
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

/// Minimum-jerk progress.
#[must_use]
pub fn minimum_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// The largest per-frame translation (m) and rotation (rad) steps of a trajectory.
#[must_use]
pub fn largest_steps(poses: &[Pose]) -> (f64, f64) {
    poses.windows(2).fold((0.0f64, 0.0f64), |(t, r), w| {
        (
            t.max(translation_distance_m(&w[0], &w[1])),
            r.max(rotation_distance_rad(&w[0], &w[1])),
        )
    })
}

/// The correction of a skill stage.
fn skill_correction(stage: &Stage, perturbations: &[Pose]) -> Pose {
    stage
        .object
        .and_then(|j| perturbations.get(j).copied())
        .unwrap_or_else(Pose::identity)
}

/// The end-effector corrections `C_t`, before any raise.
fn corrections(stages: &[Stage], perturbations: &[Pose], frames: usize) -> Vec<Pose> {
    let mut out = vec![Pose::identity(); frames];
    for (k, stage) in stages.iter().enumerate() {
        if stage.is_skill() {
            let c = skill_correction(stage, perturbations);
            for slot in &mut out[stage.start..stage.end.min(frames)] {
                *slot = c;
            }
            continue;
        }
        let previous = stages[..k]
            .iter()
            .rev()
            .find(|s| s.is_skill())
            .map(|s| skill_correction(s, perturbations));
        let next = stages[k + 1..]
            .iter()
            .find(|s| s.is_skill())
            .map(|s| skill_correction(s, perturbations));
        let from = previous.unwrap_or_else(Pose::identity);
        let (a, b) = (stage.start, stage.end.min(frames));
        for (t, slot) in out.iter_mut().enumerate().take(b).skip(a) {
            *slot = match next {
                None => from,
                Some(to) => {
                    // The first segment starts at the source's own start pose (u = 0 at t = 0);
                    // the others start one frame after the interaction they leave.
                    #[allow(clippy::cast_precision_loss)]
                    let u = if a == 0 {
                        t as f64 / b as f64
                    } else {
                        (t - a + 1) as f64 / (b - a + 1) as f64
                    };
                    if is_identity(&from) && is_identity(&to) {
                        Pose::identity()
                    } else {
                        blend(&from, &to, minimum_jerk(u))
                    }
                }
            };
        }
    }
    out
}

/// Per object and frame, the correction of its points given the end-effector's.
fn object_corrections(
    scene: &Scene,
    perturbations: &[Pose],
    corrections: &[Pose],
) -> Vec<Vec<Pose>> {
    let frames = corrections.len();
    scene
        .objects
        .iter()
        .map(|object| {
            let mut out = vec![
                perturbations
                    .get(object.id)
                    .copied()
                    .unwrap_or_else(Pose::identity);
                frames
            ];
            for carry in scene.carries.iter().filter(|c| c.object == Some(object.id)) {
                let (close, open) = (carry.close.min(frames), carry.open.min(frames));
                out[close..open].copy_from_slice(&corrections[close..open]);
                if open > close && open < frames {
                    let released = corrections[open - 1];
                    for slot in &mut out[open..] {
                        *slot = released;
                    }
                }
            }
            out
        })
        .collect()
}

/// Edit the source trajectory `world_from_ee` with one perturbation per object; the checks
/// decide whether the result is acceptable.
///
/// # Errors
/// The first [`Rejection`] the edited episode fails.
// One pass: the corrections, the raise and the checks share their per-frame state.
#[allow(clippy::too_many_lines)]
pub fn edit(
    scene: &Scene,
    stages: &[Stage],
    world_from_ee: &[Pose],
    perturbations: &[Pose],
    config: &DesConfig,
) -> Result<Edit, Rejection> {
    let frames = world_from_ee.len();
    let mut c = corrections(stages, perturbations, frames);
    let mut edited: Vec<Pose> = world_from_ee
        .iter()
        .zip(&c)
        .map(|(t, c)| if is_identity(c) { *t } else { c * t })
        .collect();
    let objects_before = object_corrections(scene, perturbations, &c);
    // Raise free-space frames that would pass too low.
    let mut deficit = vec![0.0f64; frames];
    for stage in stages.iter().filter(|s| !s.is_skill()) {
        let neighbours: Vec<usize> = stages
            .iter()
            .filter(|s| s.is_skill() && (s.end == stage.start || s.start == stage.end))
            .filter_map(|s| s.object)
            .collect();
        for t in stage.start..stage.end.min(frames) {
            let p_src = world_from_ee[t].translation.vector;
            let p_new = edited[t].translation.vector;
            let h_src = scene.table.height_m(&p_src);
            let h_new = scene.table.height_m(&p_new);
            let mut need = h_src.min(config.clearance_m).max(h_src.min(0.0));
            for object in &scene.objects {
                let j = object.id;
                let held = scene
                    .carries
                    .iter()
                    .any(|k| k.object == Some(j) && (k.close..k.open).contains(&t));
                if held || neighbours.contains(&j) {
                    continue;
                }
                let source = Footprint::of(object, &object.source_poses[t], &scene.table);
                let moved_pose = objects_before[j][t] * object.source_poses[t];
                let moved = Footprint::of(object, &moved_pose, &scene.table);
                let inside = |f: &Footprint, p: &Vector3<f64>| {
                    f.covers(&scene.table.plane_coordinates(p), config.clearance_m)
                };
                let source_clear =
                    !inside(&source, &p_src) || h_src >= source.top_m + config.clearance_m;
                if source_clear && inside(&moved, &p_new) {
                    need = need.max(moved.top_m + config.clearance_m);
                }
            }
            deficit[t] = (need - h_new).max(0.0);
        }
    }
    if deficit.iter().any(|&d| d > 0.0) {
        const SPREAD: usize = 5;
        let raised: Vec<f64> = (0..frames)
            .map(|t| {
                (t.saturating_sub(SPREAD)..(t + SPREAD + 1).min(frames))
                    .map(|k| {
                        #[allow(clippy::cast_precision_loss)]
                        let w = 1.0 - (k.abs_diff(t) as f64) / (SPREAD as f64 + 1.0);
                        deficit[k] * if k == t { 1.0 } else { w }
                    })
                    .fold(0.0, f64::max)
            })
            .collect();
        for stage in stages.iter().filter(|s| !s.is_skill()) {
            for t in stage.start..stage.end.min(frames) {
                if raised[t] > 0.0 {
                    let lift = Translation3::from(scene.table.normal * raised[t]);
                    edited[t] = Isometry3::from_parts(lift, UnitQuaternion::identity()) * edited[t];
                    c[t] = edited[t] * world_from_ee[t].inverse();
                }
            }
        }
    }
    let objects = object_corrections(scene, perturbations, &c);
    // Checks: the objects' placement first, then the end-effector's motion.
    let checked_frames = [0, frames.saturating_sub(1)];
    for &t in &checked_frames {
        let prints: Vec<_> = scene
            .objects
            .iter()
            .map(|o| {
                (
                    Footprint::of(o, &o.source_poses[t], &scene.table),
                    Footprint::of(o, &(objects[o.id][t] * o.source_poses[t]), &scene.table),
                )
            })
            .collect();
        for (source, moved) in &prints {
            if moved.outside > source.outside {
                return Err(Rejection::OffTable);
            }
        }
        for a in 0..prints.len() {
            for b in a + 1..prints.len() {
                let (sa, ma) = &prints[a];
                let (sb, mb) = &prints[b];
                let was = sa.overlaps(sb, config.object_gap_m);
                if !was && ma.overlaps(mb, config.object_gap_m) {
                    return Err(Rejection::Collision);
                }
            }
        }
    }
    let penetrates = |t: usize| {
        let moved: Vec<Pose> = scene
            .objects
            .iter()
            .zip(&objects)
            .map(|(o, corrections)| corrections[t] * o.source_poses[t])
            .collect();
        let depth = deepest_penetration_m(&scene.objects, &moved);
        depth > config.penetration_m && depth > scene.source_penetration_m[t] + 1e-4
    };
    if (0..frames).any(penetrates) {
        return Err(Rejection::Penetration);
    }
    let (src_t, src_r) = largest_steps(world_from_ee);
    let (new_t, new_r) = largest_steps(&edited);
    if new_t > config.step_scale * src_t + config.step_margin_m
        || new_r > config.step_scale * src_r + config.step_margin_rad
    {
        return Err(Rejection::StepLimit);
    }
    for t in 0..frames {
        let h_src = scene.table.height_m(&world_from_ee[t].translation.vector);
        let h_new = scene.table.height_m(&edited[t].translation.vector);
        if h_new < h_src.min(0.0) - 1e-9 {
            return Err(Rejection::BelowTable);
        }
    }
    Ok(Edit {
        world_from_ee: edited,
        corrections: c,
        object_corrections: objects,
    })
}

/// The deepest reach (m) of one object's points into another's box, with every object at the
/// pose given (indexed by object id): for a point inside the box, the distance to the box's
/// nearest face. Pairs whose world boxes do not meet are skipped.
#[must_use]
pub fn deepest_penetration_m(objects: &[SceneObject], world_from_obj: &[Pose]) -> f64 {
    let world_boxes: Vec<([f32; 3], [f32; 3])> = objects
        .iter()
        .map(|o| {
            let corners: Vec<[f32; 3]> = (0..8)
                .map(|k| {
                    let (lo, hi) = o.obj_box;
                    let corner = [0, 1, 2].map(|a| if k >> a & 1 == 0 { lo[a] } else { hi[a] });
                    transform_point(&world_from_obj[o.id], corner)
                })
                .collect();
            crate::cloud::bounding_box(&corners)
        })
        .collect();
    let mut deepest = 0.0f64;
    for a in objects {
        for b in objects {
            let (wa, wb) = (world_boxes[a.id], world_boxes[b.id]);
            if a.id == b.id || (0..3).any(|k| wa.1[k] < wb.0[k] || wb.1[k] < wa.0[k]) {
                continue;
            }
            let b_from_a = world_from_obj[b.id].inverse() * world_from_obj[a.id];
            let (lo, hi) = b.obj_box;
            for p in &a.obj_points {
                let q = transform_point(&b_from_a, *p);
                let depth = (0..3)
                    .map(|k| (q[k] - lo[k]).min(hi[k] - q[k]))
                    .fold(f32::INFINITY, f32::min);
                deepest = deepest.max(f64::from(depth));
            }
        }
    }
    deepest
}

/// Move the points of frame `t` (`points`, in place) as the edit says.
pub fn move_frame_points(scene: &Scene, edit: &Edit, t: usize, points: &mut [[f32; 3]]) {
    let n = points.len();
    let classes = &scene.classes[t * n..(t + 1) * n];
    for (p, class) in points.iter_mut().zip(classes) {
        let pose = match class {
            PointClass::Background => continue,
            PointClass::Gripper => &edit.corrections[t],
            PointClass::Object(j) => &edit.object_corrections[*j][t],
        };
        if !is_identity(pose) {
            *p = transform_point(pose, *p);
        }
    }
}
