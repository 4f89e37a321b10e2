//! Co-motion evidence g (paper eqs. 6–7). Every cloud is expressed in its own end-effector
//! frame `E_t`: `x = C_t⁻¹ x_W` with `C_t = W T_{E,t}`. For an offset k with `t + k` inside the
//! episode and `Δ = Δ^{E_t} T_{E,t→t+k} = C_t⁻¹ C_{t+k}`,
//!
//! ```text
//! d_mov = min_{y ∈ X_{t+k}} ‖x − y‖              (the point rides with the end-effector)
//! d_sta = min_{y ∈ X_{t+k}} ‖Δ⁻¹ x − y‖          (the point stays put in the world)
//! gap   = (d_sta − d_mov) / (d_sta + d_mov + ε)  ∈ (−1, 1)
//! w     = sigmoid((‖t_Δ‖ + s_rot · θ_Δ − m₀) / m_s)
//! ```
//!
//! and g aggregates `w · gap` over the offsets ([`Aggregation`]): near `+w` for a point that
//! co-moves with the end-effector, negative for a world-static one, and exactly 0 where the
//! end-effector does not move (then `Δ = I` and both residuals are equal). With the default
//! mean of the 3 largest values (the official code), a static point reaches its lower bound
//! `−w` only when every offset shows motion; when some offsets barely move, its largest values
//! come from those and it sits near 0, sampling noise deciding the sign. The aggregation is
//! made for positive evidence: a held object needs only 3 offsets of clear co-motion, so a
//! grasp or a release inside the window does not cancel it, and `e_mov` starts at g = 0.15.

use nalgebra::{Matrix3, Vector3};

use super::config::{Aggregation, TeacherConfig};
use super::nearest::{CloudTree, spatial_order};
use crate::episode::Episode;
use crate::geometry::Pose;

/// Every frame's cloud in its own end-effector frame, with its k-d tree (built once).
pub struct EgoClouds {
    /// `C_t = W T_{E,t}` per frame.
    pub world_from_ee: Vec<Pose>,
    /// Per frame, the N points in `E_t`.
    pub clouds: Vec<Vec<[f32; 3]>>,
    /// Per frame, the tree of `clouds[t]`.
    pub trees: Vec<CloudTree>,
}

/// `f32` rotation and translation of a pose, to transform many points quickly.
#[derive(Debug, Clone, Copy)]
pub struct PointTransform {
    rotation: Matrix3<f32>,
    translation: Vector3<f32>,
}

impl PointTransform {
    /// The transform of `pose`.
    #[must_use]
    pub fn new(pose: &Pose) -> Self {
        Self {
            rotation: pose.rotation.to_rotation_matrix().matrix().cast::<f32>(),
            translation: pose.translation.vector.cast::<f32>(),
        }
    }

    /// `pose · p`.
    #[must_use]
    pub fn apply(&self, p: [f32; 3]) -> [f32; 3] {
        let v = self.rotation * Vector3::new(p[0], p[1], p[2]) + self.translation;
        [v.x, v.y, v.z]
    }
}

impl EgoClouds {
    /// Express every frame of `episode` in its end-effector frame and build the trees.
    #[must_use]
    pub fn new(episode: &Episode) -> Self {
        let world_from_ee = episode.world_from_ee().to_vec();
        let frame = |t: usize| {
            let ee_from_world = PointTransform::new(&world_from_ee[t].inverse());
            let cloud: Vec<[f32; 3]> = episode
                .frame_points(t)
                .iter()
                .map(|&p| ee_from_world.apply(p))
                .collect();
            let tree = CloudTree::new(&cloud);
            (cloud, tree)
        };
        #[cfg(feature = "parallel")]
        let built: Vec<_> = {
            use rayon::prelude::*;
            (0..episode.frames()).into_par_iter().map(frame).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let built: Vec<_> = (0..episode.frames()).map(frame).collect();
        let (clouds, trees) = built.into_iter().unzip();
        Self {
            world_from_ee,
            clouds,
            trees,
        }
    }

    /// Number of frames.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.clouds.len()
    }
}

/// The motion weight `w_{t,k}` of a relative motion `Δ`.
#[must_use]
pub fn motion_weight(delta: &Pose, config: &TeacherConfig) -> f64 {
    let motion_m =
        delta.translation.vector.norm() + config.rotation_scale_m * delta.rotation.angle();
    let z = (motion_m - config.motion_floor_m) / config.motion_softness_m;
    1.0 / (1.0 + (-z).exp())
}

/// The frames `t + k` of the configured offsets that lie inside an episode of `frames` frames.
#[must_use]
pub fn offset_targets(t: usize, frames: usize, config: &TeacherConfig) -> Vec<usize> {
    config
        .signed_offsets()
        .into_iter()
        .filter_map(|k| {
            let target = i64::try_from(t).ok()?.checked_add(k)?;
            usize::try_from(target).ok().filter(|&u| u < frames)
        })
        .collect()
}

/// Running aggregate of the weighted gaps of one point.
#[derive(Debug, Clone, Copy)]
struct Largest {
    values: [f32; 8],
    count: usize,
    sum: f32,
}

impl Largest {
    const EMPTY: Self = Self {
        values: [f32::NEG_INFINITY; 8],
        count: 0,
        sum: 0.0,
    };

    fn push(&mut self, v: f32, keep: usize) {
        self.count += 1;
        self.sum += v;
        // Insert into the descending list of the `keep` largest.
        let keep = keep.min(self.values.len());
        if keep == 0 || v <= self.values[keep - 1] {
            return;
        }
        let mut i = keep - 1;
        while i > 0 && self.values[i - 1] < v {
            self.values[i] = self.values[i - 1];
            i -= 1;
        }
        self.values[i] = v;
    }

    fn value(&self, aggregation: Aggregation) -> f32 {
        if self.count == 0 {
            return 0.0;
        }
        match aggregation {
            Aggregation::MeanOfLargest(n) => {
                let n = n.clamp(1, self.values.len()).min(self.count);
                self.values[..n].iter().sum::<f32>() / n as f32
            }
            Aggregation::Mean => self.sum / self.count as f32,
        }
    }
}

/// g for every point of frame `t` (eq. 7).
#[must_use]
pub fn co_motion_frame(clouds: &EgoClouds, t: usize, config: &TeacherConfig) -> Vec<f32> {
    let cloud = &clouds.clouds[t];
    let keep = match config.aggregation {
        Aggregation::MeanOfLargest(n) => n,
        Aggregation::Mean => 0,
    };
    let mut aggregates = vec![Largest::EMPTY; cloud.len()];
    let eps = config.epsilon_m as f32;
    // Neighbouring queries one after another: the tree stays in cache.
    let order = spatial_order(cloud);
    for target in offset_targets(t, clouds.frames(), config) {
        let delta = clouds.world_from_ee[t].inverse() * clouds.world_from_ee[target];
        let w = motion_weight(&delta, config) as f32;
        let tree = &clouds.trees[target];
        if tree.is_empty() {
            continue;
        }
        let static_to_target = PointTransform::new(&delta.inverse());
        let identity = delta.translation.vector.norm() == 0.0 && delta.rotation.angle() == 0.0;
        for &i in &order {
            let x = cloud[i as usize];
            let gap = if identity {
                0.0
            } else {
                let d_mov = tree.nearest_distance_m(x);
                let d_sta = tree.nearest_distance_m(static_to_target.apply(x));
                (d_sta - d_mov) / (d_sta + d_mov + eps)
            };
            aggregates[i as usize].push(w * gap, keep);
        }
    }
    aggregates
        .iter()
        .map(|a| a.value(config.aggregation))
        .collect()
}

/// The two residuals `(d_mov, d_sta)` of one point of frame `t` for the frame `target = t + k`
/// (what [`co_motion_frame`] uses; exposed for tests and inspection).
#[must_use]
pub fn residuals(clouds: &EgoClouds, t: usize, target: usize, point: usize) -> (f32, f32) {
    let x = clouds.clouds[t][point];
    let delta = clouds.world_from_ee[t].inverse() * clouds.world_from_ee[target];
    let tree = &clouds.trees[target];
    (
        tree.nearest_distance_m(x),
        tree.nearest_distance_m(PointTransform::new(&delta.inverse()).apply(x)),
    )
}
