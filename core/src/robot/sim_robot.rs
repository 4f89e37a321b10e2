//! The built-in simulated robot: a kinematic end-effector and gripper stepped at the control
//! rate, following admitted trajectories and teleoperation targets.
//!
//! Between trajectory points the pose follows the SE(3) geodesic (`se3::interpolate`), the
//! gripper a straight line; past the last point it holds. Disarmed or e-stopped, it holds
//! whatever it was doing: a halt takes effect at the next control step. It starts disarmed.

use super::messages::{EePoint, GripperPoint};
use super::safety::{SafetyLimits, teleop_step};
use crate::geometry::{Pose, se3};
use nalgebra::{UnitQuaternion, Vector3};

/// What the end-effector is doing.
#[derive(Debug, Clone, PartialEq)]
enum Motion {
    Hold,
    Follow { start_s: f64, points: Vec<EePoint> },
    Teleop { target: Pose },
}

/// A kinematic robot (see the module docs).
#[derive(Debug, Clone)]
pub struct SimRobot {
    base_from_ee: Pose,
    gripper: f64,
    armed: bool,
    estopped: bool,
    motion: Motion,
    gripper_motion: Option<(f64, Vec<GripperPoint>)>,
    limits: SafetyLimits,
    time_s: f64,
}

/// Why the robot refused a request.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimRobotError {
    /// Arming while the e-stop is latched.
    #[error("the e-stop is latched: call /umr/clear_estop first")]
    EStopped,
}

impl SimRobot {
    /// The pose it starts at: 0.45 m in front of the base, 0.35 m up, fingers pointing down.
    #[must_use]
    pub fn home() -> Pose {
        Pose::from_parts(
            Vector3::new(0.45, 0.0, 0.35).into(),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        )
    }

    /// A disarmed robot at `base_from_ee` with the gripper open.
    #[must_use]
    pub fn new(base_from_ee: Pose, limits: SafetyLimits) -> Self {
        Self {
            base_from_ee,
            gripper: 0.0,
            armed: false,
            estopped: false,
            motion: Motion::Hold,
            gripper_motion: None,
            limits,
            time_s: 0.0,
        }
    }

    /// `base_from_ee` now.
    #[must_use]
    pub fn base_from_ee(&self) -> Pose {
        self.base_from_ee
    }

    /// The gripper now, 0 open … 1 closed.
    #[must_use]
    pub fn gripper(&self) -> f64 {
        self.gripper
    }

    /// Whether it accepts motion.
    #[must_use]
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// Whether the e-stop is latched.
    #[must_use]
    pub fn estopped(&self) -> bool {
        self.estopped
    }

    /// Whether it is following a trajectory or a teleop target that it has not reached.
    #[must_use]
    pub fn moving(&self) -> bool {
        match &self.motion {
            Motion::Hold => self.gripper_motion.is_some(),
            Motion::Follow { start_s, points } => {
                self.time_s - start_s < points.last().map_or(0.0, |p| p.time_s)
            }
            Motion::Teleop { target } => {
                se3::translation_distance_m(target, &self.base_from_ee) > 1e-6
                    || se3::rotation_distance_rad(target, &self.base_from_ee) > 1e-6
            }
        }
    }

    /// Arm or disarm. Disarming holds.
    ///
    /// # Errors
    /// Arming while e-stopped.
    pub fn set_armed(&mut self, armed: bool) -> Result<(), SimRobotError> {
        if armed && self.estopped {
            return Err(SimRobotError::EStopped);
        }
        self.armed = armed;
        if !armed {
            self.hold();
        }
        Ok(())
    }

    /// Latch the e-stop: hold at once and disarm.
    pub fn estop(&mut self) {
        self.estopped = true;
        self.armed = false;
        self.hold();
    }

    /// Release the e-stop; the robot stays disarmed.
    pub fn clear_estop(&mut self) {
        self.estopped = false;
        self.armed = false;
    }

    /// Stop where it is.
    pub fn hold(&mut self) {
        self.motion = Motion::Hold;
        self.gripper_motion = None;
    }

    /// Follow an (admitted) trajectory from now; an empty one holds.
    pub fn follow(&mut self, points: Vec<EePoint>) {
        self.motion = if points.is_empty() {
            Motion::Hold
        } else {
            Motion::Follow {
                start_s: self.time_s,
                points,
            }
        };
    }

    /// Follow an (admitted) gripper trajectory from now.
    pub fn follow_gripper(&mut self, points: Vec<GripperPoint>) {
        self.gripper_motion = (!points.is_empty()).then_some((self.time_s, points));
    }

    /// Approach a teleoperation target at the rate limits.
    pub fn teleop(&mut self, target: Pose) {
        self.motion = Motion::Teleop { target };
    }

    /// Advance one control period of `dt_s`.
    pub fn step(&mut self, dt_s: f64) {
        self.time_s += dt_s;
        if !self.armed || self.estopped {
            self.hold();
            return;
        }
        match &self.motion {
            Motion::Hold => {}
            Motion::Follow { start_s, points } => {
                self.base_from_ee = pose_at(points, self.time_s - start_s);
            }
            Motion::Teleop { target } => {
                self.base_from_ee = teleop_step(&self.base_from_ee, target, dt_s, &self.limits);
            }
        }
        if let Some((start_s, points)) = &self.gripper_motion {
            let t = self.time_s - start_s;
            self.gripper = gripper_at(points, t);
            if t >= points.last().map_or(0.0, |p| p.time_s) {
                self.gripper_motion = None;
            }
        }
    }
}

/// The pose `t` s into a trajectory.
fn pose_at(points: &[EePoint], t: f64) -> Pose {
    let Some(first) = points.first() else {
        return Pose::identity();
    };
    if t <= first.time_s {
        return first.pose;
    }
    for pair in points.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if t <= b.time_s {
            let s = (t - a.time_s) / (b.time_s - a.time_s).max(1e-12);
            return se3::interpolate(&a.pose, &b.pose, s.clamp(0.0, 1.0));
        }
    }
    points.last().map_or(first.pose, |p| p.pose)
}

/// The gripper `t` s into its trajectory.
fn gripper_at(points: &[GripperPoint], t: f64) -> f64 {
    let Some(first) = points.first() else {
        return 0.0;
    };
    if t <= first.time_s {
        return first.closed;
    }
    for pair in points.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        if t <= b.time_s {
            let s = (t - a.time_s) / (b.time_s - a.time_s).max(1e-12);
            return a.closed + (b.closed - a.closed) * s.clamp(0.0, 1.0);
        }
    }
    points.last().map_or(first.closed, |p| p.closed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(robot: &SimRobot) -> Vec<EePoint> {
        let start = robot.base_from_ee();
        (0..=10)
            .map(|i| EePoint {
                time_s: 0.1 * f64::from(i),
                pose: Pose::translation(0.0, 0.01 * f64::from(i), 0.0) * start,
            })
            .collect()
    }

    #[test]
    fn follows_holds_and_halts() {
        let mut robot = SimRobot::new(SimRobot::home(), SafetyLimits::default());
        let start = robot.base_from_ee();
        robot.follow(line(&robot));
        robot.step(0.01);
        assert_eq!(robot.base_from_ee(), start, "disarmed robots do not move");
        assert!(!robot.moving());

        robot.set_armed(true).unwrap();
        robot.follow(line(&robot));
        for _ in 0..50 {
            robot.step(0.01);
        }
        let y = robot.base_from_ee().translation.vector.y;
        assert!((y - 0.05).abs() < 1e-9, "{y}");
        robot.estop();
        robot.step(0.01);
        assert!(
            (robot.base_from_ee().translation.vector.y - y).abs() < 1e-15,
            "halted within one step"
        );
        assert_eq!(robot.set_armed(true), Err(SimRobotError::EStopped));
        robot.clear_estop();
        assert!(!robot.armed());
        robot.set_armed(true).unwrap();
        robot.follow(line(&robot));
        for _ in 0..200 {
            robot.step(0.01);
        }
        assert!((robot.base_from_ee().translation.vector.y - y - 0.1).abs() < 1e-9);
        assert!(!robot.moving());
    }

    #[test]
    fn gripper_and_teleop() {
        let mut robot = SimRobot::new(SimRobot::home(), SafetyLimits::default());
        robot.set_armed(true).unwrap();
        robot.follow_gripper(vec![
            GripperPoint {
                time_s: 0.0,
                closed: 0.0,
            },
            GripperPoint {
                time_s: 0.5,
                closed: 1.0,
            },
        ]);
        for _ in 0..25 {
            robot.step(0.01);
        }
        assert!((robot.gripper() - 0.5).abs() < 1e-9);
        let target = Pose::translation(0.1, 0.0, 0.0) * robot.base_from_ee();
        robot.teleop(target);
        robot.step(0.1);
        assert!(
            (robot.base_from_ee().translation.vector.x - 0.475).abs() < 1e-9,
            "0.25 m/s"
        );
        assert!(robot.moving());
    }
}
