//! The Data-Efficient Strategy: stages, and the invariants of an edited demonstration on a
//! synthetic pick-and-place (labels from the scene) and on every shared robosuite episode
//! (labels from its ground truth, added as the episode's `labels` layer).

// Exact float comparisons are deliberate: unchanged points must be bit-identical.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)]

use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use umr_core::des::perturbation::planar;
use umr_core::des::{Des, DesConfig, PointClass, StageKind};
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::npz::read_npz_arrays;
use umr_core::episode::{Episode, Layer, read_npz_file};
use umr_core::geometry::Pose;
use umr_tests::scenes;

fn with_labels(mut episode: Episode, labels: Vec<i64>) -> Episode {
    let shape = vec![episode.frames(), episode.points_per_frame()];
    episode
        .set_layer(Layer {
            name: "labels".into(),
            array: NpyArray {
                shape,
                data: ArrayData::I64(labels),
            },
        })
        .unwrap();
    episode
}

fn synthetic(seed: u64) -> Episode {
    let scene = scenes::pick_and_place(120, [0.1, 0.0], [0.25, 0.15], [-0.15, 0.2], seed);
    with_labels(scene.episode, scene.labels)
}

fn shared_episodes() -> Vec<Episode> {
    let mut out = Vec::new();
    for e in 0..3 {
        let file = umr_tests::shared_episode_path(e);
        let truth = file.with_extension("truth.npz");
        let episode = read_npz_file(&file).unwrap();
        let bytes = std::fs::read(&truth).unwrap();
        let (_, labels) = read_npz_arrays(&bytes)
            .unwrap()
            .into_iter()
            .find(|(k, _)| k == "labels")
            .unwrap();
        let labels: Vec<i64> = (0..labels.data.len())
            .map(|i| labels.data.get_f64(i).unwrap() as i64)
            .collect();
        out.push(with_labels(episode, labels));
    }
    out
}

fn assert_pose_eq(a: &Pose, b: &Pose, tol: f64, what: &str) {
    let d = (a.to_homogeneous() - b.to_homogeneous()).abs().max();
    assert!(d <= tol, "{what}: poses differ by {d}");
}

/// Every invariant the issue lists, for one source and a few seeds.
fn check_invariants(source: &Episode, seeds: std::ops::Range<u64>) {
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    let world_from_ee = source.world_from_ee();
    let n = source.points_per_frame();
    assert!(!des.scene.objects.is_empty(), "no object found");
    let kinds: Vec<StageKind> = des.stages.iter().map(|s| s.kind).collect();
    for kind in [StageKind::Grasp, StageKind::Carry, StageKind::Place] {
        assert!(kinds.contains(&kind), "no {kind:?} stage in {kinds:?}");
    }
    // Stages tile the episode.
    assert_eq!(des.stages[0].start, 0);
    assert_eq!(des.stages.last().unwrap().end, source.frames());
    for w in des.stages.windows(2) {
        assert_eq!(w[0].end, w[1].start);
    }
    let (src_t, src_r) = umr_core::des::edit::largest_steps(world_from_ee);
    for seed in seeds {
        let a = des.augment(seed).unwrap();
        let edited = &a.edit.world_from_ee;
        assert_eq!(edited.len(), source.frames());
        // Interaction segments move rigidly with their object.
        for stage in des.stages.iter().filter(|s| s.is_skill()) {
            let p = stage
                .object
                .map_or_else(Pose::identity, |j| a.perturbations[j]);
            for t in stage.start..stage.end {
                let c = edited[t] * world_from_ee[t].inverse();
                assert_pose_eq(&c, &p, 1e-9, &format!("seed {seed} frame {t}"));
            }
        }
        // A held object keeps its pose relative to the end-effector.
        for carry in &des.scene.carries {
            let Some(j) = carry.object else { continue };
            for t in carry.close..carry.open {
                for i in 0..n {
                    if des.scene.classes[t * n + i] != PointClass::Object(j) {
                        continue;
                    }
                    let q = source.frame_points(t)[i];
                    let q2 = a.points[t * n + i];
                    let local = world_from_ee[t].inverse()
                        * Point3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]));
                    let local2 = edited[t].inverse()
                        * Point3::new(f64::from(q2[0]), f64::from(q2[1]), f64::from(q2[2]));
                    assert!(
                        (local - local2).norm() < 2e-5,
                        "seed {seed} frame {t} point {i}"
                    );
                }
            }
        }
        // Background stays; the end-effector never goes below the table; steps are bounded.
        for (k, class) in des.scene.classes.iter().enumerate() {
            if *class == PointClass::Background {
                assert_eq!(a.points[k], source.points()[k]);
            }
        }
        for t in 0..source.frames() {
            let h = des.scene.table.height_m(&edited[t].translation.vector);
            let h_src = des
                .scene
                .table
                .height_m(&world_from_ee[t].translation.vector);
            assert!(h >= h_src.min(0.0) - 1e-9, "seed {seed} frame {t}: {h}");
        }
        let (t_max, r_max) = umr_core::des::edit::largest_steps(edited);
        assert!(t_max <= 1.5 * src_t + 0.001 + 1e-12, "{t_max} vs {src_t}");
        assert!(r_max <= 1.5 * src_r + 0.02 + 1e-12, "{r_max} vs {src_r}");
        // Same seed, same output; another seed, another.
        let again = des.augment(seed).unwrap();
        assert_eq!(again.points, a.points);
        assert_eq!(again.edit.world_from_ee, a.edit.world_from_ee);
        let other = des.augment(seed + 1000).unwrap();
        assert_ne!(other.points, a.points);
        // The whole episode keeps the source's frames, gripper and layers.
        let episode = des.episode(&a).unwrap();
        assert_eq!(episode.gripper(), source.gripper());
        assert_eq!(episode.timestamps_s(), source.timestamps_s());
        assert_eq!(episode.layers(), source.layers());
        assert_eq!(episode.instruction(), source.instruction());
    }
    // The identity perturbation returns the source exactly.
    let identity = vec![Pose::identity(); des.scene.objects.len()];
    let edit = des.edit(&identity).unwrap();
    assert_eq!(edit.world_from_ee, world_from_ee);
    assert_eq!(des.apply(&edit), source.points());
}

#[test]
fn synthetic_pick_and_place_keeps_every_invariant() {
    for seed in [1, 2] {
        let source = synthetic(seed);
        let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
        // The picked and the untouched cube are objects, the gripper is not.
        assert_eq!(
            des.scene.objects.len(),
            2,
            "{:?}",
            des.scene
                .objects
                .iter()
                .map(|o| o.label)
                .collect::<Vec<_>>()
        );
        let picked = des
            .scene
            .objects
            .iter()
            .find(|o| o.label == Some(scenes::PICKED))
            .unwrap();
        assert_eq!(des.scene.carries.len(), 1);
        assert_eq!(des.scene.carries[0].object, Some(picked.id));
        // Grasp and carry belong to the picked cube, the place to the table.
        let grasp = des
            .stages
            .iter()
            .find(|s| s.kind == StageKind::Grasp)
            .unwrap();
        assert_eq!(grasp.object, Some(picked.id));
        let place = des
            .stages
            .iter()
            .find(|s| s.kind == StageKind::Place)
            .unwrap();
        assert_eq!(place.object, None);
        assert!(grasp.start < des.scene.carries[0].close && grasp.end > des.scene.carries[0].close);
        assert!(place.start < des.scene.carries[0].open && place.end > des.scene.carries[0].open);
        // The table is found where the scene put it (z = 0), not assumed.
        assert!(des.scene.table.height_m(&Vector3::zeros()).abs() < 2e-3);
        check_invariants(&source, 0..3);
    }
}

#[test]
fn hand_set_perturbation_moves_the_grasp_with_the_object() {
    let source = synthetic(3);
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    let picked = des
        .scene
        .objects
        .iter()
        .find(|o| o.label == Some(scenes::PICKED))
        .unwrap()
        .id;
    let mut perturbations = vec![Pose::identity(); des.scene.objects.len()];
    let centroid = des.scene.objects[picked].world_from_obj.translation.vector;
    perturbations[picked] = planar(
        &centroid,
        &Vector3::new(0.02, -0.01, 0.0),
        &Vector3::z(),
        0.05,
    );
    let edit = des.edit(&perturbations).unwrap();
    let close = des.scene.carries[0].close;
    // At the closing the gripper holds the cube where the perturbation put it.
    let expected = perturbations[picked] * source.world_from_ee()[close];
    assert_pose_eq(&edit.world_from_ee[close], &expected, 1e-9, "grasp pose");
    // The cube's points before the grasp moved by the perturbation.
    let n = source.points_per_frame();
    let moved = des.apply(&edit);
    let i = (0..n)
        .find(|&i| des.scene.classes[i] == PointClass::Object(picked))
        .unwrap();
    let p = source.frame_points(0)[i];
    let want =
        perturbations[picked] * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
    let got = moved[i];
    assert!(
        (Vector3::new(f64::from(got[0]), f64::from(got[1]), f64::from(got[2])) - want.coords)
            .norm()
            < 1e-6
    );
    // A wrong number of perturbations is an error, not a panic.
    assert!(des.edit(&[]).is_err());
}

#[test]
fn perturbations_that_leave_the_table_are_rejected_and_counted() {
    let source = synthetic(4);
    let config = DesConfig {
        translate_m: 5.0,
        max_attempts: 20,
        ..DesConfig::default()
    };
    let des = Des::new(Arc::new(source.clone()), config).unwrap();
    match des.augment(0) {
        Err(umr_core::des::DesError::NoValidPerturbation {
            attempts,
            rejections,
        }) => {
            assert_eq!(attempts, 20);
            assert_eq!(rejections.values().sum::<usize>(), 20);
            assert!(rejections.contains_key("off_table"), "{rejections:?}");
        }
        Ok(a) => panic!("accepted {:?}", a.perturbations),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn shared_episodes_keep_every_invariant() {
    for source in shared_episodes() {
        check_invariants(&source, 0..2);
    }
}

#[test]
fn an_episode_without_foreground_or_labels_is_a_clear_error() {
    let scene = scenes::pick_and_place(80, [0.1, 0.0], [0.25, 0.15], [-0.15, 0.2], 5);
    let error = Des::new(Arc::new(scene.episode), DesConfig::default())
        .err()
        .unwrap();
    assert!(error.to_string().contains("umr segment"), "{error}");
}

/// The episode with the teacher's foreground layer added (no labels).
fn segmented(episode: Episode) -> Episode {
    let shared = Arc::new(episode);
    let segmentation = umr_core::segmentation::segment(
        Arc::clone(&shared),
        &umr_core::segmentation::TeacherConfig::default(),
        &mut |_, _| true,
    )
    .unwrap();
    let mut episode = Episode::clone(&shared);
    segmentation.apply_to(&mut episode).unwrap();
    episode
}

#[test]
fn objects_from_the_teacher_foreground_without_labels() {
    // The shared episode: one object, the cube, where the simulator put it.
    let file = umr_tests::shared_episode_path(0);
    let source = segmented(read_npz_file(&file).unwrap());
    let truth = read_npz_arrays(&std::fs::read(file.with_extension("truth.npz")).unwrap()).unwrap();
    let (_, obj_pose) = truth.into_iter().find(|(k, _)| k == "obj_pose").unwrap();
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    assert_eq!(
        des.scene.objects.len(),
        1,
        "{:?}",
        des.scene
            .objects
            .iter()
            .map(|o| o.world_from_obj.translation.vector)
            .collect::<Vec<_>>()
    );
    let r = des.scene.reference_frame;
    let cube = Vector3::new(
        obj_pose.data.get_f64(r * 16 + 3).unwrap(),
        obj_pose.data.get_f64(r * 16 + 7).unwrap(),
        obj_pose.data.get_f64(r * 16 + 11).unwrap(),
    );
    let found = des.scene.objects[0].world_from_obj.translation.vector;
    // The centroid of the visible faces lies within the 5 cm cube.
    assert!((found - cube).norm() < 0.025, "{found:?} vs {cube:?}");
    assert!(des.scene.objects[0].movable);
    check_invariants(&source, 0..1);
    // The synthetic scene: the picked cube is found, grasped and perturbed; the untouched one
    // is an object too (an obstacle at least).
    let scene = scenes::pick_and_place(120, [0.1, 0.0], [0.25, 0.15], [-0.15, 0.2], 6);
    let source = segmented(scene.episode);
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    assert_eq!(des.scene.objects.len(), 2);
    let grasped = des.scene.carries[0].object.unwrap();
    assert!(des.scene.objects[grasped].movable);
    let c = des.scene.objects[grasped].world_from_obj.translation.vector;
    assert!(
        (c.xy() - nalgebra::Vector2::new(0.1, 0.0)).norm() < 0.02,
        "{c:?}"
    );
    check_invariants(&source, 0..1);
}
