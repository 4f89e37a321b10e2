//! The continuous 6-D rotation representation used in the 10-D action (paper Section III-B.3).
//!
//! Encoding keeps the **first two columns** of `R`, column-major:
//!
//! ```text
//!   r6 = [r00, r10, r20, r01, r11, r21]      (a = R e_x, b = R e_y)
//! ```
//!
//! Decoding is Gram-Schmidt:
//!
//! ```text
//!   x = a / |a|,   y = (b − (x·b) x) / |b − (x·b) x|,   z = x × y,   R = [x y z]
//! ```
//!
//! A pair that has no unique rotation is an error: a first or second column of norm below
//! [`MIN_COLUMN_NORM`], or two columns within [`MIN_COLUMN_ANGLE_RAD`] of (anti)parallel.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::GeometryError;

/// Columns shorter than this cannot be normalised.
pub const MIN_COLUMN_NORM: f64 = 1e-9;
/// Columns closer than this angle (rad) to parallel or anti-parallel are degenerate.
pub const MIN_COLUMN_ANGLE_RAD: f64 = 1e-6;

/// Encode a rotation as its first two columns `[r00, r10, r20, r01, r11, r21]`.
///
/// ```
/// use nalgebra::{Rotation3, Vector3};
/// use umr_core::geometry::rot6d;
/// let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3);
/// let back = rot6d::decode(&rot6d::encode(&r)).unwrap();
/// assert!(r.angle_to(&back) < 1e-12);
/// ```
#[must_use]
pub fn encode(rotation: &Rotation3<f64>) -> [f64; 6] {
    let m = rotation.matrix();
    [
        m[(0, 0)],
        m[(1, 0)],
        m[(2, 0)],
        m[(0, 1)],
        m[(1, 1)],
        m[(2, 1)],
    ]
}

/// Decode `[a; b]` by Gram-Schmidt; a zero or near-parallel pair is an error, never NaN.
pub fn decode(r6: &[f64; 6]) -> Result<Rotation3<f64>, GeometryError> {
    if r6.iter().any(|v| !v.is_finite()) {
        return Err(GeometryError::DegenerateRot6d {
            reason: format!("non-finite entry in {r6:?}"),
        });
    }
    let a = Vector3::new(r6[0], r6[1], r6[2]);
    let b = Vector3::new(r6[3], r6[4], r6[5]);
    let (na, nb) = (a.norm(), b.norm());
    if na < MIN_COLUMN_NORM {
        return Err(GeometryError::DegenerateRot6d {
            reason: format!("first column has norm {na:e}"),
        });
    }
    if nb < MIN_COLUMN_NORM {
        return Err(GeometryError::DegenerateRot6d {
            reason: format!("second column has norm {nb:e}"),
        });
    }
    let angle = a.cross(&b).norm().atan2(a.dot(&b));
    if angle < MIN_COLUMN_ANGLE_RAD || std::f64::consts::PI - angle < MIN_COLUMN_ANGLE_RAD {
        return Err(GeometryError::DegenerateRot6d {
            reason: format!(
                "columns are {angle:e} rad apart (parallel within {MIN_COLUMN_ANGLE_RAD:e} rad)"
            ),
        });
    }
    let x = a / na;
    let y_raw = b - x * x.dot(&b);
    let y = y_raw / y_raw.norm();
    let z = x.cross(&y);
    Ok(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        x, y, z,
    ])))
}
