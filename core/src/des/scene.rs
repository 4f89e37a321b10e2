//! Scene analysis for DES: the table, the objects, the gripper, and what every point of every
//! frame belongs to. The steps, each in its own module:
//!
//! 1. [`super::foreground`]: which points take part (labels, else the teacher's foreground);
//! 2. [`super::table`]: the support plane, fitted to the background of frame 0;
//! 3. [`super::reference_frame`]: the first frame whose scene has settled;
//! 4. [`super::objects`]: candidate groups above the table in that frame;
//! 5. [`super::attachment`]: which groups follow the end-effector (the gripper) and which stay
//!    (objects, accepted when supported);
//! 6. [`super::tracking`]: each object's pose over the demonstration, through its carries;
//! 7. [`super::object_model`]: each object's points gathered over the frames where it stands
//!    still;
//! 8. [`super::classes`]: what every point of every frame belongs to.

use super::DesError;
use super::attachment::attachment;
use super::classes::{PointClass, classify};
use super::config::DesConfig;
use super::edit::deepest_penetration_m;
use super::foreground::PointForeground;
use super::object_model::gather;
use super::objects::GripperPoints;
use super::objects::{SceneObject, objects_and_gripper, reference_groups};
use super::reference_frame::settled_frame;
use super::tracking::{Carry, track};
use crate::cloud::TablePlane;
use crate::cloud::median_spacing_m;
use crate::episode::Episode;

/// What the later steps of the analysis ([`super::object_model`], [`super::classes`]) read of
/// the earlier ones.
pub struct AnalysisInputs<'a> {
    /// The source.
    pub episode: &'a Episode,
    /// Its foreground and labels.
    pub foreground: &'a PointForeground,
    /// The gripper's points.
    pub gripper: &'a GripperPoints,
    /// The carries, with their objects.
    pub carries: &'a [Carry],
    /// The support plane.
    pub table: &'a TablePlane,
    /// The matching distance (m).
    pub match_m: f32,
    /// The sampling spacing (m).
    pub spacing_m: f32,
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
    /// Per frame, how deep (m) one object reaches into another in the source
    /// ([`super::edit::deepest_penetration_m`]): an edit is judged against it.
    pub source_penetration_m: Vec<f64>,
}

impl Scene {
    /// Analyse `episode` (which needs a `labels` or `foreground` layer).
    ///
    /// # Errors
    /// [`DesError::NoForeground`] without either layer, [`DesError::BadLayer`] for a layer of
    /// the wrong shape, [`DesError::NoTable`] when no support plane is found.
    pub fn analyse(episode: &Episode, config: &DesConfig) -> Result<Self, DesError> {
        let n = episode.points_per_frame();
        if episode.frames() == 0 || n == 0 {
            return Err(DesError::Empty);
        }
        let foreground = PointForeground::of(episode, config)?;
        let first = episode.frame_points(0);
        let spacing_m = median_spacing_m(first, 2048).unwrap_or(0.01).max(1e-4);
        let background: Vec<[f32; 3]> = (0..n)
            .filter(|&i| !foreground.is_foreground[i])
            .map(|i| first[i])
            .collect();
        let table = TablePlane::fit(&background, f64::from(spacing_m).max(0.005), 7)
            .ok_or(DesError::NoTable)?;
        let reference_frame = settled_frame(episode, &table, spacing_m, config);
        let groups = reference_groups(
            episode,
            &foreground,
            &table,
            reference_frame,
            spacing_m,
            config,
        );
        let match_m = (config.match_spacings * spacing_m).max(config.min_match_m);
        let motions = attachment(episode, &table, reference_frame, &groups, match_m, config);
        let (mut objects, gripper) =
            objects_and_gripper(episode, &table, reference_frame, &groups, &motions, config);
        let carries = track(episode, &mut objects, config);
        let inputs = AnalysisInputs {
            episode,
            foreground: &foreground,
            gripper: &gripper,
            carries: &carries,
            table: &table,
            match_m,
            spacing_m,
        };
        gather(&inputs, &mut objects, config);
        let classes = classify(&inputs, &objects, config);
        let source_penetration_m = (0..episode.frames())
            .map(|t| {
                let poses: Vec<_> = objects.iter().map(|o| o.source_poses[t]).collect();
                deepest_penetration_m(&objects, &poses)
            })
            .collect();
        Ok(Self {
            source_penetration_m,
            reference_frame,
            table,
            spacing_m,
            objects,
            carries,
            classes,
            gripper_points: gripper.points_in_ee.len(),
        })
    }
}
