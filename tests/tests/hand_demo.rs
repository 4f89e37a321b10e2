//! Human hand demonstrations: synthetic hands made from known gripper poses and widths are
//! read back as that gripper (within 5 mm and 3°, with the gripper events at the frames the
//! widths put them), in both joint orders; the demonstrator's labelled points are dropped; a
//! hand demonstration goes through segmentation as the robot's does; bad keypoints are errors
//! naming the file, the key and the frame; `umr convert` writes the virtual gripper.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use nalgebra::{Isometry3, Matrix4, UnitQuaternion, Vector3};
use umr_app::commands::convert::{ConvertOptions, convert};
use umr_core::episode::gripper::{GripperEventKind, gripper_events};
use umr_core::episode::hand::{HandOptions, HandOrder};
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::npz::{read_npz_file, write_npz_arrays_bytes};
use umr_core::episode::{Compression, Episode, read_npz_bytes};
use umr_core::geometry::se3::rotation_distance_rad;
use umr_core::rng::SplitMix64;
use umr_tests::hands::{hand_in_world, to_mano_order};
use umr_tests::scenes::{self, GRIPPER, PICKED};

fn array_f64(shape: Vec<usize>, values: Vec<f64>) -> NpyArray {
    NpyArray {
        shape,
        data: ArrayData::F64(values),
    }
}

fn npz(arrays: Vec<(&str, NpyArray)>) -> Vec<u8> {
    let arrays: Vec<(String, NpyArray)> =
        arrays.into_iter().map(|(k, a)| (k.to_owned(), a)).collect();
    write_npz_arrays_bytes(&arrays, Compression::Stored).unwrap()
}

fn keypoints_array(frames: &[[[f64; 3]; 21]]) -> NpyArray {
    array_f64(
        vec![frames.len(), 21, 3],
        frames.iter().flatten().flatten().copied().collect(),
    )
}

/// A small cloud per frame (the hand file needs points like any episode).
fn points_array(frames: usize, n: usize) -> NpyArray {
    NpyArray {
        shape: vec![frames, n, 3],
        data: ArrayData::F32(
            (0..frames * n * 3)
                .map(|i| (i % 97) as f32 * 0.01)
                .collect(),
        ),
    }
}

fn gaussian(rng: &mut SplitMix64) -> f64 {
    let u = ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let v = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Jaw widths: open 8 cm, closing over frames 30–34 to 3 cm, opening over 55–59.
fn width_at(t: usize) -> f64 {
    let (open, closed) = (0.08, 0.03);
    let ramp = |a: usize| (t.saturating_sub(a) as f64 / 4.0).min(1.0);
    if t < 55 {
        open + (closed - open) * ramp(30)
    } else {
        closed + (open - closed) * ramp(55)
    }
}

/// A gripper turning and moving through 80 frames.
fn gripper_path(frames: usize) -> Vec<Isometry3<f64>> {
    (0..frames)
        .map(|t| {
            let s = t as f64 / frames as f64;
            Isometry3::from_parts(
                Vector3::new(0.1 + 0.2 * s, -0.1 + 0.15 * s, 0.3 - 0.2 * s).into(),
                UnitQuaternion::from_euler_angles(
                    std::f64::consts::PI + 0.3 * s,
                    0.2 * (3.0 * s).sin(),
                    1.5 * s,
                ),
            )
        })
        .collect()
}

#[test]
fn synthetic_hands_give_back_the_gripper_they_were_made_from_in_both_orders() {
    let frames = 80;
    let path = gripper_path(frames);
    let mut rng = SplitMix64::new(7);
    // Keypoint jitter of 0.2 mm (standard deviation). The closing axis comes from the tips,
    // 3 cm apart when closed, so it tilts by about 0.5° (1σ) per tip coordinate.
    let hands: Vec<[[f64; 3]; 21]> = path
        .iter()
        .enumerate()
        .map(|(t, pose)| {
            hand_in_world(pose, width_at(t)).map(|p| p.map(|v| v + 0.0002 * gaussian(&mut rng)))
        })
        .collect();
    for (order, hands) in [
        (None, hands.clone()),
        (
            Some("mano"),
            hands.iter().map(to_mano_order).collect::<Vec<_>>(),
        ),
    ] {
        let mut arrays = vec![
            ("points", points_array(frames, 8)),
            ("hand_keypoints", keypoints_array(&hands)),
        ];
        if let Some(order) = order {
            arrays.push(("hand_order", NpyArray::unicode_scalar(order)));
        }
        let episode = read_npz_bytes("hand.npz", &npz(arrays)).unwrap();
        let (mut worst_m, mut worst_rad) = (0.0_f64, 0.0_f64);
        for (read, made) in episode.world_from_ee().iter().zip(&path) {
            worst_m = worst_m.max((read.translation.vector - made.translation.vector).norm());
            worst_rad = worst_rad.max(rotation_distance_rad(read, made));
        }
        assert!(worst_m <= 0.005, "{order:?}: {worst_m} m");
        assert!(worst_rad <= 3f64.to_radians(), "{order:?}: {worst_rad} rad");
        // Closure 1 − w / 10 cm crosses 0.5 at 5 cm: frame 33 closing (4.25 cm), 57 opening.
        let events: Vec<_> = gripper_events(episode.gripper())
            .iter()
            .map(|e| (e.frame, e.kind))
            .collect();
        assert_eq!(
            events,
            vec![(33, GripperEventKind::Close), (57, GripperEventKind::Open)],
            "{order:?}"
        );
        // The keypoints stay in the episode.
        assert!(episode.extras().iter().any(|(k, _)| k == "hand_keypoints"));
    }
    // Read in the wrong order, the same keypoints give another gripper.
    let arrays = vec![
        ("points", points_array(frames, 8)),
        (
            "hand_keypoints",
            keypoints_array(&hands.iter().map(to_mano_order).collect::<Vec<_>>()),
        ),
    ];
    let wrong = read_npz_bytes("hand.npz", &npz(arrays)).unwrap();
    let off = (wrong.world_from_ee()[0].translation.vector - path[0].translation.vector).norm();
    assert!(off > 0.01, "{off}");
}

#[test]
fn noiseless_hands_are_exact_and_jitter_below_the_dead_band_never_toggles_the_gripper() {
    let frames = 80;
    let path = gripper_path(frames);
    let exact: Vec<_> = path
        .iter()
        .enumerate()
        .map(|(t, p)| hand_in_world(p, width_at(t)))
        .collect();
    let bytes = npz(vec![
        ("points", points_array(frames, 8)),
        ("hand_keypoints", keypoints_array(&exact)),
    ]);
    let episode = read_npz_bytes("hand.npz", &bytes).unwrap();
    for (read, made) in episode.world_from_ee().iter().zip(&path) {
        assert!((read.to_homogeneous() - made.to_homogeneous()).abs().max() < 1e-9);
    }
    for (t, &g) in episode.gripper().iter().enumerate() {
        let closure = 1.0 - width_at(t) / 0.10;
        assert!(
            (g - closure).abs() <= 0.05 + 1e-12,
            "frame {t}: {g} vs {closure}"
        );
    }
    // Hold the jaws at exactly 5 cm (closure 0.5) and shake the tips by ±2 mm along the
    // jaws (closure ±0.04): the command, inside its dead band, never crosses 0.5 back and
    // forth.
    let mut rng = SplitMix64::new(3);
    let shaky: Vec<_> = path
        .iter()
        .map(|p| {
            let w = 0.05 + 0.004 * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
            hand_in_world(p, w)
        })
        .collect();
    let bytes = npz(vec![
        ("points", points_array(frames, 8)),
        ("hand_keypoints", keypoints_array(&shaky)),
    ]);
    let episode = read_npz_bytes("hand.npz", &bytes).unwrap();
    assert!(gripper_events(episode.gripper()).len() <= 1);
    // Without the dead band the same hand toggles.
    let plain = HandOptions {
        gripper: umr_core::episode::hand::VirtualGripperConfig {
            hysteresis: 0.0,
            ..Default::default()
        },
        ..HandOptions::default()
    };
    let episode = umr_core::episode::npz::decode_episode_with(&bytes, &plain).unwrap();
    assert!(gripper_events(episode.gripper()).len() > 4);
}

/// A synthetic pick-and-place whose gripper is a human hand: the scene's gripper points are
/// the demonstrator's (labelled), and the poses and jaws become hand keypoints.
fn hand_scene(seed: u64) -> (Vec<u8>, Episode, Vec<i64>) {
    let scene = scenes::pick_and_place(100, [0.10, 0.00], [-0.10, -0.15], [-0.15, 0.12], seed);
    let robot = &scene.episode;
    let (t, n) = (robot.frames(), robot.points_per_frame());
    // The scene's gripper points up its z axis; a hand's approach points to the fingertips.
    let flip = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let hands: Vec<_> = robot
        .world_from_ee()
        .iter()
        .zip(robot.gripper())
        .map(|(pose, &g)| {
            let width = if g >= 0.5 { 0.045 } else { 0.09 };
            hand_in_world(&(pose * flip), width)
        })
        .collect();
    let bytes = npz(vec![
        (
            "points",
            NpyArray {
                shape: vec![t, n, 3],
                data: ArrayData::F32(robot.points().iter().flatten().copied().collect()),
            },
        ),
        (
            "labels",
            NpyArray {
                shape: vec![t, n],
                data: ArrayData::I32(scene.labels.iter().map(|&l| l as i32).collect()),
            },
        ),
        ("hand_keypoints", keypoints_array(&hands)),
        (
            "hand_label",
            NpyArray {
                shape: vec![],
                data: ArrayData::I64(vec![GRIPPER]),
            },
        ),
        (
            "timestamps",
            array_f64(vec![t], robot.timestamps_s().to_vec()),
        ),
    ]);
    (bytes, scene.episode, scene.labels)
}

#[test]
fn a_hand_demonstration_is_segmented_like_the_robots_without_the_hand_in_the_cloud() {
    let (bytes, robot, _) = hand_scene(1);
    let episode = Arc::new(read_npz_bytes("hand_pick.npz", &bytes).unwrap());
    // The scene has 200 gripper points in every frame; they are gone, nothing else is.
    assert_eq!(episode.points_per_frame(), robot.points_per_frame() - 200);
    let labels = episode.labels().unwrap();
    assert!(!labels.contains(&GRIPPER));
    assert_eq!(
        labels.iter().filter(|&&l| l == PICKED).count(),
        150 * episode.frames()
    );
    let robot_events: Vec<_> = gripper_events(robot.gripper())
        .iter()
        .map(|e| (e.frame, e.kind))
        .collect();
    let hand_events: Vec<_> = gripper_events(episode.gripper())
        .iter()
        .map(|e| (e.frame, e.kind))
        .collect();
    assert_eq!(hand_events, robot_events);
    let scores = scenes::teacher_scores(&episode, &labels, &[]);
    let pooled = scores.phase("pooled").unwrap();
    assert!(pooled.object_recall.unwrap() >= 0.85, "{pooled:?}");
    assert!(pooled.background_fpr.unwrap() <= 0.02, "{pooled:?}");
    assert!(pooled.untouched_fpr.unwrap() <= 0.05, "{pooled:?}");
}

#[test]
fn bad_hands_are_errors_naming_the_file_the_key_and_the_frame() {
    let frames = 10;
    let path = gripper_path(frames);
    let good: Vec<_> = path.iter().map(|p| hand_in_world(p, 0.06)).collect();
    let read = |arrays: Vec<(&str, NpyArray)>| {
        read_npz_bytes("hand.npz", &npz(arrays))
            .unwrap_err()
            .to_string()
    };
    let message = read(vec![("points", points_array(frames, 4))]);
    assert!(
        message.contains("hand.npz") && message.contains("ee_pose"),
        "{message}"
    );
    let message = read(vec![
        ("points", points_array(frames, 4)),
        (
            "hand_keypoints",
            array_f64(vec![frames, 20, 3], vec![0.0; frames * 60]),
        ),
    ]);
    assert!(
        message.contains("hand_keypoints") && message.contains("(10, 21, 3)"),
        "{message}"
    );
    let mut nan = good.clone();
    nan[6][8][1] = f64::NAN;
    let message = read(vec![
        ("points", points_array(frames, 4)),
        ("hand_keypoints", keypoints_array(&nan)),
    ]);
    assert!(
        message.contains("hand_keypoints") && message.contains("frame 6"),
        "{message}"
    );
    let mut collapsed = good.clone();
    collapsed[0] = [[0.1, 0.2, 0.3]; 21];
    let message = read(vec![
        ("points", points_array(frames, 4)),
        ("hand_keypoints", keypoints_array(&collapsed)),
    ]);
    assert!(
        message.contains("frame 0") && message.contains("closing axis"),
        "{message}"
    );
    // A collapsed frame after a good one keeps the previous axes, at the collapsed grip point.
    let mut late = good.clone();
    late[4] = [[0.1, 0.2, 0.3]; 21];
    let episode = read_npz_bytes(
        "hand.npz",
        &npz(vec![
            ("points", points_array(frames, 4)),
            ("hand_keypoints", keypoints_array(&late)),
        ]),
    )
    .unwrap();
    let held = &episode.world_from_ee()[4];
    assert!(rotation_distance_rad(held, &episode.world_from_ee()[3]) < 1e-9);
    assert!((held.translation.vector - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-9);
    let message = read(vec![
        ("points", points_array(frames, 4)),
        ("hand_keypoints", keypoints_array(&good)),
        ("hand_order", NpyArray::unicode_scalar("mediapipe")),
    ]);
    assert!(
        message.contains("hand_order") && message.contains("mediapipe"),
        "{message}"
    );
    let message = read(vec![
        ("points", points_array(frames, 4)),
        ("hand_keypoints", keypoints_array(&good)),
        (
            "hand_label",
            NpyArray {
                shape: vec![],
                data: ArrayData::I32(vec![3]),
            },
        ),
    ]);
    assert!(
        message.contains("hand_label") && message.contains("labels"),
        "{message}"
    );
    // A joint order given for a file that has its own poses is refused, not ignored.
    let robot = scenes::pick_and_place(60, [0.1, 0.0], [-0.1, 0.0], [0.0, 0.2], 1).episode;
    let bytes = umr_core::episode::write_npz_bytes(&robot, Compression::Stored).unwrap();
    let mano = HandOptions {
        order: Some(HandOrder::Mano),
        ..HandOptions::default()
    };
    let message = umr_core::episode::npz::decode_episode_with(&bytes, &mano)
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("ee_pose") && message.contains("hand"),
        "{message}"
    );
}

#[test]
fn convert_writes_the_virtual_gripper_and_the_output_reads_as_a_robot_episode() {
    let (bytes, _, _) = hand_scene(2);
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("hand_pick.npz");
    std::fs::write(&input, &bytes).unwrap();
    let output = dir.path().join("converted.npz");
    let report = convert(&ConvertOptions {
        input: input.clone(),
        output: output.clone(),
        ..ConvertOptions::default()
    })
    .unwrap();
    assert!(report.contains("converted.npz"), "{report}");
    let direct = read_npz_bytes("hand_pick.npz", &bytes).unwrap();
    let converted = read_npz_file(&output).unwrap();
    // The written file has `ee_pose` and `gripper` of its own: it reads the same.
    assert_eq!(converted.gripper(), direct.gripper());
    assert_eq!(converted.points(), direct.points());
    for (a, b) in converted
        .ee_pose_matrices()
        .iter()
        .zip(direct.ee_pose_matrices())
    {
        assert_eq!(a, b);
    }
    assert!(
        converted
            .ee_pose_matrices()
            .iter()
            .all(|m| *m != Matrix4::identity())
    );
    // An open width under the pinch's 4.5 cm never closes the gripper.
    let narrow = dir.path().join("narrow.npz");
    convert(&ConvertOptions {
        input,
        output: narrow.clone(),
        hand: HandOptions {
            gripper: umr_core::episode::hand::VirtualGripperConfig {
                open_width_m: 0.04,
                ..Default::default()
            },
            ..HandOptions::default()
        },
        ..ConvertOptions::default()
    })
    .unwrap();
    let closed = |e: &Episode| e.gripper().iter().filter(|&&g| g >= 0.5).count();
    assert_eq!(closed(&read_npz_file(&narrow).unwrap()), 0);
    assert_eq!(closed(&converted), 35);
}
