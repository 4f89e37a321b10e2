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
//!
//! Only the n largest values matter, so a residual that provably cannot reach them is bounded
//! or not asked at all ([`co_motion_frame_counted`]); g stays bit for bit the same. The kernel,
//! its bounds and the plain reference stay in this one file (about 460 lines): the argument
//! that the shortcuts are safe runs through all of them.

use nalgebra::{Matrix3, Vector3};

use super::config::{Aggregation, TeacherConfig};
use crate::cloud::nearest::CloudTree;
use crate::cloud::spatial_order::spatial_order;
use crate::episode::Episode;
use crate::geometry::Pose;

/// Every frame's cloud in its own end-effector frame, with its search structures (built once).
pub struct EgoClouds {
    /// `C_t = W T_{E,t}` per frame.
    pub world_from_ee: Vec<Pose>,
    /// Per frame, the N points in `E_t`.
    pub clouds: Vec<Vec<[f32; 3]>>,
    /// Per frame, the grid and box tree of `clouds[t]`.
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
    /// Most values kept.
    const CAPACITY: usize = 8;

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

    /// The smallest of the `keep` largest values once there are `keep` of them: a value at
    /// most this changes neither the list nor its sum.
    fn floor(&self, keep: usize) -> Option<f32> {
        (keep > 0 && self.count >= keep).then(|| self.values[keep - 1])
    }

    /// Count a value shown to be at most [`Self::floor`] without computing it.
    fn skip(&mut self) {
        self.count += 1;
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

/// How the nearest-neighbour questions of the co-motion evidence were answered.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QueryCounts {
    /// Questions the offsets inside the episode pose: two per point and offset.
    pub posed: u64,
    /// Answered with the exact distance, unbounded.
    pub exact: u64,
    /// `d_mov` asked only below a bound, with the point's `w·gap` shown not to reach its
    /// largest values when no neighbour lies within it.
    pub bounded: u64,
    /// Not asked: the offset's `w` cannot reach the point's largest values, or `Δ = I`.
    pub skipped: u64,
}

impl std::ops::Add for QueryCounts {
    type Output = Self;

    fn add(self, other: Self) -> Self {
        Self {
            posed: self.posed + other.posed,
            exact: self.exact + other.exact,
            bounded: self.bounded + other.bounded,
            skipped: self.skipped + other.skipped,
        }
    }
}

/// g for every point of frame `t` (eq. 7).
#[must_use]
pub fn co_motion_frame(clouds: &EgoClouds, t: usize, config: &TeacherConfig) -> Vec<f32> {
    co_motion_frame_counted(clouds, t, config).0
}

/// [`co_motion_frame`], with how its questions were answered.
///
/// With the mean of the n largest values ([`TeacherConfig::shortcuts`] on), a point that
/// already holds n values, the smallest of them `v_n` (its floor), does not need every residual
/// exactly, because `w · gap` grows with `d_sta` and falls as `d_mov` grows:
///
/// - `w · gap < w`, so an offset with `w ≤ v_n` cannot change the point's g: both questions
///   are skipped;
/// - with an upper bound `s ≥ d_sta`, `w · gap ≤ v_n` for every `d_mov ≥ D`,
///   `D = (s (1 − γ) − γ ε) / (1 + γ)`, `γ = v_n / w`: `d_mov` is asked only below D, and
///   `d_sta` exactly only when a `d_mov` below D is found. The bound `s` is the nearest point of
///   the cell `Δ⁻¹ x` falls in (one cell scan); where that cell is empty, `d_sta` is asked
///   exactly and is its own bound.
///
/// Each shortcut is taken only where the value it would have pushed is, in the same `f32`
/// arithmetic, at most `v_n` (the bound is widened by 10⁻⁵ so that rounding never spoils it),
/// so g is bit for bit what the plain computation gives; a test checks it. The offsets are
/// visited in an order that raises floors early: the n of least motion first, for all points
/// (a world-static point gets its largest values, near 0, from them, and the far `d_mov` of
/// the offsets that move are then bounded at a few millimetres), then the rest from the most
/// motion down (a point riding with the end-effector gets its largest values from the first
/// of those, and the offsets left with `w ≤ v_n` are skipped). On the shared 222 × 8192
/// episode 37 % of the 41.6 M questions are answered exactly, 33 % below a bound and 30 % not
/// asked.
#[must_use]
pub fn co_motion_frame_counted(
    clouds: &EgoClouds,
    t: usize,
    config: &TeacherConfig,
) -> (Vec<f32>, QueryCounts) {
    let cloud = &clouds.clouds[t];
    let keep = match config.aggregation {
        Aggregation::MeanOfLargest(n) => n.min(Largest::CAPACITY),
        Aggregation::Mean => 0,
    };
    let shortcuts = config.shortcuts && keep > 0;
    // The points in an order that keeps neighbours together (so that consecutive queries
    // reuse the target's cells in cache), with their aggregates in the same order.
    let order = spatial_order(cloud);
    let sorted: Vec<[f32; 3]> = order.iter().map(|&i| cloud[i as usize]).collect();
    let mut aggregates = vec![Largest::EMPTY; cloud.len()];
    let mut counts = QueryCounts::default();
    let eps = config.epsilon_m as f32;
    let mut targets: Vec<(usize, Pose, f32)> = offset_targets(t, clouds.frames(), config)
        .into_iter()
        .map(|target| {
            let delta = clouds.world_from_ee[t].inverse() * clouds.world_from_ee[target];
            let w = motion_weight(&delta, config) as f32;
            (target, delta, w)
        })
        .collect();
    if keep > 0 {
        // The order does not change the n largest values nor their sum (taken in sorted
        // order); the plain mean keeps the offsets' order, so that its sum does not change.
        targets.sort_by(|a, b| a.2.total_cmp(&b.2));
    }
    let pass = |targets: &mut dyn Iterator<Item = &(usize, Pose, f32)>,
                aggregates: &mut [Largest],
                counts: &mut QueryCounts| {
        for (target, delta, w) in targets {
            let offset = Offset {
                tree: &clouds.trees[*target],
                static_to_target: PointTransform::new(&delta.inverse()),
                identity: delta.translation.vector.norm() == 0.0 && delta.rotation.angle() == 0.0,
                w: *w,
                eps,
                keep,
                shortcuts,
            };
            offset.visit(&sorted, aggregates, counts);
        }
    };
    // The `keep` offsets of least motion first: a point that stays put gets its largest
    // values from them, so its floor is high from the start and the far d_mov of the offsets
    // that move are bounded. Then the rest from the most motion down: a point that rides with
    // the end-effector gets its largest values from those, and its floor then rises above
    // the weights of the offsets left, which are skipped.
    // (The plain mean keeps the offsets' order.)
    if keep == 0 {
        pass(&mut targets.iter(), &mut aggregates, &mut counts);
    } else {
        let (least, rest) = targets.split_at(keep.min(targets.len()));
        pass(&mut least.iter(), &mut aggregates, &mut counts);
        pass(&mut rest.iter().rev(), &mut aggregates, &mut counts);
    }
    let mut g = vec![0.0; cloud.len()];
    for (&i, aggregate) in order.iter().zip(&aggregates) {
        g[i as usize] = aggregate.value(config.aggregation);
    }
    (g, counts)
}

/// One offset's target tree and motion, applied to the points of frame t.
struct Offset<'a> {
    tree: &'a CloudTree,
    static_to_target: PointTransform,
    identity: bool,
    w: f32,
    eps: f32,
    keep: usize,
    /// Whether questions that cannot change g may be skipped or bounded.
    shortcuts: bool,
}

impl Offset<'_> {
    fn value(&self, d_sta: f32, d_mov: f32) -> f32 {
        self.w * ((d_sta - d_mov) / (d_sta + d_mov + self.eps))
    }

    /// Push this offset's `w·gap` of each of `points` into its aggregate (or show it is not
    /// needed).
    fn visit(&self, points: &[[f32; 3]], aggregates: &mut [Largest], counts: &mut QueryCounts) {
        let (tree, keep, w) = (self.tree, self.keep, self.w);
        if tree.is_empty() {
            return;
        }
        let pair = points.len() as u64 * 2;
        counts.posed += pair;
        if self.identity {
            counts.skipped += pair;
            for aggregate in aggregates.iter_mut() {
                aggregate.push(0.0, keep);
            }
            return;
        }
        let value = |d_sta: f32, d_mov: f32| self.value(d_sta, d_mov);
        for (&x, aggregate) in points.iter().zip(aggregates.iter_mut()) {
            let Some(floor) = aggregate.floor(keep).filter(|_| self.shortcuts) else {
                let (d_mov, d_sta) = tree.nearest_pair_m(x, self.static_to_target.apply(x));
                counts.exact += 2;
                aggregate.push(value(d_sta, d_mov), keep);
                continue;
            };
            if w <= floor {
                counts.skipped += 2;
                aggregate.skip();
                continue;
            }
            let x_static = self.static_to_target.apply(x);
            // The bound on d_mov from an upper bound of d_sta (w·gap grows with d_sta, so it
            // holds for the exact d_sta too): first the nearest point of its own cell, then,
            // where that cell is empty or the bound is unsafe, the exact d_sta.
            let mut d_sta = None;
            let s_upper = tree.nearest_upper_sq(x_static).sqrt();
            let mut bound = if s_upper.is_finite() {
                mov_bound_sq(s_upper, w, floor, self.eps, &value)
            } else {
                MovBound::None
            };
            if matches!(bound, MovBound::None) {
                let exact = tree.nearest_distance_m(x_static);
                counts.exact += 1;
                d_sta = Some(exact);
                bound = mov_bound_sq(exact, w, floor, self.eps, &value);
            }
            let sta_unasked = u64::from(d_sta.is_none());
            let mut exact_sta = |counts: &mut QueryCounts| {
                *d_sta.get_or_insert_with(|| {
                    counts.exact += 1;
                    tree.nearest_distance_m(x_static)
                })
            };
            match bound {
                MovBound::Skip => {
                    counts.skipped += 1 + sta_unasked;
                    aggregate.skip();
                }
                MovBound::Below(bound_sq) => {
                    counts.bounded += 1;
                    let d_sq = tree.nearest_distance_sq_below(x, bound_sq);
                    if d_sq < bound_sq {
                        aggregate.push(value(exact_sta(counts), d_sq.sqrt()), keep);
                    } else {
                        counts.skipped += sta_unasked;
                        aggregate.skip();
                    }
                }
                MovBound::None => {
                    counts.exact += 1;
                    let d_mov = tree.nearest_distance_m(x);
                    aggregate.push(value(exact_sta(counts), d_mov), keep);
                }
            }
        }
    }
}

/// What `d_mov` must be known for, given `d_sta`, the weight and the point's floor `v_n`.
enum MovBound {
    /// Even `d_mov = 0` gives at most `v_n`.
    Skip,
    /// Only a `d_mov` with `d_mov² < bound` can give more than `v_n`.
    Below(f32),
    /// No bound that is safe in `f32`: ask exactly.
    None,
}

/// The bound of [`co_motion_frame_counted`]: `D` solves `value(d_sta, D) = v_n`, and is used
/// only when `value` at `sqrt(D²)` (the distance a bounded answer guarantees) is at most `v_n`.
fn mov_bound_sq(
    d_sta: f32,
    w: f32,
    floor: f32,
    eps: f32,
    value: &dyn Fn(f32, f32) -> f32,
) -> MovBound {
    if w.is_nan() || w <= 0.0 || !d_sta.is_finite() {
        return MovBound::None;
    }
    let gamma = floor / w;
    if gamma.is_nan() || gamma <= -1.0 {
        return MovBound::None;
    }
    let d = (d_sta * (1.0 - gamma) - gamma * eps) / (1.0 + gamma);
    if d.is_nan() || d <= 0.0 || !d.is_finite() {
        return if value(d_sta, 0.0) <= floor {
            MovBound::Skip
        } else {
            MovBound::None
        };
    }
    // D itself may round to a value just above v_n; a bound a little wider is as good.
    let d = d * (1.0 + 1e-5);
    let bound_sq = d * d;
    if value(d_sta, bound_sq.sqrt()) <= floor {
        MovBound::Below(bound_sq)
    } else {
        MovBound::None
    }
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
