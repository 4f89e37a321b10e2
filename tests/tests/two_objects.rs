//! Two-object scenes: the segmentation teacher, the policy's labels with the place target from
//! the first frame (`umr train --target-from-start`) and DES when a second cube stands on the
//! table, as an untouched distractor or as the target a carried cube is placed on. On the robosuite
//! Stack demonstrations kept in the repository (`tests/data/`; with `UMR_STACK_DATA`, the
//! full-size shared ones, `bench/two_objects.sh`) and on synthetic scenes of the same kinds
//! (a place on the other cube; a carried cube passing near, and far from, an untouched one).
//! Every check is against the ground-truth labels, never against the code's own classes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use nalgebra::Point3;
use umr_core::des::{Des, DesConfig, DesReport, ObjectRole, StageKind};
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::truth::Truth;
use umr_core::episode::{Episode, Layer};
use umr_core::geometry::Pose;
use umr_core::policy::place_target::with_place_targets;
use umr_core::segmentation::evaluation::target_from_frame;
use umr_core::segmentation::{LabelRoles, TeacherConfig, evaluate, segment};
use umr_tests::scenes;

/// The carried cube's label, in the robosuite truth and the synthetic scenes alike.
const CARRIED: i64 = 1;
/// The second cube's.
const SECOND: i64 = 2;

/// A two-object demonstration with its labels.
struct Case {
    name: String,
    /// Points, poses and gripper only.
    episode: Episode,
    /// Per-point labels (T·N).
    labels: Vec<i64>,
    /// Robot labels (not scored).
    robot: Vec<i64>,
    /// Whether the carried cube is placed on the second one (else on the table).
    place_on_second: bool,
}

fn robosuite_cases() -> Vec<Case> {
    umr_tests::robosuite_stack_episodes()
        .into_iter()
        .map(|source| {
            let episode = source.read();
            let truth =
                Truth::read_file(&source.truth, episode.frames(), episode.points_per_frame())
                    .unwrap();
            Case {
                place_on_second: source.name.starts_with("stackon"),
                name: source.name,
                episode,
                labels: truth.labels,
                robot: vec![3, 4, 5],
            }
        })
        .collect()
}

fn synthetic_cases() -> Vec<Case> {
    let case = |name: &str, scene: scenes::Scene, place_on_second| Case {
        name: name.into(),
        episode: scene.episode,
        labels: scene.labels,
        robot: vec![scenes::GRIPPER],
        place_on_second,
    };
    vec![
        case(
            "synthetic place on the second cube",
            scenes::pick_and_place_on_other(120, [0.12, -0.05], [-0.10, 0.12], 11),
            true,
        ),
        case(
            "synthetic place on the second cube, another layout",
            scenes::pick_and_place_on_other(100, [-0.15, -0.10], [0.15, 0.05], 12),
            true,
        ),
        // The carried cube is lowered onto the table 4 cm (face to face) beside the second.
        case(
            "synthetic pass near an untouched cube",
            scenes::pick_and_place(120, [0.10, 0.00], [0.25, 0.15], [0.25, 0.23], 13),
            false,
        ),
        case(
            "synthetic pass far from an untouched cube",
            scenes::pick_and_place(120, [0.10, 0.00], [0.25, 0.15], [-0.15, 0.20], 14),
            false,
        ),
    ]
}

fn with_layer(mut episode: Episode, name: &str, data: ArrayData) -> Episode {
    let shape = vec![episode.frames(), episode.points_per_frame()];
    episode
        .set_layer(Layer {
            name: name.into(),
            array: NpyArray { shape, data },
        })
        .unwrap();
    episode
}

/// The episode with the teacher's layers (the foreground path: no labels).
fn segmented(episode: &Episode) -> (Episode, Vec<f32>) {
    let shared = Arc::new(episode.clone());
    let segmentation = segment(
        Arc::clone(&shared),
        &TeacherConfig::default(),
        &mut |_, _| true,
    )
    .unwrap();
    let mut out = episode.clone();
    segmentation.apply_to(&mut out).unwrap();
    (out, segmentation.foreground)
}

fn check_segmentation(case: &Case) {
    let (_, foreground) = segmented(&case.episode);
    let roles = LabelRoles {
        manipulated: vec![CARRIED],
        ignored: case.robot.clone(),
        untouched: if case.place_on_second {
            Vec::new()
        } else {
            vec![SECOND]
        },
        target: if case.place_on_second {
            vec![SECOND]
        } else {
            Vec::new()
        },
    };
    let episode = &case.episode;
    let target_from = target_from_frame(
        episode.world_from_ee(),
        episode.gripper(),
        TeacherConfig::default().place_radius_m,
    );
    let scores = evaluate(
        &foreground,
        &case.labels,
        episode.points_per_frame(),
        episode.gripper(),
        &roles,
        0.5,
        target_from,
    );
    let name = &case.name;
    println!("{name}: {scores:?}");
    for p in &scores.phases {
        let phase = p.phase;
        assert!(p.object_recall.unwrap() >= 0.85, "{name} {phase}: {p:?}");
        assert!(p.background_fpr.unwrap() <= 0.02, "{name} {phase}: {p:?}");
        if let Some(fpr) = p.untouched_fpr {
            assert!(fpr <= 0.02, "{name} {phase}: {p:?}");
        }
    }
    check_target_from_start(case, &foreground, target_from);
    let pooled = scores.phase("pooled").unwrap();
    if case.place_on_second {
        assert!(pooled.target_recall.unwrap() >= 0.85, "{name}: {pooled:?}");
        assert!(pooled.target_fpr.unwrap() <= 0.02, "{name}: {pooled:?}");
    } else {
        assert!(pooled.untouched_points > 0, "{name}: {pooled:?}");
    }
}

/// `umr train --target-from-start`'s labels: the place target is foreground before the place
/// too (where the teacher leaves it out), an untouched cube is not, the background gains
/// hardly anything (the strip of table along the target's base; the teacher's own bound of 2 %),
/// and from the place on every value is the teacher's.
fn check_target_from_start(case: &Case, foreground: &[f32], target_from: usize) {
    let episode = &case.episode;
    let n = episode.points_per_frame();
    let widened = with_place_targets(episode, foreground, TeacherConfig::default().place_radius_m);
    let (mut second, mut second_marked, mut rest, mut rest_added) = (0, 0, 0, 0);
    for (i, (&q, &label)) in widened.iter().zip(&case.labels).enumerate() {
        let added = usize::from(q >= 0.5 && foreground[i] < 0.5);
        if i / n >= target_from {
            assert_eq!(
                q.to_bits(),
                foreground[i].to_bits(),
                "{}: point {i}",
                case.name
            );
        } else if label == SECOND {
            second += 1;
            second_marked += usize::from(q >= 0.5);
        } else if label != CARRIED && !case.robot.contains(&label) {
            rest += 1;
            rest_added += added;
        }
    }
    let name = &case.name;
    println!(
        "{name}: target from start: second cube {second_marked}/{second}, rest {rest_added}/{rest}"
    );
    if case.place_on_second {
        assert!(
            second_marked * 4 >= second * 3,
            "{name}: {second_marked}/{second}"
        );
    } else {
        // As the teacher's bound on an untouched object.
        assert!(
            second_marked * 50 <= second,
            "{name}: untouched {second_marked}/{second}"
        );
    }
    assert!(rest_added * 50 <= rest, "{name}: {rest_added}/{rest}");
}

#[test]
fn segmentation_holds_on_the_robosuite_stack_episodes() {
    for case in robosuite_cases() {
        check_segmentation(&case);
    }
}

#[test]
fn segmentation_holds_on_synthetic_two_object_scenes() {
    for case in synthetic_cases() {
        check_segmentation(&case);
    }
}

fn point(p: [f32; 3]) -> Point3<f64> {
    Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

/// The points of `label` in frame `t`, as indices.
fn labelled(case: &Case, t: usize, label: i64) -> Vec<usize> {
    let n = case.episode.points_per_frame();
    (0..n)
        .filter(|&i| case.labels[t * n + i] == label)
        .collect()
}

/// The object of `des` whose reference centroid is nearest the centroid of `label`'s points
/// in the reference frame (within 3 cm).
fn object_of(des: &Des, case: &Case, label: i64) -> usize {
    let r = des.scene().reference_frame;
    let points = case.episode.frame_points(r);
    let members = labelled(case, r, label);
    let centroid = members
        .iter()
        .map(|&i| point(points[i]).coords)
        .sum::<nalgebra::Vector3<f64>>()
        / members.len() as f64;
    let (id, distance) = des
        .scene()
        .objects
        .iter()
        .map(|o| {
            (
                o.id,
                (o.world_from_obj.translation.vector - centroid).norm(),
            )
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or_else(|| panic!("{}: no object at all", case.name));
    assert!(
        distance < 0.03,
        "{}: label {label} at {centroid:?} has no object ({distance} m from the nearest)",
        case.name
    );
    id
}

/// The share of `indices` pairs (frame, point) for which `holds` is true.
fn share(pairs: &[(usize, usize)], holds: impl Fn(usize, usize) -> bool) -> f64 {
    pairs.iter().filter(|&&(t, i)| holds(t, i)).count() as f64 / pairs.len().max(1) as f64
}

/// Where the pairs for which `holds` fails stand: how many at each centimetre of height above
/// the table (for the assertion messages).
fn misses(
    pairs: &[(usize, usize)],
    holds: impl Fn(usize, usize) -> bool,
    height_m: impl Fn(usize, usize) -> f64,
) -> String {
    let mut by_cm = std::collections::BTreeMap::new();
    for &(t, i) in pairs.iter().filter(|&&(t, i)| !holds(t, i)) {
        *by_cm
            .entry((height_m(t, i) * 100.0).floor() as i64)
            .or_insert(0usize) += 1;
    }
    format!("failing points by height (cm above the table: count) {by_cm:?}")
}

/// Depth (m) of `p` inside the box `[lo, hi]` (0 outside).
fn depth_in_box(p: &Point3<f64>, lo: &Point3<f64>, hi: &Point3<f64>) -> f64 {
    (0..3)
        .map(|k| (p[k] - lo[k]).min(hi[k] - p[k]))
        .fold(f64::INFINITY, f64::min)
        .max(0.0)
}

/// The carried cube's and the second cube's objects, with their roles and stages checked.
fn check_roles(des: &Des, case: &Case, name: &str) -> (usize, usize, ObjectRole) {
    let (a, b) = (object_of(des, case, CARRIED), object_of(des, case, SECOND));
    assert_ne!(a, b, "{name}: both cubes are one object");
    let roles = des.roles();
    assert_eq!(roles[a], ObjectRole::Carried, "{name}: {roles:?}");
    let second_role = if case.place_on_second {
        ObjectRole::PlaceTarget
    } else {
        ObjectRole::Obstacle
    };
    assert_eq!(roles[b], second_role, "{name}: {roles:?}");
    let stage = |kind| des.stages().iter().find(|s| s.kind == kind).unwrap();
    assert_eq!(stage(StageKind::Grasp).object, Some(a), "{name}");
    let place = stage(StageKind::Place);
    assert_eq!(
        place.object,
        case.place_on_second.then_some(b),
        "{name}: {:?}",
        des.stages()
    );
    (a, b, second_role)
}

fn check_des(case: &Case, source: &Episode, path: &str) {
    let name = format!("{} ({path})", case.name);
    let des = Des::new(Arc::new(source.clone()), DesConfig::default()).unwrap();
    let (a, b, second_role) = check_roles(&des, case, &name);
    let carry = des
        .scene()
        .carries
        .iter()
        .find(|c| c.object == Some(a))
        .unwrap();
    let (close, open) = (carry.close, carry.open);
    let frames = source.frames();
    let n = source.points_per_frame();
    let pairs = |label: i64, range: std::ops::Range<usize>| -> Vec<(usize, usize)> {
        range
            .flat_map(|t| labelled(case, t, label).into_iter().map(move |i| (t, i)))
            .collect()
    };
    let world_from_ee = source.world_from_ee();
    let table = &des.scene().table;
    let standing = |pairs: Vec<(usize, usize)>| -> Vec<(usize, usize)> {
        pairs
            .into_iter()
            .filter(|&(t, i)| table.height_m(&point(source.frame_points(t)[i]).coords) > 0.004)
            .collect()
    };
    // Held, the cube's labelled points are those standing above the table: the robosuite
    // labels put a point or two of the table under the lifted cube in its class. Likewise the
    // second cube's: the points its labels put on the table behind it (its top edge's
    // silhouette, centimetres away) are the table's.
    let a_held = standing(pairs(CARRIED, close..open));
    let a_before = pairs(CARRIED, 0..close);
    let b_all = standing(pairs(SECOND, 0..frames));
    // The second cube's box: its labelled points standing above the table, in the reference
    // frame (it never moves in the source).
    let r = des.scene().reference_frame;
    let (lo, hi) = standing(pairs(SECOND, r..r + 1))
        .into_iter()
        .map(|(t, i)| point(source.frame_points(t)[i]))
        .fold(
            (
                Point3::from([f64::INFINITY; 3]),
                Point3::from([f64::NEG_INFINITY; 3]),
            ),
            |(lo, hi), p| (lo.inf(&p), hi.sup(&p)),
        );
    for seed in 0..3 {
        let augmentation = des.augment(seed).unwrap();
        let moved = augmentation.points();
        let src = source.points();
        let perturbation = augmentation.perturbations();
        let (p_a, p_b) = (perturbation[a], perturbation[b]);
        let moved_by = |pose: &Pose, t: usize, i: usize| {
            (pose * point(src[t * n + i]) - point(moved[t * n + i])).norm() <= 2e-4
        };
        // Before its grasp, the carried cube moves by its own perturbation (every labelled
        // point); the second cube by its own throughout.
        let height = |t: usize, i: usize| table.height_m(&point(src[t * n + i]).coords);
        let before = share(&a_before, |t, i| moved_by(&p_a, t, i));
        assert!(
            before >= 0.99,
            "{name} seed {seed}: {before} of the carried cube; {}",
            misses(&a_before, |t, i| moved_by(&p_a, t, i), height)
        );
        let second = share(&b_all, |t, i| moved_by(&p_b, t, i));
        assert!(
            second >= 0.99,
            "{name} seed {seed}: {second} of the second cube; {}",
            misses(&b_all, |t, i| moved_by(&p_b, t, i), height)
        );
        // Held, it is rigid with the edited end-effector.
        let edited = &augmentation.edit().world_from_ee;
        let is_rigid = |t: usize, i: usize| {
            let in_ee = world_from_ee[t].inverse() * point(src[t * n + i]);
            let in_edited = edited[t].inverse() * point(moved[t * n + i]);
            (in_ee - in_edited).norm() <= 2e-4
        };
        let rigid = share(&a_held, is_rigid);
        assert!(
            rigid >= 0.99,
            "{name} seed {seed}: {rigid} of the held cube; {}",
            misses(&a_held, is_rigid, height),
        );
        // The place is moved with its target: the second cube, or the table (never moved).
        if open < frames {
            let expected = [Pose::identity(), p_b][usize::from(case.place_on_second)];
            let correction = edited[open] * world_from_ee[open].inverse();
            let d = (correction.to_homogeneous() - expected.to_homogeneous())
                .abs()
                .max();
            assert!(d < 1e-9, "{name} seed {seed}: the place is off by {d}");
        }
        // Neither the source nor the edit puts the carried cube into the second one (at most
        // 1 % of its points, near-truth labels, deeper than 2 mm).
        let inverse_b = p_b.inverse();
        let all_a = pairs(CARRIED, 0..frames);
        let deep = 1.0
            - share(&all_a, |t, i| {
                depth_in_box(&(inverse_b * point(moved[t * n + i])), &lo, &hi) <= 0.002
            });
        assert!(
            deep <= 0.01,
            "{name} seed {seed}: {deep} of the carried cube is inside"
        );
        println!(
            "{name} seed {seed}: carried before its grasp {before:.4}, second {second:.4}, \
             held rigid {rigid:.4}, carried inside the second {deep:.4}"
        );
        // des.json says the same roles.
        let report = DesReport::episode(&des, &augmentation, "x.npz");
        assert_eq!(report.objects[a].role, ObjectRole::Carried);
        assert_eq!(report.objects[b].role, second_role);
        assert!(report.objects[a].perturbed && report.objects[b].perturbed);
    }
}

fn check_both_paths(case: &Case) {
    let labels = with_layer(
        case.episode.clone(),
        "labels",
        ArrayData::I64(case.labels.clone()),
    );
    check_des(case, &labels, "labels");
    let (foreground, _) = segmented(&case.episode);
    check_des(case, &foreground, "foreground");
}

#[test]
fn des_finds_and_edits_both_cubes_of_the_robosuite_stack_episodes() {
    for case in robosuite_cases() {
        check_both_paths(&case);
    }
}

#[test]
fn des_finds_and_edits_both_cubes_of_synthetic_two_object_scenes() {
    for case in synthetic_cases() {
        check_both_paths(&case);
    }
}
