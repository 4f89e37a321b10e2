//! SE(3) poses and their Lie-group vocabulary: `exp`, `log`, `inverse`, composition,
//! geodesic `interpolate`, and the two distances used throughout UMR.
//!
//! A pose `b_from_a = (R, t)` maps a point expressed in frame `a` to frame `b`:
//!
//! ```text
//!   p_b = R p_a + t
//!   (b_from_a)⁻¹ = a_from_b = (Rᵀ, −Rᵀ t)
//!   c_from_a = c_from_b · b_from_a
//! ```
//!
//! The tangent vector (twist) is `ξ = [ρ; ω] ∈ ℝ⁶` (translation part first, then rotation),
//! with the closed forms (θ = |ω|, `[ω]×` the skew matrix of ω):
//!
//! ```text
//!   exp(ξ) = (R, V ρ),   R = I + sinθ/θ [ω]× + (1 − cosθ)/θ² [ω]×²
//!   V      = I + (1 − cosθ)/θ² [ω]× + (θ − sinθ)/θ³ [ω]×²
//!   V⁻¹    = I − ½ [ω]× + (1 − (θ/2) cot(θ/2)) / θ² [ω]×²
//! ```
//!
//! Every coefficient switches to its Taylor series for small θ, and angles are taken with
//! `atan2` on the unit quaternion, so `log` is accurate at rotations of 1e-9 rad and within
//! 1e-6 rad of π.
//!
//! The adjoint maps twists through a pose, the infinitesimal form of the conjugation that links
//! World Flow and Ego Trajectory (eq. 5), `g · exp(ξ) · g⁻¹ = exp(Adj_g ξ)`:
//!
//! ```text
//!   Adj_(R, t) = [ R   [t]× R ]
//!                [ 0     R    ]      (acting on ξ = [ρ; ω])
//! ```
//!
//! Distances (paper Section III-B): translation `|t_A − t_B|` in metres and rotation
//! `angle(R_Aᵀ R_B)` in radians.

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Quaternion, Translation3, UnitQuaternion, Vector3, Vector6,
};

/// A rigid transform `target_from_source` in double precision.
pub type Pose = Isometry3<f64>;

/// Below this angle (rad) the series expansions replace the closed forms.
const SMALL_ANGLE_RAD: f64 = 1e-4;

/// Skew-symmetric matrix `[ω]×` such that `[ω]× v = ω × v` (sophus: `hat` on so(3)).
///
/// ```
/// use nalgebra::Vector3;
/// let w = Vector3::new(1.0, 2.0, 3.0);
/// let v = Vector3::new(-0.5, 0.25, 4.0);
/// assert!((umr_core::geometry::se3::hat_so3(&w) * v - w.cross(&v)).norm() < 1e-12);
/// ```
#[must_use]
pub fn hat_so3(omega: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(
        0.0, -omega.z, omega.y, //
        omega.z, 0.0, -omega.x, //
        -omega.y, omega.x, 0.0,
    )
}

/// Rotation angle of a unit quaternion in `[0, π]`, accurate near 0 and near π.
#[must_use]
pub fn quaternion_angle_rad(q: &UnitQuaternion<f64>) -> f64 {
    let v = q.as_ref().imag().norm();
    let w = q.as_ref().w.abs();
    2.0 * v.atan2(w)
}

/// Exponential map of so(3): rotation vector `ω` (axis · angle, rad) to a unit quaternion.
#[must_use]
pub fn exp_so3(omega: &Vector3<f64>) -> UnitQuaternion<f64> {
    let theta = omega.norm();
    let half = 0.5 * theta;
    // sin(θ/2)/θ with its series below SMALL_ANGLE_RAD.
    let k = if theta < SMALL_ANGLE_RAD {
        0.5 - theta * theta / 48.0
    } else {
        half.sin() / theta
    };
    UnitQuaternion::new_normalize(Quaternion::new(
        half.cos(),
        k * omega.x,
        k * omega.y,
        k * omega.z,
    ))
}

/// Logarithm of SO(3): unit quaternion to the rotation vector `ω` with `|ω| ∈ [0, π]`.
#[must_use]
pub fn log_so3(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    // Use the representative with w ≥ 0 so that the angle lies in [0, π].
    let (w, imag) = if q.as_ref().w < 0.0 {
        (-q.as_ref().w, -q.as_ref().imag())
    } else {
        (q.as_ref().w, q.as_ref().imag())
    };
    let s = imag.norm();
    if s < 1e-12 {
        // θ = 2 atan(s / w) ≈ 2 s / w (1 − s²/(3w²)); here w ≈ 1.
        return imag * (2.0 / w) * (1.0 - s * s / (3.0 * w * w));
    }
    let theta = 2.0 * s.atan2(w);
    imag * (theta / s)
}

/// Exponential map of se(3): twist `ξ = [ρ; ω]` to a pose.
///
/// ```
/// use nalgebra::Vector6;
/// use umr_core::geometry::se3::{exp, log};
/// let xi = Vector6::new(0.1, -0.2, 0.3, 0.4, -0.5, 0.6);
/// assert!((log(&exp(&xi)) - xi).norm() < 1e-12);
/// ```
#[must_use]
pub fn exp(xi: &Vector6<f64>) -> Pose {
    let rho = Vector3::new(xi[0], xi[1], xi[2]);
    let omega = Vector3::new(xi[3], xi[4], xi[5]);
    let rotation = exp_so3(&omega);
    let theta = omega.norm();
    let (a, b) = if theta < SMALL_ANGLE_RAD {
        let t2 = theta * theta;
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t2 = theta * theta;
        (
            (1.0 - theta.cos()) / t2,
            (theta - theta.sin()) / (t2 * theta),
        )
    };
    let w = hat_so3(&omega);
    let v = Matrix3::identity() + w * a + w * w * b;
    Isometry3::from_parts(Translation3::from(v * rho), rotation)
}

/// Logarithm of SE(3): pose to twist `ξ = [ρ; ω]`, the inverse of [`exp`] for `|ω| ≤ π`.
#[must_use]
pub fn log(pose: &Pose) -> Vector6<f64> {
    let omega = log_so3(&pose.rotation);
    let theta = omega.norm();
    let c = if theta < SMALL_ANGLE_RAD {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        let half = 0.5 * theta;
        (1.0 - half * half.cos() / half.sin()) / (theta * theta)
    };
    let w = hat_so3(&omega);
    let v_inv = Matrix3::identity() - w * 0.5 + w * w * c;
    let rho = v_inv * pose.translation.vector;
    Vector6::new(rho.x, rho.y, rho.z, omega.x, omega.y, omega.z)
}

/// The adjoint `Adj_g` of a pose, acting on twists `ξ = [ρ; ω]` (see the module docs).
///
/// ```
/// use nalgebra::{Isometry3, Vector3, Vector6};
/// use umr_core::geometry::se3::{adjoint, exp};
/// let g = Isometry3::new(Vector3::new(0.3, -0.1, 0.2), Vector3::new(0.2, 0.4, -0.3));
/// let xi = Vector6::new(0.1, 0.0, -0.2, 0.3, 0.1, 0.0);
/// let d = (g * exp(&xi) * g.inverse()).to_homogeneous() - exp(&(adjoint(&g) * xi)).to_homogeneous();
/// assert!(d.abs().max() < 1e-12);
/// ```
#[must_use]
pub fn adjoint(pose: &Pose) -> Matrix6<f64> {
    let r = pose.rotation.to_rotation_matrix().into_inner();
    let tr = hat_so3(&pose.translation.vector) * r;
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&tr);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    out
}

/// Inverse transform: `a_from_b = inverse(b_from_a)`.
#[must_use]
pub fn inverse(pose: &Pose) -> Pose {
    pose.inverse()
}

/// Composition `c_from_a = c_from_b · b_from_a` (names cancel right to left).
#[must_use]
pub fn compose(c_from_b: &Pose, b_from_a: &Pose) -> Pose {
    c_from_b * b_from_a
}

/// Geodesic interpolation `a · exp(s · log(a⁻¹ b))`: `s = 0` gives `a`, `s = 1` gives `b`.
///
/// ```
/// use nalgebra::{Isometry3, Vector3};
/// use umr_core::geometry::se3::{interpolate, translation_distance_m};
/// let a = Isometry3::translation(0.0, 0.0, 0.0);
/// let b = Isometry3::translation(2.0, 0.0, 0.0);
/// let mid = interpolate(&a, &b, 0.5);
/// assert!((mid.translation.vector - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
/// assert!(translation_distance_m(&mid, &a) - 1.0 < 1e-12);
/// ```
#[must_use]
pub fn interpolate(a: &Pose, b: &Pose, s: f64) -> Pose {
    let delta = log(&(a.inverse() * b));
    a * exp(&(delta * s))
}

/// Translation distance `|t_A − t_B|` in metres.
#[must_use]
pub fn translation_distance_m(a: &Pose, b: &Pose) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
}

/// Rotation distance `angle(R_Aᵀ R_B)` in radians, in `[0, π]`.
#[must_use]
pub fn rotation_distance_rad(a: &Pose, b: &Pose) -> f64 {
    quaternion_angle_rad(&(a.rotation.inverse() * b.rotation))
}

/// Both distances of two poses, the pair reported as a residual.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PoseDistance {
    /// `|t_A − t_B|` (m).
    pub translation_m: f64,
    /// `angle(R_Aᵀ R_B)` (rad).
    pub rotation_rad: f64,
}

impl PoseDistance {
    /// Distances between two poses.
    #[must_use]
    pub fn between(a: &Pose, b: &Pose) -> Self {
        Self {
            translation_m: translation_distance_m(a, b),
            rotation_rad: rotation_distance_rad(a, b),
        }
    }

    /// Component-wise maximum, to accumulate the worst case over a chunk.
    #[must_use]
    pub fn max(self, other: Self) -> Self {
        Self {
            translation_m: self.translation_m.max(other.translation_m),
            rotation_rad: self.rotation_rad.max(other.rotation_rad),
        }
    }
}

/// A pose as a 4×4 homogeneous matrix, nested row-major (`m[row][col]`).
#[must_use]
pub fn to_rows(pose: &Pose) -> [[f64; 4]; 4] {
    let m = pose.to_homogeneous();
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}
