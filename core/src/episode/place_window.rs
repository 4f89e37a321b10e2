//! The place window of a carry: the frames around its release in which the end-effector stays
//! near the pose it releases at. Segmentation (a place target is foreground from the window's
//! start), its evaluation (scored before and after that start) and the Data-Efficient Strategy
//! (the place skill) read it from here, so they agree on when a place begins.
//!
//! For a closed run `[c, o)` that opens (`o < T`), with `p_t` the end-effector's position and
//! radius r:
//!
//! ```text
//! start = min { s ≥ not_before : ‖p_t − p_o‖ < r for every t in [s, o) }   (o when p_{o−1} is not)
//! end   = min { e > o : ‖p_e − p_o‖ ≥ r }                                    (T when it stays)
//! ```

use std::ops::Range;

use super::gripper::ClosedRun;
use crate::geometry::Pose;

/// The place window `[start, end)` of `run` (see the module docs), or `None` when the run
/// never opens. `not_before` is the earliest frame the window may start at (the end of the
/// grasp, or the closing).
#[must_use]
pub fn place_window(
    world_from_ee: &[Pose],
    run: &ClosedRun,
    radius_m: f64,
    not_before: usize,
) -> Option<Range<usize>> {
    let frames = world_from_ee.len();
    if run.open >= frames {
        return None;
    }
    let release = world_from_ee[run.open].translation.vector;
    let near = |t: usize| (world_from_ee[t].translation.vector - release).norm() < radius_m;
    let mut start = run.open;
    while start > not_before && near(start - 1) {
        start -= 1;
    }
    let mut end = run.open + 1;
    while end < frames && near(end) {
        end += 1;
    }
    Some(start..end)
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};

    use super::*;

    fn at(x: f64) -> Pose {
        Pose::from_parts(Translation3::new(x, 0.0, 0.0), UnitQuaternion::identity())
    }

    #[test]
    fn the_window_is_the_stay_within_the_radius_around_the_release() {
        // Positions 0.0, 0.1, ..., 0.9; the release at frame 6 (x = 0.6), radius 0.25.
        let poses: Vec<Pose> = (0..10).map(|t| at(f64::from(t) * 0.1)).collect();
        let run = ClosedRun { close: 2, open: 6 };
        assert_eq!(place_window(&poses, &run, 0.25, 2), Some(4..9));
        // Never before `not_before`.
        assert_eq!(place_window(&poses, &run, 0.25, 5), Some(5..9));
        // A run that never opens has no place.
        let never = ClosedRun { close: 2, open: 10 };
        assert_eq!(place_window(&poses, &never, 0.25, 2), None);
    }
}
