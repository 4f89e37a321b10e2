//! Motion-aware segmentation: the k-d tree against brute force, the laws of the co-motion
//! evidence g on synthetic episodes, the teacher's quality on a synthetic pick-and-place with
//! a second, untouched object, and on the robosuite episodes kept in the repository (reduced
//! from the shared ones) against their ground truth.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use umr_core::cloud::box_tree::BoxTree;
use umr_core::cloud::cell_grid::CellGrid;
use umr_core::cloud::nearest::{CloudTree, brute_force_nearest_distance_m};
use umr_core::rng::SplitMix64;
use umr_core::segmentation::comotion::{
    EgoClouds, co_motion_frame, co_motion_frame_counted, motion_weight, offset_targets, residuals,
};
use umr_core::segmentation::config::Aggregation;
use umr_core::segmentation::{LabelRoles, TeacherConfig, evaluate, segment};
use umr_tests::scenes::{self, GRIPPER};

fn random_cloud(rng: &mut SplitMix64, n: usize, scale: f32) -> Vec<[f32; 3]> {
    let mut u = || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * scale;
    (0..n).map(|_| [u(), u(), u() * 0.3]).collect()
}

#[test]
fn tree_distances_equal_brute_force_on_seeded_random_clouds() {
    for seed in 0..5 {
        let mut rng = SplitMix64::new(seed);
        let cloud = random_cloud(&mut rng, 500 + 300 * seed as usize, 1.0);
        let tree = CloudTree::new(&cloud);
        for q in random_cloud(&mut rng, 400, 1.6) {
            let exact = brute_force_nearest_distance_m(&cloud, q);
            let fast = tree.nearest_distance_m(q);
            assert!(
                (exact - fast).abs() <= 1e-6,
                "seed {seed}: {q:?}: {exact} vs {fast}"
            );
            let bounded = tree.nearest_within_m(q, 0.05);
            assert_eq!(bounded.is_some(), exact <= 0.05, "{q:?}");
        }
    }
    assert!(
        CloudTree::new(&[])
            .nearest_distance_m([0.0; 3])
            .is_infinite()
    );
}

/// Clouds of the shapes the teacher meets: a volume, a flat table (no extent in z), a table
/// with a small dense object and a sparse arm above it, one point, and repeated points.
fn test_clouds(rng: &mut SplitMix64) -> Vec<(&'static str, Vec<[f32; 3]>)> {
    let mut u = || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
    let volume: Vec<[f32; 3]> = (0..700).map(|_| [u(), u(), u()]).collect();
    let table: Vec<[f32; 3]> = (0..900)
        .map(|_| [u() * 1.2 - 0.6, u() * 0.8, 0.0])
        .collect();
    let mut scene = table.clone();
    scene.extend((0..300).map(|_| [0.1 + 0.04 * u(), 0.3 + 0.04 * u(), 0.04 * u()]));
    scene.extend((0..60).map(|_| {
        let s = u();
        [0.5 * s, 0.2, 0.1 + 0.6 * s]
    }));
    vec![
        ("volume", volume),
        ("table", table),
        ("scene", scene),
        ("one point", vec![[0.2, -0.1, 0.3]]),
        ("repeated", vec![[0.5, 0.5, 0.5]; 40]),
    ]
}

/// The `CloudTree` and `BoxTree` questions besides the plain nearest distance, at `q`, against
/// brute force: two at once, the second nearest, the cheap upper bound and bounded questions.
fn check_cloud_tree_questions(
    name: &str,
    cloud: &[[f32; 3]],
    tree: &CloudTree,
    boxes: &BoxTree,
    q: [f32; 3],
) {
    let exact = brute_force_nearest_distance_m(cloud, q);
    let close = |d: f32| (d - exact).abs() <= 1e-6 * (1.0 + exact);
    // Two questions at once, for a point near q (same cell, mostly) and one far away.
    for other in [
        [q[0] + 0.002, q[1] - 0.001, q[2]],
        [q[0] + 0.3, q[1], q[2] - 0.2],
    ] {
        let (d_q, d_other) = tree.nearest_pair_m(q, other);
        let exact_other = brute_force_nearest_distance_m(cloud, other);
        assert!(close(d_q), "{name} {q:?}");
        assert!(
            (d_other - exact_other).abs() <= 1e-6 * (1.0 + exact_other),
            "{name} {other:?}"
        );
    }
    // The second nearest (the spacing estimate's question) by brute force.
    let mut all: Vec<f32> = cloud
        .iter()
        .map(|c| (c[0] - q[0]).powi(2) + (c[1] - q[1]).powi(2) + (c[2] - q[2]).powi(2))
        .collect();
    all.sort_by(f32::total_cmp);
    let second = all.get(1).copied().unwrap_or(f32::INFINITY);
    let got = boxes.second_nearest_sq(q);
    assert!(
        got.to_bits() == second.to_bits() || (got - second).abs() <= 1e-6 * (1.0 + second),
        "{name} {q:?}: {got} vs {second}"
    );
    // The cheap upper bound is one, and a bounded question gives min(d², bound).
    assert!(
        tree.nearest_upper_sq(q).sqrt() >= exact - 1e-6,
        "{name} {q:?}"
    );
    for bound in [
        exact * 0.5,
        exact * 0.999,
        exact * 1.001 + 1e-6,
        exact * 3.0 + 0.01,
    ] {
        let got = tree.nearest_distance_sq_below(q, bound * bound);
        if bound < exact * 0.9999 {
            assert_eq!(
                got.to_bits(),
                (bound * bound).to_bits(),
                "{name} {q:?} {bound}"
            );
        } else if bound > exact * 1.0001 {
            assert!(close(got.sqrt()), "{name} {q:?} above {bound}: {got}");
        }
    }
}

#[test]
fn grid_box_tree_and_cloud_tree_equal_brute_force_near_and_far() {
    let mut rng = SplitMix64::new(11);
    for (name, cloud) in test_clouds(&mut rng) {
        let tree = CloudTree::new(&cloud);
        let boxes = BoxTree::new(&cloud).unwrap();
        let grids: Vec<CellGrid> = [0.01, 0.05, 0.3]
            .iter()
            .map(|&h| CellGrid::new(&cloud, h, 4.0).unwrap())
            .collect();
        let mut u = || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        // Queries on the cloud (jittered points), around it, and far outside its box.
        let mut queries: Vec<[f32; 3]> = cloud
            .iter()
            .step_by(7)
            .map(|p| {
                [
                    p[0] + 0.01 * (u() - 0.5),
                    p[1] + 0.01 * (u() - 0.5),
                    p[2] + 0.01 * u(),
                ]
            })
            .collect();
        queries.extend((0..300).map(|_| [2.0 * u() - 0.7, 2.0 * u() - 0.5, 1.5 * u() - 0.5]));
        queries.extend([[5.0, 5.0, 5.0], [-3.0, 0.0, 0.0], [0.0, 0.0, 0.0]]);
        for q in queries {
            let exact = brute_force_nearest_distance_m(&cloud, q);
            let close = |d: f32| (d - exact).abs() <= 1e-6 * (1.0 + exact);
            assert!(close(tree.nearest_distance_m(q)), "{name} {q:?}");
            assert!(close(boxes.nearest_distance_m(q)), "{name} {q:?}");
            for grid in &grids {
                for rings in [1, 2, 3] {
                    match grid.nearest_distance_sq(q, rings) {
                        Ok(sq) => assert!(close(sq.sqrt()), "{name} {q:?} {}", grid.cell_m()),
                        // Unsettled: what it gives is an upper bound of the answer.
                        Err(upper_sq) => assert!(upper_sq.sqrt() >= exact - 1e-6, "{name}"),
                    }
                }
            }
            check_cloud_tree_questions(name, &cloud, &tree, &boxes, q);
            // A bound below the answer is returned as it is; one above it is not.
            let below = exact * 0.5;
            assert!(
                (boxes.nearest_distance_sq_below(q, below * below) - below * below).abs() < 1e-9
            );
            let above = exact * 2.0 + 0.01;
            assert!(close(
                boxes.nearest_distance_sq_below(q, above * above).sqrt()
            ));
        }
    }
    // A point in the query's own cell farther than one two cells away: one ring must not
    // claim it, two rings find the nearer one.
    let cloud = [
        [0.0, 0.0, 0.0],
        [0.09, 0.21, 0.21],
        [0.299, 0.299, 0.299],
        [0.5, 0.5, 0.5],
    ];
    let grid = CellGrid::new(&cloud, 0.1, 64.0).unwrap();
    let q = [0.21, 0.21, 0.21];
    let upper = grid.nearest_distance_sq(q, 1).unwrap_err();
    assert!(
        (upper.sqrt() - 0.089 * 3f32.sqrt()).abs() < 1e-5,
        "{}",
        upper.sqrt()
    );
    let exact = grid.nearest_distance_sq(q, 2).unwrap();
    assert!((exact.sqrt() - 0.12).abs() < 1e-6, "{}", exact.sqrt());
    assert!(BoxTree::new(&[]).is_none());
    assert!(BoxTree::new(&[[f32::NAN, 0.0, 0.0]]).is_none());
    assert!(CellGrid::new(&[[0.0; 3]], 0.0, 4.0).is_none());
}

#[test]
fn residuals_equal_a_kiddo_k_d_tree_on_a_real_episode() {
    // The real sample demonstration: every point of a frame against its clouds a few frames
    // on, as it rides with the end-effector and as if it stayed put (the teacher's two
    // questions, near and far), answered by the teacher's structures and by kiddo.
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    let sample = umr_core::episode::npz::read_npz_file(&umr_tests::sample_path()).unwrap();
    let clouds = EgoClouds::new(&sample);
    let mut far = 0;
    for (t, target) in [(20, 28), (80, 79), (120, 136), (200, 169)] {
        let kd = ImmutableKdTree::<f32, 3>::new_from_slice(&clouds.clouds[target]).unwrap();
        let tree = &clouds.trees[target];
        for point in 0..clouds.clouds[t].len() {
            let (d_mov, d_sta) = residuals(&clouds, t, target, point);
            let x = clouds.clouds[t][point];
            let delta = clouds.world_from_ee[t].inverse() * clouds.world_from_ee[target];
            let p = nalgebra::Point3::new(f64::from(x[0]), f64::from(x[1]), f64::from(x[2]));
            let moved = delta.inverse() * p;
            for (q, ours) in [(x, d_mov), (moved.coords.cast::<f32>().into(), d_sta)] {
                let q: [f32; 3] = q;
                let theirs = kd
                    .query(&q)
                    .nearest_one::<SquaredEuclidean<f32>>()
                    .execute()
                    .distance
                    .sqrt();
                assert!(
                    (ours - theirs).abs() <= 1e-5 * (1.0 + theirs),
                    "{t}->{target}"
                );
                assert!((tree.nearest_distance_m(q) - theirs).abs() <= 1e-6 * (1.0 + theirs));
                far += usize::from(theirs > 0.02);
            }
        }
    }
    // Far questions were among them.
    assert!(far > 100, "{far}");
}

#[test]
fn co_moving_and_static_residuals_equal_brute_force() {
    let episode = scenes::attached_and_static_blobs(12, 60, 0.01, 3);
    let clouds = EgoClouds::new(&episode);
    for (t, target) in [(0, 4), (5, 1), (11, 3)] {
        // In E_{t+k}: the cloud of t+k, and the point moved as if static in the world.
        let delta = clouds.world_from_ee[t].inverse() * clouds.world_from_ee[target];
        for point in [0, 17, 59, 60, 99, 119] {
            let x = clouds.clouds[t][point];
            let p = nalgebra::Point3::new(f64::from(x[0]), f64::from(x[1]), f64::from(x[2]));
            let moved = delta.inverse() * p;
            let moved = [moved.x as f32, moved.y as f32, moved.z as f32];
            let (d_mov, d_sta) = residuals(&clouds, t, target, point);
            let target_cloud = &clouds.clouds[target];
            assert!((d_mov - brute_force_nearest_distance_m(target_cloud, x)).abs() < 1e-6);
            assert!((d_sta - brute_force_nearest_distance_m(target_cloud, moved)).abs() < 1e-5);
        }
    }
}

fn mean(values: &[f32]) -> f32 {
    values.iter().sum::<f32>() / values.len() as f32
}

#[test]
fn attached_points_get_g_near_its_upper_bound_and_static_points_near_the_lower() {
    let config = TeacherConfig::default();
    // 6 cm per frame: every offset moves the blobs by more than their 4 cm diameter, so w ≈ 1
    // and |gap| is large for all of them.
    let fast = scenes::attached_and_static_blobs(40, 80, 0.06, 7);
    let clouds = EgoClouds::new(&fast);
    for t in [0, 10, 20, 39] {
        let g = co_motion_frame(&clouds, t, &config);
        let (attached, world_static) = g.split_at(80);
        assert!(
            mean(attached) > 0.8,
            "frame {t}: attached mean g {}",
            mean(attached)
        );
        assert!(attached.iter().all(|&v| v > 0.5), "frame {t}: {attached:?}");
        assert!(
            mean(world_static) < -0.7,
            "frame {t}: static mean g {}",
            mean(world_static)
        );
        assert!(world_static.iter().all(|&v| v < -0.4), "frame {t}");
    }
    // 1.2 cm per frame: at least 3 offsets (4, 8, 16, 31) see more than 3 cm. The mean of the
    // 3 largest still puts attached points near the top. Static points stay around 0: their
    // largest values come from the offsets with little motion, where sampling noise decides the
    // sign, so they never reach the midpoint of e_mov (e_mov < 0.5).
    let slow = scenes::attached_and_static_blobs(70, 80, 0.012, 9);
    let clouds = EgoClouds::new(&slow);
    for t in [0, 35, 69] {
        let g = co_motion_frame(&clouds, t, &config);
        let (attached, world_static) = g.split_at(80);
        assert!(
            mean(attached) > 0.8,
            "frame {t}: attached mean g {}",
            mean(attached)
        );
        assert!(
            mean(world_static) < 0.05,
            "frame {t}: static mean g {}",
            mean(world_static)
        );
        let e_mov_half = f64::midpoint(config.g_low, config.g_high) as f32;
        assert!(
            world_static.iter().all(|&v| v < e_mov_half),
            "frame {t}: {world_static:?}"
        );
    }
}

#[test]
fn g_is_zero_where_the_end_effector_does_not_move() {
    let still = scenes::attached_and_static_blobs(20, 50, 0.0, 11);
    // The blobs are resampled every frame, so only Δ = I (not the data) makes g vanish.
    let mut parts = still.parts().clone();
    let pose = parts.ee_pose[0];
    parts.ee_pose.iter_mut().for_each(|p| *p = pose);
    let still = umr_core::episode::Episode::new(parts).unwrap();
    let clouds = EgoClouds::new(&still);
    for t in 0..20 {
        assert!(
            co_motion_frame(&clouds, t, &TeacherConfig::default())
                .iter()
                .all(|&g| g == 0.0)
        );
    }
}

/// g of frame `t` the plain way: both residuals of every offset exactly, in the offsets'
/// order, then the configured aggregation.
fn plain_g(clouds: &EgoClouds, t: usize, config: &TeacherConfig) -> Vec<f32> {
    let eps = config.epsilon_m as f32;
    (0..clouds.clouds[t].len())
        .map(|point| {
            let mut values: Vec<f32> = offset_targets(t, clouds.frames(), config)
                .into_iter()
                .map(|target| {
                    let delta = clouds.world_from_ee[t].inverse() * clouds.world_from_ee[target];
                    let w = motion_weight(&delta, config) as f32;
                    let (d_mov, d_sta) = residuals(clouds, t, target, point);
                    w * ((d_sta - d_mov) / (d_sta + d_mov + eps))
                })
                .collect();
            if values.is_empty() {
                return 0.0;
            }
            match config.aggregation {
                Aggregation::MeanOfLargest(n) => {
                    values.sort_by(|a, b| b.total_cmp(a));
                    let n = n.clamp(1, 8).min(values.len());
                    values[..n].iter().sum::<f32>() / n as f32
                }
                Aggregation::Mean => values.iter().sum::<f32>() / values.len() as f32,
            }
        })
        .collect()
}

#[test]
fn bounded_and_skipped_questions_leave_g_bit_for_bit_as_the_plain_computation() {
    // The bundled real demonstration, at rest, reaching, carrying and placing, and a synthetic
    // pick-and-place with a table.
    let sample = umr_core::episode::npz::read_npz_file(&umr_tests::sample_path()).unwrap();
    let scene = scenes::pick_and_place(60, [0.10, 0.00], [-0.10, -0.15], [-0.15, 0.12], 4);
    let mut shortcuts = 0;
    for (episode, frames) in [
        (&sample, vec![0, 40, 70, 110, 185, sample.frames() - 1]),
        (&scene.episode, vec![0, 20, 35, 59]),
    ] {
        let clouds = EgoClouds::new(episode);
        for (aggregation, with_shortcuts) in [
            (Aggregation::MeanOfLargest(3), true),
            (Aggregation::MeanOfLargest(3), false),
            (Aggregation::Mean, true),
        ] {
            let config = TeacherConfig {
                aggregation,
                shortcuts: with_shortcuts,
                ..TeacherConfig::default()
            };
            for &t in &frames {
                let (g, counts) = co_motion_frame_counted(&clouds, t, &config);
                let expected = plain_g(&clouds, t, &config);
                let differing = g
                    .iter()
                    .zip(&expected)
                    .filter(|(a, b)| a.to_bits() != b.to_bits())
                    .count();
                assert_eq!(differing, 0, "{aggregation:?} {with_shortcuts} frame {t}");
                let targets = offset_targets(t, clouds.frames(), &config).len() as u64;
                assert_eq!(counts.posed, 2 * targets * g.len() as u64);
                // Every question is answered one way.
                assert_eq!(counts.exact + counts.bounded + counts.skipped, counts.posed);
                if aggregation == Aggregation::Mean || !with_shortcuts {
                    // The plain mean needs every residual, and without shortcuts every one is
                    // asked (but those of Δ = I, which are 0).
                    assert_eq!(counts.bounded, 0, "frame {t}");
                } else {
                    shortcuts += counts.bounded + counts.skipped;
                }
            }
        }
    }
    // The shortcuts were taken, so the comparison above tested them.
    assert!(shortcuts > 100_000, "{shortcuts}");
}

#[test]
fn offsets_outside_the_episode_are_dropped_not_clamped() {
    let config = TeacherConfig::default();
    assert_eq!(offset_targets(0, 10, &config), vec![1, 2, 4, 8]);
    assert_eq!(offset_targets(9, 10, &config), vec![1, 5, 7, 8]);
    assert_eq!(offset_targets(0, 1, &config), Vec::<usize>::new());
    // A one-frame episode has no offset at all: g is 0, not an error.
    let one = scenes::attached_and_static_blobs(1, 10, 0.0, 1);
    let g = co_motion_frame(&EgoClouds::new(&one), 0, &config);
    assert_eq!(g, vec![0.0; 20]);
}

#[test]
fn synthetic_pick_and_place_with_an_untouched_second_object() {
    for (seed, pick, place, other) in [
        (1, [0.10, 0.00], [-0.10, -0.15], [-0.15, 0.12]),
        (2, [-0.20, 0.10], [0.15, 0.05], [0.05, -0.20]),
    ] {
        let scene = scenes::pick_and_place(100, pick, place, other, seed);
        let episode = Arc::new(scene.episode);
        let scores = scenes::teacher_scores(&episode, &scene.labels, &[GRIPPER]);
        let pooled = scores.phase("pooled").unwrap();
        assert!(
            pooled.object_recall.unwrap() >= 0.85,
            "seed {seed}: {pooled:?}"
        );
        assert!(
            pooled.background_fpr.unwrap() <= 0.02,
            "seed {seed}: {pooled:?}"
        );
        assert!(
            pooled.untouched_fpr.unwrap() <= 0.05,
            "seed {seed}: {pooled:?}"
        );
        for phase in ["pre_grasp", "carried", "post_release"] {
            let p = scores.phase(phase).unwrap();
            assert!(p.frames > 0 && p.object_points > 0, "{phase}: {p:?}");
        }
    }
}

#[test]
fn cancelling_stops_the_run() {
    let episode = Arc::new(scenes::attached_and_static_blobs(30, 20, 0.01, 5));
    let mut calls = 0;
    let result = segment(episode, &TeacherConfig::default(), &mut |done, _| {
        calls += 1;
        done == 0
    });
    assert!(matches!(
        result,
        Err(umr_core::segmentation::SegmentationError::Cancelled { done: 8, total: 30 })
    ));
    assert_eq!(calls, 2);
}

#[test]
fn robosuite_episodes_meet_the_quality_targets() {
    for source in umr_tests::robosuite_lift_episodes() {
        let episode = Arc::new(source.read());
        let truth = umr_core::episode::truth::Truth::read_file(
            &source.truth,
            episode.frames(),
            episode.points_per_frame(),
        )
        .unwrap();
        let segmentation = segment(
            Arc::clone(&episode),
            &TeacherConfig::default(),
            &mut |_, _| true,
        )
        .unwrap();
        let scores = evaluate(
            &segmentation.foreground,
            &truth.labels,
            episode.points_per_frame(),
            episode.gripper(),
            &LabelRoles::robosuite_lift(),
            0.5,
            episode.frames(),
        );
        let pooled = scores.phase("pooled").unwrap();
        println!("{}: {scores:?}", source.name);
        assert!(
            pooled.object_recall.unwrap() >= 0.85,
            "{}: {pooled:?}",
            source.name
        );
        assert!(
            pooled.background_fpr.unwrap() <= 0.02,
            "{}: {pooled:?}",
            source.name
        );
    }
}
