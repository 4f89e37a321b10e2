//! A summary of an episode, as `umr info` prints it: frame and point counts, duration, gripper
//! events (crossings of 0.5), end-effector path length and the bounding box of all points.

use serde::Serialize;

use super::model::Episode;
use crate::geometry::se3::translation_distance_m;

/// Gripper threshold: a value ≥ 0.5 is closed.
pub const GRIPPER_CLOSED_THRESHOLD: f64 = 0.5;

/// Direction of a gripper event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GripperEventKind {
    /// The command crossed 0.5 upwards.
    Close,
    /// The command crossed 0.5 downwards.
    Open,
}

/// A gripper event at the first frame of the new state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct GripperEvent {
    /// Frame index (0-based).
    pub frame: usize,
    /// Close or open.
    pub kind: GripperEventKind,
}

/// Gripper events: frame `t` is an event when `g[t-1]` and `g[t]` lie on different sides of 0.5.
///
/// ```
/// use umr_core::episode::summary::{gripper_events, GripperEventKind};
/// let events = gripper_events(&[0.0, 0.2, 0.9, 1.0, 0.1]);
/// assert_eq!(events.len(), 2);
/// assert_eq!((events[0].frame, events[0].kind), (2, GripperEventKind::Close));
/// assert_eq!((events[1].frame, events[1].kind), (4, GripperEventKind::Open));
/// ```
#[must_use]
pub fn gripper_events(gripper: &[f64]) -> Vec<GripperEvent> {
    gripper
        .windows(2)
        .enumerate()
        .filter_map(|(i, w)| {
            let (was, is) = (
                w[0] >= GRIPPER_CLOSED_THRESHOLD,
                w[1] >= GRIPPER_CLOSED_THRESHOLD,
            );
            match (was, is) {
                (false, true) => Some(GripperEvent {
                    frame: i + 1,
                    kind: GripperEventKind::Close,
                }),
                (true, false) => Some(GripperEvent {
                    frame: i + 1,
                    kind: GripperEventKind::Open,
                }),
                _ => None,
            }
        })
        .collect()
}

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
