//! What each object of a scene is to the demonstration: the object a carry grasps is
//! **carried**; the object a place stage rests the carried one on is a **place target**; every
//! other object is an **obstacle**, which the demonstration never touches. An object that is
//! both carried and placed on (a longer task) is reported as carried.

use serde::Serialize;

use super::scene::Scene;
use super::stages::{Stage, StageKind};

/// An object's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectRole {
    /// A carry grasps it.
    Carried,
    /// A place stage rests the carried object on it.
    PlaceTarget,
    /// Never touched.
    Obstacle,
}

impl ObjectRole {
    /// The name `des.json` and the viewer give it (`carried`, `place_target`, `obstacle`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Carried => "carried",
            Self::PlaceTarget => "place_target",
            Self::Obstacle => "obstacle",
        }
    }
}

/// The role of every object of `scene`, given its stages.
#[must_use]
pub fn roles(scene: &Scene, stages: &[Stage]) -> Vec<ObjectRole> {
    scene
        .objects
        .iter()
        .map(|o| {
            if scene.carries.iter().any(|c| c.object == Some(o.id)) {
                ObjectRole::Carried
            } else if stages
                .iter()
                .any(|s| s.kind == StageKind::Place && s.object == Some(o.id))
            {
                ObjectRole::PlaceTarget
            } else {
                ObjectRole::Obstacle
            }
        })
        .collect()
}
