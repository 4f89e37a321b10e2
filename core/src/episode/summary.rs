//! A summary of an episode, as `umr info` prints it: frame and point counts, duration, gripper
//! events (crossings of 0.5, [`super::gripper`]), end-effector path length and the bounding box
//! of all points.

use serde::Serialize;

use super::gripper::{GripperEvent, gripper_events};
use super::model::Episode;
use crate::geometry::se3::translation_distance_m;

/// What `umr info` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeSummary {
    /// T.
    pub frames: usize,
    /// N.
    pub points_per_frame: usize,
    /// Last minus first timestamp (s).
    pub duration_s: f64,
    /// Gripper close/open events.
    pub gripper_events: Vec<GripperEvent>,
    /// Sum of end-effector translation steps (m).
    pub ee_path_length_m: f64,
    /// Component-wise minimum over all points of all frames (m).
    pub bbox_min: [f32; 3],
    /// Component-wise maximum over all points of all frames (m).
    pub bbox_max: [f32; 3],
    /// Layer names, in file order.
    pub layers: Vec<String>,
    /// Whether the episode has colours.
    pub has_colors: bool,
    /// The instruction, if any.
    pub instruction: Option<String>,
}

impl EpisodeSummary {
    /// Summarise an episode.
    #[must_use]
    pub fn of(episode: &Episode) -> Self {
        let ts = episode.timestamps_s();
        let duration_s = match (ts.first(), ts.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        let poses = episode.world_from_ee();
        let ee_path_length_m = poses
            .windows(2)
            .map(|w| translation_distance_m(&w[0], &w[1]))
            .sum();
        let (bbox_min, bbox_max) = episode.bounds();
        Self {
            frames: episode.frames(),
            points_per_frame: episode.points_per_frame(),
            duration_s,
            gripper_events: gripper_events(episode.gripper()),
            ee_path_length_m,
            bbox_min,
            bbox_max,
            layers: episode.layers().iter().map(|l| l.name.clone()).collect(),
            has_colors: episode.colors().is_some(),
            instruction: episode.instruction().map(str::to_string),
        }
    }
}
