//! The teacher's settings, with the reason for every default. Distances are metres, angles
//! radians; none of them is fitted to a particular dataset.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// How g aggregates the weighted gaps of the offsets of one point (eq. 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Aggregation {
    /// The mean of the `n` largest `w·gap` (the official code: n = 3). A point needs only a few
    /// offsets of clear co-motion, so a grasp or release inside the window does not cancel it.
    MeanOfLargest(usize),
    /// The plain weighted sum of eq. 7 divided by the number of offsets.
    Mean,
}

/// Settings of the motion-aware segmentation teacher.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TeacherConfig {
    /// Temporal offsets k (both signs are used); offsets leaving the episode are dropped.
    pub offsets: Vec<i64>,
    /// ε of the normalised gap (m): below this scale two residuals are not told apart; 5 mm,
    /// as in the official code, is the depth noise of common RGB-D sensors.
    pub epsilon_m: f64,
    /// Motion weight `w = sigmoid((|Δt| + rotation_scale_m·θ − motion_floor_m) / motion_softness_m)`:
    /// metres of motion one radian counts as (0.08 m: a point 8 cm from the grip site moves
    /// 8 cm per radian).
    pub rotation_scale_m: f64,
    /// Motion at which the weight is one half (1.5 cm).
    pub motion_floor_m: f64,
    /// Softness of the weight's step (5 mm).
    pub motion_softness_m: f64,
    /// How the offsets are aggregated into g.
    pub aggregation: Aggregation,
    /// Skip or bound the co-motion questions whose answer cannot change g (with
    /// [`Aggregation::MeanOfLargest`]; see `comotion::co_motion_frame_counted`). g is the
    /// same bit for bit either way; `false` answers every question exactly, which only
    /// benchmarks want.
    pub shortcuts: bool,
    /// `e_mov = smoothstep(g_low, g_high, g)`: g below `g_low` is no evidence, above `g_high`
    /// full evidence. The midpoint 0.3 is reached by a gap of 1/3 at full weight, i.e. when the
    /// static hypothesis leaves a residual twice that of the co-moving one.
    pub g_low: f64,
    /// See [`Self::g_low`].
    pub g_high: f64,
    /// Points farther than this from the grip site are never part of what the gripper holds
    /// (0.3 m: larger than any object a parallel gripper carries).
    pub reach_m: f64,
    /// Proximity scale of the interaction cues, in units of the cloud's sampling spacing: a
    /// point within `proximity_spacings` spacings of the held object's points scores 1, and the
    /// score falls to 0 at twice that.
    pub proximity_spacings: f64,
    /// The carried object touches a static point only once it has left its grasp: carried
    /// frames whose end-effector is closer than this to its pose at the closing do not touch
    /// (2 cm; what lay beside the object before anything moved is not an interaction).
    pub sweep_rest_m: f64,
    /// Points at least this high above the support plane can be interaction targets (1 cm,
    /// above depth noise; the same rule as `DesConfig::min_height_m`): the table itself, which
    /// every placed object touches, never is.
    pub min_height_m: f64,
    /// A place begins where the end-effector comes within this distance of its pose at the
    /// release ([`crate::episode::place_window`]; 5 cm, as `DesConfig::skill_radius_m`).
    pub place_radius_m: f64,
    /// The place target grows from its contact points through the static points above the
    /// table that are closer than this many sampling spacings (at least
    /// [`Self::min_cluster_m`]).
    pub cluster_spacings: f64,
    /// Lower bound of that joining distance (1.5 cm: an object's faces seen at a grazing angle
    /// are sampled more sparsely than the table; as `DesConfig::min_cluster_m`).
    pub min_cluster_m: f64,
}

impl Default for TeacherConfig {
    fn default() -> Self {
        Self {
            offsets: vec![1, 2, 4, 8, 16, 31],
            epsilon_m: 0.005,
            rotation_scale_m: 0.08,
            motion_floor_m: 0.015,
            motion_softness_m: 0.005,
            aggregation: Aggregation::MeanOfLargest(3),
            shortcuts: true,
            g_low: 0.15,
            g_high: 0.45,
            reach_m: 0.3,
            proximity_spacings: 1.0,
            sweep_rest_m: 0.02,
            min_height_m: 0.01,
            place_radius_m: 0.05,
            cluster_spacings: 3.0,
            min_cluster_m: 0.015,
        }
    }
}

impl TeacherConfig {
    /// Check every setting against the range it is defined on; the first one outside it.
    ///
    /// ```
    /// use umr_core::segmentation::TeacherConfig;
    /// assert!(TeacherConfig::default().validate().is_ok());
    /// let none = TeacherConfig { offsets: vec![0], ..TeacherConfig::default() };
    /// assert_eq!(none.validate().unwrap_err().field, "offsets");
    /// ```
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let offsets = format!("{:?}", self.offsets);
        ConfigError::check(
            "offsets",
            &offsets,
            self.offsets.iter().any(|&k| k != 0),
            "a list with at least one non-zero offset",
        )?;
        ConfigError::check(
            "offsets",
            &offsets,
            self.offsets.iter().all(|k| k.unsigned_abs() <= 1 << 20),
            "offsets of at most 2^20 frames",
        )?;
        ConfigError::check(
            "epsilon_m",
            self.epsilon_m,
            positive(self.epsilon_m),
            "a distance > 0",
        )?;
        ConfigError::check(
            "rotation_scale_m",
            self.rotation_scale_m,
            self.rotation_scale_m.is_finite() && self.rotation_scale_m >= 0.0,
            "a finite distance >= 0",
        )?;
        ConfigError::check(
            "motion_floor_m",
            self.motion_floor_m,
            self.motion_floor_m.is_finite(),
            "a finite distance",
        )?;
        ConfigError::check(
            "motion_softness_m",
            self.motion_softness_m,
            positive(self.motion_softness_m),
            "a distance > 0",
        )?;
        if let Aggregation::MeanOfLargest(n) = self.aggregation {
            ConfigError::check("aggregation", n, n >= 1, "the mean of at least 1 value")?;
        }
        ConfigError::check(
            "g_low",
            self.g_low,
            self.g_low.is_finite() && self.g_high.is_finite() && self.g_low <= self.g_high,
            "finite and at most g_high",
        )?;
        ConfigError::check(
            "reach_m",
            self.reach_m,
            positive(self.reach_m),
            "a distance > 0",
        )?;
        ConfigError::check(
            "proximity_spacings",
            self.proximity_spacings,
            positive(self.proximity_spacings),
            "a number > 0",
        )?;
        for (field, value) in [
            ("sweep_rest_m", self.sweep_rest_m),
            ("min_height_m", self.min_height_m),
            ("place_radius_m", self.place_radius_m),
            ("min_cluster_m", self.min_cluster_m),
        ] {
            ConfigError::check(
                field,
                value,
                value.is_finite() && value >= 0.0,
                "a finite distance >= 0",
            )?;
        }
        ConfigError::check(
            "cluster_spacings",
            self.cluster_spacings,
            positive(self.cluster_spacings),
            "a number > 0",
        )
    }

    /// The signed offsets, `−k` and `+k` for every configured k (deduplicated, no 0).
    #[must_use]
    pub fn signed_offsets(&self) -> Vec<i64> {
        let mut all: Vec<i64> = self
            .offsets
            .iter()
            .filter(|&&k| k != 0)
            .flat_map(|&k| [-k.abs(), k.abs()])
            .collect();
        all.sort_unstable();
        all.dedup();
        all
    }
}
