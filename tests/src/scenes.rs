//! Synthetic manipulation scenes with known per-point labels, for the segmentation and DES
//! tests: a table, a cube that is picked, carried and placed (on the table, or on the second
//! cube), a second cube that is never moved (a distractor near or far from the carried one's
//! path, or the place target), and a two-finger gripper with a hand, all resampled
//! independently every frame (no point correspondence across frames, as from a depth sensor).

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};
use umr_core::episode::{Episode, EpisodeParts};
use umr_core::rng::SplitMix64;
use umr_core::segmentation::{LabelRoles, SegmentationScores, TeacherConfig, evaluate, segment};

/// Label of table points.
pub const TABLE: i64 = 0;
/// Label of the picked cube.
pub const PICKED: i64 = 1;
/// Label of the second cube: untouched, or the place target of [`pick_and_place_on_other`].
pub const UNTOUCHED: i64 = 2;
/// Label of the gripper.
pub const GRIPPER: i64 = 3;

/// The teacher's scores on a scene's labels (T·N, frame-major): [`PICKED`] manipulated,
/// [`UNTOUCHED`] untouched, the `ignored` labels left out; the default teacher, q ≥ 0.5.
///
/// # Panics
/// When the teacher fails, as a test should.
#[must_use]
pub fn teacher_scores(
    episode: &Arc<Episode>,
    labels: &[i64],
    ignored: &[i64],
) -> SegmentationScores {
    let segmentation = segment(
        Arc::clone(episode),
        &TeacherConfig::default(),
        &mut |_, _| true,
    )
    .expect("the teacher segments a synthetic scene");
    let roles = LabelRoles {
        manipulated: vec![PICKED],
        ignored: ignored.to_vec(),
        untouched: vec![UNTOUCHED],
        target: Vec::new(),
    };
    evaluate(
        &segmentation.foreground,
        labels,
        episode.points_per_frame(),
        episode.gripper(),
        &roles,
        0.5,
        episode.frames(),
    )
}

/// A scene: the episode and its labels (T·N, frame-major).
pub struct Scene {
    /// The episode.
    pub episode: Episode,
    /// Per-point labels.
    pub labels: Vec<i64>,
}

fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A point on the visible faces (top and four sides) of an axis-aligned box of half sizes `h`.
fn box_surface(rng: &mut SplitMix64, h: [f64; 3]) -> Point3<f64> {
    let face = rng.index(5).unwrap_or(0);
    let (a, b) = (uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0));
    let sign = if face.is_multiple_of(2) { 1.0 } else { -1.0 };
    match face {
        0 => Point3::new(a * h[0], b * h[1], h[2]),
        1 | 2 => Point3::new(sign * h[0], a * h[1], b * h[2]),
        _ => Point3::new(a * h[0], sign * h[1], b * h[2]),
    }
}

fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// Half the side of both cubes (m).
pub const HALF_SIDE_M: f64 = 0.02;

/// The scene: `frames` ≥ 60 frames at 20 Hz. The gripper descends onto the cube at
/// `pick_xy`, closes at 30 % of the episode, lifts it by 10 cm, carries it to `place_xy`,
/// lowers it onto the table, opens at 65 % and retreats; the second cube stands at `other_xy`
/// throughout.
#[must_use]
pub fn pick_and_place(
    frames: usize,
    pick_xy: [f64; 2],
    place_xy: [f64; 2],
    other_xy: [f64; 2],
    seed: u64,
) -> Scene {
    let place = Vector3::new(place_xy[0], place_xy[1], HALF_SIDE_M);
    scene(frames, pick_xy, place, other_xy, seed)
}

/// [`pick_and_place`] with the cube placed on top of the second cube at `other_xy` (its
/// centre one side above the second cube's top), which is the place target.
#[must_use]
pub fn pick_and_place_on_other(
    frames: usize,
    pick_xy: [f64; 2],
    other_xy: [f64; 2],
    seed: u64,
) -> Scene {
    let place = Vector3::new(other_xy[0], other_xy[1], 3.0 * HALF_SIDE_M);
    scene(frames, pick_xy, place, other_xy, seed)
}

fn scene(
    frames: usize,
    pick_xy: [f64; 2],
    place: Vector3<f64>,
    other_xy: [f64; 2],
    seed: u64,
) -> Scene {
    let half = HALF_SIDE_M;
    let close = frames * 3 / 10;
    let open = frames * 65 / 100;
    let lift_start = close + frames / 20;
    let lower_end = open - frames / 20;
    let hover = 0.18;
    let pick = Vector3::new(pick_xy[0], pick_xy[1], half);
    let ee_at = |t: usize| -> Vector3<f64> {
        let f = |a: usize, b: usize| (t.saturating_sub(a)) as f64 / (b - a).max(1) as f64;
        if t < close {
            let s = min_jerk(f(0, close * 8 / 10));
            pick + Vector3::new(0.0, 0.0, hover * (1.0 - s))
        } else if t < lift_start {
            pick
        } else if t < lower_end {
            let s = f(lift_start, lower_end);
            let up = 0.10 * (std::f64::consts::PI * s).sin().clamp(0.0, 1.0);
            let along = min_jerk(s);
            pick + (place - pick) * along + Vector3::new(0.0, 0.0, up)
        } else if t < open {
            place
        } else {
            let s = min_jerk(f(open + frames / 20, frames - 1));
            place + Vector3::new(0.0, 0.0, hover * s)
        }
    };
    let mut rng = SplitMix64::new(seed);
    let (table_points, cube_points, gripper_points) = (3000, 150, 200);
    let n = table_points + 2 * cube_points + gripper_points;
    let mut points = Vec::with_capacity(frames * n);
    let mut labels = Vec::with_capacity(frames * n);
    let mut ee_pose = Vec::with_capacity(frames);
    let mut gripper = Vec::with_capacity(frames);
    for t in 0..frames {
        let world_from_ee = Isometry3::translation(ee_at(t).x, ee_at(t).y, ee_at(t).z);
        let closed = (close..open).contains(&t);
        ee_pose.push(world_from_ee.to_homogeneous());
        gripper.push(if closed { 1.0 } else { 0.0 });
        // The picked cube rides with the end-effector from the lift to the release.
        let picked_center = if t < lift_start {
            pick
        } else if t < open {
            ee_at(t)
        } else {
            place
        };
        let mut push = |p: Point3<f64>, label: i64| {
            points.push([p.x as f32, p.y as f32, p.z as f32]);
            labels.push(label);
        };
        for _ in 0..table_points {
            push(
                Point3::new(
                    uniform(&mut rng, -0.4, 0.4),
                    uniform(&mut rng, -0.4, 0.4),
                    0.0,
                ),
                TABLE,
            );
        }
        for _ in 0..cube_points {
            let p = box_surface(&mut rng, [half; 3]) + picked_center;
            push(p, PICKED);
        }
        let other = Vector3::new(other_xy[0], other_xy[1], half);
        for _ in 0..cube_points {
            push(box_surface(&mut rng, [half; 3]) + other, UNTOUCHED);
        }
        // Two fingers (1 x 1 x 4 cm) at +-y, 3 cm out when open, touching the cube when closed,
        // and a hand (8 x 2 x 2 cm) above them.
        let finger_y = if closed { half + 0.005 } else { 0.03 + 0.005 };
        for k in 0..gripper_points {
            let local = if k % 3 == 2 {
                box_surface(&mut rng, [0.04, 0.01, 0.01]) + Vector3::new(0.0, 0.0, 0.05)
            } else {
                let side = if k % 3 == 0 { 1.0 } else { -1.0 };
                box_surface(&mut rng, [0.005, 0.005, 0.02])
                    + Vector3::new(0.0, side * finger_y, 0.015)
            };
            push(world_from_ee * local, GRIPPER);
        }
    }
    let episode = Episode::new(EpisodeParts {
        points_per_frame: n,
        points,
        ee_pose,
        gripper,
        timestamps_s: Some((0..frames).map(|t| t as f64 / 20.0).collect()),
        instruction: Some("put the cube down over there".into()),
        ..EpisodeParts::default()
    })
    .expect("the synthetic scene is a valid episode");
    Scene { episode, labels }
}

/// An episode of two blobs of `per_blob` points (2 cm radius, resampled every frame): one
/// attached to the end-effector at `(0, 0, −5 cm)` in `E_t`, one static in the world at
/// `(0.5, 0.5, 0)`; the end-effector moves `step_m` along x per frame.
#[must_use]
pub fn attached_and_static_blobs(
    frames: usize,
    per_blob: usize,
    step_m: f64,
    seed: u64,
) -> Episode {
    let mut rng = SplitMix64::new(seed);
    let blob = |rng: &mut SplitMix64| loop {
        let v = Vector3::new(
            uniform(rng, -1.0, 1.0),
            uniform(rng, -1.0, 1.0),
            uniform(rng, -1.0, 1.0),
        );
        if v.norm() <= 1.0 {
            return v * 0.02;
        }
    };
    let mut points = Vec::new();
    let mut ee_pose = Vec::new();
    for t in 0..frames {
        let world_from_ee = Isometry3::new(
            Vector3::new(step_m * t as f64, 0.0, 0.3),
            Vector3::new(0.0, 0.0, 0.01 * t as f64),
        );
        ee_pose.push(world_from_ee.to_homogeneous());
        for _ in 0..per_blob {
            let p = world_from_ee * Point3::from(Vector3::new(0.0, 0.0, -0.05) + blob(&mut rng));
            points.push([p.x as f32, p.y as f32, p.z as f32]);
        }
        for _ in 0..per_blob {
            let p = Point3::from(Vector3::new(0.5, 0.5, 0.0) + blob(&mut rng));
            points.push([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    Episode::new(EpisodeParts {
        points_per_frame: 2 * per_blob,
        points,
        ee_pose,
        gripper: vec![0.0; frames],
        timestamps_s: Some((0..frames).map(|t| t as f64 / 20.0).collect()),
        ..EpisodeParts::default()
    })
    .expect("the synthetic blobs are a valid episode")
}
