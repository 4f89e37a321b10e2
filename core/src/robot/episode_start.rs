//! `/umr/episode_start`: a simulator behind the link asked for a new episode whose initial
//! state a seed fixes, with objects moved afterwards (`docs/robot-link.md`). It is how a DES
//! variant is checked physically: DES moves object j by `H'_j H_j⁻¹` (paper eq. 13), so the
//! simulator applies the same rigid motion to the object it finds at the centroid DES saw, and
//! the edited end-effector trajectory is replayed there. The simulator reports the request's
//! `id` back as `start_id` in `/umr/episode_status`, and `error` when a move names no object.

use serde::Serialize;
use serde_json::{Value, json};

use crate::geometry::Pose;
use crate::geometry::se3::to_rows;

/// One object moved after the seeded placement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectMove {
    /// Where the object is, as the demonstration saw it (world, m): the simulator moves the
    /// object nearest to it.
    pub centroid_m: [f64; 3],
    /// The rigid motion to apply to it, in the world frame (4×4, row-major).
    pub world_from_world: [[f64; 4]; 4],
}

impl ObjectMove {
    /// A move of the object at `centroid_m` by `world_from_world`.
    #[must_use]
    pub fn new(centroid_m: [f64; 3], world_from_world: &Pose) -> Self {
        Self {
            centroid_m,
            world_from_world: to_rows(world_from_world),
        }
    }
}

/// The request, serialised as the JSON in a `std_msgs/msg/String`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeStart {
    /// Echoed as `start_id` in the status of the episode it starts.
    pub id: u64,
    /// The seed of the initial state.
    pub seed: u32,
    /// Objects to move after the placement.
    pub object_moves: Vec<ObjectMove>,
}

impl EpisodeStart {
    /// The `std_msgs/msg/String` message: `{"data": "<the JSON>"}`.
    #[must_use]
    pub fn message(&self) -> Value {
        let text = serde_json::to_string(self).unwrap_or_else(|_| "{}".to_owned());
        json!({ "data": text })
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};

    use super::*;

    #[test]
    fn the_message_holds_the_moves_as_row_major_matrices() {
        let shift = Pose::from_parts(
            Translation3::new(0.05, -0.02, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
        );
        let start = EpisodeStart {
            id: 4,
            seed: 7,
            object_moves: vec![ObjectMove::new([0.01, 0.02, 0.83], &shift)],
        };
        let msg = start.message();
        let inner: Value =
            serde_json::from_str(msg["data"].as_str().unwrap_or_default()).unwrap_or(Value::Null);
        assert_eq!(inner["id"], 4);
        assert_eq!(inner["seed"], 7);
        let m = &inner["object_moves"][0]["world_from_world"];
        assert!((m[0][3].as_f64().unwrap_or(f64::NAN) - 0.05).abs() < 1e-12);
        assert!((m[1][3].as_f64().unwrap_or(f64::NAN) + 0.02).abs() < 1e-12);
        // Row 1, column 0 is sin(yaw): row-major, not column-major.
        assert!((m[1][0].as_f64().unwrap_or(f64::NAN) - 0.3_f64.sin()).abs() < 1e-12);
        assert_eq!(inner["object_moves"][0]["centroid_m"][2], 0.83);
    }
}
