//! The safety gate: what decides whether a message on a command topic may reach the robot.
//!
//! It reads the message field by field (a bad field is refused by name), then refuses every
//! motion while the robot is disarmed, e-stopped or its pose is unknown, and checks trajectories
//! against the limits ([`super::safety`]) from the robot's last reported pose. An empty
//! `/umr/ee_trajectory` means "stop and hold" and is always admitted. Nothing refused is passed
//! on. Heartbeats and connections are the server's part (they need clocks).

use serde_json::Value;

use super::json_fields::{Field, FieldError};
use super::messages::{EeTrajectoryMsg, GripperTrajectoryMsg, PoseStamped};
use super::safety::{SafetyLimits, Violation, check_times, check_trajectory};
use super::topics;
use super::trajectory::{Trajectory, TrajectoryPoint};
use crate::geometry::Pose;

/// A command the gate let through.
#[derive(Debug, Clone, PartialEq)]
pub enum Admitted {
    /// An empty trajectory: stop and hold.
    Stop,
    /// An end-effector trajectory.
    EeTrajectory(EeTrajectoryMsg),
    /// A gripper trajectory.
    GripperTrajectory(GripperTrajectoryMsg),
    /// A teleoperation target, already clamped to the workspace.
    Teleop(PoseStamped),
}

/// Why the gate refused a command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// A field that could not be read.
    #[error("{0}")]
    Field(#[from] FieldError),
    /// A trajectory over a limit.
    #[error("{0}")]
    Violation(#[from] Violation),
    /// Not armed.
    #[error("the robot is disarmed: call /umr/arm with true first")]
    Disarmed,
    /// E-stop latched.
    #[error("the e-stop is latched: nothing moves until /umr/clear_estop and /umr/arm")]
    EStopped,
    /// No `/umr/ee_state` seen yet.
    #[error("the robot's pose is not known yet (no /umr/ee_state received)")]
    NoRobotState,
    /// A frame other than the robot's.
    #[error("header.frame_id {given:?} is not the robot's frame {robot:?}")]
    WrongFrame {
        /// The command's frame.
        given: String,
        /// The robot's.
        robot: String,
    },
    /// Not a command topic.
    #[error("{0} is not a command topic")]
    NotACommand(String),
}

/// The gate's view of the robot.
#[derive(Debug, Clone)]
pub struct Gate {
    limits: SafetyLimits,
    armed: bool,
    estopped: bool,
    robot_pose: Option<(Pose, String)>,
}

impl Gate {
    /// A gate with `limits`, disarmed, robot pose unknown.
    #[must_use]
    pub fn new(limits: SafetyLimits) -> Self {
        Self {
            limits,
            armed: false,
            estopped: false,
            robot_pose: None,
        }
    }

    /// The limits.
    #[must_use]
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    /// Record the robot's pose (from `/umr/ee_state`) and frame.
    pub fn set_robot_pose(&mut self, base_from_ee: Pose, frame_id: &str) {
        self.robot_pose = Some((base_from_ee, frame_id.to_owned()));
    }

    /// The robot's last reported pose.
    #[must_use]
    pub fn robot_pose(&self) -> Option<&Pose> {
        self.robot_pose.as_ref().map(|(p, _)| p)
    }

    /// Arm or disarm.
    ///
    /// # Errors
    /// [`Refusal::EStopped`] when arming while e-stopped.
    pub fn set_armed(&mut self, armed: bool) -> Result<(), Refusal> {
        if armed && self.estopped {
            return Err(Refusal::EStopped);
        }
        self.armed = armed;
        Ok(())
    }

    /// Latch the e-stop (also disarms).
    pub fn estop(&mut self) {
        self.estopped = true;
        self.armed = false;
    }

    /// Release the e-stop; stays disarmed.
    pub fn clear_estop(&mut self) {
        self.estopped = false;
        self.armed = false;
    }

    /// Whether armed.
    #[must_use]
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// Whether e-stopped.
    #[must_use]
    pub fn estopped(&self) -> bool {
        self.estopped
    }

    /// Decide on a message `msg` published on command topic `topic`.
    ///
    /// # Errors
    /// The refusal, naming the field, point or limit.
    pub fn admit(&self, topic: &str, msg: &Value) -> Result<Admitted, Refusal> {
        let field = Field::root("msg", msg);
        match topic {
            topics::EE_TRAJECTORY => {
                let traj = EeTrajectoryMsg::read(&field)?;
                if traj.points.is_empty() {
                    return Ok(Admitted::Stop);
                }
                let robot = self.ready(&traj.header.frame_id)?;
                let trajectory = Trajectory {
                    points: traj
                        .points
                        .iter()
                        .map(|p| TrajectoryPoint {
                            time_s: p.time_s,
                            base_from_ee: p.pose,
                            gripper: 0.0,
                        })
                        .collect(),
                };
                check_trajectory(&trajectory, &robot, &self.limits)?;
                Ok(Admitted::EeTrajectory(traj))
            }
            topics::GRIPPER_TRAJECTORY => {
                let traj = GripperTrajectoryMsg::read(&field)?;
                if traj.points.is_empty() {
                    return Ok(Admitted::GripperTrajectory(traj));
                }
                self.ready(&traj.header.frame_id)?;
                check_times(traj.points.iter().map(|p| p.time_s))?;
                Ok(Admitted::GripperTrajectory(traj))
            }
            topics::TELEOP_TARGET => {
                let mut target = PoseStamped::read(&field)?;
                self.ready(&target.header.frame_id)?;
                let t = &mut target.pose.translation.vector;
                for axis in 0..3 {
                    t[axis] = t[axis].clamp(
                        self.limits.workspace_min_m[axis],
                        self.limits.workspace_max_m[axis],
                    );
                }
                Ok(Admitted::Teleop(target))
            }
            other => Err(Refusal::NotACommand(other.to_owned())),
        }
    }

    /// The robot's pose when motion is allowed in `frame_id`.
    fn ready(&self, frame_id: &str) -> Result<Pose, Refusal> {
        if self.estopped {
            return Err(Refusal::EStopped);
        }
        if !self.armed {
            return Err(Refusal::Disarmed);
        }
        let Some((pose, robot_frame)) = &self.robot_pose else {
            return Err(Refusal::NoRobotState);
        };
        if !frame_id.is_empty() && !robot_frame.is_empty() && frame_id != robot_frame {
            return Err(Refusal::WrongFrame {
                given: frame_id.to_owned(),
                robot: robot_frame.clone(),
            });
        }
        Ok(*pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::messages::{EePoint, Header, Stamp};

    fn msg(points: &[(f64, f64)], frame: &str) -> Value {
        EeTrajectoryMsg {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: frame.into(),
            },
            points: points
                .iter()
                .map(|&(t, x)| EePoint {
                    time_s: t,
                    pose: Pose::translation(x, 0.0, 0.3),
                })
                .collect(),
        }
        .to_json()
    }

    #[test]
    fn motion_needs_arming_a_pose_and_the_right_frame() {
        let mut gate = Gate::new(SafetyLimits::default());
        let good = msg(&[(0.0, 0.4), (1.0, 0.45)], "base");
        assert_eq!(
            gate.admit(topics::EE_TRAJECTORY, &good),
            Err(Refusal::Disarmed)
        );
        gate.set_armed(true).unwrap();
        assert_eq!(
            gate.admit(topics::EE_TRAJECTORY, &good),
            Err(Refusal::NoRobotState)
        );
        gate.set_robot_pose(Pose::translation(0.4, 0.0, 0.3), "base");
        assert!(matches!(
            gate.admit(topics::EE_TRAJECTORY, &good),
            Ok(Admitted::EeTrajectory(_))
        ));
        assert!(matches!(
            gate.admit(
                topics::EE_TRAJECTORY,
                &msg(&[(0.0, 0.4), (1.0, 0.45)], "world")
            ),
            Err(Refusal::WrongFrame { .. })
        ));
        assert!(matches!(
            gate.admit(
                topics::EE_TRAJECTORY,
                &msg(&[(0.0, 0.4), (0.1, 0.45)], "base")
            ),
            Err(Refusal::Violation(Violation::OverLimit { index: 1, .. }))
        ));
        gate.estop();
        assert_eq!(
            gate.admit(topics::EE_TRAJECTORY, &good),
            Err(Refusal::EStopped)
        );
        assert_eq!(
            gate.admit(topics::EE_TRAJECTORY, &msg(&[], "")),
            Ok(Admitted::Stop),
            "stopping is always allowed"
        );
        assert_eq!(gate.set_armed(true), Err(Refusal::EStopped));
        gate.clear_estop();
        assert!(!gate.armed());
    }

    #[test]
    fn teleop_targets_are_clamped_and_bad_fields_named() {
        let mut gate = Gate::new(SafetyLimits::default());
        gate.set_armed(true).unwrap();
        gate.set_robot_pose(Pose::translation(0.4, 0.0, 0.3), "");
        let target = PoseStamped {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: String::new(),
            },
            pose: Pose::translation(3.0, 0.0, -1.0),
        };
        let Ok(Admitted::Teleop(t)) = gate.admit(topics::TELEOP_TARGET, &target.to_json()) else {
            panic!()
        };
        assert_eq!(
            t.pose.translation.vector,
            nalgebra::Vector3::new(0.8, 0.0, 0.0)
        );
        let bad = serde_json::json!({"pose": {"position": {"x": "0.4", "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}});
        let Err(Refusal::Field(e)) = gate.admit(topics::TELEOP_TARGET, &bad) else {
            panic!()
        };
        assert_eq!(e.path, "msg.pose.position.x");
        assert!(matches!(
            gate.admit("/chatter", &bad),
            Err(Refusal::NotACommand(_))
        ));
    }
}
