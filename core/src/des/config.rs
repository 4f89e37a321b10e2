//! Settings of the Data-Efficient Strategy, with the reason for every default. Distances are
//! metres, angles radians; none is fitted to a particular dataset.

use serde::Serialize;

use crate::error::ConfigError;
use crate::robot::safety::SafetyLimits;

/// Settings of scene analysis, stage finding, sampling and the checks of an edited episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesConfig {
    /// Radius of the disc the planar translation of an object is drawn from (0.10 m).
    pub translate_m: f64,
    /// Yaw about the vertical axis through an object is drawn from `[−yaw_rad, yaw_rad]`.
    pub yaw_rad: f64,
    /// Perturbations tried per output before it is given up.
    pub max_attempts: usize,
    /// A point is foreground where the `foreground` layer exceeds this (the teacher's q).
    pub foreground_threshold: f32,
    /// Euclidean clustering joins points closer than this many sampling spacings.
    pub cluster_spacings: f32,
    /// Lower bound of the clustering distance (1.5 cm): the median spacing is the dense
    /// table's, and an object's faces seen at a grazing angle are sampled more sparsely.
    /// Objects closer together than this are one instance.
    pub min_cluster_m: f32,
    /// Clusters with fewer points are noise, not objects (8: a 5 cm cube keeps about 20
    /// points in a 2048-point cloud of a table scene).
    pub min_object_points: usize,
    /// A point within this many spacings (at least [`Self::min_match_m`]) of an object's
    /// tracked points belongs to that object in a frame.
    pub match_spacings: f32,
    /// Lower bound of the matching distance (1 cm: a held object slips by millimetres).
    pub min_match_m: f32,
    /// A point within this distance of the gripper's own points (in the end-effector frame)
    /// moves with the end-effector (2.5 cm: a parallel gripper's finger travels about 2 cm).
    pub gripper_match_m: f32,
    /// Points at least this high above the table can be objects (1 cm, above depth noise).
    pub min_height_m: f64,
    /// A static object rests on the table (its lowest point at most this far above
    /// [`Self::min_height_m`]) or on another object (within this of its points): 2 cm.
    pub support_gap_m: f64,
    /// An interaction (skill) segment is where the end-effector is within this distance of
    /// the object it grasps, or of its own pose at the release (5 cm).
    pub skill_radius_m: f64,
    /// A carry grasps the object nearest the grip site at the closing, if within this (10 cm).
    pub grasp_reach_m: f64,
    /// An object is attached to the end-effector (part of the gripper or arm) when its points
    /// follow the end-effector in at least this fraction of the frames where the end-effector
    /// has moved away from the reference pose and the object is seen.
    pub attached_fraction: f64,
    /// End-effector motion that makes a frame count for the attachment test (3 cm).
    pub attached_motion_m: f64,
    /// Clearance kept above the table and above obstacles in regenerated free space (1 cm).
    pub clearance_m: f64,
    /// Step limits of the edited end-effector: at most `step_scale` times the source's largest
    /// per-frame step plus `step_margin_m` / `step_margin_rad`.
    pub step_scale: f64,
    /// See [`Self::step_scale`] (1 mm).
    pub step_margin_m: f64,
    /// See [`Self::step_scale`] (0.02 rad).
    pub step_margin_rad: f64,
    /// Minimum gap between the footprints of two objects at their edited poses (5 mm).
    pub object_gap_m: f64,
    /// Largest depth (m) one edited object may reach into another's box in any frame beyond
    /// what it did in the source (2 mm: about half a sampling spacing of a table-top RGB-D
    /// cloud; a place's intended contact stays within it).
    pub penetration_m: f64,
    /// Whether sampling perturbs the obstacles (objects the demonstration never touches) too:
    /// on by default, so that the outputs vary the whole layout; off keeps them where they are.
    pub perturb_obstacles: bool,
    /// The robot's motion limits the edited end-effector motion must keep at the source's
    /// timing (speed, angular rate and their accelerations; not the workspace, which is in the
    /// robot's frame): a draw that breaks one is rejected as `robot_limits` and DES draws
    /// again. `None` (the default): no such check. `umr augment --validate` sets the robot
    /// link's limits, stretched by its time scale, so that it does not draw variants the
    /// gate would refuse.
    #[serde(skip)]
    pub motion_limits: Option<SafetyLimits>,
}

impl DesConfig {
    /// Check every setting against the range it is defined on; the first one outside it.
    ///
    /// ```
    /// use umr_core::des::DesConfig;
    /// assert!(DesConfig::default().validate().is_ok());
    /// let bad = DesConfig { yaw_rad: -1.0, ..DesConfig::default() };
    /// assert_eq!(bad.validate().unwrap_err().to_string(), "yaw_rad must be a finite angle >= 0, not -1");
    /// ```
    pub fn validate(&self) -> Result<(), ConfigError> {
        let distance = |v: f64| v.is_finite() && v >= 0.0;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        ConfigError::check(
            "translate_m",
            self.translate_m,
            distance(self.translate_m),
            "a finite distance >= 0",
        )?;
        ConfigError::check(
            "yaw_rad",
            self.yaw_rad,
            distance(self.yaw_rad),
            "a finite angle >= 0",
        )?;
        ConfigError::check(
            "max_attempts",
            self.max_attempts,
            self.max_attempts >= 1,
            "at least 1",
        )?;
        ConfigError::check(
            "foreground_threshold",
            self.foreground_threshold,
            (0.0..=1.0).contains(&self.foreground_threshold),
            "within [0, 1]",
        )?;
        let distances_f32 = [
            ("cluster_spacings", self.cluster_spacings),
            ("min_cluster_m", self.min_cluster_m),
            ("match_spacings", self.match_spacings),
            ("min_match_m", self.min_match_m),
            ("gripper_match_m", self.gripper_match_m),
        ];
        for (field, value) in distances_f32 {
            ConfigError::check(field, value, positive(f64::from(value)), "a number > 0")?;
        }
        let distances = [
            ("min_height_m", self.min_height_m),
            ("support_gap_m", self.support_gap_m),
            ("clearance_m", self.clearance_m),
            ("step_margin_m", self.step_margin_m),
            ("step_margin_rad", self.step_margin_rad),
            ("object_gap_m", self.object_gap_m),
            ("penetration_m", self.penetration_m),
        ];
        for (field, value) in distances {
            ConfigError::check(field, value, distance(value), "a finite distance >= 0")?;
        }
        let scales = [
            ("skill_radius_m", self.skill_radius_m),
            ("grasp_reach_m", self.grasp_reach_m),
            ("attached_motion_m", self.attached_motion_m),
            ("step_scale", self.step_scale),
        ];
        for (field, value) in scales {
            ConfigError::check(field, value, positive(value), "a number > 0")?;
        }
        ConfigError::check(
            "min_object_points",
            self.min_object_points,
            self.min_object_points >= 1,
            "at least 1",
        )?;
        ConfigError::check(
            "attached_fraction",
            self.attached_fraction,
            self.attached_fraction > 0.0 && self.attached_fraction <= 1.0,
            "within (0, 1]",
        )
    }
}

impl Default for DesConfig {
    fn default() -> Self {
        Self {
            translate_m: 0.10,
            yaw_rad: 0.5,
            max_attempts: 100,
            foreground_threshold: 0.5,
            cluster_spacings: 2.5,
            min_cluster_m: 0.015,
            min_object_points: 8,
            match_spacings: 2.0,
            min_match_m: 0.01,
            gripper_match_m: 0.025,
            min_height_m: 0.01,
            support_gap_m: 0.02,
            skill_radius_m: 0.05,
            grasp_reach_m: 0.10,
            attached_fraction: 0.8,
            attached_motion_m: 0.03,
            clearance_m: 0.01,
            step_scale: 1.5,
            step_margin_m: 0.001,
            step_margin_rad: 0.02,
            object_gap_m: 0.005,
            penetration_m: 0.002,
            perturb_obstacles: true,
            motion_limits: None,
        }
    }
}
