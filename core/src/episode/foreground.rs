//! Which points of a frame World Flow carries: the points that take part in the manipulation,
//! so that `Δ^W T_{E,t→t+k} · p` (eqs. 2–3) shows where the manipulated object goes. The viewer
//! draws their World Flow ghosts next to the same selection at `t + k`.
//!
//! In order of preference:
//! 1. the `foreground` layer (the teacher's q, eq. 8): points with `q ≥` [`FOREGROUND_MIN_Q`];
//! 2. the `labels` layer: points whose label is not [`BACKGROUND_LABEL`], within `radius_m` of
//!    the end-effector;
//! 3. no layer: while the gripper is closed ([`super::gripper::is_closed`]), every point within
//!    `radius_m` of the end-effector; nothing while it is open.

use nalgebra::Vector3;

use super::gripper::is_closed;
use super::layer_names::{FOREGROUND, LABELS};
use super::model::Episode;

/// A point is foreground where the teacher's q reaches this.
pub const FOREGROUND_MIN_Q: f64 = 0.5;
/// The label of the table and the background in labelled data.
pub const BACKGROUND_LABEL: f64 = 0.0;

/// The indices of the points of `frame` that World Flow carries (see the module docs).
///
/// ```
/// use nalgebra::Matrix4;
/// use umr_core::episode::{Episode, EpisodeParts};
/// use umr_core::episode::foreground::flow_points;
/// let episode = Episode::new(EpisodeParts {
///     points_per_frame: 2,
///     points: vec![[0.0, 0.0, 0.05], [1.0, 0.0, 0.0], [0.0, 0.0, 0.05], [1.0, 0.0, 0.0]],
///     ee_pose: vec![Matrix4::identity(); 2],
///     gripper: vec![0.0, 1.0],
///     ..EpisodeParts::default()
/// }).unwrap();
/// assert!(flow_points(&episode, 0, 0.1).is_empty()); // open: nothing is carried
/// assert_eq!(flow_points(&episode, 1, 0.1), vec![0]); // closed: what is near the gripper
/// ```
#[must_use]
pub fn flow_points(episode: &Episode, frame: usize, radius_m: f64) -> Vec<usize> {
    let points = episode.frame_points(frame);
    let n = episode.points_per_frame();
    let value = |name: &str, i: usize| {
        episode
            .layer(name)
            .and_then(|l| l.array.data.get_f64(frame * n + i))
    };
    let Some(ee) = episode.world_from_ee().get(frame) else {
        return Vec::new();
    };
    let near = |p: &[f32; 3]| {
        let d =
            Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) - ee.translation.vector;
        d.norm() <= radius_m
    };
    if episode.layer(FOREGROUND).is_some() {
        return (0..points.len())
            .filter(|&i| value(FOREGROUND, i).is_some_and(|q| q >= FOREGROUND_MIN_Q))
            .collect();
    }
    if episode.layer(LABELS).is_some() {
        // Labels are integers: exact comparison with the background's.
        #[allow(clippy::float_cmp)]
        return (0..points.len())
            .filter(|&i| {
                value(LABELS, i).is_some_and(|l| l != BACKGROUND_LABEL) && near(&points[i])
            })
            .collect();
    }
    if !episode.gripper().get(frame).is_some_and(|&g| is_closed(g)) {
        return Vec::new();
    }
    (0..points.len()).filter(|&i| near(&points[i])).collect()
}
