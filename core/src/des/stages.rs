//! Stages, as in `DemoGen`: alternating free-space motion and interaction (skill) segments.
//!
//! For each carry `[c, o)` that grasps object j:
//! - grasp skill: from the frame the end-effector enters the skill radius around object j (its
//!   points at the pre-grasp pose), through the closing, until it leaves that radius;
//! - carry: free-space motion with the object held, up to the place skill;
//! - place skill: the place window of the carry ([`crate::episode::place_window`]): from the
//!   frame it enters the skill radius around its own pose at the opening, through the opening,
//!   until the retreat leaves the radius;
//!
//! and motion before, between and after. The grasp belongs to object j, the place to the
//! object the released object rests on (its footprint covers the released centroid, and it is
//! lower), or to the table (`None`), which is never moved. Ranges are half-open and tile
//! `[0, T)`.

use serde::Serialize;

use super::config::DesConfig;
use super::footprint::{Footprint, distance_to_object};
use super::scene::Scene;
use crate::episode::gripper::ClosedRun;
use crate::episode::place_window::place_window;
use crate::geometry::Pose;

/// What a stage is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum StageKind {
    /// Free-space motion, regenerated.
    Motion,
    /// Grasp skill, moved with the grasped object.
    Grasp,
    /// Free-space motion holding an object, regenerated.
    Carry,
    /// Place skill, moved with the object placed on (or not at all, on the table).
    Place,
}

/// One stage `[start, end)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Stage {
    /// What it is.
    pub kind: StageKind,
    /// First frame.
    pub start: usize,
    /// One past the last frame.
    pub end: usize,
    /// The object a grasp belongs to, the object a place rests on (`None`: the table), the
    /// object a carry holds; `None` for free-space motion.
    pub object: Option<usize>,
}

impl StageKind {
    /// The name `des.json` gives the kind (`motion`, `grasp`, `carry`, `place`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Motion => "motion",
            Self::Grasp => "grasp",
            Self::Carry => "carry",
            Self::Place => "place",
        }
    }
}

impl std::fmt::Display for Stage {
    /// `kind[start,end)`, and ` obj j` for a stage that belongs to an object.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}[{},{})", self.kind.name(), self.start, self.end)?;
        match self.object {
            Some(j) => write!(f, " obj {j}"),
            None => Ok(()),
        }
    }
}

impl Stage {
    /// Whether the stage is an interaction (its poses move rigidly with its object).
    #[must_use]
    pub fn is_skill(&self) -> bool {
        matches!(self.kind, StageKind::Grasp | StageKind::Place)
    }
}

/// The object that `held` rests on at frame `t`, if any.
fn support(scene: &Scene, held: usize, t: usize) -> Option<usize> {
    let centroid = scene.objects[held].source_poses[t].translation.vector;
    let uv = scene.table.plane_coordinates(&centroid);
    let height = scene.table.height_m(&centroid);
    scene
        .objects
        .iter()
        .filter(|o| o.id != held)
        .find(|o| {
            let f = Footprint::of(o, &o.source_poses[t], &scene.table);
            (0..2).all(|a| uv[a] >= f.lo[a] && uv[a] <= f.hi[a]) && f.low_m < height
        })
        .map(|o| o.id)
}

/// The stages of a demonstration with end-effector poses `world_from_ee`.
#[must_use]
pub fn find_stages(scene: &Scene, world_from_ee: &[Pose], config: &DesConfig) -> Vec<Stage> {
    let t_count = world_from_ee.len();
    let position = |t: usize| world_from_ee[t].translation.vector;
    let mut out = Vec::new();
    let mut cursor = 0usize;
    let push = |out: &mut Vec<Stage>, kind, start: usize, end: usize, object| {
        if end > start {
            out.push(Stage {
                kind,
                start,
                end,
                object,
            });
        }
    };
    for carry in &scene.carries {
        let Some(j) = carry.object else { continue };
        let (close, open) = (carry.close.min(t_count), carry.open.min(t_count));
        if close < cursor {
            continue;
        }
        let grasp_pose = scene.objects[j].source_poses[close.saturating_sub(1).max(cursor)];
        let near_object = |t: usize| {
            distance_to_object(&scene.objects[j], &grasp_pose, &position(t)) < config.skill_radius_m
        };
        let mut grasp_start = close;
        while grasp_start > cursor && near_object(grasp_start - 1) {
            grasp_start -= 1;
        }
        let mut grasp_end = close + 1;
        while grasp_end < open && near_object(grasp_end) {
            grasp_end += 1;
        }
        let grasp_end = grasp_end.min(t_count);
        let run = ClosedRun { close, open };
        let (place_start, place_end, target) =
            match place_window(world_from_ee, &run, config.skill_radius_m, grasp_end) {
                Some(window) => (window.start, window.end, support(scene, j, open)),
                None => (t_count, t_count, None),
            };
        push(&mut out, StageKind::Motion, cursor, grasp_start, None);
        push(&mut out, StageKind::Grasp, grasp_start, grasp_end, Some(j));
        push(&mut out, StageKind::Carry, grasp_end, place_start, Some(j));
        push(&mut out, StageKind::Place, place_start, place_end, target);
        cursor = place_end;
    }
    push(&mut out, StageKind::Motion, cursor, t_count, None);
    out
}
