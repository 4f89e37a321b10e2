//! The safety gate's checks, pure functions of a command, the robot's pose and the limits.
//!
//! A trajectory `p_0 … p_n` (times `t_0 = 0 < t_1 < …`) is accepted whole or refused whole.
//! With `dt_i = t_i − t_{i−1}`, segment `i` has the velocity and angular rate
//!
//! ```text
//!   v_i = (x_i − x_{i−1}) / dt_i,        ω_i = angle(R_{i−1}ᵀ R_i) / dt_i
//! ```
//!
//! and between segments `i` and `i+1` the acceleration `|v_{i+1} − v_i| / ((dt_i + dt_{i+1}) / 2)`
//! (likewise the angular acceleration on the rates). It is refused, naming the point and the
//! limit, when any of these exceeds its limit, when a point leaves the workspace box, or when
//! `p_0` is farther than the start tolerance from the robot's pose (`MoveIt`'s rule: a trajectory
//! starts where the robot is). Teleoperation targets are not refused but clamped to the box and
//! approached at the speed limits, one control period at a time (as libfranka's rate limiter
//! treats commands).
//!
//! Limits are configurable up to the Franka Panda's Cartesian limits ([`SafetyLimits::CEILING`]);
//! the defaults are conservative.

use super::trajectory::Trajectory;
use crate::error::ConfigError;
use crate::geometry::Pose;
use crate::geometry::se3;

/// The limits every command is checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// Largest end-effector speed, m/s.
    pub max_speed_m_s: f64,
    /// Largest end-effector acceleration, m/s².
    pub max_accel_m_s2: f64,
    /// Largest angular rate, rad/s.
    pub max_angular_rate_rad_s: f64,
    /// Largest angular acceleration, rad/s².
    pub max_angular_accel_rad_s2: f64,
    /// Lower corner of the workspace box in the base frame, m.
    pub workspace_min_m: [f64; 3],
    /// Upper corner of the workspace box, m.
    pub workspace_max_m: [f64; 3],
    /// How far a trajectory's first point may be from the robot's pose, m.
    pub start_tolerance_m: f64,
    /// How far its orientation may be, rad.
    pub start_tolerance_rad: f64,
}

impl Default for SafetyLimits {
    fn default() -> Self {
        Self {
            max_speed_m_s: 0.25,
            max_accel_m_s2: 2.5,
            max_angular_rate_rad_s: 0.5,
            max_angular_accel_rad_s2: 5.0,
            workspace_min_m: [-0.8, -0.8, 0.0],
            workspace_max_m: [0.8, 0.8, 1.2],
            start_tolerance_m: 0.01,
            start_tolerance_rad: 0.05,
        }
    }
}

impl SafetyLimits {
    /// The Franka Panda's Cartesian limits (libfranka `rate_limiting.h`): no setting may exceed
    /// them.
    pub const CEILING: Self = Self {
        max_speed_m_s: 1.7,
        max_accel_m_s2: 13.0,
        max_angular_rate_rad_s: 2.5,
        max_angular_accel_rad_s2: 25.0,
        workspace_min_m: [-1.0, -1.0, -0.5],
        workspace_max_m: [1.0, 1.0, 1.5],
        start_tolerance_m: 0.05,
        start_tolerance_rad: 0.2,
    };

    /// The limits a motion must keep at its own timing so that, executed `time_scale` times
    /// slower, it keeps `self`: speeds and rates times `time_scale`, accelerations times its
    /// square (the workspace and start tolerances unchanged).
    #[must_use]
    pub fn at_own_timing(&self, time_scale: f64) -> Self {
        let s = time_scale;
        Self {
            max_speed_m_s: self.max_speed_m_s * s,
            max_accel_m_s2: self.max_accel_m_s2 * s * s,
            max_angular_rate_rad_s: self.max_angular_rate_rad_s * s,
            max_angular_accel_rad_s2: self.max_angular_accel_rad_s2 * s * s,
            ..*self
        }
    }

    /// Check every limit is positive, finite and within [`SafetyLimits::CEILING`].
    ///
    /// ```
    /// use umr_core::robot::safety::SafetyLimits;
    /// assert!(SafetyLimits::default().validate().is_ok());
    /// let fast = SafetyLimits { max_speed_m_s: 3.0, ..SafetyLimits::default() };
    /// assert_eq!(fast.validate().unwrap_err().field, "max_speed_m_s");
    /// ```
    ///
    /// # Errors
    /// The first limit out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let c = Self::CEILING;
        let scalar = [
            (
                "max_speed_m_s",
                self.max_speed_m_s,
                c.max_speed_m_s,
                "in (0, 1.7] m/s (Franka Panda)",
            ),
            (
                "max_accel_m_s2",
                self.max_accel_m_s2,
                c.max_accel_m_s2,
                "in (0, 13] m/s² (Franka Panda)",
            ),
            (
                "max_angular_rate_rad_s",
                self.max_angular_rate_rad_s,
                c.max_angular_rate_rad_s,
                "in (0, 2.5] rad/s (Franka Panda)",
            ),
            (
                "max_angular_accel_rad_s2",
                self.max_angular_accel_rad_s2,
                c.max_angular_accel_rad_s2,
                "in (0, 25] rad/s² (Franka Panda)",
            ),
            (
                "start_tolerance_m",
                self.start_tolerance_m,
                c.start_tolerance_m,
                "in (0, 0.05] m",
            ),
            (
                "start_tolerance_rad",
                self.start_tolerance_rad,
                c.start_tolerance_rad,
                "in (0, 0.2] rad",
            ),
        ];
        for (field, value, ceiling, expected) in scalar {
            if !(value.is_finite() && value > 0.0 && value <= ceiling) {
                return Err(ConfigError {
                    field,
                    expected,
                    value: value.to_string(),
                });
            }
        }
        for axis in 0..3 {
            let (lo, hi) = (self.workspace_min_m[axis], self.workspace_max_m[axis]);
            let ok = lo.is_finite()
                && hi.is_finite()
                && lo < hi
                && lo >= c.workspace_min_m[axis]
                && hi <= c.workspace_max_m[axis];
            if !ok {
                return Err(ConfigError {
                    field: "workspace_m",
                    expected: "a box with min < max inside [-1, -1, -0.5] .. [1, 1, 1.5] m",
                    value: format!("{:?} .. {:?}", self.workspace_min_m, self.workspace_max_m),
                });
            }
        }
        Ok(())
    }

    /// Whether `p` (base frame) lies in the workspace box; `Err(axis)` names the first axis out.
    fn axis_outside(&self, p: &nalgebra::Vector3<f64>) -> Option<usize> {
        (0..3).find(|&a| !(self.workspace_min_m[a]..=self.workspace_max_m[a]).contains(&p[a]))
    }
}

/// Why a command was refused; the message names the point and the limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Violation {
    /// A trajectory with no points to check.
    #[error("the trajectory has no points")]
    Empty,
    /// The first point is not at time 0.
    #[error("point 0 is at {time_s} s; the first point must be the current pose at time 0")]
    FirstTimeNotZero {
        /// Its time.
        time_s: f64,
    },
    /// Times that do not increase.
    #[error("point {index} is at {time_s} s, not after point {} ({previous_s} s)", index - 1)]
    TimeNotIncreasing {
        /// The point.
        index: usize,
        /// Its time.
        time_s: f64,
        /// The previous point's time.
        previous_s: f64,
    },
    /// The first point is too far from the robot.
    #[error(
        "point 0 is {distance_m:.4} m and {angle_rad:.4} rad from the robot's pose; the start tolerance is {limit_m} m and {limit_rad} rad"
    )]
    StartTooFar {
        /// Translation distance.
        distance_m: f64,
        /// Rotation distance.
        angle_rad: f64,
        /// The translation limit.
        limit_m: f64,
        /// The rotation limit.
        limit_rad: f64,
    },
    /// A point outside the workspace box.
    #[error(
        "point {index} (t = {time_s:.3} s) has {axis} = {value_m:.4} m, outside the workspace {min_m} ..= {max_m} m"
    )]
    OutsideWorkspace {
        /// The point.
        index: usize,
        /// Its time.
        time_s: f64,
        /// `x`, `y` or `z`.
        axis: char,
        /// Its coordinate.
        value_m: f64,
        /// The box's lower bound on the axis.
        min_m: f64,
        /// Its upper bound.
        max_m: f64,
    },
    /// A segment, or a change between segments, over a limit.
    #[error(
        "point {index} (t = {time_s:.3} s): {quantity} {value:.4} {unit} exceeds the limit {limit} {unit}"
    )]
    OverLimit {
        /// The point ending the segment.
        index: usize,
        /// Its time.
        time_s: f64,
        /// `speed`, `acceleration`, `angular rate` or `angular acceleration`.
        quantity: &'static str,
        /// The value.
        value: f64,
        /// The limit.
        limit: f64,
        /// Its unit.
        unit: &'static str,
    },
    /// A value that is not finite (the message readers refuse these first; this guards
    /// trajectories built in memory).
    #[error("point {index} has a value that is not finite")]
    NotFinite {
        /// The point.
        index: usize,
    },
}

/// Check a whole trajectory against the limits, given the robot's current pose.
///
/// ```
/// use nalgebra::Isometry3;
/// use umr_core::robot::{safety::{check_trajectory, SafetyLimits}, trajectory::{Trajectory, TrajectoryPoint}};
/// let at = |t: f64, x: f64| TrajectoryPoint { time_s: t, base_from_ee: Isometry3::translation(x, 0.0, 0.3), gripper: 0.0 };
/// let robot = Isometry3::translation(0.4, 0.0, 0.3);
/// let slow = Trajectory { points: vec![at(0.0, 0.4), at(1.0, 0.5)] };
/// assert!(check_trajectory(&slow, &robot, &SafetyLimits::default()).is_ok());
/// let fast = Trajectory { points: vec![at(0.0, 0.4), at(0.1, 0.5)] };
/// let e = check_trajectory(&fast, &robot, &SafetyLimits::default()).unwrap_err();
/// assert_eq!(e.to_string(), "point 1 (t = 0.100 s): speed 1.0000 m/s exceeds the limit 0.25 m/s");
/// ```
///
/// # Errors
/// The first violation found, in point order.
pub fn check_trajectory(
    trajectory: &Trajectory,
    base_from_ee_now: &Pose,
    limits: &SafetyLimits,
) -> Result<(), Violation> {
    let points = &trajectory.points;
    let Some(first) = points.first() else {
        return Err(Violation::Empty);
    };
    for (index, p) in points.iter().enumerate() {
        let finite = p.time_s.is_finite()
            && p.base_from_ee
                .translation
                .vector
                .iter()
                .all(|v| v.is_finite())
            && p.base_from_ee.rotation.coords.iter().all(|v| v.is_finite())
            && p.gripper.is_finite();
        if !finite {
            return Err(Violation::NotFinite { index });
        }
    }
    check_times(points.iter().map(|p| p.time_s))?;
    let distance_m = se3::translation_distance_m(&first.base_from_ee, base_from_ee_now);
    let angle_rad = se3::rotation_distance_rad(&first.base_from_ee, base_from_ee_now);
    if distance_m > limits.start_tolerance_m || angle_rad > limits.start_tolerance_rad {
        return Err(Violation::StartTooFar {
            distance_m,
            angle_rad,
            limit_m: limits.start_tolerance_m,
            limit_rad: limits.start_tolerance_rad,
        });
    }
    let mut previous: Option<(nalgebra::Vector3<f64>, f64, f64)> = None;
    for index in 0..points.len() {
        let p = &points[index];
        let position = p.base_from_ee.translation.vector;
        if let Some(axis) = limits.axis_outside(&position) {
            return Err(Violation::OutsideWorkspace {
                index,
                time_s: p.time_s,
                axis: ['x', 'y', 'z'][axis],
                value_m: position[axis],
                min_m: limits.workspace_min_m[axis],
                max_m: limits.workspace_max_m[axis],
            });
        }
        if index == 0 {
            continue;
        }
        let before = &points[index - 1];
        // Positive: `check_times` passed.
        let dt = p.time_s - before.time_s;
        let velocity = (position - before.base_from_ee.translation.vector) / dt;
        let rate = se3::rotation_distance_rad(&before.base_from_ee, &p.base_from_ee) / dt;
        let over = |quantity, value: f64, limit: f64, unit| {
            (value > limit).then_some(Violation::OverLimit {
                index,
                time_s: p.time_s,
                quantity,
                value,
                limit,
                unit,
            })
        };
        if let Some(v) = over("speed", velocity.norm(), limits.max_speed_m_s, "m/s") {
            return Err(v);
        }
        if let Some(v) = over("angular rate", rate, limits.max_angular_rate_rad_s, "rad/s") {
            return Err(v);
        }
        if let Some((v_before, rate_before, dt_before)) = previous {
            let mean_dt = 0.5 * (dt + dt_before);
            let accel = (velocity - v_before).norm() / mean_dt;
            let angular_accel = (rate - rate_before).abs() / mean_dt;
            if let Some(v) = over("acceleration", accel, limits.max_accel_m_s2, "m/s²") {
                return Err(v);
            }
            if let Some(v) = over(
                "angular acceleration",
                angular_accel,
                limits.max_angular_accel_rad_s2,
                "rad/s²",
            ) {
                return Err(v);
            }
        }
        previous = Some((velocity, rate, dt));
    }
    Ok(())
}

/// Check a trajectory's times (the end-effector's or the gripper's): the first at 0, each after
/// the one before.
///
/// # Errors
/// [`Violation::FirstTimeNotZero`] or [`Violation::TimeNotIncreasing`], naming the point.
pub fn check_times(times_s: impl IntoIterator<Item = f64>) -> Result<(), Violation> {
    let mut previous: Option<f64> = None;
    for (index, time_s) in times_s.into_iter().enumerate() {
        match previous {
            None if time_s.abs() > 1e-9 => return Err(Violation::FirstTimeNotZero { time_s }),
            Some(previous_s) if time_s <= previous_s => {
                return Err(Violation::TimeNotIncreasing {
                    index,
                    time_s,
                    previous_s,
                });
            }
            _ => {}
        }
        previous = Some(time_s);
    }
    Ok(())
}

/// One control period of teleoperation: the pose `dt_s` after `current` when approaching
/// `target` (clamped to the workspace box) at no more than the speed and angular-rate limits.
///
/// ```
/// use nalgebra::Isometry3;
/// use umr_core::robot::safety::{teleop_step, SafetyLimits};
/// let limits = SafetyLimits::default();
/// let next = teleop_step(&Isometry3::translation(0.4, 0.0, 0.3), &Isometry3::translation(0.6, 0.0, 0.3), 0.01, &limits);
/// assert!((next.translation.vector.x - 0.4025).abs() < 1e-12); // 0.25 m/s for 10 ms
/// ```
#[must_use]
pub fn teleop_step(current: &Pose, target: &Pose, dt_s: f64, limits: &SafetyLimits) -> Pose {
    let mut goal = target.translation.vector;
    for axis in 0..3 {
        goal[axis] = goal[axis].clamp(limits.workspace_min_m[axis], limits.workspace_max_m[axis]);
    }
    let here = current.translation.vector;
    let step = goal - here;
    let max_step = limits.max_speed_m_s * dt_s.max(0.0);
    let moved = if step.norm() > max_step {
        here + step * (max_step / step.norm())
    } else {
        goal
    };
    let angle = current.rotation.angle_to(&target.rotation);
    let max_angle = limits.max_angular_rate_rad_s * dt_s.max(0.0);
    let rotation = if angle > max_angle {
        current
            .rotation
            .try_slerp(&target.rotation, max_angle / angle, 1e-9)
            .unwrap_or(current.rotation)
    } else {
        target.rotation
    };
    Pose::from_parts(moved.into(), rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::trajectory::TrajectoryPoint;
    use nalgebra::{UnitQuaternion, Vector3};

    fn point(t: f64, x: f64, yaw: f64) -> TrajectoryPoint {
        TrajectoryPoint {
            time_s: t,
            base_from_ee: Pose::from_parts(
                Vector3::new(x, 0.0, 0.3).into(),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            ),
            gripper: 0.0,
        }
    }

    fn robot() -> Pose {
        point(0.0, 0.4, 0.0).base_from_ee
    }

    #[test]
    fn a_motion_kept_within_the_limits_at_its_own_timing_keeps_them_when_stretched() {
        let limits = SafetyLimits::default();
        // 0.4 m/s and 0.8 rad/s at its own timing: over the default limits.
        let fast = Trajectory {
            points: (0..6)
                .map(|k| {
                    let t = f64::from(k) * 0.05;
                    point(t, 0.4 + 0.4 * t, 0.8 * t)
                })
                .collect(),
        };
        assert!(check_trajectory(&fast, &robot(), &limits).is_err());
        assert!(check_trajectory(&fast, &robot(), &limits.at_own_timing(2.0)).is_ok());
        let mut slowed = fast.clone();
        for p in &mut slowed.points {
            p.time_s *= 2.0;
        }
        assert!(check_trajectory(&slowed, &robot(), &limits).is_ok());
        assert!(check_trajectory(&fast, &robot(), &limits.at_own_timing(1.5)).is_err());
    }

    #[test]
    fn each_limit_refuses_and_names_the_point() {
        let l = SafetyLimits::default();
        let ok = Trajectory {
            points: (0..11)
                .map(|i| point(0.1 * f64::from(i), 0.4 + 0.01 * f64::from(i), 0.0))
                .collect(),
        };
        assert!(check_trajectory(&ok, &robot(), &l).is_ok());

        let far = Trajectory {
            points: vec![point(0.0, 0.42, 0.0), point(1.0, 0.43, 0.0)],
        };
        assert!(matches!(
            check_trajectory(&far, &robot(), &l),
            Err(Violation::StartTooFar { .. })
        ));

        let twist = Trajectory {
            points: vec![point(0.0, 0.4, 0.0), point(0.5, 0.4, 0.5)],
        };
        let e = check_trajectory(&twist, &robot(), &l).unwrap_err();
        assert!(
            matches!(
                e,
                Violation::OverLimit {
                    index: 1,
                    quantity: "angular rate",
                    ..
                }
            ),
            "{e}"
        );

        // 0.2 m/s then 0 m/s within 0.05 s: 4 m/s² > 2.5.
        let jerk = Trajectory {
            points: vec![
                point(0.0, 0.4, 0.0),
                point(0.05, 0.41, 0.0),
                point(0.1, 0.41, 0.0),
            ],
        };
        let e = check_trajectory(&jerk, &robot(), &l).unwrap_err();
        assert!(
            matches!(
                e,
                Violation::OverLimit {
                    index: 2,
                    quantity: "acceleration",
                    ..
                }
            ),
            "{e}"
        );

        let out = Trajectory {
            points: vec![
                point(0.0, 0.4, 0.0),
                point(2.0, 0.5, 0.0),
                point(4.0, 0.81, 0.0),
            ],
        };
        let e = check_trajectory(&out, &robot(), &l).unwrap_err();
        assert!(
            matches!(
                e,
                Violation::OutsideWorkspace {
                    index: 2,
                    axis: 'x',
                    ..
                }
            ),
            "{e}"
        );

        let back = Trajectory {
            points: vec![
                point(0.0, 0.4, 0.0),
                point(0.5, 0.4, 0.0),
                point(0.5, 0.4, 0.0),
            ],
        };
        assert!(matches!(
            check_trajectory(&back, &robot(), &l),
            Err(Violation::TimeNotIncreasing { index: 2, .. })
        ));

        let late = Trajectory {
            points: vec![point(0.1, 0.4, 0.0)],
        };
        assert!(matches!(
            check_trajectory(&late, &robot(), &l),
            Err(Violation::FirstTimeNotZero { .. })
        ));
        assert_eq!(
            check_trajectory(&Trajectory::default(), &robot(), &l),
            Err(Violation::Empty)
        );

        let mut nan = ok.clone();
        nan.points[3].gripper = f64::NAN;
        assert_eq!(
            check_trajectory(&nan, &robot(), &l),
            Err(Violation::NotFinite { index: 3 })
        );
    }

    #[test]
    fn teleop_is_rate_limited_and_clamped() {
        let l = SafetyLimits::default();
        let target = Pose::from_parts(
            Vector3::new(5.0, 0.0, 0.3).into(),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0),
        );
        let mut pose = robot();
        for _ in 0..1000 {
            let next = teleop_step(&pose, &target, 0.01, &l);
            assert!(se3::translation_distance_m(&next, &pose) <= l.max_speed_m_s * 0.01 + 1e-12);
            assert!(
                se3::rotation_distance_rad(&next, &pose) <= l.max_angular_rate_rad_s * 0.01 + 1e-9
            );
            pose = next;
        }
        assert!(
            (pose.translation.vector.x - 0.8).abs() < 1e-12,
            "clamped to the box"
        );
        assert!(pose.rotation.angle_to(&target.rotation) < 1e-9);
    }

    #[test]
    fn limits_cannot_exceed_the_franka_ceiling() {
        assert!(SafetyLimits::CEILING.validate().is_ok());
        let l = SafetyLimits {
            max_angular_rate_rad_s: f64::NAN,
            ..SafetyLimits::default()
        };
        assert_eq!(l.validate().unwrap_err().field, "max_angular_rate_rad_s");
        let l = SafetyLimits {
            workspace_min_m: [0.0, 0.0, 2.0],
            ..SafetyLimits::default()
        };
        assert_eq!(l.validate().unwrap_err().field, "workspace_m");
    }
}
