//! A timed end-effector and gripper path for a robot, what the app previews and sends.
//!
//! The demonstration's motion is sent re-anchored at the robot's current pose, which is what the
//! Ego Trajectory (eq. 4) buys: with `P = base T_{E,now}` the robot's pose and `E_t T_{E,t+k}`
//! the demonstration's Ego Trajectory at `t`,
//!
//! ```text
//!   base T_{E,k} = P · E_t T_{E,t+k} = P · (W T_{E,t})⁻¹ · W T_{E,t+k}
//! ```
//!
//! so the same relative motion runs from wherever the robot's hand is, on any base. A policy's
//! Ego chunk (eq. 9) is used the same way. The first point is always `P` at time 0, as a
//! trajectory controller expects.

use super::messages::{
    EePoint, EeTrajectoryMsg, GripperPoint, GripperTrajectoryMsg, Header, Stamp,
};
use crate::geometry::{Action, Pose};

/// One point of a [`Trajectory`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    /// Time from the start, s.
    pub time_s: f64,
    /// `base_from_ee`.
    pub base_from_ee: Pose,
    /// 0 open … 1 closed.
    pub gripper: f64,
}

/// A timed path of the end-effector and gripper in the robot's base frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// The points, in time order; the first is the pose it starts from, at time 0.
    pub points: Vec<TrajectoryPoint>,
}

/// Why a trajectory could not be built from its source.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// The start frame is not in the demonstration.
    #[error("frame {frame} is outside the demonstration's {frames} frames")]
    FrameOutOfRange {
        /// The frame asked for.
        frame: usize,
        /// The number of frames.
        frames: usize,
    },
    /// Poses, gripper values and timestamps differ in length.
    #[error("{poses} poses, {gripper} gripper values and {times} timestamps differ in number")]
    LengthMismatch {
        /// Poses.
        poses: usize,
        /// Gripper values.
        gripper: usize,
        /// Timestamps.
        times: usize,
    },
    /// A time step that is not positive.
    #[error("the time step {dt_s} s must be positive and finite")]
    BadTimeStep {
        /// The step.
        dt_s: f64,
    },
}

impl Trajectory {
    /// The demonstration's motion after `frame` re-anchored at the robot's pose (see the
    /// module docs), timed by the demonstration's timestamps, to the end or for `max_steps`.
    ///
    /// ```
    /// use nalgebra::Isometry3;
    /// use umr_core::robot::trajectory::Trajectory;
    /// let demo = [Isometry3::translation(1.0, 0.0, 0.0), Isometry3::translation(1.1, 0.0, 0.0)];
    /// let robot = Isometry3::translation(0.4, 0.2, 0.3);
    /// let t = Trajectory::from_demonstration(&demo, &[0.0, 1.0], &[0.0, 0.05], 0, None, &robot, 0.0).unwrap();
    /// assert_eq!(t.points.len(), 2);
    /// assert!((t.points[1].base_from_ee.translation.vector.x - 0.5).abs() < 1e-12);
    /// assert!((t.points[1].time_s - 0.05).abs() < 1e-12);
    /// ```
    ///
    /// # Errors
    /// A frame outside the demonstration, or series of different lengths.
    #[allow(clippy::too_many_arguments)]
    pub fn from_demonstration(
        world_from_ee: &[Pose],
        gripper: &[f64],
        timestamps_s: &[f64],
        frame: usize,
        max_steps: Option<usize>,
        base_from_ee_now: &Pose,
        gripper_now: f64,
    ) -> Result<Self, TrajectoryError> {
        let frames = world_from_ee.len();
        if gripper.len() != frames || timestamps_s.len() != frames {
            return Err(TrajectoryError::LengthMismatch {
                poses: frames,
                gripper: gripper.len(),
                times: timestamps_s.len(),
            });
        }
        if frame >= frames {
            return Err(TrajectoryError::FrameOutOfRange { frame, frames });
        }
        let last = max_steps.map_or(frames - 1, |s| (frame + s).min(frames - 1));
        let ee_t_from_world = world_from_ee[frame].inverse();
        let mut points = vec![TrajectoryPoint {
            time_s: 0.0,
            base_from_ee: *base_from_ee_now,
            gripper: gripper_now,
        }];
        for k in frame + 1..=last {
            points.push(TrajectoryPoint {
                time_s: timestamps_s[k] - timestamps_s[frame],
                base_from_ee: base_from_ee_now * ee_t_from_world * world_from_ee[k],
                gripper: gripper[k].clamp(0.0, 1.0),
            });
        }
        Ok(Self { points })
    }

    /// A policy's Ego chunk (`ee_now_from_ee_k`, k = 1..H) re-anchored at the robot's pose,
    /// one action every `dt_s`.
    ///
    /// # Errors
    /// A time step that is not positive.
    pub fn from_ego_chunk(
        ego: &[Action],
        dt_s: f64,
        base_from_ee_now: &Pose,
        gripper_now: f64,
    ) -> Result<Self, TrajectoryError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(TrajectoryError::BadTimeStep { dt_s });
        }
        let mut points = vec![TrajectoryPoint {
            time_s: 0.0,
            base_from_ee: *base_from_ee_now,
            gripper: gripper_now,
        }];
        for (k, a) in ego.iter().enumerate() {
            points.push(TrajectoryPoint {
                time_s: dt_s * (k + 1) as f64,
                base_from_ee: base_from_ee_now * a.pose,
                gripper: a.gripper.clamp(0.0, 1.0),
            });
        }
        Ok(Self { points })
    }

    /// The end-effector part as `/umr/ee_trajectory`'s message.
    #[must_use]
    pub fn ee_message(&self, frame_id: &str) -> EeTrajectoryMsg {
        EeTrajectoryMsg {
            header: start_header(frame_id),
            points: self
                .points
                .iter()
                .map(|p| EePoint {
                    time_s: p.time_s,
                    pose: p.base_from_ee,
                })
                .collect(),
        }
    }

    /// The gripper part as `/umr/gripper_trajectory`'s message.
    #[must_use]
    pub fn gripper_message(&self, frame_id: &str) -> GripperTrajectoryMsg {
        GripperTrajectoryMsg {
            header: start_header(frame_id),
            points: self
                .points
                .iter()
                .map(|p| GripperPoint {
                    time_s: p.time_s,
                    closed: p.gripper,
                })
                .collect(),
        }
    }

    /// The duration, s.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.time_s)
    }
}

/// Stamp zero: "start on receipt", as trajectory controllers read it.
fn start_header(frame_id: &str) -> Header {
    Header {
        stamp: Stamp { seconds: 0.0 },
        frame_id: frame_id.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn reanchoring_keeps_the_relative_motion_on_any_base() {
        let demo: Vec<Pose> = (0..6)
            .map(|i| {
                let s = f64::from(i);
                Pose::new(
                    Vector3::new(0.5 + 0.02 * s, 0.1 * s.sin(), 0.3),
                    Vector3::new(0.0, 0.1 * s, 0.05 * s),
                )
            })
            .collect();
        let times: Vec<f64> = (0..6).map(|i| f64::from(i) * 0.05).collect();
        let robot = Pose::new(Vector3::new(-0.2, 0.4, 0.1), Vector3::new(0.3, -0.2, 1.2));
        let t = Trajectory::from_demonstration(&demo, &[0.0; 6], &times, 2, Some(2), &robot, 0.3)
            .unwrap();
        assert_eq!(t.points.len(), 3);
        assert_eq!(t.points[0].base_from_ee, robot);
        assert!((t.points[0].gripper - 0.3).abs() < 1e-15);
        for (k, p) in t.points.iter().enumerate().skip(1) {
            let demo_rel = demo[2].inverse() * demo[2 + k];
            let robot_rel = robot.inverse() * p.base_from_ee;
            assert!((demo_rel.translation.vector - robot_rel.translation.vector).norm() < 1e-12);
            assert!(demo_rel.rotation.angle_to(&robot_rel.rotation) < 1e-12);
            assert!((p.time_s - 0.05 * k as f64).abs() < 1e-12);
        }
        assert!(matches!(
            Trajectory::from_demonstration(&demo, &[0.0; 6], &times, 6, None, &robot, 0.0),
            Err(TrajectoryError::FrameOutOfRange {
                frame: 6,
                frames: 6
            })
        ));
        assert!(
            Trajectory::from_demonstration(&demo, &[0.0; 5], &times, 0, None, &robot, 0.0).is_err()
        );
        let msg = t.ee_message("base");
        assert_eq!(msg.points.len(), 3);
        assert!((t.gripper_message("base").points[0].closed - 0.3).abs() < 1e-15);
    }

    #[test]
    fn ego_chunks_are_timed_by_the_step() {
        let a = Action {
            pose: Pose::translation(0.01, 0.0, 0.0),
            gripper: 2.0,
        };
        let t = Trajectory::from_ego_chunk(&[a, a], 0.05, &Pose::identity(), 0.0).unwrap();
        assert!((t.duration_s() - 0.1).abs() < 1e-12);
        assert!((t.points[2].gripper - 1.0).abs() < 1e-15);
        assert!(Trajectory::from_ego_chunk(&[a], 0.0, &Pose::identity(), 0.0).is_err());
    }
}
