//! The four foreground cues and their fusion (paper eq. 8), from g and the gripper.
//!
//! * `e_mov = smoothstep(g_low, g_high, g)`: co-motion.
//! * The object held in a carry (a closed run of the gripper, `[c, o)`,
//!   [`crate::episode::gripper::closed_runs`]) is what
//!   co-moves with the end-effector there: the union `H` over the carry of the points with
//!   `e_mov ≥ ½` within reach of the grip site, in end-effector coordinates, kept only where
//!   the scene already had a point before the end-effector arrived (seen from the grasp pose).
//!   The gripper's own fingers and links co-move in every frame and were not there, so `H` is
//!   the grasped object alone; without frames before the grasp, `H` is kept whole.
//! * `e_app` (approach), before the closing c and after the previous release: a point whose
//!   position in the end-effector frame *of the closing*, `C_c⁻¹ x_W`, falls on `H` is about to
//!   be grasped.
//! * `e_con` (contact): during the carry, a point on `H` in its own frame `E_t` is inside the
//!   closed gripper; after the opening o, until the next closing, a point on `H` in the frame of
//!   the last carried pose `C_{o−1}` is where the held object was released.
//! * `e_sweep`: a world-static point (`e_mov < ½`) that the held object passes over while it
//!   moves, i.e. on the union of `C_t · H_t` over the carried frames away from the grasp and
//!   release poses.
//!
//! "Falls on" is a proximity score: 1 within `κ·s` of the nearest point and 0 beyond `2κ·s`,
//! where s is the median sampling spacing of the episode's clouds and κ is
//! `proximity_spacings`, so the scale follows the data rather than a fixed distance.
//! Fusion: `q = 1 − Π_r (1 − e_r)` over r ∈ {mov, app, con, sweep}.

use super::comotion::{EgoClouds, PointTransform};
use super::config::TeacherConfig;
use crate::cloud::nearest::CloudTree;
use crate::cloud::spacing::frames_spacing_m;
use crate::episode::gripper::closed_runs;
use crate::geometry::se3::translation_distance_m;

/// Hermite smoothstep of `x` between `lo` and `hi`, in [0, 1].
#[must_use]
pub fn smoothstep(lo: f64, hi: f64, x: f64) -> f64 {
    if hi <= lo {
        return if x >= hi { 1.0 } else { 0.0 };
    }
    let u = ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Noisy-OR fusion of cue scores (eq. 8).
///
/// ```
/// use umr_core::segmentation::cues::fuse;
/// assert_eq!(fuse(&[0.0, 0.0]), 0.0);
/// assert!((fuse(&[0.5, 0.5]) - 0.75).abs() < 1e-6);
/// assert_eq!(fuse(&[1.0, 0.2]), 1.0);
/// ```
#[must_use]
pub fn fuse(scores: &[f32]) -> f32 {
    1.0 - scores
        .iter()
        .map(|e| 1.0 - e.clamp(0.0, 1.0))
        .product::<f32>()
}

/// Per-point cue scores, frame-major (T·N each).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cues {
    /// Co-motion.
    pub mov: Vec<f32>,
    /// Approach.
    pub app: Vec<f32>,
    /// Contact.
    pub con: Vec<f32>,
    /// Tool sweep.
    pub sweep: Vec<f32>,
}

fn proximity(distance_m: f32, scale_m: f32) -> f32 {
    (2.0 - distance_m / scale_m).clamp(0.0, 1.0)
}

/// The episode's sampling spacing: the median over up to 8 frames of each cloud's median
/// nearest-neighbour distance (1 cm when there are no points).
#[must_use]
pub fn sampling_spacing_m(clouds: &EgoClouds) -> f32 {
    frames_spacing_m(&clouds.clouds)
}

/// The part of `held` (end-effector coordinates of what co-moves during the carry that starts
/// at frame c) that was already there, world-static, before the end-effector arrived: the
/// grasped object without the gripper's own links and fingers, which co-move in every frame.
/// The reference is the scene of the last frames before c in which the end-effector was at
/// least four proximity scales away from its grasp pose, seen from the grasp pose. Without such
/// frames (the episode starts in a grasp) `held` is kept whole.
fn grasped_object(
    clouds: &EgoClouds,
    c: usize,
    held: Vec<[f32; 3]>,
    scale: f32,
    config: &TeacherConfig,
) -> Vec<[f32; 3]> {
    const REFERENCE_FRAMES: usize = 3;
    let poses = &clouds.world_from_ee;
    let grasp_from_world = PointTransform::new(&poses[c].inverse());
    let away = 4.0 * f64::from(scale);
    let reach = config.reach_m as f32;
    let mut before = Vec::new();
    let mut used = 0;
    for t in (0..c).rev() {
        if used == REFERENCE_FRAMES {
            break;
        }
        if translation_distance_m(&poses[t], &poses[c]) < away {
            continue;
        }
        used += 1;
        let world_from_ee = PointTransform::new(&poses[t]);
        before.extend(
            clouds.clouds[t]
                .iter()
                .map(|p| grasp_from_world.apply(world_from_ee.apply(*p)))
                .filter(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() <= reach),
        );
    }
    if before.is_empty() {
        return held;
    }
    let before = CloudTree::new(&before);
    held.into_iter()
        .filter(|p| before.nearest_within_m(*p, scale).is_some())
        .collect()
}

/// All four cues from g (frame-major T·N) for the episode's clouds and gripper.
#[must_use]
pub fn cues(clouds: &EgoClouds, g: &[f32], gripper: &[f64], config: &TeacherConfig) -> Cues {
    let frames = clouds.frames();
    let n = clouds.clouds.first().map_or(0, Vec::len);
    let mov: Vec<f32> = g
        .iter()
        .map(|&v| smoothstep(config.g_low, config.g_high, f64::from(v)) as f32)
        .collect();
    let mut out = Cues {
        app: vec![0.0; mov.len()],
        con: vec![0.0; mov.len()],
        sweep: vec![0.0; mov.len()],
        mov,
    };
    let scale = (sampling_spacing_m(clouds) * config.proximity_spacings as f32).max(1e-4);
    let reach = config.reach_m as f32;
    let carries = closed_runs(gripper);
    let poses = &clouds.world_from_ee;
    for (j, run) in carries.iter().enumerate() {
        let (c, o) = (run.close, run.open);
        // What the gripper holds, in end-effector coordinates, and where it sweeps in W.
        let mut held = Vec::new();
        let mut swept = Vec::new();
        let (grasp_pose, release_pose) = (&poses[c], &poses[o - 1]);
        for (t, pose) in poses.iter().enumerate().take(o).skip(c) {
            let world_from_ee = PointTransform::new(pose);
            let moving = translation_distance_m(pose, grasp_pose) > config.sweep_rest_m
                && translation_distance_m(pose, release_pose) > config.sweep_rest_m;
            for (i, p) in clouds.clouds[t].iter().enumerate() {
                let norm = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                if out.mov[t * n + i] >= 0.5 && norm <= reach {
                    held.push(*p);
                    if moving {
                        swept.push((*p, world_from_ee.apply(*p)));
                    }
                }
            }
        }
        let held = grasped_object(clouds, c, held, scale, config);
        if held.is_empty() {
            continue;
        }
        let held_tree = CloudTree::new(&held);
        // Only the grasped object sweeps: keep the world points whose end-effector coordinates
        // lie on it.
        let swept: Vec<[f32; 3]> = swept
            .into_iter()
            .filter(|(in_ee, _)| held_tree.nearest_within_m(*in_ee, scale).is_some())
            .map(|(_, world)| world)
            .collect();
        let swept_tree = CloudTree::new(&swept);
        let before = if j == 0 { 0 } else { carries[j - 1].open };
        let after = carries.get(j + 1).map_or(frames, |next| next.close);
        let grasp_from_world = PointTransform::new(&grasp_pose.inverse());
        let release_from_world = PointTransform::new(&release_pose.inverse());
        let frame_cues = |t: usize| {
            let world_from_ee = PointTransform::new(&poses[t]);
            let near = |tree: &CloudTree, p: [f32; 3]| {
                tree.nearest_within_m(p, 2.0 * scale)
                    .map_or(0.0, |d| proximity(d, scale))
            };
            let mut app = vec![0.0f32; n];
            let mut con = vec![0.0f32; n];
            let mut sweep = vec![0.0f32; n];
            for (i, p) in clouds.clouds[t].iter().enumerate() {
                let world = world_from_ee.apply(*p);
                if t < c {
                    app[i] = near(&held_tree, grasp_from_world.apply(world));
                } else if t < o {
                    con[i] = near(&held_tree, *p);
                } else {
                    con[i] = near(&held_tree, release_from_world.apply(world));
                }
                if !swept_tree.is_empty() && out.mov[t * n + i] < 0.5 {
                    sweep[i] = near(&swept_tree, world);
                }
            }
            (t, app, con, sweep)
        };
        #[cfg(feature = "parallel")]
        let per_frame: Vec<_> = {
            use rayon::prelude::*;
            (before..after).into_par_iter().map(frame_cues).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let per_frame: Vec<_> = (before..after).map(frame_cues).collect();
        for (t, app, con, sweep) in per_frame {
            let range = t * n..(t + 1) * n;
            for (slot, v) in out.app[range.clone()].iter_mut().zip(app) {
                *slot = slot.max(v);
            }
            for (slot, v) in out.con[range.clone()].iter_mut().zip(con) {
                *slot = slot.max(v);
            }
            for (slot, v) in out.sweep[range].iter_mut().zip(sweep) {
                *slot = slot.max(v);
            }
        }
    }
    out
}
