//! The Data-Efficient Strategy: stages, and the invariants of an edited demonstration on a
//! synthetic pick-and-place (labels from the scene) and on the robosuite episodes kept in the
//! repository (labels from their ground truth, added as the episode's `labels` layer); the
//! regenerated free-space motion against an independent minimum-jerk blend; the table fit,
//! the clustering and the sampler against references of their own.

// Exact float comparisons are deliberate: unchanged points must be bit-identical.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)]

use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use umr_core::des::perturbation::planar;
use umr_core::des::{Des, DesConfig, ObjectRole, PointClass, StageKind};
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::{Episode, Layer};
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

/// The robosuite episodes kept in the repository, with their truth labels as the `labels`
/// layer.
fn robosuite_episodes() -> Vec<Episode> {
    umr_tests::robosuite_lift_episodes()
        .iter()
        .map(|source| source.read_labelled().0)
        .collect()
}

/// The id of the synthetic scene's picked cube.
fn picked_id(des: &Des) -> usize {
    des.scene()
        .objects
        .iter()
        .find(|o| o.label == Some(scenes::PICKED))
        .unwrap()
        .id
}

/// Perturbations that move the picked cube by `offset_m` and turn it by `yaw_rad` about the
/// vertical through its centroid; every other object stays.
fn moving_picked(des: &Des, offset_m: &Vector3<f64>, yaw_rad: f64) -> Vec<Pose> {
    let picked = picked_id(des);
    let mut perturbations = vec![Pose::identity(); des.scene().objects.len()];
    let centroid = des.scene().objects[picked]
        .world_from_obj
        .translation
        .vector;
    perturbations[picked] = planar(&centroid, offset_m, &Vector3::z(), yaw_rad);
    perturbations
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
    assert!(!des.scene().objects.is_empty(), "no object found");
    let kinds: Vec<StageKind> = des.stages().iter().map(|s| s.kind).collect();
    for kind in [StageKind::Grasp, StageKind::Carry, StageKind::Place] {
        assert!(kinds.contains(&kind), "no {kind:?} stage in {kinds:?}");
    }
    // Stages tile the episode.
    assert_eq!(des.stages()[0].start, 0);
    assert_eq!(des.stages().last().unwrap().end, source.frames());
    for w in des.stages().windows(2) {
        assert_eq!(w[0].end, w[1].start);
    }
    let (src_t, src_r) = umr_core::des::edit::largest_steps(world_from_ee);
    for seed in seeds {
        let a = des.augment(seed).unwrap();
        let edited = &a.edit().world_from_ee;
        assert_eq!(edited.len(), source.frames());
        // Interaction segments move rigidly with their object.
        for stage in des.stages().iter().filter(|s| s.is_skill()) {
            let p = stage
                .object
                .map_or_else(Pose::identity, |j| a.perturbations()[j]);
            for t in stage.start..stage.end {
                let c = edited[t] * world_from_ee[t].inverse();
                assert_pose_eq(&c, &p, 1e-9, &format!("seed {seed} frame {t}"));
            }
        }
        // A held object keeps its pose relative to the end-effector.
        for carry in &des.scene().carries {
            let Some(j) = carry.object else { continue };
            for t in carry.close..carry.open {
                for i in 0..n {
                    if des.scene().classes[t * n + i] != PointClass::Object(j) {
                        continue;
                    }
                    let q = source.frame_points(t)[i];
                    let q2 = a.points()[t * n + i];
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
        for (k, class) in des.scene().classes.iter().enumerate() {
            if *class == PointClass::Background {
                assert_eq!(a.points()[k], source.points()[k]);
            }
        }
        for t in 0..source.frames() {
            let h = des.scene().table.height_m(&edited[t].translation.vector);
            let h_src = des
                .scene()
                .table
                .height_m(&world_from_ee[t].translation.vector);
            assert!(h >= h_src.min(0.0) - 1e-9, "seed {seed} frame {t}: {h}");
        }
        let (t_max, r_max) = umr_core::des::edit::largest_steps(edited);
        let limits = des.config();
        assert!(
            t_max <= limits.step_scale * src_t + limits.step_margin_m + 1e-12,
            "{t_max} vs {src_t}"
        );
        assert!(
            r_max <= limits.step_scale * src_r + limits.step_margin_rad + 1e-12,
            "{r_max} vs {src_r}"
        );
        // Same seed, same output; another seed, another.
        let again = des.augment(seed).unwrap();
        assert_eq!(again.points(), a.points());
        assert_eq!(again.edit().world_from_ee, a.edit().world_from_ee);
        let other = des.augment(seed + 1000).unwrap();
        assert_ne!(other.points(), a.points());
        // The whole episode keeps the source's frames, gripper and layers.
        let episode = des.episode(&a).unwrap();
        assert_eq!(episode.gripper(), source.gripper());
        assert_eq!(episode.timestamps_s(), source.timestamps_s());
        assert_eq!(episode.layers(), source.layers());
        assert_eq!(episode.instruction(), source.instruction());
    }
    // The identity perturbation returns the source exactly.
    let identity = vec![Pose::identity(); des.scene().objects.len()];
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
            des.scene().objects.len(),
            2,
            "{:?}",
            des.scene()
                .objects
                .iter()
                .map(|o| o.label)
                .collect::<Vec<_>>()
        );
        let picked = des
            .scene()
            .objects
            .iter()
            .find(|o| o.label == Some(scenes::PICKED))
            .unwrap();
        assert_eq!(des.scene().carries.len(), 1);
        assert_eq!(des.scene().carries[0].object, Some(picked.id));
        // Grasp and carry belong to the picked cube, the place to the table.
        let grasp = des
            .stages()
            .iter()
            .find(|s| s.kind == StageKind::Grasp)
            .unwrap();
        assert_eq!(grasp.object, Some(picked.id));
        let place = des
            .stages()
            .iter()
            .find(|s| s.kind == StageKind::Place)
            .unwrap();
        assert_eq!(place.object, None);
        assert!(
            grasp.start < des.scene().carries[0].close && grasp.end > des.scene().carries[0].close
        );
        assert!(
            place.start < des.scene().carries[0].open && place.end > des.scene().carries[0].open
        );
        // The table is found where the scene put it (z = 0), not assumed.
        assert!(des.scene().table.height_m(&Vector3::zeros()).abs() < 2e-3);
        check_invariants(&source, 0..3);
    }
}

#[test]
fn hand_set_perturbation_moves_the_grasp_with_the_object() {
    let source = synthetic(3);
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    let picked = picked_id(&des);
    let perturbations = moving_picked(&des, &Vector3::new(0.02, -0.01, 0.0), 0.05);
    let edit = des.edit(&perturbations).unwrap();
    let close = des.scene().carries[0].close;
    // At the closing the gripper holds the cube where the perturbation put it.
    let expected = perturbations[picked] * source.world_from_ee()[close];
    assert_pose_eq(&edit.world_from_ee[close], &expected, 1e-9, "grasp pose");
    // The cube's points before the grasp moved by the perturbation.
    let n = source.points_per_frame();
    let moved = des.apply(&edit);
    let i = (0..n)
        .find(|&i| des.scene().classes[i] == PointClass::Object(picked))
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
        Ok(a) => panic!("accepted {:?}", a.perturbations()),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn robosuite_episodes_keep_every_invariant() {
    for source in robosuite_episodes() {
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
    // A robosuite episode without its labels: one object, the cube, where the simulator put it.
    let robosuite = &umr_tests::robosuite_lift_episodes()[0];
    let (labelled, truth) = robosuite.read_labelled();
    let mut parts = labelled.into_parts();
    parts.layers.clear();
    let source = segmented(Episode::new(parts).unwrap());
    let obj_pose = truth.obj_pose.unwrap();
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    assert_eq!(
        des.scene().objects.len(),
        1,
        "{:?}",
        des.scene()
            .objects
            .iter()
            .map(|o| o.world_from_obj.translation.vector)
            .collect::<Vec<_>>()
    );
    let r = des.scene().reference_frame;
    let cube = Vector3::new(
        obj_pose[r][(0, 3)],
        obj_pose[r][(1, 3)],
        obj_pose[r][(2, 3)],
    );
    let found = des.scene().objects[0].world_from_obj.translation.vector;
    // The centroid of the visible faces lies within the 5 cm cube.
    assert!((found - cube).norm() < 0.025, "{found:?} vs {cube:?}");
    assert_eq!(des.roles(), [ObjectRole::Carried]);
    assert!(des.is_perturbed(0));
    check_invariants(&source, 0..1);
    // The synthetic scene: the picked cube is found, grasped and perturbed; the untouched one
    // is an object too (an obstacle at least).
    let scene = scenes::pick_and_place(120, [0.1, 0.0], [0.25, 0.15], [-0.15, 0.2], 6);
    let source = segmented(scene.episode);
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    assert_eq!(des.scene().objects.len(), 2);
    let grasped = des.scene().carries[0].object.unwrap();
    assert_eq!(des.roles()[grasped], ObjectRole::Carried);
    assert_eq!(des.roles()[1 - grasped], ObjectRole::Obstacle);
    assert!(des.is_perturbed(grasped));
    let c = des.scene().objects[grasped]
        .world_from_obj
        .translation
        .vector;
    assert!(
        (c.xy() - nalgebra::Vector2::new(0.1, 0.0)).norm() < 0.02,
        "{c:?}"
    );
    check_invariants(&source, 0..1);
}

/// The regenerated motion as the module docs of `des::edit` define it, computed here on its
/// own: skills take their object's perturbation (identity for the table), free space blends
/// from the previous skill's correction (identity at the start) to the next one's along a
/// minimum-jerk profile (translation linear, rotation slerp), and keeps the last after the
/// last skill.
fn reference_corrections(stages: &[umr_core::des::Stage], perturbations: &[Pose]) -> Vec<Pose> {
    let frames = stages.last().unwrap().end;
    let of = |s: &umr_core::des::Stage| s.object.map_or_else(Pose::identity, |j| perturbations[j]);
    let mut out = vec![Pose::identity(); frames];
    for (k, stage) in stages.iter().enumerate() {
        if stage.is_skill() {
            out[stage.start..stage.end].fill(of(stage));
            continue;
        }
        let from = stages[..k]
            .iter()
            .rev()
            .find(|s| s.is_skill())
            .map_or_else(Pose::identity, of);
        let to = stages[k + 1..].iter().find(|s| s.is_skill()).map(of);
        let (a, b) = (stage.start, stage.end);
        for (t, slot) in out.iter_mut().enumerate().take(b).skip(a) {
            *slot = match to {
                None => from,
                Some(to) => {
                    let u = if a == 0 {
                        t as f64 / b as f64
                    } else {
                        (t - a + 1) as f64 / (b - a + 1) as f64
                    };
                    let s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
                    let translation = from.translation.vector.lerp(&to.translation.vector, s);
                    let rotation = from.rotation.slerp(&to.rotation, s);
                    Pose::from_parts(translation.into(), rotation)
                }
            };
        }
    }
    out
}

#[test]
fn regenerated_free_space_motion_is_the_minimum_jerk_blend_of_the_skill_corrections() {
    let source = synthetic(7);
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    let picked = picked_id(&des);
    // Away from the untouched cube, so that no clearance raise applies.
    let perturbations = moving_picked(&des, &Vector3::new(0.02, -0.01, 0.0), 0.05);
    let edit = des.edit(&perturbations).unwrap();
    let expected = reference_corrections(des.stages(), &perturbations);
    let world_from_ee = source.world_from_ee();
    for t in 0..source.frames() {
        let want = expected[t] * world_from_ee[t];
        assert_pose_eq(&edit.world_from_ee[t], &want, 1e-9, &format!("frame {t}"));
        assert_pose_eq(&edit.corrections[t], &expected[t], 1e-9, &format!("C_{t}"));
    }
    // The edited demonstration starts where the source starts, and every skill moved.
    assert_pose_eq(&edit.world_from_ee[0], &world_from_ee[0], 1e-12, "start");
    assert!(
        des.stages()
            .iter()
            .filter(|s| s.object == Some(picked) && s.is_skill())
            .all(|s| edit.world_from_ee[s.start] != world_from_ee[s.start])
    );
}

#[test]
fn a_perturbation_whose_regenerated_motion_steps_too_far_is_rejected() {
    // Step limits equal to the source's own steps: a perturbation passes only if the
    // regenerated motion (computed independently) steps no farther than the source anywhere.
    let source = synthetic(7);
    let config = DesConfig {
        step_scale: 1.0,
        step_margin_m: 0.0,
        step_margin_rad: 10.0,
        ..DesConfig::default()
    };
    let des = Des::new(Arc::new(source.clone()), config).unwrap();
    let world_from_ee = source.world_from_ee();
    let (src_t, _) = umr_core::des::edit::largest_steps(world_from_ee);
    let mut accepted = 0;
    let mut rejected = 0;
    for offset_m in [0.0, 0.002, 0.005, 0.01, 0.03, 0.08] {
        let perturbations = moving_picked(&des, &Vector3::new(offset_m, -offset_m, 0.0), 0.0);
        let expected: Vec<Pose> = reference_corrections(des.stages(), &perturbations)
            .iter()
            .zip(world_from_ee)
            .map(|(c, t)| c * t)
            .collect();
        let (new_t, _) = umr_core::des::edit::largest_steps(&expected);
        match des.edit(&perturbations) {
            Ok(_) => {
                assert!(
                    new_t <= src_t + 1e-12,
                    "{offset_m}: accepted {new_t} > {src_t}"
                );
                accepted += 1;
            }
            Err(umr_core::des::DesError::Rejected("step_limit")) => {
                assert!(new_t > src_t, "{offset_m}: rejected {new_t} <= {src_t}");
                rejected += 1;
            }
            // Rejected by an earlier check (the object off the table): says nothing here.
            Err(umr_core::des::DesError::Rejected(_)) => {}
            Err(e) => panic!("{e}"),
        }
    }
    // Both outcomes were exercised: no shift at all, and a shift of 8 cm.
    assert!(
        accepted >= 1 && rejected >= 1,
        "{accepted} accepted, {rejected} rejected"
    );
}

/// A least-squares plane through `points`: the centroid and the eigenvector of the smallest
/// eigenvalue of their covariance, pointing up.
fn least_squares_plane(points: &[Vector3<f64>]) -> (Vector3<f64>, f64) {
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector3<f64>>() / n;
    let covariance = points
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<nalgebra::Matrix3<f64>>()
        / n;
    let eigen = nalgebra::SymmetricEigen::new(covariance);
    let mut normal = eigen
        .eigenvectors
        .column(eigen.eigenvalues.imin())
        .into_owned();
    if normal.z < 0.0 {
        normal = -normal;
    }
    (normal, normal.dot(&mean))
}

#[test]
fn table_plane_fit_finds_tilted_planes_among_outliers_as_least_squares_does() {
    use umr_core::cloud::TablePlane;
    use umr_core::rng::SplitMix64;
    for seed in 0..8u64 {
        let mut rng = SplitMix64::new(seed);
        let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
        // A plane tilted up to 25° from horizontal, 2 mm of noise, and 35 % outliers above it.
        let tilt = uniform(0.0, 25f64.to_radians());
        let azimuth = uniform(0.0, std::f64::consts::TAU);
        let normal = Vector3::new(
            tilt.sin() * azimuth.cos(),
            tilt.sin() * azimuth.sin(),
            tilt.cos(),
        );
        let offset = uniform(0.5, 1.0);
        let u = normal.cross(&Vector3::x()).normalize();
        let v = normal.cross(&u);
        let mut inliers = Vec::new();
        let mut points = Vec::new();
        for i in 0..1500 {
            let p = if i % 20 < 13 {
                let q = normal * (offset + uniform(-0.002, 0.002))
                    + u * uniform(-0.4, 0.4)
                    + v * uniform(-0.3, 0.3);
                inliers.push(q);
                q
            } else {
                normal * (offset + uniform(0.02, 0.4))
                    + u * uniform(-0.4, 0.4)
                    + v * uniform(-0.3, 0.3)
            };
            points.push([p.x as f32, p.y as f32, p.z as f32]);
        }
        let fit = TablePlane::fit(&points, 0.005, seed).unwrap();
        let (ls_normal, ls_offset) = least_squares_plane(&inliers);
        let angle = fit.normal.angle(&ls_normal);
        assert!(angle < 2e-3, "seed {seed}: normal off by {angle} rad");
        assert!((fit.offset_m - ls_offset).abs() < 1e-3, "seed {seed}");
        assert!(fit.normal.angle(&normal) < 5e-3, "seed {seed}");
        // The inlier count is the true inliers' (within the noise band), not the outliers'.
        assert!(
            fit.inliers >= inliers.len() * 98 / 100 && fit.inliers <= inliers.len() + 10,
            "seed {seed}: {} of {}",
            fit.inliers,
            inliers.len()
        );
        // The extent spans the 1st to 99th percentile of the inliers in the plane.
        let along_u: Vec<f64> = inliers.iter().map(|q| fit.axes[0].dot(q)).collect();
        let (lo, hi) = along_u
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        assert!(
            fit.extent[0][0] > lo && fit.extent[1][0] < hi,
            "seed {seed}"
        );
        let width = fit.extent[1][0] - fit.extent[0][0];
        assert!(
            width > 0.9 * (hi - lo),
            "seed {seed}: {width} of {}",
            hi - lo
        );
    }
    // A wall (normal 60° from vertical) is no table, nor is a cloud with no plane of 10 %.
    let wall: Vec<[f32; 3]> = (0..400)
        .map(|i| {
            let (a, b) = ((i % 20) as f32 * 0.02, (i / 20) as f32 * 0.02);
            [a * 0.5, b, a * 0.866]
        })
        .collect();
    assert!(TablePlane::fit(&wall, 0.005, 1).is_none());
    let mut rng = SplitMix64::new(3);
    let scatter: Vec<[f32; 3]> = (0..400)
        .map(|_| {
            [
                rng.next_f64() as f32,
                rng.next_f64() as f32,
                rng.next_f64() as f32,
            ]
        })
        .collect();
    assert!(TablePlane::fit(&scatter, 0.001, 1).is_none());
    assert!(TablePlane::fit(&scatter[..2], 0.001, 1).is_none());
}

#[test]
fn the_perturbation_sampler_is_uniform_on_its_disc_and_yaw_range() {
    use umr_core::des::PlanarPerturbation;
    use umr_core::rng::SplitMix64;
    let (radius, yaw) = (0.1, 0.5);
    let mut rng = SplitMix64::new(42);
    let draws: Vec<PlanarPerturbation> = (0..40_000)
        .map(|_| PlanarPerturbation::sample(&mut rng, radius, yaw))
        .collect();
    let n = draws.len() as f64;
    let mean = |f: &dyn Fn(&PlanarPerturbation) -> f64| draws.iter().map(f).sum::<f64>() / n;
    let r2 = |p: &PlanarPerturbation| p.offset_u_m.powi(2) + p.offset_v_m.powi(2);
    // Support: the disc and the yaw interval.
    assert!(draws.iter().all(|p| r2(p) <= radius * radius + 1e-15));
    assert!(draws.iter().all(|p| p.yaw_rad.abs() <= yaw));
    // Moments of a uniform disc of radius R: E[u] = E[v] = 0, E[r²] = R²/2, P(r < R/2) = 1/4;
    // of a uniform yaw on [−A, A]: E = 0, E[θ²] = A²/3. Tolerances are about 5 standard errors.
    let se = |variance: f64| 5.0 * (variance / n).sqrt();
    assert!(mean(&|p| p.offset_u_m).abs() < se(radius * radius / 4.0));
    assert!(mean(&|p| p.offset_v_m).abs() < se(radius * radius / 4.0));
    let r4 = radius.powi(4);
    assert!((mean(&r2) - radius * radius / 2.0).abs() < se(r4 / 12.0));
    let inner = mean(&|p| f64::from(u8::from(r2(p) < radius * radius / 4.0)));
    assert!((inner - 0.25).abs() < se(0.25 * 0.75));
    assert!(mean(&|p| p.yaw_rad).abs() < se(yaw * yaw / 3.0));
    assert!((mean(&|p| p.yaw_rad.powi(2)) - yaw * yaw / 3.0).abs() < se(yaw.powi(4) * 4.0 / 45.0));
    // The angle about the disc is uniform too: each quadrant holds a quarter.
    let quadrant = mean(&|p| f64::from(u8::from(p.offset_u_m > 0.0 && p.offset_v_m > 0.0)));
    assert!((quadrant - 0.25).abs() < se(0.25 * 0.75));
}

#[test]
fn a_checked_export_writes_only_what_passes_and_lists_the_rest_as_dropped() {
    use umr_core::des::{Check, ExportError, ExportOptions, export_checked};
    use umr_core::episode::Compression;

    let des = Des::new(Arc::new(synthetic(3)), DesConfig::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let options = ExportOptions {
        count: 4,
        seed: 10,
        out: dir.path().to_path_buf(),
        stem: "pick".into(),
        source: "pick.npz".into(),
        compression: Compression::Stored,
    };
    let mut checked = Vec::new();
    let summary = export_checked(
        &des,
        &options,
        &mut |_| true,
        &mut |augmentation, edited| {
            // The check sees the edited episode, the one that would be written.
            let planned = &augmentation.edit().world_from_ee;
            assert_eq!(edited.world_from_ee().len(), planned.len());
            for (a, b) in edited.world_from_ee().iter().zip(planned) {
                assert_pose_eq(a, b, 1e-9, "the checked episode's pose");
            }
            checked.push(augmentation.seed());
            if augmentation.seed() % 2 == 0 {
                Check::Keep
            } else {
                Check::Drop(format!("seed {} dropped", augmentation.seed()))
            }
        },
    )
    .unwrap();
    assert_eq!(checked, vec![10, 11, 12, 13]);
    let written: Vec<&str> = summary
        .report
        .episodes
        .iter()
        .map(|e| e.file.as_str())
        .collect();
    assert_eq!(written, vec!["pick_des_0.npz", "pick_des_2.npz"]);
    assert!(dir.path().join("pick_des_0.npz").exists());
    assert!(!dir.path().join("pick_des_1.npz").exists());
    assert!(!dir.path().join("pick_des_3.npz").exists());
    let dropped: Vec<(u64, &str)> = summary
        .report
        .dropped
        .iter()
        .map(|d| (d.seed, d.error.as_str()))
        .collect();
    assert_eq!(
        dropped,
        vec![(11, "seed 11 dropped"), (13, "seed 13 dropped")]
    );
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("des.json")).unwrap()).unwrap();
    assert_eq!(record["dropped"][1]["seed"], 13);
    assert_eq!(record["episodes"].as_array().unwrap().len(), 2);

    // An abort stops the run at that output; what was written before stays listed.
    let again = tempfile::tempdir().unwrap();
    let options = ExportOptions {
        out: again.path().to_path_buf(),
        ..options
    };
    let error = export_checked(&des, &options, &mut |_| true, &mut |augmentation, _| {
        if augmentation.seed() == 11 {
            Check::Abort("the link dropped".into())
        } else {
            Check::Keep
        }
    })
    .unwrap_err();
    assert!(
        matches!(&error, ExportError::Check { index: 1, reason } if reason == "the link dropped"),
        "{error}"
    );
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(again.path().join("des.json")).unwrap()).unwrap();
    assert_eq!(record["episodes"].as_array().unwrap().len(), 1);
    assert!(!again.path().join("pick_des_1.npz").exists());
}

#[test]
fn with_the_robots_limits_set_every_variant_keeps_them_and_the_others_are_redrawn() {
    use umr_core::robot::safety::{SafetyLimits, check_trajectory};
    use umr_core::robot::trajectory::Trajectory;

    let source = Arc::new(synthetic(4));
    let times = source.timestamps_s().to_vec();
    let gripper = source.gripper().to_vec();
    let motion_of = |poses: &[Pose]| {
        Trajectory::from_demonstration(poses, &gripper, &times, 0, None, &poses[0], gripper[0])
            .unwrap()
    };
    let anywhere = |limits: SafetyLimits| SafetyLimits {
        workspace_min_m: [f64::NEG_INFINITY; 3],
        workspace_max_m: [f64::INFINITY; 3],
        ..limits
    };
    // Limits 2 % above the source's own peaks: a variant that moves faster is redrawn.
    let source_limits = {
        let points = motion_of(source.world_from_ee()).points;
        let (mut speed, mut rate, mut accel, mut angular_accel) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut previous: Option<(Vector3<f64>, f64, f64)> = None;
        for w in points.windows(2) {
            let dt = w[1].time_s - w[0].time_s;
            let v =
                (w[1].base_from_ee.translation.vector - w[0].base_from_ee.translation.vector) / dt;
            let r = umr_core::geometry::se3::rotation_distance_rad(
                &w[0].base_from_ee,
                &w[1].base_from_ee,
            ) / dt;
            speed = speed.max(v.norm());
            rate = rate.max(r);
            if let Some((v0, r0, dt0)) = previous {
                let mean_dt = 0.5 * (dt + dt0);
                accel = accel.max((v - v0).norm() / mean_dt);
                angular_accel = angular_accel.max((r - r0).abs() / mean_dt);
            }
            previous = Some((v, r, dt));
        }
        SafetyLimits {
            max_speed_m_s: speed * 1.02,
            max_accel_m_s2: accel * 1.02,
            max_angular_rate_rad_s: rate.max(0.01) * 1.02,
            max_angular_accel_rad_s2: angular_accel.max(0.1) * 1.02,
            ..SafetyLimits::default()
        }
    };
    let free = Des::new(Arc::clone(&source), DesConfig::default()).unwrap();
    let bounded = Des::new(
        Arc::clone(&source),
        DesConfig {
            motion_limits: Some(source_limits),
            ..DesConfig::default()
        },
    )
    .unwrap();
    let (mut redrawn, mut accepted) = (0, 0);
    for seed in 0..12 {
        let Ok(a) = bounded.augment(seed) else {
            continue;
        };
        accepted += 1;
        let motion = motion_of(&a.edit().world_from_ee);
        assert!(
            check_trajectory(
                &motion,
                &motion.points[0].base_from_ee,
                &anywhere(source_limits)
            )
            .is_ok(),
            "seed {seed} breaks the limits"
        );
        redrawn += a.rejections().get("robot_limits").copied().unwrap_or(0);
    }
    assert!(
        redrawn > 0,
        "the limits never rejected a draw: the test shows nothing"
    );
    assert!(accepted > 0, "no draw kept the limits");
    // Without limits the same seeds give draws that break them.
    let breaking = (0..12)
        .filter_map(|seed| free.augment(seed).ok())
        .filter(|a| {
            let motion = motion_of(&a.edit().world_from_ee);
            check_trajectory(
                &motion,
                &motion.points[0].base_from_ee,
                &anywhere(source_limits),
            )
            .is_err()
        })
        .count();
    assert!(breaking > 0);
}
