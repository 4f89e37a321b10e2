//! Law tests for the UMR geometry: SE(3) exp/log/inverse/interpolation, distances, rot6d, the
//! 10-D action, Ego Trajectory ↔ World Flow conjugation (eq. 5), `Φ_C` (eq. 9), the bridges
//! (eq. 11) and point-cloud re-expression. Random cases from proptest plus hand-picked edges.

// Test code: a panic is a test failure, exact float comparisons are deliberate, and one
// table-like test lists every bad input.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::float_cmp,
    clippy::too_many_lines,
    clippy::cast_possible_wrap
)]

use std::f64::consts::PI;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6};
use proptest::prelude::*;
use umr_core::GeometryError;
use umr_core::geometry::action10::Action;
use umr_core::geometry::conjugation::{
    bridge_from_ego, bridge_from_world, ego_from_world_motion, phi, phi_inverse,
    world_from_ego_motion,
};
use umr_core::geometry::ego_trajectory::{absolute_from_ego, ego_trajectory};
use umr_core::geometry::point_frames::{points_in_ee, points_in_world};
use umr_core::geometry::rot6d;
use umr_core::geometry::se3::{
    Pose, adjoint, exp, interpolate, log, quaternion_angle_rad, rotation_distance_rad,
    translation_distance_m,
};
use umr_core::geometry::world_flow::world_flow;
use umr_core::geometry::{UmrChunk, horizon::DEFAULT_HORIZON};

fn pose_error(a: &Pose, b: &Pose) -> f64 {
    (a.to_homogeneous() - b.to_homogeneous()).abs().max()
}

fn unit_axis() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("non-zero axis", |(x, y, z)| x * x + y * y + z * z > 1e-3)
        .prop_map(|(x, y, z)| Vector3::new(x, y, z).normalize())
}

fn rotation_vector() -> impl Strategy<Value = Vector3<f64>> {
    (unit_axis(), 0.0..(PI - 1e-3)).prop_map(|(axis, angle)| axis * angle)
}

fn pose() -> impl Strategy<Value = Pose> {
    (rotation_vector(), -2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64).prop_map(|(w, x, y, z)| {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_scaled_axis(w),
        )
    })
}

fn twist() -> impl Strategy<Value = Vector6<f64>> {
    (rotation_vector(), -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_map(|(w, x, y, z)| Vector6::new(x, y, z, w.x, w.y, w.z))
}

fn trajectory() -> impl Strategy<Value = Vec<Pose>> {
    prop::collection::vec(pose(), 1..12)
}

/// Hand-picked rotations: identity, tiny, moderate, and within 1e-6 rad of π.
fn edge_rotation_vectors() -> Vec<Vector3<f64>> {
    let axes = [
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
        Vector3::new(1.0, -2.0, 0.5).normalize(),
    ];
    let mut out = vec![Vector3::zeros()];
    for axis in axes {
        for angle in [
            1e-12,
            1e-9,
            1e-6,
            1e-4,
            0.5,
            2.0,
            PI - 1e-3,
            PI - 1e-6,
            PI - 1e-7,
        ] {
            out.push(axis * angle);
        }
    }
    out
}

proptest! {
    #[test]
    fn exp_of_log_is_identity(a in pose()) {
        prop_assert!(pose_error(&exp(&log(&a)), &a) < 1e-10);
    }

    #[test]
    fn log_of_exp_is_identity(xi in twist()) {
        prop_assert!((log(&exp(&xi)) - xi).norm() < 1e-9);
    }

    #[test]
    fn adjoint_carries_a_twist_through_a_conjugation(g in pose(), h in pose(), xi in twist()) {
        // g · exp(ξ) · g⁻¹ = exp(Adj_g ξ): the infinitesimal form of eq. 5, from its definition.
        prop_assert!(pose_error(&(g * exp(&xi) * g.inverse()), &exp(&(adjoint(&g) * xi))) < 1e-9);
        // Adj is a homomorphism: Adj_(g h) = Adj_g Adj_h, and Adj_(g⁻¹) = Adj_g⁻¹.
        prop_assert!((adjoint(&(g * h)) - adjoint(&g) * adjoint(&h)).abs().max() < 1e-9);
        prop_assert!((adjoint(&g.inverse()) * adjoint(&g) - nalgebra::Matrix6::identity()).abs().max() < 1e-9);
    }

    #[test]
    fn log_of_the_inverse_is_the_negated_log(a in pose()) {
        // exp(−ξ) = exp(ξ)⁻¹, so log must invert it within |ω| < π.
        prop_assert!((log(&a.inverse()) + log(&a)).norm() < 1e-8);
    }

    #[test]
    fn interpolation_hits_endpoints_and_halves_distance(a in pose(), b in pose()) {
        prop_assert!(pose_error(&interpolate(&a, &b, 0.0), &a) < 1e-10);
        prop_assert!(pose_error(&interpolate(&a, &b, 1.0), &b) < 1e-9);
        let mid = interpolate(&a, &b, 0.5);
        let whole = rotation_distance_rad(&a, &b);
        prop_assert!((rotation_distance_rad(&a, &mid) - whole / 2.0).abs() < 1e-9);
        prop_assert!((rotation_distance_rad(&mid, &b) - whole / 2.0).abs() < 1e-9);
    }

    #[test]
    fn distances_are_symmetric_and_invariant(a in pose(), b in pose(), g in pose()) {
        prop_assert!((rotation_distance_rad(&a, &b) - rotation_distance_rad(&b, &a)).abs() < 1e-12);
        prop_assert!((translation_distance_m(&a, &b) - translation_distance_m(&b, &a)).abs() < 1e-15);
        // Rotation distance is invariant to a common left motion; translation is not in general,
        // but it is to a pure translation applied to both.
        prop_assert!((rotation_distance_rad(&(g * a), &(g * b)) - rotation_distance_rad(&a, &b)).abs() < 1e-9);
        let shift = Isometry3::translation(g.translation.x, g.translation.y, g.translation.z);
        prop_assert!((translation_distance_m(&(shift * a), &(shift * b)) - translation_distance_m(&a, &b)).abs() < 1e-12);
    }

    #[test]
    fn rot6d_round_trip(w in rotation_vector()) {
        let r = Rotation3::from_scaled_axis(w);
        let back = rot6d::decode(&rot6d::encode(&r)).unwrap();
        prop_assert!((back.matrix() - r.matrix()).abs().max() < 1e-12);
    }

    #[test]
    fn rot6d_decode_is_orthonormal_for_any_valid_pair(a in prop::array::uniform6(-3.0..3.0f64)) {
        match rot6d::decode(&a) {
            Ok(r) => {
                let m = r.matrix();
                prop_assert!((m.transpose() * m - nalgebra::Matrix3::identity()).abs().max() < 1e-12);
                prop_assert!((m.determinant() - 1.0).abs() < 1e-12);
                // The first column keeps the direction of the first input column.
                let first = Vector3::new(a[0], a[1], a[2]).normalize();
                prop_assert!((m.column(0) - first).norm() < 1e-12);
            }
            Err(GeometryError::DegenerateRot6d { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    #[test]
    fn action_round_trip(p in pose(), g in 0.0..1.0f64) {
        let a = Action { pose: p, gripper: g };
        let b = Action::from_vector(&a.to_vector()).unwrap();
        prop_assert!(pose_error(&a.pose, &b.pose) < 1e-12);
        prop_assert_eq!(a.gripper, b.gripper);
    }

    #[test]
    fn conjugated_world_flow_is_ego_trajectory(poses in trajectory(), frame_pick in 0usize..100, h in 1usize..40) {
        let frame = frame_pick % poses.len();
        let c = poses[frame];
        let ego = ego_trajectory(&poses, frame, h).unwrap();
        let flow = world_flow(&poses, frame, h).unwrap();
        prop_assert_eq!(ego.len(), h);
        prop_assert_eq!(flow.len(), h);
        for k in 0..h {
            let target = poses[(frame + k + 1).min(poses.len() - 1)];
            // eq. 4 and eqs. 2-3 from their definitions.
            prop_assert!(pose_error(&(c * ego[k]), &target) < 1e-12);
            prop_assert!(pose_error(&(flow[k] * c), &target) < 1e-12);
            // eq. 5 and its inverse.
            prop_assert!(pose_error(&ego_from_world_motion(&c, &flow[k]), &ego[k]) < 1e-12);
            prop_assert!(pose_error(&world_from_ego_motion(&c, &ego[k]), &flow[k]) < 1e-12);
            // eq. 11: both bridges give the world flow.
            prop_assert!(pose_error(&bridge_from_ego(&c, &ego[k]), &flow[k]) < 1e-12);
            prop_assert!(pose_error(&bridge_from_world(&c, &target), &flow[k]) < 1e-12);
        }
        prop_assert!(absolute_from_ego(&c, &ego).iter().enumerate().all(|(k, w)| pose_error(w, &poses[(frame + k + 1).min(poses.len() - 1)]) < 1e-12));
    }

    #[test]
    fn ego_trajectory_is_invariant_to_moving_the_scene(poses in trajectory(), g in pose(), h in 1usize..10) {
        let moved: Vec<Pose> = poses.iter().map(|p| g * p).collect();
        let a = ego_trajectory(&poses, 0, h).unwrap();
        let b = ego_trajectory(&moved, 0, h).unwrap();
        for (x, y) in a.iter().zip(&b) {
            prop_assert!(pose_error(x, y) < 1e-10);
        }
    }

    #[test]
    fn phi_gives_absolute_pose_and_inverts(c in pose(), p in pose(), g in 0.0..1.0f64) {
        let ego = Action { pose: p, gripper: g };
        let world = phi(&c, &ego);
        prop_assert!(pose_error(&world.pose, &(c * p)) < 1e-15);
        prop_assert_eq!(world.gripper, g);
        let back = phi_inverse(&c, &world);
        prop_assert!(pose_error(&back.pose, &p) < 1e-12);
    }

    #[test]
    fn chunk_actions_and_residual(poses in trajectory(), h in 1usize..20) {
        let gripper: Vec<f64> = (0..poses.len()).map(|i| (i % 2) as f64).collect();
        let chunk = UmrChunk::new(&poses, &gripper, 0, h).unwrap();
        prop_assert!(chunk.conjugation_residual.translation_m < 1e-10);
        prop_assert!(chunk.conjugation_residual.rotation_rad < 1e-10);
        for k in 0..h {
            let idx = (k + 1).min(poses.len() - 1);
            prop_assert_eq!(chunk.ego_actions[k].gripper, gripper[idx]);
            // Φ_C of the ego action is the absolute pose, not the world flow.
            prop_assert!(pose_error(&chunk.world_actions[k].pose, &poses[idx]) < 1e-12);
        }
    }

    #[test]
    fn point_cloud_round_trip(c in pose(), pts in prop::collection::vec(prop::array::uniform3(-2.0..2.0f32), 0..50)) {
        let in_ee = points_in_ee(&c, &pts);
        let back = points_in_world(&c, &in_ee);
        for (a, b) in pts.iter().zip(&back) {
            for i in 0..3 {
                prop_assert!((a[i] - b[i]).abs() < 1e-5);
            }
        }
        // The end-effector origin expressed in its own frame is the origin.
        let origin = [[c.translation.x as f32, c.translation.y as f32, c.translation.z as f32]];
        prop_assert!(points_in_ee(&c, &origin)[0].iter().all(|v| v.abs() < 1e-5));
    }
}

#[test]
fn exp_log_edge_cases() {
    for w in edge_rotation_vectors() {
        for rho in [Vector3::zeros(), Vector3::new(0.3, -0.1, 2.0)] {
            let xi = Vector6::new(rho.x, rho.y, rho.z, w.x, w.y, w.z);
            let back = log(&exp(&xi));
            assert!(
                (back - xi).norm() < 1e-9 * (1.0 + xi.norm()),
                "log(exp({xi:?})) = {back:?}"
            );
            let p = exp(&xi);
            assert!(
                pose_error(&exp(&log(&p)), &p) < 1e-12,
                "exp(log) failed at {xi:?}"
            );
        }
    }
}

#[test]
fn rotation_distance_is_accurate_near_zero_and_pi() {
    for angle in [0.0, 1e-12, 1e-9, 1e-6, 1.0, PI - 1e-3, PI - 1e-6, PI - 1e-8] {
        let a = Isometry3::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.2, -0.4, 0.1));
        let b = a * Isometry3::rotation(Vector3::new(0.0, 1.0, 1.0).normalize() * angle);
        let d = rotation_distance_rad(&a, &b);
        // Relative accuracy near 0, absolute near π.
        assert!(
            (d - angle).abs() <= 1e-9 * angle + 1e-12,
            "angle {angle}: got {d}"
        );
    }
    // The naive acos((tr R − 1)/2) loses all digits at 1e-9 rad; this does not.
    let q = UnitQuaternion::from_scaled_axis(Vector3::new(1e-9, 0.0, 0.0));
    assert!((quaternion_angle_rad(&q) - 1e-9).abs() < 1e-20);
}

#[test]
fn rot6d_edge_cases() {
    // Column order [r00, r10, r20, r01, r11, r21].
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), PI / 2.0);
    let e = rot6d::encode(&r);
    let expected = [0.0, 1.0, 0.0, -1.0, 0.0, 0.0];
    assert!(
        e.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-15),
        "{e:?}"
    );
    // Identity, tiny and near-π rotations survive.
    for w in edge_rotation_vectors() {
        let r = Rotation3::from_scaled_axis(w);
        let back = rot6d::decode(&rot6d::encode(&r)).unwrap();
        assert!((back.matrix() - r.matrix()).abs().max() < 1e-12);
    }
    // A non-orthonormal but valid pair is cleaned by Gram-Schmidt.
    let r = rot6d::decode(&[2.0, 0.0, 0.0, 1.0, 3.0, 0.0]).unwrap();
    assert!((r.matrix() - nalgebra::Matrix3::identity()).abs().max() < 1e-15);
    // Degenerate pairs are errors, never NaN.
    let degenerate = [
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        [1e-12, 0.0, 0.0, 0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 2.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, -1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 1.0, 5e-7, 0.0],
        [f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0],
    ];
    for pair in degenerate {
        assert!(
            matches!(
                rot6d::decode(&pair),
                Err(GeometryError::DegenerateRot6d { .. })
            ),
            "{pair:?}"
        );
    }
    // Just outside the 1e-6 rad band decodes.
    assert!(rot6d::decode(&[1.0, 0.0, 0.0, 1.0, 2e-6, 0.0]).is_ok());
}

#[test]
fn past_the_end_repeats_the_last_pose_and_bad_arguments_are_errors() {
    let poses: Vec<Pose> = (0..4)
        .map(|i| Isometry3::translation(f64::from(i), 0.0, 0.0))
        .collect();
    let ego = ego_trajectory(&poses, 2, 5).unwrap();
    let xs: Vec<f64> = ego.iter().map(|p| p.translation.x).collect();
    assert_eq!(xs, vec![1.0, 1.0, 1.0, 1.0, 1.0]);
    let flow = world_flow(&poses, 3, 2).unwrap();
    assert!(
        flow.iter()
            .all(|p| pose_error(p, &Pose::identity()) < 1e-15)
    );
    assert_eq!(
        ego_trajectory(&poses, 4, 1),
        Err(GeometryError::FrameOutOfRange {
            frame: 4,
            frames: 4
        })
    );
    assert_eq!(world_flow(&poses, 0, 0), Err(GeometryError::ZeroHorizon));
    assert_eq!(
        ego_trajectory(&[], 0, 1),
        Err(GeometryError::EmptyTrajectory)
    );
    assert_eq!(DEFAULT_HORIZON, 32);
    assert!(UmrChunk::new(&poses, &[0.0; 3], 0, 2).is_err());
}

#[test]
fn action_vector_layout_and_errors() {
    let p = Isometry3::from_parts(
        Translation3::new(0.1, 0.2, 0.3),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI / 2.0),
    );
    let v = Action {
        pose: p,
        gripper: 0.7,
    }
    .to_vector();
    let expected = [0.1, 0.2, 0.3, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.7];
    assert!(
        v.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-15),
        "{v:?}"
    );
    let mut bad = v;
    bad[3..9].copy_from_slice(&[0.0; 6]);
    assert!(Action::from_vector(&bad).is_err());
    bad = v;
    bad[0] = f64::INFINITY;
    assert_eq!(
        Action::from_vector(&bad),
        Err(GeometryError::NonFiniteAction {
            index: 0,
            value: f64::INFINITY
        })
    );
}

#[test]
fn ground_truth_chunks_of_a_robosuite_demonstration_satisfy_every_identity() {
    let episode = umr_core::episode::read_npz_file(&umr_tests::sample_path()).unwrap();
    let poses = episode.world_from_ee();
    for frame in [0, 69, 70, 150, poses.len() - 1] {
        let chunk = UmrChunk::new(poses, episode.gripper(), frame, DEFAULT_HORIZON).unwrap();
        let c = chunk.world_from_ee;
        assert!(chunk.conjugation_residual.translation_m < 1e-12);
        assert!(chunk.conjugation_residual.rotation_rad < 1e-12);
        for k in 0..DEFAULT_HORIZON {
            let b = chunk.ego_actions[k].pose;
            let w = chunk.world_actions[k].pose;
            assert!(pose_error(&bridge_from_ego(&c, &b), &chunk.world_flow[k]) < 1e-12);
            assert!(pose_error(&bridge_from_world(&c, &w), &chunk.world_flow[k]) < 1e-12);
        }
    }
}
