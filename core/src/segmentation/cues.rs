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
//! * `e_sweep`: a static target the held object interacts with ([`super::targets`]): a
//!   point it touched, from the frame it touched it on, and the object a release leaves it on,
//!   from the start of the place on.
//!
//! "Falls on" is a proximity score: 1 within `κ·s` of the nearest point and 0 beyond `2κ·s`,
//! where s is the median sampling spacing of the episode's clouds and κ is
//! `proximity_spacings`, so the scale follows the data rather than a fixed distance.
//! Fusion: `q = 1 − Π_r (1 − e_r)` over r ∈ {mov, app, con, sweep}.

use super::comotion::{EgoClouds, PointTransform};
use super::config::TeacherConfig;
use super::targets::{Carried, Touches, place_target, support_plane};
use crate::cloud::nearest::CloudTree;
use crate::cloud::spacing::frames_spacing_m;
use crate::episode::gripper::{ClosedRun, closed_runs};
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

/// Frames of a carry that [`persistent`] checks a held point against.
const PERSISTENCE_FRAMES: usize = 16;

/// The points of `per_frame` (what co-moves in each frame of a carry, in end-effector
/// coordinates) that co-move persistently: within one proximity scale of a co-moving point in
/// at least a quarter of up to [`PERSISTENCE_FRAMES`] frames spread over the carry. What the
/// gripper holds is held through the whole carry; a static point that one frame's noise makes
/// look co-moving is not.
fn persistent(per_frame: &[Vec<[f32; 3]>], scale: f32) -> Vec<[f32; 3]> {
    let seen: Vec<&Vec<[f32; 3]>> = per_frame.iter().filter(|f| !f.is_empty()).collect();
    let step = seen.len().div_ceil(PERSISTENCE_FRAMES).max(1);
    let trees: Vec<CloudTree> = seen
        .iter()
        .step_by(step)
        .map(|f| CloudTree::new(f))
        .collect();
    let need = trees.len().div_ceil(4);
    // Counted until the answer is known: enough support, or too few trees left to reach it.
    let held = |p: &[f32; 3]| {
        let mut support = 0;
        for (k, tree) in trees.iter().enumerate() {
            if support >= need || support + (trees.len() - k) < need {
                break;
            }
            support += usize::from(tree.nearest_within_m(*p, scale).is_some());
        }
        support >= need
    };
    let all: Vec<[f32; 3]> = per_frame.iter().flatten().copied().collect();
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        all.into_par_iter().filter(|p| held(p)).collect()
    }
    #[cfg(not(feature = "parallel"))]
    all.into_iter().filter(|p| held(p)).collect()
}

/// The part of `held` (end-effector coordinates of what co-moves during the carry that starts
/// at frame c) that was already there, world-static, before the end-effector arrived: the
/// grasped object without the gripper's own links and fingers, which co-move in every frame.
/// The reference is the world-static part (`e_mov < ½`) of the scene of the last frames before
/// c in which the end-effector was at least four proximity scales away from its grasp pose,
/// seen from the grasp pose: the arm and the fingers co-move there, and a link that slid along
/// itself would otherwise still look "there before". Without such frames (the episode starts
/// in a grasp) `held` is kept whole.
fn grasped_object(
    clouds: &EgoClouds,
    mov: &[f32],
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
        let n = clouds.clouds[t].len();
        before.extend(
            clouds.clouds[t]
                .iter()
                .zip(&mov[t * n..(t + 1) * n])
                .filter(|&(_, &m)| m < 0.5)
                .map(|(p, _)| grasp_from_world.apply(world_from_ee.apply(*p)))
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

/// What the gripper holds during the carry `run`, in end-effector coordinates: the points
/// within reach of the grip site that co-move (`e_mov ≥ ½`), [`persistent`]ly, and were there
/// before the end-effector arrived ([`grasped_object`]).
fn held_object(
    clouds: &EgoClouds,
    mov: &[f32],
    run: ClosedRun,
    scale: f32,
    config: &TeacherConfig,
) -> Vec<[f32; 3]> {
    let n = clouds.clouds.first().map_or(0, Vec::len);
    #[allow(clippy::cast_possible_truncation)]
    let reach = config.reach_m as f32;
    let per_frame: Vec<Vec<[f32; 3]>> = (run.close..run.open)
        .map(|t| {
            clouds.clouds[t]
                .iter()
                .enumerate()
                .filter(|&(i, p)| {
                    let norm = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                    mov[t * n + i] >= 0.5 && norm <= reach
                })
                .map(|(_, p)| *p)
                .collect()
        })
        .collect();
    let held = persistent(&per_frame, scale);
    grasped_object(clouds, mov, run.close, held, scale, config)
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
    let spacing = sampling_spacing_m(clouds);
    let scale = (spacing * config.proximity_spacings as f32).max(1e-4);
    let table = support_plane(clouds, &out.mov, spacing);
    let mut targets = Vec::new();
    let carries = closed_runs(gripper);
    let poses = &clouds.world_from_ee;
    for (j, run) in carries.iter().enumerate() {
        let (c, o) = (run.close, run.open);
        let held = held_object(clouds, &out.mov, *run, scale, config);
        if held.is_empty() {
            continue;
        }
        let held_tree = CloudTree::new(&held);
        if let Some(table) = &table {
            let carried = Carried {
                clouds,
                mov: &out.mov,
                run: *run,
                held: &held,
                held_tree: &held_tree,
                scale_m: scale,
                table,
            };
            let touches = Touches::find(&carried, config);
            let target = place_target(&carried, config, spacing)
                .map(|(points, from)| (CloudTree::new(&points), from));
            targets.push((touches, target));
        }
        let before = if j == 0 { 0 } else { carries[j - 1].open };
        let after = carries.get(j + 1).map_or(frames, |next| next.close);
        let grasp_from_world = PointTransform::new(&poses[c].inverse());
        let release_from_world = PointTransform::new(&poses[o - 1].inverse());
        let frame_cues = |t: usize| {
            let world_from_ee = PointTransform::new(&poses[t]);
            let near = |tree: &CloudTree, p: [f32; 3]| {
                tree.nearest_within_m(p, 2.0 * scale)
                    .map_or(0.0, |d| proximity(d, scale))
            };
            let mut app = vec![0.0f32; n];
            let mut con = vec![0.0f32; n];
            for (i, p) in clouds.clouds[t].iter().enumerate() {
                let world = world_from_ee.apply(*p);
                if t < c {
                    app[i] = near(&held_tree, grasp_from_world.apply(world));
                } else if t < o {
                    con[i] = near(&held_tree, *p);
                } else {
                    con[i] = near(&held_tree, release_from_world.apply(world));
                }
            }
            (t, app, con)
        };
        #[cfg(feature = "parallel")]
        let per_frame: Vec<_> = {
            use rayon::prelude::*;
            (before..after).into_par_iter().map(frame_cues).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let per_frame: Vec<_> = (before..after).map(frame_cues).collect();
        for (t, app, con) in per_frame {
            let range = t * n..(t + 1) * n;
            for (slot, v) in out.app[range.clone()].iter_mut().zip(app) {
                *slot = slot.max(v);
            }
            for (slot, v) in out.con[range].iter_mut().zip(con) {
                *slot = slot.max(v);
            }
        }
    }
    if !targets.is_empty() {
        sweep(clouds, &targets, scale, &mut out.sweep);
    }
    out
}

/// `e_sweep` of every frame from the carries' targets: the proximity to what was touched up to
/// the frame, and to a place target from its start on.
fn sweep(
    clouds: &EgoClouds,
    targets: &[(Touches, Option<(CloudTree, usize)>)],
    scale: f32,
    sweep: &mut [f32],
) {
    let n = clouds.clouds.first().map_or(0, Vec::len);
    let frame_sweep = |t: usize| {
        let world_from_ee = PointTransform::new(&clouds.world_from_ee[t]);
        let trees: Vec<&CloudTree> = targets
            .iter()
            .flat_map(|(touches, target)| {
                let place = target
                    .as_ref()
                    .filter(|(_, from)| t >= *from)
                    .map(|(tree, _)| tree);
                touches.up_to(t).into_iter().chain(place)
            })
            .collect();
        clouds.clouds[t]
            .iter()
            .map(|p| {
                let world = world_from_ee.apply(*p);
                trees
                    .iter()
                    .filter_map(|tree| tree.nearest_within_m(world, 2.0 * scale))
                    .map(|d| proximity(d, scale))
                    .fold(0.0f32, f32::max)
            })
            .collect::<Vec<f32>>()
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        sweep
            .par_chunks_mut(n.max(1))
            .enumerate()
            .for_each(|(t, slots)| slots.copy_from_slice(&frame_sweep(t)));
    }
    #[cfg(not(feature = "parallel"))]
    for (t, slots) in sweep.chunks_mut(n.max(1)).enumerate() {
        slots.copy_from_slice(&frame_sweep(t));
    }
}
