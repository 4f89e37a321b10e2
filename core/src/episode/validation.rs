//! The invariants of an episode, checked once when it is built: the same N in every frame
//! (N = 0 for a trajectory-only episode, whose frames are its poses),
//! finite points, colours of the right count, one rigid `world_from_ee` per frame (bottom row
//! exactly `[0, 0, 0, 1]`, no reflection, rotation drift `max |RᵀR − I|` at most
//! [`MAX_ROTATION_DRIFT`], re-orthonormalised by polar decomposition above
//! [`REORTHONORMALIZE_DRIFT`]), a gripper in [0, 1], strictly increasing timestamps, finite
//! calibration and well-shaped layers. The first violation is reported with its key and frame.

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::layer::check_layer;
use super::model::EpisodeParts;
use crate::error::EpisodeErrorKind;
use crate::geometry::Pose;

/// Control rate assumed when a file has no `timestamps`.
pub const DEFAULT_RATE_HZ: f64 = 20.0;
/// Rotation drift `max |RᵀR − I|` above which a pose is an error.
pub const MAX_ROTATION_DRIFT: f64 = 1e-3;
/// Rotation drift above which a pose is re-orthonormalised (below it, kept bit for bit).
pub const REORTHONORMALIZE_DRIFT: f64 = 1e-9;

/// Largest `|RᵀR − I|` entry of a 3×3 block.
fn rotation_drift(r: &Matrix3<f64>) -> f64 {
    (r.transpose() * r - Matrix3::identity()).abs().max()
}

/// The rotation nearest to `r` (polar decomposition by SVD).
fn nearest_rotation(r: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = r.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => {
            let mut u = u;
            if (u * v_t).determinant() < 0.0 {
                u.column_mut(2).neg_mut();
            }
            u * v_t
        }
        _ => *r,
    }
}

/// Check that a homogeneous matrix is a rigid transform; fix tiny drift in place.
fn check_pose(m: &mut Matrix4<f64>, frame: usize) -> Result<Pose, EpisodeErrorKind> {
    let bad = |message: String| EpisodeErrorKind::BadPose { frame, message };
    if let Some(v) = m.iter().find(|v| !v.is_finite()) {
        return Err(EpisodeErrorKind::NonFinite {
            key: "ee_pose".into(),
            frame,
            value: *v,
        });
    }
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    // The file format requires exactly [0, 0, 0, 1]; tolerance would hide a projective matrix.
    #[allow(clippy::float_cmp)]
    let exact_bottom = bottom == [0.0, 0.0, 0.0, 1.0];
    if !exact_bottom {
        return Err(bad(format!("bottom row is {bottom:?}, not [0, 0, 0, 1]")));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let det = r.determinant();
    if det < 0.0 {
        return Err(bad(format!(
            "rotation has determinant {det} < 0 (a reflection)"
        )));
    }
    let drift = rotation_drift(&r);
    if drift > MAX_ROTATION_DRIFT {
        return Err(bad(format!(
            "rotation is not orthonormal: max |R^T R - I| = {drift:e} > {MAX_ROTATION_DRIFT:e}"
        )));
    }
    let r = if drift > REORTHONORMALIZE_DRIFT {
        let fixed = nearest_rotation(&r);
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&fixed);
        fixed
    } else {
        r
    };
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]);
    Ok(Isometry3::from_parts(Translation3::from(t), rotation))
}

fn check_frames(key: &str, found: usize, expected: usize) -> Result<(), EpisodeErrorKind> {
    if found == expected {
        Ok(())
    } else {
        Err(EpisodeErrorKind::FrameCountMismatch {
            key: key.into(),
            found,
            expected,
        })
    }
}

fn check_finite_series(key: &str, values: &[f64]) -> Result<(), EpisodeErrorKind> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(frame) => Err(EpisodeErrorKind::NonFinite {
            key: key.into(),
            frame,
            value: values[frame],
        }),
        None => Ok(()),
    }
}

fn check_calibration(parts: &EpisodeParts) -> Result<(), EpisodeErrorKind> {
    let calibration = [
        (
            "camera_intrinsics",
            parts
                .camera_intrinsics
                .as_ref()
                .map(nalgebra::Matrix::as_slice),
        ),
        (
            "camera_extrinsics",
            parts
                .camera_extrinsics
                .as_ref()
                .map(nalgebra::Matrix::as_slice),
        ),
    ];
    for (key, values) in calibration {
        if let Some(v) = values.and_then(|v| v.iter().find(|x| !x.is_finite())) {
            return Err(EpisodeErrorKind::BadArray {
                key: key.into(),
                message: format!("non-finite value {v}"),
            });
        }
    }
    Ok(())
}

/// What validation derives from the parts: the poses and the timestamps.
pub(super) struct Validated {
    /// `world_from_ee` per frame.
    pub world_from_ee: Vec<Pose>,
    /// Timestamps (the file's, or [`DEFAULT_RATE_HZ`]).
    pub timestamps_s: Vec<f64>,
}

/// Check every invariant of `parts` (see the module docs) and report the first violation with
/// its key and frame; poses with tiny rotation drift are re-orthonormalised in place.
pub(super) fn validate(parts: &mut EpisodeParts) -> Result<Validated, EpisodeErrorKind> {
    let n = parts.points_per_frame;
    // A trajectory-only episode (N = 0: a dataset without clouds) has its frames in `ee_pose`.
    if n == 0 && !parts.points.is_empty() {
        return Err(EpisodeErrorKind::BadArray {
            key: "points".into(),
            message: format!("{} points for 0 points per frame", parts.points.len()),
        });
    }
    if n == 0 && parts.ee_pose.is_empty() || n > 0 && parts.points.is_empty() {
        return Err(EpisodeErrorKind::Empty("the episode has no frames"));
    }
    if n > 0 && !parts.points.len().is_multiple_of(n) {
        return Err(EpisodeErrorKind::BadArray {
            key: "points".into(),
            message: format!(
                "{} points do not split into frames of {n}",
                parts.points.len()
            ),
        });
    }
    let t = parts
        .points
        .len()
        .checked_div(n)
        .unwrap_or(parts.ee_pose.len());
    if let Some(i) = parts
        .points
        .iter()
        .position(|p| p.iter().any(|v| !v.is_finite()))
    {
        let p = parts.points[i];
        let value = p
            .iter()
            .copied()
            .find(|v| !v.is_finite())
            .unwrap_or(f32::NAN);
        return Err(EpisodeErrorKind::NonFinite {
            key: "points".into(),
            frame: i / n,
            value: f64::from(value),
        });
    }
    if let Some(colors) = &parts.colors
        && colors.len() != parts.points.len()
    {
        return Err(EpisodeErrorKind::BadArray {
            key: "colors".into(),
            message: format!(
                "{} colours for {} points (expected shape ({t}, {n}, 3))",
                colors.len(),
                parts.points.len()
            ),
        });
    }
    check_frames("ee_pose", parts.ee_pose.len(), t)?;
    let world_from_ee = parts
        .ee_pose
        .iter_mut()
        .enumerate()
        .map(|(frame, m)| check_pose(m, frame))
        .collect::<Result<Vec<_>, _>>()?;
    check_frames("gripper", parts.gripper.len(), t)?;
    check_finite_series("gripper", &parts.gripper)?;
    if let Some(frame) = parts.gripper.iter().position(|g| !(0.0..=1.0).contains(g)) {
        return Err(EpisodeErrorKind::GripperOutOfRange {
            frame,
            value: parts.gripper[frame],
        });
    }
    let timestamps_s = match &parts.timestamps_s {
        Some(ts) => {
            check_frames("timestamps", ts.len(), t)?;
            check_finite_series("timestamps", ts)?;
            if let Some(i) = ts.windows(2).position(|w| w[1] <= w[0]) {
                return Err(EpisodeErrorKind::NonIncreasingTimestamps {
                    frame: i + 1,
                    value: ts[i + 1],
                    previous: ts[i],
                });
            }
            ts.clone()
        }
        None => (0..t).map(|i| i as f64 / DEFAULT_RATE_HZ).collect(),
    };
    check_calibration(parts)?;
    for layer in &parts.layers {
        check_layer(layer, t, n)?;
    }
    Ok(Validated {
        world_from_ee,
        timestamps_s,
    })
}
